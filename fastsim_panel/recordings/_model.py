"""The :class:`Recording` type: a measured drive on a 1 s grid, channels in SI-with-unit names."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np

from fastsim_panel import units
from fastsim_panel.cycle import DEFAULT_GRADE_WINDOW_M, Cycle, clip_mask, grade_from_elevation
from fastsim_panel.errors import InputError, Problem

#: gasoline (Tier II EEE certification fuel) density used by NREL for the D3 data [kg/L] (= g/mL)
GASOLINE_DENSITY_KG_PER_L = 0.743
#: gasoline lower heating value, 18,344 BTU/lbm, in [kJ/kg] (42.67 MJ/kg)
GASOLINE_LHV_KJ_PER_KG = 18344.0 * units.J_PER_BTU / units.KG_PER_LBM / units.W_PER_KW

#: channels that are rates (integrated over time): averaged over each new step
RATE_CHANNELS = frozenset({
    "speed_mps", "fuel_power_kw", "fuel_rate_g_per_s", "fuel_flow_cc_per_s", "battery_power_kw",
    "battery_current_a", "aux_power_kw", "hvac_power_kw", "heating_power_kw", "ac_power_kw",
    "maf_g_per_s", "motor_power_kw", "ac_power_estimate_kw",
})

#: energy channels, in order of preference for :attr:`Recording.energy_channel`
ENERGY_CHANNELS = ("fuel_power_kw", "battery_power_kw")


@dataclass(frozen=True, eq=False)
class Recording:
    """A measured drive on a 1 s grid, channels in SI-with-unit names.

    Parameters
    ----------
    name : str
        File stem unless given.
    source_format : str
        The format read (:data:`fastsim_panel.recordings.FORMATS`), e.g. ``"generic"``,
        ``"tum_bmw_i3"``, ``"leafspy"``.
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
    source_step_s : float
        Median sample step of the file [s] before resampling (NaN when not known); for a sparse
        log (one channel per row), the median step of the speed channel's own readings.
    coarse : bool
        The file was sampled coarser than the output step (``source_step_s`` > 1.5 ``dt``) and was
        brought to it by interpolation: accelerations and power peaks are smoothed.
    fuel_is_maf_proxy : bool
        ``fuel_power_kw`` is estimated from mass air flow (air-fuel ratio and a fuel cut-off rule,
        :func:`fastsim_panel.recordings.maf.fuel_rate_from_maf_g_per_s`), not measured.
    drive : int or None
        Number (1, 2, ...) of the drive taken from a file holding several (split at key-off).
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
    source_step_s: float = math.nan
    coarse: bool = False
    fuel_is_maf_proxy: bool = False
    drive: int | None = None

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


