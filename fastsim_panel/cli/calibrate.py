"""Calibrate vehicle parameters to recordings (Validation Report eq. 33 objective).

Fits the chosen parameters of a workbook vehicle to tuning recordings, scores
held-out recordings separately, and writes the calibrated vehicle as a new row:
a new workbook (all vehicles of the input workbook plus the calibrated one) and/or
a FASTSim vehicle-database CSV row.

Examples:
  fastsim-panel calibrate --vehicle "2016 TOYOTA Camry 4cyl 2WD" --tune "61811012 Test Data.txt" \\
      --holdout "61811013 Test Data.txt" --params fc_eff_scale,idle_fc_power_kw --name "My Camry" \\
      --out calibrated.xlsx
Parameters: fc_eff_scale, idle_fc_power_kw, aux_power_kw, drag_coef, wheel_rr_coef,
mass_override_kg, trans_eff, mc_eff_scale, ess_round_trip_eff, max_regen.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from fastsim_panel.errors import InputError, Problem


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--vehicle", required=True, help="starting vehicle name as in the workbook")
    parser.add_argument("--workbook", type=Path, default=None, help="vehicle workbook (default: bundled)")
    parser.add_argument("--tune", type=Path, nargs="+", required=True, help="tuning recordings")
    parser.add_argument("--holdout", type=Path, nargs="*", default=[], help="validation recordings")
    parser.add_argument("--params", default="fc_eff_scale,idle_fc_power_kw", help="parameters to fit, comma-separated")
    parser.add_argument("--objective", choices=("mae", "rmse"), default="mae",
                        help="mae = eq. 33 time-averaged absolute error (default), or rmse")
    parser.add_argument("--method", choices=("powell", "nsga2"), default="powell",
                        help="powell (scipy, pooled objective) or nsga2 (pymoo, one objective per recording)")
    parser.add_argument("--name", default=None, help="name of the calibrated vehicle")
    parser.add_argument("--out", type=Path, default=None, help="new workbook (.xlsx) or vehicle CSV (.csv)")
    parser.add_argument("--json", type=Path, default=None, help="write the calibration summary as JSON")
    parser.add_argument("--force", action="store_true", help="replace an existing output file")


def run(args: argparse.Namespace) -> int:
    from fastsim_panel._io import atomic_write_text
    from fastsim_panel.calibration import (
        calibrate,
        find_vehicle,
        write_calibrated_workbook,
        write_vehicle_csv,
    )

    problems = []
    for out, sfx in ((args.out, (".xlsx", ".csv")), (args.json, (".json",))):
        if out is None:
            continue
        if out.suffix.lower() not in sfx:
            problems.append(Problem(f"must end in {' or '.join(sfx)}", file=str(out)))
        if out.exists() and not args.force:
            problems.append(Problem("exists; refusing to overwrite (use --force or a new name)", file=str(out)))
        if args.workbook is not None and out.resolve() == Path(args.workbook).resolve():
            problems.append(Problem("is the input workbook; choose a different output", file=str(out)))
    if problems:
        raise InputError(problems)
    vehicle = find_vehicle(args.vehicle, args.workbook)
    params = [p.strip() for p in args.params.split(",") if p.strip()]
    res = calibrate(vehicle, args.tune, params, holdout=args.holdout, objective=args.objective, name=args.name,
                    method=args.method)
    for k, v in res.parameters.items():
        print(f"{k}: {res.start[k]:.4g} -> {v:.4g}")
    for label, rows in (("tune", res.tune), ("holdout", res.holdout)):
        for r in rows:
            b, a = r["before"], r["after"]
            print(f"{label} {r['name']}: MAE {b['mae_kw']:.2f} -> {a['mae_kw']:.2f} kW, "
                  f"energy error {b['energy_error_pct']:+.1f} -> {a['energy_error_pct']:+.1f} %")
    if args.out is not None:
        if args.out.exists() and args.force:
            args.out.unlink()
        if args.out.suffix.lower() == ".csv":
            write_vehicle_csv([res.vehicle], args.out)
        else:
            write_calibrated_workbook(res.vehicle, args.out, args.workbook)
        print(f"wrote {args.out}")
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        atomic_write_text(args.json, json.dumps(res.to_dict(), indent=2))
        print(f"wrote {args.json}")
    return 0
