"""State of the Vehicles page: the vehicles loaded from a workbook and edited in the table."""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np
import pandas as pd
import param

from fastsim_panel import workbook
from fastsim_panel.dashboard.state.common import (
    FRAMES,
    _read_back,
    load_workbook_shared,
    read_upload,
)
from fastsim_panel.errors import InputError, Problem
from fastsim_panel.vehicle import Powertrain, ValidationTargets, Vehicle
from fastsim_panel.workbook.new_vehicle import NewVehicle

#: the spec-sheet figures the "new from a similar vehicle" form asks for (workbook columns)
SPEC_SHEET_COLUMNS = ("veh_override_kg", "drag_coef", "frontal_area_m2", "fc_max_kw", "mc_max_kw",
                      "ess_max_kwh", "ess_max_kw", "wheel_radius_m", "wheel_rr_coef", "aux_kw")


def spec_settings(like: Vehicle, figures: dict, other_text: str = "") -> dict:
    """The ``settings`` of :meth:`VehicleStore.new_from` from the form's inputs.

    ``figures`` maps spec-sheet columns to the numbers entered (``None`` = empty); only those
    that differ from ``like``'s are set.  ``other_text`` holds more ``COLUMN = VALUE`` lines
    (any workbook column; ``#`` starts a comment).  Raises :class:`InputError` for a line
    that is not ``COLUMN = VALUE``.
    """
    from fastsim_panel.workbook.new_vehicle import parse_settings

    old = workbook.vehicle_to_row(like)
    settings = {}
    for column, value in figures.items():
        value = _clean_cell(value)
        if value != old.get(column) and not (value is None and old.get(column) is None):
            settings[column] = "" if value is None else value
    lines = [ln.split("#", 1)[0].strip() for ln in (other_text or "").splitlines()]
    items = ["=".join(part.strip() for part in ln.split("=", 1)) for ln in lines if ln]
    settings.update(parse_settings(items))
    return settings


def table_columns() -> list:
    """Workbook columns shown in the Vehicles table (``workbook.COLUMNS`` without ``selection``).

    The table uses the workbook's own column names, units, groups and rules, so a
    user of the FASTSim Excel tool sees the same headers, and an edit is checked by
    exactly the rules the workbook reader applies.
    """
    return [c for c in workbook.COLUMNS if c.field is not None]


def column_title(col) -> str:
    """Header text of a workbook column: its name and unit, e.g. ``"glider_kg [kg]"``."""
    return col.name if col.unit in ("-", "") else f"{col.name} [{col.unit}]"


def vehicle_record(vehicle: Vehicle) -> dict:
    """One table row for ``vehicle``: workbook column -> cell value in workbook units."""
    row = workbook.vehicle_to_row(vehicle)
    return {c.name: row.get(c.name) for c in table_columns()}


def vehicles_frame(vehicles) -> pd.DataFrame:
    """The Vehicles table of ``vehicles``: one row per vehicle, columns as :func:`table_columns`."""
    cols = [c.name for c in table_columns()]
    return pd.DataFrame([vehicle_record(v) for v in vehicles], columns=cols)


def _clean_cell(value):
    """A table cell as the workbook reader expects it (NaN / numpy scalars to Python)."""
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and math.isnan(value):
        return None
    return value


def edited_vehicle(vehicle: Vehicle, column: str, raw) -> tuple[Vehicle | None, list[Problem]]:
    """``vehicle`` with workbook ``column`` set to ``raw``, checked by the workbook's rules.

    Returns ``(new_vehicle, [])`` when the value is valid, else ``(None, problems)``:
    the same per-cell and cross-column checks (ranges, min_soc < max_soc, map lengths,
    ...) that :func:`fastsim_panel.workbook.load_workbook` applies to a sheet.
    """
    mod = workbook
    if column not in mod.COLUMN_BY_NAME:
        return None, [Problem(f"unknown column {column!r}", column=column)]
    row = dict(mod.vehicle_to_row(vehicle))
    row[column] = _clean_cell(raw)
    record = mod.Record(values=row, cells={}, row=None)
    vehicles, _, problems = mod.parse_records([record], present_columns=list(row))
    if problems:
        return None, problems
    return next(iter(vehicles.values())), []


# --------------------------------------------------------------------------- vehicles


class VehicleStore(param.Parameterized):
    """The vehicles being worked on: loaded from a workbook, edited in the table.

    ``vehicles`` keeps workbook row order.  ``revision`` increases on every change
    so views and cached results know when to refresh.
    """

    vehicles = param.Dict(default={}, doc="vehicle name -> Vehicle, in workbook order")
    source = param.String(default="", doc="where the vehicles came from (file name)")
    revision = param.Integer(default=0)

    def __init__(self, **params):
        super().__init__(**params)
        self._template: Path | None = None
        self._upload_copy: Path | None = None  # the private copy of an uploaded workbook

    # ---- loading
    def load(self, path: str | os.PathLike | None = None) -> None:
        """Load a workbook (``None`` = the bundled one); raises :class:`InputError` when bad."""
        wb = load_workbook_shared(path)  # parsed once per process and file version
        if not wb.vehicles:
            raise InputError(Problem("the workbook holds no vehicles", file=str(path or "")))
        self._template = Path(path) if path is not None else None
        self.param.update(vehicles=dict(wb.vehicles),
                          source=Path(str(getattr(wb, "path", path) or "bundled workbook")).name,
                          revision=self.revision + 1)

    def load_bytes(self, data: bytes, filename: str) -> None:
        """Load an uploaded workbook (its bytes); the upload is kept as the template for saving."""
        if not filename.lower().endswith((".xlsx", ".xlsm")):
            raise InputError(Problem("not an Excel workbook: upload a .xlsx file", file=filename))
        previous = self._upload_copy
        read_upload(data, filename, self.load, keep=True)
        self._upload_copy = self._template
        self.source = filename
        if previous is not None and previous != self._upload_copy:
            previous.unlink(missing_ok=True)

    def close(self) -> None:
        """Remove the private copy of an uploaded workbook (the browser session has ended)."""
        if self._upload_copy is not None:
            self._upload_copy.unlink(missing_ok=True)
            if self._template == self._upload_copy:
                self._template = None
            self._upload_copy = None

    # ---- table
    def frame(self, columns: list[str] | None = None) -> pd.DataFrame:
        """The vehicles as a table: one row per vehicle, columns as :func:`table_columns`.

        ``columns`` keeps only those (in that order).  The full frame is built once per
        process for a set of vehicles and shared; the caller gets its own copy to edit.
        """
        vehicles = tuple(self.vehicles.values())
        shared = FRAMES.get(vehicles, lambda: vehicles_frame(vehicles))
        return shared.copy() if columns is None else shared.loc[:, list(columns)].copy()

    def names(self) -> list[str]:
        """Vehicle names in workbook order."""
        return list(self.vehicles)

    # ---- editing
    def set_cell(self, name: str, column: str, raw) -> str | None:
        """Apply a table edit; return ``None`` if accepted, else the reason it was refused.

        The reason is the workbook reader's own message (e.g. ``"glider_kg: must be >= 0,
        got -5"``).  A rename to a name already used is refused.
        """
        if name not in self.vehicles:
            return f"no vehicle named {name!r}"
        new, problems = edited_vehicle(self.vehicles[name], column, raw)
        if problems:
            return "; ".join(f"{p.column}: {p.message}" if p.column else p.message for p in problems)
        if new.name != name and new.name in self.vehicles:
            return f"a vehicle named {new.name!r} already exists"
        items = [(new.name, new) if n == name else (n, v) for n, v in self.vehicles.items()]
        self.param.update(vehicles=dict(items), revision=self.revision + 1)
        return None

    def _free_name(self, base: str) -> str:
        name, k = base, 2
        while name in self.vehicles:
            name = f"{base} ({k})"
            k += 1
        return name

    def duplicate(self, name: str, new_name: str | None = None) -> str:
        """Copy vehicle ``name`` under a new unique name (``"<name> (2)"`` by default); return it."""
        if name not in self.vehicles:
            raise InputError(f"no vehicle named {name!r} to duplicate")
        new_name = self._free_name(new_name or f"{name} (copy)")
        vehicles = dict(self.vehicles)
        vehicles[new_name] = self.vehicles[name].replace(name=new_name)
        self.param.update(vehicles=vehicles, revision=self.revision + 1)
        return new_name

    def add(self, powertrain: Powertrain = Powertrain.CONV, name: str | None = None) -> str:
        """Add a new vehicle: a copy of the first workbook vehicle of that powertrain, renamed.

        Starting from a real vehicle of the same architecture gives consistent component
        sizes that the user then edits; with no such vehicle the request is refused.
        """
        template = next((v for v in self.vehicles.values() if v.powertrain is powertrain), None)
        if template is None:
            raise InputError(f"no {powertrain.value} vehicle in the workbook to start from")
        new_name = self._free_name(name or f"New {powertrain.value} vehicle")
        vehicles = dict(self.vehicles)
        vehicles[new_name] = template.replace(name=new_name, validation=ValidationTargets())
        self.param.update(vehicles=vehicles, revision=self.revision + 1)
        return new_name

    def new_from(self, like: str, name: str, settings: dict) -> NewVehicle:
        """Add a vehicle made from ``like`` with workbook columns set (its spec-sheet figures).

        As ``fastsim-panel new-vehicle``
        (:func:`fastsim_panel.workbook.new_vehicle.derive_vehicle`): ``like``'s row with
        ``settings`` (workbook column -> value in workbook units; text as typed in a cell,
        ``""`` empties the cell) and ``like``'s validation figures cleared, checked by the
        workbook reader's rules.  Returns what was copied and set; raises
        :class:`InputError` for a bad value, an unknown column or a name already used.
        """
        from fastsim_panel.workbook.new_vehicle import derive_vehicle

        if like not in self.vehicles:
            raise InputError(f"no vehicle named {like!r} to start from")
        new_name = (name or "").strip()
        if not new_name:
            raise InputError("give the new vehicle a name")
        if new_name in self.vehicles:
            raise InputError(f"a vehicle named {new_name!r} already exists; choose another name")
        result = derive_vehicle(self.vehicles[like], new_name, settings)
        vehicles = dict(self.vehicles)
        vehicles[result.vehicle.name] = result.vehicle
        self.param.update(vehicles=vehicles, revision=self.revision + 1)
        return result

    def remove(self, name: str) -> None:
        """Delete vehicle ``name`` from the working set."""
        vehicles = {n: v for n, v in self.vehicles.items() if n != name}
        self.param.update(vehicles=vehicles, revision=self.revision + 1)

    def workbook_bytes(self) -> bytes:
        """The edited vehicles as an .xlsx workbook (the loaded workbook is never overwritten)."""
        return _read_back(lambda path: workbook.write_workbook(list(self.vehicles.values()), path,
                                                               template=self._template), ".xlsx")
