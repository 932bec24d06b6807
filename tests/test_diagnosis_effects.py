"""Each effect module on its own: "no effect" is the baseline, the physical range holds, the wording.

- An effect's "no effect" run conditions (:meth:`Effect.neutral_conditions`, a road grade of 0)
  are the engine's own defaults: simulated, bit for bit the run without them (the engine's
  :class:`fastsim_panel.conditions.Conditions` defaults are the independent reference).
- A scalar effect's "no effect" value lies on its search grid and inside its physical range;
  its physical range lies inside the grid's span; a fit outside the physical range, or on a
  bound of the grid, is no evidence (:meth:`Effect.plausible`).
- Fitted on a BMW i3 corpus trip (or the Camry dynamometer run for the cold start), every
  effect's finding names its parameter with its unit and its energy in kWh; a constant HVAC
  load of P kW over T valid seconds is P T / 3600 kWh (2 %: the sensor lag smears the edges).
- ``HvacLoad._linear_grid``: the battery channel on the load grid from the line through the 1 kW
  response equals the engine's own runs on a corpus trip, and is refused when the response is
  not linear.
"""

from pathlib import Path

import numpy as np
import pytest

from fastsim_panel.calibration import find_vehicle
from fastsim_panel.diagnosis import registry
from fastsim_panel.diagnosis.context import EffectFit, merge_conditions
from fastsim_panel.diagnosis.effects import BUILTIN, ScalarEffect
from fastsim_panel.diagnosis.effects.hvac_load import HvacLoad
from fastsim_panel.diagnosis.prepare import prepare_trip
from fastsim_panel.diagnosis.search import TripSearch
from fastsim_panel.diagnosis.settings import DEFAULT_SETTINGS
from fastsim_panel.engine import simulate
from fastsim_panel.recordings import load_recording
from fastsim_panel.units import S_PER_H

DATA = Path(__file__).parent / "data"
TRIP = DATA / "diagnosis_corpus" / "TripB22" / "recording.csv"
DYNO = DATA / "recordings" / "61811012 Test Data.txt"
SCALARS = [e for e in BUILTIN if isinstance(e, ScalarEffect)]
#: how each finding writes its parameter's unit (independent of the effect modules)
UNIT_WORDS = {"hvac_load": "kW", "road_grade": " m", "added_mass": " kg", "air_density": "kg/m3",
              "wind": "m/s", "rolling_resistance": " x the vehicle's", "cold_start": "degC"}


@pytest.fixture(scope="module")
def i3():
    return find_vehicle("2014 BMW i3 60Ah")


@pytest.fixture(scope="module")
def trip_cycle():
    return load_recording(TRIP).to_cycle()


def test_every_builtin_effect_is_registered_and_declares_itself():
    assert [e.name for e in BUILTIN] == list(registry.names())[:len(BUILTIN)]
    for eff in BUILTIN:
        assert eff.label and eff.signature and set(eff.contexts) <= {"road", "dyno"}, eff.name


@pytest.mark.parametrize("eff", [e for e in BUILTIN if e.neutral_conditions()] + [None],
                         ids=lambda e: "road_grade" if e is None else e.name)
def test_no_effect_conditions_are_the_baseline(eff, i3, trip_cycle):
    neutral = {"grade": 0.0} if eff is None else eff.neutral_conditions()
    base = np.asarray(simulate(i3, trip_cycle).ess_kw)
    np.testing.assert_array_equal(np.asarray(simulate(i3, trip_cycle, **neutral).ess_kw), base)


@pytest.mark.parametrize("eff", SCALARS, ids=lambda e: e.name)
def test_scalar_effect_null_grid_and_physical_range(eff):
    grid = sorted(eff.grid)
    assert eff.null in grid
    if eff.physical is not None:
        lo, hi = eff.physical
        assert grid[0] <= lo <= eff.null <= hi <= grid[-1]


def _fit_at(eff, value, at_edge=False):
    n = 10
    return EffectFit(eff.name, {eff.param: value}, eff.conditions_for(value), np.zeros(n), 1.0, np.ones(5),
                     {"delta_kw": np.zeros(n)}, at_edge=at_edge)


@pytest.mark.parametrize("eff", [e for e in SCALARS if e.physical is not None], ids=lambda e: e.name)
def test_a_fit_outside_the_physical_range_or_on_a_bound_is_no_evidence(eff):
    lo, hi = eff.physical
    inside = 0.5 * (lo + hi)
    assert eff.plausible(_fit_at(eff, inside))[0]
    for outside in (lo - 0.01 * (hi - lo), hi + 0.01 * (hi - lo)):
        ok, why = eff.plausible(_fit_at(eff, outside))
        assert not ok and "physical range" in why
    ok, why = eff.plausible(_fit_at(eff, inside, at_edge=True))
    assert not ok and "bound" in why


@pytest.fixture(scope="module")
def i3_search(i3):
    return TripSearch(prepare_trip(load_recording(TRIP), i3, DEFAULT_SETTINGS))


@pytest.mark.parametrize("name", ["hvac_load", "road_grade", "added_mass", "air_density", "wind",
                                  "rolling_resistance"])
def test_finding_wording_has_the_unit_and_the_energy(name, i3_search):
    search = i3_search
    eff = registry.get(name)
    fit = search.fit_effect(eff, {}, search.prep.baseline_kw)
    text = eff.finding_text(fit, search.ctx, search.prep.measured_kw - search.prep.baseline_kw)
    assert UNIT_WORDS[name] in text and text.endswith("kWh over the trip.")
    assert f"{eff.energy_kwh(fit, search.ctx):+.2f} kWh" in text


def test_cold_start_wording_on_an_engine():
    prep = prepare_trip(load_recording(DYNO), find_vehicle("2016 TOYOTA Camry 4cyl 2WD"), DEFAULT_SETTINGS)
    search = TripSearch(prep, ["cold_start"])
    eff = registry.get("cold_start")
    assert [e.name for e in search.library] == ["cold_start"] and eff.applicable(search.ctx)
    fit = search.fit_effect(eff, {}, prep.baseline_kw)
    text = eff.finding_text(fit, search.ctx, prep.measured_kw - prep.baseline_kw)
    assert UNIT_WORDS["cold_start"] in text and "kWh over the trip." in text


def test_constant_hvac_energy_is_load_times_time(i3_search):
    search = i3_search
    eff = registry.get("hvac_load")
    load_kw = 1.5
    pred = search.ctx.run({"aux_kw": load_kw})
    fit = EffectFit(eff.name, {"aux_kw": load_kw}, {"aux_kw": load_kw}, pred, 1.0, np.ones(5),
                    {"delta_kw": pred - search.prep.baseline_kw})
    expected = load_kw * int(search.ctx.valid.sum()) / S_PER_H
    assert eff.energy_kwh(fit, search.ctx) == pytest.approx(expected, rel=0.02)


class _RunCtx:
    """The FitContext attribute ``_linear_grid`` uses: ``run`` -> the simulated channel."""

    def __init__(self, channel_of_aux):
        self.channel_of_aux = channel_of_aux
        self.runs = 0

    def run(self, conditions):
        self.runs += 1
        return self.channel_of_aux(float(np.mean(conditions.get("aux_kw", 0.0))))


def test_linear_grid_is_the_engine_on_a_corpus_trip(i3, trip_cycle):
    base = {"added_mass_kg": 120.0}

    def battery(extra):
        return np.asarray(simulate(i3, trip_cycle, **merge_conditions(base, extra)).ess_kw, float)

    ctx = _RunCtx(lambda aux: battery({"aux_kw": aux}))
    p0 = battery({})
    unit = battery({"aux_kw": 1.0}) - p0
    hvac = HvacLoad()
    traces = hvac._linear_grid(ctx, base, p0, unit)
    assert traces is not None and ctx.runs == 1  # the grid's top only
    loads = np.array([0.4, 1.8, 3.5, 5.0])
    for load, line in zip(loads, traces(loads), strict=True):
        # the engine adds the load at the battery: the line to float rounding
        np.testing.assert_allclose(line, battery({"aux_kw": float(load)}), rtol=0, atol=1e-9)


def test_linear_grid_refused_when_a_limit_is_reached():
    n = 50
    p0 = np.linspace(-10.0, 40.0, n)

    def capped(aux):  # a discharge limit of 44 kW reached by the larger loads
        return np.minimum(p0 + aux, 44.0)

    ctx = _RunCtx(capped)
    unit = capped(1.0) - p0
    assert HvacLoad()._linear_grid(ctx, {}, p0, unit) is None
    lin = _RunCtx(lambda aux: p0 + aux)
    assert HvacLoad()._linear_grid(lin, {}, p0, np.ones(n)) is not None
