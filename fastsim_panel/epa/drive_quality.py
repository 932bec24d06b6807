"""Measured values: each test's fuel economy corrected to its schedule by its drive quality.

The list rates how closely the driver followed the schedule (SAE J2951 Energy Economy Rating,
EER); only the tractive share of the measured fuel scales with it
(:func:`tractive_share`, :func:`eer_corrected_fe`).  :data:`MEASURED_VALUES` are the fleet
options the validation uses.

References
----------
SAE J2951, "Drive Quality Evaluation for Chassis Dynamometer Testing", 2014.
"""

from __future__ import annotations

import math
from typing import Iterable

import numpy as np

from fastsim_panel import units
from fastsim_panel.epa.road_load import _schedule_road_load_steps
from fastsim_panel.epa.testlist import _fe_ok

#: Largest ``abs(EER)`` [%] taken as a rating; beyond it a value is a data error (the 2022 list has
#: p1-p99 of about -3 .. +3 %, and single values of -17.8 % and 99 %) and the test is not corrected.
EER_PLAUSIBLE_PCT = 10.0


#: Marginal efficiency from fuel (or wall / hydrogen) energy to positive tractive energy at the
#: wheels, by the measured energy's kind: the slope of a Willans line (fuel power = intercept +
#: wheel power / efficiency; an SI engine's indicated efficiency ~0.38-0.40, Heywood, "Internal
#: Combustion Engine Fundamentals", 1988, ch. 15, times ~0.9 driveline: 0.36), a fuel-cell
#: system at part load ~0.55 x 0.9, and from the wall charger 0.9 x battery, inverter, motor and
#: driveline ~0.9 x 0.9 x 0.9 (the intercept -- idle, accessories, friction at zero load -- does
#: not scale with the tractive energy).
MARGINAL_WHEEL_EFF = {"gasoline": 0.36, "diesel": 0.36, "hydrogen": 0.5, "electricity": 0.73}


def schedule_tractive_energy_kwh_per_mi(cycle, a_lbf: float, b_lbf_per_mph: float, c_lbf_per_mph2: float,
                                        etw_lb: float) -> float:
    """Positive tractive energy per distance of a speed schedule: SAE J2951's cycle energy (road
    load A + B v + C v^2 plus inertia force ETW a, integrated where the sum is positive) over the
    schedule's distance.

    Parameters
    ----------
    cycle : Cycle
        The schedule (:func:`fastsim_panel.cycle.load_cycle`).
    a_lbf, b_lbf_per_mph, c_lbf_per_mph2 : float
        Target road-load coefficients [lbf, lbf/mph, lbf/mph^2].
    etw_lb : float
        Equivalent test weight (the dynamometer's inertia) [lb].

    Returns
    -------
    float
        Cycle energy per mile [kWh/mi].

    References
    ----------
    SAE J2951, "Drive Quality Evaluation for Chassis Dynamometer Testing", 2014 (cycle energy).
    """
    dt, v_mid, acc, road_n = _schedule_road_load_steps(cycle, a_lbf, b_lbf_per_mph, c_lbf_per_mph2)
    force_n = road_n + etw_lb * units.KG_PER_LB * acc
    dist_m = v_mid * dt
    energy_j = float(np.sum(np.maximum(force_n, 0.0) * dist_m))
    return energy_j / units.J_PER_KWH / (float(dist_m.sum()) / units.M_PER_MI)


def tractive_share(cycle_energy_kwh_per_mi: float, fe_mpgge: float, energy_kind: str = "gasoline") -> float:
    """Share of a test's measured energy that scales with the tractive energy.

    ``share = CE / (eta_marginal E)``, with ``E`` the measured energy per mile (33.7 kWh per
    gallon-equivalent over the fuel economy) and ``eta_marginal`` = :data:`MARGINAL_WHEEL_EFF`:
    the Willans-line part of the fuel; the intercept (idle, accessories, friction at zero load)
    is time-, not energy-proportional.  Clipped to [0, 1].

    Parameters
    ----------
    cycle_energy_kwh_per_mi : float
        :func:`schedule_tractive_energy_kwh_per_mi` of the test's schedule [kWh/mi].
    fe_mpgge : float
        Measured fuel economy [mi per gallon of gasoline equivalent, 33.7 kWh].
    energy_kind : str
        ``gasoline``, ``diesel``, ``hydrogen`` or ``electricity``.

    Returns
    -------
    float
        Tractive share [-].
    """
    energy_kwh_per_mi = units.KWH_PER_GGE / fe_mpgge
    return float(min(max(cycle_energy_kwh_per_mi / (MARGINAL_WHEEL_EFF[energy_kind] * energy_kwh_per_mi), 0.0), 1.0))


def eer_corrected_fe(fe: float, eer_pct: float, share: float) -> float:
    """Schedule-equivalent fuel economy of a test from its SAE J2951 Energy Economy Rating.

    J2951: ``EER = [1 - (D_driven / CE_driven) / (D_target / CE_target)] x 100``, so the driven
    trace needed ``1 / (1 - EER/100)`` times the schedule's tractive energy per mile.  Only the
    tractive ``share`` of the measured fuel per mile scales with it: the schedule's consumption
    is ``FC (1 - share + share (1 - EER/100))`` = ``FC (1 - share EER/100)``, i.e.
    ``FE_schedule = FE / (1 - share EER/100)``.  EER > 0 (driven less economically than the
    schedule) raises the value; a missing or implausible rating (NaN, ``abs(EER)`` >
    :data:`EER_PLAUSIBLE_PCT`) leaves it unchanged.

    Parameters
    ----------
    fe : float
        Measured fuel economy [any distance per energy unit].
    eer_pct : float
        Energy Economy Rating of the test [%].
    share : float
        :func:`tractive_share` [-].

    Returns
    -------
    float
        Fuel economy the test would have given on the schedule [the unit of ``fe``].

    References
    ----------
    SAE J2951, "Drive Quality Evaluation for Chassis Dynamometer Testing", 2014.
    """
    if not (eer_pct is not None and math.isfinite(eer_pct) and abs(eer_pct) <= EER_PLAUSIBLE_PCT):
        return fe
    return fe / (1.0 - share * eer_pct / 100.0)


def _harmonic_mean(values: Iterable[float]) -> float:
    vals = [v for v in values if v is not None and math.isfinite(v)]
    if not vals:
        return math.nan
    return len(vals) / sum(1.0 / v for v in vals)


#: :func:`build_fleet` options of the fleet validation (``benchmarks/fleet_validation.py``) and
#: its defaults (also of ``fastsim-panel import-epa``): measured tests only, each corrected to its
#: schedule by its drive quality.
MEASURED_VALUES = {"adfe": "exclude", "eer_correction": True}


def _procedure_value(tests: list, field: str, schedule, road_load: tuple, to_gge: float, fuel_kind: str,
                     eer_correction: bool, dq: dict, key: str) -> float:
    """Harmonic mean of the tests' ``field`` [the list's unit], each corrected to the schedule
    (:func:`eer_corrected_fe`) when ``eer_correction``; writes ``eer_<key>``,
    ``tractive_share_<key>`` and ``eer_factor_<key>`` into ``dq``."""
    bev = fuel_kind == "electricity"
    vals = [(getattr(r, field), r.dt_eer_pct) for r in tests]
    vals = [(v, e) for v, e in vals if _fe_ok(v) or (bev and field == "fe_mpg")]
    raw = _harmonic_mean(v for v, _ in vals)
    ce = schedule_tractive_energy_kwh_per_mi(schedule, *road_load)
    shares = [tractive_share(ce, v * to_gge, fuel_kind) for v, _ in vals]
    cor = _harmonic_mean(eer_corrected_fe(v, e, sh) for (v, e), sh in zip(vals, shares, strict=True))
    eers = [e for _, e in vals if math.isfinite(e) and abs(e) <= EER_PLAUSIBLE_PCT]
    dq[f"eer_{key}"] = float(np.mean(eers)) if eers else math.nan
    dq[f"tractive_share_{key}"] = float(np.mean(shares)) if shares else math.nan
    dq[f"eer_factor_{key}"] = cor / raw if math.isfinite(raw) and raw > 0 else math.nan
    return cor if eer_correction else raw


def _schedules() -> dict:
    """The schedules of the tests' cycle energies: UDDS (FTP bags 1/3 = its first 505 s, bag 2
    the rest), HWFET, US06, SC03."""
    from types import SimpleNamespace

    from fastsim_panel.cycle import load_cycle

    udds = load_cycle("udds")
    t, v = np.asarray(udds.time_s), np.asarray(udds.speed_mps)
    split = int(np.searchsorted(t, 505.0))
    return {"udds": udds, "hwfet": load_cycle("hwfet"), "us06": load_cycle("us06"), "sc03": load_cycle("sc03"),
            "bag1": SimpleNamespace(time_s=t[:split + 1], speed_mps=v[:split + 1]),
            "bag2": SimpleNamespace(time_s=t[split:], speed_mps=v[split:])}
