"""Weak candidates left unrefined (DiagnosisSettings.coarse_weak_candidates) change no finding.

A candidate's last fit whose held-out evidence cannot reach "possible" keeps the grid's point
estimate (FitContext.coarse_above_sse): it saves engine runs, and must leave the findings, their
parameters, the possible effects and every candidate's held-out evidence as they are with
refinement on (the held-out scores are computed before any refinement).
"""

from pathlib import Path

import pytest

import fastsim_panel as fp
from fastsim_panel.diagnosis import DiagnosisSettings
from fastsim_panel.recordings import load_recording

CORPUS = Path(__file__).parent / "data" / "diagnosis_corpus"


@pytest.mark.parametrize("trip", ["TripB22", "TripA11"])  # three findings; a grade profile found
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
