"""Diagnosis of real recordings with concealed effects (the issue's proofs).

Vehicles: the bundled calibrated rows (fastsim_panel/data/calibrated_vehicles.csv, reproduced by
scripts/calibrate_camry.py and scripts/calibrate_i3.py).  Expected behaviour comes from the data's
own documentation (../shared/data/recordings/*/SOURCE.txt: 61811011 is a cold-start FTP, bag 1
uses ~12 % more fuel than the same trace hot; TripB16 ran the heater, mean 1.45 kW recorded).
"""

from pathlib import Path

import numpy as np
import pytest

from fastsim_panel.diagnose import diagnose
from fastsim_panel.recordings import load_recording
from fastsim_panel.workbook import read_fastsim_csv

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared" / "data" / "recordings"
pytestmark = pytest.mark.skipif(not SHARED.exists(), reason="shared recordings not available")


@pytest.fixture(scope="module")
def vehicles():
    vs, problems = read_fastsim_csv(ROOT / "fastsim_panel" / "data" / "calibrated_vehicles.csv")
    assert problems == []
    return vs


def test_camry_cold_start(vehicles):
    rec = load_recording(SHARED / "anl_d3_2018_toyota_camry" / "61811011 Test Data.txt")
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


def test_camry_hot_repeat_matches(vehicles):
    rec = load_recording(SHARED / "anl_d3_2018_toyota_camry" / "61811012 Test Data.txt")
    rep = diagnose(rec, vehicles["2018 Toyota Camry XLE"])
    assert rep.findings == [] and not rep.unexplained


def test_i3_winter_heating(vehicles):
    rec = load_recording(SHARED / "bmw_i3" / "TripB16.csv")
    heating_kw = float(np.nanmean(rec.channels["heating_power_kw"]))
    hidden = [c for c in ("heating_power_kw", "ambient_temp_c", "cabin_temp_c", "battery_temp_c",
                          "elevation_m") if c in rec.channels]
    rep = diagnose(rec.without(*hidden), vehicles["2014 BMW i3 60Ah"])
    assert rep.effects[0] == "hvac_load"
    aux = rep.findings[0].parameters["aux_kw"]
    # the fitted load covers the recorded heater power; it is larger by the calibrated model's
    # own offset on the summer trips (~1 kW beyond the recorded AC on TripA01) plus cold-battery
    # losses the heater channel does not see: allow heater power + 2 kW
    assert heating_kw <= aux <= heating_kw + 2.0


def test_i3_summer_grade(vehicles):
    rec = load_recording(SHARED / "bmw_i3" / "TripA06.csv")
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
