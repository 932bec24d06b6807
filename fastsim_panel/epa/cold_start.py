"""EXTENDED physics' cold start: the thermal set sized to the engine, the cold losses and their fits.

:func:`engine_thermal_params` resizes the bundled thermal set to the engine's displacement and
scales its eq. 20 cold penalty by a fleet-fitted strength (:func:`fit_cold_start_strength`); on
top, the oil-viscosity engine friction and the cold drivetrain of
:mod:`fastsim_panel.thermal.cold_losses` (:class:`~fastsim_panel.epa.ftp.ColdLosses`), whose two
amplitudes are fitted with the strength on the ``fit`` half's 22 degC and 20 degF FTPs
(:func:`fit_cold_model`; hybrids: :func:`fit_hybrid_cold_losses`).  The 20 degF FTP runs with
the defroster blower on (:func:`cold_ftp_conditions`).

References
----------
Gonder, J. et al., "FASTSim Validation Report", NREL/TP-5400-81097, 2021 (eqs. 20, 29-32; Table 3).
40 CFR 1066.710 (20 degF FTP).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Sequence

import numpy as np

from fastsim_panel import units
from fastsim_panel.epa.driveline import has_torque_converter
from fastsim_panel.epa.engine_map import extended_vehicle
from fastsim_panel.epa.ftp import (
    COLD_FTP_TEMP_C,
    FTP_CELL_TEMP_C,
    ColdLosses,
    ProcedureCycles,
    ftp75_cold_terms,
    ftp_weighted_fuel_per_mi,
    load_procedure_cycles,
    run_ftp75,
)
from fastsim_panel.epa.trans_model import DEFAULT_TRANS_MODEL, TransModel
from fastsim_panel.vehicle import Powertrain, Vehicle

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd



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
        :attr:`~fastsim_panel.epa.fleet.EpaFleet.tests` (measured bags [mpgge]).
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
        :attr:`~fastsim_panel.epa.fleet.EpaFleet.tests` (measured values [mpgge]).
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
        :attr:`~fastsim_panel.epa.fleet.EpaFleet.tests` (measured values [mpgge]).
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
        :attr:`~fastsim_panel.epa.fleet.EpaFleet.tests` (measured values [mpgge]).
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
