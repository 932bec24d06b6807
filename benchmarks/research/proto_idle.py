"""Prototype H: idle fuel that scales with displacement (fit half chooses the exponent).

    PYTHONPATH=. python benchmarks/research/proto_idle.py run    # EXTENDED FTPs of every conventional vehicle, idle split
    PYTHONPATH=. python benchmarks/research/proto_idle.py eval   # shares vs the exponent beta

A warm engine idling burns its friction at idle speed, which grows with swept volume (a 2 L
four idles at ~0.6 L/h, a 5 L V8 at ~1.5 L/h).  FASTSim's idle fuel is the accessory load over
the map's efficiency at that output fraction: it depends on rated power, not displacement
(plus the small offset of ``friction_vehicle``).  The fit half's city error (FTP minus HWFET)
falls with displacement at fixed power (regression: -6.7 %-points per standard deviation of
displacement, +4.6 per sd of log power-to-weight, -4.9 per sd of log hp/L), a city-only
residual the HWFET (no idling) does not share.  Variant: every stopped step with the engine on
gets ``F_idle,i = F_ref (Vd_i / Vd_ref)^beta`` times the model's own cold-to-warm ratio of that
step (so the cold start keeps its eq. 20 penalty), with ``F_ref`` and ``Vd_ref`` the fit half's
median model warm idle fuel and displacement (the fleet's mean idle fuel stays, so the maps need
no refit to first order).  Post-processing of the EXTENDED runs with the shipped values.
Scratch code for docs/decisions/epa-prototypes-not-shipped.md.
"""
from __future__ import annotations

import math
import pickle
import sys
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd

from fastsim_panel import epa, units
from fastsim_panel.epa.ftp import _ftp75_run, ftp_bag_windows

OUT = Path(tempfile.gettempdir()) / "fr"


def run():
    fleet = epa.build_fleet(epa.read_test_cars(), exclude=tuple(epa.FLEET_PARTS))
    cycles = epa.ftp.load_procedure_cycles()
    t = fleet.tests.reset_index(drop=True)
    recs = []
    for i, row in t.iterrows():
        if row.powertrain != "Conv" or not (math.isfinite(row.meas_ftp) or math.isfinite(row.get("meas_cold_ftp", math.nan))):
            continue
        veh = fleet.vehicles[i]
        v0 = epa.road_load.matched_road_load_vehicle(veh, row.to_dict(), cycles)
        v = epa.engine_map.extended_vehicle(v0, row.trans_group, row.gears, epa.fitted.DEFAULT_TRANS_MAPS, epa.DEFAULT_TRANS_MODEL,
                                 row.displacement_l, epa.fitted.DEFAULT_FRICTION_KW_PER_L)
        p = epa.cold_start.engine_thermal_params(veh, row.displacement_l, epa.fitted.DEFAULT_COLD_START_STRENGTH)
        losses = epa.ColdLosses(epa.fitted.DEFAULT_COLD_ENGINE_KW_PER_L, epa.fitted.DEFAULT_COLD_DRIVETRAIN, float(row.displacement_l))
        rec = {"name": row["name"], "split": row.split, "vd": float(row.displacement_l)}
        for pre, cond in (("", dict(thermal=True, ambient_temp_c=22.0, init_temp_c=22.0, thermal_params=p)),
                          ("cold_", epa.cold_start.cold_ftp_conditions(p))):
            if not math.isfinite(row.get(f"meas_{pre}ftp", math.nan)):
                continue
            base, eng, drv = epa.ftp.ftp75_cold_terms(v, cycles, float(row.displacement_l), **cond)
            res, fuel_kw, _ = _ftp75_run(v, cycles, True, 0.0, **cond)
            tt = np.asarray(res.time_s, float)
            dt_h = np.diff(tt, prepend=tt[0]) / units.S_PER_H
            idle = (np.asarray(res.speed_mps) == 0.0) & (fuel_kw > 0)
            wins = ftp_bag_windows(tt, cycles.udds_end_s)
            fuel = [base.bag_fuel_kwh[b] + losses.engine_kw_per_l * eng[b] + losses.drivetrain * drv[b] for b in range(3)]
            rec[f"{pre}fuel"] = fuel
            rec[f"{pre}idle"] = [float((fuel_kw * dt_h)[m & idle].sum()) for m in wins]
            rec[f"{pre}dist"] = list(base.bag_dist_mi)
            if pre == "":  # warm idle fuel power: median of bag 3's idle steps
                m3 = wins[2] & idle
                rec["warm_idle_kw"] = float(np.median(fuel_kw[m3])) if m3.any() else math.nan
        recs.append(rec)
    with open(OUT / "idle.pkl", "wb") as f:
        pickle.dump({"recs": recs, "tests": t}, f)


def evaluate():
    d = pickle.load(open(OUT / "idle.pkl", "rb"))
    recs, t = d["recs"], d["tests"].set_index("name")
    df = pd.DataFrame(recs).set_index("name")
    fit = df.split == "fit"
    vd_ref = float(df.vd[fit].median())
    f_ref = float(df.warm_idle_kw[fit].median())
    print(f"Vd_ref {vd_ref:.2f} L, F_ref {f_ref:.2f} kW; corr(warm idle kW, Vd) fit {df.warm_idle_kw[fit].corr(df.vd[fit]):+.2f}")
    print("| beta | fit FTP | fit bag1 | fit bag2 | fit bag3 | fit 20F | holdout FTP | holdout 20F | median idle share of FTP fuel |")
    for beta in (None, 0.0, 0.25, 0.5, 0.75, 1.0, 1.25):  # None: the model as shipped
        out = []
        for n, r in df.iterrows():
            ratio = (f_ref * (r.vd / vd_ref) ** beta / r.warm_idle_kw
                     if beta is not None and r.warm_idle_kw > 0 else 1.0)
            o = {"name": n, "split": r.split}
            for pre in ("", "cold_"):
                if not isinstance(r.get(f"{pre}fuel"), list):
                    continue
                fuel = [f + (ratio - 1.0) * i for f, i in zip(r[f"{pre}fuel"], r[f"{pre}idle"], strict=True)]
                mpg = [dd / (f / units.KWH_PER_GGE) for dd, f in zip(r[f"{pre}dist"], fuel, strict=True)]
                ftp = epa.ftp_weighted_fe(*mpg, r[f"{pre}dist"][0], r[f"{pre}dist"][1])
                o[f"{pre}ftp"] = 100 * (t.loc[n, f"meas_{pre}ftp"] / ftp - 1)
                for b in range(3):
                    o[f"{pre}bag{b + 1}"] = 100 * (t.loc[n, f"meas_{pre}bag{b + 1}"] / mpg[b] - 1)
                if pre == "":
                    o["idle_share"] = sum(i * ratio for i in r.idle) / sum(fuel)
            out.append(o)
        x = pd.DataFrame(out)

        def sh(s, c):
            e = s[c].dropna() if c in s else pd.Series(dtype=float)
            return 100 * np.mean(np.abs(e) <= 5) if len(e) else math.nan
        f, h = x[x.split == "fit"], x[x.split == "holdout"]
        print(f"| {'shipped' if beta is None else beta} | {sh(f, 'ftp'):.1f} | {sh(f, 'bag1'):.1f} | {sh(f, 'bag2'):.1f} | {sh(f, 'bag3'):.1f} | "
              f"{sh(f, 'cold_ftp'):.1f} | {sh(h, 'ftp'):.1f} | {sh(h, 'cold_ftp'):.1f} | {f.idle_share.median():.3f} |")


if __name__ == "__main__":
    run() if sys.argv[1] == "run" else evaluate()
