"""Dashboard state classes, without Panel, a server or a browser.

Expected values come from outside the dashboard: the FASTSim 2.1.5 reference table
(tests/data/reference, see its SOURCE.txt), the FASTSim vehicle database names, the
workbook's documented rules, unit definitions and hand calculations.
"""

from __future__ import annotations

import csv
import hashlib
import io
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import openpyxl
import pytest

from fastsim_panel.dashboard import state as st
from fastsim_panel.errors import InputError
from fastsim_panel.units import MPS_PER_MPH
from fastsim_panel.vehicle import Powertrain

DATA = Path(__file__).parent / "data"
COROLLA = "2016 TOYOTA Corolla 4cyl 2WD"


def _reference(vehicle: str, cycle: str) -> dict:
    with open(DATA / "reference" / "fastsim_2_1_5_cycles.csv", newline="") as fh:
        for row in csv.DictReader(fh):
            if row["vehicle_name"] == vehicle and row["cycle"] == cycle:
                return row
    raise LookupError(vehicle)


def _bundled_names() -> list[str]:
    """Vehicle names of the bundled workbook, read by the workbook reader itself."""
    from fastsim_panel.workbook import load_workbook

    return list(load_workbook().vehicles)


@pytest.fixture(scope="module")
def app():
    return st.DashboardState()


@pytest.fixture
def store():
    s = st.VehicleStore()
    s.load()
    return s


def test_state_module_does_not_import_panel_or_bokeh():
    code = ("import sys, fastsim_panel, fastsim_panel.dashboard.state as s; s.DashboardState(); "
            "print('panel' in sys.modules, 'bokeh' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False", "False"]


def test_bundled_workbook_table_has_every_database_vehicle(store):
    with open(DATA / "reference" / "FASTSim_py_veh_db.csv", newline="", encoding="utf-8-sig") as fh:
        names = [row["Scenario name"] for row in csv.DictReader(fh)]
    frame = store.frame()
    # all 70, exact names, workbook row order; calibrated vehicles (recordings) may follow them
    shown = list(frame["Scenario name"])
    assert shown[:len(names)] == names and not set(shown[len(names):]) & set(names)
    # columns are the workbook's own (FASTSim names), with units from its table
    assert "glider_kg" in frame.columns and "mph_fc_on" in frame.columns
    titles = {c.name: st.column_title(c) for c in st.table_columns()}
    assert titles["glider_kg"] == "glider_kg [kg]" and titles["mph_fc_on"] == "mph_fc_on [mph]"


def test_frame_of_some_columns_is_a_private_copy_of_the_shared_table(store):
    """Sessions edit their table in place: a cut frame must not change the process-wide one."""
    full = store.frame()
    part = store.frame(["Scenario name", "glider_kg"])
    assert list(part.columns) == ["Scenario name", "glider_kg"] and len(part) == len(full)
    assert list(part["glider_kg"]) == list(full["glider_kg"])
    part.loc[0, "glider_kg"] = -123.0
    full.loc[0, "drag_coef"] = -9.0
    again = store.frame()
    assert again.loc[0, "glider_kg"] == full.loc[0, "glider_kg"] != -123.0
    assert again.loc[0, "drag_coef"] != -9.0


@pytest.mark.parametrize("column, value, reason", [
    ("glider_kg", -5, "must be >= 0"),
    ("glider_kg", "heavy", "must be a number"),
    ("veh_pt_type", "Steam", "must be one of Conv, HEV, PHEV, BEV"),
    ("min_soc", 0.95, "must be less than max_soc"),
    ("fc_eff_map", "[0.1, 0.2]", "lengths must match"),
])
def test_invalid_edits_are_refused_with_the_workbook_rule(store, column, value, reason):
    before = store.vehicles[COROLLA]
    msg = store.set_cell(COROLLA, column, value)
    assert msg is not None and reason in msg
    assert store.vehicles[COROLLA] is before  # unchanged


def test_valid_edits_convert_units_like_the_workbook(store):
    assert store.set_cell(COROLLA, "glider_kg", 1545.5) is None
    assert store.vehicles[COROLLA].glider_mass_kg == 1545.5
    # mph_fc_on is in mph in the workbook, m/s in the model: 60 mph = 60 x 0.44704 m/s (exact)
    assert store.set_cell(COROLLA, "mph_fc_on", 60) is None
    assert store.vehicles[COROLLA].fc_on_speed_mps == pytest.approx(60 * 0.44704, rel=1e-12)
    assert store.set_cell(COROLLA, "stop_start", True) is None
    assert store.vehicles[COROLLA].stop_start is True


def test_rename_keeps_order_and_refuses_duplicates(store):
    names = store.names()
    assert store.set_cell(COROLLA, "Scenario name", names[1]) is not None  # already used
    assert store.set_cell(COROLLA, "Scenario name", "My Corolla") is None
    assert store.names()[0] == "My Corolla" and store.names()[1:] == names[1:]


def test_add_duplicate_remove(store):
    n = len(store.vehicles)
    copy = store.duplicate(COROLLA)
    assert store.vehicles[copy].replace(name=COROLLA) == store.vehicles[COROLLA]
    new = store.add(Powertrain.BEV)
    assert store.vehicles[new].powertrain is Powertrain.BEV
    assert store.vehicles[new].validation.comb_kwh_per_mi is None  # not the template's label
    store.remove(copy)
    assert len(store.vehicles) == n + 1 and copy not in store.vehicles


def test_download_is_a_readable_workbook_and_the_source_is_untouched(store):
    from fastsim_panel.workbook import bundled_workbook_path, load_workbook

    src = bundled_workbook_path()
    digest = hashlib.sha256(src.read_bytes()).hexdigest()
    store.set_cell(COROLLA, "glider_kg", 1111.0)
    data = store.workbook_bytes()
    assert hashlib.sha256(src.read_bytes()).hexdigest() == digest
    tmp = Path(__file__).parent / "_dashboard_tmp.xlsx"
    try:
        tmp.write_bytes(data)
        wb = load_workbook(tmp)
    finally:
        tmp.unlink(missing_ok=True)
    assert wb.vehicles[COROLLA].glider_mass_kg == 1111.0
    assert list(wb.vehicles) == store.names()


def test_upload_errors_name_the_users_file(store):
    with pytest.raises(InputError) as err:
        store.load_bytes(b"hello", "notes.txt")
    assert "notes.txt" in str(err.value)
    with pytest.raises(InputError) as err:
        store.load_bytes(b"PK\x03\x04 not really a zip", "broken.xlsx")
    assert "broken.xlsx" in str(err.value) and "fastsim_panel_upload_" not in str(err.value)
    assert list(store.vehicles) == _bundled_names()  # the loaded vehicles are kept


def test_missing_workbook_is_a_message_not_a_crash(tmp_path):
    app = st.DashboardState(tmp_path / "nope.xlsx")
    assert app.load_error and "nope.xlsx" in app.load_error
    assert app.store.vehicles == {}


def test_conditions_only_carry_what_differs_from_base_fastsim():
    s = st.RunSettings()
    assert s.conditions() == {}
    s.param.update(thermal=True, hot_start=False, init_temp_c=-7.0, ambient_temp_c=-7.0, headwind_mps=5.0)
    assert s.conditions() == {"thermal": True, "init_temp_c": -7.0, "ambient_temp_c": -7.0, "headwind_mps": 5.0}
    s.hot_start = True
    assert "init_temp_c" not in s.conditions()


def test_run_matches_fastsim_reference_and_reports_progress(app):
    runs = app.runs
    runs.settings.param.update(vehicles=[COROLLA], cycles=["udds", "hwfet"], with_label=False)
    steps = list(runs.steps())
    assert steps == [(1, 2), (2, 2)]
    frame = runs.summary_frame()
    assert list(frame["cycle"]) == ["udds", "hwfet"]
    for _, row in frame.iterrows():
        ref = _reference(COROLLA, row["cycle"])
        # FASTSim 2.1.5 itself; 0.5 % is the engine's accuracy target (units differ by 0.02 %)
        assert row["mpgge"] == pytest.approx(float(ref["mpgge"]), rel=5e-3)
        assert row["dist_mi"] == pytest.approx(float(ref["dist_mi"]), rel=5e-3)
    assert np.isnan(frame["kwh_per_mi"]).all()  # a conventional car has no electricity use


def test_uploaded_cycle_is_offered_and_driven(app, tmp_path):
    # ramp 0 -> 30 mph in 30 s, hold 90 s: sum(v * dt) = (1 + ... + 30) + 90 x 30 = 3165 mph s
    speeds = list(range(0, 31)) + [30] * 90
    text = "time_s,speed_mph\n" + "\n".join(f"{t},{v}" for t, v in enumerate(speeds))
    name = app.runs.add_cycle_bytes(text.encode(), "ramp.csv")
    assert name in app.runs.settings.param.cycles.objects and name in app.runs.settings.cycles
    assert name in app.runs.cycle_names  # offered on the Thermal page too
    app.runs.settings.param.update(vehicles=[COROLLA], cycles=[name], with_label=False)
    [res] = app.runs.run()
    assert res.summary["dist_mi"] == pytest.approx(3165 / 3600, rel=1e-6)  # trace is met (gentle ramp)
    assert np.max(res.cyc_speed_mps) == pytest.approx(30 * MPS_PER_MPH, rel=1e-12)


def test_bad_cycle_upload_names_the_file(app):
    with pytest.raises(InputError) as err:
        app.runs.add_cycle_bytes(b"time_s,speed_mph\n0,0\n1,-3\n2,5\n", "bad_cycle.csv")
    assert "bad_cycle.csv" in str(err.value)
    with pytest.raises(InputError):
        app.runs.add_cycle_bytes(b"x", "cycle.xlsx")


def test_label_rows_and_export_workbook(app):
    runs = app.runs
    runs.settings.param.update(vehicles=[COROLLA], cycles=["udds"], with_label=True)
    runs.run()
    [lab] = runs.label_rows
    ref = _reference(COROLLA, "udds")
    assert lab["vehicle"] == COROLLA
    # adjusted city < unadjusted UDDS (EPA 2-cycle adjustment always lowers fuel economy)
    assert 0 < lab["adj_udds_mpgge"] < float(ref["mpgge"])
    # published 0-60 of a 2016 Corolla 1.8 L is about 9-10 s (Car and Driver: 9.4 s); 25 % band
    assert 7.0 < lab["accel_0_60_s"] < 12.5
    data = runs.export_bytes()
    wb = openpyxl.load_workbook(io.BytesIO(data))
    assert "Summary" in wb.sheetnames
    assert any(ws._charts for ws in wb.worksheets)  # native Excel charts


def test_within_share_by_hand():
    model = np.array([1.0, 1.04, 1.09, 1.2, np.nan])
    label = np.array([1.0, 1.0, 1.0, 1.0, 1.0])
    assert st.within_share(model, label, 0.05) == pytest.approx(2 / 4)
    assert st.within_share(model, label, 0.10) == pytest.approx(3 / 4)
    assert np.isnan(st.within_share(np.array([np.nan]), np.array([1.0]), 0.05))


def test_validation_frame_one_row_per_vehicle(tmp_path):
    app = st.DashboardState()
    keep = list(app.store.vehicles)[:3]
    for name in list(app.store.vehicles):
        if name not in keep:
            app.store.remove(name)
    frame = app.validation.run()
    assert list(frame["vehicle"]) == keep
    for metric, (_, target, _) in st.VALIDATION_METRICS.items():
        # a vehicle's published value is in the plot of its sticker's unit: kWh/mi for a BEV only
        published = [getattr(app.store.vehicles[n].validation, target)
                     if (metric == "comb_kwh_per_mi") == (app.store.vehicles[n].powertrain is Powertrain.BEV)
                     or metric == "accel_0_60_s" else None for n in keep]
        assert [None if np.isnan(x) else x for x in frame[f"label_{metric}"]] == published
    sh = app.validation.shares("comb_mpgge")
    assert sh["n"] == int(np.isfinite(frame["label_comb_mpgge"]).sum())


def test_validation_counts_what_the_validate_command_counts(tmp_path, capsys):
    """Same comparison as `fastsim-panel validate`: one fuel-economy quantity per vehicle, EPA
    coefficients by model year, a PHEV's gasoline-only value."""
    from fastsim_panel.cli import main

    names = ["2016 TOYOTA Corolla 4cyl 2WD", "2016 Leaf 24 kWh", "2016 CHEVROLET Volt"]
    app = st.DashboardState()
    for name in list(app.store.vehicles):
        if name not in names:
            app.store.remove(name)
    frame = app.validation.run().set_index("vehicle").loc[names].reset_index()
    # published stickers (FASTSim vehicle database): Corolla 31 mpg, Leaf 0.296 kWh/mi, Volt 42 mpg gasoline
    assert frame["epa_fe"].tolist() == pytest.approx([31.0, 0.296, 42.0])
    assert frame["metric"].tolist() == ["comb_mpgge", "comb_kwh_per_mi", "cs_comb_mpgge"]
    fe = app.validation.shares("fe")
    assert fe["n"] == 3
    assert app.validation.shares("comb_mpgge")["n"] + app.validation.shares("comb_kwh_per_mi")["n"] == 3
    out = tmp_path / "validation.csv"
    assert main(["validate", "--vehicles", ",".join(names), "-q", "--out", str(out)]) == 0
    import pandas as pd

    cli = pd.read_csv(out).set_index("vehicle_name").loc[names].reset_index()
    # same numbers (CSV round trip: 15+ significant digits)
    assert frame["model_fe"].tolist() == pytest.approx(cli["model_fe"].tolist(), rel=1e-12)
    assert "fuel economy: 3 vehicles" in capsys.readouterr().out
    errors = np.abs(cli["fe_err_pct"].to_numpy())
    assert fe["within_5"] == pytest.approx(np.mean(errors <= 5)) and fe["within_10"] == pytest.approx(np.mean(errors <= 10))


def test_thermal_cold_start_uses_more_fuel(app):
    th = app.thermal
    th.param.update(vehicle=COROLLA, cycle="udds", ambient_temp_c=-7.0)
    th.run()
    chans = st.thermal_channels(th.cold)
    assert "engine_temp_c" in chans
    # cold soak: the engine starts at ambient and warms up; hot start begins warm
    assert chans["engine_temp_c"][0] == pytest.approx(-7.0, abs=0.5)  # one step of warm-up at most
    assert st.thermal_channels(th.hot)["engine_temp_c"][0] > 60.0
    # a cold start costs fuel on the UDDS (report section 5: cold-start penalty)
    assert th.cold.summary["fuel_kwh"] > th.hot.summary["fuel_kwh"]


def test_findings_frame_formats_parameters():
    from fastsim_panel.diagnosis import Finding

    f = Finding(effect="hvac_load", explanation="constant extra load", parameters={"aux_kw": 1.23456, "grade": [0, 1]},
                rmse_kw=1.0, energy_error_pct=2.0, heldout_gain_pct=30.0)
    frame = st.findings_frame(type("R", (), {"findings": [f]})())
    assert frame.loc[0, "effect"] == "hvac_load"
    assert frame.loc[0, "parameters"] == "aux_kw=1.235"  # arrays (per-second grade) left out


def test_validation_filter_by_powertrain():
    app = st.DashboardState()
    keep = [n for n, v in app.store.vehicles.items() if v.powertrain is Powertrain.CONV][:2]
    keep += [n for n, v in app.store.vehicles.items() if v.powertrain is Powertrain.BEV][:2]
    for name in list(app.store.vehicles):
        if name not in keep:
            app.store.remove(name)
    app.validation.run()
    app.validation.powertrains = ["BEV"]
    shown = app.validation.shown()
    assert set(shown["powertrain"]) == {"BEV"} and len(shown) == 2
    # the share counts only the shown (BEV) vehicles that have a published kWh/mi
    assert app.validation.shares("comb_kwh_per_mi")["n"] == int(np.isfinite(shown["label_comb_kwh_per_mi"]).sum())


def test_uploaded_workbook_is_used_and_its_other_sheets_kept_on_download(tmp_path):
    from fastsim_panel.workbook import bundled_workbook_path

    wb = openpyxl.load_workbook(bundled_workbook_path())
    notes = wb.create_sheet("My notes")
    notes["A1"], notes["B2"] = "fleet study", "=1+1"
    path = tmp_path / "mine.xlsx"
    wb.save(path)
    store = st.VehicleStore()
    store.load_bytes(path.read_bytes(), "mine.xlsx")
    assert store.source == "mine.xlsx" and list(store.vehicles) == _bundled_names()
    assert store.set_cell(COROLLA, "glider_kg", 1200.0) is None
    out = openpyxl.load_workbook(io.BytesIO(store.workbook_bytes()))
    assert "My notes" in out.sheetnames
    assert out["My notes"]["A1"].value == "fleet study" and out["My notes"]["B2"].value == "=1+1"


def test_an_uploaded_workbook_copy_is_removed_when_replaced_and_when_the_session_ends(tmp_path):
    from fastsim_panel.workbook import bundled_workbook_path

    src = tmp_path / "mine.xlsx"
    shutil.copyfile(bundled_workbook_path(), src)
    store = st.VehicleStore()
    store.load_bytes(src.read_bytes(), "mine.xlsx")
    first = store._upload_copy
    assert first is not None and first.exists() and first != src
    store.load_bytes(src.read_bytes(), "again.xlsx")  # a second upload replaces the first copy
    second = store._upload_copy
    assert second.exists() and not first.exists()
    store.close()  # what the served session's on_session_destroyed calls
    assert not second.exists() and store._upload_copy is None
    assert src.exists()  # the user's own file is never touched
    assert store.workbook_bytes()  # saving still works: from the bundled template


def test_one_unsimulatable_vehicle_does_not_stop_the_fleet_validation():
    app = st.DashboardState()
    a, b = list(app.store.vehicles)[:2]
    # bypass the workbook rules on purpose: a conventional car without an engine
    app.store.vehicles = {a: app.store.vehicles[a].replace(fc_max_power_kw=0.0), b: app.store.vehicles[b]}
    frame = app.validation.run()
    assert list(frame["vehicle"]) == [a, b]
    assert a in app.validation.failures and "fc_max_power_kw" in app.validation.failures[a]
    assert np.isnan(frame.loc[0, "model_comb_mpgge"]) and np.isfinite(frame.loc[1, "model_comb_mpgge"])


def test_metric_units_by_hand():
    import pandas as pd

    frame = pd.DataFrame({"vehicle": ["a", "b"], "mpgge": [30.0, float("nan")], "kwh_per_mi": [float("nan"), 0.25],
                          "dist_mi": [7.45, 10.0], "range_mi": [float("nan"), 200.0]})
    m = st.to_metric(frame)
    assert list(m.columns) == ["vehicle", "l_per_100km", "kwh_per_100km", "dist_km", "range_km"]
    # 100 x 3.785411784 L / (1.609344 km x 30) = 7.8405 L/100 km
    assert m.loc[0, "l_per_100km"] == pytest.approx(7.84049, rel=1e-5)
    assert m.loc[1, "kwh_per_100km"] == pytest.approx(0.25 * 100 / 1.609344, rel=1e-12)
    assert m.loc[0, "dist_km"] == pytest.approx(7.45 * 1.609344, rel=1e-12)
    assert np.isnan(m.loc[1, "l_per_100km"]) and np.isnan(m.loc[0, "range_km"])


def test_uploaded_workbook_thermal_sheet_takes_effect_for_runs(tmp_path):
    """An edited Thermal-sheet set (car_si with twice the engine's thermal mass) is the set the
    dashboard's vehicles run with, as ``fastsim-panel run`` does (thermal/workbook_sets.py rules:
    a redefined bundled set is registered as ``car_si@<digest>``); the bundled set is untouched."""
    from fastsim_panel.thermal import get_param_set
    from fastsim_panel.thermal import params as thermal_params
    from fastsim_panel.workbook import bundled_workbook_path

    saved = dict(thermal_params._REGISTERED)
    try:
        base = get_param_set("car_si")
        book = openpyxl.load_workbook(bundled_workbook_path())
        ws = book["Thermal"]
        head = {c.value: c.column for c in ws[1]}
        row = next(r for r in range(2, ws.max_row + 1) if ws.cell(r, head["name"]).value == "car_si")
        ws.cell(row, head["fc_thermal_mass_kj_per_k"], 2 * base.fc_thermal_mass_kj_per_k)
        path = tmp_path / "thermal_edit.xlsx"
        book.save(path)
        store = st.VehicleStore()
        store.load_bytes(path.read_bytes(), "thermal_edit.xlsx")
        fusion = store.vehicles["2012 Ford Fusion"]
        assert fusion.thermal_param_set is not None and fusion.thermal_param_set.startswith("car_si@")
        assert get_param_set(fusion.thermal_param_set).fc_thermal_mass_kj_per_k == pytest.approx(
            2 * base.fc_thermal_mass_kj_per_k, rel=1e-12)  # float written to and read from the cell
        assert get_param_set("car_si") == base
        # the bundled workbook's sheet equals the bundled sets: nothing changes
        store.load()
        assert store.vehicles["2012 Ford Fusion"].thermal_param_set is None
    finally:
        thermal_params._REGISTERED.clear()
        thermal_params._REGISTERED.update(saved)
