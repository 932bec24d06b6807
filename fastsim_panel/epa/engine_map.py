"""EXTENDED physics' engine-map corrections: displacement friction and the transmission-dependent map.

:func:`friction_vehicle` scales engine friction to the displacement; :func:`transmission_map`
multiplies the engine map by a load-dependent correction per transmission group (report section
3.2), fitted on the ``fit`` half of the fleet (:func:`fit_transmission_maps`, with the
torque-converter slip: :func:`fit_tc_slip`); :func:`extended_vehicle` applies both.

References
----------
Gonder, J. et al., "FASTSim Validation Report", NREL/TP-5400-81097, 2021 (section 3.2, Figure 17).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Sequence

import numpy as np

from fastsim_panel import units
from fastsim_panel.epa.driveline import has_torque_converter, torque_converter_fuel_kw
from fastsim_panel.epa.fitted import DEFAULT_FRICTION_KW_PER_L, REFERENCE_SPECIFIC_POWER_KW_PER_L
from fastsim_panel.epa.ftp import ftp_bag_windows, load_procedure_cycles
from fastsim_panel.epa.trans_model import (
    DEFAULT_TRANS_MODEL,
    MAP_KNOTS_FRAC,
    TransModel,
    gear_count,
    map_group,
    map_groups,
)
from fastsim_panel.vehicle import Powertrain, Vehicle

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd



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
        Its transmission group (:func:`~fastsim_panel.epa.base_vehicles.trans_group`).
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
        :attr:`~fastsim_panel.epa.fleet.EpaFleet.tests` (measured values [mpgge]).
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
        :attr:`~fastsim_panel.epa.fleet.EpaFleet.tests` (measured values [mpgge]).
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
