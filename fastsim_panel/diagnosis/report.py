"""Writing a diagnosis: JSON and a self-contained Bokeh HTML page.

Bokeh is imported only when an HTML report is written (the command line and
``import fastsim_panel`` never load it).  Files are written atomically through
:func:`fastsim_panel._io.atomic_write_text`.
"""

from __future__ import annotations

import html
import json
from pathlib import Path

import numpy as np

from fastsim_panel._io import atomic_write_text
from fastsim_panel.compare import moving_mean


def _write_text(path, text: str) -> None:
    """Write ``text`` atomically, creating the folder when needed (a report may go to a new folder)."""
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(path, text)


def _jsonable(obj):
    if isinstance(obj, dict):
        return {k: _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return [_jsonable(v) for v in obj.tolist()]
    if isinstance(obj, (np.floating,)):
        return float(obj)
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (np.bool_,)):
        return bool(obj)
    return obj


def to_json_text(report) -> str:
    """The report as JSON text (layout of :meth:`DiagnosisReport.to_dict`).

    Parameters
    ----------
    report : DiagnosisReport
        The result of :func:`fastsim_panel.diagnosis.diagnose` on one recording.

    Returns
    -------
    str
        Indented JSON; numpy arrays and scalars converted to lists and numbers.
    """
    return json.dumps(_jsonable(report.to_dict()), indent=2)


def write_json(report, path) -> None:
    """Write the JSON report to ``path`` atomically.

    Parameters
    ----------
    report : DiagnosisReport
        The result of :func:`fastsim_panel.diagnosis.diagnose` on one recording.
    path : str or path-like
        The JSON file to write; its folder is created when missing.
    """
    _write_text(path, to_json_text(report))


def build_layout(report):
    """Bokeh layout: measured vs simulated before/after, residual with mismatch windows, findings.

    Parameters
    ----------
    report : DiagnosisReport
        The result of :func:`fastsim_panel.diagnosis.diagnose` on one recording.
        Its traces (``time_s`` [s], ``measured_kw``, ``baseline_kw``, ``final_kw`` [kW]) are plotted.

    Returns
    -------
    bokeh.models.Column
        Header text, power plot, residual plot (2-minute moving means, mismatch windows
        shaded) and the table of findings.
    """
    from bokeh.layouts import column
    from bokeh.models import BoxAnnotation, ColumnDataSource, DataTable, Div, TableColumn
    from bokeh.plotting import figure

    t = np.asarray(report.time_s, float)
    r0 = report.measured_kw - report.baseline_kw
    r1 = report.measured_kw - report.final_kw
    src = ColumnDataSource({"t": t, "measured": report.measured_kw, "baseline": report.baseline_kw,
                            "final": report.final_kw, "r0": r0, "r1": r1,
                            "r0s": moving_mean(r0, 120), "r1s": moving_mean(r1, 120)})
    unit = "fuel power [kW]" if report.channel == "fuel_power_kw" else "battery power [kW]"
    p1 = figure(height=300, sizing_mode="stretch_width", title="Measured vs simulated",
                x_axis_label="time [s]", y_axis_label=unit)
    p1.line("t", "measured", source=src, color="black", legend_label="measured (delay removed)")
    p1.line("t", "baseline", source=src, color="#d62728", alpha=0.8, legend_label="simulated, before")
    p1.line("t", "final", source=src, color="#1f77b4", alpha=0.8, legend_label="simulated, with findings")
    p1.legend.click_policy = "hide"
    p2 = figure(height=250, sizing_mode="stretch_width", x_range=p1.x_range, title="Residual (measured - simulated)",
                x_axis_label="time [s]", y_axis_label="residual [kW]")
    for w in report.mismatch:
        p2.add_layout(BoxAnnotation(left=w.t_start_s, right=w.t_end_s, fill_color="orange", fill_alpha=0.25))
    p2.line("t", "r0", source=src, color="#d62728", alpha=0.25, legend_label="before")
    p2.line("t", "r1", source=src, color="#1f77b4", alpha=0.25, legend_label="after")
    p2.line("t", "r0s", source=src, color="#d62728", line_width=3, legend_label="before, 2 min mean")
    p2.line("t", "r1s", source=src, color="#1f77b4", line_width=3, legend_label="after, 2 min mean")
    p2.legend.click_policy = "hide"
    rows = {"effect": [], "parameters": [], "rmse_kw": [], "energy_error_pct": [], "explanation": []}
    for f in report.findings:
        rows["effect"].append(f.effect)
        rows["parameters"].append(", ".join(f"{k}={v}" for k, v in f.parameters.items() if k != "grade"))
        rows["rmse_kw"].append(f.rmse_kw)
        rows["energy_error_pct"].append(f.energy_error_pct)
        rows["explanation"].append(f.explanation)
    table = DataTable(source=ColumnDataSource(rows), sizing_mode="stretch_width", height=160,
                      columns=[TableColumn(field=k, title=k) for k in rows])
    b, fz = report.baseline, report.final
    head = Div(text=(f"<h2>Diagnosis: {html.escape(report.vehicle)} ({html.escape(report.channel)})</h2>"
                     f"<p>sensor delay removed: {report.lag_s} s; noise {report.noise_kw:.2f} kW. "
                     f"Before: RMSE {b['rmse_kw']:.2f} kW, energy error {b['energy_error_pct']:+.1f} %. "
                     f"After: RMSE {fz['rmse_kw']:.2f} kW, energy error {fz['energy_error_pct']:+.1f} %. "
                     f"{'<b>Unexplained mismatch remains.</b>' if report.unexplained else ''}</p>"
                     + ("".join(f"<p><b>{html.escape(f.effect)}</b>: {html.escape(f.explanation)}</p>"
                                for f in report.findings) or "<p>No finding: the recording matches the model "
                                                              "within its noise.</p>")),
               sizing_mode="stretch_width")
    return column(head, p1, p2, table, sizing_mode="stretch_width")


def write_html(report, path) -> None:
    """Write the self-contained Bokeh HTML report to ``path`` atomically.

    Parameters
    ----------
    report : DiagnosisReport
        The result of :func:`fastsim_panel.diagnosis.diagnose` on one recording.
    path : str or path-like
        The HTML file to write (Bokeh resources inlined); its folder is created when missing.
    """
    from bokeh.embed import file_html
    from bokeh.resources import INLINE

    text = file_html(build_layout(report), INLINE, title=f"Diagnosis {report.vehicle}")
    _write_text(path, text)
