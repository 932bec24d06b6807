"""A new vehicle from a similar one: copy its row, set the published figures by column name.

A car that is not in the workbook is made from one of the same architecture and size:
:func:`derive_vehicle` copies that vehicle's row, sets the values given by workbook column
name (``veh_override_kg``, ``drag_coef``, ``ess_max_kwh``, ...: the spec-sheet figures) and
checks the result with the workbook reader's own rules (:func:`~fastsim_panel.workbook.parse.parse_records`);
:func:`write_new_vehicle_workbook` writes a new workbook holding every row of the source
unchanged plus the new row.  The source workbook is never modified.

The copied row's validation figures (``val_*``: the EPA label and 0-60 time of the
*copied* car) are cleared unless set, since they would be compared with the new car's
results.
"""

from __future__ import annotations

import copy
import difflib
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

from fastsim_panel.errors import InputError, Problem
from fastsim_panel.vehicle import Vehicle
from fastsim_panel.workbook.columns import COLUMN_BY_NAME, COLUMNS, HEADER_ALIASES, NAME_COLUMN
from fastsim_panel.workbook.parse import Record, parse_records

#: columns a ``--set`` may not name: the name has its own option, ``selection`` is renumbered
NOT_SETTABLE = ("selection", NAME_COLUMN)


@dataclass(frozen=True)
class Change:
    """One column of the new vehicle that differs from the copied one.

    Parameters
    ----------
    column : str
        Workbook column name.
    old, new : object
        Cell values in workbook units (``None`` = empty cell).
    unit : str
        Workbook unit of the column.
    """

    column: str
    old: Any
    new: Any
    unit: str

    def describe(self) -> str:
        unit = "" if self.unit in ("-", "") else f" {self.unit}"
        return f"{self.column}: {_show(self.old)} -> {_show(self.new)}{unit}"


def _show(value: Any) -> str:
    return "(empty)" if value is None else f"{value:g}" if isinstance(value, float) else str(value)


@dataclass(frozen=True)
class NewVehicle:
    """A vehicle derived from another: the result of :func:`derive_vehicle`.

    Parameters
    ----------
    vehicle : Vehicle
        The new vehicle, checked by the workbook's rules.
    like : str
        Name of the vehicle it was copied from.
    changes : tuple of Change
        The columns set (in the order given), then the copied values that were cleared
        (the validation figures).
    set_columns : tuple of str
        The columns that were set.
    notes : tuple of str
        Consequences worth telling the user (e.g. a mass override that hides a component change).
    """

    vehicle: Vehicle
    like: str
    changes: tuple[Change, ...] = ()
    set_columns: tuple[str, ...] = ()
    notes: tuple[str, ...] = field(default=())

    def summary_lines(self) -> list[str]:
        """What was copied and what was set, one line each (printed by the command line)."""
        n_cols = sum(1 for c in COLUMNS if c.field is not None)
        lines = [f"copied '{self.like}' ({n_cols} columns) as '{self.vehicle.name}'"]
        set_ = [c for c in self.changes if c.column in self.set_columns]
        cleared = [c.column for c in self.changes if c.column not in self.set_columns]
        lines += [f"  set {c.describe()}" for c in set_]
        if cleared:
            lines.append(f"  cleared {len(cleared)} validation figures of '{self.like}' "
                         f"({', '.join(cleared)}): they are not the new car's")
        lines += [f"  note: {n}" for n in self.notes]
        return lines


def close_names(query: str, names: list[str], n: int = 5, cutoff: float = 0.6) -> list[str]:
    """Names closest to ``query``: whole-name similarity, or of any run of as many words.

    So ``"corola"`` finds ``"2016 TOYOTA Corolla 4cyl 2WD"`` and ``"prius two"`` the Prius.

    Parameters
    ----------
    query : str
        The name asked for.
    names : list of str
        The names there are.
    n : int
        At most this many.
    cutoff : float
        Least similarity (0..1, :class:`difflib.SequenceMatcher` ratio).
    """
    q = query.lower().strip()
    k = max(1, len(q.split()))
    scored = []
    for name in names:
        low = name.lower()
        words = low.split()
        windows = [" ".join(words[i:i + k]) for i in range(max(1, len(words) - k + 1))]
        score = max([difflib.SequenceMatcher(None, q, low).ratio()]
                    + [difflib.SequenceMatcher(None, q, w).ratio() for w in windows])
        if score >= cutoff:
            scored.append((-score, name))
    return [name for _, name in sorted(scored)[:n]]


def settable_column(text: str) -> str:
    """The workbook column a ``--set`` names (current or legacy FASTSim name), or InputError.

    Parameters
    ----------
    text : str
        Column name as typed.
    """
    key = text.strip()
    col = HEADER_ALIASES.get(key)
    if col is None:
        lower = {c.name.lower(): c for c in COLUMNS}
        col = lower.get(key.lower())
    if col is None or col.name in NOT_SETTABLE:
        if col is not None:
            why = "the new name is given separately" if col.name == NAME_COLUMN else "it is numbered on save"
            raise InputError(Problem(f"column '{col.name}' cannot be set ({why})"))
        names = [c.name for c in COLUMNS if c.name not in NOT_SETTABLE]
        close = difflib.get_close_matches(key.lower(), names, n=4, cutoff=0.5)
        hint = f"; did you mean {', '.join(close)}?" if close else (
            "; the workbook's columns are listed in docs/guide/workbook.rst")
        raise InputError(Problem(f"unknown workbook column '{key}'{hint}"))
    return col.name


def parse_settings(items: list[str]) -> dict[str, str]:
    """``COLUMN=VALUE`` texts as column name -> value text; every bad item reported at once.

    Parameters
    ----------
    items : list of str
        E.g. ``["veh_override_kg=1800", "drag_coef=0.29"]``; ``COLUMN=`` empties the cell.
    """
    settings: dict[str, str] = {}
    problems: list[Problem] = []
    for item in items:
        column, sep, value = item.partition("=")
        if not sep or not column.strip():
            problems.append(Problem(f"--set {item!r}: expected COLUMN=VALUE, e.g. veh_override_kg=1800"))
            continue
        try:
            name = settable_column(column)
        except InputError as exc:
            problems.extend(exc.problems)
            continue
        if name in settings:
            problems.append(Problem(f"--set names column '{name}' twice"))
            continue
        settings[name] = value.strip()
    if problems:
        raise InputError(problems)
    return settings


def derive_vehicle(like: Vehicle, name: str, settings: Mapping[str, Any]) -> NewVehicle:
    """``like`` copied under ``name`` with workbook columns set, checked by the reader's rules.

    Parameters
    ----------
    like : Vehicle
        The similar vehicle to copy.
    name : str
        The new vehicle's name (``Scenario name``).
    settings : dict
        Workbook column name -> value in workbook units (number, or text as typed in a
        cell: ``"1800"``, ``"TRUE"``, ``"[0, 0.5, 1]"``; ``""`` or ``None`` empties the cell).

    Returns
    -------
    NewVehicle
        The vehicle, the changes from ``like`` and notes.

    Raises
    ------
    InputError
        One Problem per bad value or unknown column, naming the column and the rule broken.
    """
    from fastsim_panel.workbook.write import vehicle_to_row

    settings = {settable_column(k): v for k, v in settings.items()}
    old = vehicle_to_row(like)
    row = {**old, NAME_COLUMN: name}
    for col in COLUMNS:
        if col.field is not None and col.field.startswith("validation."):
            row[col.name] = None  # the copied car's EPA figures, not the new car's
    row.update({k: (None if isinstance(v, str) and not v.strip() else v) for k, v in settings.items()})
    vehicles, _, problems = parse_records([Record(values=row, cells={}, row=None)], present_columns=list(row))
    if problems:
        raise InputError([_setting_problem(p, settings) for p in problems])
    vehicle = next(iter(vehicles.values()))
    new = vehicle_to_row(vehicle)
    order = list(settings) + [c.name for c in COLUMNS if c.name not in settings]
    changes = tuple(Change(c, old[c], new[c], COLUMN_BY_NAME[c].unit) for c in order
                    if c in settings or (c not in NOT_SETTABLE and old[c] != new[c]))
    return NewVehicle(vehicle=vehicle, like=like.name, changes=changes, set_columns=tuple(settings),
                      notes=tuple(_notes(like, vehicle, settings)))


def _setting_problem(p: Problem, settings: Mapping[str, Any]) -> Problem:
    """A reader problem of the new row, told as the ``--set`` (or name) that caused it."""
    if p.column in settings:
        return Problem(f"{p.column}={_show(settings[p.column])}: {p.message}")
    if p.column == NAME_COLUMN:
        return Problem(f"new vehicle name: {p.message}")
    return Problem(f"{p.message} (value copied from the similar vehicle; set {p.column} too)", column=p.column)


_MASS_COLUMNS = ("glider_kg", "cargo_kg", "fc_max_kw", "fc_base_kg", "fc_kw_per_kg", "mc_max_kw",
                 "mc_pe_kg_per_kw", "mc_pe_base_kg", "ess_max_kwh", "ess_max_kw", "ess_kg_per_kwh",
                 "ess_base_kg", "fs_kwh", "fs_kwh_per_kg", "comp_mass_multiplier")


def _notes(like: Vehicle, vehicle: Vehicle, settings: Mapping[str, Any]) -> list[str]:
    notes = []
    if vehicle.mass_override_kg is not None and "veh_override_kg" not in settings:
        touched = [c for c in _MASS_COLUMNS if c in settings]
        if touched:
            notes.append(f"veh_override_kg ({vehicle.mass_override_kg:g} kg, copied) fixes the vehicle mass, so "
                         f"{', '.join(touched)} do not change it; set veh_override_kg to the new car's mass")
    if vehicle.powertrain is not like.powertrain:
        notes.append(f"powertrain changed from {like.powertrain.value} to {vehicle.powertrain.value}: "
                     "check the component sizes copied from the similar vehicle")
    return notes


def find_like(vehicles: Mapping[str, Vehicle], like: str, source: str | None = None,
              option: str = "--like") -> Vehicle:
    """A vehicle by exact, then case-insensitive name; an unknown name's error lists the closest.

    Parameters
    ----------
    vehicles : dict
        Name -> Vehicle (a workbook's vehicles).
    like : str
        Name asked for.
    source : str, optional
        The workbook's file name (for the message).
    option : str
        How the name was given (starts the message, e.g. ``"--vehicles"``).
    """
    name = like.strip()
    if name in vehicles:
        return vehicles[name]
    by_lower = {n.lower(): n for n in vehicles}
    if name.lower() in by_lower:
        return vehicles[by_lower[name.lower()]]
    close = close_names(name, list(vehicles))
    hint = ("; closest: " + "; ".join(repr(c) for c in close)) if close else (
        f"; the workbook's {len(vehicles)} vehicles include " + "; ".join(repr(n) for n in list(vehicles)[:3]))
    raise InputError(Problem(f"{option}: unknown vehicle {name!r}{hint}", file=source))


def write_new_vehicle_workbook(
    source: str | os.PathLike | None,
    like: str,
    name: str,
    settings: Mapping[str, Any],
    out: str | os.PathLike,
    *,
    overwrite: bool = False,
) -> tuple[NewVehicle, Path]:
    """A new workbook: ``source`` unchanged plus a row for a vehicle derived from ``like``.

    Every sheet, row and cell of ``source`` is kept as it is (formulas, formats, extra
    columns and sheets); the new row goes below the last vehicle, styled as the copied
    row, with the copied row's values of unknown (extra) columns.  The file is written
    atomically; ``source`` is never modified.

    Parameters
    ----------
    source : str or path-like or None
        The workbook to start from; ``None`` = the bundled workbook.
    like : str
        Name of the similar vehicle to copy (exact, else case-insensitive).
    name : str
        The new vehicle's name; must not be in the workbook.
    settings : dict
        Workbook column name -> value in workbook units (see :func:`derive_vehicle`).
    out : str or path-like
        The new ``.xlsx`` file; never the source, and not an existing file unless ``overwrite``.
    overwrite : bool
        Allow replacing an existing ``out`` (never the source).

    Returns
    -------
    (NewVehicle, Path)
        The derived vehicle with its changes, and the written file.

    Raises
    ------
    InputError
        Bad source or output path, unknown ``like``, duplicate ``name``, bad value or column.
    """
    from fastsim_panel._io import check_output_path
    from fastsim_panel.workbook.read import bundled_workbook_path, load_workbook

    src = Path(source) if source is not None else bundled_workbook_path()
    out = Path(out)
    if out.exists() and src.exists() and out.resolve() == src.resolve():
        raise InputError(Problem("--out is the source workbook; it is never overwritten: give a new file name",
                                 file=str(out)))
    check_output_path(out, overwrite=overwrite, suffixes=(".xlsx",))
    wb = load_workbook(src)
    base = find_like(wb.vehicles, like, str(src))
    new_name = name.strip()
    if new_name in wb.vehicles:
        raise InputError(Problem(f"--name: a vehicle named '{new_name}' is already in the workbook "
                                 f"(row {wb.rows[new_name]}); choose another name", file=str(src),
                                 sheet=wb.sheet_name, column=NAME_COLUMN))
    result = derive_vehicle(base, name, settings)
    from fastsim_panel.workbook.write import save_atomic
    from fastsim_panel.workbook.xlsx import open_xlsx

    book = open_xlsx(wb.path)
    _check_thermal_set(book, result.vehicle, src)
    _add_row(book, wb, base.name, result.vehicle, set(settings))

    return result, save_atomic(book, out, overwrite=overwrite)


def _check_thermal_set(book, vehicle: Vehicle, src: Path) -> None:
    """A ``thermal_param_set`` must name a Thermal-sheet row or a bundled set (as the reader checks)."""
    from fastsim_panel.workbook.tables import bundled_thermal_set_names, thermal_sheet_names

    if vehicle.thermal_param_set is None:
        return
    known = set(thermal_sheet_names(book)) | set(bundled_thermal_set_names())
    if vehicle.thermal_param_set not in known:
        raise InputError(Problem(
            f"--set thermal_param_set={vehicle.thermal_param_set}: unknown thermal parameter set; known: "
            f"{', '.join(sorted(known))}", file=str(src), column="thermal_param_set"))


def _add_row(book, wb, like: str, vehicle: Vehicle, set_columns: set[str]) -> None:
    """Add the new vehicle's row to ``book`` (the source opened with formulas kept) below the last vehicle."""
    from openpyxl.utils import get_column_letter

    from fastsim_panel.workbook.write import vehicle_to_row
    from fastsim_panel.workbook.xlsx import is_formula_cell, literal

    ws = book[wb.sheet_name]
    like_row = wb.rows[like]
    r = _free_row(ws, max(wb.rows.values()))
    letters = dict(wb.columns)
    has_units = min(wb.rows.values()) > wb.header_row + 1
    for column in sorted(set_columns - set(letters), key=[c.name for c in COLUMNS].index):
        c = ws.max_column + 1  # a column the source lacks (optional): added at the right
        ws.cell(wb.header_row, c, column)
        if has_units:
            ws.cell(wb.header_row + 1, c, COLUMN_BY_NAME[column].unit)
        letters[column] = get_column_letter(c)
    values = vehicle_to_row(vehicle)
    values["selection"] = len(wb.vehicles) + 1
    known = set(letters.values())
    for c in range(1, ws.max_column + 1):
        src_cell = ws.cell(like_row, c)
        cell = ws.cell(r, c)
        if src_cell.has_style:
            cell._style = copy.copy(src_cell._style)
        if get_column_letter(c) not in known and not is_formula_cell(src_cell):
            cell.value = src_cell.value  # an extra column the model does not read: copied as it is
    for column, letter in letters.items():
        cell = ws[f"{letter}{r}"]
        cell.value = values.get(column)
        literal(cell)
    if ws.auto_filter.ref:
        start, _, end = ws.auto_filter.ref.partition(":")
        end_col = "".join(ch for ch in end if ch.isalpha())
        end_row = int("".join(ch for ch in end if ch.isdigit()) or 0)
        if end_col and end_row < r:
            ws.auto_filter.ref = f"{start}:{end_col}{r}"


def _free_row(ws, last_vehicle_row: int) -> int:
    """The first row below the last vehicle whose cells are all empty (notes below are kept)."""
    r = last_vehicle_row + 1
    while any(ws.cell(r, c).value not in (None, "") for c in range(1, ws.max_column + 1)):
        r += 1
    return r
