"""EPA label arithmetic, checked without the simulation engine.

Expected values: EPA's published coefficients by hand, and the real FASTSim 2.1.5's
label outputs for the simulated inputs it used (tests/data/label, see SOURCE.txt).
"""

import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from fastsim_panel import label as lab
from fastsim_panel.vehicle import Powertrain, Vehicle

DATA = Path(__file__).parent / "data" / "label"
REF = pd.read_csv(DATA / "fastsim_2_1_5_label_fe.csv")
RUNS = pd.read_csv(DATA / "fastsim_label_runs.csv")


def test_coefficients_are_epas():
    # 40 CFR 600.210-08 / -12 derived 5-cycle: city 0.003259 + 1.1805/x; highway 0.001376 + 1.3466/x
    c = lab.adjustment_coefficients("2008")
    assert (c.city_intercept, c.city_slope, c.hwy_intercept, c.hwy_slope) == (0.003259, 1.1805, 0.001376, 1.3466)
    # 2017 update (EPA, 81 FR 73478): city 0.004091 + 1.1601/x; highway 0.003191 + 1.2945/x
    c = lab.adjustment_coefficients("2017")
    assert (c.city_intercept, c.city_slope, c.hwy_intercept, c.hwy_slope) == (0.004091, 1.1601, 0.003191, 1.2945)
    assert lab.adjustment_coefficients("auto", 2016).name == "2008"
    assert lab.adjustment_coefficients("auto", 2017).name == "2017"
    assert lab.adjustment_coefficients("auto", 0).name == "2008"  # FASTSim: unknown year = 0
    with pytest.raises(ValueError, match="adjustment"):
        lab.adjustment_coefficients("2012")


def test_hand_calculation():
    # lab 40 mpg city, 60 mpg highway, 2017 coefficients, by hand:
    # city 1/(0.004091 + 1.1601/40) = 1/0.0330935 = 30.2174; hwy 1/(0.003191 + 1.2945/60) = 1/0.024766 = 40.3779
    # (tolerance 1e-4: the hand arithmetic is carried to 4 decimals)
    c = lab.adjustment_coefficients("2017")
    city = lab.adjust_mpgge(40, c.city_intercept, c.city_slope)
    hwy = lab.adjust_mpgge(60, c.hwy_intercept, c.hwy_slope)
    assert city == pytest.approx(30.2174, abs=1e-4)
    assert hwy == pytest.approx(40.3779, abs=1e-4)
    # combined 1/(0.55/30.2174 + 0.45/40.3779) = 1/(0.0182014 + 0.0111447) = 34.0760
    assert lab.combine_mpgge(city, hwy) == pytest.approx(34.0760, abs=1e-4)
    assert lab.combine_kwh_per_mi(0.2, 0.3) == pytest.approx(0.245)


def test_electric_cap():
    # a very efficient EV: 0.1 kWh/mi = 337 mpgge lab; 2017 city 1/(0.004091 + 1.1601/337) = 132.8,
    # below 0.7 x 337 = 235.9, so the cap applies: adjusted 33.7 / 235.9 = 0.142857 kWh/mi (= 0.1 / 0.7)
    c = lab.adjustment_coefficients("2017")
    assert lab.adjust_kwh_per_mi(0.1, c.city_intercept, c.city_slope) == pytest.approx(0.1 / 0.7, rel=1e-12)
    # a thirsty one: 1 kWh/mi = 33.7 mpgge: 1/(0.004091 + 1.1601/33.7) = 26.01 > 0.7 x 33.7 = 23.59 -> no cap
    adj = lab.adjust_kwh_per_mi(1.0, c.city_intercept, c.city_slope)
    assert adj == pytest.approx(33.7 * (0.004091 + 1.1601 / 33.7), rel=1e-12)


def test_utility_factor_steps():
    # SAE J2841 table points as shipped with FASTSim: UF(0)=0, UF(1 mi)=0.02455; step interpolation
    assert lab.utility_factor(0) == 0
    assert lab.utility_factor(1) == pytest.approx(0.02455)
    assert lab.utility_factor(2.99) == pytest.approx(0.02455)
    assert lab.utility_factor(1e4) == 1.0
    uf = lab.utility_factor(np.linspace(0, 1200, 500))
    assert np.all(np.diff(uf) >= 0)


@pytest.mark.parametrize("pt", ["Conv", "HEV"])
def test_conv_hev_adjustment_matches_fastsim(pt):
    # FASTSim's adjusted values from its own lab values (all Conv / HEV rows of the reference),
    # with FASTSim's year rule: exact to float round-off
    rows = REF[REF.powertrain == pt]
    assert len(rows) >= 10
    n_2008 = 0
    for _, r in rows.iterrows():
        errs = {}
        for name in ("2008", "2017"):
            c = lab.adjustment_coefficients(name)
            au = lab.adjust_mpgge(r.lab_udds_mpgge, c.city_intercept, c.city_slope)
            ah = lab.adjust_mpgge(r.lab_hwy_mpgge, c.hwy_intercept, c.hwy_slope)
            errs[name] = max(abs(au / r.adj_udds_mpgge - 1), abs(ah / r.adj_hwy_mpgge - 1),
                             abs(lab.combine_mpgge(au, ah) / r.adj_comb_mpgge - 1))
        assert min(errs.values()) < 1e-12, r.vehicle_name
        n_2008 += errs["2008"] < 1e-12
        assert lab.combine_mpgge(r.lab_udds_mpgge, r.lab_hwy_mpgge) == pytest.approx(r.lab_comb_mpgge, rel=1e-12)
    assert 0 < n_2008 < len(rows)  # both sets are in use


def _vehicle(r) -> Vehicle:
    return Vehicle(name=r["name"], powertrain=Powertrain(r.pt), year=int(r.veh_year) or None,
                   ess_max_energy_kwh=r.ess_max_kwh, min_soc=r.min_soc, max_soc=r.max_soc,
                   max_regen=r.max_regen, fs_energy_kwh=r.fs_kwh, chg_eff=r.chg_eff)


def test_bev_label_matches_fastsim():
    rows = RUNS[RUNS.pt == "BEV"]
    assert len(rows) >= 20
    for _, r in rows.iterrows():
        veh = _vehicle(r)
        # the label only uses kWh/mi: a 1-mile run carrying that energy reproduces it
        runs = {k: lab.CycleRun(dist_mi=1.0, fuel_kwh=0.0, battery_kwh=r[f"{k}_kwh_per_mi"]) for k in ("udds", "hwy")}
        out = lab.label_from_runs(veh, runs, "auto")
        # float round-off only
        for mine, theirs in (("adj_udds_kwh_per_mi", "adjUddsKwhPerMile"), ("adj_hwy_kwh_per_mi", "adjHwyKwhPerMile"),
                             ("adj_comb_kwh_per_mi", "adjCombKwhPerMile"), ("range_mi", "netRangeMiles"),
                             ("lab_comb_kwh_per_mi", "labCombKwhPerMile")):
            assert getattr(out, mine) == pytest.approx(r[theirs], rel=1e-10), (r["name"], mine)
        assert math.isnan(out.adj_comb_mpgge)


def test_phev_label_matches_fastsim():
    rows = RUNS[RUNS.pt == "PHEV"]
    assert len(rows) == 5
    for _, r in rows.iterrows():
        veh = _vehicle(r)
        runs = {}
        for k in ("udds", "hwy"):
            d_cd = r[f"{k}_cd_dist_mi"]
            runs[k] = lab.CycleRun(dist_mi=d_cd, fuel_kwh=0.0, battery_kwh=r[f"{k}_cd_kwh_per_mi"] * d_cd)
            runs[k + "_cs"] = lab.CycleRun(dist_mi=r[f"{k}_cs_dist_mi"], fuel_kwh=r[f"{k}_cs_fuel_kwh"],
                                           battery_kwh=0.0, soc_min=r[f"{k}_cs_soc_min"])
        out = lab.label_from_runs(veh, runs, "auto", mass_kg=r.veh_kg, mc_peak_eff=r.mc_peak_eff)
        # same inputs, same arithmetic: float round-off (the inputs went through CSV at 17 digits)
        for mine, theirs in (("lab_udds_mpgge", "labUddsMpgge"), ("lab_hwy_mpgge", "labHwyMpgge"),
                             ("lab_comb_mpgge", "labCombMpgge"), ("adj_udds_mpgge", "adjUddsMpgge"),
                             ("adj_hwy_mpgge", "adjHwyMpgge"), ("adj_comb_mpgge", "adjCombMpgge"),
                             ("lab_udds_kwh_per_mi", "labUddsKwhPerMile"), ("lab_hwy_kwh_per_mi", "labHwyKwhPerMile"),
                             ("adj_udds_kwh_per_mi", "adjUddsKwhPerMile"), ("adj_hwy_kwh_per_mi", "adjHwyKwhPerMile"),
                             ("adj_comb_kwh_per_mi", "adjCombKwhPerMile"), ("range_mi", "netRangeMiles"),
                             ("uf", "UF")):
            assert getattr(out, mine) == pytest.approx(r[theirs], rel=1e-9), (r["name"], mine)
        assert out.cd_range_mi == pytest.approx(0.55 * r.udds_adj_cd_miles + 0.45 * r.hwy_adj_cd_miles, rel=1e-9)


def test_phev_no_depletion_branch():
    # battery never leaves the regen buffer in the charge-sustaining run -> 1000 mi CD range (FASTSim)
    veh = Vehicle(name="x", powertrain=Powertrain.PHEV, ess_max_energy_kwh=10, min_soc=0.2, max_soc=0.9,
                  fs_energy_kwh=300)
    cd = lab.CycleRun(dist_mi=7.45, fuel_kwh=0.0, battery_kwh=1.5)
    cs = lab.CycleRun(dist_mi=7.45, fuel_kwh=5.0, battery_kwh=0.0, soc_min=0.89)
    out = lab.label_from_runs(veh, {"udds": cd, "hwy": cd, "udds_cs": cs, "hwy_cs": cs}, "2017",
                              mass_kg=1500, mc_peak_eff=0.95)
    assert out.cd_range_mi == 1000.0
    assert out.uf == pytest.approx(lab.utility_factor(1000.0))


def test_as_dict_column_order():
    d = lab.LabelResult("v", "Conv").as_dict()
    assert tuple(d)[: len(lab.LABEL_COLUMNS)] == lab.LABEL_COLUMNS
