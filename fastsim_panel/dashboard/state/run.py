"""State of the Run page: what to run (vehicles x cycles, conditions) and the results."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Iterator
from pathlib import Path

import pandas as pd
import param

from fastsim_panel import cycle, engine, label, performance
from fastsim_panel.dashboard.state.common import (
    PER_VEHICLE,
    _as_dict,
    _num,
    bundled_cycle,
    follow_vehicles,
    read_upload,
)
from fastsim_panel.dashboard.state.vehicles import VehicleStore
from fastsim_panel.errors import InputError, Problem
from fastsim_panel.excel_export import CS_NET_ENERGY_SHARE, charge_mode  # noqa: F401 - re-exported
from fastsim_panel.units import L_PER_GAL, M_PER_MI
from fastsim_panel.vehicle import Vehicle

SUMMARY_COLUMNS = ["vehicle", "powertrain", "cycle", "charge_mode", "dist_mi", "mpgge", "kwh_per_mi",
                   "fuel_kwh", "battery_kwh", "soc_init", "soc_final", "trace_miss_mps"]
#: first numeric column of :data:`SUMMARY_COLUMNS`
_FIRST_VALUE = SUMMARY_COLUMNS.index("dist_mi")

#: largest speed miss [m/s] of a run that still follows its trace: FASTSim's default
#: ``SimDriveParams.trace_miss_speed_mps_tol``, above which FASTSim warns of a trace miss
TRACE_MISS_TOL_MPS = 1.0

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
    ambient_temp_c = param.Number(default=22.0, bounds=(-40.0, 50.0), doc="ambient temperature [°C]")
    hot_start = param.Boolean(default=True, doc="start fully warm (initial temperature ignored)")
    init_temp_c = param.Number(default=22.0, bounds=(-40.0, 120.0), doc="initial temperature [°C]")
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


@dataclasses.dataclass
class RunBatch:
    """The simulations one press of Run makes: every vehicle on every cycle under the same
    conditions, and each vehicle's EPA label values when ``label_row`` is given.

    Iterating simulates them one at a time and yields ``(done, total)``.  It sets no
    parameter that a page watches, so a worker thread may iterate it while the session's
    pages stay on the server's event loop; :meth:`RunState.finish` then publishes the
    results there.
    """

    vehicles: list[Vehicle]
    cycles: list
    conditions: dict                                       #: ``engine.simulate`` keyword arguments
    label_row: Callable[[Vehicle], dict] | None = None     #: label values of a vehicle, or no label
    results: list = dataclasses.field(default_factory=list)  #: SimResults, vehicle-major order
    labels: list = dataclasses.field(default_factory=list)   #: label rows, one per vehicle

    @property
    def total(self) -> int:
        """Number of steps: one per simulation, plus one per vehicle for its label values."""
        return len(self.vehicles) * (len(self.cycles) + (self.label_row is not None))

    def __iter__(self) -> Iterator[tuple[int, int]]:
        self.results, self.labels = [], []
        done, total = 0, self.total
        for v in self.vehicles:
            for c in self.cycles:
                self.results.append(engine.simulate(v, c, **self.conditions))
                done += 1
                yield done, total
            if self.label_row is not None:
                self.labels.append(self.label_row(v))
                done += 1
                yield done, total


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
        follow_vehicles(store, self.settings, "vehicles")
        self.refresh_cycles()

    # ---- choices

    def refresh_cycles(self) -> None:
        """Offer the bundled cycles plus any uploaded ones."""
        names = list(cycle.list_cycles())
        names += [n for n in self.uploaded_cycles if n not in names]
        self.settings.param.cycles.objects = names
        self.cycle_names = names
        keep = [c for c in self.settings.cycles if c in names]
        if not keep:
            keep = [c for c in ("udds", "hwfet") if c in names] or names[:1]
        self.settings.cycles = keep

    def add_cycle_bytes(self, data: bytes, filename: str) -> str:
        """Load an uploaded cycle CSV with ``load_cycle``; return the name it is offered under."""
        if not filename.lower().endswith(".csv"):
            raise InputError(Problem("upload a cycle as a .csv file", file=filename))
        loaded = read_upload(data, filename, cycle.load_cycle)
        name = f"upload:{Path(filename).stem}"
        self.uploaded_cycles[name] = dataclasses.replace(loaded, name=name)
        self.refresh_cycles()
        self.settings.cycles = list(dict.fromkeys([*self.settings.cycles, name]))
        return name

    def cycle(self, name: str):
        """The Cycle called ``name`` (uploaded, or bundled: read once per server process)."""
        if name in self.uploaded_cycles:
            return self.uploaded_cycles[name]
        return bundled_cycle(name)

    # ---- running
    def batch(self) -> RunBatch:
        """The runs the current settings ask for (read now, on the caller's thread).

        Raises
        ------
        InputError
            No vehicle or no cycle is chosen.
        """
        s = self.settings
        if not s.vehicles:
            raise InputError("choose at least one vehicle")
        if not s.cycles:
            raise InputError("choose at least one cycle")
        return RunBatch(vehicles=[self.store.vehicles[n] for n in s.vehicles if n in self.store.vehicles],
                        cycles=[self.cycle(c) for c in s.cycles], conditions=s.conditions(),
                        label_row=self.label_row if s.with_label else None)

    def finish(self, batch: RunBatch) -> None:
        """Publish the results of a batch simulated to its end (on the thread that owns the page)."""
        self.param.update(results=list(batch.results), label_rows=list(batch.labels),
                          message=self._run_message(batch.results))

    def steps(self) -> Iterator[tuple[int, int]]:
        """Run the chosen vehicles x cycles one at a time, yielding ``(done, total)``.

        A generator so a page can update a progress bar between simulations.  The
        results replace :attr:`results` when all are done; on an error the previous
        results are kept and :class:`InputError` / the error propagates.
        """
        batch = self.batch()
        self.param.update(progress=0, total=batch.total, running=True)
        try:
            for done, total in batch:
                self.progress = done
                yield done, total
        finally:
            self.running = False
        self.finish(batch)

    def trace_misses(self, results=None) -> list[tuple[str, float]]:
        """Runs that do not follow their trace: ``(vehicle | cycle, max speed miss [m/s])`` of each run
        whose ``trace_miss_mps`` exceeds :data:`TRACE_MISS_TOL_MPS`."""
        out = []
        for r in self.results if results is None else results:
            miss = _num(r.summary.get("trace_miss_mps"))
            if math.isfinite(miss) and miss > TRACE_MISS_TOL_MPS:
                out.append((f"{r.vehicle.name} | {r.cycle.name}", miss))
        return out

    def _run_message(self, results) -> str:
        text = f"Ran {len(results)} simulation(s)."
        misses = self.trace_misses(results)
        if misses:
            shown = "; ".join(f"{name}: {miss:.1f} m/s" for name, miss in misses[:6])
            more = f"; and {len(misses) - 6} more" if len(misses) > 6 else ""
            text += (f" {len(misses)} run(s) could not follow the cycle's speed trace (largest speed miss above "
                     f"{TRACE_MISS_TOL_MPS:g} m/s, FASTSim's trace-miss tolerance): {shown}{more}. Their "
                     "energy results are for the speeds the vehicle reached, not the cycle's.")
        return text

    def run(self) -> list:
        """Run to completion (no progress reporting); return the results."""
        for _ in self.steps():
            pass
        return self.results

    def label_row(self, vehicle: Vehicle) -> dict:
        """EPA label values and 0-60 mph of ``vehicle`` (``label.label_fe``).

        Computed once per server process for each vehicle (Vehicles are immutable), so every
        session that runs the same vehicle reuses it.
        """
        row = PER_VEHICLE.get(("label_row", vehicle), lambda: _label_row(vehicle))
        return dict(row, vehicle=vehicle.name)

    def summary_frame(self, metric: bool = False) -> pd.DataFrame:
        """One row per run of the last results: the engine's summary values.

        ``metric=True`` gives L/100 km (gasoline equivalent), kWh/100 km and km instead of
        mpgge, kWh/mi and mi (see :func:`to_metric`).
        """
        rows = []
        for r in self.results:
            s = r.summary
            row = {"vehicle": r.vehicle.name, "powertrain": r.vehicle.powertrain.value, "cycle": r.cycle.name,
                   "charge_mode": charge_mode(r)}
            row.update({k: _num(s.get(k)) for k in SUMMARY_COLUMNS[_FIRST_VALUE:]})
            rows.append(row)
        frame = pd.DataFrame(rows, columns=SUMMARY_COLUMNS)
        return to_metric(frame) if metric else frame

    def label_frame(self, metric: bool = False) -> pd.DataFrame:
        """One row per vehicle of the last run: adjusted label values, range, 0-60 mph."""
        frame = pd.DataFrame([{k: r.get(k) for k in LABEL_COLUMNS} for r in self.label_rows], columns=LABEL_COLUMNS)
        return to_metric(frame) if metric else frame

    def export_bytes(self) -> bytes:
        """The results workbook of the last run (see :func:`.export.results_workbook_bytes`)."""
        from fastsim_panel.dashboard.state.export import results_workbook_bytes

        return results_workbook_bytes(self)




def _label_row(vehicle: Vehicle) -> dict:
    lab = _as_dict(label.label_fe(vehicle))
    row = {k: v for k, v in lab.items() if isinstance(v, (int, float, str, type(None)))}
    row.update({"vehicle": vehicle.name, "powertrain": vehicle.powertrain.value})
    row.update({k: _num(lab.get(k)) for k in LABEL_COLUMNS[2:]})
    if math.isnan(row["accel_0_60_s"]):
        row["accel_0_60_s"] = _num(_as_dict(performance.accel_test(vehicle)).get("accel_0_60_s"))
    return row
