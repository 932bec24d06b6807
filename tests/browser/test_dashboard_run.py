"""Run page -> Traces data, an edit in the Vehicles table changing the result, Export download."""

from __future__ import annotations

import openpyxl
import pytest
from dash_browser import goto_tab, model_data_js, open_app, screenshot
from playwright.sync_api import expect

# Published EPA UDDS facts (40 CFR 86 App. I): 1369 s long, sampled at 1 Hz from t = 0
# (1370 samples); peak speed 56.7 mph.
UDDS_SAMPLES = 1370
UDDS_PEAK_MPH = 56.7


def _run(page, wait_js: str, arg=None) -> None:
    goto_tab(page, "Run")
    page.locator(".run-btn button").click()
    page.wait_for_function(wait_js, arg=arg, timeout=120_000)


def _first_vehicle_udds_fuel(page) -> float:
    return page.evaluate("() => { const m = Bokeh.documents[0].get_model_by_name('trace_0');"
                         " const d = m.data['fuel_cum_kwh']; return d[d.length - 1]; }")


def test_run_traces_edit_rerun_and_export(page, app_url, console, tmp_path):
    open_app(page, app_url)
    goto_tab(page, "Traces")  # pages are built when first shown
    assert page.evaluate(model_data_js("trace_0", "time_s")) == []  # nothing run yet

    # default choice: first workbook vehicle on UDDS and HWFET
    _run(page, "() => Bokeh.documents[0].get_model_by_name('trace_1').data.time_s.length > 0")
    time_s = page.evaluate(model_data_js("trace_0", "time_s"))
    target = page.evaluate(model_data_js("trace_0", "cyc_speed_mph"))
    assert len(time_s) == UDDS_SAMPLES
    # mph shown = engine's m/s / 0.44704; the published peak is given to 0.1 mph
    assert max(target) == pytest.approx(UDDS_PEAK_MPH, abs=0.06)
    page.locator(".summary-table").first.wait_for(timeout=20_000)
    screenshot(page, "run_results")
    fuel_before = _first_vehicle_udds_fuel(page)
    assert fuel_before > 0

    goto_tab(page, "Traces")
    page.locator(".page-traces .bk-Canvas, .page-traces canvas").first.wait_for(timeout=20_000)
    screenshot(page, "traces_after_run")

    # refused edit: a negative glider mass names the rule and leaves the cell as it was
    goto_tab(page, "Vehicles")
    cell = page.locator(".vehicles-table .tabulator-row").first.locator(".tabulator-cell[tabulator-field='glider_kg']")
    old_text = cell.inner_text().strip()
    cell.click()
    editor = cell.locator("input")
    editor.fill("-5")
    editor.press("Enter")
    msg = page.locator(".app-message")
    # the workbook reader's own rule text (shadow DOM: match by text, which pierces it)
    msg.filter(has_text="Edit refused").filter(has_text="must be >= 0").first.wait_for(timeout=20_000)
    expect(cell).to_have_text(old_text, timeout=10_000)
    screenshot(page, "vehicles_refused_edit")

    # accepted edit: +500 kg glider mass
    old_kg = float(old_text.replace(",", ""))
    cell.click()
    editor = cell.locator("input")
    editor.fill(str(old_kg + 500.0))
    editor.press("Enter")
    msg.filter(has_text="set to").first.wait_for(timeout=20_000)

    # the edited workbook downloads (a new file; the bundled one is not touched) and reads back
    with page.expect_download(timeout=60_000) as dl_info:
        page.locator(".wb-download button, .wb-download a").first.click()
    edited = tmp_path / dl_info.value.suggested_filename
    dl_info.value.save_as(edited)
    from fastsim_panel.workbook import load_workbook

    vehicles = load_workbook(edited).vehicles
    assert len(vehicles) == 72  # bundled: 70 FASTSim + 2 calibrated
    assert next(iter(vehicles.values())).glider_mass_kg == pytest.approx(old_kg + 500.0)

    _run(page, "(before) => { const m = Bokeh.documents[0].get_model_by_name('trace_0');"
               " const d = m.data['fuel_cum_kwh']; return Math.abs(d[d.length - 1] - before) > 1e-9; }",
         arg=fuel_before)
    fuel_after = _first_vehicle_udds_fuel(page)
    # physics: a heavier car needs more energy for inertia and rolling resistance, but less
    # than in proportion to its total mass (drag and idle fuel do not scale with mass); the
    # total mass exceeds the glider mass, so (glider + 500) / glider bounds the mass ratio.
    assert 1.0 < fuel_after / fuel_before < (old_kg + 500.0) / old_kg
    assert console.errors == [], "\n".join(console.errors)

    # Export: the results workbook of this run downloads and opens with openpyxl
    goto_tab(page, "Export")
    page.locator(".page-export").filter(has_text="result(s)").first.wait_for(timeout=10_000)
    screenshot(page, "export")
    with page.expect_download(timeout=90_000) as dl_info:
        page.locator(".export-download button, .export-download a").first.click()
    dl = dl_info.value
    assert dl.suggested_filename == "fastsim_panel_results.xlsx"
    path = tmp_path / dl.suggested_filename
    dl.save_as(path)
    wb = openpyxl.load_workbook(path)
    assert {"Summary", "Label"} <= set(wb.sheetnames)
    cells = [c.value for ws in (wb["Summary"],) for row in ws.iter_rows() for c in row]
    assert "udds" in cells and "hwfet" in cells
    # the edited vehicle's inputs are recorded: some cell holds the new glider mass
    assert any(v == pytest.approx(old_kg + 500.0) for ws in wb.worksheets for row in ws.iter_rows()
               for c in row for v in [c.value] if isinstance(v, (int, float)))
    assert sum(len(ws._charts) for ws in wb.worksheets) >= 2  # native charts (a line chart per trace sheet)
