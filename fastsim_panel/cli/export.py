"""Simulate vehicles on cycles and write an Excel results workbook with native charts.

The workbook has a Summary sheet (one row per vehicle x cycle, with units), one
trace sheet per run (per-second channels, speed and power line charts), the
vehicle inputs used (readable again as a vehicle workbook), an About sheet
(tool version, date, cycles, conditions) and, with --label, a Label sheet of EPA
label values beside the published ones with a model-vs-label scatter chart.

Examples:
  fastsim-panel export --vehicles "2012 Ford Fusion" --cycles udds,hwfet --out fusion.xlsx
  fastsim-panel export --workbook my.xlsx --template my.xlsx --label --out my_results.xlsx
  fastsim-panel export --vehicles all --no-traces --out fleet.xlsx

With --template the result sheets are added to a copy of that workbook; its own
sheets are kept as they were.  An existing --out is never overwritten unless
--force is given, and never when it is one of the inputs.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from fastsim_panel.cli._options import (
    add_common_arguments,
    add_cycle_arguments,
    check_out_path,
    conditions_from_args,
    load_cycles,
    load_vehicles,
    select_vehicles,
)


def _xlsx_path(text: str) -> Path:
    path = Path(text)
    if path.suffix.lower() != ".xlsx":
        raise argparse.ArgumentTypeError(f"must end in .xlsx, got {text!r}")
    return path


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.formatter_class = argparse.RawDescriptionHelpFormatter
    add_common_arguments(parser)
    add_cycle_arguments(parser)
    parser.add_argument("--out", metavar="results.xlsx", type=_xlsx_path, required=True,
                        help="new results workbook (.xlsx)")
    parser.add_argument("--template", metavar="W.xlsx", type=Path, default=None,
                        help="add the result sheets to a copy of this workbook (kept unchanged)")
    parser.add_argument("--label", action="store_true",
                        help="also compute EPA label fuel economy and 0-60 mph time per vehicle (Label sheet)")
    parser.add_argument("--no-traces", dest="traces", action="store_false",
                        help="summary only: no per-second trace sheets (much smaller files for fleets)")
    parser.add_argument("--force", action="store_true", help="overwrite an existing --out file")


def run(args: argparse.Namespace) -> int:
    from fastsim_panel import __version__
    from fastsim_panel.engine import simulate_many
    from fastsim_panel.excel_export import write_results

    cycle_files = [Path(s.strip()) for s in args.cycles.split(",") if s.strip()]
    check_out_path(args.out, args.force, [args.workbook, args.template, *cycle_files])
    source = str(args.workbook) if args.workbook else "bundled workbook"
    vehicles = select_vehicles(load_vehicles(args.workbook), args.vehicles, source)
    cycles = load_cycles(args.cycles)
    if args.template is not None:
        from fastsim_panel.workbook import open_xlsx as _open_xlsx

        _open_xlsx(args.template)  # fail before simulating if the template is unreadable
    conditions = conditions_from_args(args)
    results = simulate_many(vehicles, cycles, conditions=conditions or None, traces=args.traces)
    label_rows = None
    if args.label:
        from fastsim_panel.label import label_fe

        label_rows = [label_fe(v).as_dict() for v in vehicles]
    metadata = {
        "command": "fastsim-panel " + " ".join(sys.argv[1:]) if sys.argv and sys.argv[0] else "fastsim-panel export",
        "vehicle workbook": source,
        "tool version": __version__,
    }
    write_results(args.out, results, label_rows=label_rows, vehicles=vehicles, metadata=metadata,
                  template=args.template, traces=args.traces, overwrite=args.force)
    if not args.quiet:
        print(f"wrote {len(results)} runs ({len(vehicles)} vehicles x {len(cycles)} cycles) to {args.out}",
              file=sys.stderr)
    return 0
