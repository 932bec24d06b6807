"""Prototype: battery-electric vehicles from the list's public fields, charge-depleting tests.

Vehicle: test mass = ETW, road load from target A/B/C (epa.road_load.road_load_to_drag_rr), motor =
rated power (a rated power below 60 hp is implausible for a BEV and replaced by 150 kW,
listed), battery 100 kWh (capacity not in the list; big enough for any cycle), battery
power = motor power, FASTSim defaults for the rest.  Energy from the wall =
battery energy / charger efficiency (FASTSim's chg_eff, 0.86; EPA's CD values are from the
AC recharge energy, SAE J1634).  MPGe = 33.705 kWh per gallon equivalent (EPA).

Rows whose "MPG" is below 60 are kWh/100 mi (e.g. Ioniq 5 UDDS 22.4 vs Highway 27.4: a BEV
uses *less* energy per mile on the UDDS, so in MPGe it would be the other way round); they are
listed and compared after conversion, separately.

    python benchmarks/research/proto_bev.py
"""
from __future__ import annotations

import numpy as np
import pandas as pd

from fastsim_panel import epa
from fastsim_panel.cycle import load_cycle
from fastsim_panel.engine import simulate
from fastsim_panel.epa import family as epa_family
from fastsim_panel.epa import units
from fastsim_panel.vehicle import Powertrain, Vehicle

KWH_PER_GAL_EQ = 33.705
CHG_EFF = 0.86
KWH100_MAX = 60.0
KEY = ["make", "model", "test_vehicle_id", "config", "etw_lb", "rated_hp", "a_lbf", "b_lbf_per_mph", "c_lbf_per_mph2"]


def bev_vehicle(c, chg_eff=CHG_EFF) -> tuple[Vehicle, str]:
    note = ""
    rated_kw = float(c.rated_hp) * epa.base_vehicles.KW_PER_HP
    if not rated_kw >= 60 * epa.base_vehicles.KW_PER_HP:
        note = f"rated {c.rated_hp} hp implausible, 150 kW used"
        rated_kw = 150.0
    frontal = epa.base_vehicles.FRONTAL_AREA_M2_BY_CLASS.get(c.vehicle_class, 2.8)
    mass = float(c.etw_lb) * units.KG_PER_LB
    drag, rr = epa.road_load.road_load_to_drag_rr(c.a_lbf, c.b_lbf_per_mph, c.c_lbf_per_mph2, mass, frontal)
    v = Vehicle(name=f"{c.make} {c.model}", year=2022, powertrain=Powertrain.BEV, fc_max_power_kw=0.0,
                mc_max_power_kw=rated_kw, ess_max_power_kw=rated_kw, ess_max_energy_kwh=100.0,
                drag_coef=drag, frontal_area_m2=frontal, wheel_rr_coef=rr, mass_override_kg=mass,
                drive_axle_weight_frac=epa.base_vehicles._DRIVE_AXLE_FRAC.get(c.drive_code, 0.61), glider_mass_kg=1.0,
                chg_eff=chg_eff)
    return v, note


def main():
    df = epa.read_test_cars()
    el = df[(df.fuel == "Electricity") & df.procedure_desc.isin(["Charge Depleting UDDS", "Charge Depleting Highway"])]
    cyc = {"Charge Depleting UDDS": load_cycle("udds"), "Charge Depleting Highway": load_cycle("hwfet")}
    fam = epa_family.family_of(df[["make", "model", "test_vehicle_id"]].to_dict("records"))
    recs, odd = [], []
    for _key, g in el.groupby(KEY, sort=False):
        c = g.iloc[0]
        v, note = bev_vehicle(c)
        split = epa_family.split_of_family(fam[epa_family.nameplate_key(c.make, c.model)])
        for proc, gp in g.groupby("procedure_desc"):
            vals = gp.fe_mpg.to_numpy(float)
            kwh100 = vals < KWH100_MAX
            r = simulate(v, cyc[proc])
            wall = r.summary["kwh_per_mi"] / CHG_EFF
            mod = KWH_PER_GAL_EQ / wall
            for val, isk in zip(vals, kwh100, strict=True):
                meas = KWH_PER_GAL_EQ * 100.0 / val if isk else val
                rec = {"make": c.make, "model": c.model, "etw_lb": c.etw_lb, "hp": c.rated_hp, "proc": proc,
                       "split": split, "listed": val, "kwh100_unit": bool(isk), "meas_mpge": meas,
                       "model_mpge": mod, "err_pct": 100 * (meas / mod - 1), "note": note,
                       "trace_miss": r.summary.get("trace_miss_mps")}
                recs.append(rec)
                if isk or note:
                    odd.append(rec)
    r = pd.DataFrame(recs)
    r.to_csv("/tmp/fr/bev.csv", index=False)
    print("rows with kWh/100 mi values or implausible power:")
    print(pd.DataFrame(odd)[["make", "model", "proc", "listed", "hp", "note"]].to_string())
    for label, sel in (("MPGe rows only", ~r.kwh100_unit), ("all rows (kWh/100 mi converted)", r.kwh100_unit | True)):
        print(f"\n{label}:")
        for split in ("fit", "holdout", "all"):
            for proc in cyc:
                s = r[sel & (r.proc == proc) & ((r.split == split) | (split == "all"))]
                e = s.err_pct
                print(f"  {split:8s} {proc:26s} n={len(e):3d} within 10 %: {100 * (e.abs() <= 10).mean():5.1f} "
                      f"within 5 %: {100 * (e.abs() <= 5).mean():5.1f} median {e.median():+.1f} %")
    print("\nsensitivity: median error vs charger efficiency (all MPGe rows):")
    for ce in (0.80, 0.86, 0.90, 0.95):
        print(f"  chg_eff {ce}: UDDS {(100 * (r[~r.kwh100_unit & (r.proc.str.contains('UDDS'))].meas_mpge / (r.model_mpge * ce / CHG_EFF) - 1)).median():+.1f} %, "
              f"HWY {(100 * (r[~r.kwh100_unit & (r.proc.str.contains('High'))].meas_mpge / (r.model_mpge * ce / CHG_EFF) - 1)).median():+.1f} %")


def variants():
    """Physical variants (nothing fitted; all rows are out of sample): dyno aux load 0.3 kW
    (no HVAC, lights on the dyno), charger 0.90 (level-2 AC charging), and a motor map in
    absolute power: a large (or multi-) motor at light load is as efficient as a 100 kW motor
    at the same power (``mc_eff(P) = map(P / min(P_rated, 100 kW))``), instead of FASTSim's map
    in fractions of rated power, which puts a 400 kW motor cruising at 2 % output at low
    efficiency."""
    from fastsim_panel.vehicle import mc_eff_map

    df = epa.read_test_cars()
    el = df[(df.fuel == "Electricity") & df.procedure_desc.isin(["Charge Depleting UDDS", "Charge Depleting Highway"])]
    cyc = {"Charge Depleting UDDS": load_cycle("udds"), "Charge Depleting Highway": load_cycle("hwfet")}
    fam = epa_family.family_of(df[["make", "model", "test_vehicle_id"]].to_dict("records"))
    for label, aux, ce, absmap in (("default", 0.7, 0.86, False), ("aux 0.3 kW, charger 0.90", 0.3, 0.90, False),
                                    ("+ motor map in absolute power", 0.3, 0.90, True)):
        recs = []
        for _key, g in el.groupby(KEY, sort=False):
            c = g.iloc[0]
            v, _ = bev_vehicle(c, ce)
            v = v.replace(aux_power_kw=aux)
            if absmap:
                frac, eff = mc_eff_map(v)
                scale = min(v.mc_max_power_kw, 100.0) / v.mc_max_power_kw
                grid = np.union1d(frac, np.linspace(0, 1, 101))
                v = v.replace(mc_power_out_frac=tuple(float(x) for x in grid),
                              mc_eff_map=tuple(float(e) for e in np.interp(np.minimum(grid / scale, 1.0), frac, eff)))
            split = epa_family.split_of_family(fam[epa_family.nameplate_key(c.make, c.model)])
            for proc, gp in g.groupby("procedure_desc"):
                r = simulate(v, cyc[proc])
                mod = KWH_PER_GAL_EQ / (r.summary["kwh_per_mi"] / ce)
                for val in gp.fe_mpg.to_numpy(float):
                    if val < KWH100_MAX:
                        continue
                    recs.append({"proc": proc, "split": split, "err": 100 * (val / mod - 1), "hp": c.rated_hp})
        r = pd.DataFrame(recs)
        print(f"\n{label}: (MPGe rows)")
        for split in ("fit", "holdout"):
            for proc in cyc:
                e = r[(r.split == split) & (r.proc == proc)].err
                print(f"  {split:8s} {proc:26s} n={len(e):3d} within 10 %: {100 * (e.abs() <= 10).mean():5.1f} median {e.median():+.1f} %")
        print("  Spearman(err, rated hp):", round(r.err.rank().corr(r.hp.rank()), 2))


if __name__ == "__main__":
    main()
    variants()
