"""Physics of the lumped networks: energy conservation, analytic limits, HVAC rules, off switch."""

import math

import numpy as np
import pytest

from fastsim_panel.conditions import Conditions
from fastsim_panel.thermal import (
    get_param_set,
    initial_state,
    pack_params,
    simulate_on_trace,
    thermal_demand,
    thermal_update,
)
from fastsim_panel.thermal.layout import (
    CABIN_TEMP_C,
    ENGINE_ON_REQUEST,
    ENGINE_TEMP_C,
    HEAT_SOURCES_KJ,
    HEAT_TO_AMB_KJ,
    HVAC_HEAT_KW,
    HVAC_KW,
    N_STATE,
)
from fastsim_panel.thermal.params import PowertrainCode, pack_param_set
from fastsim_panel.vehicle import Powertrain, Vehicle

CONV = Vehicle(name="conv", powertrain=Powertrain.CONV, fc_max_power_kw=130.0)
BEV = Vehicle(name="bev", powertrain=Powertrain.BEV, mc_max_power_kw=100.0, ess_max_energy_kwh=50.0)

ADIABATIC = dict(  # every conductance to ambient zero, HVAC off: a closed engine lump
    fc_htc_stop_w_per_m2_k=0.0, cat_htc_amb_w_per_k=0.0, cat_htc_amb_w_per_k_per_mps=0.0,
    cab_htc_amb_w_per_k=0.0, cab_htc_amb_w_per_k_per_mps=0.0, hvac_enabled=0.0,
    ess_htc_amb_w_per_k=0.0, ess_htc_amb_w_per_k_per_mps=0.0, mc_htc_amb_w_per_k=0.0,
    mc_htc_amb_w_per_k_per_mps=0.0, oil_htc_amb_w_per_k=0.0, oil_htc_amb_w_per_k_per_mps=0.0,
    coolant_htc_closed_w_per_k=0.0, coolant_htc_closed_w_per_k_per_mps=0.0,
)


def test_off_switch_is_exact():
    """Thermal model off: factor exactly 1.0, 0 kW, state untouched (bitwise)."""
    params = pack_params(CONV, Conditions(thermal=False, ambient_temp_c=-20.0, init_temp_c=-20.0))
    state = initial_state(CONV, Conditions(thermal=True, ambient_temp_c=-20.0, init_temp_c=-20.0))
    before = state.copy()
    f, hvac = thermal_demand(state, params, 1.0, 10.0, -20.0)
    assert f == 1.0 and hvac == 0.0
    thermal_update(state, params, 1.0, 10.0, -20.0, 40.0, 10.0, 130.0, 1.0, 1.0)
    assert np.array_equal(state, before)


def test_adiabatic_engine_heats_by_alpha_times_waste_heat():
    """Hand calculation, eqs. 29-30 without losses: dT = alpha (P_fuel - P_out) t / (m c).
    10 kW waste for 100 s, alpha 0.248, 50.2 kJ/K: 0.248 * 10 * 100 / 50.2 = 4.94024 K."""
    p = get_param_set("fusion_2011_tuned").replace(**ADIABATIC)
    n = 101
    tr = simulate_on_trace(np.zeros(n), np.full(n, 5.0), np.full(n, 15.0), param_set=p,
                           ambient_temp_c=20.0, init_temp_c=20.0)
    # below 89.4 degC the efficiency factor is < 1, so fuel = 15 / f; the waste heat the lump
    # received is recorded step by step in fuel_kw: integrate it independently
    waste_kj = np.sum(tr.fuel_kw[1:] - 5.0)  # 1 s steps
    rise = tr.engine_temp_c[-1] - 20.0
    assert rise == pytest.approx(0.248 * waste_kj / 50.2, rel=1e-9)  # float round-off only
    # and with a warm engine (factor 1) the textbook number
    tr_w = simulate_on_trace(np.zeros(n), np.full(n, 5.0), np.full(n, 15.0), param_set=p.replace(
        fc_temp_eff_offset=1.0), ambient_temp_c=20.0, init_temp_c=20.0)
    assert tr_w.engine_temp_c[-1] - 20.0 == pytest.approx(0.248 * 10.0 * 100 / 50.2, rel=1e-9)


def test_adiabatic_network_engine_conserves_oil_plus_coolant_energy():
    """Eqs. 1-5 without losses: (m_oil dT_oil + m_cool dT_cool) = (alpha_o + alpha_c) * waste * t,
    however the heat is shared between the two lumps (internal exchange cancels)."""
    p = get_param_set("car_si_network").replace(**ADIABATIC, fc_temp_eff_offset=1.0,
                                                 oil_heat_frac=0.2, coolant_heat_frac=0.05)
    n = 201
    tr = simulate_on_trace(np.zeros(n), np.full(n, 5.0), np.full(n, 20.0), param_set=p,
                           ambient_temp_c=0.0, init_temp_c=0.0)
    stored = 25.0 * tr.oil_temp_c[-1] + 25.0 * tr.engine_temp_c[-1]
    assert stored == pytest.approx((0.2 + 0.05) * 15.0 * 200, rel=1e-9)
    assert tr.oil_temp_c[-1] != pytest.approx(tr.engine_temp_c[-1])  # the lumps are distinct


@pytest.mark.parametrize("set_name, powertrain", [
    ("car_si", Powertrain.CONV), ("car_si_network", Powertrain.CONV),
    ("phev", Powertrain.PHEV), ("bev", Powertrain.BEV),
])
def test_full_network_energy_balance(set_name, powertrain):
    """Heat in - heat out = change of stored heat, summed over all lumps, with every path active
    (heater core, AC, sun, sky, convection, thermostat).  1e-9 relative: float round-off only,
    because each flux is applied once to each lump it connects."""
    rng = np.random.default_rng(0)
    n = 1500
    speed = np.clip(np.cumsum(rng.normal(0, 0.8, n)), 0, 30)
    out = np.clip(rng.normal(8, 6, n), 0, None)
    fuel = np.where(out > 0, out / 0.3 + 3.0, 0.0) if powertrain is not Powertrain.BEV else np.zeros(n)
    p = get_param_set(set_name).replace(cab_sky_area_m2=2.0)
    for amb, init in ((-10.0, -10.0), (35.0, 35.0)):
        tr = simulate_on_trace(speed, out, fuel, param_set=p, powertrain=powertrain,
                               ambient_temp_c=amb, init_temp_c=init, solar_w_per_m2=600.0,
                               ess_loss_kw=np.abs(rng.normal(0, 1, n)), mc_loss_kw=np.abs(rng.normal(0, 2, n)))
        h = tr.history
        caps = {"engine_temp_c": p.fc_thermal_mass_kj_per_k if p.engine_model == "warmup" else p.coolant_thermal_mass_kj_per_k,
                "catalyst_temp_c": p.cat_thermal_mass_kj_per_k, "cabin_temp_c": p.cab_thermal_mass_kj_per_k,
                "battery_temp_c": p.ess_thermal_mass_kj_per_k, "motor_temp_c": p.mc_thermal_mass_kj_per_k}
        if p.engine_model == "network":
            caps["oil_temp_c"] = p.oil_thermal_mass_kj_per_k
        stored = sum(c * (getattr(tr, k)[-1] - getattr(tr, k)[0]) for k, c in caps.items())
        net = h[-1, HEAT_SOURCES_KJ] - h[-1, HEAT_TO_AMB_KJ]
        assert stored == pytest.approx(net, rel=1e-9, abs=1e-6)
        assert np.any(np.abs(h[:, HVAC_HEAT_KW]) > 0.1)  # the HVAC path was exercised


def test_newton_cooling_of_a_stopped_engine():
    """Engine off, vehicle stopped, thermostat closed: T - T_amb decays as exp(-h A t / mc) (mode 1).
    1e-4 relative: explicit Euler error ~ dt / (2 tau) with tau = 50.2e3 / (62.3 pi 0.109^2) = 21.6 ks."""
    n = 3601
    tr = simulate_on_trace(np.zeros(n), np.zeros(n), np.zeros(n), param_set="fusion_2011_tuned",
                           ambient_temp_c=20.0, init_temp_c=20.0)
    p = get_param_set("fusion_2011_tuned")
    tr = simulate_on_trace(np.zeros(n), np.zeros(n), np.zeros(n), param_set=p.replace(),
                           ambient_temp_c=np.full(n, 20.0), init_temp_c=None)  # hot start at 90.9
    # 90.9 is inside the thermostat band: take the decay from the moment it is fully closed
    t = tr.engine_temp_c
    i0 = int(np.argmax(t < 89.4))
    tau_s = 50.2e3 / (62.3 * math.pi * 0.109 ** 2)
    expected = 20.0 + (t[i0] - 20.0) * np.exp(-(np.arange(n - i0)) / tau_s)
    assert t[i0:] == pytest.approx(expected, rel=1e-4)


def test_thermostat_holds_a_warm_idling_engine_in_its_band():
    """Constant idle (2.5 kW shaft-equivalent loss), 20 degC: the thermostat, not the engine, sets the
    temperature -> equilibrium between start-to-open (89.4) and fully open (90.9 degC), factor 1."""
    n = 4 * 3600
    tr = simulate_on_trace(np.zeros(n), np.full(n, 1.0), np.full(n, 6.0), param_set="fusion_2011_tuned",
                           ambient_temp_c=20.0, init_temp_c=20.0)
    assert 89.4 <= tr.engine_temp_c[-1] <= 90.9
    assert tr.fc_eff_factor[-1] == 1.0


def test_efficiency_factor_is_eq_20_normalised():
    """Eq. 20 with Table 3: coefficient 0.382 + 6.31e-3 T, divided by its value at 89.4 degC.
    At 22 degC: 0.52082 / 0.946114 = 0.55048 (hand calculation)."""
    p = pack_param_set(get_param_set("fusion_2011_tuned"), PowertrainCode.CONV)
    state = np.zeros(N_STATE)
    state[ENGINE_TEMP_C] = 22.0
    state[CABIN_TEMP_C] = 22.0
    f, _ = thermal_demand(state, p, 1.0, 0.0, 22.0)
    assert f == pytest.approx(0.52082 / 0.946114, rel=1e-5)
    state[ENGINE_TEMP_C] = 95.0
    assert thermal_demand(state, p, 1.0, 0.0, 22.0)[0] == 1.0


def _cabin_state(cabin_c, engine_c=90.0):
    s = np.zeros(N_STATE)
    s[:6] = engine_c
    s[CABIN_TEMP_C] = cabin_c
    return s


@pytest.mark.parametrize("amb_c, cop", [(10.0, 2.5), (-10.0, 1.5), (-30.0, 1.0)])
def test_bev_heat_pump_cop_eq_28(amb_c, cop):
    """Eq. 28: COP = max(1, c1 T_amb + c2) with c1 = 0.05, c2 = 2 (bev set); aux = Q / COP (eq. 27)."""
    p = pack_param_set(get_param_set("bev"), PowertrainCode.BEV)
    s = _cabin_state(amb_c)
    _, aux = thermal_demand(s, p, 1.0, 5.0, amb_c)
    assert s[HVAC_HEAT_KW] > 0.0
    assert aux == pytest.approx(s[HVAC_HEAT_KW] / cop, rel=1e-12)


def test_ac_capacity_limit_and_cop():
    """A 60 degC cabin in 40 degC sun: cooling saturates at q_ACmax = 5 kW, aux = 5 / COP_AC (eqs. 14, 17)."""
    p = pack_param_set(get_param_set("car_si"), PowertrainCode.CONV, solar_w_per_m2=1000.0)
    s = _cabin_state(60.0)
    _, aux = thermal_demand(s, p, 1.0, 0.0, 40.0)
    assert s[HVAC_HEAT_KW] == pytest.approx(-5.0)
    assert aux == pytest.approx(5.0 / 2.0)
    assert s[HVAC_KW] == aux


def test_heater_core_needs_a_warm_engine_and_takes_heat_from_it():
    """Coolant vehicles heat the cabin from the coolant: none below the blower lockout (40 degC);
    with a warm engine the heat delivered leaves the engine lump (no aux load)."""
    p = pack_param_set(get_param_set("car_si"), PowertrainCode.CONV)
    cold = _cabin_state(-10.0, engine_c=20.0)
    _, aux = thermal_demand(cold, p, 1.0, 0.0, -10.0)
    assert cold[HVAC_HEAT_KW] == 0.0 and aux == 0.0
    warm = _cabin_state(-10.0, engine_c=90.0)
    _, aux = thermal_demand(warm, p, 1.0, 0.0, -10.0)
    q_kw = warm[HVAC_HEAT_KW]
    assert q_kw > 1.0 and aux == 0.0
    t_eng0, t_cab0 = warm[ENGINE_TEMP_C], warm[CABIN_TEMP_C]
    thermal_update(warm, p, 1.0, 0.0, -10.0, 0.0, 0.0, 130.0, 0.0, 0.0)
    lp = get_param_set("car_si")
    engine_loss_kj = lp.fc_thermal_mass_kj_per_k * (t_eng0 - warm[ENGINE_TEMP_C])
    assert engine_loss_kj > q_kw  # heater core draw plus its own convection
    assert warm[CABIN_TEMP_C] > t_cab0


def test_phev_requests_engine_for_cabin_heat():
    """Report 3.3.3: a PHEV's engine is commanded on when heat is demanded."""
    p = pack_param_set(get_param_set("phev"), PowertrainCode.PHEV)
    s = _cabin_state(-5.0, engine_c=-5.0)
    thermal_demand(s, p, 1.0, 5.0, -5.0)
    assert s[ENGINE_ON_REQUEST] == 1.0
    s = _cabin_state(22.0, engine_c=-5.0)
    thermal_demand(s, p, 1.0, 5.0, 22.0)
    assert s[ENGINE_ON_REQUEST] == 0.0
    hev = pack_param_set(get_param_set("hybrid"), PowertrainCode.HEV)
    s = _cabin_state(-5.0, engine_c=-5.0)
    thermal_demand(s, hev, 1.0, 5.0, -5.0)
    assert s[ENGINE_ON_REQUEST] == 1.0  # a full hybrid's heater also lives on the coolant
    conv = pack_param_set(get_param_set("car_si"), PowertrainCode.CONV)
    s = _cabin_state(-5.0, engine_c=-5.0)
    thermal_demand(s, conv, 1.0, 5.0, -5.0)
    assert s[ENGINE_ON_REQUEST] == 0.0  # a conventional engine is on anyway: no request


def test_cabin_in_the_sun_settles_at_the_conduction_balance():
    """HVAC off, parked: T_cab = T_amb + q_solar / UA = 25 + 800 * 1.0 / 40 = 45 degC (eq. 9 steady state).
    0.1 K: after 10 time constants (125 kJ/K / 40 W/K = 3125 s) the residual is < 0.001 K."""
    n = 31300
    p = get_param_set("car_si").replace(hvac_enabled=0.0)
    tr = simulate_on_trace(np.zeros(n), np.zeros(n), np.zeros(n), param_set=p, ambient_temp_c=25.0,
                           init_temp_c=25.0, solar_w_per_m2=800.0)
    assert tr.cabin_temp_c[-1] == pytest.approx(45.0, abs=0.1)


def test_substeps_make_the_result_step_size_independent():
    """A 10 s step is integrated in 1 s sub-steps: the same as ten 1 s steps with constant inputs."""
    p = pack_param_set(get_param_set("car_si"), PowertrainCode.CONV)
    a = _cabin_state(5.0, engine_c=30.0)
    b = a.copy()
    thermal_demand(a, p, 10.0, 10.0, 0.0)
    b[:] = a
    thermal_update(a, p, 10.0, 10.0, 0.0, 30.0, 8.0, 130.0, 0.0, 0.0)
    for _ in range(10):
        thermal_update(b, p, 1.0, 10.0, 0.0, 30.0, 8.0, 130.0, 0.0, 0.0)
    assert np.allclose(a, b, rtol=1e-12, atol=1e-12)


def test_bad_trace_input_is_reported():
    from fastsim_panel.errors import InputError
    with pytest.raises(InputError, match="fc_out_kw"):
        simulate_on_trace(np.zeros(10), np.zeros(9), np.zeros(10))
    with pytest.raises(InputError, match="finite"):
        simulate_on_trace(np.zeros(10), np.zeros(10), np.full(10, np.nan))
    with pytest.raises(InputError, match="init_temp_c"):
        simulate_on_trace(np.zeros(10), np.zeros(10), np.zeros(10), init_temp_c=500.0)


def test_trace_to_dataframe():
    tr = simulate_on_trace(np.zeros(5), np.zeros(5), np.zeros(5), init_temp_c=10.0)
    df = tr.to_dataframe()
    assert list(df.columns[:3]) == ["time_s", "fuel_kw", "engine_temp_c"]
    assert len(df) == 5 and df["engine_temp_c"].iloc[0] == 10.0


def test_catalyst_light_off_enrichment():
    """Before light-off the efficiency factor carries the enrichment penalty; after, it does not."""
    p = get_param_set("car_si").replace(cat_enrich_eff_penalty=0.1, fc_temp_eff_offset=1.0)
    n = 900
    tr = simulate_on_trace(np.full(n, 10.0), np.full(n, 10.0), np.full(n, 35.0), param_set=p,
                           ambient_temp_c=20.0, init_temp_c=20.0)
    lit = tr.catalyst_temp_c[:-1] >= p.cat_lightoff_c
    assert lit.any() and not lit[0]
    f = tr.fc_eff_factor[1:]
    assert np.all(f[~lit] == pytest.approx(0.9)) and np.all(f[lit] == 1.0)


def test_stiff_user_set_stays_stable():
    """A 5 J/K catalyst (time constant 0.3 s at speed) forces shorter sub-steps: its temperature
    stays between ambient and the steady state of the largest input (no Euler overshoot)."""
    from fastsim_panel.thermal.params import stable_substep_s

    p = get_param_set("car_si").replace(cat_thermal_mass_kj_per_k=0.005)
    assert stable_substep_s(p) < 0.2
    n = 300
    speed = np.where(np.arange(n) % 60 < 30, 20.0, 0.0)
    tr = simulate_on_trace(speed, np.full(n, 10.0), np.full(n, 30.0), param_set=p.replace(
        fc_temp_eff_offset=1.0), ambient_temp_c=20.0, init_temp_c=20.0)
    # steady state at rest with the full 20 kW waste: (0.3 - 3e-4 T) 20e3 = 2 (T - 20)
    t_max = (0.3 * 20e3 + 2 * 20.0) / (2.0 + 3e-4 * 20e3)
    c = tr.catalyst_temp_c
    assert np.all(c >= 20.0 - 1e-9) and np.all(c <= t_max + 1e-6)


def test_initial_state_cold_and_hot():
    cold = initial_state(CONV, Conditions(thermal=True, ambient_temp_c=-7.0, init_temp_c=-7.0))
    assert np.all(cold[:6] == -7.0)
    # eq. 20, Table 3 (car_si engine): (0.382 - 7 * 6.31e-3) / (0.382 + 89.4 * 6.31e-3)
    assert cold[7] == pytest.approx((0.382 - 7 * 6.31e-3) / (0.382 + 89.4 * 6.31e-3), rel=1e-9)
    hot = initial_state(CONV, Conditions(thermal=True, ambient_temp_c=-7.0))
    assert hot[ENGINE_TEMP_C] == 90.9 and hot[CABIN_TEMP_C] == 22.0 and hot[7] == 1.0
    bev_hot = initial_state(BEV, Conditions(thermal=True, ambient_temp_c=-7.0))
    assert bev_hot[ENGINE_TEMP_C] == -7.0 and bev_hot[CABIN_TEMP_C] == 22.0
    assert cold.shape == (N_STATE,)
