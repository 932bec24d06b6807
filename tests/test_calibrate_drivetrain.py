"""Electric drivetrain losses from recorded shaft and battery power; the no-load-loss motor map;
the bundled i3 row reproduced by its script."""

import csv
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from fastsim_panel.calibration import (
    apply_parameters,
    fit_drivetrain_losses,
    motor_map_with_no_load_loss,
)
from fastsim_panel.errors import InputError
from fastsim_panel.vehicle import Powertrain, Vehicle, mc_eff_curve

ROOT = Path(__file__).resolve().parents[1]


def _bev(**kw) -> Vehicle:
    return Vehicle(name="test BEV", powertrain=Powertrain.BEV, mc_max_power_kw=100.0, ess_max_power_kw=120.0,
                   ess_max_energy_kwh=30.0, fc_max_power_kw=0.0, fs_max_power_kw=0.0, fs_energy_kwh=0.0, **kw)


def test_no_load_map_hand_values():
    frac, eff = motor_map_with_no_load_loss(_bev(), 1.0, eff_inf=0.95)
    frac, eff = np.asarray(frac), np.asarray(eff)
    # hand calculation: eta = P / (P / 0.95 + 1 kW)
    assert eff[frac == 0.10][0] == pytest.approx(10.0 / (10.0 / 0.95 + 1.0), rel=1e-12)  # 0.8676
    assert eff[frac == 0.01][0] == pytest.approx(1.0 / (1.0 / 0.95 + 1.0), rel=1e-12)    # 0.4872
    assert eff[0] == eff[1]  # never used by FASTSim's lookup (1 % grid point below), kept finite
    assert eff[-1] == pytest.approx(100.0 / (100.0 / 0.95 + 1.0), rel=1e-12)


def test_no_load_map_in_the_engine_grid():
    frac, eff = motor_map_with_no_load_loss(_bev(), 1.0, eff_inf=0.95)
    kw_out, kw_in, _ = mc_eff_curve(_bev(mc_eff_map=eff, mc_power_out_frac=frac))
    # at the map's own points the electrical input is exactly P / 0.95 + 1 kW (hand calculation)
    for p_kw in (10.0, 20.0, 40.0, 100.0):
        k = int(np.argmin(np.abs(kw_out - p_kw)))
        assert kw_in[k] == pytest.approx(p_kw / 0.95 + 1.0, rel=1e-9)


def test_no_load_loss_parameter_composes_with_scale():
    veh = _bev()
    out = apply_parameters(veh, {"mc_no_load_loss_kw": 0.5, "mc_eff_scale": 1.02})
    scaled = apply_parameters(veh, {"mc_eff_scale": 1.02})
    frac_s, eff_s = np.asarray(scaled.mc_power_out_frac), np.asarray(scaled.mc_eff_map)
    frac, eff = np.asarray(out.mc_power_out_frac), np.asarray(out.mc_eff_map)
    k = int(np.flatnonzero(frac == 0.2)[0])
    base = np.interp(0.2, frac_s, eff_s)
    assert eff[k] == pytest.approx(20.0 / (20.0 / base + 0.5), rel=1e-12)  # scale first, then P_0


def _synthetic_drive(seed=3):
    rng = np.random.default_rng(seed)
    n = 3000
    t = np.arange(n)
    v = np.clip(12 + 8 * np.sin(t / 60.0), 0, None)
    v[(t % 400) < 50] = 0.0  # eight 50 s stops
    shaft = np.where(v > 0, 15 * np.sin(t / 13.0) + 4.0, 0.0)
    hvac = 1.0 + 0.5 * np.sin(t / 300.0)
    base, p0, e_inf, e_reg = 0.45, 0.7, 0.96, 0.85
    batt = hvac + base + np.where(shaft > 0, shaft / e_inf + p0, shaft * e_reg)
    batt = batt + rng.normal(0.0, 0.3, n)  # per-second sensor scatter [kW]
    return v, shaft, batt, hvac, (base, p0, e_inf, e_reg)


def test_drivetrain_losses_recovered():
    v, shaft, batt, hvac, (base, p0, e_inf, e_reg) = _synthetic_drive()
    got = fit_drivetrain_losses(v, shaft, batt, hvac)
    # 0.3 kW white noise over ~370 standstill and ~2600 moving seconds: standard errors of a few
    # 10 W and < 0.5 % in efficiency; tolerances are ~4 standard errors
    assert got.base_load_kw == pytest.approx(base, abs=0.06)
    assert got.no_load_loss_kw == pytest.approx(p0, abs=0.08)
    assert got.eff_inf == pytest.approx(e_inf, abs=0.01)
    assert got.regen_eff == pytest.approx(e_reg, abs=0.02)
    assert got.rmse_kw == pytest.approx(0.3, abs=0.03)


def test_drivetrain_losses_bad_input():
    v, shaft, batt, hvac, _ = _synthetic_drive()
    with pytest.raises(InputError, match="equal lengths"):
        fit_drivetrain_losses(v, shaft[:-1], batt, hvac)
    with pytest.raises(InputError, match="standstill"):
        fit_drivetrain_losses(v + 1.0, shaft, batt, hvac)  # never stops: no base load to measure


@pytest.mark.slow
def test_script_reproduces_bundled_i3_row(tmp_path, i3_recordings):
    bundled = ROOT / "fastsim_panel" / "data" / "calibrated_vehicles.csv"
    out = tmp_path / "calibrated_vehicles.csv"
    shutil.copy(bundled, out)
    subprocess.run([sys.executable, str(ROOT / "scripts" / "calibrate_i3.py"), "--out", str(out),
                    "--recordings", str(i3_recordings)], check=True,
                   capture_output=True, cwd=ROOT)

    def row(path):
        with open(path, newline="") as fh:
            return next(r for r in csv.DictReader(fh) if r["Scenario name"] == "2014 BMW i3 60Ah")

    assert row(out) == row(bundled)
