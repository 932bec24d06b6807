"""Battery-electric vehicles, plug-in hybrids and fuel-cell vehicles of the EPA fleet.

Expected values come from the test-car rows themselves (read with the csv module or pandas,
not through the import), from the unit definitions (hydrogen 120 MJ/kg, EPA's 33.7 kWh per
gallon equivalent) and from physical direction (a charge-balanced run ends at the SOC it
started with; FASTSim's defaults use more energy than the dyno defaults).
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from fastsim_panel import epa
from fastsim_panel.cycle import load_cycle
from fastsim_panel.engine import simulate
from fastsim_panel.vehicle import FcType, Powertrain

SUBSET = Path(__file__).parent / "data" / "epa" / "tstcar_subset.csv"
PHEV_MODEL = "A7 55 TFSIe quattro"  # the subset's plug-in hybrid (tests/data/epa/SOURCE.txt)


@pytest.fixture(scope="module")
def fleet():
    # every part of the subset, the list's values as they are (no EER correction): the tests
    # compare with its rows
    return epa.build_fleet(epa.read_test_cars(SUBSET), eer_correction=False)


def _subset_rows(model: str) -> list[dict]:
    with open(SUBSET, newline="", encoding="utf-8-sig") as fh:
        return [r for r in csv.DictReader(fh) if r["Represented Test Veh Model"] == model]


@pytest.fixture(scope="module")
def fuel_cells():
    df = epa.read_test_cars()  # the bundled 2022 list: Toyota Mirai and Hyundai NEXO
    df = df[df.fuel.str.startswith("Hydrogen")]
    return epa.build_fleet(df, eer_correction=False)


def _phev(fleet):
    i = int(fleet.tests.index[fleet.tests.model == PHEV_MODEL][0])
    return fleet.vehicles[i], fleet.tests.loc[i], i


def test_phev_built_from_public_fields(fleet):
    rows = _subset_rows(PHEV_MODEL)
    veh, row, _ = _phev(fleet)
    assert row.powertrain == "PHEV" and veh.powertrain is Powertrain.PHEV
    hp = float(rows[0]["Rated Horsepower"])
    assert veh.fc_max_power_kw == pytest.approx(hp * 0.745699872, rel=1e-9)
    assert veh.mc_max_power_kw == pytest.approx(0.75 * hp * 0.745699872, rel=1e-9)
    assert veh.mass_override_kg == pytest.approx(float(rows[0]["Equivalent Test Weight (lbs.)"]) * 0.45359237)
    # stepped automated-manual gearbox (AMS): a parallel hybrid, FASTSim's SI map
    assert rows[0]["Tested Transmission Type Code"] == "AMS" and veh.fc_eff_type is FcType.SI
    # measured charge-sustaining FTP: the FTP row's RND_ADJ_FE (one test)
    ftp = [float(r["RND_ADJ_FE"]) for r in rows if r["Test Category"] == "FTP"]
    assert len(ftp) == 1 and row.meas_ftp == pytest.approx(ftp[0])
    sc03 = [float(r["RND_ADJ_FE"]) for r in rows if r["Test Category"] == "SC03"]
    assert row.meas_sc03 == pytest.approx(sc03[0])
    # its two charge-depleting rows carry no value: skipped with that reason
    cd_rows = {int(i) + 2 for i, r in enumerate(_all_subset()) if r["Represented Test Veh Model"] == PHEV_MODEL
               and r["Test Category"] == "CD"}
    assert all(r["RND_ADJ_FE"].strip() == "" for r in rows if r["Test Category"] == "CD")
    sk = fleet.skipped_tests[fleet.skipped_tests.csv_row.isin(cd_rows)]
    assert len(sk) == 2 and sk.reason.str.startswith("charge-depleting test with no value").all()


def _all_subset() -> list[dict]:
    with open(SUBSET, newline="", encoding="utf-8-sig") as fh:
        return list(csv.DictReader(fh))


def test_phev_built_by_default_and_left_out_on_request():
    assert PHEV_MODEL in set(epa.build_fleet(epa.read_test_cars(SUBSET)).tests.model)
    plain = epa.build_fleet(epa.read_test_cars(SUBSET), exclude=["phev"])
    assert PHEV_MODEL not in set(plain.tests.model)
    assert any(r.startswith("plug-in hybrid: left out") for r in plain.rejected.reason)


def test_phev_charge_depleting_value_in_kwh_per_100mi_is_a_unit_error():
    df = epa.read_test_cars(SUBSET)
    j = df.index[(df.model == PHEV_MODEL) & (df.category == "CD")][0]
    df.loc[j, "fe_mpg"] = 31.0  # a consumption [kWh/100 mi] filed as MPGe
    f = epa.build_fleet(df)
    flagged = f.skipped_tests[f.skipped_tests.csv_row == int(df.loc[j, "csv_row"])]
    assert flagged.reason.iloc[0].startswith("unit error") and "kWh/100 mi" in flagged.reason.iloc[0]


def test_charge_sustaining_run_ends_at_its_start_soc(fleet):
    veh, _, _ = _phev(fleet)
    udds = load_cycle("udds")
    cs = simulate(epa.validate.charge_sustaining_vehicle(veh), udds).summary
    # charge balance: net battery energy within 0.5 % of the 12 kWh battery
    assert abs(cs["soc_final"] - cs["soc_init"]) < 0.005
    # the same PHEV starting full runs charge-depleting on the battery: less fuel
    cd = simulate(veh, udds).summary
    assert cd["soc_final"] < cd["soc_init"] - 0.05
    assert cd["mpgge"] > cs["mpgge"] * 1.5


def test_phev_rows_in_validation(fleet):
    _, row, i = _phev(fleet)
    rows, _ = epa.validate_fleet([fleet.vehicles[i]], fleet.tests.iloc[[i]], progress=False)
    assert set(rows.powertrain) == {"PHEV"}
    # whole tests only (bags trade charge), the charge-sustaining FTP / HWFET / US06 and the SC03
    assert set(rows.procedure) == {"ftp", "hwfet", "us06", "sc03", "sc03_no_ac"} - (
        {"hwfet"} if not math.isfinite(row.meas_hwfet) else set())
    base = rows[(rows.physics == "base") & (rows.procedure == "ftp")].iloc[0]
    ftp = epa.run_ftp75(epa.validate.charge_sustaining_vehicle(fleet.vehicles[i]))
    assert base.modelled_mpgge == pytest.approx(ftp.weighted_mpgge, rel=1e-9)
    assert base.error_pct == pytest.approx(100.0 * (row.meas_ftp / ftp.weighted_mpgge - 1.0), rel=1e-9)


def test_fuel_cell_vehicles_built_and_converted(fuel_cells):
    t = fuel_cells.tests
    assert set(t.powertrain) == {"FCEV"} and len(t) == 5  # 2 NEXO + 3 Mirai configurations in the list
    df = epa.read_test_cars()
    kwh_per_kg = 120.0e6 / 3.6e6  # hydrogen lower heating value
    for veh, row in zip(fuel_cells.vehicles, t.itertuples(), strict=True):
        assert veh.powertrain is Powertrain.HEV and veh.fc_eff_type is FcType.H2FC
        src = df[df.csv_row.isin([int(x) for x in row.csv_rows.split(",")])]
        mi_per_kg = src[src.category == "FTP"].fe_mpg
        expect = len(mi_per_kg) / (1.0 / mi_per_kg).sum() * 33.7 / kwh_per_kg
        assert row.meas_ftp == pytest.approx(expect, rel=1e-9)
        if row.model.upper().startswith("MIRAI"):  # the list gives the Mirai 1 hp
            assert "implausible" in row.note and veh.fc_max_power_kw == epa.base_vehicles.FCEV_FALLBACK_KW
    plain = epa.build_fleet(df[df.fuel.str.startswith("Hydrogen")], exclude=["fcev"])
    assert len(plain.vehicles) == 0 and plain.rejected.reason.str.startswith("fuel-cell vehicle: left out").all()


def test_fuel_cell_variants(fuel_cells):
    veh = fuel_cells.vehicles[0]
    rows, fitted = epa.validate_fleet([veh], fuel_cells.tests.iloc[:1], progress=False)
    w = rows.pivot_table(index="procedure", columns="physics", values="modelled_mpgge")
    assert set(w.index) == {"ftp", "hwfet"}
    # no fuel-cell thermal model: thermal = base = FASTSim's warm run
    np.testing.assert_allclose(w["thermal"], w["base"], rtol=0)
    assert w.loc["hwfet", "base"] == pytest.approx(simulate(veh, load_cycle("hwfet")).summary["mpgge"], rel=1e-12)
    # extended: 0.3 kW dyno auxiliary load and the map scaled by the shipped multiplier
    assert fitted["fcev_fc_eff_mult"] == epa.fitted.DEFAULT_FCEV_FC_EFF_MULT
    ext = epa.validate.fcev_extended(veh)
    assert ext.aux_power_kw == 0.3
    from fastsim_panel.vehicle import fc_eff_map

    np.testing.assert_allclose(fc_eff_map(ext)[1], fc_eff_map(veh)[1] * epa.fitted.DEFAULT_FCEV_FC_EFF_MULT, rtol=1e-12)
    assert w.loc["hwfet", "extended"] == pytest.approx(simulate(ext, load_cycle("hwfet")).summary["mpgge"], rel=1e-12)
    assert w.loc["hwfet", "extended"] > w.loc["hwfet", "base"]


def test_fuel_cell_multiplier_fitted_on_the_fit_half_only(fuel_cells):
    t = fuel_cells.tests
    m = epa.validate.fit_fcev_fc_eff(fuel_cells.vehicles, t)
    fit = [i for i in range(len(t)) if t.split.iloc[i] == "fit"]
    assert fit and len(fit) < len(t)  # holdout vehicles exist and are not used
    rows, _ = epa.validate_fleet([fuel_cells.vehicles[i] for i in fit], t.iloc[fit],
                                 physics=(epa.Physics.EXTENDED,), fcev_fc_eff_mult=m, progress=False)
    # the fit zeroes the median error of the fit half's FTP and HWFET (bisection to 0.8/4096)
    assert abs(float(np.median(rows.error_pct))) < 0.1
    # changing the holdout's measurements does not change the fit
    t2 = t.copy()
    t2.loc[t2.split == "holdout", "meas_ftp"] *= 2.0
    assert epa.validate.fit_fcev_fc_eff(fuel_cells.vehicles, t2) == m


def test_cli_import_builds_every_part_by_default(tmp_path, capsys):
    from fastsim_panel.cli import main

    xlsx = tmp_path / "fleet.xlsx"
    rej = tmp_path / "rej.csv"
    assert main(["import-epa", str(SUBSET), "--out", str(xlsx), "--rejected-csv", str(rej)]) == 0
    capsys.readouterr()
    _vehicles, tests = epa.read_fleet_workbook(xlsx)
    # the subset's 20 vehicles of measured tests (SOURCE.txt) plus its plug-in hybrid and its
    # battery-electric car, with the SC03 tests; rejected: the two configurations with
    # analytically derived tests only
    assert len(tests) == 22 and tests.powertrain.tolist().count("PHEV") == 1
    assert tests.powertrain.tolist().count("BEV") == 1 and tests.meas_sc03.notna().any()
    reasons = pd.read_csv(rej).reason
    assert reasons.str.contains("analytically derived").sum() == 2 and len(reasons) == 2
    # --exclude leaves parts out; an unknown part is a usage error naming the choices
    assert main(["import-epa", str(SUBSET), "--out", str(tmp_path / "x.xlsx"), "--exclude", "phev", "sc03"]) == 0
    _vehicles, tests = epa.read_fleet_workbook(tmp_path / "x.xlsx")
    assert "PHEV" not in set(tests.powertrain) and tests.meas_sc03.isna().all() and "BEV" in set(tests.powertrain)
    capsys.readouterr()
    with pytest.raises(SystemExit) as exc:
        main(["import-epa", str(SUBSET), "--out", str(tmp_path / "y.xlsx"), "--exclude", "diesel"])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert "invalid choice: 'diesel'" in err and "fcev" in err and not (tmp_path / "y.xlsx").exists()


def test_cli_exclude_choices_are_the_fleet_parts():
    from fastsim_panel.cli.import_epa import EXCLUDE_CHOICES

    assert list(EXCLUDE_CHOICES) == list(epa.FLEET_PARTS)


def test_bev_built_from_public_fields(fleet):
    df = epa.read_test_cars(SUBSET)
    i = fleet.tests.index[fleet.tests.powertrain == "BEV"]
    assert len(i) == 1
    veh, row = fleet.vehicles[i[0]], fleet.tests.loc[i[0]]
    src = df[df.csv_row == int(row.csv_rows.split(",")[0])].iloc[0]
    assert veh.powertrain is Powertrain.BEV
    assert veh.mc_max_power_kw == pytest.approx(src.rated_hp * 0.7457, rel=1e-4)
    assert veh.mass_override_kg == pytest.approx(src.etw_lb * 0.45359237)
    assert veh.aux_power_kw == 0.3 and veh.chg_eff == 0.90
    # measured: harmonic mean of the charge-depleting UDDS rows, MPGe
    cd = df[(df.fuel == "Electricity") & (df.procedure_desc == "Charge Depleting UDDS")
            & (df.model == src.model)].fe_mpg
    assert row.meas_cd_udds == pytest.approx(len(cd) / (1.0 / cd).sum(), rel=1e-9)
    # left out on request: the configuration is rejected with the reason
    plain = epa.build_fleet(df, exclude=["bev"])
    assert "battery-electric vehicle: left out" in " | ".join(plain.rejected.reason)
    assert "BEV" not in set(plain.tests.powertrain)


def test_bev_mpge_from_the_wall(fleet):
    i = int(fleet.tests.index[fleet.tests.powertrain == "BEV"][0])
    veh = fleet.vehicles[i]
    r = simulate(veh, load_cycle("udds"))
    expect = 33.7 / (r.summary["kwh_per_mi"] / 0.90)  # EPA: 33.7 kWh per gallon equivalent
    rows, _ = epa.validate_fleet([veh], fleet.tests.iloc[[i]], physics=(epa.Physics.EXTENDED,), progress=False)
    got = rows[rows.procedure == "cd_udds"].modelled_mpgge.iloc[0]
    assert got == pytest.approx(expect, rel=2e-3)
    # FASTSim defaults (aux 0.7 kW, charger 0.86) use more energy: lower MPGe
    base, _ = epa.validate_fleet([veh], fleet.tests.iloc[[i]], physics=(epa.Physics.BASE,), progress=False)
    assert base[base.procedure == "cd_udds"].modelled_mpgge.iloc[0] < got


def test_unit_error_rows_flagged():
    # kWh/100 mi filed as MPGe (the 2022 list's Ioniq 5: UDDS 22.4, highway 27.4)
    assert epa.fleet.kwh_per_100mi_suspect(22.4) and epa.fleet.kwh_per_100mi_suspect(27.4)
    assert not epa.fleet.kwh_per_100mi_suspect(120.0) and not epa.fleet.kwh_per_100mi_suspect(math.nan)
    df = epa.read_test_cars(SUBSET)
    j = df.index[(df.fuel == "Electricity") & (df.procedure_desc == "Charge Depleting UDDS")][0]
    df.loc[j, "fe_mpg"] = 22.4
    f = epa.build_fleet(df)
    flagged = f.skipped_tests[f.skipped_tests.reason.str.startswith("unit error")]
    assert flagged.csv_row.tolist() == [int(df.loc[j, "csv_row"])]
    assert "kWh/100 mi" in flagged.reason.iloc[0]
