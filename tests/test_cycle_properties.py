"""Property tests (hypothesis) of cycle joining and resampling: the invariants are physics."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from fastsim_panel.cycle import Cycle, concat, interval_mean, repeat, resample

speeds = arrays(np.float64, st.integers(3, 60), elements=st.floats(0, 40, allow_nan=False))


def _cycle(v, dt=1.0):
    return Cycle("c", np.arange(len(v)) * dt, v)


@settings(max_examples=50, deadline=None)
@given(speeds, speeds, st.floats(0, 100))
def test_concat_adds_distance_and_time(v1, v2, soak):
    soak = soak if soak > 1e-6 else 0.0  # shorter soaks are ignored by design (coinciding time stamps)
    a, b = _cycle(v1), _cycle(v2)
    j = concat([a, b], soak_s=soak)
    # the dropped first sample of b has dt = 0 and so no distance: distances add exactly
    # (up to float summation order, 1e-9 relative)
    assert np.isclose(j.dist_m, a.dist_m + b.dist_m, rtol=1e-9, atol=1e-9)
    assert np.isclose(j.duration_s, a.duration_s + b.duration_s + soak, rtol=1e-12, atol=1e-9)
    assert np.all(np.diff(j.time_s) > 0)


@settings(max_examples=30, deadline=None)
@given(speeds, st.integers(1, 4))
def test_repeat_scales_distance(v, n):
    c = _cycle(v)
    assert np.isclose(repeat(c, n).dist_m, n * c.dist_m, rtol=1e-9, atol=1e-9)


@settings(max_examples=50, deadline=None)
@given(speeds)
def test_resample_to_coarser_keeps_trapezoidal_distance(v):
    # 0.5 s samples -> 1 s: the integral of the piecewise-linear speed is kept exactly
    c = _cycle(v, dt=0.5)
    r = resample(c, 1.0)
    t_end = r.time_s[-1]
    keep = c.time_s <= t_end
    trapz = np.trapezoid(c.speed_mps[keep], c.time_s[keep])
    assert np.isclose(np.sum(r.speed_mps[1:] * np.diff(r.time_s)), trapz, rtol=1e-9, atol=1e-9)
    assert np.all(r.speed_mps >= 0)


@settings(max_examples=50, deadline=None)
@given(speeds)
def test_interval_mean_of_constant_is_constant(v):
    t = np.arange(len(v)) * 0.3
    const = np.full_like(v, 7.5)
    new_t = np.arange(0, t[-1], 1.0)
    if len(new_t) >= 2:
        assert np.allclose(interval_mean(t, const, new_t), 7.5)
