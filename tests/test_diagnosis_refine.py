"""The cheap numerics of a diagnosis against independent references.

- ``compare.moving_mean`` (cumulative sums) against the edge-normalised ``np.convolve`` window
  it replaces; tolerance 1e-12 of the series' scale (rounding of a cumulative sum of ~1500
  values of order 10 is ~1e-13).
- ``compare.first_order_lag`` of a 2-D array against the 1-D filter row by row (same
  arithmetic: held exactly).
- ``effects._quartic_min`` against scipy's bounded scalar minimiser of the same objective:
  for a trace exactly quadratic in the parameter the interpolated SSE is the true SSE, so the
  two minima agree to 1e-6 of the interval (scipy stops ~1e-8 short of a bound).
- ``effects._refine`` on a fake recording whose traces are quadratic in the parameter: the
  located parameter is the true minimiser of the SSE (tolerance 1e-6 of the grid step), from
  one midpoint and one more run.
- ``vehicle.check_vehicle`` remembers its result per vehicle object, returns a list the caller
  may change, and checks a modified copy anew.
"""

import dataclasses

import numpy as np
import pytest
from scipy.optimize import minimize_scalar

from fastsim_panel.compare import first_order_lag, moving_mean
from fastsim_panel.diagnosis import fitting as E
from fastsim_panel.vehicle import check_vehicle


def _convolve_mean(x, window_s):
    x = np.asarray(x, float)
    w = int(max(1, min(window_s, len(x))))
    if w == 1:
        return x.copy()
    k = np.ones(w) / w
    return np.convolve(x, k, mode="same") / np.convolve(np.ones(len(x)), k, mode="same")


@pytest.mark.parametrize("n", [1, 2, 5, 15, 16, 301, 1529])
@pytest.mark.parametrize("window_s", [1, 2, 4, 15, 16, 120, 5000])
def test_moving_mean_matches_convolution(n, window_s):
    x = np.random.default_rng(n * 7919 + window_s).normal(5.0, 10.0, n)
    got = moving_mean(x, window_s)
    assert got.shape == x.shape
    np.testing.assert_allclose(got, _convolve_mean(x, window_s), rtol=0, atol=1e-12 * np.max(np.abs(x)))


def test_moving_mean_rows_and_first_order_lag_rows():
    x = np.random.default_rng(3).normal(2.0, 4.0, (4, 400))
    np.testing.assert_allclose(moving_mean(x, 15), np.array([_convolve_mean(r, 15) for r in x]),
                               rtol=0, atol=1e-12 * np.max(np.abs(x)))
    for tau in (0.0, 0.7, 3.0):
        assert np.array_equal(first_order_lag(x, tau), np.array([first_order_lag(r, tau) for r in x]))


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


def test_check_vehicle_remembered_per_object():
    from fastsim_panel.workbook import load_workbook

    veh = load_workbook().vehicles["2014 BMW i3 60Ah"]
    first = check_vehicle(veh)
    assert first == []
    first.append("changed by the caller")
    assert check_vehicle(veh) == []
    broken = dataclasses.replace(veh, drag_coef=0.0)
    assert any("drag_coef must be > 0" in r for r in check_vehicle(broken))
    assert check_vehicle(veh) == []
