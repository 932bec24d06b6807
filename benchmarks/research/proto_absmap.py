"""Prototype E: engine map in absolute power (fit half only).

    PYTHONPATH=. python benchmarks/research/proto_absmap.py P_REF_KW F_KW_PER_L [TAG [GAMMA]]

With GAMMA every engine runs the base map at ``x (P_rated / P_ref)^gamma`` (both ways, not
clamped; gamma = 1 above P_ref is the variant below).

FASTSim's engine map is efficiency vs fraction of *rated* power; a 450 kW engine at 6 kW
(bag 2 of the UDDS) sits at 1.3 % of rated power, where the map falls towards 10 %, although
its friction is that of its displacement.  Here an engine larger than ``P_ref`` runs the base
map at ``x P_rated / P_ref`` (the map of a ``P_ref`` engine in absolute power, as the BEV
motor map of proto_bev.py), and the displacement friction of ``friction_vehicle`` is taken
relative to that reference engine: ``f (Vd - min(P_rated, P_ref) / s_ref)``.  The maps, the
cold-start strength and the cold-loss amplitudes are refitted on the fit half
(``validate_fleet(refit=True)``); shares within 5 % printed per split (the holdout's only for
the record: nothing is chosen on it).  Scratch code for docs/decisions/epa-prototypes-not-shipped.md.
"""
from __future__ import annotations

import json
import math
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from fastsim_panel import epa
from fastsim_panel.epa import engine_map as C

OUT = Path(tempfile.gettempdir()) / "fr"


def abs_friction_vehicle(p_ref_kw: float, f_kw_per_l: float, gamma: float | None = None):
    orig = C.friction_vehicle

    def fv(vehicle, displacement_l, friction_kw_per_l=C.DEFAULT_FRICTION_KW_PER_L,
           ref_specific_power_kw_per_l=C.REFERENCE_SPECIFIC_POWER_KW_PER_L):
        from fastsim_panel.vehicle import fc_eff_map

        v = vehicle
        pr = v.fc_max_power_kw
        if p_ref_kw and (pr > p_ref_kw or gamma is not None):
            frac0, eff0 = fc_eff_map(v)
            grid = np.union1d(frac0, np.union1d(np.linspace(0, 0.2, 81), np.linspace(0.2, 1.0, 33)))
            scale = pr / p_ref_kw if gamma is None else (pr / p_ref_kw) ** gamma
            eff = np.interp(np.minimum(grid * scale, 1.0), frac0, eff0)
            v = v.replace(fc_eff_map=tuple(float(e) for e in eff), fc_power_out_frac=tuple(float(g) for g in grid))
        if not f_kw_per_l or not math.isfinite(float(displacement_l)):
            return v
        if gamma is not None:
            return orig(v, displacement_l, f_kw_per_l, ref_specific_power_kw_per_l)
        # friction relative to the reference engine: s_ref' so that P_rated / s_ref' = min(P, P_ref) / s_ref
        s_eff = ref_specific_power_kw_per_l * pr / min(pr, p_ref_kw) if p_ref_kw else ref_specific_power_kw_per_l
        return orig(v, displacement_l, f_kw_per_l, s_eff)

    return fv


def share(e, tol=5.0):
    e = np.asarray(e, float)
    e = e[np.isfinite(e)]
    return round(100.0 * float(np.mean(np.abs(e) <= tol)), 1), len(e)


def main():
    p_ref, f = float(sys.argv[1]), float(sys.argv[2])
    tag = sys.argv[3] if len(sys.argv) > 3 else f"abs_{p_ref:g}_{f:g}"
    gamma = float(sys.argv[4]) if len(sys.argv) > 4 else None
    C.friction_vehicle = abs_friction_vehicle(p_ref, f, gamma)
    t0 = time.perf_counter()
    fleet = epa.build_fleet(epa.read_test_cars(), exclude=tuple(epa.FLEET_PARTS))
    rows, fitted = epa.validate_fleet(fleet.vehicles, fleet.tests, physics=(epa.Physics.EXTENDED,), refit=True,
                                      progress=False, friction_kw_per_l=f if f else 1e-12)
    conv = rows[rows.powertrain == "Conv"]
    out = {"p_ref": p_ref, "f": f, "gamma": gamma, "s": round(time.perf_counter() - t0)}
    for split in ("fit", "holdout"):
        for proc in ("ftp", "bag1", "bag2", "bag3", "hwfet", "us06", "cold_ftp", "cold_bag1"):
            e = conv[(conv.split == split) & (conv.procedure == proc)].error_pct
            out[f"{split}_{proc}"] = share(e)[0]
            out[f"{split}_{proc}_med"] = round(float(np.nanmedian(e)), 1)
    out["fitted"] = {k: round(v, 4) for k, v in fitted.items() if not k.startswith("map_")}
    OUT.mkdir(exist_ok=True)
    rows.to_pickle(OUT / f"rows_{tag}.pkl")
    print(json.dumps(out))


if __name__ == "__main__":
    main()
