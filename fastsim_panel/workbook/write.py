"""Writing vehicle workbooks: the styled vehicle sheet, parameter sheets, atomic saving.

:func:`vehicle_to_row` turns a Vehicle into workbook values (the inverse of the reader's
parsing, exact round trip); :func:`write_vehicle_sheet` fills a sheet with the group row,
header (with a description of each column as a comment), units row, drop-downs and range
checks; :func:`build_workbook` assembles a workbook (optionally from a template) and
:func:`write_workbook` saves it through :func:`save_atomic`
(:func:`fastsim_panel._io.atomic_write`).
"""

from __future__ import annotations

import datetime as _dt
import enum
import math
import os
from pathlib import Path
from typing import Any, Iterable, Mapping

from fastsim_panel._io import atomic_write
from fastsim_panel.errors import InputError, Problem
from fastsim_panel.vehicle import Vehicle
from fastsim_panel.workbook.columns import ANY, COLUMNS, DEFAULT_SHEET, NAME_COLUMN, Column, Kind
from fastsim_panel.workbook.parse import format_array
from fastsim_panel.workbook.tables import Table, write_table_sheet
from fastsim_panel.workbook.xlsx import literal, open_xlsx


def _from_si(x: float, to_si: float) -> float | int:
    """Workbook value of an SI value: the shortest decimal that reads back to exactly ``x``.

    ``60 mph`` is stored as 26.8224 m/s and written back as 60, not 60.00000000000001.
    openpyxl writes numbers with 16 significant digits, so a value that needs 17 comes
    back within 6e-16 relative (all decimal inputs typed by users come back exactly).
    """
    y = x / to_si
    candidates = [float(f"{y:.{digits}g}") for digits in (12, 15, 16)]
    exact = [c for c in candidates if c * to_si == x]
    y = exact[0] if exact else candidates[-1]
    return int(y) if y.is_integer() and abs(y) < 1e15 else y



def vehicle_to_row(vehicle: Vehicle) -> dict[str, Any]:
    """Workbook row of a vehicle: column name -> cell value in workbook units.

    ``None`` means an empty cell.  ``selection`` is left ``None`` (numbered on save).

    Parameters
    ----------
    vehicle : Vehicle
        The vehicle.

    Returns
    -------
    dict
        Column name -> value (str, float, int, bool or None), in :data:`COLUMNS` order.
    """
    row: dict[str, Any] = {}
    for col in COLUMNS:
        if col.field is None:
            row[col.name] = None
            continue
        if col.field.startswith("validation."):
            value = getattr(vehicle.validation, col.field.split(".", 1)[1])
        else:
            value = getattr(vehicle, col.field)
        if value is None:
            row[col.name] = None
        elif isinstance(value, enum.Enum):
            row[col.name] = value.value
        elif isinstance(value, bool):
            row[col.name] = value
        elif col.kind is Kind.ARRAY:
            row[col.name] = format_array(value)
        elif col.kind is Kind.TEXT:
            row[col.name] = str(value)
        elif col.kind is Kind.INT:
            row[col.name] = int(value)
        elif col.to_si != 1.0:
            row[col.name] = _from_si(value, col.to_si)
        else:
            row[col.name] = int(value) if float(value).is_integer() and abs(value) < 1e15 else float(value)
    return row



GROUP_FILLS = {  # light, print-friendly fills per group (ARGB without alpha)
    "vehicle": "DDEBF7", "fuel storage": "FCE4D6", "fuel converter": "F8CBAD",
    "motor": "E2EFDA", "battery": "C6E0B4", "wheels": "EDEDED", "hybrid controls": "FFF2CC",
    "misc": "D9D9D9", "validation": "D9E1F2",
}
GROUP_TITLES = {
    "vehicle": "Vehicle", "fuel storage": "Fuel storage", "fuel converter": "Fuel converter",
    "motor": "Motor", "battery": "Battery (ESS)", "wheels": "Wheels",
    "hybrid controls": "Hybrid controls", "misc": "Misc.", "validation": "Validation (EPA label, 0-60)",
}
_SPARE_ROWS = 200  # rows below the data that get the drop-downs / validation too


def _number_format(col: Column) -> str:
    if col.kind in (Kind.ARRAY, Kind.TEXT, Kind.CHOICE):
        return "@"
    if col.kind is Kind.INT:
        return "0"
    return "General"


def _width(col: Column) -> float:
    if col.name == NAME_COLUMN:
        return 42
    if col.kind is Kind.ARRAY:
        return 40
    return max(9.0, min(24.0, 0.9 * len(col.name) + 2))


def _add_validation(ws, col: Column, letter: str, first: int, last: int) -> None:
    from openpyxl.worksheet.datavalidation import DataValidation

    ref = f"{letter}{first}:{letter}{last}"
    if col.choices:
        dv = DataValidation(type="list", formula1='"' + ",".join(col.choices) + '"', allow_blank=not col.required,
                            showErrorMessage=True, errorTitle=col.name,
                            error=f"{col.name}: choose one of {', '.join(col.choices)}")
    elif col.kind in (Kind.FLOAT, Kind.INT) and (col.rule.lo != -math.inf or col.rule.hi != math.inf):
        lo, hi = col.rule.lo, col.rule.hi
        kind = "whole" if col.kind is Kind.INT else "decimal"
        if hi == math.inf:
            dv = DataValidation(type=kind, operator="greaterThan" if col.rule.lo_open else "greaterThanOrEqual",
                                formula1=f"{lo:g}")
        else:
            dv = DataValidation(type=kind, operator="between", formula1=f"{lo:g}", formula2=f"{hi:g}")
        dv.allow_blank = True
        dv.showErrorMessage = True
        dv.errorTitle = col.name
        dv.error = f"{col.name} [{col.unit}] must be {col.rule.describe()}"
    else:
        return
    ws.add_data_validation(dv)
    dv.add(ref)


def write_vehicle_sheet(ws, vehicles: Iterable[Vehicle]) -> None:
    """Fill an empty worksheet with the styled vehicle table (group row, header, units, rows).

    Parameters
    ----------
    ws : openpyxl.worksheet.worksheet.Worksheet
        Empty worksheet to fill.
    vehicles : iterable of Vehicle
        Vehicles, one row each (workbook units, see the column reference).
    """
    from openpyxl.comments import Comment
    from openpyxl.styles import Alignment, Border, Font, PatternFill, Side
    from openpyxl.utils import get_column_letter

    vehicles = list(vehicles)
    thin = Side(style="thin", color="A6A6A6")
    # group row (merged per run of same group)
    start = 1
    for i, col in enumerate(COLUMNS, start=1):
        nxt = COLUMNS[i].group if i < len(COLUMNS) else None
        if nxt != col.group:
            cell = ws.cell(1, start, GROUP_TITLES[col.group])
            if i > start:
                ws.merge_cells(start_row=1, start_column=start, end_row=1, end_column=i)
            cell.font = Font(bold=True)
            cell.alignment = Alignment(horizontal="center")
            for c in range(start, i + 1):
                ws.cell(1, c).fill = PatternFill("solid", fgColor=GROUP_FILLS[col.group])
            start = i + 1
    for i, col in enumerate(COLUMNS, start=1):
        letter = get_column_letter(i)
        fill = PatternFill("solid", fgColor=GROUP_FILLS[col.group])
        head = ws.cell(2, i, col.name)
        head.font = Font(bold=True)
        head.fill = fill
        head.border = Border(bottom=thin)
        head.alignment = Alignment(horizontal="center")
        req = "required" if col.required else "optional (may be empty)"
        rng = f"; allowed: {col.rule.describe()}" if col.kind in (Kind.FLOAT, Kind.INT, Kind.ARRAY) and col.rule is not ANY else ""
        choices = f"; one of {', '.join(col.choices)}" if col.choices else ""
        legacy = f"\nFASTSim legacy name: {col.legacy}" if col.legacy else ""
        head.comment = Comment(f"{col.doc} [{col.unit}]\n{req}{rng}{choices}{legacy}", "fastsim_panel",
                               width=320, height=140)
        unit = ws.cell(3, i, col.unit)
        unit.font = Font(italic=True, color="595959")
        unit.fill = fill
        unit.alignment = Alignment(horizontal="center")
        ws.column_dimensions[letter].width = _width(col)
        for r in range(4, 4 + max(len(vehicles), 1)):
            ws.cell(r, i).number_format = _number_format(col)
        _add_validation(ws, col, letter, 4, 4 + len(vehicles) + _SPARE_ROWS)
    from openpyxl.utils.exceptions import IllegalCharacterError

    bad: list[Problem] = []
    for n, vehicle in enumerate(vehicles, start=1):
        row = vehicle_to_row(vehicle)
        row["selection"] = n
        r = 3 + n
        for i, col in enumerate(COLUMNS, start=1):
            try:
                literal(ws.cell(r, i, row[col.name]))
            except IllegalCharacterError:
                bad.append(Problem(f"vehicle {vehicle.name!r}: text contains control characters that Excel "
                                   "cannot store", sheet=ws.title, cell=f"{get_column_letter(i)}{r}",
                                   column=col.name))
    if bad:
        raise InputError(bad)
    ws.freeze_panes = "C4"
    ws.sheet_view.zoomScale = 90
    # filter arrows on the units row: sorting then moves only vehicle rows (row 4 on)
    ws.auto_filter.ref = f"A3:{get_column_letter(len(COLUMNS))}{3 + max(len(vehicles), 1)}"


def save_atomic(wb, path: str | os.PathLike, overwrite: bool = False) -> Path:
    """Save an openpyxl workbook to ``path`` atomically (:func:`fastsim_panel._io.atomic_write`).

    Parameters
    ----------
    wb : openpyxl.Workbook
        The workbook to save.
    path : str or path-like
        The ``.xlsx`` file (``.xlsm`` would need its macros kept and is not supported).
    overwrite : bool
        Allow replacing an existing file.

    Returns
    -------
    Path
        The written file.

    Raises
    ------
    InputError
        If ``path`` exists and ``overwrite`` is false, its folder does not exist, or it does
        not end in ``.xlsx``.
    """
    return atomic_write(path, wb.save, overwrite=overwrite, suffixes=(".xlsx",))


_FIXED_TIME = _dt.datetime(2026, 1, 1)


def build_workbook(
    vehicles: Iterable[Vehicle] | Mapping[str, Vehicle],
    template: str | os.PathLike | None = None,
    sheet_name: str = DEFAULT_SHEET,
    tables: Mapping[str, Table] | None = None,
):
    """An in-memory vehicle workbook (what :func:`write_workbook` saves).

    Parameters
    ----------
    vehicles : iterable of Vehicle, or dict name -> Vehicle
        One per row in the given order.  Names must be unique.
    template : str or path-like, optional
        A workbook whose other sheets (values, formulas, validation, comments) are kept;
        its vehicle sheet is replaced by the new table (at the same position).
    sheet_name : str
        Name of the vehicle sheet.
    tables : dict, optional
        Extra parameter sheets, sheet name -> :class:`Table` (e.g. ``Thermal``); a sheet of
        the same name in ``template`` is replaced.

    Returns
    -------
    openpyxl.Workbook
        With the vehicle sheet active.

    Raises
    ------
    InputError
        Duplicate vehicle names, text Excel cannot store, or an unreadable ``template``.
    """
    import openpyxl

    vehicles = list(vehicles.values()) if isinstance(vehicles, Mapping) else list(vehicles)
    seen: set[str] = set()
    dupes = [v.name for v in vehicles if v.name in seen or seen.add(v.name)]
    if dupes:
        raise InputError([Problem(f"duplicate vehicle name '{n}'", column=NAME_COLUMN) for n in dupes])
    if template is not None:
        wb = open_xlsx(Path(template))
        index = None
        if sheet_name in wb.sheetnames:
            index = wb.sheetnames.index(sheet_name)
            del wb[sheet_name]
        ws = wb.create_sheet(sheet_name, index)
    else:
        wb = openpyxl.Workbook()
        ws = wb.active
        ws.title = sheet_name
        wb.properties.creator = "fastsim_panel"
        wb.properties.created = _FIXED_TIME
        wb.properties.modified = _FIXED_TIME
    write_vehicle_sheet(ws, vehicles)
    for title, table in (tables or {}).items():
        index = None
        if title in wb.sheetnames:
            index = wb.sheetnames.index(title)
            del wb[title]
        write_table_sheet(wb.create_sheet(title, index), table)
    wb.active = wb.sheetnames.index(sheet_name)
    return wb


def write_workbook(
    vehicles: Iterable[Vehicle] | Mapping[str, Vehicle],
    path: str | os.PathLike,
    template: str | os.PathLike | None = None,
    overwrite: bool = False,
    sheet_name: str = DEFAULT_SHEET,
    tables: Mapping[str, Table] | None = None,
) -> Path:
    """Write vehicles as a vehicle workbook (atomically).

    Parameters
    ----------
    vehicles : iterable of Vehicle, or dict name -> Vehicle
        Written one per row in the given order.  Names must be unique.
    path : str or path-like
        New .xlsx file.  An existing file is refused unless ``overwrite`` is true.
    template : str or path-like, optional
        A workbook whose other sheets are kept (see :func:`build_workbook`).
    overwrite : bool
        Allow replacing an existing ``path``.
    sheet_name : str
        Name of the vehicle sheet.
    tables : dict, optional
        Extra parameter sheets, sheet name -> :class:`Table` (e.g. ``Thermal``).

    Returns
    -------
    Path
        The written file.
    """
    wb = build_workbook(vehicles, template=template, sheet_name=sheet_name, tables=tables)
    return save_atomic(wb, path, overwrite=overwrite)
