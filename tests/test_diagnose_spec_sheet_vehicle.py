"""The vehicle's own error first, on a vehicle built from a spec sheet (issue #24).

The 15 BMW i3 trips of the diagnosis corpus (development set, in-sample) diagnosed together with
the i3 as a user would build it from its published figures (``benchmarks/diagnosis_datasets.py``,
``i3_spec_vehicle``: the bundled Chevrolet Spark EV row with the i3's mass, drag, motor, battery and
tyres; its accessory load stays the Spark's 0.25 kW).

Independent expected values:

* the truth.json of each trip (the removed heater, AC and accelerometer channels, the corpus's
  revised rules): the effects a trip must name, may name, or must not;
* the base load: on the trips whose recorded heater + AC power averages below 0.1 kW (A22, A30),
  the measured battery power while stopped, less that recorded climate power, is the car's own
  standstill draw; the corrected accessory power must be within 0.1 kW of it (the climate power
  is a trip mean, not a standstill mean: the heater's cycling moves it by about that much).
"""

import json
import sys
from pathlib import Path

import numpy as np
import pytest

import fastsim_panel as fp
from fastsim_panel.diagnosis.vehicle_level import TripData, standstill_draws

ROOT = Path(__file__).resolve().parents[1]
CORPUS = ROOT / "tests" / "data" / "diagnosis_corpus"
#: neither a must nor a may: effects the scorer does not count either way (a headwind is neutral)
NEUTRAL = {"wind", "powertrain_efficiency", "base_load"}


def _spec_vehicle():
    sys.path.insert(0, str(ROOT / "benchmarks"))
    try:
        import diagnosis_datasets as bench
    finally:
        sys.path.remove(str(ROOT / "benchmarks"))
    return bench.i3_spec_vehicle()


@pytest.fixture(scope="module")
def together():
    cases = sorted(p for p in CORPUS.iterdir() if (p / "truth.json").is_file())
    truths = {c.name: json.loads((c / "truth.json").read_text()) for c in cases}
    recs = [fp.load_recording(c / "recording.csv") for c in cases]
    vehicle = _spec_vehicle()
    return fp.diagnose(recs, vehicle), vehicle, truths, recs


@pytest.mark.slow
def test_spec_sheet_i3_names_its_own_error_and_invents_no_trip_effect(together):
    rep, vehicle, truths, recs = together
    assert rep.findings and all(f.level == "vehicle" for f in rep.findings)
    names = list(truths)
    must = named = 0
    for name, trip in zip(names, rep.reports, strict=True):
        t = truths[name]
        ok = set(t["effects"]) | set(t.get("allowed", [])) | set(t.get("neutral", [])) | NEUTRAL
        assert not set(trip.effects) - ok, (name, trip.effects)
        must += len(t["effects"])
        named += len(set(t["effects"]) & set(trip.effects))
    assert named / must >= 0.85, (named, must)


@pytest.mark.slow
def test_spec_sheet_i3_base_load_is_its_standstill_draw(together):
    rep, vehicle, truths, recs = together
    base = {f.effect: f for f in rep.findings}["base_load"]
    aux_kw = base.parameters["aux_power_kw"]
    assert aux_kw > vehicle.aux_power_kw
    quiet = [i for i, t in enumerate(truths.values()) if t["parameters"]["mean_hvac_kw"] < 0.1]
    assert len(quiet) >= 2
    for i in quiet:
        rec = recs[i]
        v = np.asarray(rec.speed_mps, float)
        p = np.asarray(rec.channels["battery_power_kw"], float)
        # stopped for 5 s either side: the sensor's smear of a stop's braking is over
        stopped = np.array([np.all(v[max(k - 5, 0):k + 6] < 0.1) for k in range(len(v))]) & np.isfinite(p)
        own_kw = float(np.mean(p[stopped])) - list(truths.values())[i]["parameters"]["mean_hvac_kw"]
        assert aux_kw == pytest.approx(own_kw, abs=0.1)


def _trip(speed, measured):
    n = len(speed)
    return TripData("t", fp.Cycle(name="t", time_s=np.arange(n, dtype=float), speed_mps=np.asarray(speed, float)),
                    np.asarray(measured, float), np.ones(n, bool), 0.0, "ess_kw", {}, np.arange(n) % 5, 50.0)


def test_standstill_draw_is_the_floor_of_the_recordings_and_needs_a_scale_free_standstill():
    n = 400
    speed = np.where(np.arange(n) < 200, 0.0, 10.0)
    sim = np.where(speed > 0, 8.0, 0.3)
    cols = [np.column_stack([np.ones(n), np.zeros(n), np.zeros(n), np.zeros(n)])] * 2
    trips = [_trip(speed, sim + np.where(speed > 0, 0.0, 0.4)), _trip(speed, sim + np.where(speed > 0, 0.0, 0.1))]
    motor_off = [[sim, sim], [sim, sim]]  # preds[g][i]: the map scale changes nothing at standstill
    got = standstill_draws(trips, motor_off, cols)
    assert got.floor([t.valid for t in trips]) == pytest.approx(0.1)
    idling = [[sim, sim], [sim * 1.2, sim * 1.2]]  # an idling engine's fuel follows its map
    assert standstill_draws(trips, idling, cols) is None
