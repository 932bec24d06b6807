"""Per-step thermal hook called by the engine kernel (numba-compiled).

Interface between the engine kernel and the thermal models (see docs/architecture.md).
The kernel keeps a float64 state vector ``state`` (layout below, ``N_STATE`` long) and a float64
parameter vector ``params`` (layout ``P_*`` owned by :mod:`fastsim_panel.thermal.params`), built by
``fastsim_panel.thermal.initial_state(vehicle, conditions)`` and
``fastsim_panel.thermal.pack_params(vehicle, conditions)``.
When the thermal model is off the kernel never calls these functions and
results are exactly base FASTSim (and if it does call them with a vector packed with the model
off, they return factor 1.0 and 0 kW and leave the state unchanged).

At each step i the kernel calls, in this order:

1. ``fc_eff_factor, hvac_aux_kw = thermal_demand(state, params, dt_s, speed_mps, ambient_temp_c)``
   before solving the powertrain: a multiplier (0 < f <= 1) on the fuel converter
   efficiency and the HVAC electrical/mechanical auxiliary load [kW] for this step,
   computed from the state at the end of step i-1.
2. ``thermal_update(state, params, dt_s, speed_mps, ambient_temp_c, fc_fuel_kw, fc_out_kw, fc_max_kw, ess_loss_kw, mc_loss_kw)``
   after the step is solved: advances ``state`` in place to the end of step i.

The kernel copies ``state`` into its per-step history every step.

PHEV and HEV (report 3.3.3): after ``thermal_demand``, ``state[ENGINE_ON_REQUEST] == 1.0`` means the
cabin needs heat and the engine should be forced on (``engine_on_requested(state)``).
"""

from __future__ import annotations

from numba import njit

from fastsim_panel.thermal.layout import (  # noqa: F401  (re-exported state layout)
    BATTERY_TEMP_C,
    CABIN_TEMP_C,
    CATALYST_TEMP_C,
    ENGINE_ON_REQUEST,
    ENGINE_TEMP_C,
    FC_EFF_FACTOR,
    HEAT_SOURCES_KJ,
    HEAT_TO_AMB_KJ,
    HVAC_HEAT_KW,
    HVAC_KW,
    MOTOR_TEMP_C,
    N_STATE,
    OIL_TEMP_C,
    STATE_NAMES,
)
from fastsim_panel.thermal.network import advance, demand

# lower-case alias: the upper-case names of this module are exactly the state layout
from fastsim_panel.thermal.params import P_MODEL_ON as _model_on_index


@njit(cache=True)
def thermal_demand(state, params, dt_s, speed_mps, ambient_temp_c):
    """Efficiency factor [-] and HVAC auxiliary load [kW] for the coming step.

    Parameters
    ----------
    state : ndarray of float64, shape (N_STATE,)
        Thermal state at the end of the previous step; the factor, HVAC load and heat, and
        the PHEV engine request are written into it.
    params : ndarray of float64
        Packed parameters (``pack_params``).
    dt_s : float
        Step length [s] (unused by the demand; kept for a uniform call signature).
    speed_mps : float
        Vehicle speed at the start of the step [m/s] (convection, eq. 10).
    ambient_temp_c : float
        Ambient temperature [degC].

    Returns
    -------
    fc_eff_factor : float
        Multiplier on the engine efficiency, eq. 20 (1.0 = warm).
    hvac_aux_kw : float
        HVAC auxiliary load [kW] (AC compressor, BEV heat pump / PTC), eqs. 17, 27.
    """
    if params[_model_on_index] == 0.0:
        return 1.0, 0.0
    return demand(state, params, speed_mps, ambient_temp_c)


@njit(cache=True)
def thermal_update(state, params, dt_s, speed_mps, ambient_temp_c, fc_fuel_kw, fc_out_kw,
                   fc_max_kw, ess_loss_kw, mc_loss_kw):
    """Advance the thermal state by one step, in place.

    Parameters
    ----------
    state : numpy.ndarray
        Thermal state vector (layout in :mod:`fastsim_panel.thermal.layout`; temperatures [degC]),
        updated in place.
    params : numpy.ndarray
        Packed parameter vector (layout ``P_*`` in :mod:`fastsim_panel.thermal.params`).
    dt_s : float
        Step length [s].
    speed_mps : float
        Vehicle speed of the step [m/s].
    ambient_temp_c : float
        Ambient temperature [degC].
    fc_fuel_kw, fc_out_kw : float
        Engine fuel power and shaft output [kW] of the step (0 when off).
    fc_max_kw : float
        Engine rated power [kW] (unused: eq. 18's output fraction enters through the kernel's
        map; kept for a uniform call signature).
    ess_loss_kw, mc_loss_kw : float
        Battery and motor/inverter loss powers [kW].
    """
    if params[_model_on_index] == 0.0:
        return None
    advance(state, params, dt_s, speed_mps, ambient_temp_c, fc_fuel_kw, fc_out_kw,
            ess_loss_kw, mc_loss_kw)
    return None


@njit(cache=True)
def engine_on_requested(state):
    """True when the thermal model asks for the engine (PHEV cabin heat, report 3.3.3).

    Parameters
    ----------
    state : numpy.ndarray
        Thermal state vector (layout in :mod:`fastsim_panel.thermal.layout`).
    """
    return state[ENGINE_ON_REQUEST] > 0.5
