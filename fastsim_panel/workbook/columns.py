"""The workbook's column table: every workbook column and the Vehicle field it fills.

:data:`COLUMNS` is the one explicit table that maps each workbook column (FASTSim 2's
snake_case column name, with its legacy camelCase alias) onto a field of
:class:`fastsim_panel.vehicle.Vehicle` or of its
:class:`~fastsim_panel.vehicle.ValidationTargets`, with the workbook unit, the factor to
the model's unit, the parser (:class:`Kind`) and the allowed range (:class:`Range`).
The workbook reader, the FASTSim CSV importer and the writer all go through it; an
import-time check keeps it in step with the Vehicle dataclass's fields.

References
----------
FASTSim 2 vehicle database ``FASTSim_py_veh_db.csv`` and vehicle loader
(``fastsim/vehicle.py``, ``vehicle_base.NEW_TO_OLD`` for the legacy names), NREL,
Apache-2.0.
"""

from __future__ import annotations

import dataclasses
import enum
import math
from dataclasses import dataclass
from typing import Any, Mapping

from fastsim_panel import units
from fastsim_panel.vehicle import (
    TRANS_GEARS_MAX,
    TRANS_GEARS_MIN,
    FcType,
    Powertrain,
    ValidationTargets,
    Vehicle,
)

DEFAULT_SHEET = "Vehicles"
NAME_COLUMN = "Scenario name"

#: Number of points of FASTSim's default fuel-converter map (``fc_pwr_out_perc``).
DEFAULT_FC_MAP_POINTS = 12
#: Number of points of FASTSim's default motor map (``mc_pwr_out_perc``).
DEFAULT_MC_MAP_POINTS = 11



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
    """Allowed interval of a numeric value; ``lo_open`` / ``hi_open`` exclude the end.

    Parameters
    ----------
    lo : float, default -inf
        Lower end, in the unit of the value.
    hi : float, default inf
        Upper end, in the unit of the value.
    lo_open : bool, default False
        Exclude the lower end.
    hi_open : bool, default False
        Exclude the upper end.
    """

    lo: float = -math.inf
    hi: float = math.inf
    lo_open: bool = False
    hi_open: bool = False

    def contains(self, x: float) -> bool:
        above = x > self.lo if self.lo_open else x >= self.lo
        below = x < self.hi if self.hi_open else x <= self.hi
        return above and below

    def describe(self) -> str:
        if self.lo == -math.inf and self.hi == math.inf:
            return "any number"
        if self.hi == math.inf:
            return f"{'>' if self.lo_open else '>='} {self.lo:g}"
        if self.lo == -math.inf:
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

    Parameters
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
    Column("fc_fuel_cut_speed_mps", "fc_fuel_cut_speed_mps", "m/s", _F, NONNEG, required=False,
           note="Not a FASTSim column; empty = 0 (no deceleration fuel cut-off, as FASTSim)"),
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
HEADER_ALIASES: dict[str, Column] = {
    **{c.legacy: c for c in COLUMNS if c.legacy},
    **{c.name.replace(" ", "_"): c for c in COLUMNS},
    **COLUMN_BY_NAME,
}

GROUP_ORDER = (
    "vehicle", "fuel storage", "fuel converter", "motor", "battery",
    "wheels", "hybrid controls", "misc", "validation",
)


def _check_table() -> None:
    """Import-time consistency check of :data:`COLUMNS` against the Vehicle dataclass's fields."""
    vehicle_fields = {f.name for f in dataclasses.fields(Vehicle)} - {"validation"}
    val_fields = {f.name for f in dataclasses.fields(ValidationTargets)}
    mapped = {c.field for c in COLUMNS if c.field}
    missing = (vehicle_fields - mapped) | {f"validation.{v}" for v in val_fields} - mapped
    unknown = {m for m in mapped if m not in vehicle_fields and m.removeprefix("validation.") not in val_fields}
    if missing or unknown:  # pragma: no cover - a new or renamed Vehicle field must update the table
        raise RuntimeError(f"workbook COLUMNS out of step with Vehicle: missing {missing}, unknown {unknown}")
    groups = [c.group for c in COLUMNS]
    if groups != sorted(groups, key=GROUP_ORDER.index):  # pragma: no cover
        raise RuntimeError("workbook COLUMNS are not ordered by group")


_check_table()
