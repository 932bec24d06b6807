"""Label fuel economy and 0-60 through the engine, against the real FASTSim 2.1.5.

Reference: tests/data/label/fastsim_2_1_5_label_fe.csv (FASTSim 2.1.5 get_label_fe on its
vehicle database and vehdb files; SOURCE.txt there).  Vehicles are built from the same
FASTSim files with the engine tests' helper.  "auto" = FASTSim's choice of coefficients.
"""

import math
import sys
from pathlib import Path

import pandas as pd
import pytest

sys.path.insert(0, str(Path(__file__).parent))
import fastsim_csv as fc  # noqa: E402

from fastsim_panel.label import LABEL_COLUMNS, label_fe  # noqa: E402

REF = pd.read_csv(Path(__file__).parent / "data" / "label" / "fastsim_2_1_5_label_fe.csv")

#: rows where FASTSim's number is a convention, not a result
BEYOND = {
    # never reaches 60 mph (100 cc motorcycle, top speed ~ 55 mph): FASTSim prints a message and
    # returns a 1000 s penalty; this project returns NaN ("not reached")
    ("FASTSim_py_veh_db.csv#38", "accel_0_60_s"),
    ("vehdb/2020_Hero_Splendor+_100cc_2W.csv", "accel_0_60_s"),
}


@pytest.fixture(scope="module")
def results():
    return [(r, label_fe(fc.vehicle_for_source(r.vehicle_source), "auto")) for _, r in REF.iterrows()]


def _err_pct(mine, ref):
    return 100.0 * abs(mine / ref - 1.0)


def _main_metric(r, out):
    if r.powertrain == "BEV":
        return out.adj_comb_kwh_per_mi, r.adj_comb_kwh_per_mi
    return out.adj_comb_mpgge, r.adj_comb_mpgge


def test_adjusted_combined_within_1pct(results):
    errs = {r.vehicle_source: _err_pct(*_main_metric(r, out)) for r, out in results}
    within = sum(e <= 1.0 for e in errs.values()) / len(errs)
    beyond = {k: round(e, 3) for k, e in errs.items() if not e <= 1.0}
    # brief: within 1 % of FASTSim for >= 95 % of vehicles (the same physics: differences are
    # float order and unit rounding, ~0.1 %)
    assert within >= 0.95, beyond
    assert len(errs) == 99


def test_accel_0_60_within_1pct(results):
    errs = {}
    for r, out in results:
        if (r.vehicle_source, "accel_0_60_s") in BEYOND:
            assert r.accel_0_60_s == 1000.0 and math.isnan(out.accel_0_60_s)
            continue
        errs[r.vehicle_source] = _err_pct(out.accel_0_60_s, r.accel_0_60_s)
    within = sum(e <= 1.0 for e in errs.values()) / len(errs)
    assert within >= 0.95, {k: e for k, e in errs.items() if not e <= 1.0}


@pytest.mark.parametrize("column", [c for c in LABEL_COLUMNS if c.startswith(("lab_", "adj_"))])
def test_every_label_column_within_1pct(results, column):
    # every number of the label (not just the combined ones), where FASTSim reports one
    n, bad = 0, {}
    for r, out in results:
        ref = getattr(r, column)
        if ref == 0:  # FASTSim writes 0 where a value does not apply (mpgge of a BEV)
            assert math.isnan(getattr(out, column)) or getattr(out, column) == 0
            continue
        n += 1
        e = _err_pct(getattr(out, column), ref)
        if not e <= 1.0:
            bad[r.vehicle_source] = e
    assert n > 0 and len(bad) <= 0.05 * n, bad


def test_range_within_1pct(results):
    errs = {r.vehicle_source: _err_pct(out.range_mi, r.net_range_miles)
            for r, out in results if r.powertrain in ("BEV", "PHEV")}
    assert len(errs) == 33
    assert sum(e <= 1.0 for e in errs.values()) >= 0.95 * len(errs), errs


def test_default_adjustment_is_fastsims_rule():
    r = REF[REF.vehicle_name == "2016 TOYOTA Corolla 4cyl 2WD"].iloc[0]
    veh = fc.vehicle_for_source(r.vehicle_source)
    default = label_fe(veh, accel=False)
    out17 = label_fe(veh, "2017", accel=False)
    out08 = label_fe(veh, "2008", accel=False)
    # FASTSim 2.1.5 (simdrivelabel.get_label_fe) takes the 2008 set before model year 2017
    assert default.adjustment == "2008" and out17.adjustment == "2017" and out08.adjustment == "2008"
    assert default.adj_comb_mpgge == pytest.approx(r.adj_comb_mpgge, rel=0.01)
    # FASTSim uses 2008 for this 2016 car: ours with "2008" matches it (float/unit rounding, 1 %)
    assert out08.adj_comb_mpgge == pytest.approx(r.adj_comb_mpgge, rel=0.01)
    # 2017 coefficients give lower adjusted city fuel economy for the same lab value (hand:
    # 0.004091 + 1.1601/37 = 0.035445 > 0.003259 + 1.1805/37 = 0.035164 gal/mi)
    assert out17.adj_udds_mpgge < out08.adj_udds_mpgge
    assert out17.lab_udds_mpgge == out08.lab_udds_mpgge
    assert math.isnan(out17.accel_0_60_s)


def test_bundled_workbook_vehicles_match_fastsim(bundled_workbook):
    # the label command reads the bundled workbook: its 70 vehicles (FASTSim_py_veh_db.csv) must give
    # FASTSim's label too (1 %, as above); 60 mph never reached only for the 100 cc motorcycle
    vehicles = bundled_workbook.vehicles
    rows = REF[REF.vehicle_source.str.startswith("FASTSim_py_veh_db.csv#")]
    assert len(rows) == 70
    bad = {}
    for _, r in rows.iterrows():
        out = label_fe(vehicles[r.vehicle_name], "auto")
        e_fe = _err_pct(*_main_metric(r, out))
        e_acc = 0.0 if (r.vehicle_source, "accel_0_60_s") in BEYOND else _err_pct(out.accel_0_60_s, r.accel_0_60_s)
        if not (e_fe <= 1.0 and e_acc <= 1.0):
            bad[r.vehicle_name] = (e_fe, e_acc)
    assert len(bad) <= 0.05 * len(rows), bad


def test_label_many_equals_label_fe():
    # one parallel engine call for several vehicles gives exactly the single-vehicle results
    from fastsim_panel.label import label_many

    names = ["2016 TOYOTA Corolla 4cyl 2WD", "2016 Toyota Prius Two FWD", "2016 CHEVROLET Volt", "2016 Leaf 24 kWh"]
    vehs = [fc.vehicle_for_source(REF[REF.vehicle_name == n].vehicle_source.iloc[0]) for n in names]
    many = label_many(vehs, "auto")
    for v, m in zip(vehs, many, strict=True):
        one = label_fe(v, "auto")
        for k, x in one.as_dict().items():
            y = m.as_dict()[k]
            assert x == y or (isinstance(x, float) and math.isnan(x) and math.isnan(y)), (v.name, k)


def test_readme_figures_adjusted_combined_within_0_15pct_for_every_vehicle(results):
    # README "Accuracy": EPA-adjusted combined label within 0.15 % of FASTSim 2.1.5 for all
    # 99 vehicles (regression floor of that claim; measured worst 0.04 %: the 1609.344 vs
    # 1609.00 m/mi constant is 0.021 %)
    errs = {r.vehicle_source: _err_pct(*_main_metric(r, out)) for r, out in results}
    assert len(errs) == 99
    assert max(errs.values()) <= 0.15, {k: e for k, e in errs.items() if e > 0.15}


def test_readme_figures_0_60_within_0_01pct(results):
    # README "Accuracy": 0-60 mph within 0.01 % of FASTSim 2.1.5 (97 vehicles; the two 100 cc
    # motorcycles never reach 60 mph); measured worst 0.008 % (0.1 s steps, interpolated)
    errs = {r.vehicle_source: _err_pct(out.accel_0_60_s, r.accel_0_60_s)
            for r, out in results if (r.vehicle_source, "accel_0_60_s") not in BEYOND}
    assert len(errs) == 97
    assert max(errs.values()) <= 0.01, {k: e for k, e in errs.items() if e > 0.01}
