"""What a vehicle-level fit across the i3 trips finds, and what it would find with another shared term.

    python benchmarks/research/vehicle_level_variants.py --cases DIR [--out STEM]

All case folders of DIR (``recording.csv`` + ``truth.json``; the vehicle and optional ``workbook``
from the first ``truth.json``) are prepared as the multi-recording diagnosis does
(:func:`fastsim_panel.diagnosis.search.prepare_trip`) and fitted by
:func:`fastsim_panel.diagnosis.vehicle_level.fit_vehicle_level` once per variant.  A variant
replaces, *in this process only*, what the shared parameter scales (the grid of scaled vehicles):

=============  =====================================================================================
``motor_map``  the diagnosis as it is: the motor-map scale ``mc_eff_scale`` on ``MC_SCALE_GRID``
``mass``       the vehicle's test mass x g, g on 0.90 ... 1.60 (a shared inertia / mass deficit)
``rr``         the rolling-resistance coefficient x g, g on 0.70 ... 2.00
``drag``       the drag coefficient x g, g on 0.80 ... 1.40
=============  =====================================================================================

each with the per-recording road-load term (``RR_PROBE``) as it is, and without it (``_no_rr``:
``RR_PROBE = 0``, so only the per-recording offset is left to each trip).  Reported: the fitted
multiplier, its fold interval, the held-out evidence summed over the recordings (a vehicle-level
finding needs >= 3 and a multiplier off its grid bound), and the shared base load.

Development trips only: in-sample figures.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

GRIDS = {
    "mass": (0.90, 1.0, 1.05, 1.10, 1.15, 1.20, 1.25, 1.30, 1.40, 1.50, 1.60),
    "rr": (0.70, 0.85, 1.0, 1.15, 1.30, 1.45, 1.60, 1.80, 2.00),
    "drag": (0.80, 0.90, 1.0, 1.05, 1.10, 1.15, 1.20, 1.30, 1.40),
}


def _scaled(kind: str):
    """A replacement of ``vehicle_level._scaled_vehicles``: the vehicle with ``kind`` x g per grid point."""
    from fastsim_panel.calibration import current_value

    def scaled(vehicle, scale_name, grid):
        if kind == "mass":
            m0 = current_value(vehicle, "mass_override_kg")
            return tuple(vehicle.replace(mass_override_kg=m0 * g) for g in grid)
        if kind == "rr":
            return tuple(vehicle.replace(wheel_rr_coef=vehicle.wheel_rr_coef * g) for g in grid)
        return tuple(vehicle.replace(drag_coef=vehicle.drag_coef * g) for g in grid)
    return scaled


def fit_variant(vehicle, trips, variant: str) -> dict:
    """``fit_vehicle_level`` with the variant's shared term (module attributes restored after)."""
    from fastsim_panel.diagnosis import search as S
    from fastsim_panel.diagnosis import vehicle_level as VL

    kind = variant.replace("_no_rr", "")
    saved = (VL._scaled_vehicles, VL.MC_SCALE_GRID, VL.RR_PROBE)
    try:
        if kind != "motor_map":
            VL._scaled_vehicles = _scaled(kind)
            VL.MC_SCALE_GRID = GRIDS[kind]
        if variant.endswith("_no_rr"):
            VL.RR_PROBE = 0.0
        f = VL.fit_vehicle_level(vehicle, trips, S._simulate_many_fn(None))
    finally:
        VL._scaled_vehicles, VL.MC_SCALE_GRID, VL.RR_PROBE = saved
    return {"variant": variant, "multiplier": f.scale, "interval": f.scale_interval, "evidence": f.scale_evidence,
            "at_edge": f.scale_at_edge, "found": bool(f.scale_evidence >= 3.0 and not f.scale_at_edge),
            "base_load_kw": f.base_load_kw, "base_load_evidence": f.base_load_evidence,
            "per_trip_gain": {p["name"]: p["scale_loglik_gain"] for p in f.per_trip},
            "offsets_kw": dict(zip([p["name"] for p in f.per_trip], f.offsets_kw, strict=True))}


def main(argv=None) -> int:
    import fastsim_panel as fp
    from fastsim_panel.calibration import current_value, find_vehicle
    from fastsim_panel.diagnosis.search import prepare_trip

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=Path, required=True)
    ap.add_argument("--variants", default="motor_map,motor_map_no_rr,mass,mass_no_rr,rr,rr_no_rr,drag,drag_no_rr")
    ap.add_argument("--out", type=Path, default=None, help="write STEM.json")
    a = ap.parse_args(argv)
    cases = sorted(p for p in a.cases.iterdir() if (p / "truth.json").exists())
    t0 = json.loads((cases[0] / "truth.json").read_text())
    veh = (fp.load_workbook((cases[0] / t0["workbook"]).resolve()).vehicles[t0["vehicle"]] if t0.get("workbook")
           else find_vehicle(t0["vehicle"]))
    trips = [prepare_trip(fp.load_recording(c / "recording.csv"), veh) for c in cases]
    out = {"vehicle": veh.name, "mass_kg": current_value(veh, "mass_override_kg"), "variants": []}
    for v in a.variants.split(","):
        r = fit_variant(veh, trips, v)
        out["variants"].append(r)
        print(f"{v:16} x{r['multiplier']:.3f} {r['interval']} evidence {r['evidence']:+.2f} edge {r['at_edge']} "
              f"found {r['found']} base load {r['base_load_kw']:+.2f} kW ({r['base_load_evidence']:+.1f})", flush=True)
    if a.out:
        from fastsim_panel._io import atomic_write_text

        atomic_write_text(a.out.with_suffix(".json"), json.dumps(out, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
