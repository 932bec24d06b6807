"""Parameter tables on sheets beside the vehicle sheet, e.g. the ``Thermal`` sheet.

A parameter table has its column names in row 1, an optional units row 2 and one
parameter set per row below.  :func:`write_table_sheet` writes a :class:`Table`,
:func:`read_table` reads the rows back as :class:`TableRow` s (formulas evaluated); the
meaning of the values is the reader's business (``fastsim_panel.thermal`` for the
``Thermal`` sheet).  :func:`bundled_thermal_set_names` and :func:`thermal_sheet_names` give
the set names a vehicle's ``thermal_param_set`` may use.
"""

from __future__ import annotations

import enum
import json
import math
import os
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any, Mapping

from fastsim_panel.errors import InputError, Problem
from fastsim_panel.workbook.parse import BadValue, is_empty
from fastsim_panel.workbook.xlsx import evaluate_formulas, is_formula_cell, literal, open_xlsx

THERMAL_SHEET = "Thermal"


@dataclass(frozen=True)
class TableColumn:
    """A column of a parameter table: header name, unit (units row) and description (comment).

    Parameters
    ----------
    name : str
        Header name (row 1).
    unit : str, default "-"
        Unit of the values (units row).
    doc : str, optional
        Description (written as the header's comment).
    """

    name: str
    unit: str = "-"
    doc: str = ""


@dataclass(frozen=True)
class Table:
    """A parameter table to write: columns and one mapping (column name -> value) per row.

    Parameters
    ----------
    columns : tuple of TableColumn
        The columns, in sheet order.
    rows : tuple of mapping
        One mapping (column name -> value) per row.
    title : str, optional
        Title of the table.
    """

    columns: tuple[TableColumn, ...]
    rows: tuple[Mapping[str, Any], ...]
    title: str = ""


@dataclass(frozen=True)
class TableRow:
    """One row read from a parameter table.

    ``values`` maps header -> value (formulas evaluated, empty cells ``None``);
    ``cells`` maps header -> cell reference; ``row`` is the 1-based sheet row.

    Parameters
    ----------
    row : int
        1-based sheet row.
    values : dict of str to object
        Column name -> raw value.
    cells : dict of str to str
        Column name -> cell reference.
    """

    row: int
    values: dict[str, Any]
    cells: dict[str, str]


def write_table_sheet(ws, table: Table) -> None:
    """Fill an empty worksheet with a parameter table: names row 1, units row 2, rows from 3.

    Parameters
    ----------
    ws : openpyxl.worksheet.worksheet.Worksheet
        Empty worksheet to fill.
    table : Table
        The table to write.
    """
    from openpyxl.comments import Comment
    from openpyxl.styles import Font, PatternFill
    from openpyxl.utils import get_column_letter

    fill = PatternFill("solid", fgColor="E2EFDA")
    for i, col in enumerate(table.columns, start=1):
        head = ws.cell(1, i, col.name)
        head.font = Font(bold=True)
        head.fill = fill
        if col.doc:
            head.comment = Comment(f"{col.doc} [{col.unit}]", "fastsim_panel", width=300, height=100)
        unit = ws.cell(2, i, col.unit)
        unit.font = Font(italic=True, color="595959")
        unit.fill = fill
        longest = max([len(col.name)] + [len(str(r.get(col.name))) for r in table.rows
                                         if isinstance(r.get(col.name), str)])
        ws.column_dimensions[get_column_letter(i)].width = max(10.0, min(110.0, 0.9 * longest + 2))
    for r, values in enumerate(table.rows, start=3):
        for i, col in enumerate(table.columns, start=1):
            value = values.get(col.name)
            if isinstance(value, float) and not math.isfinite(value):
                value = None
            literal(ws.cell(r, i, value.value if isinstance(value, enum.Enum) else value))
    ws.freeze_panes = "B3"


def read_table(path: str | os.PathLike, sheet_name: str) -> list[TableRow]:
    """Rows of a parameter table (header row 1, optional units row 2), formulas evaluated.

    The reader of the table's meaning (e.g. ``thermal.params.param_set_from_mapping``)
    checks the values; this function only reads them and reports unreadable files,
    a missing sheet and formulas that cannot be evaluated (all at once).

    Parameters
    ----------
    path : str or path-like
        The workbook.
    sheet_name : str
        The sheet.

    Returns
    -------
    list of TableRow
        Non-empty rows below the header (and units row).
    """
    path = Path(path)
    return read_table_from(open_xlsx(path), path, sheet_name)


def read_table_from(wb, path: Path, sheet_name: str) -> list[TableRow]:
    """:func:`read_table` of an open openpyxl workbook ``wb`` (``path`` names it in problems).

    Parameters
    ----------
    wb : openpyxl.Workbook
        The open workbook.
    path : pathlib.Path
        Its file (named in the problems).
    sheet_name : str
        Sheet to read.
    """
    from openpyxl.utils import get_column_letter

    if sheet_name not in wb.sheetnames:
        raise InputError(Problem(f"no sheet named '{sheet_name}' (sheets: {', '.join(wb.sheetnames)})",
                                 file=str(path)))
    ws = wb[sheet_name]
    headers = {c.column: str(c.value).strip() for c in ws[1] if c.value is not None and str(c.value).strip()}
    if not headers:
        return []
    first = 2
    if ws.max_row >= 2:
        below = [ws.cell(2, c).value for c in headers]
        lead = ws.cell(2, min(headers)).value
        if (lead is None or str(lead).strip() == "-") and not any(
            isinstance(v, (int, float)) and not isinstance(v, bool) for v in below
        ):
            first = 3
    data_rows = [r for r in range(first, ws.max_row + 1)
                 if any(not is_empty(ws.cell(r, c).value) for c in headers)]
    formula_cells = [ws.cell(r, c).coordinate for r in data_rows for c in headers
                     if is_formula_cell(ws.cell(r, c))]
    evaluated = evaluate_formulas(wb, sheet_name, formula_cells) if formula_cells else {}
    problems = [Problem(str(v), file=str(path), sheet=sheet_name, cell=ref,
                        column=headers[ws[ref].column])
                for ref, v in evaluated.items() if isinstance(v, BadValue)]
    if problems:
        raise InputError(problems)
    rows = []
    for r in data_rows:
        values, cells = {}, {}
        for c, name in headers.items():
            ref = f"{get_column_letter(c)}{r}"
            raw = evaluated.get(ref, ws.cell(r, c).value)
            values[name] = None if is_empty(raw) else raw
            cells[name] = ref
        rows.append(TableRow(r, values, cells))
    return rows



def bundled_thermal_set_names() -> list[str]:
    """Names of the thermal parameter sets bundled with the package (data/thermal/param_sets.json).

    Read here as data so that this input layer can check a workbook's set names without
    importing :mod:`fastsim_panel.thermal` (which gives the sets their meaning).
    """
    text = resources.files("fastsim_panel").joinpath("data/thermal/param_sets.json").read_text("utf-8")
    return sorted(json.loads(text)["sets"])


def thermal_sheet_names(wb) -> dict[str, str]:
    """Set names defined in a workbook's Thermal sheet -> their cell (column ``name``, header row 1).

    Parameters
    ----------
    wb : openpyxl.Workbook
        The open workbook.
    """
    if THERMAL_SHEET not in wb.sheetnames:
        return {}
    ws = wb[THERMAL_SHEET]
    name_col = next((c.column for c in ws[1] if c.value is not None and str(c.value).strip() == "name"), None)
    if name_col is None:
        return {}
    out = {}
    for r in range(2, ws.max_row + 1):
        cell = ws.cell(r, name_col)
        if isinstance(cell.value, str) and cell.value.strip() and cell.value.strip() != "-":
            out.setdefault(cell.value.strip(), cell.coordinate)
    return out

