"""simulate_batch: the vehicle x cycle summary table.

Expected values are FASTSim 2.1.5's own outputs (tests/data/reference, SOURCE.txt
there), so a column filled from the wrong summary entry, a unit slip or a row
attached to the wrong vehicle or cycle fails.  The engine's accuracy row by row is
tested in test_engine_reference.py; here the tolerances only need to be far below
what such a mix-up would produce.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from fastsim_panel.batch import SUMMARY_COLUMNS, simulate_batch, simulate_batch_results
from fastsim_panel.engine import simulate
from fastsim_panel.errors import InputError

REF = Path(__file__).parent / "data" / "reference" / "fastsim_2_1_5_cycles.csv"
NAMES = [  # one of each powertrain, all in the bundled workbook and in the reference table
    "2016 TOYOTA Corolla 4cyl 2WD",  # Conv
    "2016 Toyota Prius Two FWD",  # HEV
    "2016 CHEVROLET Volt",  # PHEV
    "2016 Leaf 24 kWh",  # BEV
]
CYCLES = ["udds", "hwfet", "us06"]


@pytest.fixture(scope="module")
def vehicles(bundled_workbook):
    wb = bundled_workbook
    return [wb.vehicles[n] for n in NAMES]


@pytest.fixture(scope="module")
def table(vehicles):
    return simulate_batch(vehicles, CYCLES)


@pytest.fixture(scope="module")
def reference():
    ref = pd.read_csv(REF)
    ref = ref[ref.vehicle_source.str.startswith("FASTSim_py_veh_db.csv")]
    return ref.set_index(["vehicle_name", "cycle"])


def test_columns_and_order(table):
    assert tuple(table.columns) == SUMMARY_COLUMNS
    assert len(table) == len(NAMES) * len(CYCLES)
    # vehicle-major: all cycles of a vehicle, then the next vehicle
    assert list(table.vehicle_name) == [n for n in NAMES for _ in CYCLES]
    assert list(table.cycle) == CYCLES * len(NAMES)
    assert list(table.powertrain) == [p for p in ("Conv", "HEV", "PHEV", "BEV") for _ in CYCLES]
    for col in SUMMARY_COLUMNS[3:]:
        assert table[col].dtype == np.float64, col


def test_values_match_fastsim_2_1_5(table, reference):
    for row in table.itertuples(index=False):
        ref = reference.loc[(row.vehicle_name, row.cycle)]
        where = f"{row.vehicle_name} / {row.cycle}"
        # 1 %: the engine agrees with FASTSim to < 0.3 % on these rows (test_engine_reference);
        # a wrong column or unit is off by far more (mpgge vs kWh/mi, kWh vs kJ, mi vs m)
        if math.isnan(ref.mpgge):
            assert math.isnan(row.mpgge), where  # no fuel used -> not applicable
        else:
            assert row.mpgge == pytest.approx(ref.mpgge, rel=0.01), where
        if row.powertrain in ("PHEV", "BEV"):
            assert row.kwh_per_mi == pytest.approx(ref.kwh_per_mi, rel=0.01), where
        else:
            assert math.isnan(row.kwh_per_mi), where  # not a plug-in: no wall electricity
        # distance: FASTSim's 1609.00 m/mi vs the exact 1609.344 is 0.021 %; 0.05 % allows it
        assert row.dist_mi == pytest.approx(ref.dist_mi, rel=5e-4), where
        assert row.fuel_kwh == pytest.approx(ref.fuel_kwh, rel=0.01, abs=1e-9), where
        assert row.battery_kwh == pytest.approx(ref.ess_chem_kwh, rel=0.01, abs=1e-6), where
        if row.powertrain == "Conv":
            assert math.isnan(row.soc_init) and math.isnan(row.soc_final), where  # no battery
        else:
            # 0.005 SOC: HEV charge balancing stops within FASTSim's ess_to_fuel_ok_error
            assert row.soc_init == pytest.approx(ref.soc_init, abs=0.005), where
            assert row.soc_final == pytest.approx(ref.soc_final, abs=0.005), where
        # trace miss [m/s]: 0.05 m/s is far below the misses that matter (US06: ~1 m/s)
        assert row.trace_miss_mps == pytest.approx(ref.max_speed_shortfall_mps, abs=0.05), where


def test_batch_equals_single_runs(vehicles, table, bundled_cycles):
    """The batched path and ``simulate`` run the same kernel code: the same numbers."""
    cycles = {c: bundled_cycles[c] for c in CYCLES}
    for row in table.itertuples(index=False):
        veh = next(v for v in vehicles if v.name == row.vehicle_name)
        single = simulate(veh, cycles[row.cycle]).summary
        for col in SUMMARY_COLUMNS[3:]:
            expected = single[col]
            got = getattr(row, col)
            if expected is None:
                assert math.isnan(got), (row.vehicle_name, row.cycle, col)
            else:
                # 1e-12 relative: same per-run code, serial vs threaded build of the kernel
                # (only floating-point contraction could differ)
                assert got == pytest.approx(expected, rel=1e-12, abs=1e-12), (row.vehicle_name, row.cycle, col)


def test_progress_callback_and_chunks(vehicles, table):
    calls = []
    frame = simulate_batch(vehicles, CYCLES, chunk_runs=5, progress=lambda d, n: calls.append((d, n)))
    total = len(NAMES) * len(CYCLES)
    assert calls == [(5, total), (10, total), (total, total)]
    # chunking does not change any number
    pd.testing.assert_frame_equal(frame, table)


def test_accepts_mapping_cycle_objects_and_returns_results(vehicles, bundled_workbook, bundled_cycles):
    wb = bundled_workbook
    one = {NAMES[0]: wb.vehicles[NAMES[0]]}
    cyc = bundled_cycles["hwfet"]
    frame = simulate_batch(one, [cyc])
    assert list(frame.vehicle_name) == [NAMES[0]] and list(frame.cycle) == [cyc.name]
    results = simulate_batch_results(one, [cyc])
    assert results[0].traces is None  # summary-only mode
    assert results[0].summary["mpgge"] == frame.mpgge[0]


def test_conditions_reach_the_engine(vehicles):
    conv = vehicles[:1]
    base = simulate_batch(conv, ["hwfet"])
    wind = simulate_batch(conv, ["hwfet"], headwind_mps=5.0)
    heavy = simulate_batch(conv, ["hwfet"], added_mass_kg=500.0)
    # physics: a headwind raises aerodynamic drag, added mass raises rolling and inertial
    # load, so both need more fuel per mile (the size is the engine's business)
    assert wind.mpgge[0] < base.mpgge[0] * 0.97
    assert heavy.mpgge[0] < base.mpgge[0] * 0.99
    assert wind.dist_mi[0] == pytest.approx(base.dist_mi[0], rel=1e-9)  # the trace is still followed


def test_bad_input(vehicles):
    with pytest.raises(TypeError, match="unknown condition"):
        simulate_batch(vehicles[:1], ["udds"], ambient_temperature=5)
    with pytest.raises(InputError):
        simulate_batch(vehicles[:1], ["no_such_cycle"])
    with pytest.raises(TypeError, match="Vehicle"):
        simulate_batch(["2016 TOYOTA Corolla 4cyl 2WD"], ["udds"])
    with pytest.raises(ValueError, match="chunk_runs"):
        simulate_batch(vehicles[:1], ["udds"], chunk_runs=0)


def test_empty_inputs_give_an_empty_table(vehicles):
    frame = simulate_batch([], ["udds"])
    assert tuple(frame.columns) == SUMMARY_COLUMNS and len(frame) == 0
