"""What a vehicle engineer checks on the dashboard (issue #25), in the served app.

Run (all vehicles, a trace miss warned, a plug-in's charge-depleting run marked CD), Traces
(choose the runs drawn, a visible target, the drawn traces as CSV), Export (nothing to export
before a run; a results workbook after), Thermal (only the vehicle's components, a warm hot
start, the penalty in %) and the Validation page's labels.  The autouse fixture of conftest
fails each test on any traceback or error line in the server's log.
"""

from __future__ import annotations

import csv
import html
import io
import os
import re
import shutil
from pathlib import Path

import pytest
from dash_browser import (
    get_model,
    goto_tab,
    model_data_js,
    open_app,
    renderer_of,
    screenshot,
    set_model,
    table_column,
)

REPO = Path(__file__).resolve().parents[2]
REFERENCE_DB = REPO / "tests" / "data" / "reference" / "FASTSim_py_veh_db.csv"
US06 = REPO / "fastsim_panel" / "data" / "cycles" / "us06.csv"  # the bundled cycle file the app reads
DOC_IMAGES = REPO / "docs" / "img"
MPS_PER_MPH = 0.44704  # exact: 1 mi = 1609.344 m, 1 h = 3600 s

BEV, CONV, PHEV = "2017 CHEVROLET Bolt", "2016 TOYOTA Camry 4cyl 2WD", "2016 CHEVROLET Volt"


def _powertrains() -> dict[str, str]:
    """Vehicle name -> FASTSim ``veh_pt_type`` of the database vehicles."""
    with open(REFERENCE_DB, newline="", encoding="utf-8-sig") as fh:
        return {row["Scenario name"]: row["veh_pt_type"] for row in csv.DictReader(fh)}


def _plain(html_text: str) -> str:
    """The text of a Markdown pane's HTML (Panel sends it escaped): tags dropped, one line per paragraph."""
    text = html.unescape(html.unescape(html_text or ""))
    return re.sub(r"<[^>]+>", "", text.replace("</p>", "\n"))


def _doc_image(page, name: str, height: int) -> None:
    """Save the top ``height`` px of the page as docs/img/``name`` when asked
    (``FASTSIM_PANEL_DOC_IMAGES=1``): the images of docs/guide/dashboard.rst."""
    if os.environ.get("FASTSIM_PANEL_DOC_IMAGES") == "1":
        page.screenshot(path=str(DOC_IMAGES / name), full_page=True,
                        clip={"x": 0, "y": 0, "width": 1400, "height": height})


def _run(page, vehicles: list[str] | None, cycles: list[str], with_label: bool) -> None:
    """Choose vehicles (``None``: the All vehicles button) and cycles, press Run, wait for the table."""
    goto_tab(page, "Run")
    if vehicles is None:
        page.locator(".run-all-vehicles button").click()
        page.wait_for_function("() => { const m = Array.from(Bokeh.documents[0]._all_models.values()).find("
                               "x => x.css_classes && x.css_classes.includes('run-vehicles'));"
                               " return m.value.length > 60 && m.value.length === m.options.length; }",
                               timeout=30_000)
    else:
        set_model(page, "run-vehicles", "value", vehicles)
    set_model(page, "run-cycles", "value", cycles)
    set_model(page, "run-with-label", "active", with_label)
    page.wait_for_timeout(500)
    expected = len(get_model(page, "run-vehicles", "value")) * len(cycles)
    page.locator(".run-btn button").click()
    page.locator(".run-status").filter(has_text=f"Done: {expected} run(s)").first.wait_for(timeout=240_000)


def test_run_all_vehicles_traces_choice_csv_and_export(page, app_url, console, tmp_path):
    open_app(page, app_url)
    goto_tab(page, "Export")
    # nothing to export yet: both buttons disabled (clicking one used to log a ValueError)
    assert page.locator(".export-download button").is_disabled()
    assert page.locator(".csv-download button").is_disabled()

    _run(page, None, ["us06", "accel"], with_label=False)
    names = get_model(page, "run-vehicles", "value")
    pts = _powertrains()
    assert set(pts) <= set(names)  # every database vehicle ran
    n_runs = 2 * len(names)
    # the accel cycle asks for 0-90 mph at once: no vehicle follows it (FASTSim's 1 m/s tolerance)
    warning = page.locator(".app-message").filter(has_text="could not follow the cycle's speed trace").first
    warning.wait_for(timeout=30_000)
    assert "above 1 m/s" in _plain(get_model(page, "app-message", "text"))
    page.locator(".page-run").filter(has_text="miss their trace").first.wait_for(timeout=30_000)
    # a plug-in on US06 from a full battery is charge-depleting: the table says CD
    vehicles = table_column(page, "summary-table", "vehicle")
    cycles = table_column(page, "summary-table", "cycle")
    modes = table_column(page, "summary-table", "charge_mode")
    row = {(v, c): m for v, c, m in zip(vehicles, cycles, modes, strict=True)}
    assert len(row) == n_runs
    assert row[(PHEV, "us06")] == "CD"
    assert {m for (v, _), m in row.items() if pts.get(v) != "PHEV"} <= {""}

    # Traces: the first choice has every powertrain (the BEVs used to be left out)
    goto_tab(page, "Traces")
    page.locator(".traces-caption").filter(has_text=f"8 of {n_runs} run(s)").first.wait_for(timeout=60_000)
    drawn = [page.evaluate(model_data_js(f"trace_{i}", "run")) for i in range(8)]
    kinds = {pts.get(d[0].split(" | ")[0]) for d in drawn if d}
    assert {"Conv", "HEV", "PHEV", "BEV"} <= kinds
    # choose two runs: exactly those are drawn
    chosen = [f"{BEV} | us06", f"{CONV} | us06"]
    set_model(page, "traces-runs", "value", chosen)
    page.locator(".traces-caption").filter(has_text=f"2 of {n_runs} run(s)").first.wait_for(timeout=30_000)
    drawn = {page.evaluate(model_data_js(f"trace_{i}", "run"))[0] for i in range(2)}
    assert drawn == set(chosen)  # in run (workbook) order
    assert page.evaluate(model_data_js("trace_2", "run")) == []
    # the target speed: a dark dashed line drawn for each run shown
    target = renderer_of(page, "trace_0", "cyc_speed_mph")
    assert target["visible"] and target["color"] == "#212121" and target["width"] >= 1.5
    assert target["dash"] not in (None, "solid", [])
    screenshot(page, "traces_chosen")
    _doc_image(page, "dashboard_traces.png", 1450)
    with page.expect_download(timeout=60_000) as dl:
        page.locator(".traces-download button").click()
    rows = list(csv.DictReader(io.StringIO(Path(dl.value.path()).read_text())))
    assert {r["run"] for r in rows} == set(chosen)
    with open(US06, newline="") as fh:
        target_mps = [float(r["cycMps"]) for r in csv.DictReader(fh)]
    bolt = [r for r in rows if r["run"] == chosen[0]]
    assert len(bolt) == len(target_mps)
    # the CSV's target speed is the cycle file's, in mph (float text round trip)
    assert all(abs(float(r["cyc_speed_mph"]) * MPS_PER_MPH - t) < 1e-9 for r, t in zip(bolt, target_mps, strict=True))

    # a smaller run with label values, then the results workbook
    _run(page, [CONV, BEV, PHEV], ["udds", "us06"], with_label=True)
    goto_tab(page, "Export")
    assert page.locator(".export-download button").is_enabled()
    with page.expect_download(timeout=120_000) as dl:
        page.locator(".export-download button").click()
    xlsx = tmp_path / "results.xlsx"
    shutil.copyfile(dl.value.path(), xlsx)
    import openpyxl

    wb = openpyxl.load_workbook(xlsx)
    assert {"Summary", "Label", "About"} <= set(wb.sheetnames)
    summary = wb["Summary"]
    head = [c.value for c in summary[1]]
    mpg = summary.cell(3, head.index("mpgge") + 1)
    assert mpg.number_format == "0.0"  # a formatted number, not 9 significant digits
    assert wb["Summary"].page_setup.orientation == "landscape"
    assert console.errors == [], "\n".join(console.errors)


def test_thermal_shows_the_vehicles_components_and_a_warm_hot_start(page, app_url, console, tmp_path):
    open_app(page, app_url)
    # an error first (a cycle with a negative speed): its banner must go with the next success
    bad = tmp_path / "bad_cycle.csv"
    bad.write_text("time_s,speed_mph\n0,0\n1,-4\n2,3\n")
    goto_tab(page, "Run")
    page.locator(".cycle-upload input[type=file]").set_input_files(str(bad))
    msg = page.locator(".app-message")
    msg.filter(has_text="bad_cycle.csv").first.wait_for(timeout=30_000)

    goto_tab(page, "Thermal")
    for vehicle, has_engine, shot_name in ((BEV, False, "dashboard_thermal_bev.png"),
                                           (CONV, True, "dashboard_thermal_conv.png")):
        page.locator(".thermal-vehicle select").select_option(vehicle)
        page.wait_for_timeout(500)
        page.locator(".thermal-btn button").click()
        page.locator(".thermal-summary").filter(has_text=vehicle).first.wait_for(timeout=120_000)
        page.wait_for_function("() => Bokeh.documents[0].get_model_by_name('thermal_hot').data.time_s.length > 0",
                               timeout=60_000)
        stale = msg.filter(has_text="bad_cycle.csv")
        assert stale.count() == 0 or not stale.first.is_visible()  # the earlier error banner is down
        for field in ("engine_temp_c", "oil_temp_c"):
            assert renderer_of(page, "thermal_cold", field)["visible"] is has_engine, field
        for field in ("battery_temp_c", "motor_temp_c"):
            assert renderer_of(page, "thermal_hot", field)["visible"] is (not has_engine), field
        assert renderer_of(page, "thermal_cold", "cabin_temp_c")["visible"]
        catalyst = page.evaluate("() => Array.from(Bokeh.documents[0]._all_models.values()).find(m => m.title"
                                 " && m.title.text === 'Catalyst temperature').visible")
        assert catalyst is has_engine
        text = _plain(get_model(page, "thermal-summary", "text"))
        assert "Cold-start penalty" in text and "%" in text
        penalty = text.split("Cold-start penalty")[1].split("\n")[0]
        if has_engine:
            assert re.search(r"fuel \+\d+\.\d %", penalty) and "electricity" not in penalty
            cold = page.evaluate(model_data_js("thermal_cold", "engine_temp_c"))
            hot = page.evaluate(model_data_js("thermal_hot", "engine_temp_c"))
            assert cold[0] == pytest.approx(-7.0, abs=0.5) and hot[0] > 60.0
        else:
            assert re.search(r"electricity \+\d+\.\d %", penalty) and "fuel" not in penalty
            cold = page.evaluate(model_data_js("thermal_cold", "battery_temp_c"))
            hot = page.evaluate(model_data_js("thermal_hot", "battery_temp_c"))
            # cold: soaked at the -7 degC ambient; hot: warm (the 22 degC cabin set-point)
            assert cold[0] == pytest.approx(-7.0, abs=0.5) and hot[0] == pytest.approx(22.0, abs=0.5)
        screenshot(page, shot_name.removesuffix(".png"))
        _doc_image(page, shot_name, 900)
    assert console.errors == [], "\n".join(console.errors)


def test_validation_labels_read_as_an_engineer_writes_them(page, app_url, console):
    open_app(page, app_url)
    goto_tab(page, "Validation")
    assert page.locator(".validation-btn button").inner_text().strip() == "Recompute model vs labels"
    page.locator(".validation-mode button", has_text="EPA test cars").first.click()
    fleet = page.locator(".validation-fleet")
    fleet.wait_for(state="visible", timeout=30_000)
    text = fleet.inner_text()
    assert "[]" not in text  # no empty filter buttons before a fleet is loaded
    assert page.locator(".fleet-filter-powertrains").count() == 0 or not page.locator(
        ".fleet-filter-powertrains").first.is_visible()
    procedures = get_model(page, "fleet-procedure", "labels")
    assert "FTP at 20 °F" in procedures and not any("degF" in p or "degC" in p for p in procedures)
    assert console.errors == [], "\n".join(console.errors)
