"""Diagnose many recordings of one vehicle, each on its own, in parallel.

Runs the diagnosis of ``fastsim-panel diagnose`` on every recording (independently)
and writes OUT_DIR/<name>.json per recording (the full report) and OUT_DIR/summary.csv
(one row per recording: baseline and final energy error [%], effects found, possible,
unexplained, seconds; an error row naming the file for a recording that cannot be read
or diagnosed, which never stops the others).  <name> is the file stem, with parent
folder names prepended ("TripA01__recording") when stems repeat.  A recording whose JSON
exists in OUT_DIR is not diagnosed again, so an interrupted run resumes; a finished run's
summary.csv is refused unless --force.

Schedulers:
  local (default)    a pool of worker processes on this machine (--workers, default CPU count)
  processes          a Dask LocalCluster of worker processes started for this run
  tcp://HOST:PORT    an existing Dask cluster (workers need fastsim_panel installed)

Example:
  fastsim-panel diagnose-many trips/ --vehicle "2014 BMW i3 60Ah" --out-dir diagnoses
"""

from __future__ import annotations

import argparse
import glob
import sys
from pathlib import Path

from fastsim_panel.cli._options import positive_int, scheduler_text
from fastsim_panel.errors import InputError, Problem

#: file endings read from a folder argument (formats of fastsim_panel.recordings)
RECORDING_SUFFIXES = (".csv", ".txt", ".xlsx")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.formatter_class = argparse.RawDescriptionHelpFormatter  # keep the examples' layout
    parser.add_argument("recordings", nargs="+", metavar="REC",
                        help="recording files, folders (every *.csv, *.txt, *.xlsx in them) "
                             "or globs such as 'trips/**/*.csv'")
    parser.add_argument("--vehicle", required=True, metavar="NAME",
                        help="vehicle name in the workbook (or a bundled calibrated vehicle)")
    parser.add_argument("--workbook", metavar="W.xlsx", type=Path, default=None,
                        help="vehicle workbook (default: the bundled FASTSim vehicle workbook)")
    parser.add_argument("--out-dir", metavar="DIR", type=Path, required=True,
                        help="folder for <name>.json per recording and summary.csv (created)")
    parser.add_argument("--scheduler", metavar="local|processes|tcp://HOST:PORT",
                        type=scheduler_text, default="local", help="where to run (default local)")
    parser.add_argument("--workers", metavar="N", type=positive_int, default=None,
                        help="worker processes for local and processes (default: CPU count)")
    parser.add_argument("--force", action="store_true", help="replace an existing summary.csv")
    parser.add_argument("-q", "--quiet", action="store_true", help="no progress bar on stderr")


def find_recordings(specs: list[str]) -> list[str]:
    """Expand folders and globs to recording files (given order, each once); all problems at once."""
    files: dict[str, None] = {}
    problems = []
    for spec in specs:
        path = Path(spec)
        if path.is_dir():
            found = sorted(str(p) for p in path.iterdir()
                           if p.is_file() and p.suffix.lower() in RECORDING_SUFFIXES)
        elif path.is_file():
            found = [str(path)]
        else:
            found = sorted(p for p in glob.glob(spec, recursive=True) if Path(p).is_file())
        if not found:
            problems.append(Problem("no recording files found", file=spec))
        files.update(dict.fromkeys(found))
    if problems:
        raise InputError(problems)
    return list(files)


def run(args: argparse.Namespace) -> int:
    from fastsim_panel.diagnosis.many import SUMMARY_NAME, diagnose_each

    out: Path = args.out_dir
    if out.exists() and not out.is_dir():
        raise InputError(Problem("--out-dir is a file, not a folder", file=str(out)))
    if not out.parent.exists():
        raise InputError(Problem("the folder of --out-dir does not exist", file=str(out.parent)))
    summary = out / SUMMARY_NAME
    if summary.exists() and not args.force:
        raise InputError(Problem("exists; refusing to overwrite (use --force or a new --out-dir)",
                                 file=str(summary)))
    recordings = find_recordings(args.recordings)
    if args.workbook is not None and not args.workbook.is_file():
        raise InputError(Problem("workbook not found", file=str(args.workbook)))
    frame = diagnose_each(recordings, args.vehicle, workbook=args.workbook, scheduler=args.scheduler,
                          n_workers=args.workers, out_dir=out, progress=not args.quiet)
    status = frame["status"].value_counts()
    n_err = int(status.get("error", 0))
    print(f"{len(frame)} recordings: {int(status.get('ok', 0))} diagnosed, "
          f"{int(status.get('resumed', 0))} already done, {n_err} errors; wrote {summary}", file=sys.stderr)
    for _, row in frame[frame["status"] == "error"].iterrows():
        print(f"error: {row['error']}", file=sys.stderr)
    return 0
