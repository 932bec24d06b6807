"""Drive cycles: the speed trace a vehicle is asked to follow.

A :class:`Cycle` is a named 1 s (normally) trace of target speed [m/s], road
grade [rise/run] and FASTSim road-type code.  This module reads cycles (bundled
names such as ``"udds"`` or any CSV file whose columns are recognised by name),
resamples them, repeats and joins them with soak periods, and derives grade from
an elevation profile.

Conventions (those of FASTSim 2.1.5, ``fastsim/cycle.py``):

* ``dt_s[i] = time_s[i] - time_s[i-1]`` with ``dt_s[0] = 0``;
* the trace distance of step *i* is ``speed_mps[i] * dt_s[i]`` (rectangular,
  using the speed at the *end* of the step), so the trace distance of a cycle
  is ``sum(speed_mps * dt_s)``.  For UDDS this gives 7.4505 mi, the published
  EPA value of 7.45 mi.  (The distance a simulated vehicle *achieves* is
  computed by the engine, trapezoidally; it is not a property of the cycle.)
* grade is the tangent of the road angle; elevation changes by
  ``step_dist_m * grade`` per step.

Bundled cycles live in ``cycles/`` at the repository root (see its SOURCE.txt).
"""

from __future__ import annotations

import csv
import io
import math
import re
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Iterable, Sequence

import numpy as np

from fastsim_panel import units
from fastsim_panel._data import bundled_cycles_dir
from fastsim_panel.errors import InputError, Problem

#: folder of the bundled cycle CSV files (package data ``fastsim_panel/data/cycles``; the
#: repository's top-level ``cycles/`` holds the same files)
CYCLES_DIR = bundled_cycles_dir()

#: default distance window over which an elevation profile is differentiated [m]
DEFAULT_GRADE_WINDOW_M = 50.0

#: soaks shorter than this are ignored (they would make time stamps coincide) [s]
_MIN_SOAK_S = 1e-6

#: most problems reported per column before the rest are summarised
_MAX_PROBLEMS_PER_COLUMN = 10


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
        t = np.array(self.time_s, dtype=float, ndmin=1)
        v = np.array(self.speed_mps, dtype=float, ndmin=1)
        if t.shape != v.shape or t.ndim != 1:
            raise ValueError(
                f"Cycle '{self.name}': time_s and speed_mps must be 1-D and of equal length, "
                f"got {t.shape} and {v.shape}"
            )
        object.__setattr__(self, "time_s", t)
        object.__setattr__(self, "speed_mps", v)
        g = np.zeros_like(t) if self.grade is None else np.broadcast_to(np.asarray(self.grade, float), t.shape).copy()
        r = np.zeros_like(t) if self.road_type is None else np.broadcast_to(np.asarray(self.road_type, float), t.shape).copy()
        object.__setattr__(self, "grade", g)
        object.__setattr__(self, "road_type", r)

    def __len__(self) -> int:
        return len(self.time_s)

    def __repr__(self) -> str:
        return (
            f"Cycle(name={self.name!r}, n={len(self)}, duration_s={self.duration_s:g}, "
            f"dist_mi={self.dist_mi:.3f})"
        )

    @property
    def dt_s(self) -> np.ndarray:
        """Step durations [s]: ``time_s[i] - time_s[i-1]``, 0 for the first sample."""
        return np.diff(self.time_s, prepend=self.time_s[0])

    @property
    def step_dist_m(self) -> np.ndarray:
        """Trace distance of each step [m]: ``speed_mps[i] * dt_s[i]`` (FASTSim ``Cycle.dist_m``)."""
        return self.speed_mps * self.dt_s

    @property
    def dist_m(self) -> float:
        """Trace distance [m]: ``sum(speed_mps * dt_s)``.

        Rectangular, with the speed at the end of each step, exactly as FASTSim
        2.1.5 (``cycle.Cycle.dist_m``).  UDDS: 11,990.5 m = 7.4505 mi.
        """
        return float(np.sum(self.step_dist_m))

    @property
    def dist_mi(self) -> float:
        """Trace distance [mi]."""
        return self.dist_m / units.M_PER_MI

    @property
    def duration_s(self) -> float:
        """Duration [s] (last time minus first)."""
        return float(self.time_s[-1] - self.time_s[0]) if len(self) else 0.0

    @property
    def elevation_m(self) -> np.ndarray:
        """Elevation relative to the start [m], ``cumsum(step_dist_m * grade)`` (FASTSim ``delta_elev_m``)."""
        return np.cumsum(self.step_dist_m * self.grade)

    def summary(self) -> dict[str, float]:
        """Duration [s], distance [m, mi], top and mean speed [m/s], share of time stopped [-],
        net climb [m]."""
        moving = self.speed_mps > 0
        return {
            "duration_s": self.duration_s,
            "dist_m": self.dist_m,
            "dist_mi": self.dist_mi,
            "max_speed_mps": float(self.speed_mps.max()) if len(self) else 0.0,
            "mean_speed_mps": self.dist_m / self.duration_s if self.duration_s > 0 else 0.0,
            "stop_fraction": float(np.sum(self.dt_s[~moving]) / self.duration_s) if self.duration_s > 0 else 1.0,
            "net_climb_m": float(self.elevation_m[-1]) if len(self) else 0.0,
        }

    def replace(self, **changes) -> "Cycle":
        """Return a copy with some fields changed (``name``, ``grade``, ...).

        Parameters
        ----------
        **changes
            Field names of :class:`Cycle` and their new values (units as the fields).
        """
        return replace(self, **changes)


# --------------------------------------------------------------------------------------
# bundled cycles
# --------------------------------------------------------------------------------------


def list_cycles() -> list[str]:
    """Names of the bundled cycles (lower case, without ``.csv``), sorted."""
    return sorted(p.stem.lower() for p in CYCLES_DIR.glob("*.csv"))


def _bundled_path(name: str) -> Path | None:
    key = name.strip().lower()
    if key.endswith(".csv"):
        key = key[:-4]
    for p in CYCLES_DIR.glob("*.csv"):
        if p.stem.lower() == key:
            return p
    return None


# --------------------------------------------------------------------------------------
# column recognition
# --------------------------------------------------------------------------------------


def normalize_column_name(name: str) -> str:
    """Canonical form of a column header: lower case, units folded in, ``_``-separated.

    ``"Velocity [km/h]"`` -> ``"velocity_kmh"``, ``"Time [s]"`` -> ``"time_s"``,
    ``"cycMps"`` -> ``"cycmps"``, ``"speed (mph)"`` -> ``"speed_mph"``.

    Parameters
    ----------
    name : str
        Column header as written in the file.
    """
    s = str(name).replace("\ufeff", "").strip().lower()
    s = s.replace("km/h", "kmh").replace("m/s^2", "mps2").replace("m/s", "mps").replace("%", "pct")
    s = re.sub(r"[^0-9a-z]+", "_", s).strip("_")
    return s


#: canonical header -> meaning, for cycle files
_TIME_NAMES = {"cycsecs", "time_s", "time", "secs", "seconds", "t", "t_s", "time_sec", "elapsed_s"}
_SPEED_NAMES = {
    "mps": {"cycmps", "mps", "speed_mps", "velocity_mps", "v_mps", "speed_m_s"},
    "mph": {"cycmph", "mph", "speed_mph", "velocity_mph", "v_mph", "dyno_spd_mph"},
    "kmh": {"speed_kmh", "speed_kph", "kmh", "kph", "velocity_kmh", "v_kmh", "speed_km_h"},
}
_SPEED_FACTOR = {"mps": 1.0, "mph": units.MPS_PER_MPH, "kmh": units.MPS_PER_KMH}
_GRADE_NAMES = {"cycgrade", "grade", "grade_1", "road_grade", "slope"}
_GRADE_PCT_NAMES = {"grade_pct", "grade_percent", "road_grade_pct", "slope_pct"}
_ELEV_NAMES = {"elevation_m", "elevation", "elev_m", "altitude_m", "altitude", "alt_m", "height_m"}
_ROAD_NAMES = {"cycroadtype", "road_type", "roadtype"}
_AMBIGUOUS_SPEED = {"speed", "velocity", "v", "vehicle_speed"}

#: accepted unit words for ``speed_unit=``
SPEED_UNITS = ("mps", "mph", "kmh")


# --------------------------------------------------------------------------------------
# CSV reading with located errors
# --------------------------------------------------------------------------------------


def read_table(path: str | Path, *, encoding: str | None = None) -> tuple[list[str], list[list[str]]]:
    """Read a delimited text file into a header and rows of strings.

    The delimiter (``,``, ``;`` or tab) is detected from the header line; a UTF-8
    byte-order mark is dropped; if the file is not UTF-8, latin-1 is used.

    Parameters
    ----------
    path : str or Path
        The file.
    encoding : str, optional
        Force an encoding.

    Returns
    -------
    header : list of str
    rows : list of list of str
        Data rows; row ``k`` (0-based) is line ``k + 2`` of the file.

    Raises
    ------
    InputError
        File empty or unreadable as text.
    """
    path = Path(path)
    raw = path.read_bytes()
    if encoding is None:
        try:
            text = raw.decode("utf-8-sig")
        except UnicodeDecodeError:
            text = raw.decode("latin-1")
    else:
        text = raw.decode(encoding)
    text = text.lstrip("\ufeff")
    lines = text.splitlines()
    if not lines or not lines[0].strip():
        raise InputError(Problem("file is empty or has no header line", file=str(path), row=1))
    head = lines[0]
    delim = max([",", ";", "\t"], key=head.count)
    if head.count(delim) == 0:
        delim = ","
    reader = csv.reader(io.StringIO(text), delimiter=delim)
    rows = list(reader)
    header = [h.strip() for h in rows[0]]
    data = rows[1:]
    # drop fully blank trailing lines
    while data and not any(c.strip() for c in data[-1]):
        data.pop()
    return header, data


def parse_numeric_columns(
    path: str | Path, header: list[str], rows: list[list[str]], columns: dict[str, int],
    *, allow_nan: Sequence[str] = (),
) -> dict[str, np.ndarray]:
    """Convert the chosen columns to float arrays, collecting every bad cell.

    Parameters
    ----------
    path : str or Path
        For messages.
    header, rows :
        As returned by :func:`read_table`.
    columns : dict
        Key -> column index.
    allow_nan : sequence of str
        Keys for which empty / NaN cells are allowed (returned as NaN).

    Raises
    ------
    InputError
        Non-numeric or missing cells, one :class:`Problem` per cell (summarised
        after a few per column), naming the file, column and row.
    """
    problems: list[Problem] = []
    out: dict[str, np.ndarray] = {}
    for key, j in columns.items():
        # fast path: every cell a finite number (float() in C over the column); the cell-by-cell
        # loop below runs only for a column with a bad cell, to name each one
        try:
            vals = np.array(list(map(float, [row[j] for row in rows])), dtype=float)
        except (ValueError, IndexError):
            pass
        else:
            if np.isfinite(vals).all():
                out[key] = vals
                continue
        vals = np.empty(len(rows))
        bad = 0
        for k, row in enumerate(rows):
            cell = row[j].strip() if j < len(row) else ""
            try:
                x = float(cell) if cell else math.nan
            except ValueError:
                x = math.nan
                msg = f"not a number: {cell!r}"
            else:
                msg = "empty cell" if not cell else "NaN or infinite value"
            if not math.isfinite(x) and not (key in allow_nan and (not cell or math.isnan(x))):
                bad += 1
                if bad <= _MAX_PROBLEMS_PER_COLUMN:
                    problems.append(Problem(msg, file=str(path), column=header[j], row=k + 2))
            vals[k] = x
        if bad > _MAX_PROBLEMS_PER_COLUMN:
            problems.append(Problem(f"{bad - _MAX_PROBLEMS_PER_COLUMN} more bad cells in this column",
                                    file=str(path), column=header[j]))
        out[key] = vals
    if problems:
        raise InputError(problems)
    return out


def check_time_axis(path: str | Path, time_s: np.ndarray, column: str) -> list[Problem]:
    """Problems with a time column: it must be strictly increasing (rows named).

    Parameters
    ----------
    path : str or pathlib.Path
        File the column was read from (named in the problems).
    time_s : numpy.ndarray
        The time column [s].
    column : str
        Header of the time column (named in the problems).
    """
    problems = []
    dt = np.diff(time_s)
    for k in np.flatnonzero(~(dt > 0))[:_MAX_PROBLEMS_PER_COLUMN]:
        problems.append(Problem(
            f"time must increase strictly, got {time_s[k + 1]:g} after {time_s[k]:g}",
            file=str(path), column=column, row=int(k) + 3))
    return problems


# --------------------------------------------------------------------------------------
# loading
# --------------------------------------------------------------------------------------


def _find(canon: list[str], names: set[str]) -> int | None:
    for j, c in enumerate(canon):
        if c in names:
            return j
    return None


def load_cycle(
    name_or_path: str | Path | Cycle,
    *,
    dt_s: float | None = 1.0,
    speed_unit: str | None = None,
    use_elevation: bool = True,
    grade_window_m: float = DEFAULT_GRADE_WINDOW_M,
    name: str | None = None,
) -> Cycle:
    """Load a bundled cycle by name or a cycle CSV file.

    Parameters
    ----------
    name_or_path : str, Path or Cycle
        A bundled name (case-insensitive: ``"udds"``, ``"HWFET"``, ``"wltc_3b"``;
        see :func:`list_cycles`) or the path of a CSV file.  A :class:`Cycle` is
        returned unchanged.
    dt_s : float or None, default 1.0
        Resample to this step [s] if the file is not already on it; ``None`` keeps
        the file's own time points.
    speed_unit : {"mps", "mph", "kmh"}, optional
        Unit of a speed column whose header does not say (e.g. ``speed``).
    use_elevation : bool, default True
        Derive grade from an elevation column when there is no grade column.
    grade_window_m : float, default 50
        Distance window for differentiating elevation [m].
    name : str, optional
        Cycle name; default the bundled name or the file stem.

    Returns
    -------
    Cycle

    Notes
    -----
    Recognised columns (header case, spaces and bracketed units are ignored):
    time ``cycSecs``, ``time_s``, ``Time [s]``; speed ``cycMps``/``speed_mps`` [m/s],
    ``speed_mph``/``mph`` [mph], ``speed_kmh``/``Velocity [km/h]`` [km/h]; grade
    ``cycGrade``/``grade`` [-] or ``grade_pct`` [%]; elevation ``elevation_m``;
    road type ``cycRoadType``.  A time axis that does not start at 0 is shifted.

    Raises
    ------
    InputError
        Unknown name, missing columns, non-numeric or NaN cells, time not
        increasing, negative speed -- naming file, column and row.
    """
    if isinstance(name_or_path, Cycle):
        return name_or_path
    text = str(name_or_path)
    path = _bundled_path(text) if not Path(text).suffix or not Path(text).exists() else None
    if path is None:
        path = Path(text)
        if not path.exists():
            raise InputError(Problem(
                f"no bundled cycle or file named {text!r}; bundled cycles: {', '.join(list_cycles())}",
                file=text))
        if path.is_dir():
            raise InputError(Problem("is a folder, expected a CSV file", file=text))
        cyc_name = name or path.stem
    else:
        cyc_name = name or path.stem.lower()
        key = (str(path), dt_s, speed_unit, use_elevation, grade_window_m, cyc_name)
        try:
            stat = path.stat()
            stamp = (stat.st_mtime_ns, stat.st_size)
            hash(key)
        except (OSError, TypeError):
            return _load_cycle_file(path, cyc_name, dt_s, speed_unit, use_elevation, grade_window_m)
        got = _BUNDLED_CACHE.get(key)
        if got is None or got[0] != stamp:
            got = _BUNDLED_CACHE[key] = (stamp, _load_cycle_file(path, cyc_name, dt_s, speed_unit,
                                                                  use_elevation, grade_window_m))
        cyc = got[1]
        # a new Cycle (its own copies of the arrays), so changing one never changes the cache
        return Cycle(cyc.name, cyc.time_s, cyc.speed_mps, cyc.grade, cyc.road_type)
    return _load_cycle_file(path, cyc_name, dt_s, speed_unit, use_elevation, grade_window_m)


#: bundled cycles already read: (path, options, name) -> ((mtime_ns, size), Cycle)
_BUNDLED_CACHE: dict[tuple, tuple[tuple[int, int], Cycle]] = {}


def _load_cycle_file(path: Path, cyc_name: str, dt_s, speed_unit, use_elevation, grade_window_m) -> Cycle:
    """Read, check and resample one cycle CSV file (see :func:`load_cycle`)."""
    header, rows = read_table(path)
    canon = [normalize_column_name(h) for h in header]
    problems: list[Problem] = []
    cols: dict[str, int] = {}
    j = _find(canon, _TIME_NAMES)
    if j is None:
        problems.append(Problem(
            f"no time column; expected one of cycSecs, time_s (found: {', '.join(header)})", file=str(path)))
    else:
        cols["time"] = j
    unit = None
    for u in SPEED_UNITS:
        j = _find(canon, _SPEED_NAMES[u])
        if j is not None:
            cols["speed"], unit = j, u
            break
    if unit is None:
        j = _find(canon, _AMBIGUOUS_SPEED)
        if j is not None and speed_unit is not None:
            if speed_unit not in SPEED_UNITS:
                raise InputError(Problem(f"speed_unit must be one of {SPEED_UNITS}, got {speed_unit!r}"))
            cols["speed"], unit = j, speed_unit
        elif j is None and any(c.startswith(("speed_", "velocity_")) for c in canon):
            k = next(i for i, c in enumerate(canon) if c.startswith(("speed_", "velocity_")))
            problems.append(Problem("speed column with an unknown unit; use speed_mps, speed_mph or speed_kmh",
                                    file=str(path), column=header[k]))
        elif j is not None:
            problems.append(Problem(
                "speed column has no unit in its name; rename it speed_mps, speed_mph or speed_kmh "
                "(or pass speed_unit=)", file=str(path), column=header[j]))
        else:
            problems.append(Problem(
                "no speed column; expected cycMps, speed_mps, speed_mph or speed_kmh "
                f"(found: {', '.join(header)})", file=str(path)))
    grade_scale = 1.0
    j = _find(canon, _GRADE_NAMES)
    if j is None:
        j = _find(canon, _GRADE_PCT_NAMES)
        grade_scale = 0.01
    if j is not None:
        cols["grade"] = j
    elif use_elevation:
        j = _find(canon, _ELEV_NAMES)
        if j is not None:
            cols["elevation"] = j
    j = _find(canon, _ROAD_NAMES)
    if j is not None:
        cols["road_type"] = j
    if problems:
        raise InputError(problems)
    if not rows:
        raise InputError(Problem("file has a header but no data rows", file=str(path)))

    data = parse_numeric_columns(path, header, rows, cols)
    t = data["time"]
    v = data["speed"] * _SPEED_FACTOR[unit]
    problems = check_time_axis(path, t, header[cols["time"]])
    for k in np.flatnonzero(v < 0)[:_MAX_PROBLEMS_PER_COLUMN]:
        problems.append(Problem(f"speed must be >= 0, got {data['speed'][k]:g}",
                                file=str(path), column=header[cols["speed"]], row=int(k) + 2))
    if problems:
        raise InputError(problems)
    t = t - t[0]
    if "grade" in data:
        grade = data["grade"] * grade_scale
    else:
        grade = None
    road = data.get("road_type")
    cyc = Cycle(cyc_name, t, v, grade, road)
    if dt_s is not None and not _is_uniform(t, dt_s):
        cyc = resample(cyc, dt_s)
        if "elevation" in data:
            elev = np.interp(cyc.time_s, t, data["elevation"])
            cyc = cyc.replace(grade=grade_from_elevation(cyc.step_dist_m, elev, grade_window_m))
    elif "elevation" in data:
        cyc = cyc.replace(grade=grade_from_elevation(cyc.step_dist_m, data["elevation"], grade_window_m))
    return cyc


def _is_uniform(time_s: np.ndarray, dt_s: float) -> bool:
    if len(time_s) < 2:
        return True
    return bool(np.allclose(np.diff(time_s), dt_s, rtol=0, atol=1e-9 * max(1.0, dt_s)))


# --------------------------------------------------------------------------------------
# resampling
# --------------------------------------------------------------------------------------


def interval_mean(time_s: np.ndarray, values: np.ndarray, new_time_s: np.ndarray) -> np.ndarray:
    """Mean of a piecewise-linear signal over each new step ``(t[i-1], t[i]]``.

    Used to resample rates (speed, power) so that their integral (distance,
    energy) is kept: ``sum(result[1:] * diff(new_time_s))`` equals the
    trapezoidal integral of ``values`` over ``[new_time_s[0], new_time_s[-1]]``.
    The first point takes the interpolated value at ``new_time_s[0]``.

    Parameters
    ----------
    time_s : ndarray
        Original times [s], strictly increasing.
    values : ndarray
        Signal at ``time_s`` (any unit).
    new_time_s : ndarray
        New times [s], strictly increasing, inside ``[time_s[0], time_s[-1]]``.

    Returns
    -------
    ndarray
        Same unit as ``values``, length ``len(new_time_s)``.
    """
    time_s = np.asarray(time_s, float)
    values = np.asarray(values, float)
    new_time_s = np.asarray(new_time_s, float)
    dt = np.diff(time_s)
    cum = np.concatenate([[0.0], np.cumsum(0.5 * (values[1:] + values[:-1]) * dt)])
    # exact integral of the piecewise-linear signal up to each new time
    k = np.clip(np.searchsorted(time_s, new_time_s, side="right") - 1, 0, len(time_s) - 2)
    tau = np.clip(new_time_s - time_s[k], 0.0, dt[k])
    slope = (values[k + 1] - values[k]) / dt[k]
    cum_new = cum[k] + values[k] * tau + 0.5 * slope * tau**2
    out = np.empty_like(new_time_s)
    out[0] = np.interp(new_time_s[0], time_s, values)
    out[1:] = np.diff(cum_new) / np.diff(new_time_s)
    return out


def resample(cycle: Cycle, dt_s: float = 1.0) -> Cycle:
    """Resample a cycle onto a uniform time step.

    Speed and grade are averaged over each new step (:func:`interval_mean`) so
    that the distance and climb of the trace are kept when down-sampling a fast
    recording; road type is held from the previous sample.

    Parameters
    ----------
    cycle : Cycle
    dt_s : float, default 1.0
        New time step [s], > 0.

    Returns
    -------
    Cycle
        Times ``0, dt_s, 2 dt_s, ...`` up to the last whole step within the cycle.
    """
    if not dt_s > 0:
        raise InputError(Problem(f"resampling step must be > 0 s, got {dt_s!r}"))
    t = cycle.time_s - cycle.time_s[0]
    n = int(np.floor(t[-1] / dt_s + 1e-9))
    new_t = np.arange(n + 1) * dt_s
    v = np.maximum(interval_mean(t, cycle.speed_mps, new_t), 0.0)
    g = interval_mean(t, cycle.grade, new_t)
    idx = np.clip(np.searchsorted(t, new_t, side="right") - 1, 0, len(t) - 1)
    r = cycle.road_type[idx]
    return Cycle(cycle.name, new_t, v, g, r)


def grade_from_elevation(
    step_dist_m: np.ndarray, elevation_m: np.ndarray, window_m: float = DEFAULT_GRADE_WINDOW_M
) -> np.ndarray:
    """Road grade [rise/run] from an elevation profile, differentiated over distance.

    The elevation is taken as a function of travelled distance and its slope over
    step *i* is the change of elevation across a window of ``window_m`` centred on
    the middle of the step, divided by the window: this smooths GPS / barometric
    quantisation (e.g. whole-metre elevations) without shifting the profile.
    Standing still (no distance) keeps the grade of the surrounding road.

    Parameters
    ----------
    step_dist_m : ndarray
        Distance of each step [m] (``Cycle.step_dist_m``; first = 0).
    elevation_m : ndarray
        Elevation at each sample [m].
    window_m : float, default 50
        Window [m], > 0.

    Returns
    -------
    ndarray
        Grade [-] such that ``sum(step_dist_m * grade)`` approximately equals the
        net elevation change.
    """
    step_dist_m = np.asarray(step_dist_m, float)
    elevation_m = np.asarray(elevation_m, float)
    d = np.cumsum(step_dist_m)
    if len(d) < 2 or d[-1] <= 0:
        return np.zeros_like(d)
    # elevation as a function of distance: one value per distinct distance
    d_u, first = np.unique(d, return_index=True)
    counts = np.diff(np.append(first, len(d)))
    h_u = np.add.reduceat(elevation_m, first) / counts
    if len(d_u) < 2:
        return np.zeros_like(d)
    half = 0.5 * window_m
    mid = np.concatenate([[d[0]], 0.5 * (d[1:] + d[:-1])])
    lo = np.clip(mid - half, d_u[0], d_u[-1])
    hi = np.clip(mid + half, d_u[0], d_u[-1])
    span = hi - lo
    with np.errstate(invalid="ignore", divide="ignore"):
        g = (np.interp(hi, d_u, h_u) - np.interp(lo, d_u, h_u)) / span
    g[~(span > 0)] = 0.0
    return g


# --------------------------------------------------------------------------------------
# joining
# --------------------------------------------------------------------------------------


def concat(cycles: Iterable[Cycle], soak_s: float = 0.0, name: str | None = None) -> Cycle:
    """Join cycles one after another, optionally with a soak (standing still) between.

    As FASTSim's ``cycle.concat``, the first sample (t = 0) of every following
    cycle is dropped, since it coincides with the last sample of the one before.
    A soak adds ``soak_s`` of zero speed (at the first cycle's step) between
    cycles; the next cycle then starts at the end of the soak.

    Parameters
    ----------
    cycles : iterable of Cycle
    soak_s : float, default 0
        Standing time between consecutive cycles [s], >= 0 (below 1 microsecond: none).
    name : str, optional
        Default: the names joined with ``+``.

    Returns
    -------
    Cycle
    """
    cycles = list(cycles)
    if not cycles:
        raise InputError(Problem("concat needs at least one cycle"))
    if soak_s < 0:
        raise InputError(Problem(f"soak must be >= 0 s, got {soak_s!r}"))
    first = cycles[0]
    dt = float(np.median(np.diff(first.time_s))) if len(first) > 1 else 1.0
    ts, vs, gs, rs = [first.time_s], [first.speed_mps], [first.grade], [first.road_type]
    t_end = first.time_s[-1]
    for c in cycles[1:]:
        if soak_s > _MIN_SOAK_S:
            n = max(1, int(np.ceil(soak_s / dt - 1e-9)))
            soak_t = t_end + np.arange(1, n + 1) * (soak_s / n)
            ts.append(soak_t)
            vs.append(np.zeros(n))
            gs.append(np.full(n, gs[-1][-1]))
            rs.append(np.zeros(n))
            t_end = soak_t[-1]
        ts.append(c.time_s[1:] - c.time_s[0] + t_end)
        vs.append(c.speed_mps[1:])
        gs.append(c.grade[1:])
        rs.append(c.road_type[1:])
        t_end = ts[-1][-1] if len(ts[-1]) else t_end
    return Cycle(
        name or "+".join(c.name for c in cycles),
        np.concatenate(ts), np.concatenate(vs), np.concatenate(gs), np.concatenate(rs),
    )


def repeat(cycle: Cycle, n: int, soak_s: float = 0.0) -> Cycle:
    """The cycle driven ``n`` times in a row (see :func:`concat`), named ``"<name>x<n>"``.

    Parameters
    ----------
    cycle : Cycle
        The cycle to repeat.
    n : int
        Number of repetitions (at least 1).
    soak_s : float, default 0
        Standstill time between repetitions [s].
    """
    if int(n) != n or n < 1:
        raise InputError(Problem(f"repeat count must be a whole number >= 1, got {n!r}"))
    n = int(n)
    return concat([cycle] * n, soak_s=soak_s, name=cycle.name if n == 1 else f"{cycle.name}x{n}")


def clip_mask(time_s: np.ndarray, t_start_s: float = 0.0, t_end_s: float | None = None,
              file: str | None = None) -> np.ndarray:
    """Boolean mask of the samples with ``t_start_s <= time_s <= t_end_s`` (cycles and recordings).

    Parameters
    ----------
    time_s : numpy.ndarray
        Sample times [s].
    t_start_s : float, default 0
        Start of the kept part [s].
    t_end_s : float, optional
        End of the kept part [s]; ``None`` keeps the rest.
    file : str, optional
        File named in the error.

    Returns
    -------
    numpy.ndarray
        The mask (at least two samples true).

    Raises
    ------
    InputError
        Fewer than two samples in the window.
    """
    t_end_s = time_s[-1] if t_end_s is None else t_end_s
    m = (time_s >= t_start_s) & (time_s <= t_end_s)
    if m.sum() < 2:
        raise InputError(Problem(f"clip {t_start_s:g}..{t_end_s:g} s leaves fewer than 2 samples", file=file))
    return m


def clip(cycle: Cycle, t_start_s: float = 0.0, t_end_s: float | None = None) -> Cycle:
    """The part of a cycle with ``t_start_s <= time_s <= t_end_s``, time restarted at 0.

    Parameters
    ----------
    cycle : Cycle
        The cycle to cut.
    t_start_s : float, default 0
        Start of the kept part [s].
    t_end_s : float, optional
        End of the kept part [s]; ``None`` keeps the rest of the cycle.
    """
    m = clip_mask(cycle.time_s, t_start_s, t_end_s)
    return Cycle(cycle.name, cycle.time_s[m] - cycle.time_s[m][0], cycle.speed_mps[m],
                 cycle.grade[m], cycle.road_type[m])


def save_cycle(cycle: Cycle, path: str | Path, *, overwrite: bool = False) -> Path:
    """Write a cycle as a FASTSim cycle CSV (``cycSecs,cycMps,cycGrade,cycRoadType``).

    Written atomically (:func:`fastsim_panel._io.atomic_write_text`); an existing file is
    kept unless ``overwrite``.  :func:`load_cycle` reads the file back unchanged.

    Parameters
    ----------
    cycle : Cycle
        The cycle to write.
    path : str or pathlib.Path
        Output CSV file.
    overwrite : bool, default False
        Replace an existing file.

    Raises
    ------
    InputError
        The file exists (and ``overwrite`` is False) or its folder does not.
    """
    from fastsim_panel._io import atomic_write_text

    buf = io.StringIO(newline="")
    w = csv.writer(buf)
    w.writerow(["cycSecs", "cycMps", "cycGrade", "cycRoadType"])
    for row in zip(cycle.time_s, cycle.speed_mps, cycle.grade, cycle.road_type, strict=True):
        w.writerow([repr(float(x)) for x in row[:3]] + [repr(float(row[3]))])
    return atomic_write_text(path, buf.getvalue(), overwrite=overwrite)


def accel_cycle(dt_s: float = 0.1, duration_s: float = 300.0, target_speed_mps: float | None = None) -> Cycle:
    """FASTSim's acceleration-test trace: 0 at t = 0, then a constant target (90 mph).

    Parameters
    ----------
    dt_s : float, default 0.1
        Step [s] (FASTSim ``np.arange(0, 300, 0.1)``).
    duration_s : float, default 300
        End (exclusive) [s].
    target_speed_mps : float, optional
        Default 90 mph.
    """
    target = units.mph_to_mps(90.0) if target_speed_mps is None else target_speed_mps
    t = np.arange(0.0, duration_s, dt_s)
    v = np.full_like(t, target)
    v[0] = 0.0
    return Cycle("accel", t, v)


__all__ = [
    "CYCLES_DIR", "Cycle", "accel_cycle", "clip", "concat", "grade_from_elevation",
    "interval_mean", "list_cycles", "load_cycle", "normalize_column_name", "repeat", "resample", "save_cycle",
]
