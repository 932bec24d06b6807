"""Full-oracle observability of road grade and added mass on the BMW i3 development trips.

    python benchmarks/research/oracle_observability.py [--vehicle NAME] [--csv PATH]

For each development trip every channel the diagnosis does not see is put back as a known
condition: the true heater (larger-mean of the CAN kW / LIN W channels, zero when stuck, as
``fastsim_panel.evaluation``) + AC power as auxiliary load, the recorded elevation as grade
(200 m window), the ambient temperature and altitude as air density.  Then

* **grade**: battery-power residual of the oracle without grade, fitted with an offset and
  the grade's power column (simulated with grade minus without) at free scale: in-sample
  SSE cut, 60 s-block 5-fold held-out SSE cut, scale and its 60 s-block bootstrap SE;
* **mass**: the same with the +160 kg column (simulated +160 kg minus 0), on the oracle
  *with* grade;
* **where the inertia sits**: the mass column's fitted scale (as kg) on the battery residual
  and on the shaft residual (recorded motor torque x shaft speed against the simulated motor
  output): battery minus shaft = what the drivetrain (motor map) adds.

Scratch code for docs/diagnosis_grade_notes.md (in-sample, development trips only).
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import pandas as pd

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO / "scripts"))

from calibrate_i3 import shaft_power_kw  # noqa: E402

from fastsim_panel.calibration import find_vehicle  # noqa: E402
from fastsim_panel.compare import moving_mean  # noqa: E402
from fastsim_panel.diagnosis.evidence import effective_n  # noqa: E402
from fastsim_panel.engine import simulate  # noqa: E402
from fastsim_panel.evaluation import HEATER_FAULT_FRACTION  # noqa: E402
from fastsim_panel.recordings import load_recording  # noqa: E402

RAW = REPO.parent.parent / "shared" / "data" / "recordings" / "bmw_i3"
TRIPS = ("A01", "A03", "A05", "A06", "A11", "A13", "A15", "A22", "A30",
         "B02", "B05", "B16", "B21", "B22", "B33")
MASS_KG = 160.0
BLOCK_S = 60
WINDOW_S = 15


def lin_heater_kw(path: Path, n: int) -> np.ndarray:
    """The LIN heater channel [W] averaged to 1 s bins [kW] (load_recording keeps only CAN)."""
    df = pd.read_csv(path, sep=";", encoding="latin-1")
    cols = [c for c in df.columns if c.startswith("Heating Power LIN")]
    if not cols:
        return np.zeros(n)
    col = cols[0]
    sec = np.floor(df.iloc[:, 0].to_numpy(float) + 1e-9).astype(int)
    out = pd.Series(pd.to_numeric(df[col], errors="coerce").to_numpy(float)).groupby(sec).mean().reindex(range(n)).ffill().bfill().to_numpy()
    return out / 1000.0


def air_density(temp_c: float, alt_m: float) -> float:
    """Dry air density [kg/m3] from the standard-atmosphere pressure at altitude."""
    p = 101325.0 * (1.0 - 2.25577e-5 * alt_m) ** 5.25588
    return p / (287.05 * (temp_c + 273.15))


def oracle_inputs(trip: str):
    path = RAW / f"Trip{trip}.csv"
    rec = load_recording(path)
    n = len(rec.time_s)
    can = np.nan_to_num(rec.channels["heating_power_kw"])
    lin = lin_heater_kw(path, n)
    batt = rec.channels["battery_power_kw"]
    heat = can if can.mean() >= lin.mean() else lin
    if heat.mean() > HEATER_FAULT_FRACTION * np.nanmean(batt):
        heat = np.zeros(n)
    aux = np.maximum(heat, 0.0) + np.nan_to_num(rec.channels.get("ac_power_kw", np.zeros(n)))
    rho = air_density(float(np.nanmean(rec.channels["ambient_temp_c"])), float(np.nanmean(rec.channels["elevation_m"])))
    return rec, aux, rho


def fit(res, cols, folds):
    """Least squares of the 15 s-smoothed res on [1, smoothed cols] (the diagnosis' score scale):
    in-sample SSE, held-out SSE (60 s blocks, 5 folds), coefficients.  Seconds of fold -1 (a
    logging gap bridged by straight lines, ``diagnosis.gaps``) are left out of fit and score."""
    res = moving_mean(res, WINDOW_S)
    X = np.column_stack([np.ones_like(res)] + [moving_mean(c, WINDOW_S) for c in cols])
    use = folds >= 0
    coef = np.linalg.lstsq(X[use], res[use], rcond=None)[0]
    sse = float(np.sum((res[use] - X[use] @ coef) ** 2))
    ho = 0.0
    for k in range(5):
        te = folds == k
        c = np.linalg.lstsq(X[use & ~te], res[use & ~te], rcond=None)[0]
        ho += float(np.sum((res[te] - X[te] @ c) ** 2))
    return sse, ho, coef


def boot_se(res, cols, n_boot=200, seed=0):
    """Block-bootstrap standard error (60 s blocks) of the last column's coefficient."""
    rng = np.random.default_rng(seed)
    n = len(res)
    nb = n // BLOCK_S
    res = moving_mean(res, WINDOW_S)
    X = np.column_stack([np.ones_like(res)] + [moving_mean(c, WINDOW_S) for c in cols])
    out = []
    for _ in range(n_boot):
        idx = np.concatenate([np.arange(b * BLOCK_S, (b + 1) * BLOCK_S) for b in rng.integers(0, nb, nb)])
        out.append(np.linalg.lstsq(X[idx], res[idx], rcond=None)[0][-1])
    return float(np.std(out))


def study(trip: str, veh) -> dict:
    rec, aux, rho = oracle_inputs(trip)
    n = len(rec.time_s)
    folds = (np.arange(n) // BLOCK_S) % 5
    from fastsim_panel.diagnosis.gaps import bridged_seconds

    bridged = bridged_seconds(rec.speed_mps, np.nan_to_num(rec.channels["battery_power_kw"]))
    folds[bridged] = -1
    cyc_g = rec.to_cycle(use_grade=True, grade_window_m=200.0)
    cyc_0 = rec.to_cycle(use_grade=False)
    base = dict(aux_kw=aux, air_density_kg_per_m3=rho)

    def run(cyc, **kw):
        tr = simulate(veh, cyc, **base, **kw).traces
        return np.asarray(tr["ess_kw"], float), np.asarray(tr["mc_out_kw"], float)

    b0, s0 = run(cyc_0)
    bg, sg = run(cyc_g)
    bm, sm = run(cyc_g, added_mass_kg=MASS_KG)
    brr, _ = run(cyc_0, rolling_resistance_factor=1.5)
    rr = brr - b0  # the cold-tyre / wet-road nuisance (winter trips: rolling_resistance may be named)
    batt = np.nan_to_num(rec.channels["battery_power_kw"])
    shaft = np.nan_to_num(shaft_power_kw(rec))
    out = {"trip": trip, "n_s": n, "bridged_s": int(bridged.sum()), "rho": rho, "aux_mean_kw": float(aux.mean()),
           "elev_range_m": float(np.ptp(rec.channels["elevation_m"])),
           "err0_pct": 100 * (b0.sum() / batt.sum() - 1), "errg_pct": 100 * (bg.sum() / batt.sum() - 1)}
    # grade on top of the no-grade oracle (battery)
    r0 = batt - b0
    g = bg - b0
    n_eff = effective_n(r0, np.ones(n, bool), WINDOW_S)
    sse_off, ho_off, _ = fit(r0, [], folds)
    sse_g, ho_g, c = fit(r0, [g], folds)
    out.update(n_eff=n_eff, grade_in_pct=100 * (1 - sse_g / sse_off), grade_ho_pct=100 * (1 - ho_g / ho_off),
               grade_dll=0.5 * n_eff * np.log(ho_off / ho_g), grade_scale=c[-1], grade_se=boot_se(r0, [g]))
    _, ho_g1, _ = fit(r0 - g, [], folds)  # the recorded grade at its physical scale 1
    out.update(grade1_ho_pct=100 * (1 - ho_g1 / ho_off), grade1_dll=0.5 * n_eff * np.log(ho_off / ho_g1))
    _, ho_rr, _ = fit(r0, [rr], folds)  # the same with a free rolling-resistance column beside
    _, ho_rrg, c_rr = fit(r0, [rr, g], folds)
    _, ho_rrg1, _ = fit(r0 - g, [rr], folds)
    # the same in the shaft power (recorded torque x speed against the simulated motor output):
    # is the recorded grade in the road load at all?
    shaft_all = np.nan_to_num(shaft_power_kw(rec))
    rs0, gs = shaft_all - s0, sg - s0
    n_eff_s = effective_n(rs0, np.ones(n, bool), WINDOW_S)
    _, ho_s, _ = fit(rs0, [], folds)
    _, ho_sg, c_s = fit(rs0, [gs], folds)
    out.update(shaft_grade_dll=0.5 * n_eff_s * np.log(ho_s / ho_sg), shaft_grade_scale=c_s[-1],
               shaft_grade_se=boot_se(rs0, [gs]),
               shaft_grade1_dll=0.5 * n_eff_s * np.log(ho_s / fit(rs0 - gs, [], folds)[1]))
    out.update(grade_rr_dll=0.5 * n_eff * np.log(ho_rr / ho_rrg), grade_rr_scale=c_rr[-1],
               grade1_rr_dll=0.5 * n_eff * np.log(ho_rr / ho_rrg1))
    # same with a free mass beside (does the grade survive the inertia nuisance?)
    m_b = bm - bg
    sse_gm, ho_gm, c2 = fit(r0, [m_b, g], folds)
    sse_m_only, ho_m_only, _ = fit(r0, [m_b], folds)
    out.update(grade_vs_mass_ho_pct=100 * (1 - ho_gm / ho_m_only), grade_scale_with_mass=c2[-1])
    # mass on the with-grade oracle (battery and shaft)
    rg = batt - bg
    sse_off, ho_off, _ = fit(rg, [], folds)
    sse_m, ho_m, c = fit(rg, [m_b], folds)
    out.update(mass_in_pct=100 * (1 - sse_m / sse_off), mass_ho_pct=100 * (1 - ho_m / ho_off),
               mass_dll=0.5 * n_eff * np.log(ho_off / ho_m),
               mass1_dll=0.5 * n_eff * np.log(ho_off / fit(rg - m_b, [], folds)[1]),
               mass_batt_kg=MASS_KG * c[-1], mass_batt_se_kg=MASS_KG * boot_se(rg, [m_b]))
    _, ho_mrr, _ = fit(rg, [rr], folds)
    _, ho_mrr2, c_mrr = fit(rg, [rr, m_b], folds)
    out.update(mass_rr_dll=0.5 * n_eff * np.log(ho_mrr / ho_mrr2), mass_rr_kg=MASS_KG * c_mrr[-1],
               mass1_rr_dll=0.5 * n_eff * np.log(ho_mrr / fit(rg - m_b, [rr], folds)[1]))
    rs = shaft - sg
    m_s = sm - sg
    _, _, cs = fit(rs, [m_s], folds)
    out.update(mass_shaft_kg=MASS_KG * cs[-1], mass_shaft_se_kg=MASS_KG * boot_se(rs, [m_s]))
    return out


def diagnosis_oracle(trip: str, veh, effects: list[str], with_grade: bool) -> dict:
    """The diagnosis itself on the raw trip with every removed channel known (true HVAC as
    ``aux_kw``, air density, and the recorded grade when ``with_grade``), restricted to
    ``effects``: each candidate's step-1 held-out log-likelihood gain, its gain without its
    best block, its parameters and why it was rejected."""
    import fastsim_panel as fp

    rec, aux, rho = oracle_inputs(trip)
    cond = {"aux_kw": aux, "air_density_kg_per_m3": rho}
    if with_grade:
        cond["grade"] = rec.to_cycle(use_grade=True, grade_window_m=200.0).grade
    rec = rec.without("elevation_m")
    rep = fp.diagnose(rec, veh, conditions=cond, effects=effects)
    out = {"trip": trip, "found": [f.effect for f in rep.findings]}
    for c in rep.to_dict()["candidates"]:
        if c["step"] == 1:
            out[c["effect"]] = (round(c["heldout_loglik_gain"], 2), round(c.get("loglik_gain_without_best_block", 0), 2),
                                {k: round(v, 1) for k, v in c["parameters"].items()}, c["note"][:90])
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--vehicle", default="2014 BMW i3 60Ah")
    p.add_argument("--csv", type=Path, default=None)
    p.add_argument("--trips", nargs="*", default=list(TRIPS))
    p.add_argument("--drivetrain", action="store_true", help="only the battery-vs-shaft study")
    args = p.parse_args(argv)
    veh = find_vehicle(args.vehicle)
    pd.set_option("display.width", 250)
    if args.drivetrain:
        dt = drivetrain_study(veh, args.trips)
        print(dt.round(3).to_string(index=False))
        sm = smoothed_map_vehicle(veh)
        dt = drivetrain_study(sm, args.trips)
        print(dt[dt.model == "map"].round(3).to_string(index=False))
        return 0
    rows = [study(t, veh) for t in args.trips]
    df = pd.DataFrame(rows)
    pd.set_option("display.width", 250)
    pd.set_option("display.max_columns", 40)
    print(df.round(2).to_string(index=False))
    if args.csv:
        df.to_csv(args.csv, index=False)
    print("\nthe diagnosis with every removed channel known (step-1 candidates: loglik gain, without best block)")
    for t in args.trips:
        print("no grade known:  ", diagnosis_oracle(t, veh, ["road_grade", "added_mass"], with_grade=False))
        print("grade known:     ", diagnosis_oracle(t, veh, ["added_mass"], with_grade=True))
    return 0



# ---------------------------------------------------------------- drivetrain: battery vs shaft
def _map_in_kw(p_out_kw, frac, eff, p_max_kw):
    """Electrical input [kW] of the power-fraction motor map (FASTSim's 'entry just below' look-up;
    regeneration: output x efficiency)."""
    frac = np.asarray(frac)
    eff = np.asarray(eff)
    x = np.minimum(np.abs(p_out_kw) / p_max_kw, 1.0 - 1e-9)
    k = np.maximum(np.searchsorted(frac, x, side="right") - 1, 1)
    e = eff[k]
    return np.where(p_out_kw >= 0, p_out_kw / e, p_out_kw * e)


def drivetrain_inputs(trip: str, veh):
    from calibrate_i3 import FINAL_DRIVE_RATIO, TYRE_RADIUS_M

    rec, aux, rho = oracle_inputs(trip)
    v = np.asarray(rec.speed_mps, float)
    torque = np.nan_to_num(rec.channels["motor_torque_nm"])
    shaft = np.nan_to_num(shaft_power_kw(rec))
    batt = np.nan_to_num(rec.channels["battery_power_kw"]) - aux - veh.aux_power_kw
    w = v / TYRE_RADIUS_M * FINAL_DRIVE_RATIO
    return dict(rec=rec, aux=aux, rho=rho, v=v, torque=torque, shaft=shaft, batt=batt, w=w)


def drivetrain_design(d, veh, kind: str):
    """Columns of the battery power (after HVAC and base load) given the recorded shaft power."""
    m0 = _map_in_kw(d["shaft"], veh.mc_power_out_frac, veh.mc_eff_map, veh.mc_max_power_kw)
    moving = d["v"] > 0.1
    t2 = (d["torque"] / 100.0) ** 2 * moving  # copper loss ~ I^2 ~ T^2 [kW per (100 Nm)^2]
    if kind == "map":
        return m0, []
    if kind == "map+T2":
        return m0, [t2]
    if kind == "lin+T2":  # free two-term model + copper loss, no map
        pos = np.maximum(d["shaft"], 0.0)
        neg = np.minimum(d["shaft"], 0.0)
        return np.zeros_like(m0), [pos, neg, moving.astype(float), t2]
    raise ValueError(kind)


def drivetrain_study(veh, trips=TRIPS, tune=("A01", "A06")):
    """Fit each drivetrain model's free coefficients on the calibration trips, then on every trip:
    rms of the 15 s-smoothed battery residual and the apparent mass [kg] of that residual (the
    +160 kg battery-power column of the oracle simulation, fitted with an offset)."""
    data = {t: drivetrain_inputs(t, veh) for t in trips}
    rows = []
    for kind in ("map", "map+T2", "lin+T2"):
        fixed = {t: drivetrain_design(data[t], veh, kind) for t in trips}
        k_cols = len(fixed[tune[0]][1])
        coef = np.zeros(k_cols)
        if k_cols:
            X = np.vstack([np.column_stack(fixed[t][1]) for t in tune])
            y = np.concatenate([data[t]["batt"] - fixed[t][0] for t in tune])
            coef = np.linalg.lstsq(X, y, rcond=None)[0]
        for t in trips:
            d = data[t]
            pred = fixed[t][0] + (np.column_stack(fixed[t][1]) @ coef if k_cols else 0.0)
            res = d["batt"] - pred
            cyc = d["rec"].to_cycle(use_grade=True, grade_window_m=200.0)
            base = dict(aux_kw=d["aux"], air_density_kg_per_m3=d["rho"])
            bg = np.asarray(simulate(veh, cyc, **base).traces["ess_kw"], float)
            bm = np.asarray(simulate(veh, cyc, **base, added_mass_kg=MASS_KG).traces["ess_kw"], float)
            _, _, c = fit(res, [bm - bg], (np.arange(len(res)) // BLOCK_S) % 5)
            rows.append({"model": kind, "trip": t, "coef": np.round(coef, 4).tolist(),
                         "rms15_kw": float(np.sqrt(np.mean(moving_mean(res - res.mean(), WINDOW_S) ** 2))),
                         "rms1_kw": float(np.sqrt(np.mean((res - res.mean()) ** 2))),
                         "mean_kw": float(res.mean()),
                         "apparent_kg": MASS_KG * c[-1], "se_kg": MASS_KG * boot_se(res, [bm - bg])})
    return pd.DataFrame(rows)


def smoothed_map_vehicle(veh, tune=("A01", "A06")):
    """The vehicle with its motor map (no-load loss + high-load efficiency,
    ``calibration.motor_map_with_no_load_loss``) refitted to the battery power given the
    recorded shaft power on ``WINDOW_S`` moving means of the calibration trips instead of single
    seconds (the bundled row's fit, ``calibration.fit_drivetrain_losses``, is on single seconds,
    where the jitter between the torque and battery channels flattens the slope)."""
    from scipy.optimize import least_squares

    from fastsim_panel.calibration import motor_map_with_no_load_loss

    start = veh.replace(mc_eff_map=None, mc_power_out_frac=None)
    trips = [drivetrain_inputs(t, veh) for t in tune]

    def resid(x):
        frac, eff = motor_map_with_no_load_loss(start, x[0], eff_inf=x[1])
        return np.concatenate([moving_mean(_map_in_kw(d["shaft"], frac, eff, veh.mc_max_power_kw) - d["batt"], WINDOW_S)
                               for d in trips])

    fit_ = least_squares(resid, [0.7, 0.97], bounds=([0.0, 0.6], [5.0, 1.0]))
    frac, eff = motor_map_with_no_load_loss(start, fit_.x[0], eff_inf=fit_.x[1])
    print(f"15 s map fit on {tune}: no-load loss {fit_.x[0]:.3f} kW, eta_inf {fit_.x[1]:.4f}, "
          f"rms {np.sqrt(np.mean(fit_.fun ** 2)):.3f} kW")
    return veh.replace(mc_eff_map=eff, mc_power_out_frac=frac)


if __name__ == "__main__":
    sys.exit(main())
