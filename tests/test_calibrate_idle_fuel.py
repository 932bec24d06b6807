"""A petrol car's idle fuel and deceleration fuel cut-off: engine option and calibration.

FASTSim's fuel maps pass through the origin, so a conventional car's fuel at standstill is its
accessory load over the map's low-load efficiency, and it keeps that fuel while braking.  A real
engine idles on a fixed fuel flow (the Willans intercept) and cuts its fuel on overrun: the
Argonne D3 2018 Camry (tests/data/diagnose/RESULTS.md) burns 6.0 kW stopped and nothing in most
braking seconds.
"""

import numpy as np
import pytest
from engine_recordings import fuel_recording

from fastsim_panel.calibration import (
    apply_parameters,
    calibrate,
    fuel_map_with_idle_fuel,
    standstill_fuel_kw,
)
from fastsim_panel.cycle import load_cycle
from fastsim_panel.engine import simulate
from fastsim_panel.vehicle import FC_FRAC_GRID, FcType, Powertrain, Vehicle

CUT_MPS = 15.0 / 3.6


def _sedan(**changes) -> Vehicle:
    base = Vehicle(name="test sedan", powertrain=Powertrain.CONV, fc_max_power_kw=150.0, fc_eff_type=FcType.SI,
                   fs_energy_kwh=500.0, mass_override_kg=1600.0, aux_power_kw=0.7)
    return base.replace(**changes)


def test_fuel_cut_off_burns_nothing_on_overrun_and_changes_nothing_else():
    cyc = load_cycle("udds")
    v = np.asarray(cyc.speed_mps, float)
    plain = np.asarray(simulate(_sedan(), cyc).fuel_kw, float)
    cut = np.asarray(simulate(_sedan(fc_fuel_cut_speed_mps=CUT_MPS), cyc).fuel_kw, float)
    decel = np.r_[0.0, np.diff(v)]  # the engine's backward-difference acceleration [m/s2]
    # braking at >= 0.5 m/s2 needs more than any road load at UDDS speeds (1600 kg x 0.5 = 800 N
    # against ~350 N of drag and rolling resistance at 25 m/s): no traction demand
    overrun = (decel <= -0.5) & (v > CUT_MPS + 0.5)
    assert overrun.sum() > 50
    assert plain[overrun].min() > 1.0  # FASTSim idles through braking
    assert np.all(cut[overrun] == 0.0)
    traction = (decel >= 0.3) | (v < 0.01)
    np.testing.assert_array_equal(cut[traction], plain[traction])


def test_negative_fuel_cut_speed_is_refused():
    from fastsim_panel.errors import InputError

    with pytest.raises(InputError, match="fc_fuel_cut_speed_mps must be >= 0"):
        simulate(_sedan(fc_fuel_cut_speed_mps=-1.0), load_cycle("udds"))


def test_idle_fuel_map_is_the_willans_line_through_the_idle_fuel():
    veh = _sedan()
    frac, eff = (np.asarray(a) for a in fuel_map_with_idle_fuel(veh, 11.0))
    # FASTSim's SI map (vehicle.FC_EFF_MAP_DEFAULT): best 0.36 at 20 % of rated power (30 kW)
    p_best, f_best = 30.0, 30.0 / 0.36
    slope = (f_best - 11.0) / (p_best - 0.7)
    grid = (frac > 0.01) & (frac < 0.2)  # above the point carrying the idle fuel, below the best point
    p = frac[grid] * 150.0
    np.testing.assert_allclose(p / eff[grid], 11.0 + slope * (p - 0.7), rtol=1e-9)
    # the map above its best point is kept
    np.testing.assert_allclose(eff[frac >= 0.2], [0.36, 0.35, 0.34, 0.32, 0.30])
    # tabulated on the simulation grid below the best point
    np.testing.assert_allclose(frac[frac < 0.2], FC_FRAC_GRID[FC_FRAC_GRID < 0.2])


@pytest.mark.parametrize("aux_kw", [0.7, 0.55])
def test_standstill_fuel_is_the_idle_fuel(aux_kw):
    # on or between grid points of the simulation (0.15 kW steps at 150 kW): the engine uses the
    # point below, which carries the idle fuel at the accessory load
    veh = apply_parameters(_sedan(aux_power_kw=aux_kw), {"idle_fc_power_kw": 9.0})
    cyc = load_cycle("udds")
    fuel = np.asarray(simulate(veh, cyc).fuel_kw, float)
    stop = np.asarray(cyc.speed_mps) == 0.0
    stop[0] = False  # the run's initial state: no fuel in its first second
    np.testing.assert_allclose(fuel[stop], 9.0, rtol=1e-9)


def test_idle_fuel_measured_at_standstill_then_held_in_the_fit(tmp_path):
    start = _sedan(fc_fuel_cut_speed_mps=CUT_MPS)
    truth = apply_parameters(start, {"fc_eff_scale": 0.9, "idle_fc_power_kw": 8.0})
    tune = [fuel_recording(tmp_path, truth, "udds", 1), fuel_recording(tmp_path, truth, "hwfet", 2)]
    idle = standstill_fuel_kw(start, tune)
    # UDDS: ~190 standstill seconds inside stops, 0.5 kW noise: 3 standard errors 0.11 kW, and
    # the engine's first second (no fuel, inside the first stop) lowers the mean by 0.04 kW
    assert idle == pytest.approx(8.0, abs=0.2)
    res = calibrate(start, tune, ["fc_eff_scale", "idle_fc_power_kw"], objective="rmse",
                    bounds={"idle_fc_power_kw": (idle, idle)})
    assert res.parameters["idle_fc_power_kw"] == pytest.approx(idle, rel=1e-6)
    # the scale on a map reshaped after scaling: the optimiser's xtol 1e-3 of its range (0.8)
    assert res.parameters["fc_eff_scale"] == pytest.approx(0.9, abs=0.01)
