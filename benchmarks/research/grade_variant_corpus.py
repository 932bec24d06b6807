"""Research: the corpus score with variants of the road-grade fit (in-sample development trips).

    PYTHONPATH=$PWD python benchmarks/research/grade_variant_corpus.py '{"pin_stops": true}' [TripA11 ...]

``RoadGrade.fit`` is replaced in this process by :func:`variant_fit` (the diagnosis' fit with the
options of the JSON object, the defaults reproducing it), every trip is diagnosed one after the
other, and the per-trip findings, the road_grade candidate rows (step: held-out log-likelihood
gain / without its best 60 s block, signature ok, fitted net climb) and the corpus figures of
``benchmarks/diagnosis_corpus.py`` are printed.  Options:

* ``pin_stops``: a piecewise-linear auxiliary drift in time with knots on the stop episodes
  (hat functions, :func:`stop_hat_columns`) among the nuisance terms of the profile, beside the
  offset and the warm-up decay; ``pin_min_s`` the shortest stop that gets a knot [s];
* ``road_load_nuisance``: two more nuisance columns, ``s v^3`` (aerodynamic) and the simulated
  traction power (drivetrain), so that a speed-regime misfit is not taken as a profile;
* ``heldout_block_s``, ``heldout_phase_s``, ``heldout_phases``: the grade's own folds (blocks of
  that length in the diagnosis' 5 folds, shifted by the phase [s]); the held-out squared error
  averaged over ``heldout_phases`` equally spaced phases (a lower-variance estimate);
* ``test_only_smoothing``: the held-out error's 15 s moving mean over held-out seconds only;
* ``smooth``: the profile's smoothness weight (the diagnosis: 1).

Only the grade's evidence changes; the search, its bar (3) and every other effect are the
diagnosis' own.  Results: ``docs/diagnosis_grade_notes.md``, section "Standstill-pinned drift and
local held-out designs".
"""

from __future__ import annotations

import dataclasses
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

import diagnosis_corpus as dc  # noqa: E402

from fastsim_panel.diagnosis import effects as E  # noqa: E402
from fastsim_panel.diagnosis import grade as G  # noqa: E402
from fastsim_panel.diagnosis.context import EffectFit, merge_conditions  # noqa: E402
from fastsim_panel.diagnosis.evidence import standstill_core  # noqa: E402
from fastsim_panel.diagnosis.locate import time_blocks  # noqa: E402
from fastsim_panel.diagnosis.settings import DEFAULT_SETTINGS  # noqa: E402

OPTS = {"pin_stops": False, "pin_min_s": 5, "road_load_nuisance": False, "heldout_block_s": 0,
        "heldout_phase_s": 0, "heldout_phases": 1, "test_only_smoothing": False, "smooth": 1.0}


def stop_hat_columns(n: int, stop: np.ndarray, min_s: int = 5) -> np.ndarray | None:
    """Hat functions in time with knots at the centres of the standstill runs (first one left out).

    Constant before the first and after the last knot; they sum to one, so with the profile's
    offset the first is dropped.  ``None`` with fewer than two runs of ``min_s`` seconds.
    """
    idx = np.flatnonzero(np.asarray(stop, bool))
    if not len(idx):
        return None
    runs = [e for e in np.split(idx, np.flatnonzero(np.diff(idx) > 1) + 1) if len(e) >= min_s]
    if len(runs) < 2:
        return None
    c = np.array([float(e.mean()) for e in runs])
    t = np.arange(n, dtype=float)
    eye = np.eye(len(c))
    return np.column_stack([np.interp(t, c, eye[j]) for j in range(1, len(c))])


def choose_warmup_base(design, r_kw, time_s, valid, folds, n_folds, lowpass, taus_s):
    """``grade.choose_warmup`` keeping the design's own nuisance columns beside the decay."""
    base = design.extra_kw
    best = (np.inf, None, design, None)
    taus = [float(t) for t in taus_s]
    train = np.array([valid & (folds != k) for k in range(n_folds)])
    cols = np.array([G.warmup_column(time_s, t) if base is None else np.hstack([base, G.warmup_column(time_s, t)])
                     for t in taus])
    g, sens, nuis = G._fit_many(r_kw, design.a_unit_kw, design.s_up, design.s_dn, design.seg, design.n_seg,
                                np.tile(train, (len(taus), 1)), design.smooth, design.max_grade, True,
                                np.repeat(cols, n_folds, axis=0), design._starts)
    e = lowpass(r_kw - design.a_unit_kw * sens * g[:, design.seg] - nuis)
    for i, tau in enumerate(taus):
        sse = sum(float(np.sum(e[i * n_folds + k][valid & (folds == k)] ** 2)) for k in range(n_folds))
        if sse < best[0]:
            fits = [(g[j], sens[j], nuis[j]) for j in range(i * n_folds, (i + 1) * n_folds)]
            best = (sse, tau, dataclasses.replace(design, extra_kw=cols[i]), fits)
    return best[2], best[1], best[3]


def heldout(design, r_kw, valid, folds, n_folds, lowpass, fold_fits, test_only):
    """``ProfileDesign.heldout``, optionally smoothing over the held-out seconds only."""
    sq = np.zeros(len(r_kw))
    fold_sse = np.zeros(n_folds)
    for k in range(n_folds):
        test = valid & (folds == k)
        g, sens, _ = fold_fits[k]
        d = r_kw - design.a_unit_kw * sens * g[design.seg]
        if test_only:
            w = lowpass(test.astype(float))
            e = np.where(w > 0, lowpass(np.where(test, d, 0.0)) / np.maximum(w, 1e-12), 0.0)
        else:
            e = lowpass(d)
        sq[test] = e[test] ** 2
        fold_sse[k] = float(np.sum(sq[test]))
    return fold_sse, sq


def variant_fit(self, ctx, current, current_pred):
    """``RoadGrade.fit`` with the options of :data:`OPTS` (the defaults: the diagnosis' own fit)."""
    o = OPTS
    p0, s_up, s_dn, a_unit = self._design(ctx, current)
    v = np.asarray(ctx.speed_mps, float)
    dist = np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]))])
    seg, n_seg = G.segments_of(dist, self.segment_m)
    r = ctx.measured_kw - p0
    extra = stop_hat_columns(len(r), standstill_core(ctx), o["pin_min_s"]) if o["pin_stops"] else None
    if o["road_load_nuisance"]:
        rl = np.column_stack([0.5 * (s_up + s_dn) * v ** 3 / 1000.0, np.maximum(p0, 0.0)])
        extra = rl if extra is None else np.hstack([extra, rl])
    block, n_ph = int(o["heldout_block_s"] or 0), max(int(o["heldout_phases"]), 1)
    design = fold_sse = heldout_sq = None
    for i_ph in range(n_ph):
        if not block and n_ph == 1 and not o["heldout_phase_s"]:
            folds = ctx.folds
        else:
            b = block or 60
            ph = int(o["heldout_phase_s"]) + (i_ph * b) // n_ph
            folds = time_blocks(len(r) + ph, ctx.n_folds, b)[ph:]
        d0 = G.ProfileDesign(a_unit, s_up, s_dn, seg, n_seg, float(o["smooth"]), self.max_grade, extra)
        d_ph, _, fits = choose_warmup_base(d0, r, ctx.time_s, ctx.valid, folds, ctx.n_folds, ctx.lowpass,
                                           DEFAULT_SETTINGS.grade_warmup_taus_s)
        fs, sq = heldout(d_ph, r, ctx.valid, folds, ctx.n_folds, ctx.lowpass, fits, o["test_only_smoothing"])
        if design is None:
            design, fold_sse, heldout_sq = d_ph, fs / n_ph, sq / n_ph
        else:
            fold_sse, heldout_sq = fold_sse + fs / n_ph, heldout_sq + sq / n_ph
    g, sens, _ = design.fit(r, ctx.valid, zero_mean=False)
    grade_s = g[seg]
    pred = ctx.run(merge_conditions(current, {"grade": grade_s}))
    for _ in range(2):  # Gauss-Newton refinement, as the diagnosis
        lin = a_unit * sens * grade_s
        g_new, sens, _ = design.fit(ctx.measured_kw - pred + lin, ctx.valid, zero_mean=False)
        pred_new = ctx.run(merge_conditions(current, {"grade": g_new[seg]}))
        if np.sum((ctx.measured_kw - pred_new)[ctx.valid] ** 2) >= np.sum((ctx.measured_kw - pred)[ctx.valid] ** 2):
            break
        g, grade_s, pred = g_new, g_new[seg], pred_new
    elev = np.concatenate([[0.0], np.cumsum(grade_s[1:] * np.diff(dist))])
    params = {"grade": [round(float(x), 5) for x in grade_s],
              "elevation_range_m": round(float(elev.max() - elev.min()), 1),
              "net_elevation_change_m": round(float(elev[-1]), 1), "segment_m": self.segment_m}
    return EffectFit(self.name, params, {"grade": grade_s}, pred, float(fold_sse.sum()), fold_sse,
                       {"delta_kw": pred - current_pred, "elevation_m": elev, "distance_m": float(dist[-1])},
                       heldout_sq=heldout_sq)


def main(argv):
    settings = json.loads(argv[0]) if argv else {}
    unknown = set(settings) - set(OPTS)
    if unknown:
        raise SystemExit(f"unknown option(s) {sorted(unknown)}; known: {sorted(OPTS)}")
    OPTS.update(settings)
    E.RoadGrade.fit = variant_fit
    cases = dc.list_cases(dc.DEFAULT_CASES)
    if len(argv) > 1:
        cases = [c for c in cases if c.name in argv[1:]]
    res = dc.run_cases(cases, 1, None, progress=lambda s: None)
    score = dc.score_results(res)
    for r, c in zip(res, score.cases, strict=True):
        rows = [x for x in r.get("candidates", []) if x["effect"] == "road_grade"]
        grade = " ".join(f"s{x['step']}:{x['heldout_loglik_gain']:+.1f}/{x['loglik_gain_without_best_block']:+.1f}"
                         f"{'ok' if x['signature_ok'] else '--'}({x['parameters'].get('net_elevation_change_m', 0):+.0f}m)"
                         for x in rows)
        print(f"{r['name']}: {', '.join(f['effect'] for f in r['findings']) or '-'}"
              f"{'  MISSED ' + ','.join(c.misses) if c.misses else ''}"
              f"{'  FALSE ' + ','.join(c.false) if c.false else ''}  gain {c.gain_pct:.0f}% | grade {grade}")
    print(settings, dc.figures_text(score))


if __name__ == "__main__":
    main(sys.argv[1:])
