"""FTP-75 key-off soak between bag 2 and bag 3 (real engine, committed EPA subset)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from fastsim_panel import epa
from fastsim_panel.engine import simulate
from fastsim_panel.vehicle import Powertrain

SUBSET = Path(__file__).parent / "data" / "epa" / "tstcar_subset.csv"
CELL = dict(thermal=True, ambient_temp_c=22.0, init_temp_c=22.0)


@pytest.fixture(scope="module")
def conv():
    """The subset's conventional vehicles."""
    fleet = epa.build_fleet(epa.read_test_cars(SUBSET), exclude=tuple(epa.FLEET_PARTS))
    return [v for v in fleet.vehicles if v.powertrain is Powertrain.CONV]


@pytest.fixture(scope="module")
def cycles():
    return epa.ftp.load_procedure_cycles()


def test_key_off_redrive_reproduces_the_kernel_before_the_soak(conv, cycles):
    # The re-drive uses the kernel's own step order; before the soak nothing differs, so the
    # fuel must agree to rounding (1e-9 relative: floating point only).
    veh = conv[0]
    res = simulate(veh, cycles.ftp75, **CELL)
    fuel = epa.ftp.key_off_fuel_kw(veh, res, cycles.udds_end_s, **CELL)
    before = res.time_s <= cycles.udds_end_s + 1e-9
    np.testing.assert_allclose(fuel[before], res.fuel_kw[before], rtol=1e-9, atol=1e-12)
    soak = (res.time_s > cycles.udds_end_s + 1e-9) & (res.time_s <= cycles.udds_end_s + epa.ftp.FTP_SOAK_S + 1e-9)
    assert np.all(fuel[soak] == 0.0)  # key-off: no fuel at all
    assert res.fuel_kw[soak].sum() > 0.0  # while the kernel idles through it


def test_key_off_engine_cools_towards_the_cell(conv, cycles):
    # Physics: with no fuel and no heat the engine only loses heat to the 22 degC cell, so its
    # temperature falls monotonically during the soak and stays above the cell; bag 3 then
    # starts cooler than after an idle soak, so (eq. 20 factor <= 1) it uses at least as much
    # fuel, but no more than 2 % more (10 min cools a warm engine by only a few kelvin).
    from fastsim_panel import thermal
    from fastsim_panel.conditions import Conditions

    for veh in conv[:3]:
        res = simulate(veh, cycles.ftp75, **CELL)
        t = res.time_s
        soak = (t > cycles.udds_end_s + 1e-9) & (t <= cycles.udds_end_s + epa.ftp.FTP_SOAK_S + 1e-9)
        on = ~soak
        tr = thermal.simulate_on_trace(
            res.speed_mps, res.fc_out_kw * on, res.fuel_kw * res.temps["fc_eff_factor"] * on,
            param_set=thermal.resolve_param_set(veh, Conditions(**CELL)), init_temp_c=22.0)
        temp = tr.engine_temp_c[soak]
        assert np.all(np.diff(temp) <= 1e-12)
        assert temp[-1] > 22.0
        assert temp[-1] < temp[0]
        idle = epa.run_ftp75(veh, cycles, key_off=False, **CELL)
        off = epa.run_ftp75(veh, cycles, **CELL)
        assert off.bag_fuel_kwh[:2] == pytest.approx(idle.bag_fuel_kwh[:2], rel=1e-9)
        assert idle.bag_fuel_kwh[2] <= off.bag_fuel_kwh[2] <= 1.02 * idle.bag_fuel_kwh[2]


def test_key_off_changes_nothing_without_temperature(conv, cycles):
    # Base physics has no thermal state: soak fuel is outside every bag either way.
    veh = conv[1]
    a = epa.run_ftp75(veh, cycles)
    b = epa.run_ftp75(veh, cycles, key_off=False)
    assert a.bag_fuel_kwh == b.bag_fuel_kwh


