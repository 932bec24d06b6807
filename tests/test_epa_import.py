"""EPA test-car import: road-load fit, FTP weighting, vehicle building, errors."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from fastsim_panel import epa, units
from fastsim_panel.errors import InputError
from fastsim_panel.vehicle import FcType, Powertrain

SUBSET = Path(__file__).parent / "data" / "epa" / "tstcar_subset.csv"
#: build_fleet options that keep the list's values as they are (all tests, no EER correction):
#: the tests below compare with the CSV's own rows
AS_LISTED = {"adfe": "include", "eer_correction": False}
#: Conventional vehicles and hybrids only: the other parts are checked in
#: test_epa_electrified.py and test_epa_sc03.py
CONV_AND_HEV = ("sc03", "bev", "phev", "fcev")


@pytest.fixture(scope="module")
def fleet():
    return epa.build_fleet(epa.read_test_cars(SUBSET), exclude=CONV_AND_HEV)


@pytest.fixture(scope="module")
def listed():
    return epa.build_fleet(epa.read_test_cars(SUBSET), exclude=CONV_AND_HEV, **AS_LISTED)


def _subset_rows() -> list[dict]:
    import csv

    with open(SUBSET, newline="", encoding="utf-8-sig") as fh:
        return list(csv.DictReader(fh))


def _all_derived_test_vehicles() -> int:
    """Test vehicles of the subset whose every row is analytically derived (from the CSV)."""
    import pandas as pd

    raw = pd.read_csv(SUBSET, dtype=str, keep_default_na=False)
    flags = raw.groupby("Test Vehicle ID")["Analytically Derived FE?"].agg(lambda s: set(s.str.strip()))
    return int(sum(f == {"Yes"} for f in flags))


# ------------------------------------------------------------------ road load
def test_road_load_without_linear_term_is_exact():
    # F = A + C v^2 is exactly FASTSim's form: Crr = A / (m g), Cd = 2 C / (rho A_f).
    a_lbf, c_lbf = 30.0, 0.02
    m = 1800.0
    drag, rr = epa.road_load.road_load_to_drag_rr(a_lbf, 0.0, c_lbf, m, 2.5)
    assert rr == pytest.approx(a_lbf * units.N_PER_LBF / (m * units.GRAVITY_MPS2), rel=1e-12)
    c_si = c_lbf * units.N_PER_LBF / units.MPS_PER_MPH**2
    assert drag == pytest.approx(2 * c_si / (1.2 * 2.5), rel=1e-12)


def test_road_load_fit_matches_numerical_least_squares():
    # Independent method: numpy lstsq on a dense uniform speed grid over 0-80 mph.
    a, b, c, m, af = 38.0, 0.35, 0.021, 2000.0, 3.0
    drag, rr = epa.road_load.road_load_to_drag_rr(a, b, c, m, af)
    v_mph = np.linspace(0, 80, 20001)
    f_n = (a + b * v_mph + c * v_mph**2) * units.N_PER_LBF
    v = v_mph * units.MPS_PER_MPH
    coef, *_ = np.linalg.lstsq(np.c_[np.ones_like(v), v**2], f_n, rcond=None)
    # 2e-4 relative: the grid quadrature vs the closed-form integral.
    assert rr == pytest.approx(coef[0] / (m * units.GRAVITY_MPS2), rel=2e-4)
    assert drag == pytest.approx(2 * coef[1] / (1.2 * af), rel=2e-4)


# ------------------------------------------------------------------ FTP weighting
def test_ftp_weighting_reproduces_epa_weighted_value():
    # RND_ADJ_FE of an FTP row is EPA's own bag-weighted value (40 CFR 600.113); recompute
    # it from the three bag values and the nominal UDDS bag distances (3.591 / 3.859 mi).
    df = epa.read_test_cars()
    ftp = df[(df.category == "FTP") & (df.procedure_desc != "Cold CO")
             & (df.fuel == "Tier 2 Cert Gasoline")
             & (df[["fe_bag1_mpg", "fe_bag2_mpg", "fe_bag3_mpg"]] > 3).all(axis=1)]
    assert len(ftp) > 500
    w = np.array([epa.ftp_weighted_fe(r.fe_bag1_mpg, r.fe_bag2_mpg, r.fe_bag3_mpg, 3.5911, 3.8594)
                  for r in ftp.itertuples()])
    rel = np.abs(w / ftp.fe_mpg.to_numpy() - 1)
    # Rounding to 0.1 mpg (<= 0.2 % at 25 mpg) and driven vs nominal bag distances
    # (< 0.5 %): most rows agree within 0.5 %; a minority are analytically derived or
    # averaged values that do not come from these bags.
    assert np.median(rel) < 0.002
    assert np.mean(rel < 0.005) > 0.85


def test_weighting_is_the_cold_hot_split():
    # Equal bags -> the same value; a worse bag 1 only enters with the 0.43 weight.
    assert epa.ftp_weighted_fe(30, 30, 30, 3.59, 3.86) == pytest.approx(30)
    fc_cold = (3.59 / 20 + 3.86 / 30) / (3.59 + 3.86)
    fc_hot = (3.59 / 30 + 3.86 / 30) / (3.59 + 3.86)
    assert epa.ftp_weighted_fe(20, 30, 30, 3.59, 3.86) == pytest.approx(1 / (0.43 * fc_cold + 0.57 * fc_hot))


@pytest.mark.slow
def test_measured_cold_start_penalty_of_the_list():
    # Issue text: the measured median bag3/bag1 FE ratio is about 1.16.
    f = epa.build_fleet(epa.read_test_cars())
    t = f.tests[f.tests.powertrain == "Conv"]
    ratio = (t.meas_bag3 / t.meas_bag1).dropna()
    assert len(ratio) > 500
    assert 1.12 < ratio.median() < 1.18


# ------------------------------------------------------------------ fleet building
def test_fleet_from_subset(fleet, listed):
    # SOURCE.txt: 22 configurations make vehicles from the list as it is; the default (measured
    # tests only) rejects those whose every test is analytically derived (2, counted in the CSV)
    assert len(listed.vehicles) == 22
    n_derived = _all_derived_test_vehicles()
    assert n_derived == 2
    assert len(fleet.vehicles) == 22 - n_derived
    assert len({v.name for v in fleet.vehicles}) == 22 - n_derived
    assert fleet.rejected.reason.str.contains("analytically derived").sum() == n_derived
    assert fleet.tests.meas_cold_ftp.notna().sum() == 2  # the two "Cold CO" (20 degF) configurations
    assert (fleet.tests.powertrain == "HEV").sum() == 3
    reasons = " | ".join(fleet.rejected.reason)
    assert "battery-electric vehicle: left out" in reasons and "plug-in hybrid: left out" in reasons
    assert set(listed.skipped_tests.reason.str.startswith("test category 'SC03'")) == {True}
    # the default also skips the analytically derived tests: every "Yes" row of the CSV but the SC03 one
    # (skipped as SC03 first)
    import pandas as pd

    raw = pd.read_csv(SUBSET, dtype=str, keep_default_na=False)
    derived = raw[raw["Analytically Derived FE?"].str.strip() == "Yes"]
    skipped = fleet.skipped_tests.reason
    assert skipped.str.startswith("analytically derived").sum() == (derived["Test Category"] != "SC03").sum() == 20
    assert (skipped.str.startswith("test category 'SC03'") | skipped.str.startswith("analytically derived")).all()


def test_default_builds_every_part_of_the_list():
    # SOURCE.txt: the subset holds one battery-electric and one plug-in hybrid configuration
    # and SC03 tests (of three conventional and hybrid configurations and the plug-in hybrid);
    # the default builds them all
    full = epa.build_fleet(epa.read_test_cars(SUBSET))
    assert sorted(full.tests.powertrain.unique()) == ["BEV", "Conv", "HEV", "PHEV"]
    sc03_models = {r["Represented Test Veh Model"] for r in _subset_rows() if r["Test Category"] == "SC03"}
    assert set(full.tests.model[full.tests.meas_sc03.notna()]) == sc03_models and len(sc03_models) == 4
    assert not full.rejected.reason.str.contains("left out").any()
    assert not full.skipped_tests.reason.str.startswith("test category 'SC03'").any()
    # the conventional and hybrid vehicles are the same with or without the other parts
    conv_hev = epa.build_fleet(epa.read_test_cars(SUBSET), exclude=CONV_AND_HEV)
    same = full.tests[full.tests.powertrain.isin(["Conv", "HEV"])].reset_index(drop=True)
    assert same.name.tolist() == conv_hev.tests.name.tolist()
    assert np.array_equal(same.meas_ftp.to_numpy(float), conv_hev.tests.meas_ftp.to_numpy(float), equal_nan=True)


@pytest.mark.parametrize("exclude, message", [
    (["sc03", "diesel"], "cannot exclude 'diesel'"),
    ("bev", "a list of part names"),
])
def test_exclude_names_are_checked(exclude, message):
    with pytest.raises(ValueError, match=message):
        epa.build_fleet(epa.read_test_cars(SUBSET), exclude=exclude)


def test_exclude_is_case_insensitive():
    f = epa.build_fleet(epa.read_test_cars(SUBSET), exclude=["BEV", "Phev"])
    assert not f.tests.powertrain.isin(["BEV", "PHEV"]).any()


def test_vehicle_fields_from_public_data(fleet):
    from fastsim_panel.cycle import load_cycle

    hwfet = load_cycle("hwfet")
    df = epa.read_test_cars(SUBSET)
    for veh, row in zip(fleet.vehicles, fleet.tests.itertuples(), strict=True):
        src = df[df.csv_row == int(row.csv_rows.split(",")[0])].iloc[0]
        assert veh.mass_override_kg == pytest.approx(src.etw_lb * 0.45359237)
        if veh.powertrain is Powertrain.CONV:
            assert veh.fc_max_power_kw == pytest.approx(src.rated_hp * 0.7457, rel=1e-4)
            assert veh.fc_eff_type is (FcType.DIESEL if "Diesel" in src.fuel else FcType.SI)
        else:
            assert veh.fc_eff_type is FcType.ATKINSON and veh.mc_max_power_kw > 0
        # Road-load work over the HWFET trace: the two-term fit (no linear term, as
        # FASTSim's road load) vs the A + B v + C v^2 polynomial.  Projecting out B costs
        # up to ~4 % over the whole 2022 list (worst vehicle 4.2 %); 5 % bounds it.
        v = hwfet.speed_mps
        v_mph = v / units.MPS_PER_MPH
        f_fit = (veh.wheel_rr_coef * veh.mass_override_kg * units.GRAVITY_MPS2
                 + 0.5 * 1.2 * veh.drag_coef * veh.frontal_area_m2 * v**2)
        f_abc = (src.a_lbf + src.b_lbf_per_mph * v_mph + src.c_lbf_per_mph2 * v_mph**2) * units.N_PER_LBF
        assert np.sum(f_fit * v) == pytest.approx(np.sum(f_abc * v), rel=0.05)


def test_measured_values_are_harmonic_means(listed):
    fleet = listed
    df = epa.read_test_cars(SUBSET)
    for row in fleet.tests.itertuples():
        rows = df[df.csv_row.isin([int(x) for x in row.csv_rows.split(",")])]
        hw = rows[rows.category == "HWY"].fe_mpg
        if len(hw):
            expect = len(hw) / np.sum(1 / hw)
            if row.fuel_kind == "diesel":  # per gallon of diesel -> per gge
                expect *= 33.7 / 37.657
            assert row.meas_hwfet == pytest.approx(expect, rel=1e-3)


def test_classify_powertrain():
    assert epa.base_vehicles.classify_powertrain("CAMRY HYBRID LE", ["Tier 2 Cert Gasoline"], ["FTP"]) is Powertrain.HEV
    assert epa.base_vehicles.classify_powertrain("ES 300h", ["Tier 2 Cert Gasoline"], ["FTP"]) is Powertrain.HEV
    assert epa.base_vehicles.classify_powertrain("E-PACE MHEV", ["Tier 2 Cert Gasoline"], ["FTP"]) is Powertrain.CONV
    assert epa.base_vehicles.classify_powertrain("NX 450h+ AWD", ["Tier 2 Cert Gasoline"], ["FTP"]) is Powertrain.PHEV
    assert epa.base_vehicles.classify_powertrain("X5", ["Tier 2 Cert Gasoline"], ["CD", "FTP"]) is Powertrain.PHEV
    assert epa.base_vehicles.classify_powertrain("i4", ["Electricity"], ["CD"]) is Powertrain.BEV
    assert epa.base_vehicles.classify_powertrain("MIRAI", ["Hydrogen 5"], ["FTP"]) == "FCEV"


# ------------------------------------------------------------------ bad input
def test_missing_column_is_named(tmp_path):
    p = tmp_path / "bad.csv"
    text = SUBSET.read_text(encoding="utf-8").replace("Target Coef A (lbf)", "Coef A")
    p.write_text(text, encoding="utf-8")
    with pytest.raises(InputError) as exc:
        epa.read_test_cars(p)
    assert any(pr.column == "Target Coef A (lbf)" and pr.file == str(p) for pr in exc.value.problems)


def test_non_numeric_cell_is_named(tmp_path):
    lines = SUBSET.read_text(encoding="utf-8").splitlines()
    header = lines[0].split(",")
    i = header.index("Equivalent Test Weight (lbs.)")
    import csv
    import io

    row = next(csv.reader(io.StringIO(lines[3])))
    row[i] = "heavy"
    buf = io.StringIO()
    csv.writer(buf, lineterminator="").writerow(row)
    lines[3] = buf.getvalue()
    p = tmp_path / "bad.csv"
    p.write_text("\n".join(lines) + "\n", encoding="utf-8")
    with pytest.raises(InputError) as exc:
        epa.read_test_cars(p)
    pr = exc.value.problems[0]
    assert pr.column == "Equivalent Test Weight (lbs.)" and pr.row == 4 and "heavy" in pr.message


def test_not_a_csv(tmp_path):
    p = tmp_path / "x.csv"
    p.write_bytes(b"")
    with pytest.raises(InputError):
        epa.read_test_cars(p)
    with pytest.raises(InputError):
        epa.read_test_cars(tmp_path / "missing.csv")
