"""Many independent diagnoses (fastsim_panel.diagnosis.many, ``fastsim-panel diagnose-many``).

Expected values are independent of the code under test: each parallel row is compared with a
serial ``fp.diagnose(recording, vehicle)`` call in this process.  Tolerance: the same code on
the same input gives the same numbers in a worker process, and the report rounds its energy
errors, so they must agree to 1e-9 percentage points (floating-point identity up to the JSON
round trip); the effect lists must be identical.
"""

import json
import shutil
from pathlib import Path

import pandas as pd
import pytest

import fastsim_panel as fp
from fastsim_panel.cli import main
from fastsim_panel.diagnosis.many import SUMMARY_COLUMNS, diagnose_each, report_names

pytestmark = pytest.mark.slow

CORPUS = Path(__file__).parent / "data" / "diagnosis_corpus"
TRIPS = ("TripB33", "TripA03", "TripA13")  # the three shortest trips of the corpus
VEHICLE = "2014 BMW i3 60Ah"
TOL_PCT = 1e-9


@pytest.fixture(scope="module")
def inputs(tmp_path_factory):
    root = tmp_path_factory.mktemp("many")
    recs = [CORPUS / t / "recording.csv" for t in TRIPS]
    bad = root / "broken_trip.csv"
    bad.write_text("a,b\n1,2\n", encoding="utf-8")
    return root, recs, bad


@pytest.fixture(scope="module")
def serial(inputs):
    _, recs, _ = inputs
    return {str(r): fp.diagnose(r, VEHICLE) for r in recs}


@pytest.fixture(scope="module")
def parallel(inputs):
    root, recs, bad = inputs
    out = root / "out"
    frame = diagnose_each([*recs, bad], VEHICLE, n_workers=2, out_dir=out, progress=False)
    return out, frame


def _check_row(row, report):
    assert row["status"] in ("ok", "resumed")
    assert row["vehicle"] == report.vehicle
    assert row["effects"] == ";".join(report.effects)
    assert row["possible"] == ";".join(p["effect"] for p in report.possible)
    assert bool(row["unexplained"]) == bool(report.unexplained)
    assert abs(row["baseline_energy_error_pct"] - report.baseline["energy_error_pct"]) <= TOL_PCT
    assert abs(row["final_energy_error_pct"] - report.final["energy_error_pct"]) <= TOL_PCT


def test_report_names_unique_and_short():
    names = report_names(["a/TripA01/recording.csv", "a/TripA03/recording.csv", "b/x.csv"])
    assert names == ["TripA01__recording", "TripA03__recording", "x"]


def test_parallel_equals_serial(inputs, serial, parallel):
    _, recs, bad = inputs
    out, frame = parallel
    assert list(frame.columns) == list(SUMMARY_COLUMNS)
    assert list(frame["recording"]) == [str(r) for r in recs] + [str(bad)]
    for _, row in frame.iloc[:3].iterrows():
        report = serial[row["recording"]]
        _check_row(row, report)
        assert row["status"] == "ok" and row["seconds"] > 0
        written = json.loads(Path(row["json"]).read_text(encoding="utf-8"))
        assert [f["effect"] for f in written["findings"]] == report.effects
        assert written["final"] == report.final
    # the summary file holds the same table
    on_disk = pd.read_csv(out / "summary.csv", keep_default_na=False)
    assert list(on_disk["recording"]) == list(frame["recording"])
    assert list(on_disk["status"]) == ["ok", "ok", "ok", "error"]


def test_bad_file_is_an_error_row(inputs, parallel):
    _, _, bad = inputs
    out, frame = parallel
    row = frame.iloc[3]
    assert row["status"] == "error"
    assert str(bad) in row["error"]
    assert row["json"] == ""
    assert not (out / "broken_trip.json").exists()


def test_resume_skips_existing_json(inputs, serial, parallel, tmp_path, monkeypatch):
    _, recs, bad = inputs
    src, _ = parallel
    out = tmp_path / "resume"
    shutil.copytree(src, out)
    (out / "summary.csv").unlink()
    first = out / f"{report_names(recs)[0]}.json"
    first.unlink()  # this one must be diagnosed again; the other two are read back
    calls = []
    import fastsim_panel.diagnosis as diag

    real = diag.diagnose

    def counting(rec, vehicle, **kw):
        calls.append(str(rec))
        return real(rec, vehicle, **kw)

    monkeypatch.setattr(diag, "diagnose", counting)
    frame = diagnose_each([*recs, bad], VEHICLE, n_workers=1, out_dir=out, progress=False)
    assert sorted(calls) == sorted([str(recs[0]), str(bad)])
    assert list(frame["status"]) == ["ok", "resumed", "resumed", "error"]
    assert first.is_file()
    for _, row in frame.iloc[:3].iterrows():
        _check_row(row, serial[row["recording"]])


def test_dask_local_cluster_same_summary(inputs, parallel):
    pytest.importorskip("distributed")
    root, recs, bad = inputs
    _, local = parallel
    frame = diagnose_each([*recs, bad], VEHICLE, scheduler="processes", n_workers=2, progress=False)
    cols = ["recording", "vehicle", "status", "baseline_energy_error_pct", "final_energy_error_pct",
            "effects", "possible", "unexplained"]
    pd.testing.assert_frame_equal(frame[cols], local[cols], check_exact=False, atol=TOL_PCT, rtol=0)
    assert str(bad) in frame.iloc[3]["error"]


def test_cli_writes_files_and_refuses_existing_summary(tmp_path, serial, capsys):
    rec = CORPUS / TRIPS[0] / "recording.csv"
    out = tmp_path / "cli"
    args = ["diagnose-many", str(rec), "--vehicle", VEHICLE, "--out-dir", str(out), "--workers", "1", "-q"]
    assert main(args) == 0
    assert (out / "recording.json").is_file()
    summary = out / "summary.csv"
    frame = pd.read_csv(summary, keep_default_na=False)
    _check_row(frame.iloc[0], serial[str(rec)])
    before = summary.read_bytes()
    capsys.readouterr()
    assert main(args) == 1
    assert "summary.csv" in capsys.readouterr().err
    assert summary.read_bytes() == before
    assert main([*args, "--force"]) == 0  # resumes from the JSON, rewrites the summary
    assert pd.read_csv(summary)["status"].tolist() == ["resumed"]


def test_cli_folder_without_recordings_is_an_error(tmp_path, capsys):
    empty = tmp_path / "empty"
    empty.mkdir()
    rc = main(["diagnose-many", str(empty), "--vehicle", VEHICLE, "--out-dir", str(tmp_path / "o"), "-q"])
    assert rc == 1
    assert "no recording files found" in capsys.readouterr().err


def test_cli_does_not_import_panel_or_bokeh(tmp_path):
    import subprocess
    import sys

    code = (
        "import sys\n"
        "from fastsim_panel.cli import main\n"
        "assert main(['diagnose-many', sys.argv[1], '--vehicle', sys.argv[2], '--out-dir', sys.argv[3],"
        " '--workers', '1', '-q']) == 0\n"
        "print('LOADED', sorted(m for m in sys.modules if m.split('.')[0] in ('panel', 'bokeh')))\n"
    )
    rec = CORPUS / TRIPS[0] / "recording.csv"
    proc = subprocess.run([sys.executable, "-c", code, str(rec), VEHICLE, str(tmp_path / "o")],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "LOADED []" in proc.stdout, proc.stdout
