"""The fleet workbook: a normal vehicle workbook plus the measured values and the rejected configurations."""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING

from fastsim_panel._io import check_output_path
from fastsim_panel.epa.fleet import _MEASURED, _MEASURED_OPTIONAL, EpaFleet
from fastsim_panel.errors import InputError, Problem
from fastsim_panel.vehicle import Vehicle

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd



#: Sheets added to the fleet workbook beside the vehicle sheet.
TESTS_SHEET = "EPA tests"


REJECTED_SHEET = "EPA rejected"


def write_fleet_workbook(fleet: EpaFleet, path: str | Path, overwrite: bool = False) -> Path:
    """Write the fleet as a normal vehicle workbook plus the measured values.

    The ``Vehicles`` sheet is built by :func:`fastsim_panel.workbook.build_workbook` (as
    :func:`~fastsim_panel.workbook.write_workbook` writes it, so every other part of the
    tool reads it); sheet :data:`TESTS_SHEET` holds one row per vehicle with the
    descriptive columns and measured fuel economy [mpgge] of :attr:`EpaFleet.tests`, and
    :data:`REJECTED_SHEET` the configurations that could not make a vehicle, with the
    reason.  Saved atomically (:func:`fastsim_panel.workbook.save_atomic`).

    Parameters
    ----------
    fleet : EpaFleet
        From :func:`build_fleet`.
    path : str or Path
        The new ``.xlsx`` file.
    overwrite : bool
        Allow replacing an existing file (refused before anything is built otherwise).

    Returns
    -------
    Path
        The written file.
    """
    import openpyxl

    from fastsim_panel.workbook import build_workbook, save_atomic
    from fastsim_panel.workbook.xlsx import append_frame

    path = check_output_path(path, overwrite=overwrite)
    wb = build_workbook(fleet.vehicles)
    for title, frame in ((TESTS_SHEET, fleet.tests), (REJECTED_SHEET, fleet.rejected)):
        ws = wb.create_sheet(title)
        append_frame(ws, frame)
        ws.freeze_panes = "B2"
        for i, col in enumerate(frame.columns, start=1):
            ws.column_dimensions[openpyxl.utils.get_column_letter(i)].width = (
                48 if col in ("name", "reason") else max(10, min(30, len(col) + 2)))
    return save_atomic(wb, path, overwrite=overwrite)


def read_fleet_workbook(path: str | Path) -> tuple[list[Vehicle], "pd.DataFrame"]:
    """Read a fleet workbook written by :func:`write_fleet_workbook`.

    Parameters
    ----------
    path : str or Path
        The ``.xlsx`` fleet workbook.

    Returns
    -------
    vehicles : list of Vehicle
        From the vehicle sheet (through :func:`fastsim_panel.workbook.load_workbook`, so a
        user's edits of the vehicles are honoured).
    tests : pandas.DataFrame
        The :data:`TESTS_SHEET` rows of those vehicles, in the same order.

    Raises
    ------
    InputError
        Missing sheet or columns, or tests naming vehicles that are not in the vehicle sheet.
    """
    import openpyxl
    import pandas as pd

    from fastsim_panel import workbook

    path = Path(path)
    wbk = workbook.load_workbook(path)
    xl = openpyxl.load_workbook(path, read_only=True, data_only=True)
    try:
        if TESTS_SHEET not in xl.sheetnames:
            raise InputError(Problem(f"sheet '{TESTS_SHEET}' with the measured values is missing "
                                     "(write the fleet with 'fastsim-panel import-epa')", file=str(path)))
        rows = list(xl[TESTS_SHEET].iter_rows(values_only=True))
    finally:
        xl.close()
    if not rows:
        raise InputError(Problem("sheet is empty", file=str(path), sheet=TESTS_SHEET))
    header = [str(h) if h is not None else "" for h in rows[0]]
    need = ["name", "powertrain", "trans_group", "gears", "drive_code", "split",
            "displacement_l"] + list(_MEASURED)
    missing = [c for c in need if c not in header]
    if missing:
        raise InputError([Problem("column missing", file=str(path), sheet=TESTS_SHEET, column=c)
                          for c in missing])
    tests = pd.DataFrame([list(r) for r in rows[1:] if any(v is not None for v in r)], columns=header)
    for c in _MEASURED_OPTIONAL:
        if c not in tests.columns:
            tests[c] = math.nan
    for c in [*_MEASURED, *_MEASURED_OPTIONAL, "displacement_l", "gears"]:
        tests[c] = pd.to_numeric(tests[c], errors="coerce")
    unknown = [n for n in tests["name"] if n not in wbk.vehicles]
    if unknown:
        raise InputError([Problem(f"vehicle {n!r} is not in the vehicle sheet", file=str(path),
                                  sheet=TESTS_SHEET, column="name") for n in unknown[:10]])
    vehicles = [wbk.vehicles[n] for n in tests["name"]]
    return vehicles, tests.reset_index(drop=True)
