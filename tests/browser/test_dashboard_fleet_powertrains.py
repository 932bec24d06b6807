"""Validation page, EPA fleet mode in the served app: plug-in hybrid rows appear, filter and
are summarised per powertrain and test."""

from __future__ import annotations

from pathlib import Path

from dash_browser import goto_tab, model_data_js, open_app

EPA_SUBSET = Path(__file__).resolve().parents[1] / "data" / "epa" / "tstcar_subset.csv"
PHEV_MODEL = "A7 55 TFSIe quattro"  # the subset's plug-in hybrid (tests/data/epa/SOURCE.txt)


def test_phev_rows_appear_and_filter(page, app_url, console, tmp_path):
    from fastsim_panel import epa

    # what `fastsim-panel import-epa` + `validate-fleet` give for the subset's plug-in
    # hybrid and one conventional car (a validation.csv, so the browser does not simulate)
    fleet = epa.build_fleet(epa.read_test_cars(EPA_SUBSET))
    t = fleet.tests
    pick = [int(t.index[t.model == PHEV_MODEL][0]), int(t.index[(t.powertrain == "Conv") & t.meas_ftp.notna()][0])]
    rows, _ = epa.validate_fleet([fleet.vehicles[i] for i in pick], t.iloc[pick],
                                 physics=(epa.Physics.BASE, epa.Physics.EXTENDED), progress=False)
    phev_name = t.loc[pick[0], "name"]
    n_phev_ftp = int(((rows.powertrain == "PHEV") & (rows.physics == "extended") & (rows.procedure == "ftp")).sum())
    assert n_phev_ftp == 1
    csv_path = tmp_path / "validation.csv"
    rows.to_csv(csv_path, index=False)

    open_app(page, app_url)
    goto_tab(page, "Validation")
    page.locator(".validation-mode button", has_text="EPA test cars").first.click()
    page.locator(".fleet-upload input[type=file]").set_input_files(str(csv_path))
    page.wait_for_function("() => Bokeh.documents[0].get_model_by_name('fleet_points').data.name.length == 2",
                           timeout=120_000)
    assert set(page.evaluate(model_data_js("fleet_points", "powertrain"))) == {"Conv", "PHEV"}
    # PHEV is a powertrain filter value; switching Conv off leaves the plug-in hybrid alone
    page.locator(".fleet-filter-powertrains button", has_text="PHEV").first.wait_for(timeout=10_000)
    page.locator(".fleet-filter-powertrains button", has_text="Conv").first.click()
    page.wait_for_function("() => Bokeh.documents[0].get_model_by_name('fleet_points').data.name.length == 1",
                           timeout=30_000)
    assert page.evaluate(model_data_js("fleet_points", "name")) == [phev_name]
    # the per-powertrain summary lists the PHEV's tests and the note on charge-sustaining rows
    summary = page.locator(".fleet-summary").first
    summary.filter(has_text="PHEV").wait_for(timeout=10_000)
    summary.filter(has_text="FTP-75 (city)").wait_for(timeout=10_000)
    page.locator(".fleet-notes").filter(has_text="charge-sustaining").first.wait_for(timeout=10_000)
    assert console.errors == [], "\n".join(console.errors)
