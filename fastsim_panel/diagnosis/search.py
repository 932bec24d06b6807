"""The diagnosis: which physics is missing from the model of a recording.

The search, step by step (the layout of its JSON report is
:meth:`~fastsim_panel.diagnosis.report.DiagnosisReport.to_dict`):

1. **prepare** (:func:`.prepare.prepare_trip`): simulate the recording's speed trace with the
   vehicle (base conditions); estimate and remove the sensor delay of the measured channel
   (cross-correlation) and apply its time constant; keep the seconds that can be compared;
2. **locate** (:func:`locate_mismatch`): residual r(t) = measured - simulated; noise level from
   its first differences; mismatch windows where the moving-average residual is significant,
   with their excess energy;
3. **screen** (:meth:`TripSearch.screen`): the registered effects (:mod:`.registry`) the
   context, the ``effects`` option and the recording allow;
4. **fit and score** (:meth:`TripSearch.score`): each candidate is fitted by re-simulating with
   the effect modelled through the engine's run conditions, on top of the effects found so far
   (refitted jointly with it), and scored on held-out time blocks (k-fold cross-validation over
   interleaved blocks) by its held-out log-likelihood gain (:func:`.evidence.heldout_evidence`;
   an effect's gain on separate data added, an HVAC load's standstill seconds); a fit on a bound
   of its search range or outside its physical range, or without its physical signature, is no
   evidence, nor is a gain that is no longer "positive" once the one time block supporting it
   most is left out (:func:`.evidence.one_block_evidence`: a transient, not a property of the
   trip), nor one that worsens the energy error without strong evidence;
5. **accept** (:meth:`TripSearch.accept`): a candidate is found when its gain is "strong"
   (``min_evidence``), listed as possible when only "positive" (``possible_evidence``); of the
   found ones the best on the evidence all share (the smoothed residual) is kept; every earlier
   finding takes its parameters from the joint refit; repeat while a significant mismatch remains;
6. **report** (:meth:`TripSearch.report`): ``unexplained`` when a significant mismatch remains
   that no effect explains.

Several recordings of one vehicle (:func:`diagnose` with a list) first fit the vehicle-level
corrections across them (:mod:`.vehicle_level`), then search each recording with the corrected
vehicle.  Thresholds, grids and switches are :class:`.settings.DiagnosisSettings`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from fastsim_panel import compare
from fastsim_panel.calibration import find_vehicle
from fastsim_panel.diagnosis import locate, registry
from fastsim_panel.diagnosis.context import EffectFit, FitContext, merge_conditions
from fastsim_panel.diagnosis.effects.base import Effect
from fastsim_panel.diagnosis.explain import channels_report, confidence, legend, null_in_interval, residual_scaling
from fastsim_panel.diagnosis.evidence import (
    effective_n,
    heldout_evidence,
    one_block_evidence,
    parameter_interval,
)
from fastsim_panel.diagnosis.prepare import PreparedTrip, load, prepare_trip, simulate_many_fn
from fastsim_panel.diagnosis.report import DiagnosisReport, Finding, VehicleDiagnosisReport
from fastsim_panel.diagnosis.settings import DEFAULT_SETTINGS, DiagnosisSettings
from fastsim_panel.diagnosis.vehicle_level import (
    CONFOUNDED_TRIP_EFFECTS,
    ONE_RECORDING_NOTE,
    TELL_APART_NOTE,
    abstained_trip_effects,
    corrected_vehicle,
    fit_vehicle_level,
    is_calibrated,
    vehicle_findings,
)
from fastsim_panel.errors import InputError, Problem


@dataclass
class Candidate:
    """One effect fitted and scored on top of the current model (step 4).

    Parameters
    ----------
    effect : Effect
        The effect.
    fit : EffectFit
        Its fit (on top of the earlier findings, refitted jointly).
    evidence : dict
        Its :func:`.evidence.heldout_evidence` (``loglik_gain`` [-], ``n_eff`` [-], ...).
    gain : float
        Cut of the held-out squared error of the smoothed residual [-].
    refit : list of EffectFit
        The earlier findings refitted with this one.
    residual_kw : ndarray
        Residual of the current model with the earlier findings refitted [kW] (what it explains).
    ok : bool
        It passed every check (signature, energy, one block).
    why : str
        What was checked, or why it failed.
    """

    effect: Effect
    fit: EffectFit
    evidence: dict
    gain: float
    refit: list
    residual_kw: np.ndarray
    ok: bool = True
    why: str = ""

    @property
    def loglik_gain(self) -> float:
        """All its held-out evidence [-]."""
        return self.evidence["loglik_gain"]

    @property
    def shared_loglik_gain(self) -> float:
        """Its held-out evidence on the data every candidate shares, the smoothed residual [-]."""
        return self.evidence.get("shape_loglik_gain", self.evidence["loglik_gain"])


def evidence_summary(eff: Effect, ev: dict) -> dict:
    """A finding's ``evidence``: its signature and held-out gains, rounded for the report.

    Parameters
    ----------
    eff : Effect
        The effect (its signature and separate-evidence keys).
    ev : dict
        Its :func:`.evidence.heldout_evidence`.

    Returns
    -------
    dict
    """
    out = {"signature": eff.signature, "heldout_loglik_gain": round(ev["loglik_gain"], 2),
           "n_eff": round(ev["n_eff"], 1)}
    for key in ("shape_loglik_gain", *eff.separate_evidence):
        if key in ev:
            out[key] = round(ev[key], 2)
    return out


def possible_entry(c: Candidate, settings: DiagnosisSettings, why: str = "") -> dict:
    """A weakly supported candidate as listed in the report's ``possible``.

    Parameters
    ----------
    c : Candidate
        The candidate.
    settings : DiagnosisSettings
        The thresholds of its confidence words.
    why : str, optional
        Why it is not found although its evidence is strong (its interval includes no effect).

    Returns
    -------
    dict
        ``effect``, ``parameters``, ``interval``, ``evidence``, ``confidence``,
        ``heldout_gain_pct`` [%], ``note``.
    """
    return {"effect": c.fit.effect, "parameters": Effect.reported_parameters(c.fit.parameters),
            "interval": parameter_interval(c.fit), "evidence": evidence_summary(c.effect, c.evidence),
            "confidence": confidence(c.loglik_gain, settings), "heldout_gain_pct": round(100 * c.gain, 2),
            "note": f"{why}: possible, not found" if why else "some held-out support, too weak to count as found"}


def _metrics(measured, simulated, valid) -> dict:
    m = compare.fit_metrics(measured, simulated, valid)
    return {"rmse_kw": m["rmse_kw"], "energy_error_pct": m["energy_error_pct"]}


def _combined(fits: list[EffectFit]) -> dict:
    out: dict = {}
    for f in fits:
        out = merge_conditions(out, f.conditions)
    return out


@dataclass
class Mismatch:
    """Step 2: the noise level and the significance yardstick of one recording's residual.

    Parameters
    ----------
    time_s : ndarray
        Time [s].
    measured_kw : ndarray
        Measured channel, invalid seconds carrying the baseline [kW].
    valid : ndarray of bool
        Seconds compared.
    sigma_kw : float
        Noise level of the baseline residual [kW].
    scale_kw : float
        Model scatter over minutes [kW]: the yardstick of a window's significance.
    settings : DiagnosisSettings
        Window length and significance floor.
    """

    time_s: np.ndarray
    measured_kw: np.ndarray
    valid: np.ndarray
    sigma_kw: float
    scale_kw: float
    settings: DiagnosisSettings

    def windows(self, predicted_kw: np.ndarray) -> list:
        """Significant mismatch windows of ``measured - predicted`` (or one for the whole trip).

        Parameters
        ----------
        predicted_kw : ndarray
            The model's channel [kW].

        Returns
        -------
        list of MismatchWindow
        """
        s = self.settings
        local = locate.locate_mismatch(self.time_s, self.measured_kw, predicted_kw, self.sigma_kw, s.window_s,
                                       rel_floor=s.rel_floor, scale_kw=self.scale_kw)
        if local:
            return local
        whole = locate.global_mismatch(self.time_s, self.measured_kw, predicted_kw, self.valid, self.scale_kw,
                                       s.window_s)
        return [whole] if whole is not None else []


def locate_mismatch(prep: PreparedTrip) -> Mismatch:
    """Step 2: noise level and yardstick of the baseline residual (:class:`Mismatch`).

    The model scatter over minutes is estimated from this recording but capped at the accuracy of
    a calibrated model (``max_scatter_rel``): a missing effect that changes sign along the trip
    (grade) must not inflate the yardstick it is measured with.

    Parameters
    ----------
    prep : PreparedTrip
        The prepared recording.

    Returns
    -------
    Mismatch
    """
    s = prep.settings
    valid, meas_v = prep.valid, prep.measured_kw
    residual = meas_v - prep.baseline_kw
    sigma = locate.noise_sigma_kw(residual[valid])
    scale = min(locate.window_scale_kw(meas_v - prep.baseline_kw, s.window_s, valid),
                s.max_scatter_rel * float(np.mean(np.abs(meas_v[valid]))))
    return Mismatch(np.asarray(prep.cycle.time_s, float), meas_v, valid, sigma, scale, s)


def fit_context(prep: PreparedTrip) -> FitContext:
    """The :class:`FitContext` every effect fits itself in, for one prepared recording.

    Parameters
    ----------
    prep : PreparedTrip
        The prepared recording.

    Returns
    -------
    FitContext
        With the recording's effective sample size set.
    """
    s, sims, cycle = prep.settings, prep.sims, prep.cycle
    ctx = FitContext(time_s=np.asarray(cycle.time_s, float), speed_mps=np.asarray(cycle.speed_mps, float),
                     measured_kw=prep.measured_kw, valid=prep.valid,
                     folds=locate.time_blocks(len(cycle.time_s), s.n_folds, s.block_s), n_folds=s.n_folds,
                     run=sims.run, run_result=sims.result, channel_of=sims.channel_of,
                     has_engine=prep.vehicle.fc_max_power_kw > 0 and prep.channel == "fuel_power_kw",
                     ambient_temp_c=prep.ambient_c, score_window_s=s.score_window_s,
                     sensor_tau_s=float(prep.tau_s),
                     run_result_many=sims.results_many if sims.batch_many is not None else None,
                     settings=s, vehicle=prep.vehicle, cycle=cycle, simulate_fn=sims.simulate_fn,
                     base_conditions=prep.base, channel_attr=prep.attr)
    ctx.n_eff = effective_n(prep.measured_kw - prep.baseline_kw, prep.valid, ctx.score_window_s,
                            prep.source_step_s)
    return ctx


class TripSearch:
    """Steps 3 to 6 of the diagnosis of one prepared recording (see the module notes).

    Parameters
    ----------
    prep : PreparedTrip
        The recording (step 1).
    effects : list of str, optional
        Restrict the candidates to these registered effects.
    """

    def __init__(self, prep: PreparedTrip, effects: list[str] | None = None):
        self.prep, self.settings = prep, prep.settings
        self.mismatch = locate_mismatch(prep)
        self.ctx = fit_context(prep)
        self.library = self.screen(effects)
        self.by_name = {e.name: e for e in self.library}
        self.findings: list[Finding] = []
        self.candidates: list[dict] = []
        self.possible: list[dict] = []
        self.accepted: list[EffectFit] = []
        self.current: dict = {}
        self.current_pred = prep.baseline_kw

    # ------------------------------------------------------------------ step 3: screen

    def screen(self, effects: list[str] | None) -> list[Effect]:
        """The registered effects this recording may name (``effects``, less the context's
        exclusions), each prepared once (:meth:`Effect.prepare`).

        Parameters
        ----------
        effects : list of str or None
            Names to restrict the candidates to (``None``: every registered effect).

        Returns
        -------
        list of Effect
        """
        names = list(effects) if effects is not None else list(registry.names())
        excluded = self.prep.context["excluded_effects"]
        lib = [e for e in registry.registered() if e.name in names and e.name not in excluded]
        for eff in lib:
            eff.prepare(self.ctx)
        return lib

    # ------------------------------------------------------------------ step 4: fit and score

    def fit_effect(self, eff: Effect, cur: dict, pred_cur: np.ndarray, cur_sse: float | None = None) -> EffectFit:
        """Fit ``eff`` on top of ``cur`` and run its second stage (:meth:`Effect.after_fit`).

        With ``cur_sse`` (the candidate's last fit, scored against the current model's held-out
        SSE) and ``coarse_weak_candidates``, a fit whose evidence cannot reach any threshold is
        left unrefined (:attr:`FitContext.coarse_above_sse`).

        Parameters
        ----------
        eff : Effect
            The effect.
        cur : dict
            Run conditions of the model it is fitted on.
        pred_cur : ndarray
            That model's channel [kW].
        cur_sse : float, optional
            Held-out squared error of the current model [kW^2 s].

        Returns
        -------
        EffectFit
        """
        ctx, s = self.ctx, self.settings
        if (s.coarse_weak_candidates and eff.evidence_is_heldout_sse and cur_sse is not None and cur_sse > 0
                and ctx.n_eff > 0):
            ctx.coarse_above_sse = cur_sse * float(np.exp(-2.0 * s.least_evidence / ctx.n_eff)) * (1.0 + 1e-9)
        try:
            fit = eff.fit(ctx, cur, pred_cur)
        finally:
            ctx.coarse_above_sse = None
        return eff.after_fit(fit, ctx, cur, pred_cur)

    def fit_jointly(self, eff: Effect, fits: list[EffectFit], cur_sse: float):
        """Fit ``eff`` on top of ``fits``, refit each earlier effect given the others, refit ``eff``.

        One backfitting pass: an effect found first (e.g. an HVAC offset) may have absorbed part
        of the one found now (e.g. a headwind); refitting lets the pair share the residual.

        Parameters
        ----------
        eff : Effect
            The candidate.
        fits : list of EffectFit
            The findings so far.
        cur_sse : float
            Held-out squared error of the current model [kW^2 s], against which the last fit of
            ``eff`` is scored.

        Returns
        -------
        tuple
            ``(fit, refitted earlier fits, residual of the earlier ones refitted [kW])``.
        """
        run, meas_v = self.ctx.run, self.prep.measured_kw
        cur = _combined(fits)
        pred_cur = run(cur) if fits else self.prep.baseline_kw
        new = self.fit_effect(eff, cur, pred_cur, cur_sse if not fits else None)
        if not fits:
            return new, [], meas_v - pred_cur
        refit = list(fits)
        for i, old in enumerate(refit):
            others = _combined([f for j, f in enumerate(refit) if j != i] + [new])
            refit[i] = self.fit_effect(self.by_name[old.effect], others, run(others))
        cur = _combined(refit)
        pred_cur = run(cur)
        new = self.fit_effect(eff, cur, pred_cur, cur_sse)
        return new, refit, meas_v - pred_cur

    def score(self, eff: Effect, fits: list[EffectFit], base: dict, step_no: int, rows: list | None) -> Candidate:
        """Fit ``eff`` jointly with ``fits`` and check its evidence against the current model.

        ``base``: the current model's smoothed squared residual ``cur_sq``, fold SSEs ``cur_fold``,
        their sum ``cur_sse`` and energy error ``e_before`` [%].  Appends the candidate's row to
        ``rows`` (the candidate table) when given.

        Parameters
        ----------
        eff : Effect
            The candidate.
        fits : list of EffectFit
            The findings so far.
        base : dict
            The current model's scores (see above).
        step_no : int
            Step of the search [-] (for the table).
        rows : list or None
            The candidate table.

        Returns
        -------
        Candidate
        """
        ctx, s = self.ctx, self.settings
        meas_v, valid = self.prep.measured_kw, self.prep.valid
        cur_sse = base["cur_sse"]
        fit, refit, resid_others = self.fit_jointly(eff, fits, cur_sse)
        gain = 1.0 - fit.cv_sse / cur_sse if cur_sse > 0 else 0.0
        ev = heldout_evidence(cur_sse, fit, ctx, eff.separate_evidence, eff.evidence_key)
        ok, why = eff.plausible(fit, ctx, resid_others)
        e_before = base["e_before"]
        e_after = compare.energy_error_pct(meas_v[valid], fit.predicted_kw[valid])
        # strong held-out evidence is itself the evidence: after a joint refit an earlier effect
        # (a grade profile's net climb) may give back energy it had absorbed from this one
        if ok and ev["loglik_gain"] < s.strong_evidence and abs(e_after) > abs(e_before) + s.max_energy_worsening_pct:
            ok, why = False, (f"would worsen the energy error from {e_before:+.1f} % to {e_after:+.1f} %: "
                              "it does not explain the mismatch")
        drop1 = one_block_evidence(base["cur_sq"], fit, ev, ctx, s.block_s, eff.separate_evidence)
        if ok and drop1 < s.possible_evidence:
            ok, why = False, (f"its held-out evidence rests on one {s.block_s} s block: {drop1:+.2f} without "
                              "it (a transient the effect does not describe)")
        if rows is not None:
            shown = {k: v for k, v in eff.reported_parameters(fit.parameters).items()
                     if k not in eff.descriptive_parameters}
            row = {"step": step_no, "effect": eff.name, "heldout_gain_pct": round(100 * gain, 2),
                   "folds_improved": int(np.sum(fit.fold_sse < base["cur_fold"])),
                   "heldout_loglik_gain": round(ev["loglik_gain"], 2), "n_eff": round(ev["n_eff"], 1),
                   "signature_ok": ok, "note": why, "parameters": shown}
            for key in eff.separate_evidence:
                if key in ev:
                    row[key] = round(ev[key], 2)
            row["loglik_gain_without_best_block"] = round(drop1, 2)
            rows.append(row)
        return Candidate(eff, fit, ev, gain, refit, resid_others, ok, why)

    def evaluate(self, fits: list[EffectFit], pred: np.ndarray, step_no: int, rows: list | None) -> list[Candidate]:
        """Every candidate not yet found, scored against ``pred``; the acceptable ones, best first.

        Parameters
        ----------
        fits : list of EffectFit
            The findings so far.
        pred : ndarray
            The current model's channel [kW].
        step_no : int
            Step of the search [-].
        rows : list or None
            The candidate table (rows appended).

        Returns
        -------
        list of Candidate
        """
        ctx, meas_v, valid = self.ctx, self.prep.measured_kw, self.prep.valid
        cur_lp = ctx.lowpass(meas_v - pred)
        cur_fold = np.array([np.sum(cur_lp[valid & (ctx.folds == k)] ** 2) for k in range(ctx.n_folds)])
        base = {"cur_sq": cur_lp ** 2, "cur_fold": cur_fold, "cur_sse": float(cur_fold.sum()),
                "e_before": compare.energy_error_pct(meas_v[valid], pred[valid])}
        out = []
        for eff in self.library:
            if any(f.effect == eff.name for f in fits) or not eff.applicable(ctx):
                continue
            cand = self.score(eff, fits, base, step_no, rows)
            if cand.ok:
                out.append(cand)
        out.sort(key=lambda c: -c.loglik_gain)
        return out

    # ------------------------------------------------------------------ step 5: accept

    def null_reason(self, cand: Candidate) -> str:
        """Why a candidate cannot be found although its evidence is strong ('' if it can).

        Its 95 % interval, or that of an earlier finding refitted with it, includes the value of
        no effect.

        Parameters
        ----------
        cand : Candidate
            The candidate.

        Returns
        -------
        str
        """
        why = null_in_interval(cand.effect, parameter_interval(cand.fit))
        for old in cand.refit:
            why = why or null_in_interval(self.by_name[old.effect], parameter_interval(old))
        return why

    def accept(self, cand: Candidate) -> None:
        """Keep ``cand`` as a finding; the earlier findings take their jointly refitted parameters.

        Parameters
        ----------
        cand : Candidate
            The candidate kept.
        """
        fit = cand.fit
        explanation = cand.effect.finding_text(fit, self.ctx, cand.residual_kw)
        energy_kwh = cand.effect.energy_kwh(fit, self.ctx)
        for finding, updated in zip(self.findings, cand.refit, strict=True):
            finding.parameters = updated.parameters
            finding.interval = parameter_interval(updated)
        self.accepted = cand.refit + [fit]
        self.current = _combined(self.accepted)
        self.current_pred = fit.predicted_kw
        m = _metrics(self.prep.measured_kw, self.current_pred, self.prep.valid)
        self.findings.append(Finding(fit.effect, explanation, fit.parameters, m["rmse_kw"], m["energy_error_pct"],
                                     round(100 * cand.gain, 2), evidence=evidence_summary(cand.effect, cand.evidence),
                                     interval=parameter_interval(fit),
                                     confidence=confidence(cand.loglik_gain, self.settings),
                                     energy_kwh=round(energy_kwh, 3) if np.isfinite(energy_kwh) else None))

    def run(self) -> DiagnosisReport:
        """Search while a significant mismatch remains (steps 4 and 5), then report (step 6)."""
        s = self.settings
        remaining = self.mismatch.windows(self.prep.baseline_kw)
        baseline_windows = remaining
        while (remaining or self.findings) and len(self.findings) < s.max_findings:
            # after a finding, the search goes on while a significant mismatch remains; once none
            # does, a further effect must clear the stricter ``strong_evidence`` to be kept
            need = s.min_evidence if remaining else s.strong_evidence
            step = self.evaluate(self.accepted, self.current_pred, len(self.findings) + 1, self.candidates)
            found = [c for c in step if c.loglik_gain >= need]
            # nothing is found whose interval includes "no effect": it is possible, with the reason
            demoted = {c.effect.name: why for c in found if (why := self.null_reason(c))}
            found = [c for c in found if c.effect.name not in demoted]
            if not found:
                # what has some held-out support but not enough: reported as possible, not found
                self.possible = [possible_entry(c, s, demoted.get(c.effect.name, "")) for c in step
                                 if c.loglik_gain >= s.possible_evidence]
                break
            # an effect is found on all its evidence, but the found ones are ranked on the data they
            # share, the smoothed residual of every second: an effect with data of its own (an HVAC
            # load's standstill seconds) would otherwise be favoured for being tested on more data
            found.sort(key=lambda c: -c.shared_loglik_gain)
            self.accept(found[0])
            remaining = self.mismatch.windows(self.current_pred)
        return self.report(baseline_windows, remaining)

    # ------------------------------------------------------------------ step 6: report

    def finding_energies(self) -> None:
        """Each finding's share of the measured trip energy [%] (``energy_pct``), from its energy
        [kWh] when accepted (:meth:`Effect.energy_kwh`, the figure its explanation states)."""
        meas_v, valid = self.prep.measured_kw, self.prep.valid
        trip_kwh = float(np.sum(meas_v[valid])) / 3600.0
        for finding in self.findings:
            if finding.energy_kwh is not None and trip_kwh:
                finding.energy_pct = round(100.0 * finding.energy_kwh / abs(trip_kwh), 2)

    def report(self, mismatch: list, remaining: list) -> DiagnosisReport:
        """The :class:`DiagnosisReport` of the search.

        Parameters
        ----------
        mismatch : list of MismatchWindow
            Significant windows of the baseline residual.
        remaining : list of MismatchWindow
            Those left after the findings.

        Returns
        -------
        DiagnosisReport
        """
        prep, meas_v, valid = self.prep, self.prep.measured_kw, self.prep.valid
        self.finding_energies()
        scaling = residual_scaling(self.mismatch.time_s, self.ctx.speed_mps, meas_v - self.current_pred, valid)
        return DiagnosisReport(
            vehicle=prep.vehicle.name, channel=prep.channel, lag_s=int(prep.lag_s), sensor_tau_s=prep.tau_s,
            noise_kw=round(self.mismatch.sigma_kw, 4), baseline=_metrics(meas_v, prep.baseline_kw, valid),
            final=_metrics(meas_v, self.current_pred, valid), mismatch=mismatch, remaining=remaining,
            findings=self.findings, unexplained=bool(remaining), key_off_s=int(prep.key_off.sum()),
            candidates=self.candidates, possible=self.possible, context=prep.context, time_s=self.mismatch.time_s,
            measured_kw=meas_v, baseline_kw=prep.baseline_kw, final_kw=self.current_pred,
            final_conditions=self.current, channels=channels_report(prep.recording, prep.channel),
            remaining_scaling=scaling, legend=legend(self.settings),
            trip_energy_kwh=round(float(np.sum(meas_v[valid])) / 3600.0, 4))


def _check_effects(effects) -> None:
    if effects is not None:
        known = registry.names()
        unknown = sorted(set(effects) - set(known))
        if unknown:
            raise InputError(Problem(f"unknown effect(s) {', '.join(unknown)}; known: {', '.join(known)}"))


def diagnose_prepared(prep: PreparedTrip, effects: list[str] | None = None) -> DiagnosisReport:
    """Steps 2 to 6 on a prepared recording (:class:`TripSearch`).

    Parameters
    ----------
    prep : PreparedTrip
        The prepared recording.
    effects : list of str, optional
        Restrict the candidates.

    Returns
    -------
    DiagnosisReport
    """
    return TripSearch(prep, effects).run()


def _resolve_vehicle(vehicle, workbook):
    return vehicle if not isinstance(vehicle, str) else find_vehicle(vehicle, workbook)


def diagnose(recording, vehicle, *, workbook=None, simulate_fn: Callable | None = None,
             settings: DiagnosisSettings | None = None, channel: str | None = None,
             conditions: dict | None = None, effects: list[str] | None = None, context: str | None = None,
             ambient_c: float | None = None, altitude_m: float | None = None, **options):
    """Diagnose which physics is missing from the model of one recording, or of several of one vehicle.

    With one recording (not a list), the trip search (see the module notes); a vehicle-level
    correction the recording supports is listed in ``possible`` with ``level="vehicle"``: one
    recording cannot tell an efficiency error from a trip load.

    With a list of recordings of one vehicle, the vehicle-level parameters (``powertrain_efficiency``:
    the engine or motor map scale; ``base_load``: constant accessory power [kW]; ``road_load``,
    ``vehicle_mass``, ``aero_drag``: rolling resistance, test mass and drag) are fitted once,
    jointly across all of them (shared parameters, per-recording accessory excess;
    :func:`.vehicle_level.fit_vehicle_level`), the found ones applied to the vehicle, and each
    recording diagnosed with the corrected vehicle for its trip-level effects.

    Parameters
    ----------
    recording : Recording, path, or list of these
        Recordings (:func:`fastsim_panel.recordings.load_recording`: 1 Hz speed [m/s] and measured
        energy channel [kW]) or their file paths.
    vehicle : Vehicle or str
        The vehicle, or its name in ``workbook`` (or in the bundled calibrated vehicles,
        :func:`fastsim_panel.calibration.find_vehicle`).
    workbook : path, optional
        Workbook to look the vehicle name up in (default: the bundled one).
    simulate_fn : callable, optional
        ``simulate_fn(vehicle, cycle, **conditions) -> SimResult``; default
        :func:`fastsim_panel.engine.simulate` (candidate grids through its batch kernel).
    settings : DiagnosisSettings, optional
        Thresholds, grids, fold design and switches (default :data:`.settings.DEFAULT_SETTINGS`).
    channel : str, optional
        ``"fuel_power_kw"`` [kW] or ``"battery_power_kw"`` [kW]; default from the powertrain
        (:func:`fastsim_panel.compare.pick_channel`).
    conditions : dict, optional
        Known run conditions applied to every simulation (e.g. a recorded ``grade`` [-] or
        ``aux_kw`` [kW]; see :class:`fastsim_panel.conditions.Conditions`).
    effects : list of str, optional
        Restrict the candidates (default: every registered effect, :func:`.registry.names`).
    context : str, optional
        ``"road"`` or ``"dyno"``; default ``"dyno"`` for an Argonne D3 (chassis dynamometer)
        recording, else ``"road"``.  A dynamometer test has no road grade, no wind, laboratory
        air and a controlled cell climate: those candidates (each effect's ``contexts``) are never tried.
    ambient_c, altitude_m : float, optional
        Known ambient temperature [degC] and altitude [m] of a road recording: the air density
        follows (:func:`fastsim_panel.thermal.ambient.air_density_kg_per_m3`) and is not fitted.
    **options
        Fields of :class:`DiagnosisSettings` replacing those of ``settings`` (``min_evidence``,
        ``n_folds``, ...).

    Returns
    -------
    DiagnosisReport
        For one recording.
    VehicleDiagnosisReport
        For a list of recordings.

    Raises
    ------
    InputError
        Unknown effect, option or vehicle, no usable measured channel, a recording too short for
        the cross-validation, or units that cannot be right (:func:`.prepare.check_units`).
    """
    s = (settings or DEFAULT_SETTINGS).with_options(**options)
    prep_opts = dict(simulate_fn=simulate_fn, channel=channel, conditions=conditions, context=context,
                     ambient_c=ambient_c, altitude_m=altitude_m)
    # the fits are many small linear-algebra calls: one BLAS thread is several times faster than
    # BLAS's own threads competing with numba's and other processes (benchmarks/diagnose_many.md)
    with _blas_controller().limit(limits=1, user_api="blas"):
        vehicle = _resolve_vehicle(vehicle, workbook)
        if not isinstance(recording, (list, tuple)):
            return _diagnose_one(load(recording), vehicle, s, effects, prep_opts)
        return _diagnose_many(recording, vehicle, s, effects, prep_opts)


_BLAS: list = []  # [(len(sys.modules) when found, ThreadpoolController)]


def _blas_controller():
    """The process's ``threadpoolctl.ThreadpoolController``, found again after new imports.

    Finding the loaded BLAS libraries takes a few milliseconds of CPU on every
    ``threadpool_limits`` call; they are loaded by importing extension modules, so the
    controller is kept until ``sys.modules`` grows.
    """
    import sys

    from threadpoolctl import ThreadpoolController

    if not _BLAS or _BLAS[0][0] != len(sys.modules):
        _BLAS[:] = [(len(sys.modules), ThreadpoolController())]
    return _BLAS[0][1]


def _diagnose_one(rec, vehicle, s: DiagnosisSettings, effects, prep_opts: dict) -> DiagnosisReport:
    """One recording: the trip search, and the vehicle-level corrections it supports as possible.

    With a vehicle not known to be calibrated (:func:`.vehicle_level.is_calibrated`, or
    ``vehicle_calibrated``), a trip effect the vehicle's own error explains as well
    (:func:`.vehicle_level.abstained_trip_effects`) is not named: the recording is searched again
    without it and it is listed as possible, with what would tell the two apart.
    """
    _check_effects(effects)
    prep = prepare_trip(rec, vehicle, s, **prep_opts)
    report = diagnose_prepared(prep, effects)
    try:
        vfit = fit_vehicle_level(vehicle, [prep.trip_data()], simulate_many_fn(prep_opts["simulate_fn"]),
                                 window_s=prep.settings.score_window_s, n_folds=s.n_folds)
    except (InputError, ValueError):
        return report
    _, possible = vehicle_findings(vehicle, vfit, s.min_evidence, s.possible_evidence, 1)
    calibrated = is_calibrated(vehicle) if s.vehicle_calibrated is None else s.vehicle_calibrated
    left_out: list = []
    # searched again without what was left out, another confounded effect may take its place
    for _ in range(len(CONFOUNDED_TRIP_EFFECTS)):
        new = abstained_trip_effects(vfit, report.findings, s.possible_evidence) if not calibrated else []
        if not new:
            break
        left_out += new
        names = {f.effect for f in left_out}
        report = diagnose_prepared(prep, [e for e in (effects or registry.names()) if e not in names])
    if left_out:
        why = (f"the vehicle's own error explains this recording as well (held-out gain {vfit.total_evidence:+.1f} "
               "over the vehicle as given): not named; " + TELL_APART_NOTE)
        report.possible = list(report.possible) + [
            {"effect": f.effect, "parameters": f.parameters, "interval": f.interval, "evidence": f.evidence,
             "note": why, "confidence": confidence(f.evidence.get("loglik_gain", float("nan")), s)}
            for f in left_out]
    note = ONE_RECORDING_NOTE + "; " + TELL_APART_NOTE
    report.possible = list(report.possible) + [
        dict(p, note=note, confidence=confidence(p["evidence"]["heldout_loglik_gain"], s)) for p in possible]
    return report


def _diagnose_many(recordings, vehicle, s: DiagnosisSettings, effects, prep_opts: dict) -> VehicleDiagnosisReport:
    """Several recordings: the shared vehicle-level fit, then each trip searched with the corrected vehicle.

    The corrected vehicle simulates each recording anew (its baseline differs), so each is
    prepared once for the shared fit and once more for its own search.
    """
    if not recordings:
        raise InputError(Problem("no recordings to diagnose"))
    _check_effects(effects)
    recs = [load(r) for r in recordings]
    preps = [prepare_trip(r, vehicle, s, **prep_opts) for r in recs]
    trips = [p.trip_data() for p in preps]
    graded = _graded_trips(preps, trips, s, effects)
    vfit = fit_vehicle_level(vehicle, trips, simulate_many_fn(prep_opts["simulate_fn"]),
                             window_s=max(p.settings.score_window_s for p in preps), n_folds=s.n_folds,
                             min_evidence=s.min_evidence)
    # the recordings the shared fit rests on (those a road grade dominates left out)
    found, possible = vehicle_findings(vehicle, vfit, s.min_evidence, s.possible_evidence,
                                       sum(tr.in_fit for tr in trips))
    fixed = corrected_vehicle(vehicle, vfit, {f[0] for f in found})
    reports = [diagnose_prepared(prepare_trip(r, fixed, s, **prep_opts), effects) for r in recs]
    pooled_before = _pooled_energy_error(trips, vfit)
    meas = sum(float(np.sum(r.measured_kw)) for r in reports)
    sim = sum(float(np.sum(r.baseline_kw)) for r in reports)
    pooled_after = 100.0 * (meas - sim) / abs(meas) if meas else 0.0
    rmse_after = float(np.sqrt(np.mean(np.concatenate([(r.measured_kw - r.baseline_kw) ** 2 for r in reports]))))
    findings = [Finding(eff, text, params, round(rmse_after, 4), round(pooled_after, 3), 0.0,
                        evidence=evidence, interval=interval, level="vehicle",
                        confidence=confidence(evidence["heldout_loglik_gain"], s))
                for eff, params, interval, evidence, text in found]
    _vehicle_energies(findings, trips, vfit, reports)
    if len(recs) == 1:
        possible = [dict(p, note=ONE_RECORDING_NOTE) for p in possible]
    possible = [dict(p, confidence=confidence(p["evidence"]["heldout_loglik_gain"], s)) for p in possible]
    fit = {"scale_name": vfit.scale_name, "scale": vfit.scale, "scale_interval": vfit.scale_interval,
           "scale_loglik_gain": vfit.scale_evidence, "scale_at_edge": vfit.scale_at_edge,
           "base_load_kw": vfit.base_load_kw, "base_load_interval": vfit.base_load_interval,
           "base_load_loglik_gain": vfit.base_load_evidence, "terms": vfit.terms,
           "vehicle_loglik_gain": vfit.total_evidence,
           "energy_error_pct_before": round(pooled_before, 3), "energy_error_pct_after": round(pooled_after, 3),
           "left_out_of_fit": graded,
           "per_recording": [dict(pt, energy_error_pct_after=r.baseline["energy_error_pct"])
                             for pt, r in zip(vfit.per_trip, reports, strict=True)]}
    return VehicleDiagnosisReport(vehicle.name, fixed, findings, possible, reports, fit, legend=legend(s))


def _graded_trips(preps: list, trips: list, s: DiagnosisSettings, effects) -> list:
    """The coarse logs a road grade dominates, left out of the shared fit (``TripData.in_fit`` cleared).

    The shared fit has no term for a road's grade: on a recording that climbs or descends it
    takes the climb's power for the vehicle's (a less efficient motor on the way up, a more
    efficient one, or less drag, on the way down).  On a 1 s recording the accelerations and
    stops in between tell the two apart (a climb does not change how traction and regeneration
    power relate within a stop); a coarse log's rows, seconds apart, smear those and leave the
    climb's energy.  So each coarse log (``PreparedTrip.source_step_s`` > 1) is searched for a
    road grade alone with the vehicle as given; one where it is found (strong held-out evidence,
    every check passed) tells the vehicle's error only through the grade the search fitted,
    which has taken it in.  When every recording would be left out, all are kept.  With the
    settings' ``vehicle_fit_without_grade_trips`` off, none is left out.

    Parameters
    ----------
    preps : list of PreparedTrip
        The recordings prepared with the vehicle as given.
    trips : list of TripData
        Their :meth:`PreparedTrip.trip_data` (``in_fit`` set here).
    s : DiagnosisSettings
        The settings.
    effects : list of str or None
        The candidates allowed (no road grade among them: none is left out).

    Returns
    -------
    list of str
        Names of the recordings left out.
    """
    if not s.vehicle_fit_without_grade_trips or len(trips) < 2 or (effects is not None and "road_grade" not in effects):
        return []
    graded = [tr for prep, tr in zip(preps, trips, strict=True)
              if prep.source_step_s > 1.0 and "road_grade" not in prep.context["excluded_effects"]
              and "road_grade" in TripSearch(prep, ["road_grade"]).run().effects]
    if len(graded) == len(trips):
        return []
    for tr in graded:
        tr.in_fit = False
    return [tr.name for tr in graded]


def _vehicle_energies(findings: list, trips, vfit, reports) -> None:
    """Energy [kWh] and share of the measured energy [%] of the vehicle-level findings, all recordings.

    The change of the simulated energy from the vehicle as given to the corrected one, over the
    seconds compared; with both corrections found, the base load's part is its power times those
    seconds (exact at the battery; a lower bound on a fuel channel) and the map scale has the rest.
    """
    if not findings:
        return
    meas_kwh = sum(float(np.sum(t.measured_kw[t.valid])) for t in trips) / 3600.0
    after = sum(float(np.sum(r.measured_kw - r.baseline_kw)) for r in reports)
    total_kwh = (sum(float(e) for e in vfit.meas_minus_sim_kws) - after) / 3600.0
    seconds = sum(int(np.sum(t.valid)) for t in trips)
    base = next((f for f in findings if f.effect == "base_load"), None)
    share = {f.effect: total_kwh for f in findings}
    if base is not None and len(findings) > 1:
        share["base_load"] = float(base.parameters["base_load_kw"]) * seconds / 3600.0
        for f in findings:
            if f.effect != "base_load":
                share[f.effect] = total_kwh - share["base_load"]
    for f in findings:
        f.energy_kwh = round(share[f.effect], 4)
        f.energy_pct = round(100.0 * share[f.effect] / abs(meas_kwh), 2) if meas_kwh else None


def _pooled_energy_error(trips, vfit) -> float:
    """Energy error [%] of all recordings together with the original vehicle (positive = model too low)."""
    meas = sum(float(np.sum(t.measured_kw[t.valid])) for t in trips)
    return 100.0 * sum(float(e) for e in vfit.meas_minus_sim_kws) / abs(meas) if meas else 0.0
