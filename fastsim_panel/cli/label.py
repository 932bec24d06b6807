"""EPA label fuel economy (UDDS + HWFET, 2-cycle adjusted) and 0-60 mph for workbook vehicles.

One row per vehicle with the columns vehicle_name, powertrain, lab_udds_mpgge,
lab_hwy_mpgge, lab_comb_mpgge, adj_udds_mpgge, adj_hwy_mpgge, adj_comb_mpgge,
lab_udds_kwh_per_mi, lab_hwy_kwh_per_mi, lab_comb_kwh_per_mi, adj_udds_kwh_per_mi,
adj_hwy_kwh_per_mi, adj_comb_kwh_per_mi, range_mi, accel_0_60_s (empty where a value
does not apply, e.g. mpgge of a BEV, or 60 mph never reached).  Adjusted kWh/mi are
from the wall (battery / charger efficiency); range_mi is the BEV range or the PHEV
total range (FASTSim netRangeMiles).

Examples:
  fastsim-panel label --out label.csv
  fastsim-panel label --vehicles "2016 Leaf 24 kWh,2017 CHEVROLET Bolt" --adjustment 2008 --out l.xlsx

An existing --out file is never overwritten unless --force is given; files are
written atomically.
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
from fastsim_panel.errors import InputError, Problem


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.formatter_class = argparse.RawDescriptionHelpFormatter
    add_vehicle_arguments(parser)
    add_adjustment_argument(parser)
    parser.add_argument("--no-accel", action="store_true", help="skip the acceleration test (accel_0_60_s empty)")
    add_output_arguments(parser, "label.csv|.xlsx")


#: vehicles per engine call (one progress-bar step); bounds the memory of the kept traces
CHUNK = 10


def label_results(vehicles, adjustment: str, accel: bool = True, progress: bool = True):
    """Label vehicles in parallel chunks; returns ([(vehicle, LabelResult)], problems).

    A chunk with a vehicle that cannot be simulated is redone one vehicle at a
    time, so only that vehicle is missing and its problem is reported.
    """
    from tqdm import tqdm

    from fastsim_panel.label import label_fe, label_many

    done, problems = [], []
    with tqdm(total=len(vehicles), desc="label", unit="veh", disable=not progress, file=sys.stderr) as bar:
        for start in range(0, len(vehicles), CHUNK):
            chunk = vehicles[start:start + CHUNK]
            try:
                done.extend(zip(chunk, label_many(chunk, adjustment, accel=accel), strict=True))
            except InputError:
                for veh in chunk:
                    try:
                        done.append((veh, label_fe(veh, adjustment, accel=accel)))
                    except InputError as exc:
                        problems.extend(Problem(f"{veh.name}: {p.message}", file=p.file, sheet=p.sheet, cell=p.cell,
                                                column=p.column, row=p.row) for p in exc.problems)
            bar.update(len(chunk))
    return done, problems


def label_rows(vehicles, adjustment: str, accel: bool = True, progress: bool = True):
    """Label every vehicle; returns (rows as dicts in LABEL_COLUMNS order, problems)."""
    from fastsim_panel.label import LABEL_COLUMNS

    done, problems = label_results(vehicles, adjustment, accel, progress)
    rows = []
    for _, res in done:
        d = res.as_dict()
        rows.append({k: d[k] for k in LABEL_COLUMNS})
    return rows, problems


def run(args: argparse.Namespace) -> int:
    import pandas as pd

    from fastsim_panel.label import LABEL_COLUMNS

    if args.out is not None:
        check_out_path(args.out, args.force, [args.workbook])
    source = str(args.workbook) if args.workbook else "bundled workbook"
    vehicles = select_vehicles(load_vehicles(args.workbook), args.vehicles, source)
    rows, problems = label_rows(vehicles, args.adjustment, accel=not args.no_accel, progress=not args.quiet)
    frame = pd.DataFrame(rows, columns=list(LABEL_COLUMNS))
    if args.out is None:
        frame.to_csv(sys.stdout, index=False)
    else:
        write_table(frame, args.out)
        print(f"wrote {len(frame)} vehicles to {args.out}", file=sys.stderr)
    for p in problems:
        print(f"error: {p}", file=sys.stderr)
    return 1 if problems else 0
