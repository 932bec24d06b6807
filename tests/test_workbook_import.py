"""``fastsim-panel import``: FASTSim vehicle CSV files into a new workbook; exit codes 0 / 1 / 2."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from fastsim_panel.cli import main
from fastsim_panel.workbook import bundled_workbook_path, load_workbook, read_fastsim_csv

# FASTSim 2.1.5's vehdb folder of single-vehicle files (SOURCE.txt in tests/data/reference)
VEHDB = Path(__file__).resolve().parent / "data" / "reference" / "vehdb"

SINGLE = """,Param Name,Param Value,Param Source / Comments
Category,Scenario name,{name},
Vehicle,veh_pt_type,Conv,
,drag_coef,0.31,
,frontal_area_m2,2.2,
,glider_kg,1100,
,veh_cg_m,0.53,
,drive_axle_weight_frac,0.6,
,wheel_base_m,2.6,
,cargo_kg,136,
,veh_override_kg,,
,fs_max_kw,2000,
,fs_secs_to_peak_pwr,1,
,fs_kwh,400,
,fs_kwh_per_kg,9.89,
,fc_max_kw,{fc_kw},
,fc_eff_type,SI,
,fc_sec_to_peak_pwr,6,
,fc_base_kg,61,
,fc_kw_per_kg,2.13,
,mc_max_kw,0,
,mc_sec_to_peak_pwr,4,
,stop_start,FALSE,
,mc_pe_kg_per_kw,83%,
,mc_pe_base_kg,21.6,
ESS,ess_max_kw,0,
,ess_max_kwh,0,
,ess_kg_per_kwh,8,
,ess_base_kg,75,
,ess_round_trip_eff,0.97,
,ess_life_coef_a,110,
,ess_life_coef_b,-0.6811,
Wheels,wheel_inertia_kg_m2,0.815,
,num_wheels,4,
,wheel_rr_coef,0.008,
,wheel_radius_m,0.336,
,wheel_coef_of_fric,0.7,
,min_soc,0.4,
,max_soc,0.8,
,ess_dischg_to_fc_max_eff_perc,0,
,ess_chg_to_fc_max_eff_perc,0,
,max_accel_buffer_mph,60,
,max_accel_buffer_perc_of_useable_soc,0.2,
,perc_high_acc_buf,0,
,mph_fc_on,55,
,kw_demand_fc_on,100,
,alt_eff,1,
,chg_eff,0.86,
,aux_kw,0.7,
,force_aux_on_fc,FALSE,
,trans_kg,114,
,trans_eff,0.92,
,comp_mass_multiplier,1.4,
,ess_to_fuel_ok_error,0.005,
,max_regen,0.98,
,val_udds_mpgge,30,
,min_fc_time_on,30,
,idle_fc_kw,2,
"""


def single_file(tmp_path, name="My Test Car", fc_kw="95", filename="car.csv"):
    path = tmp_path / filename
    path.write_text(SINGLE.format(name=name, fc_kw=fc_kw))
    return path


def test_import_single_vehicle_file_appends_to_bundled(tmp_path, capsys):
    src = single_file(tmp_path)
    out = tmp_path / "new.xlsx"
    assert main(["import", str(src), "--out", str(out)]) == 0
    wb = load_workbook(out)
    assert len(wb.vehicles) == 73 and list(wb.vehicles)[-1] == "My Test Car"
    car = wb.vehicles["My Test Car"]
    assert car.fc_max_power_kw == 95 and car.mc_specific_mass_kg_per_kw == 0.83
    assert car.fc_on_speed_mps == pytest.approx(55 * 0.44704, rel=1e-12)  # exact mph definition
    assert car.validation.udds_mpgge == 30
    assert "imported 'My Test Car'" in capsys.readouterr().out


def test_bad_value_exit_1_names_row_and_column(tmp_path, capsys):
    src = single_file(tmp_path, fc_kw="-5")
    out = tmp_path / "new.xlsx"
    assert main(["import", str(src), "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert f"error: {src}, column 'fc_max_kw', row 16: must be >= 0, got -5" in err
    assert not out.exists()


def test_duplicate_name_error_or_suffix(tmp_path, capsys):
    src = single_file(tmp_path, name="2012 Ford Fusion")
    out = tmp_path / "new.xlsx"
    assert main(["import", str(src), "--out", str(out)]) == 1
    assert "already in vehicles.xlsx" in capsys.readouterr().err and not out.exists()
    assert main(["import", str(src), str(src), "--out", str(out), "--on-duplicate", "suffix"]) == 0
    names = list(load_workbook(out).vehicles)
    assert names[-2:] == ["2012 Ford Fusion (2)", "2012 Ford Fusion (3)"]


def test_never_writes_over_inputs_or_existing_files(tmp_path, capsys):
    work = tmp_path / "mine.xlsx"
    shutil.copy(bundled_workbook_path(), work)
    before = work.read_bytes()
    src = single_file(tmp_path)
    assert main(["import", str(src), "--workbook", str(work), "--out", str(work)]) == 1
    assert "must be a new file" in capsys.readouterr().err
    existing = tmp_path / "exists.xlsx"
    existing.write_bytes(b"keep me")
    assert main(["import", str(src), "--workbook", str(work), "--out", str(existing)]) == 1
    assert existing.read_bytes() == b"keep me" and work.read_bytes() == before


def test_import_database_layout_into_user_workbook(tmp_path):
    db = tmp_path / "db.csv"
    header = "selection,Scenario name,veh_pt_type"
    db.write_text(header + "\n1,Only name,Conv\n")
    out = tmp_path / "o.xlsx"
    # missing required columns: one problem each, exit 1
    proc = subprocess.run([sys.executable, "-m", "fastsim_panel", "import", str(db), "--out", str(out)],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 1, proc.stderr
    assert "required column 'drag_coef' is missing" in proc.stderr and "Traceback" not in proc.stderr


def test_bad_arguments_exit_2(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "fastsim_panel", "import", "x.csv"],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and "--out" in proc.stderr
    proc = subprocess.run([sys.executable, "-m", "fastsim_panel", "import", "x.csv", "--out", "o.xlsx",
                           "--on-duplicate", "replace"], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2


def test_missing_and_non_csv_inputs(tmp_path, capsys):
    out = tmp_path / "o.xlsx"
    assert main(["import", str(tmp_path / "nope.csv"), "--out", str(out)]) == 1
    assert "file not found" in capsys.readouterr().err
    junk = tmp_path / "junk.csv"
    junk.write_text("hello,world\n1,2\n")
    assert main(["import", str(junk), "--out", str(out)]) == 1
    assert "not a FASTSim vehicle file" in capsys.readouterr().err


def test_fastsim_vehdb_files(tmp_path, bundled_workbook):
    """FASTSim's own single-vehicle files, current and legacy camelCase names."""
    v, problems = read_fastsim_csv(VEHDB / "2012_Ford_Fusion.csv")
    assert not problems and list(v) == ["2012 Ford Fusion"]
    assert v["2012 Ford Fusion"] == bundled_workbook.vehicles["2012 Ford Fusion"]  # same as the database row
    legacy, problems = read_fastsim_csv(VEHDB / "2021_Cupra_Born.csv")  # camelCase names
    assert not problems and legacy["2021 Cupra Born"].powertrain.value == "BEV"
    # test_overrides.csv: fcPeakEffOverride 0.9 scales the given map to a 0.9 peak (FASTSim's rule)
    ov, problems = read_fastsim_csv(VEHDB / "test_overrides.csv")
    assert not problems
    [car] = ov.values()
    assert max(car.fc_eff_map) == pytest.approx(0.9, rel=1e-12)
    assert max(car.mc_eff_map) == pytest.approx(0.2, rel=1e-12)
    # fail_overrides.csv: a peak efficiency of 1.1 is impossible
    _, problems = read_fastsim_csv(VEHDB / "fail_overrides.csv")
    assert any(p.column == "fcPeakEffOverride" and "(0, 1)" in p.message for p in problems)
    # the whole directory except the intentionally broken files imports in one go
    good = [p for p in sorted(VEHDB.glob("*.csv")) if p.name not in (
        "fail_overrides.csv", "2020_Chevrolet_Colorado_2WD_Diesel.csv")]
    out = tmp_path / "all.xlsx"
    assert main(["import", *map(str, good), "--out", str(out), "--on-duplicate", "suffix"]) == 0
    assert len(load_workbook(out).vehicles) == 72 + len(good)  # bundled: 70 FASTSim + 2 calibrated
