"""The cheaper paths of a diagnosis give what the paths they replace give.

* ``engine.pack``: a cycle / vehicle packed once, then only the rows / entries of the run's
  conditions, equal bit for bit to :func:`step_inputs` / :func:`vehicle_params` (and the same
  errors);
* ``effects._nnls_normal``: the 1-2 column non-negative least squares from the normal equations,
  against scipy's NNLS;
* ``HvacLoad._linear_grid``: the battery channel on the load grid from the line through the 1 kW
  response equals the engine's own runs on a BMW i3 corpus trip, and is refused when the
  response is not linear.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scalar_ctx import smooth_trace_ctx
from scipy.optimize import nnls

import fastsim_panel as fp
from fastsim_panel.conditions import Conditions
from fastsim_panel.cycle import Cycle
from fastsim_panel.diagnosis import fitting as E
from fastsim_panel.diagnosis.context import merge_conditions
from fastsim_panel.diagnosis.effects.hvac_load import HvacLoad
from fastsim_panel.engine import pack, simulate
from fastsim_panel.errors import InputError
from fastsim_panel.recordings import load_recording

TRIP = Path(__file__).parent / "data" / "diagnosis_corpus" / "TripB22" / "recording.csv"


@pytest.fixture(scope="module")
def i3():
    return fp.load_workbook().vehicles["2014 BMW i3 60Ah"]


@pytest.fixture(scope="module")
def trip_cycle():
    return load_recording(TRIP).to_cycle()


def _conditions(n):
    ramp = np.linspace(0.0, 1.0, n)
    return [
        {},
        {"aux_kw": 1.5},
        {"aux_kw": 0.5 + ramp},
        {"grade": 0.01 * ramp, "headwind_mps": 2.0, "added_mass_kg": 150.0},
        {"headwind_mps": -3.0 * ramp, "rolling_resistance_factor": 1.3},
        {"ambient_temp_c": -5.0, "thermal": True},
        {"altitude_m": 1200.0},
        {"air_density_kg_per_m3": 1.1, "aux_kw": -0.0},
        {"grade": 0.02},
    ]


def test_packed_cycle_is_step_inputs_bit_for_bit(trip_cycle):
    pack.clear_caches()
    for kw in _conditions(len(trip_cycle)) * 2:  # the second pass from the caches
        cond = Conditions(**kw)
        got = pack.packed_cycle(trip_cycle, cond)
        ref = pack.step_inputs(trip_cycle, cond)
        assert got.tobytes() == ref.tobytes(), kw


def test_packed_vehicle_is_vehicle_params_bit_for_bit(i3):
    pack.clear_caches()
    for kw in [{}, {"added_mass_kg": 230.0}, {"rolling_resistance_factor": 0.8}, {"thermal": True},
               {"added_mass_kg": 90.0, "rolling_resistance_factor": 1.25}] * 2:
        cond = Conditions(**kw)
        for init_soc in (None, 0.5):
            got = pack.packed_vehicle(i3, cond, init_soc)
            ref = pack.vehicle_params(i3, cond, init_soc)
            for a, b in zip(got, ref, strict=True):
                assert a.tobytes() == b.tobytes(), (kw, init_soc)


def test_packed_paths_raise_the_same_errors(i3, trip_cycle):
    n = len(trip_cycle)
    bad_runs = [{"aux_kw": np.ones(n - 1)}, {"grade": np.full(n, np.nan)}, {"headwind_mps": np.inf},
                {"air_density_kg_per_m3": -1.0}]
    for kw in bad_runs:
        cond = Conditions(**kw)
        with pytest.raises(InputError) as ref:
            pack.step_inputs(trip_cycle, cond)
        with pytest.raises(InputError) as got:
            pack.packed_cycle(trip_cycle, cond)
        assert str(got.value) == str(ref.value)
    for kw, init_soc in [({"added_mass_kg": float("nan")}, None), ({"rolling_resistance_factor": -1.0}, 2.0),
                         ({"added_mass_kg": -1e6}, None)]:
        cond = Conditions(**kw)
        with pytest.raises(InputError) as ref:
            pack.vehicle_params(i3, cond, init_soc)
        with pytest.raises(InputError) as got:
            pack.packed_vehicle(i3, cond, init_soc)
        assert str(got.value) == str(ref.value)
    broken = Cycle("back in time", np.array([0.0, 2.0, 1.0]), np.array([0.0, 1.0, 2.0]))
    with pytest.raises(InputError, match="strictly increase"):
        pack.packed_cycle(broken, Conditions(aux_kw=np.ones(3)))


def test_nnls_normal_matches_scipy_nnls():
    rng = np.random.default_rng(7)
    for trial in range(200):
        k = 1 + trial % 2
        a = rng.normal(size=(40, k))
        if k == 2 and trial % 4 == 1:
            a[:, 1] = a[:, 0] + 0.3 * rng.normal(size=40)  # correlated columns
        b = rng.normal(size=40) + (a @ rng.normal(size=k) if trial % 3 else 0.0)
        ref = nnls(a, b)[0]
        got = E.nnls_normal(a.T @ a, a.T @ b)
        # the same minimiser to rounding (normal equations vs scipy's QR: ~1e-14 of the scale)
        np.testing.assert_allclose(got, ref, rtol=1e-9, atol=1e-12)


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
        # the engine adds the load at the battery: the line to float rounding (1e-14 kW seen)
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


def _synthetic_ctx(p_true, seed):
    return smooth_trace_ctx(p_true, seed)


@pytest.mark.parametrize("p_true", [0.3, 2.7, 7.9, -0.5])
def test_walked_grid_fits_as_the_whole_grid(p_true):
    grid = [0.0, 0.5, 1.0, 1.5, 2.5, 3.5, 5.0, 6.5, 8.0]
    ctx, counter = _synthetic_ctx(p_true, seed=3)
    whole = E.fit_scalar(ctx, "p", grid, lambda p: {"p": float(p)}, {}, null=None)
    runs_whole = counter["runs"]
    ctx, counter = _synthetic_ctx(p_true, seed=3)
    walked = E.fit_scalar(ctx, "p", grid, lambda p: {"p": float(p)}, {}, null=0.0)
    # the same minima from the simulated part of the grid (rounding of the sums only)
    assert walked.best == pytest.approx(whole.best, rel=1e-12, abs=1e-12)
    np.testing.assert_allclose(walked.fold_params, whole.fold_params, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(walked.fold_sse, whole.fold_sse, rtol=1e-10)
    np.testing.assert_allclose(walked.predicted_kw, whole.predicted_kw, rtol=1e-12)
    if p_true < 5.0:  # a minimum short of the far end leaves grid points unsimulated
        assert counter["runs"] < runs_whole


@pytest.mark.parametrize("p_true", [2.7, 6.0])
def test_refit_walks_from_the_last_fit(p_true):
    grid = [0.0, 0.5, 1.0, 1.5, 2.5, 3.5, 5.0, 6.5, 8.0]
    ctx, counter = _synthetic_ctx(p_true, seed=5)
    first = E.fit_scalar(ctx, "p", grid, lambda p: {"p": float(p)}, {}, null=0.0)
    runs_first = counter["runs"]
    again = E.fit_scalar(ctx, "p", grid, lambda p: {"p": float(p)}, {}, null=0.0)
    assert again.best == pytest.approx(first.best, rel=1e-12)
    np.testing.assert_allclose(again.fold_sse, first.fold_sse, rtol=1e-10)
    assert counter["runs"] - runs_first < runs_first  # started next to the minimum


def test_walked_grid_on_selected_seconds_fits_as_the_whole_grid():
    grid = [0.0, 0.5, 1.0, 1.5, 2.5, 3.5, 5.0, 6.5, 8.0]
    ctx, _ = _synthetic_ctx(3.1, seed=11)
    select = (np.arange(len(ctx.time_s)) % 7) < 2  # e.g. the standstill seconds of an HVAC fit
    whole = E.fit_scalar(ctx, "p", grid, lambda p: {"p": float(p)}, {}, select=select, null=None)
    ctx, counter = _synthetic_ctx(3.1, seed=11)
    walked = E.fit_scalar(ctx, "p", grid, lambda p: {"p": float(p)}, {}, select=select, null=0.0)
    assert walked.best == pytest.approx(whole.best, rel=1e-12)
    np.testing.assert_allclose(walked.fold_params, whole.fold_params, rtol=1e-12)
    np.testing.assert_allclose(walked.fold_sse, whole.fold_sse, rtol=1e-10)
    assert counter["runs"] < len(grid) + 1
