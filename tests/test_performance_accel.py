"""Acceleration test: crossing-time arithmetic, traction and power physics, FASTSim 0-60."""

import math
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

sys.path.insert(0, str(Path(__file__).parent))
import fastsim_csv as fc  # noqa: E402

from fastsim_panel import units  # noqa: E402
from fastsim_panel.engine import components as comp  # noqa: E402
from fastsim_panel.performance import QUARTER_MILE_M, accel_test, first_crossing_time  # noqa: E402

REF = pd.read_csv(Path(__file__).parent / "data" / "label" / "fastsim_2_1_5_label_fe.csv")


def _veh(name):
    return fc.vehicle_for_source(REF[REF.vehicle_name == name].vehicle_source.iloc[0])


def test_first_crossing_time_hand():
    t = np.array([0.0, 1.0, 2.0, 3.0])
    v = np.array([0.0, 10.0, 20.0, 25.0])
    assert first_crossing_time(t, v, 15.0) == pytest.approx(1.5)
    assert first_crossing_time(t, v, 22.5) == pytest.approx(2.5)
    assert first_crossing_time(t, v, 0.0) == 0.0
    assert math.isnan(first_crossing_time(t, v, 30.0))
    # equals FASTSim's np.interp(60, mph, t) on a monotonic trace
    assert first_crossing_time(t, v, 12.3) == pytest.approx(np.interp(12.3, v, t))


@pytest.mark.parametrize("name", ["2016 TOYOTA Corolla 4cyl 2WD", "2016 Toyota Prius Two FWD",
                                  "2017 CHEVROLET Bolt", "2016 CHEVROLET Volt"])
def test_0_60_matches_fastsim(name):
    r = REF[REF.vehicle_name == name].iloc[0]
    res = accel_test(_veh(name))
    # same physics as FASTSim 2.1.5: within 1 % (exact-unit vs FASTSim's 2.2369 mph/(m/s), ~0.02 %)
    assert res.accel_0_60_s == pytest.approx(r.accel_0_60_s, rel=0.01)
    assert res.accel_0_30_s < res.accel_0_60_s
    assert res.accel_30_60_s == pytest.approx(res.accel_0_60_s - res.accel_0_30_s)
    assert np.all(np.diff(res.time_s) == pytest.approx(0.1))


def test_traction_limited_passing_time():
    # a Model 3 with unlimited power: only tyre grip limits it.  Traction force
    # F = mu f_drive m g / (1 + h_cg mu / L) (FASTSim), a = F / m; 30-60 mph by hand = 13.41 m/s / a.
    base = _veh("2022 Tesla Model 3 RWD")
    veh = base.replace(mc_max_power_kw=5000.0, ess_max_power_kw=8000.0, mc_time_to_peak_s=0.01,
                       ess_max_energy_kwh=500.0)
    a_max = veh.wheel_friction_coef * veh.drive_axle_weight_frac * units.GRAVITY_MPS2 / (
        1 + veh.cg_height_m * veh.wheel_friction_coef / veh.wheel_base_m)
    assert comp.max_traction_accel_mps2(veh) == pytest.approx(a_max)
    res = accel_test(veh)
    expected = units.mph_to_mps(30.0) / a_max
    # 3 %: drag + rolling take ~4 % of the traction force at these speeds, partly offset by FASTSim
    # applying the grip limit to power at the step-end speed (+1.5-2 % at 13-27 m/s, 0.1 s steps)
    assert res.accel_30_60_s == pytest.approx(expected, rel=0.03)
    # more grip -> quicker; and it is the same car otherwise
    grippy = accel_test(veh.replace(wheel_friction_coef=1.0))
    assert grippy.accel_30_60_s < res.accel_30_60_s * 0.8
    # the real car is slower than the grip limit (power-limited above ~30 mph)
    assert accel_test(base).accel_0_60_s > res.accel_0_60_s


def test_power_limited_energy_bound():
    # no car can gain kinetic energy faster than its rated power: t(0-60) >= 0.5 m v^2 / P
    for name in ("2016 TOYOTA Corolla 4cyl 2WD", "2016 Leaf 24 kWh"):
        veh = _veh(name)
        res = accel_test(veh)
        p_kw = max(veh.fc_max_power_kw, 0) + (veh.mc_max_power_kw if veh.ess_max_energy_kwh > 0 else 0)
        v60 = units.mph_to_mps(60.0)
        t_min = 0.5 * comp.vehicle_mass_kg(veh) * v60**2 / (p_kw * 1000.0)
        assert t_min < res.accel_0_60_s < 3 * t_min  # a factor 3 allows losses, ramps and grip limits


def test_quarter_mile_hand_consistency():
    res = accel_test(_veh("2017 CHEVROLET Bolt"))
    # distance at the quarter-mile time is a quarter mile; the speed there is the trace speed
    assert np.interp(res.quarter_mile_s, res.time_s, res.dist_m) == pytest.approx(QUARTER_MILE_M, rel=1e-9)
    # average speed over the quarter mile lies between 0 and the speed reached
    avg = QUARTER_MILE_M / res.quarter_mile_s
    assert 0.5 * res.quarter_mile_speed_mps < avg < res.quarter_mile_speed_mps
    assert res.max_speed_mps <= units.mph_to_mps(90.0) + 1e-9


def test_heavier_or_uphill_is_slower():
    veh = _veh("2016 TOYOTA Corolla 4cyl 2WD")
    base = accel_test(veh).accel_0_60_s
    assert accel_test(veh, added_mass_kg=300.0).accel_0_60_s > base
    assert accel_test(veh, grade=0.05).accel_0_60_s > base


def test_never_reaches_60():
    res = accel_test(_veh("2020 Hero Splendor+ 100cc"))
    assert math.isnan(res.accel_0_60_s) and math.isnan(res.accel_30_60_s)
    assert res.max_speed_mps < units.mph_to_mps(60.0)
    assert math.isfinite(res.accel_0_30_s)
