"""Reproduce the bundled calibrated vehicle ``2014 BMW i3 60Ah``.

1. Public specifications: 125 kW motor, 22 kWh gross / 18.8 kWh usable battery (SOC window
   0.05-0.905 of 22 kWh), ~1,195 kg curb + 80 kg driver, Cd 0.29, frontal area 2.38 m2,
   narrow low-resistance tyres (rolling resistance coefficient 0.008), single-speed reduction
   9.665:1, 155/70 R19 tyres (radius 0.350 m).
2. The TUM trips record the motor torque, so the motor shaft power (torque x shaft speed =
   torque x speed / tyre radius x reduction) splits the energy path in two, each fitted on the
   summer trips TripA01 and TripA06 with their recorded air-conditioning power as a known load:

   a. drivetrain, battery power against shaft power, no road-load model involved
      (:func:`fastsim_panel.calibration.fit_drivetrain_losses`): the standstill base load
      (12 V DC-DC, control units, pumps: ``aux_power_kw``), and the motor's constant no-load loss
      and high-load efficiency, written as the motor map
      (:func:`fastsim_panel.calibration.motor_map_with_no_load_loss`);
   b. road load, simulated shaft power against recorded shaft power with the recorded
      elevation as grade: the test mass (RMSE objective; the inertia of accelerations and
      decelerations fixes it).  Cd and rolling resistance stay at the published values.

   Held out: the winter trip TripB16 with its recorded heating + AC power and elevation.
3. Writes the calibrated row to ``fastsim_panel/data/calibrated_vehicles.csv`` (replacing only
   this vehicle's row).

Usage::

    python scripts/calibrate_i3.py [--recordings DIR] [--out CSV]
"""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

import numpy as np
from _calibration_common import RECORDINGS_ROOT, replace_vehicle_row
from _calibration_common import main as script_main

from fastsim_panel import units
from fastsim_panel.vehicle import Powertrain, Vehicle

DEFAULT_RECORDINGS = RECORDINGS_ROOT / "bmw_i3"
NAME = "2014 BMW i3 60Ah"
CURB_KG = 1195.0
DRIVER_KG = 80.0
#: BMW i3 single-speed reduction [-] (BMW technical data)
FINAL_DRIVE_RATIO = 9.665
M_PER_IN = 0.0254  # exact, by definition of the inch
#: 155/70 R19 tyre: rim radius 19 in / 2 + sidewall 70 % of the 155 mm width [m]
TYRE_RADIUS_M = 19.0 / 2.0 * M_PER_IN + 0.70 * 0.155
TUNE = ("TripA01.csv", "TripA06.csv")
HOLD = ("TripB16.csv",)
ROAD_PARAMS = ["mass_override_kg", "drag_coef"]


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
    """Known conditions of a trip: recorded AC (+ heating in winter) power as extra aux load [kW],
    and the air density of its ambient temperature and altitude (Munich, ~520 m: 1.10 kg/m3 on a
    30 degC summer day against FASTSim's 1.2 kg/m3 sea-level default)."""
    aux = np.zeros(len(rec.time_s))
    if "ac_power_kw" in rec.channels:
        aux = aux + np.nan_to_num(rec.channels["ac_power_kw"])
    amb = rec.channels.get("ambient_temp_c")
    winter = amb is not None and float(np.nanmean(amb)) < 15.0
    if winter and "heating_power_kw" in rec.channels:  # summer TripA06 heating channel is spurious
        aux = aux + np.nan_to_num(rec.channels["heating_power_kw"])
    out = {"aux_kw": aux}
    if amb is not None and "elevation_m" in rec.channels:
        out["ambient_temp_c"] = float(np.nanmean(amb))
        out["altitude_m"] = float(np.nanmean(rec.channels["elevation_m"]))
    return out


def shaft_power_kw(rec) -> np.ndarray:
    """Motor shaft power from the recorded torque [Nm] and the shaft speed implied by the speed [kW]."""
    shaft_rad_per_s = np.asarray(rec.speed_mps, float) / TYRE_RADIUS_M * FINAL_DRIVE_RATIO
    return np.asarray(rec.channels["motor_torque_nm"], float) * shaft_rad_per_s / units.W_PER_KW


def load_trip(path: Path):
    """A TUM trip with its ``motor_power_kw`` (shaft power) channel added."""
    from fastsim_panel.recordings import load_recording

    rec = load_recording(path)
    return dataclasses.replace(rec, channels={**rec.channels, "motor_power_kw": shaft_power_kw(rec)})


def run(recordings: Path, out: Path) -> dict:
    from fastsim_panel.calibration import (
        calibrate,
        fit_drivetrain_losses,
        motor_map_with_no_load_loss,
        score_recordings,
    )

    tune = [load_trip(recordings / f) for f in TUNE]
    hold = [load_trip(recordings / f) for f in HOLD]
    start = public_spec_vehicle()

    # a. drivetrain from battery vs shaft power
    cat = {k: np.concatenate([f(r) for r in tune]) for k, f in {
        "v": lambda r: r.speed_mps, "shaft": lambda r: r.channels["motor_power_kw"],
        "batt": lambda r: r.channels["battery_power_kw"], "hvac": lambda r: recorded_loads(r)["aux_kw"]}.items()}
    losses = fit_drivetrain_losses(cat["v"], cat["shaft"], cat["batt"], cat["hvac"])
    frac, eff = motor_map_with_no_load_loss(start, losses.no_load_loss_kw, eff_inf=losses.eff_inf)
    drive = start.replace(aux_power_kw=losses.base_load_kw, mc_eff_map=eff, mc_power_out_frac=frac)

    # b. road load: test mass from the shaft power
    road = calibrate(drive, tune, ROAD_PARAMS, holdout=hold, objective="rmse",
                     channel="motor_power_kw", conditions=recorded_loads, name=NAME)
    vehicle = road.vehicle

    battery = {"tune": score_recordings(vehicle, tune, reference=start, conditions=recorded_loads),
               "holdout": score_recordings(vehicle, hold, reference=start, conditions=recorded_loads)}
    replace_vehicle_row(vehicle, out)
    return {"vehicle": NAME, "drivetrain": {k: round(v, 4) if isinstance(v, float) else v
                                            for k, v in losses.__dict__.items()},
            "motor_map": {"frac": [round(x, 3) for x in frac], "eff": [round(x, 4) for x in eff]},
            "road_load": {"mass_override_kg": road.parameters["mass_override_kg"],
                          "shaft_power_tune": road.tune, "shaft_power_holdout": road.holdout},
            "battery_power": battery}


def main(argv=None) -> int:
    return script_main(run, __doc__.splitlines()[0], DEFAULT_RECORDINGS, argv)


if __name__ == "__main__":
    sys.exit(main())
