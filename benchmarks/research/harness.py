"""Research harness: build the EPA fleet, run EXTENDED physics, cache the rows.

    python benchmarks/research/harness.py   # writes $TMPDIR/fr/{tests,rows}.pkl

Scratch code for the docs/decisions/epa-*.md notes (not part of the package).
"""
from __future__ import annotations

import pickle
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd

from fastsim_panel import epa

OUT = Path(tempfile.gettempdir()) / "fr"


def raw_extra() -> pd.DataFrame:
    """Extra columns of the list not in epa.testlist.VARIABLE_MAP, indexed by csv_row."""
    raw = pd.read_csv(epa.testlist.BUNDLED_TEST_CARS, encoding="utf-8-sig", dtype=str, keep_default_na=False)
    raw.columns = [c.strip() for c in raw.columns]
    raw["csv_row"] = np.arange(2, len(raw) + 2)
    return raw.set_index("csv_row")


def build():
    df = epa.read_test_cars()
    fleet = epa.build_fleet(df, exclude=tuple(epa.FLEET_PARTS))
    return df, fleet


def share(e, tol):
    e = np.asarray(e, float)
    e = e[np.isfinite(e)]
    return 100.0 * np.mean(np.abs(e) <= tol) if len(e) else float("nan"), len(e)


def main():
    OUT.mkdir(exist_ok=True)
    t0 = time.perf_counter()
    df, fleet = build()
    rows, fitted = epa.validate_fleet(fleet.vehicles, fleet.tests, physics=(epa.Physics.EXTENDED,), progress=False)
    print(f"{time.perf_counter() - t0:.0f} s", file=sys.stderr)
    with open(OUT / "base.pkl", "wb") as f:
        pickle.dump({"tests": fleet.tests, "rows": rows, "rejected": fleet.rejected,
                     "skipped": fleet.skipped_tests}, f)
    conv = rows[rows.powertrain == "Conv"]
    for split in ("fit", "holdout"):
        for proc in ("ftp", "hwfet", "cold_ftp"):
            s, n = share(conv[(conv.split == split) & (conv.procedure == proc)].error_pct, 5)
            print(split, proc, n, f"{s:.1f}")


if __name__ == "__main__":
    main()
