"""The numerics every fit shares: grid walks with parabola and quartic refinement, interpolation, NNLS.

A scalar effect is fitted on a grid of parameter values simulated once (:func:`fit_scalar`), walked
outwards from its last fit or from "no effect" only as far as the minima need (:func:`walk_grid`),
and refined by a parabola through the best three grid points, on all seconds by the trace
interpolated quadratically between the grid points and one simulated midpoint (:func:`refine`,
:func:`quartic_min`); the simulated traces are interpolated linearly between grid points
(:func:`interp_trace`) so that each cross-validation fold is fitted on its training seconds and
scored on its held-out seconds without further simulations.  :func:`nnls_normal` solves the
one- or two-column non-negative least squares of the load shapes; :func:`bounded_quadratic_min`
the box-bounded least squares of the vehicle-level terms.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from fastsim_panel.diagnosis.context import FitContext, merge_conditions


def parabola_min(x3: np.ndarray, y3: np.ndarray) -> float:
    """Abscissa of the minimum of the parabola through three points (clamped to their span).

    Parameters
    ----------
    x3, y3 : ndarray
        Three abscissae (parameter values, any unit) and ordinates.

    Returns
    -------
    float
        The minimising abscissa, clamped to ``[x3[0], x3[2]]`` (the middle one for a parabola open downwards).
    """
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


def interp_trace(grid: np.ndarray, preds: np.ndarray, p: float) -> np.ndarray:
    """Simulated trace at parameter ``p`` by linear interpolation between grid traces.

    Parameters
    ----------
    grid : ndarray
        Sorted parameter values, in the parameter's unit.
    preds : ndarray
        The trace at each of them, one row per value [kW].
    p : float
        Parameter value, in its unit.

    Returns
    -------
    ndarray
        The interpolated trace [kW].
    """
    j = min(max(int(np.searchsorted(grid, p)) - 1, 0), len(grid) - 2)
    w = (p - grid[j]) / (grid[j + 1] - grid[j])
    return (1 - w) * preds[j] + w * preds[j + 1]


def sse_rows(preds: np.ndarray, measured: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Squared error over ``mask`` of each row of ``preds`` (one trace per grid value) [kW^2 s].

    Parameters
    ----------
    preds : ndarray
        One trace per row [kW].
    measured : ndarray
        The measured trace [kW].
    mask : ndarray of bool
        Seconds compared.

    Returns
    -------
    ndarray
        The squared error of each row [kW^2 s].
    """
    d = np.asarray(preds)[:, mask] - measured[mask]
    return np.einsum("ij,ij->i", d, d)


def best_of(grid: np.ndarray, sse: np.ndarray) -> float:
    """Grid-and-parabola minimiser of the SSE ``sse`` of each grid point.

    Parameters
    ----------
    grid : ndarray
        Sorted parameter values, in the parameter's unit.
    sse : ndarray
        The squared error at each of them (any unit).

    Returns
    -------
    float
        The grid point of least ``sse``, refined by the parabola through it and its neighbours.
    """
    g = int(np.argmin(sse))
    if 0 < g < len(grid) - 1:
        return parabola_min(grid[g - 1 : g + 2], sse[g - 1 : g + 2])
    return float(grid[g])


def stopped_at_bound(grid: np.ndarray, best: float, fold_params=None, null: float | None = None) -> bool:
    """Whether a scalar fit stopped at a bound of its search range (one that is not ``null``).

    A fit within 5 % of the outermost grid step of a bound stopped there; so did one whose every
    fold fit stopped at the same bound, wherever the full-data refinement landed: the held-out
    fits then have no spread (their interval would have zero width) and the data would take the
    parameter beyond the range.

    Parameters
    ----------
    grid : ndarray
        Sorted search grid (its ends are the bounds), in the parameter's unit.
    best : float
        The parameter fitted on all data.
    fold_params : sequence of float, optional
        The parameter fitted on each fold's training data.
    null : float, optional
        The value of "no effect" (a bound equal to it is no stop).

    Returns
    -------
    bool
    """
    folds = np.asarray(fold_params if fold_params is not None else [], float)
    edges = ((grid[0], 0.05 * (grid[1] - grid[0])), (grid[-1], 0.05 * (grid[-1] - grid[-2])))
    for e, tol in edges:
        if null is not None and abs(e - null) <= tol:
            continue
        if abs(best - e) <= tol or (len(folds) > 1 and bool(np.all(np.abs(folds - e) <= tol))):
            return True
    return False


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
    on the grid, the grid is simulated outwards (:func:`walk_grid`) from the grid point nearest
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
        parameter, :meth:`fastsim_panel.diagnosis.effects.hvac_load.HvacLoad.fit`).
    heldout : bool, optional
        ``False``: only ``best`` and ``predicted_kw`` are wanted (a refit whose held-out evidence
        is taken elsewhere, :func:`fastsim_panel.diagnosis.effects.road_grade.refit_net_climb`): the grid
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
        grid_arr, raw, preds, sse_full = walk_grid(ctx, full, start, to_conditions, current, select,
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
            p_k = best_of(grid_arr, sq_sel @ (select & train))
        else:
            p_k = best_of(grid_arr, sq @ train)
        sq_k = (meas[test] - interp_trace(grid_arr, preds[:, test], p_k)) ** 2  # the test seconds only
        heldout_sq[test] = sq_k
        fold_sse[k] = np.sum(sq_k)
        fold_params[k] = p_k
    if select is not None:
        best = best_of(grid_arr, sq_sel @ (select & ctx.valid))
    elif heldout and ctx.is_coarse(heldout_sq):  # too little evidence to matter: the grid's parabola
        best = best_of(grid_arr, sse_full if sse_full is not None else sse_rows(preds, meas, ctx.valid))
    else:
        best = refine(ctx, grid_arr, preds, to_conditions, current, traces=traces, sse=sse_full)
    if traces is not None:
        predicted = np.asarray(traces(np.array([best]))[0], float)
    else:
        predicted = ctx.run(merge_conditions(current, to_conditions(best)))  # refine's last run: no new one
    at_edge = stopped_at_bound(full, best, fold_params if heldout else None, null)
    ctx._last_fit[name] = best
    return ScalarFit(best, predicted, float(fold_sse.sum()), fold_sse, heldout_sq, fold_params, bool(at_edge))


def walk_grid(ctx: FitContext, grid: np.ndarray, start: int, to_conditions, current: dict,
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
            curves = [sse_rows(preds, meas, ctx.valid)]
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


def refine(ctx: FitContext, grid: np.ndarray, preds: np.ndarray, to_conditions, current: dict,
            traces: Callable[[np.ndarray], list] | None = None, sse: np.ndarray | None = None) -> float:
    """Minimiser of the full-data SSE inside the best grid bracket, from two more runs.

    The midpoint between the best grid point (by the SSE of the smoothed residual over all
    valid seconds) and its better neighbour, where a convex SSE has its minimum, is simulated
    (:meth:`FitContext.results_all`).  Around the best of that point and the grid points, the
    simulated trace is interpolated quadratically in the parameter through that point and its
    two neighbours, and the SSE of the interpolated trace, a quartic in the parameter, is
    minimised exactly between the neighbours (:func:`quartic_min`).  That parameter is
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
        The full-data SSE of each row of ``preds`` when already known (:func:`walk_grid`) [kW^2 s].

    Returns
    -------
    float
        The fitted parameter, in its unit.
    """
    linear, meas, valid = traces, ctx.measured_lp(), ctx.valid
    if sse is None:
        sse = sse_rows(preds, meas, valid)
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
    y = np.concatenate([sse, sse_rows(runs, meas, valid)])
    order = np.argsort(x, kind="stable")
    x, y, traces = x[order], y[order], traces[order]
    b = int(np.argmin(y))
    c = min(max(b, 1), len(x) - 2)  # centre of the three points (at a bound: its neighbour)
    lo, hi = (x[c - 1], x[c + 1]) if b == c else ((x[0], x[1]) if b == 0 else (x[-2], x[-1]))
    p = quartic_min(x[c - 1 : c + 2], traces[c - 1 : c + 2][:, valid], meas[valid], lo, hi)
    if p == x[b]:
        return float(p)
    if linear is not None:
        pred = ctx.lowpass(np.asarray(linear(np.array([p]))[0], float))
    else:
        pred = ctx.lowpass(ctx.run(merge_conditions(current, to_conditions(p))))
    return float(p) if float(np.sum((meas[valid] - pred[valid]) ** 2)) <= sse[g] else float(grid[g])


def quartic_min(x3: np.ndarray, traces3: np.ndarray, measured: np.ndarray, lo: float, hi: float) -> float:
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




def nnls_normal(gram: np.ndarray, rhs: np.ndarray) -> np.ndarray:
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
        raise ValueError(f"nnls_normal solves one or two columns, got {k}")
    best, best_obj = np.zeros(k), 0.0
    for j in range(k):
        if gram[j, j] > 0 and rhs[j] > 0:
            obj = -0.5 * rhs[j] * rhs[j] / gram[j, j]  # 1/2 x^T G x - h^T x at x_j = h_j / G_jj
            if obj < best_obj:
                best, best_obj = np.zeros(k), obj
                best[j] = rhs[j] / gram[j, j]
    return best



#: (3 - sqrt(5)) / 2: the golden-section fraction of Brent's search
_GOLDEN = 0.5 * (3.0 - math.sqrt(5.0))
#: square root of the double-precision machine epsilon (as Brent's ``eps`` for a relative tolerance)
_SQRT_EPS = math.sqrt(2.2e-16)


def brent_bounded(fun: Callable[[float], float], lo: float, hi: float, *, xatol: float = 1e-5,
                  maxiter: int = 500) -> tuple[float, float, int]:
    """Minimiser of a scalar function on ``[lo, hi]`` by Brent's bounded search.

    Golden-section steps, replaced by the minimum of the parabola through the three best points
    whenever that falls inside the bracket and moves less than half the step before last
    (Brent 1973, ch. 5, procedure ``localmin``); stops when the bracket around the best point is
    within ``2 (sqrt(eps) |x| + xatol / 3)`` or after ``maxiter`` evaluations.  The same steps and
    stopping rule as ``fminbound`` of MATLAB and SciPy (``minimize_scalar(method="bounded")``),
    so the evaluated points and the result are the same as theirs.

    Parameters
    ----------
    fun : callable
        ``x -> f(x)``, finite on ``[lo, hi]`` (the parabola needs numbers).
    lo, hi : float
        The bounds, ``lo <= hi``, finite, in the unit of ``x``.
    xatol : float, default 1e-5
        Absolute tolerance on ``x``, in its unit.
    maxiter : int, default 500
        Largest number of evaluations of ``fun``.

    Returns
    -------
    x : float
        The best point evaluated.
    fx : float
        ``fun(x)``.
    nfev : int
        Number of evaluations.

    References
    ----------
    R. P. Brent, *Algorithms for Minimization without Derivatives*, Prentice-Hall 1973, ch. 5.
    G. E. Forsythe, M. A. Malcolm, C. B. Moler, *Computer Methods for Mathematical Computations*,
    Prentice-Hall 1977, ``fmin``.
    """
    a, b = float(lo), float(hi)
    if not (math.isfinite(a) and math.isfinite(b)) or a > b:
        raise ValueError(f"brent_bounded needs finite bounds lo <= hi, got {lo!r}, {hi!r}")
    # x: best point so far, w: second best, v: the previous w (Brent's names); f* their values
    v = w = x = a + _GOLDEN * (b - a)
    fx = float(fun(x))
    fv = fw = fx
    nfev = 1
    step = step_before = 0.0  # d and e of Brent: the last step and the one before
    xm, tol1 = 0.5 * (a + b), _SQRT_EPS * abs(x) + xatol / 3.0
    while abs(x - xm) > 2.0 * tol1 - 0.5 * (b - a):
        step, step_before = _brent_step(a, b, x, w, v, fx, fw, fv, xm, tol1, step, step_before)
        u = x + math.copysign(max(abs(step), tol1), 1.0 if step == 0 else step)
        fu = float(fun(u))
        nfev += 1
        if fu <= fx:
            if u >= x:
                a = x
            else:
                b = x
            v, fv, w, fw, x, fx = w, fw, x, fx, u, fu
        else:
            if u < x:
                a = u
            else:
                b = u
            if fu <= fw or w == x:
                v, fv, w, fw = w, fw, u, fu
            elif fu <= fv or v == x or v == w:
                v, fv = u, fu
        xm, tol1 = 0.5 * (a + b), _SQRT_EPS * abs(x) + xatol / 3.0
        if nfev >= maxiter:
            break
    return x, fx, nfev


def _brent_step(a, b, x, w, v, fx, fw, fv, xm, tol1, step, step_before):
    """The next step of :func:`brent_bounded` from ``x``: ``(step, new step_before)``.

    The parabola through ``(v, w, x)`` when its minimum lies inside ``(a, b)`` and the step to it
    is under half of the step before last (kept ``tol1`` away from the bounds), else a
    golden-section step into the larger part of the bracket.
    """
    if abs(step_before) > tol1:
        r = (x - w) * (fx - fv)
        q = (x - v) * (fx - fw)
        p = (x - v) * q - (x - w) * r
        q = 2.0 * (q - r)
        if q > 0.0:
            p = -p
        q = abs(q)
        if abs(p) < abs(0.5 * q * step_before) and q * (a - x) < p < q * (b - x):
            new = p / q
            u = x + new
            if u - a < 2.0 * tol1 or b - u < 2.0 * tol1:
                new = tol1 if xm - x >= 0 else -tol1
            return new, step
    step_before = (a - x) if x >= xm else (b - x)
    return _GOLDEN * step_before, step_before


def running_max(values: np.ndarray, width: int) -> np.ndarray:
    """Maximum over a centred window of ``width`` samples, the window clipped at the ends.

    Element ``i`` is ``max(values[i - width // 2 : i + (width - 1) // 2 + 1])`` within the array:
    the same as ``scipy.ndimage.maximum_filter1d(values, width, mode="nearest")`` (repeating the
    end values does not change a maximum) for values without NaN.

    Parameters
    ----------
    values : ndarray (n,)
        Samples (any unit).
    width : int
        Window length in samples, >= 1.

    Returns
    -------
    ndarray (n,)
        The running maximum, in the unit of ``values``.
    """
    x = np.asarray(values, dtype=float)
    if width < 1:
        raise ValueError(f"running_max needs width >= 1, got {width}")
    if x.size == 0 or width == 1:
        return x.copy()
    left = width // 2
    padded = np.concatenate([np.full(left, x[0]), x, np.full(width - 1 - left, x[-1])])
    return np.lib.stride_tricks.sliding_window_view(padded, width).max(axis=1)


#: up to this many free terms the bounded least squares is solved here by active sets (the
#: vehicle-level fit has at most five terms); beyond, by scipy's BVLS
_ACTIVE_SET_MAX_TERMS = 6


def _box_qp_active_set(a: np.ndarray, b: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """``x`` within ``[lower, upper]`` minimising ``x' A x - 2 x' b`` for a positive definite ``A``.

    A primal active-set method (Nocedal and Wright, *Numerical Optimization*, 2nd ed., section
    16.5): the terms at a bound are held, the others solved; a step that would leave the box
    stops at the first bound it meets and holds that term; a held term whose gradient points into
    the box is freed.  The problem is strictly convex, so the point where no term moves is the
    optimum.  Should it not settle (it does in a few steps on these 2-6 term problems), every
    assignment of each term to a bound or free is tried instead (:func:`_box_qp_enumerated`).
    """
    n = len(lower)
    x = np.clip(np.linalg.solve(a, b), lower, upper)
    at_low, at_up = x <= lower, x >= upper
    for _ in range(8 * n + 8):
        held = at_low | at_up
        f = ~held
        target = x.copy()
        if f.any():
            target[f] = np.linalg.solve(a[np.ix_(f, f)], b[f] - a[np.ix_(f, held)] @ x[held])
        step = target - x
        with np.errstate(divide="ignore", invalid="ignore"):
            room = np.where(step > 0, (upper - x) / step, np.where(step < 0, (lower - x) / step, np.inf))
        room[held] = np.inf
        k = int(np.argmin(room))
        if room[k] < 1.0:  # the step leaves the box: go to the first bound and hold that term
            x = np.clip(x + room[k] * step, lower, upper)
            at_low[k], at_up[k] = step[k] < 0, step[k] > 0
            continue
        x = target
        g = a @ x - b  # half the gradient of the objective
        wants = (at_low & (g < 0)) | (at_up & (g > 0))
        if not wants.any():
            return x
        k = int(np.argmax(np.where(wants, np.abs(g), -1.0)))
        at_low[k] = at_up[k] = False
    return _box_qp_enumerated(a, b, lower, upper)


def _box_qp_enumerated(a: np.ndarray, b: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """The same optimum by trying every assignment of each term to its lower bound, its upper
    bound or free, keeping the best one within the bounds (one with every term at a bound is)."""
    import itertools

    n = len(lower)
    best, best_x = np.inf, np.clip(np.zeros(n), lower, upper)
    for states in itertools.product((0, 1, 2), repeat=n):  # 0 lower, 1 upper, 2 free
        st = np.asarray(states)
        x = np.where(st == 0, lower, upper).astype(float)
        f = st == 2
        if f.any():
            x[f] = np.linalg.solve(a[np.ix_(f, f)], b[f] - a[np.ix_(f, ~f)] @ x[~f])
            if np.any(x[f] < lower[f]) or np.any(x[f] > upper[f]):
                continue
        cost = float(x @ a @ x - 2.0 * x @ b)
        if cost < best:
            best, best_x = cost, x
    return best_x


def bounded_quadratic_min(a: np.ndarray, b: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """``x`` within ``[lower, upper]`` minimising ``x' A x - 2 x' b``.

    Clipping the unbounded optimum term by term is not the bounded optimum when the terms are
    correlated (a road load at its bound must hand what it cannot take to the drag, not drop it).
    Up to ``_ACTIVE_SET_MAX_TERMS`` free terms with a positive definite ``A`` (the vehicle-level
    fit) this is solved by active sets (:func:`_box_qp_active_set`); otherwise as a bounded
    least-squares problem on ``A``'s square root (bounded-variable least squares), the directions
    ``A`` does not constrain held at the smallest-norm solution.

    Parameters
    ----------
    a : ndarray
        Symmetric positive semi-definite matrix ``A`` (n x n).
    b : ndarray
        Vector ``b`` (n).
    lower, upper : ndarray
        Bounds of ``x`` (n); equal bounds hold a term.

    Returns
    -------
    ndarray
        The minimiser (n).

    References
    ----------
    Stark, P. B. and Parker, R. L., "Bounded-Variable Least-Squares: an Algorithm and
    Applications", Computational Statistics 10 (1995) 129-141.
    """
    lower, upper = np.asarray(lower, float), np.asarray(upper, float)
    a, b = 0.5 * (a + a.T), np.asarray(b, float)
    held = upper - lower <= 0.0
    free = ~held
    if held.all():
        return lower.copy()
    x = lower.copy()
    a_ff, b_f = a[np.ix_(free, free)], b[free] - a[np.ix_(free, held)] @ lower[held]
    if int(free.sum()) <= _ACTIVE_SET_MAX_TERMS:
        w = np.linalg.eigvalsh(a_ff)
        if w[0] > 1e-10 * max(float(np.max(np.abs(np.linalg.eigvalsh(a)))), 1e-300):
            x[free] = _box_qp_active_set(a_ff, b_f, lower[free], upper[free])
            return x
    # many terms or a singular problem: scipy's BVLS (importing scipy.optimize costs ~0.2 s)
    from scipy.optimize import lsq_linear

    w, v = np.linalg.eigh(a)
    keep = w > 1e-10 * max(float(np.max(w, initial=0.0)), 1e-300)
    if not keep.any():
        return np.clip(np.zeros(len(b)), lower, upper)
    root = (v[:, keep] * np.sqrt(w[keep])).T  # root' root = A on its range
    target = (v[:, keep].T @ b) / np.sqrt(w[keep])  # root' target = b
    res = lsq_linear(root[:, free], target - root[:, held] @ lower[held], bounds=(lower[free], upper[free]),
                     method="bvls")
    x[free] = res.x
    return x
