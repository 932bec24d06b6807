"""Bit-exact fingerprint of the engine's results, to check that a refactoring changes nothing.

Runs every vehicle of the bundled workbook on UDDS, HWFET and US06 through
``fastsim_panel.engine.simulate`` (traces on), a few runs under non-default conditions
(cold ambient with the thermal model, grade, added mass, headwind, extra aux load) and the
same runs once more through ``simulate_many`` (the parallel batch kernel), and saves every
per-step array, thermal-state array and raw summary value to an ``.npz`` file.

Usage::

    python benchmarks/engine_fingerprint.py OUT.npz                  # write a fingerprint
    python benchmarks/engine_fingerprint.py OUT.npz --compare REF.npz  # write and compare

The comparison is exact (``np.array_equal`` with ``equal_nan=True``): any difference in any
bit of any value is reported; the exit status is 1 when something differs.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

CYCLES = ("udds", "hwfet", "us06")
#: (label, conditions) of the extra runs, on UDDS, for a subset of vehicles
CONDITION_SETS = (
    ("cold_thermal", {"thermal": True, "ambient_temp_c": -7.0}),
    ("hot_thermal", {"thermal": True, "ambient_temp_c": 35.0}),
    ("grade", {"grade": 0.02}),
    ("added_mass", {"added_mass_kg": 300.0}),
    ("headwind", {"headwind_mps": 5.0}),
    ("aux", {"aux_kw": 2.0}),
)


def _record(out: dict, key: str, res) -> None:
    out[f"{key}/raw_summary"] = np.asarray(res.raw_summary, dtype=float)
    for name, arr in (res.traces or {}).items():
        out[f"{key}/trace/{name}"] = np.asarray(arr)
    for name, arr in (res.temps or {}).items():
        out[f"{key}/temps/{name}"] = np.asarray(arr)
    for name, val in res.summary.items():
        out[f"{key}/summary/{name}"] = np.asarray(np.nan if val is None else val, dtype=float)


def fingerprint() -> dict[str, np.ndarray]:
    """Every array and summary value of the reference runs, keyed ``run/kind/name``."""
    import fastsim_panel
    from fastsim_panel.engine import simulate, simulate_many

    vehicles = list(fastsim_panel.load_workbook().vehicles.values())
    cycles = {c: fastsim_panel.load_cycle(c) for c in CYCLES}
    out: dict[str, np.ndarray] = {}
    for vi, veh in enumerate(vehicles):
        for cname, cyc in cycles.items():
            _record(out, f"single/{vi}:{veh.name}/{cname}", simulate(veh, cyc))
    subset = vehicles[::3]
    for label, cond in CONDITION_SETS:
        for vi, veh in enumerate(subset):
            _record(out, f"cond/{label}/{vi}:{veh.name}", simulate(veh, cycles["udds"], **cond))
    batch = simulate_many(vehicles, list(cycles.values()))
    for j, res in enumerate(batch):
        _record(out, f"batch/{j}:{res.vehicle.name}/{res.cycle.name}", res)
    batch = simulate_many(subset, cycles["udds"], conditions={"thermal": True, "ambient_temp_c": -7.0})
    for j, res in enumerate(batch):
        _record(out, f"batch_cold/{j}:{res.vehicle.name}", res)
    batch = simulate_many(vehicles, cycles["udds"], traces=False)
    for j, res in enumerate(batch):
        _record(out, f"batch_notrace/{j}:{res.vehicle.name}", res)
    return out


def compare(new: dict, ref: dict) -> list[str]:
    """Keys whose arrays are not exactly equal (or present in only one of the two)."""
    bad = []
    for key in sorted(set(new) | set(ref)):
        if key not in new or key not in ref:
            bad.append(f"{key}: only in {'reference' if key in ref else 'new'}")
            continue
        a, b = np.asarray(new[key]), np.asarray(ref[key])
        if a.shape != b.shape or a.dtype != b.dtype:
            bad.append(f"{key}: shape/dtype {a.shape} {a.dtype} vs {b.shape} {b.dtype}")
            continue
        equal_nan = a.dtype.kind in "fc"
        if not np.array_equal(a, b, equal_nan=equal_nan):
            diff = np.max(np.abs(a.astype(float) - b.astype(float))) if a.size else 0.0
            bad.append(f"{key}: differs (max abs difference {diff:.3e})")
    return bad


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", help="fingerprint file to write (.npz)")
    ap.add_argument("--compare", metavar="REF.npz", help="reference fingerprint to compare against")
    args = ap.parse_args(argv)
    fp = fingerprint()
    np.savez_compressed(args.out, **fp)
    print(f"{len(fp)} arrays written to {args.out}")
    if args.compare:
        with np.load(args.compare) as ref:
            bad = compare(fp, {k: ref[k] for k in ref.files})
        if bad:
            print(f"{len(bad)} of {len(fp)} arrays differ:")
            for line in bad[:50]:
                print("  " + line)
            return 1
        print(f"bit-identical to {args.compare}: all {len(fp)} arrays equal")
    return 0


if __name__ == "__main__":
    sys.exit(main())
