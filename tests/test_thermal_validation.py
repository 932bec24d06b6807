"""Thermal models against independent data: FASTSim 2.1.5's thermal Fusion and the ANL D3
2018 Camry cold-start dynamometer test (fuel flow), driven with prescribed power traces."""

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from fastsim_panel.thermal import get_param_set, simulate_on_trace
from fastsim_panel.thermal.tuning import tune_warmup
from fastsim_panel.units import J_PER_BTU, KG_PER_LB, MPS_PER_KMH, MPS_PER_MPH, W_PER_KW
from fastsim_panel.vehicle import Powertrain

DATA = Path(__file__).parent / "data"
F2_COLD = DATA / "thermal" / "f2_thermal_2012_Ford_Fusion_udds_cold_start_-7C.csv"
F2_HOT = DATA / "thermal" / "f2_thermal_2012_Ford_Fusion_udds_hot_start_22C.csv"
F2_BASE = DATA / "reference" / "traces" / "f2_conv_2012_Ford_Fusion_udds.csv"
CAMRY_COLD = DATA / "thermal" / "61811011 Test Data.txt"
CAMRY_HOT = DATA / "recordings" / "61811012 Test Data.txt"

# ---------------------------------------------------------------- FASTSim 2.1.5 thermal Fusion


def _fusion_runs():
    base = pd.read_csv(F2_BASE)
    kw = dict(param_set="fusion_2011_tuned")
    cold = simulate_on_trace(base.ach_speed_mps, base.fc_out_kw, base.fuel_power_kw,
                             ambient_temp_c=-7.0, init_temp_c=-7.0, **kw)
    hot = simulate_on_trace(base.ach_speed_mps, base.fc_out_kw, base.fuel_power_kw,
                            ambient_temp_c=22.0, init_temp_c=None, **kw)
    return base, cold, hot


@pytest.mark.slow
def test_cold_start_penalty_same_sign_and_order_as_fastsim2():
    """FASTSim 2.1.5 (thermal Fusion, UDDS): -7 degC cold start uses 37.6 % more fuel than its 22 degC
    hot start.  Different model and parameters (its yaml vs Table 3), so only sign and order of
    magnitude are comparable: ratio of the excesses within [0.5, 2]."""
    f2_cold, f2_hot = pd.read_csv(F2_COLD), pd.read_csv(F2_HOT)
    f2_excess = f2_cold.fuel_power_kw.sum() / f2_hot.fuel_power_kw.sum() - 1.0
    assert f2_excess == pytest.approx(0.376, abs=0.001)  # the reference file itself
    _, cold, hot = _fusion_runs()
    ours = cold.fuel_kw.sum() / hot.fuel_kw.sum() - 1.0
    assert ours > 0.0
    assert 0.5 < ours / f2_excess < 2.0


def test_engine_warm_up_shape_matches_fastsim2():
    """Engine temperature rise after a -7 degC soak on UDDS: within 15 K of FASTSim 2.1.5 for the first
    600 s (before FASTSim-2's thermostat-less overshoot past 130 degC, README of reference/), and
    monotone while below the thermostat (heat input is positive at idle, losses of a cold engine small)."""
    f2 = pd.read_csv(F2_COLD)
    _, cold, _ = _fusion_runs()
    t = np.arange(0, 601)
    assert np.max(np.abs(cold.engine_temp_c[t] - f2.engine_c.to_numpy()[t])) < 15.0
    below = cold.engine_temp_c < 85.0
    first_warm = int(np.argmin(below))
    assert np.all(np.diff(cold.engine_temp_c[:first_warm]) > -0.05)
    # both reach 80 degC within the first UDDS (FASTSim-2 at 507 s): warm-up times within a factor 1.5
    t80_f2 = int(np.argmax(f2.engine_c.to_numpy() >= 80.0))
    t80 = int(np.argmax(cold.engine_temp_c >= 80.0))
    assert 1 / 1.5 < t80 / t80_f2 < 1.5


# ---------------------------------------------------------------- ANL D3 2018 Camry cold start

# Tier II EEE certification fuel as used by NREL for these files (README of the recording):
# 0.743 g/mL, LHV 18,344 BTU/lbm -> kW per cc/s
FUEL_KW_PER_CCPS = 0.743 * 18344.0 * J_PER_BTU / KG_PER_LB / W_PER_KW / 1.0e3
# FASTSim database row "2016 TOYOTA Camry 4cyl 2WD" (closest FASTSim vehicle): SI map, 149 kW
FC_MAX_KW = 149.0
SI_FRAC = np.array([0, .005, .015, .04, .06, .10, .14, .20, .40, .60, .80, 1.00])
SI_EFF = np.array([.10, .12, .16, .22, .28, .33, .35, .36, .35, .34, .32, .30])
BAG1_S = 505  # FTP bag 1: the cold-start phase of the UDDS
FIT_S = 300  # tuning window; 300-505 s is held out


def _read_d3(path):
    d = pd.read_csv(path)
    return d.iloc[1:, 1].to_numpy(float), d.iloc[1:, 2].to_numpy(float) * MPS_PER_MPH  # drop duplicate t=0


def _align(speed_ref, speed, n, search):
    """Offset of ``speed`` whose n samples best match ``speed_ref[:n]`` (least mean |difference|)."""
    search = [o for o in search if o + n <= len(speed)]
    errs = [np.mean(np.abs(speed[o:o + n] - speed_ref[:n])) for o in search]
    return int(search[int(np.argmin(errs))])


@pytest.fixture(scope="module")
def camry():
    fuel_ccps, speed = _read_d3(CAMRY_COLD)
    n = 1369
    off = _align(speed, speed, n, range(1900, 2100))  # the hot UDDS after the soak
    cold_kw = fuel_ccps[:n] * FUEL_KW_PER_CCPS
    hot_kw = fuel_ccps[off:off + n] * FUEL_KW_PER_CCPS
    # warm shaft power from the warm fuel through FASTSim's SI map (out / eff(out / max) = fuel)
    out_grid = np.linspace(0.0, FC_MAX_KW, 20001)
    fuel_grid = out_grid / np.interp(out_grid / FC_MAX_KW, SI_FRAC, SI_EFF)
    out_kw = np.interp(hot_kw, fuel_grid, out_grid)
    fuel12, speed12 = _read_d3(CAMRY_HOT)
    off12 = _align(speed, speed12, n, range(0, 200))
    return dict(speed=speed[:n], cold=cold_kw, hot=hot_kw, out=out_kw,
                hot12=fuel12[off12:off12 + n] * FUEL_KW_PER_CCPS)


def _excess(a, b, sl):
    return a[sl].sum() / b[sl].sum() - 1.0


def test_measured_camry_cold_start_excess(camry):
    """The recording's cold-start excess over bag 1, computed here from fuel flow (aligned on speed):
    +14.5 % (the recording's README, with a hot phase shifted by ~20 s, says ~+12 %).  The dyno's own
    repeatability, hot UDDS of test 61811012 vs the hot phase of 61811011, is 2.0 % over bag 1 and
    4.2 % over 300-505 s: the tolerances below."""
    bag1 = slice(0, BAG1_S)
    held = slice(FIT_S, BAG1_S)
    assert _excess(camry["cold"], camry["hot"], bag1) == pytest.approx(0.145, abs=0.002)
    assert abs(_excess(camry["hot12"], camry["hot"], bag1)) < 0.03
    assert abs(_excess(camry["hot12"], camry["hot"], held)) < 0.045
    # cold idle enrichment: the first minute burns far more than the hot one (README: 0.94 vs 0.52 cc/s)
    assert camry["cold"][:60].mean() / camry["hot"][:60].mean() > 1.3


def test_warmup_model_tuned_on_300_s_predicts_the_rest_of_bag_1(camry):
    """Tune two warm-up parameters (thermal mass, eq. 20 offset) on the first 300 s of the cold start,
    predict the held-out 300-505 s: excess within 4.5 points of the measured (dyno repeatability in that
    window, see above), and bag 1 as a whole within 3 points (repeatability 2.0 % over bag 1, rounded up)."""
    fit = slice(0, FIT_S)
    res = tune_warmup(camry["speed"][fit], camry["out"][fit], camry["hot"][fit], camry["cold"][fit],
                      ambient_temp_c=22.0, init_temp_c=22.0)
    kw = dict(param_set=res.params, ambient_temp_c=22.0)
    cold = simulate_on_trace(camry["speed"], camry["out"], camry["hot"], init_temp_c=22.0, **kw).fuel_kw
    hot = simulate_on_trace(camry["speed"], camry["out"], camry["hot"], init_temp_c=None, **kw).fuel_kw
    for sl, tol in ((slice(FIT_S, BAG1_S), 0.045), (slice(0, BAG1_S), 0.03)):
        measured = _excess(camry["cold"], camry["hot"], sl)
        assert _excess(cold, hot, sl) == pytest.approx(measured, abs=tol)
    # the held-out window still carries a warm-up penalty (engine not yet warm at 300 s)
    assert _excess(cold, hot, slice(FIT_S, BAG1_S)) > 0.01
    # the bundled camry_2018_d3 set is this tuning, rounded to 3 significant figures
    stored = get_param_set("camry_2018_d3")
    assert stored.fc_thermal_mass_kj_per_k == pytest.approx(res.params.fc_thermal_mass_kj_per_k, rel=0.01)
    assert stored.fc_temp_eff_offset == pytest.approx(res.params.fc_temp_eff_offset, rel=0.01)


def test_fusion_tuned_set_does_not_transfer_to_the_camry(camry):
    """Table 3 was tuned for a 2011 Fusion: on the 2018 Camry it overpredicts the bag-1 cold excess by
    far more than the dyno repeatability (why the warm-up model is tuned per vehicle, report 3.4)."""
    bag1 = slice(0, BAG1_S)
    kw = dict(param_set="fusion_2011_tuned", ambient_temp_c=22.0)
    cold = simulate_on_trace(camry["speed"], camry["out"], camry["hot"], init_temp_c=22.0, **kw).fuel_kw
    hot = simulate_on_trace(camry["speed"], camry["out"], camry["hot"], init_temp_c=None, **kw).fuel_kw
    assert _excess(cold, hot, bag1) > _excess(camry["cold"], camry["hot"], bag1) + 0.10


# ---------------------------------------------------------------- TUM BMW i3 winter trip (heating)

I3_B16 = DATA / "thermal" / "bmw_i3_TripB16_1hz.csv"


def test_bev_cabin_heating_power_matches_bmw_i3_winter_trip():
    """TUM BMW i3 TripB16 (3 degC, 25 min of Munich driving, target 22 degC): measured mean heater
    power 1.45 kW.  The 2014 i3 heats with a high-voltage resistive coolant heater (COP 1), i.e. the
    bev_ptc set, driven with the trip's own speed, ambient temperature and initial cabin temperature.
    25 %: the cabin conductance (40 W/K + 3 W/K per m/s) and thermal mass are generic mid-size-car
    estimates and the heating load is proportional to them; the i3 held its cabin 1-3 K above the
    22 degC target (sensor position), which alone is ~10 % of the load."""
    d = pd.read_csv(I3_B16)
    speed = d.speed_kmh.to_numpy() * MPS_PER_KMH
    measured_kw = d.heating_power_kw.mean()
    assert measured_kw == pytest.approx(1.45, abs=0.02)  # the file itself
    p = get_param_set("bev_ptc").replace(cab_setpoint_c=22.0)
    n = len(d)
    tr = simulate_on_trace(speed, np.zeros(n), np.zeros(n), param_set=p, powertrain=Powertrain.BEV,
                           ambient_temp_c=d.ambient_temp_c.to_numpy(), init_temp_c=float(d.cabin_temp_c.iloc[0]))
    assert tr.hvac_kw.mean() == pytest.approx(measured_kw, rel=0.25)
    # COP 1: electrical power = heat delivered (eq. 27-28 with c1 = 0, c2 = 1)
    np.testing.assert_allclose(tr.hvac_kw, tr.hvac_heat_kw, rtol=1e-12, atol=1e-12)
