"""The segment-sum solvers of the grade fit against the per-second dense path they replace.

``grade._fit_folds`` (every (warm-up column, training mask) pair of ``choose_warmup``) and
``grade._fit_one`` (``ProfileDesign.fit``) assemble the normal equations from per-segment sums
picked per sensitivity; ``grade._fit_many`` / ``fit_profile`` assemble them from the masked
per-second columns.  Both solve the same ridge problem, so they must agree to rounding: the
tolerance, 1e-9 relative, is far above the double-precision rounding of a 50-unknown solve
(about 1e-13 measured) and far below any printed parameter (5 decimals of a grade).  The
up/downhill sensitivities differ, and the residual has a climb and a descent, so the sign
passes (the second and the third solve) are exercised.
"""

import numpy as np
import pytest

from fastsim_panel.diagnosis import grade as G
from fastsim_panel.diagnosis.settings import DiagnosisSettings


def _problem(seed=0, n=1500):
    rng = np.random.default_rng(seed)
    t = np.arange(n, dtype=float)
    v = 12.0 + 8.0 * np.sin(t / 170.0) + rng.normal(0, 1.0, n).clip(-3, 3)
    v = np.clip(v, 0.5, None)
    dist = np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]))])
    seg, n_seg = G.segments_of(dist, 400.0)
    a_unit = 1400.0 * 9.81 * v / 1000.0  # kW per unit grade
    s_up = 1.1 + 0.05 * rng.random(n)
    s_dn = 0.6 + 0.05 * rng.random(n)
    grade_true = 0.02 * np.sin(np.arange(n_seg) / 3.0)
    r = a_unit * np.where(grade_true[seg] >= 0, s_up, s_dn) * grade_true[seg] + 0.8 + 3.0 * np.exp(-t / 250.0)
    r += rng.normal(0, 0.5, n)
    valid = rng.random(n) > 0.05
    folds = (t // 60).astype(int) % 5
    return t, a_unit, s_up, s_dn, seg, n_seg, r, valid, folds


def _rel(a, b):
    return float(np.max(np.abs(np.asarray(a) - np.asarray(b))) / max(np.max(np.abs(b)), 1e-12))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_fold_fits_match_the_dense_path(seed):
    t, a_unit, s_up, s_dn, seg, n_seg, r, valid, folds = _problem(seed)
    design = G.ProfileDesign(a_unit, s_up, s_dn, seg, n_seg, 1.0, 0.15)
    assert design._starts is not None
    train = np.array([valid & (folds != k) for k in range(5)])
    cols = np.array([G.warmup_column(t, tau) for tau in DiagnosisSettings().grade_warmup_taus_s])
    new = G._fit_folds(design, r, train, cols)
    old = G._fit_many(r, a_unit, s_up, s_dn, seg, n_seg, np.tile(train, (len(cols), 1)), 1.0, 0.15, True,
                      np.repeat(cols, 5, axis=0), design._starts)
    for x_new, x_old in zip(new, old, strict=True):
        assert x_new.shape == x_old.shape
        assert _rel(x_new, x_old) < 1e-9


@pytest.mark.parametrize("zero_mean", [True, False])
@pytest.mark.parametrize("with_warmup", [True, False])
def test_single_fit_matches_fit_profile(zero_mean, with_warmup):
    t, a_unit, s_up, s_dn, seg, n_seg, r, valid, folds = _problem(3)
    extra = G.warmup_column(t, 300.0) if with_warmup else None
    design = G.ProfileDesign(a_unit, s_up, s_dn, seg, n_seg, 1.0, 0.15, extra)
    new = design.fit(r, valid, zero_mean=zero_mean)
    old = G.fit_profile(r, a_unit, s_up, s_dn, seg, n_seg, valid, 1.0, 0.15, zero_mean, extra, design._starts)
    for x_new, x_old in zip(new, old, strict=True):
        assert _rel(x_new, x_old) < 1e-9
    # the fit is a fit: a real profile comes back with both signs
    assert new[0].max() > 0.005 and new[0].min() < -0.005
