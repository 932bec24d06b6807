"""The diagnosis's settings (:class:`DiagnosisSettings`): passed as data, and what the switches change.

- A setting given as a keyword is the same diagnosis as the settings object carrying it; an
  unknown option is an input error naming the known ones; the settings are frozen.
- Weak candidates left unrefined (``coarse_weak_candidates``) change no finding: a candidate's
  last fit whose held-out evidence cannot reach "possible" keeps the grid's point estimate
  (FitContext.coarse_above_sse): it saves engine runs, and must leave the findings, their
  parameters, the possible effects and every candidate's held-out evidence as they are with
  refinement on (the held-out scores are computed before any refinement).
"""

from pathlib import Path

import pytest

import fastsim_panel as fp
from fastsim_panel.diagnosis import DiagnosisSettings
from fastsim_panel.errors import InputError
from fastsim_panel.recordings import load_recording

CORPUS = Path(__file__).parent / "data" / "diagnosis_corpus"


@pytest.mark.parametrize("trip", ["TripB16", "TripA11"])  # three findings, a grade profile among them; a grade profile found
def test_coarse_weak_candidates_change_no_finding(trip, calibrated_vehicles):
    rec = load_recording(CORPUS / trip / "recording.csv", name=trip)
    veh = calibrated_vehicles["2014 BMW i3 60Ah"]
    coarse = fp.diagnose(rec, veh)
    fine = fp.diagnose(rec, veh, settings=DiagnosisSettings(coarse_weak_candidates=False))
    assert [(f.effect, f.parameters) for f in coarse.findings] == [(f.effect, f.parameters) for f in fine.findings]
    assert coarse.findings  # the trips have findings, so the comparison means something
    assert coarse.possible == fine.possible
    gains = [(r["step"], r["effect"], r["heldout_loglik_gain"]) for r in coarse.candidates]
    assert gains == [(r["step"], r["effect"], r["heldout_loglik_gain"]) for r in fine.candidates]
    # and some candidate was indeed left coarse (its row differs only in the unrefined fit)
    assert any(a != b for a, b in zip(coarse.candidates, fine.candidates, strict=True))


def test_an_option_is_a_settings_field(calibrated_vehicles):
    rec = load_recording(CORPUS / "TripA03" / "recording.csv", name="TripA03")
    veh = calibrated_vehicles["2014 BMW i3 60Ah"]
    strict = DiagnosisSettings(min_evidence=1e9)  # nothing can be found
    by_object = fp.diagnose(rec, veh, settings=strict)
    by_keyword = fp.diagnose(rec, veh, min_evidence=1e9)
    assert by_object.effects == by_keyword.effects == []
    assert by_object.to_dict() == by_keyword.to_dict()
    assert fp.diagnose(rec, veh).effects  # the trip has a finding with the defaults


def test_unknown_option_names_the_settings():
    with pytest.raises(InputError, match="unknown diagnosis option.*min_gain.*min_evidence"):
        DiagnosisSettings().with_options(min_gain=0.08)


def test_settings_are_frozen():
    import dataclasses

    with pytest.raises(dataclasses.FrozenInstanceError):
        DiagnosisSettings().min_evidence = 1.0
