"""Road grade from a longitudinal accelerometer, and how well a diagnosed grade profile follows it.

A longitudinal accelerometer fixed to the body reads ``a_x = dv/dt + g sin(theta)`` (theta the
road's pitch, uphill positive), so ``sin(theta) = (a_x - dv/dt) / g``.  The sensor's mounting
offset (a constant pitch of the sensor, a bias) adds a constant to that: it is removed by
centring (the median while moving), so the reference carries the grade's *shape* along the
distance, not a net climb.  Seconds stopped carry no grade information (no distance) and count 0.
The series is then averaged over ``smooth_m`` of distance (a box centred on each second's
position): the accelerometer's pitch under braking and on bumps lasts metres, the road's grade
hundreds of metres.

The comparison (:func:`profile_r_1km`) is that of :mod:`grade_accelerometer_r`: both grades
integrated over distance to a height on a 10 m grid, the centred slope over 1 km correlated.

Only for tests and benchmarks: a diagnosis never sees the accelerometer.

References
----------
Steinstraeter, M. et al., "Battery and Heating Data in Real Driving Cycles", IEEE DataPort (2020),
doi:10.21227/6jr9-5235 (the BMW i3 channel ``Longitudinal Acceleration [m/s^2]``).
"""
from __future__ import annotations

import csv
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
if str(HERE) not in sys.path:
    sys.path.insert(0, str(HERE))

from grade_accelerometer_r import compare_1km  # noqa: E402

G_MPS2 = 9.80665
#: speed above which a second counts as moving for the centring [m/s]
MOVING_MPS = 3.0
#: distance over which the reference grade is averaged [m]
SMOOTH_M = 200.0
#: distance grid of the smoothing [m]
GRID_M = 10.0


def read_accelerometer(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """``accelerometer.csv`` of a corpus case: time [s] and longitudinal acceleration [m/s^2] (NaN where empty)."""
    t, a = [], []
    with open(path, newline="") as f:
        rows = csv.reader(f)
        header = next(rows)
        if header[:2] != ["time_s", "longitudinal_acceleration_mps2"]:
            raise ValueError(f"{path}: header {header[:2]}, expected time_s,longitudinal_acceleration_mps2")
        for r in rows:
            t.append(float(r[0]))
            a.append(float(r[1]) if len(r) > 1 and r[1].strip() else np.nan)
    return np.asarray(t), np.asarray(a)


def accelerometer_grade(speed_mps: np.ndarray, accel_mps2: np.ndarray, smooth_m: float = SMOOTH_M) -> np.ndarray:
    """Centred accelerometer grade sin(theta) [-] per second, averaged over ``smooth_m`` of distance.

    Parameters
    ----------
    speed_mps : ndarray
        Vehicle speed at 1 Hz [m/s].
    accel_mps2 : ndarray
        Longitudinal acceleration at 1 Hz (1 s means) [m/s^2]; NaN where missing.
    smooth_m : float, optional
        Length of the centred box average over distance [m].

    Returns
    -------
    ndarray
        The grade [-] per second (0 while stopped and where the channel is missing).
    """
    v = np.asarray(speed_mps, float)
    ax = np.asarray(accel_mps2, float)
    s = (ax - np.gradient(v)) / G_MPS2  # dv/dt by central differences of the 1 s speed
    moving = (v > MOVING_MPS) & np.isfinite(s)
    s = np.where(np.isfinite(s), s - (np.median(s[moving]) if moving.any() else 0.0), 0.0)
    s[v <= MOVING_MPS] = 0.0
    dist = np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]))])
    n_bins = int(dist[-1] // GRID_M) + 1
    b = np.minimum((dist // GRID_M).astype(int), n_bins - 1)
    w = np.maximum(v, 0.0)  # a second weighs by the distance it covers
    num = np.bincount(b, weights=s * w, minlength=n_bins)
    den = np.bincount(b, weights=w, minlength=n_bins)
    half = max(int(round(smooth_m / GRID_M / 2)), 0)
    kernel = np.ones(2 * half + 1)
    num_s = np.convolve(num, kernel, mode="same")
    den_s = np.convolve(den, kernel, mode="same")
    grid = np.where(den_s > 0, num_s / np.maximum(den_s, 1e-12), 0.0)
    out = grid[b]
    out[v <= MOVING_MPS] = 0.0
    return out


def profile_r_1km(grade: np.ndarray, speed_mps: np.ndarray, accel_mps2: np.ndarray) -> dict:
    """Correlation at 1 km of a grade profile with the accelerometer grade (:func:`compare_1km`).

    Parameters
    ----------
    grade : ndarray
        The diagnosed grade per second [-].
    speed_mps, accel_mps2 : ndarray
        Speed [m/s] and longitudinal acceleration [m/s^2] of the same seconds.

    Returns
    -------
    dict
        ``r`` [-] (Pearson, None when either slope series is constant), ``k`` (slope of the
        profile on the reference) [-], ``r_bins`` [-], ``km`` and net climbs [m].
    """
    v = np.asarray(speed_mps, float)
    n = min(len(v), len(grade), len(accel_mps2))
    ref = accelerometer_grade(v[:n], np.asarray(accel_mps2, float)[:n])
    return compare_1km(np.asarray(grade, float)[:n], ref, v[:n])
