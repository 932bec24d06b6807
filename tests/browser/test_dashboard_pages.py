"""Every page of the served dashboard renders in headless chromium without console errors."""

from __future__ import annotations

from dash_browser import goto_tab, open_app, screenshot

PAGES = ["Vehicles", "Run", "Traces", "Thermal", "Validation", "Diagnose", "Export"]


def test_every_page_renders_without_console_errors(page, app_url, console):
    open_app(page, app_url)
    # Vehicles: the bundled workbook in a Tabulator, FASTSim column names with units,
    # one page of 15 rows (page_size) of the 70 vehicles
    page.locator(".vehicles-table .tabulator-col-title", has_text="glider_kg [kg]").first.wait_for(timeout=60_000)
    assert page.locator(".vehicles-table .tabulator-row").count() == 15
    headers = [t.strip() for t in page.locator(".bk-tab").all_inner_texts()]
    assert headers == PAGES
    for title in PAGES:
        goto_tab(page, title)
        # each page's root column carries a css class page-<title>
        page.locator(f".page-{title.lower()}").first.wait_for(state="visible", timeout=20_000)
        shot = screenshot(page, f"page_{title.lower()}")
        assert shot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert console.errors == [], "\n".join(console.errors)


def test_bad_uploads_are_messages_and_the_app_keeps_working(page, app_url, console, tmp_path):
    open_app(page, app_url)
    bad_wb = tmp_path / "broken.xlsx"
    bad_wb.write_bytes(b"this is not a workbook")
    page.locator(".wb-upload input[type=file]").set_input_files(str(bad_wb))
    msg = page.locator(".app-message")
    msg.filter(has_text="broken.xlsx").first.wait_for(timeout=30_000)
    assert page.locator(".vehicles-table .tabulator-row").count() == 15  # vehicles kept

    bad_cycle = tmp_path / "bad_cycle.csv"
    bad_cycle.write_text("time_s,speed_mph\n0,0\n1,-4\n2,3\n")  # negative speed
    goto_tab(page, "Run")
    page.locator(".cycle-upload input[type=file]").set_input_files(str(bad_cycle))
    msg.filter(has_text="bad_cycle.csv").first.wait_for(timeout=30_000)
    wrong_columns = tmp_path / "no_speed.csv"
    wrong_columns.write_text("seconds,velocity_furlongs\n0,0\n1,1\n")  # unknown columns
    page.locator(".cycle-upload input[type=file]").set_input_files(str(wrong_columns))
    msg.filter(has_text="no_speed.csv").first.wait_for(timeout=30_000)
    screenshot(page, "run_bad_upload")
    # still works: a run after the errors fills the traces
    page.locator(".run-btn button").click()
    goto_tab(page, "Traces")  # pages are built when first shown
    page.wait_for_function("() => Bokeh.documents[0].get_model_by_name('trace_0')?.data.time_s.length > 0",
                           timeout=120_000)
    assert console.errors == [], "\n".join(console.errors)


def test_column_groups_bring_their_columns_into_the_vehicles_table(page, app_url, console):
    open_app(page, app_url)
    table = page.locator(".vehicles-table")
    table.locator(".tabulator-col-title", has_text="glider_kg [kg]").first.wait_for(timeout=60_000)
    # the table opens on the workbook's first column group: no fuel converter column yet
    assert table.locator(".tabulator-col[tabulator-field='fc_max_kw']").count() == 0
    page.locator(".group-filter button", has_text="fuel converter").first.click()
    table.locator(".tabulator-col-title", has_text="fc_max_kw [kW]").first.wait_for(timeout=30_000)
    assert table.locator(".tabulator-col[tabulator-field='ess_max_kwh']").count() == 0
    page.locator(".all-groups-btn button").click()
    table.locator(".tabulator-col-title", has_text="ess_max_kwh [kWh]").first.wait_for(timeout=30_000)
    assert table.locator(".tabulator-row").count() == 15  # still one page of 15 rows
    screenshot(page, "vehicles_all_columns")
    assert console.errors == [], "\n".join(console.errors)
