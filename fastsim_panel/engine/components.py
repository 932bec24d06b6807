"""Derived component quantities of a vehicle: mass, efficiency curves, limits.

Pure functions of a :class:`~fastsim_panel.vehicle.Vehicle` (SI inputs).  They
follow FASTSim 2.1.5's ``Vehicle.set_derived`` / ``set_veh_mass`` so that the
kernel reproduces FASTSim's numbers; the algorithms are re-derived here, not
copied.

References
----------
Brooker, A. et al., "FASTSim: A Model to Estimate Vehicle Efficiency, Cost and
Performance", SAE 2015-01-0973, 2015.
Gonder, J. et al., "FASTSim Validation Report", NREL/TP-5400-81097, 2021, sec. 2.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..units import GRAVITY_MPS2
from ..vehicle import FcType, Powertrain, Vehicle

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

#: Regenerative-braking control curve parameters (FASTSim ``regen_a``, ``regen_b``).
REGEN_A = 500.0
REGEN_B = 0.99
#: Speed used for the maximum-regeneration energy of the SOC buffers [m/s] (FASTSim's 27 m/s).
MAX_REGEN_SPEED_MPS = 27.0


@dataclass(frozen=True)
class ComponentMasses:
    """Masses making up the vehicle [kg] (each already times the component multiplier)."""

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
    """Total vehicle test mass [kg]; see :func:`component_masses`."""
    return component_masses(veh).total_kg


def max_traction_accel_mps2(veh: Vehicle) -> float:
    """Acceleration limit from tyre-road friction on the drive axle [m/s2].

    a_max = mu x f_drive x g / (1 + h_cg x mu / L)  (weight transfer to the rear
    under acceleration reduces the front-axle normal load; FASTSim ``max_trac_mps2``).
    """
    mu = veh.wheel_friction_coef
    return mu * veh.drive_axle_weight_frac * GRAVITY_MPS2 / (1.0 + veh.cg_height_m * mu / veh.wheel_base_m)


def fc_eff_map(veh: Vehicle) -> tuple[np.ndarray, np.ndarray]:
    """Fuel-converter map points: (output fraction [-], efficiency [-]).

    The vehicle's own ``fc_eff_map`` / ``fc_power_out_frac`` when given, else
    FASTSim's default for ``fc_eff_type``.
    """
    frac = FC_POWER_OUT_FRAC_DEFAULT if veh.fc_power_out_frac is None else np.asarray(veh.fc_power_out_frac, float)
    eff = FC_EFF_MAP_DEFAULT[veh.fc_eff_type] if veh.fc_eff_map is None else np.asarray(veh.fc_eff_map, float)
    if len(frac) != len(eff):
        raise ValueError(f"{veh.name}: fuel-converter map has {len(eff)} efficiencies but {len(frac)} power fractions")
    return frac, eff


def fc_eff_curve(veh: Vehicle) -> tuple[np.ndarray, np.ndarray]:
    """Fuel-converter efficiency on the 100-point simulation grid.

    Returns
    -------
    fc_kw_out : ndarray
        output power grid [kW] (``FC_FRAC_GRID`` x rated power).
    fc_eff : ndarray
        efficiency at those outputs [-], linear interpolation of the map.
    """
    frac, eff = fc_eff_map(veh)
    return veh.fc_max_power_kw * FC_FRAC_GRID, np.interp(FC_FRAC_GRID, frac, eff)


def mc_eff_map(veh: Vehicle) -> tuple[np.ndarray, np.ndarray]:
    """Motor map points: (output fraction [-], efficiency [-]).

    Default (no ``mc_eff_map`` given): the large-motor baseline shifted up so its peak
    is 0.95, blended with the small-motor baseline by rated power (weight of the large
    curve = (P - 7.5 kW) / (75 kW - 7.5 kW), clipped to [0, 1]); FASTSim ``set_derived``.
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
    """True when the vehicle has a battery with power and energy and a motor (FASTSim ``not no_elec_sys``)."""
    return not (veh.ess_max_energy_kwh == 0 or veh.ess_max_power_kw == 0 or veh.mc_max_power_kw == 0)


def aux_on_engine(veh: Vehicle) -> bool:
    """True when the auxiliary load is carried by the engine through the alternator (FASTSim ``no_elec_aux``)."""
    return (not has_electric_drive(veh)) or veh.mc_max_power_kw <= veh.aux_power_kw or veh.force_aux_on_fc


def is_plug_in(veh: Vehicle) -> bool:
    """True for vehicles charged from the grid (BEV, PHEV)."""
    return veh.powertrain in (Powertrain.BEV, Powertrain.PHEV)


def max_regen_kwh(mass_kg: float) -> float:
    """Kinetic energy at 27 m/s, the regeneration reference of the SOC buffers [kWh]."""
    return 0.5 * mass_kg * MAX_REGEN_SPEED_MPS ** 2 / 3.6e6


def check_vehicle(veh: Vehicle) -> list[str]:
    """Physical consistency rules for simulation; returns a list of broken rules (empty = fine)."""
    out = []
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
            _, eff = mc_eff_map(veh)
            if eff.min() < 0 or eff.max() >= 1:
                out.append("motor efficiencies must be in [0, 1)")
        except ValueError as exc:
            out.append(str(exc))
    return out
