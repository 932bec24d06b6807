"""The per-step backward/forward simulation kernel (numba, nopython).

One step follows FASTSim 2.1.5's ``sim_drive_step`` (Brooker et al. 2015;
Gonder et al. 2021, sec. 2): (1) miscellaneous state (aux load, SOC flags,
traction-limited speed), (2) component limits (transient ramps of engine and
motor, battery power from its SOC window, motor electrical/mechanical limits,
tyre traction), (3) road load at the target speed: aerodynamic drag
P = 1/2 rho Cd A (v + w)^2 v, rolling Crr m g cos(theta) v, ascent
m g sin(theta) v, inertia m (v_i^2 - v_{i-1}^2) / (2 dt) and wheel inertia, with
the regenerative-braking share max_regen / (1 + a exp(-b (mph + 1))),
(4) if the powertrain cannot deliver it, the achieved speed from the cubic
power balance (damped Newton), (5) hybrid control (regen / acceleration SOC
buffers, all-electric capability, engine minimum on-time, operation relative to
the engine's most efficient point), (6) motor, battery, engine and fuel power.

Everything is float64 arrays (layouts in :mod:`.layout`); runs of a batch are
independent and run in parallel (``prange`` threads taking runs from a work queue,
longest first).  ``dt`` is taken from the time vector, so any step length works.
Speeds are in m/s throughout; FASTSim's mph thresholds were converted with exact
factors (:mod:`fastsim_panel.units`), which moves results by < 0.01 %.

Compiled with numba's ``error_model="numpy"``: a division by zero would give inf / NaN as in
IEEE arithmetic instead of raising, which spares a zero test before each of the ~90 divisions
of a step (3 % of the kernel's time; the bits of every other result are the same).  None occurs:
:func:`fastsim_panel.vehicle.check_vehicle` and :mod:`.pack` reject the inputs that would divide
by zero (efficiencies, wheel radius, ramp times, buffer speed, mass) and the kernel guards the
rest explicitly.
"""

from __future__ import annotations

import math
from collections import namedtuple

import numpy as np
from llvmlite import ir
from numba import njit, prange, types
from numba.core import cgutils
from numba.extending import intrinsic

from ..thermal.step import ENGINE_ON_REQUEST, N_STATE, thermal_demand, thermal_update
from ..units import MPS_PER_MPH, S_PER_H, W_PER_KW
from .layout import (
    FC_EFF,
    FC_KW_OUT,
    H_ASCENT_KW,
    H_AUX_KW,
    H_BRAKE_KW,
    H_DIST_M,
    H_DRAG_KW,
    H_ESS_KW,
    H_ESS_LOSS_KW,
    H_FC_ON,
    H_FC_OUT_KW,
    H_FUEL_KW,
    H_INERTIAL_KW,
    H_MC_ELEC_IN_KW,
    H_MC_OUT_KW,
    H_REGEN_KW,
    H_ROLLING_KW,
    H_SOC,
    H_SPEED_MPS,
    H_TRACE_MET,
    H_TRACTIVE_KW,
    H_TRANS_IN_KW,
    H_TRANS_OUT_KW,
    H_WHEEL_INERTIA_KW,
    IN_AIR_DENSITY,
    IN_AMBIENT_C,
    IN_AUX_EXTRA_KW,
    IN_GRADE,
    IN_HEADWIND_MPS,
    IN_SPEED_MPS,
    IN_TIME_S,
    MC_EFF,
    MC_KW_IN,
    MC_KW_OUT,
    N_HIST,
    N_TOT,
    P_ACCEL_BUF_FRAC,
    P_ACCEL_BUF_SPEED_MPS,
    P_ALT_EFF,
    P_AUX_KW,
    P_DRAG_COEF,
    P_ESS_CHG_FRAC,
    P_ESS_DISCHG_FRAC,
    P_ESS_MAX_KW,
    P_ESS_MAX_KWH,
    P_ESS_RTE,
    P_ESS_TO_FUEL_OK,
    P_FC_FUEL_CUT_MPS,
    P_FC_MAX_KW,
    P_FC_ON_KW,
    P_FC_ON_SPEED_MPS,
    P_FC_TIME_TO_PEAK_S,
    P_FRONTAL_AREA_M2,
    P_GRAVITY_MPS2,
    P_HIGH_ACC_BUF_FRAC,
    P_IDLE_FC_KW,
    P_INIT_SOC,
    P_IS_H2FC,
    P_MASS_KG,
    P_MAX_FC_EFF_KW,
    P_MAX_REGEN,
    P_MAX_REGEN_KWH,
    P_MAX_SOC,
    P_MAX_TRAC_FORCE_KN,
    P_MAX_TRAC_MPS2,
    P_MC_IN_MONOTONIC,
    P_MC_MAX_ELEC_IN_KW,
    P_MC_MAX_KW,
    P_MC_PEAK_EFF,
    P_MC_TIME_TO_PEAK_S,
    P_MIN_FC_TIME_ON_S,
    P_MIN_SOC,
    P_NEWTON_GAIN,
    P_NEWTON_MAX_ITER,
    P_NEWTON_XTOL,
    P_NO_ELEC_AUX,
    P_NO_ELEC_SYS,
    P_NUM_WHEELS,
    P_PT_TYPE,
    P_REGEN_A,
    P_REGEN_B,
    P_RR_COEF,
    P_SIM_COUNT_MAX,
    P_SS_AUX_BATT,
    P_SS_BATT_RTE,
    P_SS_RECHARGE_MAX_KW,
    P_SS_USABLE_KJ,
    P_STOP_START,
    P_THERMAL_ON,
    P_TRANS_EFF,
    P_WHEEL_INERTIA_KG_M2,
    P_WHEEL_RADIUS_M,
    PT_BEV,
    PT_CONV,
    PT_HEV,
    PT_PHEV,
    S_ASCENT_KJ,
    S_AUX_KJ,
    S_BRAKE_KJ,
    S_DIST_M,
    S_DRAG_KJ,
    S_ESS_DISCHG_KJ,
    S_ESS_LOSS_KJ,
    S_FC_LOSS_KJ,
    S_FUEL_KJ,
    S_KE_KJ,
    S_MC_LOSS_KJ,
    S_ROLLING_KJ,
    S_SOC_FINAL,
    S_SOC_INIT,
    S_SOC_ITERATIONS,
    S_TRACE_MISS_MPS,
    S_TRANS_LOSS_KJ,
    T_ASCENT_KJ,
    T_AUX_KJ,
    T_BRAKE_KJ,
    T_DRAG_KJ,
    T_ESS_LOSS_KJ,
    T_FC_LOSS_KJ,
    T_FUEL_KJ,
    T_MC_LOSS_KJ,
    T_ROLLING_KJ,
    T_TRANS_LOSS_KJ,
)

_KW_PER_W = 1.0 / W_PER_KW
_MPH_PER_MPS = 1.0 / MPS_PER_MPH
_EPS_KW = 0.01  # FASTSim's margin below rated power in table look-ups [kW]
_ALL_ELEC_TOL = 1e-6  # FASTSim's tolerance against false all-electric decisions [kW], [mph]
# Relative tolerance of the engine-on speed threshold.  FASTSim's cycle files and mph inputs were
# made with its rounded 2.2369 mph per m/s (1.6e-5 from exact), so a cycle speed of "1.0 mph" is
# 1.000016 exact mph and would flip the comparison against mph_fc_on = 1 (Kia Optima Hybrid: 0.29 %
# on UDDS); 1e-4 (0.005 mph at 55 mph) is far above that rounding and far below any speed step.
_SPEED_THRESHOLD_REL_TOL = 1e-4


@intrinsic
def _borrowed(typingctx, arr):
    """A view of the array ``arr`` that is not reference-counted (no meminfo).

    Valid only while ``arr`` itself is alive.  numba reference-counts every array variable,
    and an array passed into an inlined phase becomes a new variable each step; the view
    makes those counts no-ops (the time loop passes the motor table into three phases).
    """
    def codegen(context, builder, signature, args):
        view = cgutils.create_struct_proxy(arr)(context, builder, value=args[0])
        view.meminfo = cgutils.get_null_value(view.meminfo.type)
        view.parent = cgutils.get_null_value(view.parent.type)
        return view._getvalue()

    return arr(arr), codegen


@intrinsic
def _fetch_add_one(typingctx, counter):
    """Atomically add 1 to ``counter[0]`` (int64 array) and return its value before the addition.

    The work queue of :func:`run_batch`: each thread takes the next run from this counter.
    """
    if not (isinstance(counter, types.Array) and counter.dtype == types.int64):
        return None

    def codegen(context, builder, signature, args):
        ary = context.make_array(signature.args[0])(context, builder, args[0])
        return builder.atomic_rmw("add", ary.data, ir.Constant(ir.IntType(64), 1), "monotonic")

    return types.int64(counter), codegen


@njit(cache=True, error_model="numpy")
def _first_gt(tab, row, x):
    """Index of the first element of ``tab[row]`` > x, 0 if none (numpy ``argmax(arr > x)``);
    linear scan."""
    for k in range(tab.shape[1]):
        if tab[row, k] > x:
            return k
    return 0


@njit(cache=True, error_model="numpy")
def _first_gt_sorted(tab, row, x):
    """As :func:`_first_gt` for a non-decreasing ``tab[row]``, by bisection (the reference the
    kernel's faster look-ups, :func:`_first_gt_guessed` and :func:`_first_gt_bucketed`, are
    tested against: tests/test_kernel_lookup.py)."""
    lo = 0
    hi = tab.shape[1]
    while lo < hi:
        mid = (lo + hi) // 2
        if tab[row, mid] > x:
            hi = mid
        else:
            lo = mid + 1
    return lo if lo < tab.shape[1] else 0


@njit(cache=True, inline="always", error_model="numpy")
def _first_gt_guessed(tab, row, x, inv_step):
    """As :func:`_first_gt_sorted`, starting from the entry a uniform grid would give.

    ``inv_step`` is (entries - 1) / last entry of a grid that starts at 0 (the motor's output
    grid is FASTSim's ``linspace(0, 1, 101) x mc_max_kw``; its input grid nearly so).  From
    that guess the index is walked to the exact answer (the same as the bisection's for any
    non-decreasing row: a few predictable steps instead of seven unpredictable ones, ~35 ns
    a look-up on random powers).  NaN gives 0, as the bisection does.
    """
    n = tab.shape[1]
    if not (inv_step > 0.0):  # a grid of zeros (no motor): nothing to guess from
        return _first_gt_sorted(tab, row, x)
    g = x * inv_step
    if not (g == g):
        return 0
    if g < 0.0:
        k = 0
    elif g >= n - 1:
        k = n
    else:
        k = int(g) + 1
    return _first_gt_from(tab, row, x, k)


@njit(cache=True, inline="always", error_model="numpy")
def _first_gt_from(tab, row, x, k):
    """:func:`_first_gt_sorted`'s answer, walked to from the start index ``k`` (any 0..n)."""
    n = tab.shape[1]
    while k > 0 and tab[row, k - 1] > x:
        k -= 1
    while k < n and not (tab[row, k] > x):
        k += 1
    return k if k < n else 0


#: buckets of the engine's output grid for its efficiency look-up (:func:`_first_gt_bucketed`)
_FC_BUCKETS = 256


@njit(cache=True, error_model="numpy")
def _bucket_starts(tab, row, nb):
    """``out[b]``: the first index of ``tab[row]`` above the lower edge of bucket ``b``.

    The buckets split ``[0, last entry]`` into ``nb`` equal parts (``out[nb]``: above the last
    entry).  A start for :func:`_first_gt_bucketed`; any start gives its exact answer, a good
    one in a step or two.
    """
    n = tab.shape[1]
    last = tab[row, n - 1]
    out = np.empty(nb + 1, dtype=np.int64)
    k = 0
    for b in range(nb + 1):
        edge = last * b / nb
        while k < n and not (tab[row, k] > edge):
            k += 1
        out[b] = k
    return out


@njit(cache=True, inline="always", error_model="numpy")
def _first_gt_bucketed(tab, row, x, starts, inv_width):
    """As :func:`_first_gt_sorted`, from the start of the bucket of ``x`` (:func:`_bucket_starts`).

    ``inv_width`` is buckets / last entry.  The engine's output grid is FASTSim's non-uniform
    one (0.1 % steps at low load, 5 % near full load): a bucket holds at most a few entries,
    and the walk to the exact answer is a step or two, where a bisection makes seven
    unpredictable ones.  NaN gives 0, as the bisection does.
    """
    g = x * inv_width
    if not (g == g):
        return 0
    nb = starts.shape[0] - 1
    if g < 0.0:
        k = 0
    elif g >= nb:
        k = starts[nb]
    else:
        k = starts[int(g)]
    return _first_gt_from(tab, row, x, k)


@njit(cache=True, error_model="numpy")
def _wrap(k, n):
    """Python-style index (-1 = last)."""
    return k + n if k < 0 else k


@njit(cache=True, inline="always", error_model="numpy")
def _grade_sin_cos(grade):
    """sin and cos of the road angle atan(grade), bit for bit; a level road without libm calls
    (atan(+-0) = +-0 = sin(+-0), cos(0) = 1 exactly; they were 1/8 of the kernel's time)."""
    if grade == 0.0:
        return grade, 1.0
    theta = math.atan(grade)
    return math.sin(theta), math.cos(theta)


@njit(cache=True, error_model="numpy")
def _mc_eff_at_out(mct, mc_max_kw, p_kw, inv_step):
    """Motor efficiency tabulated just below mechanical output p_kw [kW] (index >= 1)."""
    return mct[MC_EFF, max(1, _first_gt_guessed(mct, MC_KW_OUT, min(mc_max_kw - _EPS_KW, p_kw), inv_step) - 1)]


@njit(cache=True, inline="always", error_model="numpy")
def _first_gt_in(mct, x, sorted_in, inv_step):
    """First entry of the motor's electrical-input grid above ``x`` [kW] (a scan when not sorted)."""
    return _first_gt_guessed(mct, MC_KW_IN, x, inv_step) if sorted_in else _first_gt(mct, MC_KW_IN, x)


@njit(cache=True, error_model="numpy")
def _mc_eff_at_in(mct, mc_max_in_kw, p_kw, sorted_in, inv_step):
    """Motor efficiency tabulated just below electrical input p_kw [kW] (index >= 1)."""
    k = _first_gt_in(mct, min(mc_max_in_kw - _EPS_KW, p_kw), sorted_in, inv_step)
    return mct[MC_EFF, max(1, k - 1)]


#: road load of one step [kW] (:func:`_road_load`)
_RoadLoad = namedtuple("_RoadLoad", [
    "drag", "accel", "ascent", "rr", "tire", "whl", "regen", "fric", "trans_req",
])


@njit(cache=True, inline="always", error_model="numpy")
def _regen_frac(veh, cyc_mps, mps_prev):
    """Regenerative share of braking [-], a function of the mean of the target speed ``cyc_mps``
    and the previous speed ``mps_prev`` [m/s] in mph (FASTSim ``set_power_calcs``)."""
    mph_mean = 0.5 * (cyc_mps * _MPH_PER_MPS + mps_prev * _MPH_PER_MPS)
    return veh.max_regen / (1.0 + veh.regen_a * math.exp(-veh.regen_b * (mph_mean + 1.0)))


@njit(cache=True, inline="always", error_model="numpy")
def _road_load(veh, mps, mps_prev, regen_frac, dt, sin_t, cos_t, rho, wind, max_mech_mc_in_kw):
    """Wheel power balance [kW] over one step ending at speed ``mps`` [m/s], as a :data:`_RoadLoad`.

    Drag uses the air speed v_avg + w (w = headwind) and the mean road speed; ``sin_t``,
    ``cos_t`` are the road angle's (:func:`_grade_sin_cos`); ``regen_frac`` is the step's
    :func:`_regen_frac`.  Eq. forms as FASTSim ``set_power_calcs``.
    """
    mass = veh.mass
    g = veh.gravity
    v_avg = 0.5 * (mps_prev + mps)
    v_air = v_avg + wind
    drag = 0.5 * rho * veh.drag_coef * veh.frontal_area * v_air * abs(v_air) * v_avg * _KW_PER_W
    accel = mass / (2.0 * dt) * (mps * mps - mps_prev * mps_prev) * _KW_PER_W
    ascent = g * sin_t * mass * v_avg * _KW_PER_W
    rr = mass * g * veh.rr_coef * cos_t * v_avg * _KW_PER_W
    iw = 0.5 * veh.wheel_inertia * veh.num_wheels
    r_w = veh.wheel_radius
    tire = (iw * (mps / r_w) ** 2 / dt - iw * (mps_prev / r_w) ** 2 / dt) * _KW_PER_W
    whl = drag + accel + ascent + rr + tire
    regen = max(min(max_mech_mc_in_kw * veh.trans_eff, regen_frac * -whl), 0.0)
    fric = -min(regen + whl, 0.0)
    return _RoadLoad(drag, accel, ascent, rr, tire, whl, regen, fric, whl + fric)


@njit(cache=True, error_model="numpy")
def _achievable_speed(veh, mps_prev, dt, sin_t, cos_t, rho, wind, max_trans_out_kw):
    """Speed [m/s] at which the wheel power demand equals ``max_trans_out_kw``.

    The step's power balance is a cubic in the end speed x (drag with the mean
    speed (v_prev + x)/2 and headwind w, inertia, wheel inertia, rolling,
    ascent); solved by FASTSim's damped Newton iteration (gain 0.9, start at
    max(1, v_prev)), keeping the iterate of least residual.
    """
    mass = veh.mass
    g = veh.gravity
    k = 0.5 * rho * veh.drag_coef * veh.frontal_area
    a = mps_prev
    w = wind
    iw = 0.5 * veh.wheel_inertia * veh.num_wheels / (dt * veh.wheel_radius ** 2)
    roll = 0.5 * mass * g * veh.rr_coef * cos_t
    asc = 0.5 * g * sin_t * mass
    t3 = k / 8.0 * _KW_PER_W
    t2 = (k * (3.0 * a / 8.0 + w / 2.0) + 0.5 * mass / dt + iw) * _KW_PER_W
    t1 = (k * (3.0 * a * a / 8.0 + w * a + w * w / 2.0) + roll + asc) * _KW_PER_W
    t0 = (k * (a ** 3 / 8.0 + w * a * a / 2.0 + w * w * a / 2.0) - 0.5 * mass * a * a / dt
          + roll * a + asc * a - iw * a * a) * _KW_PER_W - max_trans_out_kw
    gain = veh.newton_gain
    xtol = veh.newton_xtol
    max_iter = veh.newton_max_iter
    x = max(1.0, a)
    y = ((t3 * x + t2) * x + t1) * x + t0
    m = (3.0 * t3 * x + 2.0 * t2) * x + t1
    best_x = x
    best_y = abs(y)
    it = 1
    while it < max_iter and m != 0.0 and x != 0.0:
        x_new = x * (1.0 - gain) - gain * (y - x * m) / m
        y = ((t3 * x_new + t2) * x_new + t1) * x_new + t0
        m = (3.0 * t3 * x_new + 2.0 * t2) * x_new + t1
        if abs(y) < best_y:
            best_y = abs(y)
            best_x = x_new
        converged = abs((x_new - x) / x) < xtol
        x = x_new
        it += 1
        if converged:
            break
    return max(best_x, 0.0)


# ------------------------------------------------------------------ per-run constants
#: scalar parameters and efficiency tables of one run, unpacked once before the time loop
_Veh = namedtuple("_Veh", [
    "mass", "fc_max", "mc_max", "ess_max_kw", "ess_kwh", "min_soc", "max_soc", "trans_eff",
    "sqrt_rte", "h2fc", "no_elec_sys", "no_elec_aux", "stop_start", "ss_aux_batt", "ss_rte",
    "ss_recharge_max", "ss_usable_kj", "hybrid_with_engine", "thermal", "max_fc_eff_kw",
    "mc_max_in", "aux_kw_veh", "alt_eff", "accel_buf_mps", "mc_eff_last", "sorted_in",
    "mc_kw_out_last", "mc_kw_in_last", "mc_out_inv_step", "mc_in_inv_step",
    "trac_force", "max_trac_mps2", "high_acc_buf_frac", "fc_time_to_peak_s", "mc_time_to_peak_s",
    "mc_peak_eff", "max_regen", "accel_buf_frac", "max_regen_kwh", "fc_on_speed_mps", "fc_on_kw",
    "min_fc_time_on_s", "idle_fc_kw", "ess_dischg_frac", "ess_chg_frac",
    "gravity", "drag_coef", "frontal_area", "rr_coef", "wheel_inertia", "num_wheels", "wheel_radius",
    "regen_a", "regen_b", "newton_gain", "newton_xtol", "newton_max_iter", "fuel_cut_mps",
])


@njit(cache=True, inline="always", error_model="numpy")
def _vehicle_constants(par, mct):
    """The run's scalar parameters as a :data:`_Veh` (loop invariants of the time loop).

    Only scalars: a tuple holding arrays would be reference-counted at every phase call.
    """
    h2fc = par[P_IS_H2FC] > 0.5
    pt = int(par[P_PT_TYPE])
    hybrid_with_engine = (pt == PT_HEV or pt == PT_PHEV) and not h2fc
    sqrt_rte = math.sqrt(par[P_ESS_RTE])
    no_elec_sys = par[P_NO_ELEC_SYS] > 0.5
    no_elec_aux = par[P_NO_ELEC_AUX] > 0.5
    stop_start = par[P_STOP_START] > 0.5
    ss_aux_batt = par[P_SS_AUX_BATT] > 0.5
    thermal = par[P_THERMAL_ON] > 0.5
    sorted_in = par[P_MC_IN_MONOTONIC] > 0.5
    nmc = mct.shape[1]
    mc_eff_last = mct[MC_EFF, nmc - 1]
    mc_kw_out_last = mct[MC_KW_OUT, nmc - 1]
    mc_kw_in_last = mct[MC_KW_IN, nmc - 1]
    # look-up guesses: a grid from 0 to its last entry in equal steps (_first_gt_guessed)
    mc_out_inv_step = (nmc - 1) / mc_kw_out_last if mc_kw_out_last > 0 else 0.0
    mc_in_inv_step = (nmc - 1) / mc_kw_in_last if mc_kw_in_last > 0 else 0.0
    return _Veh(
        par[P_MASS_KG], par[P_FC_MAX_KW], par[P_MC_MAX_KW], par[P_ESS_MAX_KW], par[P_ESS_MAX_KWH],
        par[P_MIN_SOC], par[P_MAX_SOC], par[P_TRANS_EFF], sqrt_rte, h2fc, no_elec_sys, no_elec_aux,
        stop_start, ss_aux_batt, par[P_SS_BATT_RTE], par[P_SS_RECHARGE_MAX_KW], par[P_SS_USABLE_KJ],
        hybrid_with_engine, thermal, par[P_MAX_FC_EFF_KW], par[P_MC_MAX_ELEC_IN_KW], par[P_AUX_KW],
        par[P_ALT_EFF], par[P_ACCEL_BUF_SPEED_MPS], mc_eff_last, sorted_in, mc_kw_out_last,
        mc_kw_in_last, mc_out_inv_step, mc_in_inv_step,
        par[P_MAX_TRAC_FORCE_KN], par[P_MAX_TRAC_MPS2], par[P_HIGH_ACC_BUF_FRAC],
        par[P_FC_TIME_TO_PEAK_S], par[P_MC_TIME_TO_PEAK_S], par[P_MC_PEAK_EFF], par[P_MAX_REGEN],
        par[P_ACCEL_BUF_FRAC], par[P_MAX_REGEN_KWH], par[P_FC_ON_SPEED_MPS], par[P_FC_ON_KW],
        par[P_MIN_FC_TIME_ON_S], par[P_IDLE_FC_KW], par[P_ESS_DISCHG_FRAC], par[P_ESS_CHG_FRAC],
        par[P_GRAVITY_MPS2], par[P_DRAG_COEF], par[P_FRONTAL_AREA_M2], par[P_RR_COEF],
        par[P_WHEEL_INERTIA_KG_M2], par[P_NUM_WHEELS], par[P_WHEEL_RADIUS_M], par[P_REGEN_A],
        par[P_REGEN_B], par[P_NEWTON_GAIN], par[P_NEWTON_XTOL], int(par[P_NEWTON_MAX_ITER]),
        par[P_FC_FUEL_CUT_MPS],
    )


# ------------------------------------------------------------------ motor table look-ups
@njit(cache=True, inline="always", error_model="numpy")
def _mc_eff_for_out(veh, mct, p_kw):
    """Motor efficiency [-] at mechanical output ``p_kw`` [kW]: the last table entry at rated
    power, else the entry just below ``p_kw`` (FASTSim's look-up, repeated in every phase)."""
    if p_kw == veh.mc_max:
        return veh.mc_eff_last
    return _mc_eff_at_out(mct, veh.mc_max, p_kw, veh.mc_out_inv_step)


@njit(cache=True, inline="always", error_model="numpy")
def _mc_eff_for_in(veh, mct, p_kw):
    """Motor efficiency [-] at electrical input ``p_kw`` [kW] (as :func:`_mc_eff_for_out`)."""
    if p_kw == veh.mc_max_in:
        return veh.mc_eff_last
    return _mc_eff_at_in(mct, veh.mc_max_in, p_kw, veh.sorted_in, veh.mc_in_inv_step)


# ------------------------------------------------------------------ the phases of one step
@njit(cache=True, inline="always", error_model="numpy")
def set_misc_calcs(veh, dt, mps_prev, hvac_kw, aux_extra_kw, soc_prev, high_acc_prev):
    """Step phase (1), FASTSim ``set_misc_calcs``: aux load, SOC flags, traction-limited speed.

    ``hvac_kw`` is the thermal model's HVAC load [kW] (0 without it).  Returns the aux load [kW]
    before and after the alternator, the high-acceleration flag and the traction-limited
    speed [m/s].
    """
    aux_total = veh.aux_kw_veh + aux_extra_kw + hvac_kw
    aux = aux_total / veh.alt_eff if veh.no_elec_aux else aux_total
    reached_buff = not (soc_prev < veh.min_soc + veh.high_acc_buf_frac)
    high_acc = soc_prev < veh.min_soc or (high_acc_prev and not reached_buff)
    max_trac_mps = mps_prev + veh.max_trac_mps2 * dt
    return aux_total, aux, high_acc, max_trac_mps


@njit(cache=True, inline="always", error_model="numpy")
def set_comp_lims(veh, mct, dt, soc_prev, fc_prev, mc_prev, aux, high_acc, max_trac_mps):
    """Step phase (2), FASTSim ``set_comp_lims``: component power limits of the step [kW].

    Engine and motor transient ramps, battery discharge / charge limits from the SOC window,
    motor electrical and mechanical limits, tyre traction; returns
    ``(cur_max_fc, cur_ess_max_out, cur_max_ess_chg, cur_max_elec, mc_elec_in_lim,
    cur_max_mc_out, cur_max_mc_elec_in, cur_max_mech_mc_in, cur_max_trans_out)``.
    """
    fc_max = veh.fc_max
    mc_max = veh.mc_max
    ess_kwh = veh.ess_kwh
    ess_max_kw = veh.ess_max_kw
    mc_max_in = veh.mc_max_in
    cur_max_fc = min(fc_max, fc_prev + fc_max / veh.fc_time_to_peak_s * dt) if fc_max > 0 else 0.0
    if ess_kwh == 0 or soc_prev < veh.min_soc:
        ess_cap_dischg = 0.0
    else:
        ess_cap_dischg = ess_kwh * veh.sqrt_rte * S_PER_H * (soc_prev - veh.min_soc) / dt
    cur_ess_max_out = min(ess_max_kw, ess_cap_dischg)
    if ess_kwh == 0 or ess_max_kw == 0:
        ess_cap_chg = 0.0
    else:
        ess_cap_chg = max((veh.max_soc - soc_prev) * ess_kwh / veh.sqrt_rte / (dt / S_PER_H), 0.0)
    cur_max_ess_chg = min(ess_cap_chg, ess_max_kw)
    cur_max_elec = cur_ess_max_out - aux
    if veh.h2fc:
        cur_max_elec += cur_max_fc
    cur_max_avail_elec = min(cur_max_elec, mc_max_in)
    if cur_max_elec > 0:
        if cur_max_avail_elec == mc_max_in:
            mc_elec_in_lim = min(veh.mc_kw_out_last, mc_max)
        else:
            k = _first_gt_in(mct, min(mc_max_in - _EPS_KW, cur_max_avail_elec), veh.sorted_in, veh.mc_in_inv_step)
            j = _wrap(k - 1, mct.shape[1])  # the entry not above x (FASTSim's argmax(grid > x) - 1)
            mc_elec_in_lim = min(mct[MC_KW_OUT, j], mc_max)
    else:
        mc_elec_in_lim = 0.0
    if mc_max > 0:
        mc_transi_lim = abs(mc_prev) + mc_max / veh.mc_time_to_peak_s * dt
    else:
        mc_transi_lim = 0.0
    mc_prop = 0.0 if veh.stop_start else mc_max
    cur_max_mc_out = max(min(mc_elec_in_lim, mc_transi_lim, mc_prop), -mc_max)
    if cur_max_mc_out == 0:
        cur_max_mc_elec_in = 0.0
    else:
        cur_max_mc_elec_in = cur_max_mc_out / _mc_eff_for_out(veh, mct, cur_max_mc_out)
    if cur_max_ess_chg == 0:
        cur_max_mech_mc_in = 0.0
    else:
        cur_max_mech_mc_in = min(mc_max, cur_max_ess_chg / _mc_eff_for_out(veh, mct, cur_max_ess_chg))
    cur_max_trac_kw = veh.trac_force * max_trac_mps
    if veh.no_elec_sys or veh.no_elec_aux or high_acc:
        avail = cur_max_mc_out - aux
    else:
        avail = cur_max_mc_out - min(cur_max_elec, 0.0)
    if not veh.h2fc:
        avail += cur_max_fc
    cur_max_trans_out = min(avail * veh.trans_eff, cur_max_trac_kw / veh.trans_eff)
    return (cur_max_fc, cur_ess_max_out, cur_max_ess_chg, cur_max_elec, mc_elec_in_lim,
            cur_max_mc_out, cur_max_mc_elec_in, cur_max_mech_mc_in, cur_max_trans_out)


@njit(cache=True, inline="always", error_model="numpy")
def set_power_calcs(veh, mps, mps_prev, regen_frac, dt, sin_t, cos_t, rho, wind, cur_max_mech_mc_in,
                    cur_max_trans_out, cur_max_fc, cur_max_mc_out):
    """Step phase (3), FASTSim ``set_power_calcs``: road load at end speed ``mps`` [m/s].

    Returns the road load (:data:`_RoadLoad`), whether the powertrain meets it, the
    transmission output and input [kW] and the least motor power that helps the engine [kW].
    """
    rl = _road_load(veh, mps, mps_prev, regen_frac, dt, sin_t, cos_t, rho, wind, cur_max_mech_mc_in)
    cyc_met = rl.trans_req <= cur_max_trans_out
    trans_out = rl.trans_req if cyc_met else cur_max_trans_out
    trans_in = trans_out / veh.trans_eff if trans_out > 0 else trans_out * veh.trans_eff
    if cyc_met:
        if veh.h2fc:
            min_mc_2help_fc = max(trans_in, -cur_max_mech_mc_in)
        else:
            min_mc_2help_fc = max(trans_in - cur_max_fc, -cur_max_mech_mc_in)
    else:
        min_mc_2help_fc = max(cur_max_mc_out, -cur_max_mech_mc_in)
    return rl, cyc_met, trans_out, trans_in, min_mc_2help_fc


@njit(cache=True, inline="always", error_model="numpy")
def set_ach_speed(veh, mps_prev, regen_frac, dt, sin_t, cos_t, rho, wind, cur_max_mech_mc_in,
                  cur_max_trans_out, cur_max_fc, cur_max_mc_out):
    """Step phase (4), FASTSim ``set_ach_speed``: after a trace miss, the speed [m/s] the
    powertrain reaches (cubic power balance) and :func:`set_power_calcs` at that speed."""
    mps_ach = _achievable_speed(veh, mps_prev, dt, sin_t, cos_t, rho, wind, cur_max_trans_out)
    rl, cyc_met, trans_out, trans_in, min_mc_2help_fc = set_power_calcs(
        veh, mps_ach, mps_prev, regen_frac, dt, sin_t, cos_t, rho, wind, cur_max_mech_mc_in,
        cur_max_trans_out, cur_max_fc, cur_max_mc_out)
    return mps_ach, rl, cyc_met, trans_out, trans_in, min_mc_2help_fc


@njit(cache=True, inline="always", error_model="numpy")
def _buffer_socs(veh, cyc_mps):
    """FASTSim's regen and acceleration buffer SOCs [-] at the target speed ``cyc_mps`` [m/s]
    (functions of the vehicle and the cycle only)."""
    ess_kwh = veh.ess_kwh
    min_soc = veh.min_soc
    max_soc = veh.max_soc
    regen_buff_soc = max(
        (ess_kwh * max_soc - 0.5 * veh.mass * cyc_mps ** 2 / W_PER_KW / S_PER_H
         * veh.mc_peak_eff * veh.max_regen) / ess_kwh, min_soc)
    accel_buff_soc = min(max(
        (veh.accel_buf_mps ** 2 - cyc_mps ** 2) / veh.accel_buf_mps ** 2
        * min(veh.accel_buf_frac * (max_soc - min_soc), veh.max_regen_kwh / ess_kwh)
        + min_soc, min_soc), max_soc)
    return regen_buff_soc, accel_buff_soc


@njit(cache=True, error_model="numpy")
def _buffer_soc_steps(par, mct, inp, i0, n):
    """Functions of vehicle and target speed of every step of a run, (3, n): :func:`_buffer_socs`
    (regen, acceleration buffer SOC [-]) and :func:`_regen_frac` [-] for a met trace."""
    veh = _vehicle_constants(par, mct)
    out = np.empty((3, n))
    for i in range(1, n):
        out[0, i], out[1, i] = _buffer_socs(veh, inp[IN_SPEED_MPS, i0 + i])
        out[2, i] = _regen_frac(veh, inp[IN_SPEED_MPS, i0 + i], inp[IN_SPEED_MPS, i0 + i - 1])
    return out


@njit(cache=True, inline="always", error_model="numpy")
def set_hybrid_cont_calcs(veh, mct, dt, cyc_mps, soc_prev, cur_ess_max_out, cur_max_ess_chg, cur_max_mc_out,
                          cur_max_elec, trans_out, trans_in, aux, buff_soc, i):
    """Step phase (5a), FASTSim ``set_hybrid_cont_calcs``: regen / acceleration SOC buffers and
    all-electric capability.

    Returns ``(regen_buff_soc, accel_buff_soc, ess_regen_buff_dischg, max_ess_regen_buff_chg,
    ess_accel_buff_chg, max_ess_accel_buff_dischg, ess_accel_regen_dischg,
    mc_elec_in_for_max_fc_eff, can_all_elec)`` (SOC [-], powers [kW]).  ``buff_soc`` holds the
    buffer SOCs of every step (:func:`_buffer_soc_steps`, ``i`` = step) or is empty (computed here).
    """
    ess_kwh = veh.ess_kwh
    mc_max = veh.mc_max
    max_fc_eff_kw = veh.max_fc_eff_kw
    regen_buff_soc = 0.0
    ess_regen_buff_dischg = 0.0
    max_ess_regen_buff_chg = 0.0
    accel_buff_soc = 0.0
    ess_accel_buff_chg = 0.0
    max_ess_accel_buff_dischg = 0.0
    if not veh.no_elec_sys:
        if buff_soc.shape[1] > 0:  # the run's buffers, computed once for its walks
            regen_buff_soc = buff_soc[0, i]
            accel_buff_soc = buff_soc[1, i]
        else:
            regen_buff_soc, accel_buff_soc = _buffer_socs(veh, cyc_mps)
        ess_regen_buff_dischg = min(cur_ess_max_out, max(
            0.0, (soc_prev - regen_buff_soc) * ess_kwh * S_PER_H / dt))
        max_ess_regen_buff_chg = min(max(
            0.0, (regen_buff_soc - soc_prev) * ess_kwh * S_PER_H / dt), cur_max_ess_chg)
        ess_accel_buff_chg = max(0.0, (accel_buff_soc - soc_prev) * ess_kwh * S_PER_H / dt)
        max_ess_accel_buff_dischg = min(max(
            0.0, (soc_prev - accel_buff_soc) * ess_kwh * S_PER_H / dt), cur_ess_max_out)
    if regen_buff_soc < accel_buff_soc:
        ess_accel_regen_dischg = max(min(
            (soc_prev - (regen_buff_soc + accel_buff_soc) / 2.0) * ess_kwh * S_PER_H / dt,
            cur_ess_max_out), -cur_max_ess_chg)
    elif soc_prev > regen_buff_soc:
        ess_accel_regen_dischg = max(min(ess_regen_buff_dischg, cur_ess_max_out), -cur_max_ess_chg)
    elif soc_prev < accel_buff_soc:
        ess_accel_regen_dischg = max(min(-ess_accel_buff_chg, cur_ess_max_out), -cur_max_ess_chg)
    else:
        ess_accel_regen_dischg = max(min(0.0, cur_ess_max_out), -cur_max_ess_chg)

    # motor power that would move the engine to its most efficient point
    fc_gap_fr_eff = abs(trans_out - max_fc_eff_kw)
    if veh.no_elec_sys:
        mc_elec_in_for_max_fc_eff = 0.0
    elif trans_out < max_fc_eff_kw:
        mc_elec_in_for_max_fc_eff = -fc_gap_fr_eff / _mc_eff_for_out(veh, mct, fc_gap_fr_eff)
    else:
        if fc_gap_fr_eff == mc_max:
            mc_elec_in_for_max_fc_eff = veh.mc_kw_in_last
        else:
            j = _wrap(_first_gt_guessed(mct, MC_KW_OUT, min(mc_max - _EPS_KW, fc_gap_fr_eff), veh.mc_out_inv_step) - 1,
                      mct.shape[1])  # the entry not above x (-1 wraps, as in FASTSim)
            mc_elec_in_for_max_fc_eff = mct[MC_KW_IN, j]

    if veh.no_elec_sys or trans_in <= 0:
        elec_kw_req_4ae = 0.0
    else:
        elec_kw_req_4ae = trans_in / _mc_eff_for_out(veh, mct, trans_in) + aux

    can_all_elec = (accel_buff_soc < soc_prev and (trans_in - _ALL_ELEC_TOL) <= cur_max_mc_out
                    and (elec_kw_req_4ae < cur_max_elec or veh.fc_max == 0))
    if veh.fc_max != 0:
        can_all_elec = (can_all_elec
                        and cyc_mps * _MPH_PER_MPS - _ALL_ELEC_TOL
                        <= veh.fc_on_speed_mps * _MPH_PER_MPS * (1.0 + _SPEED_THRESHOLD_REL_TOL)
                        and elec_kw_req_4ae <= veh.fc_on_kw)
    # (FASTSim's all-electric battery request, ess_ae_kw_out, only feeds roadway charging,
    # which is not modelled; the battery output follows from the motor)
    return (regen_buff_soc, accel_buff_soc, ess_regen_buff_dischg, max_ess_regen_buff_chg,
            ess_accel_buff_chg, max_ess_accel_buff_dischg, ess_accel_regen_dischg,
            mc_elec_in_for_max_fc_eff, can_all_elec)


@njit(cache=True, inline="always", error_model="numpy")
def set_fc_forced_state(veh, dt, fc_time_on_prev, cabin_wants_engine, can_all_elec, trans_in, accel_kw):
    """Step phase (5b), FASTSim ``set_fc_forced_state``: engine forced on (minimum on-time or
    cabin heat) and the motor power [kW] that puts the forced engine at its operating point."""
    max_fc_eff_kw = veh.max_fc_eff_kw
    fc_forced_on = (fc_time_on_prev > 0 and fc_time_on_prev < veh.min_fc_time_on_s - dt) or cabin_wants_engine
    if not fc_forced_on or not can_all_elec:
        mc_mech_4forced_fc = 0.0
    elif trans_in < 0:
        mc_mech_4forced_fc = trans_in
    elif max_fc_eff_kw == trans_in:
        mc_mech_4forced_fc = 0.0
    elif veh.idle_fc_kw > trans_in and accel_kw >= 0:
        mc_mech_4forced_fc = trans_in - veh.idle_fc_kw
    elif max_fc_eff_kw > trans_in:
        mc_mech_4forced_fc = 0.0
    else:
        mc_mech_4forced_fc = trans_in - max_fc_eff_kw
    return fc_forced_on, mc_mech_4forced_fc


@njit(cache=True, inline="always", error_model="numpy")
def set_hybrid_cont_decisions(veh, mct, dt, trans_out, trans_in, aux, high_acc, cur_max_fc, cur_ess_max_out,
                              cur_max_ess_chg, mc_elec_in_lim, cur_max_mc_elec_in, cur_max_mech_mc_in,
                              min_mc_2help_fc, fc_forced_on, can_all_elec, mc_mech_4forced_fc,
                              regen_buff_soc, accel_buff_soc, ess_regen_buff_dischg,
                              max_ess_regen_buff_chg, ess_accel_buff_chg, max_ess_accel_buff_dischg,
                              ess_accel_regen_dischg, mc_elec_in_for_max_fc_eff):
    """Step phase (5c), FASTSim ``set_hybrid_cont_decisions``: motor output, motor electrical
    input and battery output [kW] of the step (battery request when the engine is on first)."""
    mc_max = veh.mc_max
    mc_max_in = veh.mc_max_in
    h2fc = veh.h2fc
    if -mc_elec_in_for_max_fc_eff > 0:
        ess_desired_4fc_eff = -mc_elec_in_for_max_fc_eff * veh.ess_dischg_frac
    else:
        ess_desired_4fc_eff = -mc_elec_in_for_max_fc_eff * veh.ess_chg_frac
    ess_if_fc_cap = min(cur_ess_max_out, mc_max_in + aux, cur_max_mc_elec_in + aux)
    if accel_buff_soc > regen_buff_soc:
        ess_if_fc_req = min(ess_if_fc_cap, max(-cur_max_ess_chg, ess_accel_regen_dischg))
    elif ess_regen_buff_dischg > 0:
        ess_if_fc_req = min(ess_if_fc_cap, max(-cur_max_ess_chg, min(
            ess_accel_regen_dischg, mc_elec_in_lim + aux, max(ess_regen_buff_dischg, ess_desired_4fc_eff))))
    elif ess_accel_buff_chg > 0:
        ess_if_fc_req = min(ess_if_fc_cap, max(-cur_max_ess_chg, max(
            -max_ess_regen_buff_chg, min(-ess_accel_buff_chg, ess_desired_4fc_eff))))
    elif ess_desired_4fc_eff > 0:
        ess_if_fc_req = min(ess_if_fc_cap, max(-cur_max_ess_chg, min(
            ess_desired_4fc_eff, max_ess_accel_buff_dischg)))
    else:
        ess_if_fc_req = min(ess_if_fc_cap, max(-cur_max_ess_chg, max(
            ess_desired_4fc_eff, -max_ess_regen_buff_chg)))
    mc_elec_in_if_fc_req = ess_if_fc_req - aux
    if veh.no_elec_sys or mc_elec_in_if_fc_req == 0:
        mc_if_fc_req = 0.0
    elif mc_elec_in_if_fc_req > 0:
        mc_if_fc_req = mc_elec_in_if_fc_req * _mc_eff_for_in(veh, mct, mc_elec_in_if_fc_req)
    else:
        mc_if_fc_req = mc_elec_in_if_fc_req / _mc_eff_for_in(veh, mct, -mc_elec_in_if_fc_req)

    if mc_max == 0:
        mc_out = 0.0
    elif fc_forced_on and can_all_elec and veh.hybrid_with_engine:
        mc_out = mc_mech_4forced_fc
    elif trans_in <= 0:
        if not h2fc and veh.fc_max > 0:
            if can_all_elec:
                mc_out = -min(cur_max_mech_mc_in, -trans_in)
            else:
                mc_out = min(-min(cur_max_mech_mc_in, -trans_in), max(-cur_max_fc, mc_if_fc_req))
        else:
            mc_out = min(-min(cur_max_mech_mc_in, -trans_in), -trans_in)
    elif can_all_elec:
        mc_out = trans_in
    else:
        mc_out = max(min_mc_2help_fc, mc_if_fc_req)

    if mc_out == 0:
        mc_elec_in = 0.0
    elif mc_out < 0:
        mc_elec_in = mc_out * _mc_eff_for_in(veh, mct, -mc_out)
    else:
        mc_elec_in = mc_out / _mc_eff_for_out(veh, mct, mc_out)

    min_ess_2help_fc = mc_elec_in + aux - cur_max_fc
    if veh.ess_max_kw == 0 or veh.ess_kwh == 0:
        ess_out = 0.0
    elif h2fc:
        if trans_out >= 0:
            ess_out = min(max(min_ess_2help_fc, ess_desired_4fc_eff, ess_accel_regen_dischg),
                          cur_ess_max_out, mc_elec_in + aux)
        else:
            ess_out = mc_elec_in + aux
    elif high_acc or veh.no_elec_aux:
        ess_out = mc_elec_in
    else:
        ess_out = mc_elec_in + aux
    return mc_out, mc_elec_in, ess_out


@njit(cache=True, inline="always", error_model="numpy")
def set_ess_energy(veh, dt, ess_cur_kwh, ess_out):
    """Battery energy [kWh] and SOC [-] at the end of the step (round-trip loss split evenly)."""
    if veh.no_elec_sys:
        ess_cur_kwh = 0.0
    elif ess_out < 0:
        ess_cur_kwh = ess_cur_kwh - ess_out * dt / S_PER_H * veh.sqrt_rte
    else:
        ess_cur_kwh = ess_cur_kwh - ess_out * dt / S_PER_H / veh.sqrt_rte
    soc = 0.0 if veh.ess_kwh == 0 else ess_cur_kwh / veh.ess_kwh
    return ess_cur_kwh, soc


@njit(cache=True, inline="always", error_model="numpy")
def set_fc_power(veh, fct, fc_starts, fc_inv_width, dt, trans_in, mc_out, mc_elec_in, ess_out, aux_total, aux,
                 cur_max_fc, high_acc, eff_factor, can_all_elec, fc_forced_on, fc_time_on_prev, ss_deficit_kj,
                 mps):
    """Step phase (6), FASTSim ``set_fc_power``: engine output and fuel power [kW].

    Also the engine's time on [s] and, for stop/start on the 12 V battery, the aux load
    actually drawn [kW], the energy owed to that battery [kJ] and the charging loss [kW].
    With a deceleration fuel cut-off (``fuel_cut_mps`` > 0, not in FASTSim) no fuel is burnt
    while there is no traction demand above that speed [m/s]: the wheels drag the engine and
    drive its accessories (its output stays on the books, with a negative engine loss).
    Returns ``(fc_out, fc_in, fc_time_on, aux, ss_deficit_kj, ss_loss)``.
    """
    fc_max = veh.fc_max
    alt_eff = veh.alt_eff
    if can_all_elec and not fc_forced_on:
        fc_time_on = 0.0
    else:
        fc_time_on = fc_time_on_prev + dt

    ss_loss = 0.0
    if fc_max == 0:
        fc_out = 0.0
    elif veh.ss_aux_batt:
        # stop/start on the 12 V battery (report 3.5): with no positive demand (standstill,
        # deceleration) the engine is off or its fuel cut and the battery carries the aux load,
        # unless its usable energy is spent; when the engine runs, the alternator returns the
        # deficit (at most ss_recharge_max, stored at the round-trip efficiency)
        if trans_in <= 0.0 and ss_deficit_kj + aux_total * dt <= veh.ss_usable_kj:
            fc_out = 0.0
            ss_deficit_kj += aux_total * dt
            aux = aux_total  # drawn from the battery, no alternator loss
        else:
            p_chg = min(veh.ss_recharge_max, ss_deficit_kj / (veh.ss_rte * dt))
            p_chg = max(0.0, min(p_chg, (cur_max_fc - max(0.0, trans_in) - aux) * alt_eff))
            fc_out = min(cur_max_fc, max(0.0, trans_in + aux + p_chg / alt_eff))
            ss_deficit_kj -= p_chg * veh.ss_rte * dt
            ss_loss = p_chg / alt_eff - p_chg * veh.ss_rte
    elif veh.h2fc:
        fc_out = min(cur_max_fc, max(0.0, mc_elec_in + aux - ess_out))
    elif veh.no_elec_sys or veh.no_elec_aux or high_acc:
        fc_out = min(cur_max_fc, max(0.0, trans_in - mc_out + aux))
    else:
        fc_out = min(cur_max_fc, max(0.0, trans_in - mc_out))
    if fc_out == 0:
        fc_in = 0.0
    else:
        k = _first_gt_bucketed(fct, FC_KW_OUT, min(fc_out, fc_max), fc_starts, fc_inv_width)
        e = fct[FC_EFF, _wrap(k - 1, fct.shape[1])] * eff_factor  # the entry not above the output
        fc_in = fc_out / e if e != 0 else 0.0
    if veh.fuel_cut_mps > 0.0 and trans_in <= 0.0 and mps > veh.fuel_cut_mps:
        fc_in = 0.0
    return fc_out, fc_in, fc_time_on, aux, ss_deficit_kj, ss_loss


@njit(cache=True, inline="always", error_model="numpy")
def set_ess_loss(veh, ess_out, ss_loss):
    """Battery loss power [kW] of the step (the 12 V battery's charging loss without a traction battery)."""
    if veh.ess_max_kw == 0 or veh.ess_kwh == 0:
        return ss_loss
    if ess_out < 0:
        return -ess_out - (-ess_out * veh.sqrt_rte)
    return ess_out / veh.sqrt_rte - ess_out


@njit(cache=True, inline="always", error_model="numpy")
def add_step_totals(tot, rl, dt, fc_in, fc_out, trans_in, trans_out, mc_elec_in, mc_out, ess_loss, aux):
    """Add the step's energies [kJ] to the run totals ``tot`` (layout ``T_*``)."""
    tot[T_FUEL_KJ] += fc_in * dt
    tot[T_DRAG_KJ] += rl.drag * dt
    tot[T_ASCENT_KJ] += rl.ascent * dt
    tot[T_ROLLING_KJ] += rl.rr * dt
    tot[T_BRAKE_KJ] += rl.fric * dt
    tot[T_TRANS_LOSS_KJ] += (trans_in - trans_out) * dt
    tot[T_MC_LOSS_KJ] += (mc_elec_in - mc_out) * dt
    tot[T_ESS_LOSS_KJ] += ess_loss * dt
    tot[T_AUX_KJ] += aux * dt
    tot[T_FC_LOSS_KJ] += (fc_in - fc_out) * dt


@njit(cache=True, inline="always", error_model="numpy")
def store_step(hist, k, rl, mps_ach, dist_m, fc_in, fc_out, ess_out, soc, mc_out, mc_elec_in, aux,
               trans_in, trans_out, ess_loss, cyc_met):
    """Write step ``k`` into the per-step history (layout ``H_*``)."""
    hist[H_SPEED_MPS, k] = mps_ach
    hist[H_DIST_M, k] = dist_m
    hist[H_TRACTIVE_KW, k] = rl.drag + rl.accel + rl.ascent
    hist[H_DRAG_KW, k] = rl.drag
    hist[H_ROLLING_KW, k] = rl.rr
    hist[H_INERTIAL_KW, k] = rl.accel
    hist[H_ASCENT_KW, k] = rl.ascent
    hist[H_BRAKE_KW, k] = rl.fric
    hist[H_WHEEL_INERTIA_KW, k] = rl.tire
    hist[H_FUEL_KW, k] = fc_in
    hist[H_FC_OUT_KW, k] = fc_out
    hist[H_FC_ON, k] = 1.0 if fc_out > 0 else 0.0
    hist[H_ESS_KW, k] = ess_out
    hist[H_SOC, k] = soc
    hist[H_MC_OUT_KW, k] = mc_out
    hist[H_MC_ELEC_IN_KW, k] = mc_elec_in
    hist[H_AUX_KW, k] = aux
    hist[H_TRANS_IN_KW, k] = trans_in
    hist[H_TRANS_OUT_KW, k] = trans_out
    hist[H_ESS_LOSS_KW, k] = ess_loss
    hist[H_REGEN_KW, k] = rl.regen
    hist[H_TRACE_MET, k] = 1.0 if cyc_met else 0.0


@njit(cache=True, error_model="numpy")
def _walk(par, fct, mct, inp, i0, n, init_soc, store, hist, th_init, th_par, th_hist, s, buff_soc, fc_starts):
    """Drive one cycle once from ``init_soc``; fills the summary row ``s`` (and history if ``store``).

    Each step asks the thermal model for its demand (efficiency factor, HVAC load), runs
    FASTSim's phases in order (``set_misc_calcs`` ... ``set_fc_power``), then the thermal
    model's update, the run totals and the history.  The phases take scalars (and the motor
    table as a borrowed view), so the loop does no reference counting.
    """
    veh = _vehicle_constants(par, mct)
    mct = _borrowed(mct)  # the caller holds the table for the whole walk: no counting per step
    buff_soc = _borrowed(buff_soc)
    fc_last = fct[FC_KW_OUT, fct.shape[1] - 1]
    fc_inv_width = (fc_starts.shape[0] - 1) / fc_last if fc_last > 0 else 0.0
    fct = _borrowed(fct)
    fc_starts = _borrowed(fc_starts)
    ess_kwh = veh.ess_kwh
    th_state = th_init.copy()

    mps_prev = inp[IN_SPEED_MPS, i0]
    grade_prev = 0.0
    sin_t, cos_t = _grade_sin_cos(grade_prev)
    soc_prev = init_soc
    ess_cur_kwh = init_soc * ess_kwh
    fc_prev = 0.0
    mc_prev = 0.0
    high_acc_prev = False
    fc_time_on_prev = 0.0
    ss_deficit_kj = 0.0  # electrical energy drawn from the 12 V battery and not yet returned [kJ]
    tot = np.zeros(N_TOT)  # energy totals of the run [kJ], layout T_*
    dist_m = 0.0
    trace_miss = 0.0
    if store:
        for c in range(N_HIST):
            hist[c, i0] = 0.0
        hist[H_SPEED_MPS, i0] = mps_prev
        hist[H_SOC, i0] = init_soc
        hist[H_TRACE_MET, i0] = 1.0
        if veh.thermal:
            for c in range(N_STATE):
                th_hist[c, i0] = th_state[c]

    for i in range(1, n):
        k = i0 + i
        dt = inp[IN_TIME_S, k] - inp[IN_TIME_S, k - 1]
        cyc_mps = inp[IN_SPEED_MPS, k]
        grade = inp[IN_GRADE, k]
        # a piecewise-constant profile (the diagnosis's segment grades): libm once per segment;
        # the same bits as before (a -0.0 grade keeps its sign in sin)
        if grade != grade_prev or math.copysign(1.0, grade) != math.copysign(1.0, grade_prev):
            sin_t, cos_t = _grade_sin_cos(grade)
            grade_prev = grade
        rho = inp[IN_AIR_DENSITY, k]
        wind = inp[IN_HEADWIND_MPS, k]

        eff_factor = 1.0
        hvac_kw = 0.0
        cabin_wants_engine = False
        if veh.thermal:
            eff_factor, hvac_kw = thermal_demand(th_state, th_par, dt, mps_prev, inp[IN_AMBIENT_C, k])
            # PHEV and HEV cabin heating from the engine (FASTSim Hot, report 3.3.3): the engine is
            # forced on as by its minimum on-time, the motor taking up the difference
            cabin_wants_engine = veh.hybrid_with_engine and th_state[ENGINE_ON_REQUEST] > 0.5
        aux_total, aux, high_acc, max_trac_mps = set_misc_calcs(
            veh, dt, mps_prev, hvac_kw, inp[IN_AUX_EXTRA_KW, k], soc_prev, high_acc_prev)
        (cur_max_fc, cur_ess_max_out, cur_max_ess_chg, cur_max_elec, mc_elec_in_lim, cur_max_mc_out,
         cur_max_mc_elec_in, cur_max_mech_mc_in, cur_max_trans_out) = set_comp_lims(
            veh, mct, dt, soc_prev, fc_prev, mc_prev, aux, high_acc, max_trac_mps)
        mps_ach = cyc_mps
        if buff_soc.shape[1] > 0 and mps_prev == inp[IN_SPEED_MPS, k - 1]:
            regen_frac = buff_soc[2, i]  # the trace was met: the same operands as computed for the run
        else:
            regen_frac = _regen_frac(veh, cyc_mps, mps_prev)
        rl, cyc_met, trans_out, trans_in, min_mc_2help_fc = set_power_calcs(
            veh, cyc_mps, mps_prev, regen_frac, dt, sin_t, cos_t, rho, wind, cur_max_mech_mc_in,
            cur_max_trans_out, cur_max_fc, cur_max_mc_out)
        if not cyc_met:
            mps_ach, rl, cyc_met, trans_out, trans_in, min_mc_2help_fc = set_ach_speed(
                veh, mps_prev, regen_frac, dt, sin_t, cos_t, rho, wind, cur_max_mech_mc_in,
                cur_max_trans_out, cur_max_fc, cur_max_mc_out)
        (regen_buff_soc, accel_buff_soc, ess_regen_buff_dischg, max_ess_regen_buff_chg, ess_accel_buff_chg,
         max_ess_accel_buff_dischg, ess_accel_regen_dischg, mc_elec_in_for_max_fc_eff,
         can_all_elec) = set_hybrid_cont_calcs(
            veh, mct, dt, cyc_mps, soc_prev, cur_ess_max_out, cur_max_ess_chg, cur_max_mc_out, cur_max_elec,
            trans_out, trans_in, aux, buff_soc, i)
        fc_forced_on, mc_mech_4forced_fc = set_fc_forced_state(
            veh, dt, fc_time_on_prev, cabin_wants_engine, can_all_elec, trans_in, rl.accel)
        mc_out, mc_elec_in, ess_out = set_hybrid_cont_decisions(
            veh, mct, dt, trans_out, trans_in, aux, high_acc, cur_max_fc, cur_ess_max_out, cur_max_ess_chg,
            mc_elec_in_lim, cur_max_mc_elec_in, cur_max_mech_mc_in, min_mc_2help_fc, fc_forced_on,
            can_all_elec, mc_mech_4forced_fc, regen_buff_soc, accel_buff_soc, ess_regen_buff_dischg,
            max_ess_regen_buff_chg, ess_accel_buff_chg, max_ess_accel_buff_dischg, ess_accel_regen_dischg,
            mc_elec_in_for_max_fc_eff)
        ess_cur_kwh, soc = set_ess_energy(veh, dt, ess_cur_kwh, ess_out)
        fc_out, fc_in, fc_time_on, aux, ss_deficit_kj, ss_loss = set_fc_power(
            veh, fct, fc_starts, fc_inv_width, dt, trans_in, mc_out, mc_elec_in, ess_out, aux_total, aux, cur_max_fc, high_acc,
            eff_factor, can_all_elec, fc_forced_on, fc_time_on_prev, ss_deficit_kj, mps_ach)
        ess_loss = set_ess_loss(veh, ess_out, ss_loss)
        if veh.thermal:
            thermal_update(th_state, th_par, dt, mps_ach, inp[IN_AMBIENT_C, k], fc_in, fc_out, veh.fc_max,
                           ess_loss, mc_elec_in - mc_out)

        step_m = mps_ach * dt  # FASTSim's distance: end-of-step speed x dt
        dist_m += step_m
        trace_miss = max(trace_miss, abs(mps_ach - cyc_mps))
        add_step_totals(tot, rl, dt, fc_in, fc_out, trans_in, trans_out, mc_elec_in, mc_out, ess_loss, aux)
        if store:
            store_step(hist, k, rl, mps_ach, dist_m, fc_in, fc_out, ess_out, soc, mc_out, mc_elec_in, aux,
                       trans_in, trans_out, ess_loss, cyc_met)
            if veh.thermal:
                for c in range(N_STATE):
                    th_hist[c, k] = th_state[c]

        mps_prev = mps_ach
        soc_prev = soc
        fc_prev = fc_out
        mc_prev = mc_out
        high_acc_prev = high_acc
        fc_time_on_prev = fc_time_on

    s[S_FUEL_KJ] = tot[T_FUEL_KJ]
    s[S_DIST_M] = dist_m
    s[S_SOC_INIT] = init_soc
    s[S_SOC_FINAL] = soc_prev
    s[S_TRACE_MISS_MPS] = trace_miss
    # net battery energy drawn: the traction battery, or the 12 V battery of stop/start
    s[S_ESS_DISCHG_KJ] = -(soc_prev - init_soc) * ess_kwh * S_PER_H + ss_deficit_kj
    s[S_DRAG_KJ] = tot[T_DRAG_KJ]
    s[S_ASCENT_KJ] = tot[T_ASCENT_KJ]
    s[S_ROLLING_KJ] = tot[T_ROLLING_KJ]
    s[S_BRAKE_KJ] = tot[T_BRAKE_KJ]
    s[S_TRANS_LOSS_KJ] = tot[T_TRANS_LOSS_KJ]
    s[S_MC_LOSS_KJ] = tot[T_MC_LOSS_KJ]
    s[S_ESS_LOSS_KJ] = tot[T_ESS_LOSS_KJ]
    s[S_AUX_KJ] = tot[T_AUX_KJ]
    s[S_FC_LOSS_KJ] = tot[T_FC_LOSS_KJ]
    v0 = inp[IN_SPEED_MPS, i0]
    s[S_KE_KJ] = 0.5 * veh.mass * (v0 * v0 - mps_prev * mps_prev) * _KW_PER_W


@njit(cache=True, error_model="numpy")
def _run_one(par, fct, mct, inp, i0, n, store, hist, th_init, th_par, th_hist, s):
    """One run: choose the initial SOC (HEV: iterate to charge balance) and drive the cycle."""
    pt = int(par[P_PT_TYPE])
    min_soc = par[P_MIN_SOC]
    max_soc = par[P_MAX_SOC]
    init_soc = par[P_INIT_SOC]
    count = 0
    buff_soc = np.zeros((3, 0))  # nothing computed for the run: each walk computes its own
    fc_starts = _bucket_starts(fct, FC_KW_OUT, _FC_BUCKETS)  # the engine map's look-up starts
    if math.isnan(init_soc):
        if pt == PT_HEV:
            # charge balance (FASTSim sim_drive with init_soc=None): repeat until the SOC change
            # is a small fraction of the fuel energy, each time starting from the last end SOC
            init_soc = 0.5 * (max_soc + min_soc)
            no_history = store and not store  # False, typed as bool (a literal would compile _walk twice)
            # the walks share the buffer SOCs and regen shares (functions of vehicle and cycle only)
            if par[P_NO_ELEC_SYS] <= 0.5:
                buff_soc = _buffer_soc_steps(par, mct, inp, i0, n)
            err = 1.0
            while err > par[P_ESS_TO_FUEL_OK] and count < int(par[P_SIM_COUNT_MAX]):
                count += 1
                _walk(par, fct, mct, inp, i0, n, init_soc, no_history, hist, th_init, th_par, th_hist, s,
                      buff_soc, fc_starts)
                fuel_kj = s[S_FUEL_KJ]
                if fuel_kj > 0:
                    err = abs((s[S_SOC_INIT] - s[S_SOC_FINAL]) * par[P_ESS_MAX_KWH] * S_PER_H / fuel_kj)
                else:
                    err = 0.0
                init_soc = min(1.0, max(0.0, s[S_SOC_FINAL]))
        elif pt == PT_CONV:
            init_soc = 0.5 * (max_soc + min_soc)
        else:
            init_soc = max_soc
    _walk(par, fct, mct, inp, i0, n, init_soc, store, hist, th_init, th_par, th_hist, s, buff_soc, fc_starts)
    s[S_SOC_ITERATIONS] = count


_MAX_WORKERS = 256  # most threads a batch can use (see run_batch)


@njit(cache=True, error_model="numpy")
def _longest_first(par, off):
    """Run indices by decreasing expected cost (longest first: the queue ends with short runs).

    The cost is the number of steps, times 4 for an HEV iterated to charge balance (FASTSim
    needs 2 to 12 walks of the cycle; 4 is their usual number, counting the final walk).
    """
    n_runs = par.shape[0]
    cost = np.empty(n_runs)
    for r in range(n_runs):
        walks = 4.0 if int(par[r, P_PT_TYPE]) == PT_HEV and math.isnan(par[r, P_INIT_SOC]) else 1.0
        cost[r] = -(off[r + 1] - off[r]) * walks
    return np.argsort(cost, kind="mergesort")


@njit(cache=True, parallel=True, error_model="numpy")
def run_batch(par, fc_tab, mc_tab, inp, off, store, hist, th_init, th_par, th_hist, summ):
    """Simulate every run of a batch (in parallel over runs).

    Parameters
    ----------
    par : ndarray (R, N_PAR)
        packed scalar parameters per run (:mod:`.layout` ``P_*``).
    fc_tab : ndarray (R, 2, 100)
        fuel-converter output grid [kW] and efficiency [-].
    mc_tab : ndarray (R, 3, 101)
        motor output grid [kW], electrical input [kW], efficiency [-].
    inp : ndarray (N_IN, K)
        per-step inputs of all runs, run r in columns ``off[r]:off[r+1]``.
    off : ndarray of int64 (R + 1,)
        column offsets.
    store : bool
        write the per-step history.
    hist : ndarray (N_HIST, K) or (N_HIST, 0)
        per-step history (output).
    th_init, th_par : ndarray (R, N_STATE), (R, n_thermal_params)
        initial thermal state and thermal parameters.
    th_hist : ndarray (N_STATE, K) or (N_STATE, 0)
        thermal state history (output).
    summ : ndarray (R, N_SUMM)
        run summaries (output).
    """
    n_runs = par.shape[0]
    order = _longest_first(par, off)
    next_run = np.zeros(1, dtype=np.int64)  # the work queue: index into ``order`` of the next run
    # prange splits its iterations statically (a contiguous block per thread): runs differ in
    # cost by 30x (cycle length, HEV charge-balance iterations), and such a split of the runs
    # leaves threads idle.  So the prange is over workers instead: the first worker of each
    # thread takes runs from the queue until it is empty, the thread's other workers then find
    # it empty (any number of threads up to _MAX_WORKERS is used, without asking for it)
    for _w in prange(min(n_runs, _MAX_WORKERS)):
        while True:
            j = _fetch_add_one(next_run)
            if j >= n_runs:
                break
            r = order[j]
            i0 = off[r]
            n = off[r + 1] - off[r]
            _run_one(par[r], fc_tab[r], mc_tab[r], inp, i0, n, store, hist, th_init[r], th_par[r], th_hist,
                     summ[r])


@njit(cache=True, error_model="numpy")
def run_serial(par, fc_tab, mc_tab, inp, off, store, hist, th_init, th_par, th_hist, summ):
    """Same as :func:`run_batch` without threads (no thread-pool start-up for a single run).

    Parameters
    ----------
    par : ndarray (R, N_PAR)
        packed scalar parameters per run (:mod:`.layout` ``P_*``).
    fc_tab : ndarray (R, 2, 100)
        fuel-converter output grid [kW] and efficiency [-].
    mc_tab : ndarray (R, 3, 101)
        motor output grid [kW], electrical input [kW], efficiency [-].
    inp : ndarray (N_IN, K)
        per-step inputs of all runs, run r in columns ``off[r]:off[r+1]``.
    off : ndarray of int64 (R + 1,)
        column offsets.
    store : bool
        write the per-step history.
    hist : ndarray (N_HIST, K) or (N_HIST, 0)
        per-step history (output).
    th_init, th_par : ndarray (R, N_STATE), (R, n_thermal_params)
        initial thermal state [degC entries] and thermal parameters.
    th_hist : ndarray (N_STATE, K) or (N_STATE, 0)
        thermal state history (output).
    summ : ndarray (R, N_SUMM)
        run summaries (output).
    """
    for r in range(par.shape[0]):
        i0 = off[r]
        n = off[r + 1] - off[r]
        _run_one(par[r], fc_tab[r], mc_tab[r], inp, i0, n, store, hist, th_init[r], th_par[r], th_hist, summ[r])


__all__ = ["run_batch", "run_serial", "PT_BEV", "PT_CONV", "PT_HEV", "PT_PHEV"]
