"""Reading a recording file into a table of raw cells, with located errors.

A delimited file whose every cell is a plain decimal number is read by numpy into float columns
(:func:`read_numeric_text`: no pandas import, the common case of a generic or TUM trip); any
other file (text, empty or missing-word cells, quotes, a units row, ragged rows, a workbook) is
read by pandas into a DataFrame of raw cells.
"""

from __future__ import annotations

import csv
import io
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from fastsim_panel.errors import InputError, Problem

if TYPE_CHECKING:
    import pandas as pd

#: cell texts read as a missing value (compared in lower case, stripped)
MISSING_WORDS = ("", "nan", "na", "n/a", "null", "none", "-")
_NA_VALUES = sorted({w for m in MISSING_WORDS for w in (m, m.upper(), m.capitalize())})


@dataclass
class Table:
    """Raw cells of a recording file: the header as written and one column per header.

    The cells are a pandas DataFrame (``frame``), or, for a file of plain numbers, float arrays
    (``numbers``, :func:`read_numeric_text`; ``frame`` is then None).
    """

    path: str
    header: list[str]
    frame: pd.DataFrame | None  # columns in header order (positional access only)
    sheet: str | None = None
    first_row: int = 2  # file line / sheet row of the first data row
    note: str | None = None  # how the header was found, when not from the file's first line
    numbers: list[np.ndarray] | None = None  # float columns when frame is None

    def column(self, j: int) -> pd.Series | np.ndarray:
        return self.numbers[j] if self.frame is None else self.frame.iloc[:, j]

    @property
    def n_rows(self) -> int:
        return len(self.numbers[0]) if self.frame is None else int(self.frame.shape[0])

    def where(self, j: int, k: int | None = None) -> dict:
        """Location of column ``j`` (and data row ``k``) for a :class:`Problem`."""
        if self.sheet is not None:
            from openpyxl.utils import get_column_letter

            cell = None if k is None else f"{get_column_letter(j + 1)}{k + self.first_row}"
            return dict(file=self.path, sheet=self.sheet, cell=cell, column=self.header[j])
        return dict(file=self.path, column=self.header[j], row=None if k is None else k + self.first_row)


def decode(raw: bytes) -> str:
    """Text of a file: UTF-8 (with or without BOM), else latin-1."""
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError:
        text = raw.decode("latin-1")
    return text.lstrip("\ufeff")


def first_line(text: str) -> str:
    return text.split("\n", 1)[0].rstrip("\r")


def split_line(line: str, sep: str) -> list[str]:
    """Fields of one delimited line (quotes honoured)."""
    return next(csv.reader([line], delimiter=sep)) if line else []


def sniff_separator(line: str) -> str:
    return max([",", ";", "\t"], key=line.count)


def read_text(path: Path, text: str | None = None, header: list[str] | None = None) -> Table:
    """A delimited text file as a :class:`Table`.

    Parameters
    ----------
    path : Path
        The file.
    text : str, optional
        Its decoded text (read from ``path`` if not given).
    header : list of str, optional
        Column names for a file without a header line (a logger's continuation file); the
        first line is then data.
    """
    if text is None:
        text = decode(path.read_bytes())
    first = first_line(text)
    if not first.strip():
        raise InputError(Problem("file is empty or has no header line", file=str(path), row=1))
    sep = sniff_separator(first)
    names = list(header) if header is not None else split_line(first, sep)
    skip = 0 if header is not None else 1
    notes = [] if header is None else [f"no header line: read with the known layout of {len(names)} columns"]
    import pandas as pd

    try:
        df = _read_csv(text, sep, skip, len(names))
    except pd.errors.ParserError as exc:
        wider = _widest_row(text, sep)
        if "Expected" not in str(exc) or wider <= len(names):
            raise InputError(Problem(f"cannot parse as a delimited table: {_last_line(exc)}", file=str(path))) from None
        # a logger that added columns during the file (an app update): the extra cells have no name
        notes.append(f"some rows have {wider} fields, the header {len(names)}: the extra cells are ignored")
        names += [""] * (wider - len(names))
        df = _read_csv(text, sep, skip, len(names))
    except (UnicodeDecodeError, ValueError) as exc:
        raise InputError(Problem(f"cannot parse as a delimited table: {_last_line(exc)}", file=str(path))) from None
    return Table(str(path), [str(h) for h in names], df, first_row=1 if header is not None else 2,
                 note="; ".join(notes) or None)


#: the only bytes of a data row :func:`read_numeric_text` reads (besides the separator)
_PLAIN_NUMBER_BYTES = b"0123456789.+-eE\r\n"


def read_numeric_text(path: Path, text: str) -> Table | None:
    """A delimited text file of plain numbers as a :class:`Table` of float columns, else None.

    Taken when every data row holds, between the separators, only decimal numbers (digits, sign,
    point, exponent) or nothing: the same values as the pandas read of :func:`read_text` (both
    parse a plain decimal into the nearest double; an empty cell is NaN, a missing value, in
    both), without importing pandas.  None for anything else (a missing word such as ``-`` or
    ``NA``, text, quotes, spaces, ragged rows, no data row): :func:`read_text` then reads the
    file and reports what it finds.

    Parameters
    ----------
    path : Path
        The file (for messages).
    text : str
        Its decoded text, the header on the first line.
    """
    first = first_line(text)
    body = text.split("\n", 1)[1] if "\n" in text else ""
    if not first.strip() or not body.strip():
        return None
    sep = sniff_separator(first)
    try:
        if body.encode("ascii").translate(None, _PLAIN_NUMBER_BYTES + sep.encode("ascii")):
            return None  # some other character
    except UnicodeEncodeError:
        return None
    names = split_line(first, sep)
    try:
        values = np.loadtxt(io.StringIO(_nan_for_empty_cells(body, sep)), delimiter=sep, comments=None, dtype=float, ndmin=2)
    except ValueError:  # "1-2", "e", an empty cell, a row of another width
        return None
    if values.shape[0] == 0 or values.shape[1] != len(names):
        return None
    columns = [np.ascontiguousarray(values[:, j]) for j in range(values.shape[1])]
    return Table(str(path), [str(h) for h in names], None, numbers=columns)


def _nan_for_empty_cells(body: str, sep: str) -> str:
    """The rows with ``nan`` written into every empty cell (a line without any text stays blank)."""
    if sep + sep in body:
        body = body.replace(sep + sep, f"{sep}nan{sep}").replace(sep + sep, f"{sep}nan{sep}")
    for a, b in (("\n" + sep, f"\nnan{sep}"), (sep + "\r", f"{sep}nan\r"), (sep + "\n", f"{sep}nan\n")):
        if a in body:
            body = body.replace(a, b)
    if body.startswith(sep):
        body = "nan" + body
    if body.endswith(sep):
        body += "nan"
    return body


def _read_csv(text: str, sep: str, skip: int, n_names: int) -> pd.DataFrame:
    import pandas as pd

    return pd.read_csv(io.StringIO(text), sep=sep, header=None, skiprows=skip, names=range(n_names),
                       index_col=False, na_values=_NA_VALUES, keep_default_na=False, skip_blank_lines=True,
                       skipinitialspace=True, low_memory=False)


def _widest_row(text: str, sep: str) -> int:
    return max((len(r) for r in csv.reader(io.StringIO(text), delimiter=sep)), default=0)


def _last_line(exc: Exception) -> str:
    return str(exc).strip().splitlines()[-1] if str(exc).strip() else type(exc).__name__


def read_xlsx(path: Path, sheet: str | None) -> Table:
    """The first (or the named) sheet of a workbook as a :class:`Table`."""
    import openpyxl

    try:
        wb = openpyxl.load_workbook(path, read_only=True, data_only=True)
    except Exception as exc:  # openpyxl raises many types for a corrupt file
        raise InputError(Problem(f"cannot open as an Excel workbook: {exc}", file=str(path))) from None
    try:
        if sheet is not None and sheet not in wb.sheetnames:
            raise InputError(Problem(f"no sheet {sheet!r} (sheets: {', '.join(wb.sheetnames)})", file=str(path)))
        ws = wb[sheet] if sheet is not None else wb.worksheets[0]
        rows = [list(r) for r in ws.iter_rows(values_only=True)]
    finally:
        wb.close()
    if not rows or all(c is None for c in rows[0]):
        raise InputError(Problem("sheet is empty or has no header row", file=str(path), sheet=ws.title, row=1))
    header = ["" if c is None else str(c) for c in rows[0]]
    while rows and len(rows) > 1 and all(c is None for c in rows[-1]):
        rows.pop()
    data = [[(r[j] if j < len(r) else None) for j in range(len(header))] for r in rows[1:]]
    import pandas as pd

    frame = pd.DataFrame(data, columns=range(len(header)), dtype=object)
    return Table(str(path), header, frame, sheet=ws.title)


def to_float(col: pd.Series | np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Floats, a mask of missing cells (empty, NaN, ``-``, ...) and a mask of unparsable text."""
    if isinstance(col, np.ndarray) and col.dtype == float:  # a column of read_numeric_text
        return col, ~np.isfinite(col), np.zeros(len(col), bool)
    import pandas as pd

    if pd.api.types.is_numeric_dtype(col.dtype) and not pd.api.types.is_bool_dtype(col.dtype):
        out = col.to_numpy(dtype=float, na_value=np.nan)
        return out, ~np.isfinite(out), np.zeros(len(out), bool)
    out = pd.to_numeric(col, errors="coerce").to_numpy(dtype=float, na_value=np.nan)
    nan = np.flatnonzero(np.isnan(out))
    missing = ~np.isfinite(out)
    bad = np.zeros(len(out), bool)
    if nan.size:
        orig = col.iloc[nan]
        empty = orig.isna().to_numpy() | orig.astype(str).str.strip().str.lower().isin(MISSING_WORDS).to_numpy()
        isbool = orig.map(lambda v: isinstance(v, (bool, np.bool_))).to_numpy(bool)
        bad[nan[~empty | isbool]] = True
        missing[nan[~empty | isbool]] = False
    return out, missing, bad


def timestamps_s(col: pd.Series) -> np.ndarray | None:
    """Seconds since the first of a column of date-time stamps, or None if they are not all stamps."""
    import datetime as _dt

    import pandas as pd

    values: list[Any] = col.tolist()
    if all(isinstance(v, _dt.datetime) for v in values):
        stamps = pd.to_datetime(pd.Series(values))
    else:
        try:
            stamps = pd.to_datetime(col.astype(str).str.strip(), errors="raise", format="mixed")
        except (ValueError, TypeError, OverflowError):
            return None
    if stamps.isna().any():
        return None
    return ((stamps - stamps.iloc[0]).dt.total_seconds()).to_numpy(float)


_UNIT_WORDS = {"s", "sec", "m/s", "mph", "km/h", "kmh", "kw", "w", "v", "a", "%", "-", "degc", "°c", "c",
               "m", "g/s", "cc/s", "ml/s", "kwh", "rpm", "nm"}


def merge_units_row(table: Table, notes: list[str]) -> None:
    """A second header row of units (``s``, ``km/h``, ``kW``, ...) is folded into the names.

    ``time`` over ``s`` becomes ``time [s]`` (-> ``time_s``), ``speed`` over ``km/h``
    ``speed [km/h]`` (-> ``speed_kmh``).  Detected when no cell of the first data
    row is a number and at least one is a known unit word.
    """
    if table.frame is None or table.n_rows == 0 or table.frame.shape[1] == 0:
        return  # numbers only (read_numeric_text): the first row is data
    import pandas as pd

    first = table.frame.iloc[0]
    texts = ["" if (v is None or (isinstance(v, float) and np.isnan(v))) else str(v).strip() for v in first]
    vals, _, _ = to_float(pd.Series(list(first), dtype=object))
    if np.isfinite(vals).any():
        return  # some cell is a number: a data row
    if not any(t.lower().strip("[]()") in _UNIT_WORDS for t in texts):
        return
    table.header = [f"{h} [{t.strip('[]()')}]" if t else h for h, t in zip(table.header, texts, strict=True)]
    table.frame = table.frame.iloc[1:].reset_index(drop=True)
    table.first_row += 1
    notes.append("second header row read as units")
