"""Diagnose page in the served app: a bundled example, an uploaded file, several uploads at once.

Also the engineer's report (summary with kWh and confidence, legend, channels used / ignored,
hiding a channel), the downloads, and stale state (error banner, example menu, upload box).
The server log must stay free of tracebacks and errors (conftest's autouse fixture).
"""

from __future__ import annotations

import csv
import json
import os
from pathlib import Path

from dash_browser import get_model, goto_tab, model_data_js, open_app, screenshot, set_model

REPO = Path(__file__).resolve().parents[2]
CORPUS = REPO / "tests" / "data" / "diagnosis_corpus"
TUM_A01 = REPO / "tests" / "data" / "recordings" / "bmw_i3" / "TripA01.csv"  # the TUM file, with its elevation
B16_TITLE = "2014 BMW i3, winter trip B16 (3 °C, heater on; TUM)"
DOCS_IMG = REPO / "docs" / "img"


#: JS: the text of the element carrying a class, inside Bokeh's shadow roots ('' when absent)
PANE_TEXT = ("(cls) => { const find = (root) => { const el = root.querySelector('.' + cls); if (el) return el;"
             " for (const e of root.querySelectorAll('*')) { if (e.shadowRoot) { const f = find(e.shadowRoot);"
             " if (f) return f; } } return null; }; const el = find(document); if (!el) return '';"
             " const parts = el.shadowRoot ? Array.from(el.shadowRoot.children).filter(c =>"
             " !['STYLE', 'LINK'].includes(c.tagName)).map(c => c.innerText) : [];"
             " return (parts.join(' ') + ' ' + el.innerText).trim(); }")


def _pane_text(page, css_class: str, wait_for: str = "") -> str:
    """Text of the pane carrying ``css_class``, once it contains ``wait_for``."""
    page.wait_for_function("([cls, want]) => (%s)(cls).includes(want)" % PANE_TEXT, arg=[css_class, wait_for],
                           timeout=30_000)
    return page.evaluate(PANE_TEXT, css_class)


def _download(page, css_class: str, tmp_path: Path) -> Path:
    with page.expect_download(timeout=90_000) as dl_info:
        page.locator(f".{css_class} button, .{css_class} a").first.click()
    path = tmp_path / dl_info.value.suggested_filename
    dl_info.value.save_as(path)
    return path


def _standstill_seconds(path: Path) -> int:
    with open(path, newline="") as fh:
        return sum(float(r["speed_mps"]) < 0.1 for r in csv.DictReader(fh))


def test_bundled_example_shows_findings_and_evidence(page, app_url, console, tmp_path):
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
    summary = _pane_text(page, "diag-summary", "Left out")
    assert summary.startswith("Left out: HVAC load") and "kWh" in summary and "confidence" in summary
    assert "unexplained" in _pane_text(page, "diag-legend", "found")
    # downloads: the JSON says what the page says; the HTML report and the evidence plots open
    data = json.loads(_download(page, "diag-dl-json", tmp_path).read_text())
    assert data["summary"][:1].upper() + data["summary"][1:] in " ".join(summary.split())
    assert data["findings"][0]["effect"] == "hvac_load" and data["findings"][0]["energy_kwh"] > 0
    assert "Left out" in _download(page, "diag-dl-html", tmp_path).read_text()
    assert "diagnose_evidence_0" in _download(page, "diag-dl-plots", tmp_path).read_text()
    screenshot(page, "diagnose_example")
    # the docs' picture, when asked: the report part of the page (summary to trace)
    if os.environ.get("FASTSIM_PANEL_DOC_IMAGES") == "1":
        page.screenshot(path=str(DOCS_IMG / "dashboard_diagnose.png"), full_page=True,
                        clip={"x": 0, "y": 0, "width": 1400, "height": 1560})
    assert console.errors == [], "\n".join(console.errors)


def test_uploaded_file_with_elevation_hidden_channel_and_stale_state(page, app_url, console, tmp_path):
    open_app(page, app_url)
    goto_tab(page, "Diagnose")
    # nothing to download before a diagnosis
    assert get_model(page, "diag-dl-json", "disabled") is True
    page.locator(".diag-example select").select_option(label=B16_TITLE)
    page.locator(".page-diagnose").filter(has_text="Loaded").first.wait_for(timeout=30_000)
    # an unreadable upload shows an error banner ...
    page.locator(".rec-upload input[type=file]").set_input_files(
        [{"name": "bad.csv", "mimeType": "text/csv", "buffer": b"a,b\n1,2\n"}])
    page.locator(".app-message").filter(has_text="bad.csv").first.wait_for(timeout=30_000)
    # ... taken down by the next success; the upload replaces the example in the menu
    page.locator(".rec-upload input[type=file]").set_input_files(
        [{"name": "TripA01.csv", "mimeType": "text/csv", "buffer": TUM_A01.read_bytes()}])
    page.locator(".page-diagnose").filter(has_text="TripA01.csv").first.wait_for(timeout=60_000)
    page.wait_for_function("() => { const m = Array.from(Bokeh.documents[0]._all_models.values()).find("
                           "x => x.css_classes && x.css_classes.includes('diag-example'));"
                           " return m && m.value.startsWith('(choose'); }", timeout=30_000)
    assert "ac_power_kw" in get_model(page, "diag-hide", "options")
    set_model(page, "diag-hide", "value", ["ac_power_kw"])
    page.wait_for_timeout(500)
    page.locator(".diagnose-btn button").click()
    page.locator(".findings-table").first.wait_for(timeout=240_000)
    page.wait_for_function("() => !Array.from(Bokeh.documents[0]._all_models.values()).some("
                           "x => x.css_classes && x.css_classes.includes('app-message') && x.visible)",
                           timeout=30_000)
    summary = _pane_text(page, "diag-summary", "Not searched")
    # the simulation drives the recorded elevation: road grade is not searched, nor reported left out
    assert "Not searched: road grade" in summary and "road grade" not in summary.split("Not searched")[0].lower()
    assert "measurement" in summary and "-1 s" not in summary
    channels = " ".join(page.locator(".diag-channels .tabulator-cell").all_inner_texts())
    assert "elevation_m" in channels and "hidden" in channels and "ac_power_kw" in channels
    data = json.loads(_download(page, "diag-dl-json", tmp_path).read_text())
    assert data["channels"]["hidden"] == ["ac_power_kw"] and "elevation_m" in data["channels"]["used"]
    assert all(f["effect"] != "road_grade" for f in data["findings"])
    # an example replaces the upload: the upload box is emptied, the results and downloads go
    page.locator(".diag-example select").select_option(label=B16_TITLE)
    page.locator(".page-diagnose").filter(has_text="TripB16.csv").first.wait_for(timeout=30_000)
    file_input = page.locator(".rec-upload input[type=file]").first
    for _ in range(60):
        if file_input.evaluate("i => i.files.length") == 0:
            break
        page.wait_for_timeout(500)
    assert file_input.evaluate("i => i.files.length") == 0
    assert get_model(page, "diag-dl-json", "disabled") is True
    assert page.locator(".findings-table").count() == 0
    assert console.errors == [], "\n".join(console.errors)


def test_several_uploaded_recordings_are_named_in_the_results(page, app_url, console, tmp_path):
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
    # the JSON of the run holds both recordings; the summary follows the recording shown
    data = json.loads(_download(page, "diag-dl-json", tmp_path).read_text())
    assert [r["name"] for r in data["recordings"]] == ["TripA01.csv", "TripB16.csv"]
    b16 = data["recordings"][1]["summary"]
    assert b16[:1].upper() + b16[1:] in " ".join(_pane_text(page, "diag-summary", "HVAC").split())
    assert console.errors == [], "\n".join(console.errors)
