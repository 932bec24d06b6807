"""Engine warm-up: a cold start simulated with the engine's thermal model (or its fallback).

References
----------
Gonder, J. et al., "FASTSim Validation Report", NREL/TP-5400-81097, 2021, sec. 3.4, eqs. 29-33.
"""

from __future__ import annotations

import numpy as np

from fastsim_panel.compare import energy_error_pct
from fastsim_panel.diagnosis.context import EffectFit, merge_conditions
from fastsim_panel.diagnosis.effects.base import Effect
from fastsim_panel.diagnosis.evidence import fold_scale, loglik_gain
from fastsim_panel.diagnosis.fitting import best_of, interp_trace
from fastsim_panel.errors import InputError
from fastsim_panel.units import S_PER_H

#: energy of a cold start from -5 degC over a hot one from which the engine's thermal model
#: counts as a warm-up model (0.5 % more) [-]
MIN_COLD_TO_HOT = 1.005
#: largest warm-up penalty amplitude searched, in multiples of the thermal model's [-] (the
#: largest engine thermal mass searched is four times the set's too); a fit there is at bound
MAX_PENALTY_SCALE = 4.0


def penalty_scaled(params, scale: float):
    """A thermal parameter set whose eq. 20 warm-up penalty is ``scale`` times the set's.

    The eq. 20 efficiency factor ``f(T) = (alpha T + beta) / f_norm`` (``f_norm`` its value at the
    thermostat start-to-open temperature) becomes ``1 - scale (1 - f(T))``: the line's offset
    ``(1 - scale) f_norm + scale beta`` and slope ``scale alpha``, so the engine still runs on its
    warm map at the thermostat temperature and the penalty below it is ``scale`` times as deep.

    Parameters
    ----------
    params : ThermalParams
        The engine's parameter set (``fc_temp_eff_offset`` [-], ``fc_temp_eff_slope_per_k`` [1/K],
        ``tstat_open_start_c`` [degC]).
    scale : float
        The amplitude [-] (1: the set's own penalty).

    Returns
    -------
    ThermalParams
    """
    import dataclasses

    norm = params.fc_temp_eff_offset + params.fc_temp_eff_slope_per_k * params.tstat_open_start_c
    return dataclasses.replace(params, fc_temp_eff_offset=(1.0 - scale) * norm + scale * params.fc_temp_eff_offset,
                               fc_temp_eff_slope_per_k=scale * params.fc_temp_eff_slope_per_k)


def thermal_warmup_available(simulate_fn, vehicle, cycle, base: dict, channel_attr: str) -> bool:
    """Whether the engine applies a warm-up penalty: a cold start must use more fuel than a hot one.

    Simulates the trace with ``thermal=True`` hot and from -5 degC (engine and ambient); the
    cold run must use more than ``MIN_COLD_TO_HOT`` times its energy on the channel.

    Parameters
    ----------
    simulate_fn : callable
        ``simulate_fn(vehicle, cycle, **conditions) -> SimResult``.
    vehicle : Vehicle
        The vehicle.
    cycle : Cycle
        The recording's speed trace.
    base : dict
        Base run conditions of the recording.
    channel_attr : str
        The compared ``SimResult`` attribute (``"fuel_kw"``) [kW].

    Returns
    -------
    bool
        ``False`` also when the engine rejects the thermal conditions.
    """
    try:
        hot = simulate_fn(vehicle, cycle, **merge_conditions(base, {"thermal": True}))
        cold = simulate_fn(vehicle, cycle, **merge_conditions(base, {"thermal": True, "init_temp_c": -5.0,
                                                                      "ambient_temp_c": -5.0}))
    except (TypeError, ValueError, NotImplementedError, KeyError):
        return False
    e_hot = float(np.sum(getattr(hot, channel_attr)))
    e_cold = float(np.sum(getattr(cold, channel_attr)))
    return e_cold > e_hot * MIN_COLD_TO_HOT


def scaled_shape_fit(ctx, grid: np.ndarray, raw_kw: np.ndarray, current_pred: np.ndarray) -> dict:
    """Fit a warm-up shape on its grid with a free constant fuel scale: the decay, not the level.

    Each grid trace ``P_g`` (smoothed, :meth:`FitContext.lowpass`) is compared with the smoothed
    measured channel ``M`` after the least-squares scale ``a = (P_g . M) / (P_g . P_g)`` on the
    same seconds: a vehicle whose fuel is off by a constant factor (an engine map or a fuel
    sensor that reads high) is fitted by ``a`` alone, so the grid value is chosen by the shape
    of the excess in time.  Each fold's value is fitted on its training seconds (grid and
    parabola, :func:`.fitting.best_of`) and scored on its held-out seconds, with the scale of its
    training seconds; the current model with a scale of its own is scored the same way.

    Parameters
    ----------
    ctx : FitContext
        The recording (folds, valid seconds, smoothing).
    grid : ndarray
        Sorted grid of the shape parameter, in its unit.
    raw_kw : ndarray (len(grid), n)
        The channel simulated at each grid value [kW].
    current_pred : ndarray
        The current model's channel [kW].

    Returns
    -------
    dict
        ``best`` (value fitted on all valid seconds), ``fold_params``, ``heldout_sq`` (per second:
        squared held-out error of the unscaled trace at each fold's value [kW^2]),
        ``scaled_sq`` and ``current_scaled_sq`` (per second: squared held-out error with the scale,
        of the shape and of the current model [kW^2]), their sums over the valid seconds
        ``scaled_sse`` and ``current_scaled_sse`` [kW^2 s], and ``scale`` (fitted on all seconds
        at ``best`` [-]).
    """
    preds = ctx.lowpass(np.asarray(raw_kw, float))
    meas = ctx.measured_lp()
    cur = ctx.lowpass(np.asarray(current_pred, float))
    pm_all, pp_all, mm_all = preds * meas, preds * preds, meas * meas

    def scaled_sse(mask):
        pm, pp = pm_all @ mask, pp_all @ mask
        return float(mm_all @ mask) - np.where(pp > 0, pm * pm / np.where(pp > 0, pp, 1.0), 0.0)

    def scale_of(trace, mask):
        return fold_scale(trace, meas, mask)

    trains, tests = ctx.fold_masks()
    heldout_sq, shape_sq, cur_sq = np.zeros(len(meas)), np.zeros(len(meas)), np.zeros(len(meas))
    fold_params = np.zeros(ctx.n_folds)
    for k, (train, test) in enumerate(zip(trains, tests, strict=True)):
        p_k = best_of(grid, scaled_sse(train.astype(float)))
        trace = interp_trace(grid, preds, p_k)
        shape_sq[test] = (meas[test] - scale_of(trace, train) * trace[test]) ** 2
        cur_sq[test] = (meas[test] - scale_of(cur, train) * cur[test]) ** 2
        heldout_sq[test] = (meas[test] - trace[test]) ** 2
        fold_params[k] = p_k
    best = best_of(grid, scaled_sse(ctx.valid.astype(float)))
    valid = ctx.valid
    return {"best": float(best), "fold_params": fold_params, "heldout_sq": heldout_sq,
            "scaled_sse": float(np.sum(shape_sq[valid])), "current_scaled_sse": float(np.sum(cur_sq[valid])),
            "scaled_sq": shape_sq, "current_scaled_sq": cur_sq,
            "scale": scale_of(interp_trace(grid, preds, best), valid)}


def _scale_and_amplitude(pp, pd, dd, pm, dm):
    """Least-squares ``M ~ a P + c D`` with ``c >= 0`` from the sums of products (arrays over grid traces).

    Returns ``(a, c, sse_less_mm)``: the coefficients and the SSE less ``M . M`` [kW^2 s].
    """
    det = pp * dd - pd * pd
    ok = det > 1e-12 * np.maximum(pp * dd, 1e-300)
    safe = np.where(ok, det, 1.0)
    a = np.where(ok, (dd * pm - pd * dm) / safe, 0.0)
    c = np.where(ok, (pp * dm - pd * pm) / safe, 0.0)
    alone = (c <= 0.0) | ~ok  # no negative warm-up: the scale alone
    a = np.where(alone, pm / np.where(pp > 0, pp, 1.0), a)
    c = np.where(alone, 0.0, c)
    return a, c, -(a * pm + c * dm)


def amplitude_shape_fit(ctx, grid: np.ndarray, raw_kw: np.ndarray, current_pred: np.ndarray) -> dict:
    """Fit a warm-up shape on its grid with a free fuel scale and a free warm-up amplitude.

    Like :func:`scaled_shape_fit`, but each grid trace ``P_g`` enters as its excess over the
    current model, ``D_g = P_g - C``, with an amplitude of its own: ``M ~ a C + c D_g`` (``c >= 0``)
    on the smoothed channels.  The amplitude ``A = c / a`` is the engine's warm-up penalty in
    multiples of the thermal model's (:func:`penalty_scaled`); the grid value (the initial
    temperature) is then chosen by the duration of the excess alone.  Each fold's value and
    amplitude are fitted on its training seconds and scored on its held-out seconds.

    Parameters
    ----------
    ctx : FitContext
        The recording (folds, valid seconds, smoothing).
    grid : ndarray
        Sorted grid of the shape parameter, in its unit.
    raw_kw : ndarray (len(grid), n)
        The channel simulated at each grid value [kW].
    current_pred : ndarray
        The current model's channel [kW].

    Returns
    -------
    dict
        The keys of :func:`scaled_shape_fit` (``heldout_sq`` here with each fold's amplitude and
        no scale), and ``amplitude`` (fitted on all seconds at ``best``, clipped to
        ``[0, MAX_PENALTY_SCALE]`` [-]) with ``fold_amplitudes`` [-].
    """
    cur_raw = np.asarray(current_pred, float)
    preds = ctx.lowpass(np.asarray(raw_kw, float))
    meas = ctx.measured_lp()
    cur = ctx.lowpass(cur_raw)
    excess = preds - cur

    def sse_of(mask):
        w = mask.astype(float)
        return _scale_and_amplitude(float((cur * cur) @ w), (excess * cur) @ w, (excess * excess) @ w,
                                    float((cur * meas) @ w), (excess * meas) @ w)[2]

    def coef(d, mask):
        a, c, _ = _scale_and_amplitude(float(cur[mask] @ cur[mask]), float(d[mask] @ cur[mask]),
                                       float(d[mask] @ d[mask]), float(cur[mask] @ meas[mask]),
                                       float(d[mask] @ meas[mask]))
        return float(a), float(c)

    trains, tests = ctx.fold_masks()
    n = len(meas)
    heldout_sq, shape_sq, cur_sq = np.zeros(n), np.zeros(n), np.zeros(n)
    fold_params, fold_amp = np.zeros(ctx.n_folds), np.zeros(ctx.n_folds)
    for k, (train, test) in enumerate(zip(trains, tests, strict=True)):
        p_k = best_of(grid, sse_of(train))
        d = interp_trace(grid, preds, p_k) - cur
        a, c = coef(d, train)
        amp = min(c / a, MAX_PENALTY_SCALE) if a > 0 else 0.0
        shape_sq[test] = (meas[test] - a * cur[test] - c * d[test]) ** 2
        cur_sq[test] = (meas[test] - fold_scale(cur, meas, train) * cur[test]) ** 2
        heldout_sq[test] = (meas[test] - cur[test] - amp * d[test]) ** 2
        fold_params[k], fold_amp[k] = p_k, amp
    best = best_of(grid, sse_of(ctx.valid))
    a, c = coef(interp_trace(grid, preds, best) - cur, ctx.valid)
    valid = ctx.valid
    return {"best": float(best), "fold_params": fold_params, "heldout_sq": heldout_sq,
            "scaled_sse": float(np.sum(shape_sq[valid])), "current_scaled_sse": float(np.sum(cur_sq[valid])),
            "scaled_sq": shape_sq, "current_scaled_sq": cur_sq, "scale": a,
            "amplitude": float(np.clip(c / a, 0.0, MAX_PENALTY_SCALE)) if a > 0 else 0.0,
            "fold_amplitudes": fold_amp}


def base_load_alternative_gain(ctx, excess_kw: np.ndarray, current_pred: np.ndarray) -> float:
    """Held-out gain of a warm-up excess of free amplitude over a fuel scale and a constant base load [-].

    A vehicle that is not calibrated is off by a scale (its engine map) and often by a load (its
    idle fuel, accessories: the vehicle-level ``powertrain_efficiency`` and ``base_load``); the
    second leaves a residual that is largest, relative to the model, where the engine works
    least, as in the slow first minutes of many trips.  Both models are fitted by least squares
    on each fold's training seconds of the smoothed channel (:meth:`FitContext.lowpass`) and
    scored on its held-out seconds: ``M ~ a C + b`` (``C`` the current model, ``b`` constant
    fuel power) and ``M ~ a C + b + c D`` with ``D`` the warm-up excess simulated at the fitted
    shape and ``c >= 0`` (its amplitude free: the engine's real warm-up penalty may differ from
    the thermal model's).  The gain is ``(n_eff / 2) ln(SSE_load / SSE_warm-up)``
    (:func:`.evidence.loglik_gain`).

    Parameters
    ----------
    ctx : FitContext
        The recording (folds, valid seconds, smoothing, ``n_eff``).
    excess_kw : ndarray
        The warm-up excess: the channel simulated with the cold start less the current model [kW].
    current_pred : ndarray
        The current model's channel [kW].

    Returns
    -------
    float
        The gain [-] (negative when the load alone does better).
    """
    meas = ctx.measured_lp()
    cur, exc = ctx.lowpass(np.asarray(current_pred, float)), ctx.lowpass(np.asarray(excess_kw, float))
    load = np.vstack([cur, np.ones_like(cur)])
    warm = np.vstack([load, exc])
    trains, tests = ctx.fold_masks()
    sse_load = sse_warm = 0.0
    for train, test in zip(trains, tests, strict=True):
        c_load = np.linalg.lstsq(load[:, train].T, meas[train], rcond=None)[0]
        c_warm = np.linalg.lstsq(warm[:, train].T, meas[train], rcond=None)[0]
        if c_warm[-1] < 0.0:  # no negative warm-up: the load alone
            c_warm = np.append(c_load, 0.0)
        sse_load += float(np.sum((meas[test] - c_load @ load[:, test]) ** 2))
        sse_warm += float(np.sum((meas[test] - c_warm @ warm[:, test]) ** 2))
    return loglik_gain(ctx, sse_load, sse_warm)


class ColdStart(Effect):
    """Engine warm-up: simulated with the engine's thermal model from a cold initial temperature.

    The initial temperature (and the engine's thermal mass) is fitted to the *shape* of the
    excess in time, with a free constant fuel scale (:func:`scaled_shape_fit`): a warm start of
    a vehicle whose fuel is off by a constant factor has an excess constant in time, a cold
    start one that decays as the engine warms up.  The decay is the evidence: the held-out
    log-likelihood gain of the warm-up shape over the constant scale alone
    (``detail["decay_loglik_gain"]``, :attr:`Effect.evidence_key`) is the candidate's evidence in
    place of its gain over the current model, and a fit on the cold bound of the temperature
    search (the coldest start it can describe) is reported at bound, not found.  A fit at either end
    of the initial-temperature search was stopped by the thermal model's penalty (too shallow at
    the coldest start, too deep at the warmest), so it is refitted with the penalty's amplitude
    free (:func:`amplitude_shape_fit`, parameter ``warmup_penalty_scale``, null 0), at bound at
    ``MAX_PENALTY_SCALE``; one still at the warmest start is a warm start.  On a recording
    whose model is far off (``DiagnosisSettings.cold_start_base_load_min_error_pct``) the warm-up must
    also keep ``cold_start_base_load_evidence`` over a fuel scale and a constant base load
    (:func:`base_load_alternative_gain`, ``detail["base_load_loglik_gain"]``): the vehicle-level
    pair an uncalibrated vehicle is off by.

    When the engine does not (yet) provide a warm-up model, a documented fallback is
    used: an auxiliary load on the engine that decays with cumulative fuel energy,
    ``aux(t) = P0 * exp(-E_fuel(t) / E0)``, which reproduces the lower efficiency of a
    cold engine (more fuel for the same work) through the engine's own efficiency map.
    """

    name = "cold_start"
    label = "cold start"
    signature = "excess largest at the start, decaying with cumulative fuel"
    evidence_key = "decay_loglik_gain"
    temps_c = (-40.0, -30.0, -20.0, -10.0, 0.0, 10.0, 20.0, 30.0, 45.0, 60.0, 70.0, 80.0)
    mass_scales = (0.25, 0.5, 1.0, 2.0, 4.0)
    p0_grid = (0.0, 1.0, 2.0, 3.5, 5.0, 7.0, 10.0)
    e0_grid_kwh = (0.3, 0.7, 1.5, 3.0)
    #: the fallback's extra load at key-on and a refitted penalty's amplitude; the thermal model's
    #: initial temperature has no single null
    nulls = {"warmup_extra_load_kw": 0.0, "warmup_penalty_scale": 0.0}

    def applicable(self, ctx):
        return ctx.has_engine

    def prepare(self, ctx):
        """Whether the engine's thermal model warms up (``ctx.thermal_available``), and the vehicle's
        thermal parameter set whose engine thermal mass the fit scales (``ctx.thermal_base``)."""
        if not ctx.has_engine:
            return
        ctx.thermal_available = thermal_warmup_available(ctx.simulate_fn, ctx.vehicle, ctx.cycle,
                                                         ctx.base_conditions, ctx.channel_attr)
        if ctx.thermal_available and "thermal_params" not in ctx.base_conditions:
            try:
                from fastsim_panel.conditions import Conditions
                from fastsim_panel.thermal import resolve_param_set

                ctx.thermal_base = resolve_param_set(ctx.vehicle, Conditions(thermal=True))
            except (ImportError, InputError, KeyError):
                ctx.thermal_base = None

    def truth(self, trip):
        """May on a cold trip (a cold battery or engine); never must (no warm-up channel)."""
        return "may" if trip.cold else None

    def fit(self, ctx, current, current_pred):
        if ctx.thermal_available:
            return self._fit_thermal(ctx, current, current_pred)
        return self._fit_fallback(ctx, current, current_pred)

    def plausible(self, fit, ctx=None, residual_kw=None):
        """At bound, the warmest start searched, or (when checked) no better than a fuel scale and a
        base load: no cold start found; otherwise the evidence and any refitted penalty noted."""
        if fit.at_edge:
            param = next(p for p in ("warmup_penalty_scale", "init_temp_c", "warmup_extra_load_kw") if p in fit.parameters)
            return False, (f"at bound: {param} = {fit.parameters[param]:g} is the bound of its search range "
                           "(stopped by the bound, not the data)")
        if "init_temp_c" in fit.parameters and fit.parameters["init_temp_c"] >= self._warmest(self.temps_c):
            return False, (f"a warm start: the fitted initial engine temperature {fit.parameters['init_temp_c']:g} degC "
                           "is the warmest searched (what remains is the thermal model's, not a warm-up)")
        load_gain = fit.detail.get("base_load_loglik_gain")
        need = None if ctx is None else ctx.settings.cold_start_base_load_evidence
        if load_gain is not None and need is not None and load_gain < need:
            return False, (f"a vehicle-level error explains the excess as well: held-out gain of the warm-up over a "
                           f"fuel scale and a constant base load {load_gain:+.2f} (needs {need:g})")
        gain = fit.detail.get("decay_loglik_gain")
        if gain is None:
            return True, ""
        note = f"evidence: held-out gain of the warm-up decay over a constant fuel scale {gain:+.2f}"
        if "warmup_penalty_scale" in fit.parameters:
            note += (f"; the thermal model's penalty, stopped at an end of the initial-temperature search, "
                     f"refitted free: {fit.parameters['warmup_penalty_scale']:g} times as deep")
            if fit.detail.get("shape_at_bound"):
                note += f", the initial temperature still at bound ({fit.parameters['init_temp_c']:g} degC: the shape, not the amplitude)"
        if load_gain is not None:
            note += f", over a fuel scale and a constant base load {load_gain:+.2f}"
        if "mass_at_bound" in fit.detail:
            note += (f"; the engine thermal mass at bound ({fit.detail['mass_at_bound']:g} times the set's, an end of "
                     "its search: the warm-up's duration is at least as far from the set's)")
        return True, note

    def _finish(self, ctx, bound: tuple[float, float], sf: dict, to_conditions, current, current_pred,
                params: dict, amplitude: bool = False) -> EffectFit:
        """The fit at the shape's value: its run, held-out scores and decay evidence.

        ``bound``: the grid end of the strongest warm-up (the coldest start, the largest extra
        load) and the grid step next to it, in the parameter's unit: a fit within 5 % of that
        step from it is at bound (the other end is "no cold start").  With ``amplitude`` (a fit of
        :func:`amplitude_shape_fit`), the warm-up amplitude is the fit's parameter: at bound when
        it is ``MAX_PENALTY_SCALE``; the shape at its bound is noted (``detail["shape_at_bound"]``).
        """
        best = sf["best"]
        cond = to_conditions(best)
        pred = ctx.run(merge_conditions(current, cond))
        shape_at_bound = bool(abs(best - bound[0]) <= 0.05 * abs(bound[1]))
        at_edge = sf["amplitude"] >= MAX_PENALTY_SCALE if amplitude else shape_at_bound
        heldout = sf["heldout_sq"]
        cv = float(np.sum(heldout[ctx.valid]))
        fold_sse = np.array([float(np.sum(heldout[ctx.valid & (ctx.folds == k)])) for k in range(ctx.n_folds)])
        decay = loglik_gain(ctx, sf["current_scaled_sse"], sf["scaled_sse"])
        params = dict(params, fuel_scale_nuisance=round(sf["scale"], 3))
        detail = {"delta_kw": pred - current_pred, "decay_loglik_gain": decay}
        if amplitude:
            detail["shape_at_bound"] = shape_at_bound
        s = ctx.settings
        if s.cold_start_base_load_evidence is not None and abs(energy_error_pct(
                ctx.measured_kw[ctx.valid], current_pred[ctx.valid])) >= s.cold_start_base_load_min_error_pct:
            detail["base_load_loglik_gain"] = base_load_alternative_gain(ctx, pred - current_pred, current_pred)
        return EffectFit(self.name, params, cond, pred, cv, fold_sse, detail, heldout_sq=heldout,
                         fold_params=sf["fold_amplitudes"] if amplitude else sf["fold_params"], at_edge=at_edge)

    def _fit_thermal(self, ctx, current, current_pred):
        """Initial engine temperature x engine thermal mass (warm-up duration), eqs. 29-32."""
        import dataclasses

        base = ctx.thermal_base
        scales = self.mass_scales if base is not None else (1.0,)
        grid = np.asarray(self.temps_c, float)
        extras, conds = [], []
        for scale in scales:
            extra = {}
            if base is not None:
                extra["thermal_params"] = dataclasses.replace(
                    base, fc_thermal_mass_kj_per_k=base.fc_thermal_mass_kj_per_k * scale)
            extras.append(extra)
            conds += [merge_conditions(current, self._thermal_cond(ctx, t, extra)) for t in grid]
        raw = np.array(ctx.run_all(conds)).reshape(len(scales), len(grid), -1)
        fits = [scaled_shape_fit(ctx, grid, raw[i], current_pred) for i in range(len(scales))]
        i = int(np.argmin([f["scaled_sse"] for f in fits]))
        # at either end of the temperature search the model's penalty is what stopped the fit (too
        # shallow for the excess at the coldest start, too deep at the warmest): refitted with the
        # penalty's amplitude free, the temperature then chosen by the excess's duration alone
        amplitude = base is not None and not self._inside(grid, fits[i]["best"])
        params = {}
        if amplitude:
            fits = [amplitude_shape_fit(ctx, grid, raw[j], current_pred) for j in range(len(scales))]
            i = int(np.argmin([f["scaled_sse"] for f in fits]))
            extras[i] = {"thermal_params": penalty_scaled(extras[i]["thermal_params"], fits[i]["amplitude"])}
            params["warmup_penalty_scale"] = round(fits[i]["amplitude"], 3)
        params.update({"init_temp_c": round(fits[i]["best"], 1), "ambient_temp_c": ctx.ambient_temp_c,
                       "model": "engine thermal model (Validation Report eqs. 29-32)"})
        if base is not None:
            params["engine_thermal_mass_kj_per_k"] = round(base.fc_thermal_mass_kj_per_k * scales[i], 2)
            params["thermal_params"] = base.name
        fit = self._finish(ctx, (grid[0], grid[1] - grid[0]), fits[i], lambda t, e=extras[i]: self._thermal_cond(ctx, t, e),
                           current, current_pred, params, amplitude=amplitude)
        if len(scales) > 1 and i in (0, len(scales) - 1):  # a shape parameter at bound: said, not hidden
            fit.detail["mass_at_bound"] = float(scales[i])
        return fit

    def _inside(self, grid: np.ndarray, best: float) -> bool:
        """Whether a fitted initial temperature is off both ends of the search (5 % of the step next to each)."""
        return bool(best > grid[0] + 0.05 * (grid[1] - grid[0]) and best < self._warmest(grid))

    def _warmest(self, grid) -> float:
        """Initial temperature from which a fit counts as the warmest start searched [degC]."""
        return float(grid[-1] - 0.05 * (grid[-1] - grid[-2]))

    @staticmethod
    def _thermal_cond(ctx, t0: float, extra: dict) -> dict:
        return {"thermal": True, "init_temp_c": float(t0), "ambient_temp_c": ctx.ambient_temp_c, **extra}

    def _fit_fallback(self, ctx, current, current_pred):
        cum_kwh = np.concatenate([[0.0], np.cumsum(np.maximum(current_pred, 0.0))[:-1]]) / S_PER_H
        grid = np.asarray(self.p0_grid, float)
        shapes = [np.exp(-cum_kwh / e0) for e0 in self.e0_grid_kwh]
        conds = [merge_conditions(current, {"aux_kw": float(p0) * shape}) for shape in shapes for p0 in grid]
        raw = np.array(ctx.run_all(conds)).reshape(len(shapes), len(grid), -1)
        fits = [scaled_shape_fit(ctx, grid, raw[i], current_pred) for i in range(len(shapes))]
        i = int(np.argmin([f["scaled_sse"] for f in fits]))
        params = {"warmup_extra_load_kw": round(fits[i]["best"], 3), "warmup_decay_fuel_kwh": self.e0_grid_kwh[i],
                  "model": "fallback: engine load decaying with cumulative fuel (no warm-up model in the engine)"}
        return self._finish(ctx, (grid[-1], grid[-1] - grid[-2]), fits[i], lambda p0, sh=shapes[i]: {"aux_kw": float(p0) * sh},
                            current, current_pred, params)

    def explain(self, fit, ctx, residual_kw):
        r = residual_kw.copy()
        r[~ctx.valid] = 0.0
        n = len(r)
        cut = min(300, n // 3)
        early_kwh = float(np.sum(r[:cut])) / S_PER_H
        early_rate = float(np.mean(r[:cut])) if cut else 0.0
        late = ctx.valid.copy()
        late[:cut] = False
        late_rate = float(np.mean(residual_kw[late])) if late.any() else 0.0
        # decay: the re-simulated warm-up excess, first vs second half of the warm-up window
        delta = fit.detail["delta_kw"]
        d_first = float(np.mean(delta[: cut // 2])) if cut >= 2 else 0.0
        d_second = float(np.mean(delta[cut // 2 : cut])) if cut >= 2 else 0.0
        if "init_temp_c" in fit.parameters:
            mass = fit.parameters.get("engine_thermal_mass_kj_per_k")
            what = (f"the engine started cold: fitted initial engine temperature "
                    f"{fit.parameters['init_temp_c']:.0f} degC at {fit.parameters['ambient_temp_c']:.0f} degC ambient"
                    + (f", engine thermal mass {mass:.1f} kJ/K" if mass is not None else "")
                    + (f", a warm-up penalty {fit.parameters['warmup_penalty_scale']:.2f} times the thermal model's "
                       "(with the penalty free, the initial temperature sets the warm-up's duration, not its depth)"
                       if "warmup_penalty_scale" in fit.parameters else "")
                    + ", warm-up simulated with the engine thermal model (eqs. 29-32)")
        else:
            what = (f"the engine started cold: a warm-up excess equivalent to "
                    f"{fit.parameters['warmup_extra_load_kw']:.1f} kW of engine load at key-on, decaying over "
                    f"{fit.parameters['warmup_decay_fuel_kwh']:.1f} kWh of fuel")
        return (f"left out: {what}. Evidence: the excess is concentrated at the start ({early_kwh:+.3f} kWh in the "
                f"first {cut} s, a mean residual of {early_rate:+.2f} kW there against {late_rate:+.2f} kW "
                f"afterwards), decays as fuel is burnt (modelled excess {d_first:+.2f} kW in the first half of "
                f"that window, {d_second:+.2f} kW in the second) and is absent after warm-up -> cold_start.")

