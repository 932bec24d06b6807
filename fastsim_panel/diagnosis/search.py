"""The diagnosis: which physics is missing from the model of a recording.

The search, step by step (the layout of its JSON report is :meth:`DiagnosisReport.to_dict`):

1. simulate the recording's speed trace with the vehicle (base conditions);
2. estimate and remove the sensor delay of the measured channel (cross-correlation);
3. residual r(t) = measured - simulated; noise level from its first differences;
   mismatch windows where the moving-average residual is significant, with their
   excess energy;
4. greedy forward selection over the effect library: each candidate is fitted by
   re-simulating with the effect modelled through the engine's run conditions,
   scored on held-out time blocks (k-fold cross-validation over interleaved
   blocks); the best candidate is kept only if it cuts the held-out error by at
   least ``min_gain`` and in most folds; repeat while a significant mismatch remains;
5. ``unexplained`` when a significant mismatch remains that no effect explains.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from fastsim_panel import compare
from fastsim_panel.calibration import find_vehicle
from fastsim_panel.compare import CHANNELS, pick_channel
from fastsim_panel.diagnosis import locate
from fastsim_panel.diagnosis.effects import (
    EFFECT_NAMES,
    EffectFit,
    FitContext,
    library,
    merge_conditions,
)
from fastsim_panel.errors import InputError, Problem


@dataclass
class Finding:
    """One effect kept by the diagnosis."""

    effect: str
    explanation: str
    parameters: dict
    rmse_kw: float
    energy_error_pct: float
    heldout_gain_pct: float

    def to_dict(self) -> dict:
        return {"effect": self.effect, "explanation": self.explanation, "parameters": self.parameters,
                "rmse_kw": self.rmse_kw, "energy_error_pct": self.energy_error_pct,
                "heldout_gain_pct": self.heldout_gain_pct}


@dataclass
class DiagnosisReport:
    """Result of :func:`diagnose` (see :meth:`to_dict` for the JSON layout).

    Attributes
    ----------
    vehicle, channel : str
    lag_s : int
        Sensor delay removed from the measured channel [s].
    sensor_tau_s : float
        First-order time constant of the measured channel's sensor [s]; applied to every
        simulated trace before comparison.
    noise_kw : float
        Noise level of the residual [kW].
    baseline, final : dict
        ``rmse_kw`` [kW] and ``energy_error_pct`` [%] before and after the findings.
    mismatch : list of MismatchWindow
        Significant windows of the baseline residual.
    remaining : list of MismatchWindow
        Significant windows left after the findings.
    findings : list of Finding
        Ordered by how much each explains (the greedy order).
    unexplained : bool
    key_off_s : int
        Seconds of key-off soak excluded from the comparison (fuel channel).
    candidates : list of dict
        Held-out gain of every candidate tried at each step (for the report).
    time_s, measured_kw, baseline_kw, final_kw : ndarray
        Traces for plotting (measured after delay removal).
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
    key_off_s: int = 0
    time_s: np.ndarray = field(default=None, repr=False)
    measured_kw: np.ndarray = field(default=None, repr=False)
    baseline_kw: np.ndarray = field(default=None, repr=False)
    final_kw: np.ndarray = field(default=None, repr=False)
    final_conditions: dict = field(default_factory=dict, repr=False)

    @property
    def effects(self) -> list[str]:
        """Names of the effects found, in order."""
        return [f.effect for f in self.findings]

    def to_dict(self) -> dict:
        """The JSON report (what :meth:`to_json` writes).

        Keys: ``vehicle``, ``channel`` (str); ``lag_s`` [s]; ``sensor_tau_s`` [s];
        ``noise_kw`` [kW]; ``baseline`` and ``final`` (``rmse_kw`` [kW],
        ``energy_error_pct`` [%]); ``mismatch`` and ``remaining_mismatch`` (windows with
        ``t_start_s``, ``t_end_s`` [s] and ``excess_kwh`` [kWh]); ``findings`` (see
        :meth:`Finding.to_dict`); ``unexplained`` (bool); ``key_off_excluded_s`` [s];
        ``candidates`` (every effect tried at each step, with its held-out gain [%]).
        """
        return {
            "vehicle": self.vehicle,
            "channel": self.channel,
            "lag_s": self.lag_s,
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
        }

    def to_json(self, path) -> None:
        """Write the JSON report atomically (temp file + rename)."""
        from fastsim_panel.diagnosis.report import write_json

        write_json(self, path)

    def to_html(self, path) -> None:
        """Write the Bokeh HTML report atomically."""
        from fastsim_panel.diagnosis.report import write_html

        write_html(self, path)


def _metrics(measured, simulated, valid) -> dict:
    m = compare.fit_metrics(measured, simulated, valid)
    return {"rmse_kw": m["rmse_kw"], "energy_error_pct": m["energy_error_pct"]}


def _resolve_vehicle(vehicle, workbook):
    return vehicle if not isinstance(vehicle, str) else find_vehicle(vehicle, workbook)


#: largest plausible road speed [m/s] (270 km/h); above it the speed unit is wrong
MAX_PLAUSIBLE_SPEED_MPS = 75.0
#: measured vs simulated mean power ratio beyond which units (or the vehicle) must be wrong
MAX_POWER_RATIO = 5.0


def check_units(recording, channel: str, measured_kw: np.ndarray, simulated_kw: np.ndarray,
                speed_mps: np.ndarray, vehicle_name: str) -> None:
    """Reject recordings whose units cannot be right before diagnosing them.

    Raises
    ------
    InputError
        Speed above 270 km/h (e.g. km/h read as m/s), or a measured channel whose mean
        absolute power differs from the simulated one by more than a factor of five (W read
        as kW, cc/s as g/s, the wrong vehicle).
    """
    source = str(getattr(recording, "path", "") or "recording")
    problems = []
    vmax = float(np.nanmax(speed_mps)) if len(speed_mps) else 0.0
    if vmax > MAX_PLAUSIBLE_SPEED_MPS:
        problems.append(Problem(f"speed reaches {vmax:.0f} m/s ({vmax * 3.6:.0f} km/h): not a road vehicle speed; "
                                "check the speed column's unit (speed_mps / speed_kmh / speed_mph)",
                                file=source, column="speed"))
    m = float(np.mean(np.abs(measured_kw)))
    s = float(np.mean(np.abs(simulated_kw)))
    if s > 0 and m > 0 and not (1.0 / MAX_POWER_RATIO <= m / s <= MAX_POWER_RATIO):
        problems.append(Problem(f"measured {channel} averages {m:.3g} kW but vehicle '{vehicle_name}' needs "
                                f"{s:.3g} kW on this speed trace (factor {m / s:.3g}): mismatched units "
                                "(W vs kW? cc/s vs g/s?) or the wrong vehicle", file=source, column=channel))
    if problems:
        raise InputError(problems)


def thermal_warmup_available(simulate_fn, vehicle, cycle, base: dict, channel_attr: str) -> bool:
    """Whether the engine applies a warm-up penalty: a cold start must use more fuel than a hot one."""
    try:
        hot = simulate_fn(vehicle, cycle, **merge_conditions(base, {"thermal": True}))
        cold = simulate_fn(vehicle, cycle, **merge_conditions(base, {"thermal": True, "init_temp_c": -5.0,
                                                                      "ambient_temp_c": -5.0}))
    except (TypeError, ValueError, NotImplementedError, KeyError):
        return False
    e_hot = float(np.sum(getattr(hot, channel_attr)))
    e_cold = float(np.sum(getattr(cold, channel_attr)))
    return e_cold > e_hot * 1.005


def diagnose(recording, vehicle, *, workbook=None, channel: str | None = None,
             simulate_fn: Callable | None = None, conditions: dict | None = None,
             effects: list[str] | None = None, max_lag_s: int = 10, n_folds: int = 5,
             block_s: int = 60, min_gain: float = 0.08, window_s: int = 120,
             rel_floor: float = 0.06, max_scatter_rel: float = 0.06,
             max_energy_worsening_pct: float = 1.0, strong_gain: float = 0.25,
             max_findings: int = 3) -> DiagnosisReport:
    """Diagnose which physics is missing from the model of a recording.

    Parameters
    ----------
    recording : Recording or path
        A recording (:func:`fastsim_panel.recordings.load_recording`: 1 Hz speed [m/s] and
        measured energy channel [kW]) or its file path.
    vehicle : Vehicle or str
        The vehicle, or its name in ``workbook`` (or in the bundled calibrated vehicles,
        :func:`fastsim_panel.calibration.find_vehicle`).
    workbook : path, optional
        Workbook to look the vehicle name up in (default: the bundled one).
    channel : str, optional
        ``"fuel_power_kw"`` [kW] or ``"battery_power_kw"`` [kW]; default from the powertrain
        (:func:`fastsim_panel.compare.pick_channel`).
    simulate_fn : callable, optional
        ``simulate_fn(vehicle, cycle, **conditions) -> SimResult``; default
        :func:`fastsim_panel.engine.simulate`.
    conditions : dict, optional
        Known run conditions applied to every simulation (e.g. a recorded ``grade`` [-] or
        ``aux_kw`` [kW]; see :class:`fastsim_panel.conditions.Conditions`).
    effects : list of str, optional
        Restrict the candidates (default: all of ``EFFECT_NAMES``).
    max_lag_s : int
        Largest sensor delay searched [s].
    n_folds, block_s : int
        Cross-validation: interleaved time blocks of ``block_s`` [s] in ``n_folds`` [-] folds.
    min_gain : float
        Smallest relative reduction of the held-out squared error for an effect to be kept [-].
    window_s, rel_floor : float
        Mismatch windows: moving-average length [s] and practical significance floor as a
        fraction of the mean absolute measured power [-] (see :func:`locate.locate_mismatch`).
    max_scatter_rel : float
        Cap on the model's window-mean scatter used as the significance yardstick, as a
        fraction of the mean absolute measured power [-].
    max_energy_worsening_pct : float
        A candidate that makes the whole-recording energy error worse by more than this many
        percentage points is rejected (it trades energy for shape, explaining nothing) [%],
        unless its held-out gain reaches ``strong_gain``.
    strong_gain : float
        Held-out gain an additional effect needs once no significant mismatch remains [-].
    max_findings : int
        Most effects reported [-].

    Returns
    -------
    DiagnosisReport

    Raises
    ------
    InputError
        Unknown effect or vehicle, no usable measured channel, a recording too short for the
        cross-validation, or units that cannot be right (:func:`check_units`).
    """
    if isinstance(recording, (str, bytes)) or hasattr(recording, "__fspath__"):
        from fastsim_panel.recordings import load_recording

        recording = load_recording(recording)
    vehicle = _resolve_vehicle(vehicle, workbook)
    if simulate_fn is None:
        from fastsim_panel.engine import simulate as simulate_fn
    if effects is not None:
        unknown = sorted(set(effects) - set(EFFECT_NAMES))
        if unknown:
            raise InputError(Problem(f"unknown effect(s) {', '.join(unknown)}; known: {', '.join(EFFECT_NAMES)}"))
    chan = pick_channel(recording, vehicle, channel)
    attr = CHANNELS[chan]
    cycle = recording.to_cycle()
    measured_raw = np.asarray(recording.channels[chan], float)
    n = len(cycle.time_s)
    if len(measured_raw) != n:
        raise InputError(Problem(f"channel '{chan}' has {len(measured_raw)} samples but the speed trace has {n}"))
    finite = np.isfinite(measured_raw)
    if int(finite.sum()) < n_folds * block_s:
        raise InputError(Problem(f"only {int(finite.sum())} s of measured '{chan}': a diagnosis needs at least "
                                 f"{n_folds * block_s} s ({n_folds} cross-validation folds of {block_s} s blocks)",
                                 file=str(getattr(recording, "path", "") or "recording"), column=chan))
    measured_raw = np.where(finite, measured_raw, 0.0)
    base = dict(conditions or {})
    chans = recording.channels
    ambient = 22.0
    if "ambient_temp_c" in chans and np.isfinite(np.asarray(chans["ambient_temp_c"], float)).any():
        ambient = float(np.nanmean(np.asarray(chans["ambient_temp_c"], float)))

    def run_result(extra: dict):
        return simulate_fn(vehicle, cycle, **merge_conditions(base, extra))

    tau = 0.0

    def channel_of(res) -> np.ndarray:  # the simulated channel as the sensor sees it
        return compare.first_order_lag(np.asarray(getattr(res, attr), float), tau)

    def run(extra: dict) -> np.ndarray:
        return channel_of(run_result(extra))

    lag, tau = compare.estimate_sensor(measured_raw, run({}), max_lag_s)
    baseline_kw = run({})
    check_units(recording, chan, measured_raw, baseline_kw, np.asarray(cycle.speed_mps, float), vehicle.name)
    measured, valid, key_off = compare.align_measured(measured_raw, finite, lag, cycle.speed_mps, chan)
    residual = measured - baseline_kw
    sigma = locate.noise_sigma_kw(residual[valid])
    t = np.asarray(cycle.time_s, float)
    meas_v = np.where(valid, measured, baseline_kw)  # invalid seconds carry no residual

    # model scatter over minutes, estimated from this recording but capped at the accuracy of a
    # calibrated model (the Validation Report's 5.6 % on-road RMSE): a missing effect that
    # changes sign along the trip (grade) must not inflate the yardstick it is measured with
    scale = min(locate.window_scale_kw(meas_v - baseline_kw, window_s, valid),
                max_scatter_rel * float(np.mean(np.abs(meas_v[valid]))))

    def windows_of(pred):
        local = locate.locate_mismatch(t, meas_v, pred, sigma, window_s, rel_floor=rel_floor, scale_kw=scale)
        if local:
            return local
        whole = locate.global_mismatch(t, meas_v, pred, valid, scale, window_s)
        return [whole] if whole is not None else []

    mismatch = windows_of(baseline_kw)
    has_engine = vehicle.fc_max_power_kw > 0 and chan == "fuel_power_kw"
    names = list(effects) if effects is not None else list(EFFECT_NAMES)
    lib = [e for e in library() if e.name in names]
    thermal_ok = False
    thermal_base = None
    if has_engine and any(e.name == "cold_start" for e in lib):
        thermal_ok = thermal_warmup_available(simulate_fn, vehicle, cycle, base, attr)
        if thermal_ok and "thermal_params" not in base:
            try:
                from fastsim_panel.conditions import Conditions
                from fastsim_panel.thermal import resolve_param_set

                thermal_base = resolve_param_set(vehicle, Conditions(thermal=True))
            except (ImportError, InputError, KeyError):
                thermal_base = None
    ctx = FitContext(time_s=t, speed_mps=np.asarray(cycle.speed_mps, float), measured_kw=meas_v,
                     valid=valid, folds=locate.time_blocks(n, n_folds, block_s), n_folds=n_folds,
                     run=run, run_result=run_result, channel_of=channel_of, has_engine=has_engine,
                     ambient_temp_c=ambient, thermal_available=thermal_ok, thermal_base=thermal_base,
                     sensor_tau_s=float(tau))

    findings: list[Finding] = []
    candidates: list[dict] = []
    accepted: list[EffectFit] = []
    current: dict = {}
    current_pred = baseline_kw
    remaining = mismatch
    by_name = {e.name: e for e in lib}

    def combined(fits: list[EffectFit]) -> dict:
        out: dict = {}
        for f in fits:
            out = merge_conditions(out, f.conditions)
        return out

    def fit_jointly(eff, fits: list[EffectFit]) -> tuple[EffectFit, list[EffectFit], np.ndarray]:
        """Fit ``eff`` on top of ``fits``, refit each earlier effect given the others, refit ``eff``.

        One backfitting pass: an effect found first (e.g. an HVAC offset) may have absorbed part
        of the one found now (e.g. a headwind); refitting lets the pair share the residual.
        """
        cur = combined(fits)
        pred_cur = run(cur) if fits else baseline_kw
        new = eff.fit(ctx, cur, pred_cur)
        if not fits:
            return new, [], meas_v - pred_cur
        refit = list(fits)
        for i, old in enumerate(refit):
            others = combined([f for j, f in enumerate(refit) if j != i] + [new])
            refit[i] = by_name[old.effect].fit(ctx, others, run(others))
        cur = combined(refit)
        pred_cur = run(cur)
        new = eff.fit(ctx, cur, pred_cur)
        return new, refit, meas_v - pred_cur

    while (remaining or findings) and len(findings) < max_findings:
        # after a finding, the search goes on while a significant mismatch remains; once none
        # does, a further effect must clear the stricter ``strong_gain`` to be kept
        need = min_gain if remaining else strong_gain
        cur_err = meas_v - current_pred
        cur_lp = ctx.lowpass(cur_err)
        cur_fold = np.array([np.sum(cur_lp[valid & (ctx.folds == k)] ** 2) for k in range(n_folds)])
        cur_sse = float(cur_fold.sum())
        e_before = compare.energy_error_pct(meas_v[valid], current_pred[valid])
        step: list[tuple] = []
        for eff in lib:
            if any(f.effect == eff.name for f in accepted) or not eff.applicable(ctx):
                continue
            fit, refit, resid_others = fit_jointly(eff, accepted)
            gain = 1.0 - fit.cv_sse / cur_sse if cur_sse > 0 else 0.0
            n_better = int(np.sum(fit.fold_sse < cur_fold))
            ok, why = eff.plausible(fit, ctx, resid_others)
            e_after = compare.energy_error_pct(meas_v[valid], fit.predicted_kw[valid])
            # a strong held-out gain is itself the evidence: after a joint refit an earlier effect
            # (a grade profile's net climb) may give back energy it had absorbed from this one
            if ok and gain < strong_gain and abs(e_after) > abs(e_before) + max_energy_worsening_pct:
                ok, why = False, (f"would worsen the energy error from {e_before:+.1f} % to {e_after:+.1f} %: "
                                  "it does not explain the mismatch")
            candidates.append({"step": len(findings) + 1, "effect": eff.name,
                               "heldout_gain_pct": round(100 * gain, 2), "folds_improved": n_better,
                               "signature_ok": ok, "note": why,
                               "parameters": {k: v for k, v in fit.parameters.items() if k != "grade"}})
            if ok:
                step.append((gain * eff.rank_weight, gain, fit, n_better, refit, resid_others))
        if not step:
            break
        step.sort(key=lambda s: -s[0])
        _, gain, fit, n_better, refit, resid_others = step[0]
        if gain < need or n_better < int(np.ceil(0.6 * n_folds)):
            break
        explanation = by_name[fit.effect].explain(fit, ctx, resid_others)
        for finding, updated in zip(findings, refit, strict=True):  # parameters after the joint refit
            finding.parameters = updated.parameters
        accepted = refit + [fit]
        current = combined(accepted)
        current_pred = fit.predicted_kw
        m = _metrics(meas_v, current_pred, valid)
        findings.append(Finding(fit.effect, explanation, fit.parameters, m["rmse_kw"], m["energy_error_pct"],
                                round(100 * gain, 2)))
        remaining = windows_of(current_pred)
    unexplained = bool(remaining)
    return DiagnosisReport(
        vehicle=vehicle.name, channel=chan, lag_s=int(lag), sensor_tau_s=tau, noise_kw=round(sigma, 4),
        baseline=_metrics(meas_v, baseline_kw, valid), final=_metrics(meas_v, current_pred, valid),
        mismatch=mismatch, remaining=remaining, findings=findings, unexplained=unexplained,
        key_off_s=int(key_off.sum()),
        candidates=candidates, time_s=t, measured_kw=meas_v, baseline_kw=baseline_kw,
        final_kw=current_pred, final_conditions=current)
