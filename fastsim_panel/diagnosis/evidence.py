"""The evidence a candidate effect is judged on, in one place.

* held-out log-likelihood gain of a candidate over the current model (:func:`heldout_evidence`,
  with the recording's AR(1)-effective sample size, :func:`effective_n`), and the same without
  the time block supporting it most (:func:`one_block_evidence`);
* the physical signature in speed bands (:func:`band_signature`), the parameter's search and
  physical range (:func:`edge_or_range`);
* a load's held-out gain on the standstill seconds alone (:func:`standstill_core`,
  :func:`standstill_evidence`);
* the approximate interval of a scalar parameter from its fold fits (:func:`parameter_interval`).

References
----------
Kass, R. E. and Raftery, A. E., "Bayes Factors", J. Am. Stat. Assoc. 90 (1995) 773-795 (evidence scale).
"""

from __future__ import annotations

import numpy as np

from fastsim_panel.compare import moving_mean
from fastsim_panel.diagnosis.context import EffectFit, FitContext
from fastsim_panel.diagnosis.locate import ar1_effective_n
from fastsim_panel.diagnosis.settings import STANDSTILL_MPS

#: speed bands of the signature checks [m/s]: standstill, below 50 km/h, above 80 km/h
URBAN_MAX_MPS = 13.9
HIGHWAY_MIN_MPS = 22.2


def effective_n(residual_kw: np.ndarray, valid: np.ndarray, window_s: int, step_s: float = 1.0) -> float:
    """Effective number of independent samples of a ``window_s``-smoothed residual [-].

    A ``window_s`` moving mean has an integrated autocorrelation time of ``window_s``; the
    second-to-second noise left under it (sensor lag, unmodelled dynamics) is correlated
    too, by the AR(1) factor of :func:`ar1_effective_n` of the residual's fast part (residual
    minus its moving mean).  One value per recording, so every candidate is measured alike.

    A coarse log brought to 1 s by interpolation (``step_s`` > 1) measures once per row: its
    seconds between two rows lie on the straight line between them, and their lag-1
    correlation is the interpolation's, not the noise's.  The fast part is then taken at every
    ``step_s``-th valid second (one value per row) and its AR(1)-effective count scaled back to
    seconds (times ``step_s``): the independent windows are those the rows give.  Of the
    ``step_s`` phases of that stride the one of the largest count is used: on the rows the
    samples are measurements, between them blends of two rows, correlated by the blend.

    Parameters
    ----------
    residual_kw : ndarray
        Residual measured - simulated of the base model, 1 Hz [kW].
    valid : ndarray of bool
        Seconds compared.
    window_s : int
        Moving-mean length of the smoothed residual [s].
    step_s : float, optional
        Sample step of the log the recording was interpolated from [s] (1: a 1 s recording).

    Returns
    -------
    float
        The effective sample size [-], at least 2.
    """
    r = np.where(valid, np.asarray(residual_kw, float), 0.0)
    fast = (r - moving_mean(r, window_s))[valid]
    n = int(np.sum(valid))
    if not n:
        return 2.0
    k = max(int(round(float(step_s))), 1)
    best = max(ar1_effective_n(fast[j::k]) for j in range(min(k, len(fast))))
    return max(best * k / max(window_s, 1), 2.0)


def heldout_evidence(cur_sse: float, fit: EffectFit, ctx: FitContext, separate: tuple[str, ...] = (),
                     own: str = "") -> dict:
    """Held-out log-likelihood gain of a candidate over the current model.

    Gaussian residuals: ``(n_eff / 2) ln(SSE_current / SSE_heldout)``, with the candidate's
    cross-validated (held-out) squared error of the smoothed residual and ``n_eff`` the
    recording's effective sample size (:func:`effective_n`, ``ctx.n_eff``).
    Cross-validation charges the candidate for its parameters (a grade profile's many), so the
    gain is compared with a fixed evidence scale (Kass & Raftery 1995: 1 "positive",
    3 "strong" on the log scale of the likelihood ratio), not with a gain threshold.

    A candidate whose fit carries a gain on separate data in ``detail`` (the keys ``separate``
    its effect names, :attr:`fastsim_panel.diagnosis.effects.base.Effect.separate_evidence`: an
    HVAC load's ``standstill_loglik_gain``, :func:`standstill_evidence`) adds it: the standstill
    seconds measure the load a second time, with the noise of a stopped vehicle, and are a few
    percent of the seconds of the smoothed score, so their gain is added as that of separate data.

    Parameters
    ----------
    cur_sse : float
        Held-out squared error of the smoothed residual of the current model [kW^2 s].
    fit : EffectFit
        The candidate (its ``heldout_sq`` [kW^2], else its ``cv_sse`` [kW^2 s]).
    ctx : FitContext
        The recording (valid seconds, ``n_eff`` [-]).
    separate : tuple of str, optional
        Keys of ``fit.detail`` holding held-out gains on separate data [-].
    own : str, optional
        Key of ``fit.detail`` holding the gain the effect is judged on in place of the gain over
        the current model (:attr:`.effects.base.Effect.evidence_key`); that gain is then kept as
        ``shape_loglik_gain`` [-].

    Returns
    -------
    dict
        ``loglik_gain`` [-] (0 when either error is zero, the separate gains added), ``n_eff``
        [-]; with a separate gain also ``shape_loglik_gain`` and each separate key [-].
    """
    valid = ctx.valid
    new_sse = float(np.sum(fit.heldout_sq[valid])) if fit.heldout_sq is not None else fit.cv_sse
    n_eff = float(ctx.n_eff)
    out = {"loglik_gain": 0.0, "n_eff": n_eff}
    if cur_sse > 0 and new_sse > 0:
        out["loglik_gain"] = 0.5 * n_eff * float(np.log(cur_sse / new_sse))
    if own and fit.detail.get(own) is not None:
        # the effect is judged against a stricter alternative than the current model (the cold
        # start: the current model with a free constant scale); its gain over the current model
        # is kept as the shared one the found candidates are ranked on
        out["shape_loglik_gain"] = out["loglik_gain"]
        out["loglik_gain"] = float(fit.detail[own])
    extra = [(key, float(fit.detail[key])) for key in separate if fit.detail.get(key) is not None]
    if extra:
        # separate data (an HVAC load's standstill seconds: a second measurement of the load, a
        # few % of the smoothed score's seconds): its held-out gain added as that of independent data
        out["shape_loglik_gain"] = out["loglik_gain"]
        for key, gain in extra:
            out[key] = gain
            out["loglik_gain"] += gain
    return out


def one_block_evidence(cur_sq: np.ndarray, fit: EffectFit, ev: dict, ctx: FitContext, block_s: int,
                       separate: tuple[str, ...] = ()) -> float:
    """Held-out evidence of a candidate without the time block that supports it most.

    The held-out log-likelihood gain (:func:`heldout_evidence`) is a sum over the
    cross-validation's time blocks; it is recomputed with the block of largest gain left out
    (its seconds dropped from both squared errors and ``n_eff`` scaled by the seconds kept),
    the gains on separate data (``separate``, as in :func:`heldout_evidence`) added unchanged.  A candidate that has evidence only through one block
    explains a transient there (a heater switched on for the last minutes, a warm-up pulse the
    HVAC shapes do not follow) rather than a property of the trip: in a jackknife over blocks
    its evidence would not survive one deletion.

    Parameters
    ----------
    cur_sq : ndarray
        Squared smoothed residual of the current model per second [kW^2].
    fit : EffectFit
        The candidate (its ``heldout_sq`` [kW^2]; without it the full evidence is returned).
    ev : dict
        Its :func:`heldout_evidence`.
    ctx : FitContext
        The recording (``valid``).
    block_s : int
        Length of a cross-validation block [s].
    separate : tuple of str, optional
        Keys of ``ev`` holding held-out gains on separate data [-].

    Returns
    -------
    float
        The evidence without the most favourable block [-].
    """
    if fit.heldout_sq is None:
        return float(ev["loglik_gain"])
    cand_sq = fit.heldout_sq
    valid = ctx.valid
    blk = np.arange(len(valid)) // max(int(block_s), 1)
    cb = np.bincount(blk, weights=np.where(valid, cur_sq, 0.0))
    nb = np.bincount(blk, weights=np.where(valid, cand_sq, 0.0))
    nv = np.bincount(blk, weights=valid.astype(float))
    b = int(np.argmax(cb - nb))
    cur, new = float(cb.sum() - cb[b]), float(nb.sum() - nb[b])
    kept = float(nv.sum() - nv[b]) / max(float(nv.sum()), 1.0)
    shape = 0.5 * ev["n_eff"] * kept * float(np.log(cur / new)) if cur > 0 and new > 0 else 0.0
    if not separate:
        return shape + 0.0
    for key in separate:
        shape += float(ev.get(key, 0.0))
    return shape


def parameter_interval(fit: EffectFit, z: float = 1.96) -> dict:
    """Approximate 95 % interval of a scalar fit's parameter from its fold fits (jackknife).

    ``value +- z se`` with the jackknife standard error ``se = sqrt((k - 1) / k sum (p_k - mean)^2)``
    of the ``k`` fold fits ``p_k``.

    Parameters
    ----------
    fit : EffectFit
        The fit (its ``fold_params`` and its first numeric parameter).
    z : float, optional
        Normal quantile of the interval [-] (1.96: 95 %).

    Returns
    -------
    dict
        ``{parameter name: [low, high]}`` in the parameter's unit; empty without fold fits.
    """
    if fit.fold_params is None or len(fit.fold_params) < 2:
        return {}
    out = {}
    for name, val in fit.parameters.items():
        if isinstance(val, (int, float)) and not isinstance(val, bool) and name not in ("ambient_temp_c",):
            out[name] = jackknife_interval(float(val), fit.fold_params, z)
            break
    return out


def jackknife_interval(value: float, fold_values, z: float = 1.96) -> list:
    """``[value - z se, value + z se]`` with the jackknife standard error of the fold fits, rounded to 4 digits.

    ``se = sqrt((k - 1) / k sum (p_k - mean)^2)`` of the ``k`` fold fits ``p_k``.

    Parameters
    ----------
    value : float
        The parameter fitted on all data, in its unit.
    fold_values : sequence of float
        The parameter fitted on each fold's training data, in its unit.
    z : float, optional
        Normal quantile of the interval [-] (1.96: 95 %).

    Returns
    -------
    list of float
        ``[low, high]`` in the parameter's unit.
    """
    p = np.asarray(fold_values, float)
    k = len(p)
    se = float(np.sqrt((k - 1) / k * np.sum((p - p.mean()) ** 2)))
    return [round(value - z * se, 4), round(value + z * se, 4)]



def speed_bands(ctx: FitContext, delta: np.ndarray) -> dict:
    """Mean effect [kW] at standstill, below 50 km/h and above 80 km/h.

    Parameters
    ----------
    ctx : FitContext
        The recording (speed [m/s], valid seconds).
    delta : ndarray
        A per-second power [kW].

    Returns
    -------
    dict
        ``standstill``, ``urban``, ``highway`` band means [kW] (NaN for an empty band).
    """
    v = ctx.speed_mps
    out = {}
    for label, m in (("standstill", v < STANDSTILL_MPS), ("urban", (v >= STANDSTILL_MPS) & (v < URBAN_MAX_MPS)),
                     ("highway", v >= HIGHWAY_MIN_MPS)):
        m = m & ctx.valid
        out[label] = float(delta[m].mean()) if m.any() else float("nan")
    return out



def band_signature(ctx: FitContext, delta_kw: np.ndarray, residual_kw: np.ndarray,
                   min_seconds: int = 60, ratio: float = 0.3,
                   required: tuple[str, ...] = (), check_top: bool = True) -> tuple[bool, str]:
    """Check an effect's speed signature against the residual.

    Speed bands: standstill, below 50 km/h, above 80 km/h (each needing ``min_seconds``).  In
    the band where the re-simulated effect is largest, and in the ``required`` bands (e.g.
    standstill for an HVAC load, whose signature is to be present there), the residual must
    have the effect's sign and at least ``ratio`` of its size: an effect that lives at
    standstill cannot explain a residual that vanishes there.

    Parameters
    ----------
    ctx : FitContext
        The recording (speed [m/s] and valid seconds).
    delta_kw : ndarray
        Change of the simulated channel the fitted effect makes [kW].
    residual_kw : ndarray
        Residual the effect is to explain [kW].
    min_seconds : int, optional
        Valid seconds a speed band needs to be checked [s].
    ratio : float, optional
        Smallest fraction of the effect's band mean the residual's band mean must reach [-].
    required : tuple of str, optional
        Bands always checked (``"standstill"``, ``"urban"``, ``"highway"``).
    check_top : bool, optional
        Also check the band where the effect is largest.

    Returns
    -------
    ok : bool
        The residual shows the signature (``True`` when no band has enough seconds).
    why : str
        The mismatching band, or ``""``.
    """
    d_b = speed_bands(ctx, delta_kw)
    r_b = speed_bands(ctx, residual_kw)
    v = ctx.speed_mps
    counts = {"standstill": int(np.sum(ctx.valid & (v < STANDSTILL_MPS))),
              "urban": int(np.sum(ctx.valid & (v >= STANDSTILL_MPS) & (v < URBAN_MAX_MPS))),
              "highway": int(np.sum(ctx.valid & (v >= HIGHWAY_MIN_MPS)))}
    bands = [b for b in d_b if counts[b] >= min_seconds and np.isfinite(d_b[b])]
    if not bands:
        return True, ""
    top_band = max(bands, key=lambda b: abs(d_b[b]))
    for b in bands:
        if (check_top and b == top_band) or b in required:
            if r_b[b] * np.sign(d_b[b]) < ratio * abs(d_b[b]):
                return False, (f"signature mismatch {b}: the effect adds {d_b[b]:+.2f} kW there but the "
                               f"residual is {r_b[b]:+.2f} kW")
    return True, ""


def edge_or_range(fit: EffectFit, param: str, physical: tuple[float, float] | None) -> tuple[bool, str]:
    """A fit on a bound of its search range, or outside the physical range, is no evidence.

    Parameters
    ----------
    fit : EffectFit
        The fitted effect (its ``at_edge`` flag and ``parameters``).
    param : str
        Name of the scalar parameter checked (a key of ``fit.parameters``; unit in the name).
    physical : tuple of float or None
        ``(low, high)`` physically possible range of the parameter, in its unit; ``None``: no
        range check.

    Returns
    -------
    ok : bool
        The parameter is inside its search range and its physical range.
    why : str
        Why not, or ``""``.
    """
    value = float(fit.parameters[param])
    if fit.at_edge:
        return False, f"{param} = {value:g} lies on the bound of its search range: stopped by the bound, not the data"
    if physical is not None and not (physical[0] <= value <= physical[1]):
        return False, f"{param} = {value:g} is outside its physical range {physical[0]:g}-{physical[1]:g}"
    return True, ""



#: an HVAC load is measured directly, when a recording has at least ``MIN_STANDSTILL_S`` of them
STANDSTILL_MARGIN_S = 2
MIN_STANDSTILL_S = 60
#: sensor time constants a standstill second must be away from driving: a first-order sensor
#: still shows exp(-3) = 5 % of the traction or regeneration power of the last second of driving
STANDSTILL_TAU_MULT = 3.0


def standstill_margin_s(sensor_tau_s: float) -> int:
    """Stopped seconds required either side of a standstill second [s].

    At least ``STANDSTILL_MARGIN_S``, and ``STANDSTILL_TAU_MULT`` sensor time constants: within
    them the measured channel still carries the smeared power of the driving before the stop
    (where the model's regeneration, not its base load, decides the residual).

    Parameters
    ----------
    sensor_tau_s : float
        First-order time constant of the measured channel's sensor [s].

    Returns
    -------
    int
        The margin [s].
    """
    return max(STANDSTILL_MARGIN_S, int(np.ceil(STANDSTILL_TAU_MULT * max(float(sensor_tau_s), 0.0))))


def standstill_core(ctx: FitContext) -> np.ndarray:
    """Valid seconds stopped with :func:`standstill_margin_s` stopped seconds either side [bool].

    Parameters
    ----------
    ctx : FitContext
        The recording (speed [m/s], valid seconds, sensor time constant [s]).

    Returns
    -------
    ndarray of bool
        Per second: valid, and speed below 0.1 m/s over the whole margin around it.
    """
    from fastsim_panel.diagnosis.fitting import running_max

    width = 2 * standstill_margin_s(ctx.sensor_tau_s) + 1
    got = ctx._standstill
    if got is None or got[0] is not ctx.valid or got[1] is not ctx.speed_mps or got[2] != width:
        stop = ctx.valid & (running_max(ctx.speed_mps, width) < STANDSTILL_MPS)
        got = ctx._standstill = (ctx.valid, ctx.speed_mps, width, stop)
    return got[3].copy()


def loglik_gain(ctx: FitContext, cur_sse: float, new_sse: float) -> float:
    """Held-out log-likelihood gain ``(n_eff / 2) ln(cur / new)`` of the smoothed residual [-].

    Parameters
    ----------
    ctx : FitContext
        The recording (its ``n_eff`` [-]).
    cur_sse, new_sse : float
        Held-out squared errors of the current and the new model [kW^2 s].

    Returns
    -------
    float
        The gain [-] (0 when either error is zero).
    """
    if cur_sse <= 0 or new_sse <= 0:
        return 0.0
    return 0.5 * float(ctx.n_eff) * float(np.log(cur_sse / new_sse))


def standstill_evidence(ctx: FitContext, residual_kw: np.ndarray, stop: np.ndarray,
                        fold_delta_kw: list[np.ndarray]) -> float:
    """Held-out log-likelihood gain of a load on the standstill seconds alone [-].

    Stopped, an electric vehicle's battery supplies only its auxiliaries: the standstill
    residual measures a missing load directly, with the low noise of a stopped vehicle, where
    the smoothed residual of the whole trip (the shape score) mixes it with every driving
    miss.  Each fold's load (fitted without that fold) predicts the fold's standstill seconds;
    the gain is ``(n_eff / 2) ln(SSE_0 / SSE_load)`` (Gaussian, ``n_eff`` the AR(1)-effective
    size of the standstill residual, :func:`.locate.ar1_effective_n`).
    It is negative when the stopped battery power does not show the load.

    Parameters
    ----------
    ctx : FitContext
        The recording (its folds and valid seconds).
    residual_kw : ndarray
        Residual measured - simulated of the current model [kW].
    stop : ndarray of bool
        The standstill seconds (:func:`standstill_core`).
    fold_delta_kw : list of ndarray
        Per fold, the change of the simulated channel the load fitted without it makes [kW].

    Returns
    -------
    float
        The gain [-]; 0 with fewer than three standstill seconds.
    """
    stop = stop & ctx.valid
    if int(stop.sum()) < 3 or len(fold_delta_kw) != ctx.n_folds:
        return 0.0
    sse0 = float(np.sum(residual_kw[stop] ** 2))
    sse1 = 0.0
    for k, delta in enumerate(fold_delta_kw):
        st = stop & (ctx.folds == k)
        sse1 += float(np.sum((residual_kw[st] - delta[st]) ** 2))
    if sse0 <= 0 or sse1 <= 0:
        return 0.0
    return 0.5 * ar1_effective_n(residual_kw[stop]) * float(np.log(sse0 / sse1))



def fold_scale(trace_lp: np.ndarray, measured_lp: np.ndarray, mask: np.ndarray) -> float:
    """Least-squares constant scale ``a`` of ``measured ~ a trace`` over ``mask`` [-] (1 when the trace is zero).

    Parameters
    ----------
    trace_lp : ndarray
        The smoothed simulated channel [kW].
    measured_lp : ndarray
        The smoothed measured channel [kW].
    mask : ndarray of bool
        The seconds fitted.

    Returns
    -------
    float
        The scale [-].
    """
    t = trace_lp[mask]
    den = float(t @ t)
    return float(t @ measured_lp[mask]) / den if den > 0 else 1.0
