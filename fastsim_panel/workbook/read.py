"""Reading the vehicle sheet of a workbook: :func:`load_workbook` and :class:`VehicleWorkbook`.

Layout of the vehicle sheet (default name ``Vehicles``)::

    row 1   column groups (merged, filled)
    row 2   FASTSim column names          <- the header row (found by 'Scenario name')
    row 3   units                          (optional when reading)
    row 4+  one vehicle per row

The header may use current or legacy FASTSim names; formulas in input cells are
evaluated; extra sheets and unknown columns are ignored.  Every cell is checked
(:func:`~fastsim_panel.workbook.parse.parse_records`) and all problems are raised at once.
"""

from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, Mapping

from fastsim_panel import _data
from fastsim_panel.errors import InputError, Problem
from fastsim_panel.vehicle import Vehicle
from fastsim_panel.workbook import cache as wbcache
from fastsim_panel.workbook.columns import DEFAULT_SHEET, HEADER_ALIASES, NAME_COLUMN
from fastsim_panel.workbook.parse import Record, is_empty, parse_records
from fastsim_panel.workbook.tables import (
    THERMAL_SHEET,
    TableRow,
    bundled_thermal_set_names,
    read_table,
    read_table_from,
    thermal_sheet_names,
)
from fastsim_panel.workbook.xlsx import evaluate_formulas, is_formula_cell, open_xlsx


@dataclass
class VehicleWorkbook:
    """Vehicles read from a workbook.

    Parameters
    ----------
    vehicles : dict
        Vehicle name -> :class:`Vehicle`, in row order.
    path : Path
        The workbook file.
    sheet_name : str
        The vehicle sheet.
    rows : dict
        Vehicle name -> 1-based sheet row (for error reporting and editing).
    header_row : int
        Row of the column names.
    columns : dict
        Column name -> column letter in this workbook (canonical FASTSim names).
    extra_columns : list of str
        Header cells not known to the model (kept by the user, ignored here).
    sheets : list of str
        All sheet names in the workbook (other parts may read their own sheets).
    _tables : dict, optional
        Sheet name -> its rows as read with the workbook (the ``Thermal`` sheet); filled by
        the reader, not by callers.
    """

    vehicles: dict[str, Vehicle]
    path: Path
    sheet_name: str
    rows: dict[str, int]
    header_row: int = 2
    columns: dict[str, str] = dataclasses.field(default_factory=dict)
    extra_columns: list[str] = dataclasses.field(default_factory=list)
    sheets: list[str] = dataclasses.field(default_factory=list)
    #: sheet name -> its rows as read with the workbook (the Thermal sheet), so that
    #: :meth:`table` needs no second pass over the file
    _tables: dict[str, list[TableRow]] = dataclasses.field(default_factory=dict, repr=False, compare=False)

    def __getitem__(self, name: str) -> Vehicle:
        try:
            return self.vehicles[name]
        except KeyError:
            raise InputError(Problem(f"no vehicle named '{name}' (the workbook has {len(self.vehicles)}: "
                                     f"{_shortlist(self.vehicles)})", file=str(self.path),
                                     sheet=self.sheet_name)) from None

    def __len__(self) -> int:
        return len(self.vehicles)

    def names(self) -> list[str]:
        """Vehicle names in row order."""
        return list(self.vehicles)

    def cell_of(self, name: str, column: str) -> str:
        """Cell reference (e.g. ``"F7"``) of a vehicle's value in a column.

        Parameters
        ----------
        name : str
            Vehicle name.
        column : str
            Column name (canonical FASTSim name).
        """
        return f"{self.columns[column]}{self.rows[name]}"

    def table(self, sheet_name: str) -> list[TableRow]:
        """Rows of another sheet of this workbook read as a parameter table (see :func:`read_table`);
        empty when the sheet does not exist (e.g. no ``Thermal`` sheet).

        Parameters
        ----------
        sheet_name : str
            Name of the sheet.
        """
        if sheet_name not in self.sheets:
            return []
        if sheet_name in self._tables:
            return list(self._tables[sheet_name])
        return read_table(self.path, sheet_name)

    def thermal_table(self) -> list[TableRow]:
        """The raw rows of the ``Thermal`` sheet (thermal parameter sets, one per row; empty when
        the workbook has none).  :func:`fastsim_panel.thermal.use_workbook_sets` gives them meaning."""
        return self.table(THERMAL_SHEET)


def _shortlist(names: Iterable[str], n: int = 5) -> str:
    names = list(names)
    head = ", ".join(f"'{x}'" for x in names[:n])
    return head + (", ..." if len(names) > n else "")


def bundled_workbook_path() -> Path:
    """Path of the bundled vehicle workbook (package data ``fastsim_panel/data/workbooks/vehicles.xlsx``:
    the 70 FASTSim vehicles and two calibrated ones; the repository's ``workbooks/vehicles.xlsx``
    is the same file)."""
    return _data.bundled_workbook_path()



def _find_header(ws) -> int | None:
    for r in range(1, min(ws.max_row, 20) + 1):
        for cell in ws[r]:
            if isinstance(cell.value, str) and cell.value.strip() in (NAME_COLUMN, "Scenario_name"):
                return r
    return None



def load_workbook(path: str | os.PathLike | None = None, sheet_name: str | None = None, *,
                  cache: bool = True) -> VehicleWorkbook:
    """Read and check the vehicles of a workbook.

    Parameters
    ----------
    path : str or path-like, optional
        The .xlsx file; ``None`` = the bundled ``workbooks/vehicles.xlsx``.
    sheet_name : str, optional
        The vehicle sheet; default ``"Vehicles"``, or the only sheet that has a
        ``Scenario name`` header.
    cache : bool
        Reuse the parsed form of a workbook with the same bytes read before (by this
        package version; see :mod:`fastsim_panel.workbook.cache`), and keep this one.

    Returns
    -------
    VehicleWorkbook
        Each vehicle's ``thermal_param_set`` is checked against the ``Thermal`` sheet's
        names and the bundled sets; the sheet's sets take effect for runs through
        ``fastsim_panel.thermal.use_workbook_sets(wb)`` (the command line does this).

    Raises
    ------
    InputError
        With one Problem per bad cell / missing column / duplicate name, or for a
        missing, corrupt or non-xlsx file.
    """
    path = Path(path) if path is not None else bundled_workbook_path()
    key = None
    if cache and path.suffix.lower() == ".xlsx":
        try:
            key = wbcache.cache_key(path.read_bytes(), sheet_name)
        except OSError:  # missing / unreadable: open_xlsx reports it
            key = None
        cached = wbcache.load(key) if key is not None else None
        if isinstance(cached, VehicleWorkbook):
            cached.path = path
            return cached
    result = _parse_workbook(path, sheet_name)
    if key is not None:
        try:
            unchanged = wbcache.cache_key(path.read_bytes(), sheet_name) == key
        except OSError:
            unchanged = False
        if unchanged:  # not edited while it was being read
            wbcache.store(key, result)
    return result


def _parse_workbook(path: Path, sheet_name: str | None) -> VehicleWorkbook:
    wb = open_xlsx(path)
    file = str(path)
    if sheet_name is None:
        if DEFAULT_SHEET in wb.sheetnames:
            sheet_name = DEFAULT_SHEET
        else:
            candidates = [ws.title for ws in wb.worksheets if _find_header(ws) is not None]
            if len(candidates) != 1:
                raise InputError(Problem(
                    f"no sheet '{DEFAULT_SHEET}' and {'no' if not candidates else 'several'} sheets with a "
                    f"'{NAME_COLUMN}' header (sheets: {', '.join(wb.sheetnames)})", file=file))
            sheet_name = candidates[0]
    elif sheet_name not in wb.sheetnames:
        raise InputError(Problem(f"no sheet named '{sheet_name}' (sheets: {', '.join(wb.sheetnames)})", file=file))
    ws = wb[sheet_name]
    header_row = _find_header(ws)
    if header_row is None:
        raise InputError(Problem(f"no header row with a '{NAME_COLUMN}' column in the first 20 rows",
                                 file=file, sheet=sheet_name))

    from openpyxl.utils import get_column_letter

    problems: list[Problem] = []
    col_of: dict[str, int] = {}
    extra: list[str] = []
    for cell in ws[header_row]:
        if cell.value is None:
            continue
        text = str(cell.value).strip()
        col = HEADER_ALIASES.get(text)
        if col is None:
            extra.append(text)
            continue
        if col.name in col_of:
            problems.append(Problem(f"column '{col.name}' appears twice (also in column "
                                    f"{get_column_letter(col_of[col.name])})", file=file, sheet=sheet_name,
                                    cell=cell.coordinate, column=col.name))
            continue
        col_of[col.name] = cell.column

    # units row: the row below the header when its name cell is empty or '-' and nothing is numeric
    first = header_row + 1
    if first <= ws.max_row:
        below = [ws.cell(first, c).value for c in col_of.values()]
        name_below = ws.cell(first, col_of[NAME_COLUMN]).value if NAME_COLUMN in col_of else None
        if (name_below is None or str(name_below).strip() in ("-", "")) and not any(
            isinstance(v, (int, float)) and not isinstance(v, bool) for v in below
        ):
            first += 1

    data_rows = [r for r in range(first, ws.max_row + 1)
                 if any(not is_empty(ws.cell(r, c).value) for c in col_of.values())]
    formula_cells = [ws.cell(r, c).coordinate for r in data_rows for c in col_of.values()
                     if is_formula_cell(ws.cell(r, c))]
    evaluated = evaluate_formulas(wb, sheet_name, formula_cells) if formula_cells else {}

    records = []
    for r in data_rows:
        values, cells = {}, {}
        for name, c in col_of.items():
            ref = ws.cell(r, c).coordinate
            values[name] = evaluated.get(ref, ws.cell(r, c).value)
            cells[name] = ref
        records.append(Record(values, cells, row=r))
    vehicles, rows, more = parse_records(records, file=file, sheet=sheet_name, present_columns=col_of)
    problems.extend(more)
    if "thermal_param_set" in col_of:
        problems.extend(_check_thermal_set_names(path, wb, vehicles, rows, get_column_letter(col_of["thermal_param_set"]),
                                                 sheet_name))
    if not problems and not vehicles:
        problems.append(Problem("the sheet has no vehicle rows", file=file, sheet=sheet_name))
    if problems:
        raise InputError(problems)
    tables = {}
    if THERMAL_SHEET in wb.sheetnames:
        try:
            tables[THERMAL_SHEET] = read_table_from(wb, path, THERMAL_SHEET)
        except InputError:  # reported when the sheet is used (VehicleWorkbook.table reads it again)
            pass
    return VehicleWorkbook(
        vehicles=vehicles, path=path, sheet_name=sheet_name, rows={k: int(v) for k, v in rows.items()},
        header_row=header_row, columns={n: get_column_letter(c) for n, c in col_of.items()},
        extra_columns=extra, sheets=list(wb.sheetnames), _tables=tables,
    )



def _check_thermal_set_names(path: Path, wb, vehicles: Mapping[str, Vehicle], rows: Mapping[str, int | None],
                             letter: str, sheet: str) -> list[Problem]:
    """Every ``thermal_param_set`` must name a Thermal-sheet row or a bundled set."""
    known = set(thermal_sheet_names(wb)) | set(bundled_thermal_set_names())
    problems = []
    for name, veh in vehicles.items():
        if veh.thermal_param_set is not None and veh.thermal_param_set not in known:
            problems.append(Problem(
                f"unknown thermal parameter set '{veh.thermal_param_set}'; known: the '{THERMAL_SHEET}' sheet's "
                f"names and the bundled sets ({_shortlist(sorted(known), 12)})",
                file=str(path), sheet=sheet, cell=f"{letter}{rows[name]}", column="thermal_param_set"))
    return problems

