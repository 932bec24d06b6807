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
