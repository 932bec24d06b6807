"""Research: the diagnosis' grade evidence of the *recorded* elevation profile (in-sample ceiling).

    PYTHONPATH=$PWD python benchmarks/research/grade_exact_profile.py [TripA11 ...]

For each development trip the diagnosis is run with ``RoadGrade.fit`` wrapped to keep its
contexts; for the grade fitted on the base model (step 1) and on top of the first finding
(``aux_kw``: after ``hvac_load``), the recorded elevation of the raw trip
(``/work/shared/data/recordings/bmw_i3``, 200 m window, its time-weighted mean grade removed as
the diagnosis removes the profile's mean for the evidence) is put in the place of the fitted
profile and scored exactly as the diagnosis scores a fitted one: held-out squared error of the
15 s moving mean of ``r - a s g`` (profile only credited) against the current residual,
``(n_eff / 2) ln(SSE_cur / SSE)``.  ``with net climb``: the recorded grade as it is (its mean
kept, which the diagnosis cannot tell from rolling resistance); ``exact``: the recorded profile at its physical scale
(the profile is known everywhere: no block is predicted from elsewhere, so this is the ceiling a
fitted profile could reach); ``beyond constant grade``: the exact shape's held-out gain over a
constant grade and an offset fitted on each fold's training seconds (nested: both models refit
the constant grade, so a shift of the mean that acts as rolling resistance is not credited);
``free 60 s`` / ``free 60 s x3``: its power column at a scale fitted
on each fold's training seconds with an offset and the standstill-pinned drift (hat functions),
60 s blocks at phase 0 / averaged over phases 0, 20, 40 s.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks" / "research"))

from grade_variant_corpus import stop_hat_columns  # noqa: E402

import fastsim_panel as fp  # noqa: E402
from fastsim_panel.cycle import grade_from_elevation  # noqa: E402
from fastsim_panel.diagnosis import effects as E  # noqa: E402
from fastsim_panel.diagnosis.evidence import standstill_core  # noqa: E402
from fastsim_panel.diagnosis.locate import time_blocks  # noqa: E402
from fastsim_panel.recordings import load_recording  # noqa: E402

CORPUS = ROOT / "tests" / "data" / "diagnosis_corpus"
RAW = Path("/work/shared/data/recordings/bmw_i3")


def scores(ctx, cur, pred, raw):
    eff = E.RoadGrade()
    p0, s_up, s_dn, a_unit = eff._design(ctx, cur)
    v = np.asarray(ctx.speed_mps, float)
    dist = np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]))])
    gr = grade_from_elevation(np.diff(np.concatenate([[0.0], dist])), raw.channels["elevation_m"], 200.0)
    r = ctx.measured_kw - p0
    lp, valid = ctx.lowpass, ctx.valid
    cs = float(np.sum(lp(ctx.measured_kw - pred)[valid] ** 2))
    col_mean = a_unit * np.where(gr >= 0, s_up, s_dn) * gr  # with the net climb
    gr = gr - float(np.mean(gr))  # the time-weighted mean grade is a nuisance (constant grade)
    col = a_unit * np.where(gr >= 0, s_up, s_dn) * gr
    out = {"exact": 0.5 * ctx.n_eff * np.log(cs / float(np.sum(lp(r - col)[valid] ** 2))),
           "with_net": 0.5 * ctx.n_eff * np.log(cs / float(np.sum(lp(r - col_mean)[valid] ** 2)))}
    # the shape beyond a constant grade (power ~ m g v, which rolling resistance gives as well):
    # nested, a constant-grade column and an offset fitted on each fold's training seconds with
    # and without the exact shape, both predicting the held-out seconds
    cg = a_unit * 0.5 * (s_up + s_dn)
    sa = sb = 0.0
    for k in range(ctx.n_folds):
        tr, te = valid & (ctx.folds != k), valid & (ctx.folds == k)
        xa = np.column_stack([lp(cg), np.ones(len(r))])
        ba = np.linalg.lstsq(xa[tr], lp(r)[tr], rcond=None)[0]
        bb = np.linalg.lstsq(xa[tr], lp(r - col)[tr], rcond=None)[0]
        sa += float(np.sum((lp(r) - xa @ ba)[te] ** 2))
        sb += float(np.sum((lp(r - col) - xa @ bb)[te] ** 2))
    out["beyond_const"] = 0.5 * ctx.n_eff * np.log(sa / sb)
    hats = stop_hat_columns(len(r), standstill_core(ctx))
    nuis = np.ones((len(r), 1)) if hats is None else np.hstack([np.ones((len(r), 1)), hats])
    X = np.column_stack([lp(col)] + [lp(c) for c in nuis.T])
    for name, phases in (("free60", (0,)), ("free60x3", (0, 20, 40))):
        sq = np.zeros(len(r))
        for ph in phases:
            folds = time_blocks(len(r) + ph, ctx.n_folds, 60)[ph:]
            for k in range(ctx.n_folds):
                tr, te = valid & (folds != k), valid & (folds == k)
                b = np.linalg.lstsq(X[tr], lp(r)[tr], rcond=None)[0]
                sq[te] += lp(r - b[0] * col)[te] ** 2 / len(phases)
        out[name] = 0.5 * ctx.n_eff * np.log(cs / float(np.sum(sq[valid])))
    return out


def main(trips):
    calls = []
    orig = E.RoadGrade.fit

    def wrapped(self, ctx, current, current_pred):
        calls.append((ctx, dict(current), np.array(current_pred)))
        return orig(self, ctx, current, current_pred)

    E.RoadGrade.fit = wrapped
    for trip in trips:
        calls.clear()
        fp.diagnose(fp.load_recording(CORPUS / trip / "recording.csv"), "2014 BMW i3 60Ah")
        raw = load_recording(RAW / f"{trip}.csv")
        seen = set()
        for ctx, cur, pred in calls:
            key = "+".join(sorted(cur)) or "base"
            if key in seen or key not in ("base", "aux_kw"):
                continue
            seen.add(key)
            s = scores(ctx, cur, pred, raw)
            print(f"{trip} [{key}] with net climb {s['with_net']:+.1f} exact {s['exact']:+.1f} beyond constant grade {s['beyond_const']:+.1f} free60 {s['free60']:+.1f} free60x3 {s['free60x3']:+.1f}",
                  flush=True)
    E.RoadGrade.fit = orig


if __name__ == "__main__":
    main(sys.argv[1:] or sorted(p.name for p in CORPUS.iterdir() if (p / "truth.json").is_file()))
