"""The column tables of the generic, Argonne D3 and TUM BMW i3 formats (header -> channel, factor).

Each format has a ``VARIABLE_MAP`` (source header, normalised by
:func:`fastsim_panel.cycle.normalize_column_name` -> channel name and factor), in the manner of
pvlib's ``iotools``.
"""

from __future__ import annotations

import numpy as np

from fastsim_panel import units
from fastsim_panel.cycle import normalize_column_name
from fastsim_panel.errors import Problem
from fastsim_panel.recordings._pipeline import Parsed
from fastsim_panel.recordings._table import Table, timestamps_s, to_float

# Generic format: normalised header -> (channel, factor).  Speed units are folded in here.
VARIABLE_MAP_GENERIC: dict[str, tuple[str, float]] = {
    "time_s": ("time_s", 1.0),
    "time": ("time_s", 1.0),
    "timestamp": ("time_s", 1.0),
    "datetime": ("time_s", 1.0),
    "speed_mps": ("speed_mps", 1.0),
    "speed_mph": ("speed_mps", units.MPS_PER_MPH),
    "speed_kmh": ("speed_mps", units.MPS_PER_KMH),
    "speed_kph": ("speed_mps", units.MPS_PER_KMH),
    "fuel_power_kw": ("fuel_power_kw", 1.0),
    "fuel_rate_g_per_s": ("fuel_rate_g_per_s", 1.0),
    "fuel_rate_gps": ("fuel_rate_g_per_s", 1.0),
    "fuel_flow_cc_per_s": ("fuel_flow_cc_per_s", 1.0),
    "fuel_flow_ccps": ("fuel_flow_cc_per_s", 1.0),
    "battery_power_kw": ("battery_power_kw", 1.0),
    "battery_voltage_v": ("battery_voltage_v", 1.0),
    "battery_current_a": ("battery_current_a", 1.0),
    "soc": ("soc", 1.0),
    "soc_pct": ("soc", 0.01),
    "engine_temp_c": ("engine_temp_c", 1.0),
    "ambient_temp_c": ("ambient_temp_c", 1.0),
    "cabin_temp_c": ("cabin_temp_c", 1.0),
    "battery_temp_c": ("battery_temp_c", 1.0),
    "elevation_m": ("elevation_m", 1.0),
    "grade": ("grade", 1.0),
    "grade_pct": ("grade", 0.01),
    "aux_power_kw": ("aux_power_kw", 1.0),
    "hvac_power_kw": ("hvac_power_kw", 1.0),
}

# Argonne D3 (names as in the D3 test files; speed is the dyno roll speed)
VARIABLE_MAP_ANL_D3: dict[str, tuple[str, float]] = {
    "time_s": ("time_s", 1.0),
    "dyno_spd_mph": ("speed_mps", units.MPS_PER_MPH),
    "eng_fuelflow_direct_di_ccps": ("fuel_flow_cc_per_s", 1.0),
    "eng_fuelflow_direct_ccps": ("fuel_flow_cc_per_s", 1.0),
    "eng_fuelflow_direct2_gps": ("fuel_rate_g_per_s", 1.0),
    "cell_temp_c": ("ambient_temp_c", 1.0),
    "eng_oil_temp_c": ("engine_temp_c", 1.0),
    "eng_coolant_temp_c": ("engine_temp_c", 1.0),
}

# TUM BMW i3 trips.  Current is negative on discharge in the source: the factor -1 makes
# it positive on discharge, the convention of every channel here.
VARIABLE_MAP_TUM_BMW_I3: dict[str, tuple[str, float]] = {
    "time_s": ("time_s", 1.0),
    "velocity_kmh": ("speed_mps", units.MPS_PER_KMH),
    "elevation_m": ("elevation_m", 1.0),
    "throttle_pct": ("throttle", 0.01),
    "motor_torque_nm": ("motor_torque_nm", 1.0),
    "longitudinal_acceleration_mps2": ("accel_mps2", 1.0),
    "battery_voltage_v": ("battery_voltage_v", 1.0),
    "battery_current_a": ("battery_current_a", -1.0),
    "battery_temperature_c": ("battery_temp_c", 1.0),
    "soc_pct": ("soc", 0.01),
    "displayed_soc_pct": ("displayed_soc", 0.01),
    "heating_power_can_kw": ("heating_power_kw", 1.0),
    "aircon_power_kw": ("ac_power_kw", 1.0),
    "ambient_temperature_c": ("ambient_temp_c", 1.0),
    "cabin_temperature_sensor_c": ("cabin_temp_c", 1.0),
}

#: format name -> variable map
VARIABLE_MAPS = {
    "generic": VARIABLE_MAP_GENERIC,
    "anl_d3": VARIABLE_MAP_ANL_D3,
    "tum_bmw_i3": VARIABLE_MAP_TUM_BMW_I3,
}

#: channels that, alone or together, are a measured energy channel
_ENERGY_ALONE = frozenset({"fuel_power_kw", "fuel_rate_g_per_s", "fuel_flow_cc_per_s", "battery_power_kw"})


def detect_table_format(header: list[str]) -> str:
    """``"tum_bmw_i3"``, ``"anl_d3"`` or ``"generic"`` for a header."""
    canon = {normalize_column_name(h) for h in header}
    if {"velocity_kmh", "battery_current_a", "battery_voltage_v"} <= canon and "soc_pct" in canon:
        return "tum_bmw_i3"
    if "dyno_spd_mph" in canon:
        return "anl_d3"
    return "generic"


def pick_columns(table: Table, fmt: str, notes: list[str]
                 ) -> tuple[dict[str, tuple[int, float]], dict[str, int], list[Problem]]:
    """Columns of the format's map found in the header: ``(chosen, extras, problems)``.

    ``chosen`` maps channel -> (column index, factor); ``extras`` other numeric-looking columns of a
    generic file (normalised name -> index); ``problems`` a missing time, speed or energy channel.
    """
    vmap = VARIABLE_MAPS[fmt]
    canon = [normalize_column_name(h) for h in table.header]
    chosen: dict[str, tuple[int, float]] = {}
    extras: dict[str, int] = {}
    for j, c in enumerate(canon):
        if c in vmap:
            ch, factor = vmap[c]
            if ch in chosen:
                notes.append(f"column '{table.header[j]}' ignored: '{table.header[chosen[ch][0]]}' already gives {ch}")
                continue
            chosen[ch] = (j, factor)
        elif fmt == "generic" and c and c not in extras:
            extras[c] = j
    return chosen, extras, _missing(table, canon, chosen)


def _missing(table: Table, canon: list[str], chosen: dict) -> list[Problem]:
    problems = []
    if "time_s" not in chosen:
        problems.append(Problem("no time column; expected time_s", file=table.path))
    if "speed_mps" not in chosen:
        amb = [j for j, c in enumerate(canon) if c in ("speed", "velocity", "vehicle_speed")]
        odd = [j for j, c in enumerate(canon) if c.startswith(("speed_", "velocity_", "vehicle_speed_"))]
        if odd:
            problems.append(Problem("speed column with an unknown unit; use speed_mps, speed_mph or speed_kmh",
                                    **table.where(odd[0])))
        elif amb:
            problems.append(Problem("speed column has no unit in its name; rename it speed_mps, speed_mph "
                                    "or speed_kmh", **table.where(amb[0])))
        else:
            problems.append(Problem("no speed column; expected speed_mps, speed_mph or speed_kmh", file=table.path))
    if not (_ENERGY_ALONE & chosen.keys() or {"battery_voltage_v", "battery_current_a"} <= chosen.keys()):
        problems.append(Problem(
            "no measured energy channel; expected fuel_power_kw, fuel_rate_g_per_s, fuel_flow_cc_per_s, "
            "battery_power_kw or battery_voltage_v + battery_current_a", file=table.path))
    return problems


def parse_table(table: Table, fmt: str, chosen: dict[str, tuple[int, float]], extras: dict[str, int],
                notes: list[str]) -> Parsed:
    """The chosen columns as floats in channel units; text in a numeric column is an error."""
    problems: list[Problem] = []
    raw: dict[str, np.ndarray] = {}
    for ch, (j, factor) in chosen.items():
        col = table.column(j)
        vals, _, bad = to_float(col)
        if ch == "time_s" and bad.any():
            stamps = timestamps_s(col)
            if stamps is not None:
                vals, bad = stamps, np.zeros(len(vals), bool)
                notes.append(f"time from the date-time stamps of column '{table.header[j]}'")
        for k in np.flatnonzero(bad)[:10]:
            problems.append(Problem(f"not a number: {col.iloc[k]!r}", **table.where(j, int(k))))
        if bad.sum() > 10:
            problems.append(Problem(f"{int(bad.sum()) - 10} more non-numeric cells", **table.where(j)))
        raw[ch] = vals * factor
    for c, j in extras.items():
        vals, missing, bad = to_float(table.column(j))
        if bad.any() or missing.all():
            notes.append(f"column '{table.header[j]}' skipped: not numeric")
            continue
        raw[c] = vals
    if problems:
        from fastsim_panel.errors import InputError

        raise InputError(problems)
    index = {ch: j for ch, (j, _) in chosen.items()} | extras

    def locate(ch: str, k: int | None) -> dict:
        return table.where(index[ch], k) if ch in index else dict(file=table.path)

    t = raw.pop("time_s")
    return Parsed(table.path, fmt, t, raw, locate, notes)
