"""What a diagnosis reports, and its writers: JSON and a self-contained Bokeh HTML page.

:class:`Finding` (one effect kept), :class:`DiagnosisReport` (one recording) and
:class:`VehicleDiagnosisReport` (several recordings of one vehicle), with their JSON layouts
(``to_dict``).  Bokeh is imported only when an HTML report is written (the command line and
``import fastsim_panel`` never load it).  Files are written atomically through
:func:`fastsim_panel._io.atomic_write_text`.
"""

from __future__ import annotations

import html
import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from fastsim_panel._io import atomic_write_text
from fastsim_panel.compare import moving_mean
from fastsim_panel.diagnosis.effects.base import Effect


@dataclass
class Finding:
    """One effect kept by the diagnosis.

    Parameters
    ----------
    effect : str
        Name of the effect (a registered one, :mod:`.registry`, or a ``VEHICLE_EFFECT_NAMES`` one).
    explanation : str
        Plain-words explanation: what was left out and the evidence for it in the residual.
    parameters : dict
        Fitted parameters (units in the names).
    rmse_kw : float
        RMSE after this finding [kW].
    energy_error_pct : float
        Whole-recording energy error after this finding [%].
    heldout_gain_pct : float
        Cut of the held-out squared error of the smoothed residual [%].
    evidence : dict, optional
        ``signature`` (the physical signature the effect was tested for), ``heldout_loglik_gain``
        (held-out log-likelihood gain [-], Gaussian with an AR(1)-effective sample size),
        ``n_eff`` [-].
    interval : dict, optional
        Approximate 95 % interval ``[low, high]`` of each scalar parameter, from the spread of
        the parameter fitted on the cross-validation folds (jackknife over folds), in the
        parameter's unit.
    level : str, optional
        ``"trip"`` (an effect of this recording) or ``"vehicle"`` (a correction of the vehicle,
        shared by every recording of it).
    confidence : str, optional
        The held-out evidence in words (:func:`.explain.confidence`: ``"very strong"``,
        ``"strong"``, ...).
    energy_kwh : float, optional
        Energy the effect adds to the measured channel over the trip [kWh] (for a vehicle-level
        correction, over all recordings; ``None``: not given).
    energy_pct : float, optional
        ``energy_kwh`` as a share of the measured energy of the trip (of all recordings for a
        vehicle-level finding) [%].
    """

    effect: str
    explanation: str
    parameters: dict
    rmse_kw: float
    energy_error_pct: float
    heldout_gain_pct: float
    evidence: dict = field(default_factory=dict)
    interval: dict = field(default_factory=dict)
    level: str = "trip"
    confidence: str = ""
    energy_kwh: float | None = None
    energy_pct: float | None = None

    def to_dict(self) -> dict:
        return {"effect": self.effect, "level": self.level, "explanation": self.explanation,
                "parameters": self.parameters, "interval": self.interval, "evidence": self.evidence,
                "confidence": self.confidence, "energy_kwh": self.energy_kwh, "energy_pct": self.energy_pct,
                "rmse_kw": self.rmse_kw, "energy_error_pct": self.energy_error_pct,
                "heldout_gain_pct": self.heldout_gain_pct, "energy_kwh": self.energy_kwh}



@dataclass
class DiagnosisReport:
    """Result of :func:`diagnose` (see :meth:`to_dict` for the JSON layout).

    Parameters
    ----------
    vehicle : str
        Name of the vehicle diagnosed.
    channel : str
        The measured channel compared (``"fuel_power_kw"`` or ``"battery_power_kw"``) [kW].
    lag_s : int
        How many seconds the measured channel lags the model (negative: leads), removed by aligning [s].
    sensor_tau_s : float
        First-order time constant of the measured channel's sensor [s]; applied to every
        simulated trace before comparison.
    noise_kw : float
        Noise level of the residual [kW].
    baseline : dict
        ``rmse_kw`` [kW] and ``energy_error_pct`` [%] before the findings.
    final : dict
        ``rmse_kw`` [kW] and ``energy_error_pct`` [%] after the findings.
    mismatch : list of MismatchWindow
        Significant windows of the baseline residual.
    remaining : list of MismatchWindow
        Significant windows left after the findings.
    findings : list of Finding
        Ordered by how much each explains (the greedy order).
    unexplained : bool
        A significant mismatch remains that no effect explains.
    candidates : list of dict, optional
        Held-out gain [%] and log-likelihood gain [-] of every candidate tried at each step
        (for the report); a candidate too weak to be found or listed as possible shows its
        unrefined fit (parameters and signature check; its held-out scores are final).
    possible : list of dict, optional
        Effects with some held-out support, too weak to be found (not in ``findings``).
    context : dict, optional
        ``kind`` (``"road"`` or ``"dyno"``), the ambient [degC] / altitude [m] used and the
        candidates excluded by the context.
    key_off_s : int, optional
        Seconds of key-off soak excluded from the comparison (fuel channel) [s].
    time_s : ndarray, optional
        Time of the traces [s].
    measured_kw : ndarray, optional
        Measured channel after delay removal (invalid seconds: the baseline) [kW].
    baseline_kw : ndarray, optional
        Simulated channel of the vehicle as given [kW].
    final_kw : ndarray, optional
        Simulated channel with the findings modelled [kW].
    final_conditions : dict, optional
        Run conditions that model the findings (merged onto the base conditions).
    channels : dict, optional
        The recording's channels the diagnosis ``used`` (with their role), ``ignored`` and
        ``hidden`` (:func:`.explain.channels_report`).
    remaining_scaling : dict, optional
        What the residual after the findings scales with (:func:`.explain.residual_scaling`).
    legend : dict, optional
        Meaning of found / possible / unexplained and the confidence thresholds (:func:`.explain.legend`).
    trip_energy_kwh : float, optional
        Measured energy over the seconds compared [kWh] (the denominator of ``energy_pct``).
    """

    vehicle: str
    channel: str
    lag_s: int
    sensor_tau_s: float
    noise_kw: float
    baseline: dict
    final: dict
    mismatch: list
    remaining: list
    findings: list
    unexplained: bool
    candidates: list = field(default_factory=list)
    possible: list = field(default_factory=list)
    context: dict = field(default_factory=dict)
    key_off_s: int = 0
    time_s: np.ndarray = field(default=None, repr=False)
    measured_kw: np.ndarray = field(default=None, repr=False)
    baseline_kw: np.ndarray = field(default=None, repr=False)
    final_kw: np.ndarray = field(default=None, repr=False)
    final_conditions: dict = field(default_factory=dict, repr=False)
    channels: dict = field(default_factory=dict)
    remaining_scaling: dict = field(default_factory=dict)
    legend: dict = field(default_factory=dict)
    trip_energy_kwh: float | None = None

    @property
    def effects(self) -> list[str]:
        """Names of the effects found, in order."""
        return [f.effect for f in self.findings]

    @property
    def summary(self) -> str:
        """What was left out, in one paragraph (:func:`.explain.summary_text`)."""
        from fastsim_panel.diagnosis.explain import summary_text

        return summary_text(self)

    @property
    def lag_text(self) -> str:
        """The sensor delay in words (:func:`.explain.lag_text`)."""
        from fastsim_panel.diagnosis.explain import lag_text

        return lag_text(self.lag_s)

    def to_dict(self) -> dict:
        """The JSON report (what :meth:`to_json` writes).

        Keys: ``vehicle``, ``channel`` (str); ``lag_s`` [s]; ``sensor_tau_s`` [s];
        ``noise_kw`` [kW]; ``baseline`` and ``final`` (``rmse_kw`` [kW],
        ``energy_error_pct`` [%]); ``mismatch`` and ``remaining_mismatch`` (windows with
        ``t_start_s``, ``t_end_s`` [s] and ``excess_kwh`` [kWh]); ``findings`` (see
        :meth:`Finding.to_dict`); ``unexplained`` (bool); ``key_off_excluded_s`` [s];
        ``candidates`` (every effect tried at each step, with its held-out gain [%]);
        ``possible`` (weakly supported effects, not findings); ``context``; ``summary`` and
        ``sensor_alignment`` (words); ``trip_energy_kwh`` [kWh]; ``channels`` (used / ignored /
        hidden); ``remaining_scales_with`` (:func:`.explain.residual_scaling`); ``legend``.
        """
        return {
            "vehicle": self.vehicle,
            "channel": self.channel,
            "summary": self.summary,
            "lag_s": self.lag_s,
            "sensor_alignment": self.lag_text,
            "sensor_tau_s": self.sensor_tau_s,
            "noise_kw": self.noise_kw,
            "baseline": self.baseline,
            "mismatch": [w.to_dict() for w in self.mismatch],
            "findings": [f.to_dict() for f in self.findings],
            "final": self.final,
            "remaining_mismatch": [w.to_dict() for w in self.remaining],
            "unexplained": self.unexplained,
            "key_off_excluded_s": self.key_off_s,
            "candidates": self.candidates,
            "possible": self.possible,
            "context": self.context,
            "trip_energy_kwh": self.trip_energy_kwh,
            "channels": self.channels,
            "remaining_scales_with": self.remaining_scaling,
            "legend": self.legend,
        }

    def to_json(self, path) -> None:
        """Write the JSON report atomically (:func:`report.write_json`).

        Parameters
        ----------
        path : str or path-like
            The JSON file to write; its folder is created when missing.
        """
        write_json(self, path)

    def to_html(self, path) -> None:
        """Write the self-contained Bokeh HTML report atomically (:func:`report.write_html`).

        Parameters
        ----------
        path : str or path-like
            The HTML file to write; its folder is created when missing.
        """
        write_html(self, path)


@dataclass
class VehicleDiagnosisReport:
    """Result of :func:`diagnose` on several recordings of one vehicle (see :meth:`to_dict`).

    Parameters
    ----------
    vehicle_name : str
        The vehicle as given.
    vehicle : Vehicle
        The corrected vehicle (the vehicle-level findings applied; named ``"<name> (calibrated)"``).
    findings : list of Finding
        Vehicle-level findings (``level="vehicle"``), fitted once across all recordings.
    possible : list of dict
        Vehicle-level corrections with some support, too weak to be found.
    reports : list of DiagnosisReport
        One per recording: the trip-level diagnosis with the corrected vehicle.
    fit : dict, optional
        The shared fit: map scale [-] and base load [kW] with intervals and evidence [-],
        per-recording offsets [kW] and gains [-], energy errors [%] before / after the
        vehicle-level correction.
    legend : dict, optional
        What found / possible / unexplained mean, with the evidence thresholds
        (:func:`.explain.legend`).
    """

    vehicle_name: str
    vehicle: object
    findings: list
    possible: list
    reports: list
    fit: dict = field(default_factory=dict)
    legend: dict = field(default_factory=dict)

    @property
    def effects(self) -> list[str]:
        """Names of the vehicle-level findings."""
        return [f.effect for f in self.findings]

    def to_dict(self) -> dict:
        """JSON layout: ``vehicle`` (name given), ``corrected_vehicle`` (name), ``vehicle_findings``
        (:meth:`Finding.to_dict`), ``possible``, ``vehicle_fit``, ``recordings`` (per recording
        :meth:`DiagnosisReport.to_dict` plus ``name``)."""
        recs = []
        for rep, trip in zip(self.reports, self.fit.get("per_recording", [{}] * len(self.reports)), strict=False):
            recs.append({"name": trip.get("name", ""), **rep.to_dict()})
        return {"vehicle": self.vehicle_name, "corrected_vehicle": self.vehicle.name,
                "vehicle_findings": [f.to_dict() for f in self.findings], "possible": self.possible,
                "vehicle_fit": self.fit, "legend": self.legend, "recordings": recs}

    def to_json(self, path) -> None:
        """Write :meth:`to_dict` as JSON atomically (a new file).

        Parameters
        ----------
        path : str or path-like
            The JSON file to write.
        """
        atomic_write_text(path, json.dumps(_jsonable(self.to_dict()), indent=2))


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
    from bokeh.models import BoxAnnotation, ColumnDataSource, DataTable, TableColumn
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
    rows = {"status": [], "effect": [], "parameters": [], "energy_kwh": [], "energy_pct": [], "confidence": [],
            "rmse_kw": [], "energy_error_pct": [], "explanation": []}
    for f in report.findings:
        for key, val in (("status", "found"), ("effect", f.effect), ("energy_kwh", f.energy_kwh),
                         ("energy_pct", f.energy_pct), ("confidence", f.confidence), ("rmse_kw", f.rmse_kw),
                         ("energy_error_pct", f.energy_error_pct), ("explanation", f.explanation)):
            rows[key].append(val)
        rows["parameters"].append(", ".join(f"{k}={v}" for k, v in Effect.reported_parameters(f.parameters).items()))
    for p in report.possible:
        for key, val in (("status", "possible"), ("effect", p["effect"]), ("energy_kwh", None), ("energy_pct", None),
                         ("confidence", p.get("confidence", "")), ("rmse_kw", None), ("energy_error_pct", None),
                         ("explanation", p.get("note", ""))):
            rows[key].append(val)
        rows["parameters"].append(", ".join(f"{k}={v}" for k, v in p.get("parameters", {}).items()))
    titles = {"energy_kwh": "energy [kWh]", "energy_pct": "share of trip energy [%]", "rmse_kw": "RMSE after [kW]",
              "energy_error_pct": "energy error after [%]"}
    table = DataTable(source=ColumnDataSource(rows), sizing_mode="stretch_width", height=160,
                      columns=[TableColumn(field=k, title=titles.get(k, k)) for k in rows])
    return column(_head(report), p1, p2, table, sizing_mode="stretch_width")


def _head(report):
    """The header of the HTML report: summary, errors, channels, remaining mismatch, legend."""
    from bokeh.models import Div

    b, fz = report.baseline, report.final
    esc = html.escape
    ch = report.channels or {}
    legend = report.legend or {}
    parts = [f"<h2>Diagnosis: {esc(report.vehicle)} ({esc(report.channel)})</h2>",
             f"<p><b>{esc(report.summary[0].upper() + report.summary[1:])}</b></p>",
             f"<p>Sensor: {esc(report.lag_text)}; noise {report.noise_kw:.2f} kW. "
             f"Before: RMSE {b['rmse_kw']:.2f} kW, energy error {b['energy_error_pct']:+.1f} %. "
             f"After: RMSE {fz['rmse_kw']:.2f} kW, energy error {fz['energy_error_pct']:+.1f} %.</p>"]
    if ch:
        parts.append("<p>Channels used: " + esc("; ".join(f"{k} ({v})" for k, v in ch.get("used", {}).items()))
                     + ". Ignored: " + esc(", ".join(ch.get("ignored", [])) or "none")
                     + (". Hidden: " + esc(", ".join(ch["hidden"])) if ch.get("hidden") else "") + ".</p>")
    if report.remaining_scaling.get("text"):
        parts.append(f"<p>Remaining: {esc(report.remaining_scaling['text'])}.</p>")
    parts += [f"<p><b>{esc(f.effect)}</b>: {esc(f.explanation)}</p>" for f in report.findings]
    if legend:
        parts.append("<p><i>" + esc("; ".join(f"{k}: {v}" for k, v in legend["status"].items())) + ". Confidence ("
                     + esc(legend["scale"]) + "): " + esc(", ".join(f"{w} from {g:g}"
                                                              for w, g in legend["confidence"].items())) + ".</i></p>")
    return Div(text="".join(parts), sizing_mode="stretch_width")


def write_html(report, path) -> None:
    """Write the self-contained Bokeh HTML report to ``path`` atomically.

    Parameters
    ----------
    report : DiagnosisReport
        The result of :func:`fastsim_panel.diagnosis.diagnose` on one recording.
    path : str or path-like
        The HTML file to write (Bokeh resources inlined); its folder is created when missing.
    """
    _write_text(path, to_html_text(report))


def to_html_text(report, title: str | None = None) -> str:
    """The self-contained Bokeh HTML report as text (Bokeh resources inlined).

    Parameters
    ----------
    report : DiagnosisReport
        The result of :func:`fastsim_panel.diagnosis.diagnose` on one recording.
    title : str, optional
        The page title (default ``Diagnosis <vehicle>``).

    Returns
    -------
    str
    """
    from bokeh.embed import file_html
    from bokeh.resources import INLINE

    return file_html(build_layout(report), INLINE, title=title or f"Diagnosis {report.vehicle}")
