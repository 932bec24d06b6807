"""Vehicle model inputs: one frozen dataclass holding what a user specifies.

Names are SI with the unit in the name.  The FASTSim / workbook column names are
mapped onto these in :mod:`fastsim_panel.workbook` (one explicit table) and never
appear here.  Derived quantities (mass, efficiency arrays, ...) are computed by
functions of this module from the inputs; the engine consumes them.

References
----------
FASTSim 2 vehicle database and Excel tool, NREL (Apache-2.0).
Gonder, J. et al., "FASTSim Validation Report", NREL/TP-5400-81097, 2021.
"""

from __future__ import annotations

import dataclasses
import enum
from dataclasses import dataclass, field


class Powertrain(enum.Enum):
    """Powertrain architecture (FASTSim ``veh_pt_type``)."""

    CONV = "Conv"
    HEV = "HEV"
    PHEV = "PHEV"
    BEV = "BEV"


class FcType(enum.Enum):
    """Fuel converter type (FASTSim ``fc_eff_type``): selects the default efficiency map."""

    SI = "SI"
    ATKINSON = "Atkinson"
    DIESEL = "Diesel"
    H2FC = "H2FC"
    HD_DIESEL = "HD_Diesel"


def _f(unit: str, doc: str, default=dataclasses.MISSING, group: str = "vehicle"):
    """Dataclass field carrying its unit, description and workbook group as metadata."""
    kw = {"metadata": {"unit": unit, "doc": doc, "group": group}}
    if default is not dataclasses.MISSING:
        kw["default"] = default
    return field(**kw)


@dataclass(frozen=True)
class ValidationTargets:
    """Published values a vehicle is checked against (EPA window sticker, 0-60 tests).

    ``None`` where not known.
    """

    udds_mpgge: float | None = _f("mpgge", "EPA label (adjusted) city fuel economy", None, "validation")
    hwy_mpgge: float | None = _f("mpgge", "EPA label (adjusted) highway fuel economy", None, "validation")
    comb_mpgge: float | None = _f("mpgge", "EPA label (adjusted) combined fuel economy", None, "validation")
    udds_kwh_per_mi: float | None = _f("kWh/mi", "EPA label city electricity consumption", None, "validation")
    hwy_kwh_per_mi: float | None = _f("kWh/mi", "EPA label highway electricity consumption", None, "validation")
    comb_kwh_per_mi: float | None = _f("kWh/mi", "EPA label combined electricity consumption", None, "validation")
    cd_range_mi: float | None = _f("mi", "EPA label charge-depleting range (PHEV)", None, "validation")
    const65_mph_kwh_per_mi: float | None = _f("kWh/mi", "constant 65 mph consumption", None, "validation")
    const60_mph_kwh_per_mi: float | None = _f("kWh/mi", "constant 60 mph consumption", None, "validation")
    const55_mph_kwh_per_mi: float | None = _f("kWh/mi", "constant 55 mph consumption", None, "validation")
    const45_mph_kwh_per_mi: float | None = _f("kWh/mi", "constant 45 mph consumption", None, "validation")
    unadj_udds_kwh_per_mi: float | None = _f("kWh/mi", "unadjusted UDDS consumption", None, "validation")
    unadj_hwy_kwh_per_mi: float | None = _f("kWh/mi", "unadjusted HWFET consumption", None, "validation")
    accel_0_60_s: float | None = _f("s", "measured / published 0-60 mph time", None, "validation")
    ess_life_mi: float | None = _f("mi", "battery life", None, "validation")
    range_mi: float | None = _f("mi", "EPA label range (BEV)", None, "validation")
    base_cost_usd: float | None = _f("USD", "vehicle base cost", None, "validation")
    msrp_usd: float | None = _f("USD", "manufacturer's suggested retail price", None, "validation")


@dataclass(frozen=True)
class Vehicle:
    """All inputs of one vehicle, in SI units.

    Array inputs (efficiency maps) are tuples of floats so the object is hashable
    and immutable; ``None`` means "use FASTSim's default for this component type".
    Use :func:`dataclasses.replace` to derive a modified vehicle.
    """

    name: str = _f("-", "vehicle name (FASTSim 'Scenario name')")
    powertrain: Powertrain = _f("-", "powertrain type: Conv, HEV, PHEV, BEV")
    year: int | None = _f("-", "model year", None)
    # --- vehicle / glider
    drag_coef: float = _f("-", "aerodynamic drag coefficient", 0.3)
    frontal_area_m2: float = _f("m2", "frontal area", 2.2)
    glider_mass_kg: float = _f("kg", "glider mass (vehicle without powertrain)", 1000.0)
    cg_height_m: float = _f("m", "centre-of-gravity height", 0.53)
    drive_axle_weight_frac: float = _f("-", "fraction of weight on the drive axle", 0.61)
    wheel_base_m: float = _f("m", "wheel base", 2.6)
    cargo_mass_kg: float = _f("kg", "cargo mass", 136.0)
    mass_override_kg: float | None = _f("kg", "total test mass; replaces the component sum when given", None)
    comp_mass_multiplier: float = _f("-", "multiplier on component masses (packaging, structure)", 1.4)
    # --- fuel storage
    fs_max_power_kw: float = _f("kW", "fuel storage maximum power", 2000.0, "fuel storage")
    fs_time_to_peak_s: float = _f("s", "fuel storage time to peak power", 1.0, "fuel storage")
    fs_energy_kwh: float = _f("kWh", "fuel storage energy", 0.0, "fuel storage")
    fs_specific_energy_kwh_per_kg: float = _f("kWh/kg", "fuel storage specific energy", 9.89, "fuel storage")
    # --- fuel converter
    fc_max_power_kw: float = _f("kW", "fuel converter (engine / fuel cell) rated power", 0.0, "fuel converter")
    fc_eff_type: FcType = _f("-", "fuel converter type (selects the default map)", FcType.SI, "fuel converter")
    fc_eff_map: tuple[float, ...] | None = _f("-", "efficiency at the output fractions; None = default for the type", None, "fuel converter")
    fc_power_out_frac: tuple[float, ...] | None = _f("-", "output power fractions of the map; None = default", None, "fuel converter")
    fc_time_to_peak_s: float = _f("s", "fuel converter time to peak power (transient ramp)", 6.0, "fuel converter")
    fc_base_mass_kg: float = _f("kg", "fuel converter base mass", 61.0, "fuel converter")
    fc_specific_power_kw_per_kg: float = _f("kW/kg", "fuel converter specific power", 2.13, "fuel converter")
    min_fc_time_on_s: float = _f("s", "minimum engine on-time (hybrid control)", 30.0, "fuel converter")
    idle_fc_power_kw: float = _f("kW", "fuel power at idle", 2.5, "fuel converter")
    # --- motor
    mc_max_power_kw: float = _f("kW", "motor rated power", 0.0, "motor")
    mc_power_out_frac: tuple[float, ...] | None = _f("-", "output power fractions of the motor map; None = default", None, "motor")
    mc_eff_map: tuple[float, ...] | None = _f("-", "motor efficiency at the output fractions; None = size-blended default", None, "motor")
    mc_time_to_peak_s: float = _f("s", "motor time to peak power", 4.0, "motor")
    mc_specific_mass_kg_per_kw: float = _f("kg/kW", "motor and power electronics mass per kW", 0.833, "motor")
    mc_base_mass_kg: float = _f("kg", "motor and power electronics base mass", 21.6, "motor")
    # --- battery (energy storage system)
    ess_max_power_kw: float = _f("kW", "battery maximum power", 0.0, "battery")
    ess_max_energy_kwh: float = _f("kWh", "battery energy capacity", 0.0, "battery")
    ess_specific_mass_kg_per_kwh: float = _f("kg/kWh", "battery mass per kWh", 8.0, "battery")
    ess_base_mass_kg: float = _f("kg", "battery base mass", 75.0, "battery")
    ess_round_trip_eff: float = _f("-", "battery round-trip efficiency", 0.97, "battery")
    ess_life_coef_a: float = _f("-", "battery life coefficient a", 110.0, "battery")
    ess_life_coef_b: float = _f("-", "battery life coefficient b", -0.6811, "battery")
    min_soc: float = _f("-", "minimum state of charge", 0.4, "battery")
    max_soc: float = _f("-", "maximum state of charge", 0.8, "battery")
    # --- wheels
    wheel_inertia_kg_m2: float = _f("kg*m2", "rotational inertia of one wheel", 0.815, "wheels")
    num_wheels: int = _f("-", "number of wheels", 4, "wheels")
    wheel_rr_coef: float = _f("-", "rolling resistance coefficient", 0.006, "wheels")
    wheel_radius_m: float = _f("m", "wheel radius", 0.336, "wheels")
    wheel_friction_coef: float = _f("-", "tyre-road friction coefficient (traction limit)", 0.7, "wheels")
    # --- hybrid controls
    ess_dischg_to_fc_max_eff_frac: float = _f("-", "battery discharge relative to the engine's most efficient point", 0.0, "hybrid controls")
    ess_chg_to_fc_max_eff_frac: float = _f("-", "battery charge relative to the engine's most efficient point", 0.0, "hybrid controls")
    max_accel_buffer_speed_mps: float = _f("m/s", "speed at which the acceleration SOC buffer is zero", 26.8, "hybrid controls")
    max_accel_buffer_frac_of_usable_soc: float = _f("-", "acceleration buffer as fraction of usable SOC", 0.2, "hybrid controls")
    high_accel_buffer_frac: float = _f("-", "fraction of the acceleration buffer for high acceleration", 0.0, "hybrid controls")
    fc_on_speed_mps: float = _f("m/s", "speed above which the engine is forced on", 24.6, "hybrid controls")
    fc_on_power_demand_kw: float = _f("kW", "power demand above which the engine is forced on", 100.0, "hybrid controls")
    max_regen: float = _f("-", "maximum fraction of braking energy recovered", 0.98, "hybrid controls")
    stop_start: bool = _f("-", "engine stop/start (conventional vehicles)", False, "hybrid controls")
    force_aux_on_fc: bool = _f("-", "auxiliary load always supplied by the engine", False, "hybrid controls")
    ess_to_fuel_ok_error: float = _f("-", "allowed battery-to-fuel energy imbalance (SOC iteration)", 0.005, "hybrid controls")
    # --- misc
    alt_eff: float = _f("-", "alternator efficiency", 1.0, "misc")
    chg_eff: float = _f("-", "charger (wall to battery) efficiency", 0.86, "misc")
    aux_power_kw: float = _f("kW", "auxiliary electrical load", 0.7, "misc")
    trans_mass_kg: float = _f("kg", "transmission mass", 114.0, "misc")
    trans_eff: float = _f("-", "transmission efficiency", 0.92, "misc")
    # --- validation values (not simulation inputs)
    validation: ValidationTargets = field(default_factory=ValidationTargets, metadata={"unit": "-", "doc": "published values", "group": "validation"})

    def replace(self, **changes) -> "Vehicle":
        """Return a copy with some inputs changed (``dataclasses.replace``)."""
        return dataclasses.replace(self, **changes)


def input_fields() -> list[dataclasses.Field]:
    """The simulation input fields of :class:`Vehicle` (without ``name`` and ``validation``)."""
    return [f for f in dataclasses.fields(Vehicle) if f.name not in ("name", "validation")]
