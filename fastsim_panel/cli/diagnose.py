"""Diagnose which physics is missing from the model of a recording (or of several of one vehicle).

Simulates the recording's speed trace with the vehicle, removes the sensor delay,
locates where the measured energy channel departs from the model, and names the
missing effects (cold_start, hvac_load, road_grade, added_mass, air_density,
wind, rolling_resistance) that explain it on held-out data.

Examples:
  fastsim-panel diagnose "61811011 Test Data.txt" --vehicle "2018 Toyota Camry XLE"
  fastsim-panel diagnose TripB16.csv --vehicle "2014 BMW i3 60Ah" --hide heating_power_kw,elevation_m \\
      --json out.json --html out.html

  fastsim-panel diagnose "61811012 Test Data.txt" "61811013 Test Data.txt" "61811014 Test Data.txt" \\
      --vehicle "2016 TOYOTA Camry 4cyl 2WD" --calibrated-out camry_calibrated.xlsx

With several recordings of one vehicle, the vehicle-level corrections (powertrain_efficiency:
engine or motor map scale; base_load: constant accessory power) are fitted once across all of
them, and each recording is diagnosed for its trip-level effects with the corrected vehicle;
--calibrated-out writes the corrected vehicle as a row "NAME (calibrated)" of a new workbook.

The summary is printed; --json / --html / --calibrated-out write new files atomically (an
existing file is refused unless --force).  --html needs a single recording.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from fastsim_panel.errors import InputError, Problem


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("recording", type=Path, nargs="+",
                        help="recording file(s) (generic CSV/xlsx, Argonne D3, BMW i3 trip, Car Scanner, LeafSpy, "
                             "Torque Pro, OBD-II log); several = one vehicle")
    parser.add_argument("--vehicle", required=True, help="vehicle name as in the workbook")
    parser.add_argument("--drive", type=int, default=None, metavar="N",
                        help="which drive (1, 2, ...) of a logger file holding several, split at key-off "
                             "(a file with several refuses to be read without it and lists them)")
    parser.add_argument("--workbook", type=Path, default=None, help="vehicle workbook (default: bundled)")
    parser.add_argument("--channel", choices=("fuel_power_kw", "battery_power_kw"), default=None,
                        help="measured channel (default: from the powertrain)")
    parser.add_argument("--hide", default="", metavar="CH,CH",
                        help="channels to hide before diagnosing (conceal an effect)")
    parser.add_argument("--effects", default="", metavar="E,E", help="restrict the candidate effects")
    parser.add_argument("--context", choices=("road", "dyno"), default=None,
                        help="test context (default: dyno for an Argonne D3 file, else road); a dynamometer "
                             "test gets no grade, wind, air-density or HVAC candidates")
    parser.add_argument("--ambient-c", type=float, default=None, metavar="DEGC",
                        help="known ambient temperature of a road recording [degC] (fixes the air density)")
    parser.add_argument("--altitude-m", type=float, default=None, metavar="M",
                        help="known altitude of a road recording [m] (with --ambient-c)")
    parser.add_argument("--json", type=Path, default=None, metavar="OUT.json", help="write the JSON report")
    parser.add_argument("--html", type=Path, default=None, metavar="OUT.html", help="write the HTML report")
    parser.add_argument("--calibrated-out", type=Path, default=None, metavar="NEW.xlsx",
                        help="write the vehicle with its vehicle-level corrections as a row of a new workbook")
    parser.add_argument("--force", action="store_true", help="replace existing output files")


def _check_out(path: Path | None, suffix: str, force: bool, inputs: list[Path]) -> list[Problem]:
    if path is None:
        return []
    out = []
    if path.suffix.lower() != suffix:
        out.append(Problem(f"must end in {suffix}", file=str(path)))
    if path.exists() and not force:
        out.append(Problem("exists; refusing to overwrite (use --force or a new name)", file=str(path)))
    if any(p is not None and p.exists() and path.resolve() == p.resolve() for p in inputs):
        out.append(Problem("is an input file; choose a different output", file=str(path)))
    return out


def _print_report(report) -> None:
    b, f = report.baseline, report.final
    print(f"vehicle: {report.vehicle}   channel: {report.channel}   sensor: {report.lag_text}   "
          f"context: {report.context.get('kind', 'road')}")
    print(f"summary: {report.summary}")
    _print_channels(report)
    print(f"before: RMSE {b['rmse_kw']:.2f} kW, energy error {b['energy_error_pct']:+.1f} %"
          + (f" of {report.trip_energy_kwh:.2f} kWh measured" if report.trip_energy_kwh is not None else ""))
    for w in report.mismatch:
        print(f"  mismatch {w.t_start_s:.0f}-{w.t_end_s:.0f} s: {w.excess_kwh:+.3f} kWh")
    if not report.findings:
        print("findings: none" + ("" if report.unexplained else " (matches the model within its noise)"))
    for i, fd in enumerate(report.findings, 1):
        _print_finding(i, fd)
    for pf in report.possible:
        _print_possible(pf)
    print(f"after: RMSE {f['rmse_kw']:.2f} kW, energy error {f['energy_error_pct']:+.1f} %")
    if report.remaining_scaling.get("text"):
        print(f"remaining: {report.remaining_scaling['text']}")
    print(f"unexplained: {str(report.unexplained).lower()}")
    _print_legend(report.legend)


def _print_channels(report) -> None:
    ch = report.channels or {}
    if ch.get("used"):
        print("channels used: " + "; ".join(f"{k} ({v})" for k, v in ch["used"].items()))
    if ch.get("ignored"):
        print("channels ignored: " + ", ".join(ch["ignored"]) + " (hide one with --hide to conceal it)")
    if ch.get("hidden"):
        print("channels hidden: " + ", ".join(ch["hidden"]))
    coarse = (report.context or {}).get("coarse_log")
    if coarse:
        print(f"coarse log: {coarse['note']}")
    for eff, why in (report.context.get("known") or {}).items():
        print(f"not searched: {eff} ({why})")


def _print_possible(pf: dict) -> None:
    level = " (vehicle-level)" if pf.get("level") == "vehicle" else ""
    gain = (pf.get("evidence") or {}).get("heldout_loglik_gain")
    conf = f", confidence {pf['confidence']}" if pf.get("confidence") else ""
    print(f"possible{level}: {pf['effect']} {json.dumps(pf['parameters'])}"
          + (f" (held-out log-likelihood gain {gain:.1f}{conf})" if gain is not None else ""))
    if pf.get("interval"):
        print("   95 % interval: " + ", ".join(f"{k} {lo:g} to {hi:g}" for k, (lo, hi) in pf["interval"].items()))
    print(f"   {pf['note']}")


def _print_legend(legend: dict) -> None:
    if not legend:
        return
    print("legend: " + "; ".join(f"{k} = {v}" for k, v in legend["status"].items()))
    print("   confidence (" + legend["scale"] + "): "
          + ", ".join(f"{w} from {g:g}" for w, g in legend["confidence"].items()))


def _print_finding(i: int, fd) -> None:
    from fastsim_panel.diagnosis.explain import finding_energy_text

    params = {k: v for k, v in fd.parameters.items() if k != "grade"}
    print(f"{i}. {fd.effect} {json.dumps(params)}")
    if fd.interval:
        print("   95 % interval: " + ", ".join(f"{k} {lo:g} to {hi:g}" for k, (lo, hi) in fd.interval.items()))
    energy = finding_energy_text(fd.energy_kwh, fd.energy_pct)
    gain = (fd.evidence or {}).get("heldout_loglik_gain")
    print("   " + ", ".join(x for x in (f"energy {energy}" if energy else "",
                                       f"confidence {fd.confidence}" if fd.confidence else "",
                                       f"held-out log-likelihood gain {gain:.1f}" if gain is not None else "") if x))
    print(f"   {fd.explanation}")
    print(f"   -> RMSE {fd.rmse_kw:.2f} kW, energy error {fd.energy_error_pct:+.1f} %")


def run(args: argparse.Namespace) -> int:
    from fastsim_panel.diagnosis import diagnose
    from fastsim_panel.recordings import load_recording

    inputs = list(args.recording) + [args.workbook]
    problems = _check_out(args.json, ".json", args.force, inputs)
    problems += _check_out(args.html, ".html", args.force, inputs)
    problems += _check_out(args.calibrated_out, ".xlsx", args.force, inputs)
    if args.html is not None and len(args.recording) > 1:
        problems.append(Problem("--html needs a single recording (use --json for several)", file=str(args.html)))
    if problems:
        raise InputError(problems)
    hide = [c.strip() for c in args.hide.split(",") if c.strip()]
    recs = []
    for path in args.recording:
        rec = load_recording(path, drive=args.drive)
        recs.append(rec.without(*hide) if hide else rec)
    effects = [e.strip() for e in args.effects.split(",") if e.strip()] or None
    opts = dict(workbook=args.workbook, channel=args.channel, effects=effects, context=args.context,
                ambient_c=args.ambient_c, altitude_m=args.altitude_m)
    multi = len(recs) > 1 or args.calibrated_out is not None
    report = diagnose(recs if multi else recs[0], args.vehicle, **opts)
    if multi:
        fit = report.fit
        print(f"vehicle: {report.vehicle_name}   recordings: {len(recs)}   energy error of all recordings "
              f"{fit['energy_error_pct_before']:+.1f} % -> {fit['energy_error_pct_after']:+.1f} % "
              "(vehicle-level corrections)")
        if not report.findings:
            print("vehicle-level findings: none")
        for i, fd in enumerate(report.findings, 1):
            _print_finding(i, fd)
        for pf in report.possible:
            _print_possible(dict(pf, level="vehicle"))
        for path, rep in zip(args.recording, report.reports, strict=True):
            print(f"\n== {path.name} (vehicle '{report.vehicle.name}')")
            _print_report(rep)
    else:
        _print_report(report)
    if args.json:
        report.to_json(args.json)
        print(f"wrote {args.json}")
    if args.html:
        report.to_html(args.html)
        print(f"wrote {args.html}")
    if args.calibrated_out is not None:
        from fastsim_panel.calibration import write_calibrated_workbook

        write_calibrated_workbook(report.vehicle, args.calibrated_out, workbook=args.workbook,
                                  overwrite=args.force)
        print(f"wrote {args.calibrated_out} (row '{report.vehicle.name}')")
    return 0
