"""Panel views of the dashboard pages, bound to :mod:`fastsim_panel.dashboard.state`.

One class per page with a ``view()``; the pages hold widgets only, all logic
and data live in the state classes.  Long work is done in ``async`` callbacks:
the Run, Thermal and Validation simulations run in a worker thread
(:func:`steps_in_worker`), so the server answers the other tabs meanwhile, also
while a first simulation waits for the engine's compilation; their results are
applied back on the event loop.  The fleet workbook's simulations and the files
of the download buttons are made in a worker thread too.  Figures are built once per session and their raw
Bokeh models updated in place inside ``pn.io.unlocked()`` (one model per name in
the browser document, zoom kept).  Every error is shown as a message in the page.
"""

from __future__ import annotations

import asyncio
import dataclasses
import functools
import io
import time
from collections.abc import Callable

import numpy as np
import pandas as pd
import panel as pn

from fastsim_panel.dashboard import plots
from fastsim_panel.dashboard.state import (
    FLEET_POWERTRAIN_NOTES,
    FLEET_PROCEDURES,
    MAX_TRACE_RUNS,
    TRACE_MISS_TOL_MPS,
    VALIDATION_METRICS,
    DashboardState,
    bytes_io,
    cold_and_hot,
    cold_start_penalty_pct,
    column_title,
    evidence_for,
    example_titles,
    problems_text,
    results_frame,
    summary_csv_bytes,
    table_columns,
    thermal_channels,
    thermal_components,
)
from fastsim_panel.dashboard.warmup import WARMUP
from fastsim_panel.errors import InputError
from fastsim_panel.vehicle import Powertrain

TABLE_CSS = """
.tabulator-col-group > .tabulator-col-content {background: #e6f2ec; font-weight: 600;}
.tabulator-col-group .tabulator-col-title {color: #0b3d2e;}
.tabulator-cell.tabulator-editable:hover {background: #f3faf6;}
"""

#: FileDownload ignores its colour in Panel 1.9.4; style its button directly
DOWNLOAD_CSS = """
.bk-btn, .bk-btn.bk-btn-default {background-color: #14694f !important; border-color: #14694f !important;
                                  color: white !important; font-weight: 500;}
.bk-btn:hover, .bk-btn.bk-btn-default:hover {background-color: #0b3d2e !important;}
"""

class Download(pn.widgets.FileDownload):
    """A FileDownload whose callback may return ``None``: nothing is sent (the callback has shown
    why in the message area) instead of Panel's ValueError for an unknown object."""

    def _sync_data(self, fileobj):
        if fileobj is None:
            return
        super()._sync_data(fileobj)


#: least time between progress-bar updates sent to the browser [s]
PROGRESS_INTERVAL_S = 0.25

#: the status line of a simulation started while the engine compiles (:data:`.warmup.WARMUP`)
COMPILING_TEXT = "Waiting for the simulation engine to be compiled (once after installing)..."


def busy_text(text: str) -> str:
    """``text``, or :data:`COMPILING_TEXT` while the engine is being compiled (the first step waits for it)."""
    return COMPILING_TEXT if WARMUP.running else text


async def steps_in_worker(steps, progress: pn.indicators.Progress, status: pn.pane.Markdown, text):
    """Advance the ``(done, total)`` iterator ``steps`` to its end in a worker thread, showing its
    progress; return what it returns (a generator's ``return`` value).

    Every step (a simulation, or a chunk of them) runs off the server's event loop, so the
    session's other tabs and the other sessions stay responsive, also while a first step
    waits for the engine's compilation; the progress bar and the status line
    (``text(done, total)``) are updated on the loop between steps, at most every
    :data:`PROGRESS_INTERVAL_S`.  What the steps produce (returned, or kept by the iterator)
    is applied by the caller, on the loop.
    """
    last = 0.0
    while True:
        finished, step = await asyncio.to_thread(_advance, steps)
        if finished:
            return step
        done, total = step
        if time.monotonic() - last > PROGRESS_INTERVAL_S or done == total:
            progress.max = max(total, 1)  # first: Progress bounds its value by max only after an update
            progress.value = done
            status.object = text(done, total)
            last = time.monotonic()


def _advance(steps) -> tuple[bool, object]:
    """``(False, next step)`` of ``steps``, or ``(True, its return value)`` once it is exhausted
    (a StopIteration cannot cross from a worker thread to a coroutine)."""
    try:
        return False, next(steps)
    except StopIteration as stop:
        return True, stop.value


def _outcome(make: Callable[[], object]) -> Callable[[], object]:
    """``make()`` run now; a function that returns its value or raises its exception (on another thread)."""
    try:
        value = make()
    except Exception as exc:  # noqa: BLE001 - raised again where the caller shows it
        return functools.partial(_raise, exc)
    return lambda: value


def _raise(exc: BaseException):
    raise exc


def _note(text: str, kind: str = "warning") -> pn.pane.Alert:
    return pn.pane.Alert(text, alert_type=kind, margin=(5, 10))


#: result column -> header shown (unit in brackets)
TITLES = {
    "vehicle": "vehicle", "powertrain": "powertrain", "cycle": "cycle", "charge_mode": "PHEV mode (CD/CS)",
    "dist_mi": "distance [mi]",
    "mpgge": "fuel economy [mpgge]", "kwh_per_mi": "electricity [kWh/mi]", "fuel_kwh": "fuel [kWh]",
    "battery_kwh": "battery [kWh]", "soc_init": "SOC start", "soc_final": "SOC end",
    "trace_miss_mps": "trace miss [m/s]", "adj_udds_mpgge": "city [mpgge]", "adj_hwy_mpgge": "highway [mpgge]",
    "adj_comb_mpgge": "combined [mpgge]", "adj_comb_kwh_per_mi": "combined [kWh/mi]", "range_mi": "range [mi]",
    "accel_0_60_s": "0-60 mph [s]", "rmse_kw": "RMSE after [kW]", "energy_error_pct": "energy error after [%]",
    "heldout_gain_pct": "held-out gain [%]",
    "dist_km": "distance [km]", "l_per_100km": "fuel [L/100 km]", "kwh_per_100km": "electricity [kWh/100 km]",
    "adj_udds_l_per_100km": "city [L/100 km]", "adj_hwy_l_per_100km": "highway [L/100 km]",
    "adj_comb_l_per_100km": "combined [L/100 km]", "adj_comb_kwh_per_100km": "combined [kWh/100 km]",
    "range_km": "range [km]",
}


def _fmt_table(df: pd.DataFrame, **kw) -> pn.widgets.Tabulator:
    """A read-only Tabulator: numbers to 3 decimals, empty for not applicable, units in titles."""
    from bokeh.models.widgets.tables import NumberFormatter

    formatters: dict = {c: NumberFormatter(format="0,0.000", nan_format="–") for c in df.columns
                        if pd.api.types.is_float_dtype(df[c])}
    widths = {}
    for c in df.columns:  # long text (explanations) wraps in a fixed-width column
        if df[c].dtype == object and df[c].map(lambda x: len(str(x))).max() > 60:
            formatters[c], widths[c] = {"type": "textarea"}, 520
    return pn.widgets.Tabulator(df, disabled=True, show_index=False, formatters=formatters, widths=widths,
                                titles={c: TITLES.get(c, c) for c in df.columns},
                                layout="fit_data_table", sizing_mode="stretch_width", **kw)


class Page:
    """Base of a page: access to the shared state and the message area."""

    title = ""

    def __init__(self, app: DashboardState):
        self.app = app

    def fail(self, exc: BaseException) -> None:
        self.app.notify(problems_text(exc), "danger")

    def shown(self) -> None:
        """Called the first time the page's tab is shown (nothing by default)."""

    async def file(self, make: Callable[[], bytes]) -> io.BytesIO | None:
        """The file ``make()`` builds, for a :class:`Download` callback.

        Built in a worker thread (a results workbook with its trace sheets takes seconds), so
        the server answers the other tabs meanwhile.  An error is shown in the message area, on
        the event loop, and ``None`` returned: nothing is sent.
        """
        data = self.app.attempt(await asyncio.to_thread(_outcome, make))
        return bytes_io(data) if data is not None else None


# --------------------------------------------------------------------------- Vehicles


@dataclasses.dataclass(frozen=True)
class VehicleTableConfig:
    """What the Vehicles table shows of the workbook columns; the same for every session.

    Built once per process (:func:`vehicle_table_config`): each session's table is given
    (copies of) these dicts instead of rebuilding them from ``workbook.COLUMNS``.
    """

    name_column: str
    columns: tuple[str, ...]                 #: every table column, workbook order
    groups: dict[str, list[str]]             #: workbook group -> its columns (name column apart)
    titles: dict[str, str]                   #: column -> header (name [unit])
    tooltips: dict[str, str]                 #: column -> meaning (header tooltip)
    editors: dict[str, dict]                 #: column -> Tabulator editor
    int_columns: tuple[str, ...]             #: columns shown as integers

    def shown_columns(self, groups) -> list[str]:
        """The name column, then the columns of ``groups``, in workbook order."""
        keep = {c for g in groups for c in self.groups.get(g, [])}
        return [self.name_column] + [c for c in self.columns if c in keep]

    def hidden_columns(self, groups) -> list[str]:
        """The columns of the groups not in ``groups`` (the name column is always shown)."""
        return [c for g, cols in self.groups.items() if g not in groups for c in cols]


def _editor(col) -> dict:
    kind = col.kind.name
    if col.choices and kind != "BOOL":
        return {"type": "list", "values": list(col.choices)}
    if kind == "BOOL":
        return {"type": "tickCross"}
    if kind in ("FLOAT", "INT"):
        return {"type": "number"}
    return {"type": "input"}


@functools.cache
def vehicle_table_config() -> VehicleTableConfig:
    """The Vehicles table's column configuration, built once per process."""
    columns = table_columns()
    name_column = next((c.name for c in columns if c.field == "name"), "name")
    groups: dict[str, list[str]] = {}
    for c in columns:
        if c.name != name_column:
            groups.setdefault(c.group, []).append(c.name)
    return VehicleTableConfig(
        name_column=name_column, columns=tuple(c.name for c in columns), groups=groups,
        titles={c.name: column_title(c) for c in columns}, tooltips={c.name: c.doc for c in columns},
        editors={c.name: _editor(c) for c in columns},
        int_columns=tuple(c.name for c in columns if c.kind.name == "INT"))


class VehiclesPage(Page):
    """The vehicles of the workbook in an editable table, with add / duplicate / remove / save.

    The table opens on the workbook's first column group (:data:`FIRST_GROUPS`); the group
    buttons (or *All columns*) bring in the others.  Only the columns of the groups shown are
    sent to the browser: building the table's column models is most of what a new session
    costs, about 3 ms per column, and the workbook has 82.
    """

    title = "Vehicles"
    #: column groups shown when the page opens (``None``: the workbook's first group)
    FIRST_GROUPS: list[str] | None = None

    def __init__(self, app: DashboardState):
        super().__init__(app)
        store = app.store
        self.upload = pn.widgets.FileInput(label="Open a workbook (.xlsx)", accept=".xlsx,.xlsm", multiple=False,
                                          css_classes=["wb-upload"], align="end")
        self.upload.param.watch(self._on_upload, "value")
        self.new_powertrain = pn.widgets.Select(label="Powertrain of a new vehicle",
                                                options=[p.value for p in Powertrain], value="Conv", width=170, align="end")
        self.add_btn = pn.widgets.Button(label="Add vehicle", color="primary", css_classes=["add-btn"], align="end")
        self.dup_btn = pn.widgets.Button(label="Duplicate selected", css_classes=["dup-btn"], align="end")
        self.del_btn = pn.widgets.Button(label="Remove selected", color="danger", css_classes=["del-btn"],
                                         align="end")
        self.add_btn.on_click(self._on_add)
        self.dup_btn.on_click(self._on_duplicate)
        self.del_btn.on_click(self._on_remove)
        self.download = Download(callback=self._workbook_bytes, filename="vehicles_edited.xlsx",
                                 label="Download edited workbook", css_classes=["wb-download"],
                                 stylesheets=[DOWNLOAD_CSS], align="end")
        self.info = pn.pane.Markdown("", margin=(0, 10))
        self.config = cfg = vehicle_table_config()
        self.columns = table_columns()
        self.name_column = cfg.name_column
        groups = list(cfg.groups)
        first = [g for g in (self.FIRST_GROUPS or groups[:1]) if g in cfg.groups]
        self.show_groups = pn.widgets.CheckButtonGroup(options=groups, value=first, label="Column groups shown",
                                                       css_classes=["group-filter"], color="primary", variant="outline")
        self.all_groups_btn = pn.widgets.Button(label="All columns", css_classes=["all-groups-btn"])
        self.all_groups_btn.on_click(lambda _: setattr(self.show_groups, "value", list(cfg.groups)))
        self.table = pn.widgets.Tabulator(
            self._shown_frame(), show_index=False, frozen_columns=[self.name_column], layout="fit_data_table",
            titles=dict(cfg.titles), groups=dict(cfg.groups), editors=dict(cfg.editors),
            header_tooltips=dict(cfg.tooltips), formatters=self._formatters(),
            hidden_columns=cfg.hidden_columns(first), selectable="checkbox", pagination="local",
            page_size=15, sizing_mode="stretch_width", height=560, css_classes=["vehicles-table"],
            stylesheets=[TABLE_CSS])
        self.table.on_edit(self._on_edit)
        self.show_groups.param.watch(self._on_groups, "value")
        store.param.watch(self._refresh, "revision")
        self._suppress = False
        self._new_from_widgets()
        self._update_info()

    # ---- new from a similar vehicle
    def _new_from_widgets(self) -> None:
        """The "new from a similar vehicle" form: pick a vehicle, enter the spec-sheet figures, create."""
        from fastsim_panel.dashboard.state.vehicles import SPEC_SHEET_COLUMNS
        from fastsim_panel.workbook import COLUMN_BY_NAME

        names = self.app.store.names()
        self.like = pn.widgets.Select(label="Similar vehicle (copied)", options=names, value=names[0] if names else None,
                                      css_classes=["like-select"], width=330)
        self.new_name = pn.widgets.TextInput(label="New vehicle's name", placeholder="e.g. My hatchback",
                                             css_classes=["new-name"], width=260)
        self.figures = {c: pn.widgets.FloatInput(label=column_title(COLUMN_BY_NAME[c]), width=150,
                                                 css_classes=[f"fig-{c}"]) for c in SPEC_SHEET_COLUMNS}
        self.other_figures = pn.widgets.TextAreaInput(
            label="Other workbook columns (one 'column = value' per line)", placeholder="fc_eff_type = Atkinson\n"
            "val_comb_mpgge = 41", height=90, width=330, css_classes=["new-other"])
        self.create_btn = pn.widgets.Button(label="Create vehicle", color="primary", css_classes=["create-btn"],
                                            align="end")
        self.create_btn.on_click(self._on_create)
        self.like.param.watch(self._fill_figures, "value")
        self._fill_figures()

    def _fill_figures(self, *_):
        """The form's figures start at the similar vehicle's (empty veh_override_kg: component mass sum)."""
        like = self.app.store.vehicles.get(self.like.value)
        if like is None:
            return
        from fastsim_panel.workbook import vehicle_to_row

        row = vehicle_to_row(like)
        for column, widget in self.figures.items():
            widget.value = row.get(column)

    def _on_create(self, event):
        from fastsim_panel.dashboard.state.vehicles import spec_settings

        store, like = self.app.store, self.like.value
        if like not in store.vehicles:
            self.app.notify("Pick the similar vehicle to start from.", "warning")
            return
        result = self.app.attempt(lambda: store.new_from(like, self.new_name.value, spec_settings(
            store.vehicles[like], {c: w.value for c, w in self.figures.items()}, self.other_figures.value)))
        if result is None:
            return
        runs = self.app.runs.settings
        runs.vehicles = [*runs.vehicles, result.vehicle.name]  # chosen on the Run page: runnable at once
        lines = [line.strip() for line in result.summary_lines()] + ["It is chosen on the Run page."]
        self.app.notify("  \n".join(lines), "success")  # Markdown line breaks

    def _groups(self) -> dict[str, list[str]]:
        return self.config.groups

    def _shown_frame(self) -> pd.DataFrame:
        """The session's table: the shared vehicles frame cut to the groups shown (a copy, edited in place)."""
        return self.app.store.frame(self.config.shown_columns(self.show_groups.value))

    def _on_groups(self, event):
        self.table.param.update(value=self._shown_frame(), hidden_columns=self.config.hidden_columns(event.new))

    def _formatters(self) -> dict:
        from bokeh.models.widgets.tables import NumberFormatter

        return {c: NumberFormatter(format="0", nan_format="") for c in self.config.int_columns}

    def _update_info(self):
        s = self.app.store
        self.download.disabled = not s.vehicles  # no vehicle, no workbook: the button says so
        self.info.object = (f"**{len(s.vehicles)} vehicles** from *{s.source or 'no workbook'}*. "
                            "Edit a cell to change an input (units in the headers; hover a header "
                            "for its meaning). Invalid values are refused with the reason.")

    def _refresh(self, *_):
        names = self.app.store.names()
        if self.like.options != names:
            self.like.param.update(options=names, value=self.like.value if self.like.value in names else
                                   (names[0] if names else None))
        if self._suppress:
            return
        self.table.value = self._shown_frame()
        self.table.selection = []
        self._update_info()

    def _on_edit(self, event):
        name = self.app.store.names()[event.row]
        self._suppress = True
        try:
            reason = self.app.store.set_cell(name, event.column, event.value)
        finally:
            self._suppress = False
        if reason is None:
            self.app.notify(f"'{name}': {event.column} set to {event.value}.", "success")
            self._update_info()
            return
        old = event.old
        self.table.patch({event.column: [(event.row, old)]}, as_index=False)
        self.app.notify(f"Edit refused for '{name}': {reason}", "danger")

    def _on_upload(self, event):
        if not self.upload.value:
            return
        filename = self.upload.filename or "upload.xlsx"
        if self.app.attempt(lambda: self.app.store.load_bytes(self.upload.value, filename)) is None \
                and self.app.message_kind == "danger":
            return
        self.app.notify(f"Loaded {len(self.app.store.vehicles)} vehicles from {filename}.", "success")

    def _selected_names(self) -> list[str]:
        df = self.table.value
        return [df.iloc[i][self.name_column] for i in self.table.selection if i < len(df)]

    def _on_add(self, event):
        pt = Powertrain(self.new_powertrain.value)
        name = self.app.attempt(lambda: self.app.store.add(pt))
        if name:
            self.app.notify(f"Added '{name}' (a copy of the first {pt.value} vehicle; edit its inputs).", "success")

    def _on_duplicate(self, event):
        names = self._selected_names()
        if not names:
            self.app.notify("Select a vehicle (tick its row) to duplicate.", "warning")
            return
        new = [self.app.attempt(lambda n=n: self.app.store.duplicate(n)) for n in names]
        self.app.notify(f"Added {', '.join(str(n) for n in new if n)}.", "success")

    def _on_remove(self, event):
        names = self._selected_names()
        if not names:
            self.app.notify("Select vehicles (tick their rows) to remove.", "warning")
            return
        for n in names:
            self.app.store.remove(n)
        self.app.notify(f"Removed {', '.join(names)} (the workbook file is unchanged).", "info")

    async def _workbook_bytes(self):
        return await self.file(self.app.store.workbook_bytes)

    def view(self):
        head = []
        if self.app.load_error:
            head.append(_note(f"The workbook could not be loaded:\n{self.app.load_error}", "danger"))
        # one row of widgets aligned on their bottom edge (few layout models: each costs every session)
        controls = pn.Row(self.upload, self.new_powertrain, self.add_btn, self.dup_btn, self.del_btn,
                          self.download, sizing_mode="stretch_width")
        new_from = pn.Card(
            pn.pane.Markdown("A car that is not in the workbook: copy the most similar one and enter the "
                             "figures its spec sheet gives (workbook units; an empty mass uses the component "
                             "sum). Every value is checked as the workbook reader checks it.", margin=(0, 5)),
            pn.Row(self.like, self.new_name, self.other_figures),
            pn.FlexBox(*self.figures.values()), self.create_btn,
            title="New from a similar vehicle", collapsed=True, sizing_mode="stretch_width",
            css_classes=["new-from-card"])
        return pn.Column(*head, self.info, controls, new_from,
                         pn.Row(pn.pane.Markdown("**Column groups**", margin=(12, 5)), self.show_groups,
                                self.all_groups_btn),
                         self.table, sizing_mode="stretch_width", css_classes=["page-vehicles"])


# --------------------------------------------------------------------------- Run


class RunPage(Page):
    title = "Run"

    def __init__(self, app: DashboardState):
        super().__init__(app)
        s = app.runs.settings
        self.vehicles = pn.widgets.MultiChoice.from_param(s.param.vehicles, label="Vehicles",
                                                          sizing_mode="stretch_width", css_classes=["run-vehicles"])
        self.all_vehicles_btn = pn.widgets.Button(label="All vehicles", css_classes=["run-all-vehicles"],
                                                  width=120, align="end")
        self.all_vehicles_btn.on_click(lambda _: setattr(s, "vehicles", list(s.param.vehicles.objects)))
        self.cycles = pn.widgets.MultiChoice.from_param(s.param.cycles, label="Cycles",
                                                        sizing_mode="stretch_width", css_classes=["run-cycles"])
        self.cycle_upload = pn.widgets.FileInput(accept=".csv", css_classes=["cycle-upload"])
        self.cycle_upload.param.watch(self._on_cycle_upload, "value")
        num = dict(width=150)
        self.ambient = pn.widgets.FloatInput.from_param(s.param.ambient_temp_c, label="Ambient [°C]", step=1, **num)
        self.init_temp = pn.widgets.FloatInput.from_param(s.param.init_temp_c, label="Initial temp. [°C]", step=1, **num)
        self.hot = pn.widgets.Checkbox.from_param(s.param.hot_start, label="Hot start (fully warm)")
        self.altitude = pn.widgets.FloatInput.from_param(s.param.altitude_m, label="Altitude [m]", step=100, **num)
        self.wind = pn.widgets.FloatInput.from_param(s.param.headwind_mps, label="Headwind [m/s]", step=1, **num)
        self.thermal = pn.widgets.Switch.from_param(s.param.thermal, label="Thermal model")
        self.with_label = pn.widgets.Checkbox.from_param(s.param.with_label, label="EPA label values and 0-60 mph",
                                                         css_classes=["run-with-label"])
        self.run_btn = pn.widgets.Button(label="Run", color="primary", css_classes=["run-btn"], width=140)
        self.run_btn.on_click(self._on_run)
        self.progress = pn.indicators.Progress(value=0, max=1, visible=False, sizing_mode="stretch_width",
                                               bar_color="success", css_classes=["run-progress"])
        self.status = pn.pane.Markdown("", css_classes=["run-status"])
        s.param.watch(self._enable_inputs, ["thermal", "hot_start"])
        self._enable_inputs()
        self.summary = pn.Column(sizing_mode="stretch_width")
        self.metric = pn.widgets.Checkbox.from_param(s.param.metric_units, label="Metric units (L/100 km, kWh/100 km)")
        app.runs.param.watch(self._show_results, "results")
        s.param.watch(self._show_results, "metric_units")
        self._show_results()

    def _enable_inputs(self, *_):
        s = self.app.runs.settings
        self.hot.disabled = not s.thermal  # without the thermal model every start is warm
        self.init_temp.disabled = not s.thermal or s.hot_start

    def _on_cycle_upload(self, event):
        if not self.cycle_upload.value:
            return
        name = self.app.attempt(lambda: self.app.runs.add_cycle_bytes(self.cycle_upload.value,
                                                                      self.cycle_upload.filename or "cycle.csv"))
        if name:
            self.app.notify(f"Cycle '{name}' loaded and selected.", "success")

    async def _on_run(self, event=None):
        runs = self.app.runs
        self.run_btn.disabled = True
        self.progress.param.update(value=0, max=1, visible=True)
        self.status.object = busy_text("Running...")
        try:
            batch = runs.batch()  # the choices as they are now
            await steps_in_worker(iter(batch), self.progress, self.status,
                                  lambda done, total: f"Running... {done} / {total}")
        except Exception as exc:  # shown in the page; the app keeps running
            self.status.object = ""
            self.fail(exc)
        else:
            runs.finish(batch)  # on the loop: the pages that show results follow
            self.status.object = f"Done: {len(runs.results)} run(s). See **Traces** and **Export**."
            self.app.notify(runs.message, "warning" if runs.trace_misses() else "success")
        finally:
            self.run_btn.disabled = False
            self.progress.visible = False

    def _show_results(self, *_):
        runs = self.app.runs
        if not runs.results:
            self.summary[:] = [pn.pane.Markdown("*No results yet: choose vehicles and cycles and press Run.*")]
            return
        metric = runs.settings.metric_units
        frame = runs.summary_frame(metric)
        parts = [pn.pane.Markdown("### Cycle results"), _fmt_table(frame, css_classes=["summary-table"])]
        notes = []
        if (frame["charge_mode"] == "CD").any():
            notes.append("**CD** = charge-depleting: the battery supplied part of the energy, so the fuel economy "
                         "counts the fuel only and the electricity column the rest; **CS** = charge-sustaining.")
        misses = runs.trace_misses()
        if misses:
            notes.append(f"**{len(misses)} run(s) miss their trace** (largest speed miss above "
                         f"{TRACE_MISS_TOL_MPS:g} m/s, FASTSim's tolerance): "
                         + ", ".join(f"{n} ({m:.1f} m/s)" for n, m in misses[:8])
                         + (" and more" if len(misses) > 8 else "") + ". The vehicle cannot follow the cycle: "
                         "its results are for the speeds it reached.")
        if notes:
            parts.insert(1, _note("  \n".join(notes), "warning" if misses else "info"))
        if runs.label_rows:
            parts += [pn.pane.Markdown("### EPA label (adjusted) values, range and acceleration"),
                      _fmt_table(runs.label_frame(metric), css_classes=["label-table"])]
        self.summary[:] = parts

    def view(self):
        inputs = pn.Card(
            pn.Row(pn.Column(pn.Row(self.vehicles, self.all_vehicles_btn, sizing_mode="stretch_width"), self.cycles,
                             sizing_mode="stretch_width"),
                   pn.Column(pn.pane.Markdown("**Upload a cycle** (CSV: time and speed columns)", margin=(0, 5)),
                             self.cycle_upload, width=320)),
            pn.Row(self.ambient, self.hot, self.init_temp, self.altitude, self.wind,
                   pn.Column(self.thermal, self.with_label, self.metric)),
            pn.Row(self.run_btn, self.status), self.progress,
            title="What to run", collapsible=False, sizing_mode="stretch_width")
        return pn.Column(inputs, self.summary, sizing_mode="stretch_width", css_classes=["page-run"])


# --------------------------------------------------------------------------- Traces


class TracesPage(Page):
    """The per-second channels of the chosen runs overlaid, and their CSV download."""

    title = "Traces"

    def __init__(self, app: DashboardState):
        super().__init__(app)
        self.plots = plots.TracePlots()
        self.pane = pn.pane.Bokeh(self.plots.layout, sizing_mode="stretch_width")
        self.caption = pn.pane.Markdown("*Run a simulation on the Run page to see its traces here.*",
                                        css_classes=["traces-caption"])
        self.choose = pn.widgets.MultiChoice.from_param(
            app.traces.param.runs, label=f"Runs drawn (up to {MAX_TRACE_RUNS})", max_items=MAX_TRACE_RUNS,
            sizing_mode="stretch_width", css_classes=["traces-runs"])
        self.download = Download(callback=self._csv, filename="fastsim_panel_traces.csv",
                                                label="Download drawn traces (.csv)", css_classes=["traces-download"],
                                                stylesheets=[DOWNLOAD_CSS], width=260, align="end")
        app.traces.param.watch(self._redraw, "runs")
        self._redraw()

    async def _csv(self):
        return await self.file(self.app.traces.csv_bytes)

    def _redraw(self, *_):
        results, labels = self.app.traces.chosen()
        # raw Bokeh models are mutated here: callbacks run without the document lock
        with pn.io.unlocked():
            shown = self.plots.update(results, labels)
        total = len(self.app.runs.results)
        self.download.disabled = shown == 0
        if not total:
            self.caption.object = "*Run a simulation on the Run page to see its traces here.*"
            return
        self.caption.object = (
            f"**{shown} of {total} run(s)** drawn (choose them above, up to {MAX_TRACE_RUNS}). Dashed dark line: "
            "the cycle's target speed. Zoom one plot and the others follow; hover for values; click a legend "
            "entry to hide it." if shown else f"*No run chosen: pick up to {MAX_TRACE_RUNS} of the {total} runs above.*")

    def view(self):
        return pn.Column(pn.Row(self.choose, self.download, sizing_mode="stretch_width"), self.caption, self.pane,
                         sizing_mode="stretch_width", css_classes=["page-traces"])


# --------------------------------------------------------------------------- Thermal


class ThermalPage(Page):
    title = "Thermal"

    def __init__(self, app: DashboardState):
        super().__init__(app)
        th = app.thermal
        self.vehicle = pn.widgets.Select.from_param(th.param.vehicle, label="Vehicle", width=320,
                                                    css_classes=["thermal-vehicle"])
        cycles = list(app.runs.settings.param.cycles.objects) or ["udds"]
        self.cycle = pn.widgets.Select(label="Cycle", options=cycles, value="udds" if "udds" in cycles else cycles[0],
                                       width=160)
        self.cycle.link(th, value="cycle")
        th.cycle = self.cycle.value
        self.ambient = pn.widgets.FloatInput.from_param(th.param.ambient_temp_c, label="Ambient and soak [°C]",
                                                        width=170)
        self.run_btn = pn.widgets.Button(label="Run cold vs hot", color="primary", css_classes=["thermal-btn"])
        self.run_btn.on_click(self._on_run)
        self.plots = plots.ThermalPlots()  # built once, updated in place (one model per name in the browser)
        self.pane = pn.pane.Bokeh(self.plots.layout, sizing_mode="stretch_width")
        self.summary = pn.pane.Markdown("*Choose a vehicle and press 'Run cold vs hot' to compare starts.*",
                                       css_classes=["thermal-summary"])
        self.busy = pn.indicators.Progress(active=True, visible=False, sizing_mode="stretch_width")
        app.runs.param.watch(self._on_cycles, "cycle_names")

    def _on_cycles(self, event):
        self.cycle.options = list(event.new)

    async def _on_run(self, event=None):
        self.run_btn.disabled = True
        self.busy.visible = True
        self.summary.object = busy_text("Running...")
        th = self.app.thermal
        try:
            # simulated in a worker thread: the session's other tabs and other sessions stay responsive
            cold, hot = await asyncio.to_thread(cold_and_hot, *th.inputs())
            th.param.update(cold=cold, hot=hot)  # on the loop
        except Exception as exc:
            self.summary.object = ""
            self.fail(exc)
        else:
            self.app.clear_error()
            self.summary.object = thermal_summary(th)
            components = thermal_components(th.cold.vehicle.powertrain)
            with pn.io.unlocked():  # raw Bokeh models are updated in place
                self.plots.update(th.cold, th.hot, thermal_channels, components)
        finally:
            self.run_btn.disabled = False
            self.busy.visible = False

    def view(self):
        return pn.Column(pn.Row(self.vehicle, self.cycle, self.ambient,
                                       pn.Column(pn.Spacer(height=18), self.run_btn)),
                         self.busy, self.summary, self.pane, sizing_mode="stretch_width",
                         css_classes=["page-thermal"])


def thermal_summary(th) -> str:
    """Markdown of a cold-versus-hot comparison: what each start is, the penalty [%] and the
    consumption of each start, for the components and energy sources the vehicle has."""
    def fmt(x, spec):
        return "–" if x is None or not np.isfinite(float(x)) else format(float(x), spec)

    comps = thermal_components(th.cold.vehicle.powertrain)
    engine, electric = "engine_temp_c" in comps, "battery_temp_c" in comps
    columns = ([("mpgge", "fuel economy [mpgge]", ".2f"), ("fuel_kwh", "fuel [kWh]", ".3f")] if engine else []) + (
        [("kwh_per_mi", "electricity [kWh/mi]", ".3f"), ("battery_kwh", "battery net discharge [kWh]", ".3f")]
        if electric else [])
    rows = [f"| {tag} start | " + " | ".join(fmt(r.summary.get(k), spec) for k, _, spec in columns) + " |"
            for tag, r in (("cold", th.cold), ("hot", th.hot))]
    warm = (["engine at the open thermostat, catalyst lit"] if engine else []) + ["cabin at the set-point"] + (
        ["battery and motor at the cabin set-point (or the ambient, if warmer)"] if electric else [])
    penalty = cold_start_penalty_pct(th.cold, th.hot)
    text = ", ".join(f"{name} **{pct:+.1f} %**" for name, pct in penalty.items()) or "–"
    note = "" if thermal_channels(th.cold) else "\n\n*The engine returned no temperature channels for this run.*"
    return (f"**{th.vehicle}** ({th.cold.vehicle.powertrain.value}) on **{th.cycle}** at {th.ambient_temp_c:g} °C: "
            f"cold start (soaked at the ambient) vs hot start (fully warm: {', '.join(warm)}).\n\n"
            f"**Cold-start penalty** (extra energy of the cold start over the hot start): {text}.\n\n"
            "| start | " + " | ".join(title for _, title, _ in columns) + " |\n"
            "|---|" + "---|" * len(columns) + "\n" + "\n".join(rows) + note)


# --------------------------------------------------------------------------- Validation


class ValidationPage(Page):
    title = "Validation"

    def __init__(self, app: DashboardState):
        super().__init__(app)
        self.run_btn = pn.widgets.Button(label="Recompute model vs labels", color="primary",
                                         css_classes=["validation-btn"])
        self.run_btn.on_click(self._on_run)
        self.progress = pn.indicators.Progress(value=0, max=1, visible=False, sizing_mode="stretch_width",
                                               css_classes=["validation-progress"])
        self.status = pn.pane.Markdown("")
        self.figures = {m: plots.ValidationPlot(m, axis.split(" [")[0].capitalize(), axis)
                        for m, (_, _, axis) in VALIDATION_METRICS.items()}
        self.plots = pn.Row(*[pn.pane.Bokeh(f.figure, sizing_mode="stretch_width") for f in self.figures.values()],
                            sizing_mode="stretch_width")
        self.legend = pn.pane.HTML(" ".join(
            f"<span style='color:{c};font-size:18px'>&#9679;</span> {p}&nbsp;&nbsp;"
            for p, c in plots.POWERTRAIN_COLORS.items()), margin=(0, 10))
        self.shares = pn.pane.Markdown("")
        self.filter = pn.widgets.CheckButtonGroup.from_param(app.validation.param.powertrains, label="Powertrains",
                                                             color="primary", variant="outline",
                                                             css_classes=["validation-filter"])
        app.validation.param.watch(self._draw, "powertrains")
        self._draw()
        self._init_fleet()
        self.mode = pn.widgets.RadioButtonGroup(options=list(self.MODES), value=self.MODES[0], color="primary",
                                                variant="outline", css_classes=["validation-mode"])
        self.mode.param.watch(self._on_mode, "value")
        self.label_section, self.fleet_section = self._label_view(), self._fleet_view()
        self._on_mode()

    MODES = ("Workbook vehicles vs labels", "EPA test cars (fleet)")

    def shown(self) -> None:
        """First view: compute and draw the workbook comparison (the button recomputes it)."""
        if self.app.validation.frame is not None or self.run_btn.disabled:
            return
        doc = pn.state.curdoc
        if doc is not None and doc.session_context is not None:
            pn.state.execute(self._on_run)  # on the server's loop: the progress bar moves while it runs
            return
        try:
            loop = asyncio.get_running_loop()
        except RuntimeError:  # no event loop (a script or a test): compute now
            asyncio.run(self._on_run())
        else:  # a notebook's loop
            loop.create_task(self._on_run())

    def _on_mode(self, event=None):
        fleet = self.mode.value == self.MODES[1]
        self.label_section.visible, self.fleet_section.visible = not fleet, fleet

    # ---- EPA fleet mode
    def _init_fleet(self):
        f = self.app.fleet
        self.fleet_upload = pn.widgets.FileInput(accept=".csv,.xlsx", multiple=False, css_classes=["fleet-upload"])
        self.fleet_upload.param.watch(self._on_fleet_upload, "value")
        self.fleet_progress = pn.indicators.Progress(value=0, max=1, visible=False, sizing_mode="stretch_width",
                                                     css_classes=["fleet-progress"])
        self.fleet_status = pn.pane.Markdown("*No fleet loaded yet.*", css_classes=["fleet-status"])
        # not from_param: options and value must reach the browser in one update when a new table
        # narrows the variants (else the old active index can fall outside the new buttons)
        self.fleet_physics = pn.widgets.RadioButtonGroup(options=list(f.param.physics.objects), value=f.physics,
                                                         color="primary", variant="outline",
                                                         css_classes=["fleet-physics"])
        self.fleet_physics.param.watch(lambda e: e.new is not None and setattr(f, "physics", e.new), "value")
        self.fleet_procedure = pn.widgets.RadioButtonGroup(options={v: k for k, v in FLEET_PROCEDURES.items()},
                                                           value=f.procedure, color="primary",
                                                           variant="outline", css_classes=["fleet-procedure"])
        self.fleet_procedure.param.watch(lambda e: setattr(f, "procedure", e.new), "value")
        # not from_param: a ListSelector with no choices yet gives Panel the options [[]], drawn as a
        # button reading "[]"; the buttons follow the choices of the rows loaded instead
        self.fleet_filters = {
            name: pn.widgets.CheckButtonGroup(options=list(f.param[name].objects), value=list(getattr(f, name)),
                                              color="primary", variant="outline",
                                              css_classes=[f"fleet-filter-{name}"])
            for name in ("powertrains", "trans_groups", "gears", "drives")}
        for name, w in self.fleet_filters.items():
            w.param.watch(lambda e, name=name: setattr(f, name, list(e.new)), "value")
            f.param.watch(lambda e, w=w, name=name: w.param.update(options=list(f.param[name].objects),
                                                                  value=list(e.new)), name)
        self.fleet_plot = plots.FleetPlot()
        self.fleet_pane = pn.pane.Bokeh(self.fleet_plot.figure, sizing_mode="stretch_width")
        self.fleet_shares = pn.pane.Markdown("", css_classes=["fleet-shares"])
        self.fleet_summary = pn.widgets.Tabulator(pd.DataFrame(), disabled=True, show_index=False,
                                                  sizing_mode="stretch_width", visible=False,
                                                  css_classes=["fleet-summary"])
        self.fleet_notes = pn.pane.Markdown("", css_classes=["fleet-notes"], margin=(0, 10))
        self.fleet_download = Download(callback=self._fleet_csv, filename="validation.csv",
                                                      label="Download validation.csv", css_classes=["fleet-download"],
                                                      stylesheets=[DOWNLOAD_CSS], visible=False)
        f.param.watch(self._draw_fleet, ["rows", "physics", "procedure", "powertrains", "trans_groups", "gears",
                                         "drives"])
        self._draw_fleet()

    async def _fleet_csv(self):
        return await self.file(self.app.fleet.csv_bytes)

    def _draw_fleet(self, *_):
        f = self.app.fleet
        physics = list(f.param.physics.objects)
        if list(self.fleet_physics.options) != physics or self.fleet_physics.value != f.physics:
            # new options keep the browser's old active index; re-send the value as a change
            self.fleet_physics.param.update(options=physics, value=None)
            self.fleet_physics.value = f.physics
        pts = f.points()
        if hasattr(self, "fleet_controls"):
            self.fleet_controls.visible = f.rows is not None
        with pn.io.unlocked():  # raw Bokeh sources are updated in place
            n = self.fleet_plot.update(pts)
        if pts is None:
            self.fleet_shares.object = ""
            self.fleet_summary.visible = False
            self.fleet_notes.object = ""
            return
        summary = f.summary()
        self.fleet_summary.value = summary
        self.fleet_summary.visible = summary is not None and not summary.empty
        shown = [p for p in FLEET_POWERTRAIN_NOTES if p in f.powertrains]
        self.fleet_notes.object = ("*Per powertrain and test, " + f.physics + " physics, the filters above: "
                                   + "; ".join(f"{p} = {FLEET_POWERTRAIN_NOTES[p]}" for p in shown) + ".*"
                                   if shown else "")
        total = len(f.rows[(f.rows["physics"] == f.physics) & (f.rows["procedure"] == f.procedure)]
                    .drop_duplicates("name"))
        sh = f.shares()
        within = (f"within ±5 %: **{100 * sh['within_5']:.0f} %**, within ±10 %: **{100 * sh['within_10']:.0f} %** "
                  f"of {sh['n']}" if sh["n"] else "no point with a finite error")
        self.fleet_shares.object = (f"**{n}** of {total} tested configurations shown · {f.physics} physics · "
                                    f"{FLEET_PROCEDURES[f.procedure]} · {within}. "
                                    "Error = fuel consumption, 100 (measured mpg / model mpg - 1).")

    async def _on_fleet_upload(self, event):
        data, filename = self.fleet_upload.value, self.fleet_upload.filename or "upload"
        if not data:
            return
        f = self.app.fleet
        self.fleet_upload.disabled = True
        self.fleet_progress.param.update(value=0, max=1, visible=True)
        try:
            if filename.lower().endswith((".xlsx", ".xlsm")):
                self.fleet_status.object = busy_text("Reading the fleet workbook...")
                found = await steps_in_worker(
                    f.fleet_rows(data, filename), self.fleet_progress, self.fleet_status,
                    lambda done, total: f"Simulating FTP-75, HWFET, US06 (base and extended physics): "
                                        f"{done} / {total} vehicles")
                f.finish(found, filename)  # on the loop: the plot and the filters follow
            else:
                f.load_bytes(data, filename)
        except Exception as exc:
            self.fail(exc)
            self.fleet_status.object = f"*Could not load {filename}.*"
        else:
            self.app.clear_error()
            n = f.rows["name"].nunique()
            notes = "".join(f"  \nCould not validate {r}" for r in f.rejected)
            self.fleet_status.object = f"Loaded **{filename}**: {n} vehicles, {len(f.rows)} rows.{notes}"
            self.fleet_download.visible = True
            self._draw_fleet()
        finally:
            self.fleet_upload.disabled = False
            self.fleet_progress.visible = False

    def _fleet_view(self):
        intro = pn.pane.Markdown(
            "EPA certification test cars, model versus measured fuel economy, one point per tested "
            "configuration (FASTSim Validation Report, Figure 36). Upload the `validation.csv` of "
            "`fastsim-panel validate-fleet`, or a fleet workbook of `fastsim-panel import-epa` to compute it "
            "here (base and extended physics; a few seconds per 10 vehicles). Hover a point for the car.")
        label = {"powertrains": "Powertrain", "trans_groups": "Transmission", "gears": "Gears", "drives": "Drive"}
        filters = pn.Column(*[pn.Row(pn.pane.Markdown(f"**{label[k]}**", width=110, margin=(12, 5)), w)
                              for k, w in self.fleet_filters.items()],
                            pn.pane.Markdown("*Drive: F front, R rear, A all-wheel, 4 four-wheel, P part-time "
                                             "four-wheel (EPA drive codes).*",
                                             margin=(0, 10)))
        choose = pn.Row(pn.pane.Markdown("**Physics**", margin=(12, 5)), self.fleet_physics,
                        pn.pane.Markdown("**Test**", margin=(12, 5)), self.fleet_procedure)
        # the choices only once a fleet is loaded (no empty button groups before)
        self.fleet_controls = pn.Column(choose, filters, sizing_mode="stretch_width",
                                        visible=self.app.fleet.rows is not None)
        return pn.Column(intro, pn.Row(self.fleet_upload, self.fleet_download), self.fleet_progress,
                         self.fleet_status, self.fleet_controls, self.fleet_shares, self.legend_fleet(), self.fleet_pane,
                         self.fleet_notes, self.fleet_summary,
                         sizing_mode="stretch_width", css_classes=["validation-fleet"], visible=False)

    def legend_fleet(self):
        return pn.pane.HTML(self.legend.object, margin=(0, 10))

    def _draw(self, *_):
        frame = self.app.validation.shown()
        lines = []
        with pn.io.unlocked():  # raw Bokeh sources are updated in place
            for fig in self.figures.values():
                fig.update(frame)
        if frame is None:
            return
        quantities = [("fe", "fuel economy, as `fastsim-panel validate` (mpgge; kWh/mi for BEVs)"),
                      *((m, axis) for m, (_, _, axis) in VALIDATION_METRICS.items())]
        for metric, axis in quantities:
            sh = self.app.validation.shares(metric)
            if sh["n"]:
                lines.append(f"| {axis} | {sh['n']} | {100 * sh['within_5']:.0f} % | {100 * sh['within_10']:.0f} % |")
            else:
                lines.append(f"| {axis} | 0 | – | – |")
        notes = []
        for metric, (_, _, axis) in VALIDATION_METRICS.items():
            missing = self.app.validation.shares(metric)["no_model"]
            if missing:
                notes.append(f"No model value for {axis} (not reached or not applicable): {', '.join(missing)}.")
        for name, why in self.app.validation.failures.items():
            notes.append(f"Could not simulate **{name}**: {why}")
        self.shares.object = ("| quantity | vehicles compared | within ±5 % | within ±10 % |\n"
                              "|---|---|---|---|\n" + "\n".join(lines) + "\n\n" + "  \n".join(notes))

    async def _on_run(self, event=None):
        self.run_btn.disabled = True
        self.progress.param.update(value=0, max=1, visible=True)
        self.status.object = busy_text("")
        try:
            await steps_in_worker(self.app.validation.steps(), self.progress, self.status,
                                  lambda done, total: f"Simulating label cycles and 0-60 mph: {done} / {total} vehicles")
        except Exception as exc:
            self.fail(exc)
            self.status.object = ""
        else:
            self.app.clear_error()
            self.status.object = f"{len(self.app.validation.frame)} vehicles: model (EPA-adjusted) vs published label."
            self._draw()
        finally:
            self.run_btn.disabled = False
            self.progress.visible = False

    def _label_view(self):
        intro = pn.pane.Markdown(
            "Model versus the published values in the workbook (`val_*` columns) for every vehicle, "
            "as `fastsim-panel validate` compares them: combined EPA-adjusted fuel economy (coefficients "
            "by model year; a PHEV's gasoline-only, charge-sustaining value), a BEV's electricity "
            "consumption from the wall and 0-60 mph time. Shaded: ±5 % and ±10 % of the published value.")
        return pn.Column(intro, pn.Row(self.run_btn, self.status), self.progress,
                         pn.Row(pn.pane.Markdown("**Show**", margin=(12, 5)), self.filter), self.shares,
                         self.legend, self.plots, sizing_mode="stretch_width")

    def view(self):
        return pn.Column(self.mode, self.label_section, self.fleet_section,
                         sizing_mode="stretch_width", css_classes=["page-validation"])


# --------------------------------------------------------------------------- Diagnose

from fastsim_panel.dashboard.state import diagnose as diag_state  # noqa: E402


class DiagnosePage(Page):
    title = "Diagnose"

    #: first entry of the examples menu (no example chosen)
    NO_EXAMPLE = "(choose a bundled example recording)"

    def __init__(self, app: DashboardState):
        super().__init__(app)
        d = app.diagnose
        self.upload = pn.widgets.FileInput(accept=".csv,.xlsx,.txt", multiple=True, css_classes=["rec-upload"])
        self.upload.param.watch(self._on_upload, "value")
        self.example = pn.widgets.Select(label="Example recording", options=[self.NO_EXAMPLE, *example_titles()],
                                         value=self.NO_EXAMPLE, width=460, css_classes=["diag-example"])
        self.example.param.watch(self._on_example, "value")
        self.vehicle = pn.widgets.Select.from_param(d.param.vehicle, label="Vehicle", width=320,
                                                    css_classes=["diag-vehicle"])
        self.run_btn = pn.widgets.Button(label="Diagnose", color="primary", css_classes=["diagnose-btn"])
        self.run_btn.on_click(self._on_run)
        self.fit_vehicle = pn.widgets.Checkbox.from_param(
            d.param.fit_vehicle, name="Fit the vehicle once across the recordings (similar conditions only)",
            css_classes=["diag-fit-vehicle"])
        self.hide = pn.widgets.MultiChoice.from_param(
            d.param.hide, name="Hide channels before diagnosing (conceal an effect, as --hide)", width=560,
            css_classes=["diag-hide"])
        self.status = pn.pane.Markdown("*Upload one or more recordings (Argonne D3, BMW i3 trip, or generic CSV) "
                                       "or choose a bundled example.*", css_classes=["diag-status"])
        self.progress = pn.indicators.Progress(value=0, max=1, visible=False, sizing_mode="stretch_width",
                                               css_classes=["diag-progress"])
        self.shown_select = pn.widgets.Select.from_param(d.param.shown, label="Recording shown", width=460,
                                                  css_classes=["diag-shown"])
        self.plot = plots.DiagnosePlot()  # built once, updated in place
        self.pane = pn.pane.Bokeh(self.plot.figure, sizing_mode="stretch_width")
        self.evidence = plots.EvidencePlots()
        self.evidence_panes = [pn.pane.Bokeh(f, sizing_mode="stretch_width", visible=False)
                               for f in self.evidence.figures]
        self.verdict = pn.Column(sizing_mode="stretch_width")
        self.findings = pn.Column(sizing_mode="stretch_width")
        self.legend = pn.pane.Markdown(diag_state.legend_markdown(), css_classes=["diag-legend"],
                                       sizing_mode="stretch_width", visible=False)
        self.summary = pn.pane.Markdown("", css_classes=["diag-summary"], sizing_mode="stretch_width")
        self.channels = pn.Column(sizing_mode="stretch_width")
        self.downloads = [
            Download(callback=self._json_file, filename="diagnosis.json", label="Download JSON",
                     color="primary", css_classes=["diag-dl-json"], stylesheets=[DOWNLOAD_CSS], disabled=True),
            Download(callback=self._html_file, filename="diagnosis.html", label="Download HTML report",
                     color="primary", css_classes=["diag-dl-html"], stylesheets=[DOWNLOAD_CSS], disabled=True),
            Download(callback=self._plots_file, filename="diagnosis_evidence.html",
                     label="Download evidence plots (HTML)", color="primary", css_classes=["diag-dl-plots"],
                     stylesheets=[DOWNLOAD_CSS], disabled=True)]
        self._resetting = False  # the example menu is being reset (not a user's choice)
        d.param.watch(self._draw, "shown")

    def _on_upload(self, event):
        if not self.upload.value:
            return
        values, names = self.upload.value, self.upload.filename
        if not isinstance(values, list):
            values, names = [values], [names]
        files = [(v, n or f"recording_{i + 1}.csv") for i, (v, n) in enumerate(zip(values, names, strict=False))]
        if self.app.attempt(lambda: self.app.diagnose.load_files(files) or True):
            self._resetting = True  # an uploaded file replaces the example
            try:
                self.example.value = self.NO_EXAMPLE
            finally:
                self._resetting = False
            self._loaded_text()

    def _on_example(self, event):
        if event.new == self.NO_EXAMPLE or self._resetting:
            return
        if self.app.attempt(lambda: self.app.diagnose.load_example(event.new) or True):
            if self.upload.value:  # the example replaces the uploaded files: the browser's box too
                self.upload.param.update(value=None, filename=None)
                self.upload.clear()
            self._loaded_text()

    def _loaded_text(self):
        d = self.app.diagnose
        items = ", ".join(f"**{x.name}** ({len(getattr(x.recording, 'time_s', []))} s"
                          + (f", {x.recording.source_format}" if getattr(x.recording, "source_format", "")
                             not in ("", "generic") else "") + ")" for x in d.loaded)
        suggested = {x.suggested_vehicle for x in d.loaded if x.suggested_vehicle}
        note = ""
        if len(suggested) > 1:
            note = (" The recordings name different vehicles (" + ", ".join(sorted(suggested)) +
                    "): every recording of a run is compared with the one vehicle chosen.")
        self.status.object = f"Loaded {items}. Vehicle: **{d.vehicle}** (change it if needed), then press Diagnose.{note}"
        self._clear_results()

    def _clear_results(self):
        """Take down the results of the previous run (they belong to other recordings)."""
        self.findings[:] = []
        self.verdict[:] = []
        self.channels[:] = []
        self.summary.object = ""
        self.legend.visible = False
        for dl in self.downloads:
            dl.disabled = True

    async def _on_run(self, event=None):
        d = self.app.diagnose
        self.run_btn.disabled = True
        self.progress.param.update(value=0, max=max(len(d.loaded), 1), visible=True)
        self.status.object = "Diagnosing (simulating candidate effects)..."
        results = []
        try:
            steps = d.steps()
            while True:
                step = await asyncio.to_thread(next, steps, None)  # the server stays responsive
                if step is None:
                    break
                done, total, res = step
                if res is not None:
                    results.append(res)
                self.progress.max = max(total, 1)
                self.progress.value = done
                following = d.loaded[done].name if done < total else ""
                self.status.object = (f"Diagnosed {done} / {total} recordings"
                                      + (f"; now **{following}**..." if following else "."))
        except Exception as exc:
            self.fail(exc)
            self.status.object = ""
        else:
            d.finish(results, d.last_joint)
            self.app.clear_error()  # an earlier error is no longer current
            self._show()
        finally:
            self.run_btn.disabled = False
            self.progress.visible = False

    def _show(self):
        d = self.app.diagnose
        table = results_frame(d.results)
        n_ok = sum(r.report is not None for r in d.results)
        lines = [f"{len(d.results)} recording(s) diagnosed against **{d.vehicle}**"
                 + (" (vehicle fitted jointly over every recording)" if d.joint else "")
                 + (f", channels hidden: {', '.join(d.hide)}" if d.hide else "") + "."]
        for r in d.results:
            if r.report is None:
                lines.append(f"- **{r.name}**: could not be diagnosed: {r.error}")
        self.status.object = "\n\n".join(lines) if n_ok else "\n".join(lines)
        unexplained = [r.name for r in d.results if r.report is not None and r.report.unexplained]
        self.verdict[:] = [_note("**Unexplained mismatch** in " + ", ".join(unexplained) +
                                 ": a significant mismatch remains that no effect of the library explains.",
                                 "danger")] if unexplained else []
        shown = table[[c for c in diag_state.SHOWN_COLUMNS if c in table.columns]]
        if len({*shown["recording"]}) <= 1:
            shown = shown.drop(columns=["recording"])
        # the long texts as a list under the table: in a column they would be clipped
        shown = shown.drop(columns=["explanation", "signature"])
        self.findings[:] = [pn.pane.Markdown("### Findings"),
                            self._findings_table(shown) if not table.empty else pn.pane.Markdown("*No result.*"),
                            pn.pane.Markdown(diag_state.explanations_markdown(table), sizing_mode="stretch_width",
                                             css_classes=["diag-explanations"])]
        self.legend.visible = not table.empty
        self.downloads[0].disabled = n_ok == 0
        self._draw()

    @staticmethod
    def _findings_table(df: pd.DataFrame) -> pn.widgets.Tabulator:
        """The findings with units in the titles; long texts wrap instead of being clipped."""
        from bokeh.models.widgets.tables import NumberFormatter

        formatters = {c: NumberFormatter(format="0,0.00", nan_format="–") for c in df.columns
                      if pd.api.types.is_float_dtype(df[c])}
        widths = {}
        for c, w in (("value", 150), ("interval", 190)):
            if c in df.columns:
                formatters[c], widths[c] = {"type": "textarea"}, w
        return pn.widgets.Tabulator(df, disabled=True, show_index=False, formatters=formatters, widths=widths,
                                    titles={c: diag_state.SHOWN_COLUMNS.get(c, c) for c in df.columns},
                                    layout="fit_data_table", sizing_mode="stretch_width",
                                    css_classes=["findings-table"])

    def _draw(self, *_):
        d = self.app.diagnose
        res = d.result()
        report = res.report if res is not None else None
        series = diagnose_series(report) if report is not None else None
        items = evidence_for(d) if report is not None else []
        with pn.io.unlocked():  # raw Bokeh models are updated in place
            if series is not None:
                self.plot.update(**series, title=f"Measured vs simulated: {res.name}, {report.vehicle}")
            self.evidence.update(items, res.name if res is not None else "")
        for pane, fig in zip(self.evidence_panes, self.evidence.figures, strict=True):
            pane.visible = fig.visible
        self.summary.object = diag_state.summary_markdown(res)
        ch = diag_state.channels_frame(res)
        self.channels[:] = [] if ch.empty else [
            pn.pane.Markdown("**Channels of the recording** (hide one above and diagnose again to conceal it)"),
            pn.widgets.Tabulator(ch, disabled=True, show_index=False, layout="fit_data_table",
                                 css_classes=["diag-channels"])]
        has_traces = report is not None and getattr(report, "time_s", None) is not None
        self.downloads[1].disabled = not has_traces
        self.downloads[2].disabled = not has_traces
        name = res.name.rsplit(".", 1)[0] if res is not None else "diagnosis"
        self.downloads[1].filename = f"diagnosis_{name}.html"
        self.downloads[2].filename = f"diagnosis_{name}_evidence.html"

    # ------------------------------------------------------------------ downloads
    def _json_file(self):
        d = self.app.diagnose
        return self.app.attempt(lambda: bytes_io(diag_state.report_json_bytes(d.results, d.joint)))

    def _html_file(self):
        return self.app.attempt(lambda: bytes_io(diag_state.report_html_bytes(self.app.diagnose.result())))

    def _plots_file(self):
        return self.app.attempt(lambda: bytes_io(self._plots_html()))

    def _plots_html(self) -> bytes:
        """The Bokeh plots of the recording shown (trace and evidence), as a self-contained HTML page."""
        from bokeh.embed import file_html
        from bokeh.layouts import column
        from bokeh.resources import INLINE

        d = self.app.diagnose
        res = d.result()
        series = diagnose_series(res.report) if res is not None and res.report is not None else None
        if series is None:
            from fastsim_panel.errors import Problem

            raise InputError(Problem("nothing to download: run a diagnosis first"))
        trace, evidence = plots.DiagnosePlot(), plots.EvidencePlots()  # new models, outside the session document
        trace.update(**series, title=f"Measured vs simulated: {res.name}, {res.report.vehicle}")
        evidence.update(evidence_for(d), res.name)
        figs = [trace.figure] + [f for f in evidence.figures if f.visible]
        return file_html(column(*figs, sizing_mode="stretch_width"), INLINE,
                         title=f"Diagnosis evidence {res.name}").encode("utf-8")

    def view(self):
        return pn.Column(
            pn.Row(pn.Column(pn.pane.Markdown("**Recordings** (one or more files)", margin=(0, 5)), self.upload),
                   self.example, self.vehicle, pn.Column(pn.Spacer(height=18), self.run_btn)),
            pn.Row(self.fit_vehicle, self.hide), self.progress, self.status, self.verdict,
            pn.pane.Markdown("### Recording shown"), self.shown_select, self.summary,
            self.findings, self.legend, pn.Row(*self.downloads), self.channels, self.pane,
            pn.pane.Markdown("### Evidence of each finding\n\nResidual (measured - simulated power) against "
                             "the quantity the effect scales with, before (red) and after (green) the findings "
                             "are modelled: the effect is there when the red points follow the regressor and "
                             "the green ones lie on zero."),
            *self.evidence_panes, sizing_mode="stretch_width", css_classes=["page-diagnose"])


def diagnose_series(report) -> dict | None:
    """Arrays for :meth:`plots.DiagnosePlot.update` from a :class:`DiagnosisReport`, if it carries them."""
    t = getattr(report, "time_s", None)
    measured, baseline = getattr(report, "measured_kw", None), getattr(report, "baseline_kw", None)
    if t is None or measured is None or baseline is None:
        return None
    windows = [(float(w.t_start_s), float(w.t_end_s)) for w in getattr(report, "mismatch", []) or []]
    channel = getattr(report, "channel", "")
    axis = "fuel power [kW]" if channel == "fuel_power_kw" else "battery power [kW]"
    final = getattr(report, "final_kw", None)
    return {"time_s": np.asarray(t, float), "measured_kw": measured, "simulated_kw": baseline,
            "improved_kw": final if getattr(report, "findings", None) else None,
            "windows": windows, "channel": axis}


def diagnose_summary(report) -> str:
    """Markdown summary of a diagnosis (:func:`fastsim_panel.dashboard.state.diagnose.summary_markdown`)."""
    return diag_state.summary_markdown(diag_state.DiagnoseResult("", None, "", report))


# --------------------------------------------------------------------------- Export


class ExportPage(Page):
    title = "Export"

    def __init__(self, app: DashboardState):
        super().__init__(app)
        self.download = Download(callback=self._xlsx, filename="fastsim_panel_results.xlsx",
                                                label="Download results workbook (.xlsx)",
                                                css_classes=["export-download"], width=320, stylesheets=[DOWNLOAD_CSS])
        self.csv = Download(callback=self._csv, filename="fastsim_panel_summary.csv",
                                           label="Download summary (.csv)", css_classes=["csv-download"], width=240,
                                           stylesheets=[DOWNLOAD_CSS])
        self.info = pn.pane.Markdown("")
        self.preview = pn.Column(sizing_mode="stretch_width")
        app.runs.param.watch(self._update, "results")
        self._update()

    def _update(self, *_):
        runs = self.app.runs
        n = len(runs.results)
        # nothing to export before a run: the buttons say so instead of failing when clicked
        self.download.disabled = self.csv.disabled = not n
        if not n:
            self.info.object = "*Nothing to export yet: run a simulation on the Run page first.*"
            self.preview[:] = []
            return
        self.info.object = (
            f"The last run holds **{n} result(s)**. The results workbook (`excel_export.write_results`) has:\n\n"
            "- **Summary**: one row per vehicle x cycle, with a units row;\n"
            "- **Label**: EPA-adjusted label values and 0-60 mph next to the published values (when computed);\n"
            "- one **trace sheet per run** (per-second channels) with native Excel line charts;\n"
            "- the **vehicle inputs** used, in the workbook's format, and an **About** sheet (version, date, "
            "conditions).")
        self.preview[:] = [pn.pane.Markdown("### Summary of the last run"),
                           _fmt_table(runs.summary_frame(), css_classes=["export-preview"])]

    async def _xlsx(self):
        return await self.file(self.app.runs.export_bytes)

    async def _csv(self):
        return await self.file(lambda: summary_csv_bytes(self.app.runs))

    def view(self):
        return pn.Column(self.info, pn.Row(self.download, self.csv), self.preview,
                         sizing_mode="stretch_width", css_classes=["page-export"])


PAGES = [VehiclesPage, RunPage, TracesPage, ThermalPage, ValidationPage, DiagnosePage, ExportPage]

__all__ = ["PAGES", "InputError"] + [p.__name__ for p in PAGES]
