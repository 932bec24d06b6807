"""SC03 air-conditioning test, battery-electric vehicles and the family split of the EPA fleet.

Subset: tests/data/epa/tstcar_subset.csv (see its SOURCE.txt): three configurations with SC03
tests (Chevrolet Colorado ZR2, Lexus RC F, Lexus ES 300h) and one battery-electric
configuration (Lucid Air Dream R, charge-depleting UDDS and highway).
"""

from __future__ import annotations

import math
from pathlib import Path

import pandas as pd
import pytest

from fastsim_panel import epa, units
from fastsim_panel.cycle import load_cycle
from fastsim_panel.engine import simulate
from fastsim_panel.vehicle import Powertrain

SUBSET = Path(__file__).parent / "data" / "epa" / "tstcar_subset.csv"


@pytest.fixture(scope="module")
def fleet():
    # the list's values as they are (no EER correction): the tests compare with its rows
    return epa.build_fleet(epa.read_test_cars(SUBSET), exclude=("phev", "fcev"), eer_correction=False)


def test_sc03_cycle_bundled():
    cyc = load_cycle("sc03")
    # EPA: 596 s of driving, 3.6 mi, top speed 54.8 mph (40 CFR 86 App. I)
    assert cyc.time_s[-1] == pytest.approx(600.0)
    assert cyc.dist_m / units.M_PER_MI == pytest.approx(3.58, abs=0.03)
    assert cyc.speed_mps.max() / units.MPS_PER_MPH == pytest.approx(54.8, abs=0.1)


def test_sc03_measured_kept_unless_left_out(fleet):
    plain = epa.build_fleet(epa.read_test_cars(SUBSET), exclude=["sc03"])
    assert "meas_sc03" not in plain.tests.columns or plain.tests.meas_sc03.isna().all()
    have = fleet.tests[fleet.tests.meas_sc03.notna()]
    assert sorted(have.model) == ["COLORADO ZR2 4WD", "ES 300h", "RC F"]
    # harmonic mean of the SC03 rows of the Colorado (its csv rows, independent of the import)
    df = epa.read_test_cars(SUBSET)
    col = have[have.model == "COLORADO ZR2 4WD"].iloc[0]
    sc = df[df.csv_row.isin([int(x) for x in col.csv_rows.split(",")]) & (df.category == "SC03")].fe_mpg
    to_gge = 33.7 / 37.657 if col.fuel_kind == "diesel" else 1.0  # per gallon of diesel -> per gge
    assert col.meas_sc03 == pytest.approx(to_gge * len(sc) / (1.0 / sc).sum(), rel=1e-3)


def test_sc03_ac_costs_fuel(fleet):
    # The AC on a 35 degC, 850 W/m2 SC03 costs fuel: the FASTSim Validation Report's 2011 Ford
    # Fusion gives 26.0 mpg without and 19.6 mpg with AC (a 25 % fuel increase).  The model must
    # go the same direction with an AC share of 5-40 % of the fuel on every SC03 vehicle.
    cycles = epa.ftp.load_procedure_cycles()
    for veh, row in zip(fleet.vehicles, fleet.tests.itertuples(), strict=True):
        if not math.isfinite(row.meas_sc03) or row.powertrain != "Conv":
            continue
        p = epa.cold_start.engine_thermal_params(veh, row.displacement_l, epa.fitted.DEFAULT_COLD_START_STRENGTH)
        on = epa.sc03.sc03_mpgge(veh, cycles, None, p, ac=True)[0]
        off = epa.sc03.sc03_mpgge(veh, cycles, None, p, ac=False)[0]
        assert 0.05 < 1.0 - on / off < 0.40, (row.name, on, off)
        # a lower COP costs more fuel
        worse = epa.sc03.sc03_mpgge(veh, cycles, None, p, ac=True, ac_cop=1.0)[0]
        assert worse < on


def test_sc03_rows_in_validation(fleet):
    rows, fitted = epa.validate_fleet(fleet.vehicles, fleet.tests, progress=False)
    sc = rows[rows.procedure.isin(["sc03", "sc03_no_ac"])]
    assert set(sc.physics) == {"base", "thermal", "extended"}
    assert sc[sc.physics == "base"].procedure.unique().tolist() == ["sc03"]  # FASTSim has no AC
    w = sc[sc.physics == "extended"].pivot_table(index="name", columns="procedure", values="modelled_mpgge")
    assert len(w) == 3 and (w["sc03"] < w["sc03_no_ac"]).all()
    assert fitted["sc03_ac_cop"] == epa.fitted.DEFAULT_SC03_AC_COP and fitted["friction_kw_per_l"] == epa.fitted.DEFAULT_FRICTION_KW_PER_L


def test_bev_built_from_public_fields(fleet):
    df = epa.read_test_cars(SUBSET)
    i = fleet.tests.index[fleet.tests.powertrain == "BEV"]
    assert len(i) == 1
    veh, row = fleet.vehicles[i[0]], fleet.tests.loc[i[0]]
    src = df[df.csv_row == int(row.csv_rows.split(",")[0])].iloc[0]
    assert veh.powertrain is Powertrain.BEV
    assert veh.mc_max_power_kw == pytest.approx(src.rated_hp * 0.7457, rel=1e-4)
    assert veh.mass_override_kg == pytest.approx(src.etw_lb * 0.45359237)
    assert veh.aux_power_kw == 0.3 and veh.chg_eff == 0.90
    # measured: harmonic mean of the charge-depleting UDDS rows, MPGe
    cd = df[(df.fuel == "Electricity") & (df.procedure_desc == "Charge Depleting UDDS")
            & (df.model == src.model)].fe_mpg
    assert row.meas_cd_udds == pytest.approx(len(cd) / (1.0 / cd).sum(), rel=1e-9)
    # left out on request: the configuration is rejected with the reason
    plain = epa.build_fleet(df, exclude=["bev"])
    assert "battery-electric vehicle: left out" in " | ".join(plain.rejected.reason)
    assert "BEV" not in set(plain.tests.powertrain)


def test_bev_mpge_from_the_wall(fleet):
    i = int(fleet.tests.index[fleet.tests.powertrain == "BEV"][0])
    veh = fleet.vehicles[i]
    r = simulate(veh, load_cycle("udds"))
    expect = 33.7 / (r.summary["kwh_per_mi"] / 0.90)  # EPA: 33.7 kWh per gallon equivalent
    rows, _ = epa.validate_fleet([veh], fleet.tests.iloc[[i]], physics=(epa.Physics.EXTENDED,), progress=False)
    got = rows[rows.procedure == "cd_udds"].modelled_mpgge.iloc[0]
    assert got == pytest.approx(expect, rel=2e-3)
    # FASTSim defaults (aux 0.7 kW, charger 0.86) use more energy: lower MPGe
    base, _ = epa.validate_fleet([veh], fleet.tests.iloc[[i]], physics=(epa.Physics.BASE,), progress=False)
    assert base[base.procedure == "cd_udds"].modelled_mpgge.iloc[0] < got


def test_unit_error_rows_flagged():
    # kWh/100 mi filed as MPGe (the 2022 list's Ioniq 5: UDDS 22.4, highway 27.4)
    assert epa.fleet.kwh_per_100mi_suspect(22.4) and epa.fleet.kwh_per_100mi_suspect(27.4)
    assert not epa.fleet.kwh_per_100mi_suspect(120.0) and not epa.fleet.kwh_per_100mi_suspect(math.nan)
    df = epa.read_test_cars(SUBSET)
    j = df.index[(df.fuel == "Electricity") & (df.procedure_desc == "Charge Depleting UDDS")][0]
    df.loc[j, "fe_mpg"] = 22.4
    f = epa.build_fleet(df)
    flagged = f.skipped_tests[f.skipped_tests.reason.str.startswith("unit error")]
    assert flagged.csv_row.tolist() == [int(df.loc[j, "csv_row"])]
    assert "kWh/100 mi" in flagged.reason.iloc[0]


def test_family_split_joins_twins():
    df = pd.DataFrame({"make": ["Chevrolet", "GMC", "Ford", "Lincoln"],
                       "model": ["Tahoe 4WD", "Yukon 2WD", "Ford Explorer", "Aviator AWD"],
                       "test_vehicle_id": ["a", "b", "c", "d"]})
    fs = epa.fleet.family_split(df)
    assert fs["CHEVROLET TAHOE"] == fs["GMC YUKON"]
    assert fs["FORD EXPLORER"][0] == fs["LINCOLN AVIATOR"][0] == "FORD EXPLORER"
    assert fs["FORD EXPLORER"][1] == epa.family.split_of_family("FORD EXPLORER")
