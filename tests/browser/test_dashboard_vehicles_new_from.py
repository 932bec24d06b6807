"""Vehicles page: a vehicle made from a similar one and a spec-sheet figure, then run on the Run page."""

from __future__ import annotations

from dash_browser import goto_tab, open_app, screenshot

COROLLA = "2016 TOYOTA Corolla 4cyl 2WD"  # the bundled workbook's first vehicle: chosen on Run by default
NEW = "Spec-sheet Corolla"


def _last(page, source: str, column: str):
    return page.evaluate("([s, c]) => { const d = Bokeh.documents[0].get_model_by_name(s).data[c];"
                         " return d.length ? d[d.length - 1] : null; }", [source, column])


def test_new_vehicle_from_a_similar_one_runs(page, app_url, console):
    open_app(page, app_url)
    page.locator(".new-from-card").first.wait_for(timeout=60_000)
    page.locator(".new-from-card .card-header, .new-from-card .card-button").first.click()
    page.locator(".like-select select").first.select_option(label=COROLLA)
    page.locator(".new-name input").first.fill(NEW)
    page.locator(".new-name input").first.press("Tab")
    mass = page.locator(".fig-veh_override_kg input").first
    mass.fill("2000")
    mass.press("Tab")
    page.wait_for_timeout(500)  # the typed values reach the server
    page.locator(".create-btn button").first.click()
    msg = page.locator(".app-message")
    msg.filter(has_text=f"as '{NEW}'").filter(has_text="veh_override_kg: (empty) -> 2000 kg").first.wait_for(
        timeout=30_000)
    screenshot(page, "vehicles_new_from_similar")

    goto_tab(page, "Traces")  # built before the run so it shows the results
    goto_tab(page, "Run")
    page.locator(".run-vehicles").filter(has_text=NEW).first.wait_for(timeout=20_000)  # chosen for the run
    page.locator(".run-btn button").click()
    # runs are vehicle-major over UDDS, HWFET: trace_2 is the new vehicle on UDDS
    page.wait_for_function("() => Bokeh.documents[0].get_model_by_name('trace_2')?.data.time_s.length > 0",
                           timeout=180_000)
    assert NEW in _last(page, "trace_2", "run") and COROLLA in _last(page, "trace_0", "run")
    # 2000 kg against the Corolla's ~1550 kg: UDDS inertia and rolling work grow with mass
    assert _last(page, "trace_2", "fuel_cum_kwh") > 1.05 * _last(page, "trace_0", "fuel_cum_kwh")
    page.locator(".summary-table").filter(has_text=NEW).first.wait_for(timeout=20_000)
    screenshot(page, "run_new_vehicle")
    assert console.errors == [], "\n".join(console.errors)
