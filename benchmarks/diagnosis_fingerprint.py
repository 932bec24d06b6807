"""Bit-exact fingerprint of the diagnosis, to check that a refactoring changes no result.

Diagnoses the 15 development trips of ``tests/data/diagnosis_corpus`` with the bundled
"2014 BMW i3 60Ah" (as :mod:`benchmarks.diagnosis_corpus` does), the synthetic concealed-effect
cases of ``tests/synthetic`` (each vehicle calibrated first on its reference drives, as
:func:`synthetic.evaluate.run` does) and one vehicle-level diagnosis of several corpus trips
together, and saves every report's JSON layout (findings, possible effects, candidates,
parameters, intervals, evidence, context) plus a SHA-256 of every per-second trace.

Usage::

    python benchmarks/diagnosis_fingerprint.py --write REF.json             # write a fingerprint
    python benchmarks/diagnosis_fingerprint.py --compare REF.json           # compare with one
    python benchmarks/diagnosis_fingerprint.py --compare REF.json --only corpus

Floats are kept as ``repr`` (JSON round-trips them exactly), so the comparison is exact: any
difference in any value is listed with its path; the exit status is 1 when something differs.
At most two worker processes (``--jobs``).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
for p in (ROOT, ROOT / "tests"):
    if str(p) not in sys.path:
        sys.path.insert(0, str(p))

CORPUS = ROOT / "tests" / "data" / "diagnosis_corpus"
VEHICLE = "2014 BMW i3 60Ah"
#: trips diagnosed together for the vehicle-level fit (a summer and a winter trip of each series)
VEHICLE_LEVEL_TRIPS = ("TripA01", "TripA22", "TripB05", "TripB21")


def _plain(obj):
    """JSON-ready copy: arrays by shape, dtype and SHA-256 of their bytes; numpy scalars as Python ones."""
    if isinstance(obj, dict):
        return {str(k): _plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_plain(v) for v in obj]
    if isinstance(obj, np.ndarray):
        a = np.ascontiguousarray(obj)
        return {"array": list(a.shape), "dtype": a.dtype.str, "sha256": hashlib.sha256(a.tobytes()).hexdigest()}
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, float) and not np.isfinite(obj):
        return repr(obj)
    if obj is None or isinstance(obj, (bool, int, float, str)):
        return obj
    return {"object": type(obj).__name__, "repr": repr(obj)}  # e.g. a thermal parameter set


def report_print(rep) -> dict:
    """Everything a trip-level report holds: its JSON layout, its traces and its final conditions."""
    return _plain({"report": rep.to_dict(),
                   "traces": {k: getattr(rep, k) for k in ("time_s", "measured_kw", "baseline_kw", "final_kw")},
                   "final_conditions": rep.final_conditions})


def corpus_case(name: str) -> tuple[str, dict]:
    import fastsim_panel as fp

    rec = fp.load_recording(CORPUS / name / "recording.csv")
    return f"corpus/{name}", report_print(fp.diagnose(rec, VEHICLE))


def vehicle_level() -> tuple[str, dict]:
    import fastsim_panel as fp

    recs = [fp.load_recording(CORPUS / n / "recording.csv") for n in VEHICLE_LEVEL_TRIPS]
    rep = fp.diagnose(recs, VEHICLE)
    d = rep.to_dict()
    out = {"vehicle_findings": d["vehicle_findings"], "possible": d["possible"], "vehicle_fit": d["vehicle_fit"],
           "corrected_vehicle": d["corrected_vehicle"],
           "recordings": [report_print(r) for r in rep.reports]}
    return "vehicle_level/" + "+".join(VEHICLE_LEVEL_TRIPS), _plain(out)


def synthetic_cases() -> list[tuple[str, dict]]:
    import tempfile

    from synthetic import cases as C
    from synthetic import evaluate as E

    from fastsim_panel.diagnosis import diagnose
    from fastsim_panel.recordings import load_recording

    folder = Path(tempfile.mkdtemp(prefix="diag_fp_"))
    vehicles: dict = {}
    out = []
    for case in C.evaluation_cases():
        if case.vehicle.name not in vehicles:
            vehicles[case.vehicle.name] = E.calibrated_vehicle(case.vehicle, folder)[0]
        rep = diagnose(load_recording(case.write_csv(folder)), vehicles[case.vehicle.name])
        out.append((f"synthetic/{case.name}", report_print(rep)))
    return out


def _job(what: str):
    if what == "synthetic":
        return synthetic_cases()
    if what == "vehicle_level":
        return [vehicle_level()]
    return [corpus_case(what)]


def fingerprint(only: str | None = None, jobs: int = 2) -> dict:
    """Every result keyed ``group/name``; ``only``: ``corpus``, ``synthetic`` or ``vehicle_level``."""
    names = sorted(p.name for p in CORPUS.iterdir() if (p / "truth.json").is_file())
    todo = (["synthetic"] if only in (None, "synthetic") else []) + \
           (["vehicle_level"] if only in (None, "vehicle_level") else []) + \
           (names if only in (None, "corpus") else [])
    out: dict = {}
    with ProcessPoolExecutor(max(1, min(int(jobs), 2))) as ex:
        for res in ex.map(_job, todo):
            out.update(dict(res))
    return dict(sorted(out.items()))


def differences(ref, new, path: str = "") -> list[str]:
    """Paths at which ``new`` differs from ``ref`` (exactly)."""
    if isinstance(ref, dict) and isinstance(new, dict):
        out = []
        for k in sorted(set(ref) | set(new)):
            if k not in new:
                out.append(f"{path}/{k}: missing")
            elif k not in ref:
                out.append(f"{path}/{k}: new")
            else:
                out += differences(ref[k], new[k], f"{path}/{k}")
        return out
    if isinstance(ref, list) and isinstance(new, list):
        if len(ref) != len(new):
            return [f"{path}: length {len(ref)} -> {len(new)}"]
        out = []
        for i, (a, b) in enumerate(zip(ref, new, strict=True)):
            out += differences(a, b, f"{path}[{i}]")
        return out
    if ref != new or type(ref) is not type(new):
        return [f"{path}: {ref!r} -> {new!r}"]
    return []


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description="Bit-exact fingerprint of the diagnosis.")
    g = ap.add_mutually_exclusive_group(required=True)
    g.add_argument("--write", type=Path, help="write the fingerprint to this JSON file")
    g.add_argument("--compare", type=Path, help="compare with this reference JSON file")
    ap.add_argument("--only", choices=("corpus", "synthetic", "vehicle_level"), default=None)
    ap.add_argument("--jobs", type=int, default=2, help="worker processes (at most 2)")
    a = ap.parse_args(argv)
    t0 = time.perf_counter()
    fp = fingerprint(a.only, a.jobs)
    print(f"{len(fp)} diagnoses in {time.perf_counter() - t0:.0f} s", file=sys.stderr)
    if a.write:
        a.write.write_text(json.dumps(fp, indent=1, sort_keys=True) + "\n")
        return 0
    ref = json.loads(a.compare.read_text())
    if a.only:
        ref = {k: v for k, v in ref.items() if k.startswith(a.only + "/")}
    diffs = differences(ref, json.loads(json.dumps(fp, sort_keys=True)))
    for d in diffs[:200]:
        print(d)
    print(f"{len(diffs)} difference(s)" if diffs else "identical", file=sys.stderr)
    return 1 if diffs else 0


if __name__ == "__main__":
    sys.exit(main())
