"""Make a vehicle from its spec sheet: copy a similar vehicle's row and set the published figures.

The new vehicle is a copy of the --like vehicle with the columns given by --set changed
(the workbook's own column names and units, as in the column reference of
docs/guide/workbook.rst); every value is checked by the workbook reader's rules.  The
result is a NEW workbook: every row of the source unchanged plus the new row.  The copied
car's validation figures (val_*: its EPA label, 0-60 time) are cleared unless set.

Examples:
  fastsim-panel new-vehicle --like "2016 TOYOTA Corolla 4cyl 2WD" --name "My hatchback" \\
      --set veh_override_kg=1450 drag_coef=0.30 frontal_area_m2=2.2 fc_max_kw=100 --out mine.xlsx
  fastsim-panel new-vehicle --workbook fleet.xlsx --like "2014 BMW i3 60Ah" --name "i3 94Ah" \\
      --set ess_max_kwh=33 veh_override_kg=1440 --out fleet_i3.xlsx
  fastsim-panel run --workbook mine.xlsx --vehicles "My hatchback" --cycles udds,hwfet

The source workbook is never modified: --out must be a new file (an existing one is
replaced only with --force, the source never); it is written atomically.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.formatter_class = argparse.RawDescriptionHelpFormatter  # keep the examples' layout
    parser.add_argument("--like", required=True, metavar="NAME",
                        help="the similar vehicle to copy (name as in the workbook)")
    parser.add_argument("--name", required=True, metavar="NEW", help="the new vehicle's name")
    parser.add_argument("--set", nargs="+", action="extend", default=[], metavar="COLUMN=VALUE", dest="settings",
                        help="workbook column values in workbook units, e.g. veh_override_kg=1800 "
                             "drag_coef=0.29 (COLUMN= empties the cell)")
    parser.add_argument("--out", required=True, metavar="NEW.xlsx", type=Path, help="the new workbook")
    parser.add_argument("--workbook", metavar="W.xlsx", type=Path, default=None,
                        help="workbook to start from (default: the bundled FASTSim vehicle workbook)")
    parser.add_argument("--force", action="store_true", help="replace an existing --out (never the source)")


def run(args: argparse.Namespace) -> int:
    from fastsim_panel.errors import InputError, Problem
    from fastsim_panel.workbook.new_vehicle import parse_settings, write_new_vehicle_workbook

    if args.workbook is not None and not args.workbook.is_file():
        raise InputError(Problem("workbook not found", file=str(args.workbook)))
    settings = parse_settings(args.settings)
    result, out = write_new_vehicle_workbook(args.workbook, args.like, args.name, settings, args.out,
                                             overwrite=args.force)
    for line in result.summary_lines():
        print(line)
    if len(result.changes) > len(result.set_columns):
        print("  (give the new car's published figures with --set val_comb_mpgge=... val0_to60_mph=...)")
    print(f"wrote {out}: the source's vehicles unchanged plus '{result.vehicle.name}'")
    if not settings:
        print("note: nothing was set (--set COLUMN=VALUE ...): the new vehicle is a renamed copy", file=sys.stderr)
    return 0
