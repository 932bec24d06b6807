"""LeafSpy (Nissan Leaf OBD-II app) CSV logs.

Layout: a header ``Date/Time, Lat, Long, Elv, Speed, Gids, SOC, AHr, Pack Volts, Pack Amps, ...,
Ambient, ..., epoch time, Motor Pwr(100w), Aux Pwr(100w), A/C Pwr(250w), ..., Est Pwr Htr(250w),
...``, one row every ~5-7 s.  Particulars, all taken from the channel table
(``channels.toml`` ``[formats.leafspy]``):

* ``Lat`` / ``Long`` in degrees and minutes (``9 56.29469``); ``Elv`` the GPS altitude [m].
* ``Speed`` has no unit in its name: it follows the app's distance unit, which the odometer's name
  states (``Odo(km)`` -> km/h, ``Odo(mi)`` -> mph).
* ``Pack Volts`` x ``Pack Amps`` is the battery power; the pack current is positive when the pack
  discharges.  ``SOC`` is in units of 0.0001 %; ``Ambient`` in °F.
* Power channels in scaled units: ``(250w)`` is 250 W per count, ``(100w)`` 100 W.
* A day's file may hold several drives separated by key-off (the app logs nothing while the car
  is off): see :mod:`fastsim_panel.recordings.drives`.
* A day's continuation files (``..._2.csv``) have no header line: they are read with the
  layout in the table whose number of fields matches.
"""

from __future__ import annotations

import re

from fastsim_panel.errors import InputError, Problem
from fastsim_panel.recordings._pipeline import Parsed
from fastsim_panel.recordings._table import Table, split_line, to_float
from fastsim_panel.recordings.channels import FormatSpec, fold, headerless_layouts
from fastsim_panel.recordings.loggers import (
    datetime_seconds,
    find_column,
    match_header,
    parse_rows,
    require,
    time_column,
)

_STAMP = re.compile(r"^\d{1,2}/\d{1,2}/\d{4} \d{1,2}:\d{2}:\d{2}$")
_SPEED_UNIT_OF_ODO = {"km": "km/h", "mi": "mph", "miles": "mph"}
DATE_TIME_FORMAT = "%m/%d/%Y %H:%M:%S"


def headerless_header(first: str, sep: str) -> list[str] | None:
    """The LeafSpy header for a file whose first line is data (a continuation file), or None."""
    fields = split_line(first, sep)
    if not fields or not _STAMP.match(fields[0].strip()):
        return None
    for layout in headerless_layouts("leafspy"):
        if len(layout) == len(fields):
            return layout
    return None


def _speed_unit(table: Table) -> tuple[str | None, list[Problem]]:
    j = find_column(table.header, ("odo",))
    if j is None:
        return None, [Problem("LeafSpy log without an odometer column 'Odo(km)' / 'Odo(mi)': the unit of "
                              "'Speed' is not known", file=table.path)]
    unit = fold(table.header[j]).partition("(")[2].rstrip(")").strip()
    if unit not in _SPEED_UNIT_OF_ODO:
        return None, [Problem(f"odometer unit {unit!r} not km or mi: the unit of 'Speed' is not known",
                              **table.where(j))]
    return _SPEED_UNIT_OF_ODO[unit], []


def parse(table: Table, spec: FormatSpec, notes: list[str]) -> Parsed:
    """Rows of a LeafSpy log."""
    speed_unit, problems = _speed_unit(table)
    tj = time_column(table, spec)
    chosen, more = match_header(table, spec, special_units={"odo": speed_unit or "km/h"}, notes=notes)
    problems += more + require(table, spec, tj, chosen)
    if problems:
        raise InputError(problems)
    if fold(table.header[tj]) == "epoch time":
        t, _, bad = to_float(table.column(tj))
        if bad.any():
            k = int(bad.argmax())
            raise InputError(Problem(f"not a number: {table.column(tj).iloc[k]!r}", **table.where(tj, k)))
    else:
        t = datetime_seconds(table.column(tj), table, tj, DATE_TIME_FORMAT)
    return parse_rows(table, spec, t, chosen, notes, time_j=tj)
