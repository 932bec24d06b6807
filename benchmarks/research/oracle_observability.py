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
from fastsim_panel.diagnosis.search import effective_n  # noqa: E402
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
    in-sample SSE, held-out SSE (60 s blocks, 5 folds), coefficients."""
    res = moving_mean(res, WINDOW_S)
    X = np.column_stack([np.ones_like(res)] + [moving_mean(c, WINDOW_S) for c in cols])
    coef = np.linalg.lstsq(X, res, rcond=None)[0]
    sse = float(np.sum((res - X @ coef) ** 2))
    ho = 0.0
    for k in range(5):
        te = folds == k
        c = np.linalg.lstsq(X[~te], res[~te], rcond=None)[0]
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
    cyc_g = rec.to_cycle(use_grade=True, grade_window_m=200.0)
    cyc_0 = rec.to_cycle(use_grade=False)
    base = dict(aux_kw=aux, air_density_kg_per_m3=rho)

    def run(cyc, **kw):
        tr = simulate(veh, cyc, **base, **kw).traces
        return np.asarray(tr["ess_kw"], float), np.asarray(tr["mc_out_kw"], float)

    b0, s0 = run(cyc_0)
    bg, sg = run(cyc_g)
    bm, sm = run(cyc_g, added_mass_kg=MASS_KG)
    b0m, _ = run(cyc_0, added_mass_kg=MASS_KG)
    batt = np.nan_to_num(rec.channels["battery_power_kw"])
    shaft = np.nan_to_num(shaft_power_kw(rec))
    out = {"trip": trip, "n_s": n, "rho": rho, "aux_mean_kw": float(aux.mean()),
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
               mass_batt_kg=MASS_KG * c[-1], mass_batt_se_kg=MASS_KG * boot_se(rg, [m_b]))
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
    args = p.parse_args(argv)
    veh = find_vehicle(args.vehicle)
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


if __name__ == "__main__":
    sys.exit(main())
