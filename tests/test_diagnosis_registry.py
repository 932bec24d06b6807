"""An effect registered in one place reaches the search, the JSON, the dashboard's table and the scorer.

A toy effect (a constant auxiliary load under another name, written here and nowhere else in the
package) is registered for the duration of the test; the recording is the engine's own simulation
of the BMW i3 on UDDS with 2 kW of auxiliary load added and 0.2 kW of Gaussian noise, so the toy
effect is the missing physics by construction.
"""

import json

import numpy as np
import pandas as pd
import pytest

from fastsim_panel import load_cycle
from fastsim_panel.calibration import find_vehicle
from fastsim_panel.dashboard.state.diagnose import effect_regressor, findings_frame
from fastsim_panel.diagnosis import diagnose, registry
from fastsim_panel.diagnosis.effects.base import ScalarEffect
from fastsim_panel.diagnosis.report import to_json_text
from fastsim_panel.engine import simulate
from fastsim_panel.evaluation import score_case, truth_from_channels
from fastsim_panel.recordings import load_recording

LOAD_KW = 2.0


class ToyLoad(ScalarEffect):
    """A constant auxiliary load named ``toy_load``; must be named on a trip with more than 1 kW of HVAC."""

    name = "toy_load"
    label = "toy load"
    signature = "constant offset (a test effect)"
    param = "aux_kw"
    unit = "kW"
    grid = (0.0, 0.5, 1.0, 1.5, 2.5, 3.5, 5.0)
    physical = (0.0, 5.0)

    def plausible(self, fit, ctx=None, residual_kw=None):
        return True, "toy: no signature check"

    def explain(self, fit, ctx, residual_kw):
        return f"left out: a toy load of {fit.parameters['aux_kw']:.2f} kW"

    def truth(self, trip):
        return "must" if (trip.mean_hvac_kw or 0.0) > 1.0 else None


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    veh = find_vehicle("2014 BMW i3 60Ah")
    cyc = load_cycle("udds")
    truth_kw = np.asarray(simulate(veh, cyc, aux_kw=LOAD_KW).ess_kw, float)
    rng = np.random.default_rng(3)
    path = tmp_path_factory.mktemp("toy") / "toy.csv"
    pd.DataFrame({"time_s": np.asarray(cyc.time_s, float), "speed_mps": np.asarray(cyc.speed_mps, float),
                  "battery_power_kw": truth_kw + rng.normal(0.0, 0.2, len(truth_kw))}).to_csv(path, index=False)
    return load_recording(path), veh


def test_a_registered_effect_is_found_reported_tabled_and_scored(recording):
    rec, veh = recording
    with registry.registered_while(ToyLoad()):
        assert "toy_load" in registry.names()
        rep = diagnose(rec, veh, effects=["toy_load"])
        assert rep.effects == ["toy_load"]
        # the generating load, within the noise and the grid's refinement (5 % of 2 kW)
        assert rep.findings[0].parameters["aux_kw"] == pytest.approx(LOAD_KW, rel=0.05)
        assert rep.findings[0].evidence["signature"] == "constant offset (a test effect)"
        doc = json.loads(to_json_text(rep))
        assert [f["effect"] for f in doc["findings"]] == ["toy_load"]
        assert "toy_load" in {c["effect"] for c in doc["candidates"]}
        table = findings_frame(rep)
        assert table["effect"].tolist() == ["toy_load"]
        x, mask, label = effect_regressor("toy_load", rep.time_s, np.asarray(rec.speed_mps, float), {}, 1000.0)
        assert label == "time [s]" and mask.all()  # the protocol's default regressor
        truth = truth_from_channels(2.0, 0.0, 0.0, 0.0, 20.0)
        assert "toy_load" in truth.must
        score = score_case(truth, doc["findings"], rep.baseline["energy_error_pct"], rep.final["energy_error_pct"])
        assert "toy_load" not in score.misses and "toy_load" not in score.false
    assert "toy_load" not in registry.names()


def test_unregistered_effect_is_an_unknown_option(recording):
    from fastsim_panel.errors import InputError

    rec, veh = recording
    with pytest.raises(InputError, match="unknown effect"):
        diagnose(rec, veh, effects=["toy_load"])


def test_registry_refuses_a_second_effect_of_the_same_name():
    with pytest.raises(ValueError, match="registered already"):
        registry.register(type("Again", (ScalarEffect,), {"name": "hvac_load"})())


def test_registry_lists_are_built_from_the_effects():
    # the context exclusions and "no effect" conditions every module declares (effects/<name>.py)
    assert set(registry.excluded_in("dyno")) == {"road_grade", "wind", "air_density", "hvac_load"}
    assert registry.excluded_in("road") == []
    assert registry.neutral_conditions() == {"added_mass_kg": 0.0, "headwind_mps": 0.0, "aux_kw": 0.0,
                                             "rolling_resistance_factor": 1.0}
