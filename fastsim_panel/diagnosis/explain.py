"""What a diagnosis says in an engineer's words: confidence, energy, channels, the remaining mismatch.

Pure functions of the diagnosis' numbers, shared by the JSON report, the command line and the
dashboard so that all three say the same:

* :func:`confidence` maps a held-out log-likelihood gain to the words of the Kass & Raftery
  (1995) scale with the thresholds of :class:`.settings.DiagnosisSettings`;
* :func:`null_in_interval`: whether a parameter's 95 % interval includes the value of "no
  effect" (such an effect is never *found*, only possible);
* :func:`residual_scaling`: what the remaining mismatch scales with (time, distance, v^3,
  acceleration, a drift along the trip), by least squares on per-second regressors;
* :func:`channels_report`: which channels of a recording the diagnosis used, and which it ignored;
* :func:`lag_text`: the sensor delay in positive words;
* :func:`summary_text`: the one-paragraph summary of a report.

References
----------
Kass, R. E. and Raftery, A. E., "Bayes Factors", J. Am. Stat. Assoc. 90 (1995) 773-795.
"""

from __future__ import annotations

import numpy as np

from fastsim_panel.diagnosis.locate import ar1_effective_n

S_PER_H = 3600.0

#: words of the evidence scale, strongest first, with the settings field holding each threshold
CONFIDENCE_LEVELS = (("very strong", "very_strong_evidence"), ("strong", "min_evidence"),
                     ("positive", "possible_evidence"))
#: the word below the lowest threshold
WEAK = "not worth more than a bare mention"

#: what a status of a finding means (the legend of every report)
STATUS_MEANING = {
    "found": "held-out log-likelihood gain at least {min_evidence:g} (strong evidence) and a 95 % interval "
             "that excludes the value of no effect",
    "possible": "held-out gain at least {possible_evidence:g} (positive evidence) but not enough to be found, "
                "or an interval that includes the value of no effect",
    "unexplained": "a significant mismatch remains that no effect of the library explains",
}


def confidence(loglik_gain: float | None, settings) -> str:
    """The held-out log-likelihood gain in the words of the Kass & Raftery scale.

    Parameters
    ----------
    loglik_gain : float or None
        Held-out log-likelihood gain [-] (natural log of the likelihood ratio).
    settings : DiagnosisSettings
        ``very_strong_evidence``, ``min_evidence`` ("strong") and ``possible_evidence``
        ("positive") [-].

    Returns
    -------
    str
        ``"very strong"``, ``"strong"``, ``"positive"``, :data:`WEAK`, or ``"n/a"`` without a gain.
    """
    if loglik_gain is None or not np.isfinite(loglik_gain):
        return "n/a"
    for word, field in CONFIDENCE_LEVELS:
        if loglik_gain >= getattr(settings, field):
            return word
    return WEAK


def legend(settings) -> dict:
    """The meaning of ``found`` / ``possible`` / ``unexplained`` and of the confidence words.

    Parameters
    ----------
    settings : DiagnosisSettings
        The thresholds [-].

    Returns
    -------
    dict
        ``status`` (status -> meaning) and ``confidence`` (word -> least held-out gain [-]).
    """
    thresholds = {"min_evidence": settings.min_evidence, "possible_evidence": settings.possible_evidence}
    return {"status": {k: v.format(**thresholds) for k, v in STATUS_MEANING.items()},
            "confidence": {word: float(getattr(settings, field)) for word, field in CONFIDENCE_LEVELS},
            "scale": "held-out log-likelihood gain, Kass & Raftery (1995)"}


def null_in_interval(effect, interval: dict) -> str:
    """Why a fit is not found because its 95 % interval includes the value of "no effect" ('' if not).

    Parameters
    ----------
    effect : Effect
        The effect (its :meth:`~fastsim_panel.diagnosis.effects.base.Effect.null_of`).
    interval : dict
        ``{parameter: [low, high]}`` in the parameter's unit.

    Returns
    -------
    str
        The reason, naming the parameter, its interval and the null value; empty when every
        interval with a null value excludes it.
    """
    for name, bounds in (interval or {}).items():
        null = effect.null_of(name)
        if null is None or len(bounds) != 2:
            continue
        lo, hi = float(bounds[0]), float(bounds[1])
        if lo <= null <= hi:
            return (f"{effect.name}: its 95 % interval of {name} ({lo:g} to {hi:g}) includes {null:g}, "
                    "the value of no effect")
    return ""


# --------------------------------------------------------------------------- remaining mismatch

#: the regressors of :func:`residual_scaling`: key, what a power proportional to it means, unit of its coefficient
SCALING_TERMS = (
    ("time", "a constant power (energy grows with time: a load)", "kW"),
    ("distance", "power proportional to speed (energy grows with distance: a force, rolling resistance)", "kN"),
    ("v3", "power proportional to v^3 (aerodynamic drag, air density, wind)", "kW/(m/s)^3"),
    ("acceleration", "power proportional to m a v while accelerating (a mass)", "kg"),
    ("drift", "a power drifting along the trip (a warm-up, a sensor drift)", "kW over the trip"),
)


def scaling_regressors(time_s: np.ndarray, speed_mps: np.ndarray) -> dict:
    """Per-second regressors of :data:`SCALING_TERMS` (SI: the coefficient's unit is that listed).

    ``time``: 1; ``distance``: v [m/s] (a coefficient in kN gives kW); ``v3``: v^3 [(m/s)^3];
    ``acceleration``: max(a, 0) v / 1000 [m^2/s^3 / 1000] (a coefficient in kg gives kW);
    ``drift``: t / T - 1/2 [-].
    """
    t = np.asarray(time_s, float)
    v = np.asarray(speed_mps, float)
    a = np.gradient(v, t) if len(v) > 1 else np.zeros_like(v)
    span = float(t[-1] - t[0]) if len(t) > 1 else 1.0
    return {"time": np.ones_like(v), "distance": v, "v3": v ** 3,
            "acceleration": np.maximum(a, 0.0) * v / 1000.0,
            "drift": (t - t[0]) / (span or 1.0) - 0.5}


def residual_scaling(time_s: np.ndarray, speed_mps: np.ndarray, residual_kw: np.ndarray,
                     valid: np.ndarray | None = None, z: float = 2.0) -> dict:
    """What a residual power scales with: time, distance, v^3, acceleration or a drift along the trip.

    The residual ``r(t)`` [kW] is fitted on each regressor of :func:`scaling_regressors` alone,
    ``r = c_k x_k`` by least squares (the regressors are nearly collinear on a drive: fitted
    jointly, a constant and a speed term cancel each other).  A term's energy is
    ``c_k sum x_k / 3600`` [kWh] and its ``r2`` the share of the residual's mean square it
    explains [-]; its standard error uses the AR(1)-effective sample size of the fit's residual
    (:func:`fastsim_panel.diagnosis.locate.ar1_effective_n`: per-second residuals are
    correlated), and it is ``significant`` when ``|c_k| > z se_k``.

    Parameters
    ----------
    time_s, speed_mps : ndarray
        Time [s] and speed [m/s], 1 Hz.
    residual_kw : ndarray
        Residual measured - simulated [kW].
    valid : ndarray of bool, optional
        Seconds compared (default: every finite one).
    z : float, optional
        Multiple of the standard error that makes a term significant [-] (2: about 95 %).

    Returns
    -------
    dict
        ``terms``: per term ``name``, ``meaning``, ``coefficient`` (unit ``unit``),
        ``energy_kwh`` [kWh], ``r2`` [-], ``significant`` (bool); ``residual_kwh`` [kWh] (the
        residual's energy), ``dominant`` (the significant term of largest ``r2``, or ``None``)
        and ``text``.
    """
    r = np.asarray(residual_kw, float)
    ok = np.isfinite(r) if valid is None else (np.asarray(valid, bool) & np.isfinite(r))
    regs = scaling_regressors(time_s, speed_mps)
    y = r[ok]
    out = {"terms": [], "residual_kwh": round(float(np.sum(y)) / S_PER_H, 4), "dominant": None}
    if len(y) < 10:
        out["text"] = "too few seconds to say what the remaining mismatch scales with"
        return out
    ms = float(np.sum(y ** 2))
    for name, meaning, unit in SCALING_TERMS:
        x = regs[name][ok]
        xx = float(np.dot(x, x))
        if xx <= 0 or ms <= 0:
            continue
        c = float(np.dot(x, y)) / xx
        res = y - c * x
        n_eff = max(float(ar1_effective_n(res)), 2.0)
        se = np.sqrt(float(np.sum(res ** 2)) / (len(y) - 1) * len(y) / n_eff / xx)
        out["terms"].append({"name": name, "meaning": meaning, "unit": unit, "coefficient": round(c, 6),
                             "energy_kwh": round(c * float(np.sum(x)) / S_PER_H, 4),
                             "r2": round(1.0 - float(np.sum(res ** 2)) / ms, 3),
                             "significant": bool(abs(c) > z * se)})
    sig = [t for t in out["terms"] if t["significant"]]
    if sig:
        out["dominant"] = max(sig, key=lambda t: t["r2"])["name"]
    out["text"] = scaling_text(out)
    return out


def scaling_text(scaling: dict) -> str:
    """The result of :func:`residual_scaling` in one sentence."""
    best = next((t for t in scaling["terms"] if t["name"] == scaling["dominant"]), None)
    if best is None:
        return (f"the remaining mismatch ({scaling['residual_kwh']:+.3f} kWh) scales with none of time, distance, "
                "v^3, acceleration or a drift along the trip: it looks like noise")
    return (f"the remaining mismatch ({scaling['residual_kwh']:+.3f} kWh) scales best with "
            f"{best['name'].replace('v3', 'v^3')}, {best['meaning']}: that term carries {best['energy_kwh']:+.3f} kWh "
            f"and explains {100 * best['r2']:.0f} % of its mean square")


# --------------------------------------------------------------------------- channels

#: how the diagnosis uses a recording's channel
CHANNEL_ROLES = {
    "speed_mps": "the speed trace simulated",
    "grade": "road grade of the simulation",
    "elevation_m": "road grade of the simulation, from the elevation",
    "ambient_temp_c": "ambient temperature of the effects: cold start, cabin load",
}


def channels_report(recording, measured_channel: str) -> dict:
    """Which channels of ``recording`` the diagnosis used, which it ignored and which were hidden.

    Parameters
    ----------
    recording : Recording
        The recording diagnosed (its ``channels`` and ``hidden``).
    measured_channel : str
        The measured channel compared with the simulation.

    Returns
    -------
    dict
        ``used`` (channel -> role), ``ignored`` (channel names: not read by the diagnosis, e.g.
        a recorded heater power, which is what a missing effect would show) and ``hidden``
        (names hidden before the diagnosis).
    """
    chans = dict(getattr(recording, "channels", {}) or {})
    used = {"speed_mps": CHANNEL_ROLES["speed_mps"], measured_channel: "measured: compared with the simulation"}
    if "grade" in chans:
        used["grade"] = CHANNEL_ROLES["grade"]
    elif "elevation_m" in chans:
        used["elevation_m"] = CHANNEL_ROLES["elevation_m"]
    if "ambient_temp_c" in chans and np.isfinite(np.asarray(chans["ambient_temp_c"], float)).any():
        used["ambient_temp_c"] = CHANNEL_ROLES["ambient_temp_c"]
    ignored = sorted(c for c in chans if c not in used)
    return {"used": used, "ignored": ignored, "hidden": list(getattr(recording, "hidden", ()) or ())}


# --------------------------------------------------------------------------- words

def lag_text(lag_s: int) -> str:
    """The sensor delay found, in positive words (``lag_s`` > 0: the measurement lags the model) [s]."""
    if lag_s == 0:
        return "measurement and model in step (no delay)"
    if lag_s > 0:
        return f"measurement lags the model by {lag_s} s, aligned"
    return f"measurement leads the model by {-lag_s} s, aligned"


def finding_energy_text(energy_kwh: float | None, energy_pct: float | None) -> str:
    """``0.80 kWh, 14 % of the trip`` (empty without an energy)."""
    if energy_kwh is None or not np.isfinite(energy_kwh):
        return ""
    pct = f", {energy_pct:.0f} % of the trip" if energy_pct is not None and np.isfinite(energy_pct) else ""
    return f"{energy_kwh:+.2f} kWh{pct}"


def headline_value(effect, parameters: dict) -> str:
    """The finding's main parameter with its unit (``1.2 kW``), from the effect's ``param`` / ``unit``."""
    name = getattr(effect, "param", "")
    if name in parameters and isinstance(parameters[name], (int, float)):
        unit = getattr(effect, "unit", "")
        if unit == "-":  # a factor on the vehicle's value
            return f"x{parameters[name]:.3g}"
        return f"{parameters[name]:.3g}" + (f" {unit}" if unit else "")
    if "elevation_range_m" in parameters:
        return f"{parameters['elevation_range_m']:.0f} m elevation range"
    for k, v in parameters.items():
        if isinstance(v, (int, float)) and not isinstance(v, bool):
            return f"{k}={v:g}"
    return ""


def summary_text(report) -> str:
    """One paragraph: what was left out (value, energy, confidence), or that nothing was.

    Parameters
    ----------
    report : DiagnosisReport
        A trip-level report (its findings carry ``energy_kwh``, ``energy_pct``, ``confidence``).
    """
    from fastsim_panel.diagnosis import registry

    parts = []
    for f in report.findings:
        eff = registry.get(f.effect) if f.effect in registry.names() else None
        label = getattr(eff, "label", "") or f.effect.replace("_", " ")
        value = headline_value(eff, f.parameters) if eff is not None else ""
        energy = finding_energy_text(f.energy_kwh, f.energy_pct)
        parts.append(" ".join(x for x in (label, value) if x) + (f" ({energy})" if energy else "")
                     + f", confidence {f.confidence}")
    if parts:
        text = "left out: " + "; ".join(parts) + "."
    elif report.unexplained:
        text = "no effect of the library explains the mismatch."
    else:
        text = "nothing left out: the recording matches the model within its noise."
    if report.unexplained and parts:
        text += " A significant mismatch remains unexplained."
    return text
