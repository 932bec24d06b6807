"""The vehicle workbook: read, check and write vehicles as Excel (.xlsx) rows.

The workbook mirrors the FASTSim 2 vehicle database / Excel tool: one vehicle per
row, FASTSim's column names in a header row, a group row above it and a units row
below it, a short description of every column as a cell comment.  Column names
never leave this package: :data:`COLUMNS` is the one explicit table that maps each
workbook column onto a :class:`fastsim_panel.vehicle.Vehicle` field (or a field of
its :class:`~fastsim_panel.vehicle.ValidationTargets`) with its unit conversion.

Reading checks every cell (type, range, cross-field rules) and reports every
problem at once as :class:`fastsim_panel.errors.InputError`, each
:class:`~fastsim_panel.errors.Problem` naming file, sheet, cell, column and rule.
Formulas in input cells are evaluated headlessly with the ``formulas`` package.
Extra sheets and extra (unknown) columns are ignored.

Modules
-------
:mod:`~fastsim_panel.workbook.columns`
    The column table (:data:`COLUMNS`): column name, Vehicle field, unit, kind, range.
:mod:`~fastsim_panel.workbook.parse`
    Cell parsing and the cross-field rules; raw records into Vehicles with every problem.
:mod:`~fastsim_panel.workbook.xlsx`
    Opening .xlsx files (:func:`open_xlsx`) and evaluating their formulas.
:mod:`~fastsim_panel.workbook.read`
    The vehicle sheet: :func:`load_workbook`, :class:`VehicleWorkbook`, the bundled workbook.
:mod:`~fastsim_panel.workbook.fastsim_csv`
    FASTSim 2 vehicle CSV files (:func:`read_fastsim_csv`).
:mod:`~fastsim_panel.workbook.write`
    Writing: :func:`vehicle_to_row`, :func:`write_vehicle_sheet`, :func:`write_workbook`,
    :func:`save_atomic`.
:mod:`~fastsim_panel.workbook.tables`
    Parameter tables on other sheets (the ``Thermal`` sheet): :func:`read_table`,
    :func:`write_table_sheet`.

References
----------
FASTSim 2 vehicle database ``FASTSim_py_veh_db.csv`` and vehicle loader
(``fastsim/vehicle.py``), NREL, Apache-2.0.
"""

from fastsim_panel.workbook.columns import (
    COLUMN_BY_NAME,
    COLUMNS,
    DEFAULT_SHEET,
    GROUP_ORDER,
    HEADER_ALIASES,
    NAME_COLUMN,
    Column,
    Kind,
    Range,
)
from fastsim_panel.workbook.fastsim_csv import read_fastsim_csv
from fastsim_panel.workbook.parse import Record, parse_records
from fastsim_panel.workbook.read import (
    VehicleWorkbook,
    bundled_workbook_path,
    load_workbook,
)
from fastsim_panel.workbook.tables import (
    THERMAL_SHEET,
    Table,
    TableColumn,
    TableRow,
    bundled_thermal_set_names,
    read_table,
    write_table_sheet,
)
from fastsim_panel.workbook.write import (
    build_workbook,
    save_atomic,
    vehicle_to_row,
    write_vehicle_sheet,
    write_workbook,
)
from fastsim_panel.workbook.xlsx import open_xlsx, sheet_content

__all__ = [
    "COLUMNS",
    "COLUMN_BY_NAME",
    "Column",
    "DEFAULT_SHEET",
    "GROUP_ORDER",
    "HEADER_ALIASES",
    "Kind",
    "NAME_COLUMN",
    "Range",
    "Record",
    "THERMAL_SHEET",
    "Table",
    "TableColumn",
    "TableRow",
    "VehicleWorkbook",
    "build_workbook",
    "bundled_thermal_set_names",
    "bundled_workbook_path",
    "load_workbook",
    "open_xlsx",
    "parse_records",
    "read_fastsim_csv",
    "read_table",
    "save_atomic",
    "sheet_content",
    "vehicle_to_row",
    "write_table_sheet",
    "write_vehicle_sheet",
    "write_workbook",
]
