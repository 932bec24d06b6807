"""Transmission models of EXTENDED physics: gear count, residual maps, the CLI option (real engine, committed EPA subset)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from fastsim_panel import epa, units
from fastsim_panel.cycle import load_cycle
from fastsim_panel.engine import simulate
from fastsim_panel.vehicle import TRANS_GEARS_MAX, TRANS_GEARS_MIN, Powertrain

SUBSET = Path(__file__).parent / "data" / "epa" / "tstcar_subset.csv"


@pytest.fixture(scope="module")
def fleet():
    return epa.build_fleet(epa.read_test_cars(SUBSET))


@pytest.fixture(scope="module")
def conv(fleet):
    return [v for v in fleet.vehicles if v.powertrain is Powertrain.CONV]


def test_gear_count():
    assert epa.trans_model.gear_count("CVT", 1) is None
    assert epa.trans_model.gear_count("7-8", 8) == 8
    assert epa.trans_model.gear_count("<=6", 3) == TRANS_GEARS_MIN
    assert epa.trans_model.gear_count("9-10", 12) == TRANS_GEARS_MAX
    assert epa.trans_model.residual_group("CVT") == "CVT" and epa.trans_model.residual_group("9-10") == "stepped"
    assert set(epa.trans_model.map_groups(epa.TransModel.GEARS_POOLED)) == set(epa.fitted.DEFAULT_RESIDUAL_MAPS)
    for tm in epa.TransModel:  # every model ships a map for each of its groups
        assert set(epa.fitted.DEFAULT_MAPS[tm]) == set(epa.trans_model.map_groups(tm))


def test_extended_vehicle_uses_the_vehicle_level_gear_model(conv):
    # With unit residual maps the EXTENDED vehicle is exactly the user's vehicle with
    # trans_num_gears set: same HWFET fuel (1e-6: the residual densifies the map points, and
    # linear interpolation of a piecewise-linear map on more points is the same map).
    veh = conv[0]
    hwfet = load_cycle("hwfet")
    ones = {g: (1.0,) * len(epa.trans_model.MAP_KNOTS_FRAC) for g in epa.base_vehicles.TRANS_GROUPS + epa.trans_model.RESIDUAL_GROUPS}
    for tm in (epa.TransModel.GEARS_POOLED, epa.TransModel.GEARS_GROUP):
        v = epa.engine_map.extended_vehicle(veh, "7-8", 8, ones, tm)
        assert v.trans_num_gears == 8
        ref = simulate(veh.replace(trans_num_gears=8), hwfet).summary["fuel_kwh"]
        assert simulate(v, hwfet).summary["fuel_kwh"] == pytest.approx(ref, rel=1e-6)
    assert epa.engine_map.extended_vehicle(veh, "CVT", 1, ones, epa.TransModel.GEARS_POOLED).trans_num_gears is None
    assert epa.engine_map.extended_vehicle(veh, "7-8", 8, ones, epa.TransModel.GROUP_MAPS).trans_num_gears is None
    # The gear-count model acts only above 20 % of rated output (report 3.2): the HWFET never
    # gets there with a ~150 kW engine (fuel unchanged), the US06 does (8 gears: less fuel).
    assert ref == pytest.approx(simulate(veh, hwfet).summary["fuel_kwh"], rel=1e-12)
    us06 = load_cycle("us06")
    assert simulate(veh.replace(trans_num_gears=8), us06).summary["fuel_kwh"] < simulate(veh, us06).summary["fuel_kwh"]


def test_residual_fit_recovers_a_known_correction(fleet):
    # Synthetic "measurements" made by the gear-count model with a known residual efficiency
    # multiplier of 1.1 everywhere: the pooled residual fit on top of the same gear-count
    # model must give ~1.1 back.  Tolerance 2 %: the smoothness penalty is zero for a
    # constant map, and the engine samples the map on its own grid (< 1.5 %, see
    # test_map_features_predict_the_corrected_map).
    t = fleet.tests.reset_index(drop=True).copy()
    veh = list(fleet.vehicles)
    cyc = load_cycle("hwfet")
    keep = (t["powertrain"] == Powertrain.CONV.value).to_numpy()
    t["split"] = "fit"
    for col in ("meas_bag2", "meas_bag3", "meas_us06"):
        t[col] = np.nan
    for i in np.flatnonzero(keep):
        v = epa.engine_map.extended_vehicle(veh[i], t.loc[i, "trans_group"], t.loc[i, "gears"],
                                 {"CVT": 1.1, "stepped": 1.1}, epa.TransModel.GEARS_POOLED)
        s = simulate(v, cyc).summary
        t.loc[i, "meas_hwfet"] = s["dist_mi"] / (s["fuel_kwh"] / units.KWH_PER_GGE)
    maps = epa.engine_map.fit_transmission_maps(veh, t, min_rows=1, trans_model=epa.TransModel.GEARS_POOLED)
    stepped = np.array(maps["stepped"])
    # the knots where the HWFET burns its fuel (4 % and 10 % output) are well determined; the
    # 20 % / 40 % knots get almost no HWFET fuel and follow the smoothness penalty
    assert stepped[2:4] == pytest.approx(1.1, rel=0.02)
    # and the refitted model reproduces the synthetic measurements (1.5 %: engine grid, above)
    for i in np.flatnonzero(keep):
        if t.loc[i, "trans_group"] == "CVT":
            continue
        v = epa.engine_map.extended_vehicle(veh[i], t.loc[i, "trans_group"], t.loc[i, "gears"], maps,
                                 epa.TransModel.GEARS_POOLED)
        assert simulate(v, cyc).summary["mpgge"] == pytest.approx(t.loc[i, "meas_hwfet"], rel=0.015)


def test_cli_trans_model_option(tmp_path, capsys):
    # validate-fleet --trans-model gears_pooled runs the gear-count model; a bad name is refused.
    from fastsim_panel.cli import main
    from fastsim_panel.cli import validate_fleet as cli_vf

    assert set(cli_vf._TRANS_MODEL_NAMES) == {m.name.lower() for m in epa.TransModel}
    xlsx = tmp_path / "fleet.xlsx"
    assert main(["import-epa", str(SUBSET), "--out", str(xlsx)]) == 0
    csv = tmp_path / "v.csv"
    assert main(["validate-fleet", "--fleet", str(xlsx), "--out", str(csv), "--physics", "extended",
                 "--trans-model", "gears_pooled", "--limit", "3", "--no-progress"]) == 0
    assert csv.exists()
    with pytest.raises(SystemExit):
        main(["validate-fleet", "--fleet", str(xlsx), "--out", str(tmp_path / "w.csv"), "--trans-model", "x"])
