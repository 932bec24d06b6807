"""fit_scalar without held-out scores (the net-climb refit's path) and the cached fold masks."""

import numpy as np
import pytest
from scalar_ctx import smooth_trace_ctx

from fastsim_panel.diagnosis import fitting as E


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
