"""The bundled workbook: all 70 FASTSim vehicles, values as FASTSim 2.1.5 itself parses them, layout.

Independent references: the FASTSim database CSV read with the standard ``csv`` module, and
``tests/data/workbooks/fastsim215_vehdb_parsed.json`` (the real fastsim 2.1.5 loader's output,
see SOURCE.txt there).
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import openpyxl
import pytest

from fastsim_panel.vehicle import FcType, Powertrain
from fastsim_panel.workbook import (
    bundled_workbook_path,
    sheet_content,
)

REPO_ROOT = Path(__file__).resolve().parents[1]
DB_CSV = REPO_ROOT / "fastsim_panel" / "data" / "fastsim2" / "FASTSim_py_veh_db.csv"
CALIBRATED_CSV = REPO_ROOT / "fastsim_panel" / "data" / "calibrated_vehicles.csv"
FASTSIM_PARSED = Path(__file__).parent / "data" / "workbooks" / "fastsim215_vehdb_parsed.json"
MPH_TO_MPS = 0.44704  # exact definition (NIST SP 811), written out independently of units.py

# FASTSim field -> our Vehicle field, for the scalar inputs compared one by one.
SCALARS = {
    "drag_coef": "drag_coef", "frontal_area_m2": "frontal_area_m2", "glider_kg": "glider_mass_kg",
    "veh_cg_m": "cg_height_m", "drive_axle_weight_frac": "drive_axle_weight_frac",
    "wheel_base_m": "wheel_base_m", "cargo_kg": "cargo_mass_kg", "fs_max_kw": "fs_max_power_kw",
    "fs_secs_to_peak_pwr": "fs_time_to_peak_s", "fs_kwh": "fs_energy_kwh",
    "fs_kwh_per_kg": "fs_specific_energy_kwh_per_kg", "fc_max_kw": "fc_max_power_kw",
    "fc_sec_to_peak_pwr": "fc_time_to_peak_s", "fc_base_kg": "fc_base_mass_kg",
    "fc_kw_per_kg": "fc_specific_power_kw_per_kg", "mc_max_kw": "mc_max_power_kw",
    "mc_sec_to_peak_pwr": "mc_time_to_peak_s", "mc_pe_kg_per_kw": "mc_specific_mass_kg_per_kw",
    "mc_pe_base_kg": "mc_base_mass_kg", "ess_max_kw": "ess_max_power_kw",
    "ess_max_kwh": "ess_max_energy_kwh", "ess_kg_per_kwh": "ess_specific_mass_kg_per_kwh",
    "ess_base_kg": "ess_base_mass_kg", "ess_round_trip_eff": "ess_round_trip_eff",
    "ess_life_coef_a": "ess_life_coef_a", "ess_life_coef_b": "ess_life_coef_b",
    "wheel_inertia_kg_m2": "wheel_inertia_kg_m2", "num_wheels": "num_wheels",
    "wheel_rr_coef": "wheel_rr_coef", "wheel_radius_m": "wheel_radius_m",
    "wheel_coef_of_fric": "wheel_friction_coef", "min_soc": "min_soc", "max_soc": "max_soc",
    "ess_dischg_to_fc_max_eff_perc": "ess_dischg_to_fc_max_eff_frac",
    "ess_chg_to_fc_max_eff_perc": "ess_chg_to_fc_max_eff_frac",
    "max_accel_buffer_perc_of_useable_soc": "max_accel_buffer_frac_of_usable_soc",
    "perc_high_acc_buf": "high_accel_buffer_frac", "kw_demand_fc_on": "fc_on_power_demand_kw",
    "alt_eff": "alt_eff", "chg_eff": "chg_eff", "aux_kw": "aux_power_kw", "trans_kg": "trans_mass_kg",
    "trans_eff": "trans_eff", "comp_mass_multiplier": "comp_mass_multiplier",
    "ess_to_fuel_ok_error": "ess_to_fuel_ok_error", "max_regen": "max_regen",
    "min_fc_time_on": "min_fc_time_on_s", "idle_fc_kw": "idle_fc_power_kw",
    "stop_start": "stop_start", "force_aux_on_fc": "force_aux_on_fc",
}


@pytest.fixture(scope="module")
def wb(bundled_workbook):
    return bundled_workbook


@pytest.fixture(scope="module")
def csv_rows():
    with open(DB_CSV, newline="", encoding="utf-8") as fh:
        return list(csv.DictReader(fh))


@pytest.fixture(scope="module")
def fastsim_parsed():
    return {v["scenario_name"]: v for v in json.loads(FASTSIM_PARSED.read_text())["vehicles"]}


def test_all_70_names_exact_and_in_order(wb, csv_rows):
    assert len(csv_rows) == 70
    assert list(wb.vehicles)[:70] == [r["Scenario name"] for r in csv_rows]
    # then the two vehicles calibrated on real recordings (issue: named exactly so)
    with open(CALIBRATED_CSV, newline="", encoding="utf-8") as fh:
        calibrated = [r["Scenario name"] for r in csv.DictReader(fh)]
    assert sorted(calibrated) == ["2014 BMW i3 60Ah", "2018 Toyota Camry XLE"]
    assert list(wb.vehicles)[70:] == calibrated
    assert wb.path == bundled_workbook_path()
    assert wb.sheet_name == "Vehicles"
    # rows: data starts below the group, header and units rows
    assert list(wb.rows.values()) == list(range(4, 4 + 72))


def test_scalar_inputs_match_fastsim_own_parsing(wb, fastsim_parsed):
    for name, vehicle in wb.vehicles.items():
        if name not in fastsim_parsed:  # the two calibrated vehicles are not FASTSim's
            continue
        ref = fastsim_parsed[name]
        for fs_key, field in SCALARS.items():
            ours = getattr(vehicle, field)
            # exact decimal values copied through text -> float both ways: 1e-12 relative is float noise
            assert ours == pytest.approx(ref[fs_key], rel=1e-12, abs=1e-12), (name, fs_key)
        # mph columns -> m/s; 1e-12 relative: exact factor applied once
        assert vehicle.fc_on_speed_mps == pytest.approx(ref["mph_fc_on"] * MPH_TO_MPS, rel=1e-12), name
        assert vehicle.max_accel_buffer_speed_mps == pytest.approx(
            ref["max_accel_buffer_mph"] * MPH_TO_MPS, rel=1e-12), name
        assert vehicle.powertrain is Powertrain(ref["veh_pt_type"])
        assert vehicle.fc_eff_type is FcType(ref["fc_eff_type"])
        # FASTSim writes 0.0 for "no mass override"; we keep None
        if ref["veh_override_kg"]:
            assert vehicle.mass_override_kg == pytest.approx(ref["veh_override_kg"], rel=1e-12)
        else:
            assert vehicle.mass_override_kg is None
        if vehicle.year is not None:  # FASTSim derives a missing year from the name; we leave it empty
            assert vehicle.year == ref["veh_year"]


def test_maps_given_in_the_database_are_kept_and_missing_ones_left_to_defaults(wb, csv_rows, fastsim_parsed):
    for row in csv_rows:
        name = row["Scenario name"]
        vehicle, ref = wb.vehicles[name], fastsim_parsed[name]
        for col, field in (("fc_eff_map", "fc_eff_map"), ("mc_eff_map", "mc_eff_map"),
                           ("mc_pwr_out_perc", "mc_power_out_frac")):
            if row[col].strip():
                fs_name = "mc_pwr_out_perc" if col == "mc_pwr_out_perc" else col
                assert getattr(vehicle, field) == pytest.approx(ref[fs_name], abs=1e-12), (name, col)
            else:
                assert getattr(vehicle, field) is None, (name, col)
        assert vehicle.fc_power_out_frac is None  # not a database column: FASTSim's default is used


def test_quirks_cleaned(wb, csv_rows):
    fusion = wb.vehicles["2012 Ford Fusion"]
    row = next(r for r in csv_rows if r["Scenario name"] == "2012 Ford Fusion")
    assert row["mc_pe_kg_per_kw"] == "83%"
    assert fusion.mc_specific_mass_kg_per_kw == 0.83
    assert row["veh_override_kg"] == "" and fusion.mass_override_kg is None
    assert row["stop_start"] == "FALSE" and fusion.stop_start is False
    stop_start = [r["Scenario name"] for r in csv_rows if r["stop_start"] == "TRUE"]
    assert stop_start and all(wb.vehicles[n].stop_start is True for n in stop_start)


def test_validation_targets(wb, csv_rows):
    for row in csv_rows:
        v = wb.vehicles[row["Scenario name"]].validation
        for col, attr in (("val_udds_mpgge", "udds_mpgge"), ("val_hwy_mpgge", "hwy_mpgge"),
                          ("val_comb_mpgge", "comb_mpgge"), ("val0_to60_mph", "accel_0_60_s"),
                          ("val_range_miles", "range_mi"), ("val_msrp", "msrp_usd")):
            text = row[col].strip()
            expected = None if text in ("", "0") else float(text)  # 0 = not known in FASTSim's database
            assert getattr(v, attr) == expected, (row["Scenario name"], col)
    assert wb.vehicles["2012 Ford Fusion"].validation.comb_mpgge == 25.6


@pytest.mark.slow
def test_rebuild_reproduces_committed_workbook(tmp_path):
    import subprocess
    import sys

    out = tmp_path / "rebuilt.xlsx"
    proc = subprocess.run([sys.executable, str(REPO_ROOT / "scripts" / "build_workbook.py"), "--out", str(out)],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert sheet_content(out) == sheet_content(bundled_workbook_path())
    for sheet in ("Thermal", "Read me"):
        assert sheet_content(out, sheet) == sheet_content(bundled_workbook_path(), sheet), (
            f"workbooks/vehicles.xlsx sheet {sheet!r} is out of date (e.g. thermal/param_sets.json changed): "
            "run python scripts/build_workbook.py --force")
    a = openpyxl.load_workbook(out)["Vehicles"]
    b = openpyxl.load_workbook(bundled_workbook_path())["Vehicles"]
    assert [c.comment.text for c in a[2]] == [c.comment.text for c in b[2]]
    assert [(d.sqref, d.formula1, d.formula2) for d in a.data_validations.dataValidation] == [
        (d.sqref, d.formula1, d.formula2) for d in b.data_validations.dataValidation]
    # refusing to overwrite without --force
    proc = subprocess.run([sys.executable, str(REPO_ROOT / "scripts" / "build_workbook.py"), "--out", str(out)],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 1 and "already exists" in proc.stderr


def test_layout_groups_units_comments_validation_freeze():
    ws = openpyxl.load_workbook(bundled_workbook_path())["Vehicles"]
    header = [c.value for c in ws[2]]
    with open(DB_CSV, newline="", encoding="utf-8") as fh:
        csv_header = next(csv.reader(fh))
    assert set(csv_header) <= set(header)  # every database column is a workbook column
    assert header[:2] == ["selection", "Scenario name"]
    units = dict(zip(header, (c.value for c in ws[3]), strict=True))
    assert units["glider_kg"] == "kg" and units["mph_fc_on"] == "mph" and units["fs_kwh"] == "kWh"
    groups = [c.value for c in ws[1] if c.value]
    assert groups[0] == "Vehicle" and groups[-1].startswith("Validation") and len(groups) == 9
    assert ws.freeze_panes == "C4"
    assert all(ws.cell(2, i + 1).comment is not None for i in range(len(header)))
    assert "legacy name: mphFcOn" in ws.cell(2, header.index("mph_fc_on") + 1).comment.text
    lists = {d.formula1 for d in ws.data_validations.dataValidation if d.type == "list"}
    assert {'"Conv,HEV,PHEV,BEV"', '"SI,Atkinson,Diesel,H2FC,HD_Diesel"', '"TRUE,FALSE"'} <= lists
    soc_col = openpyxl.utils.get_column_letter(header.index("min_soc") + 1)
    soc_dv = [d for d in ws.data_validations.dataValidation if f"{soc_col}4" in d.sqref]
    assert soc_dv and soc_dv[0].type == "decimal" and (soc_dv[0].formula1, soc_dv[0].formula2) == ("0", "1")


def test_vehicles_are_consistent_with_fastsim_mass(wb, fastsim_parsed):
    """Masses that FASTSim computes from the inputs must be reproducible from our inputs (sanity)."""
    for name, v in wb.vehicles.items():
        if name not in fastsim_parsed:  # the two calibrated vehicles
            continue
        ref = fastsim_parsed[name]["veh_kg"]
        if v.mass_override_kg is not None:
            assert v.mass_override_kg == pytest.approx(ref, rel=1e-12)
        else:
            assert math.isfinite(ref) and ref > v.glider_mass_kg


def test_thermal_sheet_lists_the_bundled_parameter_sets(wb):
    """The Thermal sheet reads back (via the thermal part's own row parser) as the bundled sets."""
    from fastsim_panel.thermal.params import get_param_set, list_param_sets, param_set_from_mapping

    rows = wb.table("Thermal")
    assert [r.values["name"] for r in rows] == list_param_sets()
    for r in rows:
        assert param_set_from_mapping(r.values, file=str(wb.path), sheet="Thermal", row=r.row) == \
            get_param_set(r.values["name"])
    # Table 3 of the FASTSim Validation Report is among them
    assert "fusion_2011_tuned" in [r.values["name"] for r in rows]
