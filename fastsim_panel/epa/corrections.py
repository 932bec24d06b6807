"""EXTENDED physics' corrections: the transmission-dependent engine map and the sized cold start.

* Transmission: :func:`transmission_map` multiplies the engine map by a load-dependent
  correction per transmission group (report section 3.2), fitted on the ``fit`` half of
  the fleet (:func:`fit_transmission_maps`); :class:`TransModel` selects it or the
  Vehicle-level gear-count model ``trans_num_gears`` plus a residual
  (:func:`extended_vehicle`).
* Cold start: :func:`engine_thermal_params` resizes the bundled thermal set to the
  engine's displacement and scales its eq. 20 cold penalty by a fleet-fitted strength
  (:func:`fit_cold_start_strength`); on top, the oil-viscosity engine friction and the cold
  drivetrain of :mod:`fastsim_panel.thermal.cold_losses` (:class:`~fastsim_panel.epa.ftp.ColdLosses`),
  whose two amplitudes are fitted with the strength on the ``fit`` half's 22 degC and
  20 degF FTPs (:func:`fit_cold_model`); the 20 degF FTP runs with the defroster blower on
  (:func:`cold_ftp_conditions`).

The shipped fitted values (:data:`DEFAULT_MAPS`, :data:`DEFAULT_COLD_START_STRENGTH`) come
from ``benchmarks/fleet_validation.py``.

References
----------
Gonder, J. et al., "FASTSim Validation Report", NREL/TP-5400-81097, 2021 (section 3.2,
Figure 17; eqs. 20, 29-32; Table 3).
"""

from __future__ import annotations

import enum
import math
from typing import TYPE_CHECKING, Sequence

import numpy as np

from fastsim_panel import units
from fastsim_panel.epa.ftp import (
    COLD_FTP_TEMP_C,
    FTP_CELL_TEMP_C,
    ColdLosses,
    ProcedureCycles,
    ftp75_cold_terms,
    ftp_bag_windows,
    ftp_weighted_fuel_per_mi,
    key_off_trace,
    load_procedure_cycles,
    run_ftp75,
)
from fastsim_panel.epa.testcars import TRANS_GROUPS
from fastsim_panel.vehicle import Powertrain, Vehicle

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd

    from fastsim_panel.cycle import Cycle

#: Residual map groups of the gear-count model: the Vehicle-level transmission model
#: (``Vehicle.trans_num_gears``) explains the stepped gear counts; what it does not explain is
#: fitted once for all stepped transmissions (``"stepped"``) and once for the CVTs (``"CVT"``).
RESIDUAL_GROUPS = ("CVT", "stepped")


def gear_count(trans_group_name: str, gears: float) -> int | None:
    """``Vehicle.trans_num_gears`` for a tested transmission: ``None`` for a CVT (no gear
    count; the model's map stays FASTSim's), else the gear count clipped to the range the
    Vehicle-level model is defined for (:data:`fastsim_panel.vehicle.TRANS_GEARS_MIN` ..
    ``TRANS_GEARS_MAX``).

    Parameters
    ----------
    trans_group_name : str
        :func:`~fastsim_panel.epa.testcars.trans_group` of the transmission.
    gears : float
        Tested gear count [-] (NaN = not known).
    """
    from fastsim_panel.vehicle import TRANS_GEARS_MAX, TRANS_GEARS_MIN

    if trans_group_name == "CVT" or not math.isfinite(float(gears)):
        return None
    return int(min(max(int(gears), TRANS_GEARS_MIN), TRANS_GEARS_MAX))


def residual_group(trans_group_name: str) -> str:
    """Residual-map group (:data:`RESIDUAL_GROUPS`) of a transmission group.

    Parameters
    ----------
    trans_group_name : str
        :func:`~fastsim_panel.epa.testcars.trans_group` of the transmission.

    Returns
    -------
    str
        ``"CVT"`` for the CVT group, ``"stepped"`` for every other.
    """
    return "CVT" if trans_group_name == "CVT" else "stepped"


class TransModel(enum.IntEnum):
    """How EXTENDED physics models the transmission's effect on the engine map.

    GROUP_MAPS
        One fitted engine-map correction per :func:`trans_group` (:data:`DEFAULT_TRANS_MAPS`),
        no gear count.
    GEARS_POOLED
        The Vehicle-level gear-count model (``Vehicle.trans_num_gears`` = the tested gear
        count, stepped transmissions) plus a residual map per :data:`RESIDUAL_GROUPS` (all
        stepped transmissions together; the CVTs).
    GEARS_GROUP
        The gear-count model plus a residual map per :func:`trans_group`.
    """

    GROUP_MAPS = 0
    GEARS_POOLED = 1
    GEARS_GROUP = 2


def map_group(trans_model: TransModel, trans_group_name: str) -> str:
    """Key of the fitted map a transmission group uses under ``trans_model``.

    Parameters
    ----------
    trans_model : TransModel
        How the transmission is modelled.
    trans_group_name : str
        :func:`~fastsim_panel.epa.testcars.trans_group` of the transmission.

    Returns
    -------
    str
        :func:`residual_group` under GEARS_POOLED, else ``trans_group_name``.
    """
    return residual_group(trans_group_name) if trans_model is TransModel.GEARS_POOLED else trans_group_name


def map_groups(trans_model: TransModel) -> tuple[str, ...]:
    """All map keys of ``trans_model``.

    Parameters
    ----------
    trans_model : TransModel
        How the transmission is modelled.

    Returns
    -------
    tuple of str
        :data:`RESIDUAL_GROUPS` under GEARS_POOLED, else
        :data:`~fastsim_panel.epa.testcars.TRANS_GROUPS`.
    """
    return RESIDUAL_GROUPS if trans_model is TransModel.GEARS_POOLED else TRANS_GROUPS


#: Engine friction per litre of displacement beyond what the rated power implies [kW of fuel
#: per L] (:func:`friction_vehicle`).  Chosen on the ``fit`` half (family split) among 0, 1.5
#: and 3 kW/L with the maps and cold-start strength refitted on top: 1.5 gave the best fit-half
#: FTP, HWFET and 20 degF shares (benchmarks/research/proto_friction.py, docs/fleet_research.md).
DEFAULT_FRICTION_KW_PER_L = 1.5
#: Reference specific power [kW/L]: the ``fit`` half's median rated power per litre (conventional
#: vehicles of the bundled 2022 list, with its analytically derived configurations; 79.5 kW/L
#: without them, kept at the value the friction amplitude was chosen with); an engine at it gets
#: no friction correction.
REFERENCE_SPECIFIC_POWER_KW_PER_L = 78.7
_FRICTION_GRID = np.union1d(np.linspace(0.0, 0.2, 81), np.linspace(0.2, 1.0, 33))


def friction_vehicle(vehicle: Vehicle, displacement_l: float,
                     friction_kw_per_l: float = DEFAULT_FRICTION_KW_PER_L,
                     ref_specific_power_kw_per_l: float = REFERENCE_SPECIFIC_POWER_KW_PER_L) -> Vehicle:
    """The vehicle with engine friction scaled to its displacement (a Willans-line offset).

    FASTSim's engine map is efficiency vs fraction of *rated power*, so two engines of equal
    rated power burn the same part-load fuel whatever their swept volume; friction power,
    however, scales with swept volume x speed (FMEP Vd n / 2; Heywood, "Internal Combustion
    Engine Fundamentals", 1988, section 13.1).  The fuel power at output ``P`` becomes
    ``P / eff(P) + f (Vd - P_rated / s_ref)``: an engine larger than its power needs
    (low kW/L, naturally aspirated) burns more at part load, a small turbocharged one less.
    The new fuel is bounded below by half the map's, the efficiency by
    :data:`MAP_PEAK_EFF_MAX`.

    Parameters
    ----------
    vehicle : Vehicle
        A conventional vehicle.
    displacement_l : float
        Engine displacement ``Vd`` [L].
    friction_kw_per_l : float
        ``f`` [kW of fuel per L]; 0 returns the vehicle unchanged.
    ref_specific_power_kw_per_l : float
        ``s_ref`` [kW/L].
    """
    from fastsim_panel.vehicle import fc_eff_map

    if not friction_kw_per_l or not math.isfinite(float(displacement_l)):
        return vehicle
    frac0, eff0 = fc_eff_map(vehicle)
    p_kw = _FRICTION_GRID * vehicle.fc_max_power_kw
    eff = np.interp(_FRICTION_GRID, frac0, eff0)
    d_fuel_kw = friction_kw_per_l * (float(displacement_l) - vehicle.fc_max_power_kw / ref_specific_power_kw_per_l)
    with np.errstate(divide="ignore", invalid="ignore"):
        fuel = np.where(eff > 0, p_kw / eff, 0.0)
        fuel_new = np.maximum(fuel + d_fuel_kw, 0.5 * fuel)
        eff_new = np.where(fuel_new > 0, p_kw / fuel_new, eff[0])
    eff_new[0] = eff[0] if d_fuel_kw <= 0 else eff[0] * 0.5
    eff_new = np.minimum(eff_new, MAP_PEAK_EFF_MAX)
    return vehicle.replace(fc_eff_map=tuple(float(e) for e in eff_new),
                           fc_power_out_frac=tuple(float(g) for g in _FRICTION_GRID))


def extended_vehicle(vehicle: Vehicle, trans_group_name: str, gears: float,
                     maps: dict[str, Sequence[float]], trans_model: TransModel,
                     displacement_l: float | None = None, friction_kw_per_l: float = 0.0) -> Vehicle:
    """The vehicle as EXTENDED physics runs it (conventional vehicles): with the gear count
    (``trans_num_gears``, :func:`gear_count`) unless ``trans_model`` is GROUP_MAPS, and the
    fitted map (:func:`transmission_map`) of its :func:`map_group` from ``maps``.

    Parameters
    ----------
    vehicle : Vehicle
        The base vehicle.
    trans_group_name : str
        Its transmission group (:func:`~fastsim_panel.epa.testcars.trans_group`).
    gears : float
        Tested gear count [-].
    maps : dict
        Map key -> efficiency multipliers [-] at :data:`MAP_KNOTS_FRAC`.
    trans_model : TransModel
        How the transmission is modelled.
    displacement_l : float, optional
        Engine displacement [L] for :func:`friction_vehicle` (applied before the map).
    friction_kw_per_l : float
        Friction coefficient of :func:`friction_vehicle` [kW/L]; 0 = none.
    """
    v = vehicle
    if displacement_l is not None and friction_kw_per_l:
        v = friction_vehicle(v, displacement_l, friction_kw_per_l)
    if trans_model is not TransModel.GROUP_MAPS:
        v = v.replace(trans_num_gears=gear_count(trans_group_name, gears))
    grp = map_group(trans_model, trans_group_name)
    return transmission_map(v, maps[grp]) if grp in maps else v


#: Slips tried by :func:`fit_tc_slip` [-].
DEFAULT_TC_SLIP_GRID = (0.0, 0.03, 0.06, 0.09, 0.12, 0.15, 0.2, 0.25)
#: EXTENDED's torque-converter slip at stall (:mod:`~fastsim_panel.epa.driveline`), fitted with
#: the maps on the ``fit`` half (:func:`fit_tc_slip`).
DEFAULT_TC_SLIP = 0.0


#: EXTENDED's fitted values, from ``python benchmarks/fleet_validation.py`` on the ``fit`` half
#: of the bundled 2022 list (conventional vehicles, measured tests only, each corrected to its
#: schedule by its drive quality: :data:`~fastsim_panel.epa.testcars.MEASURED_VALUES`; see
#: benchmarks/fleet_validation.md): the
#: engine-map multipliers per transmission group at :data:`MAP_KNOTS_FRAC`
#: (:func:`fit_transmission_maps`) and the eq. 20 cold-penalty strength
#: (:func:`fit_cold_start_strength`).  ``validate_fleet(refit=True)`` fits them again on the
#: fleet given.
DEFAULT_TRANS_MAPS: dict[str, tuple[float, ...]] = {
    "CVT": (1.1646, 1.1079, 1.1870, 1.1717, 1.0167, 1.0578, 1.0796),
    "<=6": (0.7601, 0.8281, 1.0829, 1.1184, 0.9347, 0.9506, 0.9546),
    "7-8": (0.8269, 0.9141, 1.2830, 1.1314, 0.9170, 0.8931, 0.8936),
    "9-10": (0.7475, 0.8619, 1.2480, 1.1115, 0.9028, 0.9162, 0.9190),
}
#: EXTENDED's residual engine-map multipliers on top of the Vehicle-level gear-count model
#: (:func:`extended_vehicle`), per :data:`RESIDUAL_GROUPS`, fitted on the ``fit`` half as
#: above (``fit_transmission_maps(trans_model=TransModel.GEARS_POOLED)``).  ``DEFAULT_TRANS_MAPS`` (one map per
#: transmission group, no gear count) is the earlier approach, kept for the comparison.
DEFAULT_RESIDUAL_MAPS: dict[str, tuple[float, ...]] = {
    "CVT": (1.1646, 1.1079, 1.1870, 1.1717, 1.0167, 1.0578, 1.0796),
    "stepped": (0.7868, 0.8967, 1.2706, 1.1126, 0.9041, 0.8893, 0.8902),
}
#: GEARS_GROUP's residual maps (gear-count model plus one residual per transmission group),
#: fitted the same way.
DEFAULT_GROUP_RESIDUAL_MAPS: dict[str, tuple[float, ...]] = {
    "CVT": (1.1646, 1.1079, 1.1870, 1.1717, 1.0167, 1.0578, 1.0796),
    "<=6": (0.7600, 0.8282, 1.0828, 1.1182, 0.9354, 0.9516, 0.9556),
    "7-8": (0.8271, 0.9141, 1.2827, 1.1325, 0.9126, 0.8852, 0.8855),
    "9-10": (0.7482, 0.8619, 1.2469, 1.1152, 0.8904, 0.8870, 0.8883),
}
#: Shipped map sets per transmission model.
DEFAULT_MAPS = {TransModel.GROUP_MAPS: DEFAULT_TRANS_MAPS, TransModel.GEARS_POOLED: DEFAULT_RESIDUAL_MAPS,
                TransModel.GEARS_GROUP: DEFAULT_GROUP_RESIDUAL_MAPS}
#: The transmission model EXTENDED uses by default.  benchmarks/fleet_validation.md compares the
#: three on the holdout half: the gear-count model with one stepped residual (GEARS_POOLED) is
#: clearly worse (FTP within 5 % 31.5 vs 37.9, HWFET 55.6 vs 59.1): the group differences the
#: fit finds sit at low output (0-4 %), where the gear-count model changes nothing, and are not
#: monotone in the gear count.  GEARS_GROUP ties GROUP_MAPS (FTP equal; HWFET within 5 % +0.5,
#: within 10 % -0.3 points, i.e. one or two vehicles), so the existing approach stays the default.
DEFAULT_TRANS_MODEL = TransModel.GROUP_MAPS
#: Eq. 20 cold-penalty strength fitted with the default transmission model, the key-off soak,
#: the displacement friction and the cold losses (:func:`fit_cold_model`), on the family-split
#: fit half (0.5116 without the cold losses, which carry part of the 22 degC cold start).
DEFAULT_COLD_START_STRENGTH = 0.2284
#: Displacement of the engine the bundled warm-up set was tuned on [L] (report Table 3:
#: 2011 Ford Fusion, 2.5 L).
REFERENCE_DISPLACEMENT_L = 2.5


def engine_thermal_params(vehicle: Vehicle, displacement_l: float, penalty_strength: float = 1.0):
    """The vehicle class's thermal set resized to the engine and with a scaled cold penalty.

    * Engine thermal mass scales with displacement (a geometrically similar engine: mass
      and heat capacity ~ swept volume) and its characteristic diameter with
      displacement^(1/3) (report eqs. 29-32 use both), from the 2.5 L reference engine of
      the bundled set.
    * The eq. 20 efficiency-temperature line ``f(T) = (a + b T) / (a + b T_w)`` (``T_w`` the
      thermostat start-to-open temperature) becomes ``1 - k (1 - f(T))``: the same shape and
      the same warm value 1, the cold loss scaled by ``k = penalty_strength``; in the set's
      terms ``a' = a + (1 - k) b T_w``, ``b' = k b``.

    Parameters
    ----------
    vehicle : Vehicle
    displacement_l : float
        Engine displacement [L].
    penalty_strength : float
        ``k`` in (0, 1.5] [-]; 1 = the bundled set's penalty.

    Returns
    -------
    fastsim_panel.thermal.ThermalParams
        Pass as ``thermal_params=`` to ``simulate``.
    """
    import dataclasses

    from fastsim_panel import thermal
    from fastsim_panel.conditions import Conditions

    if not (0.0 < penalty_strength <= 1.5):
        raise ValueError(f"penalty_strength must lie in (0, 1.5], got {penalty_strength}")
    p = thermal.resolve_param_set(vehicle, Conditions(thermal=True))
    size = float(displacement_l) / REFERENCE_DISPLACEMENT_L
    a, b, tw = p.fc_temp_eff_offset, p.fc_temp_eff_slope_per_k, p.tstat_open_start_c
    k = float(penalty_strength)
    return dataclasses.replace(
        p, name=f"{p.name} x{size:.2f} size, k={k:.3f}",
        fc_thermal_mass_kj_per_k=p.fc_thermal_mass_kj_per_k * size,
        fc_diameter_m=p.fc_diameter_m * size ** (1.0 / 3.0),
        fc_temp_eff_offset=a + (1.0 - k) * b * tw, fc_temp_eff_slope_per_k=k * b)


#: Output fractions [-] at which the transmission-dependent map correction is defined
#: (a subset of FASTSim's map points; linear in between, constant beyond 1).
MAP_KNOTS_FRAC = (0.0, 0.015, 0.04, 0.10, 0.20, 0.40, 1.0)
#: Output fractions of the corrected map handed to the engine: FASTSim's points plus a dense
#: grid, so the engine's linear interpolation of efficiency follows the correction closely.
_MAP_FRAC = np.union1d(np.union1d([0.0, 0.005, 0.015, 0.04, 0.06, 0.10, 0.14, 0.20, 0.40, 0.60, 0.80, 1.0],
                                  np.linspace(0.0, 0.2, 41)), np.linspace(0.2, 1.0, 17))
#: Peak efficiency allowed after correction [-] (the best production spark-ignition engines
#: reach ~0.40-0.41 brake thermal efficiency).
MAP_PEAK_EFF_MAX = 0.45


def _hat_weights(x: np.ndarray, knots: Sequence[float] = MAP_KNOTS_FRAC) -> np.ndarray:
    """Weights of piecewise-linear interpolation on ``knots`` [shape (len(x), len(knots))]."""
    k = np.asarray(knots, float)
    x = np.clip(np.asarray(x, float), k[0], k[-1])
    j = np.clip(np.searchsorted(k, x, side="right") - 1, 0, len(k) - 2)
    u = (x - k[j]) / (k[j + 1] - k[j])
    w = np.zeros((len(x), len(k)))
    w[np.arange(len(x)), j] = 1.0 - u
    w[np.arange(len(x)), j + 1] += u
    return w


def transmission_map(vehicle: Vehicle, multipliers: float | Sequence[float]) -> Vehicle:
    """The vehicle with its engine map corrected for its transmission group.

    Report section 3.2 / Figure 17: the transmission (gear count, CVT) moves the engine's
    operating points, which FASTSim represents by transmission-dependent engine
    efficiency-vs-power curves "obtained empirically by relating FASTSim modeling results
    with real-world values".  Figure 17's curves are not available as numbers; here the
    correction is an efficiency multiplier ``m(x)`` of the output fraction ``x``, linear
    between :data:`MAP_KNOTS_FRAC`, fitted per transmission group
    (:func:`fit_transmission_maps`).  ``eff'(x) = eff(x) * m(x)``, scaled down if its peak
    exceeds :data:`MAP_PEAK_EFF_MAX`.

    Parameters
    ----------
    vehicle : Vehicle
    multipliers : float or sequence of float
        One multiplier [-] per knot, or one for all.
    """
    from fastsim_panel.vehicle import fc_eff_map

    frac0, eff0 = fc_eff_map(vehicle)
    m = np.broadcast_to(np.asarray(multipliers, float), (len(MAP_KNOTS_FRAC),))
    if not np.all(np.isfinite(m)) or np.any(m <= 0):
        raise ValueError(f"map multipliers must be positive, got {m}")
    frac = np.union1d(_MAP_FRAC, frac0)
    frac = frac[frac <= max(float(frac0[-1]), 1.0)]
    eff = np.interp(frac, frac0, eff0) * np.interp(frac, MAP_KNOTS_FRAC, m)
    peak = float(eff.max())
    if peak > MAP_PEAK_EFF_MAX:
        eff = eff * (MAP_PEAK_EFF_MAX / peak)
    return vehicle.replace(fc_eff_map=tuple(float(e) for e in eff),
                           fc_power_out_frac=tuple(float(f) for f in frac))


def map_features(vehicle: Vehicle, result, mask: np.ndarray | None = None,
                 fuel_kw: np.ndarray | None = None) -> np.ndarray:
    """Fuel per mile [gge/mi] of a run split onto the map-correction knots.

    With the map corrected by ``m(x)``, the fuel of each step becomes ``fuel_t / m(x_t)``;
    writing ``g = 1/m`` linear between the knots, the run's fuel per mile is
    ``sum_k g_k F_k`` with ``F_k = sum_t w_k(x_t) fuel_t / distance`` (``w_k`` the
    interpolation weights): linear in ``g``.

    Parameters
    ----------
    vehicle : Vehicle
        The vehicle of the run (its ``fc_max_power_kw`` [kW] gives the output fraction).
    result
        The run (``time_s`` [s], ``dist_m`` [m], ``fuel_kw`` [kW], ``fc_out_kw`` [kW]).
    mask : ndarray of bool, optional
        Steps to count (a bag); default all.
    fuel_kw : ndarray, optional
        Fuel power per step [kW] instead of ``result.fuel_kw`` (e.g. with the converter slip).

    Returns
    -------
    ndarray
        ``F_k`` per knot of :data:`MAP_KNOTS_FRAC` [gge/mi].
    """
    t = np.asarray(result.time_s, float)
    dt = np.diff(t, prepend=t[0])
    step_m = np.diff(np.asarray(result.dist_m, float), prepend=0.0)
    fuel = result.fuel_kw if fuel_kw is None else fuel_kw
    fuel_gge = np.asarray(fuel, float) * dt / units.S_PER_H / units.KWH_PER_GGE
    x = np.asarray(result.fc_out_kw, float) / vehicle.fc_max_power_kw
    if mask is None:
        mask = np.ones(len(t), bool)
    dist_mi = float(step_m[mask].sum()) / units.M_PER_MI
    return (_hat_weights(x[mask]) * fuel_gge[mask, None]).sum(axis=0) / dist_mi


def fit_transmission_maps(
    vehicles: Sequence[Vehicle], tests: "pd.DataFrame", smoothness: float = 0.003,
    min_rows: int = 40, progress: bool = False, trans_model: TransModel | None = None,
    friction_kw_per_l: float = 0.0, tc_slip: float = 0.0,
) -> dict[str, tuple[float, ...]]:
    """Engine-map multipliers per transmission group, fitted on the ``fit`` half.

    ``trans_model`` (default :data:`DEFAULT_TRANS_MODEL`): with a gear-count model every
    stepped transmission first gets the Vehicle-level model (``trans_num_gears``,
    :func:`gear_count`) and the multipliers are the *residual* per :func:`map_groups`; with
    GROUP_MAPS one map per :func:`trans_group` and no gear count.

    For every conventional ``fit`` vehicle the warm procedures (FTP bag 2 and bag 3, HWFET,
    US06: no cold start in them) are simulated once (base physics, plus the gear count), and their fuel is
    split onto the knots (:func:`map_features`).  Per group, ``g = 1/m`` minimises the
    squared relative fuel-consumption error ``sum (F g / y - 1)^2`` (``y`` the measured
    gge/mi) plus ``smoothness * n * sum (g_k+1 - g_k)^2`` (n = number of rows), a linear
    least-squares problem.  A group with fewer than ``min_rows`` rows gets the pooled fit.

    Parameters
    ----------
    vehicles : sequence of Vehicle
        The fleet (same order as ``tests``).
    tests : pandas.DataFrame
        :attr:`~fastsim_panel.epa.testcars.EpaFleet.tests` (measured values [mpgge]).
    smoothness : float
        Weight of the smoothness penalty [-].
    min_rows : int
        Fewest measured procedures for a group's own fit.
    progress : bool
        Show a tqdm progress bar.
    trans_model : TransModel, optional
        How the transmission is modelled.
    friction_kw_per_l : float
        Displacement friction (:func:`friction_vehicle`) [kW/L].
    tc_slip : float
        Torque-converter slip (:mod:`~fastsim_panel.epa.driveline`) of the vehicles with a
        converter [-].

    Returns
    -------
    dict
        group -> efficiency multipliers at :data:`MAP_KNOTS_FRAC` [-].
    """
    return _fit_maps(vehicles, tests, smoothness, min_rows, progress, trans_model, friction_kw_per_l,
                     (float(tc_slip),))[0][0]


def fit_tc_slip(
    vehicles: Sequence[Vehicle], tests: "pd.DataFrame", slips: Sequence[float] = DEFAULT_TC_SLIP_GRID,
    progress: bool = False, trans_model: TransModel | None = None, friction_kw_per_l: float = 0.0,
) -> tuple[float, dict[str, tuple[float, ...]]]:
    """Torque-converter slip and the transmission maps fitted together on the ``fit`` half.

    For each slip of ``slips`` the maps are fitted as :func:`fit_transmission_maps` does (the
    warm procedures' fuel with the slip of the vehicles with a converter); the slip whose
    maps leave the smallest sum of squared relative fuel errors wins.

    Parameters
    ----------
    vehicles : sequence of Vehicle
        The fleet (same order as ``tests``).
    tests : pandas.DataFrame
        :attr:`~fastsim_panel.epa.testcars.EpaFleet.tests` (measured values [mpgge]).
    slips : sequence of float
        Candidate slip fractions at stall [-] (default :data:`DEFAULT_TC_SLIP_GRID`).
    progress : bool
        Show a tqdm progress bar.
    trans_model : TransModel, optional
        How the transmission is modelled; default :data:`DEFAULT_TRANS_MODEL`.
    friction_kw_per_l : float
        Displacement friction of :func:`friction_vehicle` [kW/L]; 0 = none.

    Returns
    -------
    slip : float
        Slip at stall [-].
    maps : dict
        Its maps (:func:`fit_transmission_maps`).
    """
    fits = _fit_maps(vehicles, tests, 0.003, 40, progress, trans_model, friction_kw_per_l, tuple(slips))
    best = int(np.argmin([cost for _maps, cost in fits]))
    return float(slips[best]), fits[best][0]


def _fit_maps(vehicles, tests, smoothness, min_rows, progress, trans_model, friction_kw_per_l, slips):
    """Maps and their cost (sum of squared relative errors of the groups' fits) per slip."""
    from tqdm import tqdm

    from fastsim_panel.engine import simulate
    from fastsim_panel.epa.driveline import has_torque_converter, torque_converter_fuel_kw

    trans_model = DEFAULT_TRANS_MODEL if trans_model is None else TransModel(trans_model)
    cycles = load_procedure_cycles()
    t = tests.reset_index(drop=True)
    feats: list[list[np.ndarray]] = [[] for _ in slips]
    ys, groups = [], []
    sel = np.flatnonzero(((t["split"] == "fit") & (t["powertrain"] == Powertrain.CONV.value)).to_numpy())

    def add(veh, res, mask, meas, grp, tc):
        for j, s in enumerate(slips):
            fuel = torque_converter_fuel_kw(res.speed_mps, res.fuel_kw, res.fc_out_kw, s if tc else 0.0)
            feats[j].append(map_features(veh, res, mask, fuel_kw=fuel))
        ys.append(1.0 / meas)
        groups.append(grp)

    for i in tqdm(sel, desc="transmission-map fit", disable=not progress, leave=False):
        veh, row = vehicles[i], t.loc[i]
        grp = map_group(trans_model, row["trans_group"])
        tc = has_torque_converter(row.get("trans_code", ""))
        if trans_model is not TransModel.GROUP_MAPS:
            veh = veh.replace(trans_num_gears=gear_count(row["trans_group"], row["gears"]))
        veh = friction_vehicle(veh, row["displacement_l"], friction_kw_per_l)
        if any(math.isfinite(row[c]) for c in ("meas_bag2", "meas_bag3")):
            res = simulate(veh, cycles.ftp75)
            win = ftp_bag_windows(res.time_s, cycles.udds_end_s)
            for col, m in (("meas_bag2", win[1]), ("meas_bag3", win[2])):
                if math.isfinite(row[col]):
                    add(veh, res, m, row[col], grp, tc)
        for col, cyc in (("meas_hwfet", cycles.hwfet), ("meas_us06", cycles.us06)):
            if math.isfinite(row[col]):
                add(veh, simulate(veh, cyc), None, row[col], grp, tc)
    if not ys:
        raise ValueError("no conventional 'fit' vehicle with a warm measured procedure")
    y_all, g_all = np.array(ys), np.array(groups)
    nk = len(MAP_KNOTS_FRAC)
    diff = np.diff(np.eye(nk), axis=0)
    out = []
    for j in range(len(slips)):
        f_all = np.array(feats[j])

        def solve(mask: np.ndarray, f_all: np.ndarray = f_all) -> tuple[tuple[float, ...], float]:
            a = f_all[mask] / y_all[mask, None]
            n = int(mask.sum())
            lhs = np.vstack([a, math.sqrt(smoothness * n) * diff])
            rhs = np.r_[np.ones(n), np.zeros(nk - 1)]
            g, *_ = np.linalg.lstsq(lhs, rhs, rcond=None)
            if np.any(g <= 0):
                raise ValueError(f"map fit gave non-positive fuel multipliers {g}; increase smoothness")
            return tuple(float(v) for v in 1.0 / g), float(np.sum((a @ g - 1.0) ** 2))

        pooled = solve(np.ones(len(y_all), bool))
        maps, cost = {}, 0.0
        for grp in map_groups(trans_model):
            m = g_all == grp
            if not m.any():
                maps[grp] = pooled[0]
                continue
            fit = solve(m) if m.sum() >= min_rows else pooled
            maps[grp] = fit[0]
            g = 1.0 / np.asarray(fit[0])
            cost += float(np.sum((f_all[m] / y_all[m, None] @ g - 1.0) ** 2))
        out.append((maps, cost))
    return out


def fit_cold_start_strength(
    vehicles: Sequence[Vehicle], tests: "pd.DataFrame", cell_temp_c: float = FTP_CELL_TEMP_C,
    cycles: ProcedureCycles | None = None, max_vehicles: int = 150,
    trans_maps: dict[str, Sequence[float]] | None = None, progress: bool = False,
    trans_model: TransModel | None = None, friction_kw_per_l: float = 0.0,
    cold_losses: tuple[float, float] | None = None, tc_slip: float = 0.0,
) -> tuple[float, float]:
    """Fleet-wide eq. 20 penalty strength ``k`` from the ``fit`` half's bag 3 / bag 1 ratio.

    Finds ``k`` (bisection, monotone: a larger ``k`` means a larger cold loss) such that the
    median modelled bag 3 / bag 1 fuel-economy ratio of the conventional ``fit`` vehicles,
    each with its displacement (:func:`engine_thermal_params`), equals their measured median.
    At most ``max_vehicles`` evenly spaced vehicles are simulated per trial, with their
    transmission model when ``trans_maps`` is given (as EXTENDED runs them,
    :func:`extended_vehicle` with ``trans_model``, default :data:`DEFAULT_TRANS_MODEL`).

    Parameters
    ----------
    vehicles : sequence of Vehicle
        The fleet (same order as ``tests``).
    tests : pandas.DataFrame
        :attr:`~fastsim_panel.epa.testcars.EpaFleet.tests` (measured bags [mpgge]).
    cell_temp_c : float
        Test-cell and soak temperature [degC].
    cycles : ProcedureCycles, optional
        Loaded cycles; loaded when ``None``.
    max_vehicles : int
        Most vehicles simulated per trial.
    trans_maps : dict, optional
        Map key -> efficiency multipliers [-]; ``None`` = base maps.
    progress : bool
        Show tqdm progress bars.
    trans_model : TransModel, optional
        How the transmission is modelled.
    friction_kw_per_l : float
        Displacement friction of :func:`friction_vehicle` [kW/L].
    cold_losses : (float, float), optional
        ``(engine_kw_per_l, drivetrain)`` amplitudes of :class:`~fastsim_panel.epa.ftp.ColdLosses`
        run on top of eq. 20 (each vehicle with its displacement); ``None`` = none.
    tc_slip : float
        Torque-converter slip of the vehicles with a converter [-] (:mod:`~fastsim_panel.epa.driveline`).

    Returns
    -------
    k : float
        Penalty strength [-].
    measured_median : float
        The target: measured median bag 3 / bag 1 ratio of those vehicles [-].
    """
    from tqdm import tqdm

    cycles = load_procedure_cycles() if cycles is None else cycles
    trans_model = DEFAULT_TRANS_MODEL if trans_model is None else TransModel(trans_model)
    t = tests.reset_index(drop=True)
    ok = ((t["split"] == "fit") & (t["powertrain"] == Powertrain.CONV.value)
          & np.isfinite(t["meas_bag1"]) & np.isfinite(t["meas_bag3"]))
    idx = np.flatnonzero(ok.to_numpy())
    if len(idx) == 0:
        raise ValueError("no conventional 'fit' vehicle with measured bags 1 and 3")
    idx = idx[np.linspace(0, len(idx) - 1, min(max_vehicles, len(idx))).round().astype(int)]
    target = float(np.median(t.loc[idx, "meas_bag3"] / t.loc[idx, "meas_bag1"]))

    fleet = {i: (extended_vehicle(vehicles[i], t.loc[i, "trans_group"], t.loc[i, "gears"], trans_maps, trans_model,
                                  t.loc[i, "displacement_l"], friction_kw_per_l)
                 if trans_maps is not None else vehicles[i]) for i in idx}

    def median_ratio(k: float) -> float:
        ratios = []
        for i in tqdm(idx, desc=f"cold-start fit k={k:.3f}", disable=not progress, leave=False):
            p = engine_thermal_params(vehicles[i], t.loc[i, "displacement_l"], k)
            cl = (None if cold_losses is None
                  else ColdLosses(float(cold_losses[0]), float(cold_losses[1]), float(t.loc[i, "displacement_l"])))
            ftp = run_ftp75(fleet[i], cycles, thermal=True, ambient_temp_c=cell_temp_c,
                            init_temp_c=cell_temp_c, thermal_params=p, cold_losses=cl,
                            tc_slip=_vehicle_slip(t.loc[i], tc_slip))
            ratios.append(ftp.hot_over_cold)
        return float(np.median(ratios))

    lo, hi = 0.05, 1.5
    for _ in range(8):  # 8 halvings: k within 0.006 (ratio within ~0.002)
        mid = 0.5 * (lo + hi)
        if median_ratio(mid) > target:
            hi = mid
        else:
            lo = mid
    return 0.5 * (lo + hi), target


#: Heater blower in defrost mode during the 20 degF FTP [kW, electrical, through the
#: alternator]: 40 CFR 1066.710 runs the test with the heater and defroster on; a blower
#: at its high setting draws ~20 A at 14 V (~0.3 kW).  Applied to every thermal variant.
DEFROST_BLOWER_KW = 0.3
#: EXTENDED's cold-loss amplitudes (:class:`~fastsim_panel.epa.ftp.ColdLosses`: oil-viscosity
#: engine friction [kW of fuel per L at idle speed], cold drivetrain / tyres [-]), fitted with
#: :func:`fit_cold_model` on the ``fit`` half (python benchmarks/fleet_validation.py).  With the
#: sump oil lagging 900 s the non-negative fit puts the whole cold loss on the drivetrain term
#: (engine friction 0): on these tests the two terms decay nearly alike and their split is not
#: well determined (docs/fleet_research.md, section 6).
DEFAULT_COLD_ENGINE_KW_PER_L = 0.0
DEFAULT_COLD_DRIVETRAIN = 0.3298


#: EXTENDED's cold-loss amplitudes for hybrids (engine friction [kW/L], drivetrain [-]), fitted
#: with :func:`fit_hybrid_cold_losses` on the ``fit`` half's hybrid FTPs at 22 degC and 20 degF
#: (python benchmarks/fleet_validation.py).  Both terms scale with the *engine's* running time
#: and shaft power (:func:`~fastsim_panel.thermal.cold_losses.cold_loss_terms`); in a hybrid the
#: engine is off for much of the cold bag 1, part of its shaft power charges the battery rather
#: than turning the cold transaxle, and a power-split transaxle has no torque converter and no
#: clutch packs, so the conventional vehicles' amplitudes (fitted on their 20 degF bags) do not
#: carry over: with them the hybrids' 22 degC FTP came out ~4 % too high on the fit half.
DEFAULT_HEV_COLD_ENGINE_KW_PER_L = 0.0
DEFAULT_HEV_COLD_DRIVETRAIN = 0.2402


def fit_hybrid_cold_losses(
    vehicles: Sequence[Vehicle], tests: "pd.DataFrame", cold_start_strength: float,
    cell_temp_c: float = FTP_CELL_TEMP_C, cycles: ProcedureCycles | None = None,
) -> tuple[float, float]:
    """Cold-loss amplitudes ``(engine_kw_per_l, drivetrain)`` of the hybrids, from the ``fit``
    half's hybrid FTPs at the cell temperature and at 20 degF.

    A hybrid's bags trade battery charge with each other (EPA corrects only the whole test
    for the net charge), so the weighted FTP is fitted, not the bags: its fuel per mile
    ``FC = 0.43 (F1 + F2) / (D1 + D2) + 0.57 (F3 + F2) / (D3 + D2)``
    (:func:`~fastsim_panel.epa.ftp.ftp_weighted_fe`) is linear in the bag fuel and hence in
    the amplitudes (:func:`~fastsim_panel.epa.ftp.ftp75_cold_terms`), so ``(f, a) >= 0``
    minimise ``sum (FC_model / FC_measured - 1)^2`` over both FTPs (non-negative least
    squares).  Every hybrid runs as EXTENDED runs it: base vehicle, thermal set resized to
    its displacement with eq. 20 strength ``cold_start_strength``
    (:func:`engine_thermal_params`), 20 degF with :func:`cold_ftp_conditions`.

    Parameters
    ----------
    vehicles : sequence of Vehicle
        The fleet (same order as ``tests``).
    tests : pandas.DataFrame
        :attr:`~fastsim_panel.epa.testcars.EpaFleet.tests` (measured values [mpgge]).
    cold_start_strength : float
        Eq. 20 penalty strength ``k`` [-].
    cell_temp_c : float
        Test-cell and soak temperature of the 22 degC FTP [degC].
    cycles : ProcedureCycles, optional
        Loaded cycles; loaded when ``None``.

    Returns
    -------
    engine_kw_per_l : float
        Oil-viscosity engine friction amplitude [kW/L].
    drivetrain : float
        Cold drivetrain / tyre amplitude [-].

    Raises
    ------
    ValueError
        When no hybrid ``fit`` vehicle has a measured FTP.
    """
    from scipy.optimize import nnls

    cycles = load_procedure_cycles() if cycles is None else cycles
    t = tests.reset_index(drop=True)
    hev = (t["split"] == "fit") & (t["powertrain"] == Powertrain.HEV.value)
    runs = []
    for col, cond_of in (("meas_ftp", lambda p: dict(thermal=True, ambient_temp_c=cell_temp_c,
                                                        init_temp_c=cell_temp_c, thermal_params=p)),
                         ("meas_cold_ftp", cold_ftp_conditions)):
        if col in t.columns:
            runs += [(i, col, cond_of) for i in np.flatnonzero((hev & np.isfinite(t[col].astype(float))).to_numpy())]
    if not runs:
        raise ValueError("no hybrid 'fit' vehicle with a measured FTP")

    a_rows, b_rows = [], []
    for i, col, cond_of in runs:
        row = t.loc[i]
        p = engine_thermal_params(vehicles[i], row["displacement_l"], cold_start_strength)
        base, eng, drv = ftp75_cold_terms(vehicles[i], cycles, float(row["displacement_l"]), **cond_of(p))
        meas_kwh_per_mi = units.KWH_PER_GGE / float(row[col])
        d = base.bag_dist_mi
        a_rows.append((ftp_weighted_fuel_per_mi(eng, d) / meas_kwh_per_mi, ftp_weighted_fuel_per_mi(drv, d) / meas_kwh_per_mi))
        b_rows.append(1.0 - ftp_weighted_fuel_per_mi(base.bag_fuel_kwh, d) / meas_kwh_per_mi)
    x, _ = nnls(np.array(a_rows), np.array(b_rows))
    return float(x[0]), float(x[1])


def _vehicle_slip(row, tc_slip: float) -> float:
    """``tc_slip`` for a tests row whose transmission has a torque converter, else 0."""
    from fastsim_panel.epa.driveline import has_torque_converter

    return float(tc_slip) if tc_slip and has_torque_converter(row.get("trans_code", "")) else 0.0


def cold_ftp_conditions(thermal_params=None, blower_kw: float = DEFROST_BLOWER_KW) -> dict:
    """``simulate`` conditions of the 20 degF FTP (40 CFR 86.230 / 1066.710): soak and cell at
    :data:`~fastsim_panel.epa.ftp.COLD_FTP_TEMP_C`, thermal model on (cabin heater), the
    defroster blower's electrical load ``blower_kw`` [kW].

    Parameters
    ----------
    thermal_params : ThermalParams, optional
        The thermal set (:func:`engine_thermal_params`); ``None`` = the vehicle class's
        bundled set.
    blower_kw : float
        Electrical auxiliary load of the defroster blower [kW].

    Returns
    -------
    dict
        Keyword arguments of :func:`fastsim_panel.engine.simulate`.
    """
    return dict(thermal=True, ambient_temp_c=COLD_FTP_TEMP_C, init_temp_c=COLD_FTP_TEMP_C,
                thermal_params=thermal_params, aux_kw=float(blower_kw))


def fit_cold_losses(
    vehicles: Sequence[Vehicle], tests: "pd.DataFrame", trans_maps: dict[str, Sequence[float]],
    cold_start_strength: float, trans_model: TransModel | None = None, friction_kw_per_l: float = 0.0,
    cycles: ProcedureCycles | None = None, tc_slip: float = 0.0,
) -> tuple[float, float]:
    """Cold-loss amplitudes ``(engine_kw_per_l, drivetrain)`` from the ``fit`` half's 20 degF FTPs.

    Every conventional ``fit`` vehicle with measured 20 degF bags is run as EXTENDED runs it
    (:func:`cold_ftp_conditions`, eq. 20 strength ``cold_start_strength``); its bag fuel is
    ``F + f E + a D`` (:func:`~fastsim_panel.epa.ftp.ftp75_cold_terms`), linear in the
    amplitudes, so ``(f, a) >= 0`` minimise the squared relative bag fuel error
    ``sum ((F + f E + a D) / M - 1)^2`` (non-negative least squares, bags 1-3 alike).

    Parameters
    ----------
    vehicles : sequence of Vehicle
        The fleet (same order as ``tests``).
    tests : pandas.DataFrame
        :attr:`~fastsim_panel.epa.testcars.EpaFleet.tests` (measured values [mpgge]).
    trans_maps : dict
        Map key (:func:`map_groups`) -> engine-map efficiency multipliers [-]
        (:func:`fit_transmission_maps`).
    cold_start_strength : float
        Eq. 20 penalty strength ``k`` [-] (:func:`fit_cold_start_strength`).
    trans_model : TransModel, optional
        How the transmission is modelled; default :data:`DEFAULT_TRANS_MODEL`.
    friction_kw_per_l : float
        Displacement friction of :func:`friction_vehicle` [kW/L]; 0 = none.
    cycles : ProcedureCycles, optional
        Loaded cycles; loaded when ``None``.
    tc_slip : float
        Torque-converter slip of the vehicles with a converter [-] (:mod:`~fastsim_panel.epa.driveline`).

    Returns
    -------
    engine_kw_per_l : float
        Oil-viscosity engine friction amplitude [kW/L].
    drivetrain : float
        Cold drivetrain / tyre amplitude [-].
    """
    from scipy.optimize import nnls

    cycles = load_procedure_cycles() if cycles is None else cycles
    trans_model = DEFAULT_TRANS_MODEL if trans_model is None else TransModel(trans_model)
    t = tests.reset_index(drop=True)
    cols = ("meas_cold_bag1", "meas_cold_bag2", "meas_cold_bag3")
    if not set(cols) <= set(t.columns):
        raise ValueError("no 20 degF FTP bags in the tests")
    ok = (t["split"] == "fit") & (t["powertrain"] == Powertrain.CONV.value)
    for c in cols:
        ok &= np.isfinite(t[c].astype(float))
    idx = np.flatnonzero(ok.to_numpy())
    if len(idx) == 0:
        raise ValueError("no conventional 'fit' vehicle with measured 20 degF bags")
    a_rows, b_rows = [], []
    for i in idx:
        row = t.loc[i]
        v = extended_vehicle(vehicles[i], row["trans_group"], row["gears"], trans_maps, trans_model,
                             row["displacement_l"], friction_kw_per_l)
        p = engine_thermal_params(vehicles[i], row["displacement_l"], cold_start_strength)
        base, eng, drv = ftp75_cold_terms(v, cycles, float(row["displacement_l"]),
                                          tc_slip=_vehicle_slip(row, tc_slip), **cold_ftp_conditions(p))
        for b, c in enumerate(cols):
            meas_kwh = base.bag_dist_mi[b] / float(row[c]) * units.KWH_PER_GGE
            a_rows.append((eng[b] / meas_kwh, drv[b] / meas_kwh))
            b_rows.append(1.0 - base.bag_fuel_kwh[b] / meas_kwh)
    x, _ = nnls(np.array(a_rows), np.array(b_rows))
    return float(x[0]), float(x[1])


def fit_cold_model(
    vehicles: Sequence[Vehicle], tests: "pd.DataFrame", trans_maps: dict[str, Sequence[float]],
    trans_model: TransModel | None = None, friction_kw_per_l: float = 0.0,
    cell_temp_c: float = FTP_CELL_TEMP_C, cycles: ProcedureCycles | None = None,
    rounds: int = 6, progress: bool = False, tc_slip: float = 0.0,
) -> tuple[float, tuple[float, float], float]:
    """Eq. 20 strength and cold-loss amplitudes fitted together on the ``fit`` half.

    Alternates :func:`fit_cold_start_strength` (22 degC bag 3 / bag 1 median, with the cold
    losses on) and :func:`fit_cold_losses` (20 degF bags, with that strength), from no cold
    losses, until the strength moves by less than 0.01 and the amplitudes by less than 2 %
    (at most ``rounds`` times), then refits the strength with the final amplitudes.  Without
    20 degF tests only the strength is fitted.

    Parameters
    ----------
    vehicles : sequence of Vehicle
        The fleet (same order as ``tests``).
    tests : pandas.DataFrame
        :attr:`~fastsim_panel.epa.testcars.EpaFleet.tests` (measured values [mpgge]).
    trans_maps : dict
        Map key (:func:`map_groups`) -> engine-map efficiency multipliers [-]
        (:func:`fit_transmission_maps`).
    trans_model : TransModel, optional
        How the transmission is modelled; default :data:`DEFAULT_TRANS_MODEL`.
    friction_kw_per_l : float
        Displacement friction of :func:`friction_vehicle` [kW/L]; 0 = none.
    cell_temp_c : float
        Test-cell and soak temperature of the 22 degC FTP [degC].
    cycles : ProcedureCycles, optional
        Loaded cycles; loaded when ``None``.
    rounds : int
        Most alternations of the two fits.
    progress : bool
        Show tqdm progress bars.
    tc_slip : float
        Torque-converter slip of the vehicles with a converter [-] (:mod:`~fastsim_panel.epa.driveline`).

    Returns
    -------
    k : float
        Eq. 20 strength [-].
    amplitudes : (float, float)
        ``(engine_kw_per_l, drivetrain)``.
    measured_median : float
        Measured median bag 3 / bag 1 ratio of the strength fit [-].
    """
    cycles = load_procedure_cycles() if cycles is None else cycles
    amps: tuple[float, float] = (0.0, 0.0)
    k = target = math.nan
    has_cold = "meas_cold_bag1" in tests.columns and bool(
        ((tests["split"] == "fit") & np.isfinite(tests["meas_cold_bag1"].astype(float))).any())
    for r in range(max(1, int(rounds))):
        k_new, target = fit_cold_start_strength(vehicles, tests, cell_temp_c, cycles, trans_maps=trans_maps,
                                                progress=progress, trans_model=trans_model,
                                                friction_kw_per_l=friction_kw_per_l,
                                                cold_losses=amps if r else None, tc_slip=tc_slip)
        if not has_cold:
            return k_new, amps, target
        amps_new = fit_cold_losses(vehicles, tests, trans_maps, k_new, trans_model, friction_kw_per_l, cycles,
                                   tc_slip)
        done = (math.isfinite(k) and abs(k_new - k) < 0.01
                and all(abs(x - y) <= 0.02 * max(abs(y), 1e-9) for x, y in zip(amps_new, amps, strict=True)))
        k, amps = k_new, amps_new
        if done:
            break
    # the strength that goes with the final amplitudes
    k, target = fit_cold_start_strength(vehicles, tests, cell_temp_c, cycles, trans_maps=trans_maps,
                                        progress=progress, trans_model=trans_model,
                                        friction_kw_per_l=friction_kw_per_l, cold_losses=amps,
                                        tc_slip=tc_slip)
    return k, amps, target


#: AC coefficient of performance of EXTENDED physics on the SC03 (:func:`fit_sc03_ac_cop` on the
#: ``fit`` half's conventional SC03 tests of the bundled 2022 list, run as EPA runs them --
#: :func:`sc03_mpgge`: preconditioning, key-off soak under the sun, hot-start SC03 -- python
#: benchmarks/fleet_validation.py).  The thermal sets' default is 2.0.
DEFAULT_SC03_AC_COP = 1.7405


#: Preconditioning drive of the SC03 sequence [s]: the UDDS's first 505 s (bag-1 trace), one
#: of the preconditioning drives 40 CFR 1066.835 / 86.160 allow, driven with the AC on.
SC03_PRECONDITION_S = 505.0
#: Key-off soak between the preconditioning drive and the SC03 [s] (40 CFR 1066.835:
#: 10 minutes, engine off, solar load on, AC off).
SC03_SOAK_S = 600.0


def sc03_sequence(cycles: ProcedureCycles | None = None) -> "Cycle":
    """The SC03 as EPA runs it: preconditioning drive, 10-minute key-off soak, SC03.

    Windows (end times of ``time_s``): preconditioning (0, :data:`SC03_PRECONDITION_S`],
    soak (505, 1105], SC03 (1105, end] (:func:`sc03_windows`).

    Parameters
    ----------
    cycles : ProcedureCycles, optional
        Loaded cycles (``udds`` and ``sc03``); loaded when ``None``.

    Returns
    -------
    Cycle
        The schedule (time [s], speed [m/s]).
    """
    from fastsim_panel.cycle import clip, concat

    cycles = load_procedure_cycles() if cycles is None else cycles
    return concat([clip(cycles.udds, 0.0, SC03_PRECONDITION_S), cycles.sc03], soak_s=SC03_SOAK_S,
                  name="sc03_sequence")


def sc03_windows(time_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Soak and SC03 masks of :func:`sc03_sequence`'s steps (step i = interval ending at ``time_s[i]``).

    Parameters
    ----------
    time_s : ndarray
        Time of the sequence's steps [s].

    Returns
    -------
    soak, test : ndarray of bool
        Steps of the key-off soak and of the SC03 proper.
    """
    t = np.asarray(time_s, float)
    end = SC03_PRECONDITION_S + SC03_SOAK_S
    soak = (t > SC03_PRECONDITION_S + 1e-9) & (t <= end + 1e-9)
    return soak, t > end + 1e-9


def sc03_cabin(vehicle: Vehicle, thermal_params, speed_mps: np.ndarray, time_s: np.ndarray,
               ac: bool = True, ac_cop: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Cabin temperature and AC load over :func:`sc03_sequence`: the cabin model of
    :mod:`fastsim_panel.thermal` in the 35 degC, 850 W/m2 cell, soaked at the cell
    temperature before the preconditioning drive, AC on while driving and off during the
    key-off soak (the cabin heats under the sun), then on again for the SC03.

    The AC's cooling does not depend on the engine's state (:func:`~fastsim_panel.thermal.network.hvac_request`),
    so the cabin is advanced on its own (``thermal_demand`` / ``thermal_update`` with no
    engine power) and its AC load goes to the kernel as an auxiliary load.

    Parameters
    ----------
    vehicle : Vehicle
        The vehicle (powertrain of the thermal architecture).
    thermal_params : ThermalParams
        The run's thermal set.
    speed_mps, time_s : ndarray
        Speed [m/s] and time [s] of the sequence's steps (constant step).
    ac : bool
        AC on while driving (``False``: cabin floats all the time, no load).
    ac_cop : float, optional
        AC coefficient of performance [-]; default the set's.

    Returns
    -------
    cabin_temp_c : ndarray
        Cabin temperature at the end of each step [degC].
    ac_kw : ndarray
        AC (compressor) load of each step [kW], zero in the soak.
    """
    import dataclasses

    from fastsim_panel import thermal
    from fastsim_panel.conditions import Conditions
    from fastsim_panel.epa.ftp import SC03_CELL_TEMP_C, SC03_SOLAR_W_PER_M2
    from fastsim_panel.thermal.layout import CABIN_TEMP_C

    p = dataclasses.replace(thermal_params, hvac_enabled=1.0 if ac else 0.0,
                            ac_cop=thermal_params.ac_cop if ac_cop is None else float(ac_cop))
    off = dataclasses.replace(p, hvac_enabled=0.0)
    cond = dict(thermal=True, ambient_temp_c=SC03_CELL_TEMP_C, init_temp_c=SC03_CELL_TEMP_C,
                solar_w_per_m2=SC03_SOLAR_W_PER_M2)
    par_on = thermal.pack_params(vehicle, Conditions(thermal_params=p, **cond))
    par_off = thermal.pack_params(vehicle, Conditions(thermal_params=off, **cond))
    state = thermal.initial_state(vehicle, Conditions(thermal_params=p, **cond))
    t = np.asarray(time_s, float)
    v = np.asarray(speed_mps, float)
    soak, _ = sc03_windows(t)
    n = len(t)
    cab = np.empty(n)
    ac_kw = np.zeros(n)
    cab[0] = state[CABIN_TEMP_C]
    amb = float(SC03_CELL_TEMP_C)
    for i in range(1, n):
        par = par_off if soak[i] else par_on
        dt = float(t[i] - t[i - 1])
        _f, ac_kw[i] = thermal.thermal_demand(state, par, dt, float(v[i - 1]), amb)
        thermal.thermal_update(state, par, dt, float(v[i]), amb, 0.0, 0.0, 0.0, 0.0, 0.0)
        cab[i] = state[CABIN_TEMP_C]
    return cab, ac_kw


def sc03_conditions(vehicle: Vehicle, thermal_params=None, ac: bool = True, ac_cop: float | None = None,
                    cycles: ProcedureCycles | None = None) -> dict:
    """``simulate`` conditions of :func:`sc03_sequence` (40 CFR 1066.835): 35 degC cell,
    850 W/m2 solar load, the vehicle soaked at the cell temperature before the
    preconditioning drive (engine, catalyst and cabin at 35 degC), the AC load of
    :func:`sc03_cabin` (cabin heated during the 10-minute soak) as ``aux_kw`` and the kernel's
    own HVAC off (the cabin is :func:`sc03_cabin`'s).  The engine warms on the preconditioning
    drive; the key-off soak is applied by :func:`sc03_mpgge`.

    Parameters
    ----------
    vehicle : Vehicle
        The vehicle (its class picks the default thermal set).
    thermal_params : ThermalParams, optional
        The thermal set (default the vehicle class's bundled set).
    ac : bool
        Air conditioning on.
    ac_cop : float, optional
        AC coefficient of performance [-]; default the set's.
    cycles : ProcedureCycles, optional
        Loaded cycles; loaded when ``None``.

    Returns
    -------
    dict
        Keyword arguments of :func:`fastsim_panel.engine.simulate` for :func:`sc03_sequence`.
    """
    import dataclasses

    from fastsim_panel import thermal
    from fastsim_panel.conditions import Conditions
    from fastsim_panel.epa.ftp import SC03_CELL_TEMP_C, SC03_SOLAR_W_PER_M2

    p = thermal_params if thermal_params is not None else thermal.resolve_param_set(vehicle, Conditions(thermal=True))
    seq = sc03_sequence(cycles)
    _cab, ac_kw = sc03_cabin(vehicle, p, seq.speed_mps, seq.time_s, ac=ac, ac_cop=ac_cop)
    return dict(thermal=True, ambient_temp_c=SC03_CELL_TEMP_C, init_temp_c=SC03_CELL_TEMP_C,
                solar_w_per_m2=SC03_SOLAR_W_PER_M2, aux_kw=ac_kw,
                thermal_params=dataclasses.replace(p, hvac_enabled=0.0))


def sc03_mpgge(vehicle: Vehicle, cycles: ProcedureCycles | None = None, cold_losses: ColdLosses | None = None,
               thermal_params=None, ac: bool = True, ac_cop: float | None = None) -> tuple[float, float]:
    """Fuel economy of the SC03 run as EPA runs it (:func:`sc03_sequence`,
    :func:`sc03_conditions`) [mpgge] and its trace miss [m/s].

    The kernel drives the whole sequence; the soak is then made key-off as on the FTP
    (:func:`~fastsim_panel.epa.ftp.key_off_fuel_kw`: engine off, no fuel, no heat, engine and
    catalyst cooling in the 35 degC cell), so the SC03 starts with the engine hot from the
    preconditioning drive less what it lost in 10 minutes, and the cabin as hot as the sun
    made it.  Only the SC03 window's fuel and distance count; ``cold_losses`` are added over
    the whole sequence (drivetrain soaked at 35 degC, warming on the preconditioning drive).

    Parameters
    ----------
    vehicle : Vehicle
        The vehicle.
    cycles : ProcedureCycles, optional
        Loaded cycles; loaded when ``None``.
    cold_losses : ColdLosses, optional
        Cold-loss amplitudes; ``None`` = none.
    thermal_params : ThermalParams, optional
        The thermal set (default the vehicle class's).
    ac : bool
        AC on (``False``: the ``sc03_no_ac`` variant).
    ac_cop : float, optional
        AC coefficient of performance [-].

    Returns
    -------
    mpgge : float
        SC03 fuel economy [mpgge] (NaN without fuel).
    trace_miss_mps : float
        Largest shortfall of achieved vs target speed over the sequence [m/s].
    """
    from fastsim_panel.engine import simulate
    from fastsim_panel.thermal.cold_losses import cold_loss_terms

    cycles = load_procedure_cycles() if cycles is None else cycles
    cond = sc03_conditions(vehicle, thermal_params, ac=ac, ac_cop=ac_cop, cycles=cycles)
    r = simulate(vehicle, sc03_sequence(cycles), **cond)
    miss = float(r.summary.get("trace_miss_mps") or 0.0)
    trace = key_off_trace(vehicle, r, SC03_PRECONDITION_S, **cond)
    fuel_kw = np.asarray(trace.fuel_kw, float)
    if cold_losses is not None and any((cold_losses.engine_kw_per_l, cold_losses.drivetrain)):
        eng, drv = cold_loss_terms(r.speed_mps, r.dist_m, np.asarray(trace.oil_temp_c, float), fuel_kw,
                                   r.fc_out_kw, cold_losses.displacement_l, float(cond["init_temp_c"]))
        fuel_kw = fuel_kw + cold_losses.engine_kw_per_l * eng + cold_losses.drivetrain * drv
    t = np.asarray(r.time_s, float)
    _soak, test = sc03_windows(t)
    dt = np.diff(t, prepend=t[0])
    fuel_kwh = float(np.sum(fuel_kw[test] * dt[test])) / 3600.0
    d = np.asarray(r.dist_m, float)
    i_start = int(np.argmax(test)) - 1
    miles = float(d[-1] - d[i_start]) / units.M_PER_MI
    return (miles / (fuel_kwh / units.KWH_PER_GGE) if fuel_kwh > 0 else math.nan), miss


def fit_sc03_ac_cop(
    vehicles: Sequence[Vehicle], tests: "pd.DataFrame", trans_maps: dict[str, Sequence[float]],
    cold_start_strength: float, trans_model: TransModel | None = None, friction_kw_per_l: float = 0.0,
    cycles: ProcedureCycles | None = None, cold_losses: tuple[float, float] | None = None,
) -> float:
    """Fleet-wide AC COP that zeroes the median SC03 fuel-consumption error of the
    conventional ``fit`` vehicles run as EXTENDED physics runs them (bisection on
    ``log COP`` in [0.5, 6]; a larger COP means less AC fuel), with the cold losses
    ``(engine_kw_per_l, drivetrain)`` of :class:`~fastsim_panel.epa.ftp.ColdLosses` when given.

    The SC03 runs as EPA runs it (:func:`sc03_mpgge`, 40 CFR 1066.835): preconditioning
    drive and 10-minute key-off soak under the sun in the 35 degC, 850 W/m2 cell, then the
    SC03 with the AC on.

    Parameters
    ----------
    vehicles : sequence of Vehicle
        The fleet (same order as ``tests``).
    tests : pandas.DataFrame
        :attr:`~fastsim_panel.epa.testcars.EpaFleet.tests` (measured values [mpgge]).
    trans_maps : dict
        Map key (:func:`map_groups`) -> engine-map efficiency multipliers [-]
        (:func:`fit_transmission_maps`).
    cold_start_strength : float
        Eq. 20 penalty strength ``k`` [-] of the thermal sets (:func:`engine_thermal_params`).
    trans_model : TransModel, optional
        How the transmission is modelled; default :data:`DEFAULT_TRANS_MODEL`.
    friction_kw_per_l : float
        Displacement friction of :func:`friction_vehicle` [kW/L]; 0 = none.
    cycles : ProcedureCycles, optional
        Loaded cycles; loaded when ``None``.
    cold_losses : (float, float), optional
        ``(engine_kw_per_l, drivetrain)`` cold-loss amplitudes [kW/L], [-]; ``None`` or
        zeros = none.

    Returns
    -------
    float
        AC coefficient of performance [-].
    """
    cycles = load_procedure_cycles() if cycles is None else cycles
    trans_model = DEFAULT_TRANS_MODEL if trans_model is None else TransModel(trans_model)
    t = tests.reset_index(drop=True)
    if "meas_sc03" not in t.columns:
        raise ValueError("no SC03 measurements (build the fleet with sc03=True)")
    idx = np.flatnonzero(((t["split"] == "fit") & (t["powertrain"] == Powertrain.CONV.value)
                          & np.isfinite(t["meas_sc03"].astype(float))).to_numpy())
    if len(idx) == 0:
        raise ValueError("no conventional 'fit' vehicle with a measured SC03")
    runs = []
    for i in idx:
        row = t.loc[i]
        v = extended_vehicle(vehicles[i], row["trans_group"], row["gears"], trans_maps, trans_model,
                             row["displacement_l"], friction_kw_per_l)
        cl = (None if cold_losses is None or not any(cold_losses)
              else ColdLosses(float(cold_losses[0]), float(cold_losses[1]), float(row["displacement_l"])))
        runs.append((v, engine_thermal_params(vehicles[i], row["displacement_l"], cold_start_strength),
                     float(row["meas_sc03"]), cl))

    def median_error(cop: float) -> float:
        errs = []
        for v, p, meas, cl in runs:
            mpg, _miss = sc03_mpgge(v, cycles, cl, p, ac=True, ac_cop=cop)
            errs.append(100.0 * (meas / mpg - 1.0) if mpg else math.nan)
        return float(np.nanmedian(errs))

    lo, hi = math.log(0.5), math.log(6.0)
    for _ in range(8):
        mid = 0.5 * (lo + hi)
        if median_error(math.exp(mid)) < 0.0:  # model uses too little fuel: less efficient AC
            hi = mid
        else:
            lo = mid
    return float(math.exp(0.5 * (lo + hi)))
