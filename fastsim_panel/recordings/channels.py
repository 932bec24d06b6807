"""The channel-name table of the logger formats (``channels.toml``) and unit parsing from names.

A logger writes a channel's unit in its name: ``Vehicle speed (km/h)``, ``Engine Coolant
Temperature [°C]``, ``A/C Pwr(250w)``.  :func:`split_name_unit` splits a header into a name and a
unit; :func:`unit_factor` turns the unit into a factor (and offset) to the channel's unit;
:func:`table` is the parsed ``channels.toml`` (formats, their known names, quantities, units).
"""

from __future__ import annotations

import functools
import re
from dataclasses import dataclass
from importlib import resources

_SCALED_POWER = re.compile(r"^(\d+(?:\.\d+)?)\s*w$")
_TRAILING_UNIT = re.compile(r"^(.*?)\s*[\(\[]([^\(\)\[\]]*)[\)\]]\s*$")


@functools.cache
def table() -> dict:
    """The parsed ``channels.toml`` (read once)."""
    try:
        import tomllib
    except ModuleNotFoundError:  # Python 3.10
        import tomli as tomllib
    text = resources.files("fastsim_panel.recordings").joinpath("channels.toml").read_text(encoding="utf-8")
    return tomllib.loads(text)


def fold(text: str) -> str:
    """Lower case, a mis-decoded degree sign mended (``Â°`` -> ``°``), runs of spaces folded."""
    s = str(text).replace("\ufeff", "").replace("Â°", "°").replace("Â", "").strip().lower()
    return re.sub(r"\s+", " ", s)


def split_name_unit(header: str) -> tuple[str, str | None]:
    """Name and unit of a header: ``"Vehicle speed (km/h)"`` -> ``("vehicle speed", "km/h")``.

    The unit is the last bracketed or parenthesised part (``Speed (OBD)(km/h)`` ->
    ``("speed (obd)", "km/h")``); None when there is none.

    Parameters
    ----------
    header : str
        Column header as written in the file.
    """
    s = fold(header)
    m = _TRAILING_UNIT.match(s)
    if not m:
        return s, None
    return m.group(1).strip(), m.group(2).strip()


def unit_factor(kind: str, unit: str) -> tuple[float, float] | None:
    """``(factor, offset)`` from ``unit`` to the unit of ``kind`` (``value * factor + offset``), or None.

    Parameters
    ----------
    kind : str
        Kind of quantity, a section of ``[units]`` in ``channels.toml`` (``"speed"``, ``"power"``,
        ``"temperature"``, ...).
    unit : str
        Unit as written (any case); for ``kind="power"`` also LeafSpy's scaled units ``"<N>w"``
        (N W per count: ``"250w"`` -> 0.25 kW per count).
    """
    u = fold(unit).replace(" ", "")
    units = table()["units"].get(kind, {})
    if u in units:
        f = units[u]
        return (float(f[0]), float(f[1])) if isinstance(f, list) else (float(f), 0.0)
    if kind == "power":
        m = _SCALED_POWER.match(u)
        if m:
            return float(m.group(1)) / 1000.0, 0.0
    return None


def known_unit(unit: str) -> bool:
    """Whether ``unit`` is a unit of some kind in the table (else a header's ``(...)`` is part of its name)."""
    return any(unit_factor(kind, unit) is not None for kind in table()["units"])


@dataclass(frozen=True)
class NameEntry:
    """What a known column name of a format means."""

    quantity: str
    channel: str
    kind: str
    unit: str | None = None  # unit when the header has none
    sign: float = 1.0
    factor: float = 1.0
    reverse_negative: bool = False  # a speed written negative when reversing


@dataclass(frozen=True)
class FormatSpec:
    """One logger format of ``channels.toml``."""

    name: str
    title: str
    time: tuple[str, ...]
    time_kind: str
    detect: tuple[str, ...]
    detect_any: tuple[str, ...]
    detect_fuel: tuple[str, ...]
    unit_style: str | None
    split_drives: bool
    names: dict[str, NameEntry]

    def display_names(self, quantities: tuple[str, ...]) -> list[str]:
        """Known names of these quantities, for messages."""
        return [n for n, e in self.names.items() if e.quantity in quantities]


def _entry(value, quantities: dict) -> NameEntry:
    spec = {"q": value} if isinstance(value, str) else dict(value)
    q = quantities[spec["q"]]
    return NameEntry(spec["q"], q["channel"], q["kind"], spec.get("unit"), float(spec.get("sign", 1)),
                     float(spec.get("factor", 1.0)), bool(spec.get("reverse_negative", False)))


@functools.cache
def formats() -> dict[str, FormatSpec]:
    """The logger formats of the table, in detection order."""
    t = table()
    out = {}
    for name, f in t["formats"].items():
        out[name] = FormatSpec(
            name=name, title=f["title"], time=tuple(f["time"]), time_kind=f["time_kind"],
            detect=tuple(f.get("detect", ())), detect_any=tuple(f.get("detect_any", ())),
            detect_fuel=tuple(f.get("detect_fuel", ())), unit_style=f.get("unit_style"),
            split_drives=bool(f.get("split_drives", False)),
            names={k: _entry(v, t["quantities"]) for k, v in f["names"].items()})
    return out


def headerless_layouts(fmt: str) -> list[list[str]]:
    """Known headers of a format's files written without a header line (continuation files)."""
    return [list(h) for h in table()["formats"][fmt].get("headerless_layouts", [])]
