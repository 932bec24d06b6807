"""A cold start is told from a vehicle-level fuel error by the decay of its excess (issue #24).

Data: two trimmed KIT OBD-II Seat Leon trips in tests/data/recordings/kit/ (development dates,
CC BY 4.0, SOURCE.txt there), fuel from the mass air flow: a summer trip (coolant 22 degC at key-on)
and a winter one (11 degC).  The files' own coolant channel (concealed from the diagnosis with every
other temperature, RPM and pedal) is the independent truth: both are cold starts.  The vehicle is the
bundled 2020 VW Golf 1.5TSI, whose simulated fuel is about half the logged fuel: a vehicle-level
error the cold start must not be confused with.  The warm starts are synthetic: the engine simulated
hot on a trip's speed trace, its fuel off by a known scale and base load.
"""

from pathlib import Path

import numpy as np
import pytest

from fastsim_panel.calibration import find_vehicle
from fastsim_panel.diagnosis import diagnose
from fastsim_panel.diagnosis.context import EffectFit
from fastsim_panel.diagnosis.effects.cold_start import MAX_PENALTY_SCALE, ColdStart, penalty_scaled
from fastsim_panel.engine import simulate
from fastsim_panel.recordings import load_recording

KIT = Path(__file__).parent / "data" / "recordings" / "kit" / "2017-07-14_Seat_Leon_KA_KA_Frei_first_480s.csv"
CONCEALED = ("engine_temp_c", "intake_air_temp_c", "ambient_temp_c", "engine_speed_rpm", "pedal", "throttle",
             "manifold_pressure_kpa", "maf_g_per_s", "fuel_rate_g_per_s")
WINTER = KIT.parent / "2018-02-26_Seat_Leon_KA_KA_Frei_first_600s.csv"
VEHICLE = "2020 VW Golf 1.5TSI"


def _concealed(rec):
    return rec.without(*[c for c in CONCEALED if c in rec.channels])


@pytest.fixture(scope="module")
def kit_trip():
    rec = load_recording(KIT, source_format="obd")
    assert rec.channels["engine_temp_c"][0] <= 40.0  # the file's truth: a cold start
    return rec


def _warm_copy(rec, path, scale: float, load_kw: float):
    """The trip's speed trace with the engine simulated hot, its fuel ``scale`` times the model's plus
    ``load_kw`` at every second and a MAF proxy's second-to-second scatter (0.5 kW): a warm start."""
    hot = np.asarray(simulate(find_vehicle(VEHICLE), rec.to_cycle()).fuel_kw, float)
    fuel = scale * hot + load_kw + np.random.default_rng(7).normal(0.0, 0.5, len(hot))
    rows = ["time_s,speed_mps,fuel_power_kw"] + [f"{t:.0f},{v:.4f},{p:.4f}" for t, v, p in
                                                   zip(rec.time_s, rec.speed_mps, fuel, strict=True)]
    path.write_text("\n".join(rows) + "\n")
    return load_recording(path)


def test_kit_cold_start_named_from_fuel_alone():
    rec = load_recording(WINTER, source_format="obd")
    assert rec.channels["engine_temp_c"][0] <= 40.0  # the file's truth: a cold start
    rep = diagnose(_concealed(rec), VEHICLE)
    assert rep.baseline["energy_error_pct"] > 30.0  # the vehicle-level error the decay must see past
    assert rep.effects[:1] == ["cold_start"]
    row = next(c for c in rep.candidates if c["effect"] == "cold_start")
    assert row["heldout_loglik_gain"] >= 3.0  # "strong" (Kass & Raftery), on the decay alone
    assert "constant fuel scale" in row["note"] and "constant base load" in row["note"]


def test_warm_start_with_a_base_load_is_no_cold_start(kit_trip, tmp_path):
    # a warm engine whose fuel is 1.3 times the model's plus 12 kW (the scale and the constant fuel
    # the development drives are off by, rounded): the load is largest, relative to the model, in
    # the slow first minutes, which a constant fuel scale alone reads as a warm-up decay
    rec = _warm_copy(_concealed(kit_trip), tmp_path / "warm.csv", 1.3, 12.0)
    rep = diagnose(rec, VEHICLE)
    assert rep.baseline["energy_error_pct"] > 30.0
    assert "cold_start" not in rep.effects
    row = next(c for c in rep.candidates if c["effect"] == "cold_start")
    assert "base load" in row["note"]
    # the check is what tells it: without it the decay over the fuel scale alone names a cold start
    assert "cold_start" in diagnose(rec, VEHICLE, cold_start_base_load_evidence=None).effects


def test_penalty_scaled_deepens_the_eq20_penalty():
    from fastsim_panel.thermal import get_param_set

    p = get_param_set("car_si")

    def factor(q, temp_c):  # eq. 20 over its value at the thermostat's start-to-open temperature
        return (q.fc_temp_eff_offset + q.fc_temp_eff_slope_per_k * temp_c) / (
            q.fc_temp_eff_offset + q.fc_temp_eff_slope_per_k * q.tstat_open_start_c)

    for scale in (0.5, 2.0):
        q = penalty_scaled(p, scale)
        assert factor(q, q.tstat_open_start_c) == pytest.approx(1.0)  # warm: the base map
        for temp_c in (-10.0, 20.0, 50.0):
            assert 1.0 - factor(q, temp_c) == pytest.approx(scale * (1.0 - factor(p, temp_c)))


def test_constant_fuel_excess_is_no_cold_start(kit_trip, tmp_path):
    # a warm start of a vehicle whose fuel reads 1.8 times the model's at every second: the
    # excess is constant in time by construction, so no warm-up decay can be found in it
    rep = diagnose(_warm_copy(_concealed(kit_trip), tmp_path / "warm.csv", 1.8, 0.0), find_vehicle(VEHICLE))
    assert rep.baseline["energy_error_pct"] > 30.0
    assert "cold_start" not in rep.effects
    row = next(c for c in rep.candidates if c["effect"] == "cold_start")
    assert row["heldout_loglik_gain"] < 3.0


def test_cold_start_at_bound_is_reported_at_bound():
    fit = EffectFit("cold_start", {"init_temp_c": -30.0, "ambient_temp_c": 22.0}, {}, np.zeros(3), 1.0,
                    np.ones(5), {"decay_loglik_gain": 50.0}, at_edge=True)
    ok, why = ColdStart().plausible(fit)
    assert not ok and why.startswith("at bound")


def test_refitted_penalty_at_its_largest_is_at_bound():
    fit = EffectFit("cold_start", {"warmup_penalty_scale": MAX_PENALTY_SCALE, "init_temp_c": 20.0,
                                   "ambient_temp_c": 22.0}, {}, np.zeros(3), 1.0, np.ones(5),
                    {"decay_loglik_gain": 50.0}, at_edge=True)
    ok, why = ColdStart().plausible(fit)
    assert not ok and why.startswith("at bound: warmup_penalty_scale")


def test_thermal_mass_at_bound_is_said():
    # the engine thermal mass is searched from 1/4 to 4 times the set's: a fit at an end is taken
    # (it sets the warm-up's duration, not whether there is one) but reported at bound
    fit = EffectFit("cold_start", {"init_temp_c": 20.0, "ambient_temp_c": 22.0}, {}, np.zeros(3), 1.0,
                    np.ones(5), {"decay_loglik_gain": 50.0, "mass_at_bound": 4.0})
    ok, why = ColdStart().plausible(fit)
    assert ok and "thermal mass at bound (4 times" in why
