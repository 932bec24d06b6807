"""The vehicle's own error first: a model whose motor is less efficient and whose accessories draw
more than the car's, diagnosed on synthetic recordings.

Independent truth: the recordings come from tests/synthetic/model.py (not the project's engine) with
the small BEV's drive and regeneration efficiencies both multiplied by 0.7 (what the engine's
``mc_eff_scale`` 0.7 does to a motor map: traction draws 1/0.7 more, braking returns 0.7 as much)
and 0.5 kW more accessory load, which the generator draws through its 95 % DC/DC converter:
0.5 / 0.95 = 0.526 kW at the battery.  The diagnosis vehicle is the one calibrated on effect-free
reference drives of the unchanged car (tests/synthetic/evaluate.py), so the error to find is only
the one set here.  0.7 lies outside the former motor-map search grid (0.82-1.18).
"""

import pytest
from synthetic import cases as C
from synthetic import evaluate as E
from synthetic import model as M

from fastsim_panel.diagnosis import diagnose
from fastsim_panel.recordings import load_recording

pytestmark = pytest.mark.slow

EFF_SCALE = 0.7
EXTRA_AUX_KW = 0.5
BASE_LOAD_AT_BATTERY_KW = EXTRA_AUX_KW / 0.95  # the generator's accessories go through a 95 % DC/DC


@pytest.fixture(scope="module")
def setup(tmp_path_factory):
    folder = tmp_path_factory.mktemp("vehicle_error")
    vehicle = E.calibrated_vehicle(M.SMALL_BEV, folder)[0]
    car = M.with_(M.SMALL_BEV, drivetrain_eff=M.SMALL_BEV.drivetrain_eff * EFF_SCALE,
                  regen_eff=M.SMALL_BEV.regen_eff * EFF_SCALE, aux_kw=M.SMALL_BEV.aux_kw + EXTRA_AUX_KW)
    # four drives of the car; two with an HVAC load of their own (trip loads on top of the base load)
    effects = [(), ("hvac_load",), (), ("hvac_load",)]
    recs = [load_recording(C.make_case(car, fx, 500 + i, name=f"drive{i}").write_csv(folder))
            for i, fx in enumerate(effects)]
    return vehicle, recs


def test_several_recordings_name_the_efficiency_scale_and_the_base_load(setup):
    vehicle, recs = setup
    rep = diagnose(recs, vehicle)
    found = {f.effect: f for f in rep.findings}
    assert {"powertrain_efficiency", "base_load"} <= set(found)
    eff = found["powertrain_efficiency"]
    lo, hi = eff.interval["mc_eff_scale"]
    assert lo <= EFF_SCALE <= hi
    base = found["base_load"]
    lo, hi = base.interval["base_load_kw"]
    assert lo <= BASE_LOAD_AT_BATTERY_KW <= hi
    # the drives without HVAC get no trip effect once the vehicle is corrected
    for i in (0, 2):
        assert not set(rep.reports[i].effects) & {"added_mass", "road_grade", "rolling_resistance", "hvac_load"}


def test_one_recording_abstains_and_says_what_would_tell_them_apart(setup):
    vehicle, recs = setup
    rep = diagnose(recs[0], vehicle, vehicle_calibrated=False)
    assert not set(rep.effects) & {"added_mass", "road_grade", "rolling_resistance", "air_density", "wind"}
    vl = [p for p in rep.possible if p.get("level") == "vehicle"]
    assert vl, rep.possible
    assert all("another recording" in p["note"] and "climate control off" in p["note"] for p in vl)
