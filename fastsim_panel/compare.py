"""Measured vs simulated: one recording's energy channel against the model's.

What calibration (:mod:`fastsim_panel.calibration`) and diagnosis
(:mod:`fastsim_panel.diagnosis`) both need to compare a recording with a simulation:
which measured channel matches which simulated quantity (:data:`CHANNELS`,
:func:`pick_channel`), the sensor's delay and first-order lag (:func:`estimate_sensor`,
:func:`shift_series`, :func:`first_order_lag`, :func:`align_measured`), the key-off soak
left out of the comparison (:func:`key_off_mask`), a centred moving mean
(:func:`moving_mean`) and the fit metrics (:func:`mae_kw`, :func:`rmse_kw`,
:func:`energy_error_pct`, :func:`fit_metrics`).

Pure numeric functions of 1 Hz arrays (power in kW, time in s); the residual is
``measured - simulated``.  This module imports neither calibration nor diagnosis.

References
----------
Gonder, J. et al., "FASTSim Validation Report", NREL/TP-5400-81097, 2021, sec. 3.4.2,
eq. 33 (time-averaged absolute error).
"""

from __future__ import annotations

import numpy as np

from fastsim_panel.errors import InputError, Problem
from fastsim_panel.vehicle import Powertrain

#: measured channel -> SimResult attribute holding the same quantity
CHANNELS = {"fuel_power_kw": "fuel_kw", "battery_power_kw": "ess_kw",
            # motor shaft power (recorded torque x shaft speed): separates road load from drivetrain
            # losses in calibration (scripts/calibrate_i3.py); only used when asked for by name
            "motor_power_kw": "mc_out_kw"}


def pick_channel(recording, vehicle, channel: str | None = None) -> str:
    """The measured energy channel of ``recording`` to compare with ``vehicle``'s simulation.

    Parameters
    ----------
    recording : Recording
        The recording; its ``channels`` maps channel names to 1 Hz arrays (power in [kW]).
    vehicle : Vehicle
        The simulated vehicle; its powertrain chooses the default channel.
    channel : str, optional
        A key of :data:`CHANNELS` (``fuel_power_kw`` [kW], ``battery_power_kw`` [kW] or
        ``motor_power_kw`` [kW]).  Default: battery power for a BEV, fuel power otherwise,
        else whichever of the two the recording has.

    Returns
    -------
    str
        The channel name (a key of :data:`CHANNELS`).

    Raises
    ------
    InputError
        An unknown or absent channel, no energy channel at all, or a channel the vehicle
        cannot produce (fuel for a BEV, battery power for a conventional vehicle).
    """
    chans = getattr(recording, "channels", {}) or {}
    source = str(getattr(recording, "source", None) or getattr(recording, "path", None) or "recording")
    if channel is not None:
        if channel not in CHANNELS:
            raise InputError(Problem(f"channel must be one of {', '.join(CHANNELS)}, got '{channel}'",
                                     file=source))
        if channel not in chans:
            raise InputError(Problem(f"the recording has no '{channel}' channel", file=source, column=channel))
        return channel
    pt = vehicle.powertrain
    order = ("battery_power_kw", "fuel_power_kw") if pt == Powertrain.BEV else ("fuel_power_kw", "battery_power_kw")
    for name in order:
        if name in chans and np.isfinite(np.asarray(chans[name], float)).any():
            if name == "fuel_power_kw" and pt == Powertrain.BEV:
                raise InputError(Problem(f"the recording measures fuel but vehicle '{vehicle.name}' is a BEV "
                                         "(no fuel converter): mismatched vehicle and channel", file=source,
                                         column=name))
            if name == "battery_power_kw" and pt == Powertrain.CONV:
                raise InputError(Problem(f"the recording measures battery power but vehicle '{vehicle.name}' is "
                                         "conventional (no traction battery): mismatched vehicle and channel",
                                         file=source, column=name))
            return name
    raise InputError(Problem("the recording has no measured energy channel (fuel_power_kw, fuel_rate_g_per_s, "
                             "fuel_flow_cc_per_s, battery_power_kw or battery_voltage_v + battery_current_a)",
                             file=source))


# ----------------------------------------------------------------------------- sensor alignment

def shift_series(x: np.ndarray, lag_s: int) -> np.ndarray:
    """Advance a 1 Hz series by ``lag_s`` samples (remove a delay), padding with the edge value.

    Parameters
    ----------
    x : ndarray
        Series [any unit].
    lag_s : int
        Delay to remove [s]; ``y[t] = x[t + lag_s]``.  Negative values delay the series.

    Returns
    -------
    ndarray
        The shifted series [unit of ``x``], same length.
    """
    x = np.asarray(x, float)
    if lag_s == 0 or len(x) == 0:
        return x.copy()
    if lag_s > 0:
        return np.concatenate([x[lag_s:], np.full(lag_s, x[-1])])
    return np.concatenate([np.full(-lag_s, x[0]), x[:lag_s]])


def estimate_lag_s(measured: np.ndarray, simulated: np.ndarray, max_lag_s: int = 10) -> int:
    """Sensor delay of the measured channel relative to the simulation [s].

    The lag maximising the normalised cross-correlation of the first differences
    (differencing removes offsets and slow drifts, e.g. a concealed HVAC load or a
    warm-up excess, that would otherwise bias the estimate).

    Parameters
    ----------
    measured, simulated : ndarray
        The two power series [kW], 1 Hz, same length.
    max_lag_s : int
        Largest delay searched, both signs [s].

    Returns
    -------
    int
        ``lag`` [s] such that ``measured[t + lag]`` best matches ``simulated[t]``.
    """
    a = np.diff(np.asarray(measured, float))
    b = np.diff(np.asarray(simulated, float))
    n = len(a)
    if n < 4 * max_lag_s + 2:
        return 0
    best_lag, best_corr = 0, -np.inf
    for lag in range(-max_lag_s, max_lag_s + 1):
        if lag >= 0:
            x, y = a[lag:], b[: n - lag]
        else:
            x, y = a[: n + lag], b[-lag:]
        denom = np.sqrt(np.dot(x, x) * np.dot(y, y))
        corr = np.dot(x, y) / denom if denom > 0 else 0.0
        if corr > best_corr:
            best_lag, best_corr = lag, corr
    return best_lag


def first_order_lag(x: np.ndarray, tau_s: float) -> np.ndarray:
    """First-order sensor response ``y' = (x - y) / tau`` of a 1 Hz series (backward Euler).

    Parameters
    ----------
    x : ndarray
        True signal [any unit]; 2-D: one signal per row, time along the last axis.
    tau_s : float
        Sensor time constant [s]; 0 returns ``x`` unchanged.

    Returns
    -------
    ndarray
        The signal as the sensor reports it [unit of ``x``], same shape.
    """
    x = np.asarray(x, float)
    if tau_s <= 0 or x.size == 0:
        return x.copy()
    a = 1.0 / (1.0 + tau_s)
    rows = np.ascontiguousarray(x.reshape(-1, x.shape[-1]))
    y = np.empty_like(rows)
    _lag_kernel()(rows, a, 1.0 - a, y)
    return y.reshape(x.shape)


_LAG: list = []


def _lag_kernel():
    """The compiled recursion of :func:`first_order_lag` (numba, imported and compiled on first use).

    ``y[0] = a x[0] + (1 - a) x[0]``, ``y[k] = a x[k] + (1 - a) y[k - 1]``: the operations of
    ``scipy.signal.lfilter([a], [1, -(1 - a)], x, zi=(1 - a) x[0])`` in its order (bit for bit,
    tests/test_compare_lag.py), without its per-call overhead (~20 us of a 1,200 s series: a
    diagnosis filters a few hundred).
    """
    if not _LAG:
        from numba import njit

        from fastsim_panel._numba_cache import import_array_math

        import_array_math()

        @njit(cache=True, error_model="numpy")
        def lag_rows(x, a, b, y):  # pragma: no cover - compiled
            for r in range(x.shape[0]):
                z = b * x[r, 0]
                for k in range(x.shape[1]):
                    yk = z + a * x[r, k]
                    y[r, k] = yk
                    z = b * yk
        _LAG.append(lag_rows)
    return _LAG[0]


def estimate_sensor(measured: np.ndarray, simulated: np.ndarray, max_lag_s: int = 10,
                    taus_s: tuple[float, ...] = (0.0, 0.5, 1.0, 1.5, 2.0, 3.0, 4.0, 6.0)) -> tuple[int, float]:
    """Sensor delay [s] and first-order time constant [s] of a measured channel.

    The delay is first located by :func:`estimate_lag_s`; then delay (within +/- 3 s of
    it) and time constant are chosen together to minimise the squared difference of
    the first differences of the advanced measurement and the lagged simulation.

    Parameters
    ----------
    measured, simulated : ndarray
        The two power series [kW], 1 Hz, same length.
    max_lag_s : int
        Largest delay searched, both signs [s].
    taus_s : tuple of float
        Candidate sensor time constants [s].

    Returns
    -------
    lag_s : int
        Sensor delay [s] (remove it with :func:`shift_series`).
    tau_s : float
        Sensor time constant [s] (apply it to the simulation with :func:`first_order_lag`).
    """
    lag0 = estimate_lag_s(measured, simulated, max_lag_s)
    best = (np.inf, lag0, 0.0)
    lags = range(max(-max_lag_s, lag0 - 3), min(max_lag_s, lag0 + 3) + 1)
    dms = [np.diff(shift_series(measured, lag)) for lag in lags]  # the same for every tau
    for tau in taus_s:
        ds = np.diff(first_order_lag(simulated, tau))
        for lag, dm in zip(lags, dms, strict=True):
            core = slice(max_lag_s + 1, len(dm) - max_lag_s - 1)
            sse = float(np.sum((dm[core] - ds[core]) ** 2))
            if sse < best[0]:
                best = (sse, lag, tau)
    return int(best[1]), float(best[2])


def key_off_mask(speed_mps: np.ndarray, measured_kw: np.ndarray, min_s: int = 30,
                 off_kw: float = 0.3) -> np.ndarray:
    """Seconds of a key-off soak: standing still with (almost) no fuel flow for ``min_s`` or more.

    A soak between test phases (e.g. the 10 min between the cold and the hot UDDS of an
    FTP) is not driving; the model would idle through it, so it is excluded from fits.

    Parameters
    ----------
    speed_mps : ndarray
        Vehicle speed [m/s], 1 Hz.
    measured_kw : ndarray
        Measured fuel power [kW], 1 Hz.
    min_s : int
        Shortest soak [s].
    off_kw : float
        Fuel power below which the engine counts as off [kW].

    Returns
    -------
    ndarray of bool
        True in the seconds of a soak.
    """
    off = (np.asarray(speed_mps) < 0.1) & (np.abs(np.asarray(measured_kw)) < off_kw)
    out = np.zeros(len(off), bool)
    i = 0
    while i < len(off):
        if not off[i]:
            i += 1
            continue
        j = i
        while j + 1 < len(off) and off[j + 1]:
            j += 1
        if j - i + 1 >= min_s:
            out[i : j + 1] = True
        i = j + 1
    return out


def align_measured(measured_kw: np.ndarray, finite: np.ndarray, lag_s: int, speed_mps: np.ndarray,
                   channel: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The measured channel with its sensor delay removed, and the seconds fit to compare.

    Parameters
    ----------
    measured_kw : ndarray
        Measured channel [kW], 1 Hz, missing samples already replaced (e.g. by 0).
    finite : ndarray of bool
        Which samples of the channel were recorded.
    lag_s : int
        Sensor delay to remove [s] (:func:`estimate_sensor`).
    speed_mps : ndarray
        Vehicle speed [m/s], 1 Hz (for the key-off soak of a fuel channel).
    channel : str
        The channel's name; for ``fuel_power_kw`` key-off soaks (:func:`key_off_mask`) are
        left out.

    Returns
    -------
    measured_kw : ndarray
        The channel advanced by ``lag_s`` [kW].
    valid : ndarray of bool
        Recorded seconds, not padded by the shift and not in a key-off soak.
    key_off : ndarray of bool
        The key-off soak seconds left out (all false for other channels).
    """
    measured = shift_series(measured_kw, lag_s)
    valid = shift_series(np.asarray(finite).astype(float), lag_s) > 0.5
    n = len(valid)
    if lag_s > 0:
        valid[n - lag_s :] = False
    elif lag_s < 0:
        valid[: -lag_s] = False
    key_off = np.zeros(n, bool)
    if channel == "fuel_power_kw":  # a key-off soak is not driving: the model would idle through it
        key_off = key_off_mask(np.asarray(speed_mps, float), measured)
        valid &= ~key_off
    return measured, valid, key_off


# ----------------------------------------------------------------------------- metrics

def moving_mean(x: np.ndarray, window_s: int) -> np.ndarray:
    """Centred moving average of a 1 Hz series over ``window_s`` samples (edge-normalised).

    Output ``i`` is the mean of ``x[i - window_s // 2 : i - window_s // 2 + window_s]`` clipped
    to the series (the window of ``np.convolve(..., mode="same")``), computed from a cumulative
    sum: the same values as the convolution to rounding (~1e-13 relative), in time linear in
    the length, and row by row for a 2-D array (one series per row).

    Parameters
    ----------
    x : ndarray
        Series [any unit], 1 Hz; 2-D: one series per row, time along the last axis.
    window_s : int
        Window length [s]; at the edges the mean is over the samples inside the window.

    Returns
    -------
    ndarray
        The moving mean [unit of ``x``], same shape.
    """
    x = np.asarray(x, float)
    n = x.shape[-1] if x.ndim else 0
    w = int(max(1, min(window_s, n)))
    if w == 1:
        return x.copy()
    half = w // 2
    # c[k] = sum of x[: k - half - 1] clipped to [0, n]: window sums are c[i + w] - c[i]
    c = np.empty(x.shape[:-1] + (n + w + 1,))
    c[..., : half + 1] = 0.0
    np.cumsum(x, axis=-1, out=c[..., half + 1 : half + 1 + n])
    c[..., half + 1 + n :] = c[..., half + n : half + n + 1]
    return (c[..., w : w + n] - c[..., :n]) / _window_counts(n, w)


_COUNTS: dict[tuple[int, int], np.ndarray] = {}


def _window_counts(n: int, w: int) -> np.ndarray:
    """Samples inside the centred window of each of ``n`` seconds (:func:`moving_mean`) [-]."""
    got = _COUNTS.get((n, w))
    if got is None:
        i = np.arange(n)
        got = (np.minimum(i - w // 2 + w, n) - np.maximum(i - w // 2, 0)).astype(float)
        got.setflags(write=False)
        if len(_COUNTS) >= 64:
            _COUNTS.pop(next(iter(_COUNTS)))
        _COUNTS[(n, w)] = got
    return got


def _residual(measured: np.ndarray, simulated: np.ndarray, mask: np.ndarray | None) -> np.ndarray:
    r = np.asarray(measured, float) - np.asarray(simulated, float)
    return r if mask is None else r[mask]


def rmse_kw(measured: np.ndarray, simulated: np.ndarray, mask: np.ndarray | None = None) -> float:
    """Root-mean-square error [kW], optionally over ``mask``.

    Parameters
    ----------
    measured, simulated : ndarray
        Power [kW], same length.
    mask : ndarray of bool, optional
        Seconds compared (default: all).

    Returns
    -------
    float
        RMSE [kW]; 0 when no second is compared.
    """
    r = _residual(measured, simulated, mask)
    return float(np.sqrt(np.mean(r * r))) if len(r) else 0.0


def mae_kw(measured: np.ndarray, simulated: np.ndarray, mask: np.ndarray | None = None) -> float:
    """Time-averaged absolute error [kW] (Validation Report eq. 33 at 1 Hz), optionally over ``mask``.

    Parameters
    ----------
    measured, simulated : ndarray
        Power [kW], same length, 1 Hz.
    mask : ndarray of bool, optional
        Seconds compared (default: all).

    Returns
    -------
    float
        ``mean |measured - simulated|`` [kW]; 0 when no second is compared.
    """
    r = _residual(measured, simulated, mask)
    return float(np.mean(np.abs(r))) if len(r) else 0.0


def energy_error_pct(measured: np.ndarray, simulated: np.ndarray, dt_s: float = 1.0) -> float:
    """Error of the simulated energy relative to the measured one [%] (positive = model too low).

    Parameters
    ----------
    measured, simulated : ndarray
        Power [kW] at a fixed time step.
    dt_s : float
        Time step [s].

    Returns
    -------
    float
        ``100 (E_meas - E_sim) / |E_meas|`` [%]; 0 when the measured energy is zero.
    """
    e_meas = float(np.sum(measured)) * dt_s
    e_sim = float(np.sum(simulated)) * dt_s
    if abs(e_meas) < 1e-12:
        return 0.0
    return 100.0 * (e_meas - e_sim) / abs(e_meas)


def fit_metrics(measured: np.ndarray, simulated: np.ndarray, valid: np.ndarray) -> dict:
    """How well a simulation fits a measurement over the ``valid`` seconds.

    Parameters
    ----------
    measured, simulated : ndarray
        Power [kW], same length, 1 Hz.
    valid : ndarray of bool
        Seconds compared.

    Returns
    -------
    dict
        ``mae_kw`` [kW] (eq. 33) and ``rmse_kw`` [kW], rounded to 4 decimals, and
        ``energy_error_pct`` [%], rounded to 3.
    """
    measured = np.asarray(measured, float)
    simulated = np.asarray(simulated, float)
    return {"mae_kw": round(mae_kw(measured, simulated, valid), 4),
            "rmse_kw": round(rmse_kw(measured, simulated, valid), 4),
            "energy_error_pct": round(energy_error_pct(measured[valid], simulated[valid]), 3)}
