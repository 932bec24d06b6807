"""From parsed columns to a :class:`Recording`: time axis, missing cells, checks, energy, 1 s grid.

Every reader (the tables of :mod:`.tables`, the logger readers) produces a :class:`Parsed`: the
time of each row and each channel's values per row in the channel's unit (NaN where a row has no
reading).  :func:`finish` does the rest the same way for every format.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from fastsim_panel import units
from fastsim_panel.cycle import interval_mean
from fastsim_panel.errors import InputError, Problem
from fastsim_panel.recordings import maf
from fastsim_panel.recordings._model import (
    GASOLINE_DENSITY_KG_PER_L,
    GASOLINE_LHV_KJ_PER_KG,
    RATE_CHANNELS,
    Recording,
)

_G_PER_KG = 1000.0
_CC_PER_L = 1000.0
#: a time step longer than this many median steps (and > 2 s) is reported as a gap
_GAP_FACTOR = 5.0
#: a file sampled coarser than this many output steps is flagged coarse
COARSE_FACTOR = 1.5


@dataclass(frozen=True)
class ReadOptions:
    """Settings of a read (the keyword arguments of :func:`~fastsim_panel.recordings.load_recording`)."""

    name: str | None = None
    dt_s: float = 1.0
    fuel_density_kg_per_l: float = GASOLINE_DENSITY_KG_PER_L
    fuel_lhv_kj_per_kg: float = GASOLINE_LHV_KJ_PER_KG
    air_fuel_ratio: float = maf.AFR_PETROL
    cutoff_min_rpm: float = maf.CUTOFF_MIN_RPM
    drive: int | None = None
    keyoff_gap_s: float = 60.0


@dataclass
class Parsed:
    """Rows of a file in channel units: ``t`` [s] per row and ``raw[channel]`` per row (NaN = none)."""

    path: str
    fmt: str
    t: np.ndarray
    raw: dict[str, np.ndarray]
    locate: Callable[[str, int | None], dict]  # channel (or "time_s"), row index -> Problem location
    notes: list[str] = field(default_factory=list)
    sparse: bool = False  # one channel per row (each channel has its own readings)
    rows: np.ndarray | None = None  # file row index of each row (for messages)
    drive: int | None = None
    breaks: tuple[int, ...] = ()  # row positions where the logger started a new log (a key-off)
    clock_jitter_s: float = 0.0  # rows this much earlier than a row before them are dropped, not refused

    def __post_init__(self):
        if self.rows is None:
            self.rows = np.arange(len(self.t))

    def take(self, keep: np.ndarray) -> None:
        self.t = self.t[keep]
        self.raw = {k: v[keep] for k, v in self.raw.items()}
        self.rows = self.rows[keep]

    def where(self, ch: str, k: int | None = None) -> dict:
        return self.locate(ch, None if k is None else int(self.rows[k]))


def _time_axis(p: Parsed) -> float:
    """Drop rows without a time or with a repeated one, refuse time going backwards, start at 0.

    Returns the median step [s] of the rows.
    """
    if np.isnan(p.t).any():
        keep = ~np.isnan(p.t)
        p.notes.append(f"{int((~keep).sum())} rows without a time dropped")
        p.take(keep)
    if p.clock_jitter_s > 0:
        _drop_clock_jitter(p)
    dt = np.diff(p.t)
    back = np.flatnonzero(dt < 0)
    if back.size:
        raise InputError([Problem(f"time goes backwards: {p.t[k + 1]:g} after {p.t[k]:g}", **p.where("time_s", k + 1))
                          for k in back[:10]])
    dup = np.concatenate([[False], dt == 0])
    if dup.any() and not p.sparse:
        p.notes.append(f"{int(dup.sum())} rows with a repeated time dropped")
    if dup.any():
        _merge_repeated_times(p, dup)
    if len(p.t) < 2:
        raise InputError(Problem("fewer than 2 distinct times", file=p.path))
    if p.t[0] != 0:
        p.notes.append(f"time shifted by {-p.t[0]:g} s to start at 0")
        p.t = p.t - p.t[0]
    dt = np.diff(p.t)
    med = float(np.median(dt))
    gaps = np.flatnonzero(dt > max(_GAP_FACTOR * med, 2.0))
    for k in gaps[:10]:
        p.notes.append(f"gap of {dt[k]:g} s at t = {p.t[k]:g} s filled by linear interpolation")
    if gaps.size > 10:
        p.notes.append(f"{gaps.size - 10} more gaps")
    return med


def _drop_clock_jitter(p: Parsed) -> None:
    """Rows stamped at most ``clock_jitter_s`` earlier than a row before them are dropped (a logger's
    clock stepping back a fraction of a second); a larger step back stays an error."""
    latest = np.maximum.accumulate(p.t)
    behind = latest - p.t
    late = (behind > 0) & (behind <= p.clock_jitter_s)
    if late.any():
        p.notes.append(f"{int(late.sum())} row(s) stamped up to {float(behind[late].max()):.3g} s earlier than a "
                       f"row before them (logger clock jitter, <= {p.clock_jitter_s:g} s) dropped")
        p.take(~late)


def _merge_repeated_times(p: Parsed, dup: np.ndarray) -> None:
    """Rows with a repeated time are dropped; in a sparse log their readings go to the kept row."""
    keep = ~dup
    if not p.sparse:
        p.take(keep)
        return
    group = np.cumsum(keep) - 1
    n = int(keep.sum())
    for ch, v in p.raw.items():
        have = ~np.isnan(v)
        merged = np.full(n, np.nan)
        merged[group[have]] = v[have]  # the last reading at a repeated time wins
        p.raw[ch] = merged
    p.t = p.t[keep]
    p.rows = p.rows[keep]


def _fill_missing(p: Parsed) -> None:
    """Missing cells filled by linear interpolation in time; a channel without values dropped."""
    filled = []
    for ch in list(p.raw):
        v = p.raw[ch]
        nan = np.isnan(v)
        if nan.all():
            del p.raw[ch]
            if ch == "speed_mps":
                raise InputError(Problem("speed column has no values", **p.where(ch)))
            p.notes.append(f"channel {ch} dropped: no values")
            continue
        if nan.any():
            p.raw[ch] = np.interp(p.t, p.t[~nan], v[~nan])
            filled.append(ch)
            if not p.sparse:
                p.notes.append(f"{ch}: {int(nan.sum())} missing values filled by linear interpolation")
    if p.sparse and filled:
        p.notes.append("one channel per row: each channel interpolated linearly between its own readings")


def _check(p: Parsed) -> None:
    spd = p.raw["speed_mps"]
    if (spd < -0.05).any():
        k = int(np.flatnonzero(spd < -0.05)[0])
        raise InputError(Problem(f"speed must be >= 0, got {spd[k]:g} m/s", **p.where("speed_mps", k)))
    p.raw["speed_mps"] = np.maximum(spd, 0.0)
    soc = p.raw.get("soc")
    if soc is not None and (soc.max() > 1.0 + 1e-9 or soc.min() < -1e-9):
        raise InputError(Problem(
            f"soc must be a fraction 0-1, got {soc.min():g}..{soc.max():g}; name the column "
            "soc_pct for percent", **p.where("soc")))


def _energy_native(p: Parsed, opt: ReadOptions) -> None:
    """Fuel power from a fuel mass or volume flow, battery power from voltage x current (native rate)."""
    raw, notes = p.raw, p.notes
    if "fuel_power_kw" not in raw:
        if "fuel_rate_g_per_s" in raw:
            raw["fuel_power_kw"] = raw["fuel_rate_g_per_s"] / _G_PER_KG * opt.fuel_lhv_kj_per_kg
            notes.append(f"fuel_power_kw = fuel_rate_g_per_s x LHV {opt.fuel_lhv_kj_per_kg:.0f} kJ/kg")
        elif "fuel_flow_cc_per_s" in raw:
            # cc/s x kg/L / (cc/L) = kg/s; x kJ/kg = kW
            raw["fuel_power_kw"] = (raw["fuel_flow_cc_per_s"] * opt.fuel_density_kg_per_l / _CC_PER_L
                                    * opt.fuel_lhv_kj_per_kg)
            notes.append(f"fuel_power_kw = fuel_flow_cc_per_s x {opt.fuel_density_kg_per_l:g} g/mL x LHV "
                         f"{opt.fuel_lhv_kj_per_kg:.0f} kJ/kg")
    if "battery_power_kw" not in raw and {"battery_voltage_v", "battery_current_a"} <= raw.keys():
        raw["battery_power_kw"] = raw["battery_voltage_v"] * raw["battery_current_a"] / units.W_PER_KW
        notes.append("battery_power_kw = battery_voltage_v x battery_current_a (positive = discharging)")


def _fuel_from_maf(raw: dict[str, np.ndarray], dt_s: float, opt: ReadOptions, notes: list[str]) -> bool:
    """``fuel_power_kw`` from mass air flow on the output grid when no fuel channel was logged."""
    if "fuel_power_kw" in raw or "maf_g_per_s" not in raw:
        return False
    cut = maf.overrun_cutoff(raw["speed_mps"], dt_s, raw.get("engine_speed_rpm"), raw.get("pedal"),
                             raw.get("throttle"), cutoff_min_rpm=opt.cutoff_min_rpm)
    fuel_g_per_s = maf.fuel_rate_from_maf_g_per_s(raw["maf_g_per_s"], cut, air_fuel_ratio=opt.air_fuel_ratio)
    raw["fuel_rate_g_per_s"] = fuel_g_per_s
    raw["fuel_power_kw"] = fuel_g_per_s / _G_PER_KG * opt.fuel_lhv_kj_per_kg
    rule = ("no overrun cut-off applied (needs engine speed and pedal or throttle)" if cut is None else
            f"fuel cut in {int(cut.sum())} s of overrun (engine above {opt.cutoff_min_rpm:g} rpm, "
            f"decelerating below {maf.DECEL_MPS2:g} m/s2, pedal released or throttle closed)")
    notes.append(f"fuel is a MAF proxy: fuel_rate_g_per_s = maf_g_per_s / air-fuel ratio "
                 f"{opt.air_fuel_ratio:g}; {rule}; fuel_power_kw = fuel x LHV {opt.fuel_lhv_kj_per_kg:.0f} kJ/kg")
    return True


def _resample(p: Parsed, dt_s: float, med: float) -> None:
    n = int(np.floor(p.t[-1] / dt_s + 1e-9))
    new_t = np.arange(n + 1) * dt_s
    if len(p.t) == len(new_t) and np.allclose(p.t, new_t, atol=1e-6):
        return
    if med > COARSE_FACTOR * dt_s:
        p.notes.append(f"coarse sampling: a median step of {med:g} s brought to {dt_s:g} s by interpolation "
                       "(rates averaged per step, states interpolated); accelerations and power peaks "
                       "between samples are not seen")
    else:
        p.notes.append(f"resampled from a median step of {med:g} s to {dt_s:g} s "
                       "(rates averaged per step, states interpolated)")
    p.raw = {ch: (interval_mean(p.t, v, new_t) if ch in RATE_CHANNELS else np.interp(new_t, p.t, v))
             for ch, v in p.raw.items()}
    p.t = new_t


def _source_step_s(p: Parsed, med: float) -> float:
    """Median step of the file [s]; for a sparse log the median step of the speed readings."""
    if not p.sparse:
        return med
    have = ~np.isnan(p.raw["speed_mps"])
    ts = p.t[have]
    return float(np.median(np.diff(ts))) if len(ts) > 1 else math.nan


def finish(p: Parsed, opt: ReadOptions, stem: str) -> Recording:
    """The :class:`Recording` of parsed rows (see the module docstring)."""
    if len(p.t) < 2:
        raise InputError(Problem("fewer than 2 data rows", file=p.path))
    med = _time_axis(p)
    step = _source_step_s(p, med)
    _fill_missing(p)
    _check(p)
    _energy_native(p, opt)
    _resample(p, opt.dt_s, step if p.sparse else med)
    proxy = _fuel_from_maf(p.raw, opt.dt_s, opt, p.notes)
    speed = np.maximum(p.raw.pop("speed_mps"), 0.0)
    return Recording(
        name=opt.name or stem, source_format=p.fmt, time_s=p.t, speed_mps=speed, channels=p.raw,
        notes=tuple(p.notes), path=p.path, fuel_density_kg_per_l=opt.fuel_density_kg_per_l,
        fuel_lhv_kj_per_kg=opt.fuel_lhv_kj_per_kg, source_step_s=float(step),
        coarse=bool(step > COARSE_FACTOR * opt.dt_s), fuel_is_maf_proxy=proxy, drive=p.drive,
    )
