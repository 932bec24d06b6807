"""Reproduce the bundled calibrated vehicle ``2018 Toyota Camry XLE``.

1. Public specifications (no proprietary data):
   * 2.5 L 4-cylinder "Dynamic Force" engine, 151 kW (203 hp), 8-speed automatic, Cd 0.28;
     Toyota quotes ~40 % peak thermal efficiency, so FASTSim's Atkinson default map (peak 0.40)
     is the starting map.
   * EPA certification road load of the 2.5 L FWD XLE/XSE, EPA 2022 test-car list
     (``22-tstcar.csv``, 203 hp, equivalent test weight 3625 lb): target coefficients
     A = 26.509 lbf, B = 0.19851 lbf/mph, C = 0.016476 lbf/mph^2.  Converted:
     C -> Cd*A = 2 C / (rho v-unit^2) with rho = 1.2 kg/m3, giving the frontal area for Cd 0.28;
     A + B * 30 mph (B folded in at a typical dyno-cycle speed, FASTSim has no linear term)
     -> rolling resistance coefficient = F / (m g).
2. Calibration on the hot Argonne D3 tests 61811012 (hot UDDS) and 61811013 (HWFET x2),
   held-out 61811014 (US06 x2): engine efficiency scale and auxiliary load (FASTSim burns
   aux / eff at idle, so the auxiliary load sets idle fuel),
   objective RMSE of fuel power (eq. 33, the time-averaged absolute error, follows the median of
   the spiky 1 Hz fuel-flow signal and leaves the UDDS energy ~6 % low; RMSE balances energy).
3. Writes the calibrated row to ``fastsim_panel/data/calibrated_vehicles.csv`` (FASTSim
   vehicle-database columns), replacing only this vehicle's row.

Usage::

    python scripts/calibrate_camry.py [--recordings DIR] [--out CSV]
"""

from __future__ import annotations

import sys
from pathlib import Path

from _calibration_common import RECORDINGS_ROOT, replace_vehicle_row
from _calibration_common import main as script_main

from fastsim_panel import units
from fastsim_panel.vehicle import FcType, Powertrain, Vehicle

DEFAULT_RECORDINGS = RECORDINGS_ROOT / "anl_d3_2018_toyota_camry"
NAME = "2018 Toyota Camry XLE"

# EPA 2022 test-car list, CAMRY XLE/XSE 2.487 L 203 hp FWD, ETW 3625 lb
ETW_LB = 3625.0
COEF_A_LBF = 26.509
COEF_B_LBF_PER_MPH = 0.19851
COEF_C_LBF_PER_MPH2 = 0.016476
B_FOLD_SPEED_MPH = 30.0
DRAG_COEF = 0.28


def public_spec_vehicle() -> Vehicle:
    """The Camry from public specifications only (before calibration)."""
    mass_kg = ETW_LB * units.KG_PER_LB
    c_n_per_mps2 = COEF_C_LBF_PER_MPH2 * units.N_PER_LBF / units.MPS_PER_MPH**2
    cda_m2 = 2.0 * c_n_per_mps2 / units.AIR_DENSITY_KG_PER_M3
    roll_n = (COEF_A_LBF + COEF_B_LBF_PER_MPH * B_FOLD_SPEED_MPH) * units.N_PER_LBF
    return Vehicle(
        name=NAME, powertrain=Powertrain.CONV, year=2018,
        drag_coef=DRAG_COEF, frontal_area_m2=round(cda_m2 / DRAG_COEF, 4),
        mass_override_kg=round(mass_kg, 1), wheel_rr_coef=round(roll_n / (mass_kg * units.GRAVITY_MPS2), 6),
        fc_max_power_kw=151.0, fc_eff_type=FcType.ATKINSON, fs_max_power_kw=2000.0, fs_energy_kwh=60.0 * 33.7 / 4.0,
        wheel_radius_m=0.35, idle_fc_power_kw=2.5, aux_power_kw=0.7, trans_eff=0.92,
    )


def run(recordings: Path, out: Path) -> dict:
    from fastsim_panel.calibration import calibrate

    tune = [recordings / "61811012 Test Data.txt", recordings / "61811013 Test Data.txt"]
    hold = [recordings / "61811014 Test Data.txt"]
    res = calibrate(public_spec_vehicle(), tune, ["fc_eff_scale", "aux_power_kw"],
                    holdout=hold, objective="rmse", name=NAME)
    replace_vehicle_row(res.vehicle, out)
    return res.to_dict()


def main(argv=None) -> int:
    return script_main(run, __doc__.splitlines()[0], DEFAULT_RECORDINGS, argv)


if __name__ == "__main__":
    sys.exit(main())
