"""The signal filters the diagnosis and calibration share, and the vehicle check's memo, against references.

- ``compare.moving_mean`` (cumulative sums) against the edge-normalised ``np.convolve`` window;
  tolerance 1e-12 of the series' scale (rounding of a cumulative sum of ~1500 values of order
  10 is ~1e-13).
- ``compare.first_order_lag`` of a 2-D array against the 1-D filter row by row (same
  arithmetic: held exactly).
- ``vehicle.check_vehicle`` remembers its result per vehicle object, returns a list the caller
  may change, and checks a modified copy anew.
"""

import dataclasses

import numpy as np
import pytest

from fastsim_panel.compare import first_order_lag, moving_mean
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
