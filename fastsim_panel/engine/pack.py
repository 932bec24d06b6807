"""Packing vehicles, cycles and conditions into the kernel's float arrays.

The only place where the model objects (:class:`~fastsim_panel.vehicle.Vehicle`,
:class:`~fastsim_panel.cycle.Cycle`, :class:`~fastsim_panel.conditions.Conditions`)
meet the numeric layout of :mod:`.layout`.

Packing is cached (:func:`packed_vehicle`, :func:`packed_cycle`): a vehicle is packed once per
set of the conditions that enter its parameters, a cycle once per set of scalar conditions, so a
repeated ``simulate`` costs little more than the kernel.  The caches are keyed on the object's
identity and hold it weakly (an entry goes when its object is garbage-collected); a vehicle is
only cached when it is hashable (a frozen dataclass of numbers, tuples and enums, hence
immutable), a cycle's entry is checked against the bytes of its arrays on every hit (a
``Cycle`` is frozen but its arrays are writable).
"""

from __future__ import annotations

import math
import weakref

import numpy as np

from ..conditions import Conditions
from ..cycle import Cycle
from ..errors import InputError, Problem
from ..thermal import initial_state, pack_params
from ..thermal.ambient import air_density_kg_per_m3
from ..thermal.layout import N_STATE
from ..units import AIR_DENSITY_KG_PER_M3, GRAVITY_MPS2
from ..vehicle import FcType, Powertrain, Vehicle
from . import components as comp
from . import layout as L

_PT_CODE = {Powertrain.CONV: L.PT_CONV, Powertrain.HEV: L.PT_HEV,
            Powertrain.PHEV: L.PT_PHEV, Powertrain.BEV: L.PT_BEV}

# FASTSim SimDriveParams defaults
SIM_COUNT_MAX = 30  # max. charge-balance iterations of an HEV
NEWTON_GAIN = 0.9
NEWTON_MAX_ITER = 100
NEWTON_XTOL = 1e-9

def _per_step(value, n: int, name: str, cycle: Cycle) -> np.ndarray:
    """Broadcast a scalar or per-step condition to the cycle length, with a clear error."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise InputError(Problem(f"condition '{name}' must be a number or an array of numbers, got {value!r}",
                                 column=name)) from None
    if arr.ndim == 0:
        if not np.isfinite(arr):
            raise InputError(Problem(f"condition '{name}' must be finite, got {value!r}", column=name))
        return np.full(n, float(arr))
    if arr.shape != (n,):
        raise InputError(Problem(f"condition '{name}' has {arr.size} values but cycle '{cycle.name}' "
                                 f"has {n} steps; give a scalar or one value per step", column=name))
    if not np.all(np.isfinite(arr)):
        raise InputError(Problem(f"condition '{name}' contains non-finite values", column=name))
    return arr


def step_inputs(cycle: Cycle, cond: Conditions) -> np.ndarray:
    """Per-step inputs (N_IN, n) of one run: time, target speed, grade, air density, wind, aux, ambient.

    Air density: ``air_density_kg_per_m3`` when given; else from the ISA pressure at
    ``altitude_m`` and the ambient temperature (ideal gas) when the altitude is not 0,
    or when the thermal model is on and the ambient differs from 22 degC; else FASTSim's
    1.2 kg/m3 (so that default conditions reproduce FASTSim exactly).

    Parameters
    ----------
    cycle : Cycle
        The cycle of the run.
    cond : Conditions
        Conditions of the run (air density, wind, auxiliary load, ambient temperature).

    Raises
    ------
    InputError
        for a cycle that is not strictly increasing in time, negative or non-finite
        speeds, or a per-step condition of the wrong length.
    """
    n = len(cycle)
    problems = []
    t = np.asarray(cycle.time_s, float)
    v = np.asarray(cycle.speed_mps, float)
    if n < 2:
        problems.append(Problem(f"cycle '{cycle.name}' needs at least 2 points, has {n}", column="time_s"))
    elif not np.all(np.diff(t) > 0):
        k = int(np.argmax(~(np.diff(t) > 0))) + 1
        problems.append(Problem(f"cycle '{cycle.name}': time must strictly increase (step {k})", column="time_s", row=k + 1))
    if n and (not np.all(np.isfinite(v)) or v.min() < 0):
        problems.append(Problem(f"cycle '{cycle.name}': speed must be finite and >= 0", column="speed_mps"))
    if problems:
        raise InputError(problems)
    out = np.empty((L.N_IN, n))
    out[L.IN_TIME_S] = t
    out[L.IN_SPEED_MPS] = v
    out[L.IN_GRADE] = cycle.grade if cond.grade is None else _per_step(cond.grade, n, "grade", cycle)
    ambient = _per_step(cond.ambient_temp_c, n, "ambient_temp_c", cycle)
    out[L.IN_AMBIENT_C] = ambient
    if cond.air_density_kg_per_m3 is not None:
        rho = _per_step(cond.air_density_kg_per_m3, n, "air_density_kg_per_m3", cycle)
    elif cond.altitude_m != 0.0 or (cond.thermal and np.any(ambient != 22.0)):
        try:
            rho = np.broadcast_to(air_density_kg_per_m3(temp_c=ambient, altitude_m=cond.altitude_m), (n,)).copy()
        except ValueError as exc:
            raise InputError(Problem(f"air density from altitude and temperature: {exc}", column="altitude_m")) from None
    else:
        rho = np.full(n, AIR_DENSITY_KG_PER_M3)
    if np.any(rho <= 0):
        raise InputError(Problem("air density must be > 0", column="air_density_kg_per_m3"))
    out[L.IN_AIR_DENSITY] = rho
    out[L.IN_HEADWIND_MPS] = _per_step(cond.headwind_mps, n, "headwind_mps", cycle)
    out[L.IN_AUX_EXTRA_KW] = _per_step(cond.aux_kw, n, "aux_kw", cycle)
    return out


def vehicle_params(veh: Vehicle, cond: Conditions, init_soc: float | None = None):
    """Scalar parameter vector (N_PAR,) and efficiency tables of one run.

    Parameters
    ----------
    veh : Vehicle
        The vehicle of the run.
    cond : Conditions
        Conditions of the run.
    init_soc : float, optional
        Initial battery state of charge [-]; ``None`` uses FASTSim's default for the powertrain.

    Raises
    ------
    InputError
        when the vehicle breaks a rule the simulation relies on.
    """
    mass = _checked_mass_kg(veh, cond, init_soc, comp.check_vehicle(veh), comp.vehicle_mass_kg(veh))
    fc_kw_out, fc_eff = comp.fc_eff_curve(veh)
    mc_kw_out, mc_kw_in, mc_eff = comp.mc_eff_curve(veh)
    p = np.zeros(L.N_PAR)
    p[L.P_DRAG_COEF] = veh.drag_coef
    p[L.P_FRONTAL_AREA_M2] = veh.frontal_area_m2
    p[L.P_FS_MAX_KW] = veh.fs_max_power_kw
    p[L.P_FS_TIME_TO_PEAK_S] = veh.fs_time_to_peak_s
    p[L.P_FC_MAX_KW] = veh.fc_max_power_kw
    p[L.P_FC_TIME_TO_PEAK_S] = veh.fc_time_to_peak_s
    p[L.P_MIN_FC_TIME_ON_S] = veh.min_fc_time_on_s
    p[L.P_IDLE_FC_KW] = veh.idle_fc_power_kw
    p[L.P_FC_FUEL_CUT_MPS] = veh.fc_fuel_cut_speed_mps
    p[L.P_MC_MAX_KW] = veh.mc_max_power_kw
    p[L.P_MC_TIME_TO_PEAK_S] = veh.mc_time_to_peak_s
    p[L.P_ESS_MAX_KW] = veh.ess_max_power_kw
    p[L.P_ESS_MAX_KWH] = veh.ess_max_energy_kwh
    p[L.P_ESS_RTE] = veh.ess_round_trip_eff
    p[L.P_MIN_SOC] = veh.min_soc
    p[L.P_MAX_SOC] = veh.max_soc
    p[L.P_WHEEL_INERTIA_KG_M2] = veh.wheel_inertia_kg_m2
    p[L.P_NUM_WHEELS] = veh.num_wheels
    p[L.P_WHEEL_RADIUS_M] = veh.wheel_radius_m
    p[L.P_ESS_DISCHG_FRAC] = veh.ess_dischg_to_fc_max_eff_frac
    p[L.P_ESS_CHG_FRAC] = veh.ess_chg_to_fc_max_eff_frac
    p[L.P_ACCEL_BUF_SPEED_MPS] = veh.max_accel_buffer_speed_mps
    p[L.P_ACCEL_BUF_FRAC] = veh.max_accel_buffer_frac_of_usable_soc
    p[L.P_HIGH_ACC_BUF_FRAC] = veh.high_accel_buffer_frac
    p[L.P_FC_ON_SPEED_MPS] = veh.fc_on_speed_mps
    p[L.P_FC_ON_KW] = veh.fc_on_power_demand_kw
    p[L.P_MAX_REGEN] = veh.max_regen
    p[L.P_STOP_START] = float(bool(veh.stop_start))
    p[L.P_ESS_TO_FUEL_OK] = veh.ess_to_fuel_ok_error
    p[L.P_ALT_EFF] = veh.alt_eff
    p[L.P_AUX_KW] = veh.aux_power_kw
    p[L.P_TRANS_EFF] = veh.trans_eff
    p[L.P_PT_TYPE] = _PT_CODE[veh.powertrain]
    p[L.P_IS_H2FC] = float(veh.fc_eff_type is FcType.H2FC)
    p[L.P_NO_ELEC_SYS] = float(not comp.has_electric_drive(veh))
    p[L.P_NO_ELEC_AUX] = float(comp.aux_on_engine(veh))
    p[L.P_MAX_TRAC_MPS2] = comp.max_traction_accel_mps2(veh)
    p[L.P_MAX_FC_EFF_KW] = fc_kw_out[int(np.argmax(fc_eff))]
    p[L.P_MC_PEAK_EFF] = float(mc_eff.max())
    p[L.P_MC_MAX_ELEC_IN_KW] = float(mc_kw_in.max())
    p[L.P_REGEN_A] = comp.REGEN_A
    p[L.P_REGEN_B] = comp.REGEN_B
    p[L.P_GRAVITY_MPS2] = GRAVITY_MPS2
    p[L.P_SIM_COUNT_MAX] = SIM_COUNT_MAX
    p[L.P_NEWTON_GAIN] = NEWTON_GAIN
    p[L.P_NEWTON_MAX_ITER] = NEWTON_MAX_ITER
    p[L.P_NEWTON_XTOL] = NEWTON_XTOL
    p[L.P_MC_IN_MONOTONIC] = float(bool(np.all(np.diff(mc_kw_in) >= 0)))
    p[L.P_SS_AUX_BATT] = float(bool(veh.stop_start and veh.stop_start_aux_battery
                                    and veh.powertrain is Powertrain.CONV and not comp.has_electric_drive(veh)))
    p[L.P_SS_BATT_RTE] = comp.STOP_START_BATTERY_RTE
    p[L.P_SS_RECHARGE_MAX_KW] = comp.STOP_START_RECHARGE_MAX_KW
    p[L.P_SS_USABLE_KJ] = comp.STOP_START_BATTERY_USABLE_KJ
    _set_run_entries(p, veh, cond, init_soc, mass)
    fc_tab = np.stack([fc_kw_out, fc_eff])
    mc_tab = np.stack([mc_kw_out, mc_kw_in, mc_eff])
    return p, fc_tab, mc_tab


def _checked_mass_kg(veh: Vehicle, cond: Conditions, init_soc: float | None, broken_vehicle: list[str],
                     vehicle_mass_kg: float) -> float:
    """The run's total mass [kg] after the checks of :func:`vehicle_params` (raising its errors).

    ``broken_vehicle`` is ``check_vehicle(veh)`` (not changed here), ``vehicle_mass_kg`` the
    vehicle's own mass [kg].
    """
    bad_cond = [Problem(f"condition '{name}' must be a finite number, got {getattr(cond, name)!r}", column=name)
                for name in ("added_mass_kg", "rolling_resistance_factor", "altitude_m")
                if not (isinstance(getattr(cond, name), (int, float)) and math.isfinite(getattr(cond, name)))]
    if bad_cond:
        raise InputError(bad_cond)
    broken = list(broken_vehicle)
    if cond.rolling_resistance_factor < 0:
        broken.append(f"rolling_resistance_factor must be >= 0, got {cond.rolling_resistance_factor}")
    if init_soc is not None and comp.has_electric_drive(veh) and not (veh.min_soc <= init_soc <= veh.max_soc):
        broken.append(f"init_soc {init_soc} outside [min_soc, max_soc] = [{veh.min_soc}, {veh.max_soc}]")
    if broken:
        raise InputError([Problem(f"vehicle '{veh.name}': {b}") for b in broken])
    mass = vehicle_mass_kg + cond.added_mass_kg
    if not mass > 0:
        raise InputError(Problem(f"vehicle '{veh.name}': total mass must be > 0, got {mass}"))
    return mass


def _set_run_entries(p: np.ndarray, veh: Vehicle, cond: Conditions, init_soc: float | None, mass: float) -> None:
    """The entries of the parameter vector ``p`` that depend on the run's conditions (in place)."""
    mu = veh.wheel_friction_coef
    p[L.P_MASS_KG] = mass
    p[L.P_RR_COEF] = veh.wheel_rr_coef * cond.rolling_resistance_factor
    p[L.P_MAX_TRAC_FORCE_KN] = (mu * veh.drive_axle_weight_frac * mass * GRAVITY_MPS2
                                / (1.0 + veh.cg_height_m * mu / veh.wheel_base_m) / 1000.0)
    p[L.P_MAX_REGEN_KWH] = comp.max_regen_kwh(mass)
    p[L.P_INIT_SOC] = math.nan if init_soc is None else float(init_soc)
    p[L.P_THERMAL_ON] = float(bool(cond.thermal))


def thermal_vectors(veh: Vehicle, cond: Conditions) -> tuple[np.ndarray, np.ndarray]:
    """Initial thermal state and parameter vector of the run (:mod:`fastsim_panel.thermal`;
    zeros and a one-element vector when the thermal model is off).

    Parameters
    ----------
    veh : Vehicle
        The vehicle of the run.
    cond : Conditions
        Conditions of the run (thermal model on/off, parameter set, temperatures).
    """
    state = np.zeros(N_STATE)
    params = np.zeros(1)
    if not cond.thermal:
        return state, params
    state = np.asarray(initial_state(veh, cond), dtype=float).reshape(N_STATE)
    params = np.asarray(pack_params(veh, cond), dtype=float).ravel()
    if params.size == 0:
        params = np.zeros(1)
    return state, params


# --------------------------------------------------------------------------- packing caches

#: entries kept per vehicle or cycle (distinct condition sets); the oldest go first
_MAX_ENTRIES_PER_OBJECT = 16


class _IdentityCache:
    """Values per object, keyed by ``id(obj)`` and dropped when ``obj`` is garbage-collected."""

    def __init__(self):
        self._entries: dict[int, tuple[weakref.ref, dict]] = {}

    def slot(self, obj) -> dict | None:
        """The dict of values of ``obj`` (created on first use); ``None`` if ``obj`` cannot be
        weakly referenced."""
        entry = self._entries.get(id(obj))
        if entry is not None and entry[0]() is obj:
            return entry[1]
        entries = self._entries
        key = id(obj)

        def drop(ref, key=key, entries=entries):
            current = entries.get(key)
            if current is not None and current[0] is ref:
                del entries[key]

        try:
            ref = weakref.ref(obj, drop)
        except TypeError:
            return None
        values: dict = {}
        entries[key] = (ref, values)
        return values

    def clear(self) -> None:
        self._entries.clear()

    def __len__(self) -> int:
        return len(self._entries)


_VEHICLE_CACHE = _IdentityCache()
_CYCLE_CACHE = _IdentityCache()
_THERMAL_OFF = (np.zeros(N_STATE), np.zeros(1))


def _remember(values: dict, key, value) -> None:
    if len(values) >= _MAX_ENTRIES_PER_OBJECT:
        del values[next(iter(values))]
    values[key] = value


def clear_caches() -> None:
    """Forget every packed vehicle and cycle (e.g. after changing a module constant in a test)."""
    _VEHICLE_CACHE.clear()
    _CYCLE_CACHE.clear()


def _hashable(veh: Vehicle) -> bool:
    try:
        hash(veh)
    except TypeError:
        return False
    return True


def packed_vehicle(veh: Vehicle, cond: Conditions, init_soc: float | None = None):
    """:func:`vehicle_params` of the run, packed once per vehicle and condition set.

    Returns the same ``(p, fc_tab, mc_tab)`` arrays as :func:`vehicle_params`, shared between
    runs: the caller must not write into them.  Only ``added_mass_kg``,
    ``rolling_resistance_factor``, ``altitude_m`` (checked), ``thermal`` and ``init_soc``
    enter the parameters, so they are the key; a vehicle or condition that fails the checks
    is never cached (the error comes again on every call).

    Parameters
    ----------
    veh : Vehicle
        The vehicle of the run.
    cond : Conditions
        Conditions of the run.
    init_soc : float, optional
        Initial battery state of charge [-]; ``None`` uses FASTSim's default for the powertrain.
    """
    key = (cond.added_mass_kg, cond.rolling_resistance_factor, cond.altitude_m, bool(cond.thermal), init_soc)
    try:
        hash(key)
    except TypeError:
        return vehicle_params(veh, cond, init_soc)
    values = _VEHICLE_CACHE.slot(veh)
    if values is None:
        return vehicle_params(veh, cond, init_soc)
    got = values.get(key)
    if got is not None:
        return got
    if not values and not _hashable(veh):  # a field holds something mutable (a list, an array)
        return vehicle_params(veh, cond, init_soc)
    base = values.get("base")
    if base is None:  # the vehicle's checks and its condition-free entries, once
        broken, veh_mass = comp.check_vehicle(veh), comp.vehicle_mass_kg(veh)
        if broken or not veh_mass > 0:
            return vehicle_params(veh, cond, init_soc)  # its errors (never cached)
        base = values["base"] = (broken, veh_mass, *vehicle_params(veh, _DEFAULT_CONDITIONS, None))
    broken, veh_mass, p0, fc_tab, mc_tab = base
    mass = _checked_mass_kg(veh, cond, init_soc, broken, veh_mass)
    p = p0.copy()
    _set_run_entries(p, veh, cond, init_soc, mass)
    packed = (p, fc_tab, mc_tab)
    _remember(values, key, packed)
    return packed


def packed_thermal(veh: Vehicle, cond: Conditions) -> tuple[np.ndarray, np.ndarray]:
    """:func:`thermal_vectors`; with the thermal model off, shared zero vectors (not to be written).

    Parameters
    ----------
    veh : Vehicle
        The vehicle of the run.
    cond : Conditions
        Conditions of the run (thermal model on/off, parameter set, temperatures).
    """
    return _THERMAL_OFF if not cond.thermal else thermal_vectors(veh, cond)


#: the default conditions, whose packing of a cycle is the base of every other (:func:`packed_cycle`)
_DEFAULT_CONDITIONS = Conditions()


def _is_scalar(value, default: float) -> bool:
    """``value`` is the Python number ``default`` (also its sign: -0.0 is not 0.0)."""
    return (type(value) in (float, int) and value == default
            and (value != 0 or math.copysign(1.0, value) == math.copysign(1.0, default)))


def _with_conditions(base: np.ndarray, cycle: Cycle, cond: Conditions) -> np.ndarray:
    """:func:`step_inputs` of ``cond`` from the cycle's packing under the default conditions.

    ``base`` (that packing, its cycle checked) is copied, and only the rows of the conditions
    that differ from the defaults are packed again, with the checks and in the order of
    :func:`step_inputs` (the same values, bit for bit, and the same first error).
    """
    d = _DEFAULT_CONDITIONS
    out = base.copy()
    n = out.shape[1]
    if cond.grade is not None:
        out[L.IN_GRADE] = _per_step(cond.grade, n, "grade", cycle)
    if _is_scalar(cond.ambient_temp_c, d.ambient_temp_c):
        ambient = out[L.IN_AMBIENT_C]
    else:
        ambient = out[L.IN_AMBIENT_C] = _per_step(cond.ambient_temp_c, n, "ambient_temp_c", cycle)
    if cond.air_density_kg_per_m3 is not None or cond.altitude_m != 0.0 or cond.thermal:
        if cond.air_density_kg_per_m3 is not None:
            rho = _per_step(cond.air_density_kg_per_m3, n, "air_density_kg_per_m3", cycle)
        elif cond.altitude_m != 0.0 or np.any(ambient != 22.0):
            try:
                rho = np.broadcast_to(air_density_kg_per_m3(temp_c=ambient, altitude_m=cond.altitude_m), (n,)).copy()
            except ValueError as exc:
                raise InputError(Problem(f"air density from altitude and temperature: {exc}",
                                         column="altitude_m")) from None
        else:
            rho = np.full(n, AIR_DENSITY_KG_PER_M3)
        if np.any(rho <= 0):
            raise InputError(Problem("air density must be > 0", column="air_density_kg_per_m3"))
        out[L.IN_AIR_DENSITY] = rho
    if not _is_scalar(cond.headwind_mps, d.headwind_mps):
        out[L.IN_HEADWIND_MPS] = _per_step(cond.headwind_mps, n, "headwind_mps", cycle)
    if not _is_scalar(cond.aux_kw, d.aux_kw):
        out[L.IN_AUX_EXTRA_KW] = _per_step(cond.aux_kw, n, "aux_kw", cycle)
    return out


def packed_cycle(cycle: Cycle, cond: Conditions) -> np.ndarray:
    """:func:`step_inputs` of the run, packed once per cycle and set of scalar conditions.

    The array is shared between runs: the caller must not write into it.  The cycle itself is
    checked and packed once (under the default conditions); a run then packs only the rows of
    the conditions that differ from the defaults, so conditions given as per-step arrays (not
    cached) cost a copy and their own checks.  Every call is checked against the bytes of the
    cycle's time, speed and grade arrays, so a cycle whose arrays were changed in place is
    packed again.

    Parameters
    ----------
    cycle : Cycle
        The cycle of the run.
    cond : Conditions
        Conditions of the run (air density, wind, auxiliary load, ambient temperature).
    """
    key = (cond.grade, cond.ambient_temp_c, cond.air_density_kg_per_m3, cond.altitude_m,
           bool(cond.thermal), cond.headwind_mps, cond.aux_kw)
    try:
        hash(key)
    except TypeError:
        key = None
    values = _CYCLE_CACHE.slot(cycle)
    if values is None:
        return step_inputs(cycle, cond)
    content = (cycle.time_s.tobytes(), cycle.speed_mps.tobytes(), cycle.grade.tobytes())
    if values and values.get("content") != content:
        values.clear()  # changed in place: every entry of this cycle is stale
    runs = values.get("runs")
    if runs is not None and key is not None:
        got = runs.get(key)
        if got is not None:
            return got
    base = values.get("base")
    if base is None:
        base = step_inputs(cycle, _DEFAULT_CONDITIONS)  # checks the cycle: raises before caching
        values.update(content=content, base=base, runs={})
        runs = values["runs"]
    inp = _with_conditions(base, cycle, cond)
    if key is not None:
        _remember(runs, key, inp)
    return inp
