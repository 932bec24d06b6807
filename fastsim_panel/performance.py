"""Acceleration performance: FASTSim's best-effort full-demand acceleration test.

The vehicle is asked to jump from standstill to 90 mph and hold it, on a
0.1 s time step (FASTSim 2.1.5 ``simdrivelabel.get_label_fe``: ``np.arange(0,
300, 0.1)``).  It cannot, so the engine's forward pass gives the speed it
achieves each step with every power limit active: engine / motor / battery
power and their transient ramps, and the traction limit of the drive axle,
``a_max = mu f_drive g / (1 + h_cg mu / L)`` (friction coefficient, drive-axle
weight fraction, centre-of-gravity height, wheelbase; FASTSim ``max_trac_mps2``).
Times are read from the achieved trace where it first crosses a speed or
distance, interpolating linearly within the step.

Initial SOC as FASTSim's ``run_simdrive_for_accel_test``: the middle of the SOC
window for conventional vehicles and HEVs (no charge-balance iteration), the
maximum for plug-ins.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from fastsim_panel import units
from fastsim_panel.cycle import accel_cycle
from fastsim_panel.vehicle import Powertrain, Vehicle

#: a quarter mile [m]
QUARTER_MILE_M = 0.25 * units.M_PER_MI


@dataclass(frozen=True, eq=False)
class AccelResult:
    """Result of :func:`accel_test`.  Times [s] are NaN when the speed or distance is never reached.

    Parameters
    ----------
    vehicle_name : str
        Name of the tested vehicle.
    accel_0_60_s, accel_0_30_s : float
        Time from standstill to 60 / 30 mph [s].
    accel_30_60_s : float
        Passing time, 30 to 60 mph in the same full-demand run [s].
    quarter_mile_s : float
        Time to cover a quarter mile (402.3 m) [s].
    quarter_mile_speed_mps : float
        Speed at the quarter mile [m/s].
    max_speed_mps : float
        Highest achieved speed in the test [m/s] (the target is 90 mph).
    time_s, speed_mps, dist_m : ndarray
        Achieved trace: time [s], speed [m/s], cumulative distance [m] (trapezoidal).
    """

    vehicle_name: str
    accel_0_60_s: float
    accel_0_30_s: float
    accel_30_60_s: float
    quarter_mile_s: float
    quarter_mile_speed_mps: float
    max_speed_mps: float
    time_s: np.ndarray
    speed_mps: np.ndarray
    dist_m: np.ndarray

    def as_dict(self) -> dict:
        """Scalar results."""
        return {k: getattr(self, k) for k in (
            "vehicle_name", "accel_0_60_s", "accel_0_30_s", "accel_30_60_s", "quarter_mile_s",
            "quarter_mile_speed_mps", "max_speed_mps")}


def first_crossing_time(time_s: np.ndarray, values: np.ndarray, threshold: float) -> float:
    """Time at which ``values`` first reaches ``threshold``, interpolated in the step [s].

    For a non-decreasing trace this equals ``np.interp(threshold, values, time_s)``
    (FASTSim's 0-60 formula); NaN if the threshold is never reached.

    Parameters
    ----------
    time_s : ndarray
        Time [s].
    values : ndarray
        Signal (speed [m/s] or distance [m]).
    threshold : float
        Same unit as ``values``.
    """
    values = np.asarray(values, float)
    time_s = np.asarray(time_s, float)
    hit = np.flatnonzero(values >= threshold)
    if hit.size == 0:
        return math.nan
    k = int(hit[0])
    if k == 0:
        return float(time_s[0])
    v0, v1 = values[k - 1], values[k]
    return float(time_s[k - 1] + (threshold - v0) / (v1 - v0) * (time_s[k] - time_s[k - 1]))


def accel_init_soc(vehicle: Vehicle) -> float:
    """Initial SOC of the acceleration test (FASTSim ``run_simdrive_for_accel_test``) [-].

    Parameters
    ----------
    vehicle : Vehicle
        The tested vehicle (its SOC window and powertrain).
    """
    if vehicle.powertrain in (Powertrain.CONV, Powertrain.HEV):
        return 0.5 * (vehicle.min_soc + vehicle.max_soc)
    return vehicle.max_soc


def accel_test(vehicle: Vehicle, *, dt_s: float = 0.1, duration_s: float = 300.0,
               target_speed_mps: float | None = None, **conditions) -> AccelResult:
    """Full-demand acceleration from standstill (FASTSim's label acceleration test).

    Parameters
    ----------
    vehicle : Vehicle
    dt_s : float, default 0.1
        Time step [s].
    duration_s : float, default 300
        Length of the test [s].
    target_speed_mps : float, optional
        Demanded speed [m/s]; default 90 mph.
    **conditions
        Run conditions for :func:`fastsim_panel.engine.simulate` (e.g. ``grade``,
        ``added_mass_kg``).

    Returns
    -------
    AccelResult
    """
    from fastsim_panel.engine import simulate

    cyc = accel_cycle(dt_s=dt_s, duration_s=duration_s, target_speed_mps=target_speed_mps)
    return accel_from_result(vehicle, simulate(vehicle, cyc, init_soc=accel_init_soc(vehicle), **conditions))


def accel_from_result(vehicle: Vehicle, res) -> AccelResult:
    """Read the acceleration times from a simulated full-demand run (a ``SimResult`` with traces).

    Used by :func:`accel_test` and by batched label runs
    (:func:`fastsim_panel.label.label_many`).

    Parameters
    ----------
    vehicle : Vehicle
        The tested vehicle (named in the result).
    res : SimResult
        Full-demand run with traces.
    """
    t = np.asarray(res.time_s, float)
    v = np.asarray(res.speed_mps, float)
    d = np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * np.diff(t))])
    t60 = first_crossing_time(t, v, units.mph_to_mps(60.0))
    t30 = first_crossing_time(t, v, units.mph_to_mps(30.0))
    tq = first_crossing_time(t, d, QUARTER_MILE_M)
    vq = float(np.interp(tq, t, v)) if math.isfinite(tq) else math.nan
    return AccelResult(vehicle.name, t60, t30, t60 - t30, tq, vq, float(v.max()), t, v, d)


__all__ = ["AccelResult", "QUARTER_MILE_M", "accel_from_result", "accel_init_soc", "accel_test", "first_crossing_time"]
