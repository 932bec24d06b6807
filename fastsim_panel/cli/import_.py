"""Import FASTSim vehicle CSV files into a new copy of a vehicle workbook.

Reads FASTSim 2 vehicle files -- the database layout (one vehicle per row, as
FASTSim_py_veh_db.csv) or single-vehicle files (rows 'Param Name,Param Value', as
fastsim/resources/vehdb/*.csv, current or legacy camelCase names) -- checks every
value, appends the vehicles to those of the workbook (default: the bundled one) and
writes the result to a NEW file given by --out; no input file is ever modified.

A vehicle whose name is already taken is an error (exit code 1) unless
--on-duplicate suffix is given, which renames it 'NAME (2)', 'NAME (3)', ...
Every problem is printed as 'error: FILE, row N, column 'C': rule'.

Examples:
  fastsim-panel import 2012_Ford_Fusion.csv --out my_vehicles.xlsx
  fastsim-panel import fleet_db.csv --workbook mine.xlsx --out mine_v2.xlsx --on-duplicate suffix
"""

from __future__ import annotations

import argparse
from pathlib import Path

from fastsim_panel.errors import InputError, Problem


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.formatter_class = argparse.RawDescriptionHelpFormatter  # keep the examples' layout
    parser.add_argument("files", nargs="+", type=Path, metavar="FILE.csv",
                        help="FASTSim vehicle CSV file(s)")
    parser.add_argument("--workbook", type=Path, default=None, metavar="W.xlsx",
                        help="workbook whose vehicles (and other sheets) are kept (default: bundled)")
    parser.add_argument("--out", type=Path, required=True, metavar="NEW.xlsx",
                        help="new workbook to write (must not exist)")
    parser.add_argument("--on-duplicate", choices=("error", "suffix"), default="error",
                        help="what to do with a name already in the workbook (default: error)")


def _unique_name(name: str, taken: set[str]) -> str:
    n = 2
    while f"{name} ({n})" in taken:
        n += 1
    return f"{name} ({n})"


def run(args: argparse.Namespace) -> int:
    from fastsim_panel.workbook import (
        NAME_COLUMN,
        bundled_workbook_path,
        load_workbook,
        read_fastsim_csv,
        write_workbook,
    )

    base_path = args.workbook or bundled_workbook_path()
    out = args.out
    sources = [base_path, *args.files]
    if any(out.resolve() == p.resolve() for p in sources):
        raise InputError(Problem("--out must be a new file, not one of the inputs", file=str(out)))
    if out.exists():
        raise InputError(Problem("output file already exists; choose a new name", file=str(out)))

    base = load_workbook(base_path)
    vehicles = dict(base.vehicles)
    problems: list[Problem] = []
    added: list[tuple[str, str]] = []
    for path in args.files:
        try:
            imported, file_problems = read_fastsim_csv(path)
        except InputError as exc:
            problems.extend(exc.problems)
            continue
        problems.extend(file_problems)
        for name, vehicle in imported.items():
            if name in vehicles:
                if args.on_duplicate == "error":
                    problems.append(Problem(
                        f"a vehicle named '{name}' is already in {base_path.name if name in base.vehicles else 'an earlier file'}"
                        " (use --on-duplicate suffix to import it as a renamed copy)",
                        file=str(path), column=NAME_COLUMN))
                    continue
                new_name = _unique_name(name, set(vehicles))
                vehicle = vehicle.replace(name=new_name)
                name = new_name
            vehicles[name] = vehicle
            added.append((name, str(path)))
    if problems:
        raise InputError(problems)
    write_workbook(vehicles, out, template=base_path, sheet_name=base.sheet_name)
    for name, path in added:
        print(f"imported '{name}' from {path}")
    print(f"wrote {len(vehicles)} vehicles ({len(added)} imported) to {out}")
    return 0
