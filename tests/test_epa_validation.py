"""FTP-75 procedure and fleet validation on the committed EPA subset (real engine)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from fastsim_panel import epa, units
from fastsim_panel.cli import main
from fastsim_panel.cycle import load_cycle
from fastsim_panel.engine import simulate
from fastsim_panel.vehicle import Powertrain

SUBSET = Path(__file__).parent / "data" / "epa" / "tstcar_subset.csv"
#: Conventional vehicles and hybrids only (the other parts: test_epa_electrified.py, test_epa_sc03.py)
CONV_AND_HEV = ("sc03", "bev", "phev", "fcev")


@pytest.fixture(scope="module")
def fleet():
    return epa.build_fleet(epa.read_test_cars(SUBSET), exclude=CONV_AND_HEV)


@pytest.fixture(scope="module")
def conv(fleet):
    return [v for v in fleet.vehicles if v.powertrain is Powertrain.CONV]


@pytest.fixture(scope="module")
def rows(fleet):
    r, fitted = epa.validate_fleet(fleet.vehicles, fleet.tests, progress=False)
    return r, fitted


# ------------------------------------------------------------------ the FTP-75 schedule
def test_ftp75_schedule_matches_epa():
    # EPA: FTP-75 = 11.04 mi in 1874 s of driving (bag 1 505 s, bag 2 864 s, bag 3 505 s),
    # plus the 10-minute hot soak between bag 2 and bag 3.
    cyc = epa.ftp.ftp75_cycle()
    assert cyc.time_s[-1] == pytest.approx(1369 + 600 + 505)
    udds = load_cycle("udds")
    windows = epa.ftp.ftp_bag_windows(cyc.time_s, float(udds.time_s[-1]))
    assert [int(w.sum()) for w in windows] == [505, 864, 505]
    v = cyc.speed_mps
    soak = ~(windows[0] | windows[1] | windows[2])
    assert np.all(v[soak & (cyc.time_s > 1369)] == 0.0)
    np.testing.assert_array_equal(v[windows[0]], v[windows[2]])  # bag 3 = bag-1 trace
    assert cyc.dist_m / units.M_PER_MI == pytest.approx(11.04, abs=0.01)  # EPA's rounding


def test_base_ftp_weighting_is_the_udds_value(conv):
    # Warm (base) physics: bag 3 = bag 1, and the 0.43/0.57 weighting then collapses to the
    # plain UDDS fuel economy (algebra of 40 CFR 600.113).  1e-6: floating point only.
    udds = load_cycle("udds")
    for veh in conv[:5]:
        ftp = epa.run_ftp75(veh)
        assert ftp.bag_mpgge[2] == pytest.approx(ftp.bag_mpgge[0], rel=1e-9)
        assert ftp.weighted_mpgge == pytest.approx(simulate(veh, udds).summary["mpgge"], rel=1e-6)


def test_bag_accounting_closes(conv):
    # The three bags plus the soak account for all the fuel and distance of the run.
    veh = conv[0]
    cyc = epa.ftp.ftp75_cycle()
    res = simulate(veh, cyc, thermal=True, ambient_temp_c=22.0, init_temp_c=22.0)
    ftp = epa.ftp.ftp_from_trace(res.time_s, res.fuel_kw, res.dist_m, 1369.0)
    soak = (res.time_s > 1369) & (res.time_s <= 1969)
    soak_kwh = float(np.sum(res.fuel_kw[soak] * 1.0) / units.S_PER_H)
    assert sum(ftp.bag_fuel_kwh) + soak_kwh == pytest.approx(res.summary["fuel_kwh"], rel=1e-9)
    assert sum(ftp.bag_dist_mi) == pytest.approx(res.summary["dist_mi"], rel=1e-9)


def test_thermal_bag1_is_a_cold_start(conv):
    # With the thermal model and the engine soaked at the 22 degC cell, bag 1 uses more
    # fuel than the hot bag 3 of the same trace; bag 3 starts after a 10-minute key-off soak
    # in which the engine cools only a few kelvin, so it stays within 1.5 % of the warm (base)
    # bag 3 (the warm-up factor sits within ~1 % of 1 around the thermostat temperature).
    for veh in conv[:4]:
        base = epa.run_ftp75(veh)
        cold = epa.run_ftp75(veh, thermal=True, ambient_temp_c=22.0, init_temp_c=22.0)
        assert cold.bag_mpgge[0] < 0.95 * cold.bag_mpgge[2]
        assert cold.bag_mpgge[2] == pytest.approx(base.bag_mpgge[2], rel=0.015)


# ------------------------------------------------------------------ extended physics pieces
def test_engine_thermal_params_scaling(conv):
    veh = conv[0]
    from fastsim_panel import thermal
    from fastsim_panel.conditions import Conditions

    ref = thermal.resolve_param_set(veh, Conditions(thermal=True))
    same = epa.cold_start.engine_thermal_params(veh, epa.cold_start.REFERENCE_DISPLACEMENT_L, 1.0)
    assert same.fc_thermal_mass_kj_per_k == pytest.approx(ref.fc_thermal_mass_kj_per_k)
    assert same.fc_temp_eff_offset == pytest.approx(ref.fc_temp_eff_offset)
    k = 0.4
    p = epa.cold_start.engine_thermal_params(veh, 5.0, k)
    assert p.fc_thermal_mass_kj_per_k == pytest.approx(2 * ref.fc_thermal_mass_kj_per_k)
    assert p.fc_diameter_m == pytest.approx(ref.fc_diameter_m * 2 ** (1 / 3))

    def f(q, t):  # report eq. 20, normalised to 1 at the thermostat start-to-open temperature
        return (q.fc_temp_eff_offset + q.fc_temp_eff_slope_per_k * t) / (
            q.fc_temp_eff_offset + q.fc_temp_eff_slope_per_k * q.tstat_open_start_c)

    assert f(p, p.tstat_open_start_c) == pytest.approx(1.0)
    assert 1 - f(p, 22.0) == pytest.approx(k * (1 - f(ref, 22.0)))
    with pytest.raises(ValueError):
        epa.cold_start.engine_thermal_params(veh, 2.0, 0.0)


def test_transmission_map_scale_divides_fuel(conv):
    # fuel = engine output / efficiency everywhere, so a uniform map scale s divides the
    # fuel by s exactly (output unchanged: the trace is followed).  1e-6: interpolation
    # of the scaled table on the same grid.
    # The peak is capped at 0.45: a diesel (peak 0.42) scaled by 1.08 gets 0.45 / 0.42.
    from fastsim_panel.vehicle import FcType

    hwfet = load_cycle("hwfet")
    si = next(v for v in conv if v.fc_eff_type is FcType.SI)
    diesel = next(v for v in conv if v.fc_eff_type is FcType.DIESEL)
    for veh, effective in ((si, 1.08), (diesel, 0.45 / 0.42)):
        base = simulate(veh, hwfet).summary
        scaled = simulate(epa.engine_map.transmission_map(veh, 1.08), hwfet).summary
        assert scaled["fuel_kwh"] == pytest.approx(base["fuel_kwh"] / effective, rel=1e-6)


# ------------------------------------------------------------------ validation table
def test_validation_rows(fleet, rows):
    r, fitted = rows
    assert set(r.physics) == {"base", "thermal", "extended"}
    assert fitted["cold_start_strength"] == epa.fitted.DEFAULT_COLD_START_STRENGTH
    # measured values are those of the fleet table, the error is the fuel-consumption error
    t = fleet.tests.set_index("name")
    for row in r.sample(40, random_state=0).itertuples():
        meas = t.loc[row.name, epa.PROCEDURE_COLUMNS[row.procedure]]
        assert row.measured_mpgge == pytest.approx(meas)
        assert row.error_pct == pytest.approx(100 * (meas / row.modelled_mpgge - 1))
    hev = r[r.powertrain == "HEV"]
    assert len(hev) and not hev.procedure.str.startswith("bag").any()
    # The FTP and HWFET traces are followed (< 0.5 m/s, rated power known).  On the US06
    # FASTSim's 6 s engine power ramp (fc_time_to_peak_s default) costs up to ~1.2 m/s in
    # its hardest accelerations over the whole 2022 list; 1.5 m/s bounds it.
    assert r[r.procedure != "us06"].trace_miss_mps.max() < 0.5
    assert r[r.procedure == "us06"].trace_miss_mps.max() < 1.5


def test_cold_start_penalty_against_measured(rows):
    # Measured (EPA): bag 3 / bag 1 FE median ~1.15 over the 2022 list.  Base physics has no
    # cold start (ratio 1 exactly); the extended physics' median lies within 0.03 of the
    # measured median of the subset (15 vehicles: SOURCE.txt's 17 conventional ones with bags less
    # the 2 with analytically derived tests only; per-vehicle IQR of the measured ratio ~0.06:
    # 0.03 is about two standard errors of a median of 15).
    r, _ = rows
    cs = epa.cold_start_penalty(r)
    base = cs[cs.physics == "base"]
    assert np.allclose(base.modelled_ratio, 1.0, atol=1e-9)
    ext = cs[cs.physics == "extended"]
    assert len(ext) >= 13
    assert ext.modelled_ratio.median() == pytest.approx(ext.measured_ratio.median(), abs=0.03)
    assert len(ext) == 15
    assert 1.10 < ext.measured_ratio.median() < 1.20


def test_summarize_shares(rows):
    r, _ = rows
    s = epa.summarize(r)
    row = s[(s.physics == "base") & (s.procedure == "hwfet")].iloc[0]
    e = r[(r.physics == "base") & (r.procedure == "hwfet")].error_pct.to_numpy()
    assert row.n == len(e)
    assert row.within_5_pct == pytest.approx(100 * np.mean(np.abs(e) <= 5))
    assert row.within_10_pct == pytest.approx(100 * np.mean(np.abs(e) <= 10))
    assert row.median_error_pct == pytest.approx(np.median(e))


# ------------------------------------------------------------------ workbook + CLI
def test_fleet_workbook_round_trip(fleet, tmp_path):
    path = epa.write_fleet_workbook(fleet, tmp_path / "fleet.xlsx")
    vehicles, tests = epa.read_fleet_workbook(path)
    assert [v.name for v in vehicles] == [v.name for v in fleet.vehicles]
    for a, b in zip(vehicles, fleet.vehicles, strict=True):
        for f in ("drag_coef", "wheel_rr_coef", "mass_override_kg", "fc_max_power_kw", "mc_max_power_kw"):
            assert getattr(a, f) == pytest.approx(getattr(b, f), rel=1e-9), f
        assert a.powertrain is b.powertrain and a.fc_eff_type is b.fc_eff_type
    pd.testing.assert_series_equal(tests.meas_hwfet, fleet.tests.meas_hwfet, check_names=False)
    with pytest.raises(Exception) as exc:  # never overwrite
        epa.write_fleet_workbook(fleet, path)
    assert "exists" in str(exc.value)


def test_cli_import_and_validate(tmp_path, capsys):
    xlsx = tmp_path / "fleet.xlsx"
    assert main(["import-epa", str(SUBSET), "--out", str(xlsx), "--rejected-csv", str(tmp_path / "rej.csv"),
                 "--exclude", "bev", "phev"]) == 0
    out = capsys.readouterr().out
    # SOURCE.txt: 20 vehicles from the measured tests; rejected the BEV and the PHEV (left out)
    # and the two configurations with analytically derived tests only
    assert "20 vehicles" in out and "battery-electric vehicle: left out" in out
    assert len(pd.read_csv(tmp_path / "rej.csv")) == 4
    csv = tmp_path / "val.csv"
    html = tmp_path / "report.html"
    code = main(["validate-fleet", "--fleet", str(xlsx), "--out", str(csv), "--html", str(html),
                 "--limit", "4", "--no-progress", "--physics", "base,extended"])
    assert code == 0
    table = pd.read_csv(csv)
    assert set(table.physics) == {"base", "extended"} and table.name.nunique() == 4
    text = html.read_text(encoding="utf-8")
    assert "Bokeh" in text and "per nameplate" in text
    # existing output refused, bad variant named, workbook without the EPA sheet explained
    assert main(["validate-fleet", "--fleet", str(xlsx), "--out", str(csv)]) == 1
    assert main(["validate-fleet", "--fleet", str(xlsx), "--out", str(tmp_path / "x.csv"),
                 "--physics", "warm"]) == 1
    err = capsys.readouterr().err
    assert "already exists" in err and "warm" in err
    from fastsim_panel.workbook import write_workbook

    plain = write_workbook(epa.build_fleet(epa.read_test_cars(SUBSET), exclude=CONV_AND_HEV).vehicles[:2],
                           tmp_path / "plain.xlsx")
    assert main(["validate-fleet", "--fleet", str(plain), "--out", str(tmp_path / "y.csv")]) == 1
    assert "EPA tests" in capsys.readouterr().err


def test_dataclass_is_frozen(fleet):
    with pytest.raises(dataclasses.FrozenInstanceError):
        fleet.vehicles[0].name = "x"  # type: ignore[misc]


def test_map_features_predict_the_corrected_map(conv):
    # The map fit is linear in g = 1/m: the knot features must (a) sum to the run's fuel per
    # mile and (b) predict the fuel of a run with the corrected map.  (b) within 1.5 %: the
    # engine samples the corrected map on its own 100-point grid (0.5 % output steps between
    # 3 and 7 %, where the multiplier has its kink at the 4 % knot) and interpolates
    # efficiency, not 1/efficiency; steps near that knot deviate up to ~4 %, a cycle ~1 %.
    hwfet = load_cycle("hwfet")
    m = np.array(epa.fitted.DEFAULT_TRANS_MAPS["7-8"])
    for veh in conv[:3]:
        res = simulate(veh, hwfet)
        feats = epa.engine_map.map_features(veh, res)
        fuel_per_mi = res.summary["fuel_kwh"] / units.KWH_PER_GGE / res.summary["dist_mi"]
        assert feats.sum() == pytest.approx(fuel_per_mi, rel=1e-9)
        corrected = simulate(epa.engine_map.transmission_map(veh, m), hwfet).summary
        assert corrected["fuel_kwh"] / units.KWH_PER_GGE / corrected["dist_mi"] == pytest.approx(
            float(feats @ (1 / m)), rel=0.015)


def test_fleet_points_for_the_dashboard(rows):
    r, _ = rows
    pts = epa.fleet_points(r, "base", "hwfet")
    assert pts.name.is_unique and len(pts) == (r[(r.physics == "base") & (r.procedure == "hwfet")]).shape[0]
    assert {"powertrain", "gears", "drive_code", "trans_group"} <= set(pts.columns)
    assert (pts.within_5 == (pts.error_pct.abs() <= 5)).all()


def test_cold_ftp_at_20_degf(fleet, rows):
    # "Cold CO" FTP at 20 degF (-6.7 degC): base physics has no temperature, so its cold FTP
    # equals its FTP; with the thermal model a colder soak costs more fuel in bag 1.
    r, _ = rows
    cold = r[r.procedure == "cold_ftp"]
    assert set(cold.physics) == {"base", "thermal", "extended"} and cold.name.nunique() == 2
    veh = next(v for v in fleet.vehicles if v.name == cold.name.iloc[0])
    base = epa.run_ftp75(veh)
    assert cold[cold.physics == "base"].set_index("name").loc[veh.name, "modelled_mpgge"] == pytest.approx(
        base.weighted_mpgge, rel=1e-9)
    trow = fleet.tests.set_index("name").loc[veh.name]
    p = epa.cold_start.engine_thermal_params(veh, trow.displacement_l, epa.fitted.DEFAULT_COLD_START_STRENGTH)
    at22 = epa.run_ftp75(veh, thermal=True, ambient_temp_c=22.0, init_temp_c=22.0, thermal_params=p)
    atm7 = epa.run_ftp75(veh, thermal=True, ambient_temp_c=epa.COLD_FTP_TEMP_C,
                         init_temp_c=epa.COLD_FTP_TEMP_C, thermal_params=p)
    assert epa.COLD_FTP_TEMP_C == pytest.approx(-6.667, abs=1e-3)
    assert atm7.bag_mpgge[0] < at22.bag_mpgge[0] < base.bag_mpgge[0]


def test_fleet_workbook_errors_are_named(fleet, tmp_path):
    import openpyxl

    from fastsim_panel.errors import InputError

    path = epa.write_fleet_workbook(fleet, tmp_path / "fleet.xlsx")
    wb = openpyxl.load_workbook(path)
    ws = wb[epa.fleet_workbook.TESTS_SHEET]
    header = [c.value for c in ws[1]]
    ws.cell(row=2, column=header.index("name") + 1, value="no such car")
    ws.cell(row=1, column=header.index("meas_hwfet") + 1, value="hwfet?")
    bad = tmp_path / "bad.xlsx"
    wb.save(bad)
    with pytest.raises(InputError) as exc:
        epa.read_fleet_workbook(bad)
    probs = exc.value.problems
    assert any(p.sheet == epa.fleet_workbook.TESTS_SHEET and p.column == "meas_hwfet" for p in probs)
    ws.cell(row=1, column=header.index("meas_hwfet") + 1, value="meas_hwfet")
    wb.save(bad)
    with pytest.raises(InputError) as exc:
        epa.read_fleet_workbook(bad)
    assert "no such car" in str(exc.value) and exc.value.problems[0].column == "name"


# ------------------------------------------------------------------ hybrid cold losses
def _hev_ftp(veh, trow, amps, cold: bool) -> float:
    p = epa.cold_start.engine_thermal_params(veh, trow.displacement_l, epa.fitted.DEFAULT_COLD_START_STRENGTH)
    cond = (epa.cold_start.cold_ftp_conditions(p) if cold else
            dict(thermal=True, ambient_temp_c=epa.FTP_CELL_TEMP_C, init_temp_c=epa.FTP_CELL_TEMP_C, thermal_params=p))
    losses = epa.ColdLosses(amps[0], amps[1], float(trow.displacement_l)) if any(amps) else None
    return epa.run_ftp75(veh, cold_losses=losses, **cond).weighted_mpgge


def test_fit_hybrid_cold_losses_recovers_known_amplitudes(fleet):
    # "Measured" FTPs made by run_ftp75 (bag fuel + f E + a D, weighted by ftp_weighted_fe) with
    # known amplitudes at 22 degC and at 20 degF; the fit works on its own fuel-per-mile algebra
    # and must return them.  1e-4: the data are exact, so only the NNLS round-off remains.
    t = fleet.tests.reset_index(drop=True).copy()
    hev = np.flatnonzero((t.powertrain == "HEV").to_numpy())
    assert len(hev) >= 2
    true = (0.4, 0.25)
    t["split"] = "holdout"
    for i in hev:
        t.loc[i, "split"] = "fit"
        t.loc[i, "meas_ftp"] = _hev_ftp(fleet.vehicles[i], t.loc[i], true, cold=False)
        t.loc[i, "meas_cold_ftp"] = _hev_ftp(fleet.vehicles[i], t.loc[i], true, cold=True)
    f, a = epa.cold_start.fit_hybrid_cold_losses(fleet.vehicles, t, epa.fitted.DEFAULT_COLD_START_STRENGTH)
    assert f == pytest.approx(true[0], abs=1e-4)
    assert a == pytest.approx(true[1], abs=1e-4)
    t["split"] = "holdout"
    with pytest.raises(ValueError, match="no hybrid 'fit' vehicle"):
        epa.cold_start.fit_hybrid_cold_losses(fleet.vehicles, t, epa.fitted.DEFAULT_COLD_START_STRENGTH)


def test_hybrids_get_their_own_cold_losses(fleet):
    # validate_fleet runs hybrids with hybrid_cold_losses and conventional vehicles with
    # cold_losses: zero hybrid amplitudes give a hybrid exactly the plain thermal FTP and leave
    # every conventional row as it was (rel 1e-9: the same runs).
    kw = dict(physics=(epa.Physics.EXTENDED,), progress=False)
    r0, fit0 = epa.validate_fleet(fleet.vehicles, fleet.tests, hybrid_cold_losses=(0.0, 0.0), **kw)
    r1, fit1 = epa.validate_fleet(fleet.vehicles, fleet.tests, **kw)
    assert fit1["hev_cold_drivetrain"] == epa.fitted.DEFAULT_HEV_COLD_DRIVETRAIN
    assert fit0["hev_cold_drivetrain"] == 0.0
    key = ["name", "procedure"]
    m = r0.merge(r1, on=key, suffixes=("_0", "_1"))
    conv = m[m.powertrain_0 == "Conv"]
    np.testing.assert_allclose(conv.modelled_mpgge_0, conv.modelled_mpgge_1, rtol=1e-9)
    t = fleet.tests.reset_index(drop=True)
    i = int(np.flatnonzero((t.powertrain == "HEV").to_numpy())[0])
    ftp0 = m[(m.name == t.loc[i, "name"]) & (m.procedure == "ftp")].iloc[0]
    assert ftp0.modelled_mpgge_0 == pytest.approx(_hev_ftp(fleet.vehicles[i], t.loc[i], (0.0, 0.0), False), rel=1e-9)
    assert ftp0.modelled_mpgge_1 < ftp0.modelled_mpgge_0  # the cold drivetrain costs fuel


def test_cli_import_measured_tests_only(tmp_path, capsys):
    # the subset has 21 analytically derived tests (column 'Analytically Derived FE?' = Yes):
    # dropping them leaves the configurations with a measured test, keeping only them the rest
    src = pd.read_csv(SUBSET, encoding="utf-8-sig", low_memory=False)
    assert (src["Analytically Derived FE?"] == "Yes").sum() == 21
    names = {}
    for choice in ("exclude", "only"):
        xlsx = tmp_path / f"{choice}.xlsx"
        assert main(["import-epa", str(SUBSET), "--out", str(xlsx), "--adfe", choice, "--eer-correction",
                     "--exclude", *CONV_AND_HEV]) == 0
        names[choice] = set(epa.read_fleet_workbook(xlsx)[0])
    capsys.readouterr()
    full = set(epa.read_fleet_workbook(tmp_path / "exclude.xlsx")[0]) | names["only"]
    assert names["exclude"] and names["only"]
    assert len(names["exclude"]) < 22 and len(names["only"]) < 22 and len(full) <= 22
