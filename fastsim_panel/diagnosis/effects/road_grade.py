"""Road grade along distance: a piecewise-constant profile fitted on the engine's sensitivity."""

from __future__ import annotations

import numpy as np

from fastsim_panel.diagnosis.context import EffectFit, FitContext, merge_conditions
from fastsim_panel.diagnosis.effects.base import ROAD_ONLY, Effect
from fastsim_panel.diagnosis.fitting import fit_scalar
from fastsim_panel.diagnosis.grade import (
    ProfileDesign,
    choose_warmup,
    credit_net_climb,
    segments_of,
)
from fastsim_panel.diagnosis.locate import time_blocks

#: elevation range from which an evaluation trip must name ``road_grade`` [m]
GRADE_RANGE_MUST_M = 40.0
#: absolute net climb from which an evaluation trip must name ``road_grade`` [m]
GRADE_NET_MUST_M = 30.0
#: elevation range from which an evaluation trip may name ``road_grade`` [m]
GRADE_RANGE_MAY_M = 20.0


class RoadGrade(Effect):
    """Road grade along distance: piecewise-constant grade on fixed-length segments.

    The engine's sensitivity of the source channel to ascent power is measured with
    two simulations at +/- ``probe`` constant grade; the segment grades then solve a
    regularised linear least-squares problem (smoothness penalty on neighbouring
    segments) jointly with nuisance terms (an offset, a cabin warm-up decay;
    :mod:`fastsim_panel.diagnosis.grade`), and the fitted grade is re-simulated.
    """

    name = "road_grade"
    label = "road grade"
    signature = "power ~ v * grade, changing sign along the distance"
    #: a dynamometer has no road
    contexts = ROAD_ONLY
    segment_m = 400.0
    probe = 0.02
    smooth = 1.0  # penalty weight on grade differences between neighbouring segments [-]
    max_grade = 0.15

    def applicable(self, ctx):
        return float(np.sum(ctx.speed_mps)) > 3 * self.segment_m

    def _design(self, ctx, current):
        plus, minus, r0 = ctx.results_all([merge_conditions(current, {"grade": self.probe}),
                                           merge_conditions(current, {"grade": -self.probe}), dict(current)])
        p0 = ctx.channel_of(r0)
        asc_p = np.asarray(plus.ascent_kw, float)
        asc_m = np.asarray(minus.ascent_kw, float)
        ch_p = ctx.channel_of(plus)
        ch_m = ctx.channel_of(minus)
        with np.errstate(divide="ignore", invalid="ignore"):
            s_up = np.where(asc_p > 0.05, (ch_p - p0) / asc_p, 0.0)
            s_dn = np.where(asc_m < -0.05, (ch_m - p0) / asc_m, 0.0)
        # ascent power per unit grade [kW]
        a_unit = asc_p / self.probe
        return p0, s_up, s_dn, a_unit

    def folds(self, ctx: FitContext) -> np.ndarray:
        """Cross-validation folds of the profile: interleaved blocks of one score window.

        With ``ctx.settings.grade_window_folds`` the blocks are ``ctx.score_window_s`` long
        (the settings' ``grade_window_folds`` says why); otherwise the recording's ``ctx.folds``.

        Parameters
        ----------
        ctx : FitContext
            The recording (its settings, folds, score window).

        Returns
        -------
        ndarray of int
            Fold of each second [-].
        """
        if not ctx.settings.grade_window_folds:
            return ctx.folds
        return time_blocks(len(ctx.valid), ctx.n_folds, max(int(ctx.score_window_s), 1))

    def fit(self, ctx, current, current_pred):
        """Fit the profile (:mod:`fastsim_panel.diagnosis.grade`), score its shape, re-simulate it.

        The profile is fitted by ridge least squares jointly with nuisance terms that are not
        grade (fitted, not simulated, not part of the effect): an offset [kW], which takes a
        constant excess (an auxiliary load); a cabin warm-up decay (its time constant chosen
        from the settings' ``grade_warmup_taus_s``), which takes a heater's start-up excess; and, for the
        evidence, a constant grade over the whole trip,
        which is power ~ m g v at every speed, the signature of rolling resistance (or of a
        drivetrain loss) as much as of a steady climb.  The evidence (the held-out scores) is
        the profile's shape: power ~ v * grade changing along the distance (design notes,
        "Diagnosing a mismatch"), its time-weighted mean held at zero, plus the part of that mean
        that no rolling-resistance error can give (the settings' ``grade_net_climb_beyond_rr``,
        :func:`~fastsim_panel.diagnosis.grade.credit_net_climb`): a steady climb steeper than the
        tyres could mimic.  The profile reported and
        simulated keeps its mean (a real net climb or descent), the offset and the warm-up
        decays staying nuisance terms.

        Parameters
        ----------
        ctx : FitContext
            The recording, its folds and the simulation helpers.
        current : dict
            Run conditions of the model with the effects accepted so far.
        current_pred : ndarray
            The source channel simulated with ``current`` [kW].

        Returns
        -------
        EffectFit
            The fitted profile, its re-simulation and held-out scores.
        """
        p0, s_up, s_dn, a_unit = self._design(ctx, current)
        dist = np.concatenate([[0.0], np.cumsum(0.5 * (ctx.speed_mps[1:] + ctx.speed_mps[:-1]))])
        seg, n_seg = segments_of(dist, self.segment_m)
        r = ctx.measured_kw - p0
        folds = self.folds(ctx)
        design, _, fold_fits = choose_warmup(
            ProfileDesign(a_unit, s_up, s_dn, seg, n_seg, self.smooth, self.max_grade), r, ctx.time_s, ctx.valid,
            folds, ctx.n_folds, ctx.lowpass, ctx.settings.grade_warmup_taus_s, return_fold_fits=True)
        rr_range = ctx.settings.grade_net_climb_beyond_rr
        crr = float(getattr(ctx.vehicle, "wheel_rr_coef", 0.0) or 0.0)
        if rr_range is not None and crr > 0:
            fold_fits = credit_net_climb(design, fold_fits, (rr_range[0] - 1.0) * crr, (rr_range[1] - 1.0) * crr)
        fold_sse, heldout_sq = design.heldout(r, ctx.valid, folds, ctx.n_folds, ctx.lowpass, fold_fits)
        g, sens, _ = design.fit(r, ctx.valid, zero_mean=False)
        grade_s = g[seg]
        pred = ctx.run(merge_conditions(current, {"grade": grade_s}))
        coarse = ctx.is_coarse(heldout_sq)
        for _ in range(0 if coarse else 2):  # Gauss-Newton refinement around the fitted profile, re-simulated
            lin = a_unit * sens * grade_s
            g_new, sens, _ = design.fit(ctx.measured_kw - pred + lin, ctx.valid, zero_mean=False)
            pred_new = ctx.run(merge_conditions(current, {"grade": g_new[seg]}))
            if np.sum((ctx.measured_kw - pred_new)[ctx.valid] ** 2) >= np.sum((ctx.measured_kw - pred)[ctx.valid] ** 2):
                break
            g, grade_s, pred = g_new, g_new[seg], pred_new
        elev = np.concatenate([[0.0], np.cumsum(grade_s[1:] * np.diff(dist))])
        g_round = [round(float(x), 5) for x in g]  # grade_s is g[seg]: each segment's grade rounded once
        params = {"grade": [g_round[j] for j in seg.tolist()],
                  "elevation_range_m": round(float(elev.max() - elev.min()), 1),
                  "net_elevation_change_m": round(float(elev[-1]), 1),
                  "segment_m": self.segment_m}
        return EffectFit(self.name, params, {"grade": grade_s}, pred, float(fold_sse.sum()), fold_sse,
                         {"delta_kw": pred - current_pred, "elevation_m": elev, "distance_m": float(dist[-1]),
                          "coarse": coarse},
                         heldout_sq=heldout_sq)

    #: largest net climb or descent of a plausible profile, per distance driven [-]: a physical
    #: bound, the steepest sustained grade of through roads (mountain passes reach 8-10 %), so a
    #: net climb the road can have is never rejected for its size
    max_net_grade = 0.08

    def plausible(self, fit: EffectFit, ctx: FitContext | None = None,
                  residual_kw: np.ndarray | None = None) -> tuple[bool, str]:
        """A profile fitted jointly with an offset may climb one way, within a mean grade bound.

        The offset of :meth:`fit` takes a constant excess, so a one-way climb is a real net
        climb (a trip up a valley); a net climb steeper than ``max_net_grade`` on average over
        the whole trip is no road's: a constant excess in disguise.

        Parameters
        ----------
        fit : EffectFit
            The fitted grade profile (``detail``: ``elevation_m`` [m], ``distance_m`` [m]).
        ctx : FitContext, optional
            Unused (the check needs the profile only).
        residual_kw : ndarray, optional
            Residual measured - simulated of the current model with the other accepted effects
            refitted [kW]; unused.

        Returns
        -------
        ok : bool
            The fit shows the signature.
        why : str
            What was checked (or why it failed), for the candidate table.
        """
        elev = fit.detail["elevation_m"]
        d = np.diff(elev)
        up, down = float(d[d > 0].sum()), float(-d[d < 0].sum())
        net = float(elev[-1])
        dist = max(fit.detail.get("distance_m", 0.0), 1.0)
        ok = max(up, down) > 0 and abs(net) <= self.max_net_grade * dist
        why = f"fitted profile climbs {up:.0f} m and descends {down:.0f} m, net {net:+.0f} m over {dist / 1000:.1f} km"
        return ok, why

    def after_fit(self, fit, ctx, current, current_pred):
        """The profile's net climb refitted on its simulated residual (:func:`refit_net_climb`).

        Only with ``ctx.settings.net_climb_refit`` and a refined fit (a coarse one has too little
        evidence for its net climb to matter).
        """
        if not ctx.settings.net_climb_refit or fit.detail.get("coarse"):
            return fit
        return refit_net_climb(fit, ctx, current, current_pred)

    def regressor(self, time_s, speed_mps, parameters, mass_kg):
        """Climbing power scales with v * grade [m/s] (the fitted grade per second)."""
        v = np.asarray(speed_mps, float)
        g = np.asarray((parameters or {}).get("grade", np.zeros(len(v))), float)
        if g.shape != v.shape:
            g = np.resize(g, v.shape) if g.size else np.zeros(len(v))
        return v * g, np.ones(len(v), bool), "v * grade [m/s]"

    def truth(self, trip):
        """Must from an elevation range of ``GRADE_RANGE_MUST_M`` or a net climb of ``GRADE_NET_MUST_M``,
        may from a range of ``GRADE_RANGE_MAY_M``."""
        rng = trip.elevation_range_m or 0.0
        net = abs(trip.net_climb_m or 0.0)
        if rng >= GRADE_RANGE_MUST_M or net >= GRADE_NET_MUST_M:
            return "must"
        return "may" if rng >= GRADE_RANGE_MAY_M else None

    def explain(self, fit, ctx, residual_kw):
        g = np.asarray(fit.parameters["grade"])
        moving = ctx.valid & (ctx.speed_mps > 1)
        up = float(np.mean(g[moving] > 0.005)) * 100 if moving.any() else 0.0
        dn = float(np.mean(g[moving] < -0.005)) * 100 if moving.any() else 0.0
        return (f"left out: road grade (a per-second grade series; elevation range "
                f"{fit.parameters['elevation_range_m']:.0f} m, net change {fit.parameters['net_elevation_change_m']:+.0f} m). "
                f"Evidence: the residual is proportional to speed at steady speed and changes sign along the "
                f"distance (uphill on {up:.0f} % of the moving time, downhill on {dn:.0f} %), with more recovered "
                f"or less used energy on the descents -> road_grade.")



def refit_net_climb(fit: EffectFit, ctx: FitContext, current: dict, current_pred: np.ndarray) -> EffectFit:
    """The grade profile with its net climb refitted on the residual its simulation leaves.

    A profile's mean grade is power ~ m g v at every speed: rolling resistance, and part of an
    added mass (m g Crr v), have the same signature.  The profile fit chooses that mean jointly
    with nuisance terms that are not simulated (an offset, a cabin warm-up), so the simulated
    profile can carry a net climb or descent that fits only together with them, and a second
    effect with the m g v signature is then "found" where it merely hands the mean back.  Here a
    constant grade is added to the profile's shape and fitted like a scalar effect on the smoothed
    residual of the simulation (the other effects in ``current``): the profile's mean is then the
    one the simulated model needs, and a further candidate has held-out evidence only for what a
    net climb cannot give (the acceleration power of a mass, a load at standstill).  The profile's
    evidence (its shape, held out) is unchanged.

    Parameters
    ----------
    fit : EffectFit
        The fitted profile (:class:`RoadGrade`; its ``grade``
        condition per second [-]).
    ctx : FitContext
        The recording.
    current : dict
        Run conditions of the other effects (the profile is fitted on top of them).
    current_pred : ndarray
        The channel simulated with ``current`` [kW].

    Returns
    -------
    EffectFit
        The profile shifted by the fitted constant grade, re-simulated; ``fit`` itself when the
        shift is zero or does not lower the smoothed squared error.
    """
    grade_s = np.asarray(fit.conditions["grade"], float)
    sf = fit_scalar(ctx, "road_grade net climb", list(ctx.settings.net_climb_grid),
                    lambda p: {"grade": grade_s + float(p)}, current, null=0.0, heldout=False)
    meas = ctx.measured_lp()
    sse_old = float(np.sum((meas - ctx.lowpass(fit.predicted_kw))[ctx.valid] ** 2))
    sse_new = float(np.sum((meas - ctx.lowpass(sf.predicted_kw))[ctx.valid] ** 2))
    if sf.best == 0.0 or sse_new >= sse_old:
        return fit
    shifted = grade_s + float(sf.best)
    dist = np.concatenate([[0.0], np.cumsum(0.5 * (ctx.speed_mps[1:] + ctx.speed_mps[:-1]))])
    elev = np.concatenate([[0.0], np.cumsum(shifted[1:] * np.diff(dist))])
    levels, at = np.unique(shifted, return_inverse=True)  # a segment profile: few distinct grades
    rounded = [round(float(x), 5) for x in levels]
    params = dict(fit.parameters, grade=[rounded[j] for j in at.tolist()],
                  elevation_range_m=round(float(elev.max() - elev.min()), 1),
                  net_elevation_change_m=round(float(elev[-1]), 1))
    detail = dict(fit.detail, delta_kw=sf.predicted_kw - current_pred, elevation_m=elev)
    return EffectFit(fit.effect, params, dict(fit.conditions, grade=shifted), sf.predicted_kw, fit.cv_sse,
                     fit.fold_sse, detail, heldout_sq=fit.heldout_sq, fold_params=fit.fold_params,
                     at_edge=fit.at_edge)

