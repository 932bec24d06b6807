"""Diagnosis of real recordings with concealed effects (the issue's proofs).

Vehicles: the bundled calibrated rows (fastsim_panel/data/calibrated_vehicles.csv, reproduced by
scripts/calibrate_camry.py and scripts/calibrate_i3.py).  Expected behaviour comes from the data's
own documentation (tests/data/recordings/SOURCE.txt, bmw_i3/SOURCE.txt: 61811011 is a cold-start FTP, bag 1
uses ~12 % more fuel than the same trace hot; TripB16 ran the heater, mean 1.45 kW recorded).
"""

from pathlib import Path

import numpy as np
import pytest

from fastsim_panel.diagnosis import diagnose
from fastsim_panel.recordings import load_recording

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.slow
def test_camry_cold_start(calibrated_vehicles, camry_recordings):
    vehicles = calibrated_vehicles
    rec = load_recording(camry_recordings / "61811011 Test Data.txt")
    rep = diagnose(rec, vehicles["2018 Toyota Camry XLE"])
    # the excess is located at the start of the cold UDDS
    first = rep.mismatch[0]
    assert first.t_start_s < 30 and first.excess_kwh > 0
    assert rep.effects[0] == "cold_start"
    assert rep.findings[0].parameters["init_temp_c"] < 70  # a cold, not a warm, engine
    # "cut the energy error substantially": at least halved over the run
    assert abs(rep.findings[0].energy_error_pct) < 0.5 * abs(rep.baseline["energy_error_pct"])
    # and in bag 1 (0-505 s, the cold phase) where the warm-up excess lives
    bag = slice(0, 505)
    e_meas = rep.measured_kw[bag].sum()
    before = 100 * (e_meas - rep.baseline_kw[bag].sum()) / e_meas
    after = 100 * (e_meas - rep.final_kw[bag].sum()) / e_meas
    print(f"bag 1 energy error before {before:+.1f} %, after {after:+.1f} %")
    assert abs(after) < 0.5 * abs(before)


def test_camry_hot_repeat_matches(calibrated_vehicles, camry_recordings):
    vehicles = calibrated_vehicles
    rec = load_recording(camry_recordings / "61811012 Test Data.txt")
    rep = diagnose(rec, vehicles["2018 Toyota Camry XLE"])
    assert rep.findings == [] and not rep.unexplained


def test_i3_winter_heating(calibrated_vehicles, i3_recordings):
    vehicles = calibrated_vehicles
    rec = load_recording(i3_recordings / "TripB16.csv")
    heating_kw = float(np.nanmean(rec.channels["heating_power_kw"]))
    hidden = [c for c in ("heating_power_kw", "ambient_temp_c", "cabin_temp_c", "battery_temp_c",
                          "elevation_m") if c in rec.channels]
    rep = diagnose(rec.without(*hidden), vehicles["2014 BMW i3 60Ah"])
    print(rep.effects, [f.parameters for f in rep.findings])
    assert "hvac_load" in rep.effects
    aux = next(f for f in rep.findings if f.effect == "hvac_load").parameters["aux_kw"]
    # the fitted load is the recorded heater power (1.45 kW mean) within +-30 %: the HVAC load is
    # measured at standstill above the summer-calibrated 0.5 kW base load (12 V DC-DC, pumps,
    # control units); in January that base load differs by lights, fans, seat/mirror heating that
    # the heater channel does not see, a few hundred W = ~30 % of the heater power
    assert 0.7 * heating_kw <= aux <= 1.3 * heating_kw
    # the rest of the winter excess grows with speed: cold, winter-tyred rolling resistance
    assert rep.effects[:2] in (["hvac_load", "rolling_resistance"], ["rolling_resistance", "hvac_load"])
    assert abs(rep.final["energy_error_pct"]) < 5.0  # the two explain the trip's energy


def test_i3_winter_excess_is_road_load_in_shaft_power(calibrated_vehicles, i3_recordings):
    vehicles = calibrated_vehicles
    # independent evidence for the rolling_resistance finding above: the recorded motor torque x
    # shaft speed (not used by the diagnosis) exceeds the summer-calibrated model's shaft power
    # while cruising, which no electrical (heating) load can do
    import sys

    sys.path.insert(0, str(ROOT / "scripts"))
    from calibrate_i3 import shaft_power_kw

    from fastsim_panel.engine import simulate

    rec = load_recording(i3_recordings / "TripB16.csv")
    res = simulate(vehicles["2014 BMW i3 60Ah"], rec.to_cycle())
    v = rec.speed_mps
    cruise = (v > 10.0) & (np.abs(np.gradient(v)) < 0.15)
    recorded = float(np.mean(shaft_power_kw(rec)[cruise]))
    model = float(np.mean(np.asarray(res.mc_out_kw)[cruise]))
    print(f"B16 cruise shaft power recorded {recorded:.2f} kW, summer model {model:.2f} kW")
    # more than 20 % above: well beyond the ~5 % of tyre radius / ratio uncertainty in the shaft speed
    assert recorded > 1.2 * model


def test_i3_summer_ac(calibrated_vehicles, i3_recordings):
    vehicles = calibrated_vehicles
    rec = load_recording(i3_recordings / "TripA01.csv")
    ac_kw = float(np.nanmean(rec.channels["ac_power_kw"]))
    rep = diagnose(rec.without("ac_power_kw"), vehicles["2014 BMW i3 60Ah"])
    assert rep.effects[0] == "hvac_load"
    # recorded AC mean 1.61 kW; same +-30 % reasoning as the winter heater (base-load variation)
    assert 0.7 * ac_kw <= rep.findings[0].parameters["aux_kw"] <= 1.3 * ac_kw


def test_i3_summer_grade(calibrated_vehicles, i3_recordings):
    vehicles = calibrated_vehicles
    rec = load_recording(i3_recordings / "TripA06.csv")
    rep = diagnose(rec.without("elevation_m"), vehicles["2014 BMW i3 60Ah"])
    assert rep.effects[0] == "road_grade"
    assert rep.final["rmse_kw"] < rep.baseline["rmse_kw"]
    # the fitted per-second grade, integrated along distance, follows the hidden recorded
    # elevation (GPS/barometric, integer metres): profile correlation above 0.7
    grade = np.asarray(rep.findings[0].parameters["grade"])
    v = rec.speed_mps
    dist = np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]))])
    fitted = np.concatenate([[0.0], np.cumsum(grade[1:] * np.diff(dist))])
    recorded = rec.channels["elevation_m"] - rec.channels["elevation_m"][0]
    assert np.corrcoef(fitted, recorded)[0, 1] > 0.7
