"""Bokeh figures of the dashboard: traces, thermal, validation scatter, diagnosis.

Pure functions from results to Bokeh layouts (no Panel).  Every data source
carries a ``name`` so tests (and the browser tests through
``Bokeh.documents[0].get_model_by_name``) can find the data that is drawn:

- ``trace_<i>``: per-second channels of run *i* (Traces page),
- ``thermal_cold`` / ``thermal_hot`` (Thermal page),
- ``validation_<metric>`` (Validation page, one row per vehicle),
- ``fleet_points`` (Validation page, EPA fleet: one row per tested configuration),
- ``diagnose_trace`` and ``diagnose_windows`` (Diagnose page), ``diagnose_evidence_<i>`` and
  ``diagnose_evidence_<i>_bin``: residual against the regressor of finding *i* (per second, binned).

Speeds are shown in mph and energies in kWh, as FASTSim users read them; the
conversion happens here, at the edge, with :mod:`fastsim_panel.units`.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pandas as pd
from bokeh.core.properties import value
from bokeh.layouts import column, gridplot, row
from bokeh.models import (
    BoxAnnotation,
    ColumnDataSource,
    HoverTool,
    Label,
    Legend,
    LegendItem,
    Range1d,
)
from bokeh.palettes import Category10_10
from bokeh.plotting import figure

from fastsim_panel.dashboard.state import traces as traces_state
from fastsim_panel.units import MPS_PER_MPH

PALETTE = Category10_10
TOOLS = "pan,wheel_zoom,box_zoom,reset,save"
#: line style of each power channel on the power plot (the colour is the run's)
POWER_DASH = {"tractive_kw": "solid", "fc_out_kw": "dashed", "mc_out_kw": "dotdash", "ess_kw": "dotted",
              "brake_kw": "dashdot"}
#: per-second channels drawn on the power plot: (SimResult attribute, legend text, dash)
POWER_CHANNELS = [(attr, text, POWER_DASH[attr]) for attr, text in traces_state.POWER_CHANNELS]
#: the cycle's target speed: drawn dark and dashed under every run's achieved speed
TARGET_COLOR, TARGET_DASH, TARGET_WIDTH = "#212121", "dashed", 1.6


def _legend(text: str, first: bool) -> dict:
    """``legend_label`` keyword for the first run only (one legend entry per channel)."""
    return {"legend_label": text} if first else {}


def _fig(title: str, y_label: str, x_range=None, height: int = 230, x_label: str = "time [s]"):
    kw = {"x_range": x_range} if x_range is not None else {}
    fig = figure(title=title, height=height, sizing_mode="stretch_width", tools=TOOLS,
                 x_axis_label=x_label, y_axis_label=y_label, **kw)
    fig.toolbar.logo = None
    fig.title.text_font_size = "13px"
    return fig


def empty_figure(text: str, height: int = 220):
    """A blank figure showing ``text`` (used before anything has been run)."""
    fig = _fig("", "", height=height, x_label="")
    fig.x_range, fig.y_range = Range1d(0, 1), Range1d(0, 1)
    fig.axis.visible = False
    fig.grid.visible = False
    fig.add_layout(Label(x=0.5, y=0.5, text=text, text_align="center", text_baseline="middle",
                         text_color="#666666", text_font_size="14px"))
    fig.toolbar_location = None
    return fig


trace_data = traces_state.trace_data
MAX_TRACE_RUNS = traces_state.MAX_TRACE_RUNS


def _empty_trace_data() -> dict[str, list]:
    keys = ["time_s", "cyc_speed_mph", "speed_mph", "soc", "fuel_kw", "fuel_cum_kwh", "ess_cum_kwh", "run"]
    return {k: [] for k in keys + [a for a, _, _ in POWER_CHANNELS]}


class TracePlots:
    """Linked time plots of up to :data:`MAX_TRACE_RUNS` runs overlaid, updated in place.

    Built once with one data source per overlay slot (``trace_<i>``); :meth:`update`
    replaces the sources' data and shows / hides the slots.  Updating in place (rather
    than rebuilding figures) keeps one model per name in the browser document and keeps
    the user's zoom.  Under a Panel server call :meth:`update` inside
    ``pn.io.unlocked()`` (it mutates raw Bokeh models).

    Plots: speed (target dark dashed, achieved in the run's colour) [mph]; powers
    (line style = component: tractive, engine out, motor out, battery, brake) [kW];
    battery SOC [-]; fuel power [kW] with cumulative fuel and battery energy [kWh].
    """

    def __init__(self, n_slots: int = MAX_TRACE_RUNS):
        self.speed = _fig("Speed: target of the cycle (dark, dashed) and achieved (colour of the run)",
                          "speed [mph]")
        self.power = _fig("Powers (line style = component, colour = run)", "power [kW]", x_range=self.speed.x_range)
        self.soc = _fig("Battery state of charge", "SOC [-]", x_range=self.speed.x_range, height=180)
        self.fuel = _fig("Fuel power (into the fuel converter)", "fuel power [kW]", x_range=self.speed.x_range,
                         height=200)
        self.energy = _fig("Cumulative energy from the tank and the battery", "energy [kWh]",
                           x_range=self.speed.x_range, height=200)
        self.sources, self.renderers, self.items, self.targets = [], [], [], []
        for i in range(n_slots):
            color = PALETTE[i % len(PALETTE)]
            src = ColumnDataSource(_empty_trace_data(), name=f"trace_{i}")
            first = i == 0
            r_speed = self.speed.line("time_s", "speed_mph", source=src, color=color, line_width=2.5, alpha=0.6)
            # the target on top: dashed, so the achieved speed shows through where they agree
            r_target = self.speed.line("time_s", "cyc_speed_mph", source=src, color=TARGET_COLOR,
                                       line_dash=TARGET_DASH, line_width=TARGET_WIDTH, name=f"trace_target_{i}")
            rs = [r_speed, r_target]
            self.targets.append(r_target)
            self.speed.add_tools(HoverTool(renderers=[r_speed], mode="vline", tooltips=[
                ("run", "@run"), ("t [s]", "@time_s{0}"), ("target [mph]", "@cyc_speed_mph{0.0}"),
                ("achieved [mph]", "@speed_mph{0.0}")]))
            p_rs = [self.power.line("time_s", attr, source=src, color=color, line_dash=dash, line_width=1.5,
                                    **_legend(text, first)) for attr, text, dash in POWER_CHANNELS]
            rs += p_rs
            self.power.add_tools(HoverTool(renderers=p_rs[:1], mode="vline", tooltips=[
                ("run", "@run"), ("t [s]", "@time_s{0}"), ("tractive [kW]", "@tractive_kw{0.0}"),
                ("engine [kW]", "@fc_out_kw{0.0}"), ("motor [kW]", "@mc_out_kw{0.0}"),
                ("battery [kW]", "@ess_kw{0.0}"), ("brake [kW]", "@brake_kw{0.0}")]))
            r_soc = self.soc.line("time_s", "soc", source=src, color=color, line_width=2)
            rs.append(r_soc)
            self.soc.add_tools(HoverTool(renderers=[r_soc], mode="vline", tooltips=[
                ("run", "@run"), ("t [s]", "@time_s{0}"), ("SOC", "@soc{0.000}")]))
            r_fuel = self.fuel.line("time_s", "fuel_kw", source=src, color=color, alpha=0.8)
            rs.append(r_fuel)
            self.fuel.add_tools(HoverTool(renderers=[r_fuel], mode="vline", tooltips=[
                ("run", "@run"), ("t [s]", "@time_s{0}"), ("fuel [kW]", "@fuel_kw{0.0}")]))
            r_cum = self.energy.line("time_s", "fuel_cum_kwh", source=src, color=color, line_width=2.5,
                                     line_dash="solid", **_legend("fuel", first))
            rs.append(r_cum)
            rs.append(self.energy.line("time_s", "ess_cum_kwh", source=src, color=color, line_width=2.5,
                                       line_dash="dotted", **_legend("battery (net discharge)", first)))
            self.energy.add_tools(HoverTool(renderers=[r_cum], mode="vline", tooltips=[
                ("run", "@run"), ("t [s]", "@time_s{0}"), ("fuel [kW]", "@fuel_kw{0.0}"),
                ("fuel energy [kWh]", "@fuel_cum_kwh{0.000}"), ("battery energy [kWh]", "@ess_cum_kwh{0.000}")]))
            for r in rs:
                r.visible = False
            self.sources.append(src)
            self.renderers.append(rs)
            self.items.append(LegendItem(label=value(f"run {i + 1}"), renderers=[r_speed], visible=False))
        self.target_item = LegendItem(label=value("target (cycle), dashed"), renderers=list(self.targets),
                                      visible=False)
        self.speed.add_layout(Legend(items=[self.target_item, *self.items], location="top_left",
                                     click_policy="hide", label_text_font_size="11px"), "right")
        for fig in (self.power, self.energy):
            fig.legend.location = "top_left"
            fig.legend.click_policy = "hide"
            fig.legend.label_text_font_size = "11px"
        self.layout = column(self.speed, self.power, self.soc, self.fuel, self.energy, sizing_mode="stretch_width")

    def update(self, results: Sequence, labels: Sequence[str] | None = None) -> int:
        """Show ``results`` (the first :data:`MAX_TRACE_RUNS`); return how many are drawn."""
        labels = list(labels or traces_state.result_labels(results))
        n = min(len(results), len(self.sources))
        for i, src in enumerate(self.sources):
            if i < n:
                data = trace_data(results[i])
                data["run"] = [labels[i]] * len(data["time_s"])
                src.data = data
                self.items[i].label = value(labels[i])
            else:
                src.data = _empty_trace_data()
            self.items[i].visible = i < n
            for r in self.renderers[i]:
                r.visible = i < n
        self.target_item.visible = n > 0
        # the entry is drawn muted unless all its renderers are visible: those of the runs shown
        self.target_item.renderers = self.targets[:max(n, 1)]
        # the SOC plot only when a shown run has a battery
        self.soc.visible = any(r.summary.get("soc_init") is not None for r in results[:n])
        return n


def trace_figures(results: Sequence, labels: Sequence[str] | None = None):
    """Linked time plots of ``results`` overlaid (a new :class:`TracePlots` layout)."""
    plots = TracePlots()
    plots.update(results, labels)
    return plots.layout


# --------------------------------------------------------------------------- thermal


def _nice(name: str) -> str:
    return name.replace("_temp_c", "").replace("_", " ")


#: temperature channels drawn per start (``thermal_channels`` names) and overlays of both starts
THERMAL_TEMPS = ("engine_temp_c", "oil_temp_c", "cabin_temp_c", "battery_temp_c", "motor_temp_c")
THERMAL_OVERLAYS = (("catalyst_temp_c", "Catalyst temperature", "temperature [°C]", "0.0"),
                    ("fc_eff_factor", "Engine efficiency factor (thermal)", "factor [-]", "0.000"),
                    ("hvac_kw", "HVAC power", "power [kW]", "0.00"))


class ThermalPlots:
    """Cold versus hot start, built once and updated in place (like :class:`TracePlots`).

    Component temperatures of each start side by side (sources ``thermal_cold`` and
    ``thermal_hot``), then catalyst temperature, engine efficiency factor and HVAC power of
    both starts overlaid.  A temperature that stays constant in both runs (battery and motor
    of a conventional car) is hidden with its legend entry; an overlay whose channel the
    engine did not return is hidden.  Under a Panel server call :meth:`update` inside
    ``pn.io.unlocked()``.
    """

    def __init__(self):
        self.sources = {tag: ColumnDataSource(self._data(None, {}), name=f"thermal_{tag}") for tag in ("cold", "hot")}
        self.temp_figs, self.temp_lines, self.temp_items, self.temp_hover = {}, {}, {}, {}
        for tag in ("cold", "hot"):
            first = self.temp_figs.get("cold")
            fig = _fig(f"{tag.capitalize()} start: temperatures", "temperature [°C]",
                       x_range=first.x_range if first else None, height=300)
            if first:
                fig.y_range = first.y_range
            fig.y_range.only_visible = True
            lines = {name: fig.line("time_s", name, source=self.sources[tag], color=PALETTE[j % len(PALETTE)],
                                    line_width=2) for j, name in enumerate(THERMAL_TEMPS)}
            items = {name: LegendItem(label=_nice(name), renderers=[r]) for name, r in lines.items()}
            fig.add_layout(Legend(items=list(items.values()), location="bottom_right", click_policy="hide"))
            hover = HoverTool(mode="vline", renderers=[lines[THERMAL_TEMPS[0]]], tooltips=[("t [s]", "@time_s{0}")])
            fig.add_tools(hover)
            self.temp_figs[tag], self.temp_lines[tag], self.temp_items[tag], self.temp_hover[tag] = fig, lines, items, hover
        x_range = self.temp_figs["cold"].x_range
        self.overlays = {}
        for key, title, axis, fmt in THERMAL_OVERLAYS:
            fig = _fig(title, axis, x_range=x_range, height=220)
            rs = [fig.line("time_s", key, source=self.sources[tag], color=PALETTE[j], line_width=2,
                           legend_label=f"{tag} start") for j, tag in enumerate(("cold", "hot"))]
            fig.add_tools(HoverTool(mode="vline", renderers=rs[:1], tooltips=[("t [s]", "@time_s{0}"),
                                                                             (axis, f"@{key}{{{fmt}}}")]))
            fig.legend.location = "bottom_right"
            self.overlays[key] = fig
        self.layout = column(row(*self.temp_figs.values(), sizing_mode="stretch_width"),
                             row(*self.overlays.values(), sizing_mode="stretch_width"), sizing_mode="stretch_width")

    @staticmethod
    def _data(result, chans: dict) -> dict:
        t = np.asarray(result.time_s, float) if result is not None else np.zeros(0)
        data = {"time_s": t}
        for name in (*THERMAL_TEMPS, *(k for k, *_ in THERMAL_OVERLAYS)):
            data[name] = np.full(len(t), np.nan)
        data.update({k: v for k, v in chans.items() if len(v) == len(t)})
        return data

    def update(self, cold, hot, channels_of, components: Sequence[str] | None = None) -> None:
        """Show the cold and hot SimResults (``None``, ``None`` = empty); ``channels_of`` as in
        :func:`thermal_figures`.

        ``components``: the channels of the components the vehicle has (engine lumps,
        battery, motor, cabin; ``state.thermal_components``); a plot or line of another
        component is hidden.  ``None``: the temperatures that change in either run.
        """
        chans = {"cold": channels_of(cold) if cold is not None else {},
                 "hot": channels_of(hot) if hot is not None else {}}
        for tag, res in (("cold", cold), ("hot", hot)):
            self.sources[tag].data = self._data(res, chans[tag])

        def varies(name):
            return any(name in c and np.size(c[name]) and np.nanmax(c[name]) - np.nanmin(c[name]) > 1e-6
                       for c in chans.values())

        def present(name):
            return any(name in c for c in chans.values())

        if components is None:
            shown = [n for n in THERMAL_TEMPS if varies(n)]
        else:
            shown = [n for n in THERMAL_TEMPS if n in components and present(n)]
        for tag in ("cold", "hot"):
            for name in THERMAL_TEMPS:
                self.temp_lines[tag][name].visible = name in shown
                self.temp_items[tag][name].visible = name in shown
            self.temp_hover[tag].renderers = [self.temp_lines[tag][shown[0] if shown else THERMAL_TEMPS[0]]]
            self.temp_hover[tag].tooltips = [("t [s]", "@time_s{0}")] + [
                (_nice(n) + " [°C]", f"@{n}{{0.0}}") for n in shown]
        for key, fig in self.overlays.items():
            fig.visible = cold is None or (present(key) and (components is None or key in components))


def thermal_figures(cold, hot, channels_of) -> object:
    """A new :class:`ThermalPlots` layout showing ``cold`` and ``hot``.

    ``channels_of(result) -> dict name -> array`` extracts the thermal channels
    (see :func:`fastsim_panel.dashboard.state.thermal_channels`).
    """
    plots = ThermalPlots()
    plots.update(cold, hot, channels_of)
    return plots.layout


# --------------------------------------------------------------------------- validation

POWERTRAIN_COLORS = {"Conv": PALETTE[0], "HEV": PALETTE[1], "PHEV": PALETTE[2], "BEV": PALETTE[3]}


def _validation_data(frame: pd.DataFrame | None, metric: str) -> dict[str, list]:
    cols = ["vehicle", "powertrain", "label", "model", "error_pct", "color"]
    if frame is None or frame.empty:
        return {c: [] for c in cols}
    sub = frame[["vehicle", "powertrain", f"label_{metric}", f"model_{metric}"]].copy()
    sub.columns = ["vehicle", "powertrain", "label", "model"]
    sub = sub[np.isfinite(sub["label"].astype(float)) & np.isfinite(sub["model"].astype(float))]
    sub["error_pct"] = 100.0 * (sub["model"] / sub["label"] - 1.0)
    sub["color"] = [POWERTRAIN_COLORS.get(p, "#444444") for p in sub["powertrain"]]
    return {c: list(sub[c]) for c in cols}


class ValidationPlot:
    """Model versus published value, one point per vehicle, 1:1 line and ±5 % / ±10 % bands.

    The point source is named ``validation_<metric>`` (columns ``vehicle, powertrain,
    label, model, error_pct``); :meth:`update` replaces its data in place (call it inside
    ``pn.io.unlocked()`` under a server).
    """

    def __init__(self, metric: str, title: str, axis: str):
        self.metric = metric
        fig = _fig(title, f"model {axis}", height=380, x_label=f"published {axis}")
        self.bands = ColumnDataSource({"x": [0.0, 1.0], "lo10": [0.0, 0.9], "hi10": [0.0, 1.1],
                                       "lo5": [0.0, 0.95], "hi5": [0.0, 1.05]})
        fig.varea(x="x", y1="lo10", y2="hi10", source=self.bands, fill_color="#4caf50", fill_alpha=0.10,
                  legend_label="±10 %")
        fig.varea(x="x", y1="lo5", y2="hi5", source=self.bands, fill_color="#4caf50", fill_alpha=0.22,
                  legend_label="±5 %")
        fig.line("x", "x", source=self.bands, color="#333333", line_dash="dashed", legend_label="1:1")
        self.source = ColumnDataSource(_validation_data(None, metric), name=f"validation_{metric}")
        pts = fig.scatter("label", "model", source=self.source, size=9, color="color", line_color="white",
                          alpha=0.9)
        fig.add_tools(HoverTool(renderers=[pts], tooltips=[
            ("vehicle", "@vehicle"), ("powertrain", "@powertrain"), ("published", "@label{0.000}"),
            ("model", "@model{0.000}"), ("error", "@error_pct{+0.0} %")]))
        fig.x_range, fig.y_range = Range1d(0, 1), Range1d(0, 1)
        fig.legend.location = "top_left"
        self.figure = fig

    def update(self, frame: pd.DataFrame | None) -> int:
        """Show ``frame`` (columns ``vehicle, powertrain, model_<metric>, label_<metric>``); return the point count."""
        data = _validation_data(frame, self.metric)
        self.source.data = data
        values = [v for v in data["label"] + data["model"] if np.isfinite(v)]
        hi = float(max(values)) * 1.08 if values else 1.0
        self.bands.data = {"x": [0.0, hi], "lo10": [0.0, 0.9 * hi], "hi10": [0.0, 1.1 * hi],
                           "lo5": [0.0, 0.95 * hi], "hi5": [0.0, 1.05 * hi]}
        self.figure.x_range.end = hi
        self.figure.y_range.end = hi
        return len(data["vehicle"])


#: fleet scatter point source columns
FLEET_POINT_COLUMNS = ["name", "powertrain", "trans_group", "gears", "drive_code", "measured", "modelled",
                       "error_pct", "color"]


def _fleet_data(points: pd.DataFrame | None) -> dict[str, list]:
    if points is None or points.empty:
        return {c: [] for c in FLEET_POINT_COLUMNS}
    sub = points[np.isfinite(points["modelled_mpgge"].astype(float)) & np.isfinite(points["measured_mpgge"].astype(float))]
    return {"name": list(sub["name"]), "powertrain": [str(p) for p in sub["powertrain"]],
            "trans_group": [str(g) for g in sub["trans_group"]], "gears": [str(g) for g in sub["gears"]],
            "drive_code": [str(d) for d in sub["drive_code"]],
            "measured": [float(x) for x in sub["measured_mpgge"]], "modelled": [float(x) for x in sub["modelled_mpgge"]],
            "error_pct": [float(x) for x in sub["error_pct"]],
            "color": [POWERTRAIN_COLORS.get(str(p), "#444444") for p in sub["powertrain"]]}


class FleetPlot:
    """EPA test cars: modelled versus measured fuel economy, one point per tested configuration.

    The bands are those of ``epa.fleet_points``' fuel-consumption error
    ``100 (FE_measured / FE_model - 1)`` (FASTSim Validation Report, Figure 36): within
    ``tol`` means ``FE_model`` between ``FE_measured / (1 + tol)`` and ``FE_measured / (1 - tol)``,
    so a point inside the ±5 % band is one that the share counts.  The point source is named
    ``fleet_points`` (columns :data:`FLEET_POINT_COLUMNS`); :meth:`update` replaces its data in
    place (inside ``pn.io.unlocked()`` under a server).
    """

    def __init__(self):
        fig = _fig("EPA test cars: model vs measured", "modelled fuel economy [mpgge]", height=460,
                   x_label="measured fuel economy [mpgge]")
        self.bands = ColumnDataSource(self._bands(1.0))
        fig.varea(x="x", y1="lo10", y2="hi10", source=self.bands, fill_color="#4caf50", fill_alpha=0.10,
                  legend_label="±10 %")
        fig.varea(x="x", y1="lo5", y2="hi5", source=self.bands, fill_color="#4caf50", fill_alpha=0.22,
                  legend_label="±5 %")
        fig.line("x", "x", source=self.bands, color="#333333", line_dash="dashed", legend_label="1:1")
        self.source = ColumnDataSource(_fleet_data(None), name="fleet_points")
        pts = fig.scatter("measured", "modelled", source=self.source, size=8, color="color", line_color="white",
                          alpha=0.85)
        fig.add_tools(HoverTool(renderers=[pts], tooltips=[
            ("vehicle", "@name"), ("powertrain", "@powertrain"), ("transmission", "@trans_group (@gears gears)"),
            ("drive", "@drive_code"), ("measured", "@measured{0.0} mpgge"), ("model", "@modelled{0.0} mpgge"),
            ("fuel-consumption error", "@error_pct{+0.0} %")]))
        fig.x_range, fig.y_range = Range1d(0, 1), Range1d(0, 1)
        fig.legend.location = "top_left"
        self.figure = fig

    @staticmethod
    def _bands(hi: float) -> dict[str, list[float]]:
        return {"x": [0.0, hi], "lo10": [0.0, hi / 1.10], "hi10": [0.0, hi / 0.90],
                "lo5": [0.0, hi / 1.05], "hi5": [0.0, hi / 0.95]}

    def update(self, points: pd.DataFrame | None) -> int:
        """Show ``points`` (``epa.fleet_points`` columns); return the point count."""
        data = _fleet_data(points)
        self.source.data = data
        values = data["measured"] + data["modelled"]
        hi = float(max(values)) * 1.08 if values else 1.0
        self.bands.data = self._bands(hi)
        self.figure.x_range.end = hi
        self.figure.y_range.end = hi
        return len(data["name"])


def validation_figure(frame: pd.DataFrame | None, metric: str, title: str, axis: str):
    """A new :class:`ValidationPlot` figure showing ``frame``."""
    plot = ValidationPlot(metric, title, axis)
    plot.update(frame)
    return plot.figure


# --------------------------------------------------------------------------- diagnose


class DiagnosePlot:
    """Measured versus simulated energy channel with mismatch windows shaded, updated in place.

    Source ``diagnose_trace`` (``time_s, measured, simulated, improved``) and
    ``diagnose_windows`` (``start_s, end_s``, drawn as vertical strips).  Under a Panel server
    call :meth:`update` inside ``pn.io.unlocked()``.
    """

    def __init__(self):
        self.source = ColumnDataSource({"time_s": [], "measured": [], "simulated": [], "improved": []},
                                       name="diagnose_trace")
        self.windows = ColumnDataSource({"start_s": [], "end_s": []}, name="diagnose_windows")
        fig = _fig("Measured vs simulated (upload a recording and press Diagnose)", "power [kW]", height=320)
        fig.vstrip(x0="start_s", x1="end_s", source=self.windows, fill_color="#ff9800", fill_alpha=0.18,
                   line_alpha=0, legend_label="mismatch window")
        fig.line("time_s", "measured", source=self.source, color="#222222", line_width=1.5, legend_label="measured")
        r_sim = fig.line("time_s", "simulated", source=self.source, color=PALETTE[3], line_width=1.5,
                         legend_label="simulated (as given)")
        self.improved = fig.line("time_s", "improved", source=self.source, color=PALETTE[2], line_width=1.5,
                                 legend_label="simulated with diagnosed effects")
        fig.add_tools(HoverTool(renderers=[r_sim], mode="vline", tooltips=[
            ("t [s]", "@time_s{0}"), ("measured", "@measured{0.00}"), ("simulated", "@simulated{0.00}"),
            ("improved", "@improved{0.00}")]))
        fig.legend.location = "top_left"
        fig.legend.click_policy = "hide"
        self.figure = fig

    def update(self, time_s, measured_kw, simulated_kw, improved_kw=None, windows=(), channel: str = "power [kW]",
               title: str = "Measured vs simulated") -> None:
        """Show one diagnosis: arrays [s] / [kW] as :func:`diagnose_figure` takes them."""
        t = np.asarray(time_s, float)
        improved = np.full(len(t), np.nan) if improved_kw is None else np.asarray(improved_kw, float)
        self.source.data = {"time_s": t, "measured": np.asarray(measured_kw, float),
                            "simulated": np.asarray(simulated_kw, float), "improved": improved}
        self.windows.data = {"start_s": [float(a) for a, _ in windows], "end_s": [float(b) for _, b in windows]}
        self.improved.visible = improved_kw is not None
        self.figure.yaxis.axis_label = channel
        self.figure.title.text = title


class EvidencePlots:
    """Residual (measured - simulated) against each finding's regressor, before and after the findings.

    A fixed pool of ``n`` figures built once; :meth:`update` fills one per finding (data as
    :func:`fastsim_panel.dashboard.state.evidence_data` returns it) and hides the others.
    Sources ``diagnose_evidence_<i>`` (``x, before, after`` per second) and
    ``diagnose_evidence_<i>_bin`` (their means in equal-count bins of ``x``).  Under a Panel
    server call :meth:`update` inside ``pn.io.unlocked()``.
    """

    def __init__(self, n: int = 4):
        self.sources, self.binned, self.figures = [], [], []
        for i in range(n):
            src = ColumnDataSource({"x": [], "before": [], "after": []}, name=f"diagnose_evidence_{i}")
            binned = ColumnDataSource({"x": [], "before": [], "after": []}, name=f"diagnose_evidence_{i}_bin")
            fig = _fig("Evidence", "residual measured - simulated [kW]", height=300, x_label="regressor")
            fig.scatter("x", "before", source=src, color=PALETTE[3], alpha=0.25, size=3,
                        legend_label="before the findings")
            fig.scatter("x", "after", source=src, color=PALETTE[2], alpha=0.25, size=3,
                        legend_label="after the findings")
            fig.line("x", "before", source=binned, color=PALETTE[3], line_width=3, legend_label="before, binned mean")
            fig.line("x", "after", source=binned, color=PALETTE[2], line_width=3, legend_label="after, binned mean")
            fig.hspan(y=[0.0], line_color="#555555", line_dash="dashed", line_width=1)
            fig.legend.location = "top_left"
            fig.legend.click_policy = "hide"
            fig.visible = False
            self.sources.append(src)
            self.binned.append(binned)
            self.figures.append(fig)

    def update(self, items: Sequence[dict], recording: str = "") -> None:
        """Show the evidence of up to ``n`` findings; hide the figures left over."""
        for i, fig in enumerate(self.figures):
            if i >= len(items):
                self.sources[i].data = {"x": [], "before": [], "after": []}
                self.binned[i].data = {"x": [], "before": [], "after": []}
                fig.visible = False
                continue
            it = items[i]
            self.sources[i].data = {"x": np.asarray(it["x"], float), "before": np.asarray(it["before"], float),
                                    "after": np.asarray(it["after"], float)}
            self.binned[i].data = {"x": np.asarray(it["x_bin"], float), "before": np.asarray(it["before_bin"], float),
                                   "after": np.asarray(it["after_bin"], float)}
            kind = "possible: " if it.get("status") == "possible" else ""
            fig.title.text = f"{kind}{it['effect']}: residual against {it['label']}" + (f" ({recording})" if recording else "")
            fig.xaxis.axis_label = it["label"]
            fig.visible = True


def diagnose_figure(time_s, measured_kw, simulated_kw, improved_kw=None, windows=(), speed_mps=None,
                    channel: str = "power [kW]"):
    """Measured versus simulated energy channel with mismatch windows shaded.

    Parameters
    ----------
    time_s : array
        Time [s].
    measured_kw, simulated_kw : array
        Measured and simulated power of the compared channel [kW].
    improved_kw : array, optional
        Simulation with the diagnosed effects modelled [kW].
    windows : sequence of (start_s, end_s)
        Mismatch windows to shade [s].
    speed_mps : array, optional
        Speed [m/s], drawn in a linked plot above (in mph).
    """
    t = np.asarray(time_s, float)
    data = {"time_s": t, "measured": np.asarray(measured_kw, float),
            "simulated": np.asarray(simulated_kw, float)}
    if improved_kw is not None:
        data["improved"] = np.asarray(improved_kw, float)
    src = ColumnDataSource(data, name="diagnose_trace")
    fig = _fig("Measured vs simulated", channel, height=320)
    fig.line("time_s", "measured", source=src, color="#222222", line_width=1.5, legend_label="measured")
    r_sim = fig.line("time_s", "simulated", source=src, color=PALETTE[3], line_width=1.5,
                     legend_label="simulated (as given)")
    if improved_kw is not None:
        fig.line("time_s", "improved", source=src, color=PALETTE[2], line_width=1.5,
                 legend_label="simulated with diagnosed effects")
    for start, end in windows:
        fig.add_layout(BoxAnnotation(left=float(start), right=float(end), fill_color="#ff9800",
                                     fill_alpha=0.18, line_alpha=0))
    tips = [("t [s]", "@time_s{0}"), ("measured", "@measured{0.00}"), ("simulated", "@simulated{0.00}")]
    if improved_kw is not None:
        tips.append(("improved", "@improved{0.00}"))
    fig.add_tools(HoverTool(renderers=[r_sim], mode="vline", tooltips=tips))
    fig.legend.location = "top_left"
    fig.legend.click_policy = "hide"
    if speed_mps is None:
        return fig
    sp = _fig("Speed", "speed [mph]", x_range=fig.x_range, height=160)
    sp.line(t, np.asarray(speed_mps, float) / MPS_PER_MPH, color="#607d8b")
    for start, end in windows:
        sp.add_layout(BoxAnnotation(left=float(start), right=float(end), fill_color="#ff9800",
                                    fill_alpha=0.18, line_alpha=0))
    return gridplot([[sp], [fig]], sizing_mode="stretch_width", toolbar_location="right")


__all__ = ["TracePlots", "ThermalPlots", "DiagnosePlot", "EvidencePlots", "FleetPlot", "ValidationPlot", "trace_figures", "trace_data", "thermal_figures", "validation_figure", "diagnose_figure",
           "empty_figure"]
