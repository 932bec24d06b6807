"""LeafSpy logs of a Nissan Leaf read as they come and diagnosed: per-drive baseline energy errors.

Reads every LeafSpy log of a folder the user names (``--logs``; the real logs carry no licence
and stay outside the repository), splits each file into its drives at key-off
(:func:`fastsim_panel.recordings.list_drives`), and for every drive of at least ``--min-s``
seconds prints the recorded battery energy, the model's and the baseline energy error of
``fastsim_panel.diagnose`` against the workbook vehicle (``--vehicle``).  By default only the
baseline is computed (no candidate effects, ~0.5 s a drive); ``--full`` runs the whole diagnosis
and prints its findings and final energy error.

Development data only: of the LeafSpy logs of github:euw15/NissanLeafSpy_DataCapture, the files
dated 2017 (``Log_*_17MMDD*``) are the project's development data; the script skips any other
file of the folder unless ``--any-date`` is given.  Every figure it prints is in-sample.

Usage (from the repository root)::

    python benchmarks/leafspy_logs.py --logs /work/data/leafspy_2017 [--vehicle "2016 Leaf 24 kWh"] [--full]
"""

from __future__ import annotations

import argparse
import re
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import fastsim_panel as fp  # noqa: E402
from fastsim_panel.errors import InputError  # noqa: E402
from fastsim_panel.recordings import list_drives, load_recording  # noqa: E402

DEV_NAME = re.compile(r"^Log_[^_]+_17\d{4}")


def _drives(path: Path, min_s: float, out: list[str]):
    try:
        found = list_drives(path, source_format="leafspy")
    except InputError as exc:
        out.append(f"{path.name}: not read: {exc}")
        return []
    return [d for d in found if d.duration_s >= min_s]


def _row(path: Path, d, rec, rep) -> str:
    b = rep.baseline
    e_rec = rec.energy_kwh("battery_power_kw")
    line = (f"{path.name:40s} {d.number:5d} {d.duration_s / 60:6.1f} {d.dist_km:6.1f} {e_rec:7.3f} "
            f"{b['energy_error_pct']:+8.1f} {b['rmse_kw']:6.2f}")
    return line


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--logs", type=Path, required=True, help="folder of LeafSpy CSV logs")
    ap.add_argument("--vehicle", default="2016 Leaf 24 kWh", help="workbook vehicle (default: %(default)s)")
    ap.add_argument("--min-s", type=float, default=300.0, help="shortest drive diagnosed [s] (default 300)")
    ap.add_argument("--full", action="store_true", help="the whole diagnosis, not only the baseline")
    ap.add_argument("--any-date", action="store_true", help="also files not dated 2017 (not development data)")
    args = ap.parse_args(argv)
    files = sorted(args.logs.glob("*.csv"))
    dev = [f for f in files if args.any_date or DEV_NAME.match(f.name)]
    print(f"{len(files)} files in {args.logs}, {len(dev)} read"
          + ("" if args.any_date else f" (dated 2017; {len(files) - len(dev)} other files skipped)"))
    print(f"vehicle: {args.vehicle}; drives of at least {args.min_s:g} s; figures in-sample (development data)")
    print(f"{'file':40s} {'drive':>5s} {'min':>6s} {'km':>6s} {'kWh':>7s} {'err %':>8s} {'RMSE':>6s}")
    skipped: list[str] = []
    errors: list[tuple[float, float]] = []  # (baseline energy error [%], recorded energy [kWh])
    t0 = time.perf_counter()
    for path in dev:
        for d in _drives(path, args.min_s, skipped):
            try:
                rec = load_recording(path, source_format="leafspy", drive=d.number)
                rep = fp.diagnose(rec, args.vehicle, effects=None if args.full else [])
            except InputError as exc:
                skipped.append(f"{path.name} drive {d.number}: not read or not diagnosed: {exc}")
                continue
            errors.append((rep.baseline["energy_error_pct"], rec.energy_kwh("battery_power_kw")))
            print(_row(path, d, rec, rep) + (f"  -> {rep.final['energy_error_pct']:+.1f} % "
                                             f"{[f.effect for f in rep.findings]}" if args.full else ""))
    for s in skipped:
        print(s)
    if errors:
        print(_summary("all drives", [e for e, _ in errors]) + f" ({time.perf_counter() - t0:.0f} s)")
        # a percentage of a recorded energy near 0 (downhill drives recover as much as they use) is noise
        print(_summary("drives recording >= 0.5 kWh", [e for e, kwh in errors if kwh >= 0.5]))
    return 0


def _summary(what: str, errs: list[float]) -> str:
    if len(errs) < 2:
        return f"{what}: {len(errs)} drive(s)"
    q = statistics.quantiles(errs, n=4)
    return (f"{what}: {len(errs)}, baseline energy error median {statistics.median(errs):+.1f} %, quartiles "
            f"{q[0]:+.1f} / {q[2]:+.1f} %, median |error| {statistics.median(map(abs, errs)):.1f} %")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
