"""Derived component quantities used by the engine (defined in :mod:`fastsim_panel.vehicle`).

Re-exported here so the engine reads ``components.vehicle_mass_kg(veh)`` etc.; the
functions live in the model layer so that other parts can use them without loading
the compiled kernel.
"""

from __future__ import annotations

from ..vehicle import (  # noqa: F401
    FC_EFF_MAP_DEFAULT,
    FC_FRAC_GRID,
    FC_POWER_OUT_FRAC_DEFAULT,
    MAX_REGEN_SPEED_MPS,
    MC_EFF_LARGE_BASELINE,
    MC_EFF_SMALL_BASELINE,
    MC_FRAC_GRID,
    MC_LARGE_POWER_KW,
    MC_MODERN_PEAK_EFF,
    MC_POWER_OUT_FRAC_DEFAULT,
    MC_SMALL_POWER_KW,
    REGEN_A,
    REGEN_B,
    STOP_START_BATTERY_RTE,
    STOP_START_BATTERY_USABLE_KJ,
    STOP_START_RECHARGE_MAX_KW,
    ComponentMasses,
    aux_on_engine,
    check_vehicle,
    component_masses,
    fc_eff_curve,
    fc_eff_map,
    has_electric_drive,
    is_plug_in,
    max_regen_kwh,
    max_traction_accel_mps2,
    mc_eff_curve,
    mc_eff_map,
    vehicle_mass_kg,
)
