"""The engine's packed inputs (``engine.pack``): a cycle / vehicle packed once, then only the rows /
entries of the run's conditions, equal bit for bit to :func:`step_inputs` / :func:`vehicle_params`
(and the same errors).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import fastsim_panel as fp
from fastsim_panel.conditions import Conditions
from fastsim_panel.cycle import Cycle
from fastsim_panel.engine import pack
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
