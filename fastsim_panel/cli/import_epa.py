"""Build a vehicle workbook from an EPA test-car list (one base vehicle per tested configuration).

Reads EPA's "Test Car List" CSV (e.g. 22-tstcar.csv; the bundled 2022 list when FILE is
omitted), converts road-load coefficients A/B/C to drag and rolling resistance, takes test
weight, rated power, fuel, transmission and drive from the list and documented defaults for
the rest (see fastsim_panel.epa).  Every powertrain and procedure of the list is built
unless --exclude leaves it out.  Writes a normal vehicle workbook plus the sheets
'EPA tests' (measured fuel economy per procedure and FTP bag) and 'EPA rejected'
(configurations that could not make a vehicle, with the reason).
"""

from __future__ import annotations

import argparse
import sys


#: ``--exclude`` choices: the parts of ``fastsim_panel.epa.FLEET_PARTS`` (named here so that
#: building the parser does not import the epa package; a test keeps the two equal).
EXCLUDE_CHOICES = {
    "sc03": "the SC03 air-conditioning tests",
    "bev": "battery-electric vehicles",
    "phev": "plug-in hybrids",
    "fcev": "fuel-cell vehicles",
}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("file", nargs="?", default=None,
                        help="EPA test-car list CSV (default: the bundled 2022 list)")
    parser.add_argument("--out", required=True, help="new workbook to write (.xlsx)")
    parser.add_argument("--force", "--overwrite", dest="overwrite", action="store_true",
                        help="replace --out if it exists")
    parser.add_argument("--exclude", nargs="+", action="extend", default=[], metavar="PART",
                        choices=list(EXCLUDE_CHOICES),
                        help="leave parts of the list out (default: build all of it): "
                             + "; ".join(f"{k} = {v}" for k, v in EXCLUDE_CHOICES.items())
                             + ".  SC03 tests are modelled as 40 CFR 1066.835 runs them; battery-electric rows "
                               "whose MPGe is really kWh/100 mi are listed as unit errors; the plug-in hybrids' "
                               "charge-depleting rows carry no value in the 2022 list and are listed as skipped")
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
    fleet = epa.build_fleet(df, exclude=args.exclude, adfe=args.adfe, eer_correction=args.eer_correction)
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
