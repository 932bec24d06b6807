"""Property tests (hypothesis): any valid parameter set and input trace conserves energy and keeps
the efficiency factor in (0, 1]."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from fastsim_panel.thermal import get_param_set, simulate_on_trace
from fastsim_panel.thermal.layout import HEAT_SOURCES_KJ, HEAT_TO_AMB_KJ
from fastsim_panel.vehicle import Powertrain

SETS = ["car_si", "car_si_network", "car_diesel", "hybrid", "phev", "bev"]
PT = {"car_si": Powertrain.CONV, "car_si_network": Powertrain.CONV, "car_diesel": Powertrain.CONV,
      "hybrid": Powertrain.HEV, "phev": Powertrain.PHEV, "bev": Powertrain.BEV}


@settings(max_examples=40, deadline=None)
@given(
    set_name=st.sampled_from(SETS),
    amb_c=st.floats(-30.0, 45.0),
    init=st.one_of(st.none(), st.floats(-30.0, 45.0)),
    solar=st.floats(0.0, 1000.0),
    sky=st.floats(0.0, 3.0),
    mass_scale=st.floats(0.3, 3.0),
    seed=st.integers(0, 2**16),
)
def test_energy_balance_and_factor_bounds(set_name, amb_c, init, solar, sky, mass_scale, seed):
    rng = np.random.default_rng(seed)
    n = 400
    speed = np.clip(np.cumsum(rng.normal(0, 1.0, n)), 0, 35)
    out = np.clip(rng.normal(10, 10, n), 0, None)
    fuel = np.where(out > 0, out / 0.3 + 2.0, rng.choice([0.0, 2.0], n))
    base = get_param_set(set_name)
    p = base.replace(cab_sky_area_m2=sky, fc_thermal_mass_kj_per_k=base.fc_thermal_mass_kj_per_k * mass_scale,
                     cab_thermal_mass_kj_per_k=base.cab_thermal_mass_kj_per_k * mass_scale)
    tr = simulate_on_trace(speed, out, fuel, param_set=p, powertrain=PT[set_name], ambient_temp_c=amb_c,
                           init_temp_c=init, solar_w_per_m2=solar, ess_loss_kw=rng.uniform(0, 2, n),
                           mc_loss_kw=rng.uniform(0, 3, n))
    assert np.all(np.isfinite(tr.history))
    f = tr.fc_eff_factor[1:]
    assert np.all((f > 0.0) & (f <= 1.0))
    caps = {"engine_temp_c": p.fc_thermal_mass_kj_per_k if p.engine_model == "warmup" else p.coolant_thermal_mass_kj_per_k,
            "catalyst_temp_c": p.cat_thermal_mass_kj_per_k, "cabin_temp_c": p.cab_thermal_mass_kj_per_k,
            "battery_temp_c": p.ess_thermal_mass_kj_per_k, "motor_temp_c": p.mc_thermal_mass_kj_per_k}
    if p.engine_model == "network":
        caps["oil_temp_c"] = p.oil_thermal_mass_kj_per_k
    stored = sum(c * (getattr(tr, k)[-1] - getattr(tr, k)[0]) for k, c in caps.items())
    net = tr.history[-1, HEAT_SOURCES_KJ] - tr.history[-1, HEAT_TO_AMB_KJ]
    # float round-off relative to the largest energy term moved
    scale = max(1.0, abs(tr.history[-1, HEAT_SOURCES_KJ]), abs(tr.history[-1, HEAT_TO_AMB_KJ]))
    assert abs(stored - net) <= 1e-9 * scale
