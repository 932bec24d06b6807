"""Private test helper: build Vehicle / Cycle objects from FASTSim 2 CSV files.

Used by the engine tests until they switch to the workbook loader; maps FASTSim's
column names onto :class:`fastsim_panel.vehicle.Vehicle` fields (same table as the
brief of the workbook work).  Data: ``tests/data/reference/`` (FASTSim 2.1.5,
Apache-2.0, see SOURCE.txt there).
"""

from __future__ import annotations

import ast
import csv
import dataclasses
import math
from pathlib import Path

import numpy as np

from fastsim_panel.cycle import Cycle
from fastsim_panel.units import MPS_PER_MPH
from fastsim_panel.vehicle import FcType, Powertrain, Vehicle

REF_DIR = Path(__file__).parent / "data" / "reference"

RENAME = {
    "veh_pt_type": "powertrain", "glider_kg": "glider_mass_kg", "veh_cg_m": "cg_height_m",
    "cargo_kg": "cargo_mass_kg", "veh_override_kg": "mass_override_kg", "fs_max_kw": "fs_max_power_kw",
    "fs_secs_to_peak_pwr": "fs_time_to_peak_s", "fs_kwh": "fs_energy_kwh",
    "fs_kwh_per_kg": "fs_specific_energy_kwh_per_kg", "fc_max_kw": "fc_max_power_kw",
    "fc_pwr_out_perc": "fc_power_out_frac", "fc_sec_to_peak_pwr": "fc_time_to_peak_s",
    "fc_base_kg": "fc_base_mass_kg", "fc_kw_per_kg": "fc_specific_power_kw_per_kg",
    "min_fc_time_on": "min_fc_time_on_s", "idle_fc_kw": "idle_fc_power_kw", "mc_max_kw": "mc_max_power_kw",
    "mc_pwr_out_perc": "mc_power_out_frac", "mc_sec_to_peak_pwr": "mc_time_to_peak_s",
    "mc_pe_kg_per_kw": "mc_specific_mass_kg_per_kw", "mc_pe_base_kg": "mc_base_mass_kg",
    "ess_max_kw": "ess_max_power_kw", "ess_max_kwh": "ess_max_energy_kwh",
    "ess_kg_per_kwh": "ess_specific_mass_kg_per_kwh", "ess_base_kg": "ess_base_mass_kg",
    "wheel_coef_of_fric": "wheel_friction_coef", "ess_dischg_to_fc_max_eff_perc": "ess_dischg_to_fc_max_eff_frac",
    "ess_chg_to_fc_max_eff_perc": "ess_chg_to_fc_max_eff_frac", "max_accel_buffer_mph": "max_accel_buffer_speed_mps",
    "max_accel_buffer_perc_of_useable_soc": "max_accel_buffer_frac_of_usable_soc",
    "perc_high_acc_buf": "high_accel_buffer_frac", "mph_fc_on": "fc_on_speed_mps",
    "kw_demand_fc_on": "fc_on_power_demand_kw", "aux_kw": "aux_power_kw", "trans_kg": "trans_mass_kg",
    "Scenario name": "name", "Scenario_name": "name", "scenario_name": "name", "veh_year": "year",
}
# legacy (camelCase) FASTSim column names of some vehdb files -> snake_case (FASTSim vehicle_base.NEW_TO_OLD)
LEGACY = {
    "vehYear": "veh_year", "vehPtType": "veh_pt_type", "dragCoef": "drag_coef",
    "frontalAreaM2": "frontal_area_m2", "gliderKg": "glider_kg", "vehCgM": "veh_cg_m",
    "driveAxleWeightFrac": "drive_axle_weight_frac", "wheelBaseM": "wheel_base_m", "cargoKg": "cargo_kg",
    "vehOverrideKg": "veh_override_kg", "maxFuelStorKw": "fs_max_kw",
    "fuelStorSecsToPeakPwr": "fs_secs_to_peak_pwr", "fuelStorKwh": "fs_kwh",
    "fuelStorKwhPerKg": "fs_kwh_per_kg", "maxFuelConvKw": "fc_max_kw", "fcEffMap": "fc_eff_map",
    "fcEffType": "fc_eff_type", "fuelConvSecsToPeakPwr": "fc_sec_to_peak_pwr", "fuelConvBaseKg": "fc_base_kg",
    "fuelConvKwPerKg": "fc_kw_per_kg", "mcPwrOutPerc": "mc_pwr_out_perc", "maxMotorKw": "mc_max_kw",
    "motorSecsToPeakPwr": "mc_sec_to_peak_pwr", "stopStart": "stop_start", "mcPeKgPerKw": "mc_pe_kg_per_kw",
    "mcPeBaseKg": "mc_pe_base_kg", "maxEssKw": "ess_max_kw", "maxEssKwh": "ess_max_kwh",
    "essKgPerKwh": "ess_kg_per_kwh", "essBaseKg": "ess_base_kg", "essRoundTripEff": "ess_round_trip_eff",
    "essLifeCoefA": "ess_life_coef_a", "essLifeCoefB": "ess_life_coef_b",
    "wheelInertiaKgM2": "wheel_inertia_kg_m2", "numWheels": "num_wheels", "wheelRrCoef": "wheel_rr_coef",
    "wheelRadiusM": "wheel_radius_m", "wheelCoefOfFric": "wheel_coef_of_fric", "minSoc": "min_soc",
    "maxSoc": "max_soc", "essDischgToFcMaxEffPerc": "ess_dischg_to_fc_max_eff_perc",
    "essChgToFcMaxEffPerc": "ess_chg_to_fc_max_eff_perc", "maxAccelBufferMph": "max_accel_buffer_mph",
    "maxAccelBufferPercOfUseableSoc": "max_accel_buffer_perc_of_useable_soc",
    "percHighAccBuf": "perc_high_acc_buf", "mphFcOn": "mph_fc_on", "kwDemandFcOn": "kw_demand_fc_on",
    "altEff": "alt_eff", "chgEff": "chg_eff", "auxKw": "aux_kw", "forceAuxOnFC": "force_aux_on_fc",
    "transKg": "trans_kg", "transEff": "trans_eff", "compMassMultiplier": "comp_mass_multiplier",
    "essToFuelOkError": "ess_to_fuel_ok_error", "maxRegen": "max_regen", "minFcTimeOn": "min_fc_time_on",
    "idleFcKw": "idle_fc_kw", "mcEffMap": "mc_eff_map", "fcPwrOutPerc": "fc_pwr_out_perc",
}
MPH_FIELDS = {"max_accel_buffer_speed_mps", "fc_on_speed_mps"}
ARRAY_FIELDS = {"fc_eff_map", "fc_power_out_frac", "mc_eff_map", "mc_power_out_frac"}
BOOL_FIELDS = {"stop_start", "force_aux_on_fc"}
FIELDS = {f.name: f for f in dataclasses.fields(Vehicle)}


def _value(name: str, raw: str):
    raw = raw.strip()
    if raw == "" or raw.lower() == "nan":
        return None
    if name in ARRAY_FIELDS:
        return tuple(float(x) for x in ast.literal_eval(raw))
    if name in BOOL_FIELDS:
        return raw.lower() in ("true", "1", "1.0")
    if name == "powertrain":
        return Powertrain(raw)
    if name == "fc_eff_type":
        return FcType(raw)
    if name == "name":
        return raw
    if raw.endswith("%"):
        return float(raw[:-1]) / 100.0
    x = float(raw)
    if name in ("year", "num_wheels"):
        return int(x)
    if name in MPH_FIELDS:
        return x * MPS_PER_MPH
    return x


def vehicle_from_params(params: dict[str, str]) -> Vehicle:
    """Vehicle from FASTSim column -> cell text; empty cells keep the Vehicle default."""
    kw = {}
    for col, raw in params.items():
        col = LEGACY.get(col, col)
        name = RENAME.get(col, col)
        if name not in FIELDS or name == "validation":
            continue
        v = _value(name, raw)
        if v is None:
            if name == "name":
                continue
            if FIELDS[name].default is dataclasses.MISSING:
                raise ValueError(f"missing required column {col}")
            continue
        kw[name] = v
    return Vehicle(**kw)


def db_vehicles(path: Path | None = None) -> dict[int, Vehicle]:
    """All rows of FASTSim_py_veh_db.csv keyed by ``selection``."""
    path = path or REF_DIR / "FASTSim_py_veh_db.csv"
    out = {}
    with open(path, newline="", encoding="utf-8") as f:
        for row in csv.DictReader(f):
            out[int(row["selection"])] = vehicle_from_params(row)
    return out


def vehdb_vehicle(path: Path) -> Vehicle:
    """One vehdb file ("Param Name,Param Value" rows)."""
    params = {}
    with open(path, newline="", encoding="utf-8") as f:
        rdr = csv.reader(f)
        next(rdr)
        for row in rdr:
            if len(row) >= 3 and row[1]:
                params[row[1]] = row[2]
    return vehicle_from_params(params)


def vehicle_for_source(source: str) -> Vehicle:
    """Vehicle named by a reference ``vehicle_source`` (``FASTSim_py_veh_db.csv#N`` or ``vehdb/<file>``)."""
    if source.startswith("FASTSim_py_veh_db.csv#"):
        return _DB()[int(source.split("#")[1])]
    return vehdb_vehicle(REF_DIR / "vehdb" / source.split("/", 1)[1])


_db_cache: dict = {}


def _DB():
    if not _db_cache:
        _db_cache.update(db_vehicles())
    return _db_cache


def load_cycle_csv(name: str) -> Cycle:
    """A FASTSim cycle CSV (cycSecs, cycMps, cycGrade, cycRoadType) from tests/data/reference/cycles."""
    path = REF_DIR / "cycles" / f"{name}.csv"
    with open(path, newline="", encoding="utf-8-sig") as f:
        rows = list(csv.DictReader(f))
    col = lambda k: np.array([float(r[k]) for r in rows])  # noqa: E731
    return Cycle(name, col("cycSecs"), col("cycMps"), col("cycGrade"), col("cycRoadType"))


def reference_rows() -> list[dict]:
    """Rows of fastsim_2_1_5_cycles.csv with numbers parsed (empty -> None)."""
    out = []
    with open(REF_DIR / "fastsim_2_1_5_cycles.csv", newline="", encoding="utf-8") as f:
        for row in csv.DictReader(f):
            r = dict(row)
            for k in ("mpgge", "kwh_per_mi", "dist_mi", "fuel_kwh", "ess_chem_kwh", "soc_init", "soc_final",
                      "max_speed_shortfall_mps"):
                r[k] = float(row[k]) if row[k] not in ("", None) else None
                if r[k] is not None and math.isnan(r[k]):
                    r[k] = None
            out.append(r)
    return out
