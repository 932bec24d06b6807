"""Measured drive recordings: readers that normalise names and units at the boundary.

Three formats are read by :func:`load_recording`, detected from the header:

``generic``
    CSV (``,`` ``;`` or tab) or ``.xlsx`` with ``time_s`` (or date-time stamps in
    ``timestamp`` / ``datetime``), a speed column
    (``speed_mps``, ``speed_mph`` or ``speed_kmh``) and a measured energy channel:
    ``fuel_power_kw``, ``fuel_rate_g_per_s``, ``fuel_flow_cc_per_s``,
    ``battery_power_kw`` (positive = discharging) or ``battery_voltage_v`` +
    ``battery_current_a`` (positive = discharging).  Optional: ``soc`` [0-1] or
    ``soc_pct``, ``engine_temp_c``, ``ambient_temp_c``, ``cabin_temp_c``,
    ``elevation_m``, ``grade`` [-], ``aux_power_kw``, ``hvac_power_kw`` and any other
    numeric column (kept under its normalised name).  Units may also be written in
    brackets (``Speed [km/h]``) or in a second header row.
``anl_d3``
    Argonne Downloadable Dynamometer Database test files (``Time[s]``,
    ``Dyno_Spd[mph]``, ``Eng_FuelFlow_Direct_DI[ccps]``, ...).
``tum_bmw_i3``
    TUM "Battery and Heating Data in Real Driving Cycles" BMW i3 trips (``;``,
    latin-1, 10 Hz, ``Battery Current [A]`` negative = discharge).

Each format has a ``VARIABLE_MAP`` (source header, normalised -> channel name and
factor), in the manner of pvlib's ``iotools``.  Whatever the format, the result is
a :class:`Recording` on a 1 s grid whose channels use the names above; fuel
volume or mass flow is turned into fuel power with the fuel's density and lower
heating value, and battery voltage x current into battery power.

Resampling: rates (speed, powers, flows, current) are averaged over each 1 s step
(:func:`fastsim_panel.cycle.interval_mean`, which keeps distance and energy);
states (temperatures, SOC, elevation, voltage) are interpolated.  Missing cells
are filled by linear interpolation in time and every fill, gap and resampling is
written to :attr:`Recording.notes`.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from fastsim_panel import units
from fastsim_panel.cycle import (
    DEFAULT_GRADE_WINDOW_M,
    Cycle,
    clip_mask,
    grade_from_elevation,
    interval_mean,
    normalize_column_name,
)
from fastsim_panel.errors import InputError, Problem

#: gasoline (Tier II EEE certification fuel) density used by NREL for the D3 data [kg/L] (= g/mL)
GASOLINE_DENSITY_KG_PER_L = 0.743
#: gasoline lower heating value, 18,344 BTU/lbm, in [kJ/kg] (42.67 MJ/kg)
GASOLINE_LHV_KJ_PER_KG = 18344.0 * units.J_PER_BTU / units.KG_PER_LBM / units.W_PER_KW

_G_PER_KG = 1000.0
_CC_PER_L = 1000.0

#: a time step longer than this many median steps (and > 2 s) is reported as a gap
_GAP_FACTOR = 5.0

#: channels that are rates (integrated over time): averaged over each new step
RATE_CHANNELS = frozenset({
    "speed_mps", "fuel_power_kw", "fuel_rate_g_per_s", "fuel_flow_cc_per_s", "battery_power_kw",
    "battery_current_a", "aux_power_kw", "hvac_power_kw", "heating_power_kw", "ac_power_kw",
})

#: energy channels, in order of preference for :attr:`Recording.energy_channel`
ENERGY_CHANNELS = ("fuel_power_kw", "battery_power_kw")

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


@dataclass(frozen=True, eq=False)
class Recording:
    """A measured drive on a 1 s grid, channels in SI-with-unit names.

    Parameters
    ----------
    name : str
        File stem unless given.
    source_format : str
        ``"generic"``, ``"anl_d3"`` or ``"tum_bmw_i3"``.
    time_s : ndarray
        Time [s], 0, 1, 2, ...
    speed_mps : ndarray
        Measured speed [m/s].
    channels : dict of str -> ndarray
        Other channels at ``time_s`` (``fuel_power_kw`` [kW], ``battery_power_kw`` [kW,
        + = discharge], ``soc`` [-], ``elevation_m`` [m], ``ambient_temp_c`` [degC], ...).
    notes : tuple of str
        What was done to the data (resampling, gaps, filled cells, hidden channels).
    path : str
        The file read.
    fuel_density_kg_per_l, fuel_lhv_kj_per_kg : float
        Fuel density [kg/l] and lower heating value [kJ/kg] used for fuel power.
    hidden : tuple of str
        Channels hidden by :meth:`without` (kept, but not used by the model).
    """

    name: str
    source_format: str
    time_s: np.ndarray
    speed_mps: np.ndarray
    channels: dict[str, np.ndarray]
    notes: tuple[str, ...] = ()
    path: str = ""
    fuel_density_kg_per_l: float = GASOLINE_DENSITY_KG_PER_L
    fuel_lhv_kj_per_kg: float = GASOLINE_LHV_KJ_PER_KG
    hidden: tuple[str, ...] = field(default=())

    def __repr__(self) -> str:
        return (f"Recording(name={self.name!r}, format={self.source_format!r}, n={len(self.time_s)}, "
                f"channels={sorted(self.channels)})")

    # ---- derived numbers ----------------------------------------------------------
    @property
    def dt_s(self) -> np.ndarray:
        """Step durations [s] (0 for the first sample)."""
        return np.diff(self.time_s, prepend=self.time_s[0])

    @property
    def duration_s(self) -> float:
        """Duration [s]."""
        return float(self.time_s[-1] - self.time_s[0])

    @property
    def dist_m(self) -> float:
        """Distance [m], ``sum(speed_mps * dt_s)`` (the cycle convention)."""
        return float(np.sum(self.speed_mps * self.dt_s))

    @property
    def energy_channel(self) -> str | None:
        """The measured energy channel: ``"fuel_power_kw"`` or ``"battery_power_kw"`` (None if hidden)."""
        for ch in ENERGY_CHANNELS:
            if ch in self.channels:
                return ch
        return None

    def energy_kwh(self, channel: str) -> float:
        """Time integral of a power channel [kWh] (``sum(p * dt_s)`` over 1 s means).

        Parameters
        ----------
        channel : str
            Name of a power channel (``..._kw``).
        """
        return float(np.sum(self.channels[channel] * self.dt_s) / units.S_PER_H)

    def summary(self) -> dict[str, float]:
        """Distance [mi], duration [s], fuel and battery energy [kWh], mpgge, kWh/mi."""
        dist_mi = self.dist_m / units.M_PER_MI
        out: dict[str, float] = {"dist_mi": dist_mi, "duration_s": self.duration_s}
        if "fuel_power_kw" in self.channels:
            fuel = self.energy_kwh("fuel_power_kw")
            out["fuel_kwh"] = fuel
            out["mpgge"] = dist_mi / (fuel / units.KWH_PER_GGE) if fuel > 0 else math.inf
        if "battery_power_kw" in self.channels:
            batt = self.energy_kwh("battery_power_kw")
            out["battery_kwh"] = batt
            out["kwh_per_mi"] = batt / dist_mi if dist_mi > 0 else math.nan
        return out

    # ---- conversions --------------------------------------------------------------
    def to_cycle(self, *, use_grade: bool = True, grade_window_m: float = DEFAULT_GRADE_WINDOW_M,
                 name: str | None = None) -> Cycle:
        """The recorded speed as a :class:`Cycle`.

        Grade comes from a ``grade`` channel, else from ``elevation_m``
        (:func:`fastsim_panel.cycle.grade_from_elevation`), unless ``use_grade``
        is False or the channel is hidden.

        Parameters
        ----------
        use_grade : bool, default True
            Take the road grade from the recording (``grade`` or ``elevation_m`` channel);
            False drives the cycle flat.
        grade_window_m : float, default 50
            Distance window of the grade derived from ``elevation_m`` [m].
        name : str, optional
            Cycle name; default: the recording's name.
        """
        cyc = Cycle(name or self.name, self.time_s, self.speed_mps)
        if use_grade and "grade" in self.channels:
            return cyc.replace(grade=self.channels["grade"])
        if use_grade and "elevation_m" in self.channels:
            return cyc.replace(grade=grade_from_elevation(cyc.step_dist_m, self.channels["elevation_m"],
                                                          grade_window_m))
        return cyc

    def without(self, *channels: str) -> "Recording":
        """A copy with channels hidden (to conceal an effect from a diagnosis).

        Parameters
        ----------
        *channels : str
            Names of the channels to hide.

        Raises
        ------
        InputError
            A name that is not a channel of this recording.
        """
        unknown = [c for c in channels if c not in self.channels]
        if unknown:
            raise InputError(Problem(
                f"cannot hide {', '.join(unknown)}: not a channel (channels: {', '.join(sorted(self.channels))})",
                file=self.path))
        kept = {k: v for k, v in self.channels.items() if k not in channels}
        return dataclasses.replace(self, channels=kept, hidden=self.hidden + tuple(channels),
                                   notes=self.notes + (f"hidden: {', '.join(channels)}",))

    def clip(self, t_start_s: float = 0.0, t_end_s: float | None = None) -> "Recording":
        """The part with ``t_start_s <= time_s <= t_end_s``, time restarted at 0 (e.g. one test bag).

        Parameters
        ----------
        t_start_s : float, default 0
            Start of the kept part [s].
        t_end_s : float, optional
            End of the kept part [s]; ``None`` keeps the rest of the recording.
        """
        m = clip_mask(self.time_s, t_start_s, t_end_s, file=self.path)
        t_end_s = self.time_s[-1] if t_end_s is None else t_end_s
        return dataclasses.replace(
            self, time_s=self.time_s[m] - self.time_s[m][0], speed_mps=self.speed_mps[m],
            channels={k: v[m] for k, v in self.channels.items()},
            notes=self.notes + (f"clipped to {t_start_s:g}..{t_end_s:g} s",))

    def to_dataframe(self):
        """``pandas.DataFrame`` with ``time_s``, ``speed_mps`` and every channel."""
        import pandas as pd

        return pd.DataFrame({"time_s": self.time_s, "speed_mps": self.speed_mps, **self.channels})


# --------------------------------------------------------------------------------------
# reading
# --------------------------------------------------------------------------------------


@dataclass
class _Table:
    path: str
    header: list[str]
    columns: list[list[Any]]  # raw cell values per column
    sheet: str | None = None
    first_row: int = 2  # file line / sheet row of the first data row

    def where(self, j: int, k: int | None = None) -> dict:
        if self.sheet is not None:
            from openpyxl.utils import get_column_letter

            cell = None if k is None else f"{get_column_letter(j + 1)}{k + self.first_row}"
            return dict(file=self.path, sheet=self.sheet, cell=cell, column=self.header[j])
        return dict(file=self.path, column=self.header[j], row=None if k is None else k + self.first_row)


def _read_text(path: Path) -> _Table:
    import pandas as pd

    raw = path.read_bytes()
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError:
        text = raw.decode("latin-1")
    first = text.lstrip("\ufeff").split("\n", 1)[0]
    if not first.strip():
        raise InputError(Problem("file is empty or has no header line", file=str(path), row=1))
    sep = max([",", ";", "\t"], key=first.count)
    import io

    try:
        df = pd.read_csv(io.StringIO(text.lstrip("\ufeff")), sep=sep, dtype=str, keep_default_na=False,
                         skip_blank_lines=True)
    except (pd.errors.ParserError, UnicodeDecodeError) as exc:
        raise InputError(Problem(f"cannot parse as a delimited table: {exc}", file=str(path))) from None
    header = [str(h) for h in df.columns]
    return _Table(str(path), header, [df.iloc[:, j].tolist() for j in range(df.shape[1])])


def _read_xlsx(path: Path, sheet: str | None) -> _Table:
    import openpyxl

    try:
        wb = openpyxl.load_workbook(path, read_only=True, data_only=True)
    except Exception as exc:  # openpyxl raises many types for a corrupt file
        raise InputError(Problem(f"cannot open as an Excel workbook: {exc}", file=str(path))) from None
    try:
        if sheet is not None and sheet not in wb.sheetnames:
            raise InputError(Problem(f"no sheet {sheet!r} (sheets: {', '.join(wb.sheetnames)})", file=str(path)))
        ws = wb[sheet] if sheet is not None else wb.worksheets[0]
        rows = [list(r) for r in ws.iter_rows(values_only=True)]
    finally:
        wb.close()
    if not rows or all(c is None for c in rows[0]):
        raise InputError(Problem("sheet is empty or has no header row", file=str(path), sheet=ws.title, row=1))
    header = ["" if c is None else str(c) for c in rows[0]]
    while rows and len(rows) > 1 and all(c is None for c in rows[-1]):
        rows.pop()
    data = rows[1:]
    cols = [[(r[j] if j < len(r) else None) for r in data] for j in range(len(header))]
    return _Table(str(path), header, cols, sheet=ws.title)


def _to_float(values: list[Any]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Floats, a mask of missing cells (empty / NaN) and a mask of unparsable text."""
    out = np.empty(len(values))
    missing = np.zeros(len(values), bool)
    bad = np.zeros(len(values), bool)
    for k, v in enumerate(values):
        if v is None:
            missing[k] = True
            out[k] = math.nan
            continue
        if isinstance(v, (int, float)) and not isinstance(v, bool):
            x = float(v)
        else:
            s = str(v).strip()
            if s == "" or s.lower() in ("nan", "na", "n/a", "null", "none", "-"):
                missing[k] = True
                out[k] = math.nan
                continue
            try:
                x = float(s)
            except ValueError:
                bad[k] = True
                out[k] = math.nan
                continue
        if not math.isfinite(x):
            missing[k] = True
        out[k] = x
    return out, missing, bad


def _timestamps_s(values: list[Any]) -> np.ndarray | None:
    """Seconds since the first of a column of date-time stamps, or None if they are not all stamps."""
    import datetime as _dt

    import pandas as pd

    if all(isinstance(v, _dt.datetime) for v in values):
        stamps = pd.to_datetime(pd.Series(values))
    else:
        try:
            stamps = pd.to_datetime(pd.Series([str(v).strip() for v in values]), errors="raise", format="mixed")
        except (ValueError, TypeError, OverflowError):
            return None
    if stamps.isna().any():
        return None
    return ((stamps - stamps.iloc[0]).dt.total_seconds()).to_numpy(float)


def _merge_units_row(table: _Table, notes: list[str]) -> None:
    """A second header row of units (``s``, ``km/h``, ``kW``, ...) is folded into the names.

    ``time`` over ``s`` becomes ``time [s]`` (-> ``time_s``), ``speed`` over ``km/h``
    ``speed [km/h]`` (-> ``speed_kmh``).  Detected when no cell of the first data
    row is a number and at least one is a known unit word.
    """
    if not table.columns or not table.columns[0]:
        return
    first = [col[0] for col in table.columns]
    texts = ["" if v is None else str(v).strip() for v in first]
    vals, _, _ = _to_float(first)
    if np.isfinite(vals).any():
        return  # some cell is a number: a data row
    unit_words = {"s", "sec", "m/s", "mph", "km/h", "kmh", "kw", "w", "v", "a", "%", "-", "degc", "°c", "c",
                  "m", "g/s", "cc/s", "ml/s", "kwh", "rpm", "nm"}
    if not any(t.lower().strip("[]()") in unit_words for t in texts):
        return
    table.header = [f"{h} [{t.strip('[]()')}]" if t else h for h, t in zip(table.header, texts, strict=True)]
    table.columns = [col[1:] for col in table.columns]
    table.first_row += 1
    notes.append("second header row read as units")


def detect_format(header: list[str]) -> str:
    """The recording format of a header: ``"tum_bmw_i3"``, ``"anl_d3"`` or ``"generic"``.

    Parameters
    ----------
    header : list of str
        Column headers of the recording file.
    """
    canon = {normalize_column_name(h) for h in header}
    if {"velocity_kmh", "battery_current_a", "battery_voltage_v"} <= canon and "soc_pct" in canon:
        return "tum_bmw_i3"
    if "dyno_spd_mph" in canon:
        return "anl_d3"
    return "generic"


def load_recording(
    path: str | Path,
    *,
    name: str | None = None,
    source_format: str | None = None,
    sheet: str | None = None,
    dt_s: float = 1.0,
    fuel_density_kg_per_l: float = GASOLINE_DENSITY_KG_PER_L,
    fuel_lhv_kj_per_kg: float = GASOLINE_LHV_KJ_PER_KG,
) -> Recording:
    """Read a recording in any supported format (see the module docstring).

    Parameters
    ----------
    path : str or Path
        CSV / text file or ``.xlsx`` workbook.
    name : str, optional
        Default: the file stem.
    source_format : {"generic", "anl_d3", "tum_bmw_i3"}, optional
        Force a format instead of detecting it from the header.
    sheet : str, optional
        Worksheet of an ``.xlsx`` file (default: the first).
    dt_s : float, default 1.0
        Output step [s].
    fuel_density_kg_per_l : float, default 0.743
        Fuel density [kg/L] for ``fuel_flow_cc_per_s`` (gasoline, NREL's value for D3).
    fuel_lhv_kj_per_kg : float, default 42,671
        Fuel lower heating value [kJ/kg] (18,344 BTU/lbm).

    Returns
    -------
    Recording

    Raises
    ------
    InputError
        Unreadable file, no time / speed / energy channel, ``soc`` outside 0-1,
        text in a numeric channel, time going backwards -- naming file, column, row.
    """
    path = Path(path)
    if not path.exists():
        raise InputError(Problem("file not found", file=str(path)))
    if path.is_dir():
        raise InputError(Problem("is a folder, expected a recording file", file=str(path)))
    table = _read_xlsx(path, sheet) if path.suffix.lower() in (".xlsx", ".xlsm") else _read_text(path)
    notes_pre: list[str] = []
    _merge_units_row(table, notes_pre)
    fmt = source_format or detect_format(table.header)
    if fmt not in VARIABLE_MAPS:
        raise InputError(Problem(f"unknown recording format {fmt!r}; one of {', '.join(VARIABLE_MAPS)}",
                                 file=str(path)))
    vmap = VARIABLE_MAPS[fmt]
    notes: list[str] = [f"format: {fmt}", *notes_pre]
    problems: list[Problem] = []

    # ---- pick columns -------------------------------------------------------------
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
    if "time_s" not in chosen:
        problems.append(Problem(f"no time column; expected time_s (found: {', '.join(table.header)})",
                                file=str(path)))
    if "speed_mps" not in chosen:
        amb = [table.header[j] for j, c in enumerate(canon) if c in ("speed", "velocity", "vehicle_speed")]
        odd = [j for j, c in enumerate(canon) if c.startswith(("speed_", "velocity_", "vehicle_speed_"))]
        if odd:
            problems.append(Problem("speed column with an unknown unit; use speed_mps, speed_mph or speed_kmh",
                                    **table.where(odd[0])))
        elif amb:
            problems.append(Problem("speed column has no unit in its name; rename it speed_mps, speed_mph "
                                    "or speed_kmh", **table.where(canon.index(normalize_column_name(amb[0])))))
        else:
            problems.append(Problem("no speed column; expected speed_mps, speed_mph or speed_kmh "
                                    f"(found: {', '.join(table.header)})", file=str(path)))
    has_energy = ({"fuel_power_kw", "fuel_rate_g_per_s", "fuel_flow_cc_per_s", "battery_power_kw"} & chosen.keys()
                  or {"battery_voltage_v", "battery_current_a"} <= chosen.keys())
    if not has_energy:
        problems.append(Problem(
            "no measured energy channel; expected fuel_power_kw, fuel_rate_g_per_s, fuel_flow_cc_per_s, "
            "battery_power_kw or battery_voltage_v + battery_current_a", file=str(path)))
    if problems:
        raise InputError(problems)
    n_rows = len(table.columns[0])
    if n_rows < 2:
        raise InputError(Problem("fewer than 2 data rows", file=str(path)))

    # ---- parse --------------------------------------------------------------------
    raw: dict[str, np.ndarray] = {}
    for ch, (j, factor) in chosen.items():
        vals, missing, bad = _to_float(table.columns[j])
        if ch == "time_s" and bad.any():
            stamps = _timestamps_s(table.columns[j])
            if stamps is not None:
                vals, bad = stamps, np.zeros(len(vals), bool)
                notes.append(f"time from the date-time stamps of column '{table.header[j]}'")
        for k in np.flatnonzero(bad)[:10]:
            problems.append(Problem(f"not a number: {table.columns[j][k]!r}", **table.where(j, int(k))))
        if bad.sum() > 10:
            problems.append(Problem(f"{int(bad.sum()) - 10} more non-numeric cells", **table.where(j)))
        raw[ch] = vals * factor
    for c, j in extras.items():
        vals, missing, bad = _to_float(table.columns[j])
        if bad.any() or missing.all():
            notes.append(f"column '{table.header[j]}' skipped: not numeric")
            continue
        raw[c] = vals
    if problems:
        raise InputError(problems)

    # ---- time axis ----------------------------------------------------------------
    t = raw.pop("time_s")
    tj = chosen["time_s"][0]
    if np.isnan(t).any():
        keep = ~np.isnan(t)
        notes.append(f"{int((~keep).sum())} rows without a time dropped")
        t = t[keep]
        raw = {k: v[keep] for k, v in raw.items()}
    dt = np.diff(t)
    back = np.flatnonzero(dt < 0)
    if back.size:
        raise InputError([Problem(f"time goes backwards: {t[k + 1]:g} after {t[k]:g}", **table.where(tj, int(k) + 1))
                          for k in back[:10]])
    dup = np.concatenate([[False], dt == 0])
    if dup.any():
        notes.append(f"{int(dup.sum())} rows with a repeated time dropped")
        t = t[~dup]
        raw = {k: v[~dup] for k, v in raw.items()}
    if len(t) < 2:
        raise InputError(Problem("fewer than 2 distinct times", file=str(path)))
    if t[0] != 0:
        notes.append(f"time shifted by {-t[0]:g} s to start at 0")
        t = t - t[0]
    dt = np.diff(t)
    med = float(np.median(dt))
    gaps = np.flatnonzero(dt > max(_GAP_FACTOR * med, 2.0))
    for k in gaps[:10]:
        notes.append(f"gap of {dt[k]:g} s at t = {t[k]:g} s filled by linear interpolation")
    if gaps.size > 10:
        notes.append(f"{gaps.size - 10} more gaps")

    # ---- missing values -----------------------------------------------------------
    for ch in list(raw):
        v = raw[ch]
        nan = np.isnan(v)
        if nan.all():
            notes.append(f"channel {ch} dropped: no values")
            del raw[ch]
            if ch == "speed_mps":
                raise InputError(Problem("speed column has no values", **table.where(chosen[ch][0])))
            continue
        if nan.any():
            raw[ch] = np.interp(t, t[~nan], v[~nan])
            notes.append(f"{ch}: {int(nan.sum())} missing values filled by linear interpolation")

    # ---- checks -------------------------------------------------------------------
    spd = raw["speed_mps"]
    if (spd < -0.05).any():
        k = int(np.flatnonzero(spd < -0.05)[0])
        raise InputError(Problem(f"speed must be >= 0, got {spd[k]:g} m/s", **table.where(chosen["speed_mps"][0], k)))
    raw["speed_mps"] = np.maximum(spd, 0.0)
    if "soc" in raw and (raw["soc"].max() > 1.0 + 1e-9 or raw["soc"].min() < -1e-9):
        j = chosen["soc"][0]
        raise InputError(Problem(
            f"soc must be a fraction 0-1, got {raw['soc'].min():g}..{raw['soc'].max():g}; name the column "
            "soc_pct for percent", **table.where(j)))

    # ---- energy channels (at the native rate, before resampling) -------------------
    if "fuel_power_kw" not in raw:
        if "fuel_rate_g_per_s" in raw:
            raw["fuel_power_kw"] = raw["fuel_rate_g_per_s"] / _G_PER_KG * fuel_lhv_kj_per_kg
            notes.append(f"fuel_power_kw = fuel_rate_g_per_s x LHV {fuel_lhv_kj_per_kg:.0f} kJ/kg")
        elif "fuel_flow_cc_per_s" in raw:
            # cc/s x kg/L / (cc/L) = kg/s; x kJ/kg = kW
            raw["fuel_power_kw"] = raw["fuel_flow_cc_per_s"] * fuel_density_kg_per_l / _CC_PER_L * fuel_lhv_kj_per_kg
            notes.append(f"fuel_power_kw = fuel_flow_cc_per_s x {fuel_density_kg_per_l:g} g/mL x LHV "
                         f"{fuel_lhv_kj_per_kg:.0f} kJ/kg")
    if "battery_power_kw" not in raw and {"battery_voltage_v", "battery_current_a"} <= raw.keys():
        raw["battery_power_kw"] = raw["battery_voltage_v"] * raw["battery_current_a"] / units.W_PER_KW
        notes.append("battery_power_kw = battery_voltage_v x battery_current_a (positive = discharging)")

    # ---- resample to the output grid ----------------------------------------------
    n = int(np.floor(t[-1] / dt_s + 1e-9))
    new_t = np.arange(n + 1) * dt_s
    if not (len(t) == len(new_t) and np.allclose(t, new_t, atol=1e-6)):
        notes.append(f"resampled from a median step of {med:g} s to {dt_s:g} s "
                     "(rates averaged per step, states interpolated)")
        out = {}
        for ch, v in raw.items():
            out[ch] = interval_mean(t, v, new_t) if ch in RATE_CHANNELS else np.interp(new_t, t, v)
        raw = out
        t = new_t
    speed = np.maximum(raw.pop("speed_mps"), 0.0)
    return Recording(
        name=name or path.stem, source_format=fmt, time_s=t, speed_mps=speed, channels=raw,
        notes=tuple(notes), path=str(path), fuel_density_kg_per_l=fuel_density_kg_per_l,
        fuel_lhv_kj_per_kg=fuel_lhv_kj_per_kg,
    )


__all__ = [
    "ENERGY_CHANNELS", "GASOLINE_DENSITY_KG_PER_L", "GASOLINE_LHV_KJ_PER_KG", "Recording",
    "VARIABLE_MAPS", "VARIABLE_MAP_ANL_D3", "VARIABLE_MAP_GENERIC", "VARIABLE_MAP_TUM_BMW_I3",
    "detect_format", "load_recording",
]
