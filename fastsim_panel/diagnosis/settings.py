"""The diagnosis's settings: thresholds, grids, fold design and switches, as one frozen value.

Every number the search compares with, and every switch that changes how it works, is a field
of :class:`DiagnosisSettings` with its default and its reason.  A diagnosis receives them as data
(``diagnose(recording, vehicle, settings=DiagnosisSettings(min_evidence=4.0))``, or a field as a
keyword, ``diagnose(..., min_evidence=4.0)``); nothing is read from module globals.

The evidence scale is that of Kass & Raftery (1995): a held-out log-likelihood gain of 1 is
"positive", 3 "strong", 5 and more "very strong" evidence.

References
----------
Kass, R. E. and Raftery, A. E., "Bayes Factors", J. Am. Stat. Assoc. 90 (1995) 773-795.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from fastsim_panel.errors import InputError, Problem

#: speed below which the vehicle is taken as stopped [m/s] (standstill seconds, speed bands)
STANDSTILL_MPS = 0.1


@dataclass(frozen=True)
class DiagnosisSettings:
    """Thresholds, grids, fold design and switches of a diagnosis (see the module notes).

    Parameters
    ----------
    max_lag_s : int
        Largest sensor delay searched [s].
    n_folds : int
        Cross-validation folds [-].
    block_s : int
        Length of the interleaved cross-validation time blocks [s]; a recording needs at least
        ``n_folds * block_s`` valid seconds.
    window_s : int
        Moving-mean length of the mismatch windows [s] (:func:`.locate.locate_mismatch`).
    rel_floor : float
        Practical significance floor of a mismatch window, as a fraction of the mean absolute
        measured power [-].
    max_scatter_rel : float
        Cap on the model's window-mean scatter used as the significance yardstick, as a fraction
        of the mean absolute measured power [-] (the Validation Report's 5.6 % on-road RMSE of a
        calibrated model, rounded up).
    score_window_s : int
        Moving-mean length of the residual that fits and held-out scores compare [s].
    min_evidence : float
        Held-out log-likelihood gain for an effect to be found [-] (3: "strong").
    possible_evidence : float
        Held-out log-likelihood gain from which an effect not found is listed as possible [-]
        (1: "positive"); also what a candidate must keep without its most favourable block.
    very_strong_evidence : float
        Held-out log-likelihood gain from which the evidence is called "very strong" in the
        reports [-] (5, Kass & Raftery); it changes no decision.
    strong_evidence : float
        Gain a further effect needs once no significant mismatch remains [-], and the gain from
        which a candidate may worsen the energy error [-].
    max_energy_worsening_pct : float
        Percentage points by which a candidate may worsen the whole-recording energy error
        (below ``strong_evidence``) [%].
    max_findings : int
        Most effects reported for one recording [-].
    coarse_weak_candidates : bool
        Leave a candidate's last fit unrefined when its held-out evidence cannot make it found
        or possible (its held-out scores, which the refinement does not change, are final; the
        findings are the same either way, only faster).
    net_climb_refit : bool
        Refit a grade profile's net climb on the residual its simulation leaves
        (:func:`.effects.road_grade.refit_net_climb`).
    net_climb_grid : tuple of float
        Constant grades added to a fitted profile when its net climb is refitted [-].
    grade_net_climb_beyond_rr : tuple of float or None
        Rolling-resistance factors [-] whose ``(factor - 1) Crr`` bound the constant grade a grade
        profile's held-out score does not credit (:func:`.grade.credit_net_climb`): within them a
        steady climb is power ~ m g v like a rolling-resistance error and only the profile's
        shape counts; beyond them the net climb or descent is credited too.  ``None`` (the
        default for a 1 s recording): the shape only.
    coarse_grade_net_climb_beyond_rr : tuple of float or None
        ``grade_net_climb_beyond_rr`` on a coarse log: the range the ``rolling_resistance``
        effect searches (0.6-2.2).  Between rows seconds apart the profile's shape along the
        distance is what the interpolation smooths (a 400 m segment is a few rows at road
        speed), and a steady climb of several per cent, no tyre's, is what its windowed energy
        keeps.  On 1 s recordings it is off: there a spec-sheet car's map error (the KIT Seat
        Leon's fuel, +40 %) passes for such a climb.
    vehicle_fit_without_grade_trips : bool
        With several recordings, leave the coarse logs where a road grade alone is found (the
        vehicle as given) out of the shared vehicle-level fit, which has no grade term and would
        take a climb or descent for the vehicle's error (:func:`.search._graded_trips`).
    coarse_min_step_s : float
        Source sample step from which a recording counts as a coarse log brought to 1 s by
        interpolation [s] (the recordings reader's 1.5 output steps): the file's own step when
        the reader knows it, else the step :func:`.gaps.interpolated_step_s` infers from the
        straight lines between its rows.
    coarse_window_steps : float
        Shortest score window of a coarse log, in source steps [-]: a window of three rows holds
        the energy of three measurements, where a 1 s window of an interpolated log holds a
        fraction of one (``score_window_s`` is raised to it, in whole seconds).
    coarse_excluded_effects : tuple of str
        Effects not searched on a coarse log: their evidence is the power of per-second
        acceleration (an added mass's m a v), which between the rows of a coarse log is the
        interpolation's constant, not a measurement.
    grade_warmup_taus_s : tuple of float
        Time constants of the cabin warm-up decay that a grade profile fits as a nuisance term
        [s] (the one of least held-out error is kept; empty: an offset only): the span of the
        recorded heater power's warm-up on the development trips (120-300 s), and twice its top
        for a slower cabin (larger thermal mass, weaker heater).
    hvac_warmup_taus_s : tuple of float
        Grid of the warm-up time constant an HVAC load itself fits [s]: a doubling grid from a
        quarter to twice the cabin pull time, then refined between grid neighbours.  It differs
        from ``grade_warmup_taus_s`` because there the time constant is the finding's parameter
        (and the grid brackets the refinement); the two are kept apart, as each fit was designed
        and checked with its own.
    grade_window_folds : bool
        Cross-validate a grade profile on interleaved blocks of one score window
        (``score_window_s``) rather than on the ``block_s`` blocks of the other effects.  A
        grade is a function of position, one per 400 m segment: a block longer than a segment's
        drive time holds the segment out whole, its grade then only guessed from its
        neighbours' by the smoothness penalty.  A block shorter than the score window makes the
        held-out score of its seconds, a window mean, mostly one of fitted seconds (an in-sample
        score).  One window is the shortest block that is not.  A scalar effect is the same on
        every second, so the longer blocks test it alike.
    vehicle_calibrated : bool or None
        Whether the vehicle is calibrated on recordings of the car.  On one recording of a
        vehicle that is not, a trip effect its own error explains as well (added mass, road
        grade, rolling resistance, air density, wind) is not named
        (:func:`.vehicle_level.abstained_trip_effects`).
        ``None``: a bundled calibrated row or a row named ``"... (calibrated)"`` is, any other
        (a spec-sheet row) is not (:func:`.vehicle_level.is_calibrated`).
    cold_start_base_load_evidence : float or None
        Held-out gain a cold start needs over a fuel scale and a constant base load on a
        recording at least ``cold_start_base_load_min_error_pct`` off [-]
        (:func:`.effects.cold_start.base_load_alternative_gain`; 1: "positive", what a candidate
        must also keep without its best block): the pair of vehicle-level errors an uncalibrated
        vehicle is off by, the second of which a constant fuel scale cannot take.  ``None``: not checked.
    cold_start_base_load_min_error_pct : float
        Baseline energy error from which that check applies [%]: a calibrated model is within a
        few per cent, a spec-sheet vehicle 17-60 % off; a cold start alone seldom moves a whole
        trip by 30 %.
    """

    max_lag_s: int = 10
    n_folds: int = 5
    block_s: int = 60
    window_s: int = 120
    rel_floor: float = 0.06
    max_scatter_rel: float = 0.06
    score_window_s: int = 15
    min_evidence: float = 3.0
    possible_evidence: float = 1.0
    strong_evidence: float = 6.0
    very_strong_evidence: float = 5.0
    max_energy_worsening_pct: float = 1.0
    max_findings: int = 3
    coarse_weak_candidates: bool = True
    net_climb_refit: bool = True
    net_climb_grid: tuple[float, ...] = (-0.012, -0.006, -0.003, 0.0, 0.003, 0.006, 0.012)
    grade_net_climb_beyond_rr: tuple[float, float] | None = None
    coarse_grade_net_climb_beyond_rr: tuple[float, float] | None = (0.6, 2.2)
    vehicle_fit_without_grade_trips: bool = True
    coarse_min_step_s: float = 1.5
    coarse_window_steps: float = 3.0
    coarse_excluded_effects: tuple[str, ...] = ("added_mass",)
    grade_warmup_taus_s: tuple[float, ...] = (120.0, 300.0, 600.0)
    hvac_warmup_taus_s: tuple[float, ...] = (150.0, 300.0, 600.0, 1200.0)
    grade_window_folds: bool = True
    vehicle_calibrated: bool | None = None
    cold_start_base_load_evidence: float | None = 1.0
    cold_start_base_load_min_error_pct: float = 30.0

    @property
    def least_evidence(self) -> float:
        """The lowest evidence threshold any use of a candidate has [-] (below it, a fit may stay coarse)."""
        return min(self.min_evidence, self.possible_evidence, self.strong_evidence)

    def with_options(self, **options) -> DiagnosisSettings:
        """A copy with some fields replaced (keyword names of the fields).

        Parameters
        ----------
        **options
            Field values, e.g. ``min_evidence=4.0``.

        Returns
        -------
        DiagnosisSettings

        Raises
        ------
        InputError
            An option that is no field of the settings.
        """
        known = {f.name for f in dataclasses.fields(self)}
        unknown = sorted(set(options) - known)
        if unknown:
            raise InputError(Problem(f"unknown diagnosis option(s) {', '.join(unknown)}; "
                                     f"settings: {', '.join(sorted(known))}"))
        return dataclasses.replace(self, **options) if options else self


#: the defaults
DEFAULT_SETTINGS = DiagnosisSettings()
