"""The heating / air-conditioning load: constant, or decaying as a cold cabin warms up."""

from __future__ import annotations

import numpy as np

from fastsim_panel.diagnosis.context import EffectFit, merge_conditions
from fastsim_panel.diagnosis.effects.base import ROAD_ONLY, ScalarEffect, fmt_kw
from fastsim_panel.diagnosis.evidence import (
    MIN_STANDSTILL_S,
    band_signature,
    edge_or_range,
    loglik_gain,
    speed_bands,
    standstill_core,
    standstill_evidence,
)
from fastsim_panel.diagnosis.fitting import brent_bounded, fit_scalar, nnls_normal
from fastsim_panel.diagnosis.settings import STANDSTILL_MPS
from fastsim_panel.vehicle import Powertrain

#: mean heater + air-conditioning power from which an evaluation trip must name ``hvac_load`` [kW]
HVAC_MUST_KW = 0.5
#: mean heater + air-conditioning power from which an evaluation trip may name ``hvac_load`` [kW]
HVAC_MAY_KW = 0.2


class HvacLoad(ScalarEffect):
    """An auxiliary (heating / air-conditioning) load: constant, or decaying after a cold start.

    Two shapes of the load ``aux(t)`` [kW], both linear in their amplitudes:

    * constant, ``aux(t) = P_ss`` (air conditioning, a warm cabin);
    * warm-up, ``aux(t) = P_ss + P_0 exp(-t / tau)``: a heater working hard while the cabin
      heats up, then holding it (a first-order cabin, the lumped cabin of the thermal model,
      :mod:`fastsim_panel.thermal`, whose HVAC pulls the cabin to its set-point with a time
      constant ``cab_pull_time_s``, 600 s).  ``tau`` is fitted on the settings'
      ``hvac_warmup_taus_s``, a doubling grid from a quarter to twice that pull time.

    The constant is fitted on a simulated grid (:func:`fit_scalar`); the warm-up amplitudes
    (battery channel only: an engine heats its cabin from its coolant) by non-negative least
    squares on the battery's response to a 1 kW auxiliary load (one simulation; an auxiliary
    load reaches the battery linearly), and the fitted load series re-simulated.  When a
    battery-power recording stops for at least ``MIN_STANDSTILL_S`` seconds the load is fitted on
    those seconds only: stopped, an electric vehicle's battery supplies nothing but the
    auxiliaries, so the standstill residual measures the missing load directly, while a trip-wide
    fit would also absorb speed-dependent misses (winter rolling resistance, drivetrain losses)
    that other effects model; the shape is then chosen by its held-out error on the stops (a
    warm-up needs at least ``MIN_STANDSTILL_S / 4`` stopped seconds both inside and after its
    time constant).  With fewer stops the load is fitted on all seconds, smoothed, and the shape
    chosen by its held-out log-likelihood on all seconds plus that on the stops.  On a fuel
    channel the constant load is simulated with the weights of :func:`engine_load_weights`, so
    that its fuel follows the engine's Willans line (the same fuel per kW of load at idle and at
    cruise, none on overrun) rather than the efficiency map's low-load slope.

    Evidence beyond the shape score: :func:`standstill_evidence` (``detail`` key
    ``standstill_loglik_gain``), the held-out gain of the load on the standstill seconds.
    ``aux_kw`` (the reported parameter) is the load's mean over the trip [kW].
    """

    name = "hvac_load"
    label = "HVAC load"
    signature = ("offset (constant, or decaying as a cold cabin warms up), present at standstill "
                 "(standstill power)")
    #: a dynamometer cell's climate is controlled
    contexts = ROAD_ONLY
    separate_evidence = ("standstill_loglik_gain",)
    descriptive_parameters = ("shape",)
    param = "aux_kw"
    unit = "kW"
    #: its evidence adds the standstill gain to the held-out SSE's: never left unrefined
    evidence_is_heldout_sse = False
    grid = (0.0, 0.4, 0.8, 1.2, 1.8, 2.5, 3.5, 5.0, 7.0)
    #: mean load [kW] beyond the search range of the constant load (its 7 kW bound)
    physical = (0.0, 7.0)

    def fit(self, ctx, current, current_pred):
        """The constant load (simulated grid), then, on a battery channel, the warm-up shapes.

        A warm-up shape replaces the constant when its score (:class:`_LoadShapes`) beats the
        constant's; its time constant is chosen on ``ctx.settings.hvac_warmup_taus_s`` and refined
        between grid neighbours (:meth:`_refine_tau`).
        """
        stop = standstill_core(ctx)
        # battery power only: an idling engine's fuel also carries the calibrated idle fuel rate
        # and its idle efficiency, which the standstill residual cannot tell from an HVAC load
        use_stop = not ctx.has_engine and int(stop.sum()) >= MIN_STANDSTILL_S
        linear = None
        to_conditions = self.conditions_for
        if not ctx.has_engine:  # the battery's response to a 1 kW auxiliary load [kW per kW]
            unit = ctx.run(merge_conditions(current, {"aux_kw": 1.0})) - current_pred
            linear = self._linear_grid(ctx, current, current_pred, unit)
        else:
            weights = engine_load_weights(ctx, current)
            if weights is not None:
                def to_conditions(value, w=weights):
                    return {self.param: float(value) * w}
        sf = fit_scalar(ctx, self.name, list(self.grid), to_conditions, current,
                        select=stop if use_stop else None, null=self.null, traces=linear)
        const = EffectFit(self.name, {self.param: round(sf.best, 4)}, to_conditions(sf.best),
                          sf.predicted_kw, sf.cv_sse, sf.fold_sse,
                          {"delta_kw": sf.predicted_kw - current_pred, "from_standstill": use_stop},
                          heldout_sq=sf.heldout_sq, fold_params=sf.fold_params, at_edge=sf.at_edge)
        if ctx.has_engine:  # an engine's cabin heat comes from its coolant, not from an electric load
            return const
        r = ctx.measured_kw - current_pred
        const.detail["standstill_loglik_gain"] = standstill_evidence(
            ctx, r, stop, [p * unit for p in const.fold_params])
        shapes = _LoadShapes(ctx, r, unit, stop, use_stop)
        valid = ctx.valid
        t = shapes.t
        const_score = shapes.scored(np.ones((len(t), 1)))[0]
        if not use_stop:  # the constant as fitted (simulated grid), scored the same way
            const_score = -(loglik_gain(ctx, shapes.cur_sse, const.cv_sse) + const.detail["standstill_loglik_gain"])
        taus = tuple(ctx.settings.hvac_warmup_taus_s)
        best = None
        for tau in taus:
            cand = shapes.at_tau(tau)
            if cand is not None and (best is None or cand[0] < best[0]):
                best = cand
        if best is None or best[0] >= const_score:
            return const
        best = self._refine_tau(shapes.at_tau, best, taus)
        if best[3] is None:  # scored only: the rest of the chosen tau's fit (the same numbers)
            best = shapes.at_tau(best[1], full=True)
        _, tau, shape, coef, fold_sse, heldout_sq, fold_params, fold_delta = best
        cv = float(fold_sse.sum())
        load = shape @ coef
        mean_kw = float(np.mean(load[valid])) if valid.any() else float(coef[0])
        cond = {"aux_kw": load}
        pred = ctx.run(merge_conditions(current, cond))
        params = {self.param: round(mean_kw, 4), "steady_kw": round(float(coef[0]), 4),
                  "warmup_extra_kw": round(float(coef[1]), 4), "warmup_tau_s": round(float(tau), 1),
                  "shape": "warm-up: P_ss + P_0 exp(-t / tau)"}
        return EffectFit(self.name, params, cond, pred, cv, fold_sse,
                         {"delta_kw": pred - current_pred, "from_standstill": use_stop,
                          "standstill_loglik_gain": standstill_evidence(ctx, r, stop, fold_delta)},
                         heldout_sq=heldout_sq, fold_params=fold_params, at_edge=False)

    #: largest departure [kW] of the simulated battery power at the top of the grid from the line
    #: through the current model and its 1 kW response for the grid to be taken as linear (float
    #: rounding of a sum of powers of order 10 kW leaves about 1e-14 kW; a limit the load reaches, far more)
    LINEAR_TOL_KW = 1e-9

    def _linear_grid(self, ctx, current, current_pred, unit):
        """The battery channel on the load grid, ``current_pred + aux * unit``, when it is linear.

        An auxiliary load is drawn from the battery on top of the drive (FASTSim's
        ``ess_kw_out = mc_elec_kw_in + aux_kw``), so the battery power is linear in the load
        unless the load reaches a limit (the battery's discharge power, its charge acceptance
        full, the regenerative braking it takes).  The top of the grid is simulated; when it
        lies on the line through the current model and its 1 kW response (``unit``, within
        ``LINEAR_TOL_KW`` at every second), the other loads of the search range (the grid, the
        refinement, the fitted load) are that line instead of simulations; else ``None`` (every
        load simulated).

        Parameters
        ----------
        ctx : FitContext
            The recording.
        current : dict
            Run conditions of the current model.
        current_pred : ndarray
            Its simulated channel [kW].
        unit : ndarray
            Simulated channel with 1 kW more auxiliary load, minus ``current_pred`` [kW per kW].

        Returns
        -------
        callable or None
            ``traces(values) -> list of ndarray`` [kW] for :func:`fit_scalar`, or ``None``.
        """
        top = float(max(self.grid))
        exact = {0.0: current_pred, top: ctx.run(merge_conditions(current, self.conditions_for(top)))}
        if not np.max(np.abs(exact[top] - (current_pred + top * unit))) <= self.LINEAR_TOL_KW:
            return None

        def traces(values):
            return [exact[float(p)] if float(p) in exact else current_pred + float(p) * unit for p in values]
        return traces

    def _refine_tau(self, at_tau, best, taus_s):
        """The warm-up time constant refined between the grid neighbours of the grid's best.

        A grid tau off the true one by a factor 1.5 leaves a decaying misfit of about a tenth
        of the warm-up excess (``4 exp(-t / 200)`` fitted as ``exp(-t / 300)``: +-0.4 kW over the
        first 20 minutes) that other effects then take (a grade profile's climb and descent, an
        air density).  The same held-out score is minimised over ``log(tau)`` by a bounded
        scalar search (Brent; :func:`~fastsim_panel.diagnosis.fitting.brent_bounded`) inside the bracket of the
        grid neighbours, so the refinement cannot leave the grid's range.

        Parameters
        ----------
        at_tau : callable
            ``tau [s] -> (score, tau, shape, coef, fold_sse, heldout_sq, fold_params, fold_delta)``
            or ``None`` where the stops cannot tell that ``tau``.
        best : tuple
            The grid's best, as ``at_tau`` returns it.
        taus_s : tuple of float
            The grid of time constants [s].

        Returns
        -------
        tuple
            The refined best (the grid's best when no refinement scores better).
        """
        grid = list(taus_s)
        i = grid.index(best[1])
        lo, hi = grid[max(i - 1, 0)], grid[min(i + 1, len(grid) - 1)]
        if lo >= hi:
            return best
        memo = {}

        def obj(log_tau):
            cand = at_tau(float(np.exp(log_tau)))
            memo[log_tau] = cand
            # a finite penalty where the stops cannot tell the decay (Brent's parabola needs numbers)
            return best[0] + 1e6 * (1.0 + abs(best[0])) if cand is None else cand[0]

        x_best, _, _ = brent_bounded(obj, float(np.log(lo)), float(np.log(hi)), xatol=0.05, maxiter=12)
        cand = memo.get(x_best)
        if cand is not None and cand[0] < best[0]:
            return cand
        return best

    def plausible(self, fit, ctx=None, residual_kw=None):
        """A load inside its search range that is present at standstill, as in the residual.

        :func:`edge_or_range`, then :func:`band_signature` with the standstill band required
        (a load the same at every speed has no other distinct band).

        Parameters
        ----------
        fit : EffectFit
            The effect fitted on top of the current model.
        ctx : FitContext, optional
            The recording; without it (or ``residual_kw``) only the parameter checks apply.
        residual_kw : ndarray, optional
            Residual measured - simulated of the current model with the other accepted effects
            refitted [kW], which this effect is to explain.

        Returns
        -------
        ok : bool
            The fit shows the signature.
        why : str
            What was checked (or why it failed), for the candidate table.
        """
        ok, why = edge_or_range(fit, self.param, self.physical)
        if not ok or ctx is None or residual_kw is None:
            return ok, why
        # a load the same at every speed: only its standstill presence is a distinct signature
        return band_signature(ctx, fit.detail["delta_kw"], residual_kw, required=("standstill",),
                              check_top=False)

    def regressor(self, time_s, speed_mps, parameters, mass_kg):
        """An auxiliary load is the power drawn at standstill: time [s], standstill seconds only."""
        t = np.asarray(time_s, float)
        return t, np.asarray(speed_mps, float) < STANDSTILL_MPS, "time at standstill [s] (standstill power)"

    def truth(self, trip):
        """Must from ``HVAC_MUST_KW`` of mean heater + air-conditioning power, may from ``HVAC_MAY_KW``."""
        hvac = trip.mean_hvac_kw or 0.0
        return "must" if hvac >= HVAC_MUST_KW else "may" if hvac >= HVAC_MAY_KW else None

    def explain(self, fit, ctx, residual_kw):
        bands = speed_bands(ctx, residual_kw)
        moving = ctx.valid & (ctx.speed_mps >= STANDSTILL_MPS)
        moving_kw = float(residual_kw[moving].mean()) if moving.any() else float("nan")
        p = fit.parameters
        if "warmup_tau_s" in p:
            what = (f"a climate load settling after the start (the cabin brought to its set-point): {p['steady_kw'] + p['warmup_extra_kw']:.2f} kW "
                    f"at the start, decaying with a {p['warmup_tau_s']:.0f} s time constant to {p['steady_kw']:.2f} kW "
                    f"(trip mean {p['aux_kw']:.2f} kW)")
            spread = "largest at the start and decaying with time, whatever the speed"
        else:
            what = f"an auxiliary (heating / air-conditioning) load of {p['aux_kw']:.2f} kW"
            spread = "spread evenly over the whole trip"
        return (f"left out: {what}. Evidence: the residual is an offset present at standstill "
                f"({fmt_kw(bands['standstill'])} while stopped, {fmt_kw(moving_kw)} while moving), {spread}, "
                f"so it scales with time rather than distance or speed -> hvac_load.")


#: overrun fuel cut-off: no positive traction demand above this speed [m/s] (15 km/h; an engine
#: cuts its fuel on overrun down to about 1,200 rpm, reached near this speed in a low gear)
FUEL_CUT_MIN_MPS = 4.2
#: largest weight of :func:`engine_load_weights` [-]: the map's response to 1 kW more load at
#: least a third of its Willans slope (a response below is a step of the map, not its slope)
MAX_LOAD_WEIGHT = 3.0
#: driving seconds the Willans slope of :func:`engine_load_weights` needs [s]
MIN_DRIVING_S = 60


def engine_load_weights(ctx, current: dict) -> np.ndarray | None:
    """Per-second weights of an accessory load on an engine so its fuel follows the Willans line [-].

    An accessory load (air-conditioning compressor, blower, heated screens via the alternator)
    costs an engine fuel at its marginal efficiency: the slope of its Willans line (fuel power
    vs output, nearly straight from idle to high load), the same at idle, at low and at high
    load.  While the engine's fuel is cut on overrun (no traction demand at speed) the vehicle's
    kinetic energy carries the load and it costs no fuel.  An efficiency map given as efficiency
    against output (FASTSim's) passes through the origin instead: its fuel at the low outputs of
    idling and creeping rises steeply with a load (there the model's response to 1 kW more load
    is about 2.5 times the slope; at cruise it is near it), so a constant load simulated through
    it puts most of its fuel at standstill, and a residual constant in time is fitted as a
    smaller load plus a speed-dependent remainder that other effects then take.

    The weights make the simulated load follow the Willans line: the slope ``k`` [kW fuel per
    kW] is fitted by least squares to the current model's fuel against its engine output over
    the seconds it drives the car; the map's response ``u(t)`` to 1 kW more load is simulated;
    the weight is ``k / u(t)`` (at most ``MAX_LOAD_WEIGHT``), 0 on overrun and where the map's
    fuel does not respond.  The load ``P`` [kW] is then simulated as ``P w(t)``: its fuel
    ``P k`` wherever the engine is fuelled.

    Parameters
    ----------
    ctx : FitContext
        The recording (its simulation helpers and speed [m/s]).
    current : dict
        Run conditions of the current model.

    Returns
    -------
    ndarray or None
        The weights [-] per second; ``None`` for a vehicle that is not conventional (engine
        only), a simulation that reports no engine output and traction demand (a ``simulate_fn``
        other than the engine's), or when the model gives no Willans slope (fewer than ``MIN_DRIVING_S`` driving
        seconds, or a slope that is not positive): the load is then simulated as given.
    """
    if getattr(ctx.vehicle, "powertrain", None) is not Powertrain.CONV:
        return None  # a hybrid's load also reaches its battery, which the engine recharges later
    r0, r1 = ctx.results_all([current, merge_conditions(current, {"aux_kw": 1.0})])
    out_kw, demand_kw = getattr(r0, "fc_out_kw", None), getattr(r0, "trans_out_kw", None)
    if out_kw is None or demand_kw is None:
        return None  # a simulate_fn that reports no engine output (not the engine's own)
    out_kw, demand_kw = np.asarray(out_kw, float), np.asarray(demand_kw, float)
    fuel0 = np.asarray(getattr(r0, ctx.channel_attr), float)
    response = np.asarray(getattr(r1, ctx.channel_attr), float) - fuel0
    driving = (demand_kw > 0) & (out_kw > 0) & (fuel0 > 0)
    if int(driving.sum()) < MIN_DRIVING_S:
        return None
    slope = float(np.polyfit(out_kw[driving], fuel0[driving], 1)[0])
    if not slope > 0:
        return None
    overrun = (demand_kw <= 0) & (np.asarray(ctx.speed_mps, float) > FUEL_CUT_MIN_MPS)
    with np.errstate(divide="ignore", invalid="ignore"):
        weights = np.where(response > 0, np.minimum(slope / response, MAX_LOAD_WEIGHT), 0.0)
    weights[overrun] = 0.0
    return weights


class _LoadShapes:
    """Held-out scores of the load shapes of one HVAC fit, from the battery's 1 kW response.

    Built once per fit: the rows that fit a shape (the stops, or all seconds smoothed), their
    folds, the valid and the stopped valid seconds with their folds, and the constant column's
    share of every warm-up shape ``[1, exp(-t / tau)]`` (its fitting rows, its sums per fold and
    its values where scored).  :meth:`scored` then scores a shape, :meth:`at_tau` a warm-up.

    Parameters
    ----------
    ctx : FitContext
        The recording.
    r : ndarray
        Residual measured - simulated of the current model [kW].
    unit : ndarray
        The battery's response to 1 kW more auxiliary load [kW per kW].
    stop : ndarray of bool
        The standstill seconds (:func:`standstill_core`).
    use_stop : bool
        The load is fitted on the standstill seconds (else on all seconds, smoothed).
    """

    def __init__(self, ctx, r, unit, stop, use_stop):
        self.ctx, self.r, self.unit, self.stop, self.use_stop = ctx, r, unit, stop, use_stop
        r_lp = ctx.lowpass(r)
        valid = ctx.valid
        self.t = t = np.asarray(ctx.time_s, float) - float(ctx.time_s[0])
        # the rows that fit a shape (the stops, or all seconds smoothed), their fold, the valid and
        # the stopped valid seconds with their folds: fixed for every shape tried
        n_folds = ctx.n_folds
        fit_rows = (stop & valid) if use_stop else valid
        fit_fold = ctx.folds[fit_rows]
        b_fit = (r if use_stop else r_lp)[fit_rows]
        n_train = len(b_fit) - np.bincount(fit_fold, minlength=n_folds)[:n_folds]
        i_valid = np.flatnonzero(valid)
        f_valid = ctx.folds[i_valid]
        i_stop = np.flatnonzero(valid & stop)
        f_stop = ctx.folds[i_stop]
        r_lp_valid, r_stop = r_lp[i_valid], r[i_stop]
        unit_lp = ctx.lowpass(unit)
        # the constant column's share of every warm-up shape [1, exp(-t / tau)], once per fit:
        # its fitting rows, its sums per fold (one-hot product) and its values where scored
        one_hot = (fit_fold[None, :] == np.arange(n_folds)[:, None]).astype(float)
        a0_fit = (unit if use_stop else unit_lp)[fit_rows]
        g00, h0 = float(a0_fit @ a0_fit), float(a0_fit @ b_fit)
        g00_fold, h0_fold = one_hot @ (a0_fit * a0_fit), one_hot @ (a0_fit * b_fit)
        unit_lp_valid, unit_stop = unit_lp[i_valid], unit[i_stop]
        n_train_ok = n_train >= 2
        vars(self).update(
            n_folds=n_folds, fit_rows=fit_rows, fit_fold=fit_fold, b_fit=b_fit, n_train=n_train,
            i_valid=i_valid, f_valid=f_valid, i_stop=i_stop, f_stop=f_stop, r_lp_valid=r_lp_valid,
            r_stop=r_stop, unit_lp=unit_lp, one_hot=one_hot, a0_fit=a0_fit, g00=g00, h0=h0, g00_fold=g00_fold,
            h0_fold=h0_fold, unit_lp_valid=unit_lp_valid, unit_stop=unit_stop, n_train_ok=n_train_ok
        )
        self.cur_sse = float(np.sum(r_lp[valid] ** 2))
        self.t_stop = np.sort(t[stop])

    def fold_sums(self, x):
        """Sum of ``x`` per fold over the fitting rows."""
        return np.bincount(self.fit_fold, weights=x, minlength=self.n_folds)[:self.n_folds]

    def shape_score(self, stop_sse: float, fold_sse: np.ndarray, fold_delta: list) -> float:
        """The score a load shape is chosen by (lower is better) [kW^2 or -].

        With a standstill to fit on, the held-out standstill squared error [kW^2]; else, fitted on
        all seconds, minus the held-out log-likelihood gain on all seconds and on the stops together.
        """
        if self.use_stop:
            return stop_sse
        return -(loglik_gain(self.ctx, self.cur_sse, float(fold_sse.sum()))
                 + standstill_evidence(self.ctx, self.r, self.stop, fold_delta))

    def scored_warmup(self, shape, full=True):
        """:func:`scored` of a shape ``[1, exp(-t / tau)]``: only the decay column is new.

        Without ``full``, fitted on the stops, the score only (the held-out stops' error:
        the smoothed columns and the held-out errors of all seconds are not needed for it).
        """
        ctx, r, unit, stop, use_stop, cur_sse = self.ctx, self.r, self.unit, self.stop, self.use_stop, self.cur_sse
        n_folds, fit_rows, b_fit, i_valid, f_valid, i_stop, f_stop, r_lp_valid, r_stop, one_hot, a0_fit, g00, h0, g00_fold, h0_fold, unit_lp_valid, unit_stop, n_train_ok = self.n_folds, self.fit_rows, self.b_fit, self.i_valid, self.f_valid, self.i_stop, self.f_stop, self.r_lp_valid, self.r_stop, self.one_hot, self.a0_fit, self.g00, self.h0, self.g00_fold, self.h0_fold, self.unit_lp_valid, self.unit_stop, self.n_train_ok
        e1 = shape[:, 1] * unit
        e1_lp = ctx.lowpass(e1) if full or not use_stop else None
        a1_fit = (e1 if use_stop else e1_lp)[fit_rows]
        prods = np.stack([a0_fit * a1_fit, a1_fit * a1_fit, a1_fit * b_fit])
        g01, g11, h1 = prods.sum(axis=1)
        g01_f, g11_f, h1_f = prods @ one_hot.T  # (3, n_folds): each fold's own sums
        # each fold's 2 x 2 normal equations solved at once (nnls_normal's interior solution,
        # the same operations); a fold whose solution leaves the bounds goes through it
        g00_k, a_k, g11_k = g00 - g00_fold, g01 - g01_f, g11 - g11_f
        h0_k, h1_k = h0 - h0_fold, h1 - h1_f
        det = g00_k * g11_k - a_k * a_k
        with np.errstate(divide="ignore", invalid="ignore"):
            x0 = (g11_k * h0_k - a_k * h1_k) / det
            x1 = (g00_k * h1_k - a_k * h0_k) / det
        inside = n_train_ok & (det > 0) & (x0 >= 0) & (x1 >= 0)
        coef = np.zeros((n_folds, 2))
        coef[inside, 0], coef[inside, 1] = x0[inside], x1[inside]
        for k in np.flatnonzero(n_train_ok & ~inside):
            coef[k] = nnls_normal(np.array([[g00_k[k], a_k[k]], [a_k[k], g11_k[k]]]), np.array([h0_k[k], h1_k[k]]))
        c0, c1 = coef[:, 0], coef[:, 1]
        if not full and use_stop:
            d = r_stop - (unit_stop * c0[f_stop] + e1[i_stop] * c1[f_stop])
            return float(d @ d), None, None, None, None, None
        e = r_lp_valid - (unit_lp_valid * c0[f_valid] + e1_lp[i_valid] * c1[f_valid])
        heldout_sq = np.zeros(len(r))
        heldout_sq[i_valid] = e * e
        fold_sse = np.bincount(f_valid, weights=e * e, minlength=n_folds)[:n_folds]
        d = r_stop - (unit_stop * c0[f_stop] + e1[i_stop] * c1[f_stop])
        stop_sse = float(d @ d)
        fold_params = c0 + float(np.mean(shape[i_valid, 1])) * c1
        fold_load = np.column_stack([unit, e1]) @ coef.T
        fold_delta = list(fold_load.T)
        score = self.shape_score(stop_sse, fold_sse, fold_delta)
        coef_all = (nnls_normal(np.array([[g00, g01], [g01, g11]]), np.array([h0, h1]))
                    if len(b_fit) >= 2 else np.zeros(2))
        return score, coef_all, fold_sse, heldout_sq, fold_params, fold_delta

    def scored(self, shape, full=True):
        """Held-out errors of a shape: the smoothed residual, and the standstill seconds.

        Each fold's amplitudes are the non-negative least squares of the fold's training
        rows, from their normal equations (:func:`nnls_normal`: one or two columns; each
        fold's sums are the fitting rows' sums less the fold's own).
        """
        ctx, r, unit, stop, use_stop, cur_sse = self.ctx, self.r, self.unit, self.stop, self.use_stop, self.cur_sse
        n_folds, fit_rows, b_fit, n_train, i_valid, f_valid, i_stop, f_stop, r_lp_valid, r_stop = self.n_folds, self.fit_rows, self.b_fit, self.n_train, self.i_valid, self.f_valid, self.i_stop, self.f_stop, self.r_lp_valid, self.r_stop
        if shape.shape[1] == 2:
            return self.scored_warmup(shape, full)
        cols = shape * unit[:, None]
        cols_lp = ctx.lowpass(cols.T).T  # one moving mean of every column
        a_fit = (cols if use_stop else cols_lp)[fit_rows]
        n_col = a_fit.shape[1]
        gram = a_fit.T @ a_fit
        rhs = a_fit.T @ b_fit
        g_fold = np.empty((n_folds, n_col, n_col))
        for i in range(n_col):
            for j in range(i, n_col):
                g_fold[:, i, j] = g_fold[:, j, i] = self.fold_sums(a_fit[:, i] * a_fit[:, j])
        h_fold = np.column_stack([self.fold_sums(a_fit[:, i] * b_fit) for i in range(n_col)])
        coef = np.zeros((n_folds, n_col))
        for k in range(n_folds):
            if n_train[k] >= n_col:
                coef[k] = nnls_normal(gram - g_fold[k], rhs - h_fold[k])
        pred_lp = cols_lp[i_valid] @ coef.T  # each fold's smoothed load on the valid seconds
        e = r_lp_valid - pred_lp[np.arange(len(i_valid)), f_valid]  # held out: its own fold's
        heldout_sq = np.zeros(len(r))
        heldout_sq[i_valid] = e * e
        fold_sse = np.bincount(f_valid, weights=e * e, minlength=n_folds)[:n_folds]
        fold_load = cols @ coef.T
        d = r_stop - fold_load[i_stop, f_stop]
        stop_sse = float(d @ d)
        fold_params = np.mean((shape[i_valid] @ coef.T), axis=0)
        fold_delta = list(fold_load.T)
        score = self.shape_score(stop_sse, fold_sse, fold_delta)
        coef_all = nnls_normal(gram, rhs) if len(b_fit) >= n_col else np.zeros(n_col)
        return score, coef_all, fold_sse, heldout_sq, fold_params, fold_delta

    def at_tau(self, tau, full=False):
        """``(score, tau, shape, coef, fold_sse, heldout_sq, fold_params, fold_delta)`` of a warm-up, or ``None``."""
        t, t_stop, use_stop = self.t, self.t_stop, self.use_stop
        n_before = int(np.searchsorted(t_stop, tau))  # stopped seconds with t < tau
        if use_stop and min(n_before, len(t_stop) - n_before) < MIN_STANDSTILL_S // 4:
            return None  # the stops cannot tell a decay of this time constant from a constant
        shape = np.empty((len(t), 2))
        shape[:, 0] = 1.0
        np.exp(-t / tau, out=shape[:, 1])
        score, *rest = self.scored(shape, full)
        return (score, tau, shape, *rest)
