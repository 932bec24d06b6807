"""The SC03 air-conditioning test as 40 CFR 1066.835 runs it, and EXTENDED's AC COP fit.

Preconditioning drive with the AC on, 10-minute key-off soak under the sun (:func:`sc03_cabin`),
hot-start SC03 (:func:`sc03_sequence`, :func:`sc03_mpgge`); :func:`fit_sc03_ac_cop` fits one
AC coefficient of performance on the ``fit`` half.

References
----------
40 CFR 1066.835 (SC03 sequence), 40 CFR 86.160.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Sequence

import numpy as np

from fastsim_panel import units
from fastsim_panel.epa.cold_start import engine_thermal_params
from fastsim_panel.epa.engine_map import extended_vehicle
from fastsim_panel.epa.ftp import (
    SC03_CELL_TEMP_C,
    SC03_SOLAR_W_PER_M2,
    ColdLosses,
    ProcedureCycles,
    key_off_trace,
    load_procedure_cycles,
)
from fastsim_panel.epa.trans_model import DEFAULT_TRANS_MODEL, TransModel
from fastsim_panel.vehicle import Powertrain, Vehicle

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd

    from fastsim_panel.cycle import Cycle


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
        :attr:`~fastsim_panel.epa.fleet.EpaFleet.tests` (measured values [mpgge]).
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
