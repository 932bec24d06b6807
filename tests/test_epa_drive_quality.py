"""Measured values of the EPA test-car list: SAE J2951 drive-quality correction and the
analytically derived (ADFE) tests."""

from __future__ import annotations

import math
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest

from fastsim_panel import epa
from fastsim_panel.errors import InputError

SUBSET = Path(__file__).parent / "data" / "epa" / "tstcar_subset.csv"


# ------------------------------------------------------------------ the correction itself
def test_eer_correction_of_a_hand_made_test():
    # EER = +2 %: the driven trace needed 1 / 0.98 of the schedule's tractive energy per mile;
    # half the fuel is tractive, so the schedule would have used 1 - 0.5 * 0.02 = 0.99 of it.
    assert epa.drive_quality.eer_corrected_fe(30.0, 2.0, 0.5) == pytest.approx(30.0 / 0.99, rel=1e-12)
    # A gentler drive than the schedule (EER < 0) lowers the value; all fuel tractive:
    assert epa.drive_quality.eer_corrected_fe(40.0, -1.0, 1.0) == pytest.approx(40.0 / 1.01, rel=1e-12)


@pytest.mark.parametrize("eer", [math.nan, 10.5, -17.8, 99.0])
def test_missing_or_implausible_rating_leaves_the_value(eer):
    assert epa.drive_quality.eer_corrected_fe(25.0, eer, 0.6) == 25.0


def test_schedule_energy_counts_positive_tractive_work_only():
    # 1000 kg (2204.62262 lb), no road load: one 1-s ramp 0 -> 10 m/s (midpoint force 10000 N
    # over 5 m = 1/2 m v^2 = 50 kJ), 1 s at 10 m/s, a 1-s stop (negative force: not counted).
    # Distance 5 + 10 + 5 = 20 m.
    cyc = SimpleNamespace(time_s=np.array([0.0, 1.0, 2.0, 3.0]), speed_mps=np.array([0.0, 10.0, 10.0, 0.0]))
    ce = epa.drive_quality.schedule_tractive_energy_kwh_per_mi(cyc, 0.0, 0.0, 0.0, 1000.0 / 0.45359237)
    assert ce == pytest.approx(50e3 / 3.6e6 / (20.0 / 1609.344), rel=1e-9)
    # Constant speed, A only: A x distance.
    cyc = SimpleNamespace(time_s=np.arange(0.0, 101.0), speed_mps=np.full(101, 20.0))
    ce = epa.drive_quality.schedule_tractive_energy_kwh_per_mi(cyc, 30.0, 0.0, 0.0, 3000.0)
    assert ce == pytest.approx(30.0 * 4.4482216152605 * 1609.344 / 3.6e6, rel=1e-12)


def test_tractive_share_is_the_willans_slope_part():
    # 0.2 kWh/mi at the wheels, 25 mpgge = 33.7 / 25 kWh/mi of fuel, marginal efficiency 0.36.
    assert epa.drive_quality.tractive_share(0.2, 25.0) == pytest.approx(0.2 / (0.36 * 33.7 / 25.0), rel=1e-12)
    assert epa.drive_quality.tractive_share(0.5, 100.0, "electricity") == 1.0  # clipped


# ------------------------------------------------------------------ reading and building
def _list(tmp_path, rows: list[dict]) -> Path:
    base = pd.read_csv(SUBSET, dtype=str, keep_default_na=False, encoding="utf-8-sig")
    r0 = base[(base["Test Category"] == "FTP") & (base["Test Fuel Type Description"] == "Tier 2 Cert Gasoline")].iloc[0]
    out = pd.DataFrame([r0.to_dict() | r for r in rows])
    path = tmp_path / "list.csv"
    out.to_csv(path, index=False)
    return path


def test_build_fleet_corrects_each_repeat_before_the_harmonic_mean(tmp_path):
    path = _list(tmp_path, [
        {"Test Number": "T1", "RND_ADJ_FE": "30.0", "DT-Energy Economy Rating": "1.0", "Analytically Derived FE?": "No"},
        {"Test Number": "T2", "RND_ADJ_FE": "31.0", "DT-Energy Economy Rating": "99.99", "Analytically Derived FE?": "No"},
        {"Test Number": "T3", "RND_ADJ_FE": "20.0", "DT-Energy Economy Rating": "0.0", "Analytically Derived FE?": "Yes",
         "ADFE Test Number": "T1"},
    ])
    df = epa.read_test_cars(path)
    assert list(df["adfe"]) == [False, False, True]
    assert math.isnan(df["dt_eer_pct"].iloc[1])  # 99.99 = missing
    fl = epa.build_fleet(df, **epa.MEASURED_VALUES)
    t = fl.tests.iloc[0]
    share = float(t["tractive_share_ftp"])
    # the tractive share of each repeat from the schedule's energy (checked above) and its value
    ce = epa.drive_quality.schedule_tractive_energy_kwh_per_mi(epa.ftp.load_procedure_cycles().udds, float(df.a_lbf[0]),
                                                 float(df.b_lbf_per_mph[0]), float(df.c_lbf_per_mph2[0]),
                                                 float(df.etw_lb[0]))
    s1 = epa.drive_quality.tractive_share(ce, 30.0)
    assert 0.3 < s1 < 0.8
    expected = 2.0 / (1.0 / (30.0 / (1.0 - s1 / 100.0)) + 1.0 / 31.0)  # T2 uncorrected, T3 not measured
    assert float(t["meas_ftp"]) == pytest.approx(expected, rel=1e-12)
    assert share == pytest.approx(0.5 * (s1 + epa.drive_quality.tractive_share(ce, 31.0)), rel=1e-12)
    assert float(t["eer_ftp"]) == pytest.approx(1.0)
    assert bool(t["adfe"]) is False
    assert fl.skipped_tests["reason"].str.contains("analytically derived").sum() == 1
    # without the correction: the plain harmonic mean of the two measured tests
    raw = epa.build_fleet(df, adfe="exclude", eer_correction=False).tests.iloc[0]
    assert float(raw["meas_ftp"]) == pytest.approx(2.0 / (1 / 30.0 + 1 / 31.0), rel=1e-12)
    assert float(t["eer_factor_ftp"]) == pytest.approx(expected / float(raw["meas_ftp"]), rel=1e-12)
    # the analytically derived test alone
    only = epa.build_fleet(df, adfe="only", eer_correction=True).tests.iloc[0]
    assert float(only["meas_ftp"]) == pytest.approx(20.0) and bool(only["adfe"]) is True
    both = epa.build_fleet(df, adfe="include", eer_correction=False).tests.iloc[0]  # the list as it is
    assert float(both["meas_ftp"]) == pytest.approx(3.0 / (1 / 30.0 + 1 / 31.0 + 1 / 20.0), rel=1e-12)
    # the defaults are the fleet validation's: measured tests, EER-corrected
    default = epa.build_fleet(df).tests.iloc[0]
    assert float(default["meas_ftp"]) == pytest.approx(expected, rel=1e-12)


def test_bad_adfe_flag_names_the_column(tmp_path):
    path = _list(tmp_path, [{"Analytically Derived FE?": "maybe"}])
    with pytest.raises(InputError, match="Analytically Derived FE"):
        epa.read_test_cars(path)


def test_list_without_the_optional_columns_still_reads(tmp_path):
    path = _list(tmp_path, [{"RND_ADJ_FE": "30.0"}])
    df = pd.read_csv(path, dtype=str, keep_default_na=False)
    df.drop(columns=[c for c in df.columns if c.startswith(("DT-", "ADFE", "Analytically"))]).to_csv(path, index=False)
    t = epa.build_fleet(epa.read_test_cars(path), **epa.MEASURED_VALUES).tests.iloc[0]
    assert float(t["meas_ftp"]) == pytest.approx(30.0)
    assert math.isnan(float(t["eer_ftp"]))


def test_configuration_with_only_derived_values_is_rejected_with_the_reason(tmp_path):
    path = _list(tmp_path, [{"Test Number": "T9", "RND_ADJ_FE": "25.0", "Analytically Derived FE?": "Yes"}])
    fl = epa.build_fleet(epa.read_test_cars(path), **epa.MEASURED_VALUES)
    assert fl.vehicles == []
    assert "analytically derived" in fl.rejected["reason"].iloc[0]
    assert epa.build_fleet(epa.read_test_cars(path)).vehicles == []  # the default: measured tests only
    assert len(epa.build_fleet(epa.read_test_cars(path), adfe="include").vehicles) == 1  # the list as it is
