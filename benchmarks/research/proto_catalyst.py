"""Prototype F: catalyst light-off fuel proportional to rated power (fit half only).

    PYTHONPATH=. python benchmarks/research/proto_catalyst.py run K A   # EXTENDED rows at eq.20 strength K, drivetrain A
    PYTHONPATH=. python benchmarks/research/proto_catalyst.py eval      # grid of kappa on the cached runs

Measured bag 3 / bag 1 (22 degC FTP) rises with power-to-weight on the fit half (median 1.13
in the lowest fifth to 1.20 in the highest) while EXTENDED's stays at 1.14-1.15: the eq. 20
penalty and the cold losses scale with displacement.  A cold catalyst is heated by retarded
spark / rich running until light-off; its mass scales with the exhaust flow at rated power, so
the extra fuel energy of a cold start is taken as ``E = kappa P_rated (T_lo - T_soak) /
(T_lo - 22 degC)`` [kWh], all in bag 1 (bag 3 starts with a catalyst still above light-off
after the 10-minute soak), T_lo = 300 degC.  Post-processing on the bag fuel of cached runs;
kappa with the eq. 20 strength chosen on the fit half.  Scratch code for docs/decisions/epa-prototypes-not-shipped.md.
"""
from __future__ import annotations

import pickle
import sys
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd

from fastsim_panel import epa, units

OUT = Path(tempfile.gettempdir()) / "fr"
T_LO_C = 300.0
BAG_MI = (3.591, 3.859, 3.591)


def run(k: float, a: float):
    fleet = epa.build_fleet(epa.read_test_cars(), exclude=tuple(epa.FLEET_PARTS))
    rows, _ = epa.validate_fleet(fleet.vehicles, fleet.tests, physics=(epa.Physics.EXTENDED,), progress=False,
                                 cold_start_strength=k, cold_losses=(0.0, a))
    OUT.mkdir(exist_ok=True)
    with open(OUT / f"cat_{k:g}_{a:g}.pkl", "wb") as f:
        pickle.dump({"rows": rows, "tests": fleet.tests}, f)


def with_catalyst(rows: pd.DataFrame, tests: pd.DataFrame, kappa_kwh_per_kw: float) -> pd.DataFrame:
    """Rows with the light-off fuel added to bag 1 (22 degC) and cold bag 1 (20 degF), FTPs re-weighted."""
    conv = rows[rows.powertrain == "Conv"]
    mod = conv.pivot_table(index="name", columns="procedure", values="modelled_mpgge", aggfunc="first")
    meas = conv.pivot_table(index="name", columns="procedure", values="measured_mpgge", aggfunc="first")
    t = tests.set_index("name")
    kw = t.loc[mod.index, "rated_hp"].astype(float) * 0.745699872
    out = {}
    for pre, soak_c in (("", 22.0), ("cold_", -6.7)):
        e_gge = kappa_kwh_per_kw * kw * (T_LO_C - soak_c) / (T_LO_C - 22.0) / units.KWH_PER_GGE
        b1 = BAG_MI[0] / (BAG_MI[0] / mod[f"{pre}bag1"] + e_gge)
        ftp = pd.Series([epa.ftp_weighted_fe(x, y, z, BAG_MI[0], BAG_MI[1])
                         for x, y, z in zip(b1, mod[f"{pre}bag2"], mod[f"{pre}bag3"], strict=True)], index=mod.index)
        # vehicles without bags keep their FTP
        ftp = ftp.where(np.isfinite(ftp), mod[f"{pre}ftp"])
        out[f"{pre}bag1"] = b1
        out[f"{pre}ftp"] = ftp
    res = []
    for proc in ("ftp", "bag1", "cold_ftp", "cold_bag1"):
        e = 100.0 * (meas[proc] / out[proc].reindex(meas.index) - 1.0)
        res.append(e.rename(proc))
    for proc in ("bag2", "bag3", "hwfet", "cold_bag2", "cold_bag3"):
        res.append((100.0 * (meas[proc] / mod[proc] - 1.0)).rename(proc))
    df = pd.concat(res, axis=1)
    df["split"] = t.loc[df.index, "split"]
    df["ratio_meas"] = meas["bag3"] / meas["bag1"]
    df["ratio_mod"] = mod["bag3"] / out["bag1"]
    df["pw"] = t.loc[df.index, "rated_hp"] / t.loc[df.index, "etw_lb"]
    return df


def share(e):
    e = np.asarray(e, float)
    e = e[np.isfinite(e)]
    return 100.0 * np.mean(np.abs(e) <= 5.0)


def evaluate():
    print("| k | a | kappa kWh/kW | fit FTP | fit bag1 | fit 20F | fit 20F bag1 | fit ratio med mod/meas | corr(pw, ratio err) | holdout FTP | holdout 20F |")
    for p in sorted(OUT.glob("cat_*.pkl")):
        d = pickle.load(open(p, "rb"))
        _, k, a = p.stem.split("_")
        for kappa in (0.0, 0.0005, 0.001, 0.0015, 0.002, 0.003, 0.004):
            df = with_catalyst(d["rows"], d["tests"], kappa)
            f, h = df[df.split == "fit"], df[df.split == "holdout"]
            rr = (f.ratio_mod / f.ratio_meas - 1).dropna()
            c = np.corrcoef(f.loc[rr.index, "pw"], rr)[0, 1]
            print(f"| {k} | {a} | {kappa:g} | {share(f.ftp):.1f} | {share(f.bag1):.1f} | {share(f.cold_ftp):.1f} | "
                  f"{share(f.cold_bag1):.1f} | {f.ratio_mod.median():.3f}/{f.ratio_meas.median():.3f} | {c:+.2f} | "
                  f"{share(h.ftp):.1f} | {share(h.cold_ftp):.1f} |")


if __name__ == "__main__":
    if sys.argv[1] in ("joint", "start"):
        pass
    elif sys.argv[1] == "run":
        run(float(sys.argv[2]), float(sys.argv[3]))
    else:
        evaluate()


def _bag_fuel(rows: pd.DataFrame) -> pd.DataFrame:
    """Modelled fuel per bag [gge] of the conventional vehicles (22 degC and 20 degF FTP bags)."""
    conv = rows[rows.powertrain == "Conv"]
    mod = conv.pivot_table(index="name", columns="procedure", values="modelled_mpgge", aggfunc="first")
    out = pd.DataFrame(index=mod.index)
    for pre in ("", "cold_"):
        for b in (1, 2, 3):
            out[f"{pre}bag{b}"] = BAG_MI[b - 1] / mod[f"{pre}bag{b}"]
    return out


def joint():
    """The package's cold fit with a third, catalyst column: k from the 22 degC bag 3 / bag 1
    median, (a, kappa) by non-negative least squares on the 20 degF bags' relative fuel; the runs
    are combined linearly: F(k, a) = F0 + (k / k1) (F(k1, 0) - F0) + a D, D = (F(k1, a1) - F(k1, 0)) / a1."""
    from scipy.optimize import brentq, nnls

    load = lambda tag: pickle.load(open(OUT / f"cat_{tag}.pkl", "rb"))  # noqa: E731
    d_full, d_k, d_0 = load("0.2228_0.3356"), load("0.2228_0"), load("1e-06_0")
    k1, a1 = 0.2228, 0.3356
    tests = d_full["tests"].set_index("name")
    F_full, F_k, F_0 = _bag_fuel(d_full["rows"]), _bag_fuel(d_k["rows"]), _bag_fuel(d_0["rows"])
    D = (F_full - F_k) / a1
    K = (F_k - F_0) / k1
    conv = d_full["rows"][d_full["rows"].powertrain == "Conv"]
    meas = conv.pivot_table(index="name", columns="procedure", values="measured_mpgge", aggfunc="first")
    M = pd.DataFrame({c: BAG_MI[int(c[-1]) - 1] / meas[c] for c in F_full.columns})
    kw = tests.loc[F_full.index, "rated_hp"].astype(float) * 0.745699872
    cat = {pre: kw * (T_LO_C - s) / (T_LO_C - 22.0) / units.KWH_PER_GGE for pre, s in (("", 22.0), ("cold_", -6.7))}
    fit = tests.loc[F_full.index, "split"] == "fit"

    def bags(k, a, kappa):
        F = F_0 + k * K + a * D
        F["bag1"] = F["bag1"] + kappa * cat[""]
        F["cold_bag1"] = F["cold_bag1"] + kappa * cat["cold_"]
        return F

    def k_for(a, kappa):
        ok = fit & M.bag1.notna() & M.bag3.notna() & F_0.bag1.notna()
        target = float((M.bag1[ok] / M.bag3[ok]).median())  # fuel ratio bag1/bag3 = FE bag3/bag1

        def g(k):
            F = bags(k, a, kappa)
            return float((F.bag1[ok] / F.bag3[ok]).median()) - target
        try:
            return brentq(g, 1e-6, 1.5)
        except ValueError:
            return 1e-6

    def amps(k):
        F = bags(k, 0.0, 0.0)
        ok = fit & M.cold_bag1.notna() & M.cold_bag2.notna() & M.cold_bag3.notna() & F.cold_bag1.notna()
        A, b = [], []
        for n in ok[ok].index:
            for j in (1, 2, 3):
                c = f"cold_bag{j}"
                A.append((D.loc[n, c] / M.loc[n, c], (cat["cold_"][n] if j == 1 else 0.0) / M.loc[n, c]))
                b.append(1.0 - F.loc[n, c] / M.loc[n, c])
        x, _ = nnls(np.array(A), np.array(b))
        return float(x[0]), float(x[1])

    def report(k, a, kappa, label):
        F = bags(k, a, kappa)
        res = {}
        for pre in ("", "cold_"):
            mpg = {j: BAG_MI[j - 1] / F[f"{pre}bag{j}"] for j in (1, 2, 3)}
            ftp = pd.Series([epa.ftp_weighted_fe(x, y, z, BAG_MI[0], BAG_MI[1])
                             for x, y, z in zip(mpg[1], mpg[2], mpg[3], strict=True)], index=F.index)
            res[pre + "ftp"] = 100 * (meas[pre + "ftp"].reindex(F.index) / ftp - 1)
            for j in (1, 2, 3):
                res[f"{pre}bag{j}"] = 100 * (M[f"{pre}bag{j}"] / F[f"{pre}bag{j}"] - 1) * -1  # fuel error -> FE error sign
        df = pd.DataFrame(res)
        # error = FE_meas / FE_mod - 1 = F_mod / F_meas - 1 for the bags
        for pre in ("", "cold_"):
            for j in (1, 2, 3):
                df[f"{pre}bag{j}"] = 100 * (F[f"{pre}bag{j}"] / M[f"{pre}bag{j}"] - 1)
        cells = []
        for split in ("fit", "holdout"):
            s = df[tests.loc[df.index, "split"] == split]
            cells += [f"{share(s[p]):.1f}" for p in ("ftp", "bag1", "bag2", "bag3", "cold_ftp", "cold_bag1")]
        print(f"| {label} | {k:.3f} | {a:.3f} | {kappa:.5f} | " + " | ".join(cells) + " |")

    print("| variant | k | a | kappa kWh/kW | fit FTP | fit bag1 | fit bag2 | fit bag3 | fit 20F | fit 20F bag1 | "
          "holdout FTP | holdout bag1 | holdout bag2 | holdout bag3 | holdout 20F | holdout 20F bag1 |")
    report(k1, a1, 0.0, "shipped (check of the linear combination)")
    for with_cat in (False, True):
        k, (a, kappa) = k1, (a1, 0.0)
        for _ in range(8):
            a, kappa = amps(k)
            if not with_cat:
                a = amps_nocat(k, F_0, K, D, M, fit)
                kappa = 0.0
            k = k_for(a, kappa)
        report(k, a, kappa, "refit, with catalyst" if with_cat else "refit, no catalyst")
    for kappa in (0.0005, 0.001, 0.0015, 0.002):
        k = k_for(a1, kappa)
        report(k, a1, kappa, "kappa fixed, k refit, a shipped")


def amps_nocat(k, F_0, K, D, M, fit):
    F = F_0 + k * K
    ok = fit & M.cold_bag1.notna() & M.cold_bag2.notna() & M.cold_bag3.notna() & F.cold_bag1.notna()
    num = den = 0.0
    for n in ok[ok].index:
        for j in (1, 2, 3):
            c = f"cold_bag{j}"
            x = D.loc[n, c] / M.loc[n, c]
            y = 1.0 - F.loc[n, c] / M.loc[n, c]
            num += x * y
            den += x * x
    return max(num / den, 0.0)


if __name__ == "__main__" and sys.argv[1] == "joint":
    joint()


def start_fuel():
    """Variant: a start fuel ~ rated power in bag 1 (cold) and in bag 3 (hot start after the
    10-minute soak), kappa1 and kappa3 [kWh per kW rated]; k refitted to the 22 degC median
    ratio, a as shipped; fit-half shares (linear combination of the cached runs)."""
    from scipy.optimize import brentq

    load = lambda tag: pickle.load(open(OUT / f"cat_{tag}.pkl", "rb"))  # noqa: E731
    d_full, d_k, d_0 = load("0.2228_0.3356"), load("0.2228_0"), load("1e-06_0")
    k1, a1 = 0.2228, 0.3356
    tests = d_full["tests"].set_index("name")
    F_full, F_k, F_0 = _bag_fuel(d_full["rows"]), _bag_fuel(d_k["rows"]), _bag_fuel(d_0["rows"])
    D, K = (F_full - F_k) / a1, (F_k - F_0) / k1
    conv = d_full["rows"][d_full["rows"].powertrain == "Conv"]
    meas = conv.pivot_table(index="name", columns="procedure", values="measured_mpgge", aggfunc="first")
    M = pd.DataFrame({c: BAG_MI[int(c[-1]) - 1] / meas[c] for c in F_full.columns})
    kw_gge = tests.loc[F_full.index, "rated_hp"].astype(float) * 0.745699872 / units.KWH_PER_GGE
    split = tests.loc[F_full.index, "split"]
    fit = split == "fit"

    def bags(k, k1_, k3_):
        F = F_0 + k * K + a1 * D
        F["bag1"] += k1_ * kw_gge
        F["bag3"] += k3_ * kw_gge
        F["cold_bag1"] += k1_ * kw_gge * (T_LO_C + 6.7) / (T_LO_C - 22.0)
        F["cold_bag3"] += k3_ * kw_gge
        return F

    ok = fit & M.bag1.notna() & M.bag3.notna() & F_0.bag1.notna()
    target = float((M.bag1[ok] / M.bag3[ok]).median())
    print("| kappa1 | kappa3 | k | fit FTP | fit bag1 | fit bag2 | fit bag3 | fit 20F | holdout FTP | holdout 20F |")
    for kap1 in (0.0, 0.0005, 0.001):
        for kap3 in (0.0, 0.0003, 0.0006, 0.001):
            g = lambda k, kap1=kap1, kap3=kap3: float((bags(k, kap1, kap3).bag1[ok] / bags(k, kap1, kap3).bag3[ok]).median()) - target  # noqa: E731
            try:
                k = brentq(g, 1e-6, 1.5)
            except ValueError:
                k = 1e-6
            F = bags(k, kap1, kap3)
            cells = []
            for sp in ("fit", "holdout"):
                sel = split == sp
                res = {}
                for pre in ("", "cold_"):
                    mpg = {j: BAG_MI[j - 1] / F[f"{pre}bag{j}"] for j in (1, 2, 3)}
                    ftp = pd.Series([epa.ftp_weighted_fe(x, y, z, BAG_MI[0], BAG_MI[1])
                                     for x, y, z in zip(mpg[1], mpg[2], mpg[3], strict=True)], index=F.index)
                    res[pre + "ftp"] = 100 * (meas[pre + "ftp"].reindex(F.index) / ftp - 1)
                    for j in (1, 2, 3):
                        res[f"{pre}bag{j}"] = 100 * (F[f"{pre}bag{j}"] / M[f"{pre}bag{j}"] - 1)
                df = pd.DataFrame(res)[sel]
                cols = ("ftp", "bag1", "bag2", "bag3", "cold_ftp") if sp == "fit" else ("ftp", "cold_ftp")
                cells += [f"{share(df[c]):.1f}" for c in cols]
            print(f"| {kap1:g} | {kap3:g} | {k:.3f} | " + " | ".join(cells) + " |")


if __name__ == "__main__" and sys.argv[1] == "start":
    start_fuel()
