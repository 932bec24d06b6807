"""The diagnosis's own scalar search and running maximum against SciPy's (the independent reference).

:func:`brent_bounded` implements the same algorithm as ``scipy.optimize.minimize_scalar(method=
"bounded")`` (Brent 1973, ch. 5), so both evaluate the same points: the minimisers agree to
rounding (1e-12), not merely to the search tolerance.  :func:`running_max` must equal
``scipy.ndimage.maximum_filter1d(mode="nearest")`` exactly (a maximum picks one of the samples).
"""

import math

import numpy as np
import pytest

from fastsim_panel.diagnosis.fitting import brent_bounded, running_max

scipy_optimize = pytest.importorskip("scipy.optimize")
scipy_ndimage = pytest.importorskip("scipy.ndimage")

FUNCTIONS = {
    "parabola": (lambda x: (x - 0.3) ** 2, -1.0, 2.0),
    "quartic, flat minimum": (lambda x: (x - 1.7) ** 4 + 0.1, 0.0, 3.0),
    "minimum at the upper bound": (lambda x: -x, 0.0, 1.0),
    "minimum at the lower bound": (lambda x: math.exp(x), -2.0, 5.0),
    "several local minima": (lambda x: math.sin(3.0 * x) + 0.1 * x * x, -4.0, 4.0),
    "kink": (lambda x: abs(x - 0.123456), -1.0, 1.0),
    "log-tau score (as the HVAC warm-up refinement)": (
        lambda lt: (math.exp(lt) - 260.0) ** 2 / 1e4 + 3.0 * math.cos(lt), math.log(120.0), math.log(600.0)),
    "plateau": (lambda x: 0.0 if 0.2 < x < 0.6 else 1.0, 0.0, 1.0),
}


@pytest.mark.parametrize("name", list(FUNCTIONS))
@pytest.mark.parametrize("xatol, maxiter", [(1e-5, 500), (0.05, 12), (1e-9, 500), (0.2, 3), (0.05, 1)])
def test_brent_bounded_matches_scipy(name, xatol, maxiter):
    fun, lo, hi = FUNCTIONS[name]
    seen = []
    x, fx, nfev = brent_bounded(lambda v: seen.append(v) or fun(v), lo, hi, xatol=xatol, maxiter=maxiter)
    ref_seen = []
    ref = scipy_optimize.minimize_scalar(lambda v: ref_seen.append(float(v)) or fun(v), bounds=(lo, hi),
                                         method="bounded", options={"xatol": xatol, "maxiter": maxiter})
    # the same algorithm: the same points in the same order (rounding only), hence the same minimiser
    assert nfev == ref.nfev == len(seen)
    np.testing.assert_allclose(seen, ref_seen, rtol=0, atol=1e-12)
    assert abs(x - float(ref.x)) <= 1e-12
    assert fx == pytest.approx(float(ref.fun), abs=1e-12)


def test_brent_bounded_finds_a_minimum_to_its_tolerance():
    # independent of SciPy: the minimiser of (x - 0.3)^2 is 0.3
    x, _, _ = brent_bounded(lambda v: (v - 0.3) ** 2, -1.0, 2.0, xatol=1e-8)
    assert abs(x - 0.3) < 1e-7


def test_brent_bounded_refuses_bad_bounds():
    with pytest.raises(ValueError, match="lo <= hi"):
        brent_bounded(abs, 1.0, 0.0)
    with pytest.raises(ValueError, match="finite"):
        brent_bounded(abs, 0.0, math.inf)


@pytest.mark.parametrize("width", [1, 2, 3, 4, 7, 31, 60, 61, 500])
@pytest.mark.parametrize("n", [1, 2, 5, 40, 1200])
def test_running_max_is_scipy_maximum_filter1d(width, n):
    rng = np.random.default_rng(1000 * width + n)
    for values in (rng.normal(size=n), np.round(np.abs(rng.normal(size=n)) * 3, 1),  # ties and zeros
                   np.repeat(rng.uniform(0, 30, size=(n + 9) // 10), 10)[:n]):  # steps, like speed
        ref = scipy_ndimage.maximum_filter1d(values, width, mode="nearest")
        got = running_max(values, width)
        assert got.dtype == ref.dtype and got.shape == ref.shape
        assert np.array_equal(got, ref)


def test_running_max_window_by_hand():
    # independent of SciPy: width 3 takes each sample's neighbours, clipped at the ends
    assert running_max(np.array([0.0, 5.0, 0.0, 0.0, 2.0]), 3).tolist() == [5.0, 5.0, 5.0, 2.0, 2.0]
    assert running_max(np.array([]), 5).size == 0
    with pytest.raises(ValueError, match="width >= 1"):
        running_max(np.zeros(3), 0)
