"""Cycles: bundled traces against published EPA/UNECE figures, CSV reading, joining, errors."""

from pathlib import Path

import numpy as np
import pytest

from fastsim_panel import units
from fastsim_panel.cycle import (
    Cycle,
    concat,
    grade_from_elevation,
    interval_mean,
    list_cycles,
    load_cycle,
    repeat,
    resample,
)
from fastsim_panel.errors import InputError


# Published schedule figures (EPA: 40 CFR 86 App. I / 600; UNECE GTR 15 and R83).
# EPA states distances to 0.01 mi, so 0.006 mi covers the rounding of the published value.
@pytest.mark.parametrize("name, dist_mi, duration_s", [
    ("udds", 7.45, 1369), ("hwfet", 10.26, 765), ("us06", 8.01, 600),
])
def test_epa_cycles_distance_and_duration(name, dist_mi, duration_s):
    cyc = load_cycle(name)
    assert cyc.duration_s == duration_s
    assert cyc.dist_mi == pytest.approx(dist_mi, abs=0.006)


@pytest.mark.parametrize("name, dist_km, duration_s, vmax_kmh", [
    ("wltc_3b", 23.266, 1800, 131.3),  # GTR 15 class 3b: 23,266 m (published to the metre)
    ("nedc", 11.007, 1180 - 1, 120.0),  # R83: 11,007 m over 1180 s (file ends at t = 1179)
])
def test_unece_cycles(name, dist_km, duration_s, vmax_kmh):
    cyc = load_cycle(name)
    assert cyc.duration_s == duration_s
    # 0.1 % : the file speeds are rounded to ~1e-9 m/s but the schedule is tabulated to 0.1 km/h
    assert cyc.dist_m / 1000 == pytest.approx(dist_km, rel=2e-3)
    assert cyc.speed_mps.max() / units.MPS_PER_KMH == pytest.approx(vmax_kmh, abs=0.05)


def test_wltc_phases_add_up_to_whole():
    whole = load_cycle("wltc_3b")
    phases = [load_cycle(n) for n in ("wltc_low_3", "wltc_medium_3b", "wltc_high_3b", "wltc_extrahigh_3")]
    joined = concat(phases)
    # the phase files are cut with their own t = 0 (FASTSim's files), 1797 s in all vs 1800 s;
    # the missing seconds are standstill, so distance must agree to float round-off
    assert joined.dist_m == pytest.approx(whole.dist_m, rel=1e-9)
    assert abs(joined.duration_s - whole.duration_s) <= 3


def test_names_case_insensitive_and_listed():
    names = list_cycles()
    for n in ("udds", "hwfet", "us06", "wltc_3b", "nedc", "accel"):
        assert n in names
    assert load_cycle("UDDS").dist_m == load_cycle("udds").dist_m
    assert load_cycle("Wltc_3B").name == "wltc_3b"


def test_distance_is_rectangular_like_fastsim():
    # hand example: 0 -> 10 m/s in 1 s then 10 m/s for 1 s: FASTSim sum(v*dt) = 10 + 10 = 20 m
    # (trapezoidal would give 5 + 10 = 15 m)
    cyc = Cycle("x", [0, 1, 2], [0, 10, 10])
    assert cyc.dist_m == 20.0
    np.testing.assert_array_equal(cyc.dt_s, [0, 1, 1])


def _write(tmp_path, text, name="c.csv"):
    p = Path(tmp_path) / name
    p.write_text(text, encoding="utf-8")
    return p


@pytest.mark.parametrize("header, factor", [
    ("time_s,speed_mps", 1.0),
    ("time_s,speed_mph", units.MPS_PER_MPH),
    ("Time [s],Velocity [km/h]", 1 / 3.6),
    ("cycSecs,cycMps", 1.0),
    ("t,speed_kmh", 1 / 3.6),
])
def test_units_from_column_names(tmp_path, header, factor):
    p = _write(tmp_path, header + "\n0,0\n1,10\n2,20\n")
    cyc = load_cycle(p)
    np.testing.assert_allclose(cyc.speed_mps, np.array([0, 10, 20]) * factor, rtol=1e-12)
    assert cyc.name == "c"


def test_semicolon_and_bom(tmp_path):
    p = Path(tmp_path) / "s.csv"
    p.write_bytes("\ufefftime_s;speed_mps;grade\n0;0;0.01\n1;1;0.01\n".encode("utf-8"))
    cyc = load_cycle(p)
    np.testing.assert_allclose(cyc.grade, 0.01)


def test_grade_percent_column(tmp_path):
    p = _write(tmp_path, "time_s,speed_mps,grade_pct\n0,0,2\n1,1,2\n")
    np.testing.assert_allclose(load_cycle(p).grade, 0.02)


def test_ambiguous_speed_needs_unit(tmp_path):
    p = _write(tmp_path, "time_s,speed\n0,0\n1,36\n")
    with pytest.raises(InputError, match="no unit"):
        load_cycle(p)
    assert load_cycle(p, speed_unit="kmh").speed_mps[1] == pytest.approx(10.0)


def test_resample_keeps_distance(tmp_path):
    # 0.1 s trace of a constant 0.5 m/s^2 acceleration for 10 s: distance 25 m exactly
    t = np.round(np.arange(0, 10.0001, 0.1), 10)
    v = 0.5 * t
    text = "time_s,speed_mps\n" + "\n".join(f"{a:.1f},{b:.6f}" for a, b in zip(t, v, strict=True))
    cyc = load_cycle(_write(tmp_path, text))
    np.testing.assert_allclose(np.diff(cyc.time_s), 1.0)
    assert len(cyc) == 11
    # interval means of a linear signal are exact: mean speed over (k-1, k] = 0.5 (k - 0.5)
    np.testing.assert_allclose(cyc.speed_mps[1:], 0.5 * (np.arange(1, 11) - 0.5), atol=1e-6)
    assert cyc.dist_m == pytest.approx(25.0, abs=1e-4)  # 1e-4 m: 6-decimal rounding in the file


def test_resample_upsample_2s(tmp_path):
    cyc = load_cycle(_write(tmp_path, "time_s,speed_mps\n0,0\n2,2\n4,2\n"))
    np.testing.assert_allclose(cyc.time_s, [0, 1, 2, 3, 4])
    np.testing.assert_allclose(cyc.speed_mps, [0, 0.5, 1.5, 2, 2])
    assert load_cycle(_write(tmp_path, "time_s,speed_mps\n0,0\n2,2\n4,2\n"), dt_s=None).time_s[-1] == 4


def test_interval_mean_preserves_integral():
    rng = np.random.default_rng(1)
    t = np.sort(rng.uniform(0, 100, 500))
    t[0], t[-1] = 0, 100
    y = rng.uniform(0, 5, 500)
    new_t = np.arange(0, 101.0)
    m = interval_mean(t, y, new_t)
    # equality of integrals up to float round-off
    assert np.sum(m[1:] * np.diff(new_t)) == pytest.approx(np.trapezoid(y, t), rel=1e-12)


def test_repeat_and_soak():
    udds = load_cycle("udds")
    two = repeat(udds, 2, soak_s=600)
    assert two.duration_s == 2 * 1369 + 600
    assert two.dist_m == pytest.approx(2 * udds.dist_m, rel=1e-12)
    soak = (two.time_s > 1369) & (two.time_s <= 1969)
    assert soak.sum() == 600 and np.all(two.speed_mps[soak] == 0)
    np.testing.assert_allclose(np.diff(two.time_s), 1.0)
    assert repeat(udds, 3).duration_s == 3 * 1369
    with pytest.raises(InputError):
        repeat(udds, 0)


def test_grade_from_elevation_recovers_constant_slope():
    # 1000 m at 10 m/s on a 3 % grade, elevation quantised to whole metres as GPS logs are
    n = 101
    step = np.full(n, 10.0)
    step[0] = 0
    d = np.cumsum(step)
    elev = np.round(500 + 0.03 * d)
    g = grade_from_elevation(step, elev, window_m=100)
    inner = (d > 100) & (d < 900)
    # quantisation of 1 m over a 100 m window bounds the error at 0.01
    np.testing.assert_allclose(g[inner], 0.03, atol=0.01)
    # and the climb over the whole is kept to within one quantum (1 m)
    assert np.sum(step * g) == pytest.approx(elev[-1] - elev[0], abs=1.0)


def test_elevation_column_gives_grade(tmp_path):
    rows = "\n".join(f"{k},10,{100 + 0.5 * k:.2f}" for k in range(200))  # 10 m/s, +0.5 m/s = 5 %
    cyc = load_cycle(_write(tmp_path, "time_s,speed_mps,elevation_m\n" + rows))
    np.testing.assert_allclose(cyc.grade[10:-10], 0.05, atol=1e-9)  # exact linear profile
    assert np.all(load_cycle(_write(tmp_path, "time_s,speed_mps,elevation_m\n" + rows),
                             use_elevation=False).grade == 0)


@pytest.mark.parametrize("text, column, row, what", [
    ("time_s,speed_mps\n0,0\n2,1\n1,1\n", "time_s", 4, "increase"),
    ("time_s,speed_mps\n0,0\n1,-1\n", "speed_mps", 3, ">= 0"),
    ("time_s,speed_mps\n0,0\n1,abc\n", "speed_mps", 3, "not a number"),
    ("time_s,speed_mps\n0,0\n1,nan\n", "speed_mps", 3, "NaN"),
    ("time_s,speed_mps\n0,0\n1,\n", "speed_mps", 3, "empty"),
])
def test_bad_cells_named(tmp_path, text, column, row, what):
    p = _write(tmp_path, text)
    with pytest.raises(InputError) as exc:
        load_cycle(p)
    prob = exc.value.problems[0]
    assert prob.column == column and prob.row == row and what in prob.message
    assert str(p) in str(exc.value)


def test_missing_columns(tmp_path):
    with pytest.raises(InputError, match="no speed column"):
        load_cycle(_write(tmp_path, "time_s,foo\n0,0\n"))
    with pytest.raises(InputError, match="unknown unit"):
        load_cycle(_write(tmp_path, "time_s,speed_knots\n0,0\n"))
    with pytest.raises(InputError, match="no time column"):
        load_cycle(_write(tmp_path, "foo,speed_mps\n0,0\n"))
    with pytest.raises(InputError, match="no bundled cycle"):
        load_cycle("nonexistent_cycle")
    with pytest.raises(InputError, match="empty"):
        load_cycle(_write(tmp_path, ""))


def test_resample_function_direct():
    cyc = Cycle("x", [0, 0.5, 1.0, 1.5, 2.0], [0, 1, 2, 3, 4])
    r = resample(cyc, 1.0)
    np.testing.assert_allclose(r.speed_mps, [0, 1.0, 3.0])  # means of the linear ramp per second


def test_save_cycle_roundtrip_and_no_overwrite(tmp_path):
    from fastsim_panel.cycle import save_cycle

    cyc = repeat(load_cycle("us06"), 2, soak_s=30).replace(grade=0.01)
    p = save_cycle(cyc, tmp_path / "mine.csv")
    back = load_cycle(p)
    np.testing.assert_array_equal(back.time_s, cyc.time_s)  # repr() of floats round-trips exactly
    np.testing.assert_array_equal(back.speed_mps, cyc.speed_mps)
    np.testing.assert_array_equal(back.grade, cyc.grade)
    with pytest.raises(InputError, match="exists"):
        save_cycle(cyc, p)
    save_cycle(load_cycle("udds"), p, overwrite=True)
    assert load_cycle(p).dist_mi == pytest.approx(7.4505, abs=1e-4)
    assert [f.name for f in tmp_path.iterdir()] == ["mine.csv"]  # no temporary file left


def test_summary():
    s = load_cycle("udds").summary()
    assert s["duration_s"] == 1369 and s["dist_mi"] == pytest.approx(7.45, abs=0.006)
    # EPA: UDDS average speed 19.6 mph (31.5 km/h), top 56.7 mph (91.2 km/h)
    assert s["mean_speed_mps"] / units.MPS_PER_MPH == pytest.approx(19.6, abs=0.05)
    assert s["max_speed_mps"] / units.MPS_PER_MPH == pytest.approx(56.7, abs=0.05)
    assert 0.15 < s["stop_fraction"] < 0.25  # ~18 % idle in the UDDS
    assert s["net_climb_m"] == 0
