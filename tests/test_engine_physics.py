"""Engine physics and API: run conditions, energy conservation, arbitrary dt, errors.

Expected values are hand calculations from the road-load equations, the ISA
standard atmosphere, and FASTSim 2.1.5's acceleration-test outputs
(tests/data/reference/fastsim_2_1_5_label_fe.csv).
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import fastsim_csv as fc
import numpy as np
import pytest

from fastsim_panel.cycle import Cycle
from fastsim_panel.engine import components as comp
from fastsim_panel.engine import simulate, simulate_many
from fastsim_panel.errors import InputError
from fastsim_panel.thermal.ambient import air_density_kg_per_m3
from fastsim_panel.units import GRAVITY_MPS2, MPS_PER_MPH
from fastsim_panel.vehicle import Powertrain

REF_DIR = Path(__file__).parent / "data" / "reference"
FUSION = "vehdb/2012_Ford_Fusion.csv"
ZOE = "vehdb/2022_Renault_Zoe_ZE50_R135.csv"
PRIUS = "vehdb/2016_TOYOTA_Prius_Two.csv"
VOLT = "FASTSim_py_veh_db.csv#13"
MIRAI = "FASTSim_py_veh_db.csv#24"
PANDA_SS = "FASTSim_py_veh_db.csv#45"  # conventional with stop/start


def _steady_cycle(speed_mps=20.0, ramp_s=40, hold_s=60):
    """0 -> speed in ramp_s, hold, back to 0 (1 s steps)."""
    up = np.linspace(0.0, speed_mps, ramp_s + 1)
    v = np.r_[up, np.full(hold_s, speed_mps), up[::-1], 0.0]
    return Cycle("steady", np.arange(v.size, dtype=float), v)


@pytest.fixture(scope="module")
def udds():
    return fc.load_cycle_csv("udds")


def test_road_load_terms_at_steady_speed():
    veh = fc.vehicle_for_source(ZOE)
    cyc = _steady_cycle(20.0)
    res = simulate(veh, cyc, headwind_mps=5.0, air_density_kg_per_m3=1.1, grade=0.03,
                   added_mass_kg=150.0, rolling_resistance_factor=1.2)
    k = 60  # inside the hold: v_prev = v = 20 m/s
    m = comp.vehicle_mass_kg(veh) + 150.0
    theta = math.atan(0.03)
    v = 20.0
    # P = 1/2 rho Cd A (v + w)^2 v,   Crr m g cos(theta) v,   m g sin(theta) v   [kW]
    assert res.drag_kw[k] == pytest.approx(0.5 * 1.1 * veh.drag_coef * veh.frontal_area_m2 * 25.0 ** 2 * v / 1e3, rel=1e-12)
    assert res.rolling_kw[k] == pytest.approx(1.2 * veh.wheel_rr_coef * m * GRAVITY_MPS2 * math.cos(theta) * v / 1e3, rel=1e-12)
    assert res.ascent_kw[k] == pytest.approx(m * GRAVITY_MPS2 * math.sin(theta) * v / 1e3, rel=1e-12)
    assert res.inertial_kw[k] == pytest.approx(0.0, abs=1e-12)
    assert res.summary["mass_kg"] == pytest.approx(m)


def test_piecewise_grade_profile_gives_each_step_its_own_road_angle():
    # the kernel takes sin/cos of the road angle once per run of equal grades (a diagnosis's
    # segment profile): every step must still see its own grade, a -0.0 grade its own sign
    veh = fc.vehicle_for_source(ZOE)
    cyc = _steady_cycle(20.0)
    n = len(cyc.time_s)
    grade = np.zeros(n)
    pattern = [0.03, 0.03, -0.02, -0.02, -0.0, 0.0, 0.05, 0.05, 0.05, -0.0]
    grade[45:45 + len(pattern)] = pattern  # inside the hold at 20 m/s
    res = simulate(veh, cyc, grade=grade)
    m = comp.vehicle_mass_kg(veh)
    for k in range(44, 46 + len(pattern)):
        g = grade[k]
        sin_t = math.sin(math.atan(g)) if g != 0 else g
        cos_t = math.cos(math.atan(g)) if g != 0 else 1.0
        assert res.ascent_kw[k] == pytest.approx(m * GRAVITY_MPS2 * sin_t * 20.0 / 1e3, rel=1e-12, abs=0.0)
        assert math.copysign(1.0, res.ascent_kw[k]) == math.copysign(1.0, sin_t)
        assert res.rolling_kw[k] == pytest.approx(veh.wheel_rr_coef * m * GRAVITY_MPS2 * cos_t * 20.0 / 1e3, rel=1e-12)


def test_ascent_energy_is_m_g_h(udds):
    veh = fc.vehicle_for_source(FUSION)
    res = simulate(veh, udds, grade=0.01)
    e = res.energy_balance().terms_kwh["ascent_kwh"]
    m = comp.vehicle_mass_kg(veh)
    # trace met and the cycle starts and ends at rest, so sum(v_avg dt) = sum(v_end dt) = distance
    assert res.summary["trace_miss_mps"] == 0.0
    h_m = res.summary["dist_mi"] * 1609.344 * math.sin(math.atan(0.01))
    assert e == pytest.approx(m * GRAVITY_MPS2 * h_m / 3.6e6, rel=1e-9)


def test_air_density_scales_drag(udds):
    veh = fc.vehicle_for_source(ZOE)
    base = simulate(veh, udds)
    thin = simulate(veh, udds, air_density_kg_per_m3=1.0)
    # the trace is met in both, so speeds are equal and drag is linear in rho (1.0 / 1.2 of FASTSim's default)
    assert thin.energy_balance().terms_kwh["drag_kwh"] == pytest.approx(
        base.energy_balance().terms_kwh["drag_kwh"] / 1.2, rel=1e-12)
    alt = simulate(veh, udds, altitude_m=1500.0, ambient_temp_c=22.0)
    rho = air_density_kg_per_m3(temp_c=22.0, altitude_m=1500.0)
    assert alt.energy_balance().terms_kwh["drag_kwh"] == pytest.approx(
        base.energy_balance().terms_kwh["drag_kwh"] * rho / 1.2, rel=1e-12)
    assert alt.summary["kwh_per_mi"] < base.summary["kwh_per_mi"]


def test_extra_aux_on_bev_costs_battery_energy(udds):
    veh = fc.vehicle_for_source(ZOE)
    base = simulate(veh, udds)
    more = simulate(veh, udds, aux_kw=1.0)
    d_kwh = more.summary["battery_kwh"] - base.summary["battery_kwh"]
    t_h = (udds.time_s[-1] - udds.time_s[0]) / 3600.0
    # 1 kW more out of the battery for every second: chemical energy grows by 1 kW / sqrt(eta) while
    # discharging and 1 kW x sqrt(eta) while charging, so the total lies between the two bounds
    eta = math.sqrt(veh.ess_round_trip_eff)
    assert t_h * eta - 1e-9 <= d_kwh <= t_h / eta + 1e-9


def test_extra_aux_per_step_on_conventional_idle(udds):
    veh = fc.vehicle_for_source(FUSION)
    extra = np.zeros(len(udds))
    extra[:20] = 1.3  # UDDS idles for the first 20 s
    res = simulate(veh, udds, aux_kw=extra)
    # at idle the engine carries only the auxiliaries (alt_eff = 1): 0.7 + 1.3 kW, then 0.7 kW
    assert res.fc_out_kw[5] == pytest.approx(2.0, rel=1e-12)
    assert res.aux_kw[5] == pytest.approx(2.0, rel=1e-12)
    assert res.fc_out_kw[20] == pytest.approx(0.7, rel=1e-12)


def test_headwind_costs_energy_tailwind_saves(udds):
    veh = fc.vehicle_for_source(FUSION)
    base = simulate(veh, udds).summary["mpgge"]
    assert simulate(veh, udds, headwind_mps=4.0).summary["mpgge"] < base
    assert simulate(veh, udds, headwind_mps=-4.0).summary["mpgge"] > base


@pytest.mark.parametrize("source", [FUSION, ZOE, PRIUS, VOLT, MIRAI, PANDA_SS])
@pytest.mark.parametrize("cycle", ["udds", "hwfet", "us06"])
def test_energy_balance_closes(source, cycle):
    res = simulate(fc.vehicle_for_source(source), fc.load_cycle_csv(cycle))
    eb = res.energy_balance()
    # brief: tractive + losses = source energy within 0.5 % (FASTSim's own audit tolerance is 0.2 %)
    assert abs(eb.relative_error) < 5e-3, eb


@pytest.mark.parametrize("source", [FUSION, VOLT, ZOE, PRIUS])
def test_energy_balance_closes_cold_thermal(source, udds):
    res = simulate(fc.vehicle_for_source(source), udds, thermal=True, ambient_temp_c=-7.0, init_temp_c=-7.0)
    # cold start: thermal factor on the engine, HVAC on the aux bus, PHEV engine forced on for cabin heat
    assert abs(res.energy_balance().relative_error) < 5e-3


def test_dt_0p1_acceleration_matches_fastsim():
    """0-60 mph at 0.1 s steps (FASTSim's label acceleration test) for all 99 reference vehicles."""
    with open(REF_DIR / "fastsim_2_1_5_label_fe.csv", encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    t = np.arange(0.0, 300.0, 0.1)
    cyc = Cycle("accel", t, np.r_[0.0, np.full(t.size - 1, 90.0 * MPS_PER_MPH)])
    vehs = [fc.vehicle_for_source(r["vehicle_source"]) for r in rows]
    socs = [0.5 * (v.min_soc + v.max_soc) if v.powertrain is Powertrain.HEV else None for v in vehs]
    res = simulate_many(vehs, [cyc], init_soc=socs)
    for r, s in zip(rows, res, strict=True):
        mph = s.speed_mps / MPS_PER_MPH
        t60 = np.interp(60.0, mph, t) if np.any(mph >= 60.0) else 1000.0  # FASTSim's "never" value
        # measured worst 0.008 %; 0.1 % allows FASTSim's 2.2369 mph per m/s rounding at 60 mph
        assert t60 == pytest.approx(float(r["accel_0_60_s"]), rel=1e-3), r["vehicle_name"]


def test_dt_independence_of_cycle_energy(udds):
    """Halving the step of a smooth trace changes the BEV's consumption only a little."""
    veh = fc.vehicle_for_source(ZOE)
    cyc1 = _steady_cycle(25.0, ramp_s=60, hold_s=300)
    t2 = np.arange(0.0, cyc1.time_s[-1] + 1e-9, 0.5)
    cyc2 = Cycle("half", t2, np.interp(t2, cyc1.time_s, cyc1.speed_mps))
    a, b = simulate_many([veh], [cyc1, cyc2], traces=False)
    # the time discretisation (mean-speed drag, end-speed distance) is first order in dt: 1 % at 1 s
    assert b.summary["kwh_per_mi"] == pytest.approx(a.summary["kwh_per_mi"], rel=1e-2)


def test_simulate_many_same_as_simulate(udds):
    vehs = [fc.vehicle_for_source(s) for s in (FUSION, PRIUS, ZOE)]
    hw = fc.load_cycle_csv("hwfet")
    many = simulate_many(vehs, [udds, hw], traces=False)
    assert [(r.vehicle.name, r.cycle.name) for r in many] == [(v.name, c.name) for v in vehs for c in (udds, hw)]
    for r in many:
        one = simulate(r.vehicle, r.cycle)
        assert r.summary == one.summary  # one kernel, deterministic
        assert r.speed_mps is None and r.traces is None
    pw = simulate_many(vehs, [udds, hw, udds], pairwise=True)
    assert [r.cycle.name for r in pw] == ["udds", "hwfet", "udds"]
    with pytest.raises(ValueError):
        simulate_many(vehs, [udds], pairwise=True)


def test_summary_fields(udds):
    conv = simulate(fc.vehicle_for_source(FUSION), udds).summary
    assert conv["kwh_per_mi"] is None and conv["soc_init"] is None and conv["mpgge"] > 0
    bev = simulate(fc.vehicle_for_source(ZOE), udds).summary
    assert bev["mpgge"] is None and bev["kwh_per_mi"] > 0 and bev["fuel_kwh"] == 0.0
    hev = simulate(fc.vehicle_for_source(PRIUS), udds).summary
    assert hev["kwh_per_mi"] is None and hev["soc_iterations"] >= 1
    # charge balanced: |dSOC x E| / fuel energy <= ess_to_fuel_ok_error (0.005)
    veh = fc.vehicle_for_source(PRIUS)
    assert abs(hev["soc_final"] - hev["soc_init"]) * veh.ess_max_energy_kwh / hev["fuel_kwh"] <= 0.005 + 1e-3


def test_to_dataframe(udds):
    res = simulate(fc.vehicle_for_source(PRIUS), udds)
    df = res.to_dataframe()
    assert len(df) == len(udds)
    for col in ("time_s", "cyc_speed_mps", "speed_mps", "dist_m", "soc", "fuel_kw", "ess_kw", "brake_kw"):
        assert col in df.columns
    assert df["dist_m"].iloc[-1] == pytest.approx(res.summary["dist_mi"] * 1609.344)


def test_init_soc_override(udds):
    veh = fc.vehicle_for_source(VOLT)
    res = simulate(veh, udds, init_soc=0.5)
    assert res.summary["soc_init"] == 0.5
    with pytest.raises(InputError, match="init_soc"):
        simulate(veh, udds, init_soc=0.95)


def test_thermal_hook_records_state(udds):
    veh = fc.vehicle_for_source(FUSION)
    off = simulate(veh, udds)
    assert off.temps is None
    on = simulate(veh, udds, thermal=True)
    assert on.temps is not None and all(len(x) == len(udds) for x in on.temps.values())
    # a hot start at the 22 degC default must stay close to base FASTSim (warm engine)
    assert on.summary["mpgge"] == pytest.approx(off.summary["mpgge"], rel=0.1)


def test_bad_inputs_give_clear_errors(udds):
    veh = fc.vehicle_for_source(FUSION)
    with pytest.raises(InputError, match="grade") as e:
        simulate(veh, udds, grade=np.zeros(10))
    assert e.value.problems[0].column == "grade"
    bad = Cycle("bad", np.array([0.0, 1.0, 1.0, 2.0]), np.array([0.0, 1.0, 2.0, 0.0]))
    with pytest.raises(InputError, match="strictly increase"):
        simulate(veh, bad)
    with pytest.raises(InputError, match="speed"):
        simulate(veh, Cycle("neg", np.arange(3.0), np.array([0.0, -1.0, 0.0])))
    with pytest.raises(InputError, match="needs a motor"):
        simulate(veh.replace(powertrain=Powertrain.BEV, fc_max_power_kw=0.0), udds)
    with pytest.raises(InputError, match="finite"):
        simulate(veh.replace(drag_coef=float("nan")), udds)
    with pytest.raises(InputError, match="rolling_resistance_factor"):
        simulate(veh, udds, rolling_resistance_factor=float("nan"))
    with pytest.raises(InputError, match="headwind_mps"):
        simulate(veh, udds, headwind_mps="strong")
    with pytest.raises(TypeError, match="unknown condition"):
        simulate(veh, udds, windspeed=3.0)


def test_conditions_object_and_pickle(udds):
    import pickle

    from fastsim_panel.conditions import Conditions

    veh = fc.vehicle_for_source(FUSION)
    a = simulate(veh, udds, conditions=Conditions(added_mass_kg=200.0), grade=0.01)
    b = simulate(veh, udds, added_mass_kg=200.0, grade=0.01)
    assert a.summary == b.summary
    c = pickle.loads(pickle.dumps(b))  # results travel to dask workers and back
    assert c.summary == b.summary and np.array_equal(c.fuel_kw, b.fuel_kw)


# --- properties over random run conditions (hypothesis; few examples, each is a full UDDS run)
from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402


@settings(max_examples=12, deadline=None)
@given(grade=st.floats(-0.03, 0.03), mass=st.floats(0.0, 500.0), wind=st.floats(-5.0, 5.0),
       rrf=st.floats(0.5, 1.5), aux=st.floats(0.0, 3.0),
       source=st.sampled_from([FUSION, ZOE, PRIUS, VOLT]))
def test_energy_balance_property(grade, mass, wind, rrf, aux, source):
    veh = fc.vehicle_for_source(source)
    res = simulate(veh, fc.load_cycle_csv("udds"), grade=grade, added_mass_kg=mass, headwind_mps=wind,
                   rolling_resistance_factor=rrf, aux_kw=aux)
    # energy is conserved whatever the conditions (0.5 %, the brief's audit tolerance)
    assert abs(res.energy_balance().relative_error) < 5e-3
    assert res.summary["dist_mi"] > 0


@settings(max_examples=8, deadline=None)
@given(mass=st.floats(50.0, 800.0))
def test_added_mass_costs_fuel(mass):
    veh = fc.vehicle_for_source(FUSION)
    cyc = fc.load_cycle_csv("udds")
    assert simulate(veh, cyc, added_mass_kg=mass).summary["fuel_kwh"] > simulate(veh, cyc).summary["fuel_kwh"]


def test_phev_depletes_then_sustains(udds):
    """A PHEV starts full, drives electrically until the SOC floor, then sustains charge on fuel."""
    n = 8
    period = udds.time_s[-1] + 1.0
    cyc = Cycle("udds x8", np.concatenate([udds.time_s + k * period for k in range(n)]), np.tile(udds.speed_mps, n))
    veh = fc.vehicle_for_source("FASTSim_py_veh_db.csv#12")  # 2017 Prius Prime, 8.8 kWh
    res = simulate(veh, cyc)
    m = len(udds)
    end_soc = [res.soc[(k + 1) * m - 1] for k in range(n)]
    fuel = [np.sum(res.fuel_kw[k * m:(k + 1) * m]) for k in range(n)]
    assert res.soc[0] == veh.max_soc
    assert all(f == 0.0 for f in fuel[:3])  # charge depleting: no fuel
    assert all(f > 0.0 for f in fuel[-3:])  # charge sustaining: fuel
    # sustaining: the SOC stays within 1 % of the floor and changes < 0.5 % per cycle
    assert min(res.soc) >= veh.min_soc - 0.01
    assert max(abs(a - b) for a, b in zip(end_soc[-3:], end_soc[-4:-1], strict=True)) < 0.005
    assert abs(res.energy_balance().relative_error) < 5e-3


def test_grade_override_equals_cycle_grade(udds):
    """A per-second grade given as a condition acts exactly like the same grade in the cycle."""
    g = 0.02 * np.sin(np.arange(len(udds)) / 60.0)
    veh = fc.vehicle_for_source(PRIUS)
    a = simulate(veh, udds, grade=g)
    b = simulate(veh, Cycle("udds graded", udds.time_s, udds.speed_mps, g))
    assert a.summary == b.summary
    np.testing.assert_array_equal(a.ascent_kw, b.ascent_kw)
    assert np.any(a.ascent_kw < 0) and np.any(a.ascent_kw > 0)
