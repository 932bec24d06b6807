"""What an effect fits itself to: the recording's context, the fit's result, merged run conditions.

:class:`FitContext` carries one recording through the search (its measured channel, folds, the
simulation helpers, the settings); :class:`EffectFit` is one effect fitted on top of the current
model; :func:`merge_conditions` combines run conditions (auxiliary loads add).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from fastsim_panel.compare import moving_mean
from fastsim_panel.diagnosis.settings import DEFAULT_SETTINGS, DiagnosisSettings

#: run conditions whose values add when merged (an effect's auxiliary load adds to the base one)
ADDITIVE_CONDITIONS = ("aux_kw",)


@dataclass
class FitContext:
    """What every effect needs to fit itself to one recording.

    Parameters
    ----------
    time_s : ndarray
        The recording's 1 Hz time [s].
    speed_mps : ndarray
        The recording's speed [m/s].
    measured_kw : ndarray
        The measured channel after removing the sensor delay [kW].
    valid : ndarray of bool
        Seconds used in fits and scores (edges lost to the delay removal are excluded).
    folds : ndarray of int
        Cross-validation fold of each second (interleaved time blocks).
    n_folds : int
        Number of cross-validation folds [-].
    run : callable
        ``run(conditions: dict) -> ndarray``: simulate the recording's trace with these
        run conditions (merged onto the base conditions) and return the simulated channel [kW].
    run_result : callable
        Same, returning the full :class:`SimResult`.
    channel_of : callable
        ``channel_of(result) -> ndarray``: the simulated channel [kW] of a result.
    has_engine : bool
        The vehicle has a fuel converter and the channel is fuel power.
    ambient_temp_c : float, optional
        Ambient temperature of the test [degC] (recording channel, or 22 degC dyno default).
    thermal_available : bool, optional
        The engine applies a warm-up model when ``thermal=True`` and ``init_temp_c`` is cold.
    score_window_s : int, optional
        Moving-mean length of the residual used in fits and scores [s].
    thermal_base : ThermalParams, optional
        The vehicle's thermal parameter set (cold_start scales its engine thermal mass).
    sensor_tau_s : float, optional
        First-order time constant of the measured channel's sensor [s] (standstill seconds
        within a few time constants of driving still carry its smeared traction power).
    n_eff : float, optional
        Effective number of independent samples of the smoothed residual [-] (the diagnosis
        sets it, :func:`fastsim_panel.diagnosis.evidence.effective_n`).
    run_result_many : callable, optional
        ``run_result_many(list of conditions) -> list of SimResult``: several runs in one batch
        (the engine's ``simulate_many``); default: ``run_result`` one after the other.
    settings : DiagnosisSettings, optional
        The diagnosis's settings (grids and switches an effect's fit reads).
    vehicle, cycle : Vehicle, Cycle, optional
        The vehicle and the recording's speed trace (for an effect's :meth:`Effect.prepare`).
    simulate_fn : callable, optional
        ``simulate_fn(vehicle, cycle, **conditions) -> SimResult``, uncached.
    base_conditions : dict, optional
        The recording's base run conditions (merged under every simulation).
    channel_attr : str, optional
        The compared :class:`SimResult` attribute (``"fuel_kw"``, ``"ess_kw"``).
    coarse_above_sse : float, optional
        Set by the search around a candidate's last fit: a fit whose held-out squared error of
        the smoothed residual (summed over the valid seconds) is above it has too little
        evidence to be found or listed as possible, so its point estimate is not refined
        (:func:`.fitting.fit_scalar`'s bracket refinement, a grade profile's Gauss-Newton steps and net
        climb): its held-out scores, which the refinement does not change, are final [kW^2 s].
        ``None``: every fit is refined.
    """

    time_s: np.ndarray
    speed_mps: np.ndarray
    measured_kw: np.ndarray
    valid: np.ndarray
    folds: np.ndarray
    n_folds: int
    run: Callable[[dict], np.ndarray]
    run_result: Callable[[dict], object]
    channel_of: Callable[[object], np.ndarray]
    has_engine: bool
    ambient_temp_c: float = 22.0
    thermal_available: bool = False
    score_window_s: int = 15
    thermal_base: object = None
    sensor_tau_s: float = 0.0
    n_eff: float = 0.0
    run_result_many: Callable[[list], list] | None = None
    coarse_above_sse: float | None = None
    settings: DiagnosisSettings = DEFAULT_SETTINGS
    vehicle: object = None
    cycle: object = None
    simulate_fn: Callable | None = None
    base_conditions: dict = field(default_factory=dict)
    channel_attr: str = ""
    _measured_lp: tuple | None = field(default=None, init=False, repr=False, compare=False)
    #: the last value :func:`.fitting.fit_scalar` fitted per effect name (where its next grid walk starts)
    _last_fit: dict = field(default_factory=dict, init=False, repr=False, compare=False)
    _fold_masks: tuple | None = field(default=None, init=False, repr=False, compare=False)
    _standstill: tuple | None = field(default=None, init=False, repr=False, compare=False)

    def is_coarse(self, heldout_sq: np.ndarray) -> bool:
        """Whether a fit with these held-out squared errors is left unrefined (``coarse_above_sse``).

        Parameters
        ----------
        heldout_sq : ndarray
            The fit's squared held-out error per second [kW^2].

        Returns
        -------
        bool
            Its sum over the valid seconds is above ``coarse_above_sse`` (never when unset).
        """
        cut = self.coarse_above_sse
        return cut is not None and float(np.sum(heldout_sq[self.valid])) > cut

    def fold_masks(self) -> tuple[list, list]:
        """Each fold's training and test masks over the valid seconds, computed once.

        Returns
        -------
        trains : list of ndarray of bool
            ``valid & (folds != k)`` for each fold ``k`` (not to be written into).
        tests : list of ndarray of int
            Indices of ``valid & (folds == k)`` for each fold ``k`` (not to be written into).
        """
        got = self._fold_masks
        if got is None or got[0] is not self.valid or got[1] is not self.folds or got[2] != self.n_folds:
            trains = [self.valid & (self.folds != k) for k in range(self.n_folds)]
            tests = [np.flatnonzero(self.valid & (self.folds == k)) for k in range(self.n_folds)]
            got = self._fold_masks = (self.valid, self.folds, self.n_folds, trains, tests)
        return got[3], got[4]

    def measured_lp(self) -> np.ndarray:
        """:meth:`lowpass` of ``measured_kw`` [kW], computed once (not to be written into).

        Returns
        -------
        ndarray
            The smoothed measured channel [kW].
        """
        got = self._measured_lp
        if got is None or got[0] is not self.measured_kw:
            got = self._measured_lp = (self.measured_kw, self.lowpass(self.measured_kw))
        return got[1]

    def results_all(self, conditions: list[dict]) -> list:
        """Simulate several run-condition sets (one batch when ``run_result_many`` is set).

        Parameters
        ----------
        conditions : list of dict
            Run conditions of each simulation (merged onto the base conditions).

        Returns
        -------
        list of SimResult
            One result per entry of ``conditions``, in order.
        """
        if self.run_result_many is not None and len(conditions) > 1:
            return list(self.run_result_many(conditions))
        return [self.run_result(c) for c in conditions]

    def run_all(self, conditions: list[dict]) -> list[np.ndarray]:
        """The simulated channel [kW] of several run-condition sets (see :meth:`results_all`).

        Parameters
        ----------
        conditions : list of dict
            Run conditions of each simulation (merged onto the base conditions).

        Returns
        -------
        list of ndarray
            The simulated channel as the sensor sees it, one per entry of ``conditions`` [kW].
        """
        return [self.channel_of(r) for r in self.results_all(conditions)]

    def lowpass(self, x: np.ndarray) -> np.ndarray:
        """The residual scale that fits and scores use: a ``score_window_s`` moving mean.

        Fits and held-out scores compare energy over short windows rather than single
        seconds, so unmodelled second-to-second scatter (fuel-flow spikes, gear shifts)
        does not drown a slow effect such as a warm-up excess.

        Parameters
        ----------
        x : ndarray
            A 1 Hz series (residual or power) [kW]; 2-D: one series per row.

        Returns
        -------
        ndarray
            Its centred ``score_window_s`` moving mean [kW] (edge-normalised), same shape.
        """
        return moving_mean(x, self.score_window_s)


@dataclass
class EffectFit:
    """Result of fitting one effect on top of the current model.

    Parameters
    ----------
    effect : str
        Name of the effect (one of ``EFFECT_NAMES``).
    parameters : dict
        Fitted parameters, names carrying their units (``aux_kw``, ``added_mass_kg``, ...).
    conditions : dict
        The run conditions that model the effect (merged with the current model's).
    predicted_kw : ndarray
        Simulated channel with the effect, fitted on all seconds [kW].
    cv_sse : float
        Sum of squared held-out errors over all folds [kW^2 s].
    fold_sse : ndarray
        Held-out SSE per fold [kW^2 s].
    detail : dict, optional
        Effect-specific evidence used in the explanation (``delta_kw``: the re-simulated
        change of the channel [kW]).
    heldout_sq : ndarray, optional
        Squared held-out error of the smoothed residual per second (each valid second is held
        out in exactly one fold; 0 elsewhere) [kW^2].
    fold_params : ndarray, optional
        The scalar parameter fitted on each fold's training seconds (its spread gives the
        interval of the parameter), in the parameter's unit.
    at_edge : bool, optional
        The fitted parameter lies on a bound of its search range: the fit was stopped by the
        bound, not by the data, so it is no evidence for the effect.
    """

    effect: str
    parameters: dict
    conditions: dict
    predicted_kw: np.ndarray
    cv_sse: float
    fold_sse: np.ndarray
    detail: dict = field(default_factory=dict)
    heldout_sq: np.ndarray | None = None
    fold_params: np.ndarray | None = None
    at_edge: bool = False


def merge_conditions(base: dict, extra: dict) -> dict:
    """Merge run-condition dicts; auxiliary loads add, other keys of ``extra`` win.

    Parameters
    ----------
    base : dict
        Run conditions (keyword arguments of :func:`fastsim_panel.engine.simulate`).
    extra : dict
        Run conditions to add; an ``aux_kw`` [kW] (scalar or per-second array) is added to
        the base one, every other key replaces the base value.

    Returns
    -------
    dict
        A new dict; ``base`` and ``extra`` are not changed.
    """
    out = dict(base)
    for key, val in extra.items():
        if key in ADDITIVE_CONDITIONS and key in out:
            out[key] = np.asarray(out[key], float) + np.asarray(val, float)
            if np.ndim(out[key]) == 0:
                out[key] = float(out[key])
        else:
            out[key] = val
    return out

