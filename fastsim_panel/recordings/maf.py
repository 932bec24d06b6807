"""Fuel flow estimated from the mass air flow (MAF) of an OBD-II log that has no fuel channel.

A petrol engine runs at the stoichiometric air-fuel ratio (14.7 kg air per kg fuel) almost all the
time, so ``fuel = MAF / AFR``.  The exception is overrun: when the driver lifts off and the car
coasts down in gear with the engine above idle speed, the engine control unit cuts fuel
(deceleration fuel cut-off) while air still flows through the engine.  The rule used here,
applied on the 1 s grid:

fuel is cut (0 g/s) in a second when **all** of

1. the engine speed is above ``cutoff_min_rpm`` (default 1200 rpm: above idle, where the engine
   control resumes fuelling),
2. the car decelerates: the central-difference acceleration ``(v[k+1] - v[k-1]) / 2 s`` is below
   ``-0.1 m/s2`` (a speed reported in whole km/h changes by at most 0.07 m/s2 over 2 s without a
   real deceleration),
3. the driver is off the accelerator: the pedal position is within 1 percentage point of its
   lowest value in the recording (pedal sensors do not read 0 at rest), **or** the throttle is
   within 1 point of its lowest value (closed).

Without an engine-speed channel, or without both pedal and throttle, no cut-off is applied and the
recording's notes say so.  Diesel engines run lean (air-fuel ratios of 20-60 at part load), so
``MAF / 14.5`` is an upper bound of a diesel's fuel, not an estimate.

References
----------
Heywood, J. B., *Internal Combustion Engine Fundamentals*, McGraw-Hill, 1988, sec. 3.3 (14.6-14.7
for gasoline) and 7.1.
"""

from __future__ import annotations

import numpy as np

#: stoichiometric air-fuel ratio of petrol [kg air / kg fuel]
AFR_PETROL = 14.7
#: stoichiometric air-fuel ratio of diesel [kg air / kg fuel]
AFR_DIESEL = 14.5
#: engine speed above which overrun fuel cut-off may happen [rpm]
CUTOFF_MIN_RPM = 1200.0
#: acceleration below which the car counts as decelerating [m/s2]
DECEL_MPS2 = -0.1
#: pedal / throttle within this many points (0-1 scale) of its minimum counts as released / closed
AT_REST_FRACTION = 0.01


def overrun_cutoff(speed_mps: np.ndarray, dt_s: float, engine_speed_rpm: np.ndarray | None,
                   pedal: np.ndarray | None, throttle: np.ndarray | None, *,
                   cutoff_min_rpm: float = CUTOFF_MIN_RPM) -> np.ndarray | None:
    """Seconds of overrun fuel cut-off by the rule of this module, or None when it cannot apply.

    Parameters
    ----------
    speed_mps : ndarray
        Speed [m/s] on a uniform grid of step ``dt_s``.
    dt_s : float
        Grid step [s].
    engine_speed_rpm, pedal, throttle : ndarray or None
        Engine speed [rpm], accelerator pedal and throttle position [0-1] on the same grid.
    cutoff_min_rpm : float, default 1200
        Engine speed above which fuel may be cut [rpm].
    """
    if engine_speed_rpm is None or (pedal is None and throttle is None):
        return None
    accel = np.gradient(speed_mps, dt_s) if len(speed_mps) > 1 else np.zeros_like(speed_mps)
    released = np.zeros(len(speed_mps), bool)
    for pos in (pedal, throttle):
        if pos is not None:
            released |= pos <= np.nanmin(pos) + AT_REST_FRACTION
    return (engine_speed_rpm > cutoff_min_rpm) & (accel < DECEL_MPS2) & released


def fuel_rate_from_maf_g_per_s(maf_g_per_s: np.ndarray, cutoff: np.ndarray | None, *,
                               air_fuel_ratio: float = AFR_PETROL) -> np.ndarray:
    """Fuel mass flow [g/s] = MAF / air-fuel ratio, 0 in the cut-off seconds.

    Parameters
    ----------
    maf_g_per_s : ndarray
        Mass air flow [g/s].
    cutoff : ndarray of bool or None
        Seconds of fuel cut-off (:func:`overrun_cutoff`); None cuts nothing.
    air_fuel_ratio : float, default 14.7
        Air-fuel ratio [kg/kg] (14.7 petrol, 14.5 diesel).
    """
    fuel = np.maximum(maf_g_per_s, 0.0) / air_fuel_ratio
    if cutoff is not None:
        fuel = np.where(cutoff, 0.0, fuel)
    return fuel
