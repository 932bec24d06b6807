"""A cold start is told from a vehicle-level fuel error by the decay of its excess (issue #24).

Data: the trimmed KIT OBD-II Seat Leon trip in tests/data/recordings/kit/ (development date,
CC BY 4.0, SOURCE.txt there), fuel from the mass air flow.  The file's own coolant channel (22 degC
at key-on, concealed from the diagnosis with every other temperature, RPM and pedal) is the
independent truth: a cold start.  The vehicle is the bundled 2020 VW Golf 1.5TSI, whose simulated
fuel is about half the logged fuel: a vehicle-level error the cold start must not be confused with.
"""

from pathlib import Path

import numpy as np
import pytest

from fastsim_panel.diagnosis import diagnose
from fastsim_panel.diagnosis.context import EffectFit
from fastsim_panel.diagnosis.effects.cold_start import ColdStart
from fastsim_panel.engine import simulate
from fastsim_panel.calibration import find_vehicle
from fastsim_panel.recordings import load_recording

KIT = Path(__file__).parent / "data" / "recordings" / "kit" / "2017-07-14_Seat_Leon_KA_KA_Frei_first_480s.csv"
CONCEALED = ("engine_temp_c", "intake_air_temp_c", "ambient_temp_c", "engine_speed_rpm", "pedal", "throttle",
             "manifold_pressure_kpa", "maf_g_per_s", "fuel_rate_g_per_s")
VEHICLE = "2020 VW Golf 1.5TSI"


def _concealed(rec):
    return rec.without(*[c for c in CONCEALED if c in rec.channels])


@pytest.fixture(scope="module")
def kit_trip():
    rec = load_recording(KIT, source_format="obd")
    assert rec.channels["engine_temp_c"][0] <= 40.0  # the file's truth: a cold start
    return rec


def test_kit_cold_start_named_from_fuel_alone(kit_trip):
    rep = diagnose(_concealed(kit_trip), VEHICLE)
    assert rep.baseline["energy_error_pct"] > 30.0  # the vehicle-level error the decay must see past
    assert rep.effects[:1] == ["cold_start"]
    row = next(c for c in rep.candidates if c["effect"] == "cold_start")
    assert row["heldout_loglik_gain"] >= 3.0  # "strong" (Kass & Raftery), on the decay alone
    assert "constant fuel scale" in row["note"]


def test_constant_fuel_excess_is_no_cold_start(kit_trip, tmp_path):
    # a warm start of a vehicle whose fuel reads 1.8 times the model's at every second: the
    # excess is constant in time by construction, so no warm-up decay can be found in it
    veh = find_vehicle(VEHICLE)
    rec = _concealed(kit_trip)
    hot = np.asarray(simulate(veh, rec.to_cycle()).fuel_kw, float)
    rng = np.random.default_rng(7)
    fuel = 1.8 * hot + rng.normal(0.0, 0.5, len(hot))  # 0.5 kW: a MAF proxy's second-to-second scatter
    path = tmp_path / "warm.csv"
    rows = ["time_s,speed_mps,fuel_power_kw"] + [f"{t:.0f},{v:.4f},{p:.4f}" for t, v, p in
                                                   zip(rec.time_s, rec.speed_mps, fuel)]
    path.write_text("\n".join(rows) + "\n")
    rep = diagnose(load_recording(path), veh)
    assert rep.baseline["energy_error_pct"] > 30.0
    assert "cold_start" not in rep.effects
    row = next(c for c in rep.candidates if c["effect"] == "cold_start")
    assert row["heldout_loglik_gain"] < 3.0


def test_cold_start_at_bound_is_reported_at_bound():
    fit = EffectFit("cold_start", {"init_temp_c": -30.0, "ambient_temp_c": 22.0}, {}, np.zeros(3), 1.0,
                    np.ones(5), {"decay_loglik_gain": 50.0}, at_edge=True)
    ok, why = ColdStart().plausible(fit)
    assert not ok and why.startswith("at bound")
