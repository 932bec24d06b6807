"""The diagnosis in an engineer's words: confidence, energy, the interval rule, the remaining mismatch.

Synthetic recordings come from tests/synthetic (an implementation independent of the engine,
used as ``simulate_fn`` here so that model error is absent); the expected values are the
generator's settings, the Kass & Raftery (1995) evidence scale and closed-form least squares.
"""

import numpy as np
import pytest
from synthetic import cases as C
from synthetic import model as M
from synthetic.standin import make_simulate

from fastsim_panel.diagnosis import DiagnosisSettings, diagnose, registry, search
from fastsim_panel.diagnosis.explain import confidence, null_in_interval, residual_scaling
from fastsim_panel.diagnosis.prepare import _context
from fastsim_panel.diagnosis.vehicle_level import VehicleFit, vehicle_findings
from fastsim_panel.recordings import load_recording
from fastsim_panel.vehicle import Powertrain, Vehicle


def _bev():
    sv = M.SMALL_BEV
    return sv, Vehicle(name=sv.name, powertrain=Powertrain.BEV, fc_max_power_kw=0.0)


def _hvac_case(tmp_path):
    sv, veh = _bev()
    rec = load_recording(C.make_case(sv, ("hvac_load",), 7).write_csv(tmp_path))
    return rec, veh, make_simulate(sv)


def test_confidence_words_follow_kass_raftery():
    s = DiagnosisSettings()
    # Kass & Raftery (1995) on the natural-log scale: 1 positive, 3 strong, 5 very strong
    assert [confidence(g, s) for g in (0.5, 1.0, 2.9, 3.0, 4.9, 5.0, 80.0)] == [
        "not worth more than a bare mention", "positive", "positive", "strong", "strong", "very strong",
        "very strong"]
    assert confidence(4.0, DiagnosisSettings(min_evidence=4.5)) == "positive"  # the thresholds are the settings'


def test_null_in_interval_names_parameter_and_null():
    hvac = registry.get("hvac_load")
    assert null_in_interval(hvac, {"aux_kw": [0.2, 0.9]}) == ""
    why = null_in_interval(hvac, {"aux_kw": [-0.16, 0.85]})
    assert "aux_kw" in why and "includes 0" in why
    rr = registry.get("rolling_resistance")  # no effect is a factor of 1
    assert null_in_interval(rr, {"rolling_resistance_factor": [0.9, 1.3]})
    assert null_in_interval(rr, {"rolling_resistance_factor": [1.1, 1.3]}) == ""


def _vfit(interval):
    return VehicleFit(scale_name="mc_eff_scale", scale=1.0, scale_interval=[0.99, 1.01], scale_evidence=0.0,
                      scale_at_edge=False, base_load_kw=0.35, base_load_interval=interval, base_load_evidence=12.0,
                      offsets_kw=[0.0, 0.0],
                      terms={"base_load": {"value": 0.35, "interval": list(interval), "evidence": 12.0, "null": 0.0,
                                           "kept": True, "at_bound": False}})


def test_vehicle_level_finding_needs_an_interval_excluding_zero():
    veh = Vehicle(name="v", powertrain=Powertrain.BEV, fc_max_power_kw=0.0)
    found, possible = vehicle_findings(veh, _vfit([-0.16, 0.85]), 3.0, 1.0, 3)
    # the case: strong evidence, but an interval of -0.16 to 0.85 kW includes no base load
    assert [f[0] for f in found] == []
    assert [p["effect"] for p in possible] == ["base_load"]
    assert "includes 0" in possible[0]["note"]
    found, _ = vehicle_findings(veh, _vfit([0.1, 0.6]), 3.0, 1.0, 3)
    assert [f[0] for f in found] == ["base_load"]


def test_trip_finding_whose_interval_includes_null_is_only_possible(tmp_path, monkeypatch):
    rec, veh, sim = _hvac_case(tmp_path)
    rep = diagnose(rec, veh, simulate_fn=sim)
    assert rep.effects[:1] == ["hvac_load"]
    lo, hi = rep.findings[0].interval["aux_kw"]
    assert lo > 0.0
    # the same case with every fold interval widened to reach the null: the accept step must
    # demote the strong candidate to possible, with the reason
    real = search.parameter_interval

    def widened(fit, z=1.96):
        return {k: [min(a, -0.1), b] for k, (a, b) in real(fit, z).items()}
    monkeypatch.setattr(search, "parameter_interval", widened)
    rep2 = diagnose(rec, veh, simulate_fn=sim)
    assert "hvac_load" not in rep2.effects
    demoted = [p for p in rep2.possible if p["effect"] == "hvac_load"]
    assert demoted and "includes 0" in demoted[0]["note"] and demoted[0]["confidence"] in ("strong", "very strong")
    assert all(f.interval.get(k, [1, 1])[0] > 0 or f.interval.get(k, [-1, -1])[1] < 0
               for f in rep2.findings for k in f.interval if registry.get(f.effect).null_of(k) == 0.0)


def test_finding_energy_and_summary(tmp_path):
    rec, veh, sim = _hvac_case(tmp_path)
    rep = diagnose(rec, veh, simulate_fn=sim)
    f = rep.findings[0]
    valid_s = int(np.sum(np.asarray(rep.measured_kw) != np.asarray(rep.baseline_kw)))
    # the generator's 1.8 kW load over the seconds compared, at the battery; +-10 %: the fitted
    # load's tolerance on this drive (tests/test_diagnose_search.py)
    assert f.energy_kwh == pytest.approx(1.8 * valid_s / 3600.0, rel=0.10)
    assert f.energy_pct == pytest.approx(100 * f.energy_kwh / rep.trip_energy_kwh, rel=1e-3)
    d = rep.to_dict()
    assert d["summary"].startswith("left out: HVAC") or d["summary"].startswith("left out: ")
    assert "kWh" in d["summary"] and "confidence" in d["summary"]
    assert d["findings"][0]["confidence"] in ("strong", "very strong")
    assert set(d["legend"]["status"]) == {"found", "possible", "unexplained"}
    assert d["channels"]["used"].keys() >= {"speed_mps", "battery_power_kw"}
    assert d["remaining_scales_with"]["terms"]


def test_residual_scaling_recovers_the_generating_term():
    t = np.arange(3000.0)
    v = np.clip(14.0 + 12.0 * np.sin(t / 130.0), 0.0, None)
    rng = np.random.default_rng(5)
    noise = rng.normal(0.0, 0.4, len(t))
    aero = 3e-4 * v ** 3  # a missing aerodynamic power [kW]
    out = residual_scaling(t, v, aero + noise)
    assert out["dominant"] == "v3"
    coef = {x["name"]: x["coefficient"] for x in out["terms"]}
    assert coef["v3"] == pytest.approx(3e-4, rel=0.05)  # 0.4 kW white noise over 3000 s
    assert out["residual_kwh"] == pytest.approx(float(np.sum(aero + noise)) / 3600, abs=1e-3)
    load = residual_scaling(t, v, 1.2 + noise)
    assert load["dominant"] == "time"
    assert {x["name"]: x["coefficient"] for x in load["terms"]}["time"] == pytest.approx(1.2, abs=0.05)
    assert residual_scaling(t, v, noise - noise.mean())["dominant"] is None


def test_sensor_delay_in_positive_words():
    from fastsim_panel.diagnosis.explain import lag_text

    assert lag_text(1) == "measurement lags the model by 1 s, aligned"
    assert lag_text(-1) == "measurement leads the model by 1 s, aligned"
    assert "no delay" in lag_text(0)


@pytest.mark.slow
def test_recorded_elevation_is_not_a_missing_grade(calibrated_vehicles, i3_recordings):
    rec = load_recording(i3_recordings / "TripA06.csv")  # 99 m of recorded elevation
    assert np.ptp(rec.channels["elevation_m"]) > 50
    rep = diagnose(rec, calibrated_vehicles["2014 BMW i3 60Ah"])
    assert "road_grade" not in rep.effects
    assert "road_grade" not in [p["effect"] for p in rep.possible]
    assert "elevation_m" in rep.channels["used"]
    assert "road_grade" in rep.context["known"]
    # the elevation hidden, the grade is searched again
    _, info, _ = _context(rec.without("elevation_m"), None, None, None)
    assert "road_grade" not in info["excluded_effects"]
