"""Diagnose page in the served app: a bundled example recording and several uploads at once."""

from __future__ import annotations

import csv
from pathlib import Path

from dash_browser import goto_tab, model_data_js, open_app, screenshot

CORPUS = Path(__file__).resolve().parents[1] / "data" / "diagnosis_corpus"
B16_TITLE = "2014 BMW i3, winter trip B16 (3 degC, heater on; TUM)"


def _standstill_seconds(path: Path) -> int:
    with open(path, newline="") as fh:
        return sum(float(r["speed_mps"]) < 0.1 for r in csv.DictReader(fh))


def test_bundled_example_shows_findings_and_evidence(page, app_url, console):
    open_app(page, app_url)
    goto_tab(page, "Diagnose")
    page.locator(".diag-example select").select_option(label=B16_TITLE)
    page.locator(".page-diagnose").filter(has_text="Loaded").first.wait_for(timeout=30_000)
    # a BMW i3 trip: the bundled i3 is chosen
    page.wait_for_function("() => { const m = Array.from(Bokeh.documents[0]._all_models.values()).find("
                           "x => x.css_classes && x.css_classes.includes('diag-vehicle'));"
                           " return m && m.value === '2014 BMW i3 60Ah'; }", timeout=30_000)
    page.locator(".diagnose-btn button").click()
    page.locator(".findings-table").first.wait_for(timeout=180_000)
    assert page.locator(".findings-table .tabulator-row").count() >= 1
    # the heater of the winter trip is found (tests/data/diagnosis_corpus/TripB16/truth.json)
    page.locator(".findings-table .tabulator-cell", has_text="hvac_load").first.wait_for(timeout=10_000)
    page.wait_for_function("() => { const m = Bokeh.documents[0].get_model_by_name('diagnose_evidence_0');"
                           " return m && m.data.x.length > 0; }", timeout=30_000)
    x = page.evaluate(model_data_js("diagnose_evidence_0", "x"))
    before = page.evaluate(model_data_js("diagnose_evidence_0", "before"))
    # the first finding is the HVAC load: its evidence is the residual at every standstill second
    assert len(x) == len(before) == _standstill_seconds(CORPUS / "TripB16" / "recording.csv")
    assert len(page.evaluate(model_data_js("diagnose_trace", "measured"))) == 1529  # truth.json duration
    screenshot(page, "diagnose_example")
    assert console.errors == [], "\n".join(console.errors)


def test_several_uploaded_recordings_are_named_in_the_results(page, app_url, console):
    open_app(page, app_url)
    goto_tab(page, "Diagnose")
    files = [{"name": f"{trip}.csv", "mimeType": "text/csv",
              "buffer": (CORPUS / trip / "recording.csv").read_bytes()} for trip in ("TripA01", "TripB16")]
    page.locator(".rec-upload input[type=file]").set_input_files(files)
    page.locator(".page-diagnose").filter(has_text="TripB16.csv").first.wait_for(timeout=30_000)
    page.locator(".diag-vehicle select").select_option("2014 BMW i3 60Ah")
    page.wait_for_timeout(500)
    page.locator(".diagnose-btn button").click()
    page.locator(".findings-table").first.wait_for(timeout=240_000)
    for name in ("TripA01.csv", "TripB16.csv"):
        page.locator(".findings-table .tabulator-cell", has_text=name).first.wait_for(timeout=10_000)
    options = page.locator(".diag-shown select option").all_inner_texts()
    assert options == ["TripA01.csv", "TripB16.csv"]
    assert len(page.evaluate(model_data_js("diagnose_trace", "time_s"))) == 1009  # TripA01 shown first
    page.locator(".diag-shown select").select_option("TripB16.csv")
    page.wait_for_function("() => Bokeh.documents[0].get_model_by_name('diagnose_trace').data.time_s.length"
                           " === 1529", timeout=30_000)
    assert console.errors == [], "\n".join(console.errors)
