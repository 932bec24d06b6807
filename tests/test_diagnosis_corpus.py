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

import pytest

ROOT = Path(__file__).resolve().parents[1]
CASES = ROOT / "tests" / "data" / "diagnosis_corpus"

# regression floors measured on the corpus as bundled (development set, in-sample;
# benchmarks/diagnosis_corpus.md)
FLOOR_MUST_NAMED = 15           # of 21 must-name effects
# road_grade: TripB02's recorded climb lies in a logging gap bridged by straight lines in every
# channel (its seconds left out, diagnosis.gaps); outside it the elevation spans 8 m
FLOOR_BY_EFFECT = {"hvac_load": 12, "road_grade": 3, "added_mass": 0}
# false findings in 15 trips: none.  A heater transient the HVAC shapes do not follow (a heater
# switched on for the last minutes) supports a candidate through one 60 s block only, and a
# finding's held-out evidence must stay positive without that block (diagnosis.evidence.one_block_evidence)
CEIL_FALSE = 0
# of 15 trips (a grade profile's net climb refitted on the simulated residual:
# diagnosis.effects.road_grade.refit_net_climb)
FLOOR_CLEAN = 9
# the HVAC load may decay after a cold start and is measured at standstill; 2 points of margin
FLOOR_MEDIAN_GAIN_PCT = 94.0 - 2.0


@pytest.fixture(scope="module")
def score():
    sys.path.insert(0, str(ROOT / "benchmarks"))
    try:
        import diagnosis_corpus as bench
    finally:
        sys.path.remove(str(ROOT / "benchmarks"))
    cases = bench.list_cases(CASES)
    assert len(cases) == 15
    results = bench.run_cases(cases, jobs=1, progress=lambda s: None)
    errors = [r["name"] + ": " + r["error"] for r in results if "error" in r]
    assert errors == []
    s = bench.score_results(results)
    print(bench.figures_text(s))
    return s


@pytest.mark.slow
def test_recall_floor(score):
    assert score.must_total == 21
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
