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
import math
import weakref
from dataclasses import dataclass, field

import numpy as np

from .units import GRAVITY_MPS2, MPS_PER_MPH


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
    fc_fuel_cut_speed_mps: float = _f(
        "m/s", "deceleration fuel cut-off: no fuel while the engine has no traction demand above this speed; "
        "0 = never (FASTSim)", 0.0, "fuel converter")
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
    max_accel_buffer_speed_mps: float = _f("m/s", "speed at which the acceleration SOC buffer is zero (FASTSim default 60 mph)", 60.0 * MPS_PER_MPH, "hybrid controls")
    max_accel_buffer_frac_of_usable_soc: float = _f("-", "acceleration buffer as fraction of usable SOC", 0.2, "hybrid controls")
    high_accel_buffer_frac: float = _f("-", "fraction of the acceleration buffer for high acceleration", 0.0, "hybrid controls")
    fc_on_speed_mps: float = _f("m/s", "speed above which the engine is forced on", 24.6, "hybrid controls")
    fc_on_power_demand_kw: float = _f("kW", "power demand above which the engine is forced on", 100.0, "hybrid controls")
    max_regen: float = _f("-", "maximum fraction of braking energy recovered", 0.98, "hybrid controls")
    stop_start: bool = _f("-", "engine stop/start (conventional vehicles): FASTSim's micro-hybrid, the motor "
                          "gives no propulsion; without motor and battery FASTSim idles (see stop_start_aux_battery)",
                          False, "hybrid controls")
    stop_start_aux_battery: bool = _f(
        "-", "with stop_start and no traction battery: engine off at standstill and fuel cut-off when "
        "decelerating, the aux load drawn from the 12 V battery and returned by the alternator; "
        "False = FASTSim 2.1.5 (idles)", False, "hybrid controls")
    force_aux_on_fc: bool = _f("-", "auxiliary load always supplied by the engine", False, "hybrid controls")
    ess_to_fuel_ok_error: float = _f("-", "allowed battery-to-fuel energy imbalance (SOC iteration)", 0.005, "hybrid controls")
    # --- misc
    alt_eff: float = _f("-", "alternator efficiency", 1.0, "misc")
    chg_eff: float = _f("-", "charger (wall to battery) efficiency", 0.86, "misc")
    aux_power_kw: float = _f("kW", "auxiliary electrical load", 0.7, "misc")
    trans_mass_kg: float = _f("kg", "transmission mass", 114.0, "misc")
    trans_eff: float = _f("-", "transmission efficiency", 0.92, "misc")
    trans_num_gears: int | None = _f(
        "-", "number of transmission gears for the transmission-dependent engine map (report 3.2); "
        "None = off, FASTSim's base map", None, "misc")
    thermal_param_set: str | None = _f(
        "-", "thermal parameter set used when the thermal model is on (a bundled set or a row of the "
        "workbook's Thermal sheet); None = the default of the vehicle class (car_si, car_diesel, hybrid, "
        "phev, bev); Conditions.thermal_params overrides it", None, "misc")
    # --- validation values (not simulation inputs)
    validation: ValidationTargets = field(default_factory=ValidationTargets, metadata={"unit": "-", "doc": "published values", "group": "validation"})

    def replace(self, **changes) -> "Vehicle":
        """Return a copy with some inputs changed (``dataclasses.replace``).

        Parameters
        ----------
        **changes
            Field names of :class:`Vehicle` and their new values (SI units, as the fields).
        """
        return dataclasses.replace(self, **changes)


def input_fields() -> list[dataclasses.Field]:
    """The simulation input fields of :class:`Vehicle` (without ``name`` and ``validation``)."""
    return [f for f in dataclasses.fields(Vehicle) if f.name not in ("name", "validation")]


# =============================================================================================
# Derived quantities (FASTSim 2.1.5 ``Vehicle.set_derived`` / ``set_veh_mass``, re-derived here).
# Pure functions of a Vehicle; the engine packs them for its kernel.
#
# References: Brooker, A. et al., "FASTSim: A Model to Estimate Vehicle Efficiency, Cost and
# Performance", SAE 2015-01-0973; Gonder, J. et al., NREL/TP-5400-81097, 2021, sec. 2.
# =============================================================================================

# --- FASTSim 2.1.5 default curves (parameters.py); facts, listed in design.md
FC_POWER_OUT_FRAC_DEFAULT = np.array(
    [0.0, 0.005, 0.015, 0.04, 0.06, 0.10, 0.14, 0.20, 0.40, 0.60, 0.80, 1.00])
FC_EFF_MAP_DEFAULT = {
    FcType.SI: np.array([0.10, 0.12, 0.16, 0.22, 0.28, 0.33, 0.35, 0.36, 0.35, 0.34, 0.32, 0.30]),
    FcType.ATKINSON: np.array([0.10, 0.12, 0.28, 0.35, 0.375, 0.39, 0.40, 0.40, 0.38, 0.37, 0.36, 0.35]),
    FcType.DIESEL: np.array([0.10, 0.14, 0.20, 0.26, 0.32, 0.39, 0.41, 0.42, 0.41, 0.38, 0.36, 0.34]),
    FcType.H2FC: np.array([0.10, 0.30, 0.36, 0.45, 0.50, 0.56, 0.58, 0.60, 0.58, 0.57, 0.55, 0.54]),
    FcType.HD_DIESEL: np.array([0.10, 0.14, 0.20, 0.26, 0.32, 0.39, 0.41, 0.42, 0.41, 0.38, 0.36, 0.34]),
}
MC_POWER_OUT_FRAC_DEFAULT = np.array([0.0, 0.02, 0.04, 0.06, 0.08, 0.10, 0.20, 0.40, 0.60, 0.80, 1.00])
MC_EFF_LARGE_BASELINE = np.array([0.83, 0.85, 0.87, 0.89, 0.90, 0.91, 0.93, 0.94, 0.94, 0.93, 0.92])
MC_EFF_SMALL_BASELINE = np.array([0.12, 0.16, 0.21, 0.29, 0.35, 0.42, 0.75, 0.92, 0.93, 0.93, 0.92])
MC_MODERN_PEAK_EFF = 0.95  # the large-motor curve is shifted so its peak is this [-]
MC_SMALL_POWER_KW = 7.5  # rated power at or below which the small-motor curve applies [kW]
MC_LARGE_POWER_KW = 75.0  # rated power at or above which the large-motor curve applies [kW]

#: Fractions of rated power at which the fuel-converter efficiency is tabulated
#: for the simulation (100 points: 0-3 % by 0.1 %, 3-7 % by 0.5 %, 7-60 % by 1 %, 60-100 % by 5 %).
FC_FRAC_GRID = np.r_[np.arange(0.0, 3.0, 0.1), np.arange(3.0, 7.0, 0.5),
                     np.arange(7.0, 60.0, 1.0), np.arange(60.0, 105.0, 5.0)] / 100.0
#: Fractions of rated power at which the motor efficiency is tabulated (101 points).
MC_FRAC_GRID = np.linspace(0.0, 1.0, 101)

for _arr in (FC_POWER_OUT_FRAC_DEFAULT, *FC_EFF_MAP_DEFAULT.values(), MC_POWER_OUT_FRAC_DEFAULT,
             MC_EFF_LARGE_BASELINE, MC_EFF_SMALL_BASELINE, FC_FRAC_GRID, MC_FRAC_GRID):
    _arr.setflags(write=False)  # shared defaults: read-only

#: Regenerative-braking control curve parameters (FASTSim ``regen_a``, ``regen_b``).
REGEN_A = 500.0
REGEN_B = 0.99
#: Speed used for the maximum-regeneration energy of the SOC buffers [m/s] (FASTSim's 27 m/s).
MAX_REGEN_SPEED_MPS = 27.0


# --- transmission-dependent engine map (report section 3.2, Figure 17)
#: Gear count at which the transmission-dependent map equals FASTSim's base map [-].
TRANS_REF_GEARS = 6
#: Gear counts the adjustment is defined for [-] (the report's maps: 4 to 9; 10 extrapolated).
TRANS_GEARS_MIN = 4
TRANS_GEARS_MAX = 10
#: Relative engine-efficiency change per gear above (below) TRANS_REF_GEARS at moderate and high
#: output [-/gear].  Figure 17 is not available as numbers; 2 %/gear is the size of this
#: project's EPA-fleet fit of 7-8 vs <=6-speed transmissions (fastsim_panel.epa
#: DEFAULT_TRANS_MAPS: +4.9 % at 40 %, +4.2 % at 20 %, +2.8 % at 100 % output for ~2 more gears).
TRANS_EFF_GAIN_PER_GEAR = 0.02
#: Output fraction up to which the gear count leaves the efficiency unchanged [-] (report 3.2:
#: "the engine efficiency is similar during operation points at roughly 20% of engine output power").
TRANS_MAP_NEUTRAL_FRAC = 0.20
#: Output fraction from which the full per-gear change applies [-] ("moderate and high power").
TRANS_MAP_FULL_FRAC = 0.40


def transmission_eff_multiplier(frac: np.ndarray, num_gears: int | None) -> np.ndarray:
    """Engine-efficiency multiplier of the transmission-dependent map [-].

    Report section 3.2 (Gonder et al. 2021, Figures 16-17): more gears keep the engine nearer its
    efficient region, which FASTSim represents by gear-count-dependent efficiency-vs-power curves
    that are "improved for moderate and high power levels" and "similar ... at roughly 20% of
    engine output power".  Here::

        m(x, n) = 1 + TRANS_EFF_GAIN_PER_GEAR * (n - TRANS_REF_GEARS) * r(x),
        r(x) = clip((x - 0.20) / (0.40 - 0.20), 0, 1)

    so the base map is kept at and below 20 % output, and ``n`` gears change the efficiency by
    2 %/gear (relative) from 40 % output up.

    Parameters
    ----------
    frac : ndarray
        engine output as a fraction of rated power [-].
    num_gears : int or None
        gear count; ``None`` = off (all ones).

    Returns
    -------
    ndarray
        multiplier on the efficiency [-], same shape as ``frac``.
    """
    x = np.asarray(frac, float)
    if num_gears is None:
        return np.ones_like(x)
    ramp = np.clip((x - TRANS_MAP_NEUTRAL_FRAC) / (TRANS_MAP_FULL_FRAC - TRANS_MAP_NEUTRAL_FRAC), 0.0, 1.0)
    return 1.0 + TRANS_EFF_GAIN_PER_GEAR * (int(num_gears) - TRANS_REF_GEARS) * ramp


# --- stop/start with the 12 V battery (``Vehicle.stop_start_aux_battery``; report section 3.5)
#: Energy round-trip efficiency of the 12 V (AGM / enhanced flooded lead-acid) battery [-]
#: (lead-acid: ~75-85 % energy efficiency at moderate rates).
STOP_START_BATTERY_RTE = 0.80
#: Largest alternator output spent on recharging the 12 V battery [kW] (a 14 V, 150 A alternator
#: delivers ~2.1 kW in all; recharge above the aux load limited to 2 kW).
STOP_START_RECHARGE_MAX_KW = 2.0
#: Usable energy of the 12 V battery for engine-off periods [kJ] (70 Ah x 12 V at ~12 %
#: depth of discharge = 0.1 kWh); at that deficit the engine restarts and idles to recharge.
STOP_START_BATTERY_USABLE_KJ = 360.0


@dataclass(frozen=True)
class ComponentMasses:
    """Masses making up the vehicle [kg] (each already times the component multiplier).

    Parameters
    ----------
    ess_kg : float
        Battery mass [kg].
    mc_kg : float
        Motor and power electronics mass [kg].
    fc_kg : float
        Fuel converter mass [kg].
    fs_kg : float
        Fuel storage mass [kg].
    trans_kg : float
        Transmission mass [kg].
    total_kg : float
        Total vehicle test mass [kg].
    """

    ess_kg: float
    mc_kg: float
    fc_kg: float
    fs_kg: float
    trans_kg: float
    total_kg: float


def _ratio(amount: float, specific: float) -> float:
    """amount / specific, infinite for a zero specific value (e.g. kW per kg = 0)."""
    if amount == 0:
        return 0.0
    return amount / specific if specific != 0 else float("inf")


def component_masses(veh: Vehicle) -> ComponentMasses:
    """Vehicle test mass from its components (FASTSim ``set_veh_mass``).

    total = glider + cargo + trans x k + k x (ESS + motor + fuel converter + fuel storage),
    k = ``comp_mass_multiplier``; a component with zero rated power (or energy) weighs
    nothing; ``mass_override_kg`` > 0 replaces the total.

    Parameters
    ----------
    veh : Vehicle

    Returns
    -------
    ComponentMasses
        component and total masses [kg].
    """
    k = veh.comp_mass_multiplier
    if veh.ess_max_energy_kwh == 0 or veh.ess_max_power_kw == 0:
        ess = 0.0
    else:
        ess = (veh.ess_max_energy_kwh * veh.ess_specific_mass_kg_per_kwh + veh.ess_base_mass_kg) * k
    mc = 0.0 if veh.mc_max_power_kw == 0 else (
        veh.mc_base_mass_kg + veh.mc_specific_mass_kg_per_kw * veh.mc_max_power_kw) * k
    fc = 0.0 if veh.fc_max_power_kw == 0 else (
        _ratio(veh.fc_max_power_kw, veh.fc_specific_power_kw_per_kg) + veh.fc_base_mass_kg) * k
    fs = 0.0 if veh.fs_max_power_kw == 0 else _ratio(veh.fs_energy_kwh, veh.fs_specific_energy_kwh_per_kg) * k
    trans = veh.trans_mass_kg * k
    total = veh.cargo_mass_kg + veh.glider_mass_kg + trans + ess + mc + fc + fs
    if veh.mass_override_kg is not None and veh.mass_override_kg > 0:
        total = float(veh.mass_override_kg)
    return ComponentMasses(ess, mc, fc, fs, trans, float(total))


def vehicle_mass_kg(veh: Vehicle) -> float:
    """Total vehicle test mass [kg]; see :func:`component_masses`.

    Parameters
    ----------
    veh : Vehicle
        The vehicle.
    """
    return component_masses(veh).total_kg


def max_traction_accel_mps2(veh: Vehicle) -> float:
    """Acceleration limit from tyre-road friction on the drive axle [m/s2].

    a_max = mu x f_drive x g / (1 + h_cg x mu / L)  (weight transfer to the rear
    under acceleration reduces the front-axle normal load; FASTSim ``max_trac_mps2``).

    Parameters
    ----------
    veh : Vehicle
        The vehicle (friction coefficient, drive-axle weight fraction, centre-of-gravity height,
        wheel base).
    """
    mu = veh.wheel_friction_coef
    return mu * veh.drive_axle_weight_frac * GRAVITY_MPS2 / (1.0 + veh.cg_height_m * mu / veh.wheel_base_m)


def fc_eff_map(veh: Vehicle) -> tuple[np.ndarray, np.ndarray]:
    """Fuel-converter map points: (output fraction [-], efficiency [-]).

    The vehicle's own ``fc_eff_map`` / ``fc_power_out_frac`` when given, else
    FASTSim's default for ``fc_eff_type``.

    Parameters
    ----------
    veh : Vehicle
        The vehicle (its fuel-converter map or the default map of its type).
    """
    frac = FC_POWER_OUT_FRAC_DEFAULT if veh.fc_power_out_frac is None else np.asarray(veh.fc_power_out_frac, float)
    eff = FC_EFF_MAP_DEFAULT[veh.fc_eff_type] if veh.fc_eff_map is None else np.asarray(veh.fc_eff_map, float)
    if len(frac) != len(eff):
        raise ValueError(f"{veh.name}: fuel-converter map has {len(eff)} efficiencies but {len(frac)} power fractions")
    return frac, eff


def fc_eff_curve(veh: Vehicle) -> tuple[np.ndarray, np.ndarray]:
    """Fuel-converter efficiency on the 100-point simulation grid.

    With ``trans_num_gears`` set, the interpolated map is multiplied by the
    transmission-dependent correction (:func:`transmission_eff_multiplier`, report 3.2).

    Parameters
    ----------
    veh : Vehicle
        The vehicle (its fuel-converter map or the default map of its type).

    Returns
    -------
    fc_kw_out : ndarray
        output power grid [kW] (``FC_FRAC_GRID`` x rated power).
    fc_eff : ndarray
        efficiency at those outputs [-], linear interpolation of the map.
    """
    frac, eff = fc_eff_map(veh)
    grid_eff = np.interp(FC_FRAC_GRID, frac, eff)
    if veh.trans_num_gears is not None:
        grid_eff = grid_eff * transmission_eff_multiplier(FC_FRAC_GRID, veh.trans_num_gears)
    return veh.fc_max_power_kw * FC_FRAC_GRID, grid_eff


def mc_eff_map(veh: Vehicle) -> tuple[np.ndarray, np.ndarray]:
    """Motor map points: (output fraction [-], efficiency [-]).

    Default (no ``mc_eff_map`` given): the large-motor baseline shifted up so its peak
    is 0.95, blended with the small-motor baseline by rated power (weight of the large
    curve = (P - 7.5 kW) / (75 kW - 7.5 kW), clipped to [0, 1]); FASTSim ``set_derived``.

    Parameters
    ----------
    veh : Vehicle
        The vehicle (its motor map or the size-blended default).
    """
    frac = MC_POWER_OUT_FRAC_DEFAULT if veh.mc_power_out_frac is None else np.asarray(veh.mc_power_out_frac, float)
    if veh.mc_eff_map is not None:
        eff = np.asarray(veh.mc_eff_map, float)
    else:
        large = MC_EFF_LARGE_BASELINE + (MC_MODERN_PEAK_EFF - MC_EFF_LARGE_BASELINE.max())
        w = min(max((veh.mc_max_power_kw - MC_SMALL_POWER_KW) / (MC_LARGE_POWER_KW - MC_SMALL_POWER_KW), 0.0), 1.0)
        eff = w * large + (1.0 - w) * MC_EFF_SMALL_BASELINE
    if len(frac) != len(eff):
        raise ValueError(f"{veh.name}: motor map has {len(eff)} efficiencies but {len(frac)} power fractions")
    return frac, eff


def mc_eff_curve(veh: Vehicle) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Motor efficiency on the 101-point simulation grid.

    Parameters
    ----------
    veh : Vehicle
        The vehicle (its motor map or the size-blended default).

    Returns
    -------
    mc_kw_out : ndarray
        mechanical output grid [kW].
    mc_kw_in : ndarray
        electrical input at those outputs [kW] (0 at 0).
    mc_eff : ndarray
        efficiency [-]; 0 at zero output (FASTSim's convention), the map's last value at rated power.
    """
    frac, eff = mc_eff_map(veh)
    full = np.interp(MC_FRAC_GRID, frac, eff)
    full[0] = 0.0
    full[-1] = eff[-1]
    kw_out = MC_FRAC_GRID * veh.mc_max_power_kw
    kw_in = np.zeros_like(kw_out)
    kw_in[1:] = kw_out[1:] / full[1:]
    return kw_out, kw_in, full


def has_electric_drive(veh: Vehicle) -> bool:
    """True when the vehicle has a battery with power and energy and a motor (FASTSim ``not no_elec_sys``).

    Parameters
    ----------
    veh : Vehicle
        The vehicle.
    """
    return not (veh.ess_max_energy_kwh == 0 or veh.ess_max_power_kw == 0 or veh.mc_max_power_kw == 0)


def aux_on_engine(veh: Vehicle) -> bool:
    """True when the auxiliary load is carried by the engine through the alternator (FASTSim ``no_elec_aux``).

    Parameters
    ----------
    veh : Vehicle
        The vehicle.
    """
    return (not has_electric_drive(veh)) or veh.mc_max_power_kw <= veh.aux_power_kw or veh.force_aux_on_fc


def is_plug_in(veh: Vehicle) -> bool:
    """True for vehicles charged from the grid (BEV, PHEV).

    Parameters
    ----------
    veh : Vehicle
        The vehicle.
    """
    return veh.powertrain in (Powertrain.BEV, Powertrain.PHEV)


def max_regen_kwh(mass_kg: float) -> float:
    """Kinetic energy at 27 m/s, the regeneration reference of the SOC buffers [kWh].

    Parameters
    ----------
    mass_kg : float
        Vehicle test mass [kg].
    """
    return 0.5 * mass_kg * MAX_REGEN_SPEED_MPS ** 2 / 3.6e6


#: broken rules of each vehicle checked, by ``id`` (the vehicle is frozen), with a weak
#: reference that drops the entry when the vehicle is garbage-collected
_CHECKED: dict[int, tuple[weakref.ref, tuple[str, ...]]] = {}


def check_vehicle(veh: Vehicle) -> list[str]:
    """Physical consistency rules for simulation; returns a list of broken rules (empty = fine).

    A :class:`Vehicle` is frozen, so its rules are checked once per object: every later
    simulation of the same vehicle (a diagnosis re-simulates one vehicle hundreds of times
    under changed run conditions) gets the remembered result.

    Parameters
    ----------
    veh : Vehicle
        The vehicle to check.

    Returns
    -------
    list of str
        The broken rules (a new list; empty = fine).
    """
    entry = _CHECKED.get(id(veh))
    if entry is not None and entry[0]() is veh:
        return list(entry[1])
    out = _broken_rules(veh)
    key = id(veh)

    def drop(ref, key=key):
        current = _CHECKED.get(key)
        if current is not None and current[0] is ref:
            del _CHECKED[key]

    try:
        _CHECKED[key] = (weakref.ref(veh, drop), tuple(out))
    except TypeError:  # not weakly referable (not a Vehicle): not remembered
        pass
    return out


def _broken_rules(veh: Vehicle) -> list[str]:
    """The rules of :func:`check_vehicle`, checked."""
    out = []
    for f in input_fields():
        x = getattr(veh, f.name)
        if isinstance(x, float) and not math.isfinite(x):
            out.append(f"{f.name} must be a finite number, got {x}")
        elif isinstance(x, tuple) and not all(math.isfinite(v) for v in x):
            out.append(f"{f.name} must contain finite numbers only")
    if out:
        return out
    pos = ["drag_coef", "frontal_area_m2", "wheel_radius_m", "wheel_base_m", "trans_eff"]
    for name in pos:
        if not getattr(veh, name) > 0:
            out.append(f"{name} must be > 0, got {getattr(veh, name)}")
    for name in ["glider_mass_kg", "cargo_mass_kg", "fc_max_power_kw", "mc_max_power_kw",
                 "ess_max_power_kw", "ess_max_energy_kwh", "aux_power_kw", "wheel_rr_coef"]:
        if getattr(veh, name) < 0:
            out.append(f"{name} must be >= 0, got {getattr(veh, name)}")
    if veh.powertrain is Powertrain.BEV and veh.fc_max_power_kw != 0:
        out.append(f"a BEV must have fc_max_power_kw = 0, got {veh.fc_max_power_kw}")
    if veh.powertrain is not Powertrain.CONV and not has_electric_drive(veh):
        out.append(f"a {veh.powertrain.value} needs a motor and a battery with power and energy > 0")
    if veh.powertrain is Powertrain.CONV and veh.fc_max_power_kw <= 0:
        out.append("a conventional vehicle needs fc_max_power_kw > 0")
    if has_electric_drive(veh) and not (0 <= veh.min_soc < veh.max_soc <= 1):
        out.append(f"need 0 <= min_soc < max_soc <= 1, got {veh.min_soc}, {veh.max_soc}")
    if veh.ess_max_energy_kwh > 0 and not 0 < veh.ess_round_trip_eff <= 1:
        out.append(f"ess_round_trip_eff must be in (0, 1], got {veh.ess_round_trip_eff}")
    if veh.fc_max_power_kw > 0:
        if veh.fc_time_to_peak_s <= 0:
            out.append(f"fc_time_to_peak_s must be > 0, got {veh.fc_time_to_peak_s}")
        try:
            _, eff = fc_eff_map(veh)
            if eff.min() < 0 or eff.max() >= 1:
                out.append("fuel-converter efficiencies must be in [0, 1)")
        except ValueError as exc:
            out.append(str(exc))
    if veh.mc_max_power_kw > 0:
        if veh.mc_time_to_peak_s <= 0:
            out.append(f"mc_time_to_peak_s must be > 0, got {veh.mc_time_to_peak_s}")
        try:
            frac, eff = mc_eff_map(veh)
            if eff.min() < 0 or eff.max() >= 1:
                out.append("motor efficiencies must be in [0, 1)")
            elif np.any(eff[frac > 0] <= 0):
                out.append("motor efficiencies must be > 0 wherever the output fraction is > 0")
        except ValueError as exc:
            out.append(str(exc))
    if not veh.fc_fuel_cut_speed_mps >= 0:
        out.append(f"fc_fuel_cut_speed_mps must be >= 0 (0 = no fuel cut-off), got {veh.fc_fuel_cut_speed_mps}")
    if veh.stop_start_aux_battery and not veh.stop_start:
        out.append("stop_start_aux_battery needs stop_start = True")
    if veh.stop_start_aux_battery and (veh.powertrain is not Powertrain.CONV or has_electric_drive(veh)):
        out.append("stop_start_aux_battery is for conventional vehicles without motor and battery "
                   "(with them, stop_start alone gives FASTSim's micro-hybrid stop/start)")
    if veh.trans_num_gears is not None and not (
            isinstance(veh.trans_num_gears, (int, np.integer)) and not isinstance(veh.trans_num_gears, bool)
            and TRANS_GEARS_MIN <= veh.trans_num_gears <= TRANS_GEARS_MAX):
        out.append(f"trans_num_gears must be a whole number in [{TRANS_GEARS_MIN}, {TRANS_GEARS_MAX}] "
                   f"or None (off), got {veh.trans_num_gears!r}")
    if has_electric_drive(veh) and not veh.max_accel_buffer_speed_mps > 0:
        out.append(f"max_accel_buffer_speed_mps must be > 0, got {veh.max_accel_buffer_speed_mps}")
    if aux_on_engine(veh) and not veh.alt_eff > 0:
        out.append(f"alt_eff must be > 0, got {veh.alt_eff}")
    return out
