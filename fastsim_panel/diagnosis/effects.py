"""The library of missing-physics effects a diagnosis can name.

Every effect is modelled through the engine's own run conditions
(:class:`fastsim_panel.conditions.Conditions`): fitting an effect means
re-simulating the recording's speed trace with that condition changed, never
fitting a curve to the residual.  Effect names (exact, they are the output
vocabulary): ``cold_start``, ``hvac_load``, ``road_grade``, ``added_mass``,
``air_density``, ``wind``, ``rolling_resistance``.

Physical signature of each effect in the residual r(t) (design notes, table
"Diagnosing a mismatch"):

============================  ==========================================  ==============================
effect                        physics                                     signature in r(t)
============================  ==========================================  ==============================
cold_start                    lower engine efficiency until warm          positive, largest at the start,
                              (Validation Report eqs. 20, 29-32)          decays with cumulative fuel
hvac_load                     constant auxiliary power                    offset, present at standstill
road_grade                    m g sin(theta) v                            ~ v, changes sign along distance
added_mass                    m (a + g Crr) v                             concentrated in accelerations
air_density                   1/2 rho Cd A v^3                            ~ v^3, high speed
wind                          1/2 rho Cd A ((v+w)^2 - v^2) v              ~ v^2 w, high speed
rolling_resistance            Crr m g v                                   ~ v at all speeds
============================  ==========================================  ==============================

Scalar effects are fitted on a grid of parameter values simulated once, refined
by a parabola through the best three grid points (on all seconds: by the trace interpolated
quadratically between the grid points and one simulated midpoint next to the best one); the
simulated traces are interpolated between grid points so that each cross-validation fold can be fitted
on its training seconds and scored on its held-out seconds without further
simulations.  ``road_grade`` is fitted as a piecewise-constant grade along
distance by regularised linear least squares on the engine's own sensitivity of
source power to ascent power (two extra simulations), then re-simulated.

References
----------
Gonder, J. et al., "FASTSim Validation Report", NREL/TP-5400-81097, 2021, sec. 3.4, eqs. 29-33.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from fastsim_panel.compare import moving_mean
from fastsim_panel.diagnosis.grade import (
    WARMUP_TAUS_S,
    ProfileDesign,
    choose_warmup,
    segments_of,
)
from fastsim_panel.units import AIR_DENSITY_KG_PER_M3, S_PER_H

EFFECT_NAMES = ("cold_start", "hvac_load", "road_grade", "added_mass", "air_density", "wind",
                "rolling_resistance")


@dataclass
class FitContext:
    """What every effect needs to fit itself to one recording.

    Parameters
    ----------
    time_s : ndarray
        The recording's 1 Hz time [s].
    speed_mps : ndarray
        The recording's speed [m/s].
    measured_kw : ndarray
        The measured channel after removing the sensor delay [kW].
    valid : ndarray of bool
        Seconds used in fits and scores (edges lost to the delay removal are excluded).
    folds : ndarray of int
        Cross-validation fold of each second (interleaved time blocks).
    n_folds : int
        Number of cross-validation folds [-].
    run : callable
        ``run(conditions: dict) -> ndarray``: simulate the recording's trace with these
        run conditions (merged onto the base conditions) and return the simulated channel [kW].
    run_result : callable
        Same, returning the full :class:`SimResult`.
    channel_of : callable
        ``channel_of(result) -> ndarray``: the simulated channel [kW] of a result.
    has_engine : bool
        The vehicle has a fuel converter and the channel is fuel power.
    ambient_temp_c : float, optional
        Ambient temperature of the test [degC] (recording channel, or 22 degC dyno default).
    thermal_available : bool, optional
        The engine applies a warm-up model when ``thermal=True`` and ``init_temp_c`` is cold.
    score_window_s : int, optional
        Moving-mean length of the residual used in fits and scores [s].
    thermal_base : ThermalParams, optional
        The vehicle's thermal parameter set (cold_start scales its engine thermal mass).
    sensor_tau_s : float, optional
        First-order time constant of the measured channel's sensor [s] (standstill seconds
        within a few time constants of driving still carry its smeared traction power).
    n_eff : float, optional
        Effective number of independent samples of the smoothed residual [-] (the diagnosis
        sets it, :func:`fastsim_panel.diagnosis.search.effective_n`).
    run_result_many : callable, optional
        ``run_result_many(list of conditions) -> list of SimResult``: several runs in one batch
        (the engine's ``simulate_many``); default: ``run_result`` one after the other.
    coarse_above_sse : float, optional
        Set by the search around a candidate's last fit: a fit whose held-out squared error of
        the smoothed residual (summed over the valid seconds) is above it has too little
        evidence to be found or listed as possible, so its point estimate is not refined
        (:func:`fit_scalar`'s bracket refinement, a grade profile's Gauss-Newton steps and net
        climb): its held-out scores, which the refinement does not change, are final [kW^2 s].
        ``None``: every fit is refined.
    """

    time_s: np.ndarray
    speed_mps: np.ndarray
    measured_kw: np.ndarray
    valid: np.ndarray
    folds: np.ndarray
    n_folds: int
    run: Callable[[dict], np.ndarray]
    run_result: Callable[[dict], object]
    channel_of: Callable[[object], np.ndarray]
    has_engine: bool
    ambient_temp_c: float = 22.0
    thermal_available: bool = False
    score_window_s: int = 15
    thermal_base: object = None
    sensor_tau_s: float = 0.0
    n_eff: float = 0.0
    run_result_many: Callable[[list], list] | None = None
    coarse_above_sse: float | None = None
    _measured_lp: tuple | None = field(default=None, init=False, repr=False, compare=False)
    #: the last value :func:`fit_scalar` fitted per effect name (where its next grid walk starts)
    _last_fit: dict = field(default_factory=dict, init=False, repr=False, compare=False)
    _fold_masks: tuple | None = field(default=None, init=False, repr=False, compare=False)
    _standstill: tuple | None = field(default=None, init=False, repr=False, compare=False)

    def is_coarse(self, heldout_sq: np.ndarray) -> bool:
        """Whether a fit with these held-out squared errors is left unrefined (``coarse_above_sse``).

        Parameters
        ----------
        heldout_sq : ndarray
            The fit's squared held-out error per second [kW^2].

        Returns
        -------
        bool
            Its sum over the valid seconds is above ``coarse_above_sse`` (never when unset).
        """
        cut = self.coarse_above_sse
        return cut is not None and float(np.sum(heldout_sq[self.valid])) > cut

    def fold_masks(self) -> tuple[list, list]:
        """Each fold's training and test masks over the valid seconds, computed once.

        Returns
        -------
        trains : list of ndarray of bool
            ``valid & (folds != k)`` for each fold ``k`` (not to be written into).
        tests : list of ndarray of int
            Indices of ``valid & (folds == k)`` for each fold ``k`` (not to be written into).
        """
        got = self._fold_masks
        if got is None or got[0] is not self.valid or got[1] is not self.folds or got[2] != self.n_folds:
            trains = [self.valid & (self.folds != k) for k in range(self.n_folds)]
            tests = [np.flatnonzero(self.valid & (self.folds == k)) for k in range(self.n_folds)]
            got = self._fold_masks = (self.valid, self.folds, self.n_folds, trains, tests)
        return got[3], got[4]

    def measured_lp(self) -> np.ndarray:
        """:meth:`lowpass` of ``measured_kw`` [kW], computed once (not to be written into).

        Returns
        -------
        ndarray
            The smoothed measured channel [kW].
        """
        got = self._measured_lp
        if got is None or got[0] is not self.measured_kw:
            got = self._measured_lp = (self.measured_kw, self.lowpass(self.measured_kw))
        return got[1]

    def results_all(self, conditions: list[dict]) -> list:
        """Simulate several run-condition sets (one batch when ``run_result_many`` is set).

        Parameters
        ----------
        conditions : list of dict
            Run conditions of each simulation (merged onto the base conditions).

        Returns
        -------
        list of SimResult
            One result per entry of ``conditions``, in order.
        """
        if self.run_result_many is not None and len(conditions) > 1:
            return list(self.run_result_many(conditions))
        return [self.run_result(c) for c in conditions]

    def run_all(self, conditions: list[dict]) -> list[np.ndarray]:
        """The simulated channel [kW] of several run-condition sets (see :meth:`results_all`).

        Parameters
        ----------
        conditions : list of dict
            Run conditions of each simulation (merged onto the base conditions).

        Returns
        -------
        list of ndarray
            The simulated channel as the sensor sees it, one per entry of ``conditions`` [kW].
        """
        return [self.channel_of(r) for r in self.results_all(conditions)]

    def lowpass(self, x: np.ndarray) -> np.ndarray:
        """The residual scale that fits and scores use: a ``score_window_s`` moving mean.

        Fits and held-out scores compare energy over short windows rather than single
        seconds, so unmodelled second-to-second scatter (fuel-flow spikes, gear shifts)
        does not drown a slow effect such as a warm-up excess.

        Parameters
        ----------
        x : ndarray
            A 1 Hz series (residual or power) [kW]; 2-D: one series per row.

        Returns
        -------
        ndarray
            Its centred ``score_window_s`` moving mean [kW] (edge-normalised), same shape.
        """
        return moving_mean(x, self.score_window_s)


@dataclass
class EffectFit:
    """Result of fitting one effect on top of the current model.

    Parameters
    ----------
    effect : str
        Name of the effect (one of ``EFFECT_NAMES``).
    parameters : dict
        Fitted parameters, names carrying their units (``aux_kw``, ``added_mass_kg``, ...).
    conditions : dict
        The run conditions that model the effect (merged with the current model's).
    predicted_kw : ndarray
        Simulated channel with the effect, fitted on all seconds [kW].
    cv_sse : float
        Sum of squared held-out errors over all folds [kW^2 s].
    fold_sse : ndarray
        Held-out SSE per fold [kW^2 s].
    detail : dict, optional
        Effect-specific evidence used in the explanation (``delta_kw``: the re-simulated
        change of the channel [kW]).
    heldout_sq : ndarray, optional
        Squared held-out error of the smoothed residual per second (each valid second is held
        out in exactly one fold; 0 elsewhere) [kW^2].
    fold_params : ndarray, optional
        The scalar parameter fitted on each fold's training seconds (its spread gives the
        interval of the parameter), in the parameter's unit.
    at_edge : bool, optional
        The fitted parameter lies on a bound of its search range: the fit was stopped by the
        bound, not by the data, so it is no evidence for the effect.
    """

    effect: str
    parameters: dict
    conditions: dict
    predicted_kw: np.ndarray
    cv_sse: float
    fold_sse: np.ndarray
    detail: dict = field(default_factory=dict)
    heldout_sq: np.ndarray | None = None
    fold_params: np.ndarray | None = None
    at_edge: bool = False


def merge_conditions(base: dict, extra: dict) -> dict:
    """Merge run-condition dicts; auxiliary loads add, other keys of ``extra`` win.

    Parameters
    ----------
    base : dict
        Run conditions (keyword arguments of :func:`fastsim_panel.engine.simulate`).
    extra : dict
        Run conditions to add; an ``aux_kw`` [kW] (scalar or per-second array) is added to
        the base one, every other key replaces the base value.

    Returns
    -------
    dict
        A new dict; ``base`` and ``extra`` are not changed.
    """
    out = dict(base)
    for key, val in extra.items():
        if key == "aux_kw" and key in out:
            out[key] = np.asarray(out[key], float) + np.asarray(val, float)
            if np.ndim(out[key]) == 0:
                out[key] = float(out[key])
        else:
            out[key] = val
    return out


# ----------------------------------------------------------------------------- scalar fits

def _parabola_min(x3: np.ndarray, y3: np.ndarray) -> float:
    """Abscissa of the minimum of the parabola through three points (clamped to their span)."""
    x0, x1, x2 = x3
    y0, y1, y2 = y3
    denom = (x0 - x1) * (x0 - x2) * (x1 - x2)
    if denom == 0:
        return float(x1)
    a = (x2 * (y1 - y0) + x1 * (y0 - y2) + x0 * (y2 - y1)) / denom
    b = (x2 * x2 * (y0 - y1) + x1 * x1 * (y2 - y0) + x0 * x0 * (y1 - y2)) / denom
    if a <= 0:
        return float(x1)
    return float(min(max(-b / (2 * a), min(x0, x2)), max(x0, x2)))


def _interp_pred(grid: np.ndarray, preds: np.ndarray, p: float) -> np.ndarray:
    """Simulated trace at parameter ``p`` by linear interpolation between grid traces."""
    j = min(max(int(np.searchsorted(grid, p)) - 1, 0), len(grid) - 2)
    w = (p - grid[j]) / (grid[j + 1] - grid[j])
    return (1 - w) * preds[j] + w * preds[j + 1]


def _sse_on(preds: np.ndarray, measured: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Squared error over ``mask`` of each row of ``preds`` (one trace per grid value) [kW^2 s]."""
    d = np.asarray(preds)[:, mask] - measured[mask]
    return np.einsum("ij,ij->i", d, d)


def _best_on(grid: np.ndarray, preds: np.ndarray, measured: np.ndarray, mask: np.ndarray) -> float:
    """Grid-and-parabola minimiser of the SSE over ``mask``."""
    return _best_of(grid, _sse_on(preds, measured, mask))


def _best_of(grid: np.ndarray, sse: np.ndarray) -> float:
    """Grid-and-parabola minimiser of the SSE ``sse`` of each grid point."""
    g = int(np.argmin(sse))
    if 0 < g < len(grid) - 1:
        return _parabola_min(grid[g - 1 : g + 2], sse[g - 1 : g + 2])
    return float(grid[g])


@dataclass
class ScalarFit:
    """Result of :func:`fit_scalar` (see there).

    Parameters
    ----------
    best : float
        Parameter fitted on all valid seconds, in the parameter's unit.
    predicted_kw : ndarray
        Channel re-simulated at ``best`` [kW].
    cv_sse : float
        Held-out squared error of the smoothed residual summed over folds [kW^2 s].
    fold_sse : ndarray
        Held-out squared error per fold [kW^2 s].
    heldout_sq : ndarray
        Squared held-out error per second (each valid second held out once; 0 elsewhere) [kW^2].
    fold_params : ndarray
        Parameter fitted on each fold's training seconds, in the parameter's unit.
    at_edge : bool
        ``best`` lies on a bound of the grid that is not the "no effect" value.
    """

    best: float
    predicted_kw: np.ndarray
    cv_sse: float
    fold_sse: np.ndarray
    heldout_sq: np.ndarray
    fold_params: np.ndarray
    at_edge: bool

    def __iter__(self):  # ``best, pred, cv, folds = fit_scalar(...)``
        return iter((self.best, self.predicted_kw, self.cv_sse, self.fold_sse))


def fit_scalar(ctx: FitContext, name: str, grid: list[float], to_conditions: Callable[[float], dict],
               current: dict, select: np.ndarray | None = None, null: float | None = None,
               traces: Callable[[np.ndarray], list] | None = None, heldout: bool = True) -> ScalarFit:
    """Fit one scalar parameter by simulated grid + parabola, with fold-wise held-out scores.

    ``select`` (optional boolean mask): choose the parameter by the per-second SSE over these
    seconds only (e.g. standstill for an HVAC load) instead of the smoothed SSE over all valid
    seconds; the held-out scores are still taken over all valid seconds of the test folds.

    The grid is the parameter's search range: a parameter fitted on its first or last grid
    point (other than ``null``, the value of "no effect") is flagged ``at_edge``.  With ``null``
    on the grid, the grid is simulated outwards (:func:`_walk_grid`) from the grid point nearest
    the effect's last fit on this recording (a refit on a changed model lands near it), or from
    ``null``, only as far as the minima of the full-data and the folds' SSEs need: the grid
    minimum nearest the start, the grid's minimum for an SSE unimodal along the grid (one
    smooth parameter).

    Parameters
    ----------
    ctx : FitContext
        The recording.
    name : str
        Name of the effect being fitted (for messages).
    grid : list of float
        Search grid of the parameter, in its unit (sorted here; its end points are the bounds).
    to_conditions : callable
        ``to_conditions(value) -> dict``: the run conditions that model the effect at this
        parameter value.
    current : dict
        Run conditions of the current model (earlier findings), merged under the effect's.
    select : ndarray of bool, optional
        Seconds that choose the parameter (see above); default: all valid seconds, smoothed.
    null : float, optional
        The parameter value of "no effect" (a fit there is not flagged ``at_edge``).
    traces : callable, optional
        ``traces(values) -> list of ndarray``: the channel [kW] at these parameter values in
        place of their simulations, the fitted value's too (a channel known to be linear in the
        parameter, :meth:`HvacLoad.fit`).
    heldout : bool, optional
        ``False``: only ``best`` and ``predicted_kw`` are wanted (a refit whose held-out evidence
        is taken elsewhere, :func:`fastsim_panel.diagnosis.search.refit_net_climb`): the grid
        walk follows the full-data SSE only (fewer runs) and the fold scores are left at zero.

    Returns
    -------
    ScalarFit
        ``best`` (parameter fitted on all valid seconds), ``predicted_kw`` (re-simulated channel
        at ``best`` [kW]), ``cv_sse`` (held-out SSE summed over folds [kW^2 s]), ``fold_sse``
        (per fold), ``heldout_sq`` (per-second squared held-out error [kW^2]), ``fold_params``
        (parameter fitted per fold), ``at_edge``.  Unpacks as ``best, predicted, cv, folds``.
    """
    full = np.asarray(sorted(grid), float)
    preds = sse_full = None
    if traces is not None:
        grid_arr, raw = full, np.array(traces(full))
    elif null is None or len(full) < 3 or not np.any(full == null):
        grid_arr, raw = full, np.array(ctx.run_all([merge_conditions(current, to_conditions(p)) for p in full]))
    else:  # from the effect's last fit (a refit lands near it), else from "no effect"
        last = ctx._last_fit.get(name)
        start = int(np.argmin(np.abs(full - last))) if last is not None else int(np.flatnonzero(full == null)[0])
        grid_arr, raw, preds, sse_full = _walk_grid(ctx, full, start, to_conditions, current, select,
                                                    folds=heldout)
    if preds is None:
        preds = ctx.lowpass(raw)
    meas = ctx.measured_lp()
    # squared error of every grid trace at every second, smoothed (and raw, to choose on
    # ``select``): each fold's SSE per grid point is one product with its training mask
    sq = preds - meas
    sq *= sq
    if select is not None:
        sq_sel = raw - ctx.measured_kw
        sq_sel *= sq_sel
    fold_sse = np.zeros(ctx.n_folds)
    fold_params = np.zeros(ctx.n_folds)
    heldout_sq = np.zeros(len(meas))
    trains, tests = ctx.fold_masks() if heldout else ([], [])
    for k, (train, test) in enumerate(zip(trains, tests, strict=True)):
        if select is not None and np.any(select & train):
            p_k = _best_of(grid_arr, sq_sel @ (select & train))
        else:
            p_k = _best_of(grid_arr, sq @ train)
        sq_k = (meas[test] - _interp_pred(grid_arr, preds[:, test], p_k)) ** 2  # the test seconds only
        heldout_sq[test] = sq_k
        fold_sse[k] = np.sum(sq_k)
        fold_params[k] = p_k
    if select is not None:
        best = _best_of(grid_arr, sq_sel @ (select & ctx.valid))
    elif heldout and ctx.is_coarse(heldout_sq):  # too little evidence to matter: the grid's parabola
        best = _best_of(grid_arr, sse_full if sse_full is not None else _sse_on(preds, meas, ctx.valid))
    else:
        best = _refine(ctx, grid_arr, preds, to_conditions, current, traces=traces, sse=sse_full)
    if traces is not None:
        predicted = np.asarray(traces(np.array([best]))[0], float)
    else:
        predicted = ctx.run(merge_conditions(current, to_conditions(best)))  # _refine's last run: no new one
    # within 5 % of the outermost grid step of a bound (that is not the null value)
    edges = ((full[0], 0.05 * (full[1] - full[0])), (full[-1], 0.05 * (full[-1] - full[-2])))
    at_edge = any(abs(best - e) <= tol and (null is None or abs(e - null) > tol) for e, tol in edges)
    ctx._last_fit[name] = best
    return ScalarFit(best, predicted, float(fold_sse.sum()), fold_sse, heldout_sq, fold_params, bool(at_edge))


def _walk_grid(ctx: FitContext, grid: np.ndarray, start: int, to_conditions, current: dict,
               select: np.ndarray | None, folds: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """The grid points :func:`fit_scalar` needs, simulated outwards from ``grid[start]``.

    Starting with ``start`` and its neighbours, one more grid point is simulated beyond an end
    of the simulated run of points while the full-data SSE (smoothed, or over ``select``) or a
    fold's training SSE (as :func:`fit_scalar` chooses them) is smallest at that end: every
    minimum :func:`fit_scalar` then takes (a grid point with both neighbours, or an end of the
    grid) lies inside the simulated points, with the same SSEs as on the whole grid.

    Parameters
    ----------
    ctx : FitContext
        The recording.
    grid : ndarray
        The sorted grid, in the parameter's unit.
    start : int
        Index of the first grid point (the "no effect" value).
    to_conditions : callable
        ``to_conditions(value) -> dict``: run conditions of the effect at a parameter value.
    current : dict
        Run conditions of the current model, merged under the effect's.
    select : ndarray of bool, optional
        Seconds that choose the parameter (see :func:`fit_scalar`).
    folds : bool, optional
        ``False``: walk as far as the full-data SSE needs only (the folds' fits are not wanted).

    Returns
    -------
    grid : ndarray
        The simulated grid points (a contiguous part of ``grid``), in the parameter's unit.
    raw : ndarray
        The simulated channel at each of them [kW].
    preds : ndarray
        ``raw`` smoothed (:meth:`FitContext.lowpass`) [kW].
    sse : ndarray or None
        Full-data SSE of each row of ``preds`` over the valid seconds [kW^2 s] (``None`` with
        ``select``).
    """
    meas = ctx.measured_lp()
    trains = ctx.fold_masks()[0] if folds else []
    rows: dict = {}  # grid index -> (simulated channel, its SSEs: full data, then each fold's training)

    def simulate(idx):
        raw = np.array(ctx.run_all([merge_conditions(current, to_conditions(float(grid[j]))) for j in idx]))
        preds = ctx.lowpass(raw)
        sq = preds - meas
        sq *= sq
        if select is not None:
            sq_sel = raw - ctx.measured_kw
            sq_sel *= sq_sel
            curves = [sq_sel @ (select & ctx.valid)]
        else:
            curves = [_sse_on(preds, meas, ctx.valid)]
        for train in trains:
            curves.append(sq_sel @ (select & train) if select is not None and np.any(select & train)
                          else sq @ train)
        sse = np.column_stack(curves)
        for i, j in enumerate(idx):
            rows[j] = (raw[i], sse[i], preds[i])

    lo, hi = max(start - 1, 0), min(start + 1, len(grid) - 1)
    simulate(list(range(lo, hi + 1)))
    while True:
        sse = np.array([rows[j][1] for j in range(lo, hi + 1)])
        at = set(np.argmin(sse, axis=0).tolist())  # indices into the simulated points
        new = []
        if hi - lo in at and hi < len(grid) - 1:
            new.append(hi + 1)
        if 0 in at and lo > 0:
            new.append(lo - 1)
        if not new:
            span = range(lo, hi + 1)
            sse_full = None if select is not None else np.array([rows[j][1][0] for j in span])
            return (grid[lo:hi + 1], np.array([rows[j][0] for j in span]), np.array([rows[j][2] for j in span]),
                    sse_full)
        simulate(new)
        lo, hi = min([lo, *new]), max([hi, *new])


def _refine(ctx: FitContext, grid: np.ndarray, preds: np.ndarray, to_conditions, current: dict,
            traces: Callable[[np.ndarray], list] | None = None, sse: np.ndarray | None = None) -> float:
    """Minimiser of the full-data SSE inside the best grid bracket, from two more runs.

    The midpoint between the best grid point (by the SSE of the smoothed residual over all
    valid seconds) and its better neighbour, where a convex SSE has its minimum, is simulated
    (:meth:`FitContext.results_all`).  Around the best of that point and the grid points, the
    simulated trace is interpolated quadratically in the parameter through that point and its
    two neighbours, and the SSE of the interpolated trace, a quartic in the parameter, is
    minimised exactly between the neighbours (:func:`_quartic_min`).  That parameter is
    simulated once more (the run :func:`fit_scalar` then reports, from the run cache) and
    kept unless its SSE is above the best grid point's.  When the best point is an end of the grid, the minimum is sought
    between it and the midpoint next to it (the fit may stop at the bound of the search range).

    Parameters
    ----------
    ctx : FitContext
        The recording.
    grid : ndarray
        Sorted parameter grid, in the parameter's unit.
    preds : ndarray (len(grid), n)
        Smoothed simulated channel at each grid value [kW].
    to_conditions : callable
        ``to_conditions(value) -> dict``: run conditions of the effect at a parameter value.
    current : dict
        Run conditions of the current model, merged under the effect's.
    traces : callable, optional
        ``traces(values) -> list of ndarray``: the channel [kW] at the midpoint and at the
        located minimum in place of their simulations (see :func:`fit_scalar`).
    sse : ndarray, optional
        The full-data SSE of each row of ``preds`` when already known (:func:`_walk_grid`) [kW^2 s].

    Returns
    -------
    float
        The fitted parameter, in its unit.
    """
    linear, meas, valid = traces, ctx.measured_lp(), ctx.valid
    if sse is None:
        sse = _sse_on(preds, meas, valid)
    g = int(np.argmin(sse))
    if len(grid) < 2:
        return float(grid[g])
    if g == 0 or (g < len(grid) - 1 and sse[g + 1] <= sse[g - 1]):  # towards the better neighbour
        mids = [0.5 * (grid[g] + grid[g + 1])]
    else:
        mids = [0.5 * (grid[g - 1] + grid[g])]
    if linear is not None:
        runs = ctx.lowpass(np.array(linear(np.asarray(mids, float))))
    else:
        runs = ctx.lowpass(np.array(ctx.run_all([merge_conditions(current, to_conditions(float(p))) for p in mids])))
    x = np.concatenate([grid, mids])
    traces = np.concatenate([np.asarray(preds), runs])
    y = np.concatenate([sse, _sse_on(runs, meas, valid)])
    order = np.argsort(x, kind="stable")
    x, y, traces = x[order], y[order], traces[order]
    b = int(np.argmin(y))
    c = min(max(b, 1), len(x) - 2)  # centre of the three points (at a bound: its neighbour)
    lo, hi = (x[c - 1], x[c + 1]) if b == c else ((x[0], x[1]) if b == 0 else (x[-2], x[-1]))
    p = _quartic_min(x[c - 1 : c + 2], traces[c - 1 : c + 2][:, valid], meas[valid], lo, hi)
    if p == x[b]:
        return float(p)
    if linear is not None:
        pred = ctx.lowpass(np.asarray(linear(np.array([p]))[0], float))
    else:
        pred = ctx.lowpass(ctx.run(merge_conditions(current, to_conditions(p))))
    return float(p) if float(np.sum((meas[valid] - pred[valid]) ** 2)) <= sse[g] else float(grid[g])


def _quartic_min(x3: np.ndarray, traces3: np.ndarray, measured: np.ndarray, lo: float, hi: float) -> float:
    """Minimiser over ``[lo, hi]`` of the SSE of a trace interpolated quadratically in ``x``.

    The trace through the three ``(x3[i], traces3[i])`` is ``P1 + u D1 + u^2 D2`` with
    ``u = x - x3[1]`` (Newton's divided differences); its squared error to ``measured`` is a
    quartic in ``u``, minimised at a real root of its cubic derivative or an end point.

    Parameters
    ----------
    x3 : ndarray (3,)
        Increasing parameter values, in the parameter's unit.
    traces3 : ndarray (3, m)
        The trace at each of them [kW] (the compared seconds only).
    measured : ndarray (m,)
        The measured trace [kW] (same seconds).
    lo, hi : float
        Search interval (inside ``[x3[0], x3[2]]``), in the parameter's unit.

    Returns
    -------
    float
        The minimising parameter value, in its unit (``lo`` or ``hi`` exactly at an end).
    """
    x0, x1, x2 = (float(v) for v in x3)
    t0, t1, t2 = traces3
    d01 = (t1 - t0) / (x1 - x0)
    d12 = (t2 - t1) / (x2 - x1)
    d2 = (d12 - d01) / (x2 - x0)  # second divided difference
    d1 = d01 + d2 * (x1 - x0)  # first derivative at x1
    r = measured - t1
    rr, r1, r2 = r @ r, r @ d1, r @ d2
    a11, a12, a22 = d1 @ d1, d1 @ d2, d2 @ d2
    # SSE(u) = rr - 2 r1 u + (a11 - 2 r2) u^2 + 2 a12 u^3 + a22 u^4
    coef = np.array([a22, 2 * a12, a11 - 2 * r2, -2 * r1, rr])
    u_lo, u_hi = float(lo) - x1, float(hi) - x1
    inner = [float(z.real) for z in np.roots(np.polyder(coef))
             if abs(z.imag) <= 1e-9 * max(1.0, abs(z.real)) and u_lo < z.real < u_hi]
    ends = {u_lo: float(lo), u_hi: float(hi)}
    if u_lo < 0.0 < u_hi:
        ends[0.0] = x1
    u = min(list(ends) + inner, key=lambda v: np.polyval(coef, v))
    return ends.get(u, x1 + u)


# ----------------------------------------------------------------------------- evidence helpers

def _corr(a: np.ndarray, b: np.ndarray) -> float:
    a = a - a.mean()
    b = b - b.mean()
    d = np.sqrt(np.dot(a, a) * np.dot(b, b))
    return float(np.dot(a, b) / d) if d > 0 else 0.0


def _speed_bands(ctx: FitContext, delta: np.ndarray) -> dict:
    """Mean effect [kW] at standstill, below 50 km/h and above 80 km/h."""
    v = ctx.speed_mps
    out = {}
    for label, m in (("standstill", v < 0.1), ("urban", (v >= 0.1) & (v < 13.9)), ("highway", v >= 22.2)):
        m = m & ctx.valid
        out[label] = float(delta[m].mean()) if m.any() else float("nan")
    return out


def _fmt_kw(x: float) -> str:
    return "n/a" if not np.isfinite(x) else f"{x:+.2f} kW"


# ----------------------------------------------------------------------------- the effects

class Effect:
    """Base class: one named missing effect.

    ``rank_weight`` scales the held-out gain when candidates are ranked: effects
    with many parameters (a grade profile) must beat one-parameter effects clearly.
    ``evidence_is_heldout_sse``: the effect's evidence is its held-out squared error alone, so
    the search may leave a hopeless fit unrefined (:attr:`FitContext.coarse_above_sse`).
    """

    name: str = ""
    rank_weight: float = 1.0
    evidence_is_heldout_sse: bool = True

    def applicable(self, ctx: FitContext) -> bool:
        return True

    def fit(self, ctx: FitContext, current: dict, current_pred: np.ndarray) -> EffectFit:
        raise NotImplementedError

    def plausible(self, fit: EffectFit, ctx: FitContext | None = None,
                  residual_kw: np.ndarray | None = None) -> tuple[bool, str]:
        """Whether the fitted effect shows its physical signature (and why not).

        The base class accepts every fit.

        Parameters
        ----------
        fit : EffectFit
            The effect fitted on top of the current model.
        ctx : FitContext, optional
            The recording; without it (or ``residual_kw``) only the parameter checks apply.
        residual_kw : ndarray, optional
            Residual measured - simulated of the current model with the other accepted effects
            refitted [kW], which this effect is to explain.

        Returns
        -------
        ok : bool
            The fit shows the signature.
        why : str
            What was checked (or why it failed), for the candidate table.
        """
        return True, ""

    def explain(self, fit: EffectFit, ctx: FitContext, residual_kw: np.ndarray) -> str:
        raise NotImplementedError


def band_signature(ctx: FitContext, delta_kw: np.ndarray, residual_kw: np.ndarray,
                   min_seconds: int = 60, ratio: float = 0.3,
                   required: tuple[str, ...] = (), check_top: bool = True) -> tuple[bool, str]:
    """Check an effect's speed signature against the residual.

    Speed bands: standstill, below 50 km/h, above 80 km/h (each needing ``min_seconds``).  In
    the band where the re-simulated effect is largest, and in the ``required`` bands (e.g.
    standstill for an HVAC load, whose signature is to be present there), the residual must
    have the effect's sign and at least ``ratio`` of its size: an effect that lives at
    standstill cannot explain a residual that vanishes there.

    Parameters
    ----------
    ctx : FitContext
        The recording (speed [m/s] and valid seconds).
    delta_kw : ndarray
        Change of the simulated channel the fitted effect makes [kW].
    residual_kw : ndarray
        Residual the effect is to explain [kW].
    min_seconds : int, optional
        Valid seconds a speed band needs to be checked [s].
    ratio : float, optional
        Smallest fraction of the effect's band mean the residual's band mean must reach [-].
    required : tuple of str, optional
        Bands always checked (``"standstill"``, ``"urban"``, ``"highway"``).
    check_top : bool, optional
        Also check the band where the effect is largest.

    Returns
    -------
    ok : bool
        The residual shows the signature (``True`` when no band has enough seconds).
    why : str
        The mismatching band, or ``""``.
    """
    d_b = _speed_bands(ctx, delta_kw)
    r_b = _speed_bands(ctx, residual_kw)
    counts = {"standstill": int(np.sum(ctx.valid & (ctx.speed_mps < 0.1))),
              "urban": int(np.sum(ctx.valid & (ctx.speed_mps >= 0.1) & (ctx.speed_mps < 13.9))),
              "highway": int(np.sum(ctx.valid & (ctx.speed_mps >= 22.2)))}
    bands = [b for b in d_b if counts[b] >= min_seconds and np.isfinite(d_b[b])]
    if not bands:
        return True, ""
    top_band = max(bands, key=lambda b: abs(d_b[b]))
    for b in bands:
        if (check_top and b == top_band) or b in required:
            if r_b[b] * np.sign(d_b[b]) < ratio * abs(d_b[b]):
                return False, (f"signature mismatch {b}: the effect adds {d_b[b]:+.2f} kW there but the "
                               f"residual is {r_b[b]:+.2f} kW")
    return True, ""


def edge_or_range(fit: EffectFit, param: str, physical: tuple[float, float] | None) -> tuple[bool, str]:
    """A fit on a bound of its search range, or outside the physical range, is no evidence.

    Parameters
    ----------
    fit : EffectFit
        The fitted effect (its ``at_edge`` flag and ``parameters``).
    param : str
        Name of the scalar parameter checked (a key of ``fit.parameters``; unit in the name).
    physical : tuple of float or None
        ``(low, high)`` physically possible range of the parameter, in its unit; ``None``: no
        range check.

    Returns
    -------
    ok : bool
        The parameter is inside its search range and its physical range.
    why : str
        Why not, or ``""``.
    """
    value = float(fit.parameters[param])
    if fit.at_edge:
        return False, f"{param} = {value:g} lies on the bound of its search range: stopped by the bound, not the data"
    if physical is not None and not (physical[0] <= value <= physical[1]):
        return False, f"{param} = {value:g} is outside its physical range {physical[0]:g}-{physical[1]:g}"
    return True, ""


class _Scalar(Effect):
    """An effect with one scalar parameter mapped to one run condition.

    ``grid`` is the search range (its end points are the bounds: a fit stopped there is
    rejected), ``physical`` the range of values the effect can physically take.
    """

    def plausible(self, fit, ctx=None, residual_kw=None):
        ok, why = edge_or_range(fit, self.param, self.physical)
        if not ok or ctx is None or residual_kw is None:
            return ok, why
        return band_signature(ctx, fit.detail["delta_kw"], residual_kw)

    param: str = ""
    unit: str = ""
    grid: tuple[float, ...] = ()
    null: float = 0.0
    physical: tuple[float, float] | None = None

    def conditions_for(self, value: float) -> dict:
        return {self.param: float(value)}

    def fit(self, ctx, current, current_pred):
        sf = fit_scalar(ctx, self.name, list(self.grid), self.conditions_for, current, null=self.null)
        return EffectFit(self.name, {self.param: round(sf.best, 4)}, self.conditions_for(sf.best), sf.predicted_kw,
                         sf.cv_sse, sf.fold_sse, {"delta_kw": sf.predicted_kw - current_pred},
                         heldout_sq=sf.heldout_sq, fold_params=sf.fold_params, at_edge=sf.at_edge)


#: standstill seconds (with the neighbouring +-``STANDSTILL_MARGIN_S`` also stopped) from which
#: an HVAC load is measured directly, when a recording has at least ``MIN_STANDSTILL_S`` of them
STANDSTILL_MARGIN_S = 2
MIN_STANDSTILL_S = 60
#: sensor time constants a standstill second must be away from driving: a first-order sensor
#: still shows exp(-3) = 5 % of the traction or regeneration power of the last second of driving
STANDSTILL_TAU_MULT = 3.0


def standstill_margin_s(sensor_tau_s: float) -> int:
    """Stopped seconds required either side of a standstill second [s].

    At least ``STANDSTILL_MARGIN_S``, and ``STANDSTILL_TAU_MULT`` sensor time constants: within
    them the measured channel still carries the smeared power of the driving before the stop
    (where the model's regeneration, not its base load, decides the residual).

    Parameters
    ----------
    sensor_tau_s : float
        First-order time constant of the measured channel's sensor [s].

    Returns
    -------
    int
        The margin [s].
    """
    return max(STANDSTILL_MARGIN_S, int(np.ceil(STANDSTILL_TAU_MULT * max(float(sensor_tau_s), 0.0))))


def standstill_core(ctx: FitContext) -> np.ndarray:
    """Valid seconds stopped with :func:`standstill_margin_s` stopped seconds either side [bool].

    Parameters
    ----------
    ctx : FitContext
        The recording (speed [m/s], valid seconds, sensor time constant [s]).

    Returns
    -------
    ndarray of bool
        Per second: valid, and speed below 0.1 m/s over the whole margin around it.
    """
    from scipy.ndimage import maximum_filter1d

    width = 2 * standstill_margin_s(ctx.sensor_tau_s) + 1
    got = ctx._standstill
    if got is None or got[0] is not ctx.valid or got[1] is not ctx.speed_mps or got[2] != width:
        stop = ctx.valid & (maximum_filter1d(np.asarray(ctx.speed_mps, float), width, mode="nearest") < 0.1)
        got = ctx._standstill = (ctx.valid, ctx.speed_mps, width, stop)
    return got[3].copy()


def _loglik_gain(ctx: FitContext, cur_sse: float, new_sse: float) -> float:
    """Held-out log-likelihood gain ``(n_eff / 2) ln(cur / new)`` of the smoothed residual [-]."""
    if cur_sse <= 0 or new_sse <= 0:
        return 0.0
    return 0.5 * float(ctx.n_eff) * float(np.log(cur_sse / new_sse))


def standstill_evidence(ctx: FitContext, residual_kw: np.ndarray, stop: np.ndarray,
                        fold_delta_kw: list[np.ndarray]) -> float:
    """Held-out log-likelihood gain of a load on the standstill seconds alone [-].

    Stopped, an electric vehicle's battery supplies only its auxiliaries: the standstill
    residual measures a missing load directly, with the low noise of a stopped vehicle, where
    the smoothed residual of the whole trip (the shape score) mixes it with every driving
    miss.  Each fold's load (fitted without that fold) predicts the fold's standstill seconds;
    the gain is ``(n_eff / 2) ln(SSE_0 / SSE_load)`` (Gaussian, ``n_eff`` the AR(1)-effective
    size of the standstill residual, :func:`fastsim_panel.diagnosis.locate.ar1_effective_n`).
    It is negative when the stopped battery power does not show the load.

    Parameters
    ----------
    ctx : FitContext
        The recording (its folds and valid seconds).
    residual_kw : ndarray
        Residual measured - simulated of the current model [kW].
    stop : ndarray of bool
        The standstill seconds (:func:`standstill_core`).
    fold_delta_kw : list of ndarray
        Per fold, the change of the simulated channel the load fitted without it makes [kW].

    Returns
    -------
    float
        The gain [-]; 0 with fewer than three standstill seconds.
    """
    from fastsim_panel.diagnosis.locate import ar1_effective_n

    stop = stop & ctx.valid
    if int(stop.sum()) < 3 or len(fold_delta_kw) != ctx.n_folds:
        return 0.0
    sse0 = float(np.sum(residual_kw[stop] ** 2))
    sse1 = 0.0
    for k, delta in enumerate(fold_delta_kw):
        st = stop & (ctx.folds == k)
        sse1 += float(np.sum((residual_kw[st] - delta[st]) ** 2))
    if sse0 <= 0 or sse1 <= 0:
        return 0.0
    return 0.5 * ar1_effective_n(residual_kw[stop]) * float(np.log(sse0 / sse1))


def _nnls_normal(gram: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """Non-negative least squares of one or two columns from their normal equations.

    Minimises ``|A x - b|^2`` over ``x >= 0`` given ``gram = A^T A`` and ``rhs = A^T b``: the
    unconstrained solution when it is non-negative, else the best of the one-column solutions
    (clipped at zero) and zero, the only other candidates of the convex problem (its KKT points).

    Parameters
    ----------
    gram : ndarray (k, k)
        ``A^T A`` of the columns (k = 1 or 2), in their units squared.
    rhs : ndarray (k,)
        ``A^T b``.

    Returns
    -------
    ndarray (k,)
        The non-negative coefficients.
    """
    k = len(rhs)
    if k == 2:
        det = gram[0, 0] * gram[1, 1] - gram[0, 1] * gram[1, 0]
        if det > 0:
            x0 = (gram[1, 1] * rhs[0] - gram[0, 1] * rhs[1]) / det
            x1 = (gram[0, 0] * rhs[1] - gram[1, 0] * rhs[0]) / det
            if x0 >= 0 and x1 >= 0:
                return np.array([x0, x1])
    elif k != 1:
        raise ValueError(f"_nnls_normal solves one or two columns, got {k}")
    best, best_obj = np.zeros(k), 0.0
    for j in range(k):
        if gram[j, j] > 0 and rhs[j] > 0:
            obj = -0.5 * rhs[j] * rhs[j] / gram[j, j]  # 1/2 x^T G x - h^T x at x_j = h_j / G_jj
            if obj < best_obj:
                best, best_obj = np.zeros(k), obj
                best[j] = rhs[j] / gram[j, j]
    return best


class HvacLoad(_Scalar):
    """An auxiliary (heating / air-conditioning) load: constant, or decaying after a cold start.

    Two shapes of the load ``aux(t)`` [kW], both linear in their amplitudes:

    * constant, ``aux(t) = P_ss`` (air conditioning, a warm cabin);
    * warm-up, ``aux(t) = P_ss + P_0 exp(-t / tau)``: a heater working hard while the cabin
      heats up, then holding it (a first-order cabin, the lumped cabin of the thermal model,
      :mod:`fastsim_panel.thermal`, whose HVAC pulls the cabin to its set-point with a time
      constant ``cab_pull_time_s``, 600 s).  ``tau`` is fitted on ``TAU_GRID_S``, a doubling
      grid from a quarter to twice that pull time.

    The constant is fitted on a simulated grid (:func:`fit_scalar`); the warm-up amplitudes
    (battery channel only: an engine heats its cabin from its coolant) by non-negative least
    squares on the battery's response to a 1 kW auxiliary load (one simulation; an auxiliary
    load reaches the battery linearly), and the fitted load series re-simulated.  When a
    battery-power recording stops for at least ``MIN_STANDSTILL_S`` seconds the load is fitted on
    those seconds only: stopped, an electric vehicle's battery supplies nothing but the
    auxiliaries, so the standstill residual measures the missing load directly, while a trip-wide
    fit would also absorb speed-dependent misses (winter rolling resistance, drivetrain losses)
    that other effects model; the shape is then chosen by its held-out error on the stops (a
    warm-up needs at least ``MIN_STANDSTILL_S / 4`` stopped seconds both inside and after its
    time constant).  With fewer stops the load is fitted on all seconds, smoothed, and the shape
    chosen by its held-out log-likelihood on all seconds plus that on the stops.

    Evidence beyond the shape score: :func:`standstill_evidence` (``detail`` key
    ``standstill_loglik_gain``), the held-out gain of the load on the standstill seconds.
    ``aux_kw`` (the reported parameter) is the load's mean over the trip [kW].
    """

    name = "hvac_load"
    param = "aux_kw"
    #: its evidence adds the standstill gain to the held-out SSE's: never left unrefined
    evidence_is_heldout_sse = False
    grid = (0.0, 0.4, 0.8, 1.2, 1.8, 2.5, 3.5, 5.0, 7.0)
    #: warm-up time constants tried [s]: 1/4 .. 2 x the thermal model's cabin pull time (600 s)
    TAU_GRID_S = (150.0, 300.0, 600.0, 1200.0)
    #: mean load [kW] beyond the search range of the constant load (its 7 kW bound)
    physical = (0.0, 7.0)

    def fit(self, ctx, current, current_pred):
        stop = standstill_core(ctx)
        # battery power only: an idling engine's fuel also carries the calibrated idle fuel rate
        # and its idle efficiency, which the standstill residual cannot tell from an HVAC load
        use_stop = not ctx.has_engine and int(stop.sum()) >= MIN_STANDSTILL_S
        linear = None
        if not ctx.has_engine:  # the battery's response to a 1 kW auxiliary load [kW per kW]
            unit = ctx.run(merge_conditions(current, {"aux_kw": 1.0})) - current_pred
            linear = self._linear_grid(ctx, current, current_pred, unit)
        sf = fit_scalar(ctx, self.name, list(self.grid), self.conditions_for, current,
                        select=stop if use_stop else None, null=self.null, traces=linear)
        const = EffectFit(self.name, {self.param: round(sf.best, 4)}, self.conditions_for(sf.best),
                          sf.predicted_kw, sf.cv_sse, sf.fold_sse,
                          {"delta_kw": sf.predicted_kw - current_pred, "from_standstill": use_stop},
                          heldout_sq=sf.heldout_sq, fold_params=sf.fold_params, at_edge=sf.at_edge)
        if ctx.has_engine:  # an engine's cabin heat comes from its coolant, not from an electric load
            return const
        r = ctx.measured_kw - current_pred
        const.detail["standstill_loglik_gain"] = standstill_evidence(
            ctx, r, stop, [p * unit for p in const.fold_params])
        r_lp = ctx.lowpass(r)
        valid = ctx.valid
        t = np.asarray(ctx.time_s, float) - float(ctx.time_s[0])

        # the rows that fit a shape (the stops, or all seconds smoothed), their fold, the valid and
        # the stopped valid seconds with their folds: fixed for every shape tried
        n_folds = ctx.n_folds
        fit_rows = (stop & valid) if use_stop else valid
        fit_fold = ctx.folds[fit_rows]
        b_fit = (r if use_stop else r_lp)[fit_rows]
        n_train = len(b_fit) - np.bincount(fit_fold, minlength=n_folds)[:n_folds]
        i_valid = np.flatnonzero(valid)
        f_valid = ctx.folds[i_valid]
        i_stop = np.flatnonzero(valid & stop)
        f_stop = ctx.folds[i_stop]
        r_lp_valid, r_stop = r_lp[i_valid], r[i_stop]
        unit_lp = ctx.lowpass(unit)
        # the constant column's share of every warm-up shape [1, exp(-t / tau)], once per fit:
        # its fitting rows, its sums per fold (one-hot product) and its values where scored
        one_hot = (fit_fold[None, :] == np.arange(n_folds)[:, None]).astype(float)
        a0_fit = (unit if use_stop else unit_lp)[fit_rows]
        g00, h0 = float(a0_fit @ a0_fit), float(a0_fit @ b_fit)
        g00_fold, h0_fold = one_hot @ (a0_fit * a0_fit), one_hot @ (a0_fit * b_fit)
        unit_lp_valid, unit_stop = unit_lp[i_valid], unit[i_stop]
        n_train_ok = n_train >= 2

        def fold_sums(x):  # sum of x per fold over the fitting rows
            return np.bincount(fit_fold, weights=x, minlength=n_folds)[:n_folds]

        def scored_warmup(shape, full=True):
            """:func:`scored` of a shape ``[1, exp(-t / tau)]``: only the decay column is new.

            Without ``full``, fitted on the stops, the score only (the held-out stops' error:
            the smoothed columns and the held-out errors of all seconds are not needed for it).
            """
            e1 = shape[:, 1] * unit
            e1_lp = ctx.lowpass(e1) if full or not use_stop else None
            a1_fit = (e1 if use_stop else e1_lp)[fit_rows]
            prods = np.stack([a0_fit * a1_fit, a1_fit * a1_fit, a1_fit * b_fit])
            g01, g11, h1 = prods.sum(axis=1)
            g01_f, g11_f, h1_f = prods @ one_hot.T  # (3, n_folds): each fold's own sums
            # each fold's 2 x 2 normal equations solved at once (_nnls_normal's interior solution,
            # the same operations); a fold whose solution leaves the bounds goes through it
            g00_k, a_k, g11_k = g00 - g00_fold, g01 - g01_f, g11 - g11_f
            h0_k, h1_k = h0 - h0_fold, h1 - h1_f
            det = g00_k * g11_k - a_k * a_k
            with np.errstate(divide="ignore", invalid="ignore"):
                x0 = (g11_k * h0_k - a_k * h1_k) / det
                x1 = (g00_k * h1_k - a_k * h0_k) / det
            inside = n_train_ok & (det > 0) & (x0 >= 0) & (x1 >= 0)
            coef = np.zeros((n_folds, 2))
            coef[inside, 0], coef[inside, 1] = x0[inside], x1[inside]
            for k in np.flatnonzero(n_train_ok & ~inside):
                coef[k] = _nnls_normal(np.array([[g00_k[k], a_k[k]], [a_k[k], g11_k[k]]]), np.array([h0_k[k], h1_k[k]]))
            c0, c1 = coef[:, 0], coef[:, 1]
            if not full and use_stop:
                d = r_stop - (unit_stop * c0[f_stop] + e1[i_stop] * c1[f_stop])
                return float(d @ d), None, None, None, None, None
            e = r_lp_valid - (unit_lp_valid * c0[f_valid] + e1_lp[i_valid] * c1[f_valid])
            heldout_sq = np.zeros(len(r))
            heldout_sq[i_valid] = e * e
            fold_sse = np.bincount(f_valid, weights=e * e, minlength=n_folds)[:n_folds]
            d = r_stop - (unit_stop * c0[f_stop] + e1[i_stop] * c1[f_stop])
            stop_sse = float(d @ d)
            fold_params = c0 + float(np.mean(shape[i_valid, 1])) * c1
            fold_load = np.column_stack([unit, e1]) @ coef.T
            fold_delta = list(fold_load.T)
            if use_stop:
                score = stop_sse
            else:
                score = -(_loglik_gain(ctx, cur_sse, float(fold_sse.sum()))
                          + standstill_evidence(ctx, r, stop, fold_delta))
            coef_all = (_nnls_normal(np.array([[g00, g01], [g01, g11]]), np.array([h0, h1]))
                        if len(b_fit) >= 2 else np.zeros(2))
            return score, coef_all, fold_sse, heldout_sq, fold_params, fold_delta

        def scored(shape, full=True):
            """Held-out errors of a shape: the smoothed residual, and the standstill seconds.

            Each fold's amplitudes are the non-negative least squares of the fold's training
            rows, from their normal equations (:func:`_nnls_normal`: one or two columns; each
            fold's sums are the fitting rows' sums less the fold's own).
            """
            if shape.shape[1] == 2:
                return scored_warmup(shape, full)
            cols = shape * unit[:, None]
            cols_lp = ctx.lowpass(cols.T).T  # one moving mean of every column
            a_fit = (cols if use_stop else cols_lp)[fit_rows]
            n_col = a_fit.shape[1]
            gram = a_fit.T @ a_fit
            rhs = a_fit.T @ b_fit
            g_fold = np.empty((n_folds, n_col, n_col))
            for i in range(n_col):
                for j in range(i, n_col):
                    g_fold[:, i, j] = g_fold[:, j, i] = fold_sums(a_fit[:, i] * a_fit[:, j])
            h_fold = np.column_stack([fold_sums(a_fit[:, i] * b_fit) for i in range(n_col)])
            coef = np.zeros((n_folds, n_col))
            for k in range(n_folds):
                if n_train[k] >= n_col:
                    coef[k] = _nnls_normal(gram - g_fold[k], rhs - h_fold[k])
            pred_lp = cols_lp[i_valid] @ coef.T  # each fold's smoothed load on the valid seconds
            e = r_lp_valid - pred_lp[np.arange(len(i_valid)), f_valid]  # held out: its own fold's
            heldout_sq = np.zeros(len(r))
            heldout_sq[i_valid] = e * e
            fold_sse = np.bincount(f_valid, weights=e * e, minlength=n_folds)[:n_folds]
            fold_load = cols @ coef.T
            d = r_stop - fold_load[i_stop, f_stop]
            stop_sse = float(d @ d)
            fold_params = np.mean((shape[i_valid] @ coef.T), axis=0)
            fold_delta = list(fold_load.T)
            # the shape is chosen on the seconds that fit it (held-out stops), or, fitted on all
            # seconds, by its held-out log-likelihood on all seconds and on the stops together
            if use_stop:
                score = stop_sse
            else:
                score = -(_loglik_gain(ctx, cur_sse, float(fold_sse.sum()))
                          + standstill_evidence(ctx, r, stop, fold_delta))
            coef_all = _nnls_normal(gram, rhs) if len(b_fit) >= n_col else np.zeros(n_col)
            return score, coef_all, fold_sse, heldout_sq, fold_params, fold_delta

        cur_sse = float(np.sum(r_lp[valid] ** 2))
        const_score = scored(np.ones((len(t), 1)))[0]
        if not use_stop:  # the constant as fitted (simulated grid), scored the same way
            const_score = -(_loglik_gain(ctx, cur_sse, const.cv_sse) + const.detail["standstill_loglik_gain"])
        t_stop = np.sort(t[stop])

        def at_tau(tau, full=False):
            n_before = int(np.searchsorted(t_stop, tau))  # stopped seconds with t < tau
            if use_stop and min(n_before, len(t_stop) - n_before) < MIN_STANDSTILL_S // 4:
                return None  # the stops cannot tell a decay of this time constant from a constant
            shape = np.empty((len(t), 2))
            shape[:, 0] = 1.0
            np.exp(-t / tau, out=shape[:, 1])
            score, *rest = scored(shape, full)
            return (score, tau, shape, *rest)

        best = None
        for tau in self.TAU_GRID_S:
            cand = at_tau(tau)
            if cand is not None and (best is None or cand[0] < best[0]):
                best = cand
        if best is None or best[0] >= const_score:
            return const
        best = self._refine_tau(at_tau, best)
        if best[3] is None:  # scored only: the rest of the chosen tau's fit (the same numbers)
            best = at_tau(best[1], full=True)
        _, tau, shape, coef, fold_sse, heldout_sq, fold_params, fold_delta = best
        cv = float(fold_sse.sum())
        load = shape @ coef
        mean_kw = float(np.mean(load[valid])) if valid.any() else float(coef[0])
        cond = {"aux_kw": load}
        pred = ctx.run(merge_conditions(current, cond))
        params = {self.param: round(mean_kw, 4), "steady_kw": round(float(coef[0]), 4),
                  "warmup_extra_kw": round(float(coef[1]), 4), "warmup_tau_s": round(float(tau), 1),
                  "shape": "warm-up: P_ss + P_0 exp(-t / tau)"}
        return EffectFit(self.name, params, cond, pred, cv, fold_sse,
                         {"delta_kw": pred - current_pred, "from_standstill": use_stop,
                          "standstill_loglik_gain": standstill_evidence(ctx, r, stop, fold_delta)},
                         heldout_sq=heldout_sq, fold_params=fold_params, at_edge=False)

    #: largest departure [kW] of the simulated battery power at the top of the grid from the line
    #: through the current model and its 1 kW response for the grid to be taken as linear (float
    #: rounding leaves 1e-14 kW on the BMW i3 corpus trips; a limit the load reaches, far more)
    LINEAR_TOL_KW = 1e-9

    def _linear_grid(self, ctx, current, current_pred, unit):
        """The battery channel on the load grid, ``current_pred + aux * unit``, when it is linear.

        An auxiliary load is drawn from the battery on top of the drive (FASTSim's
        ``ess_kw_out = mc_elec_kw_in + aux_kw``), so the battery power is linear in the load
        unless the load reaches a limit (the battery's discharge power, its charge acceptance
        full, the regenerative braking it takes).  The top of the grid is simulated; when it
        lies on the line through the current model and its 1 kW response (``unit``, within
        ``LINEAR_TOL_KW`` at every second), the other loads of the search range (the grid, the
        refinement, the fitted load) are that line instead of simulations; else ``None`` (every
        load simulated).

        Parameters
        ----------
        ctx : FitContext
            The recording.
        current : dict
            Run conditions of the current model.
        current_pred : ndarray
            Its simulated channel [kW].
        unit : ndarray
            Simulated channel with 1 kW more auxiliary load, minus ``current_pred`` [kW per kW].

        Returns
        -------
        callable or None
            ``traces(values) -> list of ndarray`` [kW] for :func:`fit_scalar`, or ``None``.
        """
        top = float(max(self.grid))
        exact = {0.0: current_pred, top: ctx.run(merge_conditions(current, self.conditions_for(top)))}
        if not np.max(np.abs(exact[top] - (current_pred + top * unit))) <= self.LINEAR_TOL_KW:
            return None

        def traces(values):
            return [exact[float(p)] if float(p) in exact else current_pred + float(p) * unit for p in values]
        return traces

    def _refine_tau(self, at_tau, best):
        """The warm-up time constant refined between the grid neighbours of the grid's best.

        A grid tau off the true one by a factor 1.5 leaves a decaying misfit of about a tenth
        of the warm-up excess (``4 exp(-t / 200)`` fitted as ``exp(-t / 300)``: +-0.4 kW over the
        first 20 minutes) that other effects then take (a grade profile's climb and descent, an
        air density).  The same held-out score is minimised over ``log(tau)`` by a bounded
        scalar search (Brent; :func:`scipy.optimize.minimize_scalar`) inside the bracket of the
        grid neighbours, so the refinement cannot leave the grid's range.

        Parameters
        ----------
        at_tau : callable
            ``tau [s] -> (score, tau, shape, coef, fold_sse, heldout_sq, fold_params, fold_delta)``
            or ``None`` where the stops cannot tell that ``tau``.
        best : tuple
            The grid's best, as ``at_tau`` returns it.

        Returns
        -------
        tuple
            The refined best (the grid's best when no refinement scores better).
        """
        from scipy.optimize import minimize_scalar

        grid = list(self.TAU_GRID_S)
        i = grid.index(best[1])
        lo, hi = grid[max(i - 1, 0)], grid[min(i + 1, len(grid) - 1)]
        if lo >= hi:
            return best
        memo = {}

        def obj(log_tau):
            cand = at_tau(float(np.exp(log_tau)))
            memo[log_tau] = cand
            # a finite penalty where the stops cannot tell the decay (Brent's parabola needs numbers)
            return best[0] + 1e6 * (1.0 + abs(best[0])) if cand is None else cand[0]

        res = minimize_scalar(obj, bounds=(np.log(lo), np.log(hi)), method="bounded",
                              options={"xatol": 0.05, "maxiter": 12})
        cand = memo.get(res.x)
        if cand is not None and cand[0] < best[0]:
            return cand
        return best

    def plausible(self, fit, ctx=None, residual_kw=None):
        """A load inside its search range that is present at standstill, as in the residual.

        :func:`edge_or_range`, then :func:`band_signature` with the standstill band required
        (a load the same at every speed has no other distinct band).

        Parameters
        ----------
        fit : EffectFit
            The effect fitted on top of the current model.
        ctx : FitContext, optional
            The recording; without it (or ``residual_kw``) only the parameter checks apply.
        residual_kw : ndarray, optional
            Residual measured - simulated of the current model with the other accepted effects
            refitted [kW], which this effect is to explain.

        Returns
        -------
        ok : bool
            The fit shows the signature.
        why : str
            What was checked (or why it failed), for the candidate table.
        """
        ok, why = edge_or_range(fit, self.param, self.physical)
        if not ok or ctx is None or residual_kw is None:
            return ok, why
        # a load the same at every speed: only its standstill presence is a distinct signature
        return band_signature(ctx, fit.detail["delta_kw"], residual_kw, required=("standstill",),
                              check_top=False)

    def explain(self, fit, ctx, residual_kw):
        bands = _speed_bands(ctx, residual_kw)
        moving = ctx.valid & (ctx.speed_mps >= 0.1)
        moving_kw = float(residual_kw[moving].mean()) if moving.any() else float("nan")
        p = fit.parameters
        if "warmup_tau_s" in p:
            what = (f"a climate load settling after the start (the cabin brought to its set-point): {p['steady_kw'] + p['warmup_extra_kw']:.2f} kW "
                    f"at the start, decaying with a {p['warmup_tau_s']:.0f} s time constant to {p['steady_kw']:.2f} kW "
                    f"(trip mean {p['aux_kw']:.2f} kW)")
            spread = "largest at the start and decaying with time, whatever the speed"
        else:
            what = f"an auxiliary (heating / air-conditioning) load of {p['aux_kw']:.2f} kW"
            spread = "spread evenly over the whole trip"
        return (f"left out: {what}. Evidence: the residual is an offset present at standstill "
                f"({_fmt_kw(bands['standstill'])} while stopped, {_fmt_kw(moving_kw)} while moving), {spread}, "
                f"so it scales with time rather than distance or speed -> hvac_load.")


class AddedMass(_Scalar):
    """Extra mass (passengers, cargo): ``added_mass_kg`` [kg] on top of the vehicle's test mass.

    Signature: power ~ m (a + g Crr) v, concentrated in accelerations.
    """

    name = "added_mass"
    param = "added_mass_kg"
    grid = (0.0, 100.0, 200.0, 350.0, 500.0, 700.0, 1000.0)

    def explain(self, fit, ctx, residual_kw):
        accel = np.gradient(ctx.speed_mps)
        acc = ctx.valid & (accel > 0.3)
        cruise = ctx.valid & (np.abs(accel) < 0.1) & (ctx.speed_mps > 5)
        r_acc = float(residual_kw[acc].mean()) if acc.any() else float("nan")
        r_cru = float(residual_kw[cruise].mean()) if cruise.any() else float("nan")
        c = _corr(residual_kw[ctx.valid], fit.detail["delta_kw"][ctx.valid])
        return (f"left out: {fit.parameters['added_mass_kg']:.0f} kg of extra mass (passengers, cargo). "
                f"Evidence: the residual is concentrated in accelerations ({_fmt_kw(r_acc)} mean while "
                f"accelerating vs {_fmt_kw(r_cru)} at steady speed), following the inertial power m*a*v "
                f"(correlation {c:.2f} with the re-simulated mass effect) -> added_mass.")


class AirDensity(_Scalar):
    """Air density other than the model's 1.2 kg/m3: ``air_density_kg_per_m3`` [kg/m3].

    Signature: aerodynamic power 1/2 rho Cd A v^3, growing at high speed, absent at standstill.
    """

    name = "air_density"
    param = "air_density_kg_per_m3"
    grid = (0.85, 0.95, 1.05, 1.13, AIR_DENSITY_KG_PER_M3, 1.27, 1.35, 1.45, 1.55)
    null = AIR_DENSITY_KG_PER_M3
    #: dry air p / (R T): 1.39 kg/m3 at -20 degC at sea level, 0.90 kg/m3 at 35 degC and 1500 m
    physical = (0.90, 1.40)

    def explain(self, fit, ctx, residual_kw):
        bands = _speed_bands(ctx, residual_kw)
        rho = fit.parameters["air_density_kg_per_m3"]
        way = "thinner (altitude / heat)" if rho < AIR_DENSITY_KG_PER_M3 else "denser (cold)"
        return (f"left out: {way} air, density {rho:.3f} kg/m3 instead of {AIR_DENSITY_KG_PER_M3}. "
                f"Evidence: the residual grows with speed like v^3 ({_fmt_kw(bands['urban'])} below "
                f"50 km/h, {_fmt_kw(bands['highway'])} above 80 km/h) and is absent at standstill "
                f"({_fmt_kw(bands['standstill'])}) -> air_density.")


class Wind(_Scalar):
    """A trip-mean head- (positive) or tailwind (negative) component: ``headwind_mps`` [m/s].

    Signature: 1/2 rho Cd A ((v + w)^2 - v^2) v ~ v^2 w, aerodynamic, absent at standstill.
    """

    name = "wind"
    param = "headwind_mps"
    grid = (-10.0, -6.0, -3.0, -1.5, 0.0, 1.5, 3.0, 6.0, 10.0)
    #: a trip-mean head- or tailwind component: along a route that turns, the mean component of
    #: even a strong wind (10 m/s, Beaufort 5) is a fraction of it; the 10 m/s bounds of the grid
    physical = (-8.0, 8.0)

    def explain(self, fit, ctx, residual_kw):
        bands = _speed_bands(ctx, residual_kw)
        w = fit.parameters["headwind_mps"]
        kind = "headwind" if w >= 0 else "tailwind"
        return (f"left out: a {kind} of {abs(w):.1f} m/s. Evidence: the residual is aerodynamic "
                f"(~ v^2*w, {_fmt_kw(bands['urban'])} below 50 km/h, {_fmt_kw(bands['highway'])} above "
                f"80 km/h, none at standstill) and fits a speed offset of the air better than a change of "
                f"air density -> wind.")


class RollingResistance(_Scalar):
    """Rolling resistance off by a factor: ``rolling_resistance_factor`` [-] x the vehicle's Crr.

    Signature: power Crr m g v, proportional to speed at all speeds, absent at standstill.
    """

    name = "rolling_resistance"
    param = "rolling_resistance_factor"
    grid = (0.6, 0.8, 0.9, 1.0, 1.1, 1.25, 1.5, 1.8, 2.2)
    null = 1.0

    def explain(self, fit, ctx, residual_kw):
        bands = _speed_bands(ctx, residual_kw)
        f = fit.parameters["rolling_resistance_factor"]
        return (f"left out: rolling resistance {f:.2f} x the vehicle's (tyres, pressure, road surface). "
                f"Evidence: the residual is proportional to speed at all speeds ({_fmt_kw(bands['urban'])} "
                f"below 50 km/h, {_fmt_kw(bands['highway'])} above 80 km/h, none at standstill), not "
                f"concentrated in accelerations or at high speed -> rolling_resistance.")


class ColdStart(Effect):
    """Engine warm-up: simulated with the engine's thermal model from a cold initial temperature.

    When the engine does not (yet) provide a warm-up model, a documented fallback is
    used: an auxiliary load on the engine that decays with cumulative fuel energy,
    ``aux(t) = P0 * exp(-E_fuel(t) / E0)``, which reproduces the lower efficiency of a
    cold engine (more fuel for the same work) through the engine's own efficiency map.
    """

    name = "cold_start"
    temps_c = (-10.0, 0.0, 10.0, 20.0, 30.0, 45.0, 60.0, 70.0, 80.0)
    mass_scales = (0.25, 0.5, 1.0, 2.0)
    p0_grid = (0.0, 1.0, 2.0, 3.5, 5.0, 7.0, 10.0)
    e0_grid_kwh = (0.3, 0.7, 1.5, 3.0)

    def applicable(self, ctx):
        return ctx.has_engine

    def fit(self, ctx, current, current_pred):
        if ctx.thermal_available:
            return self._fit_thermal(ctx, current, current_pred)
        return self._fit_fallback(ctx, current, current_pred)

    def _fit_thermal(self, ctx, current, current_pred):
        """Initial engine temperature x engine thermal mass (warm-up duration), eqs. 29-32."""
        import dataclasses

        base = ctx.thermal_base
        scales = self.mass_scales if base is not None else (1.0,)
        best = None
        for scale in scales:
            extra = {}
            if base is not None:
                extra["thermal_params"] = dataclasses.replace(
                    base, fc_thermal_mass_kj_per_k=base.fc_thermal_mass_kj_per_k * scale)

            def cond(t0, extra=extra):
                return {"thermal": True, "init_temp_c": float(t0), "ambient_temp_c": ctx.ambient_temp_c, **extra}
            sf = fit_scalar(ctx, self.name, list(self.temps_c), cond, current)
            if best is None or sf.cv_sse < best[3]:
                best = (scale, sf.best, sf.predicted_kw, sf.cv_sse, sf.fold_sse, cond(sf.best), sf)
        scale, t0, pred, cv, folds, cnd, sf = best
        params = {"init_temp_c": round(t0, 1), "ambient_temp_c": ctx.ambient_temp_c,
                  "model": "engine thermal model (Validation Report eqs. 29-32)"}
        if base is not None:
            params["engine_thermal_mass_kj_per_k"] = round(base.fc_thermal_mass_kj_per_k * scale, 2)
            params["thermal_params"] = base.name
        return EffectFit(self.name, params, cnd, pred, cv, folds, {"delta_kw": pred - current_pred},
                         heldout_sq=sf.heldout_sq, fold_params=sf.fold_params)

    def _fit_fallback(self, ctx, current, current_pred):
        cum_kwh = np.concatenate([[0.0], np.cumsum(np.maximum(current_pred, 0.0))[:-1]]) / S_PER_H
        best = None
        for e0 in self.e0_grid_kwh:
            shape = np.exp(-cum_kwh / e0)

            def cond(p0, shape=shape):
                return {"aux_kw": float(p0) * shape}
            sf = fit_scalar(ctx, self.name, list(self.p0_grid), cond, current)
            if best is None or sf.cv_sse < best[3]:
                best = (e0, sf.best, sf.predicted_kw, sf.cv_sse, sf.fold_sse, cond(sf.best), sf)
        e0, p0, pred, cv, folds, cnd, sf = best
        params = {"warmup_extra_load_kw": round(p0, 3), "warmup_decay_fuel_kwh": e0,
                  "model": "fallback: engine load decaying with cumulative fuel (no warm-up model in the engine)"}
        return EffectFit(self.name, params, cnd, pred, cv, folds, {"delta_kw": pred - current_pred},
                         heldout_sq=sf.heldout_sq, fold_params=sf.fold_params)

    def explain(self, fit, ctx, residual_kw):
        r = residual_kw.copy()
        r[~ctx.valid] = 0.0
        n = len(r)
        cut = min(300, n // 3)
        early_kwh = float(np.sum(r[:cut])) / S_PER_H
        early_rate = float(np.mean(r[:cut])) if cut else 0.0
        late = ctx.valid.copy()
        late[:cut] = False
        late_rate = float(np.mean(residual_kw[late])) if late.any() else 0.0
        # decay: the re-simulated warm-up excess, first vs second half of the warm-up window
        delta = fit.detail["delta_kw"]
        d_first = float(np.mean(delta[: cut // 2])) if cut >= 2 else 0.0
        d_second = float(np.mean(delta[cut // 2 : cut])) if cut >= 2 else 0.0
        if "init_temp_c" in fit.parameters:
            mass = fit.parameters.get("engine_thermal_mass_kj_per_k")
            what = (f"the engine started cold: fitted initial engine temperature "
                    f"{fit.parameters['init_temp_c']:.0f} degC at {fit.parameters['ambient_temp_c']:.0f} degC ambient"
                    + (f", engine thermal mass {mass:.1f} kJ/K" if mass is not None else "")
                    + ", warm-up simulated with the engine thermal model (eqs. 29-32)")
        else:
            what = (f"the engine started cold: a warm-up excess equivalent to "
                    f"{fit.parameters['warmup_extra_load_kw']:.1f} kW of engine load at key-on, decaying over "
                    f"{fit.parameters['warmup_decay_fuel_kwh']:.1f} kWh of fuel")
        return (f"left out: {what}. Evidence: the excess is concentrated at the start ({early_kwh:+.3f} kWh in the "
                f"first {cut} s, a mean residual of {early_rate:+.2f} kW there against {late_rate:+.2f} kW "
                f"afterwards), decays as fuel is burnt (modelled excess {d_first:+.2f} kW in the first half of "
                f"that window, {d_second:+.2f} kW in the second) and is absent after warm-up -> cold_start.")


class RoadGrade(Effect):
    """Road grade along distance: piecewise-constant grade on fixed-length segments.

    The engine's sensitivity of the source channel to ascent power is measured with
    two simulations at +/- ``probe`` constant grade; the segment grades then solve a
    regularised linear least-squares problem (smoothness penalty on neighbouring
    segments) jointly with nuisance terms (an offset, a cabin warm-up decay;
    :mod:`fastsim_panel.diagnosis.grade`), and the fitted grade is re-simulated.
    """

    name = "road_grade"
    rank_weight = 0.5
    segment_m = 400.0
    probe = 0.02
    smooth = 1.0  # penalty weight on grade differences between neighbouring segments [-]
    max_grade = 0.15
    #: candidate time constants of the cabin warm-up decay among the nuisance terms [s]
    #: (:data:`fastsim_panel.diagnosis.grade.WARMUP_TAUS_S`; empty: offset only)
    warmup_taus_s: tuple[float, ...] = WARMUP_TAUS_S

    def applicable(self, ctx):
        return float(np.sum(ctx.speed_mps)) > 3 * self.segment_m

    def _design(self, ctx, current):
        plus, minus, r0 = ctx.results_all([merge_conditions(current, {"grade": self.probe}),
                                           merge_conditions(current, {"grade": -self.probe}), dict(current)])
        p0 = ctx.channel_of(r0)
        asc_p = np.asarray(plus.ascent_kw, float)
        asc_m = np.asarray(minus.ascent_kw, float)
        ch_p = ctx.channel_of(plus)
        ch_m = ctx.channel_of(minus)
        with np.errstate(divide="ignore", invalid="ignore"):
            s_up = np.where(asc_p > 0.05, (ch_p - p0) / asc_p, 0.0)
            s_dn = np.where(asc_m < -0.05, (ch_m - p0) / asc_m, 0.0)
        # ascent power per unit grade [kW]
        a_unit = asc_p / self.probe
        return p0, s_up, s_dn, a_unit

    def fit(self, ctx, current, current_pred):
        """Fit the profile (:mod:`fastsim_panel.diagnosis.grade`), score its shape, re-simulate it.

        The profile is fitted by ridge least squares jointly with nuisance terms that are not
        grade (fitted, not simulated, not part of the effect): an offset [kW], which takes a
        constant excess (an auxiliary load); a cabin warm-up decay (its time constant chosen
        from ``warmup_taus_s``), which takes a heater's start-up excess; and, for the evidence, a constant grade over the whole trip,
        which is power ~ m g v at every speed, the signature of rolling resistance (or of a
        drivetrain loss) as much as of a steady climb.  The evidence (the held-out scores) is
        the profile's shape: power ~ v * grade changing along the distance (design notes,
        "Diagnosing a mismatch"), its time-weighted mean held at zero.  The profile reported and
        simulated keeps its mean (a real net climb or descent), the offset and the warm-up
        decays staying nuisance terms.

        Parameters
        ----------
        ctx : FitContext
            The recording, its folds and the simulation helpers.
        current : dict
            Run conditions of the model with the effects accepted so far.
        current_pred : ndarray
            The source channel simulated with ``current`` [kW].

        Returns
        -------
        EffectFit
            The fitted profile, its re-simulation and held-out scores.
        """
        p0, s_up, s_dn, a_unit = self._design(ctx, current)
        dist = np.concatenate([[0.0], np.cumsum(0.5 * (ctx.speed_mps[1:] + ctx.speed_mps[:-1]))])
        seg, n_seg = segments_of(dist, self.segment_m)
        r = ctx.measured_kw - p0
        design, _, fold_fits = choose_warmup(
            ProfileDesign(a_unit, s_up, s_dn, seg, n_seg, self.smooth, self.max_grade), r, ctx.time_s, ctx.valid,
            ctx.folds, ctx.n_folds, ctx.lowpass, self.warmup_taus_s, return_fold_fits=True)
        fold_sse, heldout_sq = design.heldout(r, ctx.valid, ctx.folds, ctx.n_folds, ctx.lowpass, fold_fits)
        g, sens, _ = design.fit(r, ctx.valid, zero_mean=False)
        grade_s = g[seg]
        pred = ctx.run(merge_conditions(current, {"grade": grade_s}))
        coarse = ctx.is_coarse(heldout_sq)
        for _ in range(0 if coarse else 2):  # Gauss-Newton refinement around the fitted profile, re-simulated
            lin = a_unit * sens * grade_s
            g_new, sens, _ = design.fit(ctx.measured_kw - pred + lin, ctx.valid, zero_mean=False)
            pred_new = ctx.run(merge_conditions(current, {"grade": g_new[seg]}))
            if np.sum((ctx.measured_kw - pred_new)[ctx.valid] ** 2) >= np.sum((ctx.measured_kw - pred)[ctx.valid] ** 2):
                break
            g, grade_s, pred = g_new, g_new[seg], pred_new
        elev = np.concatenate([[0.0], np.cumsum(grade_s[1:] * np.diff(dist))])
        g_round = [round(float(x), 5) for x in g]  # grade_s is g[seg]: each segment's grade rounded once
        params = {"grade": [g_round[j] for j in seg.tolist()],
                  "elevation_range_m": round(float(elev.max() - elev.min()), 1),
                  "net_elevation_change_m": round(float(elev[-1]), 1),
                  "segment_m": self.segment_m}
        return EffectFit(self.name, params, {"grade": grade_s}, pred, float(fold_sse.sum()), fold_sse,
                         {"delta_kw": pred - current_pred, "elevation_m": elev, "distance_m": float(dist[-1]),
                          "coarse": coarse},
                         heldout_sq=heldout_sq)

    #: largest net climb or descent of a plausible profile, per distance driven [-]
    max_net_grade = 0.015

    def plausible(self, fit: EffectFit, ctx: FitContext | None = None,
                  residual_kw: np.ndarray | None = None) -> tuple[bool, str]:
        """A profile fitted jointly with an offset may climb one way, within a mean grade bound.

        The offset of :meth:`fit` takes a constant excess, so a one-way climb is a real net
        climb (a trip up a valley); a net climb steeper than ``max_net_grade`` on average over
        the whole trip is still a constant excess in disguise.

        Parameters
        ----------
        fit : EffectFit
            The fitted grade profile (``detail``: ``elevation_m`` [m], ``distance_m`` [m]).
        ctx : FitContext, optional
            Unused (the check needs the profile only).
        residual_kw : ndarray, optional
            Residual measured - simulated of the current model with the other accepted effects
            refitted [kW]; unused.

        Returns
        -------
        ok : bool
            The fit shows the signature.
        why : str
            What was checked (or why it failed), for the candidate table.
        """
        elev = fit.detail["elevation_m"]
        d = np.diff(elev)
        up, down = float(d[d > 0].sum()), float(-d[d < 0].sum())
        net = float(elev[-1])
        dist = max(fit.detail.get("distance_m", 0.0), 1.0)
        ok = max(up, down) > 0 and abs(net) <= self.max_net_grade * dist
        why = f"fitted profile climbs {up:.0f} m and descends {down:.0f} m, net {net:+.0f} m over {dist / 1000:.1f} km"
        return ok, why

    def explain(self, fit, ctx, residual_kw):
        g = np.asarray(fit.parameters["grade"])
        moving = ctx.valid & (ctx.speed_mps > 1)
        up = float(np.mean(g[moving] > 0.005)) * 100 if moving.any() else 0.0
        dn = float(np.mean(g[moving] < -0.005)) * 100 if moving.any() else 0.0
        return (f"left out: road grade (a per-second grade series; elevation range "
                f"{fit.parameters['elevation_range_m']:.0f} m, net change {fit.parameters['net_elevation_change_m']:+.0f} m). "
                f"Evidence: the residual is proportional to speed at steady speed and changes sign along the "
                f"distance (uphill on {up:.0f} % of the moving time, downhill on {dn:.0f} %), with more recovered "
                f"or less used energy on the descents -> road_grade.")


def library() -> list[Effect]:
    """All effects, in a fixed order (the greedy search ranks them by the evidence)."""
    return [ColdStart(), HvacLoad(), RoadGrade(), AddedMass(), AirDensity(), Wind(), RollingResistance()]
