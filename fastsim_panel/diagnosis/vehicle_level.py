"""Vehicle-level corrections shared by every recording of one vehicle (a mixed model).

Two corrections describe the vehicle, not a trip (design notes, "Diagnosing a mismatch"):

============================  ==========================================  ==============================
finding                       physics                                     signature in r(t)
============================  ==========================================  ==============================
powertrain_efficiency         engine or motor map off by a factor         ~ the modelled source power, at
                              (``fc_eff_scale`` / ``mc_eff_scale``)       every speed, in every trip
base_load                     accessory power the vehicle always draws    constant offset, also at
                              (``aux_power_kw`` [kW])                     standstill, in every trip
============================  ==========================================  ==============================

The model of recording ``i`` at second ``t`` is ``P_i(t; s) + o_i d_i(t)``: the re-simulated source
power with the map scaled by ``s`` (shared by all recordings) plus a per-recording offset ``o_i`` [kW] of
accessory power (``d_i`` the source power of 1 kW of auxiliary load, simulated), and on the road
``+ c_i q_i(t)``, a per-recording road load (``q_i`` the response to the rolling resistance raised by
``RR_PROBE``, ``c_i >= 0``): a winter trip's cold tyres or a wet road add road load to that trip only,
and without its own term the shared scale takes it (and moves the trips without any effect).  ``s`` maximises the profile log-likelihood ``-sum_i (n_i / 2) ln SSE_i(s)`` (each
recording with its own noise level and its nuisance terms fitted); the shared base load is the smallest recording offset on the road, where an HVAC load
of one trip only adds power, and the pooled offset on a dynamometer, where the cell climate leaves no
trip load.  Both are scored on held-out time blocks of every recording (the same folds as the trip
search), as held-out log-likelihood gains summed over the recordings.  One recording cannot tell a
10 % efficiency error from a 10 % extra load of that trip; several can.

All runs of one fit go through one :func:`fastsim_panel.engine.simulate_many` call.

References
----------
Kass, R. E. and Raftery, A. E., "Bayes Factors", J. Am. Stat. Assoc. 90 (1995) 773-795 (evidence scale).
Gonder, J. et al., "FASTSim Validation Report", NREL/TP-5400-81097, 2021 (efficiency-map scaling).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

import numpy as np

from fastsim_panel.compare import first_order_lag, moving_mean
from fastsim_panel.diagnosis.evidence import jackknife_interval
from fastsim_panel.diagnosis.fitting import best_of, interp_trace

VEHICLE_EFFECT_NAMES = ("powertrain_efficiency", "base_load")
#: the physical signature each vehicle-level correction is tested for
VEHICLE_SIGNATURES = {
    "powertrain_efficiency": "power ~ traction power (a scale of the engine or motor map)",
    "base_load": "constant accessory power in every recording of the vehicle",
}
#: the value of "no correction" of each
VEHICLE_NULLS = {"powertrain_efficiency": 1.0, "base_load": 0.0}
#: smallest map-scale change reported [-]
MIN_SCALE_CHANGE = 0.005

#: search grids of the map scale [-] (ends are bounds: a fit stopped there is rejected)
FC_SCALE_GRID = (0.70, 0.78, 0.86, 0.94, 1.0, 1.08, 1.16, 1.24, 1.32, 1.40, 1.48)
MC_SCALE_GRID = (0.82, 0.86, 0.90, 0.94, 0.97, 1.0, 1.03, 1.06, 1.10, 1.14, 1.18)
#: largest base-load correction [kW] either way
MAX_BASE_LOAD_KW = 3.0
#: relative rise of the rolling resistance simulated to get a trip's road-load column [-] (the
#: response is linear in the rolling resistance, so the size of the probe only sets the units)
RR_PROBE = 0.5


@dataclass
class TripData:
    """One recording prepared for the vehicle-level fit (aligned measured channel, folds).

    Built by :meth:`fastsim_panel.diagnosis.prepare.PreparedTrip.trip_data`.

    Parameters
    ----------
    name : str
        Name of the recording (its file stem, or its case folder for a ``recording.csv``).
    cycle : Cycle
        The recording's speed trace (:meth:`Recording.to_cycle`).
    measured_kw : ndarray
        Measured channel after removing the sensor delay [kW]; invalid seconds carry the
        simulated value (no residual).
    valid : ndarray of bool
        Seconds used in fits and scores.
    tau_s : float
        First-order time constant of the measured channel's sensor [s], applied to every
        simulated trace.
    attr : str
        The :class:`~fastsim_panel.engine.SimResult` attribute compared (``"fuel_kw"`` or
        ``"ess_kw"``, :data:`fastsim_panel.compare.CHANNELS`).
    conditions : dict
        Base run conditions of every simulation of this recording (known air density, given
        conditions).
    folds : ndarray of int
        Cross-validation fold of each second (:func:`fastsim_panel.diagnosis.locate.time_blocks`).
    n_eff : float
        Effective number of independent samples of the smoothed residual [-]
        (:func:`fastsim_panel.diagnosis.evidence.effective_n`).
    hvac_possible : bool, optional
        A road recording (a trip HVAC load possible); ``False`` on a dynamometer.
    """

    name: str
    cycle: object
    measured_kw: np.ndarray
    valid: np.ndarray
    tau_s: float
    attr: str
    conditions: dict
    folds: np.ndarray
    n_eff: float
    hvac_possible: bool = True


@dataclass
class VehicleFit:
    """Result of :func:`fit_vehicle_level`.

    Parameters
    ----------
    scale_name : str
        ``fc_eff_scale`` or ``mc_eff_scale``.
    scale : float
        Fitted map scale [-] (1 = no change).
    scale_interval : list of float
        Approximate 95 % interval of ``scale`` from the fold fits (jackknife).
    scale_evidence : float
        Held-out log-likelihood gain of the scale over no scale, offsets fitted in both [-].
    scale_at_edge : bool
        ``scale`` lies on a bound of its search grid (stopped by the bound, no evidence).
    base_load_kw : float
        Shared accessory-power correction [kW].
    base_load_interval : list of float
        Approximate 95 % interval ``[low, high]`` of ``base_load_kw`` from the fold fits [kW].
    base_load_evidence : float
        Held-out log-likelihood gain of the shared offset over none (with the scale) [-].
    offsets_kw : list of float
        Per-recording offset at the fitted scale [kW].
    per_trip : list of dict
        Per recording: ``name``, ``offset_kw`` [kW], ``energy_error_pct_before`` [%],
        ``scale_loglik_gain`` [-], ``base_load_loglik_gain`` [-].
    meas_minus_sim_kws : list of float
        Per recording: sum over its valid seconds of measured - simulated power with the
        original vehicle [kW s].
    """

    scale_name: str
    scale: float
    scale_interval: list
    scale_evidence: float
    scale_at_edge: bool
    base_load_kw: float
    base_load_interval: list
    base_load_evidence: float
    offsets_kw: list
    per_trip: list = field(default_factory=list)
    meas_minus_sim_kws: list = field(default_factory=list)


def vehicle_regressor(effect: str, time_s: np.ndarray, simulated_kw=None) -> tuple[np.ndarray, np.ndarray, str]:
    """The quantity a vehicle-level correction's missing power scales with, per second.

    Parameters
    ----------
    effect : str
        ``"powertrain_efficiency"`` (the simulated source power) or another (time along the trip).
    time_s : ndarray
        Time [s].
    simulated_kw : ndarray, optional
        Simulated source power [kW].

    Returns
    -------
    x : ndarray
        The regressor (unit in ``label``).
    mask : ndarray of bool
        Seconds shown (all).
    label : str
        Axis label with unit.
    """
    t = np.asarray(time_s, float)
    everywhere = np.ones(len(t), bool)
    if effect == "powertrain_efficiency" and simulated_kw is not None:
        return np.asarray(simulated_kw, float), everywhere, "simulated power [kW]"
    return t, everywhere, "time [s]"  # base_load: along the trip


def scale_name_for(vehicle, attr: str) -> str:
    """The map a powertrain-efficiency correction scales: the engine's for a fuel channel, else the motor's.

    Parameters
    ----------
    vehicle : Vehicle
        The vehicle (its ``fc_max_power_kw`` [kW] tells whether it has an engine).
    attr : str
        The compared :class:`~fastsim_panel.engine.SimResult` attribute (``"fuel_kw"``,
        ``"ess_kw"``, ...).

    Returns
    -------
    str
        ``"fc_eff_scale"`` or ``"mc_eff_scale"``.
    """
    return "fc_eff_scale" if attr == "fuel_kw" and vehicle.fc_max_power_kw > 0 else "mc_eff_scale"


@functools.lru_cache(maxsize=8)
def _scaled_vehicles(vehicle, scale_name: str, grid: tuple[float, ...]) -> tuple:
    """The vehicle at every grid scale (the same objects for the same vehicle: the engine's
    packing cache, keyed on them, then packs each once per process, not once per diagnosis)."""
    from fastsim_panel.calibration import apply_parameters

    return tuple(apply_parameters(vehicle, {scale_name: g}) for g in grid)


def _simulate_grid(vehicle, trips: list[TripData], scale_name: str, grid, simulate_many_fn):
    """Source power of every trip at every grid scale, plus 1 kW of auxiliary load and the
    rolling resistance raised by ``RR_PROBE`` at scale 1.

    Returns ``preds[g][i]``, ``aux1[i]`` and ``rr1[i]`` [kW], sensor lag applied (one kernel call).
    """
    vehicles, cycles, conds = [], [], []
    grid_t = tuple(float(g) for g in grid)
    try:
        scaled = _scaled_vehicles(vehicle, scale_name, grid_t)
    except TypeError:  # a vehicle that cannot be hashed (a drop-in object): built every time
        scaled = _scaled_vehicles.__wrapped__(vehicle, scale_name, grid_t)
    for v in scaled:
        for tr in trips:
            vehicles.append(v)
            cycles.append(tr.cycle)
            conds.append(dict(tr.conditions))
    for tr in trips:
        vehicles.append(vehicle)
        cycles.append(tr.cycle)
        c = dict(tr.conditions)
        c["aux_kw"] = np.asarray(c.get("aux_kw", 0.0), float) + 1.0
        if np.ndim(c["aux_kw"]) == 0:
            c["aux_kw"] = float(c["aux_kw"])
        conds.append(c)
    for tr in trips:  # the road-load probe: rolling resistance x (1 + RR_PROBE)
        vehicles.append(vehicle)
        cycles.append(tr.cycle)
        c = dict(tr.conditions)
        c["rolling_resistance_factor"] = float(c.get("rolling_resistance_factor", 1.0)) * (1.0 + RR_PROBE)
        conds.append(c)
    res = simulate_many_fn(vehicles, cycles, conditions=conds, pairwise=True)
    traces = [first_order_lag(np.asarray(getattr(r, trips[k % len(trips)].attr), float),
                              trips[k % len(trips)].tau_s) for k, r in enumerate(res)]
    nt = len(trips)
    preds = [traces[g * nt:(g + 1) * nt] for g in range(len(grid))]
    aux1 = traces[len(grid) * nt:(len(grid) + 1) * nt]
    rr1 = traces[(len(grid) + 1) * nt:]
    return preds, aux1, rr1


def _offset(resid: np.ndarray, d: np.ndarray, mask: np.ndarray) -> float:
    den = float(np.dot(d[mask], d[mask]))
    return float(np.dot(resid[mask], d[mask]) / den) if den > 0 else 0.0


def _nuisance(resid: np.ndarray, d: np.ndarray, q: np.ndarray | None, mask: np.ndarray,
              offset: float | None = None) -> tuple[float, float]:
    """Per-recording offset [kW] (fitted, or given) and road-load coefficient [-] by least squares.

    ``d`` is the channel's response to 1 kW of auxiliary load, ``q`` its response to the rolling
    resistance raised by ``RR_PROBE`` (``None``: no road-load term).  The road-load coefficient
    is held non-negative (the least-squares optimum on its bound when the free one is negative):
    it models what a trip adds to the road load of the vehicle as calibrated (cold or winter
    tyres, a wet road); a road load below it on every recording is the vehicle's, not a trip's.
    """
    if q is None:
        return (_offset(resid, d, mask) if offset is None else offset), 0.0
    if offset is not None:
        return offset, max(_offset(resid - offset * d, q, mask), 0.0)
    if int(np.sum(mask)) < 2:
        return 0.0, 0.0
    coef, *_ = np.linalg.lstsq(np.column_stack([d[mask], q[mask]]), resid[mask], rcond=None)
    if coef[1] >= 0:
        return float(coef[0]), float(coef[1])
    return _offset(resid, d, mask), 0.0


def fit_vehicle_level(vehicle, trips: list[TripData], simulate_many_fn, window_s: int = 15,
                      n_folds: int = 5) -> VehicleFit:
    """Fit the shared map scale and base load across ``trips`` (see the module notes).

    Parameters
    ----------
    vehicle : Vehicle
    trips : list of TripData
        The prepared recordings (all of one vehicle).
    simulate_many_fn : callable
        :func:`fastsim_panel.engine.simulate_many` (or a drop-in).
    window_s : int
        Moving-mean length of the residual in fits and scores [s] (the trip search's).
    n_folds : int
        Cross-validation folds [-] (``TripData.folds`` holds each second's fold).

    Returns
    -------
    VehicleFit
    """
    scale_name = scale_name_for(vehicle, trips[0].attr)
    grid = np.asarray(FC_SCALE_GRID if scale_name == "fc_eff_scale" else MC_SCALE_GRID, float)
    preds, aux1, rr1 = _simulate_grid(vehicle, trips, scale_name, grid, simulate_many_fn)
    g1 = int(np.argmin(np.abs(grid - 1.0)))
    lp = [moving_mean(np.asarray(tr.measured_kw, float), window_s) for tr in trips]
    stacks = [np.array([moving_mean(preds[g][i], window_s) for g in range(len(grid))]) for i in range(len(trips))]
    dvec = [moving_mean(aux1[i] - preds[g1][i], window_s) for i in range(len(trips))]
    # on the road each recording has its own road load (tyre temperature, winter tyres, wet roads,
    # wind): a per-recording rolling-resistance term keeps it out of the shared map scale, which
    # is then told by what no recording's road load explains (accelerations, regeneration); a
    # dynamometer applies the same set road-load coefficients to every test
    road = any(tr.hvac_possible for tr in trips)
    qvec = [moving_mean(rr1[i] - preds[g1][i], window_s) if road else None for i in range(len(trips))]
    n_eff = np.array([tr.n_eff for tr in trips], float)

    def sse_at(i: int, s: float, mask: np.ndarray, offset: float | None = None, test=None):
        """SSE of trip i at scale s, offset (and road load) fitted on ``mask`` (or offset given), on ``test``."""
        p = interp_trace(grid, stacks[i], s)
        r = lp[i] - p
        o, c = _nuisance(r, dvec[i], qvec[i], mask, offset)
        sc = mask if test is None else test
        e = r[sc] - o * dvec[i][sc] - (c * qvec[i][sc] if qvec[i] is not None else 0.0)
        return float(np.sum(e ** 2)), o

    def sse_grid(i: int, mask: np.ndarray) -> np.ndarray:
        """``sse_at(i, s, mask)[0]`` at every grid scale ``s`` at once [kW^2 s] (the same fits)."""
        r = lp[i][None, :] - stacks[i]  # at a grid scale the interpolation is that scale's trace
        rm, dm = r[:, mask], dvec[i][mask]
        q = qvec[i]
        dd = float(np.dot(dm, dm))
        h_d = rm @ dm
        o_only = h_d / dd if dd > 0 else np.zeros(len(grid))
        if q is None:
            return np.sum((rm - o_only[:, None] * dm) ** 2, axis=1)
        if int(np.sum(mask)) < 2:
            return np.sum(rm ** 2, axis=1)
        qm = q[mask]
        gram = np.array([[dd, float(np.dot(dm, qm))], [float(np.dot(dm, qm)), float(np.dot(qm, qm))]])
        if not np.linalg.cond(gram) < 1e8:  # nearly collinear columns: lstsq's minimum-norm answer
            return np.array([sse_at(i, float(s), mask)[0] for s in grid])
        coef = np.linalg.solve(gram, np.stack([h_d, rm @ qm]))  # (2, n_grid): offset, road load
        neg = coef[1] < 0  # the road-load coefficient on its bound: the offset alone
        o = np.where(neg, o_only, coef[0])
        c = np.where(neg, 0.0, coef[1])
        return np.sum((rm - o[:, None] * dm - c[:, None] * qm) ** 2, axis=1)

    def best_scale(masks) -> float:
        obj = sum(0.5 * n_eff[i] * np.log(np.maximum(sse_grid(i, masks[i]), 1e-12)) for i in range(len(trips)))
        return best_of(grid, np.asarray(obj, float))

    full = [tr.valid for tr in trips]
    s_hat = best_scale(full)
    offsets = [sse_at(i, s_hat, full[i])[1] for i in range(len(trips))]
    on_dyno = not any(tr.hvac_possible for tr in trips)

    def shared_offset(offs, masks) -> float:
        if on_dyno:
            w = np.array([float(np.sum(m)) for m in masks])
            return float(np.dot(w, offs) / w.sum()) if w.sum() > 0 else 0.0
        return float(min(offs))

    b_hat = float(np.clip(shared_offset(offsets, full), -MAX_BASE_LOAD_KW, MAX_BASE_LOAD_KW))
    g_scale, g_base, s_folds, b_folds = _heldout_gains(trips, n_folds, s_hat, n_eff, sse_at, best_scale,
                                                       shared_offset)
    step = grid[1] - grid[0], grid[-1] - grid[-2]
    at_edge = bool(abs(s_hat - grid[0]) <= 0.05 * step[0] or abs(s_hat - grid[-1]) <= 0.05 * step[1])
    diff = [float(np.sum(tr.measured_kw[tr.valid] - preds[g1][i][tr.valid])) for i, tr in enumerate(trips)]
    per_trip = [{"name": tr.name, "offset_kw": round(offsets[i], 3),
                 "energy_error_pct_before": round(100.0 * diff[i] / float(np.sum(tr.measured_kw[tr.valid])), 3),
                 "scale_loglik_gain": round(float(g_scale[i]), 2),
                 "base_load_loglik_gain": round(float(g_base[i]), 2)} for i, tr in enumerate(trips)]
    return VehicleFit(scale_name, round(s_hat, 4), jackknife_interval(s_hat, s_folds), round(float(g_scale.sum()), 2),
                      at_edge, round(b_hat, 3), jackknife_interval(b_hat, b_folds), round(float(g_base.sum()), 2),
                      [round(o, 3) for o in offsets], per_trip, diff)


def _heldout_gains(trips, n_folds: int, s_hat: float, n_eff: np.ndarray, sse_at, best_scale, shared_offset):
    """Held-out log-likelihood gains per recording of the scale and of the base load, and their fold fits.

    The scale against none (offsets fitted on the training seconds in both models), the base load
    against none (at the fitted scale); ``sse_at``, ``best_scale`` and ``shared_offset`` are the
    fit's (:func:`fit_vehicle_level`).

    Returns
    -------
    tuple
        ``(scale gains [-], base-load gains [-], fold scales [-], fold base loads [kW])``.
    """
    ho_null = np.zeros(len(trips))
    ho_scale = np.zeros(len(trips))
    ho_zero = np.zeros(len(trips))
    ho_base = np.zeros(len(trips))
    s_folds, b_folds = [], []
    for k in range(n_folds):
        train = [tr.valid & (tr.folds != k) for tr in trips]
        test = [tr.valid & (tr.folds == k) for tr in trips]
        s_k = best_scale(train)
        s_folds.append(s_k)
        offs_k = []
        for i in range(len(trips)):
            ho_null[i] += sse_at(i, 1.0, train[i], test=test[i])[0]
            e, o = sse_at(i, s_k, train[i], test=test[i])
            ho_scale[i] += e
            offs_k.append(o)
        b_k = float(np.clip(shared_offset(offs_k, train), -MAX_BASE_LOAD_KW, MAX_BASE_LOAD_KW))
        b_folds.append(b_k)
        for i in range(len(trips)):
            ho_zero[i] += sse_at(i, s_hat, train[i], offset=0.0, test=test[i])[0]
            ho_base[i] += sse_at(i, s_hat, train[i], offset=b_k, test=test[i])[0]

    def gain(cur, new):
        return 0.5 * n_eff * np.log(np.maximum(cur, 1e-12) / np.maximum(new, 1e-12))

    return gain(ho_null, ho_scale), gain(ho_zero, ho_base), s_folds, b_folds


#: what a vehicle-level correction cannot be told from on one recording
ONE_RECORDING_NOTE = ("one recording cannot tell a vehicle-level correction from trip-level physics "
                      "(an efficiency error from a trip load): diagnose several recordings of this vehicle together")


def corrected_vehicle(vehicle, vfit, found: set[str], name: str | None = None):
    """The vehicle with the found vehicle-level corrections applied (``vehicle.replace``).

    Parameters
    ----------
    vehicle : Vehicle
        The vehicle as given.
    vfit : VehicleFit
        The shared fit (:func:`vehicle_level.fit_vehicle_level`): map scale [-], base load [kW].
    found : set of str
        The vehicle-level findings to apply (``"powertrain_efficiency"``, ``"base_load"``).
    name : str, optional
        Name of the corrected vehicle (default ``"<name> (calibrated)"``).

    Returns
    -------
    Vehicle
        The map scaled and / or ``aux_power_kw`` [kW] raised by the base load.
    """
    from fastsim_panel.calibration import apply_parameters

    out = vehicle
    if "powertrain_efficiency" in found:
        out = apply_parameters(vehicle, {vfit.scale_name: vfit.scale})
    if "base_load" in found:
        out = out.replace(aux_power_kw=float(vehicle.aux_power_kw) + float(vfit.base_load_kw))
    return out.replace(name=name or f"{vehicle.name} (calibrated)")


def vehicle_findings(vehicle, vfit: VehicleFit, min_evidence: float, possible_evidence: float,
                     n_rec: int) -> tuple[list, list]:
    """Vehicle-level findings (and possible ones) from a :class:`VehicleFit`.

    Parameters
    ----------
    vehicle : Vehicle
        The vehicle as given.
    vfit : VehicleFit
        The shared fit.
    min_evidence, possible_evidence : float
        Held-out log-likelihood gains summed over the recordings for a correction to be found
        (with several recordings) or listed as possible [-].
    n_rec : int
        Number of recordings [-].

    Returns
    -------
    found : list of tuple
        ``(effect, parameters, interval, evidence, explanation)`` of each correction found.
    possible : list of dict
        The corrections with some support, too weak to be found.
    """
    found, possible = [], []
    scale_ok = not vfit.scale_at_edge
    new_aux = float(vehicle.aux_power_kw) + vfit.base_load_kw
    base_ok = new_aux >= 0.0 and abs(vfit.base_load_kw) < MAX_BASE_LOAD_KW
    items = (
        ("powertrain_efficiency", {vfit.scale_name: vfit.scale}, {vfit.scale_name: vfit.scale_interval},
         vfit.scale_evidence, scale_ok and abs(vfit.scale - 1.0) >= MIN_SCALE_CHANGE,
         f"the {'engine' if vfit.scale_name == 'fc_eff_scale' else 'motor'} efficiency map x{vfit.scale:.3f} "
         f"fits all {n_rec} recording(s): residual proportional to the modelled source power"),
        ("base_load", {"base_load_kw": vfit.base_load_kw, "aux_power_kw": round(new_aux, 3)},
         {"base_load_kw": vfit.base_load_interval}, vfit.base_load_evidence, base_ok,
         f"accessory power {vfit.base_load_kw:+.2f} kW in every recording (aux_power_kw "
         f"{vehicle.aux_power_kw:.2f} -> {new_aux:.2f} kW)"),
    )
    for eff, params, interval, ev, ok, text in items:
        lo, hi = next(iter(interval.values()))
        consistent = not (lo <= VEHICLE_NULLS[eff] <= hi)
        evidence = {"signature": VEHICLE_SIGNATURES[eff], "heldout_loglik_gain": ev, "recordings": n_rec,
                    "interval_excludes_null": consistent}
        # several recordings: strong held-out evidence summed over them, as a trip-level finding needs
        # (a fold interval excluding "no correction" with weaker evidence is only possible: such a
        # map scale can take part of the trips' own loads from their diagnoses)
        # nothing is found whose interval includes "no correction": it is possible, with the reason
        if ok and n_rec > 1 and ev >= min_evidence and consistent:
            found.append((eff, params, interval, evidence, text))
        elif ok and ev >= possible_evidence:
            note = ONE_RECORDING_NOTE if n_rec == 1 else (
                "some held-out support across the recordings, too weak to count as found" if ev < min_evidence
                else f"{eff}: its 95 % interval ({lo:g} to {hi:g}) includes {VEHICLE_NULLS[eff]:g}, the value of "
                     "no correction: possible, not found")
            possible.append({"effect": eff, "level": "vehicle", "parameters": params, "interval": interval,
                             "evidence": evidence, "note": note})
    return found, possible

