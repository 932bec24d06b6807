"""Synthetic evaluation of the diagnosis with the project's engine (the honest one).

The recordings come from :mod:`synthetic.model` (an independent implementation); the
diagnosis simulates with :func:`fastsim_panel.engine.simulate`.  As a user would, each
vehicle is first calibrated on effect-free reference recordings (UDDS and HWFET alone),
starting from its nominal specifications; then every evaluation case is diagnosed.

Run ``python -m synthetic.evaluate`` from ``tests/`` to print the confusion table.
"""

from __future__ import annotations

import tempfile
from collections import Counter
from pathlib import Path

import numpy as np

from fastsim_panel.calibration import calibrate, standstill_fuel_kw
from fastsim_panel.diagnosis import EFFECT_NAMES, diagnose
from fastsim_panel.recordings import load_recording
from fastsim_panel.vehicle import FcType, Powertrain, Vehicle

from . import cases as C
from . import model as M


def nominal_vehicle(sv: M.SynthVehicle) -> Vehicle:
    """Project vehicle with the synthetic vehicle's nominal specifications."""
    common = dict(name=sv.name, drag_coef=sv.drag_coef, frontal_area_m2=sv.frontal_area_m2,
                  mass_override_kg=sv.mass_kg, wheel_rr_coef=sv.rr_coef, aux_power_kw=sv.aux_kw)
    if sv.kind == "conv":
        # deceleration fuel cut-off above 15 km/h: standard on petrol cars (a spec, not a fit)
        return Vehicle(powertrain=Powertrain.CONV, fc_max_power_kw=sv.peak_kw, fc_eff_type=FcType.SI,
                       fs_energy_kwh=500.0, fc_fuel_cut_speed_mps=15.0 / 3.6, **common)
    return Vehicle(powertrain=Powertrain.BEV, mc_max_power_kw=sv.peak_kw, ess_max_power_kw=sv.peak_kw * 1.2,
                   ess_max_energy_kwh=40.0, min_soc=0.05, max_soc=0.95, fc_max_power_kw=0.0,
                   fs_max_power_kw=0.0, **common)


def standstill_base_load_kw(vehicle: Vehicle, paths: list[Path]) -> float:
    """Base (accessory) load [kW] of a BEV measured where it is the only consumer, at standstill.

    Stopped, the battery supplies nothing but the accessories, so the base load is fitted on the
    standstill seconds alone (as :func:`fastsim_panel.calibration.fit_drivetrain_losses` does for the
    i3; stopped seconds either side as the diagnosis requires,
    :func:`fastsim_panel.diagnosis.evidence.standstill_margin_s`): the simulated battery
    power there, with the recording's own sensor delay and lag applied, is linear in
    ``aux_power_kw``, so two simulations give the value matching the measured standstill mean.
    A battery-power RMSE fit of base load and motor efficiency together would trade one against
    the other.
    """
    from scipy.ndimage import maximum_filter1d

    from fastsim_panel import compare
    from fastsim_panel.diagnosis.evidence import standstill_margin_s
    from fastsim_panel.diagnosis.settings import STANDSTILL_MPS
    from fastsim_panel.engine import simulate

    probes = (0.0, 1.0)
    meas_all, sim_all = [], {a: [] for a in probes}
    for path in paths:
        rec = load_recording(path)
        cyc = rec.to_cycle()
        speed = np.asarray(cyc.speed_mps, float)
        measured = np.asarray(rec.channels["battery_power_kw"], float)
        sims = {a: np.asarray(simulate(vehicle.replace(aux_power_kw=a), cyc).ess_kw, float) for a in probes}
        lag, tau = compare.estimate_sensor(measured, sims[probes[1]], 10)
        stop = maximum_filter1d(speed, 2 * standstill_margin_s(tau) + 1, mode="nearest") < STANDSTILL_MPS
        stop &= compare.shift_series(np.ones_like(speed), lag) > 0.5
        if lag > 0:
            stop[len(speed) - lag:] = False
        meas_all.append(compare.shift_series(measured, lag)[stop])
        for a in probes:
            sim_all[a].append(compare.first_order_lag(sims[a], tau)[stop])
    meas = np.concatenate(meas_all)
    s0, s1 = (np.concatenate(sim_all[a]) for a in probes)
    slope = float(np.mean(s1 - s0)) / (probes[1] - probes[0])
    return probes[0] + float(np.mean(meas - s0)) / slope


def calibrated_vehicle(sv: M.SynthVehicle, folder: Path) -> tuple[Vehicle, dict]:
    """Nominal vehicle calibrated on the effect-free reference recordings.

    Conventional: the idle fuel is measured at standstill first
    (:func:`fastsim_panel.calibration.standstill_fuel_kw`; the map's part load becomes the
    Willans line through it, :func:`fastsim_panel.calibration.fuel_map_with_idle_fuel`), then the
    fuel-map scale and accessory load are fitted on fuel-power RMSE with the idle fuel held.
    BEV: the base load is measured at standstill first (:func:`standstill_base_load_kw`), then
    only the motor-map scale is fitted on battery-power RMSE.
    """
    paths = [c.write_csv(folder) for c in C.reference_cases(sv)]
    veh = nominal_vehicle(sv)
    if sv.kind == "conv":
        from fastsim_panel.diagnosis.evidence import standstill_margin_s

        idle_kw = standstill_fuel_kw(veh, paths, stop_margin_s=standstill_margin_s)
        res = calibrate(veh, paths, ["fc_eff_scale", "aux_power_kw", "idle_fc_power_kw"], objective="rmse",
                        bounds={"idle_fc_power_kw": (idle_kw, idle_kw)})
        return res.vehicle, {**res.to_dict(), "standstill_fuel_kw": idle_kw}
    base_kw = standstill_base_load_kw(veh, paths)
    res = calibrate(veh.replace(aux_power_kw=base_kw), paths, ["mc_eff_scale"], objective="rmse")
    return res.vehicle, {**res.to_dict(), "standstill_base_load_kw": base_kw}


def run(cases=None, folder: Path | None = None) -> list[dict]:
    """Diagnose every case; one row per case with truth, found effects and errors."""
    folder = Path(folder or tempfile.mkdtemp(prefix="synth_eval_"))
    cases = C.evaluation_cases() if cases is None else cases
    vehicles = {}
    rows = []
    for case in cases:
        if case.vehicle.name not in vehicles:
            vehicles[case.vehicle.name] = calibrated_vehicle(case.vehicle, folder)[0]
        # calibrated on the reference drives first: a trip effect is not taken for the vehicle's own error
        rep = diagnose(load_recording(case.write_csv(folder)), vehicles[case.vehicle.name], vehicle_calibrated=True)
        rows.append({"case": case.name, "kind": case.vehicle.kind, "truth": case.effects,
                     "found": tuple(rep.effects), "unexplained": rep.unexplained,
                     "before_pct": rep.baseline["energy_error_pct"], "after_pct": rep.final["energy_error_pct"],
                     "before_rmse": rep.baseline["rmse_kw"], "after_rmse": rep.final["rmse_kw"],
                     "parameters": [{k: v for k, v in f.parameters.items() if k != "grade"} for f in rep.findings]})
    return rows


def confusion(rows: list[dict]) -> tuple[list[str], dict]:
    """Rows: true effect ('none' for controls); columns: effects named (each named effect counted)."""
    cols = list(EFFECT_NAMES) + ["(none)", "unexplained"]
    table: dict[str, Counter] = {}
    for r in rows:
        for t in (r["truth"] or ("none",)):
            c = table.setdefault(t, Counter())
            c["n"] += 1
            for f in r["found"]:
                c[f] += 1
            if not r["found"]:
                c["(none)"] += 1
            if r["unexplained"]:
                c["unexplained"] += 1
    return cols, table


def is_exactly_right(r: dict) -> bool:
    """The concealed library effects named and nothing else; an effect outside the library unexplained."""
    known = set(r["truth"]) & set(EFFECT_NAMES)
    unknown = bool(set(r["truth"]) - known)
    return set(r["found"]) == known and (r["unexplained"] or not unknown)


def exactly_right(rows: list[dict]) -> int:
    """Number of cases diagnosed exactly right (:func:`is_exactly_right`)."""
    return sum(is_exactly_right(r) for r in rows)


def markdown(rows: list[dict]) -> str:
    cols, table = confusion(rows)
    head = "| true effect | n | " + " | ".join(cols) + " |\n|---|---|" + "---|" * len(cols) + "\n"
    body = "".join(f"| {t} | {c['n']} | " + " | ".join(str(c.get(k, 0)) for k in cols) + " |\n"
                   for t, c in table.items())
    exact = exactly_right(rows)
    return head + body + (f"\nexactly right (the concealed library effects named, nothing else; an effect "
                          f"outside the library reported unexplained) in {exact} of {len(rows)} cases\n")


if __name__ == "__main__":
    rows = run()
    for r in rows:
        print(f"{r['case']:40s} found {','.join(r['found']) or '-':45s} unexpl {r['unexplained']!s:5s} "
              f"energy {r['before_pct']:+6.1f} -> {r['after_pct']:+6.1f} %  {r['parameters']}")
    print(markdown(rows))
