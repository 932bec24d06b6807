"""A fresh install (empty numba cache): the page says the engine is compiling, the other tabs
work meanwhile, a Run or a cold-vs-hot run started during the compilation waits for it without
blocking the server, and every view arrives with its results when the compiled code is ready."""

from __future__ import annotations

import time

import pytest
from dash_browser import goto_tab, open_app, screenshot

#: what a page's status line says while its simulation waits for the compilation
WAITING = "Waiting for the simulation engine to be compiled"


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

    # a run and a cold-vs-hot comparison started now wait for the compiled code in worker threads...
    goto_tab(page, "Run")
    page.locator(".run-btn button").click()
    page.locator(".run-status").filter(has_text=WAITING).first.wait_for(timeout=20_000)
    goto_tab(page, "Thermal")
    page.locator(".thermal-btn button").click()
    page.locator(".thermal-summary").filter(has_text=WAITING).first.wait_for(timeout=20_000)
    screenshot(page, "first_compile_thermal_waiting")
    # ...while the server answers: a tab not shown before is built, a button's callback replies
    t1 = time.monotonic()
    goto_tab(page, "Traces")
    page.locator(".page-traces").first.wait_for(state="visible", timeout=20_000)
    goto_tab(page, "Vehicles")
    page.locator(".dup-btn button").click()  # nothing ticked: the server says what to do
    page.locator(".app-message").filter(has_text="Select a vehicle").first.wait_for(timeout=20_000)
    assert status.first.is_visible(), "the server was checked after compilation ended: the test proves nothing"
    busy_s = time.monotonic() - t1

    # every view started during the compilation ends with its results
    goto_tab(page, "Validation")
    page.locator(".page-validation").filter(has_text="model (EPA-adjusted) vs published label").first.wait_for(
        timeout=600_000)
    goto_tab(page, "Run")
    # default choice: the first workbook vehicle on UDDS and HWFET, two runs
    page.locator(".run-status").filter(has_text="Done: 2 run(s)").first.wait_for(timeout=600_000)
    page.locator(".summary-table .tabulator-row").first.wait_for(timeout=20_000)
    goto_tab(page, "Thermal")  # the thermal kernel is the warm-up's second step: compiled by now
    page.locator(".thermal-summary").filter(has_text="Cold-start penalty").first.wait_for(timeout=600_000)
    # the last step (the sensor-lag filter) is small: the status line goes soon after
    page.locator(".compile-status").first.wait_for(state="hidden", timeout=120_000)
    goto_tab(page, "Validation")
    screenshot(page, "first_validation_view")
    assert tabs_s < 60 and busy_s < 60
    assert console.errors == [], "\n".join(console.errors)
    problems = fresh_app_url.log.problems()
    assert not problems, "server log:\n" + fresh_app_url.log.text()[-6000:]
