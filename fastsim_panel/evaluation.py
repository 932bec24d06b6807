"""Scoring a mismatch diagnosis on real trips whose effect channels were removed.

A trip's truth comes from the channels taken out of the recording before the
diagnosis saw it (heater and air-conditioning power, elevation, ambient
temperature) and from the dataset's notes (payload).  The rules are fixed in
advance and the same for every trip; each is its effect's own (``Effect.truth`` in
:mod:`fastsim_panel.diagnosis.effects`, thresholds there), for the built-in effects:

==========================================  ==========================================  ==============================
effect                                      must be named when                          may be named when
==========================================  ==========================================  ==============================
``hvac_load``                               mean heater + AC power >= 0.5 kW            0.2 kW <= mean < 0.5 kW
``road_grade``                              elevation range >= 40 m or ``|net climb|``  20 m <= range < 40 m
                                            >= 30 m
``added_mass``                              payload >= 100 kg                           60 kg <= payload < 100 kg
``cold_start``, ``air_density``,            never                                       mean ambient < 10 degC
``rolling_resistance``
``wind``                                    never                                       always (neutral: no wind data)
==========================================  ==========================================  ==============================

Any other effect named is a *false finding*.  Vehicle-level effects
(``powertrain_efficiency``, ``base_load``) describe the vehicle rather than the
trip and are never false findings.

Figures over a corpus: recall (must-name effects named / must-name effects),
false findings per 100 trips, clean trips (every must-name effect named, nothing
false and, when the trip has a must-name effect, the absolute energy error cut by
at least 30 %), and the median energy-error gain ``1 - |final| / |baseline|``
over the trips that have a must-name effect.  The median and the gain of a trip
without a baseline error follow ``score_effects.py`` of the project's shared
evaluation tools (upper middle value for an even count; no baseline error: gain 0).

Heater power is the larger of the trip means of the two heater channels (CAN in
kW, LIN in W); a heater channel whose mean exceeds 60 % of the mean battery power
is a stuck sensor and counts as zero (see :func:`heater_power_kw`).

References
----------
Steinstraeter, M., Buberger, J., Trifonov, D., "Battery and Heating Data in Real
Driving Cycles", IEEE DataPort, 2020, doi:10.21227/6jr9-5235 (the channels and
the notes the truth is taken from).
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field

from fastsim_panel.diagnosis import registry
from fastsim_panel.diagnosis.effects.added_mass import PAYLOAD_MAY_KG, PAYLOAD_MUST_KG  # noqa: F401
from fastsim_panel.diagnosis.effects.hvac_load import HVAC_MAY_KW, HVAC_MUST_KW  # noqa: F401
from fastsim_panel.diagnosis.effects.road_grade import (  # noqa: F401
    GRADE_NET_MUST_M,
    GRADE_RANGE_MAY_M,
    GRADE_RANGE_MUST_M,
)
from fastsim_panel.diagnosis.vehicle_level import VEHICLE_EFFECT_NAMES

#: mean ambient below which the cold-weather effects may be named [degC]
COLD_AMBIENT_C = 10.0
#: effects of the vehicle, not of a trip: never false findings
VEHICLE_LEVEL_EFFECTS = VEHICLE_EFFECT_NAMES
#: a heater channel whose trip mean exceeds this fraction of the mean battery power is stuck [-]
HEATER_FAULT_FRACTION = 0.6
#: cut of the absolute energy error a clean trip needs [%]
MIN_CLEAN_GAIN_PCT = 30.0

#: row / column label of the confusion table for "no must-name effect" / "nothing named"
NONE_LABEL = "(none)"


@dataclass(frozen=True)
class TripChannels:
    """What was taken out of one trip's recording, from which its truth follows.

    Parameters
    ----------
    mean_hvac_kw : float, optional
        Mean heater + air-conditioning power over the trip [kW] (None: unknown, as 0).
    elevation_range_m : float, optional
        Highest minus lowest elevation [m] (None: unknown, as 0).
    net_climb_m : float, optional
        Last minus first elevation [m] (None: unknown, as 0).
    payload_kg : float, optional
        Extra payload from the trip notes [kg] (None: as 0).
    mean_ambient_c : float, optional
        Mean ambient temperature [degC] (None: unknown, no cold-weather allowance).
    """

    mean_hvac_kw: float | None = None
    elevation_range_m: float | None = None
    net_climb_m: float | None = None
    payload_kg: float | None = None
    mean_ambient_c: float | None = None

    @property
    def cold(self) -> bool:
        """The mean ambient is known and below ``COLD_AMBIENT_C``."""
        amb = self.mean_ambient_c
        return amb is not None and math.isfinite(amb) and amb < COLD_AMBIENT_C


def _verdicts(trip: TripChannels) -> dict[str, str | None]:
    """Each registered effect's truth on a trip (:meth:`Effect.truth`)."""
    return {e.name: e.truth(trip) for e in registry.registered()}


#: effects neither credited nor counted false on any trip (no wind data)
NEUTRAL_EFFECTS = tuple(k for k, v in _verdicts(TripChannels()).items() if v == "neutral")
#: effects a cold trip may name (cold battery, dense air, cold tyres)
COLD_EFFECTS = tuple(k for k, v in _verdicts(TripChannels(mean_ambient_c=COLD_AMBIENT_C - 1.0)).items()
                     if v == "may" and _verdicts(TripChannels())[k] is None)


@dataclass(frozen=True)
class CaseTruth:
    """What a diagnosis of one trip must, may and need not name.

    Parameters
    ----------
    must : frozenset of str
        Effects that must be named.
    may : frozenset of str
        Effects that may be named (neither credited nor false).
    neutral : frozenset of str
        Effects never credited nor counted false (``wind``).
    """

    must: frozenset = frozenset()
    may: frozenset = frozenset()
    neutral: frozenset = frozenset(NEUTRAL_EFFECTS)

    @property
    def allowed(self) -> frozenset:
        """Every effect that is not a false finding on this trip."""
        return self.must | self.may | self.neutral | frozenset(VEHICLE_LEVEL_EFFECTS)

    def to_dict(self) -> dict:
        """``{"effects": must, "allowed": may, "neutral": neutral}`` (the truth.json keys), sorted."""
        return {"effects": sorted(self.must), "allowed": sorted(self.may), "neutral": sorted(self.neutral)}

    @classmethod
    def from_dict(cls, d: Mapping) -> "CaseTruth":
        """Read the truth.json keys ``effects`` (must), ``allowed`` (may) and ``neutral``.

        Parameters
        ----------
        d : mapping
            Parsed ``truth.json`` of one trip.
        """
        return cls(frozenset(d.get("effects") or ()), frozenset(d.get("allowed") or ()),
                   frozenset(d.get("neutral", NEUTRAL_EFFECTS) or ()))


def heater_power_kw(mean_can_kw: float | None, mean_lin_w: float | None,
                    mean_battery_kw: float) -> tuple[float, bool]:
    """Mean heater power of a trip [kW] from its two heater channels.

    Parameters
    ----------
    mean_can_kw : float or None
        Trip mean of ``Heating Power CAN`` [kW] (None when the channel is absent).
    mean_lin_w : float or None
        Trip mean of ``Heating Power LIN`` [W] (None when absent).
    mean_battery_kw : float
        Trip mean battery power, positive on discharge [kW].

    Returns
    -------
    heater_kw : float
        The larger of the two channel means [kW]; 0 when that exceeds
        ``HEATER_FAULT_FRACTION`` of the mean battery power (a stuck channel: a
        heater cannot draw most of what the battery delivers while the car drives).
    fault : bool
        Whether the heater channel was judged stuck.
    """
    cands = [x for x in (mean_can_kw, None if mean_lin_w is None else mean_lin_w / 1000.0)
             if x is not None and math.isfinite(x)]
    heat = max(cands) if cands else 0.0
    heat = max(heat, 0.0)
    fault = heat > HEATER_FAULT_FRACTION * mean_battery_kw
    return (0.0, True) if fault else (heat, False)


def payload_from_note(note: str | None) -> int:
    """Extra payload [kg] written in a trip note as ``+80 kg`` / ``+ 160 kg`` (0 when none).

    Parameters
    ----------
    note : str or None
        Trip note text.
    """
    m = re.search(r"\+\s*(\d+)\s*kg", str(note or "").replace("'", ""), flags=re.IGNORECASE)
    return int(m.group(1)) if m else 0


def truth_from_channels(mean_hvac_kw: float | None, elevation_range_m: float | None,
                        net_climb_m: float | None, payload_kg: float | None,
                        mean_ambient_c: float | None) -> CaseTruth:
    """Must / may / neutral effect sets of one trip from its removed channels.

    Each registered effect's own rule decides (:meth:`fastsim_panel.diagnosis.effects.base.Effect.truth`,
    the table of the module notes for the built-in ones).

    Parameters
    ----------
    mean_hvac_kw : float or None
        Mean heater + air-conditioning power over the trip [kW] (None: unknown, as 0).
    elevation_range_m : float or None
        Highest minus lowest elevation [m] (None: unknown, as 0).
    net_climb_m : float or None
        Last minus first elevation [m] (None: unknown, as 0).
    payload_kg : float or None
        Extra payload from the trip notes [kg] (None: as 0).
    mean_ambient_c : float or None
        Mean ambient temperature [degC] (None: unknown, no cold-weather allowance).

    Returns
    -------
    CaseTruth
    """
    trip = TripChannels(mean_hvac_kw, elevation_range_m, net_climb_m, payload_kg, mean_ambient_c)
    sets: dict[str, set[str]] = {"must": set(), "may": set(), "neutral": set()}
    for name, verdict in _verdicts(trip).items():
        if verdict is not None:
            sets[verdict].add(name)
    return CaseTruth(frozenset(sets["must"]), frozenset(sets["may"] - sets["must"]), frozenset(sets["neutral"]))


def energy_error_gain_pct(baseline_error_pct: float | None, final_error_pct: float | None) -> float:
    """``100 * (1 - |final| / |baseline|)`` [%]; 0 when either error is missing or the baseline is 0.

    Parameters
    ----------
    baseline_error_pct : float or None
        Energy error before the diagnosis [%].
    final_error_pct : float or None
        Energy error after applying the diagnosis [%].
    """
    if not baseline_error_pct or final_error_pct is None:
        return 0.0
    return 100.0 * (1.0 - abs(final_error_pct) / abs(baseline_error_pct))


@dataclass(frozen=True)
class CaseScore:
    """One trip's diagnosis against its truth.

    Parameters
    ----------
    name : str
    truth : CaseTruth
    named : tuple of str
        Effects the diagnosis named, in its order.
    hits, misses, false : tuple of str
        Must-name effects named; must-name effects not named; named effects that are false.
    gain_pct : float
        Energy-error gain [%].
    clean : bool
    baseline_error_pct, final_error_pct : float or None
        Energy errors before / after the findings [%].
    """

    name: str
    truth: CaseTruth
    named: tuple
    hits: tuple
    misses: tuple
    false: tuple
    gain_pct: float
    clean: bool
    baseline_error_pct: float | None = None
    final_error_pct: float | None = None


def score_case(truth: CaseTruth | Mapping, findings: Iterable, baseline_error_pct: float | None,
               final_error_pct: float | None, *, name: str = "",
               min_gain_pct: float = MIN_CLEAN_GAIN_PCT) -> CaseScore:
    """Score one trip's diagnosis.

    Parameters
    ----------
    truth : CaseTruth or mapping
        The trip's truth (a truth.json dict is accepted).
    findings : iterable of str or of mappings with an ``"effect"`` key
        The effects named (report ``findings`` entries are accepted).
    baseline_error_pct, final_error_pct : float or None
        Whole-trip energy error before and after the findings [%].
    name : str
        Trip name (carried into the score).
    min_gain_pct : float
        Energy-error gain a trip with must-name effects needs to be clean [%].

    Returns
    -------
    CaseScore
    """
    if not isinstance(truth, CaseTruth):
        truth = CaseTruth.from_dict(truth)
    named = tuple(f if isinstance(f, str) else f.get("effect") for f in findings)
    got = set(named)
    hits = tuple(sorted(truth.must & got))
    misses = tuple(sorted(truth.must - got))
    allowed = truth.allowed
    false = tuple(e for e in named if e not in allowed)
    gain = energy_error_gain_pct(baseline_error_pct, final_error_pct)
    clean = not misses and not false and (not truth.must or gain >= min_gain_pct)
    return CaseScore(name, truth, named, hits, misses, false, gain, clean, baseline_error_pct, final_error_pct)


@dataclass(frozen=True)
class CorpusScore:
    """Figures of a diagnosis over a corpus of trips.

    Parameters
    ----------
    n_cases : int
    must_total, must_named : int
        Must-name effects over all trips, and how many were named.
    recall_pct : float
        ``100 * must_named / must_total`` [%] (100 when there is nothing to name).
    recall_by_effect : dict of str -> (named, total)
        Per must-name effect.
    false_total : int
        False findings over all trips.
    false_per_100 : float
        False findings per 100 trips.
    false_by_effect : dict of str -> int
    clean : int
        Clean trips.
    median_gain_pct : float
        Median energy-error gain over the trips with a must-name effect [%].
    confusion : dict of str -> dict of str -> int
        ``confusion[truth][named]``: trips in which ``truth`` was a must-name effect (or
        ``NONE_LABEL`` when the trip had none) and ``named`` was named (or ``NONE_LABEL``
        when nothing was).
    cases : tuple of CaseScore
    """

    n_cases: int
    must_total: int
    must_named: int
    recall_pct: float
    recall_by_effect: dict
    false_total: int
    false_per_100: float
    false_by_effect: dict
    clean: int
    median_gain_pct: float
    confusion: dict
    cases: tuple = field(default=(), repr=False)

    def to_dict(self) -> dict:
        """Plain-JSON figures (per-case rows included)."""
        return {
            "n_cases": self.n_cases, "must_total": self.must_total, "must_named": self.must_named,
            "recall_pct": self.recall_pct,
            "recall_by_effect": {k: {"named": v[0], "total": v[1]} for k, v in self.recall_by_effect.items()},
            "false_total": self.false_total, "false_per_100": self.false_per_100,
            "false_by_effect": dict(self.false_by_effect), "clean": self.clean,
            "median_gain_pct": self.median_gain_pct, "confusion": self.confusion,
            "cases": [{"name": c.name, "must": sorted(c.truth.must), "may": sorted(c.truth.may),
                       "named": list(c.named), "misses": list(c.misses), "false": list(c.false),
                       "baseline_error_pct": c.baseline_error_pct, "final_error_pct": c.final_error_pct,
                       "gain_pct": round(c.gain_pct, 2), "clean": c.clean} for c in self.cases],
        }


def upper_median(values: Sequence[float]) -> float:
    """The middle value, the upper of the two for an even count (0 for none).

    Parameters
    ----------
    values : sequence of float
        The values.
    """
    xs = sorted(values)
    return float(xs[len(xs) // 2]) if xs else 0.0


def score_corpus(cases: Iterable[CaseScore]) -> CorpusScore:
    """Figures over scored trips (see the module docstring for the definitions).

    Parameters
    ----------
    cases : iterable of CaseScore
        One score per trip (:func:`score_case`).

    Returns
    -------
    CorpusScore
    """
    cases = tuple(cases)
    n = len(cases)
    by_effect: dict[str, list[int]] = {}
    false_by: dict[str, int] = {}
    confusion: dict[str, dict[str, int]] = {}
    gains = []
    for c in cases:
        for e in c.truth.must:
            rec = by_effect.setdefault(e, [0, 0])
            rec[1] += 1
            rec[0] += e in c.hits
        for e in c.false:
            false_by[e] = false_by.get(e, 0) + 1
        rows = sorted(c.truth.must) or [NONE_LABEL]
        cols = list(dict.fromkeys(c.named)) or [NONE_LABEL]
        for r in rows:
            for col in cols:
                confusion.setdefault(r, {})
                confusion[r][col] = confusion[r].get(col, 0) + 1
        if c.truth.must:
            gains.append(c.gain_pct)
    must_total = sum(v[1] for v in by_effect.values())
    must_named = sum(v[0] for v in by_effect.values())
    false_total = sum(false_by.values())
    return CorpusScore(
        n_cases=n, must_total=must_total, must_named=must_named,
        recall_pct=100.0 * must_named / must_total if must_total else 100.0,
        recall_by_effect={k: tuple(v) for k, v in sorted(by_effect.items())},
        false_total=false_total, false_per_100=100.0 * false_total / n if n else 0.0,
        false_by_effect=dict(sorted(false_by.items())), clean=sum(c.clean for c in cases),
        median_gain_pct=upper_median(gains), confusion=confusion, cases=cases)
