"""``fastsim-panel diagnose`` of a recording loads neither the dashboard nor pandas or SciPy's solvers.

Start-up time (issue #23): a diagnosis of one trip reads the recording with numpy, simulates with
the numba engine and searches with the diagnosis's own numerics.  Each check runs in a fresh
interpreter, so modules imported by other tests do not count.  numba imports the top-level
``scipy`` package itself (its version check); its BLAS check finds SciPy's BLAS extension
module loaded on its own (:func:`fastsim_panel._numba_cache.import_array_math`), without ``scipy.linalg``.
"""

import subprocess
import sys
from pathlib import Path

import pytest

import fastsim_panel as fp

TRIP = Path(__file__).parent / "data" / "diagnosis_corpus" / "TripB22" / "recording.csv"

LOADED = r"""
import sys
from fastsim_panel.cli import main
assert main(sys.argv[1:]) == 0
heavy = ("panel", "bokeh", "pandas", "pyarrow", "openpyxl", "formulas", "dask", "numba")
loaded = {m.split(".")[0] for m in sys.modules if m.split(".")[0] in heavy}
loaded |= {"fastsim_panel.dashboard" for m in sys.modules if m.startswith("fastsim_panel.dashboard")}
print("LOADED", sorted(loaded))
print("SCIPY", sorted({".".join(m.split(".")[:2]) for m in sys.modules if m.startswith("scipy.")}))
"""


def _loaded(*argv) -> tuple[list[str], list[str]]:
    proc = subprocess.run([sys.executable, "-c", LOADED, *map(str, argv)], capture_output=True, text=True,
                          timeout=900)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-3000:]
    lines = {x.split(" ", 1)[0]: x.split(" ", 1)[1] for x in proc.stdout.splitlines()
             if x.startswith(("LOADED ", "SCIPY "))}
    return eval(lines["LOADED"]), eval(lines["SCIPY"])  # list literals printed above


@pytest.mark.slow
def test_diagnose_of_a_trip_imports_no_pandas_scipy_solvers_or_dashboard(tmp_path):
    fp.load_workbook()  # the parsed bundled workbook in this session's cache (else openpyxl reads it once)
    loaded, scipy_parts = _loaded("diagnose", TRIP, "--vehicle", "2014 BMW i3 60Ah", "--json", tmp_path / "d.json")
    assert loaded == ["numba"], loaded  # the engine, nothing else heavy
    # what numba's version check loads of SciPy: its package and scipy._lib, no solver, no linalg
    assert set(scipy_parts) <= {"scipy._lib", "scipy._cyutility", "scipy._distributor_init", "scipy.__config__",
                                "scipy.version"}, scipy_parts
    assert (tmp_path / "d.json").is_file()


NUMBA_THEN_SCIPY = r"""
import sys
import numpy as np
from fastsim_panel.compare import first_order_lag
y = first_order_lag(np.arange(5.0), 1.0)  # numba's CPU target started by a cached kernel
assert "scipy.linalg" not in sys.modules and "scipy.linalg.cython_blas" not in sys.modules
from numba.np import arraymath
assert arraymath._HAVE_BLAS  # numba found BLAS
import numba
@numba.njit
def dot(a, b):
    return np.dot(a, b)
import scipy.linalg
import scipy.linalg.cython_blas as blas
assert scipy.linalg.cython_blas is blas and "ddot" in blas.__pyx_capi__
assert dot(np.arange(3.0), np.arange(3.0)) == 5.0  # numba's BLAS calls work
assert float(scipy.linalg.solve([[2.0]], [4.0])[0]) == 2.0
print("OK")
"""


@pytest.mark.slow
def test_numba_start_leaves_scipy_linalg_importable_and_numba_blas_working():
    proc = subprocess.run([sys.executable, "-c", NUMBA_THEN_SCIPY], capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0 and "OK" in proc.stdout, proc.stdout[-2000:] + proc.stderr[-3000:]
