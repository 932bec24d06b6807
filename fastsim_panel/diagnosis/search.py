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
   blocks) by its held-out log-likelihood gain (Gaussian, AR(1)-effective sample
   size, :func:`heldout_evidence`; an HVAC load adds the held-out gain of its
   standstill seconds, where the battery shows nothing but the auxiliaries); a fit
   on a bound of its search range or outside its physical range, or without its
   physical signature, is no evidence, nor is a gain that is no longer "positive"
   once the one time block supporting it most is left out (:func:`one_block_evidence`:
   a transient, not a property of the trip); a candidate is found when its gain is
   "strong" (``min_evidence``), listed as possible when only "positive"
   (``possible_evidence``); of the found ones the best on the evidence all share
   (the smoothed residual) is kept; every earlier finding is refitted jointly with
   it (a grade profile's net climb refitted on the simulated residual each time,
   :func:`refit_net_climb`); repeat while a significant mismatch remains;
5. ``unexplained`` when a significant mismatch remains that no effect explains.

The context restricts the candidates: a dynamometer test (Argonne D3, or ``context="dyno"``)
has no grade, wind, outside air or cabin climate to miss.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from fastsim_panel import compare
from fastsim_panel.calibration import find_vehicle
from fastsim_panel.compare import CHANNELS, pick_channel
from fastsim_panel.diagnosis import gaps, locate
from fastsim_panel.diagnosis.effects import (  # noqa: F401 (FitContext in annotations)
    EFFECT_NAMES,
    EffectFit,
    FitContext,
    library,
    merge_conditions,
)
from fastsim_panel.diagnosis.locate import ar1_effective_n
from fastsim_panel.errors import InputError, Problem


@dataclass
class Finding:
    """One effect kept by the diagnosis.

    Parameters
    ----------
    effect : str
        Name of the effect (``EFFECT_NAMES``, or ``VEHICLE_EFFECT_NAMES`` for a vehicle-level one).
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

    def to_dict(self) -> dict:
        return {"effect": self.effect, "level": self.level, "explanation": self.explanation,
                "parameters": self.parameters, "interval": self.interval, "evidence": self.evidence,
                "rmse_kw": self.rmse_kw, "energy_error_pct": self.energy_error_pct,
                "heldout_gain_pct": self.heldout_gain_pct}


#: the physical signature each effect is tested for (design notes, "Diagnosing a mismatch")
SIGNATURES = {
    "cold_start": "excess largest at the start, decaying with cumulative fuel",
    "hvac_load": "offset (constant, or decaying as a cold cabin warms up), present at standstill (standstill power)",
    "road_grade": "power ~ v * grade, changing sign along the distance",
    "added_mass": "power ~ acceleration (m a v), concentrated in accelerations",
    "air_density": "power ~ v^3, growing at high speed, absent at standstill",
    "wind": "power ~ v^2 * w, aerodynamic, absent at standstill",
    "rolling_resistance": "power ~ v at all speeds, absent at standstill",
    "powertrain_efficiency": "power ~ traction power (a scale of the engine or motor map)",
    "base_load": "constant accessory power in every recording of the vehicle",
}


def effective_n(residual_kw: np.ndarray, valid: np.ndarray, window_s: int) -> float:
    """Effective number of independent samples of a ``window_s``-smoothed residual [-].

    A ``window_s`` moving mean has an integrated autocorrelation time of ``window_s``; the
    second-to-second noise left under it (sensor lag, unmodelled dynamics) is correlated
    too, by the AR(1) factor of :func:`ar1_effective_n` of the residual's fast part (residual
    minus its moving mean).  One value per recording, so every candidate is measured alike.

    Parameters
    ----------
    residual_kw : ndarray
        Residual measured - simulated of the base model, 1 Hz [kW].
    valid : ndarray of bool
        Seconds compared.
    window_s : int
        Moving-mean length of the smoothed residual [s].

    Returns
    -------
    float
        The effective sample size [-], at least 2.
    """
    from fastsim_panel.compare import moving_mean

    r = np.where(valid, np.asarray(residual_kw, float), 0.0)
    fast = (r - moving_mean(r, window_s))[valid]
    n = int(np.sum(valid))
    return max(ar1_effective_n(fast) / max(window_s, 1), 2.0) if n else 2.0


def heldout_evidence(cur_sse: float, fit: EffectFit, ctx: FitContext) -> dict:
    """Held-out log-likelihood gain of a candidate over the current model.

    Gaussian residuals: ``(n_eff / 2) ln(SSE_current / SSE_heldout)``, with the candidate's
    cross-validated (held-out) squared error of the smoothed residual and ``n_eff`` the
    recording's effective sample size (:func:`effective_n`, ``ctx.n_eff``).
    Cross-validation charges the candidate for its parameters (a grade profile's many), so the
    gain is compared with a fixed evidence scale (Kass & Raftery 1995: 1 "positive",
    3 "strong" on the log scale of the likelihood ratio), not with a gain threshold.

    A candidate whose fit carries ``detail["standstill_loglik_gain"]`` (an HVAC load on a battery
    channel, :func:`fastsim_panel.diagnosis.effects.standstill_evidence`) adds it: the standstill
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

    Returns
    -------
    dict
        ``loglik_gain`` [-] (0 when either error is zero, the standstill gain added), ``n_eff``
        [-]; with a standstill gain also ``shape_loglik_gain`` and ``standstill_loglik_gain`` [-].
    """
    valid = ctx.valid
    new_sse = float(np.sum(fit.heldout_sq[valid])) if fit.heldout_sq is not None else fit.cv_sse
    n_eff = float(ctx.n_eff)
    stand = fit.detail.get("standstill_loglik_gain")
    out = {"loglik_gain": 0.0, "n_eff": n_eff}
    if cur_sse > 0 and new_sse > 0:
        out["loglik_gain"] = 0.5 * n_eff * float(np.log(cur_sse / new_sse))
    if stand is not None:
        # the standstill seconds: a second measurement of a load (a few % of the smoothed score's
        # seconds), its held-out gain added as that of independent data
        out["shape_loglik_gain"] = out["loglik_gain"]
        out["standstill_loglik_gain"] = float(stand)
        out["loglik_gain"] += float(stand)
    return out


def one_block_evidence(cur_sq: np.ndarray, fit: EffectFit, ev: dict, ctx: FitContext, block_s: int) -> float:
    """Held-out evidence of a candidate without the time block that supports it most.

    The held-out log-likelihood gain (:func:`heldout_evidence`) is a sum over the
    cross-validation's time blocks; it is recomputed with the block of largest gain left out
    (its seconds dropped from both squared errors and ``n_eff`` scaled by the seconds kept),
    the standstill gain added unchanged.  A candidate that has evidence only through one block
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

    Returns
    -------
    float
        The evidence without the most favourable block [-].
    """
    if fit.heldout_sq is None:
        return float(ev["loglik_gain"])
    valid = ctx.valid
    blk = np.arange(len(valid)) // max(int(block_s), 1)
    cb = np.bincount(blk, weights=np.where(valid, cur_sq, 0.0))
    nb = np.bincount(blk, weights=np.where(valid, fit.heldout_sq, 0.0))
    nv = np.bincount(blk, weights=valid.astype(float))
    b = int(np.argmax(cb - nb))
    cur, new = float(cb.sum() - cb[b]), float(nb.sum() - nb[b])
    kept = float(nv.sum() - nv[b]) / max(float(nv.sum()), 1.0)
    shape = 0.5 * ev["n_eff"] * kept * float(np.log(cur / new)) if cur > 0 and new > 0 else 0.0
    return shape + float(ev.get("standstill_loglik_gain", 0.0))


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
    p = np.asarray(fit.fold_params, float)
    k = len(p)
    se = float(np.sqrt((k - 1) / k * np.sum((p - p.mean()) ** 2)))
    out = {}
    for name, val in fit.parameters.items():
        if isinstance(val, (int, float)) and not isinstance(val, bool) and name not in ("ambient_temp_c",):
            out[name] = [round(float(val) - z * se, 4), round(float(val) + z * se, 4)]
            break
    return out


def _evidence(eff, ev: dict) -> dict:
    out = {"signature": SIGNATURES.get(eff.name, ""), "heldout_loglik_gain": round(ev["loglik_gain"], 2),
           "n_eff": round(ev["n_eff"], 1)}
    for key in ("shape_loglik_gain", "standstill_loglik_gain"):
        if key in ev:
            out[key] = round(ev[key], 2)
    return out


def _possible(eff, fit: EffectFit, ev: dict, gain: float, ctx: FitContext, resid) -> dict:
    return {"effect": fit.effect, "parameters": {k: v for k, v in fit.parameters.items() if k != "grade"},
            "interval": parameter_interval(fit), "evidence": _evidence(eff, ev),
            "heldout_gain_pct": round(100 * gain, 2),
            "note": "some held-out support, too weak to count as found"}


#: effects a dynamometer test cannot have: no road, no wind, lab air, lab climate
DYNO_EXCLUDED = ("road_grade", "wind", "air_density", "hvac_load")


def air_density_kg_per_m3(ambient_c: float, altitude_m: float = 0.0) -> float:
    """Dry-air density [kg/m3] from temperature [degC] and altitude [m] (ISA pressure, ideal gas).

    ``rho = p / (R T)`` with ``p = 101325 (1 - 2.25577e-5 h)^5.25588`` [Pa] (the International
    Standard Atmosphere's troposphere, ISO 2533) and ``R = 287.05`` J/(kg K).

    Parameters
    ----------
    ambient_c : float
        Air temperature [degC].
    altitude_m : float, optional
        Altitude above sea level [m].

    Returns
    -------
    float
        Air density [kg/m3].
    """
    p_pa = 101325.0 * (1.0 - 2.25577e-5 * altitude_m) ** 5.25588
    return float(p_pa / (287.05 * (ambient_c + 273.15)))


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
        Sensor delay removed from the measured channel [s].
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
        ``candidates`` (every effect tried at each step, with its held-out gain [%]);
        ``possible`` (weakly supported effects, not findings); ``context``.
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
            "possible": self.possible,
            "context": self.context,
        }

    def to_json(self, path) -> None:
        """Write the JSON report atomically (:func:`report.write_json`).

        Parameters
        ----------
        path : str or path-like
            The JSON file to write; its folder is created when missing.
        """
        from fastsim_panel.diagnosis.report import write_json

        write_json(self, path)

    def to_html(self, path) -> None:
        """Write the self-contained Bokeh HTML report atomically (:func:`report.write_html`).

        Parameters
        ----------
        path : str or path-like
            The HTML file to write; its folder is created when missing.
        """
        from fastsim_panel.diagnosis.report import write_html

        write_html(self, path)


#: simulated runs remembered per recording (the same conditions recur across candidates and refits)
RUN_CACHE_SIZE = 48


#: run conditions whose value here is the engine's own default (:class:`fastsim_panel.conditions.Conditions`):
#: given or left out, the same run (checked trace for trace, bit for bit, on the BMW i3 corpus trips);
#: ``aux_kw`` adds to the base load (:func:`merge_conditions`), so a zero one is neutral on any base
NEUTRAL_CONDITIONS = {"added_mass_kg": 0.0, "headwind_mps": 0.0, "aux_kw": 0.0, "rolling_resistance_factor": 1.0}


def _conditions_key(extra: dict, base: dict | None = None):
    """A hashable key of a run-condition dict (arrays by their bytes); ``None`` if not hashable.

    A scalar condition at its neutral value (:data:`NEUTRAL_CONDITIONS`) that the base
    conditions do not set (``aux_kw``: whatever they set) is left out of the key: a grid's
    "no effect" point is the run of the current model, simulated once.
    """
    items = []
    for k in sorted(extra):
        v = extra[k]
        if (k in NEUTRAL_CONDITIONS and (k == "aux_kw" or base is None or k not in base)
                and isinstance(v, (int, float)) and not isinstance(v, bool) and v == NEUTRAL_CONDITIONS[k]):
            continue
        if isinstance(v, np.ndarray):
            items.append((k, "nd", v.shape, v.dtype.str, v.tobytes()))
        else:
            try:
                hash(v)
            except TypeError:
                return None
            items.append((k, v))
    return tuple(items)


def _remember(cache: dict, key, res) -> None:
    if key is None:
        return
    if len(cache) >= RUN_CACHE_SIZE:
        cache.pop(next(iter(cache)))
    cache[key] = res


def _on_one_kernel_thread(batch_many, *args, **kwargs):
    """``batch_many(*args, **kwargs)`` with the engine's batch kernel on one thread.

    A diagnosis simulates its candidate grids in batches of 1 to 9 runs (12 per recording for
    the vehicle-level fit) of a fraction of a millisecond each: too few for the kernel's thread
    pool to pay for its start-up and synchronisation.  Measured on a shared 2-core machine
    (load 4, a 1529 s trip): 1.1 ms per run with two threads against 0.26 ms with one for 9 runs
    (0.46 against 0.25 ms for 36), 0.25 ms one run at a time.
    """
    import numba

    before = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        return batch_many(*args, **kwargs)
    finally:
        numba.set_num_threads(before)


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

    Parameters
    ----------
    recording : Recording
        The recording (its ``path`` names the file in the messages).
    channel : str
        Name of the measured channel (the column named in the messages).
    measured_kw : ndarray
        Measured channel [kW].
    simulated_kw : ndarray
        The vehicle's simulated channel on the recording's speed trace [kW].
    speed_mps : ndarray
        The recording's speed [m/s].
    vehicle_name : str
        Name of the vehicle (for the messages).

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
    """Whether the engine applies a warm-up penalty: a cold start must use more fuel than a hot one.

    Simulates the trace with ``thermal=True`` hot and from -5 degC (engine and ambient); the
    cold run must use more than 0.5 % more energy on the channel.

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
    return e_cold > e_hot * 1.005


#: leave a candidate's last fit unrefined when its held-out evidence cannot make it found or possible
#: (:attr:`fastsim_panel.diagnosis.effects.FitContext.coarse_above_sse`; findings are the same either way)
COARSE_WEAK_CANDIDATES = True
#: refit the simulated grade profile's net climb on the simulated residual (:func:`refit_net_climb`)
NET_CLIMB_REFIT = True
#: constant grades added to a fitted profile when its net climb is refitted [-]
NET_CLIMB_GRID = (-0.012, -0.006, -0.003, 0.0, 0.003, 0.006, 0.012)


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
        The fitted profile (:class:`fastsim_panel.diagnosis.effects.RoadGrade`; its ``grade``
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
    from fastsim_panel.diagnosis.effects import fit_scalar

    grade_s = np.asarray(fit.conditions["grade"], float)
    sf = fit_scalar(ctx, "road_grade net climb", list(NET_CLIMB_GRID),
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


def _diagnose_one(recording, vehicle, *, workbook=None, channel: str | None = None,
             simulate_fn: Callable | None = None, conditions: dict | None = None,
             effects: list[str] | None = None, max_lag_s: int = 10, n_folds: int = 5,
             block_s: int = 60, min_evidence: float = 3.0, window_s: int = 120,
             rel_floor: float = 0.06, max_scatter_rel: float = 0.06,
             max_energy_worsening_pct: float = 1.0, strong_evidence: float = 6.0,
             possible_evidence: float = 1.0, max_findings: int = 3, context: str | None = None,
             ambient_c: float | None = None, altitude_m: float | None = None) -> DiagnosisReport:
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
    min_evidence : float
        Smallest held-out log-likelihood gain for an effect to be found [-]
        (:func:`heldout_evidence`; 3 = "strong" on Kass & Raftery's scale).
    window_s, rel_floor : float
        Mismatch windows: moving-average length [s] and practical significance floor as a
        fraction of the mean absolute measured power [-] (see :func:`locate.locate_mismatch`).
    max_scatter_rel : float
        Cap on the model's window-mean scatter used as the significance yardstick, as a
        fraction of the mean absolute measured power [-].
    max_energy_worsening_pct : float
        A candidate that makes the whole-recording energy error worse by more than this many
        percentage points is rejected (it trades energy for shape, explaining nothing) [%],
        unless its held-out evidence reaches ``strong_evidence``.
    strong_evidence : float
        Held-out log-likelihood gain an additional effect needs once no significant mismatch
        remains [-].
    possible_evidence : float
        Held-out log-likelihood gain from which an effect not found is listed as possible [-].
    max_findings : int
        Most effects reported [-].
    context : str, optional
        ``"road"`` or ``"dyno"``; default ``"dyno"`` for an Argonne D3 (chassis dynamometer)
        recording, else ``"road"``.  A dynamometer test has no road grade, no wind, laboratory
        air and a controlled cell climate: those candidates are never tried.
    ambient_c, altitude_m : float, optional
        Known ambient temperature [degC] and altitude [m] of a road recording: the air density
        follows (:func:`air_density_kg_per_m3`) and is not fitted.

    Returns
    -------
    DiagnosisReport

    Raises
    ------
    InputError
        Unknown effect or vehicle, no usable measured channel, a recording too short for the
        cross-validation, or units that cannot be right (:func:`check_units`).
    """
    recording = _load(recording)
    vehicle = _resolve_vehicle(vehicle, workbook)
    batch_many = None
    if simulate_fn is None:  # the engine: candidate grids go through its batch kernel
        from fastsim_panel.engine import simulate as simulate_fn
        from fastsim_panel.engine import simulate_many as batch_many
    if effects is not None:
        unknown = sorted(set(effects) - set(EFFECT_NAMES))
        if unknown:
            raise InputError(Problem(f"unknown effect(s) {', '.join(unknown)}; known: {', '.join(EFFECT_NAMES)}"))
    kind = context or ("dyno" if getattr(recording, "source_format", "") == "anl_d3" else "road")
    if kind not in ("road", "dyno"):
        raise InputError(Problem(f"unknown context {kind!r}; one of road, dyno"))
    excluded = list(DYNO_EXCLUDED) if kind == "dyno" else []
    ctx_info: dict = {"kind": kind}
    base_extra: dict = {}
    if kind == "road" and ambient_c is not None:
        rho = air_density_kg_per_m3(float(ambient_c), float(altitude_m or 0.0))
        base_extra["air_density_kg_per_m3"] = rho
        excluded.append("air_density")
        ctx_info.update(ambient_c=float(ambient_c), altitude_m=float(altitude_m or 0.0),
                        air_density_kg_per_m3=round(rho, 4))
    elif kind == "road" and altitude_m is not None:
        ctx_info["altitude_m"] = float(altitude_m)
    ctx_info["excluded_effects"] = excluded
    context = ctx_info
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
    base = merge_conditions(base_extra, dict(conditions or {}))
    chans = recording.channels
    ambient = 22.0 if ambient_c is None else float(ambient_c)
    if ambient_c is None and "ambient_temp_c" in chans and np.isfinite(np.asarray(chans["ambient_temp_c"], float)).any():
        ambient = float(np.nanmean(np.asarray(chans["ambient_temp_c"], float)))

    cache: dict = {}

    def run_result(extra: dict):
        key = _conditions_key(extra, base)
        if key is not None and key in cache:
            return cache[key]
        res = simulate_fn(vehicle, cycle, **merge_conditions(base, extra))
        _remember(cache, key, res)
        return res

    tau = 0.0
    channels: dict = {}  # (id(result), tau) -> (result, channel): each result is filtered once

    run_result_many = None
    if batch_many is not None:
        def run_result_many(extras: list) -> list:
            keys = [_conditions_key(e, base) for e in extras]
            todo = [i for i, k in enumerate(keys) if k is None or k not in cache]
            out = [cache.get(k) if k is not None else None for k in keys]
            if todo:
                res = _on_one_kernel_thread(batch_many, [vehicle] * len(todo), [cycle] * len(todo),
                                            conditions=[merge_conditions(base, extras[i]) for i in todo],
                                            pairwise=True)
                for i, r in zip(todo, res, strict=True):
                    out[i] = r
                    _remember(cache, keys[i], r)
                # the batch's sensor-filtered channels in one filter call (channel_of reads them)
                rows = compare.first_order_lag(np.array([np.asarray(getattr(r, attr), float) for r in res]), tau)
                for r, row in zip(res, rows, strict=True):
                    _remember(channels, (id(r), tau), (r, row))
            return out

    def channel_of(res) -> np.ndarray:  # the simulated channel as the sensor sees it (a copy)
        key = (id(res), tau)
        got = channels.get(key)
        if got is None or got[0] is not res:
            got = (res, compare.first_order_lag(np.asarray(getattr(res, attr), float), tau))
            _remember(channels, key, got)
        return got[1].copy()

    def run(extra: dict) -> np.ndarray:
        return channel_of(run_result(extra))

    lag, tau = compare.estimate_sensor(measured_raw, run({}), max_lag_s)
    baseline_kw = run({})
    check_units(recording, chan, measured_raw, baseline_kw, np.asarray(cycle.speed_mps, float), vehicle.name)
    measured, valid, key_off = compare.align_measured(measured_raw, finite, lag, cycle.speed_mps, chan)
    bridged = gaps.bridged_seconds(cycle.speed_mps, measured_raw)  # a gap filled by straight lines
    valid &= ~(bridged | (compare.shift_series(bridged.astype(float), lag) > 0.5))
    if int(valid.sum()) < n_folds * block_s:
        raise InputError(Problem(f"only {int(valid.sum())} s of measured '{chan}' outside gaps bridged by straight "
                                 f"lines ({int(bridged.sum())} s): a diagnosis needs at least {n_folds * block_s} s",
                                 file=str(getattr(recording, "path", "") or "recording"), column=chan))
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
    lib = [e for e in library() if e.name in names and e.name not in excluded]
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
                     sensor_tau_s=float(tau), run_result_many=run_result_many)
    ctx.n_eff = effective_n(meas_v - baseline_kw, valid, ctx.score_window_s)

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

    # a candidate's last fit is left coarse (unrefined point estimate, FitContext.coarse_above_sse)
    # when its held-out evidence is below every threshold that could use it: found, or possible
    least_evidence = min(min_evidence, possible_evidence, strong_evidence)

    def fit_effect(eff, cur: dict, pred_cur: np.ndarray, cur_sse: float | None = None) -> EffectFit:
        """Fit ``eff`` on top of ``cur``; with ``cur_sse`` (the candidate's last fit), coarse when hopeless."""
        if (COARSE_WEAK_CANDIDATES and eff.evidence_is_heldout_sse and cur_sse is not None and cur_sse > 0
                and ctx.n_eff > 0):
            ctx.coarse_above_sse = cur_sse * float(np.exp(-2.0 * least_evidence / ctx.n_eff)) * (1.0 + 1e-9)
        try:
            fit = eff.fit(ctx, cur, pred_cur)
        finally:
            ctx.coarse_above_sse = None
        if fit.effect == "road_grade" and NET_CLIMB_REFIT and not fit.detail.get("coarse"):
            fit = refit_net_climb(fit, ctx, cur, pred_cur)
        return fit

    def fit_jointly(eff, fits: list[EffectFit], cur_sse: float) -> tuple[EffectFit, list[EffectFit], np.ndarray]:
        """Fit ``eff`` on top of ``fits``, refit each earlier effect given the others, refit ``eff``.

        One backfitting pass: an effect found first (e.g. an HVAC offset) may have absorbed part
        of the one found now (e.g. a headwind); refitting lets the pair share the residual.
        ``cur_sse``: the current model's held-out SSE, against which the last fit of ``eff`` is
        scored (left coarse when hopeless).
        """
        cur = combined(fits)
        pred_cur = run(cur) if fits else baseline_kw
        new = fit_effect(eff, cur, pred_cur, cur_sse if not fits else None)
        if not fits:
            return new, [], meas_v - pred_cur
        refit = list(fits)
        for i, old in enumerate(refit):
            others = combined([f for j, f in enumerate(refit) if j != i] + [new])
            refit[i] = fit_effect(by_name[old.effect], others, run(others))
        cur = combined(refit)
        pred_cur = run(cur)
        new = fit_effect(eff, cur, pred_cur, cur_sse)
        return new, refit, meas_v - pred_cur

    def evaluate(fits: list[EffectFit], pred, step_no: int, rows: list | None):
        """Every candidate fitted on top of ``fits`` (jointly refitted), scored against ``pred``.

        Returns the acceptable ones as ``(evidence, gain, fit, ev, refit, residual)``, best first;
        appends a row per candidate to ``rows`` (the candidate table) when given.
        """
        cur_err = meas_v - pred
        cur_lp = ctx.lowpass(cur_err)
        cur_fold = np.array([np.sum(cur_lp[valid & (ctx.folds == k)] ** 2) for k in range(n_folds)])
        cur_sse = float(cur_fold.sum())
        e_before = compare.energy_error_pct(meas_v[valid], pred[valid])
        out: list[tuple] = []
        for eff in lib:
            if any(f.effect == eff.name for f in fits) or not eff.applicable(ctx):
                continue
            fit, refit, resid_others = fit_jointly(eff, fits, cur_sse)
            gain = 1.0 - fit.cv_sse / cur_sse if cur_sse > 0 else 0.0
            n_better = int(np.sum(fit.fold_sse < cur_fold))
            ev = heldout_evidence(cur_sse, fit, ctx)
            ok, why = eff.plausible(fit, ctx, resid_others)
            e_after = compare.energy_error_pct(meas_v[valid], fit.predicted_kw[valid])
            # strong held-out evidence is itself the evidence: after a joint refit an earlier effect
            # (a grade profile's net climb) may give back energy it had absorbed from this one
            if (ok and ev["loglik_gain"] < strong_evidence
                    and abs(e_after) > abs(e_before) + max_energy_worsening_pct):
                ok, why = False, (f"would worsen the energy error from {e_before:+.1f} % to {e_after:+.1f} %: "
                                  "it does not explain the mismatch")
            drop1 = one_block_evidence(cur_lp ** 2, fit, ev, ctx, block_s)
            if ok and drop1 < possible_evidence:
                ok, why = False, (f"its held-out evidence rests on one {block_s} s block: {drop1:+.2f} without "
                                  "it (a transient the effect does not describe)")
            if rows is not None:
                row = {"step": step_no, "effect": eff.name, "heldout_gain_pct": round(100 * gain, 2),
                       "folds_improved": n_better, "heldout_loglik_gain": round(ev["loglik_gain"], 2),
                       "n_eff": round(ev["n_eff"], 1), "signature_ok": ok, "note": why,
                       "parameters": {k: v for k, v in fit.parameters.items() if k not in ("grade", "shape")}}
                if "standstill_loglik_gain" in ev:
                    row["standstill_loglik_gain"] = round(ev["standstill_loglik_gain"], 2)
                row["loglik_gain_without_best_block"] = round(drop1, 2)
                rows.append(row)
            if ok:
                out.append((ev["loglik_gain"], gain, fit, ev, refit, resid_others))
        out.sort(key=lambda s: -s[0])
        return out

    possible: list[dict] = []
    while (remaining or findings) and len(findings) < max_findings:
        # after a finding, the search goes on while a significant mismatch remains; once none
        # does, a further effect must clear the stricter ``strong_evidence`` to be kept
        need = min_evidence if remaining else strong_evidence
        step = evaluate(accepted, current_pred, len(findings) + 1, candidates)
        found = [s for s in step if s[0] >= need]
        if not found:
            # what has some held-out support but not enough: reported as possible, not found
            possible = [_possible(by_name[s[2].effect], s[2], s[3], s[1], ctx, s[5]) for s in step
                        if s[0] >= possible_evidence]
            break
        # an effect is found on all its evidence, but the found ones are ranked on the data they
        # share, the smoothed residual of every second: only an HVAC load has a second measurement
        # (the standstill seconds), and ranking on it would favour the effect tested on more data
        found.sort(key=lambda s: -s[3].get("shape_loglik_gain", s[0]))
        _, gain, fit, ev, refit, resid_others = found[0]
        explanation = by_name[fit.effect].explain(fit, ctx, resid_others)
        for finding, updated in zip(findings, refit, strict=True):  # parameters after the joint refit
            finding.parameters = updated.parameters
            finding.interval = parameter_interval(updated)
        accepted = refit + [fit]
        current = combined(accepted)
        current_pred = fit.predicted_kw
        m = _metrics(meas_v, current_pred, valid)
        findings.append(Finding(fit.effect, explanation, fit.parameters, m["rmse_kw"], m["energy_error_pct"],
                                round(100 * gain, 2), evidence=_evidence(by_name[fit.effect], ev),
                                interval=parameter_interval(fit)))
        remaining = windows_of(current_pred)
    unexplained = bool(remaining)
    return DiagnosisReport(
        vehicle=vehicle.name, channel=chan, lag_s=int(lag), sensor_tau_s=tau, noise_kw=round(sigma, 4),
        baseline=_metrics(meas_v, baseline_kw, valid), final=_metrics(meas_v, current_pred, valid),
        mismatch=mismatch, remaining=remaining, findings=findings, unexplained=unexplained,
        key_off_s=int(key_off.sum()),
        candidates=candidates, possible=possible, context=context, time_s=t, measured_kw=meas_v, baseline_kw=baseline_kw,
        final_kw=current_pred, final_conditions=current)


# ----------------------------------------------------------------------------- several recordings

def _load(recording):
    if isinstance(recording, (str, bytes)) or hasattr(recording, "__fspath__"):
        from fastsim_panel.recordings import load_recording

        return load_recording(recording)
    return recording


def _kind_of(recording, context: str | None) -> str:
    return context or ("dyno" if getattr(recording, "source_format", "") == "anl_d3" else "road")


def _simulate_many_fn(simulate_fn):
    """A ``simulate_many``-like callable: the engine's batch kernel (on one thread, see
    :func:`_on_one_kernel_thread`), or ``simulate_fn`` run after run."""
    if simulate_fn is None:
        from fastsim_panel.engine import simulate_many

        return functools.partial(_on_one_kernel_thread, simulate_many)

    def many(vehicles, cycles, conditions=None, pairwise=True):
        return [simulate_fn(v, c, **dict(k or {})) for v, c, k in zip(vehicles, cycles, conditions, strict=True)]

    return many


def prepare_trip(recording, vehicle, *, channel: str | None = None, simulate_fn: Callable | None = None,
                 conditions: dict | None = None, max_lag_s: int = 10, n_folds: int = 5, block_s: int = 60,
                 context: str | None = None, ambient_c: float | None = None,
                 altitude_m: float | None = None, score_window_s: int = 15):
    """One recording made ready for the vehicle-level fit (:class:`vehicle_level.TripData`).

    The same steps as the trip search: measured channel, sensor delay and time constant,
    aligned valid seconds, cross-validation folds, effective sample size of the smoothed residual.

    Parameters
    ----------
    recording : Recording
        A loaded recording (1 Hz speed [m/s] and measured channel [kW]).
    vehicle : Vehicle
        The vehicle as given (before any vehicle-level correction).
    channel : str, optional
        ``"fuel_power_kw"`` or ``"battery_power_kw"`` [kW]; default from the powertrain.
    simulate_fn : callable, optional
        ``simulate_fn(vehicle, cycle, **conditions) -> SimResult``; default
        :func:`fastsim_panel.engine.simulate`.
    conditions : dict, optional
        Known run conditions applied to every simulation.
    max_lag_s : int, optional
        Largest sensor delay searched [s].
    n_folds : int, optional
        Cross-validation folds [-].
    block_s : int, optional
        Length of the interleaved cross-validation blocks [s].
    context : str, optional
        ``"road"`` or ``"dyno"`` (default: ``"dyno"`` for an Argonne D3 recording).
    ambient_c : float, optional
        Known ambient temperature of a road recording [degC] (sets the air density).
    altitude_m : float, optional
        Known altitude of a road recording [m].
    score_window_s : int, optional
        Moving-mean length of the smoothed residual [s].

    Returns
    -------
    TripData
    """
    from fastsim_panel.diagnosis.vehicle_level import TripData

    if simulate_fn is None:
        from fastsim_panel.engine import simulate as simulate_fn
    kind = _kind_of(recording, context)
    base: dict = {}
    if kind == "road" and ambient_c is not None:
        base["air_density_kg_per_m3"] = air_density_kg_per_m3(float(ambient_c), float(altitude_m or 0.0))
    base = merge_conditions(base, dict(conditions or {}))
    chan = pick_channel(recording, vehicle, channel)
    attr = CHANNELS[chan]
    cycle = recording.to_cycle()
    raw = np.asarray(recording.channels[chan], float)
    finite = np.isfinite(raw)
    raw = np.where(finite, raw, 0.0)
    sim0 = np.asarray(getattr(simulate_fn(vehicle, cycle, **base), attr), float)
    lag, tau = compare.estimate_sensor(raw, sim0, max_lag_s)
    sim0 = compare.first_order_lag(sim0, tau)
    measured, valid, _ = compare.align_measured(raw, finite, lag, cycle.speed_mps, chan)
    meas_v = np.where(valid, measured, sim0)
    n = len(cycle.time_s)
    from pathlib import Path

    path = getattr(recording, "path", None)
    name = str(getattr(recording, "name", "") or "")
    if path and name in ("", "recording"):  # a case folder's recording.csv: name it by its folder
        p = Path(path)
        name = p.parent.name if p.stem == "recording" else p.stem
    name = name or "recording"
    return TripData(name=name, cycle=cycle, measured_kw=meas_v, valid=valid, tau_s=float(tau), attr=attr,
                    conditions=base, folds=locate.time_blocks(n, n_folds, block_s),
                    n_eff=effective_n(meas_v - sim0, valid, score_window_s), hvac_possible=(kind == "road"))


#: what a vehicle-level correction cannot be told from on one recording
ONE_RECORDING_NOTE = ("one recording cannot tell a vehicle-level correction from trip-level physics "
                      "(an efficiency error from a trip load): diagnose several recordings of this vehicle together")


def corrected_vehicle(vehicle, vfit, found: set[str], name: str | None = None):
    """The vehicle with the found vehicle-level corrections applied (``vehicle.replace``).

    Parameters
    ----------
    vehicle : Vehicle
        The vehicle as given.
    vfit : VehicleFit
        The shared fit (:func:`vehicle_level.fit_vehicle_level`): map scale [-], base load [kW].
    found : set of str
        The vehicle-level findings to apply (``"powertrain_efficiency"``, ``"base_load"``).
    name : str, optional
        Name of the corrected vehicle (default ``"<name> (calibrated)"``).

    Returns
    -------
    Vehicle
        The map scaled and / or ``aux_power_kw`` [kW] raised by the base load.
    """
    from fastsim_panel.calibration import apply_parameters

    out = vehicle
    if "powertrain_efficiency" in found:
        out = apply_parameters(vehicle, {vfit.scale_name: vfit.scale})
    if "base_load" in found:
        out = out.replace(aux_power_kw=float(vehicle.aux_power_kw) + float(vfit.base_load_kw))
    return out.replace(name=name or f"{vehicle.name} (calibrated)")


def _vehicle_findings(vehicle, vfit, min_evidence: float, possible_evidence: float, n_rec: int):
    """Vehicle-level findings (and possible ones) from a :class:`vehicle_level.VehicleFit`."""
    found, possible = [], []
    scale_ok = not vfit.scale_at_edge
    new_aux = float(vehicle.aux_power_kw) + vfit.base_load_kw
    base_ok = new_aux >= 0.0 and abs(vfit.base_load_kw) < 3.0
    items = (
        ("powertrain_efficiency", {vfit.scale_name: vfit.scale}, {vfit.scale_name: vfit.scale_interval},
         vfit.scale_evidence, scale_ok and abs(vfit.scale - 1.0) >= 0.005,
         f"the {'engine' if vfit.scale_name == 'fc_eff_scale' else 'motor'} efficiency map x{vfit.scale:.3f} "
         f"fits all {n_rec} recording(s): residual proportional to the modelled source power"),
        ("base_load", {"base_load_kw": vfit.base_load_kw, "aux_power_kw": round(new_aux, 3)},
         {"base_load_kw": vfit.base_load_interval}, vfit.base_load_evidence, base_ok,
         f"accessory power {vfit.base_load_kw:+.2f} kW in every recording (aux_power_kw "
         f"{vehicle.aux_power_kw:.2f} -> {new_aux:.2f} kW)"),
    )
    nulls = {"powertrain_efficiency": 1.0, "base_load": 0.0}
    for eff, params, interval, ev, ok, text in items:
        lo, hi = next(iter(interval.values()))
        consistent = not (lo <= nulls[eff] <= hi)
        evidence = {"signature": SIGNATURES[eff], "heldout_loglik_gain": ev, "recordings": n_rec,
                    "interval_excludes_null": consistent}
        # several recordings: strong held-out evidence summed over them, as a trip-level finding needs
        # (a fold interval excluding "no correction" with weaker evidence is only possible: on the
        # summer i3 trips such a motor-map scale took part of the AC loads from the trip diagnoses)
        if ok and n_rec > 1 and ev >= min_evidence:
            found.append((eff, params, interval, evidence, text))
        elif ok and ev >= possible_evidence:
            possible.append({"effect": eff, "level": "vehicle", "parameters": params, "interval": interval,
                             "evidence": evidence, "note": ONE_RECORDING_NOTE if n_rec == 1 else
                             "some held-out support across the recordings, too weak to count as found"})
    return found, possible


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
    """

    vehicle_name: str
    vehicle: object
    findings: list
    possible: list
    reports: list
    fit: dict = field(default_factory=dict)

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
                "vehicle_fit": self.fit, "recordings": recs}

    def to_json(self, path) -> None:
        """Write :meth:`to_dict` as JSON atomically (a new file).

        Parameters
        ----------
        path : str or path-like
            The JSON file to write.
        """
        import json

        from fastsim_panel._io import atomic_write_text

        atomic_write_text(path, json.dumps(self.to_dict(), indent=2, default=_json_default))


def _json_default(o):
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, np.generic):
        return o.item()
    raise TypeError(type(o).__name__)


def diagnose(recording, vehicle, *, workbook=None, simulate_fn: Callable | None = None,
             min_evidence: float = 3.0, possible_evidence: float = 1.0, **options):
    """Diagnose which physics is missing from the model of one recording, or of several of one vehicle.

    With one recording (not a list) this is :func:`_diagnose_one` (all its parameters), and a
    vehicle-level correction the recording supports is listed in ``possible`` with
    ``level="vehicle"``: one recording cannot tell an efficiency error from a trip load.

    With a list of recordings of one vehicle, the vehicle-level parameters (``powertrain_efficiency``:
    the engine or motor map scale; ``base_load``: constant accessory power [kW]) are fitted once,
    jointly across all of them (shared parameters, per-recording offsets;
    :func:`vehicle_level.fit_vehicle_level`), the found ones applied to the vehicle, and each
    recording diagnosed with the corrected vehicle for its trip-level effects.

    Parameters
    ----------
    recording : Recording, path, or list of these
    vehicle : Vehicle or str
    workbook, simulate_fn, min_evidence, possible_evidence, **options
        As in :func:`_diagnose_one` (``channel``, ``conditions``, ``effects``, ``context``,
        ``ambient_c``, ``altitude_m``, ...).

    Returns
    -------
    DiagnosisReport
        For one recording.
    VehicleDiagnosisReport
        For a list of recordings.
    """
    # the fits are many small linear-algebra calls: one BLAS thread is several times faster than
    # BLAS's own threads competing with numba's and other processes (benchmarks/diagnose_many.md)
    with _blas_controller().limit(limits=1, user_api="blas"):
        return _diagnose(recording, vehicle, workbook=workbook, simulate_fn=simulate_fn,
                         min_evidence=min_evidence, possible_evidence=possible_evidence, **options)


_BLAS: list = []  # [(len(sys.modules) when found, ThreadpoolController)]


def _blas_controller():
    """The process's ``threadpoolctl.ThreadpoolController``, found again after new imports.

    Finding the loaded BLAS libraries takes a few milliseconds of CPU on every
    ``threadpool_limits`` call (a third of a FASTSim run); they are loaded by importing
    extension modules, so the controller is kept until ``sys.modules`` grows.
    """
    import sys

    from threadpoolctl import ThreadpoolController

    if not _BLAS or _BLAS[0][0] != len(sys.modules):
        _BLAS[:] = [(len(sys.modules), ThreadpoolController())]
    return _BLAS[0][1]


def _diagnose(recording, vehicle, *, workbook=None, simulate_fn: Callable | None = None,
              min_evidence: float = 3.0, possible_evidence: float = 1.0, **options):
    """:func:`diagnose` with the thread limits in place."""
    from fastsim_panel.diagnosis.vehicle_level import fit_vehicle_level

    vehicle = _resolve_vehicle(vehicle, workbook)
    prep_keys = ("channel", "conditions", "max_lag_s", "n_folds", "block_s", "context", "ambient_c", "altitude_m")
    prep_opts = {k: options[k] for k in prep_keys if k in options}
    n_folds = int(options.get("n_folds", 5))
    if not isinstance(recording, (list, tuple)):
        rec = _load(recording)
        report = _diagnose_one(rec, vehicle, simulate_fn=simulate_fn, min_evidence=min_evidence,
                               possible_evidence=possible_evidence, **options)
        try:
            trip = prepare_trip(rec, vehicle, simulate_fn=simulate_fn, **prep_opts)
            vfit = fit_vehicle_level(vehicle, [trip], _simulate_many_fn(simulate_fn), n_folds=n_folds)
        except (InputError, ValueError):
            return report
        _, possible = _vehicle_findings(vehicle, vfit, min_evidence, possible_evidence, 1)
        report.possible = list(report.possible) + possible
        return report
    if not recording:
        raise InputError(Problem("no recordings to diagnose"))
    recs = [_load(r) for r in recording]
    trips = [prepare_trip(r, vehicle, simulate_fn=simulate_fn, **prep_opts) for r in recs]
    vfit = fit_vehicle_level(vehicle, trips, _simulate_many_fn(simulate_fn), n_folds=n_folds)
    found, possible = _vehicle_findings(vehicle, vfit, min_evidence, possible_evidence, len(trips))
    names = {f[0] for f in found}
    fixed = corrected_vehicle(vehicle, vfit, names)
    reports = [_diagnose_one(r, fixed, simulate_fn=simulate_fn, min_evidence=min_evidence,
                             possible_evidence=possible_evidence, **options) for r in recs]
    pooled_before = _pooled_energy_error(trips, vfit)
    meas = sum(float(np.sum(r.measured_kw)) for r in reports)
    sim = sum(float(np.sum(r.baseline_kw)) for r in reports)
    pooled_after = 100.0 * (meas - sim) / abs(meas) if meas else 0.0
    rmse_after = float(np.sqrt(np.mean(np.concatenate([(r.measured_kw - r.baseline_kw) ** 2 for r in reports]))))
    findings = [Finding(eff, text, params, round(rmse_after, 4), round(pooled_after, 3), 0.0,
                        evidence=evidence, interval=interval, level="vehicle")
                for eff, params, interval, evidence, text in found]
    if len(recs) == 1:
        possible = [dict(p, note=ONE_RECORDING_NOTE) for p in possible]
    fit = {"scale_name": vfit.scale_name, "scale": vfit.scale, "scale_interval": vfit.scale_interval,
           "scale_loglik_gain": vfit.scale_evidence, "scale_at_edge": vfit.scale_at_edge,
           "base_load_kw": vfit.base_load_kw, "base_load_interval": vfit.base_load_interval,
           "base_load_loglik_gain": vfit.base_load_evidence,
           "energy_error_pct_before": round(pooled_before, 3), "energy_error_pct_after": round(pooled_after, 3),
           "per_recording": [dict(pt, energy_error_pct_after=r.baseline["energy_error_pct"])
                             for pt, r in zip(vfit.per_trip, reports, strict=True)]}
    return VehicleDiagnosisReport(vehicle.name, fixed, findings, possible, reports, fit)


def _pooled_energy_error(trips, vfit) -> float:
    """Energy error [%] of all recordings together with the original vehicle (positive = model too low)."""
    meas = sum(float(np.sum(t.measured_kw[t.valid])) for t in trips)
    return 100.0 * sum(float(e) for e in vfit.meas_minus_sim_kws) / abs(meas) if meas else 0.0
