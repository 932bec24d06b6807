"""The Diagnose page's state and view in-process: several recordings per run, the bundled
example recordings, the vehicle a recording's format names, the findings table and each
finding's evidence data."""

from __future__ import annotations

import asyncio
import csv
import json
from importlib import resources
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from fastsim_panel.dashboard import state as st
from fastsim_panel.errors import InputError

REPO = Path(__file__).resolve().parents[1]
CORPUS = REPO / "tests" / "data" / "diagnosis_corpus"
D3 = REPO / "tests" / "data" / "recordings" / "61811012 Test Data.txt"
TUM = REPO / "tests" / "data" / "recordings" / "TripA01_first_300s.csv"
I3 = "2014 BMW i3 60Ah"
CAMRY = "2018 Toyota Camry XLE"


def _speed(path: Path) -> np.ndarray:
    with open(path, newline="") as fh:
        return np.array([float(r["speed_mps"]) for r in csv.DictReader(fh)])


@pytest.fixture()
def diag():
    return st.DashboardState().diagnose


def test_bundled_examples_ship_in_the_package_with_their_sources(diag):
    titles = st.example_titles()
    assert len(titles) == 3 and len(set(titles)) == 3
    folder = resources.files("fastsim_panel") / "data" / "recordings"
    assert (folder / "SOURCE.txt").is_file() and (folder / "FASTSIM_LICENSE.txt").is_file()
    source = (folder / "SOURCE.txt").read_text()
    for ex in st.EXAMPLES:
        assert (folder / ex.filename).is_file() and ex.filename in source
        assert ex.vehicle in diag.vehicle_names()
    # the bundled i3 trips are the corpus files, byte for byte
    assert (folder / "TripB16.csv").read_bytes() == (CORPUS / "TripB16" / "recording.csv").read_bytes()
    diag.load_example(titles[1])  # trip B16: 1529 s (truth.json duration), the i3 chosen
    assert diag.vehicle == I3 and diag.recording_name == "TripB16.csv"
    assert len(diag.recording.time_s) == json.loads((CORPUS / "TripB16" / "truth.json").read_text())["duration_s"]
    diag.load_example(titles[0])
    assert diag.vehicle == CAMRY and diag.recording.source_format == "anl_d3"


def test_vehicle_follows_the_recognised_format_and_stays_changeable(diag):
    diag.load_files([(TUM.read_bytes(), TUM.name)])
    assert diag.recording.source_format == "tum_bmw_i3" and diag.vehicle == I3
    diag.load_files([(D3.read_bytes(), D3.name)])
    assert diag.vehicle == CAMRY
    diag.vehicle = "2016 TOYOTA Camry 4cyl 2WD"  # the user's choice stands
    assert diag.vehicle == "2016 TOYOTA Camry 4cyl 2WD"
    # a generic file names no vehicle: the choice is kept
    diag.load_files([((CORPUS / "TripA01" / "recording.csv").read_bytes(), "a01.csv")])
    assert diag.recording.source_format == "generic" and diag.vehicle == "2016 TOYOTA Camry 4cyl 2WD"


def test_unreadable_upload_names_its_file(diag):
    with pytest.raises(InputError) as info:
        diag.load_files([(b"a,b\n1,2\n", "broken.csv"), (TUM.read_bytes(), TUM.name)])
    assert "broken.csv" in str(info.value)
    assert diag.loaded == []  # nothing replaced by a partly readable upload


def test_several_recordings_give_one_result_each_with_evidence(diag):
    b16, a01 = CORPUS / "TripB16" / "recording.csv", CORPUS / "TripA01" / "recording.csv"
    diag.load_files([(b16.read_bytes(), "TripB16.csv"), (a01.read_bytes(), "TripA01.csv")])
    diag.vehicle = I3
    results = diag.run()
    assert [r.name for r in results] == ["TripB16.csv", "TripA01.csv"]
    assert all(r.report is not None for r in results)
    assert len(results[0].report.time_s) == 1529 and len(results[1].report.time_s) == 1009  # truth.json
    assert diag.shown == "TripB16.csv" and diag.report is results[0].report
    frame = st.results_frame(results)
    assert set(frame["recording"]) == {"TripB16.csv", "TripA01.csv"}
    # B16 was driven with the heater on (truth.json): hvac_load is found, at trip level, with its interval
    row = frame[(frame.recording == "TripB16.csv") & (frame.effect == "hvac_load")].iloc[0]
    assert row.status == "found" and row.level == "trip" and "aux_kw in [" in row.interval
    assert row.loglik_gain >= 3.0  # "strong" on Kass & Raftery's scale, the diagnosis' threshold
    evidence = st.evidence_for(diag)
    assert [e["effect"] for e in evidence if e["status"] == "found"] == results[0].report.effects
    assert all(len(e["x"]) > 0 and len(e["x"]) == len(e["before"]) == len(e["after"]) for e in evidence)
    hvac = next(e for e in evidence if e["effect"] == "hvac_load")
    v = _speed(b16)
    assert len(hvac["x"]) == int(np.sum(v < 0.1))  # standstill seconds of the file
    heater_kw = json.loads((CORPUS / "TripB16" / "truth.json").read_text())["parameters"]["mean_hvac_kw"]
    # the model misses the heater: the standstill residual is about the measured heater power
    # (1.46 kW; +-0.4 kW for the heater's variation over the trip), and about nothing after the fit
    assert np.mean(hvac["before"]) == pytest.approx(heater_kw, abs=0.4)
    assert abs(np.mean(hvac["after"])) < 0.3
    diag.shown = "TripA01.csv"
    assert diag.report is results[1].report and st.evidence_for(diag)


def test_the_list_call_is_used_when_the_diagnosis_takes_one(diag, monkeypatch):
    import fastsim_panel.diagnosis as dmod

    calls = []

    def joint(recordings, vehicle, **kw):
        calls.append(recordings)
        if not isinstance(recordings, list):
            raise AssertionError("one recording at a time: the joint call was expected")
        reports = [SimpleNamespace(findings=[], possible=[], unexplained=False, final={}, name=r.name)
                   for r in recordings]
        vf = SimpleNamespace(effect="rolling_resistance", level="vehicle", parameters={"rolling_resistance_factor": 1.2},
                             interval={}, evidence={"heldout_loglik_gain": 9.0}, explanation="")
        return SimpleNamespace(reports=reports, findings=[vf])

    monkeypatch.setattr(dmod, "diagnose", joint)
    diag.load_files([(TUM.read_bytes(), "one.csv"), (TUM.read_bytes(), "two.csv")])
    diag.fit_vehicle = True  # off by default: each recording on its own
    results = diag.run()
    assert len(calls) == 1 and len(calls[0]) == 2 and diag.joint
    assert [r.report.name for r in results] == [r.recording.name for r in results]
    frame = st.results_frame(results)
    assert list(frame["level"]) == ["vehicle", "vehicle"] and set(frame["status"]) == {"found"}


def test_a_diagnosis_of_one_recording_only_is_called_per_recording(diag, monkeypatch):
    import fastsim_panel.diagnosis as dmod

    seen = []

    def single(recording, vehicle, **kw):
        if isinstance(recording, list):
            raise TypeError("a list")
        seen.append(recording.name)
        return SimpleNamespace(findings=[], possible=[], unexplained=True, final={"rmse_kw": 1.0,
                                                                                 "energy_error_pct": 5.0})

    monkeypatch.setattr(dmod, "diagnose", single)
    diag.load_files([(TUM.read_bytes(), "one.csv"), (TUM.read_bytes(), "two.csv"), (TUM.read_bytes(), "three.csv")])
    steps = list(diag.steps())
    assert [s[0] for s in steps] == [0, 1, 2, 3] and seen == ["one", "two", "three"]
    frame = st.results_frame([s[2] for s in steps[1:]])
    assert list(frame["status"]) == ["unexplained"] * 3 and not diag.last_joint


def test_results_frame_lists_possible_and_no_finding():
    f = SimpleNamespace(effect="hvac_load", level="trip", parameters={"aux_kw": 1.5}, interval={"aux_kw": [1.4, 1.6]},
                        evidence={"heldout_loglik_gain": 20.0, "signature": "offset"}, rmse_kw=2.0,
                        energy_error_pct=1.0, explanation="heater")
    with_f = SimpleNamespace(findings=[f], unexplained=False, final={}, possible=[
        {"effect": "added_mass", "parameters": {"added_mass_kg": 80.0}, "interval": {},
         "evidence": {"heldout_loglik_gain": 1.5}, "note": "weak"}])
    clean = SimpleNamespace(findings=[], unexplained=False, final={"rmse_kw": 1.0, "energy_error_pct": 0.5}, possible=[])
    results = [st.DiagnoseResult("a.csv", None, "car", with_f), st.DiagnoseResult("b.csv", None, "car", clean),
               st.DiagnoseResult("c.csv", None, "car", error="- too short")]
    frame = st.results_frame(results)
    assert list(frame["status"]) == ["found", "possible", "no finding", "error"]
    assert frame.loc[0, "parameters"] == "aux_kw=1.5" and frame.loc[0, "interval"] == "aux_kw in [1.4, 1.6]"
    assert frame.loc[1, "effect"] == "added_mass" and frame.loc[1, "loglik_gain"] == 1.5
    assert frame.loc[3, "explanation"] == "- too short"


def test_effect_regressors():
    t = np.arange(4.0)
    v = np.array([0.0, 2.0, 4.0, 4.0])
    x, mask, _ = st.effect_regressor("air_density", t, v)
    assert list(x) == [0.0, 8.0, 64.0, 64.0] and mask.all()
    x, _, _ = st.effect_regressor("road_grade", t, v, {"grade": np.array([0.0, 0.01, -0.02, 0.0])})
    assert x == pytest.approx([0.0, 0.02, -0.08, 0.0])
    x, mask, label = st.effect_regressor("added_mass", t, v, mass_kg=1000.0)
    # np.gradient: a = [2, 2, 1, 0] m/s2; m a v / 1000 = [0, 4, 4, 0] kW, shown while accelerating
    assert x == pytest.approx([0.0, 4.0, 4.0, 0.0]) and list(mask) == [True, True, True, False] and "kW" in label
    x, mask, _ = st.effect_regressor("hvac_load", t, v)
    assert list(mask) == [True, False, False, False]
    assert list(st.effect_regressor("rolling_resistance", t, v)[0]) == list(v)
    assert list(st.effect_regressor("cold_start", t, v)[0]) == list(t)


def _served_dashboard():
    """A dashboard in a Bokeh document (as a served session has it) and its Diagnose page."""
    pytest.importorskip("panel")
    from bokeh.document import Document

    from fastsim_panel.dashboard.app import Dashboard

    dash = Dashboard()
    doc = Document()
    doc.add_root(dash.view().get_root(doc))
    return dash, doc, dash.pages["Diagnose"]


def test_page_draws_the_findings_table_and_evidence_plots():
    dash, doc, page = _served_dashboard()
    page.example.value = st.example_titles()[2]  # TripA01: the shortest bundled trip
    assert dash.state.diagnose.vehicle == I3 and "Loaded" in page.status.object
    asyncio.run(page._on_run())
    table = page.findings[1]
    assert "findings-table" in table.css_classes and len(table.value) >= 1
    src = doc.get_model_by_name("diagnose_evidence_0")
    report = dash.state.diagnose.report
    assert report.findings and len(src.data["x"]) > 0
    assert page.evidence.figures[0].visible and page.evidence_panes[0].visible
    n_items = len(report.findings) + len(report.possible)
    assert [f.visible for f in page.evidence.figures] == [i < n_items for i in range(4)]
    assert len(doc.get_model_by_name("diagnose_trace").data["time_s"]) == 1009  # truth.json duration


def test_several_recordings_are_diagnosed_one_by_one_unless_the_vehicle_fit_is_asked(diag, monkeypatch):
    # a shared vehicle-level fit over trips of different seasons absorbs what differs between
    # them (tests/data/diagnose/RESULTS.md): the page fits the vehicle jointly only on request
    import fastsim_panel.diagnosis as dmod

    calls = []
    real = dmod.diagnose

    def spy(recordings, vehicle, **kw):
        calls.append(recordings)
        return real(recordings, vehicle, **kw)

    monkeypatch.setattr(dmod, "diagnose", spy)
    diag.load_files([(TUM.read_bytes(), "one.csv"), (TUM.read_bytes(), "two.csv")])
    diag.run()
    assert len(calls) == 2 and not any(isinstance(c, list) for c in calls) and not diag.joint


def test_page_reports_like_an_engineer_and_resets_stale_state():
    """Summary with kWh / % / confidence, legend, channels used and ignored, downloads, stale state."""
    dash, _, page = _served_dashboard()
    d = dash.state.diagnose
    assert all(dl.disabled for dl in page.downloads)  # nothing to download yet
    dash.state.notify("an earlier error", "danger")
    tum = REPO / "tests" / "data" / "recordings" / "bmw_i3" / "TripA01.csv"  # the TUM file, with its elevation
    page.upload.param.update(value=[tum.read_bytes()], filename=["TripA01.csv"])
    # the recorded channels can be hidden; speed and the measured power cannot
    assert "elevation_m" in d.param.hide.objects and "speed_mps" not in d.param.hide.objects
    d.hide = ["ac_power_kw"]
    asyncio.run(page._on_run())
    assert dash.state.message == ""  # the error banner is taken down by the success
    rep = d.report
    text = page.summary.object
    assert text.startswith("**Left out:") and "kWh" in text and "% of the trip" in text and "confidence" in text
    assert "lags the model" in text or "leads the model" in text or "no delay" in text
    assert "Not searched: road grade (simulated from the recording's elevation_m channel)" in text
    assert "road_grade" not in rep.effects
    table = page.findings[1].value
    assert {"energy_kwh", "energy_pct", "confidence", "value"} <= set(table.columns)
    assert "parameters" not in table.columns  # the fitted value is shown with its unit instead
    # the explanations are listed in full under the table (a table column would clip them)
    assert rep.findings[0].explanation in page.findings[2].object
    hv = table[table.effect == "hvac_load"].iloc[0]
    assert hv.value.endswith(" kW") and hv.energy_kwh > 0
    assert page.legend.visible and "**found**" in page.legend.object and "strong" in page.legend.object
    ch = page.channels[1].value
    assert set(ch[ch.use == "used"].channel) >= {"speed_mps", "battery_power_kw", "elevation_m"}
    assert list(ch[ch.use == "hidden"].channel) == ["ac_power_kw"]
    assert "heating_power_kw" in set(ch[ch.use == "ignored"].channel)
    assert not any(dl.disabled for dl in page.downloads)
    data = json.loads(page._json_file().getvalue())
    assert data["summary"] == rep.summary and data["channels"]["hidden"] == ["ac_power_kw"]
    assert data["findings"][0]["energy_kwh"] == rep.findings[0].energy_kwh
    assert b"<html" in page._html_file().getvalue()[:400].lower()
    assert b"Bokeh" in page._plots_file().getvalue()
    # an example replaces the upload: the upload box is cleared, the old results go
    page.example.value = st.example_titles()[1]
    assert not page.upload.value and d.recording_name == "TripB16.csv"
    assert page.findings.objects == [] and all(dl.disabled for dl in page.downloads)
    # an upload replaces the example: the menu resets
    page.upload.param.update(value=[TUM.read_bytes()], filename=["first.csv"])
    assert page.example.value == page.NO_EXAMPLE and d.recording_name == "first.csv"
