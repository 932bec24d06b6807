"""What the logger readers share: header matching against ``channels.toml``, time columns, checks.

A logger format (:func:`fastsim_panel.recordings.channels.formats`) names the columns it knows;
:func:`match_header` finds them in a header, takes each unit from the name (or the table's default
unit), and :func:`parse_rows` turns the cells into channel values per row.  The readers of the
families (:mod:`.carscanner`, :mod:`.leafspy`, :mod:`.torque`, :mod:`.obd`) add what is their own.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from fastsim_panel.errors import InputError, Problem
from fastsim_panel.recordings._pipeline import Parsed
from fastsim_panel.recordings._table import Table, to_float
from fastsim_panel.recordings.channels import (
    FormatSpec,
    NameEntry,
    fold,
    formats,
    split_name_unit,
    unit_factor,
)

if TYPE_CHECKING:
    import pandas as pd

_S_PER_DAY = 86400.0
#: a phone or logger clock may step back this much between rows [s]: such rows are dropped with a note
CLOCK_JITTER_S = 2.0

#: channel sets that make a measured energy channel (any one set suffices)
ENERGY_SETS = (("battery_power_kw",), ("battery_voltage_v", "battery_current_a"), ("fuel_flow_cc_per_s",),
               ("fuel_rate_g_per_s",), ("maf_g_per_s",))


@dataclass(frozen=True)
class Column:
    """A header matched to a channel: column index, entry, unit as read, factor and offset."""

    j: int
    entry: NameEntry
    unit: str | None
    factor: float
    offset: float
    unit_from_table: bool = False  # the header has no unit: the table's unit for this format was used


def header_names(header: str) -> list[tuple[str, str | None]]:
    """Ways to read a header: the whole folded text without unit, then name and unit split."""
    whole = fold(header)
    name, unit = split_name_unit(header)
    return [(whole, None), (name, unit)] if unit is not None else [(whole, None)]


def present_names(header: list[str]) -> set[str]:
    return {n for h in header for n, _ in header_names(h)}


def find_column(header: list[str], names: tuple[str, ...]) -> int | None:
    """Index of the first header (in the order of ``names``) read as one of ``names``."""
    for want in names:
        for j, h in enumerate(header):
            if any(n == want for n, _ in header_names(h)):
                return j
    return None


def detect(header: list[str]) -> str | None:
    """The logger format of a header (``channels.toml``), or None."""
    present = present_names(header)
    for spec in formats().values():
        if not all(d in present for d in spec.detect):
            continue
        if spec.detect_any and not any(d in present for d in spec.detect_any):
            continue
        if spec.unit_style and not _speed_unit_style(header, spec):
            continue
        return spec.name
    return None


def _speed_unit_style(header: list[str], spec: FormatSpec) -> bool:
    opening = "(" if spec.unit_style == "paren" else "["
    for h in header:
        name, unit = split_name_unit(h)
        if unit is not None and name in spec.detect_any and fold(h).rstrip().endswith(")" if opening == "(" else "]"):
            return True
    return False


def match_header(table: Table, spec: FormatSpec, special_units: dict[str, str] | None = None,
                 notes: list[str] | None = None) -> tuple[dict[str, Column], list[Problem]]:
    """The format's known columns found in ``table.header``: channel -> :class:`Column`.

    Parameters
    ----------
    table : Table
        The file's cells.
    spec : FormatSpec
        The format.
    special_units : dict, optional
        A table unit resolved by the reader (LeafSpy's ``"odo"`` speed unit -> ``"km/h"``).
    notes : list of str, optional
        Receives a note for every duplicate column ignored.
    """
    special_units = special_units or {}
    chosen: dict[str, Column] = {}
    problems: list[Problem] = []
    for j, h in enumerate(table.header):
        for name, unit in header_names(h):
            entry = spec.names.get(name)
            if entry is None:
                continue
            from_table = unit is None
            unit = unit if unit is not None else special_units.get(entry.unit or "", entry.unit)
            if entry.channel in chosen:
                if notes is not None:
                    notes.append(f"column '{h}' ignored: '{table.header[chosen[entry.channel].j]}' already "
                                 f"gives {entry.channel}")
                break
            if unit == "deg min":
                chosen[entry.channel] = Column(j, entry, unit, 1.0, 0.0)
                break
            conv = None if unit is None else unit_factor(entry.kind, unit)
            if conv is None:
                problems.append(Problem(
                    f"{spec.title}: {entry.quantity} column with an unknown unit "
                    f"({unit or 'none'}); known {entry.kind} units: {', '.join(_kind_units(entry.kind))}",
                    **table.where(j)))
                break
            factor, offset = conv
            chosen[entry.channel] = Column(j, entry, unit, factor * entry.factor * entry.sign, offset, from_table)
            break
    return chosen, problems


def _kind_units(kind: str) -> list[str]:
    from fastsim_panel.recordings.channels import table as channel_table

    names = list(channel_table()["units"].get(kind, {}))
    return names + (["<N>w (N W per count)"] if kind == "power" else [])


def require(table: Table, spec: FormatSpec, time_j: int | None, chosen: dict[str, Column]) -> list[Problem]:
    """One problem naming what the format needs and did not find (time, speed, energy), or none."""
    lacking = []
    if time_j is None:
        lacking.append(f"a time column ({' or '.join(spec.time)})")
    if "speed_mps" not in chosen:
        lacking.append(f"a speed column ({' or '.join(spec.display_names(('speed',)))})")
    if not any(all(c in chosen for c in s) for s in ENERGY_SETS):
        lacking.append("a measured energy channel (" + energy_names(spec) + ")")
    if not lacking:
        return []
    return [Problem(f"{spec.title}: no {'; no '.join(lacking)}; columns found: {', '.join(table.header)}",
                    file=table.path)]


def energy_names(spec: FormatSpec) -> str:
    """The names of a format that give an energy channel, for messages."""
    q = {e.quantity for e in spec.names.values()}
    parts = []
    for group in (("battery_power",), ("battery_voltage", "battery_current"), ("fuel_flow",), ("fuel_rate",),
                  ("maf",)):
        if all(g in q for g in group):
            parts.append(" + ".join(f"'{spec.display_names((g,))[0]}'" for g in group))
    return " or ".join(parts)


def clock_seconds(col: pd.Series, table: Table, j: int, notes: list[str]) -> np.ndarray:
    """Seconds of a column of clock times ``hh:mm:ss[.fff]``, continued across midnight.

    A phone's clock restarts at 00:00:00 at midnight: wherever the time falls by more than 12 h
    from one reading to the next, 24 h are added to it and everything after it.
    """
    import pandas as pd

    text = col.astype("string").str.strip()
    td = pd.to_timedelta(text, errors="coerce")
    t = td.dt.total_seconds().to_numpy(dtype=float, na_value=np.nan)
    bad = np.flatnonzero(np.isnan(t) & text.notna().to_numpy() & (text.fillna("") != "").to_numpy())
    if bad.size:
        raise InputError([Problem(f"not a clock time hh:mm:ss: {col.iloc[k]!r}", **table.where(j, int(k)))
                          for k in bad[:10]])
    return unwrap_midnight(t, table, notes)


def unwrap_midnight(t: np.ndarray, table: Table, notes: list[str]) -> np.ndarray:
    """Clock seconds of day made continuous across midnight (see :func:`clock_seconds`)."""
    have = np.flatnonzero(~np.isnan(t))
    if have.size < 2:
        return t
    step = np.diff(t[have])
    wraps = np.flatnonzero(step < -_S_PER_DAY / 2)
    if wraps.size == 0:
        return t
    add = np.zeros(len(t))
    for w in wraps:
        add[have[w + 1]:] += _S_PER_DAY
        notes.append(f"the clock passes midnight at row {int(have[w + 1]) + table.first_row}: "
                     "24 h added to the times from there on")
    return t + add


def datetime_seconds(col: pd.Series, table: Table, j: int, fmt: str | None = None) -> np.ndarray:
    """Seconds since 1970 of a column of date-time stamps (``fmt`` a strptime format, or mixed)."""
    import pandas as pd

    text = col.astype("string").str.strip()
    stamps = pd.to_datetime(text, errors="coerce", format=fmt or "mixed")
    t = (stamps - pd.Timestamp(0)).dt.total_seconds().to_numpy(dtype=float, na_value=np.nan)
    bad = np.flatnonzero(np.isnan(t) & (text.fillna("") != "").to_numpy())
    if bad.size:
        raise InputError([Problem(f"not a date and time: {col.iloc[k]!r}", **table.where(j, int(k)))
                          for k in bad[:10]])
    return t


def parse_rows(table: Table, spec: FormatSpec, time_s: np.ndarray, chosen: dict[str, Column],
               notes: list[str], *, time_j: int, sparse: bool = False) -> Parsed:
    """Channel values per row (unit factors applied; text in a numeric column is an error)."""
    problems: list[Problem] = []
    raw: dict[str, np.ndarray] = {}
    for ch, c in chosen.items():
        col = table.column(c.j)
        if c.unit == "deg min":
            raw[ch] = degrees_minutes(col)
            continue
        vals, _, bad = to_float(col)
        for k in np.flatnonzero(bad)[:10]:
            problems.append(Problem(f"not a number: {col.iloc[k]!r}", **table.where(c.j, int(k))))
        raw[ch] = vals * c.factor + c.offset
        if c.entry.reverse_negative and (raw[ch] < 0).any():
            notes.append(f"column '{table.header[c.j]}': {int((raw[ch] < 0).sum())} negative readings "
                         "(reversing) taken as their magnitude")
            raw[ch] = np.abs(raw[ch])
    used = {c.j for c in chosen.values()} | {time_j}
    unread = [h.strip() for j, h in enumerate(table.header) if j not in used and h.strip()]
    if unread:
        shown = ", ".join(unread[:12]) + (f", ... ({len(unread) - 12} more)" if len(unread) > 12 else "")
        notes.append(f"{len(unread)} column(s) not in the channel table of {spec.title}, not read: {shown}")
    implied = [f"{table.header[c.j]} [{c.unit}]" for c in chosen.values() if c.unit_from_table]
    if implied:
        notes.append(f"units of {spec.title} for names without one: {', '.join(implied)}")
    if problems:
        raise InputError(problems)
    index = {ch: c.j for ch, c in chosen.items()} | {"time_s": time_j}

    def locate(ch: str, k: int | None) -> dict:
        return table.where(index[ch], k) if ch in index else dict(file=table.path)

    return Parsed(table.path, spec.name, time_s, raw, locate, notes, sparse=sparse, clock_jitter_s=CLOCK_JITTER_S)


def degrees_minutes(col: pd.Series) -> np.ndarray:
    """Decimal degrees of ``"<deg> <minutes>"`` cells (``"-84 6.17203"`` -> -84.1029); NaN if unreadable."""
    import pandas as pd

    parts = col.astype("string").str.strip().str.extract(r"^(-?)(\d+)\s+(\d+(?:\.\d*)?)$")
    deg = pd.to_numeric(parts[1], errors="coerce").to_numpy(dtype=float, na_value=np.nan)
    minutes = pd.to_numeric(parts[2], errors="coerce").to_numpy(dtype=float, na_value=np.nan)
    sign = np.where(parts[0].fillna("").to_numpy() == "-", -1.0, 1.0)
    return sign * (deg + minutes / 60.0)


def time_column(table: Table, spec: FormatSpec) -> int | None:
    return find_column(table.header, spec.time)


def parse_clock_log(table: Table, spec: FormatSpec, notes: list[str], *, sparse: bool) -> Parsed:
    """Rows of a log stamped with clock times ``hh:mm:ss[.fff]`` (Car Scanner, generic OBD-II)."""
    tj = time_column(table, spec)
    chosen, problems = match_header(table, spec, notes=notes)
    problems += require(table, spec, tj, chosen)
    if problems:
        raise InputError(problems)
    t = clock_seconds(table.column(tj), table, tj, notes)
    return parse_rows(table, spec, t, chosen, notes, time_j=tj, sparse=sparse)
