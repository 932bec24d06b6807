"""Bundled cycles are read once; every load still returns its own arrays."""

from __future__ import annotations

import numpy as np

from fastsim_panel.cycle import CYCLES_DIR, load_cycle, read_table


def test_bundled_cycle_copies_are_independent():
    a = load_cycle("udds")
    a.speed_mps[:] = 0.0
    b = load_cycle("udds")
    header, rows = read_table(CYCLES_DIR / "udds.csv")
    expected = np.array([float(r[header.index("cycMps")]) for r in rows])
    np.testing.assert_array_equal(b.speed_mps, expected)  # the file's values, exactly
    assert b.speed_mps is not a.speed_mps


def test_bundled_cycle_options_are_part_of_the_key():
    one = load_cycle("udds")
    named = load_cycle("udds", name="city")
    assert (one.name, named.name) == ("udds", "city")
    np.testing.assert_array_equal(one.time_s, named.time_s)
    half = load_cycle("udds", dt_s=0.5)
    assert len(half) == 2 * len(one) - 1  # resampled, not the 1 s cycle from the cache
