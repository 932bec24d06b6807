"""Recording gaps bridged by straight lines: seconds that carry no measurement.

A logger that loses its data stream for a while and is later resampled to a fixed rate fills
the gap by linear interpolation between the last sample before and the first after it: every
channel then runs on a straight line for the whole gap and jumps where the recording resumes.
Real driving never keeps both the speed and the battery (or fuel) power on a straight line for
long: the power follows the driver, the road and the auxiliaries second by second.  Such a
bridge is not a measurement of anything; fitted, it passes for an effect (a 35 kW "heater
pulse" at 19 km/h, an even climb), so the diagnosis leaves its seconds out.

The criterion: the second difference of the 1 s speed and of the 1 s measured channel both
within rounding of zero (``SPEED_TOL_MPS``, ``POWER_TOL_KW``) while the speed changes, over at
least ``MIN_BRIDGE_S`` consecutive seconds.
"""

from __future__ import annotations

import numpy as np

#: second difference of the 1 s speed within which it counts as straight [m/s]: ten times the
#: 0.001 m/s resolution of a speed written to three decimals (1 s averages of a straight line
#: are on a straight line themselves, to the rounding)
SPEED_TOL_MPS = 0.01
#: second difference of the 1 s measured power within which it counts as straight [kW]: a
#: power that is the product of two interpolated channels (voltage x current) is a parabola,
#: whose second difference is that of the product, far below this
POWER_TOL_KW = 0.02
#: shortest bridge left out [s]: ten times the longest straight run of real driving in the
#: development recordings (2 s); a run of 20 s of speed and power on straight lines together
#: is not driving
MIN_BRIDGE_S = 20


def _straight_triples(v: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per triple of seconds ``i .. i + 2``: speed and channel on a straight line (second
    differences within ``SPEED_TOL_MPS`` and ``POWER_TOL_KW``), and both finite [bool]."""
    d2v = np.abs(np.diff(v, 2))
    d2p = np.abs(np.diff(p, 2))
    ok = np.isfinite(d2v) & np.isfinite(d2p)
    return (d2v <= SPEED_TOL_MPS) & (d2p <= POWER_TOL_KW) & ok, ok


def bridged_seconds(speed_mps: np.ndarray, measured_kw: np.ndarray,
                    min_run_s: int = MIN_BRIDGE_S) -> np.ndarray:
    """Seconds inside a stretch where speed and measured channel both run on straight lines [bool].

    Parameters
    ----------
    speed_mps : ndarray
        Vehicle speed [m/s], 1 Hz.
    measured_kw : ndarray
        Measured channel [kW], 1 Hz, on the same time base.
    min_run_s : int, optional
        Shortest run of straight seconds flagged [s].

    Returns
    -------
    ndarray of bool
        Per second: inside such a run (its end samples included).
    """
    v = np.asarray(speed_mps, float)
    p = np.asarray(measured_kw, float)
    n = len(v)
    out = np.zeros(n, bool)
    if n < 3 or len(p) != n:
        return out
    # straight at the middle sample i + 1 of each triple, and the speed is changing there
    straight, _ = _straight_triples(v, p)
    straight &= np.abs(np.diff(v)[1:]) > 0
    edges = np.diff(np.concatenate([[0], straight.astype(np.int8), [0]]))
    starts, stops = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    for a, b in zip(starts, stops, strict=True):
        if b - a >= min_run_s:
            out[a : b + 2] = True  # triples a .. b-1 span samples a .. b+1
    return out


#: share of the changing-speed seconds that must run on straight lines for a recording to read as
#: interpolated from a coarser log [-]: between two rows of a log sampled every ``k`` s at least
#: ``k - 2`` of ``k`` resampled seconds lie on the straight line (``k - 1`` when the rows fall on
#: whole seconds), so from a 4 s step on at least half of them; real 1 s driving has almost none
MIN_STRAIGHT_SHARE = 0.5
#: coarsest source step inferred [s]: a longer median spacing of the rows is a bridged gap, not a rate
MAX_INFERRED_STEP_S = 30.0


def interpolated_step_s(speed_mps: np.ndarray, measured_kw: np.ndarray) -> float:
    """The sample step of the log a 1 s recording was interpolated from [s] (1 when it was not).

    A log sampled every few seconds and brought to 1 s by linear interpolation (a LeafSpy log,
    every 5-7 s) runs on straight lines between its rows: the second difference of both the
    speed and the measured channel is zero, within the rounding of the module's tolerances,
    except at the seconds next to a row.  When at least ``MIN_STRAIGHT_SHARE`` of the seconds
    whose speed changes are straight, the rows are those non-straight seconds (one or two per
    row, as the row falls on or between whole seconds), and the step is the median spacing of
    the starts of their runs.  Seconds at a constant speed are left out: a cruise simulated at
    a steady speed is straight without being interpolated.

    Parameters
    ----------
    speed_mps : ndarray
        Vehicle speed [m/s], 1 Hz.
    measured_kw : ndarray
        Measured channel [kW], 1 Hz, on the same time base.

    Returns
    -------
    float
        The inferred source step [s]: 1.0 when the recording does not read as interpolated,
        else the median row spacing (at most ``MAX_INFERRED_STEP_S``).
    """
    v = np.asarray(speed_mps, float)
    p = np.asarray(measured_kw, float)
    n = len(v)
    if n < 10 or len(p) != n:
        return 1.0
    straight, ok = _straight_triples(v, p)
    changing = (np.abs(v[2:] - v[:-2]) > 0) & ok  # the speed changes across the triple
    if int(changing.sum()) < 10 or float(np.mean(straight[changing])) < MIN_STRAIGHT_SHARE:
        return 1.0
    row = (~straight & ok).astype(np.int8)
    starts = np.flatnonzero(np.diff(np.concatenate([[0], row])) == 1)
    # the spacing of the rows where the speed changes on both sides of the spacing
    gaps_s = np.diff(starts)
    moving = changing[starts[:-1]] & changing[starts[1:]] if len(starts) > 1 else np.zeros(0, bool)
    if int(moving.sum()) < 5:
        return 1.0
    step = float(np.median(gaps_s[moving]))
    return step if 1.0 < step <= MAX_INFERRED_STEP_S else 1.0
