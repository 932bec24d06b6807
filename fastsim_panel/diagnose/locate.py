"""Residual, alignment, noise estimate and mismatch windows.

Pure numeric functions of 1 Hz arrays (power in kW, time in s).  The residual is
r(t) = measured(t) - simulated(t) of the recording's energy channel (fuel power or
battery power at the source).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fastsim_panel.units import S_PER_H

#: normal-distribution consistency constant of the median absolute deviation
_MAD_TO_SIGMA = 1.4826


def shift_series(x: np.ndarray, lag_s: int) -> np.ndarray:
    """Advance a 1 Hz series by ``lag_s`` samples (remove a delay), padding with the edge value.

    Parameters
    ----------
    x : ndarray
        Series [any unit].
    lag_s : int
        Delay to remove [s]; ``y[t] = x[t + lag_s]``.  Negative values delay the series.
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
        ``lag`` such that ``measured[t + lag]`` best matches ``simulated[t]``.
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
        True signal [any unit].
    tau_s : float
        Sensor time constant [s]; 0 returns ``x`` unchanged.
    """
    x = np.asarray(x, float)
    if tau_s <= 0 or len(x) == 0:
        return x.copy()
    from scipy.signal import lfilter

    a = 1.0 / (1.0 + tau_s)
    y, _ = lfilter([a], [1.0, -(1.0 - a)], x, zi=[(1.0 - a) * x[0]])
    return y


def estimate_sensor(measured: np.ndarray, simulated: np.ndarray, max_lag_s: int = 10,
                    taus_s: tuple[float, ...] = (0.0, 0.5, 1.0, 1.5, 2.0, 3.0, 4.0, 6.0)) -> tuple[int, float]:
    """Sensor delay [s] and first-order time constant [s] of a measured channel.

    The delay is first located by :func:`estimate_lag_s`; then delay (within +/- 3 s of
    it) and time constant are chosen together to minimise the squared difference of
    the first differences of the advanced measurement and the lagged simulation.
    """
    lag0 = estimate_lag_s(measured, simulated, max_lag_s)
    best = (np.inf, lag0, 0.0)
    for tau in taus_s:
        ds = np.diff(first_order_lag(simulated, tau))
        for lag in range(max(-max_lag_s, lag0 - 3), min(max_lag_s, lag0 + 3) + 1):
            dm = np.diff(shift_series(measured, lag))
            core = slice(max_lag_s + 1, len(dm) - max_lag_s - 1)
            sse = float(np.sum((dm[core] - ds[core]) ** 2))
            if sse < best[0]:
                best = (sse, lag, tau)
    return int(best[1]), float(best[2])


def noise_sigma_kw(residual_kw: np.ndarray) -> float:
    """Robust estimate of the white-noise level of a residual [kW].

    From the median absolute deviation of first differences (a difference of two
    independent samples has variance 2 sigma^2), so slow structure in the residual
    (a missing effect) does not inflate the estimate.
    """
    d = np.diff(np.asarray(residual_kw, float))
    if len(d) == 0:
        return 0.0
    mad = np.median(np.abs(d - np.median(d)))
    return float(_MAD_TO_SIGMA * mad / np.sqrt(2.0))


def rmse_kw(measured: np.ndarray, simulated: np.ndarray, mask: np.ndarray | None = None) -> float:
    """Root-mean-square error [kW], optionally over ``mask``."""
    r = np.asarray(measured, float) - np.asarray(simulated, float)
    if mask is not None:
        r = r[mask]
    return float(np.sqrt(np.mean(r * r))) if len(r) else 0.0


def energy_error_pct(measured: np.ndarray, simulated: np.ndarray, dt_s: float = 1.0) -> float:
    """Error of the simulated energy relative to the measured one [%] (positive = model too low)."""
    e_meas = float(np.sum(measured)) * dt_s
    e_sim = float(np.sum(simulated)) * dt_s
    if abs(e_meas) < 1e-12:
        return 0.0
    return 100.0 * (e_meas - e_sim) / abs(e_meas)


@dataclass(frozen=True)
class MismatchWindow:
    """A time window where the residual is significant.

    Attributes
    ----------
    t_start_s, t_end_s : float
        Window bounds [s].
    excess_kwh : float
        Integral of the residual over the window [kWh] (positive = more measured than modelled).
    """

    t_start_s: float
    t_end_s: float
    excess_kwh: float

    def to_dict(self) -> dict:
        return {"t_start_s": self.t_start_s, "t_end_s": self.t_end_s, "excess_kwh": self.excess_kwh}


def significance_threshold_kw(measured_kw: np.ndarray, sigma_kw: float, window_s: int,
                              z: float = 4.0, rel_floor: float = 0.06,
                              abs_floor_kw: float = 0.15) -> float:
    """Smallest windowed-mean residual [kW] counted as a mismatch.

    The larger of a statistical bound (``z`` standard errors of a ``window_s`` mean of
    white noise ``sigma_kw``, doubled for the serial correlation a sensor lag leaves)
    and a practical bound (``rel_floor`` of the recording's mean absolute power: the
    accuracy a calibrated 1-D efficiency-map model can claim, cf. the Validation
    Report's 2.4-5.6 % RMSE on calibrated vehicles).
    """
    stat = z * 2.0 * sigma_kw / np.sqrt(max(window_s, 1))
    practical = rel_floor * float(np.mean(np.abs(measured_kw)))
    return max(stat, practical, abs_floor_kw)


def window_scale_kw(residual_kw: np.ndarray, window_s: int = 120, valid: np.ndarray | None = None) -> float:
    """Robust scatter of the residual's non-overlapping window means [kW].

    1.4826 x the median absolute deviation of the ``window_s`` means from their median.
    It measures how far a calibrated model wanders from a recording over minutes when
    nothing is missing (structural model error plus noise); being a median statistic it
    ignores a localised excess (cold start) and a common offset (HVAC) alike.
    """
    r = np.asarray(residual_kw, float)
    ok = np.ones(len(r), bool) if valid is None else np.asarray(valid, bool)
    w = int(max(1, window_s))
    means = [r[i : i + w][ok[i : i + w]].mean() for i in range(0, len(r) - w + 1, w) if ok[i : i + w].sum() > w // 2]
    if len(means) < 3:
        return 0.0
    m = np.asarray(means)
    return float(_MAD_TO_SIGMA * np.median(np.abs(m - np.median(m))))


def global_mismatch(time_s: np.ndarray, measured_kw: np.ndarray, simulated_kw: np.ndarray,
                    valid: np.ndarray, scale_kw: float, window_s: int = 120, z: float = 4.0,
                    rel_floor: float = 0.05) -> MismatchWindow | None:
    """The whole recording as one mismatch window when its mean residual is significant.

    Significant = the mean residual exceeds ``z`` standard errors of a mean of independent
    ``window_s`` windows of scatter ``scale_kw`` and ``rel_floor`` of the mean absolute
    measured power (the few-percent accuracy of a calibrated model).
    """
    t = np.asarray(time_s, float)
    r = (np.asarray(measured_kw, float) - np.asarray(simulated_kw, float))[valid]
    if len(r) == 0:
        return None
    n_w = max(len(r) / max(window_s, 1), 1.0)
    mean = float(r.mean())
    floor = rel_floor * float(np.mean(np.abs(np.asarray(measured_kw, float)[valid])))
    if abs(mean) > max(z * scale_kw / np.sqrt(n_w), floor):
        return MismatchWindow(float(t[0]) + 0.0, float(t[-1]) + 0.0, float(r.sum()) / S_PER_H)
    return None


def locate_mismatch(time_s: np.ndarray, measured_kw: np.ndarray, simulated_kw: np.ndarray,
                    sigma_kw: float | None = None, window_s: int = 120, z: float = 4.0,
                    rel_floor: float = 0.06, scale_kw: float = 0.0,
                    z_scale: float = 3.5) -> list[MismatchWindow]:
    """Time windows where the moving-average residual exceeds the significance threshold.

    Parameters
    ----------
    time_s : ndarray
        Time [s], 1 Hz.
    measured_kw, simulated_kw : ndarray
        Measured and simulated power [kW].
    sigma_kw : float, optional
        Noise level [kW]; estimated from the residual when omitted.
    window_s : int
        Length of the centred moving average [s].
    z, rel_floor : float
        See :func:`significance_threshold_kw`.
    scale_kw, z_scale : float
        Window-mean scatter of the model without missing physics (:func:`window_scale_kw`)
        and the number of such scatters a window must exceed.

    Returns
    -------
    list of MismatchWindow
        Contiguous runs of significant residual of one sign, merged across gaps shorter
        than half a window, in time order.
    """
    t = np.asarray(time_s, float)
    r = np.asarray(measured_kw, float) - np.asarray(simulated_kw, float)
    n = len(r)
    if n == 0:
        return []
    sigma = noise_sigma_kw(r) if sigma_kw is None else sigma_kw
    w = int(min(window_s, n))
    thr = max(significance_threshold_kw(measured_kw, sigma, w, z, rel_floor), z_scale * scale_kw)
    kernel = np.ones(w) / w
    smooth = np.convolve(r, kernel, mode="same")
    # edge correction: the 'same' convolution divides by w where fewer samples overlap
    overlap = np.convolve(np.ones(n), kernel, mode="same")
    smooth = smooth / np.maximum(overlap, 1e-9)
    sign = np.where(smooth > thr, 1, np.where(smooth < -thr, -1, 0))
    windows: list[tuple[int, int, int]] = []
    i = 0
    while i < n:
        if sign[i] == 0:
            i += 1
            continue
        j = i
        while j + 1 < n and sign[j + 1] == sign[i]:
            j += 1
        windows.append((i, j, int(sign[i])))
        i = j + 1
    merged: list[list[int]] = []
    for a, b, s in windows:
        if merged and merged[-1][2] == s and a - merged[-1][1] <= w // 2:
            merged[-1][1] = b
        else:
            merged.append([a, b, s])
    out = []
    for a, b, _ in merged:
        if b - a + 1 < max(10, w // 2):  # shorter than half the averaging window: an edge artefact
            continue
        excess = float(np.sum(r[a : b + 1])) / S_PER_H
        out.append(MismatchWindow(float(t[a]) + 0.0, float(t[b]) + 0.0, excess))  # + 0.0: no "-0"
    return out


def time_blocks(n: int, n_folds: int = 5, block_s: int = 60) -> np.ndarray:
    """Fold index of each second: interleaved contiguous blocks of ``block_s`` seconds."""
    return (np.arange(n) // max(block_s, 1)) % max(n_folds, 1)


def key_off_mask(speed_mps: np.ndarray, measured_kw: np.ndarray, min_s: int = 30,
                 off_kw: float = 0.3) -> np.ndarray:
    """Seconds of a key-off soak: standing still with (almost) no fuel flow for ``min_s`` or more.

    A soak between test phases (e.g. the 10 min between the cold and the hot UDDS of an
    FTP) is not driving; the model would idle through it, so it is excluded from fits.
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


def moving_mean(x: np.ndarray, window_s: int) -> np.ndarray:
    """Centred moving average of a 1 Hz series over ``window_s`` samples (edge-normalised)."""
    x = np.asarray(x, float)
    w = int(max(1, min(window_s, len(x))))
    if w == 1:
        return x.copy()
    k = np.ones(w) / w
    return np.convolve(x, k, mode="same") / np.maximum(np.convolve(np.ones(len(x)), k, mode="same"), 1e-12)
