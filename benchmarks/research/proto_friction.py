"""Prototype: engine friction from displacement (Willans line) on top of EXTENDED physics.

FASTSim's map is efficiency vs output fraction of *rated power*: every engine of the same
rated power gets the same part-load fuel, whatever its displacement.  Friction power scales
with swept volume x speed (FMEP Vd n / 2), so a large naturally aspirated engine (low
kW/L) burns more fuel at part load than the map says and a small turbocharged engine less
(the fit half's residual: Spearman +0.45 with hp/L on the FTP, +0.44 on the HWFET).

Model: fuel power at output P becomes ``P / eff(P) + f_kw_per_l * (Vd - P_rated / s_ref)``
(engine running), ``s_ref`` the fit half's median specific power [kW/L], ``f_kw_per_l`` one
fleet-wide coefficient [kW fuel per litre of excess displacement].  The transmission-group
maps and the cold-start strength are refitted on the fit half on top (validate_fleet(refit)).

    python benchmarks/research/proto_friction.py [f1 f2 ...]
"""
from __future__ import annotations

import pickle
import sys
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd

from fastsim_panel import epa
from fastsim_panel.epa import family as epa_family
from fastsim_panel.vehicle import fc_eff_map

OUT = Path(tempfile.gettempdir()) / "fr"
GRID = np.union1d(np.linspace(0, 0.2, 81), np.linspace(0.2, 1.0, 33))


def friction_vehicle(v, displacement_l: float, s_ref_kw_per_l: float, f_kw_per_l: float):
    frac0, eff0 = fc_eff_map(v)
    p = GRID * v.fc_max_power_kw
    eff = np.interp(GRID, frac0, eff0)
    d_fuel = f_kw_per_l * (displacement_l - v.fc_max_power_kw / s_ref_kw_per_l)
    with np.errstate(divide="ignore", invalid="ignore"):
        fuel = np.where(eff > 0, p / eff, 0.0)
        fuel_new = np.maximum(fuel + d_fuel, 0.5 * fuel)
        eff_new = np.where(fuel_new > 0, p / fuel_new, eff0[0])
    eff_new[0] = eff[0] if d_fuel <= 0 else eff[0] * 0.5
    eff_new = np.minimum(eff_new, epa.engine_map.MAP_PEAK_EFF_MAX)
    return v.replace(fc_eff_map=tuple(float(e) for e in eff_new), fc_power_out_frac=tuple(float(g) for g in GRID))


def new_split_tests(tests: pd.DataFrame) -> pd.DataFrame:
    fam = epa_family.family_of(tests[["make", "model", "test_vehicle_id"]].to_dict("records"))
    t = tests.copy()
    t["split"] = [epa_family.split_of_family(fam[epa_family.nameplate_key(m, d)]) for m, d in zip(t.make, t.model, strict=True)]
    return t


def shares(rows: pd.DataFrame) -> dict:
    out = {}
    c = rows[rows.powertrain == "Conv"]
    for split in ("fit", "holdout"):
        for proc, tol in (("ftp", 5), ("hwfet", 5), ("us06", 5), ("cold_ftp", 5)):
            e = c[(c.split == split) & (c.procedure == proc)].error_pct.dropna()
            out[f"{split}_{proc}_w{tol}"] = round(100 * float((e.abs() <= tol).mean()), 1)
            out[f"{split}_{proc}_med"] = round(float(e.median()), 1)
    return out


def main(argv):
    fs = [float(a) for a in argv] or [0.0, 1.0, 2.0]
    df = epa.read_test_cars()
    fleet = epa.build_fleet(df, exclude=tuple(epa.FLEET_PARTS))
    tests = new_split_tests(fleet.tests)
    conv_fit = tests[(tests.split == "fit") & (tests.powertrain == "Conv")]
    s_ref = float(np.median(conv_fit.rated_hp * epa.base_vehicles.KW_PER_HP / conv_fit.displacement_l))
    print(f"s_ref = {s_ref:.1f} kW/L (fit half median)", flush=True)
    results = {}
    for f in fs:
        vehicles = [friction_vehicle(v, t.displacement_l, s_ref, f) if (t.powertrain == "Conv" and f) else v
                    for v, t in zip(fleet.vehicles, tests.itertuples(), strict=True)]
        rows, fitted = epa.validate_fleet(vehicles, tests, physics=(epa.Physics.EXTENDED,), refit=True, progress=False)
        results[f] = shares(rows)
        rows.to_pickle(OUT / f"rows_friction_{f:g}.pkl")
        print(f, fitted["cold_start_strength"], results[f], flush=True)
    with open(OUT / "friction.pkl", "wb") as fh:
        pickle.dump(results, fh)


if __name__ == "__main__":
    main(sys.argv[1:])
