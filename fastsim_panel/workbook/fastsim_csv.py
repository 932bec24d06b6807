"""FASTSim 2 vehicle CSV files: the vehicle database layout and single-vehicle files.

:func:`read_fastsim_csv` maps FASTSim's column or parameter names (current snake_case
and legacy camelCase) through the workbook's column table
(:data:`~fastsim_panel.workbook.columns.HEADER_ALIASES`) and checks the values like a
workbook (:func:`~fastsim_panel.workbook.parse.parse_records`).

References
----------
FASTSim 2 ``FASTSim_py_veh_db.csv``, ``resources/vehdb/*.csv`` and the vehicle loader's
``*_peak_eff_override`` handling (``fastsim/vehicle.py``), NREL, Apache-2.0.
"""

from __future__ import annotations

import io
import os
from pathlib import Path
from typing import Any

from fastsim_panel.errors import InputError, Problem
from fastsim_panel.vehicle import Vehicle
from fastsim_panel.workbook.columns import COLUMN_BY_NAME, HEADER_ALIASES, NAME_COLUMN, Column
from fastsim_panel.workbook.parse import (
    BadValue,
    Record,
    as_number,
    format_array,
    is_empty,
    parse_array,
    parse_records,
)

#: FASTSim's optional peak-efficiency overrides (single-vehicle files): name -> efficiency map column
_PEAK_OVERRIDES = {
    "fc_peak_eff_override": "fc_eff_map", "fcPeakEffOverride": "fc_eff_map",
    "mc_peak_eff_override": "mc_eff_map", "mcPeakEffOverride": "mc_eff_map",
}


def _read_csv_rows(path: Path) -> list[list[str]]:
    import csv

    if not path.exists():
        raise InputError(Problem("file not found", file=str(path)))
    if path.is_dir():
        raise InputError(Problem("is a directory, expected a FASTSim vehicle .csv file", file=str(path)))
    try:
        text = path.read_text(encoding="utf-8-sig")
    except UnicodeDecodeError:
        try:
            text = path.read_text(encoding="latin-1")
        except OSError as exc:
            raise InputError(Problem(f"cannot read the file ({exc})", file=str(path))) from None
    except OSError as exc:
        raise InputError(Problem(f"cannot read the file ({exc})", file=str(path))) from None
    if "\x00" in text:
        raise InputError(Problem("not a text CSV file (binary content)", file=str(path)))
    try:
        return list(csv.reader(io.StringIO(text)))
    except csv.Error as exc:
        raise InputError(Problem(f"not a readable CSV file ({exc})", file=str(path))) from None


def _apply_peak_overrides(rec: Record, overrides: dict[str, tuple[Any, int | None]], file: str) -> list[Problem]:
    """Scale an efficiency map so its peak equals FASTSim's ``*_peak_eff_override``."""
    problems = []
    for key, (raw, line) in overrides.items():
        map_col = _PEAK_OVERRIDES[key]
        if is_empty(raw) or str(raw).strip() == "-1":
            continue
        where = dict(file=file, column=key, row=line)
        try:
            peak = as_number(raw)
        except BadValue as exc:
            problems.append(Problem(str(exc), **where))
            continue
        if not 0.0 < peak < 1.0:
            problems.append(Problem(f"peak efficiency override must be in (0, 1), got {peak:g}", **where))
            continue
        raw_map = rec.values.get(map_col)
        if is_empty(raw_map):
            problems.append(Problem(f"a peak efficiency override needs an explicit {map_col} to scale "
                                    f"(write the scaled map into {map_col} instead)", **where))
            continue
        try:
            emap = parse_array(raw_map, COLUMN_BY_NAME[map_col])
        except BadValue:
            continue  # reported when the record is parsed
        rec.values[map_col] = format_array(e * peak / max(emap) for e in emap)
    return problems


def read_fastsim_csv(path: str | os.PathLike) -> tuple[dict[str, Vehicle], list[Problem]]:
    """Read a FASTSim 2 vehicle CSV file.

    Two layouts are recognised:

    * the vehicle database (``FASTSim_py_veh_db.csv``): a header row of column names
      and one vehicle per row;
    * a single-vehicle file (``vehdb/*.csv``): rows ``Category, Param Name, Param
      Value, Comments``.

    Current snake_case and legacy camelCase FASTSim names are accepted.  FASTSim's
    ``fc_peak_eff_override`` / ``mc_peak_eff_override`` (``-1`` or empty = none) scale
    the given efficiency map to that peak, as FASTSim does.  Unknown parameter names
    are problems (FASTSim rejects them too).

    Parameters
    ----------
    path : str or path-like
        The CSV file.

    Returns
    -------
    vehicles : dict
        Name -> Vehicle, in file order.
    problems : list of Problem
        Every problem (file, row, column and rule); vehicles with problems are left out.
    """
    path = Path(path)
    file = str(path)
    rows = _read_csv_rows(path)
    rows = [r for r in rows if any(c.strip() for c in r)]
    if not rows:
        raise InputError(Problem("the file is empty", file=file))
    header = [c.strip() for c in rows[0]]
    problems: list[Problem] = []
    records: list[Record] = []
    if len(header) >= 3 and header[1] == "Param Name" and header[2] == "Param Value":
        values: dict[str, Any] = {}
        col_rows: dict[str, int] = {}
        labels: dict[str, str] = {}
        overrides: dict[str, tuple[Any, int | None]] = {}
        for line, r in enumerate(rows[1:], start=2):
            if len(r) < 2 or not r[1].strip():
                continue
            name = r[1].strip()
            value = r[2] if len(r) > 2 else ""
            if name in _PEAK_OVERRIDES:
                overrides[name] = (value, line)
                continue
            col = HEADER_ALIASES.get(name)
            if col is None:
                problems.append(Problem(f"unknown FASTSim parameter '{name}'", file=file, column=name, row=line))
                continue
            if col.name in values:
                problems.append(Problem(f"parameter '{name}' given twice (also in row {col_rows[col.name]})",
                                        file=file, column=name, row=line))
                continue
            values[col.name] = value
            col_rows[col.name] = line
            labels[col.name] = name
        rec = Record(values, {}, row=None, column_rows=col_rows, labels=labels)
        problems += _apply_peak_overrides(rec, overrides, file)
        records.append(rec)
        present = set(values)
    else:
        cols: list[Column | None] = []
        seen: dict[str, int] = {}
        override_idx: dict[str, int] = {}
        for i, name in enumerate(header):
            if name in _PEAK_OVERRIDES:
                override_idx[name] = i
                cols.append(None)
                continue
            col = HEADER_ALIASES.get(name)
            if col is None:
                if name:
                    problems.append(Problem(f"unknown FASTSim column '{name}'", file=file, column=name, row=1))
                cols.append(None)
            elif col.name in seen:
                problems.append(Problem(f"column '{name}' appears twice", file=file, column=name, row=1))
                cols.append(None)
            else:
                seen[col.name] = i
                cols.append(col)
        if NAME_COLUMN not in seen:
            raise InputError(problems + [Problem(
                f"not a FASTSim vehicle file: no '{NAME_COLUMN}' column (database layout) and no "
                "'Param Name,Param Value' header (single-vehicle layout)", file=file, row=1)])
        for line, r in enumerate(rows[1:], start=2):
            values = {c.name: (r[i] if i < len(r) else "") for i, c in enumerate(cols) if c is not None}
            rec = Record(values, {}, row=line, labels={c.name: header[i] for i, c in enumerate(cols) if c})
            problems += _apply_peak_overrides(
                rec, {k: (r[i] if i < len(r) else "", line) for k, i in override_idx.items()}, file)
            records.append(rec)
        present = set(seen)
    vehicles, _rows, more = parse_records(records, file=file, present_columns=present)
    return vehicles, problems + more

