"""Calibration: fit chosen vehicle parameters to one or more recordings.

The objective is the Validation Report's eq. 33, the time-averaged absolute error
of the measured energy channel (fuel power or battery power)::

    omega = integral |x_model - x_test| dt / t,

pooled over all tuning recordings (or the RMSE), minimised with a bounded scipy
optimiser (Powell) over normalised parameters.  Held-out recordings are scored
with the calibrated vehicle but never used in the fit (the report's Table 2
tune/validate split).  The sensor delay and first-order lag of each recording's
channel are estimated once with the starting vehicle and held fixed; channel choice,
sensor alignment and fit metrics are those of :mod:`fastsim_panel.compare`.

For an electric vehicle whose recording has the motor torque, the energy path can be split
(``scripts/calibrate_i3.py``): :func:`fit_drivetrain_losses` measures the standstill base load and
the motor's constant no-load loss and high-load efficiency from battery vs shaft power (no road-load
model involved), written as a motor map by :func:`motor_map_with_no_load_loss`; the road load is then
calibrated against the shaft power (``channel="motor_power_kw"``).  :func:`score_recordings` scores
any vehicle against a reference the way held-out recordings are scored.

References
----------
Gonder, J. et al., "FASTSim Validation Report", NREL/TP-5400-81097, 2021, sec. 3.4.2, eq. 33.
"""

from __future__ import annotations

import csv
import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from fastsim_panel import compare
from fastsim_panel._io import atomic_write
from fastsim_panel.errors import InputError, Problem
from fastsim_panel.vehicle import Powertrain, Vehicle


@dataclass(frozen=True)
class Parameter:
    """A calibratable vehicle parameter.

    Parameters
    ----------
    name : str
        Parameter name (the Vehicle field, or a derived scale such as ``fc_eff_scale``).
    unit : str
    bounds : tuple of float
        Search bounds, in the parameter's unit.
    doc : str
    """

    name: str
    unit: str
    bounds: tuple[float, float]
    doc: str


def _scale_fc_map(veh: Vehicle, scale: float) -> Vehicle:
    from fastsim_panel.engine.components import fc_eff_map

    frac, eff = fc_eff_map(veh)
    eff = np.clip(np.asarray(eff) * scale, 0.01, 0.99)
    return veh.replace(fc_eff_map=tuple(float(x) for x in eff), fc_power_out_frac=tuple(float(x) for x in frac))


def _scale_mc_map(veh: Vehicle, scale: float) -> Vehicle:
    from fastsim_panel.engine.components import mc_eff_map

    frac, eff = mc_eff_map(veh)
    eff = np.clip(np.asarray(eff) * scale, 0.01, 0.995)
    return veh.replace(mc_eff_map=tuple(float(x) for x in eff), mc_power_out_frac=tuple(float(x) for x in frac))


#: output fractions of the motor map written by :func:`motor_map_with_no_load_loss`: dense at low load,
#: where a constant loss dominates, then FASTSim's default points (vehicle.MC_POWER_OUT_FRAC_DEFAULT)
MC_NO_LOAD_FRAC = (0.0, 0.01, 0.02, 0.03, 0.04, 0.05, 0.06, 0.08, 0.10, 0.15, 0.20, 0.30, 0.40, 0.60, 0.80, 1.00)


def motor_map_with_no_load_loss(veh: Vehicle, no_load_loss_kw: float,
                                eff_inf: float | None = None) -> tuple[tuple, tuple]:
    """Motor map whose loss is the base map's plus a constant no-load loss.

    The electrical input for a mechanical output ``P`` becomes

        P_in = P / eta_base(P) + P_0,    eta(P) = 1 / (1 / eta_base(P) + P_0 / P),

    the usual two-term loss split of a permanent-magnet drive: load-independent iron,
    bearing and inverter switching losses ``P_0`` plus the load-proportional losses of the
    base map.  FASTSim's default motor map (a 1990s large-motor curve shifted to a 0.95 peak)
    is 0.86-0.88 efficient at 2-4 % load; the BMW i3's battery power against its recorded motor
    torque x shaft speed shows 0.80 at 3 kW and 0.84 at 7 kW (tests/data/diagnose/RESULTS.md).
    FASTSim evaluates the map at the 1 % grid point below the output (1 % at the smallest
    outputs), so the value at zero output is never used; it is set to the 1 % value.

    Parameters
    ----------
    veh : Vehicle
        Vehicle whose map (or FASTSim's default) is the base.
    no_load_loss_kw : float
        Constant loss ``P_0`` [kW].
    eff_inf : float, optional
        Use a constant ``eta_base = eff_inf`` [-] instead of the vehicle's map (the model of
        :func:`fit_drivetrain_losses`).

    Returns
    -------
    frac, eff : tuple of float
        Output fractions [-] (:data:`MC_NO_LOAD_FRAC`) and efficiencies [-].
    """
    from fastsim_panel.engine.components import mc_eff_map

    frac0, eff0 = mc_eff_map(veh) if eff_inf is None else (np.array([0.0, 1.0]), np.array([eff_inf, eff_inf]))
    frac = np.asarray(MC_NO_LOAD_FRAC)
    p_kw = np.maximum(frac, frac[1]) * veh.mc_max_power_kw
    eff = 1.0 / (1.0 / np.interp(frac, frac0, eff0) + no_load_loss_kw / p_kw)
    eff[0] = eff[1]
    return tuple(float(x) for x in frac), tuple(float(x) for x in np.clip(eff, 0.01, 0.995))


def idle_output_kw(veh: Vehicle) -> float:
    """Engine output at standstill [kW]: the accessory load, through the alternator when the engine carries it.

    Parameters
    ----------
    veh : Vehicle
        The vehicle (``aux_power_kw`` [kW], ``alt_eff`` [-]).
    """
    from fastsim_panel.vehicle import aux_on_engine

    return veh.aux_power_kw / veh.alt_eff if aux_on_engine(veh) and veh.alt_eff > 0 else veh.aux_power_kw


def fuel_map_with_idle_fuel(veh: Vehicle, idle_fuel_kw: float) -> tuple[tuple, tuple]:
    """Fuel-converter map whose part load follows a Willans line through the idle fuel.

    Below its best-efficiency output ``P_b`` an engine's fuel power is close to linear in its
    output (the Willans line; the intercept is the fuel burnt against friction and pumping):

        F(P) = F_i + (F_b - F_i) (P - P_i) / (P_b - P_i),    eta(P) = P / F(P),

    through the measured fuel at idle ``F_i`` at the standstill output ``P_i``
    (:func:`idle_output_kw`) and the map's own best point ``(P_b, F_b = P_b / eta_b)``; the map
    above ``P_b`` is kept.  FASTSim's maps pass through the origin (efficiency 0.08-0.10 at
    zero output), so with the map alone the idle fuel follows the accessory load: a petrol car
    at 0.6 kW of accessories idles at about 5 kW, and no accessory load matches a measured idle
    without adding fuel at every other output.  The line is tabulated on the simulation's grid
    (:data:`fastsim_panel.vehicle.FC_FRAC_GRID`) so the engine's interpolation reproduces it.
    The efficiency at zero output is set to the first grid point's (the engine uses it only for
    outputs inside the first grid step); the engine applies a grid point's efficiency up to the
    next point, so the point below ``P_i`` gets ``P_i / F_i``.

    Parameters
    ----------
    veh : Vehicle
        Vehicle whose map (or FASTSim's default for its engine type) is the base.
    idle_fuel_kw : float
        Fuel power at idle [kW].

    Returns
    -------
    frac, eff : tuple of float
        Output fractions [-] and efficiencies [-].

    References
    ----------
    Guzzella, L. and Sciarretta, A., "Vehicle Propulsion Systems", 3rd ed., Springer, 2013,
    sec. 3.2 (Willans approximation of engine fuel consumption).
    """
    from fastsim_panel.vehicle import FC_FRAC_GRID, fc_eff_map

    frac0, eff0 = (np.asarray(a, float) for a in fc_eff_map(veh))
    best = int(np.argmax(eff0))
    p_max = veh.fc_max_power_kw
    p_best, p_idle = frac0[best] * p_max, idle_output_kw(veh)
    if not p_idle < p_best or p_max <= 0:
        return tuple(float(x) for x in frac0), tuple(float(x) for x in eff0)
    f_best = p_best / eff0[best]
    slope = (f_best - idle_fuel_kw) / (p_best - p_idle)
    low = FC_FRAC_GRID[FC_FRAC_GRID < frac0[best]]
    p_kw = low * p_max
    fuel_kw = idle_fuel_kw + slope * (p_kw - p_idle)
    with np.errstate(divide="ignore", invalid="ignore"):
        eff_low = np.where(fuel_kw > 0, p_kw / fuel_kw, 0.99)
    eff_low[0] = eff_low[1]
    # the engine applies a grid point's efficiency up to the next point: the point below the
    # standstill output carries the idle fuel exactly
    j_idle = int(np.searchsorted(p_kw, p_idle, side="right")) - 1
    if j_idle >= 0:
        eff_low[j_idle] = p_idle / idle_fuel_kw if idle_fuel_kw > 0 else 0.99
    frac = np.r_[low, frac0[best:]]
    eff = np.clip(np.r_[eff_low, eff0[best:]], 0.01, 0.99)
    return tuple(float(x) for x in frac), tuple(float(x) for x in eff)


@dataclass(frozen=True)
class DrivetrainLosses:
    """Electric drivetrain losses measured from recorded shaft and battery power.

    Parameters
    ----------
    base_load_kw : float
        Battery power at standstill beyond the recorded HVAC loads (12 V DC-DC converter,
        control units, pumps, fans) [kW].
    no_load_loss_kw : float
        Constant loss while driving under traction (iron, bearing, inverter switching) [kW].
    eff_inf : float
        Motor + inverter efficiency at high load, without the constant loss [-].
    regen_eff : float
        Mean shaft-to-battery efficiency while regenerating [-] (reported; FASTSim applies
        the traction map to regeneration).
    rmse_kw : float
        Per-second scatter of the battery power about the loss model while moving [kW].
    n_standstill_s, n_moving_s : int
        Seconds used for the base load and for the loss fit.
    """

    base_load_kw: float
    no_load_loss_kw: float
    eff_inf: float
    regen_eff: float
    rmse_kw: float
    n_standstill_s: int
    n_moving_s: int


def fit_drivetrain_losses(speed_mps: np.ndarray, shaft_kw: np.ndarray, battery_kw: np.ndarray,
                          hvac_kw: np.ndarray | float = 0.0, stop_margin_s: int = 2) -> DrivetrainLosses:
    """Measure base load and motor losses from recorded shaft power and battery power.

    The battery power of an electric vehicle is modelled as

        P_batt - P_hvac = P_base + P_shaft / eta_inf + P_0     (P_shaft > 0, traction)
        P_batt - P_hvac = P_base + P_shaft * eta_regen          (P_shaft < 0, regeneration)

    ``P_base`` is the mean over standstill seconds (speed zero for ``stop_margin_s`` seconds
    either side: no traction, no transients); ``P_0``, ``eta_inf`` and ``eta_regen`` are then a
    bounded least-squares fit over the moving seconds.  No road-load model is involved, so the
    drivetrain is separated from mass, rolling resistance and drag (which are fitted to the shaft
    power, see ``scripts/calibrate_i3.py``).  Several recordings: concatenate their arrays.

    Parameters
    ----------
    speed_mps : ndarray
        Vehicle speed [m/s].
    shaft_kw : ndarray
        Motor shaft power, e.g. recorded torque x shaft speed [kW].
    battery_kw : ndarray
        Battery terminal power, positive discharging [kW].
    hvac_kw : ndarray or float
        Recorded HVAC power drawn from the battery [kW].
    stop_margin_s : int
        Stopped seconds required either side of a standstill second.

    Returns
    -------
    DrivetrainLosses

    Raises
    ------
    InputError
        arrays of different lengths, non-finite values, or too few standstill (< 30 s) or
        traction (< 60 s) seconds.
    """
    from scipy.ndimage import maximum_filter1d
    from scipy.optimize import least_squares

    v = np.asarray(speed_mps, float)
    pm = np.asarray(shaft_kw, float)
    pb = np.asarray(battery_kw, float) - np.broadcast_to(np.asarray(hvac_kw, float), v.shape)
    if not (len(v) == len(pm) == len(pb)):
        raise InputError(Problem(f"speed, shaft power and battery power must have equal lengths, got "
                                 f"{len(v)}, {len(pm)}, {len(pb)}"))
    ok = np.isfinite(v) & np.isfinite(pm) & np.isfinite(pb)
    stop = ok & (maximum_filter1d(np.where(np.isfinite(v), v, 1.0), 2 * stop_margin_s + 1, mode="nearest") < 0.1)
    moving = ok & (v >= 0.1) & (np.abs(pm) > 0.05)
    if stop.sum() < 30 or np.sum(moving & (pm > 0)) < 60:
        raise InputError(Problem(f"drivetrain losses need >= 30 standstill and >= 60 traction seconds, got "
                                 f"{int(stop.sum())} and {int(np.sum(moving & (pm > 0)))}"))
    base = float(np.mean(pb[stop]))
    x_pm, y = pm[moving], pb[moving] - base

    def resid(x):
        p0, e_inf, e_reg = x
        return np.where(x_pm > 0, x_pm / e_inf + p0, x_pm * e_reg) - y

    fit = least_squares(resid, [0.5, 0.95, 0.9], bounds=([0.0, 0.6, 0.3], [5.0, 1.0, 1.0]))
    p0, e_inf, e_reg = (float(x) for x in fit.x)
    return DrivetrainLosses(base, p0, e_inf, e_reg, float(np.sqrt(np.mean(fit.fun ** 2))),
                            int(stop.sum()), int(moving.sum()))


#: parameters that can be calibrated; scales are relative to the starting vehicle
PARAMETERS: dict[str, Parameter] = {p.name: p for p in (
    Parameter("fc_eff_scale", "-", (0.6, 1.4), "multiplier on the fuel-converter efficiency map"),
    Parameter("idle_fc_power_kw", "kW", (0.0, 12.0),
              "fuel power at idle; of a conventional vehicle also its map's part load (fuel_map_with_idle_fuel)"),
    Parameter("aux_power_kw", "kW", (0.0, 6.0), "auxiliary load"),
    Parameter("drag_coef", "-", (0.15, 0.6), "aerodynamic drag coefficient"),
    Parameter("wheel_rr_coef", "-", (0.003, 0.02), "rolling resistance coefficient"),
    Parameter("mass_override_kg", "kg", (600.0, 4000.0), "total test mass"),
    Parameter("trans_eff", "-", (0.7, 0.99), "transmission efficiency"),
    Parameter("mc_eff_scale", "-", (0.8, 1.1), "multiplier on the motor efficiency map"),
    Parameter("ess_round_trip_eff", "-", (0.8, 0.995), "battery round-trip efficiency"),
    Parameter("max_regen", "-", (0.2, 1.0), "maximum fraction of braking energy recovered"),
    Parameter("mc_no_load_loss_kw", "kW", (0.0, 3.0),
              "constant motor/inverter loss added to the motor map (motor_map_with_no_load_loss)"),
)}


#: prefix of thermal-model parameters (fields of :class:`fastsim_panel.thermal.params.ThermalParams`)
THERMAL_PREFIX = "thermal."
#: search bounds of the thermal parameters most often calibrated (others: 0.25x to 4x the default)
THERMAL_BOUNDS: dict[str, tuple[float, float]] = {
    "fc_thermal_mass_kj_per_k": (5.0, 300.0),
    "fc_temp_eff_offset": (0.05, 0.95),
    "fc_temp_eff_slope_per_k": (1e-3, 3e-2),
    "fc_comb_heat_frac": (0.05, 0.6),
    "fc_diameter_m": (0.03, 0.6),
}


def _thermal_base(vehicle: Vehicle, conditions: dict):
    from fastsim_panel.conditions import Conditions
    from fastsim_panel.thermal import resolve_param_set

    return resolve_param_set(vehicle, Conditions(thermal=True, thermal_params=conditions.get("thermal_params")))


def _thermal_field(name: str):
    from fastsim_panel.thermal.params import ThermalParams

    fields = {f.name: f for f in dataclasses.fields(ThermalParams)}
    f = fields.get(name[len(THERMAL_PREFIX):])
    if f is None or not isinstance(f.default, float):
        return None
    return f


def apply_parameters(vehicle: Vehicle, values: dict[str, float], base: Vehicle | None = None) -> Vehicle:
    """The vehicle with calibrated parameter values applied.

    Scales (``fc_eff_scale``, ``mc_eff_scale``) multiply the maps of ``base`` (default:
    ``vehicle``), so repeated application does not compound.

    Parameters
    ----------
    vehicle : Vehicle
        Vehicle to change.
    values : dict of str to float
        Parameter name -> value (units of :data:`PARAMETERS`; scales are [-]).
    base : Vehicle, optional
        Vehicle the scale parameters multiply (default: ``vehicle``).
    """
    base = vehicle if base is None else base
    out = vehicle
    last = ("mc_no_load_loss_kw", "idle_fc_power_kw")  # on the scaled map and the final accessory load
    for name, value in sorted(values.items(), key=lambda kv: kv[0] in last):
        if name == "fc_eff_scale":
            scaled = _scale_fc_map(base, value)
            out = out.replace(fc_eff_map=scaled.fc_eff_map, fc_power_out_frac=scaled.fc_power_out_frac)
        elif name == "mc_eff_scale":
            scaled = _scale_mc_map(base, value)
            out = out.replace(mc_eff_map=scaled.mc_eff_map, mc_power_out_frac=scaled.mc_power_out_frac)
        elif name == "mc_no_load_loss_kw":
            # on the scaled map when mc_eff_scale is fitted too: proportional + constant loss
            scaled = _scale_mc_map(base, values["mc_eff_scale"]) if "mc_eff_scale" in values else base
            frac, eff = motor_map_with_no_load_loss(scaled, value)
            out = out.replace(mc_eff_map=eff, mc_power_out_frac=frac)
        elif name == "idle_fc_power_kw" and out.powertrain == Powertrain.CONV:
            frac, eff = fuel_map_with_idle_fuel(out, value)
            out = out.replace(idle_fc_power_kw=float(value), fc_eff_map=eff, fc_power_out_frac=frac)
        else:
            out = out.replace(**{name: float(value)})
    return out


def current_value(vehicle: Vehicle, name: str) -> float:
    """Starting value of a parameter (1 for scales; the vehicle's mass for ``mass_override_kg``; a
    conventional vehicle's idle fuel from its map).

    Parameters
    ----------
    vehicle : Vehicle
        The vehicle.
    name : str
        Parameter name (see :data:`PARAMETERS`).
    """
    if name in ("fc_eff_scale", "mc_eff_scale"):
        return 1.0
    if name == "mc_no_load_loss_kw":
        return 0.0
    if name == "idle_fc_power_kw" and vehicle.powertrain == Powertrain.CONV and vehicle.fc_max_power_kw > 0:
        from fastsim_panel.vehicle import fc_eff_map

        frac, eff = fc_eff_map(vehicle)  # the map's own fuel at idle (the field is FASTSim's hybrid idle setting)
        p_idle = idle_output_kw(vehicle)
        return float(p_idle / np.interp(p_idle / vehicle.fc_max_power_kw, frac, eff))
    if name == "mass_override_kg" and vehicle.mass_override_kg is None:
        from fastsim_panel.engine.components import vehicle_mass_kg

        return float(vehicle_mass_kg(vehicle))
    return float(getattr(vehicle, name))


@dataclass
class _Prepared:
    name: str
    cycle: object
    measured_kw: np.ndarray
    valid: np.ndarray
    lag_s: int
    tau_s: float
    attr: str
    conditions: dict


@dataclass
class CalibrationResult:
    """Outcome of :func:`calibrate`.

    Parameters
    ----------
    vehicle : Vehicle
        The calibrated vehicle (renamed when ``name`` was given).
    parameters : dict
        Parameter name -> fitted value (with ``unit`` and ``start`` in :meth:`to_dict`).
    objective : str
        ``"mae"`` (eq. 33) or ``"rmse"``.
    tune, holdout : list of dict
        Per recording: ``name``, ``lag_s``, before / after ``mae_kw``, ``rmse_kw``,
        ``energy_error_pct``.
    start : dict
        Starting parameter values.
    n_evaluations : int
        Number of model evaluations of the search.
    thermal_params : ThermalParams or None
        The calibrated thermal parameter set when ``thermal.*`` parameters were fitted (pass it
        as the ``thermal_params`` run condition).
    """

    vehicle: Vehicle
    parameters: dict
    objective: str
    tune: list
    holdout: list
    start: dict = field(default_factory=dict)
    n_evaluations: int = 0
    thermal_params: object = None

    def to_dict(self) -> dict:
        def unit(k):
            if k in PARAMETERS:
                return PARAMETERS[k].unit
            f = _thermal_field(k)
            return f.metadata.get("unit", "-") if f is not None else "-"

        return {"vehicle": self.vehicle.name, "objective": self.objective,
                "parameters": {k: {"value": v, "unit": unit(k), "start": self.start.get(k)}
                               for k, v in self.parameters.items()},
                "tune": self.tune, "holdout": self.holdout, "n_evaluations": self.n_evaluations}


def _prepare(recordings, vehicle, channel, simulate_fn, conditions, max_lag_s) -> list[_Prepared]:
    from fastsim_panel.recordings import load_recording

    out = []
    for rec in recordings:
        if isinstance(rec, (str, bytes)) or hasattr(rec, "__fspath__"):
            rec = load_recording(rec)
        chan = compare.pick_channel(rec, vehicle, channel)
        cyc = rec.to_cycle()
        meas = np.asarray(rec.channels[chan], float)
        finite = np.isfinite(meas)
        meas = np.where(finite, meas, 0.0)
        attr = compare.CHANNELS[chan]
        cond = dict(conditions(rec)) if callable(conditions) else dict(conditions)
        sim0 = np.asarray(getattr(simulate_fn(vehicle, cyc, **cond), attr), float)
        lag, tau = compare.estimate_sensor(meas, sim0, max_lag_s)
        meas_a, valid, _ = compare.align_measured(meas, finite, lag, cyc.speed_mps, chan)
        out.append(_Prepared(getattr(rec, "name", "recording"), cyc, meas_a, valid, lag, tau, attr, cond))
    return out


def _simulate_all(vehicle, extra: dict, prepared, simulate_fn) -> list[np.ndarray]:
    return [compare.first_order_lag(np.asarray(getattr(simulate_fn(vehicle, p.cycle, **{**p.conditions, **extra}),
                                                      p.attr), float), p.tau_s) for p in prepared]


def calibrate(vehicle: Vehicle, recordings: Sequence, parameters: Sequence[str] = ("fc_eff_scale", "idle_fc_power_kw"),
              *, holdout: Sequence = (), objective: str = "mae", channel: str | None = None,
              simulate_fn: Callable | None = None, conditions: dict | None = None,
              bounds: dict[str, tuple[float, float]] | None = None, name: str | None = None,
              max_lag_s: int = 5, maxiter: int = 60, method: str = "powell", pop_size: int = 24,
              seed: int = 1) -> CalibrationResult:
    """Fit vehicle parameters to recordings.

    Parameters
    ----------
    vehicle : Vehicle
        Starting vehicle (public specifications).
    recordings : sequence of Recording or path
        Tuning recordings (1 Hz speed [m/s] and measured energy channel [kW]; see
        :func:`fastsim_panel.recordings.load_recording`).
    parameters : sequence of str
        Names from :data:`PARAMETERS` (each with its unit there), or ``"thermal.<field>"`` for a
        numeric field of the thermal parameter set
        (:class:`fastsim_panel.thermal.params.ThermalParams`, e.g.
        ``thermal.fc_thermal_mass_kj_per_k`` [kJ/K]); those need ``thermal=True`` in ``conditions``.
    holdout : sequence of Recording or path
        Validation recordings, scored but not fitted.
    objective : {"mae", "rmse"}
        ``"mae"`` = eq. 33 time-averaged absolute error [kW]; ``"rmse"`` [kW].
    channel : str, optional
        Measured channel, a key of :data:`fastsim_panel.compare.CHANNELS`: ``fuel_power_kw``
        [kW], ``battery_power_kw`` [kW] or ``motor_power_kw`` (shaft power) [kW]; default from
        the powertrain (:func:`fastsim_panel.compare.pick_channel`).
    simulate_fn : callable, optional
        ``simulate_fn(vehicle, cycle, **conditions) -> SimResult``; default
        :func:`fastsim_panel.engine.simulate`.
    conditions : dict or callable, optional
        Run conditions of every recording (e.g. ``ambient_temp_c`` [degC]), or a function
        ``conditions(recording) -> dict`` giving each recording its own (e.g. its
        recorded air-conditioning power as ``aux_kw`` [kW]).
    bounds : dict, optional
        Override search bounds per parameter (``(low, high)`` in the parameter's unit); equal bounds
        hold a parameter at that value, applied with the fitted ones (e.g. a measured idle fuel).
    name : str, optional
        Name of the calibrated vehicle.
    max_lag_s : int
        Largest sensor delay searched [s].
    maxiter : int
        Optimiser iterations (Powell) or generations (NSGA-II).
    method : {"powell", "nsga2"}
        ``"powell"``: scipy's bounded Powell on the pooled objective.  ``"nsga2"``: pymoo's
        NSGA-II with one objective per tuning recording (the report tuned its thermal model
        with NSGA-III, sec. 3.4.2); the Pareto solution with the lowest pooled objective is
        returned.
    pop_size, seed : int
        NSGA-II population size [-] and random seed.

    Returns
    -------
    CalibrationResult

    Raises
    ------
    InputError
        Unknown parameter, method or objective, no tuning recording, a parameter the
        powertrain lacks, or a recording without a usable energy channel.
    """
    if simulate_fn is None:
        from fastsim_panel.engine import simulate as simulate_fn
    _check_calibrate_arguments(vehicle, recordings, parameters, method, objective)
    cond = conditions if callable(conditions) else dict(conditions or {})
    tune = _prepare(recordings, vehicle, channel, simulate_fn, cond, max_lag_s)
    hold = _prepare(holdout, vehicle, channel, simulate_fn, cond, max_lag_s)
    space = _SearchSpace.build(vehicle, list(parameters), cond if isinstance(cond, dict) else {}, bounds)
    obj = _Objective(space, tune, simulate_fn, compare.mae_kw if objective == "mae" else compare.rmse_kw)
    u_best = _optimise(obj, space.x0, method, maxiter, pop_size, seed)
    fitted = dict(zip(space.names, space.values(u_best).tolist(), strict=True))
    calibrated, extra = space.split(fitted)
    if name:
        calibrated = calibrated.replace(name=name)

    return CalibrationResult(calibrated, {k: round(v, 6) for k, v in fitted.items()}, objective,
                             _score(vehicle, calibrated, extra, tune, simulate_fn),
                             _score(vehicle, calibrated, extra, hold, simulate_fn),
                             space.start, obj.n_eval, extra.get("thermal_params"))


def standstill_fuel_kw(vehicle: Vehicle, recordings: Sequence, *,
                       stop_margin_s: int | Callable[[float], int] = 2, max_lag_s: int = 5,
                       simulate_fn: Callable | None = None) -> float:
    """Measured fuel power at standstill [kW]: a conventional vehicle's idle fuel.

    Stopped, an engine burns only its idle fuel, so it is measured where nothing else is
    consumed, as a battery car's base load is (``tests/synthetic/evaluate.py``): the mean of the
    recorded fuel power over the stopped seconds (speed < 0.1 m/s), with the sensor delay removed
    and only seconds stopped for ``stop_margin_s`` either side.  Pass it as ``idle_fc_power_kw``
    (:func:`fuel_map_with_idle_fuel`), fixed with equal bounds in :func:`calibrate`, before
    fitting the map scale and accessory load.

    Parameters
    ----------
    vehicle : Vehicle
        Starting vehicle (for the sensor delay estimate only).
    recordings : sequence of Recording or path
        Effect-free reference recordings with a ``fuel_power_kw`` channel [kW].
    stop_margin_s : int or callable
        Stopped seconds required either side of a standstill second [s], or a function of the
        channel's estimated sensor time constant [s] giving them (the synthetic evaluation passes
        the diagnosis' :func:`fastsim_panel.diagnosis.evidence.standstill_margin_s`: the first
        seconds of a stop still carry the smeared fuel of the driving before it).
    max_lag_s : int
        Largest sensor delay searched [s].
    simulate_fn : callable, optional
        As in :func:`calibrate`.

    Raises
    ------
    InputError
        fewer than 30 standstill seconds in all the recordings.
    """
    from scipy.ndimage import maximum_filter1d

    if simulate_fn is None:
        from fastsim_panel.engine import simulate as simulate_fn
    values = []
    for p in _prepare(recordings, vehicle, "fuel_power_kw", simulate_fn, {}, max_lag_s):
        margin = int(stop_margin_s(p.tau_s) if callable(stop_margin_s) else stop_margin_s)
        speed = np.asarray(p.cycle.speed_mps, float)
        stop = maximum_filter1d(speed, 2 * margin + 1, mode="nearest") < 0.1
        values.append(p.measured_kw[stop & p.valid])
    fuel = np.concatenate(values) if values else np.zeros(0)
    if len(fuel) < 30:
        raise InputError(Problem(f"idle fuel needs >= 30 standstill seconds in the recordings, got {len(fuel)}"))
    return float(np.mean(fuel))


def _check_calibrate_arguments(vehicle: Vehicle, recordings: Sequence, parameters: Sequence[str],
                               method: str, objective: str) -> None:
    """Every problem of :func:`calibrate`'s arguments at once, as one :class:`InputError`."""
    problems = [Problem(f"unknown calibration parameter '{p}'; known: {', '.join(PARAMETERS)}, or "
                        f"'{THERMAL_PREFIX}<field>' for a numeric thermal parameter")
                for p in parameters if p not in PARAMETERS and not (p.startswith(THERMAL_PREFIX) and _thermal_field(p))]
    if method not in ("powell", "nsga2"):
        problems.append(Problem(f"method must be 'powell' or 'nsga2', got '{method}'"))
    if objective not in ("mae", "rmse"):
        problems.append(Problem(f"objective must be 'mae' (eq. 33) or 'rmse', got '{objective}'"))
    if not recordings:
        problems.append(Problem("calibration needs at least one tuning recording"))
    if vehicle.powertrain == Powertrain.BEV and "fc_eff_scale" in parameters:
        problems.append(Problem(f"'fc_eff_scale' does not apply: vehicle '{vehicle.name}' has no fuel converter"))
    if problems:
        raise InputError(problems)


@dataclass
class _SearchSpace:
    """The fitted parameters on the unit cube: each parameter ``p`` is ``lo + u (hi - lo)``.

    ``names`` in the caller's order, ``thermal_names`` those of the thermal parameter set
    (``th_base`` their starting set), ``start`` the starting values in each parameter's unit,
    ``x0`` the start on the unit cube (clipped into it).
    """

    vehicle: Vehicle
    names: list[str]
    thermal_names: list[str]
    th_base: object
    start: dict[str, float]
    lo: np.ndarray
    hi: np.ndarray
    x0: np.ndarray

    @classmethod
    def build(cls, vehicle: Vehicle, names: list[str], base_cond: dict, bounds: dict | None) -> "_SearchSpace":
        thermal_names = [p for p in names if p.startswith(THERMAL_PREFIX)]
        th_base = _thermal_base(vehicle, base_cond) if thermal_names else None
        bnd, start = {}, {}
        for p in names:
            if p in thermal_names:
                field_name = p[len(THERMAL_PREFIX):]
                start[p] = float(getattr(th_base, field_name))
                default = THERMAL_BOUNDS.get(field_name, (0.25 * start[p], 4.0 * start[p]))
            else:
                start[p] = current_value(vehicle, p)
                default = PARAMETERS[p].bounds
            bnd[p] = (bounds or {}).get(p, default)
        lo = np.array([bnd[p][0] for p in names])
        hi = np.array([bnd[p][1] for p in names])
        span = np.where(hi > lo, hi - lo, 1.0)  # equal bounds hold a parameter at that value
        x0 = np.clip((np.array([start[p] for p in names]) - lo) / span, 0.0, 1.0)
        return cls(vehicle, names, thermal_names, th_base, start, lo, hi, x0)

    def values(self, u: np.ndarray) -> np.ndarray:
        """Parameter values (each in its unit) of a point ``u`` of the unit cube, clipped into it."""
        return self.lo + np.clip(u, 0.0, 1.0) * (self.hi - self.lo)

    def split(self, vals: dict) -> tuple[Vehicle, dict]:
        """The vehicle with the vehicle parameters applied, and the run conditions of the thermal ones."""
        veh_vals = {k: v for k, v in vals.items() if k not in self.thermal_names}
        extra = {}
        if self.thermal_names:
            extra["thermal_params"] = dataclasses.replace(
                self.th_base, **{k[len(THERMAL_PREFIX):]: float(vals[k]) for k in self.thermal_names})
        return apply_parameters(self.vehicle, veh_vals), extra

    def trial(self, u: np.ndarray) -> tuple[Vehicle, dict]:
        """:meth:`split` of the point ``u`` of the unit cube."""
        return self.split(dict(zip(self.names, self.values(u), strict=True)))


class _Objective:
    """The calibration error of a point of the search space, pooled or per tuning recording.

    A trial vehicle the engine refuses (:class:`InputError`) scores 1e9.  ``n_eval`` counts the
    evaluations of either form.
    """

    def __init__(self, space: _SearchSpace, tune: list, simulate_fn: Callable, err: Callable):
        self.space, self.tune, self.simulate_fn, self.err = space, tune, simulate_fn, err
        self.meas_all = np.concatenate([p.measured_kw for p in tune])
        self.valid_all = np.concatenate([p.valid for p in tune])
        self.n_eval = 0

    def pooled(self, u: np.ndarray) -> float:
        self.n_eval += 1
        try:
            sims = _simulate_all(*self.space.trial(u), self.tune, self.simulate_fn)
        except InputError:
            return 1e9
        return self.err(self.meas_all, np.concatenate(sims), self.valid_all)

    def per_recording(self, u: np.ndarray) -> list[float]:
        self.n_eval += 1
        try:
            sims = _simulate_all(*self.space.trial(u), self.tune, self.simulate_fn)
        except InputError:
            return [1e9] * len(self.tune)
        return [self.err(p.measured_kw, sim, p.valid) for p, sim in zip(self.tune, sims, strict=True)]


def _optimise(obj: _Objective, x0: np.ndarray, method: str, maxiter: int, pop_size: int, seed: int) -> np.ndarray:
    """The best point of the unit cube: bounded Powell on the pooled error, or NSGA-II."""
    if method == "powell":
        from scipy.optimize import minimize

        res = minimize(obj.pooled, x0, method="Powell", bounds=[(0.0, 1.0)] * len(x0),
                       options={"maxiter": maxiter, "xtol": 1e-3, "ftol": 1e-5})
        return res.x
    return _nsga2(obj.per_recording, obj.pooled, len(x0), x0, maxiter, pop_size, seed)


def _score(before_vehicle: Vehicle, after_vehicle: Vehicle, after_extra: dict, prepared,
           simulate_fn) -> list[dict]:
    """Before / after fit metrics of each prepared recording."""
    before = _simulate_all(before_vehicle, {}, prepared, simulate_fn)
    after = _simulate_all(after_vehicle, after_extra, prepared, simulate_fn)
    return [{"name": p.name, "lag_s": p.lag_s, "sensor_tau_s": p.tau_s,
             "before": compare.fit_metrics(p.measured_kw, b, p.valid),
             "after": compare.fit_metrics(p.measured_kw, a, p.valid)}
            for p, b, a in zip(prepared, before, after, strict=True)]


def score_recordings(vehicle: Vehicle, recordings: Sequence, *, reference: Vehicle | None = None,
          channel: str | None = None, conditions: dict | Callable | None = None,
          simulate_fn: Callable | None = None, max_lag_s: int = 5) -> list[dict]:
    """Score a vehicle on recordings the way :func:`calibrate` scores its held-out set.

    The sensor delay and lag of each recording are estimated with ``reference`` (default
    ``vehicle``), e.g. the public-specification vehicle, so that before / after compare alike.

    Parameters
    ----------
    vehicle : Vehicle
        The vehicle scored (``after``).
    recordings : sequence of Recording or path
        Recordings (1 Hz speed [m/s], measured energy channel [kW]).
    reference : Vehicle, optional
        The vehicle scored as ``before`` and used for the sensor estimate.
    channel, conditions, simulate_fn, max_lag_s
        As for :func:`calibrate` (``max_lag_s`` [s]).

    Returns
    -------
    list of dict
        Per recording: ``name``, ``lag_s``, ``sensor_tau_s``, ``before`` (``reference``) and
        ``after`` (``vehicle``) metrics ``mae_kw``, ``rmse_kw``, ``energy_error_pct``.
    """
    if simulate_fn is None:
        from fastsim_panel.engine import simulate as simulate_fn
    reference = vehicle if reference is None else reference
    cond = conditions if callable(conditions) else dict(conditions or {})
    prep = _prepare(recordings, reference, channel, simulate_fn, cond, max_lag_s)
    return _score(reference, vehicle, {}, prep, simulate_fn)


def _nsga2(per_recording: Callable, pooled: Callable, n_var: int, x0: np.ndarray, n_gen: int,
           pop_size: int, seed: int) -> np.ndarray:
    """Multi-objective search (one objective per recording) on the unit box; returns the
    Pareto-front member with the lowest pooled objective."""
    from pymoo.algorithms.moo.nsga2 import NSGA2
    from pymoo.core.problem import ElementwiseProblem
    from pymoo.optimize import minimize as moo_minimize

    n_obj = len(per_recording(np.asarray(x0)))

    class _Problem(ElementwiseProblem):
        def __init__(self):
            super().__init__(n_var=n_var, n_obj=n_obj, xl=np.zeros(n_var), xu=np.ones(n_var))

        def _evaluate(self, x, out, *args, **kwargs):
            out["F"] = per_recording(x)

    rng = np.random.default_rng(seed)
    start = np.vstack([np.asarray(x0, float)[None, :], rng.random((pop_size - 1, n_var))])
    res = moo_minimize(_Problem(), NSGA2(pop_size=pop_size, sampling=start), ("n_gen", n_gen),
                       seed=seed, verbose=False)
    xs = np.atleast_2d(res.X)
    return xs[int(np.argmin([pooled(x) for x in xs]))]


# ----------------------------------------------------------------------------- writing rows

def write_vehicle_csv(vehicles: Sequence[Vehicle], path, overwrite: bool = False) -> Path:
    """Write vehicles as rows of a FASTSim vehicle-database CSV (``FASTSim_py_veh_db.csv`` columns).

    Readable by :func:`fastsim_panel.workbook.read_fastsim_csv`.  Refuses to replace an
    existing file unless ``overwrite``.

    Parameters
    ----------
    vehicles : sequence of Vehicle
        Vehicles to write, one row each.
    path : str or os.PathLike
        Output CSV file.
    overwrite : bool, default False
        Replace an existing file.
    """
    from fastsim_panel.workbook import vehicle_to_row

    path = Path(path)
    rows = [vehicle_to_row(v) for v in vehicles]
    for i, row in enumerate(rows, start=1):
        if "selection" in row:
            row["selection"] = i

    def write(tmp):
        with open(tmp, "w", newline="", encoding="utf-8") as fh:
            w = csv.DictWriter(fh, fieldnames=list(rows[0]))
            w.writeheader()
            for row in rows:
                w.writerow({k: ("" if v is None else v) for k, v in row.items()})

    path.parent.mkdir(parents=True, exist_ok=True)
    return atomic_write(path, write, overwrite=overwrite)


def write_calibrated_workbook(vehicle: Vehicle, out_path, workbook=None, overwrite: bool = False) -> Path:
    """A new workbook: every vehicle of ``workbook`` (default: bundled) plus the calibrated one.

    A vehicle of the same name is replaced by the calibrated one; the input workbook is
    never modified (``out_path`` must not exist unless ``overwrite``).

    Parameters
    ----------
    vehicle : Vehicle
        The calibrated vehicle.
    out_path : str or os.PathLike
        Output ``.xlsx`` file.
    workbook : str or os.PathLike, optional
        Workbook whose vehicles are copied; default: the bundled workbook.
    overwrite : bool
        Allow replacing an existing ``out_path``.
    """
    from fastsim_panel.workbook import load_workbook, write_workbook

    wb = load_workbook(workbook) if workbook is not None else load_workbook()
    vehicles = dict(wb.vehicles)
    vehicles[vehicle.name] = vehicle
    return write_workbook(list(vehicles.values()), out_path, template=wb.path, overwrite=overwrite)


def calibrated_vehicles_path() -> Path:
    """The bundled calibrated-vehicle rows (``fastsim_panel/data/calibrated_vehicles.csv``)."""
    return Path(__file__).resolve().parent / "data" / "calibrated_vehicles.csv"


def bundled_calibrated_vehicles() -> dict[str, Vehicle]:
    """The bundled calibrated vehicles by name (``2018 Toyota Camry XLE``, ``2014 BMW i3 60Ah``).

    Reproduced by ``scripts/calibrate_camry.py`` and ``scripts/calibrate_i3.py``; the bundled
    workbook includes them once its build appends this file.
    """
    from fastsim_panel.workbook import read_fastsim_csv

    path = calibrated_vehicles_path()
    if not path.exists():
        return {}
    vehicles, problems = read_fastsim_csv(path)
    if problems:
        raise InputError(problems)
    return vehicles


def find_vehicle(name: str, workbook=None) -> Vehicle:
    """A vehicle by name from ``workbook`` (default: bundled), else from the bundled calibrated rows.

    Parameters
    ----------
    name : str
        Vehicle name (``Scenario name``).
    workbook : str or os.PathLike, optional
        Workbook to look in; default: the bundled workbook.

    Raises
    ------
    InputError
        The name is in neither, with the closest names as a hint.
    """
    import difflib

    from fastsim_panel.workbook import load_workbook

    wb = load_workbook(workbook) if workbook is not None else load_workbook()
    if name in wb.vehicles:
        return wb.vehicles[name]
    extra = bundled_calibrated_vehicles() if workbook is None else {}
    if name in extra:
        return extra[name]
    names = list(wb.vehicles) + [n for n in extra if n not in wb.vehicles]
    close = difflib.get_close_matches(name, names, n=3, cutoff=0.4)
    hint = f"; did you mean {', '.join(repr(c) for c in close)}?" if close else ""
    raise InputError(Problem(f"vehicle '{name}' is not in the workbook ({len(wb.vehicles)} vehicles){hint}",
                             file=str(workbook) if workbook else str(wb.path), sheet=wb.sheet_name))


def field_names() -> list[str]:
    """Vehicle input field names (for documentation of :data:`PARAMETERS`)."""
    return [f.name for f in dataclasses.fields(Vehicle)]
