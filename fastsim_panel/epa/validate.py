"""Fleet validation: modelled vs measured fuel economy per vehicle, procedure and physics.

:func:`validate_fleet` simulates every vehicle on the procedures it was tested on (FTP
and its bags, HWFET, US06, and the 20 degF "Cold CO" FTP) with each :class:`Physics`
variant; :func:`summarize`, :func:`cold_start_penalty`, :func:`per_nameplate` and
:func:`fleet_points` condense the rows for the report and the dashboard.

Errors are fuel-consumption errors, as the report's Figure 36:
``error_pct = 100 * (FC_model - FC_measured) / FC_measured = 100 * (FE_measured / FE_model - 1)``.

References
----------
Gonder, J. et al., "FASTSim Validation Report", NREL/TP-5400-81097, 2021 (Figure 36).
"""

from __future__ import annotations

import dataclasses
import enum
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Iterable, Sequence

import numpy as np

from fastsim_panel.epa.base_vehicles import BEV_AUX_KW, FCEV, absolute_motor_map
from fastsim_panel.epa.cold_start import (
    cold_ftp_conditions,
    engine_thermal_params,
    fit_cold_model,
    fit_hybrid_cold_losses,
)
from fastsim_panel.epa.driveline import has_torque_converter, torque_converter_fuel_kw
from fastsim_panel.epa.engine_map import extended_vehicle, fit_tc_slip, fit_transmission_maps
from fastsim_panel.epa.fitted import (
    DEFAULT_COLD_DRIVETRAIN,
    DEFAULT_COLD_ENGINE_KW_PER_L,
    DEFAULT_COLD_START_STRENGTH,
    DEFAULT_FCEV_FC_EFF_MULT,
    DEFAULT_FRICTION_KW_PER_L,
    DEFAULT_HEV_COLD_DRIVETRAIN,
    DEFAULT_HEV_COLD_ENGINE_KW_PER_L,
    DEFAULT_MAPS,
    DEFAULT_SC03_AC_COP,
    DEFAULT_TC_SLIP,
)
from fastsim_panel.epa.ftp import (
    FTP_CELL_TEMP_C,
    ColdLosses,
    ProcedureCycles,
    load_procedure_cycles,
    run_ftp75,
)
from fastsim_panel.epa.road_load import matched_road_load_vehicle
from fastsim_panel.epa.sc03 import fit_sc03_ac_cop, sc03_mpgge
from fastsim_panel.epa.trans_model import DEFAULT_TRANS_MODEL, MAP_KNOTS_FRAC, TransModel
from fastsim_panel.vehicle import Powertrain, Vehicle

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd

class Physics(enum.IntEnum):
    """Model variants compared against the measurements.

    BASE
        FASTSim-equivalent base physics: isothermal (warm) engine, default maps.
    THERMAL
        BASE + the thermal model with its bundled default set for the vehicle class
        (``car_si``: the report's Table 3 warm-up model of a 2.5 L engine, for every engine):
        bag 1 starts with the engine soaked at the test-cell temperature
        (:data:`FTP_CELL_TEMP_C`); HWFET and US06 are run warm, as EPA runs them after a
        warm-up drive.
    EXTENDED
        The thermal cold start with the engine's own size (:func:`engine_thermal_params`:
        thermal mass and size from the list's displacement, eq. 20 penalty strength fitted
        once for the fleet on the ``fit`` half) and the transmission-dependent engine map
        (:func:`transmission_map`: a load-dependent efficiency correction per transmission
        group, fitted on the ``fit`` half's warm tests; conventional vehicles only;
        :class:`TransModel` / :func:`extended_vehicle` for the gear-count alternatives).
    """

    BASE = 0
    THERMAL = 1
    EXTENDED = 2


#: Procedures of the validation table and the measured column each is compared with
#: (``cold_*``: the FTP at 20 degF, :data:`COLD_FTP_TEMP_C`).
PROCEDURE_COLUMNS = {"ftp": "meas_ftp", "bag1": "meas_bag1", "bag2": "meas_bag2",
                     "bag3": "meas_bag3", "hwfet": "meas_hwfet", "us06": "meas_us06",
                     "cold_ftp": "meas_cold_ftp", "cold_bag1": "meas_cold_bag1",
                     "cold_bag2": "meas_cold_bag2", "cold_bag3": "meas_cold_bag3",
                     "sc03": "meas_sc03", "sc03_no_ac": "meas_sc03",
                     "cd_udds": "meas_cd_udds", "cd_hwy": "meas_cd_hwy"}
#: Battery-electric procedures (charge-depleting UDDS and highway, energy from the wall).
BEV_PROCEDURES = ("cd_udds", "cd_hwy")


def _bev_results(vehicle: Vehicle, cycles: ProcedureCycles, procedures: Iterable[str]) -> dict[str, tuple[float, float]]:
    """Modelled MPGe from the wall (33.7 kWh per gallon equivalent; battery energy /
    ``chg_eff``) and trace miss per charge-depleting procedure."""
    from fastsim_panel import units
    from fastsim_panel.engine import simulate

    out = {}
    for name, cyc in (("cd_udds", cycles.udds), ("cd_hwy", cycles.hwfet)):
        if name in procedures:
            r = simulate(vehicle, cyc)
            kwh = r.summary.get("kwh_per_mi")
            mod = units.KWH_PER_GGE / (kwh / vehicle.chg_eff) if kwh else math.nan
            out[name] = (mod, float(r.summary.get("trace_miss_mps") or 0.0))
    return out


#: Powertrains whose FTP bags shift battery charge between each other: only the whole test is
#: compared (EPA corrects only the whole test for the battery's net charge, SAE J1711).
HYBRID_POWERTRAINS = (Powertrain.HEV.value, Powertrain.PHEV.value, FCEV)


def charge_sustaining_vehicle(vehicle: Vehicle) -> Vehicle:
    """The plug-in hybrid as its charge-sustaining tests run it: FASTSim's hybrid control
    with the run iterated to zero net battery charge (EPA's charge-sustaining FTP and
    highway tests are valid only within a net-energy tolerance and corrected to zero, SAE
    J1711), instead of a PHEV run that starts full (charge-depleting).

    Starting the PHEV at ``min_soc + 0.01`` (FASTSim's label rule for the CS test) instead
    ends the UDDS with 0.4-1.3 % more charge in the 2022 fleet (the engine charges the
    battery back into its window), about 5 % less fuel economy.

    Parameters
    ----------
    vehicle : Vehicle
        A plug-in hybrid (:func:`~fastsim_panel.epa.base_vehicles.phev_vehicle`).

    Returns
    -------
    Vehicle
        The same components with powertrain :attr:`~fastsim_panel.vehicle.Powertrain.HEV`.
    """
    return vehicle.replace(powertrain=Powertrain.HEV) if vehicle.powertrain is Powertrain.PHEV else vehicle


#: Bounds of :func:`fit_fcev_fc_eff` [-].
_FCEV_MULT_RANGE = (0.8, 1.6)


def fcev_extended(vehicle: Vehicle, fc_eff_mult: float = DEFAULT_FCEV_FC_EFF_MULT) -> Vehicle:
    """A fuel-cell vehicle as EXTENDED physics runs it: the battery-electric dyno defaults for
    what the list does not give (auxiliary load :data:`~fastsim_panel.epa.base_vehicles.BEV_AUX_KW`,
    no HVAC on these tests; motor map read in absolute power,
    :func:`~fastsim_panel.epa.base_vehicles.absolute_motor_map`) and FASTSim's H2FC map times one
    fleet-wide multiplier (:func:`fit_fcev_fc_eff`).

    Parameters
    ----------
    vehicle : Vehicle
        A fuel-cell vehicle of the fleet (:func:`~fastsim_panel.epa.base_vehicles.fcev_vehicle`).
    fc_eff_mult : float
        Multiplier on every point of the fuel-cell efficiency map [-] (values kept below 1).

    Returns
    -------
    Vehicle
        The vehicle with ``aux_power_kw``, ``mc_eff_map`` and ``fc_eff_map`` set.
    """
    from fastsim_panel.vehicle import fc_eff_map

    frac, eff = fc_eff_map(vehicle)
    v = absolute_motor_map(vehicle.replace(aux_power_kw=BEV_AUX_KW))
    return v.replace(fc_power_out_frac=tuple(float(x) for x in frac),
                     fc_eff_map=tuple(float(min(e * fc_eff_mult, 0.99)) for e in eff))


def _fcev_results(vehicle: Vehicle, cycles: ProcedureCycles, procedures: Iterable[str]) -> dict[str, tuple[float, float]]:
    """Warm FTP / HWFET of a fuel-cell vehicle (no thermal model)."""
    return _simulate_procedures(vehicle, cycles, {}, [p for p in procedures if p in ("ftp", "hwfet")])


def fit_fcev_fc_eff(vehicles: Sequence[Vehicle], tests: "pd.DataFrame", cycles: ProcedureCycles | None = None) -> float:
    """Fuel-cell map multiplier that zeroes the median fuel-consumption error of the ``fit``
    half's fuel-cell FTP and HWFET tests (:func:`fcev_extended`; bisection in
    [0.8, 1.6], more efficiency = less hydrogen).

    Parameters
    ----------
    vehicles : sequence of Vehicle
        The fleet (same order as ``tests``).
    tests : pandas.DataFrame
        :attr:`~fastsim_panel.epa.fleet.EpaFleet.tests` (``powertrain`` ``FCEV`` rows).
    cycles : ProcedureCycles, optional
        Loaded cycles; loaded when ``None``.

    Returns
    -------
    float
        The multiplier [-].

    Raises
    ------
    ValueError
        No fuel-cell ``fit`` vehicle with a measured FTP or HWFET.
    """
    cycles = load_procedure_cycles() if cycles is None else cycles
    t = tests.reset_index(drop=True)
    idx = [i for i in range(len(t)) if t.at[i, "powertrain"] == FCEV and t.at[i, "split"] == "fit"]
    pairs = [(vehicles[i], t.loc[i]) for i in idx
             if any(math.isfinite(float(t.at[i, c])) for c in ("meas_ftp", "meas_hwfet"))]
    if not pairs:
        raise ValueError("no fuel-cell 'fit' vehicle with a measured FTP or HWFET")

    def median_error(m: float) -> float:
        errs = []
        for v, row in pairs:
            res = _fcev_results(fcev_extended(v, m), cycles, ("ftp", "hwfet"))
            for proc, col in (("ftp", "meas_ftp"), ("hwfet", "meas_hwfet")):
                meas = float(row[col])
                if math.isfinite(meas) and proc in res and math.isfinite(res[proc][0]):
                    errs.append(100.0 * (meas / res[proc][0] - 1.0))
        return float(np.median(errs))

    lo, hi = _FCEV_MULT_RANGE
    for _ in range(12):
        mid = 0.5 * (lo + hi)
        if median_error(mid) > 0.0:  # the model uses too much hydrogen: more efficient
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def fastsim_default_bev(vehicle: Vehicle) -> Vehicle:
    """A battery-electric vehicle with FASTSim's defaults for what the list does not give
    (motor map in fractions of rated power, 0.7 kW auxiliary load, charger 0.86): BASE physics.

    Parameters
    ----------
    vehicle : Vehicle
        A battery-electric vehicle of the fleet (:func:`~fastsim_panel.epa.base_vehicles.bev_vehicle`).

    Returns
    -------
    Vehicle
        The same vehicle with FASTSim's default motor map, ``aux_power_kw`` = 0.7 [kW] and
        ``chg_eff`` = 0.86 [-].
    """
    return vehicle.replace(mc_power_out_frac=None, mc_eff_map=None, aux_power_kw=0.7, chg_eff=0.86)


_META = ["make", "model", "powertrain", "trans_group", "trans_code", "gears", "drive_code",
         "vehicle_class", "fuel_kind", "split"]


_FTP_NAMES = ("ftp", "bag1", "bag2", "bag3")
_COLD_NAMES = tuple(f"cold_{n}" for n in _FTP_NAMES)


def _simulate_procedures(vehicle: Vehicle, cycles: ProcedureCycles, ftp_conditions: dict | None,
                         procedures: Iterable[str], cold_conditions: dict | None = None,
                         cold_losses: ColdLosses | None = None, tc_slip: float = 0.0,
                         ) -> dict[str, tuple[float, float]]:
    """Modelled mpgge and trace miss [m/s] per procedure for one vehicle.

    ``ftp_conditions`` for the FTP at the cell temperature; ``cold_conditions`` for the
    20 degF FTP (``None``: the model has no temperature, the cold FTP equals the FTP);
    ``cold_losses`` added to both FTPs (:func:`~fastsim_panel.epa.ftp.run_ftp75`); ``tc_slip``
    the torque-converter slip on every procedure (:mod:`~fastsim_panel.epa.driveline`).
    """
    from fastsim_panel.engine import simulate

    procedures = set(procedures)
    out: dict[str, tuple[float, float]] = {}

    def ftp_into(prefix: str, cond: dict):
        ftp = run_ftp75(vehicle, cycles, cold_losses=cold_losses, tc_slip=tc_slip, **cond)
        for i, name in enumerate(("bag1", "bag2", "bag3")):
            out[prefix + name] = (ftp.bag_mpgge[i], ftp.trace_miss_mps)
        out[prefix + "ftp"] = (ftp.weighted_mpgge, ftp.trace_miss_mps)

    want_cold = bool(procedures & set(_COLD_NAMES))
    if ftp_conditions is not None and (procedures & set(_FTP_NAMES) or (want_cold and cold_conditions is None)):
        ftp_into("", ftp_conditions)
    if want_cold:
        if cold_conditions is not None:
            ftp_into("cold_", cold_conditions)
        elif "ftp" in out:
            out.update({f"cold_{n}": out[n] for n in _FTP_NAMES})
    for name in ("hwfet", "us06"):
        if name in procedures:
            r = simulate(vehicle, getattr(cycles, name))
            mpg = float(r.summary.get("mpgge") or math.nan)
            if tc_slip and math.isfinite(mpg):
                f0 = float(np.sum(r.fuel_kw))
                mpg *= f0 / float(np.sum(torque_converter_fuel_kw(r.speed_mps, r.fuel_kw, r.fc_out_kw, tc_slip)))
            out[name] = (mpg, float(r.summary.get("trace_miss_mps") or 0.0))
    return out


#: Whether EXTENDED gives conventional vehicles the schedule-matched road load
#: (:func:`matched_road_load_vehicle`) by default.
DEFAULT_MATCHED_ROAD_LOAD = True


def validate_fleet(
    vehicles: Sequence[Vehicle],
    tests: "pd.DataFrame",
    physics: Sequence[Physics] = (Physics.BASE, Physics.THERMAL, Physics.EXTENDED),
    cell_temp_c: float = FTP_CELL_TEMP_C,
    trans_maps: dict[str, Sequence[float]] | None = None,
    cold_start_strength: float | None = None,
    refit: bool = False,
    progress: bool = True,
    trans_model: TransModel | None = None,
    friction_kw_per_l: float | None = None,
    sc03_ac_cop: float | None = None,
    cold_losses: tuple[float, float] | None = None,
    tc_slip: float | None = None,
    hybrid_cold_losses: tuple[float, float] | None = None,
    fcev_fc_eff_mult: float | None = None,
    matched_road_load: bool | None = None,
) -> tuple["pd.DataFrame", dict[str, float]]:
    """Simulate every vehicle on the procedures it was tested on, per physics variant.

    Parameters
    ----------
    vehicles : sequence of Vehicle
        The fleet (same order as ``tests``).
    tests : pandas.DataFrame
        :attr:`EpaFleet.tests` (or :func:`read_fleet_workbook`'s second result).
    physics : sequence of Physics
        Variants to run.
    cell_temp_c : float
        FTP test-cell and soak temperature [degC] for the thermal variants.
    trans_maps : dict, optional
        Engine-map multipliers (:func:`transmission_map`) per :func:`map_groups` key of
        ``trans_model``; default the shipped set of that model (:data:`DEFAULT_MAPS`), or
        :func:`fit_transmission_maps` on this fleet with ``refit``.
    cold_start_strength : float, optional
        Eq. 20 penalty strength of EXTENDED; default :data:`DEFAULT_COLD_START_STRENGTH`, or
        :func:`fit_cold_start_strength` on this fleet with ``refit``.
    refit : bool
        Fit EXTENDED's values on the ``fit`` half of this fleet instead of the defaults.
    progress : bool
        Show tqdm progress bars (stderr).
    trans_model : TransModel, optional
        How EXTENDED models the transmission (:class:`TransModel`); default
        :data:`DEFAULT_TRANS_MODEL`.
    friction_kw_per_l : float, optional
        EXTENDED's displacement friction (:func:`friction_vehicle`) [kW/L]; default
        :data:`DEFAULT_FRICTION_KW_PER_L` (0 = none).
    sc03_ac_cop : float, optional
        EXTENDED's AC COP on the SC03; default :data:`DEFAULT_SC03_AC_COP`, or
        :func:`fit_sc03_ac_cop` on this fleet with ``refit``.
    cold_losses : (float, float), optional
        EXTENDED's cold-loss amplitudes ``(engine_kw_per_l, drivetrain)``
        (:class:`~fastsim_panel.epa.ftp.ColdLosses`) on both FTPs; default
        (:data:`DEFAULT_COLD_ENGINE_KW_PER_L`, :data:`DEFAULT_COLD_DRIVETRAIN`), or fitted with
        the strength (:func:`fit_cold_model`) with ``refit``; conventional vehicles.
    hybrid_cold_losses : (float, float), optional
        The same for the hybrids; default (:data:`DEFAULT_HEV_COLD_ENGINE_KW_PER_L`,
        :data:`DEFAULT_HEV_COLD_DRIVETRAIN`), or :func:`fit_hybrid_cold_losses` with ``refit``.
    tc_slip : float, optional
        EXTENDED's torque-converter slip at stall (:mod:`~fastsim_panel.epa.driveline`) for
        the transmissions with a converter; default :data:`DEFAULT_TC_SLIP`, or fitted with the
        maps (:func:`fit_tc_slip`) with ``refit`` when ``trans_maps`` is not given.
    fcev_fc_eff_mult : float, optional
        EXTENDED's fuel-cell map multiplier (:func:`fcev_extended`); default
        :data:`DEFAULT_FCEV_FC_EFF_MULT`, or :func:`fit_fcev_fc_eff` on the ``fit`` half with ``refit``.
    matched_road_load : bool, optional
        EXTENDED runs the conventional vehicles with the road load that does the coast-down
        polynomial's tractive work on the UDDS and the HWFET (:func:`matched_road_load_vehicle`)
        instead of the uniform 0-80 mph fit of the base vehicle; default
        :data:`DEFAULT_MATCHED_ROAD_LOAD`.  The fits of ``refit`` use the same vehicles.

    Returns
    -------
    rows : pandas.DataFrame
        One row per vehicle x physics x procedure with a measured value: ``name``, the
        descriptive columns, ``physics`` (lower-case name), ``procedure`` (ftp, bag1, bag2,
        bag3, hwfet, us06, and cold_ftp, cold_bag1..3 for the 20 degF FTP: the thermal
        variants soak and run it at :data:`COLD_FTP_TEMP_C` with the cabin heater on and the
        road load at the cold air density, as 40 CFR 1066.710 runs it; ``sc03`` with the AC on
        and ``sc03_no_ac`` without, run as EPA runs it (:func:`sc03_mpgge`: preconditioning
        drive, 10-minute key-off soak under the sun, SC03) -- base physics has no AC, so its
        ``sc03`` row is the warm run; ``cd_udds`` / ``cd_hwy`` for battery-electric vehicles,
        MPGe from the wall, base = :func:`fastsim_default_bev`), ``modelled_mpgge``, ``measured_mpgge``, ``error_pct``
        (fuel-consumption error, positive = model uses more fuel), ``trace_miss_mps``.
        Plug-in hybrids (``PHEV``) run their charge-sustaining tests
        (:func:`charge_sustaining_vehicle`); fuel-cell vehicles (``FCEV``) have no thermal
        model: base and thermal are FASTSim's warm run, extended :func:`fcev_extended`.  Bag rows of HEV, PHEV and FCEV
        (:data:`HYBRID_POWERTRAINS`) are left out: a hybrid's bags shift charge between each
        other (EPA corrects only the whole test for the battery's net charge).
    fitted : dict
        What EXTENDED used: ``map_<group>_<knot>`` multipliers, ``cold_start_strength`` and,
        when refitted, ``measured_bag3_over_bag1_fit`` (empty if EXTENDED was not run).
    """
    import pandas as pd
    from tqdm import tqdm

    if len(vehicles) != len(tests):
        raise ValueError(f"{len(vehicles)} vehicles but {len(tests)} test rows")
    tests = tests.reset_index(drop=True)
    cycles = load_procedure_cycles()
    physics = sorted(set(physics))
    test_rows = tests.to_dict("records")
    ext_vehicles = _extended_road_load(vehicles, test_rows, cycles, Physics.EXTENDED in physics, matched_road_load)
    given = _ExtendedValues(
        trans_model=DEFAULT_TRANS_MODEL if trans_model is None else TransModel(trans_model),
        friction_kw_per_l=DEFAULT_FRICTION_KW_PER_L if friction_kw_per_l is None else float(friction_kw_per_l),
        trans_maps=trans_maps, tc_slip=tc_slip, cold_start_strength=cold_start_strength, cold_losses=cold_losses,
        hybrid_cold_losses=hybrid_cold_losses, sc03_ac_cop=sc03_ac_cop, fcev_fc_eff_mult=fcev_fc_eff_mult)
    ext, fitted = (_extended_values(ext_vehicles, tests, given, refit, cell_temp_c, cycles, progress)
                   if Physics.EXTENDED in physics else (given, {}))
    records: list[dict] = []
    base_results: dict[int, dict] = {}
    for ph in physics:
        bar = tqdm(total=len(vehicles), desc=f"{ph.name.lower()} physics", unit="vehicle", disable=not progress)
        for i, (veh, trow) in enumerate(zip(vehicles, test_rows, strict=True)):
            res = _vehicle_results(ph, i, veh, ext_vehicles[i], trow, cycles, ext, cell_temp_c, base_results)
            records.extend(_result_rows(trow, ph, res))
            bar.update(1)
        bar.close()
    return pd.DataFrame.from_records(records), fitted


def _extended_road_load(vehicles: Sequence[Vehicle], test_rows: list[dict], cycles: ProcedureCycles, extended: bool,
                        matched_road_load: bool | None) -> list[Vehicle]:
    """EXTENDED's vehicles before their corrections: the conventional ones with the matched road
    load (:func:`matched_road_load_vehicle`) when ``matched_road_load`` (default
    :data:`DEFAULT_MATCHED_ROAD_LOAD`), the others as given."""
    matched = DEFAULT_MATCHED_ROAD_LOAD if matched_road_load is None else bool(matched_road_load)
    if not (extended and matched):
        return list(vehicles)
    return [matched_road_load_vehicle(v, r, cycles) if r["powertrain"] == Powertrain.CONV.value else v
            for v, r in zip(vehicles, test_rows, strict=True)]


@dataclass(frozen=True)
class _ExtendedValues:
    """EXTENDED's values: given by the caller (``None`` = the shipped value, or fitted with
    ``refit``), then resolved by :func:`_extended_values`."""

    trans_model: TransModel
    friction_kw_per_l: float
    trans_maps: dict | None = None
    tc_slip: float | None = None
    cold_start_strength: float | None = None
    cold_losses: tuple[float, float] | None = None
    hybrid_cold_losses: tuple[float, float] | None = None
    sc03_ac_cop: float | None = None
    fcev_fc_eff_mult: float | None = None


def _fit_half_has(tests: "pd.DataFrame", powertrain: str, column: str | None = None) -> bool:
    """Whether the ``fit`` half has a vehicle of ``powertrain`` (with a finite ``column``)."""
    sel = (tests["split"] == "fit") & (tests["powertrain"] == powertrain)
    if column is not None:
        sel &= np.isfinite(tests[column].astype(float))
    return bool(sel.any())


def _extended_values(vehicles: Sequence[Vehicle], tests: "pd.DataFrame", given: _ExtendedValues, refit: bool,
                     cell_temp_c: float, cycles: ProcedureCycles,
                     progress: bool) -> tuple[_ExtendedValues, dict[str, float]]:
    """EXTENDED's values: those given, else fitted on the ``fit`` half of ``vehicles`` (EXTENDED's
    vehicles) with ``refit``, else the shipped ones; and the ``fitted`` report of :func:`validate_fleet`."""
    fitted: dict[str, float] = {}
    tm, friction = given.trans_model, given.friction_kw_per_l
    trans_maps, tc_slip = given.trans_maps, given.tc_slip
    if trans_maps is None and refit and tc_slip is None:
        tc_slip, trans_maps = fit_tc_slip(vehicles, tests, progress=progress, trans_model=tm,
                                          friction_kw_per_l=friction)
    tc_slip = DEFAULT_TC_SLIP if tc_slip is None else float(tc_slip)
    if trans_maps is None:
        trans_maps = (fit_transmission_maps(vehicles, tests, progress=progress, trans_model=tm,
                                            friction_kw_per_l=friction, tc_slip=tc_slip)
                      if refit else dict(DEFAULT_MAPS[tm]))
    strength, cold_losses = given.cold_start_strength, given.cold_losses
    if strength is None:
        if refit:
            strength, fit_amps, target = fit_cold_model(vehicles, tests, trans_maps, tm, friction, cell_temp_c,
                                                        cycles, progress=progress, tc_slip=tc_slip)
            cold_losses = fit_amps if cold_losses is None else cold_losses
            fitted["measured_bag3_over_bag1_fit"] = target
        else:
            strength = DEFAULT_COLD_START_STRENGTH
    if cold_losses is None:
        cold_losses = (DEFAULT_COLD_ENGINE_KW_PER_L, DEFAULT_COLD_DRIVETRAIN)
    hybrid = given.hybrid_cold_losses
    if hybrid is None:
        hybrid = (fit_hybrid_cold_losses(vehicles, tests, strength, cell_temp_c, cycles)
                  if refit and _fit_half_has(tests, Powertrain.HEV.value, "meas_ftp")
                  else (DEFAULT_HEV_COLD_ENGINE_KW_PER_L, DEFAULT_HEV_COLD_DRIVETRAIN))
    fitted["hev_cold_engine_kw_per_l"] = float(hybrid[0])
    fitted["hev_cold_drivetrain"] = float(hybrid[1])
    fitted["tc_slip"] = tc_slip
    fitted["cold_engine_kw_per_l"] = float(cold_losses[0])
    fitted["cold_drivetrain"] = float(cold_losses[1])
    for g, m in trans_maps.items():
        fitted.update({f"map_{g}_{k:g}": float(v) for k, v in zip(MAP_KNOTS_FRAC, m, strict=True)})
    fitted["cold_start_strength"] = float(strength)
    fitted["friction_kw_per_l"] = friction
    cop = given.sc03_ac_cop
    if cop is None:
        has_sc03 = "meas_sc03" in tests.columns and bool(np.isfinite(tests["meas_sc03"].astype(float)).any())
        cop = (fit_sc03_ac_cop(vehicles, tests, trans_maps, strength, tm, friction, cycles, cold_losses=cold_losses)
               if refit and has_sc03 and _fit_half_has(tests, Powertrain.CONV.value, "meas_sc03")
               else DEFAULT_SC03_AC_COP)
    fitted["sc03_ac_cop"] = float(cop)
    fcev_mult = given.fcev_fc_eff_mult
    if fcev_mult is None:
        fcev_mult = (fit_fcev_fc_eff(vehicles, tests, cycles) if refit and _fit_half_has(tests, FCEV)
                     else DEFAULT_FCEV_FC_EFF_MULT)
    fitted["fcev_fc_eff_mult"] = float(fcev_mult)
    return dataclasses.replace(given, trans_maps=trans_maps, tc_slip=tc_slip, cold_start_strength=strength,
                               cold_losses=cold_losses, hybrid_cold_losses=hybrid, sc03_ac_cop=cop,
                               fcev_fc_eff_mult=fcev_mult), fitted


def _result_rows(trow: dict, ph: Physics, results: dict) -> list[dict]:
    """Rows of :func:`validate_fleet` of one vehicle and physics: one per procedure with a measured
    value (no bag rows for :data:`HYBRID_POWERTRAINS`)."""
    hev = trow["powertrain"] in HYBRID_POWERTRAINS
    out = []
    for proc, col in PROCEDURE_COLUMNS.items():
        meas = trow.get(col, math.nan)
        if proc not in results or meas is None or not math.isfinite(meas):
            continue
        if hev and proc.startswith("bag"):
            continue
        mod, miss = results[proc]
        err = 100.0 * (meas / mod - 1.0) if math.isfinite(mod) and mod > 0 else math.nan
        out.append({"name": trow["name"], **{k: trow.get(k) for k in _META},
                    "physics": ph.name.lower(), "procedure": proc,
                    "modelled_mpgge": mod, "measured_mpgge": meas, "error_pct": err,
                    "trace_miss_mps": miss})
    return out


_WARM_PROCEDURES = ("hwfet", "us06")


def _vehicle_results(ph: Physics, i: int, veh: Vehicle, ext_veh: Vehicle, trow: dict, cycles: ProcedureCycles,
                     ext: _ExtendedValues, cell_temp_c: float, base_results: dict) -> dict:
    """Modelled (mpgge, trace miss) per measured procedure of vehicle ``i`` with physics ``ph``.

    ``veh`` is the base vehicle, ``ext_veh`` EXTENDED's (the matched road load); ``base_results``
    holds the BASE results by vehicle index, which THERMAL reuses for the warm procedures (and
    fuel-cell vehicles, which have no thermal model, for all)."""
    from fastsim_panel.engine import simulate

    procs = [p for p, c in PROCEDURE_COLUMNS.items() if trow.get(c) is not None and math.isfinite(trow.get(c))]
    if trow["powertrain"] == Powertrain.BEV.value:
        return _bev_results(fastsim_default_bev(veh) if ph is Physics.BASE else veh, cycles, procs)
    veh = charge_sustaining_vehicle(veh)
    sc03 = [p for p in procs if p.startswith("sc03")]
    procs = [p for p in procs if not p.startswith("sc03")]
    cool = [p for p in procs if p not in _WARM_PROCEDURES]
    warm = [p for p in procs if p in _WARM_PROCEDURES]
    if trow["powertrain"] == FCEV:
        # no fuel-cell thermal model: base and thermal are FASTSim's warm run, extended
        # the dyno defaults and the fitted map multiplier (fcev_extended)
        v = fcev_extended(veh, ext.fcev_fc_eff_mult) if ph is Physics.EXTENDED else veh
        res = base_results.get(i) if ph is Physics.THERMAL else None
        res = res if res is not None else _fcev_results(v, cycles, procs)
        if ph is Physics.BASE:
            base_results[i] = res
        return res
    if ph is Physics.BASE:
        res = _simulate_procedures(veh, cycles, {}, procs)
        if sc03:  # FASTSim has no AC: the warm run
            r = simulate(veh, cycles.sc03)
            res["sc03"] = (float(r.summary.get("mpgge") or math.nan), float(r.summary.get("trace_miss_mps") or 0.0))
        base_results[i] = res
        return res
    v, p, cop, losses, slip = veh, None, None, None, 0.0
    if ph is Physics.EXTENDED:
        v, p, cop, losses, slip = _extended_run(veh, ext_veh, trow, ext)
    cond = dict(thermal=True, ambient_temp_c=cell_temp_c, init_temp_c=cell_temp_c, thermal_params=p)
    res = _simulate_procedures(v, cycles, cond, cool, cold_conditions=cold_ftp_conditions(p), cold_losses=losses,
                               tc_slip=slip)
    if ph is Physics.THERMAL and i in base_results:  # warm procedures: as BASE
        res.update({q: base_results[i][q] for q in warm})
    else:
        res.update(_simulate_procedures(v, cycles, None, warm, tc_slip=slip))
    for name in sc03:
        res[name] = sc03_mpgge(v, cycles, losses, p, ac=name == "sc03", ac_cop=cop)
    return res


def _extended_run(veh: Vehicle, ext_veh: Vehicle, trow: dict, ext: _ExtendedValues):
    """EXTENDED's vehicle, thermal set, AC COP, cold losses and torque-converter slip for one
    conventional or hybrid vehicle (``veh`` its charge-sustaining base vehicle)."""
    v = veh
    if trow["powertrain"] == Powertrain.CONV.value:
        v = extended_vehicle(ext_veh, trow["trans_group"], trow["gears"], ext.trans_maps, ext.trans_model,
                             trow["displacement_l"], ext.friction_kw_per_l)
    p = engine_thermal_params(veh, trow["displacement_l"], ext.cold_start_strength)
    # a plug-in hybrid's charge-sustaining test runs it as a hybrid: the hybrids' amplitudes
    hybrid_like = trow["powertrain"] in (Powertrain.HEV.value, Powertrain.PHEV.value)
    amps = ext.hybrid_cold_losses if hybrid_like else ext.cold_losses
    losses = None
    if any(amps):  # conventional and hybrid: an engine and a drivetrain
        losses = ColdLosses(float(amps[0]), float(amps[1]), float(trow["displacement_l"]))
    slip = 0.0
    if trow["powertrain"] == Powertrain.CONV.value and ext.tc_slip and has_torque_converter(trow.get("trans_code")):
        slip = ext.tc_slip
    return v, p, ext.sc03_ac_cop, losses, slip


def summarize(rows: "pd.DataFrame", by: Sequence[str] = ("physics", "procedure")) -> "pd.DataFrame":
    """Share within 5 % / 10 % and error percentiles per group of validation rows.

    Rows whose ``error_pct`` is not finite (not tested, or no modelled value) are left out.

    Parameters
    ----------
    rows : pandas.DataFrame
        :func:`validate_fleet` rows (or the ``validation.csv`` that ``validate-fleet``
        writes), with ``error_pct`` [%] and the ``by`` columns.
    by : sequence of str
        Columns to group by.

    Returns
    -------
    pandas.DataFrame
        One row per group: the ``by`` columns, ``n``, ``within_5_pct``, ``within_10_pct``
        (shares of ``|error_pct| <= 5`` / ``<= 10`` [%]), ``median_error_pct``,
        ``median_abs_error_pct``, ``p5_error_pct``, ``p25_error_pct``, ``p75_error_pct``,
        ``p95_error_pct`` [%].
    """
    import pandas as pd

    r = rows[np.isfinite(rows["error_pct"])]
    out = []
    for key, g in r.groupby(list(by), sort=False):
        e = g["error_pct"].to_numpy()
        a = np.abs(e)
        key = key if isinstance(key, tuple) else (key,)
        out.append({**dict(zip(by, key, strict=True)), "n": len(e),
                    "within_5_pct": 100.0 * float(np.mean(a <= 5.0)),
                    "within_10_pct": 100.0 * float(np.mean(a <= 10.0)),
                    "median_error_pct": float(np.median(e)),
                    "median_abs_error_pct": float(np.median(a)),
                    **{f"p{p}_error_pct": float(np.percentile(e, p)) for p in (5, 25, 75, 95)}})
    return pd.DataFrame(out)


def cold_start_penalty(rows: "pd.DataFrame") -> "pd.DataFrame":
    """Bag 3 / bag 1 fuel-economy ratio per vehicle, modelled vs measured, per physics.

    Parameters
    ----------
    rows : pandas.DataFrame
        :func:`validate_fleet` rows with the ``bag1`` and ``bag3`` procedures
        (``modelled_mpgge``, ``measured_mpgge`` [mpgge]).

    Returns
    -------
    pandas.DataFrame
        One row per vehicle x physics with both bags: ``name``, ``physics``,
        ``powertrain``, ``trans_group``, ``split``, ``modelled_ratio``, ``measured_ratio``.
    """
    import pandas as pd

    b = rows[rows["procedure"].isin(["bag1", "bag3"])]
    cols = ["name", "physics", "modelled_ratio", "measured_ratio", "powertrain", "trans_group", "split"]
    if b.empty:
        return pd.DataFrame(columns=cols)
    w = b.pivot_table(index=["name", "physics"], columns="procedure",
                      values=["modelled_mpgge", "measured_mpgge"], aggfunc="first").dropna()
    out = pd.DataFrame({
        "modelled_ratio": w[("modelled_mpgge", "bag3")] / w[("modelled_mpgge", "bag1")],
        "measured_ratio": w[("measured_mpgge", "bag3")] / w[("measured_mpgge", "bag1")],
    }).reset_index()
    meta = rows.drop_duplicates("name").set_index("name")[["powertrain", "trans_group", "split"]]
    return out.join(meta, on="name")[cols]


def per_nameplate(rows: "pd.DataFrame") -> "pd.DataFrame":
    """Median error per make + model (all its tested configurations) per physics and
    procedure: a histogram that counts each nameplate once, however often it was tested.

    Parameters
    ----------
    rows : pandas.DataFrame
        :func:`validate_fleet` rows (``make``, ``model``, ``physics``, ``procedure``,
        ``error_pct`` [%]); rows with a non-finite error are left out.

    Returns
    -------
    pandas.DataFrame
        ``make``, ``model``, ``physics``, ``procedure`` and the median ``error_pct`` [%].
    """
    r = rows[np.isfinite(rows["error_pct"])]
    return (r.groupby(["make", "model", "physics", "procedure"], sort=False)["error_pct"]
            .median().reset_index())


def fleet_points(rows: "pd.DataFrame", physics: str = "extended", procedure: str = "ftp") -> "pd.DataFrame":
    """One point per vehicle for a model-vs-measured scatter (the dashboard's Validation page).

    Parameters
    ----------
    rows : pandas.DataFrame
        :func:`validate_fleet` rows, or the ``validation.csv`` that ``validate-fleet`` writes.
    physics, procedure : str
        Which variant and procedure to show (e.g. ``"base"``, ``"hwfet"``).

    Returns
    -------
    pandas.DataFrame
        ``name`` (hover), ``make``, ``model``, ``powertrain``, ``gears``, ``trans_group``,
        ``drive_code`` (filters), ``modelled_mpgge``, ``measured_mpgge``, ``error_pct``,
        ``within_5``, ``within_10`` (bool).
    """
    r = rows[(rows["physics"] == physics) & (rows["procedure"] == procedure)]
    cols = ["name", "make", "model", "powertrain", "gears", "trans_group", "drive_code",
            "modelled_mpgge", "measured_mpgge", "error_pct"]
    out = r[cols].reset_index(drop=True).copy()
    out["within_5"] = out["error_pct"].abs() <= 5.0
    out["within_10"] = out["error_pct"].abs() <= 10.0
    return out
