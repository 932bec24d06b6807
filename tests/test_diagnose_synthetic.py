"""Synthetic concealed effects diagnosed with the project's engine (the honest evaluation).

Data: tests/synthetic/model.py, an implementation independent of fastsim_panel.engine (different
acceleration scheme, inertia, analytic engine map, fuel cut-off, regen law, cold-start law), with
sensor delay, sensor lag and noise; one case per effect, five pairs, three controls per vehicle, and two cases of an effect
outside the library (regenerative braking failing mid-drive).
The vehicles are calibrated first on effect-free reference drives (tests/synthetic/evaluate.py).
Prints the confusion table (run ``pytest -s``).
"""

import pytest
from synthetic import evaluate as E

from fastsim_panel.diagnosis import EFFECT_NAMES

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def rows(tmp_path_factory):
    rows = E.run(folder=tmp_path_factory.mktemp("synth"))
    print("\n" + E.markdown(rows))
    return rows


def test_controls_give_no_finding(rows):
    controls = [r for r in rows if not r["truth"]]
    assert len(controls) == 6
    assert all(r["found"] == () and not r["unexplained"] for r in controls)


def test_unknown_effect_is_unexplained(rows):
    # regenerative braking failing mid-drive is not in the library: no effect may be forced onto
    # it, and the mismatch must be reported unexplained
    unknown = [r for r in rows if r["truth"] == ("regen_failure",)]
    assert len(unknown) == 2
    assert all(r["found"] == () and r["unexplained"] for r in unknown)


def test_single_effects_named(rows):
    singles = [r for r in rows if len(r["truth"]) == 1 and r["truth"][0] in EFFECT_NAMES]
    first_right = sum(r["found"][:1] == r["truth"] for r in singles)
    # bar: at least two thirds of the single effects named first.  The engine and the generator
    # differ by design, so effects with near-collinear regressors on one drive (rolling resistance
    # vs added mass: m g Crr v is part of both) can be confused; the table shows which.
    assert first_right >= (2 * len(singles)) // 3


def test_findings_reduce_error(rows):
    for r in rows:
        if r["found"]:
            assert r["after_rmse"] < r["before_rmse"]


def test_sedan_hvac_load_is_sized(rows):
    # the sedan's HVAC load alone: its fuel follows the engine's Willans line (the generator's
    # analytic engine has a constant marginal efficiency), so the load found is the concealed
    # 1.8 kW; 20 % for the calibrated map's slope against the generator's and the sensor noise
    # (simulated through the efficiency map alone it came out near half)
    (row,) = [r for r in rows if r["kind"] == "conv" and r["truth"] == ("hvac_load",)]
    assert row["found"] == ("hvac_load",)
    assert row["parameters"][0]["aux_kw"] == pytest.approx(1.8, rel=0.20)


def test_exactly_right_regression_floor(rows):
    # tests/data/diagnose/RESULTS.md: 28 of the 30 cases exactly right with this
    # diagnosis (the synthetic generator is independent of the engine); a regression floor
    assert len(rows) == 30
    assert E.exactly_right(rows) >= 28
