"""Lumped thermal networks of the FASTSim Hot model and the semi-empirical engine warm-up model.

numba-compiled scalar functions on the state vector (layout in :mod:`.layout`) and the packed
parameter vector (layout ``P_*`` in :mod:`.params`).  Nothing here allocates.  Explicit Euler
with sub-steps of at most ``params[P_MAX_SUBSTEP_S]``; every flux is computed once per sub-step
and applied to both lumps it connects, so the discrete network conserves energy exactly (the
cumulative source and ambient-loss terms are kept in the state for checking).

Lumps (temperatures in degC):

- engine: either one lump (report section 3.4, eqs. 29-32: ``mc dT/dt = alpha (P_fuel -
  P_crank) - h A (T - T_amb)`` with h blended by the thermostat opening between the closed value
  (``h_stop`` at rest, Hilpert forced convection when moving) and that value times the radiator
  fin effectiveness), or the oil + coolant pair of eqs. 1-5;
- exhaust catalyst (eqs. 6-8);
- cabin (eqs. 9-17 for engine vehicles: heater core fed by the coolant, electric AC; eqs. 25-28
  for BEVs: heat pump / PTC with COP = max(1, c1 T_amb + c2));
- battery and motor (eqs. 21-24), heated by the loss powers the kernel passes.

References
----------
Gonder, J. et al., "FASTSim Validation Report", NREL/TP-5400-81097, 2021, eqs. 1-32, Table 3.
Incropera, F. P., DeWitt, D. P., *Fundamentals of Heat and Mass Transfer*, 5th ed., 2002, eq. 7.44.
"""

from __future__ import annotations

import math

from numba import njit

from fastsim_panel.thermal.ambient import (
    AIR_CP_J_PER_KG_K,
    STEFAN_BOLTZMANN_W_PER_M2_K4,
    forced_convection_htc_w_per_m2_k_nb,
    sky_temp_c_nb,
)
from fastsim_panel.thermal.layout import (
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
    OIL_TEMP_C,
)
from fastsim_panel.thermal.params import (
    J_PER_KJ,
    P_AC_COP,
    P_AC_MAX_KW,
    P_CAB_C_J_PER_K,
    P_CAB_H_A1,
    P_CAB_H_A2,
    P_CAB_PULL_S,
    P_CAB_SET_C,
    P_CAB_SKY_AREA_M2,
    P_CAB_SOLAR_AREA_M2,
    P_CAT_C_J_PER_K,
    P_CAT_FRAC_A1,
    P_CAT_FRAC_A2,
    P_CAT_H_A1,
    P_CAT_H_A2,
    P_CAT_LIGHTOFF_C,
    P_CAT_PENALTY,
    P_COOL_C_J_PER_K,
    P_COOL_FRAC,
    P_COOL_H_CLOSED_A1,
    P_COOL_H_CLOSED_A2,
    P_COOL_H_OPEN_A3,
    P_COOL_H_OPEN_A4,
    P_EFF_MIN,
    P_EFF_NORM,
    P_EFF_OFFSET,
    P_EFF_SLOPE,
    P_ENGINE_MODEL,
    P_ESS_C_J_PER_K,
    P_ESS_FRAC,
    P_ESS_H_A1,
    P_ESS_H_A2,
    P_EV_HEATER_MAX_KW,
    P_FC_AREA_M2,
    P_FC_C_J_PER_K,
    P_FC_DIAM_M,
    P_FC_HEAT_FRAC,
    P_FC_HTC_STOP,
    P_HEATER_EFFECTIVENESS,
    P_HEATER_FULL_C,
    P_HEATER_START_C,
    P_HP_COP_OFFSET,
    P_HP_COP_SLOPE,
    P_HVAC_FLOW_KG_PER_S,
    P_HVAC_ON,
    P_HVAC_RECIRC,
    P_MAX_SUBSTEP_S,
    P_MC_C_J_PER_K,
    P_MC_FRAC,
    P_MC_H_A1,
    P_MC_H_A2,
    P_OIL_C_J_PER_K,
    P_OIL_COOL_UA,
    P_OIL_FRAC,
    P_OIL_H_A1,
    P_OIL_H_A2,
    P_PHEV_HEAT_REQ_KW,
    P_POWERTRAIN,
    P_RAD_EPS,
    P_SOLAR_W_PER_M2,
    P_STOP_SPEED_MPS,
    P_TSTAT_FULL_C,
    P_TSTAT_START_C,
)
from fastsim_panel.units import W_PER_KW, ZERO_C_IN_K

_NETWORK = 2  # EngineModel.NETWORK
_HEV = 1  # PowertrainCode.HEV
_PHEV = 2  # PowertrainCode.PHEV
_BEV = 3  # PowertrainCode.BEV


@njit(cache=True)
def thermostat_opening(temp_c, params):
    """Fraction of thermostat opening x_stat [-]: 0 below start-to-open, 1 above fully open.

    Parameters
    ----------
    temp_c : float
        Engine (coolant) temperature [degC].
    params : numpy.ndarray
        Packed parameter vector (thermostat start-to-open and fully-open temperatures).
    """
    t0 = params[P_TSTAT_START_C]
    t1 = params[P_TSTAT_FULL_C]
    x = (temp_c - t0) / (t1 - t0)
    return min(1.0, max(0.0, x))


@njit(cache=True)
def fc_temp_eff_factor(temp_c, params):
    """Engine efficiency multiplier from the engine (oil) temperature, eq. 20 [-].

    ``max(min, alpha T + beta)`` divided by its value at the thermostat start-to-open
    temperature and capped at 1, so an engine held in its thermostat band runs on the base
    FASTSim map (ratios cold / warm, which Table 3 was tuned to, are unchanged).

    Parameters
    ----------
    temp_c : float
        Engine temperature (oil temperature in the oil + coolant model) [degC].
    params : numpy.ndarray
        Packed parameter vector (eq. 20 offset and slope).
    """
    coef = params[P_EFF_OFFSET] + params[P_EFF_SLOPE] * temp_c
    coef = max(params[P_EFF_MIN], coef)
    return min(1.0, coef / params[P_EFF_NORM])


@njit(cache=True)
def engine_htc_w_per_k(temp_c, speed_mps, ambient_temp_c, params):
    """Engine-to-ambient conductance h A [W/K] of the warm-up model, eqs. 31-32 (six modes).

    Closed thermostat: ``h_stop`` at rest (mode 1), Hilpert forced convection over a body of the
    tuned diameter when moving (mode 2).  Open: the same times the radiator fin effectiveness
    (modes 3-4).  In between: linear blend on the opening (modes 5-6).

    Parameters
    ----------
    temp_c : float
        Engine temperature [degC].
    speed_mps : float
        Vehicle speed [m/s].
    ambient_temp_c : float
        Ambient temperature [degC].
    params : numpy.ndarray
        Packed parameter vector (layout ``P_*`` in :mod:`fastsim_panel.thermal.params`).
    """
    if speed_mps < params[P_STOP_SPEED_MPS]:
        h = params[P_FC_HTC_STOP]
    else:
        film_c = 0.5 * (temp_c + ambient_temp_c)
        h = forced_convection_htc_w_per_m2_k_nb(speed_mps, params[P_FC_DIAM_M], film_c)
    x = thermostat_opening(temp_c, params)
    return ((1.0 - x) * h + x * h * params[P_RAD_EPS]) * params[P_FC_AREA_M2]


@njit(cache=True)
def coolant_htc_w_per_k(temp_c, speed_mps, params):
    """Coolant-to-ambient conductance [W/K], eq. 4, blended on the thermostat opening.

    Parameters
    ----------
    temp_c : float
        Coolant temperature [degC].
    speed_mps : float
        Vehicle speed [m/s].
    params : numpy.ndarray
        Packed parameter vector (layout ``P_*`` in :mod:`fastsim_panel.thermal.params`).
    """
    x = thermostat_opening(temp_c, params)
    closed = params[P_COOL_H_CLOSED_A1] * speed_mps + params[P_COOL_H_CLOSED_A2]
    opened = params[P_COOL_H_OPEN_A3] * speed_mps + params[P_COOL_H_OPEN_A4]
    return (1.0 - x) * closed + x * opened


@njit(cache=True)
def sky_radiation_w(cabin_temp_c, ambient_temp_c, params):
    """Long-wave exchange of the cabin with the sky [W], eq. 15 (positive = into the cabin).

    Parameters
    ----------
    cabin_temp_c : float
        Cabin temperature [degC].
    ambient_temp_c : float
        Ambient temperature [degC].
    params : numpy.ndarray
        Packed parameter vector (cabin emissivity and area).
    """
    if params[P_CAB_SKY_AREA_M2] == 0.0:
        return 0.0
    t_sky_k = sky_temp_c_nb(ambient_temp_c) + ZERO_C_IN_K
    t_cab_k = cabin_temp_c + ZERO_C_IN_K
    return params[P_CAB_SKY_AREA_M2] * STEFAN_BOLTZMANN_W_PER_M2_K4 * (t_sky_k ** 4 - t_cab_k ** 4)


@njit(cache=True)
def cabin_htc_w_per_k(speed_mps, params):
    """Cabin-to-ambient conductance h1_cab [W/K], eq. 10.

    Parameters
    ----------
    speed_mps : float
        Vehicle speed [m/s].
    params : numpy.ndarray
        Packed parameter vector (layout ``P_*`` in :mod:`fastsim_panel.thermal.params`).
    """
    return params[P_CAB_H_A1] * speed_mps + params[P_CAB_H_A2]


@njit(cache=True)
def hvac_request(state, params, speed_mps, ambient_temp_c):
    """HVAC heat to the cabin [W] (+ heating, - cooling), its auxiliary power [kW] and the
    engine request of a PHEV (report 3.3.3) or HEV (same logic: heat only from the coolant)
    [0/1], from the cabin heat balance at the set-point (eq. 14).

    The request is the load that holds the set-point (conduction, sky and sun at the set-point)
    plus a pull toward it with time constant ``cab_pull_time_s``; heating is limited by the
    heater core (coolant vehicles: ``m_air cp eff (T_cool - T_intake)``, eq. 5 intake mix) or the
    electric heater capacity (BEV, aux = Q / COP, eqs. 27-28); the heater-core blower ramps up
    between ``heater_coolant_start_c`` and ``heater_coolant_full_c`` (cold-engine lockout);
    cooling by ``ac_max_kw``
    (aux = Q / COP_AC, eq. 17).

    Parameters
    ----------
    state : numpy.ndarray
        Thermal state vector (layout in :mod:`fastsim_panel.thermal.layout`; temperatures [degC]).
    params : numpy.ndarray
        Packed parameter vector (layout ``P_*`` in :mod:`fastsim_panel.thermal.params`).
    speed_mps : float
        Vehicle speed [m/s].
    ambient_temp_c : float
        Ambient temperature [degC].
    """
    if params[P_HVAC_ON] == 0.0:
        return 0.0, 0.0, 0.0
    t_set = params[P_CAB_SET_C]
    t_cab = state[CABIN_TEMP_C]
    load_at_set_w = (cabin_htc_w_per_k(speed_mps, params) * (ambient_temp_c - t_set)
                     + sky_radiation_w(t_set, ambient_temp_c, params)
                     + params[P_SOLAR_W_PER_M2] * params[P_CAB_SOLAR_AREA_M2])
    q_req_w = -load_at_set_w + params[P_CAB_C_J_PER_K] * (t_set - t_cab) / params[P_CAB_PULL_S]
    request = 0.0
    if q_req_w > 0.0:
        if int(params[P_POWERTRAIN]) == _BEV:
            q_w = min(q_req_w, params[P_EV_HEATER_MAX_KW] * W_PER_KW)
            cop = max(1.0, params[P_HP_COP_SLOPE] * ambient_temp_c + params[P_HP_COP_OFFSET])
            aux_kw = q_w / cop / W_PER_KW
        else:
            recirc = params[P_HVAC_RECIRC]
            t_intake = (1.0 - recirc) * ambient_temp_c + recirc * t_cab
            q_max_w = (params[P_HVAC_FLOW_KG_PER_S] * AIR_CP_J_PER_KG_K
                       * params[P_HEATER_EFFECTIVENESS] * (state[ENGINE_TEMP_C] - t_intake))
            blower = (state[ENGINE_TEMP_C] - params[P_HEATER_START_C]) / (
                params[P_HEATER_FULL_C] - params[P_HEATER_START_C])
            q_max_w *= min(1.0, max(0.0, blower))
            q_w = min(q_req_w, max(0.0, q_max_w))
            aux_kw = 0.0
            pt = int(params[P_POWERTRAIN])
            if (pt == _PHEV or pt == _HEV) and q_req_w > params[P_PHEV_HEAT_REQ_KW] * W_PER_KW:
                request = 1.0
    else:
        q_w = max(q_req_w, -params[P_AC_MAX_KW] * W_PER_KW)
        aux_kw = -q_w / params[P_AC_COP] / W_PER_KW
    return q_w, aux_kw, request


@njit(cache=True)
def demand(state, params, speed_mps, ambient_temp_c):
    """Efficiency factor and HVAC aux [kW] for the coming step; records them in ``state``.

    Parameters
    ----------
    state : numpy.ndarray
        Thermal state vector (layout in :mod:`fastsim_panel.thermal.layout`), updated in place
        with the efficiency factor, the HVAC heat and aux power and the engine request.
    params : numpy.ndarray
        Packed parameter vector (layout ``P_*`` in :mod:`fastsim_panel.thermal.params`).
    speed_mps : float
        Vehicle speed [m/s].
    ambient_temp_c : float
        Ambient temperature [degC].
    """
    if int(params[P_ENGINE_MODEL]) == _NETWORK:
        f = fc_temp_eff_factor(state[OIL_TEMP_C], params)
    else:
        f = fc_temp_eff_factor(state[ENGINE_TEMP_C], params)
    if state[CATALYST_TEMP_C] < params[P_CAT_LIGHTOFF_C]:
        f *= 1.0 - params[P_CAT_PENALTY]
    q_w, aux_kw, request = hvac_request(state, params, speed_mps, ambient_temp_c)
    state[FC_EFF_FACTOR] = f
    state[HVAC_KW] = aux_kw
    state[HVAC_HEAT_KW] = q_w / W_PER_KW
    state[ENGINE_ON_REQUEST] = request
    return f, aux_kw


@njit(cache=True)
def advance(state, params, dt_s, speed_mps, ambient_temp_c, fc_fuel_kw, fc_out_kw,
            ess_loss_kw, mc_loss_kw):
    """Advance every lump by ``dt_s`` [s] in place (explicit Euler, bounded sub-steps).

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
        Engine fuel power and shaft power of the step [kW]; ``fc_fuel_kw - fc_out_kw`` is the
        waste heat shared by the engine lumps and the catalyst (eqs. 1, 3, 6, 30).
    ess_loss_kw, mc_loss_kw : float
        Battery and motor loss powers [kW] (eqs. 21, 23).
    """
    if dt_s <= 0.0:
        return
    n_sub = max(1, int(math.ceil(dt_s / params[P_MAX_SUBSTEP_S] - 1e-9)))
    h = dt_s / n_sub
    waste_w = max(0.0, fc_fuel_kw - fc_out_kw) * W_PER_KW
    ess_w = max(0.0, ess_loss_kw) * W_PER_KW
    mc_w = max(0.0, mc_loss_kw) * W_PER_KW
    q_hvac_w = state[HVAC_HEAT_KW] * W_PER_KW
    bev = int(params[P_POWERTRAIN]) == _BEV
    network = int(params[P_ENGINE_MODEL]) == _NETWORK
    solar_w = params[P_SOLAR_W_PER_M2] * params[P_CAB_SOLAR_AREA_M2]
    for _ in range(n_sub):
        t_eng = state[ENGINE_TEMP_C]
        t_oil = state[OIL_TEMP_C]
        t_cat = state[CATALYST_TEMP_C]
        t_cab = state[CABIN_TEMP_C]
        t_bat = state[BATTERY_TEMP_C]
        t_mot = state[MOTOR_TEMP_C]
        src_w = 0.0
        amb_w = 0.0
        # heat the HVAC moves into the cabin: from the coolant (heater core) or external
        # (electric heater, AC evaporator: the AC rejects the heat outside, not into a lump)
        q_core_w = 0.0
        if q_hvac_w > 0.0 and not bev:
            q_core_w = q_hvac_w
        else:
            src_w += q_hvac_w
        # engine
        if network:
            q_oil_in = params[P_OIL_FRAC] * waste_w
            q_cool_in = params[P_COOL_FRAC] * waste_w
            q_oil_amb = (params[P_OIL_H_A1] * speed_mps + params[P_OIL_H_A2]) * (t_oil - ambient_temp_c)
            q_oil_cool = params[P_OIL_COOL_UA] * (t_oil - t_eng)
            q_cool_amb = coolant_htc_w_per_k(t_eng, speed_mps, params) * (t_eng - ambient_temp_c)
            d_oil = (q_oil_in - q_oil_amb - q_oil_cool) * h / params[P_OIL_C_J_PER_K]
            d_eng = (q_cool_in + q_oil_cool - q_cool_amb - q_core_w) * h / params[P_COOL_C_J_PER_K]
            src_w += q_oil_in + q_cool_in
            amb_w += q_oil_amb + q_cool_amb
        else:
            q_in = params[P_FC_HEAT_FRAC] * waste_w
            q_amb = engine_htc_w_per_k(t_eng, speed_mps, ambient_temp_c, params) * (t_eng - ambient_temp_c)
            d_eng = (q_in - q_amb - q_core_w) * h / params[P_FC_C_J_PER_K]
            d_oil = 0.0
            src_w += q_in
            amb_w += q_amb
        # catalyst, eqs. 6-8
        frac_cat = min(1.0, max(0.0, params[P_CAT_FRAC_A2] + params[P_CAT_FRAC_A1] * t_cat))
        q_cat_in = frac_cat * waste_w
        q_cat_amb = (params[P_CAT_H_A1] * speed_mps + params[P_CAT_H_A2]) * (t_cat - ambient_temp_c)
        d_cat = (q_cat_in - q_cat_amb) * h / params[P_CAT_C_J_PER_K]
        src_w += q_cat_in
        amb_w += q_cat_amb
        # cabin, eqs. 9 / 25
        q_sky = sky_radiation_w(t_cab, ambient_temp_c, params)
        q_cab_amb = cabin_htc_w_per_k(speed_mps, params) * (t_cab - ambient_temp_c)
        d_cab = (q_hvac_w + q_sky + solar_w - q_cab_amb) * h / params[P_CAB_C_J_PER_K]
        src_w += q_sky + solar_w
        amb_w += q_cab_amb
        # battery and motor, eqs. 21-24
        q_bat_in = params[P_ESS_FRAC] * ess_w
        q_bat_amb = (params[P_ESS_H_A1] * speed_mps + params[P_ESS_H_A2]) * (t_bat - ambient_temp_c)
        d_bat = (q_bat_in - q_bat_amb) * h / params[P_ESS_C_J_PER_K]
        q_mot_in = params[P_MC_FRAC] * mc_w
        q_mot_amb = (params[P_MC_H_A1] * speed_mps + params[P_MC_H_A2]) * (t_mot - ambient_temp_c)
        d_mot = (q_mot_in - q_mot_amb) * h / params[P_MC_C_J_PER_K]
        src_w += q_bat_in + q_mot_in
        amb_w += q_bat_amb + q_mot_amb

        state[ENGINE_TEMP_C] = t_eng + d_eng
        if network:
            state[OIL_TEMP_C] = t_oil + d_oil
        else:
            state[OIL_TEMP_C] = t_eng + d_eng
        state[CATALYST_TEMP_C] = t_cat + d_cat
        state[CABIN_TEMP_C] = t_cab + d_cab
        state[BATTERY_TEMP_C] = t_bat + d_bat
        state[MOTOR_TEMP_C] = t_mot + d_mot
        state[HEAT_SOURCES_KJ] += src_w * h / J_PER_KJ
        state[HEAT_TO_AMB_KJ] += amb_w * h / J_PER_KJ
