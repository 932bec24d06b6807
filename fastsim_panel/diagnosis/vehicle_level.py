"""Vehicle-level corrections shared by every recording of one vehicle (a mixed model).

Five corrections describe the vehicle, not a trip (design notes, "Diagnosing a mismatch"); a model
built from a spec sheet is typically off in several of them at once:

============================  ==========================================  ==============================
finding                       physics                                     signature in r(t)
============================  ==========================================  ==============================
powertrain_efficiency         engine or motor map off by a factor         ~ the modelled source power, at
                              (``fc_eff_scale`` / ``mc_eff_scale``)       every speed, in every trip
base_load                     accessory power the vehicle always draws    constant offset, also at
                              (``aux_power_kw`` [kW])                     standstill, in every trip
road_load                     rolling resistance (``wheel_rr_coef``)      ~ speed x weight
vehicle_mass                  the mass it drives with (``mass_override``  ~ inertia and weight: both
                              ``_kg`` [kg]: occupants, rotating inertia)  ways when braking
aero_drag                     drag coefficient (``drag_coef``)            ~ speed cubed
============================  ==========================================  ==============================

The model of recording ``i`` at second ``t`` is ``P_i(t; s) + sum_j (theta_j + e_ij) x_ij(t)``: the
re-simulated source power with the map scaled by ``s``, plus linear terms ``x_ij``, each the
simulated response of the recording to a small change of one vehicle quantity (1 kW of accessory
power; rolling resistance, test mass and drag raised by ``RR_PROBE``, ``MASS_PROBE``,
``DRAG_PROBE``), simulated again at the fitted scale when it is far from 1 (a less efficient motor
draws more for the same road load).  ``s`` and ``theta`` are shared by all recordings; on the road
each recording has its own accessory excess ``e_i >= 0`` (an HVAC load only adds power), so the
shared base load is the floor of the recordings' accessory power, fitted jointly with the scale
and the road load (not the smallest offset of separate per-trip fits, which an efficiency error
left in the model moves).  Where the recordings stop with the motor off, the base load is measured
there instead: the floor of their standstill draws (:func:`standstill_draws`), which no map, mass
or drag error moves.  The fit maximises the profile log-likelihood ``-sum_i (n_i / 2) ln
SSE_i`` (each recording with its own noise level), by block coordinate descent on sufficient
statistics of each recording.  Every correction is scored on held-out time blocks of every
recording (the same folds as the trip search): the fit with it against the fit without it,
summed over the recordings; the base load, a floor the trip excesses could take, against every
recording without it.

The corrections are selected in two stages (:func:`fit_vehicle_level`): the powertrain's (map
scale, base load) first, then the road load's on top with the map scale held, since a heavier car
and a less efficient motor both draw more when accelerating.  One is kept when its held-out
evidence is strong, its interval excludes "no correction" and it moves the energy of the
recordings by more than the engine's own accuracy (``MODEL_ACCURACY_REL``); a fit at the end of
its search range is reported "at bound".  A dynamometer sets the road load and inertia of the
test, so there only the powertrain's are fitted.  One recording cannot tell a 10 % efficiency
error from a 10 % extra load of that trip; several can.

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
from fastsim_panel.diagnosis.evidence import (
    MIN_STANDSTILL_S,
    jackknife_interval,
    standstill_margin_s,
)
from fastsim_panel.diagnosis.fitting import (
    best_of,
    bounded_quadratic_min,
    interp_trace,
    running_max,
)
from fastsim_panel.diagnosis.settings import STANDSTILL_MPS

VEHICLE_EFFECT_NAMES = ("powertrain_efficiency", "base_load", "road_load", "vehicle_mass", "aero_drag")
#: the physical signature each vehicle-level correction is tested for
VEHICLE_SIGNATURES = {
    "powertrain_efficiency": "power ~ traction power (a scale of the engine or motor map)",
    "base_load": "constant accessory power in every recording of the vehicle",
    "road_load": "power ~ speed x weight in every recording (rolling resistance, drivetrain drag)",
    "vehicle_mass": "power ~ inertia and weight in every recording (the mass the vehicle drives with)",
    "aero_drag": "power ~ speed cubed in every recording (drag coefficient x frontal area)",
}
#: the value of "no correction" of each
VEHICLE_NULLS = {"powertrain_efficiency": 1.0, "base_load": 0.0, "road_load": 1.0, "vehicle_mass": None,
                 "aero_drag": 1.0}
#: smallest map-scale change reported [-]
MIN_SCALE_CHANGE = 0.005

#: search grids of the map scale [-]: +-50 % for an engine; a motor map scaled up saturates at an
#: efficiency of 0.995 (:func:`fastsim_panel.calibration.apply_parameters`), so its grid stops at +12 %.
#: A fit at an end is reported "at bound" (the error may be larger), never dropped.
FC_SCALE_GRID = (0.50, 0.58, 0.66, 0.74, 0.82, 0.88, 0.94, 1.0, 1.06, 1.12, 1.2, 1.3, 1.4, 1.5)
MC_SCALE_GRID = (0.50, 0.58, 0.66, 0.72, 0.78, 0.84, 0.90, 0.95, 1.0, 1.04, 1.08, 1.12)
#: largest base-load correction [kW] either way (a lower bound keeps ``aux_power_kw`` >= 0)
MAX_BASE_LOAD_KW = 3.0
#: relative rise of the rolling resistance simulated to get a trip's road-load column [-] (the
#: response is linear in the rolling resistance, so the size of the probe only sets the units)
RR_PROBE = 0.5
#: relative rise of the test mass simulated to get a trip's mass column [-] (linear, as above)
MASS_PROBE = 0.1
#: the shared linear terms, in the order of the columns
LINEAR_TERMS = ("base_load", "road_load", "vehicle_mass", "aero_drag")
#: the linear terms of the powertrain itself (the others are road load, set by a dynamometer)
POWERTRAIN_TERMS = ("base_load",)
#: source steps of a coarse log either side of a standstill second that must be stopped too for
#: the second to measure the base load: the interpolation between rows smears the power of the
#: last row before a stop (regeneration, a negative draw) over the step that follows it
COARSE_STANDSTILL_STEPS = 2
#: relative rise of the drag coefficient simulated to get a trip's drag column [-] (linear, as above)
DRAG_PROBE = 0.2
#: simulations a trip's columns take (:func:`_probe_runs`): the base run and one per linear term
PROBES_PER_TRIP = 1 + 4
#: the engine's energy accuracy on a calibrated car [-] (FASTSim Validation Report: 5.6 % on-road
#: RMSE, rounded): a vehicle-level correction moving the energy less is not named, and a map scale's
#: interval is at least this wide either way
MODEL_ACCURACY_REL = 0.05
#: map-scale change beyond which the linear columns are simulated again at the fitted scale [-]
PROBE_RESCALE = 0.03
#: largest change of the simulated power at standstill between the ends of the map-scale grid for a
#: second to measure the base load directly [kW] (an electric motor is off when stopped; an idling
#: engine's fuel follows its map, so there the standstill draw is no separate measurement)
STANDSTILL_SCALE_FREE_KW = 0.01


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
    in_fit : bool, optional
        The recording's seconds enter the shared fit (``False``: a trip effect the fit has no
        term for, a road grade, dominates it; its own figures are still reported).
    coarse : bool, optional
        A coarse log brought to 1 s by interpolation: its per-second accelerations are the
        interpolation's, so it carries no evidence of the mass the vehicle drives with (its
        ``vehicle_mass`` column is left out; with only such recordings the term is not fitted).
    source_step_s : float, optional
        Time step of the source log [s] (:func:`.prepare.source_step_s`; 1 for a 1 s recording).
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
    in_fit: bool = True
    coarse: bool = False
    source_step_s: float = 1.0

    @property
    def fit_valid(self) -> np.ndarray:
        """The seconds the shared fit uses [bool]: ``valid``, or none when not ``in_fit``."""
        return self.valid if self.in_fit else np.zeros_like(self.valid)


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
        ``scale`` lies on a bound of its search grid (reported "at bound": the error may be larger).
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
    terms : dict
        Per shared linear term (``LINEAR_TERMS``): ``value`` (base load [kW], rolling-resistance
        factor [-], test mass [kg]), ``interval`` (95 %, jackknife) and ``evidence`` (held-out
        log-likelihood gain of the term over the fit without it [-]).
    total_evidence : float
        Held-out log-likelihood gain of the whole vehicle-level correction over none [-].
    scale_bounds : tuple of float
        Ends of the map-scale search grid [-].
    scale_kept : bool
        The map scale is in the final model (:func:`fit_vehicle_level` with ``min_evidence``).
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
    terms: dict = field(default_factory=dict)
    total_evidence: float = 0.0
    scale_bounds: tuple = (0.0, float("inf"))
    scale_kept: bool = True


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


def _probe_runs(vehicle, trips: list[TripData]) -> tuple[list, list, list]:
    """Runs of the linear columns of every trip with ``vehicle``: base, +1 kW of auxiliary load,
    the rolling resistance raised by ``RR_PROBE``, the test mass by ``MASS_PROBE`` and the drag
    coefficient by ``DRAG_PROBE`` (``PROBES_PER_TRIP`` runs a trip)."""
    from fastsim_panel.vehicle import vehicle_mass_kg

    probe_kg = MASS_PROBE * vehicle_mass_kg(vehicle)
    drag = vehicle.replace(drag_coef=float(vehicle.drag_coef) * (1.0 + DRAG_PROBE))
    vehicles, cycles, conds = [], [], []
    for tr in trips:
        base = dict(tr.conditions)
        aux = dict(base)
        aux["aux_kw"] = np.asarray(base.get("aux_kw", 0.0), float) + 1.0
        if np.ndim(aux["aux_kw"]) == 0:
            aux["aux_kw"] = float(aux["aux_kw"])
        rr = dict(base, rolling_resistance_factor=float(base.get("rolling_resistance_factor", 1.0)) * (1.0 + RR_PROBE))
        mass = dict(base, added_mass_kg=float(base.get("added_mass_kg", 0.0)) + probe_kg)
        for v, c in ((vehicle, base), (vehicle, aux), (vehicle, rr), (vehicle, mass), (drag, base)):
            vehicles.append(v)
            cycles.append(tr.cycle)
            conds.append(c)
    return vehicles, cycles, conds


def _simulate_grid(vehicle, trips: list[TripData], scale_name: str, grid, simulate_many_fn, probe_scale=1.0):
    """Source power of every trip at every grid scale and the trip's linear columns (:func:`_probe_runs`)
    with the vehicle at map scale ``probe_scale``, sensor lag applied (one kernel call).

    Returns ``preds[g][i]`` [kW] and ``cols[i]`` (seconds x ``LINEAR_TERMS``, [kW] per unit of each term).
    """
    vehicles, cycles, conds = [], [], []
    grid_t = tuple(float(g) for g in grid)
    if grid_t:
        try:
            scaled = _scaled_vehicles(vehicle, scale_name, grid_t)
        except TypeError:  # a vehicle that cannot be hashed (a drop-in object): built every time
            scaled = _scaled_vehicles.__wrapped__(vehicle, scale_name, grid_t)
        for v in scaled:
            for tr in trips:
                vehicles.append(v)
                cycles.append(tr.cycle)
                conds.append(dict(tr.conditions))
    from fastsim_panel.calibration import apply_parameters

    at = {scale_name: float(probe_scale)} if probe_scale != 1.0 else {}
    pv, pc, pk = _probe_runs(apply_parameters(vehicle, at) if at else vehicle, trips)
    res = simulate_many_fn(vehicles + pv, cycles + pc, conditions=conds + pk, pairwise=True)
    nt, ng = len(trips), len(grid_t)
    npr = PROBES_PER_TRIP
    trip_of = [k % nt for k in range(ng * nt)] + [k // npr for k in range(npr * nt)]
    traces = [first_order_lag(np.asarray(getattr(r, trips[trip_of[k]].attr), float), trips[trip_of[k]].tau_s)
              for k, r in enumerate(res)]
    preds = [traces[g * nt:(g + 1) * nt] for g in range(ng)]
    probes = traces[ng * nt:]
    cols = [np.column_stack([probes[npr * i + j] - probes[npr * i] for j in range(1, npr)]) for i in range(nt)]
    return preds, cols


@dataclass
class _Stats:
    """Sufficient statistics of one recording's residual on one set of seconds (see :func:`_stats`)."""

    rr: np.ndarray     # (n_grid,) squared residual at each grid scale [kW^2 s]
    cross: np.ndarray  # (n_grid - 1,) residual of neighbouring grid scales multiplied [kW^2 s]
    h: np.ndarray      # (n_grid, n_terms) columns times residual
    gram: np.ndarray   # (n_terms, n_terms) columns times columns

    def at(self, grid: np.ndarray, s: float) -> tuple[float, np.ndarray]:
        """``(rr, h)`` at scale ``s``, the residual interpolated linearly between grid scales."""
        if len(grid) == 1:
            return float(self.rr[0]), self.h[0]
        j = min(max(int(np.searchsorted(grid, s)) - 1, 0), len(grid) - 2)
        w = (s - grid[j]) / (grid[j + 1] - grid[j])
        rr = (1 - w) ** 2 * self.rr[j] + 2 * w * (1 - w) * self.cross[j] + w ** 2 * self.rr[j + 1]
        return float(rr), (1 - w) * self.h[j] + w * self.h[j + 1]


def _stats(resid: np.ndarray, cols: np.ndarray, mask: np.ndarray) -> _Stats:
    """:class:`_Stats` of ``resid`` (n_grid x seconds) and ``cols`` (seconds x terms) on ``mask``."""
    r, x = resid[:, mask], cols[mask]
    return _Stats(np.einsum("ij,ij->i", r, r), np.einsum("ij,ij->i", r[:-1], r[1:]), r @ x, x.T @ x)


def _excess(gram: np.ndarray, g: np.ndarray, n_free: int) -> np.ndarray:
    """Non-negative trip excess ``e`` on the first ``n_free`` columns minimising
    ``e' G e - 2 e' g`` (every active set tried: the optimum of a convex problem is one of them)."""
    best, best_val = np.zeros(len(g)), 0.0
    if n_free == 1:  # one column: the least-squares excess, or none
        if gram[0, 0] > 0:
            best[0] = max(float(g[0]) / float(gram[0, 0]), 0.0)
        return best
    for k in range(1, 2 ** n_free):
        idx = [j for j in range(n_free) if k >> j & 1]
        sub = gram[np.ix_(idx, idx)]
        if abs(np.linalg.det(sub)) < 1e-12 * max(float(np.trace(sub)) ** len(idx), 1e-300):
            continue
        e_s = np.linalg.solve(sub, g[idx])
        if np.any(e_s < 0):
            continue
        e = np.zeros(len(g))
        e[idx] = e_s
        val = float(e @ gram @ e - 2 * e @ g)
        if val < best_val:
            best, best_val = e, val
    return best


def _solve(stats: list[_Stats], grid: np.ndarray, s: float, active: tuple[bool, ...], n_eff: np.ndarray,
           n_excess: int, lower: np.ndarray, upper: np.ndarray, iters: int = 30):
    """Shared linear terms and per-recording excesses at scale ``s`` (maximum profile likelihood).

    Recording ``i``'s coefficients are ``theta + e_i`` with ``e_i >= 0`` on the first ``n_excess``
    terms (what one trip adds: an HVAC load, cold tyres) and ``theta`` shared, held within
    ``[lower, upper]``.  Block coordinate descent: each recording's excess given ``theta``, then
    ``theta`` by least squares weighted by each recording's ``n_eff / SSE`` (the gradient of
    ``sum_i (n_i / 2) ln SSE_i``).

    Returns
    -------
    tuple
        ``(theta, excess per recording, SSE per recording [kW^2 s])``.
    """
    nt = len(stats)
    rh = [st.at(grid, s) for st in stats]
    theta = np.zeros(len(active))
    exc = np.zeros((nt, len(active)))
    act = np.flatnonzero(active)

    def sse(i, beta):
        return max(rh[i][0] - 2 * float(beta @ rh[i][1]) + float(beta @ stats[i].gram @ beta), 1e-12)

    for _ in range(iters):
        if n_excess:
            for i in range(nt):
                gvec = rh[i][1] - stats[i].gram @ theta
                exc[i] = _excess(stats[i].gram, gvec, n_excess)
        if not len(act):
            break
        w = n_eff / np.array([sse(i, theta + exc[i]) for i in range(nt)])
        lhs = sum(w[i] * stats[i].gram[np.ix_(act, act)] for i in range(nt))
        rhs = sum(w[i] * (rh[i][1] - stats[i].gram @ exc[i])[act] for i in range(nt))
        try:
            new = bounded_quadratic_min(lhs, rhs, lower[act], upper[act])
        except np.linalg.LinAlgError:
            break
        moved = float(np.max(np.abs(new - theta[act])))
        theta[act] = new
        _lift_floor(theta, exc, n_excess, upper, np.array([np.trace(st.gram) > 0 for st in stats]))
        if moved < 1e-7 and not n_excess:
            break
    return theta, exc, np.array([sse(i, theta + exc[i]) for i in range(nt)])


def _lift_floor(theta: np.ndarray, exc: np.ndarray, n_excess: int, upper: np.ndarray,
                live: np.ndarray | None = None) -> None:
    """Move what every recording's excess shares into the shared term (in place; the fit is unchanged).

    A shared term below every recording's own is not identified by the fit: the vehicle's is the
    floor of the recordings', the smallest (a trip load only adds power).  Only the recordings
    with seconds in the fit (``live``, default all) have an excess to share."""
    live = np.ones(len(exc), bool) if live is None else np.asarray(live, bool)
    if not live.any():
        return
    for j in range(n_excess):
        m = min(float(np.min(exc[live, j])), max(float(upper[j] - theta[j]), 0.0))
        if m > 0:
            theta[j] += m
            exc[live, j] -= m


@dataclass
class _Standstill:
    """The standstill seconds of each recording that measure the base load directly (see
    :func:`standstill_draws`), and the residual and base-load column there."""

    masks: list   # per recording: bool per second
    resid: list   # per recording: measured - simulated power [kW]
    column: list  # per recording: simulated response to 1 kW of accessory power [kW]

    def floor(self, keep: list) -> float | None:
        """The smallest standstill draw of the recordings on the seconds ``keep`` [kW] (``None``: no
        recording has ``MIN_STANDSTILL_S`` of them)."""
        draws = []
        for m, r, x, k in zip(self.masks, self.resid, self.column, keep, strict=True):
            use = m & k
            den = float(np.sum(x[use]))
            if int(np.sum(use)) >= MIN_STANDSTILL_S and den > 0:
                draws.append(float(np.sum(r[use])) / den)
        return min(draws) if draws else None


def _standstill_margin_s(trip: TripData) -> int:
    """Stopped seconds required either side of a standstill second of ``trip`` [s]: the sensor's
    margin (:func:`.evidence.standstill_margin_s`), on a coarse log at least ``COARSE_STANDSTILL_STEPS``
    source steps."""
    margin = standstill_margin_s(trip.tau_s)
    if trip.coarse:
        margin = max(margin, int(np.ceil(COARSE_STANDSTILL_STEPS * float(trip.source_step_s) - 1e-9)))
    return margin


def standstill_draws(trips: list[TripData], preds: list, cols: list) -> _Standstill | None:
    """Each recording's residual on its standstill seconds, where the base load is measured directly.

    A vehicle stopped with its motor off draws its accessory power and nothing else: there the
    residual is the error of the base load (plus what a trip adds, an HVAC load), whatever the
    errors of the map, the mass or the road load.  The seconds used are stopped with the margin of
    :func:`.evidence.standstill_margin_s` either side (the sensor's smear of the driving around a
    stop; on a coarse log ``COARSE_STANDSTILL_STEPS`` source steps, the interpolation's) and have a simulated power that the map scale does not change (``STANDSTILL_SCALE_FREE_KW``
    between the grid's ends: not an idling engine, whose fuel follows its map).

    Parameters
    ----------
    trips : list of TripData
    preds : list
        ``preds[g][i]``: simulated power of recording ``i`` at grid scale ``g`` [kW].
    cols : list
        Per recording, the linear columns (seconds x ``LINEAR_TERMS``) [kW per unit].

    Returns
    -------
    _Standstill or None
        ``None`` when no recording has ``MIN_STANDSTILL_S`` such seconds.
    """
    masks, resid, column = [], [], []
    for i, tr in enumerate(trips):
        width = 2 * _standstill_margin_s(tr) + 1
        speed = np.asarray(tr.cycle.speed_mps, float)
        m = np.asarray(tr.valid, bool) & (running_max(speed, width) < STANDSTILL_MPS)
        m &= np.abs(np.asarray(preds[0][i]) - np.asarray(preds[-1][i])) <= STANDSTILL_SCALE_FREE_KW
        masks.append(m)
        # on these seconds every grid scale simulates the same power: the first stands for all
        resid.append(np.asarray(tr.measured_kw, float) - np.asarray(preds[0][i], float))
        column.append(np.asarray(cols[i][:, 0], float))
    out = _Standstill(masks, resid, column)
    return out if out.floor([tr.valid for tr in trips]) is not None else None


class _Model:
    """The profile likelihood of the shared fit on one set of seconds of every recording."""

    def __init__(self, stats, grid, n_eff, n_excess, lower, upper):
        self.stats, self.grid, self.n_eff = stats, grid, n_eff
        self.n_excess, self.lower, self.upper = n_excess, lower, upper
        self.base_at_standstill = False  # the base load is held at the standstill draw

    def at(self, s: float, active: tuple[bool, ...]):
        return _solve(self.stats, self.grid, s, active, self.n_eff, self.n_excess, self.lower, self.upper)

    def objective(self, sse: np.ndarray) -> float:
        return float(np.sum(0.5 * self.n_eff * np.log(sse)))

    def best_scale(self, active: tuple[bool, ...]) -> float:
        obj = np.array([self.objective(self.at(float(g), active)[2]) for g in self.grid])
        return best_of(self.grid, obj)


def _fit_once(trips, grid, preds, cols, vehicle, window_s: int, n_folds: int, use_scale: bool = True,
              active: tuple[bool, ...] | None = None, fixed_scale: float = 1.0,
              standstill: _Standstill | None = None):
    """One shared fit with the given columns and terms (the map scale fitted, or held at ``fixed_scale``).

    Returns ``(scale, theta, excess, fold scales, fold thetas, held-out gains per term and recording)``;
    the gain of a term is the fit with it against the fit without it, ``"none"`` the fit against
    no vehicle-level correction at all.  With ``standstill`` (:func:`standstill_draws`), the base
    load is not fitted on the driving: it is the floor of the recordings' standstill draws on the
    seconds fitted (on each fold's training seconds for its held-out score).
    """
    nt, nterm = len(trips), len(LINEAR_TERMS)
    road = any(tr.hvac_possible for tr in trips)
    # on the road each recording may add accessory power of its own (an HVAC load) to the shared
    # base load; one recording cannot be split, so its whole load is then the vehicle's
    n_excess = 1 if road and nt > 1 else 0
    lower, upper = _term_bounds(vehicle)
    n_eff = np.array([tr.n_eff for tr in trips], float)
    lp = [moving_mean(np.asarray(tr.measured_kw, float), window_s) for tr in trips]
    resid = [lp[i][None, :] - np.array([moving_mean(preds[g][i], window_s) for g in range(len(grid))])
             for i in range(nt)]
    xs = [np.column_stack([moving_mean(cols[i][:, j], window_s) for j in range(nterm)]) for i in range(nt)]
    for i, tr in enumerate(trips):
        if tr.coarse:  # its accelerations are the interpolation's: no evidence of the mass (TripData.coarse)
            xs[i][:, LINEAR_TERMS.index("vehicle_mass")] = 0.0
    # a column that is zero everywhere (a term the vehicle cannot show) is left out
    # a dynamometer applies the road load and inertia it was set to for the vehicle's test: only
    # the powertrain's own terms (accessory power) are the vehicle's
    has = tuple(any(bool(np.any(x[:, j] != 0)) for x in xs) and (road or name in POWERTRAIN_TERMS)
                for j, name in enumerate(LINEAR_TERMS))
    act = tuple(h and (active is None or a) for h, a in zip(has, active or has, strict=True))

    def model(masks):
        lo, up = lower, upper
        draw = standstill.floor(masks) if standstill is not None and act[0] else None
        if draw is not None:  # the base load measured at standstill, held (within its bounds)
            lo, up = lower.copy(), upper.copy()
            lo[0] = up[0] = float(np.clip(draw, lower[0], upper[0]))
        m = _Model([_stats(resid[i], xs[i], masks[i]) for i in range(nt)], grid, n_eff, n_excess, lo, up)
        m.base_at_standstill = draw is not None
        return m

    def scale_of(m, a):
        return m.best_scale(a) if use_scale else fixed_scale

    full = model([tr.fit_valid for tr in trips])
    s_hat = scale_of(full, act)
    theta, exc, _ = full.at(s_hat, act)
    # held-out: each reduced model refitted on the training seconds, scored on the held-out ones
    reduced = {"none": (1.0, (False,) * nterm)}
    if use_scale:
        reduced["powertrain_efficiency"] = (1.0, act)
    for j, name in enumerate(LINEAR_TERMS):
        if act[j]:
            reduced[name] = (None, tuple(a and k != j for k, a in enumerate(act)))
    sse_full, floor_with, floor_without = np.zeros(nt), np.zeros(nt), np.zeros(nt)
    sse_red = {k: np.zeros(nt) for k in reduced}
    folds_s, folds_theta = [], []
    for k in range(n_folds):
        train = model([tr.fit_valid & (tr.folds != k) for tr in trips])
        test = [_stats(resid[i], xs[i], trips[i].fit_valid & (trips[i].folds == k)) for i in range(nt)]
        s_k = scale_of(train, act)
        th_k, ex_k, _ = train.at(s_k, act)
        folds_s.append(s_k)
        folds_theta.append(th_k)
        sse_full += _test_sse(test, grid, s_k, th_k, ex_k)
        # the base load is a floor the trip loads cannot show by refitting (they would take it):
        # its evidence is every recording with it against every recording without it, no trip load
        ex_0 = ex_k.copy()
        ex_0[:, 0] = 0.0
        th_0 = th_k.copy()
        th_0[0] = 0.0
        floor_with += _test_sse(test, grid, s_k, th_k, ex_0)
        floor_without += _test_sse(test, grid, s_k, th_0, ex_0)
        for name, (s_red, a) in reduced.items():
            s_use = s_k if s_red is None else s_red
            th_r, ex_r, _ = train.at(s_use, a)
            sse_red[name] += _test_sse(test, grid, s_use, th_r, ex_r)
    gains = {name: 0.5 * n_eff * np.log(np.maximum(v, 1e-12) / np.maximum(sse_full, 1e-12))
             for name, v in sse_red.items()}
    if n_excess and act[0]:
        gains["base_load"] = 0.5 * n_eff * np.log(np.maximum(floor_without, 1e-12) / np.maximum(floor_with, 1e-12))
    shares = _energy_shares(trips, grid, resid, xs, s_hat, theta)
    return s_hat, theta, exc, folds_s, np.array(folds_theta), gains, shares, full.base_at_standstill


def _energy_shares(trips, grid, resid, xs, s_hat: float, theta: np.ndarray) -> dict:
    """Share of the measured energy of all recordings each fitted correction moves [-]."""
    valid = [tr.valid for tr in trips]
    meas = sum(float(np.sum(np.asarray(tr.measured_kw, float)[tr.valid])) for tr in trips)
    if not meas:
        return {}
    g1 = int(np.argmin(np.abs(grid - 1.0)))
    moved = 0.0
    for i, r in enumerate(resid):
        at_s = interp_trace(grid, r, s_hat) if len(grid) > 1 else r[0]
        moved += float(np.sum((r[g1] - at_s)[valid[i]]))
    out = {"powertrain_efficiency": moved / abs(meas)}
    for j, name in enumerate(LINEAR_TERMS):
        out[name] = float(theta[j]) * sum(float(np.sum(x[:, j][valid[i]])) for i, x in enumerate(xs)) / abs(meas)
    return out


def _term_bounds(vehicle) -> tuple[np.ndarray, np.ndarray]:
    """Bounds of the shared linear terms in their column units: base load [kW] (``aux_power_kw``
    stays >= 0), +-50 % on the rolling resistance and the drag, -20 % to +35 % on the test mass
    (a spec sheet's is the car with a driver; four more occupants and the rotating inertia add
    about a third)."""
    lower = np.array([-float(vehicle.aux_power_kw), -0.5 / RR_PROBE, -0.2 / MASS_PROBE, -0.5 / DRAG_PROBE])
    upper = np.array([MAX_BASE_LOAD_KW, 0.5 / RR_PROBE, 0.35 / MASS_PROBE, 0.5 / DRAG_PROBE])
    return lower, upper


def _test_sse(test: list[_Stats], grid, s: float, theta: np.ndarray, exc: np.ndarray) -> np.ndarray:
    out = np.zeros(len(test))
    for i, st in enumerate(test):
        rr, h = st.at(grid, s)
        beta = theta + exc[i]
        out[i] = max(rr - 2 * float(beta @ h) + float(beta @ st.gram @ beta), 0.0)
    return out


def fit_vehicle_level(vehicle, trips: list[TripData], simulate_many_fn, window_s: int = 15,
                      n_folds: int = 5, min_evidence: float | None = None,
                      standstill_base_load: bool = True) -> VehicleFit:
    """Fit the shared vehicle-level corrections across ``trips`` (see the module notes).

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
    min_evidence : float, optional
        With it, the corrections are selected (:func:`_select`) in two stages: the powertrain's
        (map scale, accessory power) first, then the road load's (rolling resistance,
        mass, drag) on top, the map scale held: the road-load terms trade with the map scale
        (a heavier car and a less efficient motor both draw more when accelerating), so they
        explain only what the powertrain leaves.  Without it, every correction is fitted at once.
    standstill_base_load : bool
        Take the base load from the recordings' standstill draws where they measure it
        (:func:`standstill_draws`) rather than fit it on the driving, where it trades with the
        map scale and the road load.

    Returns
    -------
    VehicleFit
        ``terms[name]["kept"]`` tells whether a correction is in the final model.
    """
    scale_name = scale_name_for(vehicle, trips[0].attr)
    grid = np.asarray(FC_SCALE_GRID if scale_name == "fc_eff_scale" else MC_SCALE_GRID, float)
    preds, cols = _simulate_grid(vehicle, trips, scale_name, grid, simulate_many_fn)
    staged = min_evidence is not None and len(trips) > 1
    first = tuple(name in POWERTRAIN_TERMS or not staged for name in LINEAR_TERMS)
    standstill = standstill_draws(trips, preds, cols) if standstill_base_load else None

    def run(use_scale=True, active=first, fixed=1.0):
        return _fit_once(trips, grid, preds, cols, vehicle, window_s, n_folds, use_scale, active, fixed,
                         standstill)

    fit = run()
    if abs(fit[0] - 1.0) > PROBE_RESCALE:
        # the columns are responses of the vehicle at scale 1; far from it they are simulated again at
        # the fitted scale (an efficiency error changes how much source power a road load costs)
        _, cols = _simulate_grid(vehicle, trips, scale_name, (), simulate_many_fn, probe_scale=fit[0])
        fit = run()
    if not staged:
        return _vehicle_fit(vehicle, trips, fit, _summarise(vehicle, fit, scale_name, grid), {}, scale_name, grid,
                            preds)
    fit, summary, dropped, use_scale, active = _select(vehicle, fit, run, True, list(first), min_evidence,
                                                       scale_name, grid)
    scale_terms = {k: v for k, v in {**summary, **dropped}.items() if k == "powertrain_efficiency"}
    s_fixed = float(fit[0]) if use_scale else 1.0
    second = tuple(a or name not in POWERTRAIN_TERMS for a, name in zip(active, LINEAR_TERMS, strict=True))
    fit2 = run(False, second, s_fixed)
    fit2, summary2, dropped2, _, _ = _select(vehicle, fit2, lambda u, a: run(False, a, s_fixed), False,
                                             list(second), min_evidence, scale_name, grid,
                                             [n for n in LINEAR_TERMS if n not in POWERTRAIN_TERMS])
    dropped2.update({k: v for k, v in dropped.items() if k not in summary2 and k != "powertrain_efficiency"})
    summary2.update({k: v for k, v in scale_terms.items() if k in summary})
    dropped2.update({k: v for k, v in scale_terms.items() if k in dropped})
    return _vehicle_fit(vehicle, trips, fit2, summary2, dropped2, scale_name, grid, preds)


def _select(vehicle, fit, run, use_scale: bool, active: list, min_evidence: float, scale_name: str, grid,
            candidates=None):
    """Backward selection: the correction with the least held-out evidence of those that do not pass
    (:func:`_passes`) is left out and the rest refitted (``run(use_scale, active)``), until every
    one kept passes; the values of the kept ones are those of the model they are applied with.
    Only ``candidates`` (default: all) may be left out.

    Returns ``(fit, kept summaries, left-out summaries, use_scale, active)``.
    """
    summary = _summarise(vehicle, fit, scale_name, grid)
    if not use_scale:
        summary.pop("powertrain_efficiency", None)
    dropped: dict = {}
    while True:
        weak = [(v["evidence"], k) for k, v in summary.items()
                if not _passes(v, min_evidence) and (candidates is None or k in candidates)]
        if not weak:
            break
        _, name = min(weak)
        dropped[name] = dict(summary[name], kept=False)
        if name == "powertrain_efficiency":
            use_scale = False
        else:
            active[LINEAR_TERMS.index(name)] = False
        if not use_scale and not any(active):
            summary = {}
            break
        fit = run(use_scale, tuple(active))
        summary = {k: v for k, v in _summarise(vehicle, fit, scale_name, grid).items()
                   if k not in dropped and (use_scale or k != "powertrain_efficiency")}
    return fit, summary, dropped, use_scale, active


def _passes(term: dict, min_evidence: float) -> bool:
    """Strong held-out evidence, an interval excluding no correction, and an energy moved beyond the
    engine's own accuracy; a base load measured at standstill (:func:`standstill_draws`) is no
    estimate of the model's energy: there its sensor, not the engine's accuracy, bounds it."""
    lo, hi = term["interval"]
    material = abs(term["energy_share"]) >= MODEL_ACCURACY_REL or term.get("measured_at_standstill", False)
    return term["evidence"] >= min_evidence and not (lo <= term["null"] <= hi) and material


def _summarise(vehicle, fit, scale_name: str, grid) -> dict:
    """Value (in the reported unit), interval, evidence and null of every correction of a fit."""
    from fastsim_panel.vehicle import vehicle_mass_kg

    s_hat, theta, _, folds_s, folds_theta, gains, shares, at_standstill = fit
    mass_kg = vehicle_mass_kg(vehicle)
    unit = {"base_load": (0.0, 1.0), "road_load": (1.0, RR_PROBE), "vehicle_mass": (mass_kg, MASS_PROBE * mass_kg),
            "aero_drag": (1.0, DRAG_PROBE)}
    lower, upper = _term_bounds(vehicle)
    out = {}
    if "powertrain_efficiency" in gains:
        lo, hi = jackknife_interval(s_hat, folds_s)
        # the engine reproduces a calibrated car's energy to about MODEL_ACCURACY_REL: a map scale
        # cannot be told more closely than that, however many seconds the fold fits agree on
        half = MODEL_ACCURACY_REL * float(s_hat)
        interval = [round(min(lo, s_hat - half), 4), round(max(hi, s_hat + half), 4)]
        out["powertrain_efficiency"] = {"value": round(float(s_hat), 4), "interval": interval,
                                        "evidence": round(float(gains["powertrain_efficiency"].sum()), 2),
                                        "null": 1.0, "kept": True,
                                        "energy_share": round(shares.get("powertrain_efficiency", 0.0), 4),
                                        "at_bound": bool(s_hat <= grid[0] + 1e-9 or s_hat >= grid[-1] - 1e-9)}
    for j, name in enumerate(LINEAR_TERMS):
        if name not in gains:
            continue
        a, b = unit[name]
        value = a + b * float(theta[j])
        out[name] = {"value": round(value, 4), "interval": jackknife_interval(value, a + b * folds_theta[:, j]),
                     "evidence": round(float(gains[name].sum()), 2), "null": a, "kept": True,
                     "energy_share": round(shares.get(name, 0.0), 4),
                     "at_bound": bool(theta[j] <= lower[j] + 1e-9 or theta[j] >= upper[j] - 1e-9)}
        if name == "base_load" and at_standstill:
            out[name]["measured_at_standstill"] = True
    return out


def _vehicle_fit(vehicle, trips, fit, summary: dict, dropped: dict, scale_name: str, grid, preds) -> VehicleFit:
    """The :class:`VehicleFit` of the final model (``summary``) and the corrections left out."""
    s_hat, theta, exc, _, _, gains, _, _ = fit
    terms = {**{k: v for k, v in summary.items()}, **dropped}
    scale = terms.get("powertrain_efficiency", {"value": 1.0, "interval": [1.0, 1.0], "evidence": 0.0})
    base = terms.get("base_load", {"value": 0.0, "interval": [0.0, 0.0], "evidence": 0.0})
    at_edge = bool(scale["value"] <= grid[0] + 1e-9 or scale["value"] >= grid[-1] - 1e-9)
    g1 = int(np.argmin(np.abs(grid - 1.0)))
    diff = [float(np.sum(tr.measured_kw[tr.valid] - preds[g1][i][tr.valid])) for i, tr in enumerate(trips)]
    offsets = [float(theta[0] + exc[i][0]) for i in range(len(trips))]
    zero = np.zeros(len(trips))
    per_trip = [{"name": tr.name, "offset_kw": round(offsets[i], 3),
                 "energy_error_pct_before": round(100.0 * diff[i] / float(np.sum(tr.measured_kw[tr.valid])), 3),
                 "scale_loglik_gain": round(float(gains.get("powertrain_efficiency", zero)[i]), 2),
                 "base_load_loglik_gain": round(float(gains.get("base_load", zero)[i]), 2),
                 "vehicle_loglik_gain": round(float(gains["none"][i]), 2)} for i, tr in enumerate(trips)]
    return VehicleFit(scale_name, scale["value"], scale["interval"], scale["evidence"], at_edge,
                      round(base["value"], 3), base["interval"], base["evidence"],
                      [round(o, 3) for o in offsets], per_trip, diff,
                      terms={k: v for k, v in terms.items() if k != "powertrain_efficiency"},
                      total_evidence=round(float(gains["none"].sum()), 2),
                      scale_bounds=(float(grid[0]), float(grid[-1])),
                      scale_kept=scale.get("kept", False) and "powertrain_efficiency" in summary)


#: what a vehicle-level correction cannot be told from on one recording
ONE_RECORDING_NOTE = ("one recording cannot tell a vehicle-level correction from trip-level physics "
                      "(an efficiency error from a trip load): diagnose several recordings of this vehicle together")
#: what tells a vehicle's own error from a trip effect, when one recording cannot
TELL_APART_NOTE = ("what would tell them apart: another recording of this vehicle (diagnosed together, the "
                   "vehicle's error is in every recording, a trip effect in one), or a warm drive with the "
                   "climate control off (no trip load: what remains is the vehicle's)")


#: trip effects whose signature a vehicle-level error shares on one recording (a heavier, draggier or
#: less efficient vehicle looks like a payload, a climb, a wet road, thin air (rho C_d A: the drag's
#: very product) or a headwind); an HVAC load is not among them: it shows at standstill and follows
#: the cabin, not the drive
CONFOUNDED_TRIP_EFFECTS = ("added_mass", "road_grade", "rolling_resistance", "air_density", "wind")


def is_calibrated(vehicle, bundled_names=None) -> bool:
    """Whether ``vehicle`` is known to be calibrated on recordings of the car.

    A bundled calibrated row (:func:`fastsim_panel.calibration.bundled_calibrated_vehicles`) or a
    row named ``"... (calibrated)"`` (what :func:`corrected_vehicle` and ``diagnose
    --calibrated-out`` write); any other row may be built from a spec sheet.

    Parameters
    ----------
    vehicle : Vehicle
    bundled_names : iterable of str, optional
        Names of the bundled calibrated rows (default: read them).

    Returns
    -------
    bool
    """
    name = str(getattr(vehicle, "name", ""))
    if name.endswith("(calibrated)"):
        return True
    if bundled_names is None:
        from fastsim_panel.calibration import bundled_calibrated_vehicles

        bundled_names = bundled_calibrated_vehicles().keys()
    return name in set(bundled_names)


def abstained_trip_effects(vfit: VehicleFit, findings: list, margin: float) -> list:
    """The trip findings of one recording that the vehicle's own error explains as well.

    The vehicle-level explanation (every shared correction fitted on this recording) explains a
    finding as well when its held-out log-likelihood gain over the vehicle as given is within
    ``margin`` of the finding's own: then a finding in ``CONFOUNDED_TRIP_EFFECTS`` is not named.

    Parameters
    ----------
    vfit : VehicleFit
        The vehicle-level fit of the one recording.
    findings : list of Finding
        The recording's trip findings.
    margin : float
        Held-out log-likelihood gain by which a finding must do better [-].

    Returns
    -------
    list of Finding
        The findings to leave out (empty: none is confounded, or each explains more).
    """
    return [f for f in findings if f.effect in CONFOUNDED_TRIP_EFFECTS
            and vfit.total_evidence >= float((f.evidence or {}).get("heldout_loglik_gain", 0.0)) - margin]


def corrected_vehicle(vehicle, vfit, found: set[str], name: str | None = None):
    """The vehicle with the found vehicle-level corrections applied (``vehicle.replace``).

    Parameters
    ----------
    vehicle : Vehicle
        The vehicle as given.
    vfit : VehicleFit
        The shared fit (:func:`vehicle_level.fit_vehicle_level`): map scale [-], base load [kW],
        rolling-resistance factor [-], test mass [kg].
    found : set of str
        The vehicle-level findings to apply (``VEHICLE_EFFECT_NAMES``).
    name : str, optional
        Name of the corrected vehicle (default ``"<name> (calibrated)"``).

    Returns
    -------
    Vehicle
        The map scaled, ``aux_power_kw`` [kW] raised by the base load, ``wheel_rr_coef`` [-]
        scaled, ``mass_override_kg`` [kg] set, as found.
    """
    from fastsim_panel.calibration import apply_parameters

    out = vehicle
    if "powertrain_efficiency" in found:
        out = apply_parameters(vehicle, {vfit.scale_name: vfit.scale})
    if "base_load" in found:
        out = out.replace(aux_power_kw=float(vehicle.aux_power_kw) + float(vfit.base_load_kw))
    if "road_load" in found:
        out = out.replace(wheel_rr_coef=float(vehicle.wheel_rr_coef) * float(vfit.terms["road_load"]["value"]))
    if "vehicle_mass" in found:
        out = out.replace(mass_override_kg=float(vfit.terms["vehicle_mass"]["value"]))
    if "aero_drag" in found:
        out = out.replace(drag_coef=float(vehicle.drag_coef) * float(vfit.terms["aero_drag"]["value"]))
    return out.replace(name=name or f"{vehicle.name} (calibrated)")


def _items(vehicle, vfit: VehicleFit, n_rec: int) -> list[tuple]:
    """``(effect, parameters, interval, evidence, null, at bound, kept, explanation)`` of every correction."""
    t = dict(vfit.terms or {})
    lo, hi = vfit.scale_bounds
    motor = vfit.scale_name == "mc_eff_scale"
    out = [("powertrain_efficiency", {vfit.scale_name: vfit.scale}, {vfit.scale_name: vfit.scale_interval},
            vfit.scale_evidence, 1.0, vfit.scale_at_edge, vfit.scale_kept,
            f"the {'motor' if motor else 'engine'} efficiency map x{vfit.scale:.3f} fits all {n_rec} recording(s): "
            "residual proportional to the modelled source power"
            + (f"; at the bound of the search range ({lo:g}-{hi:g}): the error may be larger" if vfit.scale_at_edge
               else ""))]
    for name, term in t.items():
        x = term["value"]
        if name == "base_load":
            new_aux = float(vehicle.aux_power_kw) + x
            params = {"base_load_kw": x, "aux_power_kw": round(new_aux, 3)}
            text = (f"accessory power {x:+.2f} kW in every recording (aux_power_kw "
                    f"{vehicle.aux_power_kw:.2f} -> {new_aux:.2f} kW), also at standstill")
        elif name == "road_load":
            params = {"rolling_resistance_factor": x, "wheel_rr_coef": round(float(vehicle.wheel_rr_coef) * x, 5)}
            text = (f"rolling resistance x{x:.3f} in every recording "
                    f"(wheel_rr_coef {vehicle.wheel_rr_coef:.4f} -> {vehicle.wheel_rr_coef * x:.4f})")
        elif name == "vehicle_mass":
            params = {"mass_kg": round(x, 1), "mass_change_kg": round(x - term["null"], 1)}
            text = (f"the vehicle drives with {x:.0f} kg in every recording ({x - term['null']:+.0f} kg on the "
                    f"{term['null']:.0f} kg test mass: occupants, rotating inertia)")
        else:  # aero_drag
            params = {"drag_factor": x, "drag_coef": round(float(vehicle.drag_coef) * x, 4)}
            text = (f"aerodynamic drag x{x:.3f} in every recording "
                    f"(drag_coef {vehicle.drag_coef:.3f} -> {vehicle.drag_coef * x:.3f})")
        if term.get("at_bound"):
            text += "; at the bound of its search range: the error may be larger"
        out.append((name, params, {next(iter(params)): term["interval"]}, term["evidence"], term["null"],
                    bool(term.get("at_bound")), bool(term.get("kept", True)), text))
    return out


def vehicle_findings(vehicle, vfit: VehicleFit, min_evidence: float, possible_evidence: float,
                     n_rec: int) -> tuple[list, list]:
    """Vehicle-level findings (and possible ones) from a :class:`VehicleFit`.

    A correction is found, with several recordings, when its held-out evidence (the fit with it
    against the fit without it, summed over the recordings) reaches ``min_evidence`` and its
    interval excludes "no correction".  A map scale at the end of its search range is found the
    same way and reported "at bound" (the error may be larger).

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
        The corrections with some support, too weak to be found (with one recording: all of them
        with support, as one recording cannot tell them from trip effects).
    """
    found, possible = [], []
    for eff, params, interval, ev, null, at_bound, kept, text in _items(vehicle, vfit, n_rec):
        lo, hi = next(iter(interval.values()))
        excludes = not (lo <= null <= hi)
        moved = abs(next(iter(params.values())) - null) >= (MIN_SCALE_CHANGE * max(abs(null), 1.0))
        evidence = {"signature": VEHICLE_SIGNATURES[eff], "heldout_loglik_gain": ev, "recordings": n_rec,
                    "interval_excludes_null": excludes, "at_bound": at_bound}
        if kept and n_rec > 1 and ev >= min_evidence and excludes and moved:
            found.append((eff, params, interval, evidence, text))
        elif ev >= possible_evidence and moved:
            if n_rec == 1:
                note = ONE_RECORDING_NOTE
            elif ev < min_evidence or not kept:
                note = "some held-out support across the recordings, too weak to count as found"
            else:  # nothing is found whose interval includes "no correction"
                note = (f"{eff}: its 95 % interval ({lo:g} to {hi:g}) includes {null:g}, the value of "
                        "no correction: possible, not found")
            possible.append({"effect": eff, "level": "vehicle", "parameters": params, "interval": interval,
                             "evidence": evidence, "note": note})
    return found, possible
