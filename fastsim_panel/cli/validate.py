"""Compare modelled label values with the EPA sticker values in the workbook.

One row per vehicle: the modelled adjusted combined fuel economy (mpgge; kWh/mi from
the wall for BEVs; the charge-sustaining mpgge for PHEVs, whose sticker mpg is gasoline-only) and 0-60 mph time next to the published values of the workbook's
validation columns (val_comb_mpgge, val_comb_kwh_per_mi, val_0_60_s), with the
error in percent, 100 * (model / published - 1).  Prints the share of vehicles
within 5 % and 10 % (the FASTSim Validation Report's bands).

Examples:
  fastsim-panel validate --out validation.csv
  fastsim-panel validate --workbook my.xlsx --adjustment 2017

By default the EPA coefficients are chosen by model year ('auto': 2008 before 2017),
as the stickers were.  Vehicles without a published value get empty cells.
"""

from __future__ import annotations

import argparse
import sys

from fastsim_panel.cli._options import (
    add_adjustment_argument,
    add_output_arguments,
    add_vehicle_arguments,
    check_out_path,
    load_vehicles,
    select_vehicles,
    write_table,
)

#: names kept importable from here; the comparison itself lives in label.py (the dashboard's
#: Validation page uses it too), imported on first use so that ``--help`` does not load numpy
_FROM_LABEL = {"VALIDATION_COLUMNS": "VALIDATION_COLUMNS", "validation_row": "validation_row",
               "shares": "within_shares"}


def __getattr__(name: str):
    if name in _FROM_LABEL:
        from fastsim_panel import label

        return getattr(label, _FROM_LABEL[name])
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.formatter_class = argparse.RawDescriptionHelpFormatter
    add_vehicle_arguments(parser)
    add_adjustment_argument(parser)
    add_output_arguments(parser, "validation.csv|.xlsx")


def run(args: argparse.Namespace) -> int:
    import pandas as pd

    from fastsim_panel.cli.label import label_results
    from fastsim_panel.label import VALIDATION_COLUMNS, validation_row
    from fastsim_panel.label import within_shares as shares

    if args.out is not None:
        check_out_path(args.out, args.force, [args.workbook])
    source = str(args.workbook) if args.workbook else "bundled workbook"
    vehicles = select_vehicles(load_vehicles(args.workbook), args.vehicles, source)
    done, failed = label_results(vehicles, args.adjustment, accel=True, progress=not args.quiet)
    rows = [validation_row(veh, res) for veh, res in done]
    frame = pd.DataFrame(rows, columns=list(VALIDATION_COLUMNS))
    if args.out is None:
        frame.to_csv(sys.stdout, index=False)
        report = sys.stderr
    else:
        write_table(frame, args.out)
        print(f"wrote {len(frame)} vehicles to {args.out}", file=sys.stderr)
        report = sys.stdout
    for what, col in (("fuel economy", "fe_err_pct"), ("0-60 mph", "accel_err_pct")):
        n, s5, s10 = shares(frame[col].tolist())
        if n:
            print(f"{what}: {n} vehicles with an EPA value; within 5 %: {100 * s5:.0f} %, "
                  f"within 10 %: {100 * s10:.0f} %", file=report)
        else:
            print(f"{what}: no vehicle has an EPA value", file=report)
    for p in failed:
        print(f"error: {p}", file=sys.stderr)
    return 1 if failed else 0
