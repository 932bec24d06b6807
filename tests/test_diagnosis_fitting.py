"""The shared numerics of the diagnosis (:mod:`fastsim_panel.diagnosis.fitting`) against independent references.

- ``quartic_min`` against scipy's bounded scalar minimiser of the same objective: for a trace
  exactly quadratic in the parameter the interpolated SSE is the true SSE, so the two minima
  agree to 1e-6 of the interval (scipy stops ~1e-8 short of a bound).
- ``refine`` on a fake recording whose traces are quadratic in the parameter: the located
  parameter is the true minimiser of the SSE (tolerance 1e-6 of the grid step), from one
  midpoint and one more run.
- ``nnls_normal``: the 1-2 column non-negative least squares from the normal equations, against
  scipy's NNLS.
- ``fit_scalar``: the grid walked outwards from "no effect" (or from the last fit) fits as the
  whole grid does; without held-out scores (the net-climb refit's path) the same fit from no more
  runs; a coarse fit keeps its held-out scores; the fold masks are computed once.
"""

import numpy as np
import pytest
from scalar_ctx import smooth_trace_ctx
from scipy.optimize import minimize_scalar, nnls

from fastsim_panel.diagnosis import fitting as E


def _quadratic_traces(n=600, seed=0):
    rng = np.random.default_rng(seed)
    a, b, c = rng.normal(size=(3, n))
    measured = a + 1.37 * b + 1.37 ** 2 * c + 0.2 * rng.normal(size=n)
    return (lambda p: a + p * b + p * p * c), measured


def test_quartic_min_is_the_bounded_minimum():
    trace, measured = _quadratic_traces()

    def sse(p):
        return float(np.sum((measured - trace(p)) ** 2))

    x3 = np.array([0.8, 1.0, 1.5])
    traces = np.array([trace(p) for p in x3])
    for lo, hi in ((0.8, 1.5), (1.0, 1.5), (0.8, 1.0)):
        ref = minimize_scalar(sse, bounds=(lo, hi), method="bounded", options={"xatol": 1e-10}).x
        got = E.quartic_min(x3, traces, measured, lo, hi)
        assert lo <= got <= hi
        assert got == pytest.approx(ref, abs=1e-6 * (hi - lo))
    assert E.quartic_min(x3, traces, measured, 0.8, 1.0) == 1.0  # minimum beyond hi: hi exactly


class _Ctx:
    """The FitContext attributes ``_refine`` uses, on traces quadratic in the parameter."""

    def __init__(self, trace, measured):
        self.trace, self.measured_kw = trace, measured
        self.valid = np.ones(len(measured), bool)
        self.batches, self.singles = [], 0

    def lowpass(self, x):
        return np.asarray(x, float)

    def measured_lp(self):
        return self.lowpass(self.measured_kw)

    def run_all(self, conditions):
        self.batches.append(len(conditions))
        return [self.trace(c["p"]) for c in conditions]

    def run(self, conditions):
        self.singles += 1
        return self.trace(conditions["p"])


def test_refine_finds_the_minimum_in_one_batch():
    trace, measured = _quadratic_traces(seed=1)
    ctx = _Ctx(trace, measured)
    grid = np.array([0.0, 0.5, 1.0, 1.5, 2.0, 3.0])
    preds = np.array([trace(p) for p in grid])
    got = E.refine(ctx, grid, preds, lambda p: {"p": p}, {})
    ref = minimize_scalar(lambda p: float(np.sum((measured - trace(p)) ** 2)), bounds=(1.0, 2.0),
                          method="bounded", options={"xatol": 1e-10}).x
    assert got == pytest.approx(ref, abs=1e-6 * 0.5)
    assert ctx.batches == [1] and ctx.singles == 1  # the midpoint, then the located minimum


def test_refine_at_the_grid_bound_stays_there():
    trace, measured = _quadratic_traces(seed=2)  # true minimum near 1.37
    ctx = _Ctx(trace, measured)
    grid = np.array([-1.0, -0.5, 0.0, 0.5])
    preds = np.array([trace(p) for p in grid])
    assert E.refine(ctx, grid, preds, lambda p: {"p": p}, {}) == 0.5
    assert ctx.batches == [1] and ctx.singles == 0


def test_nnls_normal_matches_scipy_nnls():
    rng = np.random.default_rng(7)
    for trial in range(200):
        k = 1 + trial % 2
        a = rng.normal(size=(40, k))
        if k == 2 and trial % 4 == 1:
            a[:, 1] = a[:, 0] + 0.3 * rng.normal(size=40)  # correlated columns
        b = rng.normal(size=40) + (a @ rng.normal(size=k) if trial % 3 else 0.0)
        ref = nnls(a, b)[0]
        got = E.nnls_normal(a.T @ a, a.T @ b)
        # the same minimiser to rounding (normal equations vs scipy's QR: ~1e-14 of the scale)
        np.testing.assert_allclose(got, ref, rtol=1e-9, atol=1e-12)


def _synthetic_ctx(p_true, seed):
    return smooth_trace_ctx(p_true, seed)


@pytest.mark.parametrize("p_true", [0.3, 2.7, 7.9, -0.5])
def test_walked_grid_fits_as_the_whole_grid(p_true):
    grid = [0.0, 0.5, 1.0, 1.5, 2.5, 3.5, 5.0, 6.5, 8.0]
    ctx, counter = _synthetic_ctx(p_true, seed=3)
    whole = E.fit_scalar(ctx, "p", grid, lambda p: {"p": float(p)}, {}, null=None)
    runs_whole = counter["runs"]
    ctx, counter = _synthetic_ctx(p_true, seed=3)
    walked = E.fit_scalar(ctx, "p", grid, lambda p: {"p": float(p)}, {}, null=0.0)
    # the same minima from the simulated part of the grid (rounding of the sums only)
    assert walked.best == pytest.approx(whole.best, rel=1e-12, abs=1e-12)
    np.testing.assert_allclose(walked.fold_params, whole.fold_params, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(walked.fold_sse, whole.fold_sse, rtol=1e-10)
    np.testing.assert_allclose(walked.predicted_kw, whole.predicted_kw, rtol=1e-12)
    if p_true < 5.0:  # a minimum short of the far end leaves grid points unsimulated
        assert counter["runs"] < runs_whole


@pytest.mark.parametrize("p_true", [2.7, 6.0])
def test_refit_walks_from_the_last_fit(p_true):
    grid = [0.0, 0.5, 1.0, 1.5, 2.5, 3.5, 5.0, 6.5, 8.0]
    ctx, counter = _synthetic_ctx(p_true, seed=5)
    first = E.fit_scalar(ctx, "p", grid, lambda p: {"p": float(p)}, {}, null=0.0)
    runs_first = counter["runs"]
    again = E.fit_scalar(ctx, "p", grid, lambda p: {"p": float(p)}, {}, null=0.0)
    assert again.best == pytest.approx(first.best, rel=1e-12)
    np.testing.assert_allclose(again.fold_sse, first.fold_sse, rtol=1e-10)
    assert counter["runs"] - runs_first < runs_first  # started next to the minimum


def test_walked_grid_on_selected_seconds_fits_as_the_whole_grid():
    grid = [0.0, 0.5, 1.0, 1.5, 2.5, 3.5, 5.0, 6.5, 8.0]
    ctx, _ = _synthetic_ctx(3.1, seed=11)
    select = (np.arange(len(ctx.time_s)) % 7) < 2  # e.g. the standstill seconds of an HVAC fit
    whole = E.fit_scalar(ctx, "p", grid, lambda p: {"p": float(p)}, {}, select=select, null=None)
    ctx, counter = _synthetic_ctx(3.1, seed=11)
    walked = E.fit_scalar(ctx, "p", grid, lambda p: {"p": float(p)}, {}, select=select, null=0.0)
    assert walked.best == pytest.approx(whole.best, rel=1e-12)
    np.testing.assert_allclose(walked.fold_params, whole.fold_params, rtol=1e-12)
    np.testing.assert_allclose(walked.fold_sse, whole.fold_sse, rtol=1e-10)
    assert counter["runs"] < len(grid) + 1


def _ctx(p_true, seed):
    return smooth_trace_ctx(p_true, seed, invalid=slice(100, 160))


GRID = [-1.0, -0.5, 0.0, 0.5, 1.0, 1.5, 2.5, 3.5, 5.0]


@pytest.mark.parametrize("p_true", [0.3, 1.2, 4.4, -0.8])
def test_without_heldout_the_same_fit_from_no_more_runs(p_true):
    ctx, counter = _ctx(p_true, seed=7)
    full = E.fit_scalar(ctx, "p", GRID, lambda p: {"p": float(p)}, {}, null=0.0)
    runs_full = counter["runs"]
    ctx, counter = _ctx(p_true, seed=7)
    lean = E.fit_scalar(ctx, "p", GRID, lambda p: {"p": float(p)}, {}, null=0.0, heldout=False)
    # one smooth parameter: the full-data minimum needs no grid point the folds add
    assert lean.best == full.best
    np.testing.assert_array_equal(lean.predicted_kw, full.predicted_kw)
    assert counter["runs"] <= runs_full
    assert lean.cv_sse == 0.0 and not np.any(lean.fold_sse) and not np.any(lean.heldout_sq)
    assert abs(full.best - p_true) < 0.3  # noise 0.3 kW on 840 s: the fit is near the truth


def test_fold_masks_match_the_folds_and_are_computed_once():
    ctx, _ = _ctx(1.0, seed=1)
    trains, tests = ctx.fold_masks()
    for k in range(ctx.n_folds):
        np.testing.assert_array_equal(trains[k], ctx.valid & (ctx.folds != k))
        np.testing.assert_array_equal(tests[k], np.flatnonzero(ctx.valid & (ctx.folds == k)))
    assert ctx.fold_masks()[0] is trains
    ctx.valid = np.ones(len(ctx.valid), bool)  # a new mask: new fold masks
    assert ctx.fold_masks()[1][0].size == int(np.sum(ctx.folds == 0))


@pytest.mark.parametrize("p_true", [0.3, 1.2, 4.4])
def test_a_coarse_fit_keeps_its_heldout_scores_and_saves_runs(p_true):
    # FitContext.coarse_above_sse: a candidate too weak to be found keeps the grid's parabola
    # (no bracket refinement runs); its held-out scores, which decide that, are the same
    ctx, counter = _ctx(p_true, seed=3)
    fine = E.fit_scalar(ctx, "p", GRID, lambda p: {"p": float(p)}, {}, null=0.0)
    runs_fine = counter["runs"]
    ctx, counter = _ctx(p_true, seed=3)
    ctx.coarse_above_sse = 0.0  # every fit counts as hopeless
    coarse = E.fit_scalar(ctx, "p", GRID, lambda p: {"p": float(p)}, {}, null=0.0)
    assert coarse.cv_sse == fine.cv_sse
    np.testing.assert_array_equal(coarse.heldout_sq, fine.heldout_sq)
    np.testing.assert_array_equal(coarse.fold_params, fine.fold_params)
    assert counter["runs"] < runs_fine
    # the grid's parabola (at an end: the end point), within half the widest grid step (1.5 / 2)
    assert abs(coarse.best - fine.best) <= 0.75
    ctx, _ = _ctx(p_true, seed=3)
    ctx.coarse_above_sse = 10 * float(np.sum(fine.heldout_sq))  # far above: refined as usual
    assert E.fit_scalar(ctx, "p", GRID, lambda p: {"p": float(p)}, {}, null=0.0).best == fine.best


def test_every_fold_at_a_bound_is_a_stop_at_the_bound():
    # the added-mass grid (kg): a full-data fit refined to 977.7 kg, 22 kg inside the 1000 kg bound
    # (more than 5 % of the 300 kg outermost step), whose five fold fits all stopped at 1000 kg, has
    # no held-out spread (a zero-width jackknife interval): it stopped at the bound
    grid = np.array([0.0, 100.0, 200.0, 350.0, 500.0, 700.0, 1000.0])
    assert not E.stopped_at_bound(grid, 977.7, None, null=0.0)
    assert E.stopped_at_bound(grid, 977.7, [1000.0] * 5, null=0.0)
    # folds with a spread, or folds at the null bound ("no effect"), are no stop
    assert not E.stopped_at_bound(grid, 977.7, [1000.0, 1000.0, 1000.0, 1000.0, 940.0], null=0.0)
    assert not E.stopped_at_bound(grid, 40.0, [0.0] * 5, null=0.0)
    # without a null, the lower bound counts as well
    assert E.stopped_at_bound(grid, 40.0, [0.0] * 5)
