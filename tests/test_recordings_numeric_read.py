"""The numpy read of plain-number files gives the same recording as the pandas read, byte for byte.

:func:`read_numeric_text` reads generic, Argonne D3 and TUM files whose cells are all plain decimal
numbers without importing pandas; everything else goes to the pandas read.  The reference here
is the pandas read of the same file (the numpy read switched off), on every shipped file of
those formats.
"""

import dataclasses
import io
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from fastsim_panel.errors import InputError
from fastsim_panel.recordings import _load, detect_format, load_recording
from fastsim_panel.recordings._table import (
    decode,
    first_line,
    read_numeric_text,
    sniff_separator,
    split_line,
)

DATA = Path(__file__).parent / "data"


def _table_format_files():
    found = []
    for p in sorted(DATA.rglob("*")):
        if p.suffix.lower() not in (".csv", ".txt") or p.name == "SOURCE.txt" or "LICENSE" in p.name:
            continue
        first = first_line(decode(p.read_bytes()))
        if first.strip() and detect_format(split_line(first, sniff_separator(first))) in (
                "generic", "anl_d3", "tum_bmw_i3"):
            found.append(p)
    return found


FILES = _table_format_files()
TUM_AND_TRIP = [DATA / "recordings" / "bmw_i3" / f"{t}.csv" for t in ("TripA01", "TripA06", "TripB16")] + [
    DATA / "recordings" / "TripA01_first_300s.csv", DATA / "diagnosis_corpus" / "TripB22" / "recording.csv"]


def _load_or_error(path):
    try:
        return load_recording(path)
    except InputError as exc:
        return f"InputError: {exc}"


def _assert_same(a, b):
    if isinstance(a, str) or isinstance(b, str):
        assert a == b
        return
    for f in dataclasses.fields(a):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if isinstance(x, np.ndarray):
            assert x.dtype == y.dtype and x.shape == y.shape and x.tobytes() == y.tobytes(), f.name
        elif isinstance(x, dict):
            assert list(x) == list(y), f.name
            for k in x:
                assert x[k].dtype == y[k].dtype and x[k].tobytes() == y[k].tobytes(), (f.name, k)
        elif isinstance(x, float) and math.isnan(x):
            assert math.isnan(y), f.name
        else:
            assert x == y, f.name


def test_the_shipped_tum_files_and_a_corpus_trip_take_the_numpy_read():
    # otherwise the comparison below would compare the pandas read with itself
    for p in TUM_AND_TRIP:
        assert p in FILES and read_numeric_text(p, decode(p.read_bytes())) is not None, p


@pytest.mark.parametrize("path", FILES, ids=lambda p: str(p.relative_to(DATA)))
def test_numpy_read_equals_pandas_read(path, monkeypatch):
    fast = _load_or_error(path)
    monkeypatch.setattr(_load, "read_numeric_text", lambda *a: None)
    _assert_same(fast, _load_or_error(path))


@pytest.mark.parametrize("body", [
    "0,1.5,2\n1,-,3\n",  # a missing word
    "0,1.5,2\n1,NA,3\n",
    "0,1.5,2\n1, 2.5,3\n",  # a space
    '0,1.5,2\n1,"2.5",3\n',  # quotes
    "0,1.5,2\n1,2.5\n",  # a short row
    "0,1.5,2\n1,2.5,3,4\n",  # a long row
    "0,1.5,2\n1,1-2,3\n",  # not a number
    "0,1e,2\n",
    "0,1.5,2\n1,2.5,x\n",
    "0,1,5,2\n",  # a decimal comma would make a row too long
    "",  # no data row
    "\n\n",
])
def test_anything_but_plain_numbers_goes_to_the_pandas_read(body):
    assert read_numeric_text(Path("x.csv"), "time_s,speed_mps,battery_power_kw\n" + body) is None


def test_empty_cells_are_missing_values():
    text = "t;v;w;x\n0;;1;\n;2;;\n2;;;3\n\n;;;\n4;5;6;7"
    t = read_numeric_text(Path("x.csv"), text)
    assert t is not None and t.n_rows == 5
    got = np.array([t.column(j) for j in range(4)]).T
    nan = np.nan
    want = np.array([[0, nan, 1, nan], [nan, 2, nan, nan], [2, nan, nan, 3], [nan, nan, nan, nan], [4, 5, 6, 7]])
    np.testing.assert_array_equal(got, want)


def test_plain_numbers_read_as_written():
    text = "time_s;speed_mps;x\r\n0;+1.5;-2e-3\r\n\r\n1;.25;3.\r\n2;1E+02;7\r\n"
    t = read_numeric_text(Path("x.csv"), text)
    assert t is not None and t.header == ["time_s", "speed_mps", "x"] and t.n_rows == 3
    assert t.column(1).tolist() == [1.5, 0.25, 100.0] and t.column(2).tolist() == [-0.002, 3.0, 7.0]


def test_numpy_and_pandas_parse_long_decimals_alike():
    # beyond the shipped files: both give the nearest double (Python's float() the reference)
    rng = np.random.default_rng(0)
    cells = []
    for _ in range(20000):
        digits = "".join(rng.choice(list("0123456789"), int(rng.integers(1, 25))))
        k = int(rng.integers(0, len(digits) + 1))
        cells.append(f"{digits[:k]}.{digits[k:]}" + (f"e{int(rng.integers(-30, 30))}" if rng.random() < 0.2 else ""))
    text = "t,v\n" + "".join(f"{i},{c}\n" for i, c in enumerate(cells))
    table = read_numeric_text(Path("x.csv"), text)
    assert table is not None
    ref = np.array([float(c) for c in cells])
    assert table.column(1).tobytes() == ref.tobytes()
    pd = pytest.importorskip("pandas")
    assert pd.read_csv(io.StringIO(text))["v"].to_numpy(float).tobytes() == ref.tobytes()


def test_generic_and_tum_reads_import_no_pandas():
    code = ("import sys; from fastsim_panel.recordings import load_recording; "
            f"load_recording({str(TUM_AND_TRIP[0])!r}); load_recording({str(TUM_AND_TRIP[-1])!r}); "
            "print('PANDAS', 'pandas' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    assert "PANDAS False" in out.stdout
