"""Regression floors of the diagnosis on the bundled BMW i3 corpus (tests/data/diagnosis_corpus).

The 15 trips are the TUM dataset's development set: the figures are in-sample development
figures (docs/diagnosis_corpus_baseline.md and docs/decisions/ explain them), not an evaluation.  The floors are
the figures measured when the corpus was added (benchmarks/diagnosis_corpus.md): the test fails
when the diagnosis gets worse on any of them, and should be raised when it gets better.

Tolerance: the counts (effects named, false findings, clean trips) are integers and held
exactly: one effect more or less is a real change of the diagnosis, not numerical noise.  The
median energy-error gain is held to 2 percentage points below the measured figure: a trip's gain
follows the refinement of each fitted parameter inside its grid bracket (fastsim_panel's
diagnosis effects, ``_refine``: a minimum located from interpolated simulations, kept when its
re-simulation is no worse than the best grid point), so the final energy error can move by
a few tenths of a percent with floating-point summation order across platforms.
"""

import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
CASES = ROOT / "tests" / "data" / "diagnosis_corpus"

# measured on the corpus as bundled (development set, in-sample; benchmarks/diagnosis_corpus.md),
# scored by the revised rules of its truth.json files (SOURCE.txt: road grade judged by the
# accelerometer): 16 must-name effects, hvac_load on 12 trips, road_grade on 4 (A03, A05, A11, A15)
MUST_TOTAL = 16
FLOOR_MUST_NAMED = 15
# road_grade 3 of 4: A05's profile follows the road (r 0.82 at 1 km when forced) but its held-out
# evidence stays below the threshold (docs/decisions/diagnosis-grade-folds.md)
FLOOR_BY_EFFECT = {"hvac_load": 12, "road_grade": 3}
# false findings in 15 trips: none (road_grade is false on B33 only, hvac_load on A15, A22, A30:
# no climate control there)
CEIL_FALSE = 0
# of 15 trips (A05, its grade missed, is the one not clean)
FLOOR_CLEAN = 14
# the median energy-error gain measured, 94.9 %, 2 points allowed (see the module notes)
FLOOR_MEDIAN_GAIN_PCT = 94.9 - 2.0


def _bench():
    sys.path.insert(0, str(ROOT / "benchmarks"))
    try:
        import diagnosis_corpus as bench
    finally:
        sys.path.remove(str(ROOT / "benchmarks"))
    return bench


@pytest.fixture(scope="module")
def results():
    bench = _bench()
    cases = bench.list_cases(CASES)
    assert len(cases) == 15
    out = bench.run_cases(cases, jobs=1, progress=lambda s: None)
    errors = [r["name"] + ": " + r["error"] for r in out if "error" in r]
    assert errors == []
    return out


@pytest.fixture(scope="module")
def score(results):
    bench = _bench()
    s = bench.score_results(results)
    print(bench.figures_text(s))
    return s


@pytest.mark.slow
def test_recall_floor(score):
    assert score.must_total == MUST_TOTAL
    assert score.must_named >= FLOOR_MUST_NAMED
    for effect, floor in FLOOR_BY_EFFECT.items():
        assert score.recall_by_effect[effect][0] >= floor, effect


@pytest.mark.slow
def test_false_findings_ceiling(score):
    assert score.false_total <= CEIL_FALSE


@pytest.mark.slow
def test_clean_trips_floor(score):
    assert score.clean >= FLOOR_CLEAN


@pytest.mark.slow
def test_median_gain_floor(score):
    assert score.median_gain_pct >= FLOOR_MEDIAN_GAIN_PCT


@pytest.mark.slow
def test_named_grade_profiles_follow_the_accelerometer(results):
    # every named grade profile against the road: the accelerometer grade of the same trip
    # (tests/data/diagnosis_corpus/*/accelerometer.csv, never a diagnosis input), centred and
    # averaged over 200 m (benchmarks/accelerometer_grade.py), both compared as 1 km slopes.
    # Trips where the accelerometer grade is no valid reference (it does not explain the battery
    # power at physical scale: truth.json grade_reference.acc_valid) are not judged.
    rows = [r for r in _bench().grade_accelerometer_rows(results) if r["acc_valid"]]
    print(rows)
    # the must-name grades are among them: the test judges the profiles that count
    assert {r["trip"] for r in rows} >= {"TripA03", "TripA11", "TripA15"}
    rs = np.array([r["r"] for r in rows], float)
    # issue #24's bar, not a measured figure: median r >= 0.5 at 1 km.  No single profile is held
    # to it (the reference has its own errors: the sensor's pitch under braking, its offset
    # drift), but none may run against the road (r <= 0: a profile climbing where the road falls)
    assert np.median(rs) >= 0.5
    assert rs.min() > 0.0
