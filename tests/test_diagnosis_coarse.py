"""Coarse logs brought to 1 s by interpolation (a LeafSpy log, every 5-7 s): the diagnosis knows the
source rate, scores windows of several rows, counts its evidence in rows and searches no effect whose
evidence is per-second acceleration (diagnosis.gaps.interpolated_step_s, diagnosis.prepare.coarse_log,
diagnosis.evidence.effective_n).

The coarse recordings are synthetic (tests/synthetic: a model independent of the engine) sampled at
rows 6 s apart (or 5-7 s apart at random) and interpolated back to 1 s, as the recordings reader
does with a coarse log: their source step and concealed effects are known by construction.
"""

import numpy as np
import pandas as pd
import pytest
from synthetic import cases as C
from synthetic import model as M
from synthetic.standin import make_simulate

from fastsim_panel.diagnosis import diagnose
from fastsim_panel.diagnosis.evidence import effective_n
from fastsim_panel.diagnosis.gaps import interpolated_step_s
from fastsim_panel.diagnosis.grade import ProfileDesign, constant_grade_of, credit_net_climb
from fastsim_panel.diagnosis.prepare import source_step_s
from fastsim_panel.recordings import load_recording
from fastsim_panel.vehicle import Powertrain, Vehicle

LOGGERS = __import__("pathlib").Path(__file__).parent / "data" / "recordings" / "loggers"


def _coarse(frame: pd.DataFrame, rows_s: np.ndarray) -> pd.DataFrame:
    """``frame`` read at the rows ``rows_s`` [s] and interpolated back to its 1 s grid (4 decimals, as
    the LeafSpy case files are written)."""
    t = frame["time_s"].to_numpy(float)
    rows_s = rows_s[rows_s <= t[-1]]
    out = {"time_s": t}
    for col in frame.columns[1:]:
        at_rows = np.interp(rows_s, t, frame[col].to_numpy(float))
        out[col] = np.round(np.interp(t, rows_s, at_rows), 4)
    return pd.DataFrame(out)


def _irregular_rows(n: int, seed: int = 1) -> np.ndarray:
    return np.cumsum(np.r_[0.0, np.random.default_rng(seed).uniform(5.0, 7.0, n // 5)])


def _diagnose(frame: pd.DataFrame, path, **options):
    sv = M.SMALL_BEV
    frame.to_csv(path, index=False)
    veh = Vehicle(name=sv.name, powertrain=Powertrain.BEV, fc_max_power_kw=0.0, wheel_rr_coef=sv.rr_coef)
    # the oracle model (tests/synthetic/standin.py) and a vehicle taken as calibrated: the search alone
    return diagnose(load_recording(path), veh, simulate_fn=make_simulate(sv), vehicle_calibrated=True, **options)


def test_source_step_inferred_from_straight_lines():
    frame = C.make_case(M.SMALL_BEV, (), seed=7).frame
    v, p = frame["speed_mps"].to_numpy(), frame["battery_power_kw"].to_numpy()
    assert interpolated_step_s(v, p) == 1.0  # the 1 s synthetic drive itself
    six = _coarse(frame, np.arange(0.0, len(frame), 6.0))
    assert interpolated_step_s(six["speed_mps"], six["battery_power_kw"]) == 6.0
    odd = _coarse(frame, _irregular_rows(len(frame)))
    # rows 5-7 s apart, between whole seconds: the median spacing lies in that range
    assert 5.0 <= interpolated_step_s(odd["speed_mps"], odd["battery_power_kw"]) <= 7.0


def test_steady_cruise_is_not_a_coarse_log():
    # a simulated cruise at constant speed is straight without being interpolated: 1 s
    rng = np.random.default_rng(0)
    v = np.r_[np.linspace(0, 25, 60), np.full(1200, 25.0), np.linspace(25, 0, 60)]
    p = np.round(12.0 + rng.normal(0, 0.4, len(v)) * (v < 24.9), 3)
    assert interpolated_step_s(np.round(v, 3), p) == 1.0


def test_leafspy_file_read_directly_knows_its_step():
    rec = load_recording(LOGGERS / "leafspy_layout_sample.csv", drive=1)
    step, source = source_step_s(rec, rec.speed_mps, rec.channels["battery_power_kw"])
    assert source == "file" and step == pytest.approx(rec.source_step_s) and step > 1.5


def test_effective_n_counts_rows_not_interpolated_seconds():
    """White noise at rows 6 s apart, interpolated to 1 s: the independent 18 s windows are n / 18
    (each row is an independent sample; a window of 18 s holds 3 of them).  Counted per second, the
    interpolation's lag-1 correlation (about 0.9) makes it several times fewer."""
    n, window = 6000, 18
    rng = np.random.default_rng(4)
    rows = np.arange(0.0, n, 6.0)
    r = np.interp(np.arange(n, dtype=float), rows, rng.normal(0.0, 1.0, len(rows)))
    valid = np.ones(n, bool)
    want = n / window
    # tolerance: the AR(1) estimate of 1000 rows has a standard error of about 3 % (phi ~ 0); 25 %
    # leaves room for the slight negative correlation the moving mean leaves in the fast part
    assert effective_n(r, valid, window, step_s=6.0) == pytest.approx(want, rel=0.25)
    assert effective_n(r, valid, window) < 0.3 * want
    white = rng.normal(0.0, 1.0, n)  # a 1 s recording: step 1 counts seconds as before
    assert effective_n(white, valid, window) == pytest.approx(want, rel=0.25)


def test_coarse_log_context_and_no_acceleration_effect(tmp_path):
    frame = C.make_case(M.SMALL_BEV, (), seed=7).frame
    rep = _diagnose(_coarse(frame, np.arange(0.0, len(frame), 6.0)), tmp_path / "control.csv")
    cl = rep.context["coarse_log"]
    assert cl["source_step_s"] == 6.0 and cl["step_from"] == "inferred" and cl["score_window_s"] == 18
    assert "6 s" in cl["note"] and "not seen" in cl["note"]
    assert "added_mass" in rep.context["excluded_effects"] and "added_mass" in rep.context["known"]
    assert not any(c["effect"] == "added_mass" for c in rep.candidates)
    assert rep.effects == []  # the interpolation invents nothing in a recording without an effect
    # the synthetic sensor lags 2 s (tests/synthetic/model.add_sensor): seen at 1 s, not between 6 s rows
    assert (rep.lag_s, rep.sensor_tau_s) == (0, 0.0)
    one_s = _diagnose(frame, tmp_path / "control_1s.csv")
    assert "coarse_log" not in one_s.context  # a 1 s recording keeps the 1 s path
    assert one_s.lag_s == 2


@pytest.mark.parametrize("rows", ["regular", "irregular"])
def test_grade_found_blind_on_a_coarse_log(tmp_path, rows):
    """The rolling-hills road (tests/synthetic/cases.py, grades up to about 5 %) read every 6 s
    (or 5-7 s): road_grade named from speed and battery power alone, and nothing else."""
    frame = C.make_case(M.SMALL_BEV, ("road_grade",), seed=7).frame
    at = np.arange(0.0, len(frame), 6.0) if rows == "regular" else _irregular_rows(len(frame))
    rep = _diagnose(_coarse(frame, at), tmp_path / "hills.csv")
    assert rep.effects == ["road_grade"]


def test_steady_climb_steeper_than_tyres_is_a_grade(tmp_path):
    """A steady 3 % climb over the HWFET (495 m), read every 6 s: its power ~ m g v is that of a
    rolling resistance 4.5 times the car's, beyond the 0.6-2.2 the rolling_resistance effect
    searches, so the net climb is credited and road_grade named with about that climb (10 %: the
    profile's smoothness and noise); scored on the profile's shape alone it is not."""
    sv = M.SMALL_BEV
    v = C.load_speed("hwfet")
    dist = np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]))])
    fx = M.Effects(elevation_m=100.0 + 0.03 * dist)
    meas = M.add_sensor(M.source_power_kw(sv, v, fx), np.random.default_rng(3))
    frame = pd.DataFrame({"time_s": np.arange(len(v), dtype=float), "speed_mps": v, "battery_power_kw": meas})
    frame = _coarse(frame, np.arange(0.0, len(v), 6.0))
    rep = _diagnose(frame, tmp_path / "climb.csv")
    assert rep.effects == ["road_grade"]
    assert rep.findings[0].parameters["net_elevation_change_m"] == pytest.approx(0.03 * dist[-1], rel=0.10)
    shape_only = _diagnose(frame, tmp_path / "climb2.csv", coarse_grade_net_climb_beyond_rr=None)
    assert "road_grade" not in shape_only.effects


def test_constant_grade_recovered_and_credited_beyond_the_tyres():
    n = 400
    rng = np.random.default_rng(2)
    a = rng.uniform(5.0, 30.0, n)
    sens = rng.uniform(0.8, 1.2, n)
    e = np.exp(-np.arange(n) / 150.0)[:, None]
    seg = np.repeat(np.arange(4), n // 4)
    design = ProfileDesign(a, sens, sens, seg, 4, 1.0, 0.15, extra_kw=e)
    nuis = 0.3 + 0.04 * a * sens + 0.7 * e[:, 0]
    assert constant_grade_of(design, sens, nuis) == pytest.approx(0.04, abs=1e-9)
    g = np.array([0.01, -0.01, 0.02, -0.02])
    (g_new, _, _), = credit_net_climb(design, [(g, sens, nuis)], -0.003, 0.0096)
    np.testing.assert_allclose(g_new, g + (0.04 - 0.0096))
    (g_in, _, _), = credit_net_climb(design, [(g, sens, 0.3 + 0.005 * a * sens)], -0.003, 0.0096)
    np.testing.assert_array_equal(g_in, g)  # within what the tyres can give: the shape alone


def test_recording_left_out_of_the_vehicle_fit_changes_nothing():
    """A recording with ``in_fit`` cleared (a coarse log a road grade dominates) adds nothing to the
    shared vehicle-level fit: the same scale, terms and evidence as without it (to rounding), while
    its own figures are still reported."""
    from pathlib import Path

    from fastsim_panel.calibration import find_vehicle
    from fastsim_panel.diagnosis.prepare import prepare_trip, simulate_many_fn
    from fastsim_panel.diagnosis.settings import DEFAULT_SETTINGS
    from fastsim_panel.diagnosis.vehicle_level import fit_vehicle_level

    corpus = Path(__file__).parent / "data" / "diagnosis_corpus"
    veh = find_vehicle("2014 BMW i3 60Ah", None)
    trips = [prepare_trip(load_recording(corpus / n / "recording.csv"), veh, DEFAULT_SETTINGS).trip_data()
             for n in ("TripA01", "TripA22", "TripB05")]
    many = simulate_many_fn(None)
    two = fit_vehicle_level(veh, trips[:2], many, min_evidence=3.0)
    trips[2].in_fit = False
    three = fit_vehicle_level(veh, trips, many, min_evidence=3.0)
    assert three.scale == pytest.approx(two.scale, abs=1e-3)
    assert three.base_load_kw == pytest.approx(two.base_load_kw, abs=1e-3)
    assert three.total_evidence == pytest.approx(two.total_evidence, abs=0.02)
    assert len(three.per_trip) == 3 and three.per_trip[2]["vehicle_loglik_gain"] == 0.0


def test_cli_says_what_the_coarse_rate_prevents(tmp_path, capsys):
    from fastsim_panel.cli import main

    frame = C.make_case(M.SMALL_BEV, (), seed=7).frame
    path = tmp_path / "coarse.csv"
    _coarse(frame, np.arange(0.0, len(frame), 6.0)).to_csv(path, index=False)
    assert main(["diagnose", str(path), "--vehicle", "2016 Leaf 24 kWh"]) == 0
    out = capsys.readouterr().out
    assert "coarse log: a log sampled every 6 s (inferred from the straight lines between its rows)" in out
    assert "not searched: added_mass" in out


def test_vehicle_fit_of_coarse_logs_fits_no_mass(tmp_path):
    """The shared fit's vehicle_mass term is the response to inertia: coarse logs, whose
    accelerations are the interpolation's, carry no evidence of it (left out with only such
    recordings); the same drives at 1 s fit it."""
    from fastsim_panel.calibration import find_vehicle
    from fastsim_panel.diagnosis.prepare import prepare_trip, simulate_many_fn
    from fastsim_panel.diagnosis.settings import DEFAULT_SETTINGS
    from fastsim_panel.diagnosis.vehicle_level import fit_vehicle_level

    veh = find_vehicle("2016 Leaf 24 kWh", None)
    frames = [C.make_case(M.SMALL_BEV, fx, seed=s).frame for fx, s in (((), 7), (("hvac_load",), 8))]

    def trips(coarse):
        out = []
        for k, fr in enumerate(frames):
            path = tmp_path / f"d{k}{coarse}.csv"
            (_coarse(fr, np.arange(0.0, len(fr), 6.0)) if coarse else fr).to_csv(path, index=False)
            out.append(prepare_trip(load_recording(path), veh, DEFAULT_SETTINGS).trip_data())
        return out

    coarse = fit_vehicle_level(veh, trips(True), simulate_many_fn(None), min_evidence=3.0)
    fine = fit_vehicle_level(veh, trips(False), simulate_many_fn(None), min_evidence=3.0)
    assert "vehicle_mass" not in coarse.terms and "vehicle_mass" in fine.terms
