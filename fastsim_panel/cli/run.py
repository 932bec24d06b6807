"""Simulate workbook vehicles on drive cycles and write one summary row per run.

Every selected vehicle is driven on every selected cycle.  The result has the
columns vehicle_name, powertrain, cycle, mpgge, kwh_per_mi, dist_mi, fuel_kwh,
battery_kwh, soc_init, soc_final, trace_miss_mps (empty where not applicable).

Examples:
  fastsim-panel run --cycles udds,hwfet --out results.csv
  fastsim-panel run --workbook my.xlsx --vehicles "2012 Ford Fusion" --cycles trip.csv --out r.xlsx
  fastsim-panel run --vehicles all --cycles us06 --ambient-c -7 --thermal    (CSV to stdout)

An existing --out file is never overwritten unless --force is given, and the
output may never be one of the input files.  Files are written atomically (a
temporary file renamed into place), so an interrupted run leaves no half file.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from fastsim_panel._io import atomic_write_text
from fastsim_panel.cli._options import (  # noqa: F401  (close_names: public here before)
    _out_path,
    add_common_arguments,
    add_cycle_arguments,
    bundled_workbook,
    check_out_path,
    close_names,
    conditions_from_args,
    load_cycles,
    load_vehicles,
    select_vehicles,
    write_table,
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.formatter_class = argparse.RawDescriptionHelpFormatter  # keep the examples' layout
    add_common_arguments(parser)
    add_cycle_arguments(parser)
    parser.add_argument(
        "--out", metavar="results.csv|.xlsx", type=_out_path, default=None,
        help="output file (.csv or .xlsx); default: CSV on stdout",
    )
    parser.add_argument("--force", action="store_true", help="overwrite an existing --out file")


def run(args: argparse.Namespace) -> int:
    from fastsim_panel.batch import simulate_batch_results

    if args.out is not None:
        cycle_files = [Path(s.strip()) for s in args.cycles.split(",") if s.strip()]
        check_out_path(args.out, args.force, [args.workbook, *cycle_files])
    source = str(args.workbook) if args.workbook else str(bundled_workbook())
    vehicles = select_vehicles(load_vehicles(args.workbook), args.vehicles, source)
    cycles = load_cycles(args.cycles)
    conditions = conditions_from_args(args)
    results = simulate_batch_results(vehicles, cycles, progress_bar=not args.quiet, **conditions)
    if args.out is not None and args.out.suffix.lower() == ".xlsx":
        write_xlsx(results, args.out, overwrite=args.force, source=source)
    elif args.out is None:
        sys.stdout.write(summary_csv(results))
    else:
        atomic_write_text(args.out, summary_csv(results))
    if args.out is not None:
        print(f"wrote {len(results)} rows to {args.out}", file=sys.stderr)
    return 0


def summary_csv(results: list) -> str:
    """The summary rows of ``results`` as CSV text, as ``simulate_batch(...).to_csv(index=False)``.

    Written with the standard :mod:`csv` module so that a run needs no pandas import:
    floats in their shortest round-trip form (``repr``, as pandas writes float64), NaN as
    an empty field, minimal quoting and ``\n`` line ends.
    """
    import csv
    import io
    import math

    from fastsim_panel.batch import SUMMARY_COLUMNS, _summary_row

    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(SUMMARY_COLUMNS)
    for r in results:
        row = _summary_row(r.vehicle, r.cycle, r.summary)
        writer.writerow(["" if isinstance(v, float) and math.isnan(v) else v
                         for v in (row[c] for c in SUMMARY_COLUMNS)])
    return buf.getvalue()


def write_xlsx(results: list, out: Path, *, overwrite: bool, source: str) -> None:
    """Results workbook through :func:`fastsim_panel.excel_export.write_results` (summary only).

    Its ``Summary`` sheet starts with the same columns as the CSV (then a units row and
    a few more columns); ``Vehicles used`` and ``About`` record the inputs.  Falls back
    to a plain one-sheet workbook if the export module is not available.
    """
    try:
        from fastsim_panel.excel_export import write_results
    except ImportError:  # pragma: no cover - the export module ships with the package
        from fastsim_panel.batch import SUMMARY_COLUMNS, _rows_frame, _summary_row

        frame = _rows_frame([_summary_row(r.vehicle, r.cycle, r.summary) for r in results], SUMMARY_COLUMNS)
        write_table(frame, out)
        return
    write_results(out, results, traces=False, overwrite=overwrite,
                  metadata={"command": "fastsim-panel run", "vehicle workbook": source})
