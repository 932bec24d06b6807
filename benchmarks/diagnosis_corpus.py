"""Score the mismatch diagnosis on the BMW i3 diagnosis corpus (tests/data/diagnosis_corpus).

    python benchmarks/diagnosis_corpus.py [--cases DIR] [--jobs 2] [--out benchmarks/diagnosis_corpus]

Every case (``<trip>/recording.csv`` + ``truth.json``) is diagnosed with
``fastsim_panel.diagnose(recording, "2014 BMW i3 60Ah")`` (the bundled calibrated row) and
scored by :mod:`fastsim_panel.evaluation`: recall per effect, false findings per 100 trips,
clean trips, median energy-error gain and the confusion table of must-name vs named effects.
Prints the figures and a per-case table; writes ``<out>.json`` (figures, per-case findings,
every candidate's held-out gain, baseline residual by speed band) and ``<out>.md``.

The corpus holds the dataset's development trips, so these are in-sample development figures.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))
if str(ROOT / "benchmarks") not in sys.path:  # accelerometer_grade, in worker processes too
    sys.path.insert(0, str(ROOT / "benchmarks"))

from accelerometer_grade import profile_r_1km, read_accelerometer  # noqa: E402
from fastsim_panel.evaluation import (  # noqa: E402
    NONE_LABEL,
    CaseTruth,
    score_case,
    score_corpus,
)

DEFAULT_CASES = ROOT / "tests" / "data" / "diagnosis_corpus"
DEFAULT_VEHICLE = "2014 BMW i3 60Ah"
DEFAULT_OUT = ROOT / "benchmarks" / "diagnosis_corpus"

#: speed bands of the residual summary [m/s]: standstill, below 50 km/h, above 80 km/h
_BANDS = (("standstill", 0.0, 0.1), ("urban", 0.1, 13.9), ("highway", 22.2, math.inf))


def list_cases(cases_dir: Path) -> list[Path]:
    """Case folders (those holding a truth.json), sorted by name."""
    return sorted(p for p in Path(cases_dir).iterdir() if (p / "truth.json").is_file())


def _bands(speed_mps: np.ndarray, residual_kw: np.ndarray) -> dict:
    out = {}
    for label, lo, hi in _BANDS:
        m = (speed_mps >= lo) & (speed_mps < hi)
        out[label] = {"seconds": int(m.sum()),
                      "mean_residual_kw": round(float(residual_kw[m].mean()), 3) if m.any() else None}
    return out


def diagnose_case(case_dir: str, vehicle: str | None = None) -> dict:
    """Diagnose one case; a plain dict of what the scorer and the analysis need.

    The report's findings (the per-second grade series left out), its candidates, the
    baseline / final metrics and the baseline residual [kW] by speed band; ``error`` set
    instead when the diagnosis fails.
    """
    import fastsim_panel as fp

    case = Path(case_dir)
    truth = json.loads((case / "truth.json").read_text())
    veh = vehicle or truth.get("vehicle") or DEFAULT_VEHICLE
    t0 = time.perf_counter()
    try:
        rec = fp.load_recording(case / "recording.csv")
        rep = fp.diagnose(rec, veh)
    except Exception as exc:  # a failing case is scored as naming nothing, and reported
        return {"name": case.name, "truth": truth, "error": f"{type(exc).__name__}: {exc}"[:300],
                "seconds": round(time.perf_counter() - t0, 1)}
    d = rep.to_dict()
    accel = case / "accelerometer.csv"
    for f in d["findings"]:
        if f["effect"] == "road_grade" and "grade" in f["parameters"] and accel.is_file():
            # the named profile against the road (the accelerometer is not a diagnosis input)
            f["accelerometer_1km"] = profile_r_1km(np.asarray(f["parameters"]["grade"], float),
                                                   np.asarray(rec.speed_mps, float), read_accelerometer(accel)[1])
        f["parameters"] = {k: v for k, v in f["parameters"].items() if k != "grade"}
    speed = np.asarray(rec.speed_mps, float)
    n = min(len(speed), len(rep.measured_kw))
    resid = np.asarray(rep.measured_kw, float)[:n] - np.asarray(rep.baseline_kw, float)[:n]
    return {"name": case.name, "truth": truth, "vehicle": veh,
            "findings": d["findings"], "baseline": d["baseline"], "final": d["final"],
            "unexplained": d["unexplained"], "lag_s": d["lag_s"], "sensor_tau_s": d["sensor_tau_s"],
            "noise_kw": d["noise_kw"], "candidates": d["candidates"],
            "baseline_residual_by_speed": _bands(speed[:n], resid),
            "seconds": round(time.perf_counter() - t0, 1)}


def run_cases(cases: list[Path], jobs: int = 1, vehicle: str | None = None, progress=print) -> list[dict]:
    """Diagnose every case (``jobs`` worker processes), in case order."""
    out: dict[str, dict] = {}
    t0 = time.perf_counter()
    if jobs <= 1:
        for i, c in enumerate(cases, 1):
            out[c.name] = r = diagnose_case(str(c), vehicle)
            progress(_progress_line(i, len(cases), r, t0))
    else:
        with ProcessPoolExecutor(jobs) as ex:
            futs = [ex.submit(diagnose_case, str(c), vehicle) for c in cases]
            for i, f in enumerate(as_completed(futs), 1):
                r = f.result()
                out[r["name"]] = r
                progress(_progress_line(i, len(cases), r, t0))
    return [out[c.name] for c in cases]


def _progress_line(i: int, n: int, r: dict, t0: float) -> str:
    what = r.get("error") or ", ".join(f["effect"] for f in r["findings"]) or "nothing"
    return f"[{i:>2}/{n}] {r['name']}: {what} ({r['seconds']:.0f} s; {time.perf_counter() - t0:.0f} s elapsed)"


def score_results(results: list[dict]):
    """:class:`fastsim_panel.evaluation.CorpusScore` of diagnosed cases."""
    scores = []
    for r in results:
        truth = CaseTruth.from_dict(r["truth"])
        if "error" in r:
            scores.append(score_case(truth, [], None, None, name=r["name"]))
            continue
        scores.append(score_case(truth, r["findings"], r["baseline"]["energy_error_pct"],
                                 r["final"]["energy_error_pct"], name=r["name"]))
    return score_corpus(scores)


def grade_accelerometer_rows(results: list[dict]) -> list[dict]:
    """The named grade profiles against the accelerometer grade: one row per trip naming ``road_grade``.

    ``trip``, ``r`` and ``k`` at 1 km (:func:`accelerometer_grade.profile_r_1km`) and ``acc_valid``
    (the truth's ``grade_reference``: the accelerometer grade explains the battery power at
    physical scale; where it does not, the reference is no reference).
    """
    rows = []
    for r in results:
        ref = ((r.get("truth") or {}).get("parameters") or {}).get("grade_reference") or {}
        for f in r.get("findings") or []:
            if f["effect"] == "road_grade" and "accelerometer_1km" in f:
                a = f["accelerometer_1km"]
                rows.append({"trip": r["name"], "r": a.get("r"), "k": a.get("k"), "acc_valid": bool(ref.get("acc_valid"))})
    return rows


def figures_text(score) -> str:
    """One paragraph of the headline figures."""
    per = ", ".join(f"{k} {v[0]}/{v[1]}" for k, v in score.recall_by_effect.items())
    return (f"recall {score.must_named}/{score.must_total} ({score.recall_pct:.0f} %; {per}); "
            f"false findings {score.false_total} in {score.n_cases} trips ({score.false_per_100:.0f} per 100"
            + (f": {', '.join(f'{k} {v}' for k, v in score.false_by_effect.items())}" if score.false_by_effect else "")
            + f"); clean trips {score.clean}/{score.n_cases}; median energy-error gain {score.median_gain_pct:.0f} %")


def case_table(results: list[dict], score) -> list[str]:
    """Markdown rows: trip, must, may, named (held-out gain), misses, false, energy error, clean."""
    rows = ["| trip | must | may | named (held-out gain %) | missed | false | energy error % | gain % | clean |",
            "|---|---|---|---|---|---|---|---|---|"]
    for r, c in zip(results, score.cases, strict=True):
        if "error" in r:
            named = f"ERROR {r['error'][:60]}"
        else:
            named = ", ".join(f"{f['effect']} ({f['heldout_gain_pct']:.0f})" for f in r["findings"]) or "-"
        err = ("-" if c.baseline_error_pct is None else
               f"{c.baseline_error_pct:+.1f} -> {c.final_error_pct:+.1f}")
        may = ", ".join(sorted((set(c.truth.may) - {"air_density", "cold_start", "rolling_resistance"})
                               | ({"cold effects"} if "cold_start" in c.truth.may else set())))
        rows.append(f"| {c.name} | {', '.join(sorted(c.truth.must)) or '-'} | {may or '-'} | {named} | "
                    f"{', '.join(c.misses) or '-'} | {', '.join(c.false) or '-'} | {err} | {c.gain_pct:.0f} | "
                    f"{'yes' if c.clean else 'no'} |")
    return rows


def confusion_table(score) -> list[str]:
    """Markdown confusion table: rows must-name effect of a trip, columns effect named."""
    cols = sorted({k for row in score.confusion.values() for k in row} - {NONE_LABEL}) + [NONE_LABEL]
    rows = ["| must \\ named | " + " | ".join(cols) + " |", "|---" * (len(cols) + 1) + "|"]
    for r in sorted(score.confusion, key=lambda x: (x == NONE_LABEL, x)):
        n_trips = sum(1 for c in score.cases if (r in c.truth.must) or (r == NONE_LABEL and not c.truth.must))
        rows.append(f"| {r} ({n_trips} trips) | " + " | ".join(str(score.confusion[r].get(c, 0) or "") for c in cols)
                    + " |")
    return rows


def grade_table(results: list[dict]) -> list[str]:
    """Markdown section: each named grade profile's 1 km correlation with the accelerometer grade."""
    rows = grade_accelerometer_rows(results)
    if not rows:
        return []
    out = ["## Named grade profiles vs the accelerometer grade (1 km slopes)", "",
           "| trip | r | k | accelerometer grade valid |", "|---|---|---|---|"]
    out += [f"| {r['trip']} | {r['r']} | {r['k']} | {'yes' if r['acc_valid'] else 'no'} |" for r in rows]
    rs = [r["r"] for r in rows if r["acc_valid"] and r["r"] is not None]
    if rs:
        out += ["", f"Median r {float(np.median(rs)):.3f} over the {len(rs)} profiles with a valid reference.", ""]
    return out


def write_outputs(results: list[dict], score, out: Path, meta: dict) -> None:
    """``<out>.json`` and ``<out>.md`` (atomic writes)."""
    from fastsim_panel._io import atomic_write_text

    doc = {"meta": meta, "figures": score.to_dict(), "cases": results}
    atomic_write_text(out.with_suffix(".json"), json.dumps(doc, indent=1, default=float) + "\n")
    md = ["# Diagnosis on the BMW i3 corpus (development set, in-sample)", "",
          f"{meta['n_cases']} trips of `{meta['cases']}`, vehicle `{meta['vehicle']}`, "
          f"{meta['wall_s']:.0f} s with {meta['jobs']} job(s). "
          "Truth: each case's `truth.json` (scored by `fastsim_panel/evaluation.py`; the bundled corpus "
          "follows the revised rules, its `SOURCE.txt`). Regenerate: `python benchmarks/diagnosis_corpus.py`.", "",
          figures_text(score), "", "## Per trip", "", *case_table(results, score), "",
          "## Confusion (trips with the must-name effect in which each effect was named)", "",
          *confusion_table(score), "", *grade_table(results)]
    atomic_write_text(out.with_suffix(".md"), "\n".join(md))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description="Score fastsim_panel.diagnose on the BMW i3 diagnosis corpus.")
    ap.add_argument("--cases", type=Path, default=DEFAULT_CASES, help="corpus folder (default: %(default)s)")
    ap.add_argument("--jobs", type=int, default=min(2, os.cpu_count() or 1), help="worker processes")
    ap.add_argument("--vehicle", default=None, help="vehicle name (default: each truth.json's, else the i3)")
    ap.add_argument("--limit", type=int, default=0, help="first N cases only")
    ap.add_argument("--out", type=Path, default=DEFAULT_OUT, help="result stem: writes STEM.json and STEM.md")
    a = ap.parse_args(argv)
    cases = list_cases(a.cases)
    if a.limit:
        cases = cases[: a.limit]
    if not cases:
        print(f"no cases (folders with truth.json) in {a.cases}", file=sys.stderr)
        return 2
    t0 = time.perf_counter()
    results = run_cases(cases, a.jobs, a.vehicle, progress=lambda s: print(s, flush=True))
    score = score_results(results)
    print("\n".join(case_table(results, score)))
    print()
    print("\n".join(confusion_table(score)))
    print()
    print(figures_text(score))
    try:
        cases_label = str(a.cases.resolve().relative_to(ROOT))
    except ValueError:
        cases_label = str(a.cases)
    meta = {"cases": cases_label, "n_cases": len(cases), "vehicle": a.vehicle or DEFAULT_VEHICLE,
            "jobs": a.jobs, "wall_s": round(time.perf_counter() - t0, 1),
            "note": "development set, in-sample"}
    write_outputs(results, score, a.out, meta)
    print(f"wrote {a.out.with_suffix('.json')} and {a.out.with_suffix('.md')}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
