"""State of the Diagnose page: measured recordings, the vehicle they are compared with, the diagnoses.

Several recordings are diagnosed in one run, each named by its file.  When
:func:`fastsim_panel.diagnosis.diagnose` takes a list of recordings (a joint fit of the
vehicle over every recording, returning a result whose ``reports`` hold one
:class:`DiagnosisReport` per recording), the run uses it; otherwise each recording is
diagnosed on its own.

The evidence of a finding is the residual (measured - simulated power) against the
quantity the effect scales with (its regressor, :func:`effect_regressor`), before and
after the findings are modelled: a missing HVAC load is an offset at standstill, a road
grade is proportional to ``v * grade``, an added mass to the inertial power ``m a v``, the
air density (or wind) to ``v^3``, a rolling resistance to ``v``, a cold start decays with
time (design notes, "Diagnosing a mismatch"; :mod:`fastsim_panel.diagnosis.effects`).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np
import pandas as pd
import param

from fastsim_panel import recordings
from fastsim_panel.dashboard.state.common import (
    _as_dict,
    problems_text,
    read_upload,
)
from fastsim_panel.dashboard.state.vehicles import VehicleStore
from fastsim_panel.errors import InputError, Problem

# --------------------------------------------------------------------------- bundled examples


@dataclass(frozen=True)
class Example:
    """A recording bundled in ``fastsim_panel/data/recordings`` (sources in its SOURCE.txt)."""

    title: str
    filename: str
    vehicle: str
    note: str


EXAMPLES: tuple[Example, ...] = (
    Example("2018 Toyota Camry XLE, hot-start UDDS (Argonne D3 dynamometer test 61811012)",
            "61811012 Test Data.txt", "2018 Toyota Camry XLE",
            "Argonne National Laboratory Downloadable Dynamometer Database; fuel flow at 1 Hz"),
    Example("2014 BMW i3, winter trip B16 (3 °C, heater on; TUM)", "TripB16.csv", "2014 BMW i3 60Ah",
            "TUM 'Battery and Heating Data in Real Driving Cycles', doi:10.21227/6jr9-5235; 1 s means"),
    Example("2014 BMW i3, summer trip A01 (31 °C, air conditioning on; TUM)", "TripA01.csv",
            "2014 BMW i3 60Ah",
            "TUM 'Battery and Heating Data in Real Driving Cycles', doi:10.21227/6jr9-5235; 1 s means"),
)

#: the vehicle a recognised recording format names (the formats of :mod:`fastsim_panel.recordings`)
FORMAT_VEHICLES = {
    "anl_d3": "2018 Toyota Camry XLE",  # the Argonne D3 test calibrated and bundled
    "tum_bmw_i3": "2014 BMW i3 60Ah",
}


def example_titles() -> list[str]:
    """Titles of the bundled example recordings, in the order offered."""
    return [e.title for e in EXAMPLES]


def example_recording(title: str):
    """Read a bundled example recording (``importlib.resources``; the file keeps its name)."""
    ex = next((e for e in EXAMPLES if e.title == title), None)
    if ex is None:
        raise InputError(Problem(f"unknown example recording {title!r}; one of: {', '.join(example_titles())}"))
    ref = resources.files("fastsim_panel") / "data" / "recordings" / ex.filename
    with resources.as_file(ref) as path:
        rec = recordings.load_recording(path)
    return ex, rec


def format_vehicle(recording) -> str | None:
    """The vehicle a recognised format names (``None`` for a generic file)."""
    return FORMAT_VEHICLES.get(getattr(recording, "source_format", ""))


@functools.lru_cache(maxsize=1)
def _calibrated() -> dict:
    from fastsim_panel.calibration import bundled_calibrated_vehicles

    return bundled_calibrated_vehicles()


# --------------------------------------------------------------------------- results


@dataclass
class LoadedRecording:
    """One recording to diagnose: the file name shown, the recording, the vehicle its format names."""

    name: str
    recording: object
    suggested_vehicle: str | None = None


@dataclass
class DiagnoseResult:
    """The diagnosis of one recording (``report`` is ``None`` when it failed: ``error`` says why)."""

    name: str
    recording: object
    vehicle: str
    report: object = None
    error: str = ""
    vehicle_findings: list = field(default_factory=list)

    @property
    def findings(self) -> list:
        return list(getattr(self.report, "findings", None) or [])


class DiagnoseState(param.Parameterized):
    """Measured recordings, the vehicle they are compared with, and their diagnoses."""

    vehicle = param.Selector(default=None, objects=[], allow_None=True)
    recording_name = param.String(default="", doc="names of the loaded recordings, comma separated")
    shown = param.Selector(default=None, objects=[], allow_None=True, doc="recording whose plots are shown")
    report = param.Parameter(default=None, doc="diagnosis report of the recording shown")
    results = param.List(default=[], doc="one DiagnoseResult per recording of the last run")
    joint = param.Boolean(default=False, doc="the last run fitted the recordings jointly")
    hide = param.ListSelector(default=[], objects=[], doc=(
        "channels of the loaded recordings hidden before the diagnosis (to conceal an effect, as the "
        "command line's --hide)"))
    fit_vehicle = param.Boolean(default=False, doc=(
        "fit the vehicle's own parameters once across all the recordings (only for recordings "
        "driven in similar conditions: a shared efficiency scale otherwise absorbs what differs "
        "between trips, e.g. winter road load); off: each recording is diagnosed on its own"))

    def __init__(self, store: VehicleStore, **params):
        super().__init__(**params)
        self.store = store
        self.loaded: list[LoadedRecording] = []
        self.last_joint = False  # whether the last steps() used the list call
        store.param.watch(self._update_vehicles, "vehicles")
        self._update_vehicles()

    # ------------------------------------------------------------------ vehicles
    def vehicle_names(self) -> list[str]:
        """The store's vehicles, then the bundled calibrated vehicles it does not hold."""
        names = list(self.store.names())
        return names + [n for n in _calibrated() if n not in names]

    def _update_vehicles(self, *_):
        names = self.vehicle_names()
        self.param.vehicle.objects = names
        if self.vehicle not in names:
            self.vehicle = names[0] if names else None

    def vehicle_object(self, name: str):
        if name in self.store.vehicles:
            return self.store.vehicles[name]
        if name in _calibrated():
            return _calibrated()[name]
        raise InputError(Problem(f"vehicle {name!r} is neither in the workbook nor a bundled calibrated vehicle"))

    @property
    def recording(self):
        """The first loaded recording (``None`` before any)."""
        return self.loaded[0].recording if self.loaded else None

    # ------------------------------------------------------------------ loading
    def _set_loaded(self, loaded: list[LoadedRecording]) -> None:
        self.loaded = loaded
        picked = next((x.suggested_vehicle for x in loaded
                       if x.suggested_vehicle and x.suggested_vehicle in self.param.vehicle.objects), None)
        updates = {"recording_name": ", ".join(x.name for x in loaded), "results": [], "report": None,
                   "joint": False}
        if picked is not None:
            updates["vehicle"] = picked
        self.param.shown.objects = []
        self.param.hide.objects = hideable_channels([x.recording for x in loaded])
        self.param.update(shown=None, hide=[], **updates)

    def load_files(self, files) -> None:
        """Read uploaded recordings, ``files`` a sequence of ``(bytes, file name)``.

        Every file is read (``recordings.load_recording``) before any replaces the loaded
        ones; the problems of every unreadable file are raised together, naming the file.
        """
        loaded, problems = [], []
        names = [name for _, name in files]
        for data, filename in files:
            try:
                rec = read_upload(data, filename, functools.partial(recordings.load_recording,
                                                                    name=Path(filename).stem))
            except InputError as exc:
                problems += exc.problems
                continue
            name = filename if names.count(filename) == 1 else f"{filename} ({len(loaded) + 1})"
            loaded.append(LoadedRecording(name, rec, format_vehicle(rec)))
        if problems:
            raise InputError(problems)
        if not loaded:
            raise InputError(Problem("no recording uploaded"))
        self._set_loaded(loaded)

    def load_bytes(self, data: bytes, filename: str) -> None:
        """Read one uploaded recording (see :meth:`load_files`)."""
        self.load_files([(data, filename)])

    def load_example(self, title: str) -> None:
        """Load a bundled example recording and choose the vehicle it was recorded with."""
        ex, rec = example_recording(title)
        self._set_loaded([LoadedRecording(ex.filename, rec, ex.vehicle)])

    # ------------------------------------------------------------------ running
    def _check(self) -> None:
        if not self.loaded:
            raise InputError(Problem("upload a recording or choose an example first"))
        if self.vehicle is None:
            raise InputError(Problem("choose a vehicle"))

    def steps(self):
        """Diagnose every loaded recording; yields ``(done, total, result or None)``.

        With :attr:`fit_vehicle` on and more than one recording loaded, the list call of
        :func:`~fastsim_panel.diagnosis.diagnose` (a joint fit of the vehicle-level parameters)
        is used; it yields once, with every result.  Otherwise each recording is diagnosed in turn, one yield per recording; a
        recording that cannot be diagnosed gives a result carrying its error, the others go on.
        Call :meth:`finish` with the results collected.
        """
        self._check()
        from fastsim_panel.diagnosis import diagnose

        vehicle = self.vehicle_object(self.vehicle)
        total = len(self.loaded)
        self.last_joint = False
        yield 0, total, None
        recs = [self.with_hidden(x.recording) for x in self.loaded]
        if total > 1 and self.fit_vehicle:
            joint = _joint_reports(diagnose, recs, vehicle)
            if joint is not None:
                self.last_joint = True
                reports, vehicle_findings = joint
                for i, (item, rep) in enumerate(zip(self.loaded, reports, strict=True)):
                    yield i + 1, total, DiagnoseResult(item.name, item.recording, self.vehicle, rep,
                                                       vehicle_findings=vehicle_findings)
                return
        for i, (item, rec) in enumerate(zip(self.loaded, recs, strict=True)):
            try:
                rep = diagnose(rec, vehicle)
            except InputError as exc:
                res = DiagnoseResult(item.name, item.recording, self.vehicle, error=problems_text(exc))
            else:
                res = DiagnoseResult(item.name, item.recording, self.vehicle, rep)
            yield i + 1, total, res

    def with_hidden(self, recording):
        """``recording`` without the channels of :attr:`hide` it has (``Recording.without``)."""
        names = [c for c in self.hide if c in (getattr(recording, "channels", None) or {})]
        return recording.without(*names) if names else recording

    def finish(self, results: list[DiagnoseResult], joint: bool = False) -> list[DiagnoseResult]:
        """Keep the results of a run and show the first recording's."""
        names = [r.name for r in results]
        self.param.shown.objects = names
        first = names[0] if names else None
        self.param.update(results=list(results), joint=joint, report=None)
        self.report = self._report_of(first)
        self.shown = first
        return self.results

    def run(self) -> list[DiagnoseResult]:
        """Diagnose every loaded recording against the chosen vehicle (see :meth:`steps`)."""
        results = [res for _, _, res in self.steps() if res is not None]
        return self.finish(results, self.last_joint)

    def _report_of(self, name):
        return next((r.report for r in self.results if r.name == name), None)

    @param.depends("shown", watch=True)
    def _on_shown(self):
        self.report = self._report_of(self.shown)

    def result(self, name: str | None = None) -> DiagnoseResult | None:
        """The result of recording ``name`` (default: the one shown)."""
        name = self.shown if name is None else name
        return next((r for r in self.results if r.name == name), None)


def _joint_reports(diagnose, recs: list, vehicle):
    """``(reports, vehicle_findings)`` from the list call of ``diagnose``, ``None`` when it has none.

    A diagnosis that takes a list returns a result with ``reports`` (one per recording, in
    order); its vehicle-level findings are read from ``vehicle_findings`` or the ``findings``
    whose ``level`` is ``"vehicle"``.  A diagnosis of one recording only rejects a list
    (``TypeError`` / ``AttributeError`` / ``InputError``): then ``None``.
    """
    try:
        out = diagnose(recs, vehicle)
    except (TypeError, AttributeError, InputError):
        return None
    reports = getattr(out, "reports", None)
    if reports is None or len(reports) != len(recs):
        return None
    vf = getattr(out, "vehicle_findings", None)
    if vf is None:
        vf = [f for f in getattr(out, "findings", None) or [] if _get(f, "level") == "vehicle"]
    return list(reports), list(vf)


def _get(obj, key, default=None):
    return obj.get(key, default) if isinstance(obj, dict) else getattr(obj, key, default)


# --------------------------------------------------------------------------- tables


def _params_text(params) -> str:
    if not isinstance(params, dict):
        return ""
    return ", ".join(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}"
                     for k, v in params.items() if np.ndim(v) == 0)


def _interval_text(interval) -> str:
    if not isinstance(interval, dict):
        return ""
    return ", ".join(f"{k} in [{lo:.4g}, {hi:.4g}]" for k, (lo, hi) in interval.items())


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
            row["parameters"] = _params_text(params)
        rows.append(row)
    return pd.DataFrame(rows)


#: columns of :func:`results_frame`
RESULT_COLUMNS = ["recording", "status", "effect", "level", "value", "interval", "energy_kwh", "energy_pct",
                  "confidence", "loglik_gain", "rmse_kw", "energy_error_pct", "explanation", "signature",
                  "parameters"]

#: the columns of :func:`results_frame` the page shows, with their titles (units in brackets)
SHOWN_COLUMNS = {"recording": "recording", "status": "status", "effect": "effect", "level": "level",
                 "value": "fitted value", "interval": "95 % interval", "energy_kwh": "energy [kWh]",
                 "energy_pct": "share of trip [%]", "confidence": "confidence",
                 "loglik_gain": "log-likelihood gain [-]", "rmse_kw": "RMSE after [kW]",
                 "energy_error_pct": "energy error after [%]", "explanation": "explanation",
                 "signature": "signature tested"}


def _value_text(effect: str, params) -> str:
    """The fitted main parameter with its unit (:func:`fastsim_panel.diagnosis.explain.headline_value`)."""
    from fastsim_panel.diagnosis import registry
    from fastsim_panel.diagnosis.explain import headline_value

    if not isinstance(params, dict):
        return ""
    if effect in registry.names():
        return headline_value(registry.get(effect), params)
    return _params_text(params)


def results_frame(results: list[DiagnoseResult]) -> pd.DataFrame:
    """One table of every recording's diagnosis: a row per finding, possible finding and verdict.

    ``status`` is ``found``, ``possible`` (some held-out support, too weak to be found),
    ``unexplained`` (a significant mismatch remains that no effect explains), ``no finding``
    (the recording matches the model) or ``error``.  ``loglik_gain`` is the held-out
    log-likelihood gain [-] of the finding; ``rmse_kw`` [kW] and ``energy_error_pct`` [%]
    are after the finding (after all findings for the verdict rows).
    """
    rows = []
    for res in results:
        base = {"recording": res.name}
        if res.report is None:
            rows.append({**base, "status": "error", "explanation": res.error})
            continue
        rep = res.report
        findings = list(res.findings) + [f for f in res.vehicle_findings
                                         if _get(f, "effect") not in {x.effect for x in res.findings}]
        for f in findings:
            ev = _get(f, "evidence", {}) or {}
            rows.append({**base, "status": "found", "effect": _get(f, "effect"), "level": _get(f, "level", "trip"),
                         "parameters": _params_text(_get(f, "parameters")),
                         "value": _value_text(_get(f, "effect"), _get(f, "parameters")),
                         "energy_kwh": _get(f, "energy_kwh"), "energy_pct": _get(f, "energy_pct"),
                         "confidence": _get(f, "confidence", ""),
                         "interval": _interval_text(_get(f, "interval")),
                         "loglik_gain": ev.get("heldout_loglik_gain"), "signature": ev.get("signature", ""),
                         "rmse_kw": _get(f, "rmse_kw"), "energy_error_pct": _get(f, "energy_error_pct"),
                         "explanation": _get(f, "explanation", "")})
        for p in getattr(rep, "possible", None) or []:
            ev = p.get("evidence", {}) or {}
            rows.append({**base, "status": "possible", "effect": p.get("effect"), "level": p.get("level", "trip"),
                         "parameters": _params_text(p.get("parameters")),
                         "value": _value_text(p.get("effect"), p.get("parameters")),
                         "confidence": p.get("confidence", ""),
                         "interval": _interval_text(p.get("interval")),
                         "loglik_gain": ev.get("heldout_loglik_gain"), "signature": ev.get("signature", ""),
                         "explanation": p.get("note", "")})
        final = getattr(rep, "final", {}) or {}
        if getattr(rep, "unexplained", False):
            rows.append({**base, "status": "unexplained", "rmse_kw": final.get("rmse_kw"),
                         "energy_error_pct": final.get("energy_error_pct"),
                         "explanation": "a significant mismatch remains that no effect of the library explains"})
        elif not findings:
            rows.append({**base, "status": "no finding", "rmse_kw": final.get("rmse_kw"),
                         "energy_error_pct": final.get("energy_error_pct"),
                         "explanation": "the recording matches the model within its noise"})
    numeric = ("loglik_gain", "rmse_kw", "energy_error_pct", "energy_kwh", "energy_pct")
    blank = {c: (float("nan") if c in numeric else "") for c in RESULT_COLUMNS}
    rows = [{**blank, **{k: v for k, v in r.items() if v is not None}} for r in rows]
    frame = pd.DataFrame(rows, columns=RESULT_COLUMNS)
    for c in numeric:
        frame[c] = pd.to_numeric(frame[c], errors="coerce").astype(float)
    return frame


# --------------------------------------------------------------------------- evidence


#: bins of the binned-mean residual curves [-]
EVIDENCE_BINS = 12


def effect_regressor(effect: str, time_s, speed_mps, parameters: dict | None = None, mass_kg: float = 0.0,
                     simulated_kw=None) -> tuple[np.ndarray, np.ndarray, str]:
    """The quantity an effect's missing power scales with, per second.

    Parameters
    ----------
    effect : str
        Effect name (a registered one, :func:`fastsim_panel.diagnosis.registry.names`, or a vehicle-level one).
    time_s, speed_mps : array
        Time [s] and speed [m/s] of the recording.
    parameters : dict, optional
        The finding's fitted parameters (``grade`` [-] per second for ``road_grade``).
    mass_kg : float
        Vehicle test mass [kg] (``added_mass``).
    simulated_kw : array, optional
        Simulated power [kW] (``powertrain_efficiency``).

    Returns
    -------
    x : ndarray
        The regressor (unit in ``label``).
    mask : ndarray of bool
        Seconds where the regressor is shown (standstill only for ``hvac_load``).
    label : str
        Axis label with unit.
    """
    from fastsim_panel.diagnosis import registry
    from fastsim_panel.diagnosis.vehicle_level import vehicle_regressor

    t = np.asarray(time_s, float)
    if effect in registry.names():  # each effect declares its regressor (Effect.regressor)
        return registry.get(effect).regressor(t, np.asarray(speed_mps, float), parameters or {}, mass_kg)
    return vehicle_regressor(effect, t, simulated_kw)


def _binned(x: np.ndarray, ys: list[np.ndarray], bins: int) -> tuple[np.ndarray, list[np.ndarray]]:
    """Means of ``ys`` in ``bins`` equal-count bins of ``x`` (bins with one value or more)."""
    if len(x) == 0:
        return np.array([]), [np.array([]) for _ in ys]
    order = np.argsort(x, kind="stable")
    parts = [p for p in np.array_split(order, min(bins, len(x))) if len(p)]
    return (np.array([x[p].mean() for p in parts]),
            [np.array([y[p].mean() for p in parts]) for y in ys])


def evidence_data(result: DiagnoseResult, finding, vehicle=None) -> dict:
    """Plot data of a finding's evidence: residual before / after the findings against its regressor.

    Returns ``effect``, ``label`` (x axis), ``x`` and ``before`` / ``after`` residuals [kW] on
    the seconds the regressor is shown for, and their means in :data:`EVIDENCE_BINS` equal-count
    bins of ``x`` (``x_bin``, ``before_bin``, ``after_bin``).  The residuals come from the
    report's traces (``measured_kw - baseline_kw`` and ``measured_kw - final_kw``).
    """
    rep = result.report
    effect = _get(finding, "effect")
    t = np.asarray(rep.time_s, float)
    meas = np.asarray(rep.measured_kw, float)
    before = meas - np.asarray(rep.baseline_kw, float)
    after = meas - np.asarray(rep.final_kw, float)
    speed = np.asarray(getattr(result.recording, "speed_mps", np.zeros(len(t))), float)
    n = min(len(t), len(speed))
    mass = 0.0
    if vehicle is not None:
        from fastsim_panel.vehicle import vehicle_mass_kg

        mass = vehicle_mass_kg(vehicle)
    x, mask, label = effect_regressor(effect, t[:n], speed[:n], _get(finding, "parameters") or {}, mass,
                                      np.asarray(rep.baseline_kw, float)[:n])
    mask = mask & np.isfinite(x) & np.isfinite(before[:n]) & np.isfinite(after[:n])
    x, b, a = x[mask], before[:n][mask], after[:n][mask]
    xb, (bb, ab) = _binned(x, [b, a], EVIDENCE_BINS)
    return {"effect": effect, "label": label, "x": x, "before": b, "after": a,
            "x_bin": xb, "before_bin": bb, "after_bin": ab}


def evidence_for(state: DiagnoseState, name: str | None = None) -> list[dict]:
    """Evidence plot data of every finding (then every possible finding) of a recording."""
    res = state.result(name)
    if res is None or res.report is None or getattr(res.report, "time_s", None) is None:
        return []
    try:
        veh = state.vehicle_object(res.vehicle)
    except InputError:
        veh = None
    out = []
    for f in res.findings:
        out.append({**evidence_data(res, f, veh), "status": "found"})
    for p in getattr(res.report, "possible", None) or []:
        out.append({**evidence_data(res, p, veh), "status": "possible"})
    return out


# --------------------------------------------------------------------------- channels, summary, downloads

#: channels never offered for hiding: without them there is nothing to diagnose
ESSENTIAL_CHANNELS = ("speed_mps", "fuel_power_kw", "battery_power_kw")


def hideable_channels(recs: list) -> list[str]:
    """Channels of the recordings that can be hidden before a diagnosis (all but speed and power)."""
    names = set()
    for rec in recs:
        names.update((getattr(rec, "channels", None) or {}).keys())
    return sorted(names - set(ESSENTIAL_CHANNELS))


def channels_frame(result: DiagnoseResult | None) -> pd.DataFrame:
    """The channels of a diagnosed recording: ``channel``, ``use`` (used / ignored / hidden), ``role``."""
    ch = getattr(getattr(result, "report", None), "channels", None) or {}
    rows = [{"channel": k, "use": "used", "role": v} for k, v in (ch.get("used") or {}).items()]
    rows += [{"channel": k, "use": "ignored", "role": "not read by the diagnosis"} for k in ch.get("ignored", [])]
    rows += [{"channel": k, "use": "hidden", "role": "hidden before the diagnosis"} for k in ch.get("hidden", [])]
    return pd.DataFrame(rows, columns=["channel", "use", "role"])


def summary_markdown(result: DiagnoseResult | None) -> str:
    """The engineer's summary of one diagnosed recording (Markdown): what was left out, errors, the rest."""
    rep = getattr(result, "report", None)
    if rep is None:
        return ""
    b, f = rep.baseline, rep.final
    summary = getattr(rep, "summary", "")
    lines = [f"**{summary[:1].upper() + summary[1:]}**" if summary else "",
             f"{rep.vehicle}, channel `{rep.channel}`; sensor: {getattr(rep, 'lag_text', f'{rep.lag_s} s')}; "
             f"noise {rep.noise_kw:.2f} kW.",
             f"Before: RMSE {b['rmse_kw']:.2f} kW, energy error {b['energy_error_pct']:+.1f} %. "
             f"After the findings: RMSE {f['rmse_kw']:.2f} kW, energy error {f['energy_error_pct']:+.1f} %"
             + (f" of {rep.trip_energy_kwh:.2f} kWh measured." if getattr(rep, "trip_energy_kwh", None) else ".")]
    for eff, why in ((getattr(rep, "context", None) or {}).get("known") or {}).items():
        lines.append(f"Not searched: {eff.replace('_', ' ')} ({why}).")
    scaling = getattr(rep, "remaining_scaling", None) or {}
    if scaling.get("text"):
        lines.append("Remaining: " + scaling["text"] + ".")
    if rep.unexplained:
        lines.append("**A significant mismatch remains unexplained.**")
    return "\n\n".join(x for x in lines if x)


def explanations_markdown(frame: pd.DataFrame) -> str:
    """Each row of :func:`results_frame` in words: status, effect, explanation and the signature tested."""
    lines = []
    for r in frame.itertuples():
        head = " ".join(x for x in (f"**{r.status}**", f"`{r.effect}`" if r.effect else "",
                                    f"({r.recording})" if frame["recording"].nunique() > 1 else "") if x)
        sig = f" *Signature tested: {r.signature}.*" if r.signature else ""
        text = str(r.explanation or "").rstrip()
        lines.append(f"- {head}: {text}{'' if text.endswith(('.', ':')) or not text else '.'}{sig}")
    return "\n".join(lines)


def legend_markdown(settings=None) -> str:
    """The legend of the findings table: found / possible / unexplained and the confidence words."""
    from fastsim_panel.diagnosis import DiagnosisSettings
    from fastsim_panel.diagnosis.explain import legend

    lg = legend(settings or DiagnosisSettings())
    status = " ".join(f"**{k}**: {v}." for k, v in lg["status"].items())
    words = ", ".join(f"*{w}* from {g:g}" for w, g in lg["confidence"].items())
    return f"{status} Confidence ({lg['scale']}): {words}; below {min(lg['confidence'].values()):g}: not shown."


def report_json_bytes(results: list[DiagnoseResult], joint: bool = False) -> bytes:
    """The JSON of a run: one report's layout (:meth:`DiagnosisReport.to_dict`) for one recording,
    else ``{"recordings": [...], "vehicle_findings": [...], "joint": ...}``, each with its ``name``."""
    import json

    from fastsim_panel.diagnosis.report import _jsonable

    done = [r for r in results if r.report is not None and hasattr(r.report, "to_dict")]
    if not done:
        raise InputError(Problem("nothing to download: run a diagnosis first"))
    recs = [{"name": r.name, **r.report.to_dict()} for r in done]
    if len(results) == 1:
        out = recs[0]
    else:
        vf = [_as_dict(f) for f in (done[0].vehicle_findings or [])]
        out = {"recordings": recs, "vehicle_findings": vf, "joint": joint,
               "errors": {r.name: r.error for r in results if r.report is None}}
    return json.dumps(_jsonable(out), indent=2).encode("utf-8")


def report_html_bytes(result: DiagnoseResult | None) -> bytes:
    """The self-contained HTML report of one recording (:func:`fastsim_panel.diagnosis.report.build_layout`)."""
    from fastsim_panel.diagnosis.report import to_html_text

    rep = getattr(result, "report", None)
    if rep is None or getattr(rep, "time_s", None) is None:
        raise InputError(Problem("nothing to download: run a diagnosis first"))
    return to_html_text(rep, title=f"Diagnosis {result.name}").encode("utf-8")
