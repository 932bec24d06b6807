"""Road load: the list's coast-down coefficients A/B/C as a vehicle's drag and rolling resistance.

:func:`road_load_to_drag_rr` is the least-squares two-term fit over the coast-down speed range
that base vehicles use; :func:`schedule_matched_drag_rr` and :func:`matched_road_load_vehicle`
the two-term road load that does the polynomial's tractive work on given schedules (EXTENDED
physics).

References
----------
40 CFR 1066.301-1066.310 (road-load coefficients from coast-down); SAE J2263.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from fastsim_panel import units
from fastsim_panel.epa.ftp import ProcedureCycles, load_procedure_cycles
from fastsim_panel.vehicle import Vehicle

#: Speed range of the road-load least-squares fit [mph]: the coast-down range EPA's
#: A/B/C describe (SAE J2263 coasts from ~80 mph).
FIT_SPEED_MAX_MPH = 80.0


def _schedule_road_load_steps(cycle, a_lbf: float, b_lbf_per_mph: float, c_lbf_per_mph2: float):
    """Per step of a schedule: length [s], mid-step speed [m/s], acceleration [m/s2] and the
    coast-down polynomial's road load ``A + B v + C v^2`` at the mid-step speed [N]."""
    t = np.asarray(cycle.time_s, float)
    v = np.asarray(cycle.speed_mps, float)
    dt = np.diff(t)
    v_mid = 0.5 * (v[1:] + v[:-1])
    acc = np.diff(v) / dt
    mph = v_mid / units.MPS_PER_MPH
    road_n = (a_lbf + b_lbf_per_mph * mph + c_lbf_per_mph2 * mph ** 2) * units.N_PER_LBF
    return dt, v_mid, acc, road_n


def road_load_to_drag_rr(
    a_lbf: float,
    b_lbf_per_mph: float,
    c_lbf_per_mph2: float,
    mass_kg: float,
    frontal_area_m2: float,
    air_density_kg_per_m3: float = units.AIR_DENSITY_KG_PER_M3,
    speed_max_mph: float = FIT_SPEED_MAX_MPH,
) -> tuple[float, float]:
    """Drag and rolling-resistance coefficients from coast-down coefficients A, B, C.

    FASTSim's road load has no linear term: ``F(v) = C_rr m g + 1/2 rho C_d A v^2``.  The
    coast-down polynomial ``F(v) = A + B v + C v^2`` is projected onto that form by least
    squares with uniform weight over ``0 <= v <= speed_max_mph`` (closed form, normal
    equations of the basis {1, v^2}).  FASTSim 2's ``abc_to_drag_coeffs`` reaches a similar
    fit by simulating a coast-down and minimising the force error over time.

    Parameters
    ----------
    a_lbf, b_lbf_per_mph, c_lbf_per_mph2 : float
        Target coefficients [lbf], [lbf/mph], [lbf/mph^2].
    mass_kg : float
        Test mass [kg] (equivalent test weight).
    frontal_area_m2 : float
        Frontal area [m2] used to split C_d*A.
    air_density_kg_per_m3 : float
        Air density [kg/m3] of the model (FASTSim's 1.2).
    speed_max_mph : float
        Upper end of the fit [mph].

    Returns
    -------
    drag_coef, rr_coef : float
        Aerodynamic drag coefficient [-] and rolling-resistance coefficient [-].
    """
    vmax = units.mph_to_mps(speed_max_mph)
    a_n = a_lbf * units.N_PER_LBF
    b_n_per_mps = b_lbf_per_mph * units.N_PER_LBF / units.MPS_PER_MPH
    c_n_per_mps2 = c_lbf_per_mph2 * units.N_PER_LBF / units.MPS_PER_MPH**2
    # Moments of v over [0, vmax] with uniform weight: E[v^k] = vmax^k / (k + 1).
    m = [vmax**k / (k + 1.0) for k in range(5)]
    # Fit F ~ alpha + gamma v^2: normal equations [[1, m2], [m2, m4]] [alpha, gamma] = [E F, E F v^2].
    ef = a_n + b_n_per_mps * m[1] + c_n_per_mps2 * m[2]
    efv2 = a_n * m[2] + b_n_per_mps * m[3] + c_n_per_mps2 * m[4]
    det = m[4] - m[2] ** 2
    alpha = (m[4] * ef - m[2] * efv2) / det
    gamma = (efv2 - m[2] * ef) / det
    rr_coef = alpha / (mass_kg * units.GRAVITY_MPS2)
    drag_coef = 2.0 * gamma / (air_density_kg_per_m3 * frontal_area_m2)
    return float(drag_coef), float(rr_coef)


def schedule_matched_drag_rr(
    a_lbf: float,
    b_lbf_per_mph: float,
    c_lbf_per_mph2: float,
    etw_lb: float,
    frontal_area_m2: float,
    schedules: Sequence | None = None,
    air_density_kg_per_m3: float = units.AIR_DENSITY_KG_PER_M3,
) -> tuple[float, float]:
    """Drag and rolling-resistance coefficients whose road load does the coast-down polynomial's
    tractive work on two schedules exactly.

    :func:`road_load_to_drag_rr` projects ``A + B v + C v^2`` on FASTSim's ``{1, v^2}`` with
    uniform weight over 0-80 mph; over the UDDS and the HWFET its positive tractive energy
    (SAE J2951 cycle energy, :func:`schedule_tractive_energy_kwh_per_mi`) then differs from the
    polynomial's by up to about 3 % either way (median -0.5 % on the hot UDDS bag, -0.8 % on the
    HWFET over the 2022 list).  Here ``A'`` and ``C'`` solve the two linear equations
    ``sum (A' + C' v^2) ds = sum (A + B v + C v^2) ds`` over the steps of each schedule where the
    polynomial's road load plus the inertia force ``ETW a`` is positive (where the engine has to
    supply the road load), so the two-term road load does the polynomial's tractive work on both
    schedules.  Falls back to :func:`road_load_to_drag_rr` when the solution is not positive.

    Parameters
    ----------
    a_lbf, b_lbf_per_mph, c_lbf_per_mph2 : float
        Target coefficients [lbf], [lbf/mph], [lbf/mph^2].
    etw_lb : float
        Equivalent test weight [lb]: the inertia of the tractive-work steps and the test mass of
        the rolling-resistance coefficient.
    frontal_area_m2 : float
        Frontal area [m2] used to split C_d*A.
    schedules : sequence of two Cycle, optional
        The schedules to match; default the UDDS (the FTP's trace) and the HWFET.
    air_density_kg_per_m3 : float
        Air density [kg/m3] of the model (FASTSim's 1.2).

    Returns
    -------
    drag_coef, rr_coef : float
        Aerodynamic drag coefficient [-] and rolling-resistance coefficient [-].
    """
    from fastsim_panel.cycle import load_cycle

    if schedules is None:
        schedules = (load_cycle("udds"), load_cycle("hwfet"))
    mass_kg = etw_lb * units.KG_PER_LB
    rows, rhs = [], []
    for cyc in schedules:
        dt, v_mid, acc, road_n = _schedule_road_load_steps(cyc, a_lbf, b_lbf_per_mph, c_lbf_per_mph2)
        drive = road_n + mass_kg * acc > 0.0
        ds = (v_mid * dt)[drive]
        rows.append((float(ds.sum()), float((v_mid[drive] ** 2 * ds).sum())))
        rhs.append(float((road_n[drive] * ds).sum()))
    mat = np.array(rows)
    if abs(np.linalg.det(mat)) > 1e-9 * float(np.abs(mat).max()) ** 2:
        alpha, gamma = np.linalg.solve(mat, np.array(rhs))
        if alpha > 0.0 and gamma > 0.0:
            return (float(2.0 * gamma / (air_density_kg_per_m3 * frontal_area_m2)),
                    float(alpha / (mass_kg * units.GRAVITY_MPS2)))
    return road_load_to_drag_rr(a_lbf, b_lbf_per_mph, c_lbf_per_mph2, mass_kg, frontal_area_m2,
                                air_density_kg_per_m3)


def matched_road_load_vehicle(vehicle: Vehicle, test_row, cycles: ProcedureCycles | None = None) -> Vehicle:
    """The vehicle with the two-term road load that does its coast-down polynomial's tractive work on
    the UDDS and the HWFET (:func:`~fastsim_panel.epa.road_load.schedule_matched_drag_rr`).

    Parameters
    ----------
    vehicle : Vehicle
        A vehicle of :func:`~fastsim_panel.epa.fleet.build_fleet` (its ``frontal_area_m2``).
    test_row : mapping
        Its row of :attr:`~fastsim_panel.epa.fleet.EpaFleet.tests` (``a_lbf``,
        ``b_lbf_per_mph``, ``c_lbf_per_mph2`` [lbf, lbf/mph, lbf/mph^2], ``etw_lb`` [lb]).
    cycles : ProcedureCycles, optional
        Loaded cycles (their ``udds`` and ``hwfet``); loaded when ``None``.

    Returns
    -------
    Vehicle
        ``vehicle`` with the new ``drag_coef`` and ``wheel_rr_coef``; unchanged when a coefficient
        is missing.
    """
    cycles = load_procedure_cycles() if cycles is None else cycles
    vals = [test_row.get(k) for k in ("a_lbf", "b_lbf_per_mph", "c_lbf_per_mph2", "etw_lb")]
    if any(x is None or not math.isfinite(float(x)) for x in vals) or cycles.udds is None:
        return vehicle
    drag, rr = schedule_matched_drag_rr(*(float(x) for x in vals), vehicle.frontal_area_m2,
                                        (cycles.udds, cycles.hwfet))
    return vehicle.replace(drag_coef=drag, wheel_rr_coef=rr)
