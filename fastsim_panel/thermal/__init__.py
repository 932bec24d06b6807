"""Thermal states and ambient physics: FASTSim Hot networks, engine warm-up model, HVAC.

Swappable submodels chosen by a named parameter set (:func:`get_param_set`): the semi-empirical
engine warm-up model (report 3.4, Table 3) or the oil/coolant network (3.3.1), with the catalyst,
cabin/HVAC, battery and motor lumps (3.3.1-3.3.3).  The engine kernel drives them through the
two numba functions of :mod:`.step`; :func:`simulate_on_trace` drives them with prescribed power
traces (e.g. to turn a warm simulation or recording into a cold-start one).

Layering: the engine calls this package's per-step physics (:mod:`.step`, :mod:`.layout`,
:mod:`.network`, :mod:`.params`, :mod:`.ambient`) and packs its vectors with
:func:`initial_state` / :func:`pack_params`, so no module of the package, this one included,
imports the engine or an analysis; the analyses built on it (:func:`simulate_on_trace`,
:mod:`.tuning`) run the thermal models on given traces, without the engine.

Public API::

    initial_state(vehicle, conditions) -> ndarray[N_STATE]
    pack_params(vehicle, conditions) -> ndarray[N_PARAMS]
    get_param_set(name), list_param_sets(), param_set_fields(), ThermalParams
    param_set_from_mapping(row, sheet=..., row=...), register_param_set(params)
    use_workbook_sets(vehicle_workbook) -> VehicleWorkbook   (the workbook's Thermal sheet sets)
    simulate_on_trace(speed_mps, fc_out_kw, fc_fuel_warm_kw, ...) -> ThermalTrace
    air_density_kg_per_m3(temp_c, altitude_m, pressure_pa), pressure_at_altitude_pa(altitude_m)

Bundled parameter sets (``list_param_sets()``; data in ``fastsim_panel/data/thermal``):
``car_si`` (default for SI conventional cars; engine = Table 3), ``car_si_network`` (oil/coolant
network), ``car_diesel``, ``hybrid``, ``phev``, ``bev`` (heat pump), ``bev_ptc``,
``fusion_2011_tuned`` (Table 3 verbatim, HVAC off) and ``camry_2018_d3`` (tuned to ANL D3 test
61811011).  A run picks one with ``thermal_params=`` (a name or a :class:`ThermalParams`).

Validation (tests/test_thermal_validation.py, test_thermal_engine_e2e.py): FASTSim 2.1.5's
thermal Fusion (cold-start penalty and warm-up shape), the D3 Camry cold start (held-out
prediction), repeated US06 at -17.8 degC (Figure ES-6 shape), DOE cold-weather fuel-economy loss,
AAA 2019 BEV range loss and the TUM BMW i3 winter heater power.

References
----------
Gonder, J. et al., "FASTSim Validation Report", NREL/TP-5400-81097, 2021, sections 3.3-3.4.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numba import njit

from fastsim_panel.conditions import Conditions
from fastsim_panel.errors import InputError, Problem
from fastsim_panel.thermal.ambient import air_density_kg_per_m3, pressure_at_altitude_pa
from fastsim_panel.thermal.layout import (
    BATTERY_TEMP_C,
    CABIN_TEMP_C,
    CATALYST_TEMP_C,
    ENGINE_TEMP_C,
    FC_EFF_FACTOR,
    MOTOR_TEMP_C,
    N_STATE,
    OIL_TEMP_C,
    STATE_NAMES,
)
from fastsim_panel.thermal.network import fc_temp_eff_factor
from fastsim_panel.thermal.params import (
    N_PARAMS,
    PowertrainCode,
    ThermalParams,
    default_set_name,
    get_param_set,
    list_param_sets,
    pack_param_set,
    param_set_fields,
    param_set_from_mapping,
    powertrain_code,
    register_param_set,
    validate_param_set,
)
from fastsim_panel.thermal.step import engine_on_requested, thermal_demand, thermal_update
from fastsim_panel.vehicle import Powertrain, Vehicle

from .._numba_cache import CacheGuard, import_array_math
from .workbook_sets import use_workbook_sets, workbook_param_sets

_THERMAL_DIR = Path(__file__).resolve().parent
#: the thermal package's numba cache, dropped when any thermal source (or units) changes
THERMAL_CACHE = CacheGuard(
    stamp_name="thermal.deps-sha256",
    anchor=_THERMAL_DIR / "step.py",
    modules=(*(p.stem for p in sorted(_THERMAL_DIR.glob("*.py"))),),
    dependencies=lambda: [*sorted(_THERMAL_DIR.glob("*.py")), _THERMAL_DIR.parent / "units.py"],
)
# numba compiles lazily: no thermal function has been loaded from the disk cache yet
THERMAL_CACHE.invalidate_stale()
import_array_math()  # numba's BLAS check without all of scipy.linalg

__all__ = [
    "N_PARAMS", "N_STATE", "STATE_NAMES", "ThermalParams", "ThermalTrace",
    "air_density_kg_per_m3", "engine_on_requested", "get_param_set", "initial_state",
    "list_param_sets", "pack_params", "param_set_fields", "param_set_from_mapping",
    "pressure_at_altitude_pa", "register_param_set",
    "resolve_param_set", "simulate_on_trace", "thermal_demand", "thermal_update",
    "use_workbook_sets", "validate_param_set", "workbook_param_sets",
]

HOT_START_CATALYST_MARGIN_K = 100.0  # a hot-start catalyst sits this far above light-off


def _first_value(x) -> float:
    a = np.asarray(x, dtype=float).ravel()
    if a.size == 0 or not np.all(np.isfinite(a)):
        raise InputError(Problem(f"must be finite numbers, got {x!r}", column="ambient_temp_c"))
    return float(a[0])


def resolve_param_set(vehicle: Vehicle, conditions: Conditions | None = None) -> ThermalParams:
    """The parameter set a run uses: ``conditions.thermal_params`` by name (or a
    :class:`ThermalParams` instance, used as given), else the vehicle's ``thermal_param_set``,
    else the default for the vehicle class (:func:`fastsim_panel.thermal.params.default_set_name`).

    Parameters
    ----------
    vehicle : Vehicle
        The vehicle (``thermal_param_set``, powertrain and fuel-converter type).
    conditions : Conditions, optional
        Conditions of the run (``thermal_params``).
    """
    name = conditions.thermal_params if conditions is not None else None
    if isinstance(name, ThermalParams):  # a per-run set, e.g. scaled to the engine's size
        validate_param_set(name)
        return name
    if name is None:
        name = vehicle.thermal_param_set
    if name is None:
        name = default_set_name(vehicle.powertrain, vehicle.fc_eff_type)
    return get_param_set(name)


def _initial_from(p: ThermalParams, ambient0_c: float, init_temp_c: float | None,
                  has_engine: bool = True) -> np.ndarray:
    state = np.zeros(N_STATE)
    # a hot start is a warm vehicle (just driven, or preconditioned): battery and motor at least
    # at the cabin set-point, warmer only when the ambient is
    warm_electric = max(p.cab_setpoint_c, ambient0_c)
    if init_temp_c is None and not has_engine:  # hot start of a BEV: no engine or catalyst
        state[ENGINE_TEMP_C:MOTOR_TEMP_C + 1] = ambient0_c
        state[CABIN_TEMP_C] = p.cab_setpoint_c if p.hvac_enabled else ambient0_c
        state[BATTERY_TEMP_C] = warm_electric
        state[MOTOR_TEMP_C] = warm_electric
    elif init_temp_c is None:  # hot start: engine and catalyst warm, cabin at set-point
        warm = max(p.tstat_open_full_c, ambient0_c)
        state[ENGINE_TEMP_C] = warm
        state[OIL_TEMP_C] = warm
        state[CATALYST_TEMP_C] = max(p.cat_lightoff_c + HOT_START_CATALYST_MARGIN_K, ambient0_c)
        state[CABIN_TEMP_C] = p.cab_setpoint_c if p.hvac_enabled else ambient0_c
        state[BATTERY_TEMP_C] = warm_electric
        state[MOTOR_TEMP_C] = warm_electric
    else:  # soaked at init_temp_c
        t0 = float(init_temp_c)
        if not (math.isfinite(t0) and -60.0 <= t0 <= 80.0):
            raise InputError(Problem(f"must lie in [-60, 80] degC, got {init_temp_c!r}", column="init_temp_c"))
        for i in (ENGINE_TEMP_C, OIL_TEMP_C, CATALYST_TEMP_C, CABIN_TEMP_C, BATTERY_TEMP_C, MOTOR_TEMP_C):
            state[i] = t0
    # the factor the first step will see (eq. 20), so that history row 0 is consistent
    lump = OIL_TEMP_C if p.engine_model == "network" else ENGINE_TEMP_C
    state[FC_EFF_FACTOR] = fc_temp_eff_factor(state[lump], pack_param_set(p, PowertrainCode.CONV))
    return state


def initial_state(vehicle: Vehicle, conditions: Conditions | None = None) -> np.ndarray:
    """Thermal state at the start of a run [degC entries, see :mod:`.layout`].

    ``conditions.init_temp_c`` given: every lump soaked at that temperature (cold start);
    ``None``: hot start (engine at the fully-open thermostat temperature, catalyst lit, cabin at
    the set-point, battery and motor at the cabin set-point or the ambient, whichever is warmer).

    Parameters
    ----------
    vehicle : Vehicle
        The vehicle (parameter set and whether it has an engine).
    conditions : Conditions, optional
        Conditions of the run (``init_temp_c``, ``ambient_temp_c`` [degC], ``thermal_params``);
        default: ``Conditions(thermal=True)``.
    """
    c = conditions if conditions is not None else Conditions(thermal=True)
    p = resolve_param_set(vehicle, c)
    return _initial_from(p, _first_value(c.ambient_temp_c), c.init_temp_c,
                         has_engine=vehicle.powertrain is not Powertrain.BEV)


def pack_params(vehicle: Vehicle, conditions: Conditions | None = None) -> np.ndarray:
    """Packed float64 parameter vector for the kernel hook (layout ``params.P_*``).

    With ``conditions.thermal`` false the vector switches the hook off exactly.

    Parameters
    ----------
    vehicle : Vehicle
        The vehicle (parameter set and powertrain).
    conditions : Conditions, optional
        Conditions of the run (``thermal``, ``thermal_params``, ``solar_w_per_m2`` [W/m2]);
        default: ``Conditions(thermal=True)``.
    """
    c = conditions if conditions is not None else Conditions(thermal=True)
    p = resolve_param_set(vehicle, c)
    return pack_param_set(p, powertrain_code(vehicle.powertrain), float(c.solar_w_per_m2),
                          model_on=bool(c.thermal))


@dataclass(frozen=True)
class ThermalTrace:
    """Result of :func:`simulate_on_trace`: per-step state history and the cold fuel power.

    Parameters
    ----------
    history : ndarray, shape (n, N_STATE)
        State at the end of each step (row 0 = initial state); columns named by ``STATE_NAMES``.
    fuel_kw : ndarray, shape (n,)
        Fuel power with the thermal efficiency factor applied [kW].
    params : ThermalParams
        The parameter set used.
    """

    history: np.ndarray
    fuel_kw: np.ndarray
    params: ThermalParams

    def __getattr__(self, name: str):
        if name in STATE_NAMES:
            return self.history[:, STATE_NAMES.index(name)]
        raise AttributeError(name)

    def to_dataframe(self, dt_s: float = 1.0):
        """Per-step table: ``time_s``, ``fuel_kw`` and one column per state entry (pandas).

        Parameters
        ----------
        dt_s : float, default 1
            Step length of the trace [s] (``time_s`` column).
        """
        import pandas as pd  # the thermal package itself never needs pandas

        df = pd.DataFrame(self.history, columns=list(STATE_NAMES))
        df.insert(0, "fuel_kw", self.fuel_kw)
        df.insert(0, "time_s", np.arange(len(self.fuel_kw)) * dt_s)
        return df


@njit(cache=True)
def _drive(state, params, dt_s, speed_mps, ambient_c, fc_out_kw, fc_fuel_warm_kw, ess_loss_kw,
           mc_loss_kw, hist, fuel_kw):
    n = speed_mps.shape[0]
    hist[0, :] = state
    fuel_kw[0] = fc_fuel_warm_kw[0]
    for i in range(1, n):
        f, _aux = thermal_demand(state, params, dt_s, speed_mps[i - 1], ambient_c[i])
        fuel = fc_fuel_warm_kw[i] / f if fc_fuel_warm_kw[i] > 0.0 else 0.0
        fuel_kw[i] = fuel
        thermal_update(state, params, dt_s, speed_mps[i], ambient_c[i], fuel, fc_out_kw[i], 0.0,
                       ess_loss_kw[i], mc_loss_kw[i])
        hist[i, :] = state


def _as_trace(name: str, x, n: int) -> np.ndarray:
    a = np.asarray(x, dtype=float)
    if a.ndim == 0:
        a = np.full(n, float(a))
    if a.shape != (n,):
        raise InputError(Problem(f"must have {n} values (one per step), got shape {a.shape}", column=name))
    if not np.all(np.isfinite(a)):
        raise InputError(Problem(f"must be finite; first bad value at step {int(np.argmin(np.isfinite(a)))}",
                                 column=name))
    return np.ascontiguousarray(a)


def simulate_on_trace(speed_mps, fc_out_kw, fc_fuel_warm_kw, *, param_set: str | ThermalParams = "car_si",
                      powertrain: Powertrain = Powertrain.CONV, ambient_temp_c=22.0,
                      init_temp_c: float | None = None, solar_w_per_m2: float = 0.0,
                      ess_loss_kw=0.0, mc_loss_kw=0.0, dt_s: float = 1.0) -> ThermalTrace:
    """Drive the thermal model with prescribed power traces (no engine kernel needed).

    The step sequence is the kernel's (``thermal_demand`` then ``thermal_update``).  The engine's
    cold fuel power is the warm fuel power divided by the efficiency factor (eq. 20), and it is
    this cold fuel power that heats the engine.  HVAC load is computed (``hvac_kw`` column) but
    not fed back into shaft power.

    Parameters
    ----------
    speed_mps : array (n,)
        Vehicle speed [m/s].
    fc_out_kw : array (n,)
        Engine shaft power [kW] (e.g. FASTSim's ``fc_out_kw``).
    fc_fuel_warm_kw : array (n,)
        Fuel power of a warm engine on the same trace [kW].
    param_set : str or ThermalParams
        Parameter set (name or object).
    powertrain : Powertrain
        Thermal architecture.
    ambient_temp_c : float or array (n,)
        Ambient temperature [degC].
    init_temp_c : float, optional
        Soak temperature [degC] (cold start); ``None`` = hot start.
    solar_w_per_m2 : float
        Solar irradiance on the cabin [W/m2].
    ess_loss_kw, mc_loss_kw : float or array (n,)
        Battery and motor loss powers [kW].
    dt_s : float
        Step [s].
    """
    speed = np.asarray(speed_mps, dtype=float)
    n = speed.shape[0] if speed.ndim == 1 else 0
    if n < 2:
        raise InputError(Problem("needs at least 2 steps", column="speed_mps"))
    if not (math.isfinite(dt_s) and dt_s > 0.0):
        raise InputError(Problem(f"must be > 0, got {dt_s!r}", column="dt_s"))
    speed = _as_trace("speed_mps", speed, n)
    out = _as_trace("fc_out_kw", fc_out_kw, n)
    fuel_warm = _as_trace("fc_fuel_warm_kw", fc_fuel_warm_kw, n)
    amb = _as_trace("ambient_temp_c", ambient_temp_c, n)
    ess = _as_trace("ess_loss_kw", ess_loss_kw, n)
    mc = _as_trace("mc_loss_kw", mc_loss_kw, n)
    p = get_param_set(param_set) if isinstance(param_set, str) else param_set
    params = pack_param_set(p, powertrain_code(powertrain), solar_w_per_m2)
    state = _initial_from(p, float(amb[0]), init_temp_c, has_engine=powertrain is not Powertrain.BEV)
    hist = np.empty((n, N_STATE))
    fuel = np.empty(n)
    _drive(state, params, float(dt_s), speed, amb, out, fuel_warm, ess, mc, hist, fuel)
    return ThermalTrace(history=hist, fuel_kw=fuel, params=p)

