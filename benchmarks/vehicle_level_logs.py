"""Several drives of one vehicle diagnosed together: the vehicle-level finding and what it leaves.

Reads every drive of a folder of logs (LeafSpy CSV, or the KIT OBD-II CSV files), diagnoses all
of them in one :func:`fastsim_panel.diagnose` call against a workbook vehicle (the vehicle-level
fit first, then each drive with the corrected vehicle) and prints the vehicle-level findings,
the pooled energy error before and after the correction, each drive's energy error after the
correction and the trip effects named.

Development data only: LeafSpy logs dated 2017 (``Log_*_17MMDD*``), KIT files dated 2017-07 and
2018-02; any other file of the folder is skipped and never read.  Every figure is in-sample.

Usage (from the repository root)::

    python benchmarks/vehicle_level_logs.py --logs /work/data/leafspy_2017 --vehicle "2016 Leaf 24 kWh"
    python benchmarks/vehicle_level_logs.py --logs /work/data/kit_dev --vehicle "2020 VW Golf 1.5TSI"
"""

from __future__ import annotations

import argparse
import collections
import json
import re
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import fastsim_panel as fp  # noqa: E402
from fastsim_panel.calibration import find_vehicle  # noqa: E402
from fastsim_panel.diagnosis.prepare import prepare_trip  # noqa: E402
from fastsim_panel.diagnosis.settings import DEFAULT_SETTINGS  # noqa: E402
from fastsim_panel.errors import InputError  # noqa: E402
from fastsim_panel.recordings import list_drives, load_recording  # noqa: E402

DEV_NAMES = (re.compile(r"^Log_[^_]+_17\d{4}"), re.compile(r"^(2017-07|2018-02)-\d\d_"))


def _drives(folder: Path, min_s: float):
    recs, skipped = [], []
    for path in sorted(folder.glob("*.csv")):
        if not any(p.match(path.name) for p in DEV_NAMES):
            continue
        fmt = "leafspy" if path.name.startswith("Log_") else None
        try:
            found = [d for d in list_drives(path, source_format=fmt) if d.duration_s >= min_s]
            for d in found:
                name = f"{path.stem}_{d.number}" if len(found) > 1 else path.stem
                recs.append(load_recording(path, source_format=fmt, drive=d.number, name=name))
        except InputError as exc:
            skipped.append(f"{path.name}: {exc}")
    return recs, skipped


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--logs", type=Path, required=True)
    ap.add_argument("--vehicle", required=True)
    ap.add_argument("--workbook", type=Path, default=None)
    ap.add_argument("--min-s", type=float, default=300.0)
    ap.add_argument("--json", type=Path, default=None)
    a = ap.parse_args(argv)
    recs, skipped = _drives(a.logs, a.min_s)
    vehicle = find_vehicle(a.vehicle, a.workbook)
    usable = []
    for r in recs:  # a drive the diagnosis refuses (units, too short) is left out, not the whole run
        try:
            prepare_trip(r, vehicle, DEFAULT_SETTINGS)
            usable.append(r)
        except InputError as exc:
            skipped.append(f"{r.name}: {exc}")
    recs = usable
    t0 = time.perf_counter()
    rep = fp.diagnose(recs, vehicle)
    d = rep.to_dict()
    fit = d.get("vehicle_fit") or {}
    print(f"{len(recs)} drives of {a.logs} against {a.vehicle} ({time.perf_counter() - t0:.0f} s; in-sample)")
    for s in skipped:
        print("skipped:", s)
    print("vehicle-level findings:", [(f["effect"], f["parameters"], f.get("interval")) for f in
                                      d.get("vehicle_findings") or []] or "none")
    print("possible:", [(p["effect"], p.get("parameters")) for p in d.get("possible") or []])
    print("fit:", {k: v for k, v in fit.items() if k != "per_recording"})
    named = collections.Counter()
    after = []
    for r in d.get("recordings") or []:
        got = [f["effect"] for f in r.get("findings") or []]
        named.update(got)
        after.append(r["baseline"]["energy_error_pct"])
        print(f"  {r['name']:40s} after vehicle {r['baseline']['energy_error_pct']:+7.1f} % -> "
              f"{r['final']['energy_error_pct']:+7.1f} % {got}")
    if len(after) >= 2:
        q = statistics.quantiles(after, n=4)
        print(f"per-drive energy error after the vehicle correction: median {statistics.median(after):+.1f} %, "
              f"quartiles {q[0]:+.1f} / {q[2]:+.1f} %")
    print("trip effects named:", dict(named), f"({sum(named.values())} in {len(after)} drives)")
    if a.json:
        a.json.write_text(json.dumps(d, default=str, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
