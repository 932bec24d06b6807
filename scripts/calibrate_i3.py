"""Reproduce the bundled calibrated vehicle ``2014 BMW i3 60Ah``.

1. Public specifications: 125 kW motor, 22 kWh gross / 18.8 kWh usable battery (SOC window
   0.05-0.905 of 22 kWh), ~1,195 kg curb + 80 kg driver, Cd 0.29, frontal area 2.38 m2,
   narrow low-resistance tyres (rolling resistance coefficient 0.008 to start).
2. Calibration on the TUM summer trips TripA01 and TripA06 with their recorded elevation (grade)
   and air-conditioning power (``aux_kw`` per second) as known conditions: test mass, motor
   efficiency scale and auxiliary load, objective RMSE of battery power.  The fitted mass comes
   out well above curb + driver (the test car carried measurement equipment and, on some trips,
   passengers; measured regeneration exceeds the public-spec model's on every trip).  Fitting
   the rolling resistance as well drives it to an unphysical 0.003, so it stays at 0.008.  Held out:
   the winter trip TripB16 with its recorded heating + AC power and elevation.
3. Writes the calibrated row to ``fastsim_panel/data/calibrated_vehicles.csv`` (replacing only
   this vehicle's row).

Usage::

    python scripts/calibrate_i3.py [--recordings DIR] [--out CSV]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from fastsim_panel.vehicle import Powertrain, Vehicle

REPO = Path(__file__).resolve().parents[1]
DEFAULT_RECORDINGS = REPO.parent / "shared" / "data" / "recordings" / "bmw_i3"
DEFAULT_OUT = REPO / "fastsim_panel" / "data" / "calibrated_vehicles.csv"
NAME = "2014 BMW i3 60Ah"
CURB_KG = 1195.0
DRIVER_KG = 80.0


def public_spec_vehicle() -> Vehicle:
    """The i3 from public specifications only (before calibration)."""
    return Vehicle(
        name=NAME, powertrain=Powertrain.BEV, year=2014,
        drag_coef=0.29, frontal_area_m2=2.38, mass_override_kg=CURB_KG + DRIVER_KG, wheel_rr_coef=0.008,
        wheel_radius_m=0.35, fc_max_power_kw=0.0, fs_max_power_kw=0.0, fs_energy_kwh=0.0,
        mc_max_power_kw=125.0, ess_max_power_kw=147.0, ess_max_energy_kwh=22.0, min_soc=0.05, max_soc=0.905,
        aux_power_kw=0.3, trans_eff=0.97, max_regen=0.98,
    )


def recorded_loads(rec) -> dict:
    """Known conditions of a trip: recorded AC (+ heating in winter) power as extra aux load [kW]."""
    aux = np.zeros(len(rec.time_s))
    if "ac_power_kw" in rec.channels:
        aux = aux + np.nan_to_num(rec.channels["ac_power_kw"])
    amb = rec.channels.get("ambient_temp_c")
    winter = amb is not None and float(np.nanmean(amb)) < 15.0
    if winter and "heating_power_kw" in rec.channels:  # summer TripA06 heating channel is spurious
        aux = aux + np.nan_to_num(rec.channels["heating_power_kw"])
    return {"aux_kw": aux}


def run(recordings: Path, out: Path) -> dict:
    from fastsim_panel.calibrate import calibrate, write_vehicle_csv
    from fastsim_panel.workbook import read_fastsim_csv

    tune = [recordings / "TripA01.csv", recordings / "TripA06.csv"]
    hold = [recordings / "TripB16.csv"]
    res = calibrate(public_spec_vehicle(), tune, ["mass_override_kg", "mc_eff_scale", "aux_power_kw"],
                    holdout=hold, objective="rmse", name=NAME, conditions=recorded_loads)
    others = []
    if out.exists():
        existing, _ = read_fastsim_csv(out)
        others = [v for n, v in existing.items() if n != NAME]
    vehicles = sorted(others + [res.vehicle], key=lambda v: v.name)
    write_vehicle_csv(vehicles, out, overwrite=True)
    return res.to_dict()


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--recordings", type=Path, default=DEFAULT_RECORDINGS)
    p.add_argument("--out", type=Path, default=DEFAULT_OUT)
    args = p.parse_args(argv)
    print(json.dumps(run(args.recordings, args.out), indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
