"""The kernel's table look-ups against plain bisection (the FASTSim look-up they replace).

The engine's efficiency look-ups find "the first grid entry above x" (FASTSim's
``np.argmax(grid > x)``, 0 when none).  The kernel starts from a guess (a uniform grid's index
for the motor, a bucket of the engine's grid) and walks to the answer; the answer must be the
bisection's for every input, or the engine's results would change (they are checked bit for bit
by benchmarks/engine_fingerprint.py; this test covers inputs no reference run reaches).
"""

import numpy as np
import pytest

from fastsim_panel.engine import kernel as K

#: FASTSim 2's engine output grid (fraction of rated power), non-uniform: 0.1 % steps at low load
FASTSIM_FC_GRID = np.r_[np.arange(0.0, 3.0, 0.1), np.arange(3.0, 7.0, 0.5), np.arange(7.0, 60.0, 1.0),
                        np.arange(60.0, 105.0, 5.0)] / 100.0


def _tables():
    rng = np.random.default_rng(11)
    yield "motor linspace x 125 kW", np.linspace(0.0, 1.0, 101) * 125.0
    yield "engine FASTSim grid x 98 kW", FASTSIM_FC_GRID * 98.0
    yield "motor input (out / eff)", np.linspace(0.0, 1.0, 101) * 80.0 / np.r_[0.8, np.linspace(0.8, 0.95, 100)]
    yield "random non-decreasing with ties", np.sort(np.round(rng.uniform(0.0, 50.0, 60), 0))
    yield "all zero", np.zeros(20)


def _xs(tab):
    rng = np.random.default_rng(5)
    top = float(tab[-1]) if tab[-1] > 0 else 1.0
    exact = list(tab) + [np.nextafter(v, np.inf) for v in tab] + [np.nextafter(v, -np.inf) for v in tab]
    return np.r_[rng.uniform(-0.1 * top, 1.2 * top, 3000), exact, [np.nan, np.inf, -np.inf, 0.0, -0.0]]


@pytest.mark.parametrize("name,row", list(_tables()))
def test_guessed_and_bucketed_look_ups_equal_bisection(name, row):
    tab = np.zeros((3, len(row)))
    tab[1] = row
    last = row[-1]
    inv_step = (len(row) - 1) / last if last > 0 else 0.0
    starts = K._bucket_starts(tab, 1, K._FC_BUCKETS)
    inv_width = K._FC_BUCKETS / last if last > 0 else 0.0
    for x in _xs(row):
        want = K._first_gt_sorted(tab, 1, x)
        assert K._first_gt_guessed(tab, 1, x, inv_step) == want, (name, x)
        assert K._first_gt_bucketed(tab, 1, x, starts, inv_width) == want, (name, x)
        # and the bisection is numpy's argmax(grid > x) (0 when none), FASTSim's look-up
        assert want == (int(np.argmax(row > x)) if np.isfinite(x) or x == np.inf else 0), (name, x)
