"""Every page of the served dashboard renders in headless chromium without console errors."""

from __future__ import annotations

import pytest
from dash_browser import goto_tab, open_app, screenshot

PAGES = ["Vehicles", "Run", "Traces", "Thermal", "Validation", "Diagnose", "Export"]


def test_every_page_renders_without_console_errors(page, app_url, console):
    open_app(page, app_url)
    headers = [t.strip() for t in page.locator(".bk-tab").all_inner_texts()]
    assert headers == PAGES
    for title in PAGES:
        goto_tab(page, title)
        # each page's root column carries a css class page-<title>
        page.locator(f".page-{title.lower()}").first.wait_for(state="visible", timeout=20_000)
        shot = screenshot(page, f"page_{title.lower()}")
        assert shot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert console.errors == [], "\n".join(console.errors)


def test_vehicles_table_shows_the_bundled_workbook(page, app_url):
    open_app(page, app_url)
    # Tabulator renders a header cell per column; FASTSim column names with units
    page.locator(".vehicles-table .tabulator-col-title", has_text="glider_kg [kg]").first.wait_for(timeout=30_000)
    assert page.locator(".vehicles-table .tabulator-row").count() == pytest.approx(15, abs=0)  # page_size
