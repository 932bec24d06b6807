"""The vehicle workbook: read, check and write vehicles as Excel (.xlsx) rows.

The workbook mirrors the FASTSim 2 vehicle database / Excel tool: one vehicle per
row, FASTSim's column names in a header row, a group row above it and a units row
below it, a short description of every column as a cell comment.  Column names
never leave this module: :data:`COLUMNS` is the one explicit table that maps each
workbook column onto a :class:`fastsim_panel.vehicle.Vehicle` field (or a field of
its :class:`~fastsim_panel.vehicle.ValidationTargets`) with its unit conversion.

Layout of the vehicle sheet (default name ``Vehicles``)::

    row 1   column groups (merged, filled)
    row 2   FASTSim column names          <- the header row (found by 'Scenario name')
    row 3   units                          (optional when reading)
    row 4+  one vehicle per row

Reading checks every cell (type, range, cross-field rules) and reports every
problem at once as :class:`fastsim_panel.errors.InputError`, each
:class:`~fastsim_panel.errors.Problem` naming file, sheet, cell, column and rule.
Formulas in input cells are evaluated headlessly with the ``formulas`` package.
Extra sheets and extra (unknown) columns are ignored.

References
----------
FASTSim 2 vehicle database ``FASTSim_py_veh_db.csv`` and vehicle loader
(``fastsim/vehicle.py``), NREL, Apache-2.0.
"""

from __future__ import annotations

import ast
import contextlib
import dataclasses
import datetime as _dt
import enum
import io
import json
import logging
import math
import os
import re
import tempfile
import warnings
import zipfile
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any, Iterable, Mapping

from fastsim_panel import units
from fastsim_panel.errors import InputError, Problem
from fastsim_panel.vehicle import (
    TRANS_GEARS_MAX,
    TRANS_GEARS_MIN,
    FcType,
    Powertrain,
    ValidationTargets,
    Vehicle,
)

__all__ = [
    "COLUMNS",
    "Column",
    "DEFAULT_SHEET",
    "VehicleWorkbook",
    "bundled_workbook_path",
    "load_workbook",
    "parse_records",
    "read_fastsim_csv",
    "read_table",
    "Table",
    "TableColumn",
    "TableRow",
    "vehicle_to_row",
    "write_workbook",
]

REPO_ROOT = Path(__file__).resolve().parents[1]
DEFAULT_SHEET = "Vehicles"
NAME_COLUMN = "Scenario name"

#: Number of points of FASTSim's default fuel-converter map (``fc_pwr_out_perc``).
DEFAULT_FC_MAP_POINTS = 12
#: Number of points of FASTSim's default motor map (``mc_pwr_out_perc``).
DEFAULT_MC_MAP_POINTS = 11

_INF = math.inf


class Kind(enum.IntEnum):
    """How a cell is parsed."""

    TEXT = 0
    INT = 1
    FLOAT = 2
    BOOL = 3
    CHOICE = 4
    ARRAY = 5


@dataclass(frozen=True)
class Range:
    """Allowed interval of a numeric value; ``lo_open`` / ``hi_open`` exclude the end."""

    lo: float = -_INF
    hi: float = _INF
    lo_open: bool = False
    hi_open: bool = False

    def contains(self, x: float) -> bool:
        above = x > self.lo if self.lo_open else x >= self.lo
        below = x < self.hi if self.hi_open else x <= self.hi
        return above and below

    def describe(self) -> str:
        if self.lo == -_INF and self.hi == _INF:
            return "any number"
        if self.hi == _INF:
            return f"{'>' if self.lo_open else '>='} {self.lo:g}"
        if self.lo == -_INF:
            return f"{'<' if self.hi_open else '<='} {self.hi:g}"
        left = "(" if self.lo_open else "["
        right = ")" if self.hi_open else "]"
        return f"in {left}{self.lo:g}, {self.hi:g}{right}"


ANY = Range()
NONNEG = Range(0.0)
POS = Range(0.0, lo_open=True)
FRAC = Range(0.0, 1.0)
EFF = Range(0.0, 1.0, lo_open=True)  # an efficiency: (0, 1]
YEAR = Range(0, 2100)  # 0 = not known (FASTSim's template); stored as None


@dataclass(frozen=True)
class Column:
    """One workbook column and the model field it maps onto.

    Attributes
    ----------
    name : str
        Header text (FASTSim 2 snake_case column name).
    field : str or None
        ``Vehicle`` field, ``"validation.<field>"`` for a :class:`ValidationTargets`
        field, or ``None`` for a column that is not a model input (``selection``).
    unit : str
        Unit of the values in the workbook (shown in the units row).
    kind : Kind
        Parser.
    rule : Range
        Allowed range of the workbook value (for arrays: of each element).
    required : bool
        Whether the column must be present and every cell filled.
    to_si : float
        Factor from the workbook unit to the model's unit (field value = cell x to_si).
    legacy : str
        FASTSim's legacy camelCase name (older vehicle files, the Excel tool).
    note : str
        Extra description beyond the field's doc (conventions, FASTSim quirks).
    """

    name: str
    field: str | None
    unit: str
    kind: Kind
    rule: Range = ANY
    required: bool = True
    to_si: float = 1.0
    legacy: str = ""
    note: str = ""

    @property
    def group(self) -> str:
        return _field_meta(self.field).get("group", "vehicle") if self.field else "vehicle"

    @property
    def doc(self) -> str:
        doc = _field_meta(self.field).get("doc", "") if self.field else ""
        if self.name == "selection":
            doc = "vehicle number (informational; rewritten in row order on save)"
        return f"{doc}. {self.note}".strip(". ") if self.note else doc

    @property
    def choices(self) -> tuple[str, ...]:
        if self.kind is Kind.BOOL:
            return ("TRUE", "FALSE")
        if self.field == "powertrain":
            return tuple(p.value for p in Powertrain)
        if self.field == "fc_eff_type":
            return tuple(t.value for t in FcType)
        return ()


def _field_meta(name: str | None) -> Mapping[str, Any]:
    if not name:
        return {}
    cls, fname = (ValidationTargets, name.split(".", 1)[1]) if "." in name else (Vehicle, name)
    return {f.name: f.metadata for f in dataclasses.fields(cls)}[fname]


_K, _F, _B, _A, _I, _T = Kind.CHOICE, Kind.FLOAT, Kind.BOOL, Kind.ARRAY, Kind.INT, Kind.TEXT
_MPH = units.MPS_PER_MPH
_VAL_NOTE = "Validation value, not a simulation input; empty or 0 = not known"

#: The one mapping table: workbook column -> model field, in workbook order (grouped).
COLUMNS: tuple[Column, ...] = (
    # --- vehicle
    Column("selection", None, "-", _I, NONNEG, False, legacy="Selection"),
    Column(NAME_COLUMN, "name", "-", _T, legacy="Scenario_name"),
    Column("veh_year", "year", "-", _I, YEAR, False, legacy="vehYear"),
    Column("veh_pt_type", "powertrain", "-", _K, legacy="vehPtType"),
    Column("drag_coef", "drag_coef", "-", _F, POS, legacy="dragCoef"),
    Column("frontal_area_m2", "frontal_area_m2", "m2", _F, POS, legacy="frontalAreaM2"),
    Column("glider_kg", "glider_mass_kg", "kg", _F, NONNEG, legacy="gliderKg"),
    Column("veh_cg_m", "cg_height_m", "m", _F, ANY, legacy="vehCgM",
           note="FASTSim sign convention: negative = rear-wheel drive in the traction limit"),
    Column("drive_axle_weight_frac", "drive_axle_weight_frac", "-", _F, FRAC, legacy="driveAxleWeightFrac"),
    Column("wheel_base_m", "wheel_base_m", "m", _F, POS, legacy="wheelBaseM"),
    Column("cargo_kg", "cargo_mass_kg", "kg", _F, NONNEG, legacy="cargoKg"),
    Column("veh_override_kg", "mass_override_kg", "kg", _F, POS, False, legacy="vehOverrideKg",
           note="Leave empty to use the component mass sum"),
    Column("comp_mass_multiplier", "comp_mass_multiplier", "-", _F, POS, legacy="compMassMultiplier"),
    # --- fuel storage
    Column("fs_max_kw", "fs_max_power_kw", "kW", _F, NONNEG, legacy="maxFuelStorKw"),
    Column("fs_secs_to_peak_pwr", "fs_time_to_peak_s", "s", _F, NONNEG, legacy="fuelStorSecsToPeakPwr"),
    Column("fs_kwh", "fs_energy_kwh", "kWh", _F, NONNEG, legacy="fuelStorKwh"),
    Column("fs_kwh_per_kg", "fs_specific_energy_kwh_per_kg", "kWh/kg", _F, NONNEG, legacy="fuelStorKwhPerKg"),
    # --- fuel converter
    Column("fc_max_kw", "fc_max_power_kw", "kW", _F, NONNEG, legacy="maxFuelConvKw"),
    Column("fc_eff_type", "fc_eff_type", "-", _K, legacy="fcEffType"),
    Column("fc_pwr_out_perc", "fc_power_out_frac", "-", _A, FRAC, False, legacy="fcPwrOutPerc",
           note="List like [0, 0.005, ..., 1]; empty = FASTSim default (12 points)"),
    Column("fc_eff_map", "fc_eff_map", "-", _A, EFF, False, legacy="fcEffMap",
           note="List like [0.10, 0.12, ...]; empty = default map of fc_eff_type"),
    Column("fc_sec_to_peak_pwr", "fc_time_to_peak_s", "s", _F, NONNEG, legacy="fuelConvSecsToPeakPwr"),
    Column("fc_base_kg", "fc_base_mass_kg", "kg", _F, NONNEG, legacy="fuelConvBaseKg"),
    Column("fc_kw_per_kg", "fc_specific_power_kw_per_kg", "kW/kg", _F, NONNEG, legacy="fuelConvKwPerKg"),
    Column("min_fc_time_on", "min_fc_time_on_s", "s", _F, NONNEG, legacy="minFcTimeOn"),
    Column("idle_fc_kw", "idle_fc_power_kw", "kW", _F, NONNEG, legacy="idleFcKw"),
    # --- motor
    Column("mc_max_kw", "mc_max_power_kw", "kW", _F, NONNEG, legacy="maxMotorKw"),
    Column("mc_pwr_out_perc", "mc_power_out_frac", "-", _A, FRAC, False, legacy="mcPwrOutPerc",
           note="List like [0, 0.02, ..., 1]; empty = FASTSim default (11 points)"),
    Column("mc_eff_map", "mc_eff_map", "-", _A, EFF, False, legacy="mcEffMap",
           note="List; empty = FASTSim's size-blended default map"),
    Column("mc_sec_to_peak_pwr", "mc_time_to_peak_s", "s", _F, NONNEG, legacy="motorSecsToPeakPwr"),
    Column("mc_pe_kg_per_kw", "mc_specific_mass_kg_per_kw", "kg/kW", _F, NONNEG, legacy="mcPeKgPerKw"),
    Column("mc_pe_base_kg", "mc_base_mass_kg", "kg", _F, NONNEG, legacy="mcPeBaseKg"),
    # --- battery
    Column("ess_max_kw", "ess_max_power_kw", "kW", _F, NONNEG, legacy="maxEssKw"),
    Column("ess_max_kwh", "ess_max_energy_kwh", "kWh", _F, NONNEG, legacy="maxEssKwh"),
    Column("ess_kg_per_kwh", "ess_specific_mass_kg_per_kwh", "kg/kWh", _F, NONNEG, legacy="essKgPerKwh"),
    Column("ess_base_kg", "ess_base_mass_kg", "kg", _F, NONNEG, legacy="essBaseKg"),
    Column("ess_round_trip_eff", "ess_round_trip_eff", "-", _F, FRAC, legacy="essRoundTripEff",
           note="Must be > 0 when the vehicle has a battery"),
    Column("ess_life_coef_a", "ess_life_coef_a", "-", _F, ANY, legacy="essLifeCoefA"),
    Column("ess_life_coef_b", "ess_life_coef_b", "-", _F, ANY, legacy="essLifeCoefB"),
    Column("min_soc", "min_soc", "-", _F, FRAC, legacy="minSoc"),
    Column("max_soc", "max_soc", "-", _F, FRAC, legacy="maxSoc"),
    # --- wheels
    Column("wheel_inertia_kg_m2", "wheel_inertia_kg_m2", "kg*m2", _F, NONNEG, legacy="wheelInertiaKgM2"),
    Column("num_wheels", "num_wheels", "-", _I, Range(1), legacy="numWheels"),
    Column("wheel_rr_coef", "wheel_rr_coef", "-", _F, NONNEG, legacy="wheelRrCoef"),
    Column("wheel_radius_m", "wheel_radius_m", "m", _F, POS, legacy="wheelRadiusM"),
    Column("wheel_coef_of_fric", "wheel_friction_coef", "-", _F, POS, legacy="wheelCoefOfFric"),
    # --- hybrid controls
    Column("ess_dischg_to_fc_max_eff_perc", "ess_dischg_to_fc_max_eff_frac", "-", _F, FRAC,
           legacy="essDischgToFcMaxEffPerc", note="A fraction despite the name"),
    Column("ess_chg_to_fc_max_eff_perc", "ess_chg_to_fc_max_eff_frac", "-", _F, FRAC,
           legacy="essChgToFcMaxEffPerc", note="A fraction despite the name"),
    Column("max_accel_buffer_mph", "max_accel_buffer_speed_mps", "mph", _F, NONNEG, to_si=_MPH,
           legacy="maxAccelBufferMph"),
    Column("max_accel_buffer_perc_of_useable_soc", "max_accel_buffer_frac_of_usable_soc", "-", _F, FRAC,
           legacy="maxAccelBufferPercOfUseableSoc", note="A fraction despite the name"),
    Column("perc_high_acc_buf", "high_accel_buffer_frac", "-", _F, FRAC, legacy="percHighAccBuf",
           note="A fraction despite the name"),
    Column("mph_fc_on", "fc_on_speed_mps", "mph", _F, NONNEG, to_si=_MPH, legacy="mphFcOn"),
    Column("kw_demand_fc_on", "fc_on_power_demand_kw", "kW", _F, NONNEG, legacy="kwDemandFcOn"),
    Column("max_regen", "max_regen", "-", _F, FRAC, legacy="maxRegen"),
    Column("stop_start", "stop_start", "-", _B, legacy="stopStart"),
    Column("stop_start_aux_battery", "stop_start_aux_battery", "-", _B, required=False,
           note="Not a FASTSim column; empty = FALSE. Needs stop_start = TRUE, no motor and no battery"),
    Column("force_aux_on_fc", "force_aux_on_fc", "-", _B, legacy="forceAuxOnFC"),
    Column("ess_to_fuel_ok_error", "ess_to_fuel_ok_error", "-", _F, NONNEG, legacy="essToFuelOkError"),
    # --- misc
    Column("alt_eff", "alt_eff", "-", _F, EFF, legacy="altEff"),
    Column("chg_eff", "chg_eff", "-", _F, EFF, legacy="chgEff"),
    Column("aux_kw", "aux_power_kw", "kW", _F, NONNEG, legacy="auxKw"),
    Column("trans_kg", "trans_mass_kg", "kg", _F, NONNEG, legacy="transKg"),
    Column("trans_eff", "trans_eff", "-", _F, EFF, legacy="transEff"),
    Column("trans_num_gears", "trans_num_gears", "-", _I, Range(TRANS_GEARS_MIN, TRANS_GEARS_MAX), False,
           note="Transmission-dependent engine map (report 3.2): 2 %/gear relative efficiency vs a "
                "6-speed from 40 % output up, none at or below 20 %; empty = off (FASTSim's base map)"),
    Column("thermal_param_set", "thermal_param_set", "-", _T, required=False,
           note="Not a FASTSim column. A name from the Thermal sheet or a bundled set; empty = class default"),
    # --- validation (EPA label values, published 0-60 times)
    *(
        Column(name, f"validation.{fname}", unit, _F, NONNEG, False, legacy=legacy, note=_VAL_NOTE)
        for name, fname, unit, legacy in (
            ("val_udds_mpgge", "udds_mpgge", "mpgge", "valUddsMpgge"),
            ("val_hwy_mpgge", "hwy_mpgge", "mpgge", "valHwyMpgge"),
            ("val_comb_mpgge", "comb_mpgge", "mpgge", "valCombMpgge"),
            ("val_udds_kwh_per_mile", "udds_kwh_per_mi", "kWh/mi", "valUddsKwhPerMile"),
            ("val_hwy_kwh_per_mile", "hwy_kwh_per_mi", "kWh/mi", "valHwyKwhPerMile"),
            ("val_comb_kwh_per_mile", "comb_kwh_per_mi", "kWh/mi", "valCombKwhPerMile"),
            ("val_cd_range_mi", "cd_range_mi", "mi", "valCdRangeMi"),
            ("val_const65_mph_kwh_per_mile", "const65_mph_kwh_per_mi", "kWh/mi", "valConst65MphKwhPerMile"),
            ("val_const60_mph_kwh_per_mile", "const60_mph_kwh_per_mi", "kWh/mi", "valConst60MphKwhPerMile"),
            ("val_const55_mph_kwh_per_mile", "const55_mph_kwh_per_mi", "kWh/mi", "valConst55MphKwhPerMile"),
            ("val_const45_mph_kwh_per_mile", "const45_mph_kwh_per_mi", "kWh/mi", "valConst45MphKwhPerMile"),
            ("val_unadj_udds_kwh_per_mile", "unadj_udds_kwh_per_mi", "kWh/mi", "valUnadjUddsKwhPerMile"),
            ("val_unadj_hwy_kwh_per_mile", "unadj_hwy_kwh_per_mi", "kWh/mi", "valUnadjHwyKwhPerMile"),
            ("val0_to60_mph", "accel_0_60_s", "s", "val0To60Mph"),
            ("val_ess_life_miles", "ess_life_mi", "mi", "valEssLifeMiles"),
            ("val_range_miles", "range_mi", "mi", "valRangeMiles"),
            ("val_veh_base_cost", "base_cost_usd", "USD", "valVehBaseCost"),
            ("val_msrp", "msrp_usd", "USD", "valMsrp"),
        )
    ),
)

COLUMN_BY_NAME: dict[str, Column] = {c.name: c for c in COLUMNS}
#: header text (current or legacy FASTSim name) -> column
_HEADER_ALIASES: dict[str, Column] = {
    **{c.legacy: c for c in COLUMNS if c.legacy},
    **{c.name.replace(" ", "_"): c for c in COLUMNS},
    **COLUMN_BY_NAME,
}

GROUP_ORDER = (
    "vehicle", "fuel storage", "fuel converter", "motor", "battery",
    "wheels", "hybrid controls", "misc", "validation",
)


def _check_table() -> None:
    """Import-time consistency check of :data:`COLUMNS` against the Vehicle contract."""
    vehicle_fields = {f.name for f in dataclasses.fields(Vehicle)} - {"validation"}
    val_fields = {f.name for f in dataclasses.fields(ValidationTargets)}
    mapped = {c.field for c in COLUMNS if c.field}
    missing = (vehicle_fields - mapped) | {f"validation.{v}" for v in val_fields} - mapped
    unknown = {m for m in mapped if m not in vehicle_fields and m.removeprefix("validation.") not in val_fields}
    if missing or unknown:  # pragma: no cover - a contract change must update the table
        raise RuntimeError(f"workbook COLUMNS out of step with Vehicle: missing {missing}, unknown {unknown}")
    groups = [c.group for c in COLUMNS]
    if groups != sorted(groups, key=GROUP_ORDER.index):  # pragma: no cover
        raise RuntimeError("workbook COLUMNS are not ordered by group")


_check_table()


# ---------------------------------------------------------------------------------------------
# Cell parsing
# ---------------------------------------------------------------------------------------------

_TRUE = {"true", "yes", "1"}
_FALSE = {"false", "no", "0"}
_NUM_RE = re.compile(r"^[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?$")


class _Bad(Exception):
    """A cell value breaks a rule (internal; turned into a Problem)."""


def _as_number(value: Any) -> float:
    if isinstance(value, bool) or isinstance(value, (_dt.date, _dt.datetime, _dt.time)):
        raise _Bad(f"must be a number, got {value!r}")
    if isinstance(value, (int, float)):
        x = float(value)
    elif isinstance(value, str):
        text = value.strip()
        if text.endswith("%") and _NUM_RE.match(text[:-1].strip()):
            x = float(text[:-1]) / 100.0  # FASTSim reads "83%" as 0.83
        elif _NUM_RE.match(text):
            x = float(text)
        else:
            raise _Bad(f"must be a number, got text {value!r}")
    else:
        raise _Bad(f"must be a number, got {type(value).__name__} {value!r}")
    if not math.isfinite(x):
        raise _Bad(f"must be a finite number, got {value!r}")
    return x


def _check_range(x: float, col: Column, what: str = "") -> None:
    if not col.rule.contains(x):
        raise _Bad(f"{what}must be {col.rule.describe()}, got {x:g}")


def _parse_array(value: Any, col: Column) -> tuple[float, ...]:
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        items: list[Any] = [value]
    elif isinstance(value, str):
        text = value.strip()
        if not (text.startswith("[") and text.endswith("]")):
            text = f"[{text}]"
        try:
            parsed = ast.literal_eval(text)
        except (ValueError, SyntaxError, TypeError, MemoryError, RecursionError):
            raise _Bad(f"must be a list of numbers like [0.1, 0.2, 0.3], got {value!r}") from None
        items = list(parsed) if isinstance(parsed, (list, tuple)) else [parsed]
    else:
        raise _Bad(f"must be a list of numbers like [0.1, 0.2, 0.3], got {value!r}")
    if len(items) < 2:
        raise _Bad(f"must list at least 2 numbers, got {len(items)}")
    out = []
    for i, item in enumerate(items):
        try:
            x = _as_number(item)
        except _Bad:
            raise _Bad(f"element {i + 1} must be a number, got {item!r}") from None
        _check_range(x, col, f"element {i + 1} ")
        out.append(x)
    return tuple(out)


def _parse_cell(value: Any, col: Column) -> Any:
    """Parse one workbook value (not empty) into the model's value (SI), or raise _Bad."""
    if col.kind is Kind.TEXT:
        if not isinstance(value, str):
            value = f"{value:g}" if isinstance(value, float) else str(value)
        text = value.strip()
        if not text:
            raise _Bad("must not be empty")
        return text
    if col.kind is Kind.BOOL:
        if isinstance(value, bool):
            return value
        if isinstance(value, (int, float)) and value in (0, 1):
            return bool(value)
        if isinstance(value, str) and value.strip().lower() in _TRUE | _FALSE:
            return value.strip().lower() in _TRUE
        raise _Bad(f"must be TRUE or FALSE, got {value!r}")
    if col.kind is Kind.CHOICE:
        enum_cls = Powertrain if col.field == "powertrain" else FcType
        text = str(value).strip()
        for member in enum_cls:
            if text.lower() == member.value.lower():
                return member
        raise _Bad(f"must be one of {', '.join(col.choices)}, got {value!r}")
    if col.kind is Kind.ARRAY:
        return _parse_array(value, col)
    x = _as_number(value)
    _check_range(x, col)
    if col.kind is Kind.INT:
        if x != int(x):
            raise _Bad(f"must be a whole number, got {x:g}")
        return int(x)
    return x * col.to_si


def _is_empty(value: Any) -> bool:
    if value is None:
        return True
    if isinstance(value, float) and math.isnan(value):
        return True
    return isinstance(value, str) and value.strip() in ("", "nan", "NaN", "None")


# ---------------------------------------------------------------------------------------------
# Records -> Vehicles (shared by the workbook reader and the CSV importer)
# ---------------------------------------------------------------------------------------------


@dataclass
class Record:
    """One vehicle's raw values with where each came from (for error messages).

    ``values`` maps column name -> raw value; ``cells`` maps column name -> location
    (cell reference such as ``"F7"`` for workbooks); ``row`` is the 1-based row.
    """

    values: dict[str, Any]
    cells: dict[str, str]
    row: int | None = None
    column_rows: dict[str, int] = dataclasses.field(default_factory=dict)
    labels: dict[str, str] = dataclasses.field(default_factory=dict)  # column -> header text in the source


def _problem(msg: str, rec: Record, col: str | None, file: str | None, sheet: str | None) -> Problem:
    cell = rec.cells.get(col) if col else None
    row = None if cell is not None else rec.column_rows.get(col, rec.row)
    return Problem(msg, file=file, sheet=sheet, cell=cell, column=rec.labels.get(col, col) if col else None,
                   row=row)


def parse_records(
    records: Iterable[Record],
    file: str | None = None,
    sheet: str | None = None,
    present_columns: Iterable[str] | None = None,
) -> tuple[dict[str, Vehicle], dict[str, int | None], list[Problem]]:
    """Turn raw records into Vehicles, checking every value and cross-field rule.

    Parameters
    ----------
    records : iterable of Record
        Raw values keyed by workbook column name.
    file, sheet : str, optional
        Where the records came from (for the problems' locations).
    present_columns : iterable of str, optional
        Columns present in the source; required columns missing from it are reported
        once.  ``None`` = infer from the records.

    Returns
    -------
    vehicles : dict
        Name -> Vehicle, in record order (only records without problems).
    rows : dict
        Name -> source row.
    problems : list of Problem
        Every problem found (empty when all is well).
    """
    records = list(records)
    problems: list[Problem] = []
    if present_columns is None:
        present = set().union(*(r.values.keys() for r in records)) if records else set()
    else:
        present = set(present_columns)
    for col in COLUMNS:
        if col.required and col.name not in present:
            problems.append(Problem(f"required column '{col.name}' is missing", file=file, sheet=sheet,
                                    column=col.name))
    columns_missing = bool(problems)  # still check every cell, but build no vehicle

    vehicles: dict[str, Vehicle] = {}
    rows: dict[str, int | None] = {}
    first_seen: dict[str, Record] = {}
    for rec in records:
        kwargs, val_kwargs, row_problems = _record_to_kwargs(rec, file, sheet)
        name = kwargs.get("name")
        if isinstance(name, str):
            if name in first_seen:
                where = first_seen[name].cells.get(NAME_COLUMN) or f"row {first_seen[name].row}"
                row_problems.append(_problem(f"duplicate vehicle name '{name}' (first used at {where})",
                                             rec, NAME_COLUMN, file, sheet))
            else:
                first_seen[name] = rec
        if row_problems or columns_missing:
            problems.extend(row_problems)
            continue
        vehicle = Vehicle(**kwargs, validation=ValidationTargets(**val_kwargs))
        vehicles[vehicle.name] = vehicle
        rows[vehicle.name] = rec.row
    return vehicles, rows, problems


def _record_to_kwargs(rec: Record, file, sheet) -> tuple[dict, dict, list[Problem]]:
    kwargs: dict[str, Any] = {}
    val_kwargs: dict[str, Any] = {}
    problems: list[Problem] = []
    for col in COLUMNS:
        if col.name not in rec.values:
            continue
        raw = rec.values[col.name]
        if isinstance(raw, _Bad):  # formula that could not be evaluated, etc.
            problems.append(_problem(str(raw), rec, col.name, file, sheet))
            continue
        if _is_empty(raw):
            if col.required:
                problems.append(_problem("a value is required (cell is empty)", rec, col.name, file, sheet))
            continue
        try:
            value = _parse_cell(raw, col)
        except _Bad as exc:
            problems.append(_problem(str(exc), rec, col.name, file, sheet))
            continue
        if col.field is None:
            continue
        if col.field == "year" and value == 0:
            continue
        if col.field.startswith("validation."):
            if value != 0:  # FASTSim's database writes 0 for "not known"
                val_kwargs[col.field.split(".", 1)[1]] = value
        else:
            kwargs[col.field] = value
    for msg, colname in _cross_checks(kwargs):
        problems.append(_problem(msg, rec, colname, file, sheet))
    return kwargs, val_kwargs, problems


def _cross_checks(kw: Mapping[str, Any]) -> list[tuple[str, str]]:
    """Rules involving several columns; returns (message, column) pairs."""
    out: list[tuple[str, str]] = []
    d = {f.name: f.default for f in dataclasses.fields(Vehicle) if f.default is not dataclasses.MISSING}
    v = {**d, **kw}
    if v["min_soc"] >= v["max_soc"] and "min_soc" in kw:
        out.append((f"min_soc ({v['min_soc']:g}) must be less than max_soc ({v['max_soc']:g})", "min_soc"))
    if v["ess_max_energy_kwh"] > 0 and v["ess_round_trip_eff"] <= 0:
        out.append(("must be in (0, 1] for a vehicle with a battery (ess_max_kwh > 0)", "ess_round_trip_eff"))
    if v["mass_override_kg"] is None:
        if v["fc_max_power_kw"] > 0 and v["fc_specific_power_kw_per_kg"] <= 0:
            out.append(("must be > 0 when fc_max_kw > 0 and veh_override_kg is empty "
                        "(the engine mass would be infinite)", "fc_kw_per_kg"))
        if v["fs_energy_kwh"] > 0 and v["fs_specific_energy_kwh_per_kg"] <= 0:
            out.append(("must be > 0 when fs_kwh > 0 and veh_override_kg is empty "
                        "(the fuel storage mass would be infinite)", "fs_kwh_per_kg"))
    for frac_field, map_field, frac_col, map_col, n_default in (
        ("fc_power_out_frac", "fc_eff_map", "fc_pwr_out_perc", "fc_eff_map", DEFAULT_FC_MAP_POINTS),
        ("mc_power_out_frac", "mc_eff_map", "mc_pwr_out_perc", "mc_eff_map", DEFAULT_MC_MAP_POINTS),
    ):
        frac, emap = v[frac_field], v[map_field]
        if frac is not None:
            if any(b <= a for a, b in zip(frac, frac[1:], strict=False)):
                out.append(("power fractions must be strictly increasing", frac_col))
                continue
            if frac[0] != 0.0 or frac[-1] != 1.0:
                out.append((f"power fractions must run from 0 to 1, got {frac[0]:g} .. {frac[-1]:g}", frac_col))
                continue
        n_frac = len(frac) if frac is not None else n_default
        if emap is not None and len(emap) != n_frac:
            src = f"{frac_col} has" if frac is not None else f"the default {frac_col} has"
            out.append((f"has {len(emap)} efficiencies but {src} {n_frac} power fractions "
                        "(lengths must match)", map_col))
        elif emap is None and frac is not None and len(frac) != n_default and map_field == "mc_eff_map":
            out.append((f"has {len(frac)} points; without mc_eff_map it must have {n_default} "
                        "(FASTSim's default motor map)", frac_col))
        elif emap is None and frac is not None and len(frac) != n_default and map_field == "fc_eff_map":
            out.append((f"has {len(frac)} points; without fc_eff_map it must have {n_default} "
                        "(FASTSim's default engine maps)", frac_col))
    return out


# ---------------------------------------------------------------------------------------------
# Vehicle -> row
# ---------------------------------------------------------------------------------------------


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


def _format_array(values: Iterable[float]) -> str:
    return "[" + ", ".join(repr(float(x)) for x in values) + "]"  # shortest exact round trip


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
            row[col.name] = _format_array(value)
        elif col.kind is Kind.TEXT:
            row[col.name] = str(value)
        elif col.kind is Kind.INT:
            row[col.name] = int(value)
        elif col.to_si != 1.0:
            row[col.name] = _from_si(value, col.to_si)
        else:
            row[col.name] = int(value) if float(value).is_integer() and abs(value) < 1e15 else float(value)
    return row


# ---------------------------------------------------------------------------------------------
# Reading a workbook
# ---------------------------------------------------------------------------------------------


@dataclass
class VehicleWorkbook:
    """Vehicles read from a workbook.

    Attributes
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
    """

    vehicles: dict[str, Vehicle]
    path: Path
    sheet_name: str
    rows: dict[str, int]
    header_row: int = 2
    columns: dict[str, str] = dataclasses.field(default_factory=dict)
    extra_columns: list[str] = dataclasses.field(default_factory=list)
    sheets: list[str] = dataclasses.field(default_factory=list)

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
        """Cell reference (e.g. ``"F7"``) of a vehicle's value in a column."""
        return f"{self.columns[column]}{self.rows[name]}"

    def table(self, sheet_name: str) -> list[TableRow]:
        """Rows of another sheet of this workbook read as a parameter table (see :func:`read_table`);
        empty when the sheet does not exist (e.g. no ``Thermal`` sheet)."""
        if sheet_name not in self.sheets:
            return []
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
    """Path of the bundled ``workbooks/vehicles.xlsx`` (the 70 FASTSim vehicles)."""
    return REPO_ROOT / "workbooks" / "vehicles.xlsx"


def _open_xlsx(path: Path):
    """openpyxl workbook with formulas as text, or InputError for missing / corrupt files."""
    import openpyxl
    from openpyxl.utils.exceptions import InvalidFileException

    if not path.exists():
        raise InputError(Problem("file not found", file=str(path)))
    if path.is_dir():
        raise InputError(Problem("is a directory, expected an .xlsx workbook", file=str(path)))
    if path.suffix.lower() in (".xls", ".xlsb", ".ods", ".csv"):
        raise InputError(Problem(f"'{path.suffix}' files are not supported: save the workbook as .xlsx "
                                 "(CSV vehicle files: use 'fastsim-panel import')", file=str(path)))
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # openpyxl warns about unsupported Excel extensions
            return openpyxl.load_workbook(path, data_only=False)
    except (zipfile.BadZipFile, InvalidFileException, KeyError, OSError, ValueError, TypeError,
            IndexError, AttributeError, EOFError) as exc:
        raise InputError(Problem(f"not a readable .xlsx workbook ({type(exc).__name__}: {exc})",
                                 file=str(path))) from None


def _find_header(ws) -> int | None:
    for r in range(1, min(ws.max_row, 20) + 1):
        for cell in ws[r]:
            if isinstance(cell.value, str) and cell.value.strip() in (NAME_COLUMN, "Scenario_name"):
                return r
    return None


def _formula_text(value: Any) -> str | None:
    """Formula text of a cell value, or None if it is not a formula."""
    if isinstance(value, str) and value.startswith("=") and len(value) > 1:
        return value
    text = getattr(value, "text", None)  # openpyxl ArrayFormula
    if isinstance(text, str) and text.startswith("="):
        return text
    return None


def _evaluate_formulas(wb, sheet: str, cells: list[str]) -> dict[str, Any]:
    """Evaluate formula cells of one sheet with the ``formulas`` package.

    Returns cell -> value, or cell -> :class:`_Bad` naming why it cannot be evaluated.
    Formulas with a syntax error are blanked in a temporary copy so the rest still
    evaluates.
    """
    import formulas

    ws = wb[sheet]
    out: dict[str, Any] = {}
    for ref in cells:
        text = _formula_text(ws[ref].value)
        try:
            with contextlib.redirect_stderr(io.StringIO()):
                formulas.Parser().ast(text)
        except (formulas.errors.FormulaError, formulas.errors.TokenError) as exc:
            out[ref] = _Bad(f"formula {text!r} cannot be evaluated: {str(exc).splitlines()[0].rstrip(':')}")
        except Exception as exc:  # noqa: BLE001 - the formulas parser raises assorted types
            out[ref] = _Bad(f"formula {text!r} cannot be evaluated ({type(exc).__name__})")
    pending = [ref for ref in cells if ref not in out]
    if not pending:
        return out
    with tempfile.TemporaryDirectory() as tmp:
        tmp_path = Path(tmp) / "book.xlsx"
        saved = {ref: ws[ref].value for ref in out}
        for ref in out:
            ws[ref].value = None
        try:
            wb.save(tmp_path)
        finally:
            for ref, value in saved.items():
                ws[ref].value = value
        logger = logging.getLogger("formulas")
        level = logger.level
        logger.setLevel(logging.CRITICAL)
        try:
            with warnings.catch_warnings(), contextlib.redirect_stderr(io.StringIO()):
                warnings.simplefilter("ignore")
                model = formulas.ExcelModel().loads(str(tmp_path)).finish()
                solution = model.calculate()
        except Exception as exc:  # noqa: BLE001 - any failure of the evaluator is reported per cell
            for ref in pending:
                out[ref] = _Bad(f"formula {_formula_text(ws[ref].value)!r} cannot be evaluated "
                                f"({type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''})")
            return out
        finally:
            logger.setLevel(level)
    values = {}
    prefix = f"'[book.xlsx]{sheet.upper()}'!"
    for key, rng in solution.items():
        if isinstance(key, str) and key.upper().startswith(prefix.upper()):
            values[key[len(prefix):].upper()] = rng
    for ref in pending:
        text = _formula_text(ws[ref].value)
        rng = values.get(ref.upper())
        if rng is None:
            out[ref] = _Bad(f"formula {text!r} cannot be evaluated")
            continue
        try:
            value = rng.value[0, 0]
        except (AttributeError, IndexError, TypeError):
            value = rng
        if isinstance(value, formulas.tokens.operand.XlError) or type(value).__name__ == "XlError":
            out[ref] = _Bad(f"formula {text!r} evaluates to the error {value}")
        else:
            out[ref] = value.item() if hasattr(value, "item") else value
    return out


def load_workbook(path: str | os.PathLike | None = None, sheet_name: str | None = None) -> VehicleWorkbook:
    """Read and check the vehicles of a workbook.

    Parameters
    ----------
    path : str or path-like, optional
        The .xlsx file; ``None`` = the bundled ``workbooks/vehicles.xlsx``.
    sheet_name : str, optional
        The vehicle sheet; default ``"Vehicles"``, or the only sheet that has a
        ``Scenario name`` header.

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
    wb = _open_xlsx(path)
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
        col = _HEADER_ALIASES.get(text)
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
                 if any(not _is_empty(ws.cell(r, c).value) for c in col_of.values())]
    formula_cells = [ws.cell(r, c).coordinate for r in data_rows for c in col_of.values()
                     if _formula_text(ws.cell(r, c).value) is not None]
    evaluated = _evaluate_formulas(wb, sheet_name, formula_cells) if formula_cells else {}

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
    return VehicleWorkbook(
        vehicles=vehicles, path=path, sheet_name=sheet_name, rows={k: int(v) for k, v in rows.items()},
        header_row=header_row, columns={n: get_column_letter(c) for n, c in col_of.items()},
        extra_columns=extra, sheets=list(wb.sheetnames),
    )


def bundled_thermal_set_names() -> list[str]:
    """Names of the thermal parameter sets bundled with the package (data/thermal/param_sets.json).

    Read here as data so that this input layer can check a workbook's set names without
    importing :mod:`fastsim_panel.thermal` (which gives the sets their meaning).
    """
    text = resources.files("fastsim_panel").joinpath("data/thermal/param_sets.json").read_text("utf-8")
    return sorted(json.loads(text)["sets"])


def _thermal_sheet_names(wb) -> dict[str, str]:
    """Set names defined in a workbook's Thermal sheet -> their cell (column ``name``, header row 1)."""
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


def _check_thermal_set_names(path: Path, wb, vehicles: Mapping[str, Vehicle], rows: Mapping[str, int | None],
                             letter: str, sheet: str) -> list[Problem]:
    """Every ``thermal_param_set`` must name a Thermal-sheet row or a bundled set."""
    known = set(_thermal_sheet_names(wb)) | set(bundled_thermal_set_names())
    problems = []
    for name, veh in vehicles.items():
        if veh.thermal_param_set is not None and veh.thermal_param_set not in known:
            problems.append(Problem(
                f"unknown thermal parameter set '{veh.thermal_param_set}'; known: the '{THERMAL_SHEET}' sheet's "
                f"names and the bundled sets ({_shortlist(sorted(known), 12)})",
                file=str(path), sheet=sheet, cell=f"{letter}{rows[name]}", column="thermal_param_set"))
    return problems


# ---------------------------------------------------------------------------------------------
# FASTSim vehicle CSV files (the database format and single-vehicle files)
# ---------------------------------------------------------------------------------------------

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
        if _is_empty(raw) or str(raw).strip() == "-1":
            continue
        where = dict(file=file, column=key, row=line)
        try:
            peak = _as_number(raw)
        except _Bad as exc:
            problems.append(Problem(str(exc), **where))
            continue
        if not 0.0 < peak < 1.0:
            problems.append(Problem(f"peak efficiency override must be in (0, 1), got {peak:g}", **where))
            continue
        raw_map = rec.values.get(map_col)
        if _is_empty(raw_map):
            problems.append(Problem(f"a peak efficiency override needs an explicit {map_col} to scale "
                                    f"(write the scaled map into {map_col} instead)", **where))
            continue
        try:
            emap = _parse_array(raw_map, COLUMN_BY_NAME[map_col])
        except _Bad:
            continue  # reported when the record is parsed
        rec.values[map_col] = _format_array(e * peak / max(emap) for e in emap)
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
            col = _HEADER_ALIASES.get(name)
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
            col = _HEADER_ALIASES.get(name)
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


# ---------------------------------------------------------------------------------------------
# Writing a workbook
# ---------------------------------------------------------------------------------------------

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
    elif col.kind in (Kind.FLOAT, Kind.INT) and (col.rule.lo != -_INF or col.rule.hi != _INF):
        lo, hi = col.rule.lo, col.rule.hi
        kind = "whole" if col.kind is Kind.INT else "decimal"
        if hi == _INF:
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
    """Fill an empty worksheet with the styled vehicle table (group row, header, units, rows)."""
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
                ws.cell(r, i, row[col.name])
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
    """Save an openpyxl workbook to ``path`` via a temporary file and ``os.replace``.

    Raises
    ------
    InputError
        If ``path`` exists and ``overwrite`` is false, or its folder does not exist.
    """
    path = Path(path)
    if path.exists() and not overwrite:
        raise InputError(Problem("output file already exists; choose a new name (or pass overwrite=True)",
                                 file=str(path)))
    if not path.parent.exists():
        raise InputError(Problem(f"output folder '{path.parent}' does not exist", file=str(path)))
    if path.suffix.lower() != ".xlsx":  # .xlsm would need the macros kept; not supported
        raise InputError(Problem("output file must end in .xlsx", file=str(path)))
    fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=".xlsx.tmp", dir=path.parent)
    os.close(fd)
    try:
        wb.save(tmp)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return path


_FIXED_TIME = _dt.datetime(2026, 1, 1)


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
        A workbook whose other sheets (values, formulas, validation, comments) are kept;
        its vehicle sheet is replaced by the new table (at the same position).
    overwrite : bool
        Allow replacing an existing ``path``.
    sheet_name : str
        Name of the vehicle sheet.
    tables : dict, optional
        Extra parameter sheets, sheet name -> :class:`Table` (e.g. ``Thermal``); a sheet of
        the same name in ``template`` is replaced.

    Returns
    -------
    Path
        The written file.
    """
    import openpyxl

    vehicles = list(vehicles.values()) if isinstance(vehicles, Mapping) else list(vehicles)
    seen: set[str] = set()
    dupes = [v.name for v in vehicles if v.name in seen or seen.add(v.name)]
    if dupes:
        raise InputError([Problem(f"duplicate vehicle name '{n}'", column=NAME_COLUMN) for n in dupes])
    if template is not None:
        wb = _open_xlsx(Path(template))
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
    return save_atomic(wb, path, overwrite=overwrite)


# ---------------------------------------------------------------------------------------------
# Parameter tables on other sheets (e.g. the thermal parameter sets, sheet "Thermal")
# ---------------------------------------------------------------------------------------------

THERMAL_SHEET = "Thermal"


@dataclass(frozen=True)
class TableColumn:
    """A column of a parameter table: header name, unit (units row) and description (comment)."""

    name: str
    unit: str = "-"
    doc: str = ""


@dataclass(frozen=True)
class Table:
    """A parameter table to write: columns and one mapping (column name -> value) per row."""

    columns: tuple[TableColumn, ...]
    rows: tuple[Mapping[str, Any], ...]
    title: str = ""


@dataclass(frozen=True)
class TableRow:
    """One row read from a parameter table.

    ``values`` maps header -> value (formulas evaluated, empty cells ``None``);
    ``cells`` maps header -> cell reference; ``row`` is the 1-based sheet row.
    """

    row: int
    values: dict[str, Any]
    cells: dict[str, str]


def write_table_sheet(ws, table: Table) -> None:
    """Fill an empty worksheet with a parameter table: names row 1, units row 2, rows from 3."""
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
            ws.cell(r, i, value.value if isinstance(value, enum.Enum) else value)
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
    from openpyxl.utils import get_column_letter

    path = Path(path)
    wb = _open_xlsx(path)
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
                 if any(not _is_empty(ws.cell(r, c).value) for c in headers)]
    formula_cells = [ws.cell(r, c).coordinate for r in data_rows for c in headers
                     if _formula_text(ws.cell(r, c).value) is not None]
    evaluated = _evaluate_formulas(wb, sheet_name, formula_cells) if formula_cells else {}
    problems = [Problem(str(v), file=str(path), sheet=sheet_name, cell=ref,
                        column=headers[ws[ref].column])
                for ref, v in evaluated.items() if isinstance(v, _Bad)]
    if problems:
        raise InputError(problems)
    rows = []
    for r in data_rows:
        values, cells = {}, {}
        for c, name in headers.items():
            ref = f"{get_column_letter(c)}{r}"
            raw = evaluated.get(ref, ws.cell(r, c).value)
            values[name] = None if _is_empty(raw) else raw
            cells[name] = ref
        rows.append(TableRow(r, values, cells))
    return rows


def sheet_content(path: str | os.PathLike, sheet_name: str = DEFAULT_SHEET) -> list[list[Any]]:
    """All cell values of a sheet as lists (for comparing workbooks by content)."""
    wb = _open_xlsx(Path(path))
    return [list(r) for r in wb[sheet_name].iter_rows(values_only=True)]
