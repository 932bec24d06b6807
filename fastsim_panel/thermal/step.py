"""Per-step thermal hook called by the engine kernel (numba-compiled).

CONTRACT between the engine kernel and the thermal models (see docs/architecture.md).
The kernel keeps a float64 state vector ``state`` (layout below) and a float64
parameter vector ``params`` (layout owned by :mod:`fastsim_panel.thermal`).
When the thermal model is off the kernel never calls these functions and
results are exactly base FASTSim.

At each step i the kernel calls, in this order:

1. ``fc_eff_factor, hvac_aux_kw = thermal_demand(state, params, dt_s, speed_mps, ambient_temp_c)``
   before solving the powertrain: a multiplier (0 < f <= 1) on the fuel converter
   efficiency and the HVAC electrical/mechanical auxiliary load [kW] for this step,
   computed from the state at the end of step i-1.
2. ``thermal_update(state, params, dt_s, speed_mps, ambient_temp_c, fc_fuel_kw, fc_out_kw, fc_max_kw, ess_loss_kw, mc_loss_kw)``
   after the step is solved: advances ``state`` in place to the end of step i.

The kernel copies ``state`` into its per-step history every step.
"""

from __future__ import annotations

from numba import njit

# state vector layout [degC unless noted]
ENGINE_TEMP_C = 0  # engine (coolant / block lump)
OIL_TEMP_C = 1
CATALYST_TEMP_C = 2
CABIN_TEMP_C = 3
BATTERY_TEMP_C = 4
MOTOR_TEMP_C = 5
HVAC_KW = 6  # HVAC load of the last step [kW]
FC_EFF_FACTOR = 7  # engine efficiency factor of the last step [-]
N_STATE = 8


@njit(cache=True)
def thermal_demand(state, params, dt_s, speed_mps, ambient_temp_c):
    """Efficiency factor [-] and HVAC auxiliary load [kW] for the coming step.

    Placeholder until the thermal models land: fully warm, no HVAC.
    """
    return 1.0, 0.0


@njit(cache=True)
def thermal_update(state, params, dt_s, speed_mps, ambient_temp_c, fc_fuel_kw, fc_out_kw,
                   fc_max_kw, ess_loss_kw, mc_loss_kw):
    """Advance the thermal state by one step, in place (placeholder: no change)."""
    return None
