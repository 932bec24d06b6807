"""Torque-converter slip in city driving (EXTENDED physics, conventional vehicles).

An automatic transmission's torque converter slips while the vehicle creeps, launches and
drives below its lock-up speed (the clutch closes above it); the slip power ``(1 - SR) P``
is lost.  FASTSim's engine map is efficiency vs output fraction, and the same output
fractions occur on the highway, where the converter is locked, so a map cannot carry this
city-only loss.  :func:`torque_converter_fuel_kw` adds ``s (1 - v / v_lock)`` of the fuel
while the engine drives (positive shaft power) below ``v_lock``: the slip fraction falls
from ``s`` at stall to 0 at lock-up.  ``s`` is fitted on the ``fit`` half together with the
transmission maps (:func:`~fastsim_panel.epa.engine_map.fit_transmission_maps`).

Transmissions with a converter (:func:`has_torque_converter`): the list's codes ``A``
(automatic), ``SA`` (select-shift automatic), ``CVT`` / ``SCV`` (CVTs launch through a
converter in most 2022 cars); none in ``M`` (manual), ``AM`` / ``AMS`` (automated manual,
dual clutch).

References
----------
Kluger, M. A., Long, D. M., "An Overview of Current Automatic, Manual and Continuously
Variable Transmission Efficiencies and Their Projected Future Improvements", SAE 1999-01-1259
(torque-converter losses in urban driving).
"""

from __future__ import annotations

import numpy as np

#: Trans codes of the EPA list that launch through a torque converter.
TORQUE_CONVERTER_CODES = frozenset({"A", "SA", "CVT", "SCV"})
#: Speed above which the converter clutch is taken as locked [m/s] (~16 mph).
LOCKUP_SPEED_MPS = 7.0


def has_torque_converter(trans_code) -> bool:
    """True when the list's ``Tested Transmission Type Code`` launches through a converter.

    Parameters
    ----------
    trans_code : str
        Transmission type code of the EPA test-car list (``A``, ``SA``, ``CVT``, ``SCV``,
        ``M``, ``AM``, ``AMS``, ...); case and surrounding blanks are ignored.

    Returns
    -------
    bool
        Whether the code is in :data:`TORQUE_CONVERTER_CODES`.
    """
    return str(trans_code).strip().upper() in TORQUE_CONVERTER_CODES


def slip_weight(speed_mps, fc_out_kw, lockup_mps: float = LOCKUP_SPEED_MPS) -> np.ndarray:
    """Per-step slip weight ``max(0, 1 - v / v_lock)`` where the engine drives (``fc_out > 0``), else 0 [-].

    Parameters
    ----------
    speed_mps : array_like
        Vehicle speed per step [m/s].
    fc_out_kw : array_like
        Engine shaft power per step [kW].
    lockup_mps : float
        Lock-up speed ``v_lock`` [m/s].

    Returns
    -------
    ndarray
        Slip weight per step, between 0 and 1 [-].
    """
    v = np.asarray(speed_mps, float)
    out = np.asarray(fc_out_kw, float)
    return np.where(out > 0.0, np.clip(1.0 - v / lockup_mps, 0.0, 1.0), 0.0)


def torque_converter_fuel_kw(speed_mps, fuel_kw, fc_out_kw, slip: float,
                             lockup_mps: float = LOCKUP_SPEED_MPS) -> np.ndarray:
    """Fuel power with the converter's slip loss, ``fuel (1 + s w)`` (:func:`slip_weight`) [kW].

    Parameters
    ----------
    speed_mps, fuel_kw, fc_out_kw : ndarray (n,)
        Vehicle speed [m/s], fuel power [kW] and engine shaft power [kW] per step.
    slip : float
        Slip loss fraction at stall ``s`` [-]; 0 returns ``fuel_kw`` unchanged.
    lockup_mps : float
        Lock-up speed [m/s].

    Returns
    -------
    ndarray
        Fuel power with the slip loss per step [kW].
    """
    fuel = np.asarray(fuel_kw, float)
    if not slip:
        return fuel
    return fuel * (1.0 + float(slip) * slip_weight(speed_mps, fc_out_kw, lockup_mps))
