"""Search mechanics of the diagnosis on synthetic recordings, with the generating model as simulator.

Using the synthetic model itself as ``simulate_fn`` (tests/synthetic/standin.py) removes model
error, so these tests isolate alignment, mismatch location, fitting and cross-validated
selection.  The truth is the generator's setting (tests/synthetic/cases.py), not this code.
"""

import json

import numpy as np
import pytest
from synthetic import cases as C
from synthetic import model as M
from synthetic.standin import make_simulate

from fastsim_panel import compare
from fastsim_panel.diagnosis import diagnose
from fastsim_panel.recordings import load_recording
from fastsim_panel.vehicle import Powertrain, Vehicle


def _vehicle(sv):
    pt = Powertrain.CONV if sv.kind == "conv" else Powertrain.BEV
    return Vehicle(name=sv.name, powertrain=pt, fc_max_power_kw=sv.peak_kw if sv.kind == "conv" else 0.0)


def _diagnose(tmp_path, sv, effects, seed=7):
    case = C.make_case(sv, effects, seed)
    rec = load_recording(case.write_csv(tmp_path))
    # the stand-in simulates the generator's own vehicle exactly: a calibrated vehicle, so a trip
    # effect is not taken for the vehicle's own error
    return diagnose(rec, _vehicle(sv), simulate_fn=make_simulate(sv), vehicle_calibrated=True)


# (effect, parameter, true value, relative tolerance). Tolerances: noise (3 % + 0.25 kW) and the
# 1.5 s sensor lag leave ~10 % scatter on a parameter fitted over one 36 min drive.
SINGLE = [
    (M.SEDAN, "hvac_load", "aux_kw", 1.8, 0.10),
    (M.SEDAN, "added_mass", "added_mass_kg", 350.0, 0.15),
    (M.SEDAN, "wind", "headwind_mps", 6.0, 0.15),
    (M.SEDAN, "rolling_resistance", "rolling_resistance_factor", 1.45, 0.08),
    (M.SEDAN, "air_density", "air_density_kg_per_m3", 0.98, 0.05),
    (M.SMALL_BEV, "hvac_load", "aux_kw", 1.8, 0.10),
    (M.SMALL_BEV, "wind", "headwind_mps", 6.0, 0.15),
]


@pytest.mark.parametrize("sv,effect,param,truth,rel", SINGLE)
def test_single_effect_recovered(tmp_path, sv, effect, param, truth, rel):
    rep = _diagnose(tmp_path, sv, (effect,))
    assert rep.effects[:1] == [effect]
    assert rep.findings[0].parameters[param] == pytest.approx(truth, rel=rel)
    # the finding must cut the energy error to within the noise-level few percent
    assert abs(rep.final["energy_error_pct"]) < 2.0 < abs(rep.baseline["energy_error_pct"])


@pytest.mark.parametrize("sv", [M.SEDAN, M.SMALL_BEV])
def test_controls_give_no_finding(tmp_path, sv):
    for seed in (11, 12):
        rep = _diagnose(tmp_path, sv, (), seed)
        assert rep.findings == [] and not rep.unexplained and rep.mismatch == []


def test_cold_start_located_at_start(tmp_path):
    rep = _diagnose(tmp_path, M.SEDAN, ("cold_start",))
    assert rep.effects[:1] == ["cold_start"]
    assert rep.mismatch[0].t_start_s < 30 and rep.mismatch[0].excess_kwh > 0


def test_road_grade_series(tmp_path):
    rep = _diagnose(tmp_path, M.SMALL_BEV, ("road_grade",))
    assert rep.effects[:1] == ["road_grade"]
    fitted = np.asarray(rep.findings[0].parameters["grade"])
    v = C.drive_speed_mps()
    true = M.grade_from_elevation(v, C.rolling_hills_m(v))
    moving = v > 5
    # the fitted profile follows the true one (400 m segments smooth a 3.5 km wave a little)
    assert np.corrcoef(fitted[moving], true[moving])[0, 1] > 0.8


def test_sensor_delay_estimated():
    rng = np.random.default_rng(3)
    x = np.convolve(rng.normal(size=600), np.ones(5) / 5, mode="same")
    lag, tau = compare.estimate_sensor(compare.first_order_lag(np.concatenate([[0, 0, 0], x[:-3]]), 2.0), x)
    assert lag == 3 and tau == 2.0


def test_json_and_html_written(tmp_path):
    rep = _diagnose(tmp_path, M.SMALL_BEV, ("hvac_load",))
    rep.to_json(tmp_path / "r.json")
    rep.to_html(tmp_path / "r.html")
    d = json.loads((tmp_path / "r.json").read_text())
    assert set(d) >= {"vehicle", "channel", "baseline", "mismatch", "findings", "final", "unexplained"}
    assert d["findings"][0]["effect"] == "hvac_load" and "aux_kw" in d["findings"][0]["parameters"]
    assert "Bokeh" in (tmp_path / "r.html").read_text()


def test_bev_hvac_and_rolling_resistance_split(tmp_path):
    # the winter pattern of the real TripB16: an HVAC load plus a higher rolling resistance; the
    # HVAC load is measured at standstill (battery power), the speed-proportional rest is rolling
    # resistance.  Truth: generator settings 1.8 kW and 1.45 x; tolerances as SINGLE above.
    rep = _diagnose(tmp_path, M.SMALL_BEV, ("hvac_load", "rolling_resistance"))
    assert sorted(rep.effects) == ["hvac_load", "rolling_resistance"]
    params = {f.effect: f.parameters for f in rep.findings}
    assert params["hvac_load"]["aux_kw"] == pytest.approx(1.8, rel=0.10)
    assert params["rolling_resistance"]["rolling_resistance_factor"] == pytest.approx(1.45, rel=0.08)


def test_run_cache_key_leaves_out_conditions_at_the_engines_default():
    from fastsim_panel.diagnosis.prepare import conditions_key as _conditions_key

    grade = np.linspace(0.0, 0.01, 5)
    plain = _conditions_key({"grade": grade}, {})
    # the engine's defaults (Conditions: 0 kg, 0 m/s, 0 kW, Crr x1): the same run as leaving them out
    assert _conditions_key({"grade": grade, "added_mass_kg": 0.0, "headwind_mps": 0.0, "aux_kw": 0.0,
                            "rolling_resistance_factor": 1.0}, {}) == plain
    # any other value is another run
    assert _conditions_key({"grade": grade, "added_mass_kg": 100.0}, {}) != plain
    assert _conditions_key({"grade": grade, "rolling_resistance_factor": 1.1}, {}) != plain
    assert _conditions_key({"grade": grade * 2}, {}) != plain
    # a default value overriding a base condition is not neutral; a zero aux_kw adds nothing to any base
    assert _conditions_key({"added_mass_kg": 0.0}, {"added_mass_kg": 80.0}) != _conditions_key({}, {"added_mass_kg": 80.0})
    assert _conditions_key({"aux_kw": 0.0}, {"aux_kw": 1.5}) == _conditions_key({}, {"aux_kw": 1.5})
