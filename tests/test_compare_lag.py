"""The sensor lag of compare.first_order_lag against an independent first-order filter.

The reference is scipy.signal.lfilter (the implementation the function replaced): the
same recursion y[k] = a x[k] + (1 - a) y[k-1] started at rest on x[0], so the two must agree
bit for bit (the diagnosis's cached channels and its corpus report depend on the exact values).
"""

import numpy as np
import pytest
from scipy.signal import lfilter

from fastsim_panel.compare import first_order_lag


def _reference(x, tau):
    a = 1.0 / (1.0 + tau)
    y, _ = lfilter([a], [1.0, -(1.0 - a)], x, axis=-1, zi=(1.0 - a) * x[..., :1])
    return y


@pytest.mark.parametrize("tau", [0.3, 1.0, 2.5, 6.0])
def test_lag_equals_lfilter_bit_for_bit(tau):
    rng = np.random.default_rng(7)
    x = rng.normal(5.0, 20.0, 1500)
    assert np.array_equal(first_order_lag(x, tau), _reference(x, tau))
    rows = rng.normal(0.0, 10.0, (4, 300))
    assert np.array_equal(first_order_lag(rows, tau), _reference(rows, tau))


def test_lag_of_a_step_is_first_order():
    # a unit step from rest: y[k] = 1 - (tau / (1 + tau))^(k+1) (backward Euler of y' = (x - y) / tau)
    tau = 2.0
    x = np.r_[0.0, np.ones(20)]
    y = first_order_lag(x, tau)
    k = np.arange(20)
    assert y[0] == 0.0
    assert np.allclose(y[1:], 1.0 - (tau / (1.0 + tau)) ** (k + 1), rtol=0, atol=1e-15)


def test_no_lag_returns_a_copy():
    x = np.arange(5.0)
    y = first_order_lag(x, 0.0)
    assert np.array_equal(x, y) and y is not x
