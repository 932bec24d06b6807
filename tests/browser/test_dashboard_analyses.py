"""Validation scatter (workbook labels and EPA fleet), Thermal cold vs hot and Diagnose findings
in the served app."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest
from dash_browser import goto_tab, model_data_js, open_app, screenshot
from playwright.sync_api import expect

REFERENCE_DB = Path(__file__).resolve().parents[1] / "data" / "reference" / "FASTSim_py_veh_db.csv"
RECORDING = Path(__file__).resolve().parents[1] / "data" / "recordings" / "61811012 Test Data.txt"
EPA_SUBSET = Path(__file__).resolve().parents[1] / "data" / "epa" / "tstcar_subset.csv"


def _published(column: str, powertrains: set[str] | None = None) -> set[str]:
    """Vehicles of the FASTSim database with a published value in ``column`` (0 / empty = unknown),
    of the given ``veh_pt_type`` values (all when ``None``)."""
    with open(REFERENCE_DB, newline="", encoding="utf-8-sig") as fh:
        rows = list(csv.DictReader(fh))
    out = set()
    for row in rows:
        if powertrains is not None and row["veh_pt_type"] not in powertrains:
            continue
        text = (row.get(column) or "").strip()
        try:
            if float(text) != 0.0:
                out.add(row["Scenario name"])
        except ValueError:
            pass
    return out


def _database_names() -> set[str]:
    with open(REFERENCE_DB, newline="", encoding="utf-8-sig") as fh:
        return {row["Scenario name"] for row in csv.DictReader(fh)}


# Vehicles with a published value that the model cannot reach: FASTSim 2.1.5 itself returns its
# 1000 s "never reached" sentinel for the 0-60 of this 100 cc motorcycle (top speed ~54 mph).
NO_MODEL_VALUE = {"accel_0_60_s": {"2020 Hero Splendor+ 100cc"}}


def test_validation_scatter_has_one_point_per_vehicle(page, app_url, console):
    open_app(page, app_url)
    goto_tab(page, "Validation")
    # the first view computes and draws the points, no button press needed
    page.wait_for_function(
        "() => Bokeh.documents[0].get_model_by_name('validation_comb_mpgge')?.data.vehicle.length > 0",
        timeout=170_000)
    button = page.locator(".validation-btn button")
    button.click()  # recomputes (per-vehicle values reused): the same points
    page.wait_for_timeout(300)
    expect(button).to_be_enabled(timeout=60_000)
    # as `fastsim-panel validate`: the sticker's quantity, kWh/mi for a BEV, mpg for the others
    for metric, column, pts in (("comb_mpgge", "val_comb_mpgge", {"Conv", "HEV", "PHEV"}),
                                ("comb_kwh_per_mi", "val_comb_kwh_per_mile", {"BEV"}),
                                ("accel_0_60_s", "val0_to60_mph", None)):
        names = page.evaluate(model_data_js(f"validation_{metric}", "vehicle"))
        assert len(names) == len(set(names))  # one point per vehicle
        # the FASTSim database vehicles (calibrated vehicles of recordings may follow them in the workbook)
        assert set(names) & _database_names() == _published(column, pts) - NO_MODEL_VALUE.get(metric, set()), metric
    page.locator(".page-validation").filter(has_text="within ±10 %").first.wait_for(timeout=10_000)
    screenshot(page, "validation")
    # filter: hide the conventional vehicles; the scatter keeps only the others
    page.locator(".validation-filter button", has_text="Conv").first.click()
    page.wait_for_function("() => !Array.from(Bokeh.documents[0].get_model_by_name('validation_comb_mpgge')"
                           ".data.powertrain).includes('Conv')", timeout=30_000)
    left = page.evaluate(model_data_js("validation_comb_mpgge", "powertrain"))
    assert left and set(left) <= {"HEV", "PHEV", "BEV"}
    assert console.errors == [], "\n".join(console.errors)


def test_fleet_workbook_upload_shows_every_configuration_and_filters(page, app_url, console, tmp_path):
    from fastsim_panel import epa

    # what `fastsim-panel import-epa <subset> --out fleet.xlsx --exclude sc03 bev phev fcev` writes
    fleet = tmp_path / "fleet.xlsx"
    epa.write_fleet_workbook(epa.build_fleet(epa.read_test_cars(EPA_SUBSET), exclude=tuple(epa.FLEET_PARTS)), fleet)
    open_app(page, app_url)
    goto_tab(page, "Validation")
    page.locator(".validation-mode button", has_text="EPA test cars").first.click()
    page.locator(".fleet-upload input[type=file]").set_input_files(str(fleet))
    page.wait_for_function("() => Bokeh.documents[0].get_model_by_name('fleet_points').data.name.length > 0",
                           timeout=170_000)
    names = page.evaluate(model_data_js("fleet_points", "name"))
    # tests/data/epa/SOURCE.txt: 20 configurations with a warm FTP, 18 of them with measured tests
    # (the default import drops 2 whose tests are all analytically derived) make vehicles (one point
    # each); the 2 tested only on the 20 degF FTP have no FTP point, the plug-in hybrid is left out
    assert len(names) == len(set(names)) == 18
    drives = page.evaluate(model_data_js("fleet_points", "drive_code"))
    n_front = drives.count("F")
    assert 0 < n_front < 18
    page.locator(".page-validation").filter(has_text="of 18 tested configurations shown").first.wait_for(timeout=10_000)
    # the computed variants are offered, extended physics chosen
    group = page.evaluate("() => { const m = Array.from(Bokeh.documents[0]._all_models.values()).find("
                          "x => x.css_classes && x.css_classes.includes('fleet-physics'));"
                          " return [Array.from(m.labels), m.active]; }")
    assert group == [["base", "extended"], 1]
    screenshot(page, "validation_fleet")
    # filter: switch front-wheel drive off; only the others stay
    page.locator(".fleet-filter-drives button", has_text="F").first.click()
    page.wait_for_function("() => Bokeh.documents[0].get_model_by_name('fleet_points').data.name.length < 18",
                           timeout=30_000)
    left = page.evaluate(model_data_js("fleet_points", "drive_code"))
    assert len(left) == 18 - n_front and "F" not in left
    assert console.errors == [], "\n".join(console.errors)


def test_uploaded_recording_produces_findings(page, app_url, console):
    open_app(page, app_url)
    goto_tab(page, "Diagnose")
    # a real hot-start UDDS of a 2018 Camry (Argonne D3) against the database's 2016 Camry:
    # different model year and no calibration, so the recording does not match the model
    page.locator(".rec-upload input[type=file]").set_input_files(str(RECORDING))
    page.locator(".page-diagnose").filter(has_text="Loaded").first.wait_for(timeout=30_000)
    page.locator(".diag-vehicle select").select_option("2016 TOYOTA Camry 4cyl 2WD")
    page.wait_for_timeout(500)
    page.locator(".diagnose-btn button").click()
    page.locator(".findings-table").first.wait_for(timeout=120_000)
    rows = page.locator(".findings-table .tabulator-row").count()
    assert rows >= 1
    measured = page.evaluate(model_data_js("diagnose_trace", "measured"))
    time_s = page.evaluate(model_data_js("diagnose_trace", "time_s"))
    # the recording is one UDDS (1369 s published length) at 1 Hz, give or take key-on/off seconds
    assert len(measured) == len(time_s) and abs(len(time_s) - 1370) < 60
    screenshot(page, "diagnose")
    assert console.errors == [], "\n".join(console.errors)


def test_thermal_cold_and_hot_start_side_by_side(page, app_url, console):
    open_app(page, app_url)
    goto_tab(page, "Thermal")
    page.locator(".thermal-btn button").click()  # default: the Fusion-like first choice, UDDS, -7 degC
    page.wait_for_function("() => { const m = Bokeh.documents[0].get_model_by_name('thermal_hot');"
                           " return m && m.data.engine_temp_c && m.data.engine_temp_c.length > 0; }",
                           timeout=120_000)
    cold = page.evaluate(model_data_js("thermal_cold", "engine_temp_c"))
    hot = page.evaluate(model_data_js("thermal_hot", "engine_temp_c"))
    assert len(cold) == len(hot) == 1370  # UDDS: 1369 s at 1 Hz from t = 0
    # a cold start soaks at the ambient (-7 degC, the page default; within one step of warm-up)
    assert cold[0] == pytest.approx(-7.0, abs=0.5)
    assert hot[0] > 60.0 and cold[-1] > cold[0] + 40.0  # warm engine; the cold one warms up on the road
    assert page.evaluate(model_data_js("thermal_cold", "hvac_kw")) is not None
    screenshot(page, "thermal")
    assert console.errors == [], "\n".join(console.errors)
