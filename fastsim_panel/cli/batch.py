"""Simulate many vehicles on many trip files into a resumable Parquet dataset.

Every selected vehicle is driven on every trip (cycle CSV file).  The runs are cut
into chunks; each finished chunk is written at once as one part file of the
dataset directory --out (read it whole with pandas.read_parquet(OUT)).  A chunk is
named by a hash of its inputs (vehicles, trip file contents, conditions, version),
so re-running the same command skips the finished chunks and resumes an
interrupted run; inputs that changed are recomputed (part files of the old
inputs are then refused unless --force deletes them).  A trip file that cannot
be read stops the run with an error naming it; the chunks finished before it
are kept, so fix or remove the file and run the command again.

Schedulers:
  local (default)    this process, numba-parallel over the runs of a chunk
  processes          a Dask LocalCluster of worker processes started for this run
  tcp://HOST:PORT    an existing Dask cluster (workers need fastsim_panel installed)

Example:
  fastsim-panel batch --cycles 'trips/*.csv' --out fleet.parquet --scheduler processes
"""

from __future__ import annotations

import argparse
import glob
import sys
from pathlib import Path

from fastsim_panel.cli._options import (
    add_common_arguments,
    bundled_workbook,
    conditions_from_args,
    load_vehicles,
    positive_int,
    scheduler_text,
    select_vehicles,
)
from fastsim_panel.errors import InputError, Problem


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.formatter_class = argparse.RawDescriptionHelpFormatter  # keep the examples' layout
    add_common_arguments(parser)
    parser.add_argument(
        "--cycles", metavar="DIR_OR_GLOB", required=True, action="append",
        help="trip files: a directory (all *.csv in it), a glob such as 'trips/**/*.csv', "
             "or a file; may be repeated",
    )
    parser.add_argument("--out", metavar="results.parquet", type=Path, required=True,
                        help="Parquet dataset directory (created; resumed if it exists)")
    parser.add_argument("--scheduler", metavar="local|processes|tcp://HOST:PORT",
                        type=scheduler_text, default="local", help="where to run (default local)")
    parser.add_argument("--workers", metavar="N", type=positive_int, default=None,
                        help="worker processes for --scheduler processes (default: CPU count)")
    parser.add_argument("--chunk-size", metavar="N", type=positive_int, default=1024,
                        help="runs per chunk, rounded to whole trips (default 1024); memory grows "
                             "with it, throughput levels off above a few hundred")
    parser.add_argument("--force", action="store_true",
                        help="delete part files in --out left by a run with other inputs")


def find_trip_files(specs: list[str]) -> list[str]:
    """Expand directories and globs to a sorted list of CSV files; all problems at once."""
    files: set[str] = set()
    problems = []
    for spec in specs:
        path = Path(spec)
        if path.is_dir():
            found = sorted(str(p) for p in path.glob("*.csv"))
        elif path.is_file():
            found = [str(path)]
        else:
            found = sorted(p for p in glob.glob(spec, recursive=True) if Path(p).is_file())
        if not found:
            problems.append(Problem("--cycles: no trip files (*.csv) found", file=spec))
        files.update(found)
    if problems:
        raise InputError(problems)
    return sorted(files)


def run(args: argparse.Namespace) -> int:
    from fastsim_panel.batch import run_dataset

    source = str(args.workbook) if args.workbook else str(bundled_workbook())
    if args.workbook is not None and args.out.resolve() == args.workbook.resolve():
        raise InputError(Problem("--out is the workbook; it is never overwritten", file=str(args.out)))
    trips = find_trip_files(args.cycles)
    vehicles = select_vehicles(load_vehicles(args.workbook), args.vehicles, source)
    report = run_dataset(
        vehicles, trips, args.out,
        scheduler=args.scheduler, chunk_runs=args.chunk_size, n_workers=args.workers,
        progress_bar=not args.quiet, force=args.force, **conditions_from_args(args),
    )
    for line in report.summary_lines():
        print(line, file=sys.stderr)
    return 0

