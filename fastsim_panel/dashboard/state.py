"""Dashboard state: what the user has loaded, edited, chosen and run.

Everything the pages show lives here, in :class:`param.Parameterized` classes
that do not import Panel or Bokeh, so the logic is testable without a server or
a browser (``tests/test_dashboard_state.py``).  The pages (:mod:`.pages`) only
bind widgets to these parameters and draw what the methods return.

Each analysis comes from the real project API (workbook, engine, label,
performance, excel_export, recordings, diagnose).  A part that is not
installed yet is reported by :func:`missing_part` as a plain sentence that the
page shows instead of the analysis; nothing is imitated.
"""

from __future__ import annotations

import dataclasses
import importlib
import io
import math
import os
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path
from types import ModuleType

import numpy as np
import pandas as pd
import param

from fastsim_panel.errors import InputError, Problem
from fastsim_panel.units import L_PER_GAL, M_PER_MI
from fastsim_panel.vehicle import Powertrain, ValidationTargets, Vehicle

# --------------------------------------------------------------------------- parts

#: dashboard feature -> (module, attribute that must exist, what it is)
PARTS: dict[str, tuple[str, str, str]] = {
    "workbook": ("fastsim_panel.workbook", "load_workbook", "vehicle workbook reader"),
    "cycles": ("fastsim_panel.cycle", "load_cycle", "drive-cycle loader"),
    "engine": ("fastsim_panel.engine", "simulate", "simulation engine"),
    "label": ("fastsim_panel.label", "label_fe", "EPA label fuel economy"),
    "performance": ("fastsim_panel.performance", "accel_test", "acceleration test"),
    "export": ("fastsim_panel.excel_export", "write_results", "Excel results export"),
    "recordings": ("fastsim_panel.recordings", "load_recording", "recording reader"),
    "diagnose": ("fastsim_panel.diagnosis", "diagnose", "mismatch diagnosis"),
    "thermal": ("fastsim_panel.thermal", "initial_state", "thermal model"),
}


#: feature -> import error of a part that exists but failed to load (shown in the page)
PART_ERRORS: dict[str, str] = {}

#: features that call other parts when they run
PART_NEEDS: dict[str, tuple[str, ...]] = {"label": ("engine", "performance"), "diagnose": ("engine",)}


def part(key: str) -> ModuleType | None:
    """The module behind dashboard feature ``key``, or ``None`` if it (or a part it needs) is missing."""
    if any(part(k) is None for k in PART_NEEDS.get(key, ())):
        return None
    modname, attr, _ = PARTS[key]
    try:
        mod = importlib.import_module(modname)
    except ModuleNotFoundError as exc:
        if exc.name and (exc.name == modname or modname.startswith(exc.name + ".")):
            return None
        PART_ERRORS[key] = f"{type(exc).__name__}: {exc}"
        return None
    except Exception as exc:  # a part that fails to import is reported in the page, not a crash
        PART_ERRORS[key] = f"{type(exc).__name__}: {exc}"
        return None
    PART_ERRORS.pop(key, None)
    return mod if hasattr(mod, attr) else None


def missing_part(*keys: str) -> str | None:
    """A sentence naming the parts among ``keys`` that are not available, or ``None``."""
    missing = list(dict.fromkeys(m for k in keys for m in (*PART_NEEDS.get(k, ()), k) if part(m) is None
                                 and all(part(n) is not None for n in PART_NEEDS.get(m, ()))))
    if not missing:
        return None
    what = ", ".join(f"{PARTS[k][2]} (`{PARTS[k][0]}.{PARTS[k][1]}`)"
                     + (f", which failed to load: {PART_ERRORS[k]}" if k in PART_ERRORS else "") for k in missing)
    return f"Not available in this installation: {what}."


def problems_text(exc: BaseException) -> str:
    """User-facing text of an error: one line per :class:`Problem` for an :class:`InputError`."""
    if isinstance(exc, InputError):
        return "\n".join(f"- {p}" for p in exc.problems)
    return f"{type(exc).__name__}: {exc}"


def _atomic_bytes_to_file(data: bytes, suffix: str) -> Path:
    """Write uploaded bytes to a new private temporary file and return its path."""
    fd, name = tempfile.mkstemp(suffix=suffix, prefix="fastsim_panel_upload_")
    with os.fdopen(fd, "wb") as fh:
        fh.write(data)
    return Path(name)


def _read_back(writer: Callable[[Path], object], suffix: str) -> bytes:
    """Run ``writer(path)`` on a fresh path in a temporary directory and return the file's bytes."""
    with tempfile.TemporaryDirectory(prefix="fastsim_panel_") as tmp:
        path = Path(tmp) / f"out{suffix}"
        writer(path)
        return path.read_bytes()


# --------------------------------------------------------------------------- vehicle columns


def table_columns() -> list:
    """Workbook columns shown in the Vehicles table (``workbook.COLUMNS`` without ``selection``).

    The table uses the workbook's own column names, units, groups and rules, so a
    user of the FASTSim Excel tool sees the same headers, and an edit is checked by
    exactly the rules the workbook reader applies.  Empty when the workbook part is
    not available.
    """
    mod = part("workbook")
    if mod is None:
        return []
    return [c for c in mod.COLUMNS if c.field is not None]


def column_title(col) -> str:
    """Header text of a workbook column: its name and unit, e.g. ``"glider_kg [kg]"``."""
    return col.name if col.unit in ("-", "") else f"{col.name} [{col.unit}]"


def vehicle_record(vehicle: Vehicle) -> dict:
    """One table row for ``vehicle``: workbook column -> cell value in workbook units."""
    row = part("workbook").vehicle_to_row(vehicle)
    return {c.name: row.get(c.name) for c in table_columns()}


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
    mod = part("workbook")
    if mod is None:
        return None, [Problem(missing_part("workbook"))]
    if column not in mod.COLUMN_BY_NAME:
        return None, [Problem(f"unknown column {column!r}", column=column)]
    row = dict(mod.vehicle_to_row(vehicle))
    row[column] = _clean_cell(raw)
    record = mod.Record(values=row, cells={}, row=None)
    vehicles, _, problems = mod.parse_records([record], present_columns=list(row))
    if problems:
        return None, problems
    return next(iter(vehicles.values())), []


def _rename_file(exc: InputError, filename: str) -> InputError:
    """The same problems, naming the user's file instead of a temporary copy."""
    return InputError([dataclasses.replace(p, file=filename) if p.file else p for p in exc.problems])


# --------------------------------------------------------------------------- vehicles


_WORKBOOK_CACHE: dict[tuple, object] = {}


def _load_workbook_cached(mod: ModuleType, path):
    """``mod.load_workbook(path)``, reused while the file is unchanged (same path, size, mtime).

    Every browser session starts from the workbook; Vehicles are immutable, so sessions can
    share what was read.  Edits never write to the file, they replace the session's dict.
    """
    file = Path(path) if path is not None else Path(mod.bundled_workbook_path())
    try:
        st = file.stat()
    except OSError:
        return mod.load_workbook(path)  # let the reader name the problem
    key = (str(file.resolve()), st.st_size, st.st_mtime_ns)
    if key not in _WORKBOOK_CACHE:
        _WORKBOOK_CACHE.clear()
        _WORKBOOK_CACHE[key] = mod.load_workbook(path)
    return _WORKBOOK_CACHE[key]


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

    # ---- loading
    def load(self, path: str | os.PathLike | None = None) -> None:
        """Load a workbook (``None`` = the bundled one); raises :class:`InputError` when bad."""
        mod = part("workbook")
        if mod is None:
            raise InputError(missing_part("workbook"))
        wb = _load_workbook_cached(mod, path)
        thermal = part("thermal")
        if thermal is not None:
            # the workbook's Thermal sheet sets take effect for its vehicles, as on the command line
            # (cli/run.py load_vehicles); registering the same sets again is a no-op
            wb = thermal.use_workbook_sets(wb)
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
        path = _atomic_bytes_to_file(data, Path(filename).suffix)
        try:
            self.load(path)
        except InputError as exc:
            path.unlink(missing_ok=True)
            raise _rename_file(exc, filename) from None
        except Exception:
            path.unlink(missing_ok=True)
            raise
        self.source = filename

    # ---- table
    def frame(self) -> pd.DataFrame:
        """The vehicles as a table: one row per vehicle, columns as :func:`table_columns`."""
        cols = [c.name for c in table_columns()]
        rows = [vehicle_record(v) for v in self.vehicles.values()] if cols else []
        return pd.DataFrame(rows, columns=cols)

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

    def remove(self, name: str) -> None:
        """Delete vehicle ``name`` from the working set."""
        vehicles = {n: v for n, v in self.vehicles.items() if n != name}
        self.param.update(vehicles=vehicles, revision=self.revision + 1)

    def workbook_bytes(self) -> bytes:
        """The edited vehicles as an .xlsx workbook (the loaded workbook is never overwritten)."""
        mod = part("workbook")
        if mod is None:
            raise InputError(missing_part("workbook"))

        return _read_back(lambda path: mod.write_workbook(list(self.vehicles.values()), path,
                                                          template=self._template), ".xlsx")


# --------------------------------------------------------------------------- runs


def _num(value) -> float:
    """A summary value as float (NaN for missing / not applicable)."""
    if value is None:
        return float("nan")
    try:
        return float(value)
    except (TypeError, ValueError):
        return float("nan")


def _as_dict(obj) -> dict:
    if obj is None:
        return {}
    if isinstance(obj, dict):
        return obj
    if hasattr(obj, "as_dict"):
        return dict(obj.as_dict())
    if dataclasses.is_dataclass(obj):
        return dataclasses.asdict(obj)
    return dict(vars(obj))


SUMMARY_COLUMNS = ["vehicle", "powertrain", "cycle", "dist_mi", "mpgge", "kwh_per_mi",
                   "fuel_kwh", "battery_kwh", "soc_init", "soc_final", "trace_miss_mps"]
LABEL_COLUMNS = ["vehicle", "powertrain", "adj_udds_mpgge", "adj_hwy_mpgge", "adj_comb_mpgge",
                 "adj_comb_kwh_per_mi", "range_mi", "accel_0_60_s"]


def to_metric(frame: pd.DataFrame) -> pd.DataFrame:
    """Result table in metric units: ``*_mpgge`` [mi/gal gasoline equivalent] -> ``*_l_per_100km``
    [L/100 km gasoline equivalent], ``*_kwh_per_mi`` -> ``*_kwh_per_100km``, ``*_mi`` -> ``*_km``.

    L/100 km = 100 x (L per gallon) / (km per mile x mpgge) (design notes: fuel economy in
    the units users read).  Column order is kept.
    """
    km_per_mi = M_PER_MI / 1000.0
    out = {}
    for col in frame.columns:
        values = frame[col]
        if col.endswith("mpgge"):
            x = pd.to_numeric(values, errors="coerce")
            out[col.removesuffix("mpgge") + "l_per_100km"] = (100.0 * L_PER_GAL / km_per_mi) / x.where(x > 0)
        elif col.endswith("kwh_per_mi"):
            out[col.removesuffix("kwh_per_mi") + "kwh_per_100km"] = pd.to_numeric(values, errors="coerce") * 100.0 / km_per_mi
        elif col.endswith("_mi"):
            out[col.removesuffix("_mi") + "_km"] = pd.to_numeric(values, errors="coerce") * km_per_mi
        else:
            out[col] = values
    return pd.DataFrame(out)


class RunSettings(param.Parameterized):
    """What to run and under which conditions (the Run page's inputs)."""

    vehicles = param.ListSelector(default=[], objects=[], doc="vehicles to simulate")
    cycles = param.ListSelector(default=[], objects=[], doc="cycles to drive")
    ambient_temp_c = param.Number(default=22.0, bounds=(-40.0, 50.0), doc="ambient temperature [degC]")
    hot_start = param.Boolean(default=True, doc="start fully warm (initial temperature ignored)")
    init_temp_c = param.Number(default=22.0, bounds=(-40.0, 120.0), doc="initial temperature [degC]")
    altitude_m = param.Number(default=0.0, bounds=(-500.0, 5000.0), doc="altitude [m]")
    headwind_mps = param.Number(default=0.0, bounds=(-30.0, 30.0), doc="headwind [m/s], negative = tailwind")
    thermal = param.Boolean(default=False, doc="thermal model on")
    with_label = param.Boolean(default=True, doc="also compute EPA label values and 0-60 mph")
    metric_units = param.Boolean(default=False, doc="show L/100 km, kWh/100 km and km instead of mpgge, kWh/mi, mi")

    def conditions(self) -> dict:
        """Keyword arguments for ``engine.simulate`` (only those differing from base FASTSim)."""
        cond: dict = {}
        if self.ambient_temp_c != 22.0:
            cond["ambient_temp_c"] = float(self.ambient_temp_c)
        if self.thermal:
            cond["thermal"] = True
            if not self.hot_start:
                cond["init_temp_c"] = float(self.init_temp_c)
        if self.altitude_m != 0.0:
            cond["altitude_m"] = float(self.altitude_m)
        if self.headwind_mps != 0.0:
            cond["headwind_mps"] = float(self.headwind_mps)
        return cond


def result_label(result) -> str:
    """Short legend text for a SimResult: ``"<vehicle> | <cycle>"``."""
    return f"{result.vehicle.name} | {result.cycle.name}"


class RunState(param.Parameterized):
    """Simulation runs of the chosen vehicles x cycles and their results."""

    results = param.List(default=[], doc="SimResults of the last run, vehicle-major order")
    label_rows = param.List(default=[], doc="label / acceleration values per vehicle (dicts)")
    progress = param.Integer(default=0, bounds=(0, None))
    total = param.Integer(default=0, bounds=(0, None))
    running = param.Boolean(default=False)
    message = param.String(default="")
    cycle_names = param.List(default=[], doc="cycles on offer: bundled, then uploaded")

    def __init__(self, store: VehicleStore, settings: RunSettings | None = None, **params):
        super().__init__(**params)
        self.store = store
        self.settings = settings or RunSettings()
        self.uploaded_cycles: dict = {}
        self._label_cache: dict[Vehicle, dict] = {}
        store.param.watch(self._on_vehicles, "vehicles")
        self._on_vehicles()
        self.refresh_cycles()

    # ---- choices
    def _on_vehicles(self, *_):
        names = self.store.names()
        keep = [n for n in self.settings.vehicles if n in names]
        self.settings.param.vehicles.objects = names
        if not keep and names:
            keep = names[:1]
        self.settings.vehicles = keep

    def refresh_cycles(self) -> None:
        """Offer the bundled cycles plus any uploaded ones."""
        names: list[str] = []
        mod = part("cycles")
        if mod is not None and hasattr(mod, "list_cycles"):
            names = list(mod.list_cycles())
        names += [n for n in self.uploaded_cycles if n not in names]
        self.settings.param.cycles.objects = names
        self.cycle_names = names
        keep = [c for c in self.settings.cycles if c in names]
        if not keep:
            keep = [c for c in ("udds", "hwfet") if c in names] or names[:1]
        self.settings.cycles = keep

    def add_cycle_bytes(self, data: bytes, filename: str) -> str:
        """Load an uploaded cycle CSV with ``load_cycle``; return the name it is offered under."""
        mod = part("cycles")
        if mod is None:
            raise InputError(missing_part("cycles"))
        if not filename.lower().endswith(".csv"):
            raise InputError(Problem("upload a cycle as a .csv file", file=filename))
        path = _atomic_bytes_to_file(data, ".csv")
        try:
            cycle = mod.load_cycle(path)
        except InputError as exc:
            raise _rename_file(exc, filename) from None
        finally:
            path.unlink(missing_ok=True)
        name = f"upload:{Path(filename).stem}"
        cycle = dataclasses.replace(cycle, name=name)
        self.uploaded_cycles[name] = cycle
        self.refresh_cycles()
        self.settings.cycles = list(dict.fromkeys([*self.settings.cycles, name]))
        return name

    def cycle(self, name: str):
        """The Cycle called ``name`` (uploaded or bundled)."""
        if name in self.uploaded_cycles:
            return self.uploaded_cycles[name]
        mod = part("cycles")
        if mod is None:
            raise InputError(missing_part("cycles"))
        return mod.load_cycle(name)

    # ---- running
    def steps(self) -> Iterator[tuple[int, int]]:
        """Run the chosen vehicles x cycles one at a time, yielding ``(done, total)``.

        A generator so a page can update a progress bar between simulations.  The
        results replace :attr:`results` when all are done; on an error the previous
        results are kept and :class:`InputError` / the error propagates.
        """
        missing = missing_part("engine", "cycles")
        if missing:
            raise InputError(missing)
        engine = part("engine")
        s = self.settings
        if not s.vehicles:
            raise InputError("choose at least one vehicle")
        if not s.cycles:
            raise InputError("choose at least one cycle")
        vehicles = [self.store.vehicles[n] for n in s.vehicles if n in self.store.vehicles]
        cycles = [self.cycle(c) for c in s.cycles]
        cond = s.conditions()
        do_label = s.with_label and part("label") is not None
        total = len(vehicles) * len(cycles) + (len(vehicles) if do_label else 0)
        self.param.update(progress=0, total=total, running=True)
        results, labels = [], []
        try:
            for v in vehicles:
                for c in cycles:
                    results.append(engine.simulate(v, c, **cond))
                    self.progress += 1
                    yield self.progress, total
                if do_label:
                    labels.append(self.label_row(v))
                    self.progress += 1
                    yield self.progress, total
        finally:
            self.running = False
        self.param.update(results=results, label_rows=labels,
                          message=f"Ran {len(results)} simulation(s).")

    def run(self) -> list:
        """Run to completion (no progress reporting); return the results."""
        for _ in self.steps():
            pass
        return self.results

    def label_row(self, vehicle: Vehicle) -> dict:
        """EPA label values and 0-60 mph of ``vehicle`` (``label.label_fe``), cached per vehicle."""
        if vehicle not in self._label_cache:
            mod = part("label")
            if mod is None:
                raise InputError(missing_part("label"))
            lab = _as_dict(mod.label_fe(vehicle))
            row = {k: v for k, v in lab.items() if isinstance(v, (int, float, str, type(None)))}
            row.update({"vehicle": vehicle.name, "powertrain": vehicle.powertrain.value})
            row.update({k: _num(lab.get(k)) for k in LABEL_COLUMNS[2:]})
            if math.isnan(row["accel_0_60_s"]) and part("performance") is not None:
                row["accel_0_60_s"] = _num(_as_dict(part("performance").accel_test(vehicle)).get("accel_0_60_s"))
            self._label_cache[vehicle] = row
        return dict(self._label_cache[vehicle], vehicle=vehicle.name)

    def summary_frame(self, metric: bool = False) -> pd.DataFrame:
        """One row per run of the last results: the engine's summary values.

        ``metric=True`` gives L/100 km (gasoline equivalent), kWh/100 km and km instead of
        mpgge, kWh/mi and mi (see :func:`to_metric`).
        """
        rows = []
        for r in self.results:
            s = r.summary
            row = {"vehicle": r.vehicle.name, "powertrain": r.vehicle.powertrain.value, "cycle": r.cycle.name}
            row.update({k: _num(s.get(k)) for k in SUMMARY_COLUMNS[3:]})
            rows.append(row)
        frame = pd.DataFrame(rows, columns=SUMMARY_COLUMNS)
        return to_metric(frame) if metric else frame

    def label_frame(self, metric: bool = False) -> pd.DataFrame:
        """One row per vehicle of the last run: adjusted label values, range, 0-60 mph."""
        frame = pd.DataFrame([{k: r.get(k) for k in LABEL_COLUMNS} for r in self.label_rows], columns=LABEL_COLUMNS)
        return to_metric(frame) if metric else frame

    def export_bytes(self) -> bytes:
        """The results workbook (``excel_export.write_results``) of the last run."""
        mod = part("export")
        if mod is None:
            raise InputError(missing_part("export"))
        if not self.results:
            raise InputError("run a simulation first (Run page)")
        from fastsim_panel import __version__

        metadata = {"tool": f"fastsim_panel {__version__} dashboard",
                    "vehicles source": self.store.source,
                    "cycles": ", ".join(dict.fromkeys(r.cycle.name for r in self.results)),
                    "conditions": ", ".join(f"{k}={v}" for k, v in self.settings.conditions().items()) or "base FASTSim"}
        vehicles = list(dict.fromkeys(r.vehicle for r in self.results))
        return _read_back(lambda p: mod.write_results(p, self.results, label_rows=self.label_rows or None,
                                                      vehicles=vehicles, metadata=metadata), ".xlsx")


# --------------------------------------------------------------------------- thermal


class ThermalState(param.Parameterized):
    """Cold versus hot start of one vehicle on one cycle with the thermal model on."""

    vehicle = param.Selector(default=None, objects=[], allow_None=True)
    cycle = param.String(default="udds")
    ambient_temp_c = param.Number(default=-7.0, bounds=(-40.0, 50.0), doc="ambient and cold-soak temperature [degC]")
    cold = param.Parameter(default=None, doc="SimResult, cold start")
    hot = param.Parameter(default=None, doc="SimResult, hot start")

    def __init__(self, store: VehicleStore, runs: RunState, **params):
        super().__init__(**params)
        self.store, self.runs = store, runs
        store.param.watch(self._on_vehicles, "vehicles")
        self._on_vehicles()

    def _on_vehicles(self, *_):
        names = self.store.names()
        self.param.vehicle.objects = names
        if self.vehicle not in names:
            self.vehicle = next((n for n in names if "Fusion" in n), names[0] if names else None)

    def run(self) -> None:
        """Simulate cold start (soaked at ambient) and hot start at the same ambient."""
        missing = missing_part("engine", "cycles")
        if missing:
            raise InputError(missing)
        if self.vehicle is None:
            raise InputError("choose a vehicle")
        engine = part("engine")
        v, c = self.store.vehicles[self.vehicle], self.runs.cycle(self.cycle)
        t = float(self.ambient_temp_c)
        cold = engine.simulate(v, c, thermal=True, ambient_temp_c=t, init_temp_c=t)
        hot = engine.simulate(v, c, thermal=True, ambient_temp_c=t, init_temp_c=None)
        self.param.update(cold=cold, hot=hot)


def thermal_channels(result) -> dict[str, np.ndarray]:
    """Temperature channels [degC] (and HVAC power [kW]) of a SimResult, by name."""
    temps = getattr(result, "temps", None)
    out: dict[str, np.ndarray] = {}
    if temps is None:
        return out
    if isinstance(temps, dict):
        items = temps.items()
    elif hasattr(temps, "columns"):
        items = ((c, temps[c].to_numpy()) for c in temps.columns)
    else:
        arr = np.asarray(temps, dtype=float)
        from fastsim_panel.thermal import step as st

        names = {getattr(st, k): k.lower() for k in dir(st) if k.isupper() and k != "N_STATE"
                 and isinstance(getattr(st, k), int)}
        if arr.ndim == 2 and arr.shape[0] != len(result.time_s):
            arr = arr.T
        items = ((names.get(j, f"state_{j}"), arr[:, j]) for j in range(arr.shape[1] if arr.ndim == 2 else 0))
    for name, values in items:
        out[str(name)] = np.asarray(values, dtype=float)
    return out


# --------------------------------------------------------------------------- validation


VALIDATION_METRICS = {
    # plotted metric: (validation_row metrics shown in it, ValidationTargets field, axis title)
    "comb_mpgge": (("comb_mpgge", "cs_comb_mpgge"), "comb_mpgge", "combined fuel economy [mpgge]"),
    "comb_kwh_per_mi": (("comb_kwh_per_mi",), "comb_kwh_per_mi", "combined consumption [kWh/mi]"),
    "accel_0_60_s": ((), "accel_0_60_s", "0-60 mph [s]"),
}

#: vehicles labelled per engine call of the fleet validation (one progress step each)
VALIDATION_CHUNK = 8


def within_share(model: np.ndarray, published: np.ndarray, tol: float) -> float:
    """Share [-] of finite pairs with ``|model/published - 1| <= tol`` (NaN with no pairs)."""
    model, published = np.asarray(model, float), np.asarray(published, float)
    ok = np.isfinite(model) & np.isfinite(published) & (published != 0)
    if not ok.any():
        return float("nan")
    return float(np.mean(np.abs(model[ok] / published[ok] - 1.0) <= tol))


def validation_frame_row(vehicle: Vehicle, comparison: dict) -> dict:
    """One Validation-page row from ``label.validation_row`` output.

    Keeps the comparison's columns (``metric, model_fe, epa_fe, fe_err_pct, ...``) and adds
    ``model_<m>`` / ``label_<m>`` for each plotted metric of :data:`VALIDATION_METRICS`: the
    fuel-economy pair lands in the plot of its unit (mpgge, incl. a PHEV's charge-sustaining
    value; kWh/mi for a BEV), NaN in the other.
    """
    row = {"vehicle": vehicle.name, "powertrain": vehicle.powertrain.value, **comparison}
    for metric, (fe_metrics, _, _) in VALIDATION_METRICS.items():
        if metric == "accel_0_60_s":
            model, published = comparison.get("model_accel_0_60_s"), comparison.get("epa_accel_0_60_s")
        elif comparison.get("metric") in fe_metrics:
            model, published = comparison.get("model_fe"), comparison.get("epa_fe")
        else:
            model, published = None, None
        row[f"model_{metric}"], row[f"label_{metric}"] = _num(model), _num(published)
    return row


class ValidationState(param.Parameterized):
    """Model versus published label values for the whole fleet.

    The same comparison as ``fastsim-panel validate``: EPA coefficients by model year
    (:data:`fastsim_panel.label.VALIDATION_ADJUSTMENT`), one fuel-economy quantity per vehicle
    (:func:`fastsim_panel.label.validation_row`) and the shares of
    :func:`fastsim_panel.label.within_shares`, so both count the same vehicles.
    """

    frame = param.DataFrame(default=None, allow_None=True)
    powertrains = param.ListSelector(default=[p.value for p in Powertrain], objects=[p.value for p in Powertrain],
                                     doc="powertrains shown and counted")
    progress = param.Integer(default=0)
    total = param.Integer(default=0)

    def __init__(self, store: VehicleStore, runs: RunState, **params):
        super().__init__(**params)
        self.store, self.runs = store, runs
        self.failures: dict[str, str] = {}  # vehicle -> why its label values could not be computed
        self._cache: dict[Vehicle, dict] = {}  # vehicle -> validation_row (Vehicles are immutable)

    def _label_chunk(self, mod: ModuleType, vehicles: list[Vehicle]) -> None:
        """Compare ``vehicles`` (one engine call; one at a time if one cannot be simulated)."""
        todo = [v for v in vehicles if v not in self._cache]
        try:
            labels = list(zip(todo, mod.label_many(todo, mod.VALIDATION_ADJUSTMENT, accel=True), strict=True))
        except InputError:
            labels = []
            for v in todo:
                try:
                    labels.append((v, mod.label_fe(v, mod.VALIDATION_ADJUSTMENT, accel=True)))
                except (InputError, ValueError, ArithmeticError) as exc:  # one bad vehicle does not stop the fleet
                    self.failures[v.name] = problems_text(exc)
        for v, lab in labels:
            self._cache[v] = mod.validation_row(v, lab)

    def steps(self) -> Iterator[tuple[int, int]]:
        """Compare every vehicle with its published values, yielding ``(done, total)``."""
        missing = missing_part("engine", "label")
        if missing:
            raise InputError(missing)
        mod = part("label")
        vehicles = list(self.store.vehicles.values())
        self.param.update(progress=0, total=len(vehicles))
        self.failures = {}
        for start in range(0, len(vehicles), VALIDATION_CHUNK):
            chunk = vehicles[start:start + VALIDATION_CHUNK]
            self._label_chunk(mod, chunk)
            self.progress = start + len(chunk)
            yield self.progress, len(vehicles)
        empty = {"metric": None, "model_fe": math.nan, "epa_fe": math.nan, "fe_err_pct": math.nan,
                 "model_accel_0_60_s": math.nan, "epa_accel_0_60_s": math.nan, "accel_err_pct": math.nan}
        rows = []
        for v in vehicles:
            comparison = self._cache.get(v)
            if comparison is None:  # could not be simulated: published values only
                comparison = dict(empty, vehicle_name=v.name, powertrain=v.powertrain.value,
                                  epa_fe=_num(v.validation.comb_kwh_per_mi if v.powertrain is Powertrain.BEV
                                              else v.validation.comb_mpgge),
                                  epa_accel_0_60_s=_num(v.validation.accel_0_60_s))
                comparison["metric"] = {Powertrain.BEV: "comb_kwh_per_mi",
                                        Powertrain.PHEV: "cs_comb_mpgge"}.get(v.powertrain, "comb_mpgge")
            rows.append(validation_frame_row(v, comparison))
        self.frame = pd.DataFrame(rows)

    def run(self) -> pd.DataFrame:
        for _ in self.steps():
            pass
        return self.frame

    def shown(self) -> pd.DataFrame | None:
        """The computed rows of the chosen powertrains (``None`` before a computation)."""
        if self.frame is None:
            return None
        return self.frame[self.frame["powertrain"].isin(self.powertrains)].reset_index(drop=True)

    def shares(self, metric: str) -> dict[str, float]:
        """Share of shown vehicles within 5 % and 10 % of the published value, and the pair count.

        ``metric`` is a plotted metric of :data:`VALIDATION_METRICS`, or ``"fe"``: every shown
        vehicle's fuel-economy quantity, the count ``fastsim-panel validate`` prints.
        """
        frame = self.shown()
        if frame is None or frame.empty:
            return {"n": 0, "within_5": float("nan"), "within_10": float("nan"), "no_model": []}
        if metric == "fe":
            m, p = frame["model_fe"].to_numpy(float), frame["epa_fe"].to_numpy(float)
            n, s5, s10 = part("label").within_shares(frame["fe_err_pct"].to_numpy(float).tolist())
        else:
            m = frame[f"model_{metric}"].to_numpy(float)
            p = frame[f"label_{metric}"].to_numpy(float)
            n = int(np.sum(np.isfinite(m) & np.isfinite(p)))
            s5, s10 = within_share(m, p, 0.05), within_share(m, p, 0.10)
        no_model = list(frame.loc[np.isfinite(p) & ~np.isfinite(m), "vehicle"])
        return {"n": n, "within_5": s5, "within_10": s10, "no_model": no_model}


# --------------------------------------------------------------------------- EPA fleet validation

#: columns a ``validation.csv`` (``fastsim-panel validate-fleet``) must have for the fleet view
FLEET_COLUMNS = ("name", "make", "model", "powertrain", "gears", "trans_group", "drive_code",
                 "physics", "procedure", "modelled_mpgge", "measured_mpgge", "error_pct")
#: procedures offered in the fleet view (label: EPA test)
FLEET_PROCEDURES = {"ftp": "FTP-75 (city)", "hwfet": "HWFET (highway)"}
#: physics variants offered, in this order, when the rows have them
FLEET_PHYSICS = ("base", "thermal", "extended")
#: vehicles simulated per call of ``epa.validate_fleet`` (one progress step each)
FLEET_CHUNK = 10


#: transmission groups of ``epa.trans_group`` in the order of their gear counts
_TRANS_ORDER = {"CVT": 0, "<=6": 1, "7-8": 2, "9-10": 3}


def _choices(values) -> list[str]:
    """Distinct filter values as text, sorted naturally (numbers by value, groups by gears)."""
    def key(v: str):
        if v in _TRANS_ORDER:
            return (0, float(_TRANS_ORDER[v]), v)
        return (1, float(v), v) if v.replace(".", "", 1).isdigit() else (2, 0.0, v)
    return sorted({str(v) for v in values}, key=key)


def _gears_text(value) -> str:
    """Number of gears as filter text (``"8"``; a CVT's 1 as written in the rows)."""
    try:
        return str(int(float(value)))
    except (TypeError, ValueError):
        return str(value)


class FleetValidationState(param.Parameterized):
    """EPA test cars, model versus measured, one point per tested configuration.

    Rows are :func:`fastsim_panel.epa.validate_fleet` rows: loaded from the ``validation.csv``
    that ``fastsim-panel validate-fleet`` writes, or computed here from a fleet workbook that
    ``fastsim-panel import-epa`` writes (base and extended physics, the extended values the
    bundled 2022 list fitted: no refit, so each vehicle is independent of the others).
    :meth:`points` is :func:`fastsim_panel.epa.fleet_points` of the chosen physics and
    procedure, filtered by powertrain, transmission group and drive.
    """

    rows = param.DataFrame(default=None, allow_None=True, doc="validate_fleet rows")
    source = param.String(default="", doc="file the rows came from")
    physics = param.Selector(default="extended", objects=list(FLEET_PHYSICS))
    procedure = param.Selector(default="ftp", objects=list(FLEET_PROCEDURES))
    powertrains = param.ListSelector(default=[], objects=[], doc="powertrains shown")
    trans_groups = param.ListSelector(default=[], objects=[], doc="transmission groups shown (CVT, <=6, ...)")
    gears = param.ListSelector(default=[], objects=[], doc="numbers of gears shown")
    drives = param.ListSelector(default=[], objects=[], doc="drive codes shown (F, R, A, 4, P)")
    progress = param.Integer(default=0)
    total = param.Integer(default=0)

    def __init__(self, **params):
        super().__init__(**params)
        self.rejected: list[str] = []  # fleet-workbook vehicles that could not be validated, with the reason

    # ---- loading
    def set_rows(self, rows: pd.DataFrame, source: str) -> None:
        """Show ``rows`` (checked as :meth:`load_csv_bytes` checks a file); every filter value on."""
        rows = self._checked(rows, source)
        have = [p for p in FLEET_PHYSICS if p in set(rows["physics"])]
        if not have:
            raise InputError(Problem(f"no rows of physics {', '.join(FLEET_PHYSICS)}", file=source, column="physics"))
        physics = self.physics if self.physics in have else ("extended" if "extended" in have else have[0])
        # value before objects, so that a widget bound to the parameter never holds a value
        # outside its options (it would send None back)
        self.param.physics.objects = list(dict.fromkeys([*self.param.physics.objects, *have]))
        self.physics = physics
        self.param.physics.objects = have
        one = rows.drop_duplicates("name")
        filters = {"powertrains": _choices(one["powertrain"]), "trans_groups": _choices(one["trans_group"]),
                   "gears": _choices(_gears_text(g) for g in one["gears"]), "drives": _choices(one["drive_code"])}
        with param.parameterized.batch_call_watchers(self):
            self.param.update(**{name: [] for name in filters})
        for name, values in filters.items():
            self.param[name].objects = values
        self.param.update(rows=rows, source=source, **filters)

    @staticmethod
    def _checked(rows: pd.DataFrame, source: str) -> pd.DataFrame:
        missing = [c for c in FLEET_COLUMNS if c not in rows.columns]
        if missing:
            raise InputError([Problem("column missing (write the table with 'fastsim-panel validate-fleet')",
                                      file=source, column=c) for c in missing])
        rows = rows.copy()
        problems = []
        for c in ("modelled_mpgge", "measured_mpgge", "error_pct"):
            num = pd.to_numeric(rows[c], errors="coerce")
            bad = rows.index[num.isna() & rows[c].notna() & (rows[c].astype(str).str.strip() != "")]
            problems += [Problem(f"must be a number, got {rows.at[i, c]!r}", file=source, column=c, row=int(i) + 2)
                         for i in bad[:5]]
            rows[c] = num
        if problems:
            raise InputError(problems)
        for c in ("name", "powertrain", "trans_group", "drive_code", "physics", "procedure"):
            rows[c] = rows[c].astype(str).str.strip()
        return rows

    def load_csv_bytes(self, data: bytes, filename: str) -> None:
        """Load an uploaded ``validation.csv`` (``fastsim-panel validate-fleet --out``)."""
        try:
            rows = pd.read_csv(io.BytesIO(data))
        except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as exc:
            raise InputError(Problem(f"not a readable CSV table: {exc}", file=filename)) from None
        self.set_rows(rows, filename)

    def fleet_steps(self, data: bytes, filename: str,
                    physics: tuple[str, ...] = ("base", "extended")) -> Iterator[tuple[int, int]]:
        """Validate an uploaded fleet workbook (``fastsim-panel import-epa --out``), yielding ``(done, total)``.

        ``epa.validate_fleet`` on chunks of :data:`FLEET_CHUNK` vehicles without refitting
        (the same rows as one call: each vehicle uses only the fitted defaults).  A chunk
        whose simulation fails is redone per vehicle; a vehicle that still fails is listed
        in :attr:`rejected`.
        """
        epa = importlib.import_module("fastsim_panel.epa")
        path = _atomic_bytes_to_file(data, Path(filename).suffix or ".xlsx")
        try:
            vehicles, tests = epa.read_fleet_workbook(path)
        except InputError as exc:
            raise _rename_file(exc, filename) from None
        finally:
            path.unlink(missing_ok=True)
        variants = [epa.Physics[p.upper()] for p in physics]
        self.param.update(progress=0, total=len(vehicles))
        parts, rejected = [], []

        def one(vs, ts):
            return epa.validate_fleet(vs, ts, physics=variants, progress=False)[0]

        for start in range(0, len(vehicles), FLEET_CHUNK):
            vs, ts = vehicles[start:start + FLEET_CHUNK], tests.iloc[start:start + FLEET_CHUNK]
            try:
                parts.append(one(vs, ts))
            except (InputError, ValueError, ArithmeticError):
                for k, v in enumerate(vs):
                    try:
                        parts.append(one([v], ts.iloc[k:k + 1]))
                    except (InputError, ValueError, ArithmeticError) as exc:  # one bad car does not stop the fleet
                        rejected.append(f"{v.name}: {problems_text(exc)}")
            self.progress = start + len(vs)
            yield self.progress, len(vehicles)
        rows = pd.concat([p for p in parts if len(p)], ignore_index=True) if any(len(p) for p in parts) else None
        if rows is None:
            raise InputError(Problem("no vehicle of the fleet has a measured FTP or HWFET that could be simulated",
                                     file=filename))
        self.set_rows(rows, filename)
        self.rejected = rejected

    def load_fleet_bytes(self, data: bytes, filename: str) -> None:
        """Validate an uploaded fleet workbook to completion (no progress reporting)."""
        for _ in self.fleet_steps(data, filename):
            pass

    def load_bytes(self, data: bytes, filename: str) -> None:
        """An uploaded ``validation.csv`` or fleet workbook (``.xlsx``), by its extension."""
        suffix = Path(filename).suffix.lower()
        if suffix == ".csv":
            self.load_csv_bytes(data, filename)
        elif suffix in (".xlsx", ".xlsm"):
            self.load_fleet_bytes(data, filename)
        else:
            raise InputError(Problem("upload the validation.csv of 'fastsim-panel validate-fleet' or the "
                                     "fleet workbook (.xlsx) of 'fastsim-panel import-epa'", file=filename))

    # ---- what is shown
    def points(self) -> pd.DataFrame | None:
        """``epa.fleet_points`` of the chosen physics and procedure, filtered (``None`` before loading)."""
        if self.rows is None:
            return None
        epa = importlib.import_module("fastsim_panel.epa")
        pts = epa.fleet_points(self.rows, self.physics, self.procedure)
        keep = (pts["powertrain"].astype(str).isin(self.powertrains)
                & pts["trans_group"].astype(str).isin(self.trans_groups)
                & pts["gears"].map(_gears_text).isin(self.gears)
                & pts["drive_code"].astype(str).isin(self.drives))
        return pts[keep].reset_index(drop=True)

    def shares(self) -> dict:
        """Shown points with a finite error: count and shares within 5 % and 10 % (``epa.fleet_points`` flags)."""
        pts = self.points()
        if pts is None:
            return {"n": 0, "within_5": float("nan"), "within_10": float("nan")}
        ok = pts[np.isfinite(pts["error_pct"].to_numpy(float))]
        if ok.empty:
            return {"n": 0, "within_5": float("nan"), "within_10": float("nan")}
        return {"n": len(ok), "within_5": float(ok["within_5"].mean()), "within_10": float(ok["within_10"].mean())}

    def csv_bytes(self) -> bytes:
        """The loaded rows as a ``validation.csv`` (the format ``validate-fleet`` writes)."""
        if self.rows is None:
            raise InputError("load or compute a fleet validation first")
        return self.rows.to_csv(index=False).encode()


# --------------------------------------------------------------------------- diagnose


class DiagnoseState(param.Parameterized):
    """A measured recording, the vehicle it is compared with, and the diagnosis."""

    vehicle = param.Selector(default=None, objects=[], allow_None=True)
    recording_name = param.String(default="")
    report = param.Parameter(default=None, doc="diagnosis report of the last run")

    def __init__(self, store: VehicleStore, **params):
        super().__init__(**params)
        self.store = store
        self.recording = None
        store.param.watch(self._on_vehicles, "vehicles")
        self._on_vehicles()

    def _on_vehicles(self, *_):
        names = self.store.names()
        self.param.vehicle.objects = names
        if self.vehicle not in names:
            self.vehicle = names[0] if names else None

    def load_bytes(self, data: bytes, filename: str) -> None:
        """Read an uploaded recording with ``recordings.load_recording``."""
        mod = part("recordings")
        if mod is None:
            raise InputError(missing_part("recordings"))
        path = _atomic_bytes_to_file(data, Path(filename).suffix or ".csv")
        try:
            rec = mod.load_recording(path)
        except InputError as exc:
            raise _rename_file(exc, filename) from None
        finally:
            path.unlink(missing_ok=True)
        self.recording = rec
        self.param.update(recording_name=filename, report=None)

    def run(self):
        """Diagnose the loaded recording against the chosen vehicle."""
        missing = missing_part("diagnose", "engine")
        if missing:
            raise InputError(missing)
        if self.recording is None:
            raise InputError("upload a recording first")
        if self.vehicle is None:
            raise InputError("choose a vehicle")
        self.report = part("diagnose").diagnose(self.recording, self.store.vehicles[self.vehicle])
        return self.report


def findings_frame(report) -> pd.DataFrame:
    """The report's findings as a table (one row per finding, scalar fields only)."""
    if report is None:
        return pd.DataFrame()
    findings = getattr(report, "findings", None)
    if findings is None and isinstance(report, dict):
        findings = report.get("findings")
    rows = []
    for f in findings or []:
        d = _as_dict(f)
        row = {k: v for k, v in d.items() if isinstance(v, (str, int, float, bool, type(None)))}
        params = d.get("parameters")
        if isinstance(params, dict):  # fitted parameters as text; per-second arrays left out
            row["parameters"] = ", ".join(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}"
                                          for k, v in params.items() if np.ndim(v) == 0)
        rows.append(row)
    return pd.DataFrame(rows)


# --------------------------------------------------------------------------- the whole app


class DashboardState(param.Parameterized):
    """Everything the dashboard holds, shared by its pages."""

    message = param.String(default="", doc="last message shown in the page header")
    message_kind = param.Selector(default="info", objects=["info", "success", "warning", "danger"])

    def __init__(self, workbook: str | os.PathLike | None = None, **params):
        super().__init__(**params)
        self.store = VehicleStore()
        self.load_error: str | None = None
        try:
            self.store.load(workbook)
        except Exception as exc:  # any failure is shown in the page; the app keeps running
            self.load_error = problems_text(exc)
        self.runs = RunState(self.store)
        self.thermal = ThermalState(self.store, self.runs)
        self.validation = ValidationState(self.store, self.runs)
        self.fleet = FleetValidationState()
        self.diagnose = DiagnoseState(self.store)

    def notify(self, text: str, kind: str = "info") -> None:
        """Show ``text`` in the message area (``kind``: info, success, warning, danger)."""
        self.param.update(message=text, message_kind=kind)

    def attempt(self, action: Callable[[], object], success: str | None = None):
        """Run ``action``; show its error (or ``success``) as a message instead of raising."""
        try:
            out = action()
        except InputError as exc:
            self.notify(problems_text(exc), "danger")
            return None
        except (OSError, ValueError, KeyError, TypeError, RuntimeError) as exc:
            self.notify(problems_text(exc), "danger")
            return None
        if success:
            self.notify(success, "success")
        return out


def bytes_io(data: bytes) -> io.BytesIO:
    """``data`` as a rewound BytesIO (what Panel's FileDownload callback returns)."""
    bio = io.BytesIO(data)
    bio.seek(0)
    return bio
