"""Step 1 of a diagnosis: one recording made ready, once, for the trip search and the vehicle-level fit.

:func:`prepare_trip` checks the recording, picks the measured channel, simulates the vehicle as
given, estimates and removes the sensor delay and time constant, and keeps the seconds that can be
compared (finite, inside the delay-shifted record, outside key-off soaks and outside logging gaps
bridged by straight lines, :mod:`.gaps`).  A coarse log brought to 1 s by interpolation (a LeafSpy
log, every 5-7 s: the reader's step, or the one :func:`.gaps.interpolated_step_s` infers from the
straight lines between its rows) is scored on windows of several rows, with its effective sample
size counted in rows, and without the effects whose evidence is per-second acceleration
(:func:`coarse_log`).  The result, a :class:`PreparedTrip`, carries the
recording's simulations (:class:`Simulations`: a cache, batched runs through the engine's
``simulate_many``) into the search, and gives the vehicle-level fit its
:class:`~fastsim_panel.diagnosis.vehicle_level.TripData`.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from fastsim_panel import compare
from fastsim_panel.compare import CHANNELS, pick_channel
from fastsim_panel.diagnosis import gaps, locate, registry
from fastsim_panel.diagnosis.context import ADDITIVE_CONDITIONS, merge_conditions
from fastsim_panel.diagnosis.evidence import effective_n
from fastsim_panel.diagnosis.settings import DiagnosisSettings
from fastsim_panel.diagnosis.vehicle_level import TripData
from fastsim_panel.errors import InputError, Problem
from fastsim_panel.thermal.ambient import air_density_kg_per_m3

#: simulated runs remembered per recording (the same conditions recur across candidates and refits)
RUN_CACHE_SIZE = 48
#: largest plausible road speed [m/s] (270 km/h); above it the speed unit is wrong
MAX_PLAUSIBLE_SPEED_MPS = 75.0
#: measured vs simulated mean power ratio beyond which units (or the vehicle) must be wrong
MAX_POWER_RATIO = 5.0
#: ambient temperature of a recording without one [degC] (a dynamometer cell's)
DEFAULT_AMBIENT_C = 22.0
CONTEXTS = ("road", "dyno")


def load(recording):
    """A recording, loaded when given as a path (:func:`fastsim_panel.recordings.load_recording`).

    Parameters
    ----------
    recording : Recording or path-like
        A recording or its file.

    Returns
    -------
    Recording
    """
    if isinstance(recording, (str, bytes)) or hasattr(recording, "__fspath__"):
        from fastsim_panel.recordings import load_recording

        return load_recording(recording)
    return recording


def kind_of(recording, context: str | None) -> str:
    """``context``, or ``"dyno"`` for an Argonne D3 (chassis dynamometer) recording, else ``"road"``.

    Parameters
    ----------
    recording : Recording
        The recording (its ``source_format``).
    context : str or None
        ``"road"``, ``"dyno"`` or ``None``.

    Returns
    -------
    str
    """
    return context or ("dyno" if getattr(recording, "source_format", "") == "anl_d3" else "road")


def conditions_key(extra: dict, base: dict | None = None, neutral: dict | None = None):
    """A hashable key of a run-condition dict (arrays by their bytes); ``None`` if not hashable.

    A scalar condition at its neutral value (``neutral``, default the registered effects'
    :func:`.registry.neutral_conditions`: the engine's own defaults, given or left out the same
    run) that the base conditions do not set (an additive one, ``aux_kw``: whatever they set) is
    left out of the key: a grid's "no effect" point is the run of the current model, simulated once.

    Parameters
    ----------
    extra : dict
        Run conditions merged onto ``base``.
    base : dict, optional
        The recording's base run conditions.
    neutral : dict, optional
        ``{condition: value}`` of "no effect".

    Returns
    -------
    tuple or None
    """
    neutral = registry.neutral_conditions() if neutral is None else neutral
    items = []
    for k in sorted(extra):
        v = extra[k]
        if (k in neutral and (k in ADDITIVE_CONDITIONS or base is None or k not in base)
                and isinstance(v, (int, float)) and not isinstance(v, bool) and v == neutral[k]):
            continue
        if isinstance(v, np.ndarray):
            items.append((k, "nd", v.shape, v.dtype.str, v.tobytes()))
        else:
            try:
                hash(v)
            except TypeError:
                return None
            items.append((k, v))
    return tuple(items)


def _remember(cache: dict, key, res) -> None:
    if key is None:
        return
    if len(cache) >= RUN_CACHE_SIZE:
        cache.pop(next(iter(cache)))
    cache[key] = res


def on_one_kernel_thread(batch_many, *args, **kwargs):
    """``batch_many(*args, **kwargs)`` with the engine's batch kernel on one thread.

    A diagnosis simulates its candidate grids in batches of 1 to 9 runs (12 per recording for
    the vehicle-level fit) of a fraction of a millisecond each: too few for the kernel's thread
    pool to pay for its start-up and synchronisation (benchmarks/diagnose_many.md).

    Parameters
    ----------
    batch_many : callable
        The engine's ``simulate_many``.
    *args, **kwargs
        Its arguments.

    Returns
    -------
    list of SimResult
    """
    import numba

    before = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        return batch_many(*args, **kwargs)
    finally:
        numba.set_num_threads(before)


def simulate_many_fn(simulate_fn):
    """A ``simulate_many``-like callable: the engine's batch kernel (on one thread, see
    :func:`on_one_kernel_thread`), or ``simulate_fn`` run after run.

    Parameters
    ----------
    simulate_fn : callable or None
        ``simulate_fn(vehicle, cycle, **conditions) -> SimResult``, or ``None`` for the engine.

    Returns
    -------
    callable
        ``many(vehicles, cycles, conditions=None, pairwise=True) -> list of SimResult``.
    """
    if simulate_fn is None:
        from fastsim_panel.engine import simulate_many

        return functools.partial(on_one_kernel_thread, simulate_many)

    def many(vehicles, cycles, conditions=None, pairwise=True):
        return [simulate_fn(v, c, **dict(k or {})) for v, c, k in zip(vehicles, cycles, conditions, strict=True)]

    return many


class Simulations:
    """The simulations of one recording, remembered (the same conditions recur across candidates).

    Parameters
    ----------
    simulate_fn : callable
        ``simulate_fn(vehicle, cycle, **conditions) -> SimResult``.
    batch_many : callable or None
        The engine's ``simulate_many`` (candidate grids in one batch), or ``None``.
    vehicle, cycle
        The vehicle and the recording's speed trace.
    base : dict
        Base run conditions merged under every simulation.
    attr : str
        The compared :class:`SimResult` attribute.
    """

    def __init__(self, simulate_fn, batch_many, vehicle, cycle, base: dict, attr: str):
        self.simulate_fn, self.batch_many = simulate_fn, batch_many
        self.vehicle, self.cycle, self.base, self.attr = vehicle, cycle, base, attr
        self.neutral = registry.neutral_conditions()
        self.tau = 0.0  # the sensor time constant [s], set once estimated
        self.cache: dict = {}
        self.channels: dict = {}  # (id(result), tau) -> (result, channel): each result is filtered once

    def result(self, extra: dict):
        """The :class:`SimResult` with ``extra`` merged onto the base conditions.

        Parameters
        ----------
        extra : dict
            Run conditions of the effect(s) simulated.

        Returns
        -------
        SimResult
        """
        key = conditions_key(extra, self.base, self.neutral)
        if key is not None and key in self.cache:
            return self.cache[key]
        res = self.simulate_fn(self.vehicle, self.cycle, **merge_conditions(self.base, extra))
        _remember(self.cache, key, res)
        return res

    def results_many(self, extras: list) -> list:
        """Several results in one batch of the engine's kernel (those not remembered).

        Parameters
        ----------
        extras : list of dict
            Run conditions of each simulation.

        Returns
        -------
        list of SimResult
            One per entry of ``extras``, in order.
        """
        keys = [conditions_key(e, self.base, self.neutral) for e in extras]
        todo = [i for i, k in enumerate(keys) if k is None or k not in self.cache]
        out = [self.cache.get(k) if k is not None else None for k in keys]
        if todo:
            res = on_one_kernel_thread(self.batch_many, [self.vehicle] * len(todo), [self.cycle] * len(todo),
                                       conditions=[merge_conditions(self.base, extras[i]) for i in todo],
                                       pairwise=True)
            for i, r in zip(todo, res, strict=True):
                out[i] = r
                _remember(self.cache, keys[i], r)
            # the batch's sensor-filtered channels in one filter call (channel_of reads them)
            rows = compare.first_order_lag(np.array([np.asarray(getattr(r, self.attr), float) for r in res]),
                                           self.tau)
            for r, row in zip(res, rows, strict=True):
                _remember(self.channels, (id(r), self.tau), (r, row))
        return out

    def channel_of(self, res) -> np.ndarray:
        """The simulated channel as the sensor sees it [kW] (a copy).

        Parameters
        ----------
        res : SimResult
            A simulation of this recording.

        Returns
        -------
        ndarray
            The channel with the sensor's first-order lag [kW].
        """
        key = (id(res), self.tau)
        got = self.channels.get(key)
        if got is None or got[0] is not res:
            got = (res, compare.first_order_lag(np.asarray(getattr(res, self.attr), float), self.tau))
            _remember(self.channels, key, got)
        return got[1].copy()

    def run(self, extra: dict) -> np.ndarray:
        """The simulated channel [kW] with ``extra`` merged onto the base conditions.

        Parameters
        ----------
        extra : dict
            Run conditions of the effect(s) simulated.

        Returns
        -------
        ndarray
            The channel as the sensor sees it [kW].
        """
        return self.channel_of(self.result(extra))


def check_units(recording, channel: str, measured_kw: np.ndarray, simulated_kw: np.ndarray,
                speed_mps: np.ndarray, vehicle_name: str) -> None:
    """Reject recordings whose units cannot be right before diagnosing them.

    Parameters
    ----------
    recording : Recording
        The recording (its ``path`` names the file in the messages).
    channel : str
        Name of the measured channel (the column named in the messages).
    measured_kw : ndarray
        Measured channel [kW].
    simulated_kw : ndarray
        The vehicle's simulated channel on the recording's speed trace [kW].
    speed_mps : ndarray
        The recording's speed [m/s].
    vehicle_name : str
        Name of the vehicle (for the messages).

    Raises
    ------
    InputError
        Speed above 270 km/h (e.g. km/h read as m/s), or a measured channel whose mean
        absolute power differs from the simulated one by more than a factor of five (W read
        as kW, cc/s as g/s, the wrong vehicle).
    """
    source = str(getattr(recording, "path", "") or "recording")
    problems = []
    vmax = float(np.nanmax(speed_mps)) if len(speed_mps) else 0.0
    if vmax > MAX_PLAUSIBLE_SPEED_MPS:
        problems.append(Problem(f"speed reaches {vmax:.0f} m/s ({vmax * 3.6:.0f} km/h): not a road vehicle speed; "
                                "check the speed column's unit (speed_mps / speed_kmh / speed_mph)",
                                file=source, column="speed"))
    m = float(np.mean(np.abs(measured_kw)))
    s = float(np.mean(np.abs(simulated_kw)))
    if s > 0 and m > 0 and not (1.0 / MAX_POWER_RATIO <= m / s <= MAX_POWER_RATIO):
        problems.append(Problem(f"measured {channel} averages {m:.3g} kW but vehicle '{vehicle_name}' needs "
                                f"{s:.3g} kW on this speed trace (factor {m / s:.3g}): mismatched units "
                                "(W vs kW? cc/s vs g/s?) or the wrong vehicle", file=source, column=channel))
    if problems:
        raise InputError(problems)


@dataclass
class PreparedTrip:
    """One recording ready for the search (:func:`prepare_trip`).

    Parameters
    ----------
    recording, vehicle
        The loaded recording and the vehicle diagnosed.
    settings : DiagnosisSettings
        The diagnosis's settings.
    kind : str
        ``"road"`` or ``"dyno"``.
    context : dict
        ``kind``, the ambient [degC] / altitude [m] used and the effects the context excludes.
    channel, attr : str
        The measured channel and the compared :class:`SimResult` attribute.
    cycle : Cycle
        The recording's speed trace.
    base : dict
        Base run conditions of every simulation.
    sims : Simulations
        The recording's simulations (sensor time constant set).
    lag_s : int
        Sensor delay removed [s].
    tau_s : float
        Sensor time constant applied to every simulated trace [s].
    baseline_kw : ndarray
        Simulated channel of the vehicle as given [kW].
    measured_kw : ndarray
        Measured channel after the delay removal; invalid seconds carry the baseline [kW].
    valid : ndarray of bool
        Seconds compared.
    key_off : ndarray of bool
        Key-off soak seconds excluded (fuel channel).
    ambient_c : float
        Ambient temperature the effects use [degC] (given, the recording's mean, or 22 degC).
    source_step_s : float, optional
        Sample step of the log the recording was interpolated from [s] (1: a 1 s recording).
    """

    recording: object
    vehicle: object
    settings: DiagnosisSettings
    kind: str
    context: dict
    channel: str
    attr: str
    cycle: object
    base: dict
    sims: Simulations
    lag_s: int
    tau_s: float
    baseline_kw: np.ndarray
    measured_kw: np.ndarray
    valid: np.ndarray
    key_off: np.ndarray
    ambient_c: float
    source_step_s: float = 1.0

    @property
    def name(self) -> str:
        """The recording's name (its file stem, or its case folder for a ``recording.csv``)."""
        path = getattr(self.recording, "path", None)
        name = str(getattr(self.recording, "name", "") or "")
        if path and name in ("", "recording"):
            p = Path(path)
            name = p.parent.name if p.stem == "recording" else p.stem
        return name or "recording"

    def trip_data(self) -> TripData:
        """The recording as the vehicle-level fit needs it (:class:`~.vehicle_level.TripData`).

        The same seconds as the trip search (logging gaps bridged by straight lines left out).
        """
        meas_v, valid = self.measured_kw, self.valid
        s = self.settings
        return TripData(name=self.name, cycle=self.cycle, measured_kw=meas_v, valid=valid, tau_s=float(self.tau_s),
                        attr=self.attr, conditions=self.base,
                        folds=locate.time_blocks(len(self.cycle.time_s), s.n_folds, s.block_s),
                        n_eff=effective_n(meas_v - self.baseline_kw, valid, s.score_window_s,
                                          self.source_step_s),
                        hvac_possible=(self.kind == "road"), coarse=self.source_step_s > 1.0,
                        source_step_s=float(self.source_step_s))


def _context(recording, context: str | None, ambient_c, altitude_m) -> tuple[str, dict, dict]:
    """The kind of test, its report (``kind``, ambient, altitude, excluded effects) and the base conditions."""
    kind = kind_of(recording, context)
    if kind not in CONTEXTS:
        raise InputError(Problem(f"unknown context {kind!r}; one of road, dyno"))
    excluded = registry.excluded_in(kind)
    info: dict = {"kind": kind}
    base: dict = {}
    if kind == "road" and ambient_c is not None:
        try:  # dry air at the ISA pressure of the altitude (thermal.ambient)
            rho = air_density_kg_per_m3(float(ambient_c), float(altitude_m or 0.0))
        except ValueError as exc:
            raise InputError(Problem(f"ambient_c={ambient_c!r}, altitude_m={altitude_m!r}: {exc}")) from None
        base["air_density_kg_per_m3"] = rho
        excluded.append("air_density")
        info.update(ambient_c=float(ambient_c), altitude_m=float(altitude_m or 0.0),
                    air_density_kg_per_m3=round(rho, 4))
    elif kind == "road" and altitude_m is not None:
        info["altitude_m"] = float(altitude_m)
    chans = getattr(recording, "channels", {}) or {}
    recorded = "grade" if "grade" in chans else "elevation_m" if "elevation_m" in chans else None
    if kind == "road" and recorded is not None and "road_grade" not in excluded:
        # the simulation drives the recorded grade (Recording.to_cycle): a grade profile fitted
        # on top would replace it, and report as left out what the model already has
        excluded.append("road_grade")
        info["known"] = {"road_grade": f"simulated from the recording's {recorded} channel"}
    info["excluded_effects"] = excluded
    return kind, info, base


def _measured_channel(recording, vehicle, channel, n: int, settings):
    """The measured channel's name, its ``n`` values (non-finite as 0) and where they are finite."""
    chan = pick_channel(recording, vehicle, channel)
    raw = np.asarray(recording.channels[chan], float)
    if len(raw) != n:
        raise InputError(Problem(f"channel '{chan}' has {len(raw)} samples but the speed trace has {n}"))
    finite = np.isfinite(raw)
    need = settings.n_folds * settings.block_s
    if int(finite.sum()) < need:
        raise InputError(Problem(f"only {int(finite.sum())} s of measured '{chan}': a diagnosis needs at least "
                                 f"{need} s ({settings.n_folds} cross-validation folds of {settings.block_s} s blocks)",
                                 file=str(getattr(recording, "path", "") or "recording"), column=chan))
    return chan, np.where(finite, raw, 0.0), finite


def _ambient_c(recording, ambient_c) -> float:
    """The ambient temperature the effects use [degC]: given, else the recording's mean, else 22 degC."""
    chans = recording.channels
    ambient = DEFAULT_AMBIENT_C if ambient_c is None else float(ambient_c)
    if ambient_c is None and "ambient_temp_c" in chans and np.isfinite(np.asarray(chans["ambient_temp_c"], float)).any():
        ambient = float(np.nanmean(np.asarray(chans["ambient_temp_c"], float)))
    return ambient


def source_step_s(recording, speed_mps: np.ndarray, measured_kw: np.ndarray) -> tuple[float, str]:
    """Sample step of the log a recording was brought to 1 s from [s], and where it is known from.

    The reader's own step when it flagged the file coarse (``Recording.coarse``: a LeafSpy file
    read directly); else the step :func:`.gaps.interpolated_step_s` infers from the straight
    lines the interpolation drew between the rows (a 1 s file written from a coarse log, which
    no longer says so).

    Parameters
    ----------
    recording : Recording
        The recording (``coarse``, ``source_step_s``).
    speed_mps, measured_kw : ndarray
        Its 1 s speed [m/s] and measured channel [kW].

    Returns
    -------
    step_s : float
        The step [s] (1.0 for a recording sampled at 1 s or finer).
    source : str
        ``"file"``, ``"inferred"`` or ``""`` (1 s).
    """
    step = float(getattr(recording, "source_step_s", float("nan")))
    if getattr(recording, "coarse", False) and np.isfinite(step) and step > 1.0:
        return step, "file"
    inferred = gaps.interpolated_step_s(speed_mps, measured_kw)
    return (inferred, "inferred") if inferred > 1.0 else (1.0, "")


def coarse_log(info: dict, step_s: float, source: str, settings: DiagnosisSettings) -> DiagnosisSettings:
    """The settings of a coarse log, and its note in the context report (``info``, updated).

    The score window is raised to ``coarse_window_steps`` source steps (windowed energy of
    several rows, not the interpolation between two); no sensor delay or lag is estimated
    (:func:`prepare_trip`: between rows the interpolation's smoothing, not the sensor's, would
    be found, and its time constant would widen the standstill margins of an HVAC load's
    evidence); a grade profile's net climb is credited
    beyond the tyres' range (``coarse_grade_net_climb_beyond_rr``); the
    ``coarse_excluded_effects`` are not searched (their evidence, per-second acceleration, is
    interpolated between the rows) and are listed as ``known`` with the reason.

    Parameters
    ----------
    info : dict
        The context report (:func:`_context`): ``coarse_log`` added, ``excluded_effects`` and
        ``known`` extended.
    step_s : float
        The source step [s].
    source : str
        Where it is known from (:func:`source_step_s`).
    settings : DiagnosisSettings
        The diagnosis's settings.

    Returns
    -------
    DiagnosisSettings
        ``settings`` with the raised ``score_window_s`` and the coarse log's grade credit.
    """
    window = max(int(settings.score_window_s), int(np.ceil(settings.coarse_window_steps * step_s - 1e-9)))
    how = "the file's own step" if source == "file" else "inferred from the straight lines between its rows"
    info["coarse_log"] = {
        "source_step_s": round(float(step_s), 2), "step_from": source, "score_window_s": window,
        "note": (f"a log sampled every {step_s:g} s ({how}), brought to 1 s by interpolation: the evidence is "
                 f"the energy of {window} s windows ({settings.coarse_window_steps:g} rows or more); accelerations, "
                 f"power peaks and sensor delays shorter than a step are not seen (no delay or lag is "
                 f"estimated: the interpolation's own would be)")}
    known = dict(info.get("known") or {})
    for eff in settings.coarse_excluded_effects:
        if eff not in info["excluded_effects"]:
            info["excluded_effects"].append(eff)
            known[eff] = (f"not searched on a log sampled every {step_s:g} s: its evidence is per-second "
                          "acceleration, interpolated between the rows, not measured")
    if known:
        info["known"] = known
    credit = settings.grade_net_climb_beyond_rr or settings.coarse_grade_net_climb_beyond_rr
    return settings.with_options(score_window_s=window, grade_net_climb_beyond_rr=credit)


def prepare_trip(recording, vehicle, settings: DiagnosisSettings, *, simulate_fn: Callable | None = None,
                 channel: str | None = None, conditions: dict | None = None, context: str | None = None,
                 ambient_c: float | None = None, altitude_m: float | None = None) -> PreparedTrip:
    """Check, simulate and align one recording (step 1 of a diagnosis; see the module notes).

    Parameters
    ----------
    recording : Recording
        A loaded recording (1 Hz speed [m/s] and measured channel [kW]).
    vehicle : Vehicle
        The vehicle.
    settings : DiagnosisSettings
        Sensor delay searched, fold design, smoothing.
    simulate_fn : callable, optional
        ``simulate_fn(vehicle, cycle, **conditions) -> SimResult``; default the engine (whose
        candidate grids then go through its batch kernel).
    channel : str, optional
        ``"fuel_power_kw"`` or ``"battery_power_kw"`` [kW]; default from the powertrain.
    conditions : dict, optional
        Known run conditions applied to every simulation.
    context : str, optional
        ``"road"`` or ``"dyno"`` (default: ``"dyno"`` for an Argonne D3 recording).
    ambient_c, altitude_m : float, optional
        Known ambient temperature [degC] and altitude [m] of a road recording (set the air density).

    Returns
    -------
    PreparedTrip

    Raises
    ------
    InputError
        Unknown context, no usable measured channel, too few valid seconds for the
        cross-validation, or units that cannot be right (:func:`check_units`).
    """
    batch_many = None
    if simulate_fn is None:
        from fastsim_panel.engine import simulate as simulate_fn
        from fastsim_panel.engine import simulate_many as batch_many
    kind, info, base_extra = _context(recording, context, ambient_c, altitude_m)
    cycle = recording.to_cycle()
    chan, measured_raw, finite = _measured_channel(recording, vehicle, channel, len(cycle.time_s), settings)
    step_s, step_from = source_step_s(recording, np.asarray(cycle.speed_mps, float), measured_raw)
    if step_s >= settings.coarse_min_step_s:
        settings = coarse_log(info, step_s, step_from, settings)
    else:
        step_s = 1.0
    base = merge_conditions(base_extra, dict(conditions or {}))
    sims = Simulations(simulate_fn, batch_many, vehicle, cycle, base, CHANNELS[chan])
    if step_s > 1.0:  # a delay or lag shorter than a row is not seen: the interpolation's would be found
        lag, tau = 0, 0.0
    else:
        lag, tau = compare.estimate_sensor(measured_raw, sims.run({}), settings.max_lag_s)
    sims.tau = tau
    baseline_kw = sims.run({})
    check_units(recording, chan, measured_raw, baseline_kw, np.asarray(cycle.speed_mps, float), vehicle.name)
    measured, aligned, key_off = compare.align_measured(measured_raw, finite, lag, cycle.speed_mps, chan)
    bridged = gaps.bridged_seconds(cycle.speed_mps, measured_raw)  # a gap filled by straight lines
    valid = aligned & ~(bridged | (compare.shift_series(bridged.astype(float), lag) > 0.5))
    need = settings.n_folds * settings.block_s
    if int(valid.sum()) < need:
        raise InputError(Problem(f"only {int(valid.sum())} s of measured '{chan}' outside gaps bridged by straight "
                                 f"lines ({int(bridged.sum())} s): a diagnosis needs at least {need} s",
                                 file=str(getattr(recording, "path", "") or "recording"), column=chan))
    return PreparedTrip(recording=recording, vehicle=vehicle, settings=settings, kind=kind, context=info,
                        channel=chan, attr=CHANNELS[chan], cycle=cycle, base=base, sims=sims, lag_s=int(lag),
                        tau_s=tau, baseline_kw=baseline_kw, measured_kw=np.where(valid, measured, baseline_kw),
                        valid=valid, key_off=key_off, ambient_c=_ambient_c(recording, ambient_c),
                        source_step_s=float(step_s))
