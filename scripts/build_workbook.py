"""Build the bundled vehicle workbook from FASTSim's vehicle database.

Usage::

    python scripts/build_workbook.py            # refuses to overwrite an existing workbook
    python scripts/build_workbook.py --force    # rebuild in place (atomic replace)
    python scripts/build_workbook.py --out other.xlsx

By default it writes the package's copy ``fastsim_panel/data/workbooks/vehicles.xlsx`` (what
the installed package reads) and then the same bytes to the repository's
``workbooks/vehicles.xlsx`` (the copy users browse and start from); tests check they are identical.

The source is the committed copy ``fastsim_panel/data/fastsim2/FASTSim_py_veh_db.csv``
(FASTSim 2.1.5, Apache-2.0; see SOURCE.txt there), followed by the two calibrated vehicles of
``fastsim_panel/data/calibrated_vehicles.csv`` (same format).  Every row is read and checked by
:func:`fastsim_panel.workbook.read_fastsim_csv`, which cleans the database's quirks
(``83%`` -> 0.83, empty ``veh_override_kg`` -> none, TRUE/FALSE -> booleans, list-valued
map columns kept as text lists, ``0`` in ``val_*`` / ``veh_year`` -> not known), and
written by :func:`fastsim_panel.workbook.write_workbook`, with a ``Thermal`` sheet listing the
bundled thermal parameter sets (one row per set) for users to copy and edit.  Rebuilding reproduces the
committed workbook cell for cell (tests/test_workbook_bundled.py checks it).
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

from fastsim_panel._io import atomic_write_bytes
from fastsim_panel.errors import InputError
from fastsim_panel.workbook import (
    THERMAL_SHEET,
    Table,
    TableColumn,
    bundled_workbook_path,
    read_fastsim_csv,
    write_workbook,
)

REPO_ROOT = Path(__file__).resolve().parents[1]
#: the repository's user-facing copy of the bundled workbook (same bytes as the package's)
TOP_LEVEL_COPY = REPO_ROOT / "workbooks" / "vehicles.xlsx"
SOURCE_CSV = REPO_ROOT / "fastsim_panel" / "data" / "fastsim2" / "FASTSim_py_veh_db.csv"
#: vehicles calibrated on real recordings (scripts/calibrate_camry.py, scripts/calibrate_i3.py),
#: appended after the FASTSim database rows
CALIBRATED_CSV = REPO_ROOT / "fastsim_panel" / "data" / "calibrated_vehicles.csv"


def thermal_table() -> Table:
    """The bundled thermal parameter sets (``fastsim_panel/data/thermal``) as a ``Thermal`` sheet.

    One row per set, one column per :class:`~fastsim_panel.thermal.params.ThermalParams`
    field; users copy a row, rename it and edit it to make their own set.
    """
    from fastsim_panel.thermal.params import get_param_set, list_param_sets, param_set_fields

    columns = tuple(TableColumn(f["name"], f["unit"], f["doc"]) for f in param_set_fields())
    rows = tuple(dataclasses.asdict(get_param_set(name)) for name in list_param_sets())
    return Table(columns, rows)


README_LINES = (
    ("what", "The 70 vehicles of the FASTSim 2 vehicle database, for fastsim_panel (and FASTSim users), "
             "then two vehicles calibrated on real recordings: 2018 Toyota Camry XLE (Argonne D3 hot "
             "dynamometer tests) and 2014 BMW i3 60Ah (TUM summer road trips); see "
             "fastsim_panel/data/calibrated_vehicles.SOURCE.txt."),
    ("sheet Vehicles", "One vehicle per row from row 4. Row 1: column groups; row 2: FASTSim column names "
                       "(hover for a description, unit and allowed range); row 3: units."),
    ("editing", "Add rows or edit values; drop-downs and ranges are checked by Excel and again, cell by cell, "
                "when fastsim_panel reads the file. Formulas are allowed. Empty optional cells = FASTSim default."),
    ("lists", "Efficiency maps are text lists like [0.10, 0.12, ...] with as many values as their power "
              "fractions (fc_pwr_out_perc: 12 by default, mc_pwr_out_perc: 11)."),
    ("sheet Thermal", "The bundled thermal parameter sets, one per row; copy a row, rename it and edit it "
                      "to make your own set. Rows of this sheet (edited or new) are the sets this workbook's "
                      "vehicles run with when the thermal model is on (fastsim-panel run --thermal)."),
    ("thermal_param_set", "Per vehicle (Vehicles sheet, misc group): the name of a Thermal-sheet row or bundled "
                          "set. Empty = the default of the vehicle class: car_si (gasoline conventional), "
                          "car_diesel (diesel), hybrid (HEV), phev (PHEV), bev (BEV). The thermal model is off "
                          "unless a run switches it on."),
    ("new columns", "Not in FASTSim 2: stop_start_aux_battery (stop/start on the 12 V battery), trans_num_gears "
                    "(transmission-dependent engine map), thermal_param_set. Empty = FASTSim's behaviour."),
    ("source", "FASTSim_py_veh_db.csv of fastsim 2.1.5, NREL, https://github.com/NREL/fastsim"),
    ("licence", "Apache-2.0, Copyright 2020 Alliance for Sustainable Energy, LLC (see LICENSE / NOTICE in "
                "fastsim_panel/data/fastsim2)."),
    ("rebuild", "python scripts/build_workbook.py --force"),
)


def readme_table() -> Table:
    """A short 'Read me' sheet: layout, editing rules, source and licence."""
    return Table((TableColumn("item"), TableColumn("text")),
                 tuple({"item": k, "text": v} for k, v in README_LINES))


def build(out: Path, overwrite: bool = False) -> int:
    """Build the workbook at ``out``; return the number of vehicles written."""
    vehicles, problems = read_fastsim_csv(SOURCE_CSV)
    calibrated, more = read_fastsim_csv(CALIBRATED_CSV)
    vehicles, problems = {**vehicles, **calibrated}, [*problems, *more]
    if problems:
        raise InputError(problems)
    write_workbook(vehicles, out, overwrite=overwrite, tables={THERMAL_SHEET: thermal_table(), "Read me": readme_table()})
    return len(vehicles)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=bundled_workbook_path(), help="output .xlsx")
    parser.add_argument("--force", action="store_true", help="replace an existing output file")
    args = parser.parse_args(argv)
    try:
        n = build(args.out, overwrite=args.force)
        if args.out.resolve() == bundled_workbook_path().resolve():
            atomic_write_bytes(TOP_LEVEL_COPY, args.out.read_bytes())
            print(f"copied to {TOP_LEVEL_COPY}")
    except InputError as exc:
        for problem in exc.problems:
            print(f"error: {problem}", file=sys.stderr)
        return 1
    print(f"wrote {n} vehicles to {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
