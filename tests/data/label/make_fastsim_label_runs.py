"""Generate fastsim_label_runs.csv with the real FASTSim 2.1.5 (run with /work/benchenv/bin/python).

For every PHEV and BEV of FASTSim's vehicle database, record the inputs the label procedure
takes from the simulated tests (distance, fuel energy, battery energy, SOC) and the vehicle
numbers it uses, next to FASTSim's own label outputs.  tests/test_label_pure.py feeds the
inputs to fastsim_panel.label and compares with the outputs: the label arithmetic is then
checked independently of the simulation engine.
"""

import csv
import sys

import numpy as np
from fastsim import simdrivelabel, vehicle

rows = []
for sel in range(1, 71):
    try:
        veh = vehicle.Vehicle.from_vehdb(sel)
    except Exception as exc:  # noqa: BLE001 -- generation script, report and go on
        print(sel, exc, file=sys.stderr)
        continue
    if veh.veh_pt_type not in ("PHEV", "BEV"):
        continue
    out, sd = simdrivelabel.get_label_fe(veh.to_rust(), use_rust=True, full_detail=True)
    row = dict(selection=sel, name=veh.scenario_name, pt=veh.veh_pt_type, veh_year=int(veh.veh_year),
               veh_kg=veh.veh_kg, ess_max_kwh=veh.ess_max_kwh, min_soc=veh.min_soc, max_soc=veh.max_soc,
               max_regen=veh.max_regen, mc_peak_eff=veh.mc_peak_eff, fs_kwh=veh.fs_kwh, chg_eff=veh.chg_eff)
    for key in ("udds", "hwy"):
        if veh.veh_pt_type == "PHEV":
            pc = out["phev_calcs"][key]
            s = sd[key]  # after get_label_fe: the charge-sustaining run
            row[f"{key}_cd_kwh_per_mi"] = pc["cd_ess_kWh__mi"]
            row[f"{key}_cd_dist_mi"] = pc["totalCdMiles"] / pc["cdCycs"]
            row[f"{key}_cs_dist_mi"] = float(np.sum(s.dist_mi))
            row[f"{key}_cs_fuel_kwh"] = pc["csFsKwh"]
            row[f"{key}_cs_soc_min"] = float(np.min(s.soc))
            row[f"{key}_adj_cd_miles"] = pc["adjCdMiles"]
        else:
            row[f"{key}_kwh_per_mi"] = out[f"lab{'Udds' if key == 'udds' else 'Hwy'}KwhPerMile"]
    for k in ("labUddsMpgge", "labHwyMpgge", "labCombMpgge", "adjUddsMpgge", "adjHwyMpgge", "adjCombMpgge",
              "labUddsKwhPerMile", "labHwyKwhPerMile", "labCombKwhPerMile", "adjUddsKwhPerMile",
              "adjHwyKwhPerMile", "adjCombKwhPerMile", "netRangeMiles", "UF"):
        row[k] = float(out.get(k, np.nan))
    rows.append(row)

keys = sorted({k for r in rows for k in r}, key=lambda k: next(i for i, r in enumerate(rows) if k in r) * 1000
              + list(next(r for r in rows if k in r)).index(k))
with open("fastsim_label_runs.csv", "w", newline="") as fh:
    w = csv.DictWriter(fh, fieldnames=keys)
    w.writeheader()
    w.writerows(rows)
print(len(rows), "rows")
