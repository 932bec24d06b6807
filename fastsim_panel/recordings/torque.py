"""Torque Pro (Android OBD-II app) CSV trip logs.

Layout: a header ``GPS Time, Device Time, Longitude, Latitude, GPS Speed (Meters/second),
Horizontal Dilution of Precision, Altitude, Bearing, G(x), G(y), G(z), G(calibrated)``, then one
column per logged PID named ``Name(unit)`` (``Speed (OBD)(km/h)``, ``Mass Air Flow Rate(g/s)``,
``Fuel flow rate/hour(l/hr)``, ``Engine Coolant Temperature(°C)``); ``Device Time`` is written
``05-Jan-2013 14:32:13.526``; a PID without a reading in a row is ``-``.  When logging restarts
into the same file Torque writes the header again: the rows after it are a new log (a drive
boundary).  Known names: ``channels.toml`` ``[formats.torque.names]``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from fastsim_panel.errors import InputError, Problem
from fastsim_panel.recordings._pipeline import Parsed
from fastsim_panel.recordings._table import Table
from fastsim_panel.recordings.channels import FormatSpec, fold
from fastsim_panel.recordings.loggers import (
    datetime_seconds,
    match_header,
    parse_rows,
    require,
    time_column,
)

if TYPE_CHECKING:
    pass

#: Torque's ``Device Time`` stamps
DEVICE_TIME_FORMAT = "%d-%b-%Y %H:%M:%S.%f"


def gps_time_seconds(table: Table, j: int) -> np.ndarray:
    """Seconds since 1970 (UTC) of Torque's ``GPS Time`` stamps, ``Tue Sep 03 17:13:06 GMT+02:00 2019``
    (Java's ``Date.toString()``: 1 s resolution, the phone's zone written as ``GMT+hh:mm``)."""
    import pandas as pd

    text = table.column(j).astype("string").str.strip()
    parts = text.str.extract(r"^\w{3} (\w{3} \d{1,2} \d{2}:\d{2}:\d{2}) (?:GMT|UTC)?([+-]\d{2}):?(\d{2})? (\d{4})$")
    stamps = pd.to_datetime(parts[0] + " " + parts[3], format="%b %d %H:%M:%S %Y", errors="coerce")
    hours = pd.to_numeric(parts[1], errors="coerce").fillna(0.0)
    minutes = pd.to_numeric(parts[2], errors="coerce").fillna(0.0) * np.sign(hours.where(hours != 0, 1.0))
    t = ((stamps - pd.Timestamp(0)).dt.total_seconds() - 3600.0 * hours - 60.0 * minutes).to_numpy(
        dtype=float, na_value=np.nan)
    bad = np.flatnonzero(np.isnan(t) & (text.fillna("") != "").to_numpy())
    if bad.size:
        raise InputError([Problem(f"not a Torque GPS time (e.g. 'Tue Sep 03 17:13:06 GMT+02:00 2019'): "
                                  f"{table.column(j).iloc[k]!r}", **table.where(j, int(k))) for k in bad[:10]])
    return t


def _repeated_headers(table: Table) -> np.ndarray:
    """Row positions holding the header again; a different header there is an error."""
    first = table.column(0).astype("string").str.strip().fillna("")
    at = np.flatnonzero(first.map(fold).to_numpy() == fold(table.header[0]))
    for k in at:
        cells = [fold(str(v)) for v in table.frame.iloc[k].tolist()]
        want = [fold(h) for h in table.header]
        if cells[:len(want)] != want:
            raise InputError(Problem("Torque started a new log with other columns here; split the file at "
                                     "this row and read each part", file=table.path, row=int(k) + table.first_row))
    return at


def parse(table: Table, spec: FormatSpec, notes: list[str]) -> Parsed:
    """Rows of a Torque Pro trip log; a repeated header starts a new log."""
    tj = time_column(table, spec)
    chosen, problems = match_header(table, spec, notes=notes)
    problems += require(table, spec, tj, chosen)
    if problems:
        raise InputError(problems)
    again = _repeated_headers(table)
    if again.size:
        keep = np.ones(table.n_rows, bool)
        keep[again] = False
        rows = np.flatnonzero(keep)
        table.frame = table.frame.iloc[rows].reset_index(drop=True)
        notes.append(f"the header is repeated {again.size} time(s): Torque restarted logging there")
    if fold(table.header[tj]) == "device time":
        t = datetime_seconds(table.column(tj), table, tj, DEVICE_TIME_FORMAT)
    else:
        t = gps_time_seconds(table, tj)
    p = parse_rows(table, spec, t, chosen, notes, time_j=tj)
    if again.size:
        p.rows = rows
        p.breaks = tuple(int(b) for b in np.searchsorted(rows, again))
    return p
