"""Diagnose which physics is missing from the model of a recording.

Simulates the recording's speed trace with the vehicle, removes the sensor delay,
locates where the measured energy channel departs from the model, and names the
missing effects (cold_start, hvac_load, road_grade, added_mass, air_density,
wind, rolling_resistance) that explain it on held-out data.

Examples:
  fastsim-panel diagnose "61811011 Test Data.txt" --vehicle "2018 Toyota Camry XLE"
  fastsim-panel diagnose TripB16.csv --vehicle "2014 BMW i3 60Ah" --hide heating_power_kw,elevation_m \\
      --json out.json --html out.html

The summary is printed; --json / --html write the full report (new files, atomically;
an existing file is refused unless --force).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from fastsim_panel.errors import InputError, Problem


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("recording", type=Path, help="recording file (generic CSV/xlsx, Argonne D3, BMW i3 trip)")
    parser.add_argument("--vehicle", required=True, help="vehicle name as in the workbook")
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


def run(args: argparse.Namespace) -> int:
    from fastsim_panel.diagnosis import diagnose
    from fastsim_panel.recordings import load_recording

    problems = _check_out(args.json, ".json", args.force, [args.recording, args.workbook])
    problems += _check_out(args.html, ".html", args.force, [args.recording, args.workbook])
    if problems:
        raise InputError(problems)
    rec = load_recording(args.recording)
    hide = [c.strip() for c in args.hide.split(",") if c.strip()]
    if hide:
        rec = rec.without(*hide)
    effects = [e.strip() for e in args.effects.split(",") if e.strip()] or None
    report = diagnose(rec, args.vehicle, workbook=args.workbook, channel=args.channel, effects=effects,
                      context=args.context, ambient_c=args.ambient_c, altitude_m=args.altitude_m)
    b, f = report.baseline, report.final
    print(f"vehicle: {report.vehicle}   channel: {report.channel}   sensor delay: {report.lag_s} s   "
          f"context: {report.context.get('kind', 'road')}")
    print(f"before: RMSE {b['rmse_kw']:.2f} kW, energy error {b['energy_error_pct']:+.1f} %")
    for w in report.mismatch:
        print(f"  mismatch {w.t_start_s:.0f}-{w.t_end_s:.0f} s: {w.excess_kwh:+.3f} kWh")
    if not report.findings:
        print("findings: none" + ("" if report.unexplained else " (matches the model within its noise)"))
    for i, fd in enumerate(report.findings, 1):
        params = {k: v for k, v in fd.parameters.items() if k != "grade"}
        print(f"{i}. {fd.effect} {json.dumps(params)}")
        if fd.interval:
            print("   95 % interval: " + ", ".join(f"{k} {lo:g} to {hi:g}" for k, (lo, hi) in fd.interval.items()))
        print(f"   {fd.explanation}")
        print(f"   -> RMSE {fd.rmse_kw:.2f} kW, energy error {fd.energy_error_pct:+.1f} %")
    for pf in report.possible:
        print(f"possible (too weak to count as found): {pf['effect']} {json.dumps(pf['parameters'])}")
    print(f"after: RMSE {f['rmse_kw']:.2f} kW, energy error {f['energy_error_pct']:+.1f} %")
    print(f"unexplained: {str(report.unexplained).lower()}")
    if args.json:
        report.to_json(args.json)
        print(f"wrote {args.json}")
    if args.html:
        report.to_html(args.html)
        print(f"wrote {args.html}")
    return 0
