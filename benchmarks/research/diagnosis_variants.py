"""Which acceptance rule of the trip diagnosis rejects what: the i3 cases re-scored with one rule changed.

    python benchmarks/research/diagnosis_variants.py --cases DIR [--variants a,b,...] [--jobs 2] [--out STEM]

Every case folder of DIR (``recording.csv`` + ``truth.json``; ``truth.json`` may name a
``workbook`` relative to the case folder) is diagnosed through the Python API once per
variant, and scored by the rules of :mod:`fastsim_panel.evaluation` (the same must / may /
neutral sets as the shared ``score_effects.py``).  A variant changes one acceptance rule *in
this process only* (the package is not edited):

=================  ==================================================================================
``untouched``      the diagnosis as it is
``block15/20/30``  cross-validation blocks of 15 / 20 / 30 s instead of 60 s (``block_s``)
``no_one_block``   the "evidence rests on one 60 s block" rule off (``search.one_block_evidence``)
``no_veto``        the energy-worsening veto off (``max_energy_worsening_pct``)
``no_net_bound``   ``RoadGrade.max_net_grade`` (1.5 % mean grade) off
``no_edges``       scalar fits on a grid bound accepted (``effects.edge_or_range`` bound test off)
``evidence2``      ``min_evidence`` 2 instead of 3
``dist100/200``    folds by distance: 100 / 200 m stretches interleaved over the folds (a 400 m grade
                   segment then has training seconds in every fold; ``locate.time_blocks`` replaced)
=================  ==================================================================================

Development trips only: in-sample figures, for aiming a change, not for choosing a threshold.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

VARIANTS = ("untouched", "block15", "block20", "block30", "no_one_block", "no_veto", "no_net_bound",
            "no_edges", "evidence2", "dist100", "dist200")
#: speed trace [m/s] of the recording being diagnosed (for the distance folds)
_SPEED: list = [None]


def _patched(variant: str):
    """(diagnose options, undo callable) of a variant; patches module attributes of this process."""
    from fastsim_panel.diagnosis import effects as E
    from fastsim_panel.diagnosis import search as S

    undo = []
    opts: dict = {}
    if variant.startswith("block"):
        opts["block_s"] = int(variant[5:])
    elif variant == "no_one_block":
        orig = S.one_block_evidence
        S.one_block_evidence = lambda *a, **k: math.inf
        undo.append(lambda: setattr(S, "one_block_evidence", orig))
    elif variant == "no_veto":
        opts["max_energy_worsening_pct"] = 1e9
    elif variant == "no_net_bound":
        orig_b = E.RoadGrade.max_net_grade
        E.RoadGrade.max_net_grade = math.inf
        undo.append(lambda: setattr(E.RoadGrade, "max_net_grade", orig_b))
    elif variant == "no_edges":
        orig_e = E.edge_or_range

        def no_edge(fit, param, physical=None):
            ok, why = orig_e(fit, param, physical)
            return (True, "") if not ok and "bound of its search range" in why else (ok, why)
        E.edge_or_range = no_edge
        undo.append(lambda: setattr(E, "edge_or_range", orig_e))
    elif variant == "evidence2":
        opts["min_evidence"] = 2.0
    elif variant.startswith("dist"):
        stretch_m = float(variant[4:])
        orig_tb = S.locate.time_blocks

        def by_distance(n, n_folds=5, block_s=60):
            v = _SPEED[0]
            if v is None or len(v) != n:
                return orig_tb(n, n_folds, block_s)
            dist = np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]))])
            return (np.floor(dist / stretch_m).astype(int)) % max(n_folds, 1)
        S.locate.time_blocks = by_distance
        undo.append(lambda: setattr(S.locate, "time_blocks", orig_tb))
    elif variant != "untouched":
        raise SystemExit(f"unknown variant {variant}")
    return opts, lambda: [u() for u in undo]


def run_case(case_dir: str, variant: str) -> dict:
    """Diagnose one case under one variant: names found, energy errors, candidate notes of grade."""
    import fastsim_panel as fp
    from fastsim_panel.calibration import find_vehicle

    case = Path(case_dir)
    truth = json.loads((case / "truth.json").read_text())
    wb = truth.get("workbook")
    veh = (fp.load_workbook((case / wb).resolve()).vehicles[truth["vehicle"]] if wb else find_vehicle(truth["vehicle"]))
    rec = fp.load_recording(case / "recording.csv")
    _SPEED[0] = np.asarray(rec.speed_mps, float)
    opts, undo = _patched(variant)
    try:
        rep = fp.diagnose(rec, veh, **opts)
    except Exception as exc:  # scored as naming nothing
        return {"name": case.name, "variant": variant, "truth": truth, "error": f"{type(exc).__name__}: {exc}"[:200]}
    finally:
        undo()
    grade_rows = [{k: c.get(k) for k in ("step", "heldout_loglik_gain", "loglik_gain_without_best_block", "note")}
                  for c in rep.candidates if c["effect"] == "road_grade"]
    return {"name": case.name, "variant": variant, "truth": truth, "found": rep.effects,
            "baseline": rep.baseline["energy_error_pct"], "final": rep.final["energy_error_pct"],
            "grade_candidates": grade_rows}


def score(rows: list[dict]) -> dict:
    """Figures of one variant by :mod:`fastsim_panel.evaluation` (recall per effect, false, clean)."""
    from fastsim_panel.evaluation import CaseTruth, score_case, score_corpus

    cases = [score_case(CaseTruth.from_dict(r["truth"]), [{"effect": e} for e in r.get("found", [])],
                        r.get("baseline"), r.get("final"), name=r["name"]) for r in rows]
    s = score_corpus(cases)
    return {"recall": f"{s.must_named}/{s.must_total}", "recall_by_effect": s.recall_by_effect,
            "false_per_100": round(s.false_per_100, 1), "false_by_effect": s.false_by_effect,
            "clean": f"{s.clean}/{s.n_cases}",
            "per_case": {c.name: {"found": r.get("found"), "misses": sorted(c.misses), "false": sorted(c.false)}
                         for c, r in zip(s.cases, rows, strict=True)}}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=Path, required=True)
    ap.add_argument("--variants", default=",".join(VARIANTS))
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--out", type=Path, default=None, help="write STEM.json")
    a = ap.parse_args(argv)
    cases = sorted(str(p) for p in a.cases.iterdir() if (p / "truth.json").exists())
    out = {}
    with ProcessPoolExecutor(a.jobs) as ex:
        for v in a.variants.split(","):
            rows = list(ex.map(run_case, cases, [v] * len(cases)))
            out[v] = {"figures": score(rows), "rows": rows}
            f = out[v]["figures"]
            print(f"{v:14} recall {f['recall']} {f['recall_by_effect']} false/100 {f['false_per_100']} "
                  f"{f['false_by_effect']} clean {f['clean']}", flush=True)
            for name, c in f["per_case"].items():
                if c["misses"] or c["false"]:
                    print(f"    {name}: found {c['found']} missed {c['misses']} false {c['false']}", flush=True)
    if a.out:
        from fastsim_panel._io import atomic_write_text

        atomic_write_text(a.out.with_suffix(".json"), json.dumps(out, indent=1, default=str) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
