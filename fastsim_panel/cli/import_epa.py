"""Build a vehicle workbook from an EPA test-car list (one base vehicle per tested configuration).

Reads EPA's "Test Car List" CSV (e.g. 22-tstcar.csv; the bundled 2022 list when FILE is
omitted), converts road-load coefficients A/B/C to drag and rolling resistance, takes test
weight, rated power, fuel, transmission and drive from the list and documented defaults for
the rest (see fastsim_panel.epa).  Writes a normal vehicle workbook plus the sheets
'EPA tests' (measured fuel economy per procedure and FTP bag) and 'EPA rejected'
(configurations that could not make a vehicle, with the reason).
"""

from __future__ import annotations

import argparse
import sys


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("file", nargs="?", default=None,
                        help="EPA test-car list CSV (default: the bundled 2022 list)")
    parser.add_argument("--out", required=True, help="new workbook to write (.xlsx)")
    parser.add_argument("--force", "--overwrite", dest="overwrite", action="store_true",
                        help="replace --out if it exists")
    parser.add_argument("--sc03", action="store_true",
                        help="keep the SC03 air-conditioning tests (validate-fleet models them as 40 CFR "
                             "1066.835 runs them: preconditioning drive, 10-minute key-off soak under "
                             "850 W/m2, SC03 at 35 degC with the AC on)")
    parser.add_argument("--electric", action="store_true",
                        help="build battery-electric vehicles and keep their charge-depleting UDDS / highway "
                             "tests (rows whose MPGe is really kWh/100 mi are listed as unit errors)")
    parser.add_argument("--plugin", action="store_true",
                        help="build plug-in hybrids and keep their charge-sustaining tests (their charge-"
                             "depleting rows carry no value in the 2022 list and are listed as skipped)")
    parser.add_argument("--fuel-cell", dest="fuel_cell", action="store_true",
                        help="build fuel-cell vehicles and keep their hydrogen FTP / highway tests (mi/kg)")
    parser.add_argument("--adfe", choices=("include", "exclude", "only"), default="exclude",
                        help="tests whose value is analytically derived from another configuration "
                             "('Analytically Derived FE?' = Yes, 40 CFR 600.006): drop them (default: "
                             "validate against measurements only, as benchmarks/fleet_validation.py does), "
                             "keep them with the measured ones, or keep only them")
    parser.add_argument("--eer-correction", dest="eer_correction", action=argparse.BooleanOptionalAction,
                        default=True,
                        help="correct each measured value to the schedule by its drive-quality rating "
                             "(SAE J2951 energy economy rating, tractive share of the fuel only) before the "
                             "mean of repeats, as benchmarks/fleet_validation.py does (default; "
                             "--no-eer-correction keeps the list's values)")
    parser.add_argument("--rejected-csv", default=None,
                        help="also write the rejected configurations to this CSV")


def run(args: argparse.Namespace) -> int:
    from fastsim_panel import epa

    df = epa.read_test_cars(args.file)
    fleet = epa.build_fleet(df, sc03=args.sc03, electric=args.electric, plugin=args.plugin,
                            fuel_cell=args.fuel_cell, adfe=args.adfe, eer_correction=args.eer_correction)
    if not fleet.vehicles:
        print("error: no configuration of the list could make a vehicle", file=sys.stderr)
        return 1
    path = epa.write_fleet_workbook(fleet, args.out, overwrite=args.overwrite)
    counts = fleet.tests["powertrain"].value_counts().to_dict()
    print(f"{len(df)} tests -> {len(fleet.vehicles)} vehicles "
          f"({', '.join(f'{v} {k}' for k, v in counts.items())}); "
          f"{len(fleet.rejected)} configurations rejected, {len(fleet.skipped_tests)} tests not used")
    if len(fleet.rejected):
        for reason, n in fleet.rejected["reason"].str.split(";").str[0].value_counts().items():
            print(f"  rejected x{n}: {reason}")
    unit = fleet.skipped_tests[fleet.skipped_tests["reason"].str.startswith("unit error")]
    for r in unit.itertuples():
        print(f"  csv row {r.csv_row} ({r.name}): {r.reason}")
    if args.rejected_csv:
        from fastsim_panel._io import atomic_write

        atomic_write(args.rejected_csv, lambda tmp: fleet.rejected.to_csv(tmp, index=False))
    print(f"wrote {path}")
    return 0
