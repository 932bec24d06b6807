"""Research: the road-grade evidence under other nuisance terms and other held-out designs (in-sample).

    PYTHONPATH=$PWD python benchmarks/research/grade_evidence_variants.py [TripA11 ...]

Runs the diagnosis on each development trip with ``RoadGrade.fit`` wrapped so that every call's
context (the recording, the conditions of the current model, its prediction) is kept; then, for
the first call of each step (the grade fitted on top of the effects accepted so far), the grade
profile is refitted with a dense weighted ridge solver under

* nuisance sets: ``W`` offset + constant grade + one warm-up decay (the diagnosis' now, tau chosen
  by held-out error); ``H`` offset + constant grade + hat functions in time centred on the stop
  episodes (a piecewise-linear auxiliary drift that the standstill seconds pin); ``HW`` both;
* evidence designs: ``cv60`` the diagnosis' held-out 60 s blocks, profile only credited (the
  held-out seconds predicted by the profile, against the current residual); ``n60`` / ``n10``
  nested held-out (nuisance-only model vs nuisance + profile, both fitted on the training
  seconds and both predicting the held-out seconds) with 60 s / 10 s blocks in 5 folds; ``aic``
  in-sample ``(n_eff / 2) ln(SSE_nuisance / SSE_with_profile) - df`` with ``df`` the profile's
  effective degrees of freedom (trace of the ridge's hat matrix beyond the nuisance columns).

All log-likelihood gains on the diagnosis' scale (15 s moving means, ``n_eff`` of the recording).
Caveat: the up- / downhill sensitivity of each second is taken from the diagnosis' fit on all
seconds, so the held-out variants here know the sign of the held-out segments' grade (their
``cv60`` is above the diagnosis' own, e.g. A11 +14.3 vs +7.5); the in-sample ``aic`` is not
affected.  The corpus-level variants are ``grade_variant_corpus.py``.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

import fastsim_panel as fp  # noqa: E402
from fastsim_panel.diagnosis import effects as E  # noqa: E402
from fastsim_panel.diagnosis import grade as G  # noqa: E402
from fastsim_panel.diagnosis.evidence import standstill_core  # noqa: E402
from fastsim_panel.diagnosis.settings import DEFAULT_SETTINGS  # noqa: E402

CORPUS = ROOT / "tests" / "data" / "diagnosis_corpus"
FLAT = {"TripA01", "TripA03", "TripA05", "TripA13", "TripA30", "TripB16", "TripB33"}


def stop_episodes(ctx):
    """(centre time index, seconds) of each standstill-core episode."""
    core = standstill_core(ctx)
    idx = np.flatnonzero(core)
    if not len(idx):
        return []
    eps = np.split(idx, np.flatnonzero(np.diff(idx) > 1) + 1)
    return [e for e in eps if len(e) >= 3]


def hat_columns(n, centres):
    """Piecewise-linear basis in time with knots at ``centres`` (constant outside), shape (n, K)."""
    t = np.arange(n, dtype=float)
    c = np.asarray(sorted(centres), float)
    if len(c) == 0:
        return np.ones((n, 1))
    if len(c) == 1:
        return np.ones((n, 1))
    cols = np.empty((n, len(c)))
    for j in range(len(c)):
        e = np.zeros(len(c))
        e[j] = 1.0
        cols[:, j] = np.interp(t, c, e)
    return cols


class Dense:
    """Weighted ridge profile + nuisance, dense, with its hat-matrix trace."""

    def __init__(self, cols_kw, seg, n_seg, smooth, nuis):
        self.c = cols_kw
        self.seg = seg
        self.n_seg = n_seg
        self.smooth = smooth
        self.nuis = nuis  # (n, k), includes offset / constant grade

    def design(self):
        n = len(self.c)
        C = np.zeros((n, self.n_seg))
        C[np.arange(n), self.seg] = self.c
        return C

    def solve(self, r, mask, w=None, with_profile=True):
        n = len(r)
        w = np.ones(n) if w is None else w
        ww = np.where(mask, w, 0.0)
        N = self.nuis
        if with_profile:
            C = self.design()
            X = np.hstack([C, N])
        else:
            X = N
        XtW = X.T * ww
        A = XtW @ X
        b = XtW @ r
        p = X.shape[1]
        P = np.zeros((p, p))
        if with_profile:
            ns = self.n_seg
            n_m = mask.sum()
            cc = np.sum(ww * self.c ** 2) / max(n_m, 1)
            lam = self.smooth * cc * max(n_m / ns, 1.0) * 0.05
            D = np.diff(np.eye(ns), axis=0)
            P[:ns, :ns] = lam * D.T @ D + 1e-6 * cc * np.eye(ns)
            # zero time-weighted mean of the profile (a constant grade is among the nuisance)
            wt = np.bincount(self.seg, minlength=ns).astype(float)
            wt /= wt.sum()
            P[:ns, :ns] += 1e3 * cc * n_m * np.outer(wt, wt)
        P[np.arange(p), np.arange(p)] += 1e-9 * np.maximum(np.diag(A), 1.0)
        M = A + P
        theta = np.linalg.solve(M, b)
        df = float(np.trace(np.linalg.solve(M, A)))
        pred = X @ theta
        prof = X[:, :self.n_seg] @ theta[:self.n_seg] if with_profile else np.zeros(n)
        return pred, prof, df, theta


def evaluate(ctx, current, current_pred, eff, variants=("W", "H", "HW")):
    p0, s_up, s_dn, a_unit = eff._design(ctx, current)
    v = ctx.speed_mps
    dist = np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]))])
    seg, n_seg = G.segments_of(dist, eff.segment_m)
    r = ctx.measured_kw - p0
    valid = ctx.valid
    lp = ctx.lowpass
    n = len(r)
    n_eff = float(ctx.n_eff)
    cur_sq = lp(ctx.measured_kw - current_pred) ** 2
    cur_sse = float(np.sum(cur_sq[valid]))
    # the diagnosis' own design, for its sensitivity and its chosen warm-up
    design, tau, fold_fits = G.choose_warmup(
        G.ProfileDesign(a_unit, s_up, s_dn, seg, n_seg, eff.smooth, eff.max_grade), r, ctx.time_s, valid,
        ctx.folds, ctx.n_folds, lp, DEFAULT_SETTINGS.grade_warmup_taus_s, return_fold_fits=True)
    fold_sse, heldout_sq = design.heldout(r, valid, ctx.folds, ctx.n_folds, lp, fold_fits)
    out = {"n_eff": n_eff, "n_seg": n_seg, "tau": tau,
           "diag_cv60": 0.5 * n_eff * np.log(cur_sse / float(np.sum(heldout_sq[valid])))}
    g, sens, _ = design.fit(r, valid)
    cols = a_unit * sens
    eps = stop_episodes(ctx)
    centres = [float(e.mean()) for e in eps]
    out["n_stops"] = len(eps)
    out["stop_s"] = int(sum(len(e) for e in eps))
    ones = np.ones((n, 1))
    warm = G.warmup_column(ctx.time_s, tau or 300.0)
    hats = hat_columns(n, centres)
    sets = {"W": np.hstack([ones, cols[:, None], warm]),
            "H": np.hstack([hats, cols[:, None]]),
            "HW": np.hstack([hats, cols[:, None], warm])}
    for name in variants:
        dm = Dense(cols, seg, n_seg, eff.smooth, sets[name])
        # in-sample: AIC with the profile's effective df
        pa, _, dfa, _ = dm.solve(r, valid, with_profile=False)
        pb, prof, dfb, _ = dm.solve(r, valid)
        sa = float(np.sum(lp(r - pa)[valid] ** 2))
        sb = float(np.sum(lp(r - pb)[valid] ** 2))
        out[f"{name}_df"] = dfb - dfa
        out[f"{name}_aic"] = 0.5 * n_eff * np.log(sa / sb) - (dfb - dfa)
        out[f"{name}_ins"] = 0.5 * n_eff * np.log(sa / sb)
        # net climb of the in-sample profile with the mean kept
        for blk_name, folds in (("60", ctx.folds), ("10", (np.arange(n) // 10) % 5), ("20", (np.arange(n) // 20) % 5)):
            se_a = se_b = se_p = 0.0
            for k in range(5):
                tr = valid & (folds != k)
                te = valid & (folds == k)
                pa_k, _, _, _ = dm.solve(r, tr, with_profile=False)
                pb_k, prof_k, _, _ = dm.solve(r, tr)
                se_a += float(np.sum(lp(r - pa_k)[te] ** 2))
                se_b += float(np.sum(lp(r - pb_k)[te] ** 2))
                se_p += float(np.sum(lp(r - prof_k)[te] ** 2))
            out[f"{name}_n{blk_name}"] = 0.5 * n_eff * np.log(se_a / se_b)
            out[f"{name}_cv{blk_name}"] = 0.5 * n_eff * np.log(cur_sse / se_p)
    return out


def main(trips):
    calls = []
    orig = E.RoadGrade.fit

    def wrapped(self, ctx, current, current_pred):
        calls.append((ctx, dict(current), np.array(current_pred)))
        return orig(self, ctx, current, current_pred)

    E.RoadGrade.fit = wrapped
    res = {}
    for trip in trips:
        calls.clear()
        rec = fp.load_recording(CORPUS / trip / "recording.csv")
        rep = fp.diagnose(rec, "2014 BMW i3 60Ah")
        truth = json.loads((CORPUS / trip / "truth.json").read_text())
        seen = set()
        rows = []
        for ctx, cur, pred in calls:
            key = tuple(sorted(k for k in cur))
            if key in seen:
                continue
            seen.add(key)
            ev = evaluate(ctx, cur, pred, E.RoadGrade())
            ev["current"] = "+".join(k for k in key) or "base"
            rows.append(ev)
        res[trip] = {"named": rep.effects, "must": truth.get("must_name", truth.get("must")), "rows": rows}
        tag = "FLAT" if trip in FLAT else ("grade" if "road_grade" in str(truth) else "")
        for ev in rows:
            print(f"{trip} {tag:5s} [{ev['current']:<22s}] stops {ev['n_stops']:2d} ({ev['stop_s']:4d} s) nseg {ev['n_seg']:3d} neff {ev['n_eff']:5.0f} "
                  f"diag {ev['diag_cv60']:+6.1f} | "
                  + " | ".join(f"{v}: df {ev[v + '_df']:4.1f} aic {ev[v + '_aic']:+6.1f} n60 {ev[v + '_n60']:+6.1f} "
                               f"n20 {ev[v + '_n20']:+6.1f} n10 {ev[v + '_n10']:+6.1f} cv60 {ev[v + '_cv60']:+6.1f} cv10 {ev[v + '_cv10']:+6.1f}"
                               for v in ("W", "H", "HW")), flush=True)
    E.RoadGrade.fit = orig
    return res


if __name__ == "__main__":
    trips = sys.argv[1:] or sorted(p.name for p in CORPUS.iterdir() if (p / "truth.json").is_file())
    main(trips)
