"""Residual error of EXTENDED physics vs the list's fields (fit half only).

    python benchmarks/research/harness.py && python benchmarks/research/error_analysis.py
"""
from __future__ import annotations

import pickle
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd

from fastsim_panel import epa

OUT = Path(tempfile.gettempdir()) / "fr"


def features(tests: pd.DataFrame) -> pd.DataFrame:
    raw = pd.read_csv(epa.testlist.BUNDLED_TEST_CARS, encoding="utf-8-sig", dtype=str, keep_default_na=False)
    raw.columns = [c.strip() for c in raw.columns]
    first = tests.csv_rows.astype(str).str.split(",").str[0].astype(int) - 2
    f = tests[["name", "split", "powertrain", "trans_code", "gears", "trans_group", "drive_code", "etw_lb",
               "rated_hp", "displacement_l", "a_lbf", "b_lbf_per_mph", "c_lbf_per_mph2", "vehicle_class",
               "fuel_kind"]].copy()
    for col, name in (("N/V Ratio", "nv"), ("Axle Ratio", "axle"), ("# of Cylinders and Rotors", "cyl")):
        f[name] = pd.to_numeric(raw[col].iloc[first].to_numpy(), errors="coerce")
    f["lockup"] = raw["Transmission Lockup?"].iloc[first].to_numpy()
    f["hp_per_l"] = f.rated_hp / f.displacement_l
    f["turbo_proxy"] = f.hp_per_l > 85  # naturally aspirated gasoline engines make < ~85 hp/L
    f["hp_per_ton"] = f.rated_hp / (f.etw_lb / 2000)
    # road-load power at 50 mph per test mass (W/kg) and the B share of the force at 50 mph
    v = 50.0
    force = f.a_lbf + f.b_lbf_per_mph * v + f.c_lbf_per_mph2 * v * v
    f["rl50_w_per_kg"] = force * 4.448 * v * 0.44704 / (f.etw_lb * 0.4536)
    f["b_share50"] = f.b_lbf_per_mph * v / force
    f["a_per_ton"] = f.a_lbf / (f.etw_lb / 2000)
    f["rpm_hwy"] = f.nv * 48.3  # HWFET mean speed 48.3 mph -> engine rpm in top gear
    return f


def main():
    d = pickle.load(open(OUT / "base.pkl", "rb"))
    tests, rows = d["tests"], d["rows"]
    f = features(tests)
    e = rows.pivot_table(index="name", columns="procedure", values="error_pct", aggfunc="first")
    f = f.join(e, on="name")
    f.to_pickle(OUT / "features.pkl")
    fit = f[(f.split == "fit") & (f.powertrain == "Conv")]
    num = ["gears", "etw_lb", "rated_hp", "displacement_l", "hp_per_l", "hp_per_ton", "nv", "axle", "cyl",
           "a_lbf", "b_lbf_per_mph", "c_lbf_per_mph2", "rl50_w_per_kg", "b_share50", "a_per_ton", "rpm_hwy"]
    print("Spearman correlation of the error with numeric fields (fit half, conventional):")
    print("| field | " + " | ".join(("ftp", "bag1", "bag2", "bag3", "hwfet", "us06", "cold_ftp")) + " |")
    for c in num:
        vals = []
        for p in ("ftp", "bag1", "bag2", "bag3", "hwfet", "us06", "cold_ftp"):
            ok = fit[[c, p]].dropna()
            vals.append(f"{ok[c].rank().corr(ok[p].rank()):+.2f}" if len(ok) > 10 else "n/a")
        print(f"| {c} | " + " | ".join(vals) + " |")
    for cat in ("drive_code", "trans_group", "trans_code", "turbo_proxy", "vehicle_class", "fuel_kind", "lockup"):
        print(f"\nmedian error by {cat} (n, ftp, bag2, hwfet, cold_ftp):")
        g = fit.groupby(cat)
        print(pd.DataFrame({"n": g.size(), "ftp": g.ftp.median(), "bag2": g.bag2.median(), "hwfet": g.hwfet.median(),
                            "us06": g.us06.median(), "cold_ftp": g.cold_ftp.median()}).round(1).to_string())
    # linear model of the error on a few physical features
    X = fit[["nv", "hp_per_ton", "displacement_l", "etw_lb", "rl50_w_per_kg"]].copy()
    X["awd"] = fit.drive_code.isin(["A", "4"]).astype(float)
    X["turbo"] = fit.turbo_proxy.astype(float)
    for p in ("ftp", "hwfet"):
        ok = X.join(fit[p]).dropna()
        A = np.c_[np.ones(len(ok)), (ok[X.columns] - ok[X.columns].mean()) / ok[X.columns].std()]
        coef, *_ = np.linalg.lstsq(A, ok[p].to_numpy(), rcond=None)
        r2 = 1 - np.var(ok[p].to_numpy() - A @ coef) / np.var(ok[p].to_numpy())
        print(p, "standardised coefficients [%-points per sd]:", dict(zip(["const", *X.columns], np.round(coef, 2), strict=True)),
              f"R2={r2:.2f}")


if __name__ == "__main__":
    main()
