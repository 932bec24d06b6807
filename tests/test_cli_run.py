"""The ``run`` and ``batch`` commands: outputs, refusals and error messages.

Numbers are checked against FASTSim 2.1.5's own outputs (tests/data/reference);
the commands are called in-process through ``fastsim_panel.cli.main`` (the
subprocess path is covered by test_cli_run_imports.py).
"""

from __future__ import annotations

import math
import shutil
from pathlib import Path

import openpyxl
import pandas as pd
import pytest

from fastsim_panel.batch import SUMMARY_COLUMNS, read_dataset
from fastsim_panel.cli import main
from fastsim_panel.cli.run import close_names

REF_DIR = Path(__file__).parent / "data" / "reference"
COROLLA = "2016 TOYOTA Corolla 4cyl 2WD"
LEAF = "2016 Leaf 24 kWh"


@pytest.fixture(scope="module")
def reference():
    ref = pd.read_csv(REF_DIR / "fastsim_2_1_5_cycles.csv")
    ref = ref[ref.vehicle_source.str.startswith("FASTSim_py_veh_db.csv")]
    return ref.set_index(["vehicle_name", "cycle"])


def _check_against_reference(frame, reference):
    for row in frame.itertuples(index=False):
        ref = reference.loc[(row.vehicle_name, row.cycle)]
        # 1 %: engine-vs-FASTSim agreement is < 0.3 % on these rows (test_engine_reference);
        # what this guards against (wrong column, wrong vehicle or cycle) is off by far more
        if row.powertrain == "BEV":
            assert math.isnan(row.mpgge)
            assert row.kwh_per_mi == pytest.approx(ref.kwh_per_mi, rel=0.01)
        else:
            assert row.mpgge == pytest.approx(ref.mpgge, rel=0.01)


def test_run_csv(tmp_path, reference, capsys):
    out = tmp_path / "r.csv"
    code = main(["run", "--vehicles", f"{COROLLA},{LEAF}", "--cycles", "udds,hwfet", "--out", str(out), "-q"])
    assert code == 0
    frame = pd.read_csv(out)
    assert tuple(frame.columns) == SUMMARY_COLUMNS
    assert list(zip(frame.vehicle_name, frame.cycle, strict=True)) == [
        (COROLLA, "udds"), (COROLLA, "hwfet"), (LEAF, "udds"), (LEAF, "hwfet")]
    _check_against_reference(frame, reference)
    assert "wrote 4 rows" in capsys.readouterr().err


def test_run_cycle_file_and_case_insensitive_name(tmp_path, reference, capsys):
    cyc = tmp_path / "my_trip.csv"
    shutil.copy(REF_DIR / "cycles" / "us06.csv", cyc)
    assert main(["run", "--vehicles", COROLLA.lower(), "--cycles", str(cyc), "-q"]) == 0
    frame = pd.read_csv(__import__("io").StringIO(capsys.readouterr().out))  # CSV on stdout
    assert list(frame.cycle) == ["my_trip"]
    ref = reference.loc[(COROLLA, "us06")]
    assert frame.mpgge[0] == pytest.approx(ref.mpgge, rel=0.01)  # as above: 1 % >> engine error


def test_run_xlsx(tmp_path, reference):
    out = tmp_path / "r.xlsx"
    assert main(["run", "--vehicles", f"{COROLLA},{LEAF}", "--cycles", "udds", "--out", str(out), "-q"]) == 0
    wb = openpyxl.load_workbook(out, read_only=True)  # read-only keeps the file open: close it
    rows = list(wb["Summary"].iter_rows(values_only=True))
    wb.close()
    header = rows[0]
    assert tuple(header[: len(SUMMARY_COLUMNS)]) == SUMMARY_COLUMNS  # the CSV's columns first
    data = [dict(zip(header, r, strict=False)) for r in rows[2:]]  # row 2 holds the units
    frame = pd.DataFrame(data)[list(SUMMARY_COLUMNS)].astype({c: float for c in SUMMARY_COLUMNS[3:]})
    assert list(frame.vehicle_name) == [COROLLA, LEAF]
    _check_against_reference(frame, reference)


def test_run_conditions(tmp_path):
    base, wind = tmp_path / "b.csv", tmp_path / "w.csv"
    assert main(["run", "--vehicles", COROLLA, "--cycles", "hwfet", "--out", str(base), "-q"]) == 0
    assert main(["run", "--vehicles", COROLLA, "--cycles", "hwfet", "--wind-mps", "5", "--altitude-m", "0",
                 "--no-thermal", "--out", str(wind), "-q"]) == 0
    # a 5 m/s headwind raises drag power at highway speed: more fuel per mile
    assert pd.read_csv(wind).mpgge[0] < pd.read_csv(base).mpgge[0] * 0.97


def test_run_never_overwrites_without_force(tmp_path, capsys):
    out = tmp_path / "r.csv"
    out.write_text("precious\n")
    code = main(["run", "--vehicles", COROLLA, "--cycles", "udds", "--out", str(out), "-q"])
    assert code == 1
    assert out.read_text() == "precious\n"
    err = capsys.readouterr().err
    assert "exists" in err and "--force" in err
    assert main(["run", "--vehicles", COROLLA, "--cycles", "udds", "--out", str(out), "-q", "--force"]) == 0
    assert tuple(pd.read_csv(out).columns) == SUMMARY_COLUMNS
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temp file left


def test_run_never_writes_over_an_input(tmp_path, capsys):
    cyc = tmp_path / "trip.csv"
    shutil.copy(REF_DIR / "cycles" / "udds.csv", cyc)
    before = cyc.read_bytes()
    code = main(["run", "--vehicles", COROLLA, "--cycles", str(cyc), "--out", str(cyc), "--force", "-q"])
    assert code == 1 and cyc.read_bytes() == before
    assert "input" in capsys.readouterr().err


def test_unknown_vehicle_lists_close_matches(capsys):
    code = main(["run", "--vehicles", "Corola", "--cycles", "udds", "-q"])
    assert code == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: ")
    assert "unknown vehicle 'Corola'" in err[0] and COROLLA in err[0]


def test_close_names():
    names = [COROLLA, "2016 Toyota Prius Two FWD", "2017 Prius Prime", "2012 Ford Fusion"]
    assert close_names("corola", names)[0] == COROLLA
    assert close_names("prius two", names)[0] == "2016 Toyota Prius Two FWD"
    assert close_names("zzzz", names) == []


def test_unknown_cycle_and_missing_file(capsys):
    assert main(["run", "--vehicles", COROLLA, "--cycles", "udd,nope/missing.csv", "-q"]) == 1
    err = capsys.readouterr().err
    assert "unknown cycle 'udd'" in err and "did you mean udds" in err
    assert "missing.csv" in err and "not found" in err


@pytest.mark.parametrize("argv, needle", [
    (["run", "--out", "x.txt"], "--out must end in"),
    (["run", "--ambient-c", "warm"], "not a number"),
    (["run", "--altitude-m", "nan"], "finite"),
    (["run", "--bogus"], "unrecognized arguments"),
    (["batch", "--cycles", "x", "--out", "o", "--chunk-size", "0"], "must be >= 1"),
    (["batch", "--cycles", "x", "--out", "o", "--scheduler", "threads"], "scheduler must be"),
    (["batch", "--out", "o"], "required"),
])
def test_bad_arguments_one_line_exit_2(argv, needle, capsys):
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and needle in err[0], err


def test_batch_command(tmp_path, reference, capsys):
    trips = tmp_path / "trips"
    trips.mkdir()
    for name in ("udds", "hwfet", "us06"):
        shutil.copy(REF_DIR / "cycles" / f"{name}.csv", trips / f"{name}.csv")
    out = tmp_path / "fleet.parquet"
    argv = ["batch", "--vehicles", f"{COROLLA},{LEAF}", "--cycles", str(trips), "--out", str(out),
            "--chunk-size", "2", "-q"]
    assert main(argv) == 0
    err = capsys.readouterr().err
    assert "6 runs (2 vehicles x 3 trips) in 3 chunks" in err
    assert "peak memory: this process" in err and "MB" in err
    frame = read_dataset(out)
    assert list(frame.run_index) == list(range(6))
    _check_against_reference(frame, reference)
    # the same command again resumes: nothing left to compute
    assert main(argv) == 0
    assert "computed 0 runs in 0 chunks, skipped 3 finished chunks" in capsys.readouterr().err
    # a glob selects the same trips
    out2 = tmp_path / "glob.parquet"
    assert main(["batch", "--vehicles", COROLLA, "--cycles", str(trips / "u*.csv"), "--out", str(out2), "-q"]) == 0
    assert sorted(read_dataset(out2).cycle) == ["udds", "us06"]


def test_batch_no_trips(tmp_path, capsys):
    assert main(["batch", "--cycles", str(tmp_path / "none*.csv"), "--out", str(tmp_path / "o")]) == 1
    assert "no trip files" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()
