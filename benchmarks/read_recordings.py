"""Read time of recording files: ``load_recording`` (read, parse, 1 s grid) per file, best of N.

By default the BMW i3 trips (TUM dataset, 10 Hz, ``;``-separated): the three of ``tests/data``
and, when present, the 15 development trips of the shared data folder; plus any files named on
the command line.  Each file is read ``--repeat`` times in this process after one untimed read
(imports, the channel table); the best and median wall time are printed with rows x columns
and the 1-minute load average (the machine may be shared: read the best).

Usage (from the repository root)::

    python benchmarks/read_recordings.py [--repeat 7] [FILE ...]
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from fastsim_panel.recordings import load_recording  # noqa: E402

#: the shared data folder sits beside the checkout (or beside the folder of worktrees)
SHARED_I3 = next((p / "shared" / "data" / "recordings" / "bmw_i3" for p in (ROOT.parent, ROOT.parent.parent)
                  if (p / "shared" / "data" / "recordings" / "bmw_i3").is_dir()), Path("/nonexistent"))
DEFAULT = sorted((ROOT / "tests" / "data" / "recordings" / "bmw_i3").glob("Trip*.csv"))


def _shape(path: Path) -> tuple[int, int]:
    with open(path, "rb") as fh:
        head = fh.readline()
        rows = 1 + sum(1 for _ in fh)
    sep = max((b",", b";", b"\t"), key=head.count)
    return rows - 1, head.count(sep) + 1


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("files", nargs="*", type=Path)
    ap.add_argument("--repeat", type=int, default=7)
    args = ap.parse_args(argv)
    files = list(args.files) or DEFAULT + (sorted(SHARED_I3.glob("Trip*.csv")) if SHARED_I3.is_dir() else [])
    load_recording(files[0])  # imports and the channel table, untimed
    print(f"load average (1 min) {os.getloadavg()[0]:.2f}; best / median of {args.repeat} reads")
    print(f"{'file':58s} {'rows':>7s} {'cols':>4s} {'best s':>7s} {'median s':>8s}  format")
    for path in files:
        times = []
        for _ in range(args.repeat):
            t0 = time.perf_counter()
            rec = load_recording(path)
            times.append(time.perf_counter() - t0)
        rows, cols = _shape(path)
        name = "/".join(path.parts[-3:])
        print(f"{name[-58:]:58s} {rows:7d} {cols:4d} {min(times):7.3f} {statistics.median(times):8.3f}  "
              f"{rec.source_format}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
