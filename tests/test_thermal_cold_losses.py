"""Cold losses outside eq. 20: oil viscosity friction, drivetrain warm-up, and their FTP use."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from fastsim_panel import epa
from fastsim_panel.thermal import cold_losses as cl
from fastsim_panel.vehicle import Powertrain

SUBSET = Path(__file__).parent / "data" / "epa" / "tstcar_subset.csv"


def test_oil_viscosity_reproduces_the_grade_points():
    # The Vogel constants were set from a 0W-20's 44 mm2/s at 40 degC and 8.5 at 100 degC:
    # their ratio 5.18 must come back (1 %: B rounded to 749 K).
    assert cl.oil_viscosity_ratio(40.0, 100.0) == pytest.approx(44.0 / 8.5, rel=0.01)
    # monotone: colder is thicker; equal temperatures give 1 exactly
    r = cl.oil_viscosity_ratio(np.array([-20.0, -7.0, 22.0, 60.0, 90.0]))
    assert np.all(np.diff(r) < 0) and r[-1] == pytest.approx(1.0, abs=1e-12)


def test_friction_multiplier_is_the_viscosity_power_and_one_when_warm():
    nu = float(cl.oil_viscosity_ratio(-7.0))
    assert float(cl.friction_multiplier(-7.0)) == pytest.approx(nu ** 0.24, rel=1e-12)
    np.testing.assert_array_equal(cl.friction_multiplier(np.array([90.0, 110.0])), [1.0, 1.0])


def test_drivetrain_warms_with_distance():
    # T = Tw - (Tw - Ts) exp(-d/d0): at d0 the gap is 1/e of the soak gap.
    t = cl.drivetrain_temp_c(np.array([0.0, cl.DRIVETRAIN_WARM_DIST_M]), -7.0)
    assert t[0] == pytest.approx(-7.0)
    assert t[1] == pytest.approx(60.0 - 67.0 / math.e, rel=1e-12)
    np.testing.assert_array_equal(cl.drivetrain_temp_c(np.array([0.0, 5e3]), 70.0), [70.0, 70.0])


def test_oil_lag_step_response():
    # implicit-Euler lag, tau = 300 s at dt = 1 s: after 300 steps the response is
    # 1 - (300/301)^300 = 0.6327 of the step (the exact first-order value 0.6321 within 0.1 %).
    x = np.r_[0.0, np.ones(300)]
    y = cl.lagged_temp_c(x, 300.0, 1.0)
    assert y[0] == 0.0 and y[300] == pytest.approx(1.0 - (300 / 301) ** 300, rel=1e-9)
    np.testing.assert_array_equal(cl.lagged_temp_c(x, 0.0), x)


def test_cold_loss_terms_scale_and_vanish_when_warm_or_off():
    n = 5
    speed = np.array([0.0, 5.0, 10.0, 10.0, 0.0])
    fuel = np.array([2.0, 10.0, 20.0, 0.0, 2.0])  # step 3: fuel cut (engine not fuelled)
    out = np.array([0.0, 3.0, 6.0, -2.0, 0.0])
    cold = np.full(n, -7.0)
    e1, d1 = cl.cold_loss_terms(speed, np.zeros(n), cold, fuel, out, 2.0, -7.0, oil_lag_s=0.0)
    e2, _ = cl.cold_loss_terms(speed, np.zeros(n), cold, fuel, out, 4.0, -7.0, oil_lag_s=0.0)
    np.testing.assert_allclose(e2, 2.0 * e1, rtol=1e-12)  # friction ~ displacement
    m = float(cl.friction_multiplier(-7.0))
    # engine: Vd (1 + v / 10) (m - 1) while fuelled
    np.testing.assert_allclose(e1, [2.0 * (m - 1), 2.0 * 1.5 * (m - 1), 2.0 * 2.0 * (m - 1), 0.0, 2.0 * (m - 1)])
    md = float(cl.friction_multiplier(-7.0, cl.DRIVETRAIN_WARM_TEMP_C))
    # drivetrain: (m_d - 1) x the fuel of the positive shaft power (out / eff = fuel)
    np.testing.assert_allclose(d1, [0.0, (md - 1) * 10.0, (md - 1) * 20.0, 0.0, 0.0])
    e3, d3 = cl.cold_loss_terms(speed, np.zeros(n), np.full(n, 95.0), fuel, out, 2.0, 70.0, oil_lag_s=0.0)
    np.testing.assert_array_equal(e3, 0.0)
    np.testing.assert_array_equal(d3, 0.0)


@pytest.fixture(scope="module")
def conv_vehicle():
    fleet = epa.build_fleet(epa.read_test_cars(SUBSET))
    t = fleet.tests.reset_index(drop=True)
    i = next(j for j, v in enumerate(fleet.vehicles) if v.powertrain is Powertrain.CONV)
    return fleet.vehicles[i], float(t.loc[i, "displacement_l"])


def test_ftp_with_zero_cold_losses_is_the_plain_ftp(conv_vehicle):
    veh, disp = conv_vehicle
    cond = dict(thermal=True, ambient_temp_c=22.0, init_temp_c=22.0)
    plain = epa.run_ftp75(veh, **cond)
    zero = epa.run_ftp75(veh, cold_losses=epa.ColdLosses(0.0, 0.0, disp), **cond)
    assert zero.bag_mpgge == pytest.approx(plain.bag_mpgge, rel=1e-12)
    assert zero.weighted_mpgge == pytest.approx(plain.weighted_mpgge, rel=1e-12)


def test_cold_losses_hit_the_cold_bag_hardest_and_more_at_20_degf(conv_vehicle):
    veh, disp = conv_vehicle
    losses = epa.ColdLosses(1.0, 0.05, disp)
    extra = {}
    for temp in (22.0, epa.COLD_FTP_TEMP_C):
        cond = dict(thermal=True, ambient_temp_c=temp, init_temp_c=temp)
        base, eng, drv = epa.ftp.ftp75_cold_terms(veh, None, disp, **cond)
        with_l = epa.run_ftp75(veh, cold_losses=losses, **cond)
        # the bags' fuel grows by exactly f E + a D (the terms are linear in the amplitudes)
        np.testing.assert_allclose(np.array(with_l.bag_fuel_kwh) - base.bag_fuel_kwh, 1.0 * eng + 0.05 * drv,
                                   rtol=1e-12, atol=1e-12)
        extra[temp] = (np.array(with_l.bag_fuel_kwh) / base.bag_fuel_kwh) - 1.0
        assert extra[temp][0] > extra[temp][2] > 0.0  # bag 1 (cold start) > bag 3 (after the soak)
    assert np.all(extra[epa.COLD_FTP_TEMP_C] > extra[22.0])


def test_cycle_mpgge_adds_the_cold_loss_fuel(conv_vehicle):
    from fastsim_panel.cycle import load_cycle
    from fastsim_panel.engine import simulate
    from fastsim_panel.epa.ftp import cycle_mpgge

    veh, disp = conv_vehicle
    cyc = load_cycle("udds")
    cond = dict(thermal=True, ambient_temp_c=epa.COLD_FTP_TEMP_C, init_temp_c=epa.COLD_FTP_TEMP_C)
    r = simulate(veh, cyc, **cond)
    assert cycle_mpgge(veh, cyc, None, **cond)[0] == pytest.approx(r.summary["mpgge"], rel=1e-12)
    # independent: the terms on the kernel's trace, fuel scaled by F0 / (F0 + f E + a D)
    eng, drv = cl.cold_loss_terms(r.speed_mps, r.dist_m, r.temps["oil_temp_c"], r.fuel_kw, r.fc_out_kw,
                                  disp, epa.COLD_FTP_TEMP_C)
    f0 = r.fuel_kw.sum()
    want = r.summary["mpgge"] * f0 / (f0 + (0.5 * eng + 0.2 * drv).sum())
    got = cycle_mpgge(veh, cyc, epa.ColdLosses(0.5, 0.2, disp), **cond)[0]
    assert got == pytest.approx(want, rel=1e-12) and got < r.summary["mpgge"]
