"""Cold-loss designs compared on the ``fit`` half only (conventional vehicles, 22 degC and 20 degF FTP).

    python benchmarks/research/cold_loss_designs.py

Every conventional vehicle's FTP is run once per eq. 20 strength ``k`` of a grid (EXTENDED
physics with the shipped maps and friction, key-off soak, no cold losses); the cold-loss terms
of each design are then computed on those traces, their amplitudes fitted as
``epa.cold_start.fit_cold_losses`` fits them (non-negative least squares of the fit half's relative
20 degF bag fuel), and ``k`` interpolated to the measured fit-half median bag 3 / bag 1 ratio
with those amplitudes on (as ``epa.cold_start.fit_cold_model`` alternates the two).  Printed: the fit
half's shares within 5 % of the 22 degC and 20 degF FTP and the median bag errors, per design.
The holdout half is not read.  Designs:

* the sump-oil lag, the drivetrain warm-up distance and the friction-viscosity exponent of
  ``fastsim_panel.thermal.cold_losses`` (literature values 900 s, 10 km, 0.24);
* a cold-tyre rolling-resistance term ``c (22 degC - T_soak) exp(-d / d_t) A v / eff`` (zero at 22 degC);
* drivetrain cooling towards the cell during the key-off soak (time constant ``tau``);
* a catalyst-heating term: fuel ~ rated power x (400 degC - T_soak) in the first 60 s of running.

Scratch code (not part of the package); a few minutes on one core.
"""
from __future__ import annotations

import itertools

import numpy as np
from scipy.optimize import nnls

from fastsim_panel import epa, units
from fastsim_panel.epa.ftp import _ftp75_run, ftp_bag_windows, ftp_from_trace
from fastsim_panel.thermal import cold_losses as cl

KS = (0.1, 0.15, 0.2, 0.3, 0.35, 0.45)


def collect(vehicles, tests, cycles):
    """Per k: list of per-run dicts (traces, base bag fuel, measured bags) for the conventional fit half."""
    maps = dict(epa.fitted.DEFAULT_MAPS[epa.DEFAULT_TRANS_MODEL])
    runs = {k: [] for k in KS}
    for i, row in tests.iterrows():
        if row.powertrain != "Conv" or row.split != "fit":
            continue
        v = epa.engine_map.extended_vehicle(vehicles[i], row.trans_group, row.gears, maps, epa.DEFAULT_TRANS_MODEL,
                                 row.displacement_l, epa.fitted.DEFAULT_FRICTION_KW_PER_L)
        for tag, temp, prefix in (("warm", epa.FTP_CELL_TEMP_C, "meas_"), ("cold", epa.COLD_FTP_TEMP_C, "meas_cold_")):
            if not np.isfinite(row[prefix + "ftp"]) and not np.isfinite(row[prefix + "bag1"]):
                continue
            bags = np.array([row[f"{prefix}bag{b}"] for b in (1, 2, 3)], float)
            for k in KS:
                p = epa.cold_start.engine_thermal_params(vehicles[i], row.displacement_l, k)
                cond = (dict(thermal=True, ambient_temp_c=temp, init_temp_c=temp, thermal_params=p) if tag == "warm"
                        else epa.cold_start.cold_ftp_conditions(p))
                res, fuel, oil = _ftp75_run(v, cycles, True, 0.0, **cond)
                base = ftp_from_trace(res.time_s, fuel, res.dist_m, cycles.udds_end_s)
                runs[k].append(dict(tag=tag, T=temp, base=np.array(base.bag_fuel_kwh), dist=np.array(base.bag_dist_mi),
                                    ftp=float(row[prefix + "ftp"]), bags=bags, time=np.asarray(res.time_s, float),
                                    speed=np.asarray(res.speed_mps, float), d=np.asarray(res.dist_m, float),
                                    oil=np.asarray(oil, float), fuel=np.asarray(fuel, float),
                                    out=np.asarray(res.fc_out_kw, float), vd=float(row.displacement_l),
                                    a_n=float(row.a_lbf) * 4.448, p_kw=float(row.rated_hp) * epa.base_vehicles.KW_PER_HP))
    return runs


def drivetrain_temp(r, d0, tau):
    """Drivetrain temperature: warms with distance (cold_losses.drivetrain_temp_c), cools towards
    the cell with time constant ``tau`` while the engine is off at standstill (0 = no cooling)."""
    warm = cl.DRIVETRAIN_WARM_TEMP_C
    if tau <= 0 or r["T"] >= warm:
        return cl.drivetrain_temp_c(r["d"], r["T"], warm_dist_m=d0)
    dd = np.maximum(np.diff(r["d"], prepend=0.0), 0.0)
    off = (r["fuel"] <= 0) & (r["speed"] < 0.01)
    out, x, dec_t = np.empty_like(dd), r["T"], np.exp(-1.0 / tau)
    for j in range(len(dd)):
        x = r["T"] + (x - r["T"]) * dec_t if off[j] else warm - (warm - x) * np.exp(-dd[j] / d0)
        out[j] = x
    return out


def terms(r, lag, d0, expo, tyre_d=0.0, tau=0.0, cat=False):
    """Extra bag fuel [kWh] per unit amplitude of each term of a design."""
    dth = np.diff(r["time"], prepend=r["time"][0]) / units.S_PER_H
    wins = ftp_bag_windows(r["time"], 1369.0)
    running = r["fuel"] > 0
    m_oil = cl.friction_multiplier(cl.lagged_temp_c(r["oil"], lag), exponent=expo)
    m_d = cl.friction_multiplier(drivetrain_temp(r, d0, tau), cl.DRIVETRAIN_WARM_TEMP_C, exponent=expo)
    with np.errstate(divide="ignore", invalid="ignore"):
        eff = np.clip(np.where((r["out"] > 0) & running, r["out"] / r["fuel"], 0.0), 0.0, 0.45)
        per_step = {"eng": np.where(running, r["vd"] * (1 + r["speed"] / cl.ENGINE_SPEED_REF_MPS) * (m_oil - 1), 0.0),
                    "drv": np.where(eff > 0.05, (m_d - 1) * r["out"] / eff, 0.0)}
        if tyre_d:
            per_step["tyre"] = np.where(eff > 0.05, max(0.0, 22.0 - r["T"]) * np.exp(-r["d"] / tyre_d)
                                        * r["a_n"] * r["speed"] / 1000.0 / eff, 0.0)
    if cat:
        run_t = np.cumsum(running * np.diff(r["time"], prepend=r["time"][0]))
        per_step["cat"] = np.where(running & (run_t <= 60) & (r["time"] < 1369.0),
                                   r["p_kw"] / 100 * (400.0 - r["T"]) / 378.0, 0.0)
    return {n: np.array([float((x * dth)[m].sum()) for m in wins]) for n, x in per_step.items()}


def wfc(f, d):
    return 0.43 * (f[0] + f[1]) / (d[0] + d[1]) + 0.57 * (f[2] + f[1]) / (d[2] + d[1])


def evaluate(runs, target, **design):
    per_k = {}
    for k in KS:
        tt = [terms(r, **design) for r in runs[k]]
        names = list(tt[0])
        a, b = [], []
        for r, t in zip(runs[k], tt, strict=True):
            if r["tag"] == "cold" and np.all(np.isfinite(r["bags"])):
                mk = r["dist"] / r["bags"] * units.KWH_PER_GGE
                for j in range(3):
                    a.append([t[n][j] / mk[j] for n in names])
                    b.append(1 - r["base"][j] / mk[j])
        x, _ = nnls(np.array(a), np.array(b))
        ratio, err = [], []
        for r, t in zip(runs[k], tt, strict=True):
            f = r["base"] + sum(xi * t[n] for n, xi in zip(names, x, strict=True))
            fe = r["dist"] / f * units.KWH_PER_GGE
            if r["tag"] == "warm" and np.isfinite(r["bags"][0]) and np.isfinite(r["bags"][2]):
                ratio.append(fe[2] / fe[0])
            e_ftp = 100 * (wfc(f, r["dist"]) * r["ftp"] / units.KWH_PER_GGE - 1)
            err.append([e_ftp, *(100 * (r["bags"] / fe - 1))])
        per_k[k] = (x, float(np.median(ratio)), np.array(err), names)
    rat = np.array([per_k[k][1] for k in KS])
    order = np.argsort(rat)
    kstar = float(np.interp(target, rat[order], np.array(KS)[order]))
    j = int(np.clip(np.searchsorted(KS, kstar), 1, len(KS) - 1))
    w = (kstar - KS[j - 1]) / (KS[j] - KS[j - 1])
    x = (1 - w) * per_k[KS[j - 1]][0] + w * per_k[KS[j]][0]
    err = (1 - w) * per_k[KS[j - 1]][2] + w * per_k[KS[j]][2]
    tags = np.array([r["tag"] for r in runs[KS[0]]])
    out = {"k": kstar, "amplitudes": {n: round(float(v), 4) for n, v in zip(per_k[KS[0]][3], x, strict=True)}}
    for tag in ("warm", "cold"):
        e = err[tags == tag]
        ftp = e[:, 0][np.isfinite(e[:, 0])]
        out[tag] = (len(ftp), 100 * np.mean(np.abs(ftp) <= 5), *np.nanmedian(e[:, 1:], axis=0))
    return out


def main() -> None:
    fleet = epa.build_fleet(epa.read_test_cars(None), exclude=tuple(epa.FLEET_PARTS))
    tests = fleet.tests.reset_index(drop=True)
    conv = tests[(tests.split == "fit") & (tests.powertrain == "Conv")]
    target = float(np.nanmedian(conv.meas_bag3 / conv.meas_bag1))
    runs = collect(fleet.vehicles, tests, epa.ftp.load_procedure_cycles())
    designs = [dict(lag=lag, d0=d0, expo=ex) for lag, d0, ex in
               itertools.product((0.0, 300.0, 900.0, 1800.0), (5000.0, 10000.0, 20000.0), (0.24, 0.35, 0.5))]
    designs += [dict(lag=900.0, d0=10000.0, expo=0.24, tyre_d=td) for td in (5000.0, 10000.0)]
    designs += [dict(lag=900.0, d0=10000.0, expo=0.24, tau=tau) for tau in (600.0, 1200.0, 2400.0)]
    designs += [dict(lag=900.0, d0=10000.0, expo=0.24, cat=True)]
    print("| design | k | amplitudes | 22 degC FTP n / within 5 % | bag medians % | 20 degF FTP n / within 5 % | bag medians % |")
    print("|---|---:|---|---:|---|---:|---|")
    for dsg in designs:
        o = evaluate(runs, target, **dsg)
        w, c = o["warm"], o["cold"]
        print(f"| {dsg} | {o['k']:.3f} | {o['amplitudes']} | {w[0]} / {w[1]:.1f} | {w[2]:+.1f} / {w[3]:+.1f} / {w[4]:+.1f} "
              f"| {c[0]} / {c[1]:.1f} | {c[2]:+.1f} / {c[3]:+.1f} / {c[4]:+.1f} |", flush=True)


if __name__ == "__main__":
    main()
