"""Prototype G: a two-term road load that does the coast-down polynomial's work on the schedules.

    PYTHONPATH=. python benchmarks/research/proto_roadload.py      # needs $TMPDIR/fr/base.pkl (harness.py)

FASTSim's road load has no linear term; ``epa.road_load.road_load_to_drag_rr`` projects A + B v + C v^2 on
{1, v^2} with uniform weight over 0-80 mph.  Over the UDDS hot bag / bag 2 / HWFET the tractive
energy (road load + inertia, positive part, ETW) of that fit differs from the polynomial's by
-2.9 .. +1.9 %.  Offline estimate: each vehicle's modelled fuel per bag scaled by
``1 / (1 + s dE)`` (s = the tractive share of the fuel, dE the relative energy error of the fit),
i.e. the fuel of a vehicle whose road load does the exact work on each schedule.  Fit half only.
"""
from __future__ import annotations

import pickle
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd

from fastsim_panel import epa
from fastsim_panel.epa.drive_quality import _schedules
from fastsim_panel.epa.drive_quality import schedule_tractive_energy_kwh_per_mi as ce

OUT = Path(tempfile.gettempdir()) / "fr"
BAG_MI = (3.591, 3.859, 3.591)


def two_term(a, b, c, vmax=80.0):
    mm = [vmax**k / (k + 1) for k in range(5)]
    ef = a + b * mm[1] + c * mm[2]
    efv2 = a * mm[2] + b * mm[3] + c * mm[4]
    det = mm[4] - mm[2] ** 2
    return (mm[4] * ef - mm[2] * efv2) / det, (efv2 - mm[2] * ef) / det


def main():
    S = _schedules()
    d = pickle.load(open(OUT / "base.pkl", "rb"))
    rows, tests = d["rows"], d["tests"]
    t = tests[tests.powertrain == "Conv"].set_index("name")
    conv = rows[rows.powertrain == "Conv"]
    mod = conv.pivot_table(index="name", columns="procedure", values="modelled_mpgge", aggfunc="first")
    meas = conv.pivot_table(index="name", columns="procedure", values="measured_mpgge", aggfunc="first")
    rec = {}
    for n, row in t.iterrows():
        a2, c2 = two_term(row.a_lbf, row.b_lbf_per_mph, row.c_lbf_per_mph2)
        r = {}
        for k, cyc in (("bag13", S["bag1"]), ("bag2", S["bag2"]), ("hwfet", S["hwfet"]), ("us06", S["us06"]), ("udds", S["udds"])):
            e1 = ce(cyc, row.a_lbf, row.b_lbf_per_mph, row.c_lbf_per_mph2, row.etw_lb)
            r[k] = (ce(cyc, a2, 0.0, c2, row.etw_lb) / e1 - 1.0, e1)
        rec[n] = r
    out = []
    for n in mod.index.intersection(t.index):
        r = rec[n]
        new = {}
        for proc, key in (("bag1", "bag13"), ("bag2", "bag2"), ("bag3", "bag13"), ("hwfet", "hwfet"), ("us06", "us06")):
            mpg = mod.loc[n, proc]
            if not np.isfinite(mpg):
                new[proc] = np.nan
                continue
            s = epa.drive_quality.tractive_share(r[key][1], mpg)
            new[proc] = mpg * (1.0 + s * r[key][0])  # less fuel where the fit did too much work
        ftp = epa.ftp_weighted_fe(new["bag1"], new["bag2"], new["bag3"], BAG_MI[0], BAG_MI[1])
        if not np.isfinite(ftp):  # no bags: the whole FTP as a UDDS
            mpg = mod.loc[n, "ftp"]
            ftp = mpg * (1.0 + epa.drive_quality.tractive_share(r["udds"][1], mpg) * r["udds"][0])
        new["ftp"] = ftp
        out.append({"name": n, "split": t.loc[n, "split"],
                    **{f"old_{p}": 100 * (meas.loc[n, p] / mod.loc[n, p] - 1) for p in ("ftp", "hwfet", "bag2", "bag3")},
                    **{f"new_{p}": 100 * (meas.loc[n, p] / new[p] - 1) for p in ("ftp", "hwfet", "bag2", "bag3")}})
    x = pd.DataFrame(out)
    for split in ("fit",):
        s = x[x.split == split]
        for p in ("ftp", "hwfet", "bag2", "bag3"):
            for v in ("old", "new"):
                e = s[f"{v}_{p}"].dropna()
                # centre on the median as a map refit would
                print(split, p, v, len(e), f"{100 * np.mean(np.abs(e) <= 5):.1f}",
                      f"centred {100 * np.mean(np.abs(e - e.median() + s[f'old_{p}'].dropna().median()) <= 5):.1f}",
                      f"median {e.median():+.2f}")


if __name__ == "__main__":
    main()
