"""The packing caches of the engine never hand back stale inputs, and results own their data."""

from __future__ import annotations

import gc

import numpy as np
import pytest

import fastsim_panel as fp
from fastsim_panel.cycle import Cycle, load_cycle
from fastsim_panel.engine import pack, simulate, simulate_many


@pytest.fixture(scope="module")
def corolla():
    return fp.load_workbook().vehicles["2016 TOYOTA Corolla 4cyl 2WD"]


def _short_cycle() -> Cycle:
    t = np.arange(0.0, 200.0)
    v = np.clip(np.sin(t / 30.0) * 15.0, 0.0, None)
    return Cycle("wave", t, v)


def test_cycle_changed_in_place_is_packed_again(corolla):
    cyc = _short_cycle()
    before = simulate(corolla, cyc).summary["fuel_kwh"]
    cyc.speed_mps[:] *= 1.2  # a Cycle is frozen, its arrays are not
    after = simulate(corolla, cyc).summary["fuel_kwh"]
    fresh = simulate(corolla, Cycle("wave", cyc.time_s.copy(), cyc.speed_mps.copy())).summary["fuel_kwh"]
    assert after == fresh  # exactly the run of a new cycle with these speeds
    assert after > before * 1.05  # 20 % faster on the same trace costs clearly more fuel


def test_cached_vehicle_under_other_conditions(corolla):
    udds = load_cycle("udds")
    plain = simulate(corolla, udds).summary
    heavy = simulate(corolla, udds, added_mass_kg=300.0).summary
    assert heavy["mass_kg"] == pytest.approx(plain["mass_kg"] + 300.0, abs=1e-9)
    assert heavy["fuel_kwh"] > plain["fuel_kwh"]
    assert simulate(corolla, udds).summary == plain  # back to the first key: the same numbers


def test_invalid_conditions_raise_every_time(corolla):
    udds = load_cycle("udds")
    for _ in range(2):  # a failed packing is never cached
        with pytest.raises(fp.errors.InputError, match="rolling_resistance_factor"):
            simulate(corolla, udds, rolling_resistance_factor=-1.0)


def test_cache_does_not_keep_objects_alive(corolla):
    gc.collect()
    n_veh, n_cyc = len(pack._VEHICLE_CACHE), len(pack._CYCLE_CACHE)
    veh = corolla.replace(name="temporary", drag_coef=0.31)
    cyc = _short_cycle()
    simulate(veh, cyc)
    assert len(pack._VEHICLE_CACHE) == n_veh + 1 and len(pack._CYCLE_CACHE) == n_cyc + 1
    del veh, cyc
    gc.collect()
    assert len(pack._VEHICLE_CACHE) == n_veh and len(pack._CYCLE_CACHE) == n_cyc


def test_result_traces_do_not_alias_the_cached_inputs(corolla):
    udds = load_cycle("udds")
    a = simulate(corolla, udds)
    a.traces["time_s"][:] = -1.0
    a.grade[:] = 5.0
    b = simulate(corolla, udds)
    np.testing.assert_array_equal(b.time_s, udds.time_s)
    np.testing.assert_array_equal(b.grade, udds.grade)
    assert b.summary == simulate(corolla, udds.replace(name="udds")).summary


def test_batch_results_are_separate_runs(corolla):
    cycles = [load_cycle("udds"), load_cycle("hwfet")]
    batch = simulate_many([corolla], cycles)
    for res, cyc in zip(batch, cycles, strict=True):
        single = simulate(corolla, cyc)
        assert len(res.speed_mps) == len(cyc)
        np.testing.assert_array_equal(res.speed_mps, single.speed_mps)
        assert res.summary == single.summary
