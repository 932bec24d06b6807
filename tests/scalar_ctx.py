"""A FitContext whose "engine" is a trace smooth in one parameter ``p`` (tests of fit_scalar's grid paths)."""

import numpy as np

from fastsim_panel.diagnosis import context as E


def smooth_trace_ctx(p_true: float, seed: int, invalid: slice | None = None):
    """A 900 s recording of ``trace(p_true)`` plus noise (0.3 kW), 60 s blocks in 5 folds.

    ``trace(p) = base + p shape + 0.02 p^2 shape``: smooth, one minimum near ``p_true``; the
    returned counter counts the simulated runs.  ``invalid``: seconds left out of ``valid``.
    """
    rng = np.random.default_rng(seed)
    n = 900
    t = np.arange(n, dtype=float)
    base = 5.0 + 3.0 * np.sin(t / 40.0)
    shape = 0.5 + np.abs(np.sin(t / 17.0))

    def trace(p):
        return base + p * shape + 0.02 * p * p * shape

    counter = {"runs": 0}

    def run_result(cond):
        counter["runs"] += 1
        return trace(float(cond.get("p", 0.0)))

    measured = trace(p_true) + rng.normal(0.0, 0.3, n)
    valid = np.ones(n, bool)
    if invalid is not None:
        valid[invalid] = False
    ctx = E.FitContext(time_s=t, speed_mps=np.ones(n), measured_kw=measured, valid=valid,
                       folds=(np.arange(n) // 60) % 5, n_folds=5, run=lambda c: trace(float(c.get("p", 0.0))),
                       run_result=run_result, channel_of=lambda r: np.asarray(r, float), has_engine=False)
    return ctx, counter
