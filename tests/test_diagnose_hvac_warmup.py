"""The HVAC load's warm-up shape and its standstill evidence.

Truth comes from the independent synthetic generator (tests/synthetic/model.py) with the generating
model as simulator (tests/synthetic/standin.py), which isolates the fit from model error: a cabin
heater at ``P_ss + P_0 exp(-t / tau)`` (1.0 kW + 4.0 kW, tau 300 s) on the small BEV over UDDS +
HWFET, and the generator's own noise (3 % + 0.25 kW) and 1.5 s sensor lag.
"""

import numpy as np
import pandas as pd
import pytest
from synthetic import cases as C
from synthetic import model as M
from synthetic.standin import make_simulate

from fastsim_panel.diagnosis import diagnose
from fastsim_panel.diagnosis.context import FitContext
from fastsim_panel.diagnosis.evidence import standstill_evidence
from fastsim_panel.recordings import load_recording
from fastsim_panel.vehicle import Powertrain, Vehicle

P_SS_KW, P0_KW, TAU_S = 1.0, 4.0, 300.0


def _warmup_case(tmp_path, load_kw, seed=5):
    sv = M.SMALL_BEV
    v = C.drive_speed_mps()
    aux = load_kw(np.arange(len(v), dtype=float))
    truth = M.source_power_kw(sv, v, M.Effects(hvac_kw=aux))
    measured = M.add_sensor(truth, np.random.default_rng(seed))
    path = tmp_path / "warmup.csv"
    pd.DataFrame({"time_s": np.arange(len(v), dtype=float), "speed_mps": v, "battery_power_kw": measured}).to_csv(
        path, index=False)
    rep = diagnose(load_recording(path), Vehicle(name=sv.name, powertrain=Powertrain.BEV, fc_max_power_kw=0.0),
                   simulate_fn=make_simulate(sv))
    return rep, aux


def test_cabin_warmup_is_fitted_as_a_decaying_load(tmp_path):
    rep, aux = _warmup_case(tmp_path, lambda t: P_SS_KW + P0_KW * np.exp(-t / TAU_S))
    assert rep.effects[:1] == ["hvac_load"]
    p = rep.findings[0].parameters
    assert p["shape"].startswith("warm-up")
    # the battery draws the accessories through the generator's 95 % DC/DC, the fit reports the
    # load as the engine's aux_kw, which the stand-in passes through the same DC/DC: the mean load
    # is the generator's mean within 10 % (noise and lag, as the constant load's tolerance)
    assert p["aux_kw"] == pytest.approx(float(np.mean(aux)), rel=0.10)
    # tau refined between the doubling grid's points: within the truth's grid neighbours; the
    # steady load within 0.3 kW
    assert 150.0 <= p["warmup_tau_s"] <= 600.0
    assert p["steady_kw"] == pytest.approx(P_SS_KW, abs=0.3)
    assert rep.findings[0].evidence["standstill_loglik_gain"] > 3.0
    assert abs(rep.final["energy_error_pct"]) < 2.0 < abs(rep.baseline["energy_error_pct"])


def test_constant_load_keeps_a_constant(tmp_path):
    rep, aux = _warmup_case(tmp_path, lambda t: np.full(len(t), 1.8))
    assert rep.effects[:1] == ["hvac_load"]
    p = rep.findings[0].parameters
    # a warm-up with a negligible amplitude is a constant too: what matters is the load's size
    assert p.get("warmup_extra_kw", 0.0) < 0.3
    assert p["aux_kw"] == pytest.approx(1.8, rel=0.10)


def _ctx(n=600, folds=5):
    t = np.arange(n, dtype=float)
    return FitContext(time_s=t, speed_mps=np.zeros(n), measured_kw=np.zeros(n), valid=np.ones(n, bool),
                      folds=(np.arange(n) // 60) % folds, n_folds=folds, run=None, run_result=None,
                      channel_of=None, has_engine=False)


def test_standstill_evidence_can_fail():
    ctx = _ctx()
    rng = np.random.default_rng(0)
    noise = rng.normal(0.0, 0.1, 600)
    stop = np.zeros(600, bool)
    stop[::3] = True  # stops spread over every fold
    load = [np.full(600, 1.0)] * 5
    # stopped residual of 1 kW (+-0.1 kW white noise): a 1 kW load explains it; white noise makes
    # n_eff ~ the 200 stopped seconds, so the gain is ~ 100 ln(1.01 / 0.01) ~ 460
    present = standstill_evidence(ctx, 1.0 + noise, stop, load)
    assert present == pytest.approx(100.0 * np.log(1.01 / 0.01), rel=0.15)
    # no load at standstill: the same fitted load is refuted (negative gain)
    assert standstill_evidence(ctx, noise, stop, load) < -100.0
    # a load of zero neither helps nor hurts
    assert standstill_evidence(ctx, noise, stop, [np.zeros(600)] * 5) == pytest.approx(0.0, abs=1e-9)


@pytest.mark.parametrize("tau_s", [200.0, 450.0])
def test_warmup_time_constant_between_grid_points_is_recovered(tmp_path, tau_s):
    # the grid (150, 300, 600, 1200 s) holds neither 200 nor 450 s: the nearest grid point is
    # 25 % / 33 % off; refined between its grid neighbours, tau comes back within 10 % (noise
    # 3 % + 0.25 kW and the 1.5 s lag of the generator; measured 210 / 451 s) and the steady load
    # within 0.15 kW of the generator's 1.0 kW
    rep, _ = _warmup_case(tmp_path, lambda t: P_SS_KW + P0_KW * np.exp(-t / tau_s))
    p = rep.findings[0].parameters
    assert p["warmup_tau_s"] == pytest.approx(tau_s, rel=0.10)
    assert p["steady_kw"] == pytest.approx(P_SS_KW, abs=0.15)
