"""A fresh install (empty numba cache): the page says the engine is compiling, the other tabs
work meanwhile, and the first Validation view arrives when the compiled code is ready."""

from __future__ import annotations

import time

import pytest
from dash_browser import goto_tab, open_app, screenshot


@pytest.mark.slow
def test_first_compile_is_announced_and_blocks_no_tab(page, fresh_app_url, console):
    open_app(page, fresh_app_url)
    status = page.locator(".compile-status").filter(has_text="Preparing the simulation engine")
    status.first.wait_for(state="visible", timeout=60_000)
    screenshot(page, "first_compile_status")
    goto_tab(page, "Validation")  # starts the comparison: it waits for the compiled code
    t0 = time.monotonic()
    # meanwhile the other tabs build and respond (the comparison runs in a worker thread)
    for title in ("Run", "Thermal", "Vehicles"):
        goto_tab(page, title)
        page.locator(f".page-{title.lower()}").first.wait_for(state="visible", timeout=20_000)
    assert status.first.is_visible(), "the tabs were checked after compilation ended: the test proves nothing"
    page.locator(".vehicles-table .tabulator-row").first.wait_for(timeout=20_000)
    page.locator(".new-from-card").first.wait_for(timeout=20_000)
    tabs_s = time.monotonic() - t0
    goto_tab(page, "Validation")
    page.locator(".page-validation").filter(has_text="model (EPA-adjusted) vs published label").first.wait_for(
        timeout=600_000)
    page.locator(".compile-status").first.wait_for(state="hidden", timeout=30_000)
    screenshot(page, "first_validation_view")
    assert tabs_s < 60
    assert console.errors == [], "\n".join(console.errors)
