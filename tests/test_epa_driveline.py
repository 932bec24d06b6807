"""Torque-converter slip of EXTENDED physics (epa.driveline) and its fit with the maps."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from fastsim_panel import epa
from fastsim_panel.epa.driveline import slip_weight
from fastsim_panel.vehicle import Powertrain

SUBSET = Path(__file__).parent / "data" / "epa" / "tstcar_subset.csv"


@pytest.mark.parametrize("code, expected", [("A", True), ("SA", True), ("CVT", True), ("SCV", True),
                                            ("M", False), ("AM", False), ("AMS", False), (" sa ", True)])
def test_which_transmissions_have_a_converter(code, expected):
    assert epa.driveline.has_torque_converter(code) is expected


def test_slip_falls_linearly_to_lockup_and_only_under_drive():
    v = np.array([0.0, 3.5, 7.0, 20.0, 2.0])
    out = np.array([1.0, 10.0, 10.0, 30.0, -5.0])  # last step: braking / fuel cut
    # 1 - v / 7 m/s where the engine drives: 1, 0.5, 0, 0 (above lock-up), 0 (no drive)
    np.testing.assert_allclose(slip_weight(v, out), [1.0, 0.5, 0.0, 0.0, 0.0])
    fuel = np.array([2.0, 20.0, 20.0, 40.0, 0.5])
    np.testing.assert_allclose(epa.driveline.torque_converter_fuel_kw(v, fuel, out, 0.1), [2.2, 21.0, 20.0, 40.0, 0.5])
    np.testing.assert_array_equal(epa.driveline.torque_converter_fuel_kw(v, fuel, out, 0.0), fuel)


@pytest.fixture(scope="module")
def fleet():
    return epa.build_fleet(epa.read_test_cars(SUBSET))


def test_ftp_slip_adds_fuel_in_the_city_bags(fleet):
    from fastsim_panel.engine import simulate

    veh = next(v for v in fleet.vehicles if v.powertrain is Powertrain.CONV)
    cycles = epa.ftp.load_procedure_cycles()
    plain = epa.run_ftp75(veh, cycles)
    slip = epa.run_ftp75(veh, cycles, tc_slip=0.1)
    # independent: the kernel's FTP trace, 0.1 * w * fuel summed per bag (1 s steps)
    r = simulate(veh, cycles.ftp75)
    extra = 0.1 * slip_weight(r.speed_mps, r.fc_out_kw) * r.fuel_kw / 3600.0
    wins = epa.ftp.ftp_bag_windows(r.time_s, cycles.udds_end_s)
    np.testing.assert_allclose(np.array(slip.bag_fuel_kwh) - plain.bag_fuel_kwh,
                               [extra[m].sum() for m in wins], rtol=1e-9)
    assert all(s > p for s, p in zip(slip.bag_fuel_kwh, plain.bag_fuel_kwh, strict=True))


def test_fit_tc_slip_returns_the_cheapest_grid_point(fleet):
    # The selected slip's maps equal fit_transmission_maps at that slip (same least squares).
    tests = fleet.tests.copy()
    tests["split"] = "fit"  # the subset is small: use every vehicle
    s, maps = epa.engine_map.fit_tc_slip(fleet.vehicles, tests, slips=(0.0, 0.1))
    assert s in (0.0, 0.1)
    direct = epa.engine_map.fit_transmission_maps(fleet.vehicles, tests, tc_slip=s)
    for g, m in maps.items():
        assert m == pytest.approx(direct[g], rel=1e-12)
