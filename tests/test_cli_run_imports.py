"""The command line must not load Panel, Bokeh or the dashboard (architecture.md: start-up cost, headless use).

Each check runs in a fresh interpreter, so modules imported by other tests do not count.
"""

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REF_CYCLES = Path(__file__).parent / "data" / "reference" / "cycles"

HELP = r"""
import contextlib, io, sys
import fastsim_panel, fastsim_panel.cli
parser = fastsim_panel.cli.build_parser()
with contextlib.redirect_stdout(io.StringIO()) as out:
    for cmd in ("run", "batch"):
        try:
            fastsim_panel.cli.main([cmd, "--help"])
        except SystemExit as exc:
            assert exc.code == 0, exc.code
assert "--vehicles" in out.getvalue() and "--scheduler" in out.getvalue()
import fastsim_panel.batch  # the batch runner is part of the CLI's import graph
loaded = sorted(m for m in sys.modules if m.split(".")[0] in ("panel", "bokeh") or m.startswith("fastsim_panel.dashboard"))
print("LOADED", loaded)
"""

RUN = r"""
import sys
from fastsim_panel.cli import main
out, trips = sys.argv[1], sys.argv[2]
car = "2016 TOYOTA Corolla 4cyl 2WD"
assert main(["run", "--vehicles", car, "--cycles", "udds", "--out", out + "/r.xlsx", "-q"]) == 0
assert main(["run", "--vehicles", car, "--cycles", "udds", "--out", out + "/r.csv", "-q"]) == 0
assert main(["batch", "--vehicles", car, "--cycles", trips, "--out", out + "/b.parquet", "-q",
             *sys.argv[3:]]) == 0
loaded = sorted(m for m in sys.modules if m.split(".")[0] in ("panel", "bokeh") or m.startswith("fastsim_panel.dashboard"))
print("LOADED", loaded)
"""


def _check(code, *args):
    proc = subprocess.run([sys.executable, "-c", code, *map(str, args)], capture_output=True, text=True,
                          timeout=600)
    assert proc.returncode == 0, proc.stdout + proc.stderr[-3000:]
    assert "LOADED []" in proc.stdout, proc.stdout


def test_cli_help_does_not_import_panel_or_bokeh():
    _check(HELP)


def _trips(tmp_path):
    trips = tmp_path / "trips"
    trips.mkdir()
    shutil.copy(REF_CYCLES / "hwfet.csv", trips / "hwfet.csv")
    return trips


def test_cli_runs_do_not_import_panel_or_bokeh(tmp_path):
    _check(RUN, tmp_path, _trips(tmp_path))
    assert (tmp_path / "r.xlsx").is_file() and (tmp_path / "b.parquet" / "_manifest.json").is_file()


@pytest.mark.slow
def test_cli_dask_batch_does_not_import_panel_or_bokeh(tmp_path):
    # a LocalCluster's scheduler runs in this process: its Bokeh dashboard must stay off
    _check(RUN, tmp_path, _trips(tmp_path), "--scheduler", "processes", "--workers", "1")


LOADED = r"""
import sys
from fastsim_panel.cli import main
try:
    code = main(sys.argv[1:])
except SystemExit as exc:
    code = exc.code
assert code == 0, code
heavy = ("panel", "bokeh", "pandas", "scipy", "numba", "numpy", "openpyxl", "dask", "formulas", "pyarrow")
loaded = {m.split(".")[0] for m in sys.modules if m.split(".")[0] in heavy}
loaded |= {"fastsim_panel.dashboard" for m in sys.modules if m.startswith("fastsim_panel.dashboard")}
print("LOADED", sorted(loaded))
"""


def _loaded(*argv) -> list[str]:
    proc = subprocess.run([sys.executable, "-c", LOADED, *map(str, argv)], capture_output=True, text=True,
                          timeout=600)
    assert proc.returncode == 0, proc.stdout + proc.stderr[-3000:]
    line = next(x for x in proc.stdout.splitlines() if x.startswith("LOADED"))
    return eval(line.removeprefix("LOADED"))  # a list literal printed above


@pytest.mark.parametrize("argv", [["--help"], ["diagnose", "--help"], ["new-vehicle", "--help"], ["warm-up", "--help"],
                                  ["serve", "--help"]])
def test_help_imports_no_library(argv):
    # help texts need only the command modules: numpy, pandas, numba, Panel ... load in run()
    assert _loaded(*argv) == []


def test_run_to_csv_loads_only_the_engine(tmp_path):
    # a CSV run needs the numba engine (numba imports the scipy package for its version check) and the
    # cached workbook: no dashboard, no pandas, no openpyxl
    loaded = _loaded("run", "--vehicles", "2016 TOYOTA Corolla 4cyl 2WD", "--cycles", "udds", "-q",
                     "--out", tmp_path / "r.csv")
    assert not {"panel", "bokeh", "fastsim_panel.dashboard", "pandas", "openpyxl", "dask"} & set(loaded), loaded
    assert "numba" in loaded  # the run did simulate


def test_new_vehicle_loads_no_engine_or_dashboard(tmp_path):
    loaded = _loaded("new-vehicle", "--like", "2016 TOYOTA Corolla 4cyl 2WD", "--name", "X",
                     "--set", "drag_coef=0.3", "--out", tmp_path / "n.xlsx")
    assert not {"panel", "bokeh", "fastsim_panel.dashboard", "numba", "dask", "pandas"} & set(loaded), loaded
    assert (tmp_path / "n.xlsx").is_file()
