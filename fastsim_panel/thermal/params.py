"""Named thermal parameter sets (data) and their packing into the kernel's parameter vector.

A parameter set is one row of a future workbook sheet ``Thermal``: a name and one value per
field of :class:`ThermalParams` (the field metadata gives unit, default and doc; see
:func:`param_set_fields`).  The bundled sets live in
``fastsim_panel/data/thermal/param_sets.json`` as overrides of the defaults, each with its
source; ``fusion_2011_tuned`` is Table 3 of the FASTSim Validation Report verbatim.

References
----------
.. [1] Gonder, J., Brooker, A., Miller, E., Carow, K., Baker, C., Jehlik, F., "FASTSim
   Validation Report", NREL/TP-5400-81097, 2021, sections 3.3-3.4, eqs. 1-32, Table 3.
"""

from __future__ import annotations

import dataclasses
import enum
import json
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import lru_cache
from importlib import resources

import numpy as np

from fastsim_panel.errors import InputError, Problem
from fastsim_panel.vehicle import FcType, Powertrain


class EngineModel(enum.IntEnum):
    """Engine temperature model: the semi-empirical single lump or the oil/coolant network."""

    WARMUP = 1  # report 3.4, eqs. 29-32 (one engine lump, thermostat blend of six modes)
    NETWORK = 2  # report 3.3.1, eqs. 1-5 (oil and coolant lumps)


class PowertrainCode(enum.IntEnum):
    """Thermal network architecture, packed as an int (no strings in the kernel)."""

    CONV = 0  # engine + catalyst + cabin heated by coolant, AC on the aux load
    HEV = 1  # as CONV plus battery and motor lumps
    PHEV = 2  # as HEV; requests the engine on when the cabin needs heat (report 3.3.3)
    BEV = 3  # battery, motor, cabin with heat pump / PTC heater (report 3.3.2)


_POWERTRAIN_CODE = {
    Powertrain.CONV: PowertrainCode.CONV,
    Powertrain.HEV: PowertrainCode.HEV,
    Powertrain.PHEV: PowertrainCode.PHEV,
    Powertrain.BEV: PowertrainCode.BEV,
}


def _p(unit: str, doc: str, default, group: str):
    return field(default=default, metadata={"unit": unit, "doc": doc, "group": group})


@dataclass(frozen=True)
class ThermalParams:
    """One thermal parameter set; defaults are the generic spark-ignition car (``car_si``).

    Every field has ``unit``, ``doc`` and ``group`` metadata.  Values are SI except
    thermal masses [kJ/K] and powers [kW], as their names say.
    """

    name: str = _p("-", "name of the parameter set", "car_si", "set")
    source: str = _p("-", "where the values come from", "", "set")
    engine_model: str = _p("-", "engine temperature model: 'warmup' (report eqs. 29-32) or 'network' (eqs. 1-5)", "warmup", "engine")
    # --- engine efficiency vs temperature (eq. 20) and thermostat
    fc_temp_eff_offset: float = _p("-", "eq. 20 efficiency coefficient offset beta (Table 3)", 0.382, "engine")
    fc_temp_eff_slope_per_k: float = _p("1/K", "eq. 20 efficiency coefficient slope alpha, per degC (Table 3)", 6.31e-3, "engine")
    fc_temp_eff_min: float = _p("-", "lower bound of the efficiency coefficient (keeps it > 0 far below -40 degC)", 0.1, "engine")
    tstat_open_start_c: float = _p("degC", "thermostat start-to-open temperature (Table 3)", 89.4, "engine")
    tstat_open_full_c: float = _p("degC", "thermostat fully open temperature (Table 3); the hot-start engine temperature", 90.9, "engine")
    stop_speed_mps: float = _p("m/s", "speed below which the vehicle counts as stopped for convection (2.2 mph, section 3.4.1)", 0.98, "engine")
    # --- semi-empirical single engine lump (eqs. 29-32)
    fc_thermal_mass_kj_per_k: float = _p("kJ/K", "engine thermal capacitance mc_eng (Table 3)", 50.2, "warmup")
    fc_diameter_m: float = _p("m", "engine diameter for the convection model; area = pi d^2 (Table 3)", 0.109, "warmup")
    fc_comb_heat_frac: float = _p("-", "fraction alpha of (fuel - shaft) power entering the engine, eq. 30 (Table 3)", 0.248, "warmup")
    fc_htc_stop_w_per_m2_k: float = _p("W/(m2 K)", "convection coefficient when stopped, thermostat closed (Table 3)", 62.3, "warmup")
    rad_fin_effectiveness: float = _p("-", "radiator fin effectiveness: multiplier on h with the thermostat fully open (Table 3)", 46.1, "warmup")
    # --- oil / coolant network (eqs. 1-5); engineering estimates, see param_sets.json
    oil_thermal_mass_kj_per_k: float = _p("kJ/K", "oil + block metal lump m_oil (eq. 1)", 25.0, "network")
    coolant_thermal_mass_kj_per_k: float = _p("kJ/K", "coolant lump m_cool (eq. 3)", 25.0, "network")
    oil_heat_frac: float = _p("-", "fraction alpha_o of (fuel - shaft) power into the oil lump (eq. 1)", 0.124, "network")
    coolant_heat_frac: float = _p("-", "fraction alpha_c of (fuel - shaft) power into the coolant (eq. 3)", 0.124, "network")
    oil_htc_amb_w_per_k: float = _p("W/K", "oil-to-ambient conductance at rest a2_oil (eq. 2)", 2.0, "network")
    oil_htc_amb_w_per_k_per_mps: float = _p("W/K/(m/s)", "oil-to-ambient conductance per speed a1_oil (eq. 2)", 0.5, "network")
    oil_coolant_ua_w_per_k: float = _p("W/K", "oil-to-coolant conductance h2 (eqs. 1, 3)", 150.0, "network")
    coolant_htc_closed_w_per_k: float = _p("W/K", "coolant-to-ambient conductance, thermostat closed a2_cool (eq. 4)", 2.3, "network")
    coolant_htc_closed_w_per_k_per_mps: float = _p("W/K/(m/s)", "same, per speed a1_cool (eq. 4)", 0.2, "network")
    coolant_htc_open_w_per_k: float = _p("W/K", "coolant-to-ambient conductance, thermostat open a4_cool (eq. 4)", 107.0, "network")
    coolant_htc_open_w_per_k_per_mps: float = _p("W/K/(m/s)", "same, per speed a3_cool (eq. 4)", 5.0, "network")
    # --- exhaust catalyst (eqs. 6-8)
    cat_thermal_mass_kj_per_k: float = _p("kJ/K", "catalyst (front brick) thermal mass m_cat (eq. 6)", 1.5, "catalyst")
    cat_htc_amb_w_per_k: float = _p("W/K", "catalyst-to-ambient conductance at rest a_h2cat (eq. 7); shielded shell ~0.3 m2", 2.0, "catalyst")
    cat_htc_amb_w_per_k_per_mps: float = _p("W/K/(m/s)", "same, per speed a_h1cat (eq. 7)", 0.3, "catalyst")
    cat_heat_frac_at_0c: float = _p("-", "waste-heat fraction into the catalyst at 0 degC a_alpha2cat (eq. 8)", 0.3, "catalyst")
    cat_heat_frac_slope_per_k: float = _p("1/K", "change of that fraction per K a_alpha1cat (eq. 8), < 0 (zero at 1000 degC)", -3.0e-4, "catalyst")
    cat_lightoff_c: float = _p("degC", "catalyst light-off temperature", 400.0, "catalyst")
    cat_enrich_eff_penalty: float = _p("-", "fractional efficiency loss (fuel enrichment) before light-off; 0 = off", 0.0, "catalyst")
    # --- cabin and HVAC (eqs. 9-17, 25-28)
    cab_setpoint_c: float = _p("degC", "cabin set-point (22 degC, section 3.3.1.4)", 22.0, "cabin")
    cab_thermal_mass_kj_per_k: float = _p("kJ/K", "cabin air + interior thermal mass m_cab", 125.0, "cabin")
    cab_htc_amb_w_per_k: float = _p("W/K", "cabin-to-ambient conductance at rest a2_cab (eq. 10)", 40.0, "cabin")
    cab_htc_amb_w_per_k_per_mps: float = _p("W/K/(m/s)", "same, per speed a1_cab (eq. 10)", 3.0, "cabin")
    cab_pull_time_s: float = _p("s", "time constant of the HVAC pull toward the set-point, m_cab / a4_cab (eq. 14)", 600.0, "cabin")
    cab_solar_area_m2: float = _p("m2", "effective solar aperture (glazing area x transmittance x absorptance) for q_rad", 1.0, "cabin")
    cab_sky_area_m2: float = _p("m2", "roof area x emissivity exchanging with the sky (eq. 15); 0 = test cell", 0.0, "cabin")
    hvac_air_flow_kg_per_s: float = _p("kg/s", "blower air mass flow through the heater core", 0.08, "cabin")
    hvac_recirc_frac: float = _p("-", "recirculated fraction c of the intake air (eq. 5)", 0.5, "cabin")
    heater_core_effectiveness: float = _p("-", "heater-core effectiveness (air outlet approach to coolant temperature)", 0.8, "cabin")
    hvac_enabled: float = _p("-", "1 = the HVAC holds the cabin at the set-point; 0 = HVAC off (cabin floats, no load)", 1.0, "cabin")
    heater_coolant_start_c: float = _p("degC", "coolant temperature at which the heater blower starts (cold-engine lockout of automatic climate control)", 40.0, "cabin")
    heater_coolant_full_c: float = _p("degC", "coolant temperature at which the heater blower reaches full flow", 70.0, "cabin")
    ac_cop: float = _p("-", "AC coefficient of performance COP_AC (eq. 17)", 2.0, "cabin")
    ac_max_kw: float = _p("kW", "AC cooling capacity q_ACmax (eq. 14)", 5.0, "cabin")
    ev_heater_max_kw: float = _p("kW", "electric heating capacity (heat pump + PTC), BEV", 6.0, "cabin")
    hp_cop_slope_per_k: float = _p("1/K", "heat-pump COP slope c1, per degC ambient (eq. 28)", 0.05, "cabin")
    hp_cop_offset: float = _p("-", "heat-pump COP at 0 degC c2 (eq. 28); COP = max(1, c1 T + c2)", 2.0, "cabin")
    phev_heat_request_kw: float = _p("kW", "PHEV / HEV: cabin heat demand above which the engine is requested on (section 3.3.3)", 0.5, "cabin")
    # --- battery and motor (eqs. 21-24)
    ess_thermal_mass_kj_per_k: float = _p("kJ/K", "battery thermal mass m_bat", 200.0, "battery")
    ess_htc_amb_w_per_k: float = _p("W/K", "battery-to-ambient conductance at rest a2_bat (eq. 22)", 5.0, "battery")
    ess_htc_amb_w_per_k_per_mps: float = _p("W/K/(m/s)", "same, per speed a1_bat (eq. 22)", 1.0, "battery")
    ess_heat_frac: float = _p("-", "fraction alpha_bat of battery loss heating the pack (eq. 21)", 1.0, "battery")
    mc_thermal_mass_kj_per_k: float = _p("kJ/K", "motor + inverter thermal mass m_mot", 15.0, "motor")
    mc_htc_amb_w_per_k: float = _p("W/K", "motor-to-ambient conductance at rest a2_mot (eq. 24)", 10.0, "motor")
    mc_htc_amb_w_per_k_per_mps: float = _p("W/K/(m/s)", "same, per speed a1_mot (eq. 24)", 3.0, "motor")
    mc_heat_frac: float = _p("-", "fraction alpha_mot of motor loss heating the motor lump (eq. 23)", 1.0, "motor")

    def replace(self, **changes) -> "ThermalParams":
        """Copy with some values changed, validated.

        Parameters
        ----------
        **changes
            Field names of :class:`ThermalParams` and their new values (units of the fields).
        """
        new = dataclasses.replace(self, **changes)
        validate_param_set(new)
        return new


def param_set_fields() -> list[dict]:
    """Describe every field of a parameter set, for a workbook sheet or a form.

    Returns
    -------
    list of dict
        One dict per field in sheet-column order with keys ``name``, ``unit``, ``default``,
        ``doc``, ``group`` and ``type`` (``"str"`` or ``"float"``).
    """
    out = []
    for f in dataclasses.fields(ThermalParams):
        out.append({
            "name": f.name, "unit": f.metadata["unit"], "default": f.default,
            "doc": f.metadata["doc"], "group": f.metadata["group"],
            "type": "str" if isinstance(f.default, str) else "float",
        })
    return out


_FRACTIONS = (
    "fc_comb_heat_frac", "oil_heat_frac", "coolant_heat_frac", "cat_heat_frac_at_0c",
    "cat_enrich_eff_penalty", "hvac_recirc_frac", "heater_core_effectiveness",
    "ess_heat_frac", "mc_heat_frac",
)
_POSITIVE = (
    "fc_thermal_mass_kj_per_k", "fc_diameter_m", "oil_thermal_mass_kj_per_k",
    "coolant_thermal_mass_kj_per_k", "cat_thermal_mass_kj_per_k", "cab_thermal_mass_kj_per_k",
    "ess_thermal_mass_kj_per_k", "mc_thermal_mass_kj_per_k", "cab_pull_time_s", "ac_cop",
    "fc_temp_eff_min", "rad_fin_effectiveness",
)
_NON_NEGATIVE = (
    "fc_htc_stop_w_per_m2_k", "oil_htc_amb_w_per_k", "oil_htc_amb_w_per_k_per_mps",
    "oil_coolant_ua_w_per_k", "coolant_htc_closed_w_per_k", "coolant_htc_closed_w_per_k_per_mps",
    "coolant_htc_open_w_per_k", "coolant_htc_open_w_per_k_per_mps", "cat_htc_amb_w_per_k",
    "cat_htc_amb_w_per_k_per_mps", "cab_htc_amb_w_per_k", "cab_htc_amb_w_per_k_per_mps",
    "cab_solar_area_m2", "cab_sky_area_m2", "hvac_air_flow_kg_per_s", "ac_max_kw",
    "ev_heater_max_kw", "ess_htc_amb_w_per_k", "ess_htc_amb_w_per_k_per_mps",
    "mc_htc_amb_w_per_k", "mc_htc_amb_w_per_k_per_mps", "stop_speed_mps", "phev_heat_request_kw",
)


def validate_param_set(p: ThermalParams, sheet: str | None = "Thermal", file: str | None = None,
                       row: int | None = None) -> None:
    """Raise :class:`InputError` listing every broken rule of a parameter set.

    Problems name the set in the message, the field as ``column`` and, when given, the file,
    sheet and 1-based ``row`` it came from.

    Parameters
    ----------
    p : ThermalParams
        The parameter set to check.
    sheet : str, optional
        Sheet the set came from (named in the problems).
    file : str, optional
        File the set came from (named in the problems).
    row : int, optional
        1-based sheet row the set came from (named in the problems).
    """
    probs: list[Problem] = []

    def bad(col: str, rule: str) -> None:
        probs.append(Problem(f"thermal set '{p.name}': {col} {rule}, got {getattr(p, col)!r}",
                             file=file, sheet=sheet, column=col, row=row))

    for f in dataclasses.fields(p):
        v = getattr(p, f.name)
        if isinstance(f.default, str):
            if not isinstance(v, str):
                bad(f.name, "must be text")
            continue
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            bad(f.name, "must be a finite number")
    if probs:
        raise InputError(probs)
    if p.engine_model not in ("warmup", "network"):
        bad("engine_model", "must be 'warmup' or 'network'")
    for n in _FRACTIONS:
        if not 0.0 <= getattr(p, n) <= 1.0:
            bad(n, "must lie in [0, 1]")
    for n in _POSITIVE:
        if not getattr(p, n) > 0.0:
            bad(n, "must be > 0")
    for n in _NON_NEGATIVE:
        if not getattr(p, n) >= 0.0:
            bad(n, "must be >= 0")
    if p.hvac_enabled not in (0.0, 1.0):
        bad("hvac_enabled", "must be 1 (on) or 0 (off)")
    if p.fc_temp_eff_min > 1.0:
        bad("fc_temp_eff_min", "must be <= 1")
    if p.fc_temp_eff_slope_per_k < 0.0:
        bad("fc_temp_eff_slope_per_k", "must be >= 0 (a warmer engine is not less efficient)")
    if not p.tstat_open_full_c > p.tstat_open_start_c:
        bad("tstat_open_full_c", f"must exceed tstat_open_start_c ({p.tstat_open_start_c})")
    if not p.heater_coolant_full_c > p.heater_coolant_start_c:
        bad("heater_coolant_full_c", f"must exceed heater_coolant_start_c ({p.heater_coolant_start_c})")
    if p.cat_heat_frac_slope_per_k > 0.0:
        bad("cat_heat_frac_slope_per_k", "must be <= 0 (a hotter catalyst absorbs less)")
    if probs:
        raise InputError(probs)


def param_set_from_mapping(values: Mapping[str, object], *, file: str | None = None,
                           sheet: str | None = "Thermal", row: int | None = None) -> ThermalParams:
    """Build and validate a parameter set from one sheet row or dict (field name -> value).

    Missing or empty values take the defaults; numbers may be given as text.  Unknown field
    names, unparsable numbers and broken rules are all reported at once.

    Parameters
    ----------
    values : mapping of str to object
        Field name -> value (numbers or their text; empty takes the default).
    file : str, optional
        File the values came from (named in the problems).
    sheet : str, optional
        Sheet the values came from (named in the problems).
    row : int, optional
        1-based sheet row the values came from (named in the problems).

    Raises
    ------
    InputError
        One :class:`Problem` per bad entry, naming file, sheet, row and column.
    """
    fields = {f.name: f for f in dataclasses.fields(ThermalParams)}
    probs: list[Problem] = []
    kwargs: dict[str, object] = {}
    for key, raw in values.items():
        if key not in fields:
            probs.append(Problem(f"unknown thermal parameter '{key}'; see param_set_fields()",
                                 file=file, sheet=sheet, column=str(key), row=row))
            continue
        if raw is None or (isinstance(raw, str) and not raw.strip()):
            continue
        if isinstance(fields[key].default, str):
            kwargs[key] = str(raw).strip()
            continue
        try:
            if isinstance(raw, bool):
                raise ValueError
            kwargs[key] = float(raw)
        except (TypeError, ValueError):
            probs.append(Problem(f"must be a number [{fields[key].metadata['unit']}], got {raw!r}",
                                 file=file, sheet=sheet, column=key, row=row))
    if "name" not in kwargs:
        probs.append(Problem("a thermal parameter set needs a name", file=file, sheet=sheet,
                             column="name", row=row))
    if probs:
        raise InputError(probs)
    p = ThermalParams(**kwargs)
    validate_param_set(p, sheet=sheet, file=file, row=row)
    return p


_REGISTERED: dict[str, ThermalParams] = {}


def register_param_set(p: ThermalParams) -> None:
    """Make a user parameter set (e.g. a workbook ``Thermal`` row) selectable by name.

    A bundled name cannot be redefined.  The registry lives in this process only: for
    distributed runs pass the :class:`ThermalParams` object itself as ``thermal_params``.

    Parameters
    ----------
    p : ThermalParams
        The parameter set; it is validated first.
    """
    validate_param_set(p)
    if p.name in _bundled_sets():
        raise InputError(Problem(f"'{p.name}' is a bundled thermal set; choose another name",
                                 sheet="Thermal", column="name"))
    _REGISTERED[p.name] = p


@lru_cache(maxsize=1)
def _bundled_sets() -> dict[str, ThermalParams]:
    text = resources.files("fastsim_panel").joinpath("data/thermal/param_sets.json").read_text("utf-8")
    raw = json.loads(text)
    names = {f.name for f in dataclasses.fields(ThermalParams)}
    sets = {}
    for name, entry in raw["sets"].items():
        values = {k: v for k, v in entry.items() if k in names}
        unknown = sorted(set(entry) - names)
        if unknown:  # a packaging error, not a user error: fail loudly
            raise InputError(Problem(f"thermal set '{name}': unknown field(s) {unknown}",
                                     file="fastsim_panel/data/thermal/param_sets.json"))
        p = ThermalParams(name=name, **{k: v for k, v in values.items() if k != "name"})
        validate_param_set(p, sheet=None, file="fastsim_panel/data/thermal/param_sets.json")
        sets[name] = p
    return sets


def list_param_sets() -> list[str]:
    """Names of the bundled (and registered) thermal parameter sets."""
    return sorted({**_bundled_sets(), **_REGISTERED})


def get_param_set(name: str) -> ThermalParams:
    """A bundled or registered parameter set by name.

    Parameters
    ----------
    name : str
        Name of a bundled or registered set.

    Raises
    ------
    InputError
        If the name is unknown; the message lists the known names.
    """
    sets = {**_bundled_sets(), **_REGISTERED}
    if name not in sets:
        raise InputError(Problem(f"unknown thermal parameter set '{name}'; known: {', '.join(sorted(sets))}",
                                 column="thermal_params"))
    return sets[name]


def default_set_name(powertrain: Powertrain, fc_eff_type: FcType = FcType.SI) -> str:
    """The default set for a vehicle class: ``car_si``, ``car_diesel``, ``hybrid``, ``phev``, ``bev``.

    Parameters
    ----------
    powertrain : Powertrain
        Powertrain of the vehicle.
    fc_eff_type : FcType, default FcType.SI
        Fuel-converter type (spark or compression ignition for conventional cars).
    """
    if powertrain is Powertrain.BEV:
        return "bev"
    if powertrain is Powertrain.PHEV:
        return "phev"
    if powertrain is Powertrain.HEV:
        return "hybrid"
    if fc_eff_type in (FcType.DIESEL, FcType.HD_DIESEL):
        return "car_diesel"
    return "car_si"


# ---------------------------------------------------------------------------------------------
# Packed parameter vector layout (indices are compile-time constants for numba)
P_MODEL_ON = 0  # 1.0 = thermal model on, 0.0 = off (factor 1, no HVAC)
P_POWERTRAIN = 1  # PowertrainCode
P_ENGINE_MODEL = 2  # EngineModel
P_EFF_OFFSET = 3
P_EFF_SLOPE = 4
P_EFF_MIN = 5
P_EFF_NORM = 6  # eq. 20 coefficient at the thermostat start-to-open temperature (warm -> 1)
P_TSTAT_START_C = 7
P_TSTAT_FULL_C = 8
P_STOP_SPEED_MPS = 9
P_FC_C_J_PER_K = 10
P_FC_DIAM_M = 11
P_FC_AREA_M2 = 12
P_FC_HEAT_FRAC = 13
P_FC_HTC_STOP = 14
P_RAD_EPS = 15
P_OIL_C_J_PER_K = 16
P_COOL_C_J_PER_K = 17
P_OIL_FRAC = 18
P_COOL_FRAC = 19
P_OIL_H_A2 = 20
P_OIL_H_A1 = 21
P_OIL_COOL_UA = 22
P_COOL_H_CLOSED_A2 = 23
P_COOL_H_CLOSED_A1 = 24
P_COOL_H_OPEN_A4 = 25
P_COOL_H_OPEN_A3 = 26
P_CAT_C_J_PER_K = 27
P_CAT_H_A2 = 28
P_CAT_H_A1 = 29
P_CAT_FRAC_A2 = 30
P_CAT_FRAC_A1 = 31
P_CAT_LIGHTOFF_C = 32
P_CAT_PENALTY = 33
P_CAB_SET_C = 34
P_CAB_C_J_PER_K = 35
P_CAB_H_A2 = 36
P_CAB_H_A1 = 37
P_CAB_PULL_S = 38
P_CAB_SOLAR_AREA_M2 = 39
P_CAB_SKY_AREA_M2 = 40
P_HVAC_FLOW_KG_PER_S = 41
P_HVAC_RECIRC = 42
P_HEATER_EFFECTIVENESS = 43
P_AC_COP = 44
P_AC_MAX_KW = 45
P_EV_HEATER_MAX_KW = 46
P_HP_COP_SLOPE = 47
P_HP_COP_OFFSET = 48
P_PHEV_HEAT_REQ_KW = 49
P_ESS_C_J_PER_K = 50
P_ESS_H_A2 = 51
P_ESS_H_A1 = 52
P_ESS_FRAC = 53
P_MC_C_J_PER_K = 54
P_MC_H_A2 = 55
P_MC_H_A1 = 56
P_MC_FRAC = 57
P_SOLAR_W_PER_M2 = 58  # from Conditions.solar_w_per_m2
P_MAX_SUBSTEP_S = 59  # explicit-Euler sub-step bound [s]
P_HVAC_ON = 60
P_HEATER_START_C = 61
P_HEATER_FULL_C = 62
N_PARAMS = 63

J_PER_KJ = 1.0e3  # SI prefix; the kernel works in J, W and J/K
MAX_SUBSTEP_S = 1.0  # upper bound of the sub-step; stiffer user sets get a shorter one
STABILITY_SPEED_MPS = 45.0  # convection evaluated at this speed (above any road cycle) for the bound


def stable_substep_s(p: ThermalParams) -> float:
    """Longest explicit-Euler sub-step [s] keeping every lump stable and non-oscillating.

    Half the shortest time constant ``C / G`` over the lumps, with each conductance ``G`` at its
    largest (thermostat open, ``STABILITY_SPEED_MPS``, HVAC pull), capped at ``MAX_SUBSTEP_S``.

    Parameters
    ----------
    p : ThermalParams
        The parameter set.
    """
    from fastsim_panel.thermal.ambient import AIR_CP_J_PER_KG_K, forced_convection_htc_w_per_m2_k_nb

    v = STABILITY_SPEED_MPS
    area = math.pi * p.fc_diameter_m ** 2
    h_move = forced_convection_htc_w_per_m2_k_nb(v, p.fc_diameter_m, 100.0)
    g_engine = max(p.fc_htc_stop_w_per_m2_k, h_move) * area * max(1.0, p.rad_fin_effectiveness)
    g_heater = p.hvac_air_flow_kg_per_s * AIR_CP_J_PER_KG_K * p.heater_core_effectiveness
    pairs = [
        (p.fc_thermal_mass_kj_per_k, g_engine + g_heater),
        (p.oil_thermal_mass_kj_per_k, p.oil_htc_amb_w_per_k + p.oil_htc_amb_w_per_k_per_mps * v + p.oil_coolant_ua_w_per_k),
        (p.coolant_thermal_mass_kj_per_k, max(p.coolant_htc_open_w_per_k + p.coolant_htc_open_w_per_k_per_mps * v,
                                              p.coolant_htc_closed_w_per_k + p.coolant_htc_closed_w_per_k_per_mps * v)
         + p.oil_coolant_ua_w_per_k + g_heater),
        (p.cat_thermal_mass_kj_per_k, p.cat_htc_amb_w_per_k + p.cat_htc_amb_w_per_k_per_mps * v),
        (p.cab_thermal_mass_kj_per_k, p.cab_htc_amb_w_per_k + p.cab_htc_amb_w_per_k_per_mps * v
         + p.cab_thermal_mass_kj_per_k * J_PER_KJ / p.cab_pull_time_s),
        (p.ess_thermal_mass_kj_per_k, p.ess_htc_amb_w_per_k + p.ess_htc_amb_w_per_k_per_mps * v),
        (p.mc_thermal_mass_kj_per_k, p.mc_htc_amb_w_per_k + p.mc_htc_amb_w_per_k_per_mps * v),
    ]
    taus = [c * J_PER_KJ / g for c, g in pairs if g > 0.0]
    return min(MAX_SUBSTEP_S, 0.5 * min(taus)) if taus else MAX_SUBSTEP_S


def pack_param_set(p: ThermalParams, powertrain: PowertrainCode, solar_w_per_m2: float = 0.0,
                   model_on: bool = True) -> np.ndarray:
    """Pack a parameter set into the kernel's float64 vector (layout ``P_*``).

    Parameters
    ----------
    p : ThermalParams
        Parameter set (validated).
    powertrain : PowertrainCode
        Thermal network architecture.
    solar_w_per_m2 : float
        Solar irradiance on the cabin [W/m2].
    model_on : bool
        ``False`` packs a vector that makes the hook an exact no-op.
    """
    validate_param_set(p)
    if not (math.isfinite(solar_w_per_m2) and solar_w_per_m2 >= 0.0):
        raise InputError(Problem(f"must be a finite number >= 0, got {solar_w_per_m2!r}",
                                 column="solar_w_per_m2"))
    v = np.zeros(N_PARAMS)
    v[P_MODEL_ON] = 1.0 if model_on else 0.0
    v[P_POWERTRAIN] = int(powertrain)
    v[P_ENGINE_MODEL] = int(EngineModel.WARMUP if p.engine_model == "warmup" else EngineModel.NETWORK)
    v[P_EFF_OFFSET] = p.fc_temp_eff_offset
    v[P_EFF_SLOPE] = p.fc_temp_eff_slope_per_k
    v[P_EFF_MIN] = p.fc_temp_eff_min
    v[P_EFF_NORM] = max(p.fc_temp_eff_min, min(1.0, p.fc_temp_eff_offset + p.fc_temp_eff_slope_per_k * p.tstat_open_start_c))
    v[P_TSTAT_START_C] = p.tstat_open_start_c
    v[P_TSTAT_FULL_C] = p.tstat_open_full_c
    v[P_STOP_SPEED_MPS] = p.stop_speed_mps
    v[P_FC_C_J_PER_K] = p.fc_thermal_mass_kj_per_k * J_PER_KJ
    v[P_FC_DIAM_M] = p.fc_diameter_m
    v[P_FC_AREA_M2] = math.pi * p.fc_diameter_m ** 2  # sphere surface
    v[P_FC_HEAT_FRAC] = p.fc_comb_heat_frac
    v[P_FC_HTC_STOP] = p.fc_htc_stop_w_per_m2_k
    v[P_RAD_EPS] = p.rad_fin_effectiveness
    v[P_OIL_C_J_PER_K] = p.oil_thermal_mass_kj_per_k * J_PER_KJ
    v[P_COOL_C_J_PER_K] = p.coolant_thermal_mass_kj_per_k * J_PER_KJ
    v[P_OIL_FRAC] = p.oil_heat_frac
    v[P_COOL_FRAC] = p.coolant_heat_frac
    v[P_OIL_H_A2] = p.oil_htc_amb_w_per_k
    v[P_OIL_H_A1] = p.oil_htc_amb_w_per_k_per_mps
    v[P_OIL_COOL_UA] = p.oil_coolant_ua_w_per_k
    v[P_COOL_H_CLOSED_A2] = p.coolant_htc_closed_w_per_k
    v[P_COOL_H_CLOSED_A1] = p.coolant_htc_closed_w_per_k_per_mps
    v[P_COOL_H_OPEN_A4] = p.coolant_htc_open_w_per_k
    v[P_COOL_H_OPEN_A3] = p.coolant_htc_open_w_per_k_per_mps
    v[P_CAT_C_J_PER_K] = p.cat_thermal_mass_kj_per_k * J_PER_KJ
    v[P_CAT_H_A2] = p.cat_htc_amb_w_per_k
    v[P_CAT_H_A1] = p.cat_htc_amb_w_per_k_per_mps
    v[P_CAT_FRAC_A2] = p.cat_heat_frac_at_0c
    v[P_CAT_FRAC_A1] = p.cat_heat_frac_slope_per_k
    v[P_CAT_LIGHTOFF_C] = p.cat_lightoff_c
    v[P_CAT_PENALTY] = p.cat_enrich_eff_penalty
    v[P_CAB_SET_C] = p.cab_setpoint_c
    v[P_CAB_C_J_PER_K] = p.cab_thermal_mass_kj_per_k * J_PER_KJ
    v[P_CAB_H_A2] = p.cab_htc_amb_w_per_k
    v[P_CAB_H_A1] = p.cab_htc_amb_w_per_k_per_mps
    v[P_CAB_PULL_S] = p.cab_pull_time_s
    v[P_CAB_SOLAR_AREA_M2] = p.cab_solar_area_m2
    v[P_CAB_SKY_AREA_M2] = p.cab_sky_area_m2
    v[P_HVAC_FLOW_KG_PER_S] = p.hvac_air_flow_kg_per_s
    v[P_HVAC_RECIRC] = p.hvac_recirc_frac
    v[P_HEATER_EFFECTIVENESS] = p.heater_core_effectiveness
    v[P_AC_COP] = p.ac_cop
    v[P_AC_MAX_KW] = p.ac_max_kw
    v[P_EV_HEATER_MAX_KW] = p.ev_heater_max_kw
    v[P_HP_COP_SLOPE] = p.hp_cop_slope_per_k
    v[P_HP_COP_OFFSET] = p.hp_cop_offset
    v[P_PHEV_HEAT_REQ_KW] = p.phev_heat_request_kw
    v[P_ESS_C_J_PER_K] = p.ess_thermal_mass_kj_per_k * J_PER_KJ
    v[P_ESS_H_A2] = p.ess_htc_amb_w_per_k
    v[P_ESS_H_A1] = p.ess_htc_amb_w_per_k_per_mps
    v[P_ESS_FRAC] = p.ess_heat_frac
    v[P_MC_C_J_PER_K] = p.mc_thermal_mass_kj_per_k * J_PER_KJ
    v[P_MC_H_A2] = p.mc_htc_amb_w_per_k
    v[P_MC_H_A1] = p.mc_htc_amb_w_per_k_per_mps
    v[P_MC_FRAC] = p.mc_heat_frac
    v[P_SOLAR_W_PER_M2] = solar_w_per_m2
    v[P_MAX_SUBSTEP_S] = stable_substep_s(p)
    v[P_HVAC_ON] = p.hvac_enabled
    v[P_HEATER_START_C] = p.heater_coolant_start_c
    v[P_HEATER_FULL_C] = p.heater_coolant_full_c
    return v


def powertrain_code(powertrain: Powertrain) -> PowertrainCode:
    """Thermal architecture code of a vehicle powertrain.

    Parameters
    ----------
    powertrain : Powertrain
        Powertrain of the vehicle.
    """
    return _POWERTRAIN_CODE[powertrain]
