"""The diagnosis scoring rules (fastsim_panel.evaluation) on hand-made trips.

Expected values come from the rules' text (the table in the module docstring): thresholds are
inclusive at the must / may boundary ("mean HVAC >= 0.5 kW must", "0.2-0.5 kW may"), recall is
must-name effects named over must-name effects, false findings are counted per 100 trips, a clean
trip names every must-name effect, nothing false, and cuts |energy error| by >= 30 %.
"""

import json
from pathlib import Path

import pytest

from fastsim_panel.evaluation import (
    NONE_LABEL,
    CaseTruth,
    energy_error_gain_pct,
    heater_power_kw,
    payload_from_note,
    score_case,
    score_corpus,
    truth_from_channels,
)

CORPUS = Path(__file__).resolve().parent / "data" / "diagnosis_corpus"
COLD = {"cold_start", "air_density", "rolling_resistance"}


def truth(hvac=0.0, rng=0.0, net=0.0, kg=0.0, amb=20.0):
    return truth_from_channels(hvac, rng, net, kg, amb)


@pytest.mark.parametrize("hvac, must, may", [
    (0.5, True, False),     # exactly 0.5 kW: must
    (0.49, False, True),    # just below: may
    (0.2, False, True),     # exactly 0.2 kW: may
    (0.19, False, False),   # below 0.2 kW: a false finding if named
    (3.0, True, False),
])
def test_hvac_thresholds(hvac, must, may):
    t = truth(hvac=hvac)
    assert ("hvac_load" in t.must) is must
    assert ("hvac_load" in t.may) is may


@pytest.mark.parametrize("rng, net, must, may", [
    (40.0, 0.0, True, False),    # range exactly 40 m: must
    (39.9, 0.0, False, True),    # range 20-40 m: may
    (20.0, 0.0, False, True),
    (19.9, 0.0, False, False),
    (35.0, -30.0, True, False),  # net climb -30 m (magnitude 30): must though range < 40
    (35.0, 29.9, False, True),
    (10.0, 30.0, True, False),
])
def test_grade_thresholds(rng, net, must, may):
    t = truth(rng=rng, net=net)
    assert ("road_grade" in t.must) is must
    assert ("road_grade" in t.may) is may


@pytest.mark.parametrize("kg, must, may", [(100, True, False), (99, False, True), (60, False, True),
                                           (59, False, False), (0, False, False)])
def test_payload_thresholds(kg, must, may):
    t = truth(kg=kg)
    assert ("added_mass" in t.must) is must
    assert ("added_mass" in t.may) is may


def test_cold_effects_only_below_10_c_and_wind_neutral_always():
    assert COLD <= truth(amb=9.9).may
    assert not (COLD & truth(amb=10.0).may)
    assert not (COLD & truth_from_channels(0, 0, 0, 0, None).may)  # unknown ambient: no allowance
    for t in (truth(amb=9.9), truth(amb=25.0)):
        assert t.neutral == {"wind"}
        assert not (COLD & t.must)


def test_heater_power_larger_channel_and_stuck_sensor():
    # CAN 0.3 kW, LIN 450 W -> 0.45 kW (the larger)
    assert heater_power_kw(0.3, 450.0, 5.0) == pytest.approx((0.45, False))
    # TripA06-like: CAN reads 5.3 kW of a 5.7 kW mean battery power (> 60 %): stuck, counts as 0
    assert heater_power_kw(5.3, 0.0, 5.7) == (0.0, True)
    # exactly 60 % is not above 60 %
    assert heater_power_kw(0.6, None, 1.0) == pytest.approx((0.6, False))
    assert heater_power_kw(None, None, 2.0) == (0.0, False)


def test_payload_from_note():
    assert payload_from_note("+80 kg") == 80
    assert payload_from_note("+ 160 kg") == 160
    assert payload_from_note("FTMRoute (directly after previous trip)") == 0
    assert payload_from_note(None) == 0


def test_gain():
    assert energy_error_gain_pct(10.0, -4.0) == pytest.approx(60.0)
    assert energy_error_gain_pct(-10.0, -12.0) == pytest.approx(-20.0)
    assert energy_error_gain_pct(0.0, 1.0) == 0.0
    assert energy_error_gain_pct(None, 1.0) == 0.0


def test_score_case_hits_misses_false_and_clean():
    t = truth(hvac=1.0, rng=50.0, amb=5.0)  # must hvac + grade, cold effects may
    s = score_case(t, [{"effect": "hvac_load"}, {"effect": "rolling_resistance"}, {"effect": "wind"}], 20.0, 8.0)
    assert s.hits == ("hvac_load",) and s.misses == ("road_grade",) and s.false == ()
    assert not s.clean  # a must-name effect missed
    s = score_case(t, ["road_grade", "hvac_load", "added_mass"], 20.0, 2.0)
    assert s.false == ("added_mass",) and not s.clean
    s = score_case(t, ["road_grade", "hvac_load", "base_load", "powertrain_efficiency"], 20.0, 14.0)
    assert s.false == () and s.gain_pct == pytest.approx(30.0) and s.clean  # 30 % cut: exactly enough
    s = score_case(t, ["road_grade", "hvac_load"], 20.0, 14.2)
    assert not s.clean  # 29 % cut


def test_score_case_without_must_effects_is_clean_when_nothing_false():
    t = truth(hvac=0.1, amb=25.0)
    assert score_case(t, [], 5.0, 5.0).clean
    assert score_case(t, ["wind"], 5.0, 6.0).clean
    assert not score_case(t, ["hvac_load"], 5.0, 1.0).clean  # 0.1 kW: hvac_load is false


def test_score_corpus_figures_and_confusion():
    a = score_case(truth(hvac=1.0), ["hvac_load"], 30.0, 3.0, name="a")               # clean, gain 90
    b = score_case(truth(hvac=1.0, rng=60.0), ["rolling_resistance"], 20.0, 15.0, name="b")  # 2 misses, 1 false
    c = score_case(truth(rng=60.0), ["road_grade", "added_mass"], 10.0, 5.0, name="c")  # 1 false, gain 50
    d = score_case(truth(), [], 2.0, 2.0, name="d")                                   # no must: clean
    s = score_corpus([a, b, c, d])
    assert s.n_cases == 4
    assert (s.must_named, s.must_total) == (2, 4) and s.recall_pct == pytest.approx(50.0)
    assert s.recall_by_effect == {"hvac_load": (1, 2), "road_grade": (1, 2)}
    assert s.false_total == 2 and s.false_per_100 == pytest.approx(50.0)
    assert s.false_by_effect == {"added_mass": 1, "rolling_resistance": 1}
    assert s.clean == 2
    # gains over trips with a must-name effect: 90, 25, 50 -> median 50
    assert s.median_gain_pct == pytest.approx(50.0)
    assert s.confusion == {"hvac_load": {"hvac_load": 1, "rolling_resistance": 1},
                           "road_grade": {"rolling_resistance": 1, "road_grade": 1, "added_mass": 1},
                           NONE_LABEL: {NONE_LABEL: 1}}
    json.dumps(s.to_dict())  # plain JSON


def test_truth_json_roundtrip():
    t = truth(hvac=0.3, rng=45.0, kg=70, amb=5.0)
    assert CaseTruth.from_dict(json.loads(json.dumps(t.to_dict()))) == t


def _revised_truth(p: dict) -> CaseTruth:
    """The corpus's rules (its SOURCE.txt: the revised rules of the shared make_i3_cases.py), restated."""
    must, may = set(), set()
    hvac = p["mean_hvac_kw"]
    (must if hvac >= 0.5 else may if hvac >= 0.2 else set()).add("hvac_load")
    grade = p["grade_reference"]["road_grade"]  # judged by the accelerometer, stored with the case
    {"must": must, "allowed": may}.get(grade, set()).add("road_grade")
    if p["payload_kg"] >= 60:
        may.add("added_mass")
    if p["mean_ambient_c"] is not None and p["mean_ambient_c"] < 10:
        may |= {"cold_start", "air_density", "rolling_resistance"}
    return CaseTruth(frozenset(must), frozenset(may), frozenset({"wind"}))


def test_bundled_corpus_truth_follows_the_rules():
    # every bundled case's truth is what the corpus's rules give for its stored summary values
    cases = sorted(p for p in CORPUS.iterdir() if (p / "truth.json").is_file())
    assert len(cases) == 15
    for c in cases:
        d = json.loads((c / "truth.json").read_text())
        assert CaseTruth.from_dict(d) == _revised_truth(d["parameters"]), c.name
        head = (c / "recording.csv").read_text().splitlines()[0]
        assert head == "time_s,speed_mps,battery_power_kw", c.name
