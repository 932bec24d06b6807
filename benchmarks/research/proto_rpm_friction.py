"""Prototype C: engine friction that depends on engine speed (FMEP(rpm), rpm from the list's N/V).

    PYTHONPATH=. python benchmarks/research/proto_rpm_friction.py run    # EXTENDED runs, per-step traces
    PYTHONPATH=. python benchmarks/research/proto_rpm_friction.py eval   # shares vs lambda / variant

The shipped friction term (``friction_vehicle``) is a constant fuel offset f (Vd - P_rated / s_ref)
while the engine runs.  Friction power is FMEP(N) Vd N / 120 (Heywood 1988, section 13.5: SI
engines, tfmep [bar] = 0.97 + 0.15 (N/1000) + 0.05 (N/1000)^2), so it grows with engine speed:
more in the 56 mph stretch and the hard accelerations of bag 1/3 and on the HWFET, less in bag 2's
slow stop-and-go.  Engine speed from the list's N/V ratio (rpm per mph in top gear) and a shift
rule: the highest gear whose rpm is at least N_min(a) = 1300 + 1200 clip(a / 1.5 m/s2, 0, 1) rpm,
gear ratios geometric between top (1) and first (spread 1 + 0.75 n_gears, at most 8); CVT: the
ratio that gives N_min (1 .. 6 x top); idle 750 rpm below 1 mph.

Fuel per running step (fuel > 0) becomes
    fuel + lambda / eta_i [Pf(N, Vd) - Pf(N_ref, P_rated / s_ref)]   ("replace": shipped f removed)
    fuel + lambda / eta_i [Pf(N, Vd) - Pf(N_ref, Vd)]                ("add_nv": shipped f kept, N/V only)
with eta_i = 0.38 (indicated efficiency), N_ref the same shift rule with the fit half's median N/V
(the engine the fraction map implicitly describes), s_ref the shipped 78.7 kW/L.  Post-processing
of the EXTENDED runs with the shipped maps; refits on the fit half, in this order: the cold
drivetrain amplitude a (least squares on the 20 degF bags, relative), then one fuel scale per map
group (median FTP+HWFET error per group as shipped: the zeroth order of the map refit; the
shipped maps' shape is kept).  Scratch code for docs/decisions/epa-prototypes-not-shipped.md.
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
from fastsim_panel.engine import simulate
from fastsim_panel.epa.ftp import _ftp75_run, ftp_bag_windows

sys.path.insert(0, str(Path(__file__).resolve().parent))
from harness import raw_extra  # noqa: E402

OUT = Path(tempfile.gettempdir()) / "fr"
ETA_I = 0.38
#: Shift rule: the lowest engine speed a gear is kept at, cruising [rpm] and its rise with the
#: acceleration (full at 1.5 m/s2) [rpm]; ``eval --shift 1100,2000`` to change.
SHIFT = {"n_base": 1300.0, "n_acc": 1200.0}
MPS_PER_MPH = 0.44704


def run():
    fleet = epa.build_fleet(epa.read_test_cars(), exclude=tuple(epa.FLEET_PARTS))
    cycles = epa.ftp.load_procedure_cycles()
    raw = raw_extra()
    t = fleet.tests.reset_index(drop=True)
    recs = []
    for i, row in t.iterrows():
        if row.powertrain != "Conv":
            continue
        have = {p: math.isfinite(row.get(f"meas_{p}", math.nan)) for p in ("ftp", "cold_ftp", "hwfet")}
        if not any(have.values()):
            continue
        veh = fleet.vehicles[i]
        v0 = epa.road_load.matched_road_load_vehicle(veh, row.to_dict(), cycles)
        v = epa.engine_map.extended_vehicle(v0, row.trans_group, row.gears, epa.fitted.DEFAULT_TRANS_MAPS, epa.DEFAULT_TRANS_MODEL,
                                 row.displacement_l, epa.fitted.DEFAULT_FRICTION_KW_PER_L)
        p = epa.cold_start.engine_thermal_params(veh, row.displacement_l, epa.fitted.DEFAULT_COLD_START_STRENGTH)
        # cold losses: the drivetrain amplitude only (the engine amplitude is shipped at 0)
        assert epa.fitted.DEFAULT_COLD_ENGINE_KW_PER_L == 0.0
        rr = raw.loc[[int(x) for x in str(row.csv_rows).split(",")]]
        nv = pd.to_numeric(rr["N/V Ratio"], errors="coerce").median()
        rec = {"name": row["name"], "split": row.split, "vd": float(row.displacement_l),
               "p_kw": float(row.rated_hp) * epa.base_vehicles.KW_PER_HP, "gears": float(row.gears), "trans_code": row.trans_code,
               "trans_group": row.trans_group, "n_v": float(nv), "fc_max_kw": float(v.fc_max_power_kw)}
        for pre, cond in (("", dict(thermal=True, ambient_temp_c=22.0, init_temp_c=22.0, thermal_params=p)),
                          ("cold_", epa.cold_start.cold_ftp_conditions(p))):
            if not have[f"{pre}ftp"]:
                continue
            base, eng, drv = epa.ftp.ftp75_cold_terms(v, cycles, float(row.displacement_l), **cond)
            res, fuel_kw, _ = _ftp75_run(v, cycles, True, 0.0, **cond)
            tt = np.asarray(res.time_s, float)
            wins = ftp_bag_windows(tt, cycles.udds_end_s)
            bag = np.full(len(tt), -1, np.int8)
            for b, m in enumerate(wins):
                bag[m] = b
            rec[f"{pre}fuel0"] = [base.bag_fuel_kwh[b] for b in range(3)]  # no cold losses
            rec[f"{pre}eng"] = [eng[b] for b in range(3)]
            rec[f"{pre}drv"] = [drv[b] for b in range(3)]
            rec[f"{pre}dist"] = list(base.bag_dist_mi)
            rec[f"{pre}trace"] = (tt.astype(np.float32), np.asarray(res.speed_mps, np.float32),
                                  np.asarray(fuel_kw, np.float32), bag)
        if have["hwfet"]:
            r = simulate(v, cycles.hwfet)
            rec["hw_mpg"] = float(r.summary.get("mpgge") or math.nan)
            rec["hw_trace"] = (np.asarray(r.time_s, np.float32), np.asarray(r.speed_mps, np.float32),
                               np.asarray(r.fuel_kw, np.float32))
        recs.append(rec)
    with open(OUT / "rpm.pkl", "wb") as f:
        pickle.dump({"recs": recs, "tests": t}, f)
    print(len(recs), "vehicles")


def engine_rpm(speed_mps, time_s, n_v, gears, cvt):
    """Engine speed [rpm] from the road speed, the top-gear N/V [rpm/mph] and the shift rule."""
    v = np.asarray(speed_mps, float)
    t = np.asarray(time_s, float)
    a = np.gradient(v, t) if len(v) > 1 else np.zeros_like(v)
    mph = v / MPS_PER_MPH
    n_min = SHIFT["n_base"] + SHIFT["n_acc"] * np.clip(a / 1.5, 0.0, 1.0)
    n_top = n_v * mph
    if cvt:
        ratio = np.clip(n_min / np.maximum(n_top, 1e-6), 1.0, 6.0)
    else:
        ng = max(int(gears) if math.isfinite(gears) and gears > 0 else 6, 2)
        spread = min(1.0 + 0.75 * ng, 8.0)
        g = spread ** (np.arange(ng) / (ng - 1))  # top gear first: 1 ... spread
        ok = n_top[:, None] * g[None, :] >= n_min[:, None]
        first_ok = np.where(ok.any(1), ok.argmax(1), ng - 1)
        ratio = g[first_ok]
    n = np.maximum(n_top * ratio, 750.0)
    return np.where(mph < 1.0, 750.0, n)


def pf_kw(n_rpm, vd_l):
    """Friction power [kW]: Heywood's SI tfmep [bar] x Vd x N / 120."""
    k = n_rpm / 1000.0
    return (0.97 + 0.15 * k + 0.05 * k * k) * vd_l * n_rpm / 1200.0


def delta_fuel(r, trace, lam, mode, nv_ref, s_ref):
    tt, v, fuel = (np.asarray(x, float) for x in trace[:3])
    on = fuel > 0
    cvt = r["trans_code"] in ("CVT", "SCV")
    nv = r["n_v"] if math.isfinite(r["n_v"]) else nv_ref
    n = engine_rpm(v, tt, nv, r["gears"], cvt)
    n_ref = engine_rpm(v, tt, nv_ref, r["gears"], cvt)
    vd_ref = r["p_kw"] / s_ref
    d_ship = epa.fitted.DEFAULT_FRICTION_KW_PER_L * (r["vd"] - r["p_kw"] / epa.fitted.REFERENCE_SPECIFIC_POWER_KW_PER_L)
    if mode == "replace":
        d = lam / ETA_I * (pf_kw(n, r["vd"]) - pf_kw(n_ref, vd_ref)) - d_ship
    else:
        d = lam / ETA_I * (pf_kw(n, r["vd"]) - pf_kw(n_ref, r["vd"]))
    d = np.maximum(d, -0.5 * fuel)  # as friction_vehicle: never below half the map's fuel
    dt_h = np.diff(tt, prepend=tt[0]) / units.S_PER_H
    return np.where(on, d, 0.0) * dt_h, n


def evaluate():
    d = pickle.load(open(OUT / "rpm.pkl", "rb"))
    recs, t = d["recs"], d["tests"].set_index("name")
    fit_recs = [r for r in recs if r["split"] == "fit"]
    nv_ref = float(np.nanmedian([r["n_v"] for r in fit_recs]))
    s_ref = epa.fitted.REFERENCE_SPECIFIC_POWER_KW_PER_L
    print(f"N/V_ref {nv_ref:.1f} rpm/mph (fit half median); eta_i {ETA_I}; s_ref {s_ref}")
    # median rpm per bag (fit half), for the record
    nb = [[], [], [], []]
    for r in fit_recs[:200]:
        if "trace" in r:
            _, n = delta_fuel(r, r["trace"], 0.0, "add_nv", nv_ref, s_ref)
            on = np.asarray(r["trace"][2]) > 0
            for b in range(3):
                nb[b].append(np.mean(n[(r["trace"][3] == b) & on]))
        if "hw_trace" in r:
            _, n = delta_fuel(r, r["hw_trace"], 0.0, "add_nv", nv_ref, s_ref)
            nb[3].append(np.mean(n[np.asarray(r["hw_trace"][2]) > 0]))
    print("mean engine rpm while running, bag 1/2/3/HWFET (fit half):", " / ".join(f"{np.median(x):.0f}" for x in nb))

    def errors(lam, mode, a_drv=None, scales=None):
        rows = []
        for r in recs:
            o = {"name": r["name"], "split": r["split"], "grp": r["trans_group"], "p_per_t": r["p_kw"] / t.loc[r["name"], "etw_lb"]}
            sc = 1.0 if scales is None else scales.get(r["trans_group"], 1.0)
            for pre in ("", "cold_"):
                if f"{pre}trace" not in r:
                    continue
                dfl, _ = delta_fuel(r, r[f"{pre}trace"], lam, mode, nv_ref, s_ref)
                bagc = np.asarray(r[f"{pre}trace"][3])
                a = epa.fitted.DEFAULT_COLD_DRIVETRAIN if a_drv is None else a_drv
                fuel = [sc * (r[f"{pre}fuel0"][b] + float(dfl[bagc == b].sum()) + a * r[f"{pre}drv"][b]) for b in range(3)]
                o[f"{pre}parts"] = (r[f"{pre}fuel0"], [float(dfl[bagc == b].sum()) for b in range(3)], r[f"{pre}drv"], r[f"{pre}dist"])
                mpg = [dd / (f / units.KWH_PER_GGE) for dd, f in zip(r[f"{pre}dist"], fuel, strict=True)]
                ftp = epa.ftp_weighted_fe(*mpg, r[f"{pre}dist"][0], r[f"{pre}dist"][1])
                o[f"{pre}ftp"] = 100 * (t.loc[r["name"], f"meas_{pre}ftp"] / ftp - 1)
                for b in range(3):
                    o[f"{pre}bag{b + 1}"] = 100 * (t.loc[r["name"], f"meas_{pre}bag{b + 1}"] / mpg[b] - 1)
            if "hw_trace" in r:
                dfl, _ = delta_fuel(r, r["hw_trace"], lam, mode, nv_ref, s_ref)
                tt, fuel = (np.asarray(x, float) for x in (r["hw_trace"][0], r["hw_trace"][2]))
                f0 = float((fuel * np.diff(tt, prepend=tt[0]) / units.S_PER_H).sum())
                mpg = r["hw_mpg"] * f0 / (sc * (f0 + float(dfl.sum())))
                o["hwfet"] = 100 * (t.loc[r["name"], "meas_hwfet"] / mpg - 1)
            rows.append(o)
        return pd.DataFrame(rows)

    def refit_a(x):
        """Cold drivetrain amplitude: least squares of the relative 20 degF bag fuel error (fit half)."""
        num = den = 0.0
        for _, o in x[(x.split == "fit")].iterrows():
            if not isinstance(o.get("cold_parts"), tuple):
                continue
            f0, dfl, drv, dist = o["cold_parts"]
            for b in range(3):
                meas = dist[b] / t.loc[o["name"], f"meas_cold_bag{b + 1}"] * units.KWH_PER_GGE
                if not math.isfinite(meas):
                    continue
                res0 = (f0[b] + dfl[b] - meas) / meas
                g = drv[b] / meas
                num -= res0 * g
                den += g * g
        return max(num / den, 0.0) if den else epa.fitted.DEFAULT_COLD_DRIVETRAIN

    ship = errors(0.0, "add_nv")
    fit0 = ship[ship.split == "fit"]
    target = {g: np.nanmedian(np.r_[s.ftp.dropna(), s.hwfet.dropna()]) for g, s in fit0.groupby("grp")}

    def refit_scales(lam, mode, a):
        x = errors(lam, mode, a)
        sc = {}
        for g, s in x[x.split == "fit"].groupby("grp"):
            med = np.nanmedian(np.r_[s.ftp.dropna(), s.hwfet.dropna()])
            # error = meas/model - 1 with model fuel ~ 1/scale: (1+e_new) = (1+e_old) * scale
            sc[g] = (1 + target[g] / 100) / (1 + med / 100)
        return sc

    def sh(s, c):
        e = s[c].dropna() if c in s else pd.Series(dtype=float)
        return 100 * np.mean(np.abs(e) <= 5) if len(e) else math.nan

    print("| variant | lambda | a | fit FTP | fit bag 1 | fit bag 2 | fit bag 3 | fit HWFET | fit 20 degF | "
          "fit bag2/bag3 slope vs kW/t | holdout FTP | holdout HWFET | holdout 20 degF |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    grid = [("shipped", 0.0, "add_nv")] + [("replace", lam, "replace") for lam in (0.2, 0.3, 0.35, 0.4, 0.5, 0.75)] + \
           [("add_nv", lam, "add_nv") for lam in (0.35, 0.7, 1.0, 1.5)]
    holdout_for = set(a for a in sys.argv[2:] if ":" in a)  # variants (label:lambda) whose holdout is printed
    out = {}
    for lab, lam, mode in grid:
        if lab == "shipped":
            a, sc = epa.fitted.DEFAULT_COLD_DRIVETRAIN, None
        else:
            a = refit_a(errors(lam, mode))
            sc = refit_scales(lam, mode, a)
        x = errors(lam, mode, a, sc)
        f, h = x[x.split == "fit"], x[x.split == "holdout"]
        rb = (f.bag2 - f.bag3).dropna()
        slope = np.polyfit(np.log(f.p_per_t[rb.index]), rb, 1)[0]
        key = f"{lab}:{lam:g}"
        hs = (f"{sh(h, 'ftp'):.1f} | {sh(h, 'hwfet'):.1f} | {sh(h, 'cold_ftp'):.1f}" if key in holdout_for or lab == "shipped"
              else "- | - | -")
        print(f"| {lab} | {lam:g} | {a:.3f} | {sh(f, 'ftp'):.1f} | {sh(f, 'bag1'):.1f} | {sh(f, 'bag2'):.1f} | {sh(f, 'bag3'):.1f} | "
              f"{sh(f, 'hwfet'):.1f} | {sh(f, 'cold_ftp'):.1f} | {slope:+.2f} | {hs} |", flush=True)
        out[key] = x
    pd.to_pickle(out, OUT / "rpm_eval.pkl")


if __name__ == "__main__":
    if "--shift" in sys.argv:
        i = sys.argv.index("--shift")
        SHIFT["n_base"], SHIFT["n_acc"] = (float(x) for x in sys.argv[i + 1].split(","))
        del sys.argv[i:i + 2]
    print("shift rule", SHIFT)
    run() if sys.argv[1] == "run" else evaluate()
