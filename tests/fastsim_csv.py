"""Private test helper: build Vehicle / Cycle objects from FASTSim 2 CSV files.

Used by the engine tests: FASTSim's column names are mapped onto
:class:`fastsim_panel.vehicle.Vehicle` fields by the package's one column table
(:data:`fastsim_panel.workbook.COLUMNS`).  Data: ``tests/data/reference/`` (FASTSim 2.1.5,
Apache-2.0, see SOURCE.txt there).
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from fastsim_panel.cycle import Cycle
from fastsim_panel.vehicle import Vehicle
from fastsim_panel.workbook import COLUMN_BY_NAME, HEADER_ALIASES, Record, parse_records
from fastsim_panel.workbook.parse import is_empty

REF_DIR = Path(__file__).parent / "data" / "reference"


def vehicle_from_params(params: dict[str, str]) -> Vehicle:
    """Vehicle from FASTSim column -> cell text, through the workbook's column table.

    Names are mapped and values parsed by :mod:`fastsim_panel.workbook` (``HEADER_ALIASES``,
    ``parse_records``), more leniently than :func:`~fastsim_panel.workbook.read_fastsim_csv`:
    empty cells and missing columns keep the Vehicle default, unknown columns, the
    validation columns and FASTSim's peak-efficiency overrides are ignored.
    """
    values: dict[str, str] = {}
    for name, raw in params.items():
        col = HEADER_ALIASES.get(name)
        if col is None or col.field is None or col.field.startswith("validation.") or is_empty(raw):
            continue
        values[col.name] = raw
    vehicles, _, problems = parse_records([Record(values, {})], present_columns=COLUMN_BY_NAME)
    if problems:
        raise ValueError("; ".join(str(p) for p in problems))
    return next(iter(vehicles.values()))


def db_vehicles(path: Path | None = None) -> dict[int, Vehicle]:
    """All rows of FASTSim_py_veh_db.csv keyed by ``selection``."""
    path = path or REF_DIR / "FASTSim_py_veh_db.csv"
    out = {}
    with open(path, newline="", encoding="utf-8") as f:
        for row in csv.DictReader(f):
            out[int(row["selection"])] = vehicle_from_params(row)
    return out


def vehdb_vehicle(path: Path) -> Vehicle:
    """One vehdb file ("Param Name,Param Value" rows)."""
    params = {}
    with open(path, newline="", encoding="utf-8") as f:
        rdr = csv.reader(f)
        next(rdr)
        for row in rdr:
            if len(row) >= 3 and row[1]:
                params[row[1]] = row[2]
    return vehicle_from_params(params)


def vehicle_for_source(source: str) -> Vehicle:
    """Vehicle named by a reference ``vehicle_source`` (``FASTSim_py_veh_db.csv#N`` or ``vehdb/<file>``)."""
    if source.startswith("FASTSim_py_veh_db.csv#"):
        return _DB()[int(source.split("#")[1])]
    return vehdb_vehicle(REF_DIR / "vehdb" / source.split("/", 1)[1])


_db_cache: dict = {}


def _DB():
    if not _db_cache:
        _db_cache.update(db_vehicles())
    return _db_cache


def load_cycle_csv(name: str) -> Cycle:
    """A FASTSim cycle CSV (cycSecs, cycMps, cycGrade, cycRoadType) from tests/data/reference/cycles."""
    path = REF_DIR / "cycles" / f"{name}.csv"
    with open(path, newline="", encoding="utf-8-sig") as f:
        rows = list(csv.DictReader(f))
    col = lambda k: np.array([float(r[k]) for r in rows])  # noqa: E731
    return Cycle(name, col("cycSecs"), col("cycMps"), col("cycGrade"), col("cycRoadType"))


def reference_rows() -> list[dict]:
    """Rows of fastsim_2_1_5_cycles.csv with numbers parsed (empty -> None)."""
    out = []
    with open(REF_DIR / "fastsim_2_1_5_cycles.csv", newline="", encoding="utf-8") as f:
        for row in csv.DictReader(f):
            r = dict(row)
            for k in ("mpgge", "kwh_per_mi", "dist_mi", "fuel_kwh", "ess_chem_kwh", "soc_init", "soc_final",
                      "max_speed_shortfall_mps"):
                r[k] = float(row[k]) if row[k] not in ("", None) else None
                if r[k] is not None and math.isnan(r[k]):
                    r[k] = None
            out.append(r)
    return out
