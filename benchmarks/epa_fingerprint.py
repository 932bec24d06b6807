"""Bit-exact fingerprint of the EPA import and fleet validation, to check that a refactoring changes nothing.

Builds the bundled 2022 test-car list into fleets (every powertrain and procedure; the
conventional-and-hybrid fleet without SC03, battery-electric, plug-in and fuel-cell vehicles;
every test with no drive-quality correction), writes and reads back the fleet workbook, and
runs :func:`fastsim_panel.epa.validate_fleet` on the whole fleet with all three physics
variants and the shipped values, and (``--refit``) once more refitting EXTENDED's values on the
fit half.  Every table, vehicle and fitted value is saved to a pickle.

Usage::

    python benchmarks/epa_fingerprint.py OUT.pkl [--refit]                  # write a fingerprint
    python benchmarks/epa_fingerprint.py OUT.pkl [--refit] --compare REF.pkl  # write and compare

The comparison is exact (``pandas.testing.assert_frame_equal(check_exact=True)``, vehicles
field by field, fitted values with ``==``): the exit status is 1 when anything differs.
"""

from __future__ import annotations

import argparse
import dataclasses
import inspect
import pickle
import sys
import tempfile
from pathlib import Path

#: name -> which parts of the list the fleet leaves out, and the measured-value options
FLEETS = {
    "all": {"exclude": (), "adfe": "exclude", "eer_correction": True},
    "conv_hev": {"exclude": ("sc03", "bev", "phev", "fcev"), "adfe": "exclude", "eer_correction": True},
    "raw": {"exclude": (), "adfe": "include", "eer_correction": False},
}
_OLD_FLAGS = {"sc03": "sc03", "bev": "electric", "phev": "plugin", "fcev": "fuel_cell"}


def _build(epa, df, exclude, **kw):
    """build_fleet across the API change of its opt-in flags to ``exclude``."""
    if "exclude" in inspect.signature(epa.build_fleet).parameters:
        return epa.build_fleet(df, exclude=exclude, **kw)
    return epa.build_fleet(df, **{flag: name not in exclude for name, flag in _OLD_FLAGS.items()}, **kw)


def _vehicle_record(v) -> dict:
    return {f.name: getattr(v, f.name) for f in dataclasses.fields(v)}


def fingerprint(refit: bool) -> dict:
    """Every table, vehicle and fitted value of the reference runs."""
    from fastsim_panel import epa

    df = epa.read_test_cars(None)
    out: dict = {"read_test_cars": df}
    fleets = {}
    for name, spec in FLEETS.items():
        fleet = _build(epa, df, **spec)
        fleets[name] = fleet
        out[f"{name}/tests"] = fleet.tests
        out[f"{name}/rejected"] = fleet.rejected
        out[f"{name}/skipped_tests"] = fleet.skipped_tests
        out[f"{name}/vehicles"] = [_vehicle_record(v) for v in fleet.vehicles]
    with tempfile.TemporaryDirectory() as tmp:
        path = epa.write_fleet_workbook(fleets["all"], Path(tmp) / "fleet.xlsx")
        vehicles, tests = epa.read_fleet_workbook(path)
    out["workbook/tests"] = tests
    out["workbook/vehicles"] = [_vehicle_record(v) for v in vehicles]
    fleet = fleets["all"]
    rows, fitted = epa.validate_fleet(fleet.vehicles, fleet.tests, progress=False)
    out["validate/rows"], out["validate/fitted"] = rows, fitted
    out["validate/summary"] = epa.summarize(rows, by=("split", "powertrain", "physics", "procedure"))
    if refit:
        rows, fitted = epa.validate_fleet(fleet.vehicles, fleet.tests, refit=True, progress=False)
        out["refit/rows"], out["refit/fitted"] = rows, fitted
    return out


def _same_vehicles(a: list, b: list) -> list[str]:
    if len(a) != len(b):
        return [f"{len(a)} vs {len(b)} vehicles"]
    diffs = []
    for i, (x, y) in enumerate(zip(a, b, strict=True)):
        bad = [k for k in set(x) | set(y) if repr(x.get(k)) != repr(y.get(k))]
        if bad:
            diffs.append(f"vehicle {i} ({x.get('name')}): {sorted(bad)}")
    return diffs


def compare(new: dict, ref: dict) -> list[str]:
    """Every difference between two fingerprints, one line each (empty: identical)."""
    import pandas as pd

    problems = [f"{k}: missing" for k in ref if k not in new] + [f"{k}: new" for k in new if k not in ref]
    for key in sorted(set(new) & set(ref)):
        a, b = new[key], ref[key]
        if isinstance(b, pd.DataFrame):
            try:
                pd.testing.assert_frame_equal(a, b, check_exact=True)
            except AssertionError as exc:
                problems.append(f"{key}: {str(exc).splitlines()[0:3]}")
        elif key.endswith("/vehicles"):
            problems.extend(f"{key}: {d}" for d in _same_vehicles(a, b))
        elif repr(a) != repr(b):
            problems.append(f"{key}: {a!r} != {b!r}")
    return problems


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", help="fingerprint file to write (.pkl)")
    ap.add_argument("--refit", action="store_true", help="also validate refitting EXTENDED's values")
    ap.add_argument("--compare", default=None, help="reference fingerprint to compare with")
    args = ap.parse_args(argv)
    fp = fingerprint(args.refit)
    Path(args.out).write_bytes(pickle.dumps(fp))
    print(f"wrote {args.out} ({len(fp)} entries)")
    if args.compare:
        problems = compare(fp, pickle.loads(Path(args.compare).read_bytes()))
        for p in problems:
            print("DIFF", p)
        print("identical" if not problems else f"{len(problems)} differences")
        return 1 if problems else 0
    return 0


if __name__ == "__main__":
    sys.exit(main())
