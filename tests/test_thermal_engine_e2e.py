"""Thermal models end to end through ``fastsim_panel.engine.simulate(..., thermal=True, ...)``."""

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import fastsim_panel as fp
from fastsim_panel.cycle import repeat
from fastsim_panel.thermal import get_param_set, simulate_on_trace
from fastsim_panel.units import J_PER_BTU, KG_PER_LB, MPS_PER_MPH, W_PER_KW

CAMRY_COLD = Path(__file__).parent / "data" / "thermal" / "61811011 Test Data.txt"


@pytest.fixture(scope="module")
def wb(bundled_workbook):
    return bundled_workbook


@pytest.fixture(scope="module")
def udds(bundled_cycles):
    return bundled_cycles["udds"]


@pytest.mark.parametrize("name, rel", [
    ("2012 Ford Fusion", 1e-9),  # float round-off
    # a hybrid's engine cools a few tenths of a kelvin below its thermostat band while it is off
    # (2.3 W/K closed-thermostat loss, 50 kJ/K): restarts then run at a factor just under 1
    ("2016 Toyota Prius Two FWD", 1e-4),
    ("2022 Renault Zoe ZE50 R135", 1e-9),
])
def test_hot_start_at_22c_reproduces_base_fastsim(wb, udds, name, rel):
    """Hot start at the dyno's 22 degC with the default sets: engine in its thermostat band (factor 1),
    cabin at its set-point with no sun or sky load (HVAC 0 kW) -> base FASTSim."""
    veh = wb.vehicles[name]
    base = fp.simulate(veh, udds)
    hot = fp.simulate(veh, udds, thermal=True)
    for key in ("fuel_kwh", "battery_kwh"):
        assert hot.summary[key] == pytest.approx(base.summary[key], rel=rel, abs=1e-12)
    assert np.all(hot.temps["hvac_kw"] == 0.0)


def test_colder_start_costs_more_fuel(wb, udds):
    veh = wb.vehicles["2012 Ford Fusion"]
    fuel = [fp.simulate(veh, udds, thermal=True, ambient_temp_c=t, init_temp_c=t).summary["fuel_kwh"]
            for t in (22.0, -7.0, -17.8)]
    hot = fp.simulate(veh, udds, thermal=True).summary["fuel_kwh"]
    assert hot < fuel[0] < fuel[1] < fuel[2]


def test_kernel_and_prescribed_trace_drivers_agree(wb, udds):
    """Same physics, two drivers: the kernel's cold run equals the warm run's shaft power replayed
    through simulate_on_trace (a conventional car's shaft power does not depend on the engine's
    efficiency; HVAC off in this set).  1e-9: float round-off."""
    veh = wb.vehicles["2012 Ford Fusion"]
    kw = dict(thermal=True, thermal_params="fusion_2011_tuned", ambient_temp_c=22.0)
    warm = fp.simulate(veh, udds, **kw)
    cold = fp.simulate(veh, udds, init_temp_c=22.0, **kw)
    tr = simulate_on_trace(warm.speed_mps, warm.fc_out_kw, warm.fuel_kw, param_set="fusion_2011_tuned",
                           ambient_temp_c=22.0, init_temp_c=22.0)
    np.testing.assert_allclose(cold.fuel_kw[1:], tr.fuel_kw[1:], rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(cold.temps["engine_temp_c"][1:], tr.engine_temp_c[1:], rtol=1e-9, atol=1e-9)


def test_repeated_us06_at_minus_17_8c_figure_es6_shape(wb):
    """Report Figure ES-6 / 23 (Fusion, four US06 at 0 degF = -17.8 degC): the cold engine burns noticeably
    more fuel than the hot-start model at first and the gap closes as it warms ("virtually eliminating
    the discrepancy" once thermal state is modelled; the figure's values are not in the text).
    Physical range for the warm-up time (energy balance, eq. 29, before the thermostat opens):
    the engine must absorb mc (T_open - T_amb) = 50.2 kJ/K * 107.2 K = 5.38 MJ.  With the warm fuel
    power as heat source it takes t_hi; with the warm fuel divided by the coldest efficiency factor
    f(-17.8 degC) = 0.285 it takes t_lo; the real cold fuel lies between, so t_warm in [t_lo, 1.05 t_hi]
    (5 %: convective loss of a closed-thermostat engine, < 200 W against ~9 kW absorbed)."""
    veh = wb.vehicles["2012 Ford Fusion"]
    us06 = fp.load_cycle("us06")
    n1 = len(us06)
    cyc = repeat(us06, 4)
    kw = dict(thermal=True, thermal_params="fusion_2011_tuned", ambient_temp_c=-17.8)
    hot = fp.simulate(veh, cyc, **kw)
    cold = fp.simulate(veh, cyc, init_temp_c=-17.8, **kw)
    penalty = [cold.fuel_kw[k * n1:(k + 1) * n1].sum() / hot.fuel_kw[k * n1:(k + 1) * n1].sum() - 1.0
               for k in range(4)]
    assert penalty[0] > 0.10  # "noticeably more"
    assert all(p < 0.005 for p in penalty[1:])  # the gap has closed after the first US06
    p = get_param_set("fusion_2011_tuned")
    e_kj = p.fc_thermal_mass_kj_per_k * (p.tstat_open_start_c + 17.8)
    waste_warm = np.clip(hot.fuel_kw - hot.fc_out_kw, 0, None)
    f0 = (p.fc_temp_eff_offset + p.fc_temp_eff_slope_per_k * -17.8) / (
        p.fc_temp_eff_offset + p.fc_temp_eff_slope_per_k * p.tstat_open_start_c)
    waste_cold_max = np.clip(hot.fuel_kw / f0 - hot.fc_out_kw, 0, None)
    t_hi = int(np.argmax(np.cumsum(p.fc_comb_heat_frac * waste_warm) >= e_kj))
    t_lo = int(np.argmax(np.cumsum(p.fc_comb_heat_frac * waste_cold_max) >= e_kj))
    t_warm = int(np.argmax(cold.temps["engine_temp_c"] >= p.tstat_open_start_c))
    assert t_lo <= t_warm <= 1.05 * t_hi
    assert t_warm < n1  # warm within the first US06, as in Figure 23


def test_camry_cold_start_through_the_engine(wb, udds):
    """The camry_2018_d3 set on FASTSim's 2016 Camry (engine kernel, its own shaft power): bag-1 cold
    excess within 3 points of the ANL D3 test 61811011 (+14.5 % measured here from fuel flow; 3 points =
    the dyno's hot-to-hot repeatability over bag 1, 2.0 %, rounded up)."""
    d = pd.read_csv(CAMRY_COLD)
    fuel, speed = d.iloc[1:, 1].to_numpy(float), d.iloc[1:, 2].to_numpy(float) * MPS_PER_MPH
    n = 505
    offs = range(1900, 2100)
    off = min(offs, key=lambda o: np.mean(np.abs(speed[o:o + n] - speed[:n])))
    measured = fuel[:n].sum() / fuel[off:off + n].sum() - 1.0
    veh = wb.vehicles["2016 TOYOTA Camry 4cyl 2WD"]
    kw = dict(thermal=True, thermal_params="camry_2018_d3", ambient_temp_c=22.0)
    hot = fp.simulate(veh, udds, **kw)
    cold = fp.simulate(veh, udds, init_temp_c=22.0, **kw)
    simulated = cold.fuel_kw[:n].sum() / hot.fuel_kw[:n].sum() - 1.0
    assert simulated == pytest.approx(measured, abs=0.03)
    # sanity of the unit chain (kW per cc/s of the certification fuel): the hot phase's mean fuel
    # power over UDDS is that of a ~34 mpg mid-size car, 15-25 kW
    kw_per_ccps = 0.743 * 18344.0 * J_PER_BTU / KG_PER_LB / W_PER_KW / 1.0e3
    assert 15.0 < fuel[off:off + 1369].mean() * kw_per_ccps < 25.0


@pytest.mark.parametrize("set_name, amb_c, loss, tol", [
    ("bev", -6.7, 0.41, 0.11),
    ("bev", 35.0, 0.17, 0.08),
])
def test_bev_hvac_range_loss_matches_aaa_2019(wb, udds, set_name, amb_c, loss, tol):
    """AAA, "Electric Vehicle Range Testing" (Feb. 2019, five BEVs on a dynamometer, city driving):
    with the HVAC on, range fell 41 % on average at 20 degF (-6.7 degC) and 17 % at 95 degF (35 degC).
    Cabin and heat-pump parameters are estimates (param_sets.json), so the tolerance covers the
    spread between heat-pump and PTC heating (bev vs bev_ptc differ by ~12 points) and AC sizing."""
    veh = wb.vehicles["2017 CHEVROLET Bolt"]
    base = fp.simulate(veh, udds).summary["kwh_per_mi"]
    cold = fp.simulate(veh, udds, thermal=True, thermal_params=set_name, ambient_temp_c=amb_c,
                       init_temp_c=amb_c).summary["kwh_per_mi"]
    assert 1.0 - base / cold == pytest.approx(loss, abs=tol)


def test_thermal_history_is_in_the_result(wb, udds):
    veh = wb.vehicles["2012 Ford Fusion"]
    res = fp.simulate(veh, udds, thermal=True, ambient_temp_c=-7.0, init_temp_c=-7.0)
    t = res.temps["engine_temp_c"]
    assert t.shape == res.time_s.shape
    assert t[0] == pytest.approx(-7.0, abs=1.0) and t.max() > 40.0
    assert np.all((res.temps["fc_eff_factor"] > 0) & (res.temps["fc_eff_factor"] <= 1.0))


def test_phev_engine_runs_for_cabin_heat(wb, udds):
    """Report 3.3.3: a PHEV's engine is commanded on when the cabin needs heat, even with a full battery.
    At 22 degC the Volt drives UDDS on electricity alone; soaked at -7 degC it burns fuel."""
    veh = wb.vehicles["2016 CHEVROLET Volt"]
    warm = fp.simulate(veh, udds, thermal=True, ambient_temp_c=22.0, init_temp_c=22.0)
    cold = fp.simulate(veh, udds, thermal=True, ambient_temp_c=-7.0, init_temp_c=-7.0)
    assert warm.summary["fuel_kwh"] == 0.0
    assert cold.summary["fuel_kwh"] > 1.0
    assert cold.temps["engine_on_request"][1] == 1.0
    assert cold.temps["cabin_temp_c"][-1] > -7.0 + 5.0  # the coolant heat reached the cabin


def _fe_loss(veh, cyc, cold_c=-6.7, warm_c=25.0):
    """Fractional loss of fuel economy (or range), cold start at 20 degF vs cold start at 77 degF."""
    w = fp.simulate(veh, cyc, thermal=True, ambient_temp_c=warm_c, init_temp_c=warm_c).summary
    c = fp.simulate(veh, cyc, thermal=True, ambient_temp_c=cold_c, init_temp_c=cold_c).summary
    if w["mpgge"]:
        return 1.0 - c["mpgge"] / w["mpgge"]
    return 1.0 - w["kwh_per_mi"] / c["kwh_per_mi"]


def test_cold_weather_fuel_economy_loss_matches_doe_fact_1164(wb, udds):
    """U.S. DOE VTO Fact of the Week #1164 (14 Dec 2020, from fueleconomy.gov "Fuel Economy in Cold
    Weather", laboratory FTP tests): city fuel economy at 20 degF vs 77 degF is ~15 % lower for
    conventional gasoline cars (Fact #818, 2014, ORNL over 600 vehicles: 12 %), ~30 % for hybrids and
    nearly 40 % for all-electric vehicles.  Default parameter sets, UDDS cold start at both temperatures.
    Tolerances: conventional 15 +- 5 points (spans the 12 % and 15 % publications and car-to-car spread);
    BEV 40 +- 8 points (cabin parameters are estimates).  Hybrids: only the published ordering
    (hybrid loss > conventional) is asserted here; with the engine heating the cabin the model gives
    23-31 % (tests/test_thermal_workbook_hev_heat.py; battery temperature effects are not modelled,
    report 3.3.2)."""
    conv = [_fe_loss(wb.vehicles[n], udds) for n in
            ("2012 Ford Fusion", "2016 TOYOTA Camry 4cyl 2WD", "2016 TOYOTA Corolla 4cyl 2WD")]
    for loss in conv:
        assert loss == pytest.approx(0.15, abs=0.05)
    assert _fe_loss(wb.vehicles["2017 CHEVROLET Bolt"], udds) == pytest.approx(0.40, abs=0.08)
    assert _fe_loss(wb.vehicles["2016 Toyota Prius Two FWD"], udds) > max(conv)
