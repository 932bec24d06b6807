"""Reading EPA's Test Car List: the CSV with its columns renamed to internal names.

:func:`read_test_cars` reads the list (one row per certification test) and checks it;
:class:`Procedure` names the test procedures validated.

References
----------
U.S. EPA, "Data on Cars used for Testing Fuel Economy" (Test Car List), model year 2022.
"""

from __future__ import annotations

import enum
import math
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from fastsim_panel.errors import InputError, Problem

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd



#: The bundled copy of EPA's 2022 test-car list (a subset; see its SOURCE.txt).
BUNDLED_TEST_CARS = Path(__file__).resolve().parents[1] / "data" / "epa_test_cars" / "22-tstcar.csv"


#: EPA column name -> internal name (renamed at the boundary; pvlib's VARIABLE_MAP idea).
VARIABLE_MAP: dict[str, str] = {
    "Model Year": "year",
    "Represented Test Veh Make": "make",
    "Represented Test Veh Model": "model",
    "Test Vehicle ID": "test_vehicle_id",
    "Test Veh Configuration #": "config",
    "Test Veh Displacement (L)": "displacement_l",
    "Vehicle Type": "vehicle_class",
    "Rated Horsepower": "rated_hp",
    "# of Cylinders and Rotors": "cylinders",
    "Tested Transmission Type Code": "trans_code",
    "Tested Transmission Type": "trans_type",
    "# of Gears": "gears",
    "Drive System Code": "drive_code",
    "Drive System Description": "drive",
    "Equivalent Test Weight (lbs.)": "etw_lb",
    "Test Number": "test_number",
    "Test Procedure Description": "procedure_desc",
    "Test Fuel Type Description": "fuel",
    "Test Category": "category",
    "RND_ADJ_FE": "fe_mpg",
    "FE_UNIT": "fe_unit",
    "FE Bag 1": "fe_bag1_mpg",
    "FE Bag 2": "fe_bag2_mpg",
    "FE Bag 3": "fe_bag3_mpg",
    "Target Coef A (lbf)": "a_lbf",
    "Target Coef B (lbf/mph)": "b_lbf_per_mph",
    "Target Coef C (lbf/mph**2)": "c_lbf_per_mph2",
    "Analytically Derived FE?": "adfe",
    "ADFE Test Number": "adfe_test_number",
    "ADFE Total Road Load HP": "adfe_road_load_hp",
    "ADFE Equiv. Test Weight (lbs.)": "adfe_etw_lb",
    "ADFE N/V Ratio": "adfe_n_v_ratio",
    "DT-Inertia Work Ratio Rating": "dt_iwr_pct",
    "DT-Absolute Speed Change Ratg": "dt_ascr_pct",
    "DT-Energy Economy Rating": "dt_eer_pct",
}


#: Columns an older list may lack (then: no analytically derived tests, no drive-quality ratings).
_OPTIONAL_COLUMNS = ("# of Cylinders and Rotors", "FE_UNIT", "Analytically Derived FE?", "ADFE Test Number",
                     "ADFE Total Road Load HP", "ADFE Equiv. Test Weight (lbs.)", "ADFE N/V Ratio",
                     "DT-Inertia Work Ratio Rating", "DT-Absolute Speed Change Ratg", "DT-Energy Economy Rating")


_REQUIRED = [c for c in VARIABLE_MAP if c not in _OPTIONAL_COLUMNS]


#: The list's code of a missing SAE J2951 drive-quality rating [%].
DT_MISSING_PCT = 99.99


class Procedure(enum.IntEnum):
    """Test procedures validated (the list's ``Test Category``; COLD_FTP = its "Cold CO" FTP)."""

    FTP = 0
    HWFET = 1
    US06 = 2
    COLD_FTP = 3
    SC03 = 4
    CD_UDDS = 5
    CD_HWY = 6


#: Test Category -> procedure of the warm tests (SC03, charge-depleting and 20 degF tests: see
#: :func:`build_fleet`).
_CATEGORY = {"FTP": Procedure.FTP, "HWY": Procedure.HWFET, "US06": Procedure.US06}


_FUEL_GASOLINE = ("Tier 2 Cert Gasoline", "Tier 3 E10 Premium Gasoline (9 RVP @Low Alt.)",
                  "Cold CO Regular (Tier 2)", "Cold CO Premium (Tier 2)",
                  "Cold CO E10 Premium Gasoline (Tier 3)")


_FUEL_DIESEL = ("Federal Cert Diesel 7-15 PPM Sulfur", "Cold CO Diesel 7-15 ppm Sulfur")


#: Sanity range of a test's fuel economy [mpg]; values outside are data errors (999, 0).
_FE_RANGE_MPG = (3.0, 150.0)


def read_test_cars(path: str | Path | None = None) -> "pd.DataFrame":
    """Read an EPA test-car list CSV and rename its columns to internal names.

    Parameters
    ----------
    path : str or Path, optional
        The CSV (EPA's ``YY-tstcar.csv`` layout, UTF-8 with or without BOM, or latin-1).
        ``None`` = the bundled 2022 list.

    Returns
    -------
    pandas.DataFrame
        One row per test, columns named as :data:`VARIABLE_MAP`'s values plus ``csv_row``
        (1-based line number in the file, header = line 1).

    Raises
    ------
    InputError
        Unreadable file, missing columns or non-numeric values in numeric columns.
    """
    import pandas as pd

    path = Path(path) if path is not None else BUNDLED_TEST_CARS
    if not path.exists():
        raise InputError(Problem("file not found", file=str(path)))
    try:
        try:
            df = pd.read_csv(path, encoding="utf-8-sig", dtype=str, keep_default_na=False)
        except UnicodeDecodeError:
            df = pd.read_csv(path, encoding="latin-1", dtype=str, keep_default_na=False)
    except (pd.errors.ParserError, pd.errors.EmptyDataError, OSError) as exc:
        raise InputError(Problem(f"cannot read as CSV: {exc}", file=str(path))) from None
    df.columns = [c.strip() for c in df.columns]
    missing = [c for c in _REQUIRED if c not in df.columns]
    if missing:
        raise InputError([
            Problem("required column missing (EPA test-car list layout)", file=str(path), column=c)
            for c in missing
        ])
    df = df[[c for c in VARIABLE_MAP if c in df.columns]].rename(columns=VARIABLE_MAP)
    df["csv_row"] = np.arange(2, len(df) + 2)
    problems: list[Problem] = []
    numeric = ["year", "config", "rated_hp", "gears", "etw_lb", "fe_mpg", "fe_bag1_mpg",
               "fe_bag2_mpg", "fe_bag3_mpg", "a_lbf", "b_lbf_per_mph", "c_lbf_per_mph2",
               "displacement_l", "cylinders", "adfe_road_load_hp", "adfe_etw_lb", "adfe_n_v_ratio",
               "dt_iwr_pct", "dt_ascr_pct", "dt_eer_pct"]
    inverse = {v: k for k, v in VARIABLE_MAP.items()}
    for col in numeric:
        if col not in df.columns:
            continue
        raw = df[col].str.strip()
        num = pd.to_numeric(raw, errors="coerce")
        bad = num.isna() & (raw != "")
        for idx in np.flatnonzero(bad.to_numpy())[:5]:
            problems.append(Problem(f"not a number: {raw.iloc[idx]!r}", file=str(path),
                                    column=inverse[col], row=int(df["csv_row"].iloc[idx])))
        if bad.sum() > 5:
            problems.append(Problem(f"... and {int(bad.sum()) - 5} more non-numeric values",
                                    file=str(path), column=inverse[col]))
        df[col] = num
    if problems:
        raise InputError(problems)
    if df.empty:
        raise InputError(Problem("no test rows", file=str(path)))
    for col in ("make", "model", "test_vehicle_id", "vehicle_class", "trans_code", "trans_type",
                "drive_code", "drive", "procedure_desc", "fuel", "category", "test_number"):
        df[col] = df[col].str.strip()
    for col in ("dt_iwr_pct", "dt_ascr_pct", "dt_eer_pct"):
        if col not in df.columns:
            df[col] = math.nan
        df.loc[np.isclose(df[col].astype(float), DT_MISSING_PCT), col] = math.nan
    flag = df["adfe"].str.strip().str.lower() if "adfe" in df.columns else pd.Series("", index=df.index)
    bad = ~flag.isin(["yes", "no", ""])
    if bad.any():
        idx = int(np.flatnonzero(bad.to_numpy())[0])
        raise InputError(Problem(f"expected Yes or No, got {df['adfe'].iloc[idx]!r}", file=str(path),
                                 column="Analytically Derived FE?", row=int(df["csv_row"].iloc[idx])))
    df["adfe"] = flag == "yes"
    if "adfe_test_number" not in df.columns:
        df["adfe_test_number"] = ""
    return df


def _fe_ok(v: float) -> bool:
    return v is not None and math.isfinite(v) and _FE_RANGE_MPG[0] <= v <= _FE_RANGE_MPG[1]
