"""Several drives in one logger file: split at key-off, list them, pick one.

A phone logger records only while the car answers on the OBD-II port, so a key-off shows as
time without readings.  A file of a logger format (``split_drives`` in ``channels.toml``) is cut
wherever no row comes for more than ``keyoff_gap_s`` (default 60 s; the loggers here write a row
every 0.1-7 s), and where the logger itself started a new log (Torque's repeated header).  A part
in which the car does not move (top speed below 0.5 m/s: parked, charging), or of a single time
stamp, is not a drive; the others are numbered 1, 2, ... in time order.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from fastsim_panel.errors import InputError, Problem
from fastsim_panel.recordings._pipeline import Parsed

#: a part whose top speed stays below this is not a drive [m/s]
MOVING_MPS = 0.5


@dataclass(frozen=True)
class DriveInfo:
    """One drive of a file.

    Parameters
    ----------
    number : int
        1, 2, ... in time order.
    start_s, duration_s : float
        Start after the file's first row [s] and duration [s].
    dist_km : float
        Distance [km] (speed readings integrated).
    rows : tuple of int
        First and last file row.
    """

    number: int
    start_s: float
    duration_s: float
    dist_km: float
    rows: tuple[int, int]

    def describe(self) -> str:
        return (f"drive {self.number}: from {self.start_s / 60:.1f} min, {self.duration_s / 60:.1f} min long, "
                f"{self.dist_km:.1f} km")


def _parts(p: Parsed, keyoff_gap_s: float) -> list[np.ndarray]:
    """Row index ranges between key-offs."""
    order = np.flatnonzero(~np.isnan(p.t))
    if order.size == 0:
        return [np.arange(len(p.t))]
    cuts = set(int(order[k + 1]) for k in np.flatnonzero(np.diff(p.t[order]) > keyoff_gap_s))
    cuts |= {b for b in p.breaks if 0 < b < len(p.t)}
    edges = [0, *sorted(cuts), len(p.t)]
    return [np.arange(a, b) for a, b in zip(edges[:-1], edges[1:], strict=True) if b > a]


def _distance_km(t: np.ndarray, v: np.ndarray) -> float:
    have = ~np.isnan(t) & ~np.isnan(v)
    if have.sum() < 2:
        return 0.0
    return float(np.trapezoid(v[have], t[have]) / 1000.0)


def whole(p: Parsed) -> DriveInfo:
    """The whole file as one drive (formats that are not split)."""
    t = p.t[~np.isnan(p.t)]
    return DriveInfo(1, 0.0, float(t[-1] - t[0]) if t.size else 0.0, _distance_km(p.t, p.raw["speed_mps"]),
                     (0, len(p.t) - 1))


def drives(p: Parsed, keyoff_gap_s: float) -> list[tuple[DriveInfo, np.ndarray]]:
    """The drives of parsed rows, with their row indices."""
    t0 = float(np.nanmin(p.t)) if np.isfinite(p.t).any() else 0.0
    out = []
    for idx in _parts(p, keyoff_gap_s):
        v, t = p.raw["speed_mps"][idx], p.t[idx]
        if not np.isfinite(v).any() or np.nanmax(v) < MOVING_MPS or not np.nanmax(t) > np.nanmin(t):
            continue
        info = DriveInfo(len(out) + 1, float(np.nanmin(t) - t0), float(np.nanmax(t) - np.nanmin(t)),
                         _distance_km(t, v), (int(p.rows[idx[0]]), int(p.rows[idx[-1]])))
        out.append((info, idx))
    return out


def select(p: Parsed, drive: int | None, keyoff_gap_s: float) -> Parsed:
    """The rows of one drive (``drive`` 1, 2, ...; None: the only one), with a note saying which.

    Raises
    ------
    InputError
        Several drives and none chosen, or a drive number the file does not have (the message
        lists the drives).
    """
    found = drives(p, keyoff_gap_s)
    n_parts = len(_parts(p, keyoff_gap_s))
    listing = "; ".join(d.describe() for d, _ in found)
    rule = f"split at key-off: no readings for more than {keyoff_gap_s:g} s"
    if not found:
        return p
    if drive is None and len(found) > 1:
        raise InputError(Problem(f"the file holds {len(found)} drives ({rule}): {listing}; choose one with "
                                 "drive=N (command line: --drive N)", file=p.path))
    k = 1 if drive is None else drive
    if not 1 <= k <= len(found):
        raise InputError(Problem(f"no drive {k}: the file holds {len(found)} ({rule}): {listing}", file=p.path))
    info, idx = found[k - 1]
    if n_parts == 1:
        return p
    q = dataclasses.replace(p, notes=list(p.notes), drive=k, breaks=())
    q.take(idx)
    left = n_parts - len(found)
    q.notes.append(f"drive {k} of {len(found)} (data rows {info.rows[0] + 1}-{info.rows[1] + 1}; {rule}"
                   + (f"; {left} other part(s) left out: no motion or a single reading)" if left else ")"))
    return q
