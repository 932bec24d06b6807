"""The held-out evidence of a candidate (diagnosis.evidence): without its most favourable time block.

Expected values are the Gaussian log-likelihood gains computed by hand from the squared errors
the test builds (``(n_eff / 2) ln(SSE_before / SSE_after)``, ``n_eff`` scaled by the seconds
kept), not by the code under test.
"""

import numpy as np
import pytest

from fastsim_panel.diagnosis.context import EffectFit, FitContext
from fastsim_panel.diagnosis.evidence import one_block_evidence

N, BLOCK = 600, 60  # ten blocks of 60 s
N_EFF = 40.0


def _ctx():
    t = np.arange(N, dtype=float)
    return FitContext(time_s=t, speed_mps=np.zeros(N), measured_kw=np.zeros(N), valid=np.ones(N, bool),
                      folds=(np.arange(N) // BLOCK) % 5, n_folds=5, run=None, run_result=None,
                      channel_of=None, has_engine=False)


def _fit(heldout_sq):
    return EffectFit("x", {}, {}, np.zeros(N), float(np.sum(heldout_sq)), np.zeros(5), heldout_sq=heldout_sq)


def test_evidence_confined_to_one_block_does_not_survive_its_removal():
    cur = np.ones(N)
    new = np.ones(N)
    new[180:240] = 0.1  # the candidate explains block 3 only
    ev = {"loglik_gain": 0.5 * N_EFF * np.log(600.0 / 546.0), "n_eff": N_EFF}
    assert ev["loglik_gain"] > 1.0  # "positive" evidence over the whole trip
    # without block 3 both errors are 540: no gain left
    assert one_block_evidence(cur, _fit(new), ev, _ctx(), BLOCK) == pytest.approx(0.0, abs=1e-9)


def test_evidence_spread_over_the_trip_survives_and_standstill_gain_is_added():
    cur = np.ones(N)
    new = np.full(N, 0.5)
    new[:60] = 0.2  # block 0 the best one
    ev = {"loglik_gain": 1.0, "n_eff": N_EFF, "standstill_loglik_gain": 2.5}
    # without block 0: 540 -> 270 over 9 of 10 blocks, plus the standstill gain unchanged
    expected = 0.5 * N_EFF * 0.9 * np.log(540.0 / 270.0) + 2.5
    assert one_block_evidence(cur, _fit(new), ev, _ctx(), BLOCK, ("standstill_loglik_gain",)) == pytest.approx(
        expected, rel=1e-9)
