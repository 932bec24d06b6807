"""Road-grade fits of the diagnosis (fastsim_panel/diagnosis/grade.py and ``RoadGrade``).

Two kinds of checks:

* the linear profile fit on residuals built from a known grade profile, offset and cabin warm-up
  (the truth is the generating profile, not this code);
* whole diagnoses of recordings simulated by the engine itself (the bundled calibrated
  ``2014 BMW i3 60Ah`` on UDDS + HWFET) with a known elevation profile passed as the engine's
  ``grade`` condition and a heater warm-up ``aux_kw(t) = 1 + 4 exp(-t / 200 s)`` kW, plus
  measurement noise (3 % + 0.25 kW).  A flat trip with the warm-up must not get a grade: before
  the warm-up was a nuisance term of the profile fit, the decaying heater power was taken for a
  climb (the diagnosis named road_grade there on every seed).
"""

import numpy as np
import pytest
from synthetic import cases as C
from synthetic import model as M

from fastsim_panel.calibration import find_vehicle
from fastsim_panel.compare import moving_mean
from fastsim_panel.cycle import Cycle
from fastsim_panel.diagnosis import DiagnosisSettings, diagnose
from fastsim_panel.diagnosis.grade import (
    ProfileDesign,
    choose_warmup,
    segments_of,
    solve_profile,
    warmup_column,
)
from fastsim_panel.engine import simulate
from fastsim_panel.recordings import load_recording

G_MPS2 = 9.81
MASS_KG = 1400.0


def _trace():
    v = C.drive_speed_mps()
    t = np.arange(len(v), dtype=float)
    dist = np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]))])
    return t, v, dist


def _dense_solution(r, cols, seg, n_seg, extra, smooth):
    """The same ridge problem as solve_profile (zero_mean=False), by a dense augmented lstsq."""
    n = len(r)
    x = np.zeros((n, n_seg))
    x[np.arange(n), seg] = cols
    x = np.column_stack([x, np.ones(n), extra])
    scale = float(np.mean(cols ** 2))
    lam = smooth * scale * max(n / n_seg, 1.0) * 0.05
    d = np.diff(np.eye(n_seg), axis=0)
    pen = np.zeros((n_seg - 1 + n_seg, x.shape[1]))
    pen[: n_seg - 1, :n_seg] = np.sqrt(lam) * d
    pen[n_seg - 1:, :n_seg] = np.sqrt(1e-6 * scale) * np.eye(n_seg)
    sol = np.linalg.lstsq(np.vstack([x, pen]), np.concatenate([r, np.zeros(len(pen))]), rcond=None)[0]
    return sol[:n_seg]


def test_profile_fit_matches_the_dense_least_squares():
    t, v, dist = _trace()
    seg, n_seg = segments_of(dist, 400.0)
    rng = np.random.default_rng(5)
    cols = MASS_KG * G_MPS2 * v / 1000.0
    r = rng.normal(0.0, 2.0, len(t))
    extra = warmup_column(t, 300.0)
    g, _ = solve_profile(r, cols, seg, n_seg, np.ones(len(t), bool), 1.0, 1.0, zero_mean=False, extra_kw=extra)
    # the bincount normal equations and the dense design are the same problem: equal to rounding
    np.testing.assert_allclose(g, _dense_solution(r, cols, seg, n_seg, extra, 1.0), atol=1e-9)


def test_masked_profile_matches_the_dense_least_squares_on_the_seconds_kept():
    t, v, dist = _trace()
    seg, n_seg = segments_of(dist, 400.0)
    rng = np.random.default_rng(7)
    cols = MASS_KG * G_MPS2 * v / 1000.0
    r = rng.normal(0.0, 2.0, len(t))
    extra = warmup_column(t, 120.0)
    mask = rng.random(len(t)) > 0.3
    g, _ = solve_profile(r, cols, seg, n_seg, mask, 1.0, 1.0, zero_mean=False, extra_kw=extra)
    # the masked seconds are left out of the problem: the dense design of the kept seconds only
    np.testing.assert_allclose(g, _dense_solution(r[mask], cols[mask], seg[mask], n_seg, extra[mask], 1.0),
                               atol=1e-9)


def test_profile_does_not_depend_on_the_order_of_the_seconds():
    t, v, dist = _trace()
    seg, n_seg = segments_of(dist, 400.0)
    rng = np.random.default_rng(8)
    cols = MASS_KG * G_MPS2 * v / 1000.0
    r = rng.normal(0.0, 2.0, len(t))
    extra = warmup_column(t, 300.0)
    mask = rng.random(len(t)) > 0.2
    g, nuis = solve_profile(r, cols, seg, n_seg, mask, 1.0, 1.0, extra_kw=extra)
    # shuffled seconds: segments no longer consecutive runs (the per-segment sums by bincount);
    # the least-squares problem is the same sum over seconds, so the same grades to rounding
    perm = rng.permutation(len(t))
    g_p, nuis_p = solve_profile(r[perm], cols[perm], seg[perm], n_seg, mask[perm], 1.0, 1.0, extra_kw=extra[perm])
    np.testing.assert_allclose(g_p, g, atol=1e-9)
    np.testing.assert_allclose(nuis_p, nuis[perm], atol=1e-9)


def test_warmup_choice_fold_fits_are_the_chosen_designs_own_fits():
    t, v, dist = _trace()
    seg, n_seg = segments_of(dist, 400.0)
    cols = MASS_KG * G_MPS2 * v / 1000.0
    rng = np.random.default_rng(9)
    r = cols * 0.01 * np.sin(dist / 900.0)[seg] + 4.0 * np.exp(-t / 600.0) + rng.normal(0.0, 0.5, len(t))
    valid = rng.random(len(t)) > 0.05
    folds = (np.arange(len(t)) // 60) % 5
    s_dn = np.full(len(t), 0.7)
    design, tau, fits = choose_warmup(ProfileDesign(cols, np.ones(len(t)), s_dn, seg, n_seg, 1.0, 0.15), r, t,
                                      valid, folds, 5, lambda x: moving_mean(x, 15),
                                          DiagnosisSettings().grade_warmup_taus_s, return_fold_fits=True)
    assert tau == 600.0  # the generating time constant
    # the fits of all (tau, fold) pairs are solved together: each fold's must be the one the chosen
    # design gives on that fold's training seconds alone
    for k, (g, sens, nuis) in enumerate(fits):
        g1, sens1, nuis1 = design.fit(r, valid & (folds != k))
        np.testing.assert_allclose(g, g1, atol=1e-12)
        np.testing.assert_array_equal(sens, sens1)
        np.testing.assert_allclose(nuis, nuis1, atol=1e-9)


def _noise_sse_ratios(folds):
    """Held-out over no-profile squared error of the 15 s smoothed residual, on four white-noise residuals."""
    t, v, dist = _trace()
    seg, n_seg = segments_of(dist, 400.0)
    cols = MASS_KG * G_MPS2 * v / 1000.0
    valid = np.ones(len(t), bool)
    design = ProfileDesign(cols, np.ones(len(t)), np.ones(len(t)), seg, n_seg, 1.0, 0.15)
    out = []
    for seed in range(4):
        r = np.random.default_rng(20 + seed).normal(0.0, 1.0, len(t))
        out.append(design.heldout(r, valid, folds(dist), 5, lambda x: moving_mean(x, 15))[0].sum()
                   / float(np.sum(moving_mean(r, 15) ** 2)))
    return np.array(out)


def test_window_folds_do_not_credit_a_profile_with_noise():
    # a residual of white noise: no profile predicts it, so its held-out error must not fall below
    # that of no profile (fitted in-sample, the profile takes about a third of the smoothed noise).
    # Blocks of one 15 s score window, as RoadGrade cross-validates: at least that, 2 % allowed for
    # the scatter of four noise draws
    window = _noise_sse_ratios(lambda dist: (np.arange(len(dist)) // 15) % 5)
    assert window.min() > 0.98
    # folds shorter than the window (each 400 m segment cut into five 80 m stretches, one per
    # fold) score a window mean of mostly fitted seconds: they credit the profile with noise,
    # which is why the profile's folds are not shorter than the score window
    stretches = _noise_sse_ratios(lambda dist: np.floor(dist / 80.0).astype(int) % 5)
    assert stretches.max() < 0.98


def test_profile_recovered_beside_an_offset_and_a_warmup():
    t, v, dist = _trace()
    seg, n_seg = segments_of(dist, 400.0)
    cols = MASS_KG * G_MPS2 * v / 1000.0  # ascent power of a unit grade [kW]
    # a one-way valley road: 60 m net climb plus 3.5 km hills of +-15 m
    elev = 60.0 * dist / dist[-1] + 15.0 * np.sin(2 * np.pi * dist / 3500.0)
    seg_mid = (np.arange(n_seg) + 0.5) * 400.0
    g_true = np.gradient(np.interp(seg_mid, dist, elev), seg_mid)
    load = 1.2 + 5.0 * np.exp(-t / 300.0)  # heater: steady 1.2 kW, warm-up excess 5 kW at key-on
    rng = np.random.default_rng(11)
    r = cols * g_true[seg] + load + rng.normal(0.0, 0.5, len(t))
    mask = np.ones(len(t), bool)
    ones = np.ones(len(t))
    folds = (np.arange(len(t)) // 60) % 5
    design, tau = choose_warmup(ProfileDesign(cols, ones, ones, seg, n_seg, 1.0, 0.15), r, t, mask, folds, 5,
                                lambda x: moving_mean(x, 15), DiagnosisSettings().grade_warmup_taus_s)
    assert tau == 300.0  # the generating time constant, one of the candidates
    g, _, nuis = design.fit(r, mask, zero_mean=False)
    moving = np.bincount(seg, weights=(v > 1).astype(float), minlength=n_seg) > 20
    # shape: the 400 m segments and the smoothness penalty round the 3.5 km hills a little
    assert np.corrcoef(g[moving], g_true[moving])[0, 1] > 0.95
    # net climb within 10 m of 60 m (0.5 kW noise over 28 km; the offset is fitted alongside)
    assert float(np.sum(g[seg][1:] * np.diff(dist))) == pytest.approx(60.0, abs=10.0)
    # the warm-up went to the nuisance terms, not to the profile: load recovered to 0.3 kW
    assert np.max(np.abs(nuis - load)[t > 30]) < 0.3


def _engine_recording(tmp_path, grade, aux_kw, seed):
    t, v, _ = _trace()
    veh = find_vehicle("2014 BMW i3 60Ah")
    p = np.asarray(simulate(veh, Cycle(name="udds+hwfet", time_s=t, speed_mps=v), grade=grade, aux_kw=aux_kw).ess_kw)
    rng = np.random.default_rng(seed)
    p = p + rng.normal(0.0, 1.0, len(p)) * (0.03 * np.abs(p) + 0.25)
    path = tmp_path / f"trip_{seed}.csv"
    np.savetxt(path, np.c_[t, v, p], delimiter=",", header="time_s,speed_mps,battery_power_kw", comments="",
               fmt="%.4f")
    return load_recording(path), veh


@pytest.mark.parametrize("seed", [1, 2])
def test_heater_warmup_on_a_flat_road_is_not_a_grade(tmp_path, seed):
    t, v, _ = _trace()
    rec, veh = _engine_recording(tmp_path, np.zeros(len(t)), 1.0 + 4.0 * np.exp(-t / 200.0), seed)
    rep = diagnose(rec, veh)
    assert "road_grade" not in rep.effects


@pytest.mark.parametrize("seed", [1, 2])
def test_hills_found_beside_a_heater_warmup(tmp_path, seed):
    t, v, dist = _trace()
    # hills of up to +-40 m along the 28 km, fading in and out (range 77 m)
    elev = 40.0 * np.sin(np.pi * dist / dist[-1]) ** 2 * np.sin(2 * np.pi * dist / 6000.0)
    rec, veh = _engine_recording(tmp_path, M.grade_from_elevation(v, elev), 1.0 + 4.0 * np.exp(-t / 200.0), seed)
    rep = diagnose(rec, veh)
    assert "road_grade" in rep.effects
    finding = next(f for f in rep.findings if f.effect == "road_grade")
    g = np.asarray(finding.parameters["grade"])
    fitted = np.concatenate([[0.0], np.cumsum(g[1:] * np.diff(dist))])
    # the shape along the distance follows the true one (400 m segments, 0.25 kW + 3 % noise):
    # r > 0.9 once a linear trend is removed.  The net climb is not held: on UDDS then HWFET the
    # speed grows with time, so a constant grade (power ~ v) and the warm-up decay trade against
    # each other (+60 m fitted here on a trip with none; measured 0.98 / +60 m on both seeds)
    trend = np.polyval(np.polyfit(dist, fitted, 1), dist)
    assert np.corrcoef(fitted - trend, elev)[0, 1] > 0.9
    # the range of the hills (77 m) within 30 %
    assert finding.parameters["elevation_range_m"] == pytest.approx(np.ptp(elev), rel=0.3)
