"""Compile the simulation engine now, so that the first run, view or diagnosis need not.

The engine's numba kernels are compiled on first use and kept in numba's cache folder
(NUMBA_CACHE_DIR, else __pycache__ beside the package).  On a fresh install that first
use takes tens of seconds; run this once after installing (e.g. in a container build,
with the same NUMBA_CACHE_DIR as the later runs).  With a warm cache it takes about a
second.  `fastsim-panel serve` does the same in the background when it starts.

Example:
  fastsim-panel warm-up
"""

from __future__ import annotations

import argparse


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.formatter_class = argparse.RawDescriptionHelpFormatter
    parser.add_argument("-q", "--quiet", action="store_true", help="print nothing but errors")


def run(args: argparse.Namespace) -> int:
    from fastsim_panel.dashboard.warmup import warm_up

    def report(step: int, n_steps: int, text: str) -> None:
        if not args.quiet:
            print(f"[{step}/{n_steps}] {text}", flush=True)

    seconds = warm_up(report)
    if not args.quiet:
        print(f"engine ready ({seconds:.1f} s)")
    return 0
