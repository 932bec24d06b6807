"""Drive cycles: the speed trace a vehicle is asked to follow.

Only the :class:`Cycle` container is defined here for now; loading, resampling,
repeating and joining are added by the cycles work (issue 2).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True, eq=False)
class Cycle:
    """A drive cycle at (normally) 1 s resolution.

    Parameters
    ----------
    name : str
        Cycle name, e.g. ``"udds"``.
    time_s : ndarray
        Time [s], strictly increasing, starting at 0.
    speed_mps : ndarray
        Target speed [m/s], >= 0.
    grade : ndarray
        Road grade [rise/run] (0.01 = 1 %), same length.
    road_type : ndarray
        FASTSim road type code (0 = none; reserved for roadway charging), same length.
    """

    name: str
    time_s: np.ndarray
    speed_mps: np.ndarray
    grade: np.ndarray = field(default=None)  # type: ignore[assignment]
    road_type: np.ndarray = field(default=None)  # type: ignore[assignment]

    def __post_init__(self):
        t = np.asarray(self.time_s, dtype=float)
        v = np.asarray(self.speed_mps, dtype=float)
        object.__setattr__(self, "time_s", t)
        object.__setattr__(self, "speed_mps", v)
        g = np.zeros_like(t) if self.grade is None else np.broadcast_to(np.asarray(self.grade, float), t.shape).copy()
        r = np.zeros_like(t) if self.road_type is None else np.asarray(self.road_type, float)
        object.__setattr__(self, "grade", g)
        object.__setattr__(self, "road_type", r)

    def __len__(self) -> int:
        return len(self.time_s)

    @property
    def dist_m(self) -> float:
        """Distance of the trace [m] (trapezoidal, as FASTSim's achieved distance)."""
        dt = np.diff(self.time_s)
        return float(np.sum(0.5 * (self.speed_mps[1:] + self.speed_mps[:-1]) * dt))
