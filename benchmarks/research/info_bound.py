"""Information bound: how much of the fit half's EXTENDED error can the list's own fields explain?

    PYTHONPATH=. python benchmarks/research/harness.py              # $TMPDIR/fr/base.pkl
    PYTHONPATH=. python benchmarks/research/info_bound.py export    # features + errors + repeat tests
    /tmp/h1venv/bin/python benchmarks/research/info_bound.py cv     # (a) ridge, (b) boosting, (c) oracle, noise

Step ``export`` (package venv) writes one row per conventional vehicle of the FIT half: the
EXTENDED errors (FTP, bags, HWFET, US06, 20 degF FTP), the physical fields of the list
(rated power, displacement, cylinders, specific power, ETW, power-to-weight, target road load
A/B/C and its power at 50 mph per kg, the dyno set coefficients' difference from the target =
the vehicle's own parasitic loss on the rolls, transmission code / gears / lock-up, drive,
N/V, axle ratio, car / truck, make, test originator, aftertreatment, cold-test fuel grade) and
the family key of the split.  It also writes the repeated FTP tests of every conventional
vehicle (fit half only) for the noise floor.  Holdout vehicles are dropped at export.

Step ``cv`` (a venv with scikit-learn) predicts each vehicle's error from its fields with
GroupKFold over families (no family is trained on and predicted), subtracts the prediction
and reports the share within 5 %.  Scratch code for docs/decisions/epa-prototypes-not-shipped.md.
"""
from __future__ import annotations

import math
import pickle
import sys
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd

OUT = Path(tempfile.gettempdir()) / "fr"
PROCS = ("ftp", "bag1", "bag2", "bag3", "hwfet", "us06", "cold_ftp", "cold_bag1", "cold_bag2", "cold_bag3")
LB_TO_KG = 0.45359237
LBF_TO_N = 4.4482216
MPH_TO_MPS = 0.44704


def _num(s):
    return pd.to_numeric(s, errors="coerce")


def export():
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from harness import raw_extra

    from fastsim_panel import epa
    from fastsim_panel.epa.testlist import _FUEL_DIESEL, _FUEL_GASOLINE
    from fastsim_panel.epa.drive_quality import eer_corrected_fe

    d = pickle.load(open(OUT / "base.pkl", "rb"))
    rows, t = d["rows"], d["tests"].set_index("name")
    raw = raw_extra()
    rows = rows[(rows.powertrain == "Conv") & (rows.split == "fit")]
    err = rows.pivot_table(index="name", columns="procedure", values="error_pct")
    recs = []
    for name in err.index:
        c = t.loc[name]
        rr = raw.loc[[int(x) for x in str(c.csv_rows).split(",")]]
        first = rr.iloc[0]
        kw = float(c.rated_hp) * epa.base_vehicles.KW_PER_HP
        m = float(c.etw_lb) * LB_TO_KG
        v50 = 50.0
        f50 = (c.a_lbf + c.b_lbf_per_mph * v50 + c.c_lbf_per_mph2 * v50 ** 2) * LBF_TO_N
        sa, sb, sc = (_num(rr[f"Set Coef {k} ({u})"]).median() for k, u in (("A", "lbf"), ("B", "lbf/mph"), ("C", "lbf/mph**2")))
        set50 = (sa + sb * v50 + sc * v50 ** 2) * LBF_TO_N
        cold_fuel = rr["Test Fuel Type Description"][rr["Test Procedure Description"] == "Cold CO"]
        ftp_orig = rr["Test Originator"][rr["Test Category"] == "FTP"]
        recs.append({
            "name": name, "family": c.family, "make": c.make,
            "rated_kw": kw, "displacement_l": float(c.displacement_l),
            "cylinders": _num(pd.Series([first["# of Cylinders and Rotors"]])).iloc[0],
            "kw_per_l": kw / float(c.displacement_l), "etw_kg": m, "kw_per_t": 1000 * kw / m,
            "a_lbf": c.a_lbf, "b_lbf_per_mph": c.b_lbf_per_mph, "c_lbf_per_mph2": c.c_lbf_per_mph2,
            "rl50_w_per_kg": f50 * v50 * MPH_TO_MPS / m,
            "dyno_loss50_w_per_kg": (f50 - set50) * v50 * MPH_TO_MPS / m,
            "gears": float(c.gears), "trans_code": c.trans_code, "lockup": first["Transmission Lockup?"],
            "drive_code": c.drive_code, "n_v": _num(rr["N/V Ratio"]).median(), "axle": _num(rr["Axle Ratio"]).median(),
            "truck": float(c.vehicle_class != "Car"), "diesel": float(c.fuel_kind == "diesel"),
            "epa_tested": float((ftp_orig == "EPA").mean()) if len(ftp_orig) else 0.0,
            "aftertreatment": first["Aftertreatment Device Cd"] or "none",
            "overdrive": first["Transmission Overdrive Code"],
            "cold_premium": float(cold_fuel.str.contains("Premium").any()) if len(cold_fuel) else math.nan,
            "tractive_share_ftp": c.tractive_share_ftp,
            **{f"err_{p}": err.loc[name].get(p, math.nan) for p in PROCS},
        })
    feats = pd.DataFrame(recs)
    # the 20 degF tests are separate configurations with no warm test: their warm sibling is the
    # warm-tested configuration of the same make, model, engine and transmission nearest in ETW
    warm = feats[feats.err_ftp.notna()]
    sib = []
    for r in feats.itertuples():
        if not math.isfinite(r.err_cold_ftp):
            sib.append((math.nan, math.nan, ""))
            continue
        c = t.loc[r.name]
        w = warm[[t.loc[n].make == c.make and t.loc[n].model == c.model for n in warm.name]]
        w = w[(w.displacement_l.sub(r.displacement_l).abs() < 0.05) & (w.rated_kw.sub(r.rated_kw).abs() < 1)
              & (w.trans_code == r.trans_code)]
        if not len(w):
            sib.append((math.nan, math.nan, ""))
            continue
        b = w.iloc[int(np.argmin(np.abs(w.etw_kg.to_numpy() - r.etw_kg)))]
        sib.append((b.err_ftp, b.err_hwfet, b["name"]))
    feats["sib_err_ftp"], feats["sib_err_hwfet"], feats["sibling"] = zip(*sib, strict=True)
    print("20 degF vehicles with a warm sibling:", int(feats.sib_err_ftp.notna().sum()), "of", int(feats.err_cold_ftp.notna().sum()))
    # repeated FTP tests (22 degC, measured, usable) of the fit half's conventional vehicles
    df = epa.read_test_cars().set_index("csv_row")
    rep = []
    for name in err.index:
        c = t.loc[name]
        g = df.loc[[int(x) for x in str(c.csv_rows).split(",")]]
        g = g[(g.category == "FTP") & (g.procedure_desc != "Cold CO") & ~g.adfe.astype(bool)
              & g.fuel.isin(_FUEL_GASOLINE + _FUEL_DIESEL) & g.fe_mpg.between(3, 150)]
        for r in g.itertuples():
            rep.append({"name": name, "family": c.family, "test_number": r.test_number, "fe": r.fe_mpg,
                        "fe_eer": eer_corrected_fe(r.fe_mpg, r.dt_eer_pct, c.tractive_share_ftp),
                        "procedure": r.procedure_desc, "originator": raw.loc[r.Index, "Test Originator"]})
    rep = pd.DataFrame(rep)
    with open(OUT / "info_bound.pkl", "wb") as f:
        pickle.dump({"features": feats, "repeats": rep}, f)
    print(len(feats), "fit-half conventional vehicles;", (rep.groupby("name").size() > 1).sum(), "with repeated FTP tests")


NUMERIC = ["log_kw", "displacement_l", "cylinders", "log_kw_per_l", "log_etw", "log_kw_per_t", "a_lbf",
           "b_lbf_per_mph", "c_lbf_per_mph2", "rl50_w_per_kg", "dyno_loss50_w_per_kg", "gears", "n_v", "axle",
           "rpm50_per_l", "truck", "diesel", "epa_tested", "lockup_y", "cvt", "awd", "rwd"]
CATEG = ["trans_code", "drive_code", "aftertreatment", "make"]


def design(f: pd.DataFrame, with_make: bool) -> pd.DataFrame:
    x = pd.DataFrame(index=f.index)
    x["log_kw"] = np.log(f.rated_kw)
    x["displacement_l"] = f.displacement_l
    x["cylinders"] = f.cylinders
    x["log_kw_per_l"] = np.log(f.kw_per_l)
    x["log_etw"] = np.log(f.etw_kg)
    x["log_kw_per_t"] = np.log(f.kw_per_t)
    for k in ("a_lbf", "b_lbf_per_mph", "c_lbf_per_mph2", "rl50_w_per_kg", "dyno_loss50_w_per_kg", "gears",
              "n_v", "axle", "truck", "diesel", "epa_tested"):
        x[k] = f[k].astype(float)
    x["rpm50_per_l"] = f.n_v * 50 * f.displacement_l / 1000  # swept volume per second at 50 mph, top gear
    x["lockup_y"] = (f.lockup == "Y").astype(float)
    x["cvt"] = f.trans_code.isin(["CVT", "SCV"]).astype(float)
    x["awd"] = f.drive_code.isin(["A", "4", "P"]).astype(float)
    x["rwd"] = (f.drive_code == "R").astype(float)
    cats = ["trans_code", "drive_code", "aftertreatment"] + (["make"] if with_make else [])
    for c in cats:
        for lev in sorted(f[c].dropna().unique()):
            if (f[c] == lev).sum() >= 5:
                x[f"{c}={lev}"] = (f[c] == lev).astype(float)
    return x


def cv():
    from sklearn.ensemble import HistGradientBoostingRegressor
    from sklearn.impute import SimpleImputer
    from sklearn.linear_model import Ridge
    from sklearn.model_selection import GridSearchCV, GroupKFold
    from sklearn.pipeline import make_pipeline
    from sklearn.preprocessing import StandardScaler

    d = pickle.load(open(OUT / "info_bound.pkl", "rb"))
    f, rep = d["features"], d["repeats"]
    # city residual: the FTP error left after a perfect vehicle-level term (the vehicle's own HWFET error)
    f["err_city"] = f.err_ftp - f.err_hwfet

    def within(e):
        e = np.asarray(e, float)
        return 100 * np.mean(np.abs(e) <= 5)

    def cv_predict(make_model, x, y, groups, n_splits=10, seeds=(0, 1, 2, 3, 4)):
        """Out-of-family predictions, averaged over shuffled group folds (GroupKFold on permuted labels)."""
        preds = []
        for s in seeds:
            rng = np.random.default_rng(s)
            ug = np.unique(groups)
            perm = dict(zip(ug, rng.permutation(len(ug)), strict=True))
            g = np.array([perm[v] for v in groups])
            p = np.full(len(y), np.nan)
            for tr, te in GroupKFold(n_splits=n_splits).split(x, y, g):
                m = make_model(g[tr])
                if isinstance(m, GridSearchCV):
                    m.fit(x[tr], y[tr], groups=g[tr])
                else:
                    m.fit(x[tr], y[tr])
                p[te] = m.predict(x[te])
            preds.append(p)
        return np.array(preds)  # seeds x n

    def ridge(_g):
        pipe = make_pipeline(SimpleImputer(strategy="median"), StandardScaler(), Ridge())
        return GridSearchCV(pipe, {"ridge__alpha": [1, 3, 10, 30, 100, 300, 1000, 3000, 10000]}, cv=GroupKFold(5),
                            scoring="neg_mean_absolute_error")

    def hgb(_g):
        return HistGradientBoostingRegressor(loss="absolute_error", learning_rate=0.03, max_iter=200, max_depth=3,
                                             min_samples_leaf=20, l2_regularization=10.0, random_state=0)

    def hgb_sq(_g):
        return HistGradientBoostingRegressor(loss="squared_error", learning_rate=0.03, max_iter=150, max_depth=2,
                                             min_samples_leaf=25, l2_regularization=10.0, random_state=0)

    if "--robust" in sys.argv:
        robust(f, cv_predict, within)
        return
    lines = []
    print("| target | n | families | as is | CV shift only (median) | ridge, physical | ridge, + make | boosting (abs) | boosting (sq) | ridge in-sample | ridge on HWFET error (CV) | oracle: minus own HWFET error |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for tgt in ("ftp", "cold_ftp", "hwfet", "city", "bag2", "bag3", "cold_bag1"):
        ok = f[f"err_{tgt}"].notna().to_numpy()
        ff = f[ok].reset_index(drop=True)
        y = ff[f"err_{tgt}"].to_numpy(float)
        g = ff.family.to_numpy()
        xp = design(ff, with_make=False)
        if tgt.startswith("cold"):
            xp["cold_premium"] = ff.cold_premium.fillna(0).astype(float)
        xm = design(ff, with_make=True)
        if tgt.startswith("cold"):
            xm["cold_premium"] = xp["cold_premium"]
        nsp = min(10, len(np.unique(g)))
        res = {"as is": within(y)}
        # shift only: a fleet-wide constant (median of the training folds)
        class Med:
            def fit(self, x, yy):
                self.m = np.median(yy)
                return self

            def predict(self, x):
                return np.full(len(x), self.m)
        pm = cv_predict(lambda _g: Med(), xp.to_numpy(), y, g, nsp)
        res["shift"] = np.mean([within(y - p) for p in pm])
        for key, mk, x in (("ridge", ridge, xp), ("ridge+make", ridge, xm), ("hgb", hgb, xp), ("hgb_sq", hgb_sq, xp)):
            p = cv_predict(mk, x.to_numpy(), y, g, nsp, seeds=(0, 1, 2) if key.startswith("hgb") else (0, 1, 2, 3, 4))
            res[key] = np.mean([within(y - q) for q in p])
            res[key + "_sd"] = np.std([within(y - q) for q in p])
        m = ridge(None).fit(xp.to_numpy(), y, groups=g)
        res["ridge_in"] = within(y - m.predict(xp.to_numpy()))
        alpha = m.best_params_["ridge__alpha"]
        # the same vehicle's own HWFET error as the predictor (vehicle-level term)
        yh = (ff.sib_err_ftp if tgt.startswith("cold") else ff.err_hwfet).to_numpy(float)
        if tgt not in ("hwfet", "city"):
            okh = np.isfinite(yh)
            ph = cv_predict(lambda _g: make_pipeline(StandardScaler(), Ridge(alpha=1.0)), np.c_[yh[okh]], y[okh], g[okh],
                            min(nsp, len(np.unique(g[okh]))))
            res["hw_cv"] = np.mean([within(y[okh] - q) for q in ph])
            res["oracle"] = within(y[okh] - yh[okh])
            res["n_or"] = int(okh.sum())
            res["as_is_or"] = within(y[okh])
        else:
            res["hw_cv"] = res["oracle"] = math.nan
        print(f"| {tgt} | {len(y)} | {len(np.unique(g))} | {res['as is']:.1f} | {res['shift']:.1f} | {res['ridge']:.1f} +- {res['ridge_sd']:.1f} "
              f"| {res['ridge+make']:.1f} +- {res['ridge+make_sd']:.1f} | {res['hgb']:.1f} +- {res['hgb_sd']:.1f} | {res['hgb_sq']:.1f} +- {res['hgb_sq_sd']:.1f} "
              f"| {res['ridge_in']:.1f} (alpha {alpha}) | {res['hw_cv']:.1f} | {res['oracle']:.1f} (n {res.get('n_or', 0)}, as is {res.get('as_is_or', math.nan):.1f}) |", flush=True)
        if tgt in ("ftp", "cold_ftp"):
            coef = pd.Series(m.best_estimator_[-1].coef_, index=xp.columns).sort_values(key=np.abs, ascending=False)
            lines.append(f"{tgt}: ridge (alpha {alpha}) top standardised coefficients [%-points per sd]: " +
                         ", ".join(f"{k} {v:+.2f}" for k, v in coef.head(8).items()))
            pcv = cv_predict(ridge, xp.to_numpy(), y, g, nsp, seeds=(0,))[0]
            r2 = 1 - np.mean((y - pcv) ** 2) / np.var(y)
            lines.append(f"{tgt}: CV R2 (ridge, physical) {r2:.2f}; sd of error {np.std(y):.2f} -> residual {np.std(y - pcv):.2f}")
    print("\n".join(lines))
    noise(rep, f)


def robust(f, cv_predict, within):
    """Huber regression (a robust loss, closer to the within-5 % objective than least squares)."""
    from sklearn.impute import SimpleImputer
    from sklearn.linear_model import HuberRegressor
    from sklearn.pipeline import make_pipeline
    from sklearn.preprocessing import StandardScaler

    print("| target | epsilon | alpha | as is | Huber, physical (CV) | Huber, + make (CV) |")
    print("|---|---:|---:|---:|---:|---:|")
    for tgt in ("ftp", "cold_ftp", "hwfet"):
        ff = f[f[f"err_{tgt}"].notna()].reset_index(drop=True)
        y = ff[f"err_{tgt}"].to_numpy(float)
        g = ff.family.to_numpy()
        xs = {m: design(ff, with_make=m) for m in (False, True)}
        if tgt.startswith("cold"):
            for x in xs.values():
                x["cold_premium"] = ff.cold_premium.fillna(0).astype(float)
        for eps in (1.1, 1.35):
            for alpha in ((10.0, 100.0) if tgt.startswith("cold") else (1.0, 10.0, 100.0, 300.0, 1000.0)):
                def mk(_g, eps=eps, alpha=alpha):
                    return make_pipeline(SimpleImputer(strategy="median"), StandardScaler(),
                                         HuberRegressor(epsilon=eps, alpha=alpha, max_iter=2000))
                r = [np.mean([within(y - q) for q in cv_predict(mk, xs[m].to_numpy(), y, g, min(10, len(np.unique(g))), seeds=(0, 1, 2))])
                     for m in (False, True)]
                print(f"| {tgt} | {eps} | {alpha:g} | {within(y):.1f} | {r[0]:.1f} | {r[1]:.1f} |", flush=True)


def noise(rep: pd.DataFrame, f: pd.DataFrame):
    """Test-to-test spread of repeated FTP tests of one configuration; the share a perfect model would get."""
    print("\n## noise floor (fit half, conventional, repeated 22 degC FTP tests of one configuration)")
    rep = rep.drop_duplicates(["name", "test_number"])  # the list repeats some tests on several rows
    n_by = rep.groupby("name").size()
    print(f"vehicles with 1 / 2 / 3+ distinct FTP tests: {(n_by == 1).sum()} / {(n_by == 2).sum()} / {(n_by >= 3).sum()}")
    multi = rep[rep.name.isin(n_by[n_by > 1].index)]
    for col in ("fe", "fe_eer"):
        g = multi.groupby("name")[col]
        spread = g.agg(lambda s: 100 * math.log(s.max() / s.min()))
        dev = g.transform(lambda s: np.log(s) - np.log(s).mean())
        dof = int((g.size() - 1).sum())
        sigma_all = math.sqrt(float((dev ** 2).sum()) / dof) * 100
        keep = spread[spread <= 10].index  # > 10 %: tests in different drive modes (G70, Elantra N), not repeats
        dk = dev[multi.name.isin(keep)]
        dofk = int((g.size()[keep] - 1).sum())
        sigma = math.sqrt(float((dk ** 2).sum()) / dofk) * 100
        print(f"{col}: {len(spread)} vehicles; |ln FE max/min| median {spread.median():.2f} %, p90 {spread.quantile(0.9):.2f} %, "
              f"max {spread.max():.2f} %; pooled sd {sigma_all:.2f} % (all, {dof} dof), {sigma:.2f} % "
              f"(without the {len(spread) - len(keep)} vehicles > 10 % apart, {dofk} dof)")
        ns = n_by.reindex(f.name[f.err_ftp.notna()]).fillna(1).to_numpy()
        rng = np.random.default_rng(0)
        for sg, lab in ((sigma, "repeats"), (2 * sigma, "2 x repeats (lab-to-lab, vehicle-to-vehicle)")):
            sims = [100 * np.mean(np.abs(rng.normal(0, sg / np.sqrt(ns))) <= 5) for _ in range(500)]
            print(f"  perfect model, test sd {sg:.2f} % ({lab}), measured = mean of the vehicle's n tests: {np.mean(sims):.1f} % within 5 %")
    print("vehicles > 10 % apart:", ", ".join(spread[spread > 10].index))
    # configurations whose model inputs are identical (same prediction by any model of these fields)
    key = ["rated_kw", "displacement_l", "etw_kg", "a_lbf", "b_lbf_per_mph", "c_lbf_per_mph2", "trans_code", "gears", "drive_code"]
    w = f[f.err_ftp.notna()].copy()
    w[key[:6]] = w[key[:6]].round(3)
    tw = w.groupby(key).filter(lambda x: len(x) > 1)
    if len(tw):
        gi = tw.groupby(key).err_ftp
        dev = gi.transform(lambda s: s - s.mean())
        dof = int((gi.size() - 1).sum())
        sd = math.sqrt(float((dev ** 2).sum()) / dof)
        print(f"identical-input twins: {len(tw)} vehicles in {gi.ngroups} groups; pooled sd of the FTP error within a group "
              f"{sd:.2f} %-points ({dof} dof); |difference| median {gi.agg(lambda s: s.max() - s.min()).median():.2f}")
        # a model of these fields predicts one value per group: at best the group's centre; a member
        # is within 5 % of it when |e - centre| <= 5 (centre = the midrange, the best one value for pairs)
        mid = gi.transform(lambda s: (s.max() + s.min()) / 2)
        print(f"  best one value per group (midrange): {100 * np.mean(np.abs(tw.err_ftp - mid) <= 5):.1f} % of the twins within 5 %; "
              f"groups whose spread exceeds 10 points: {int((gi.agg(lambda s: s.max() - s.min()) > 10).sum())}")


if __name__ == "__main__":
    {"export": export, "cv": cv}[sys.argv[1]]()
