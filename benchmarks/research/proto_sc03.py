"""Prototype: the SC03 air-conditioning test (40 CFR 1066.835) for conventional vehicles.

SC03: 596 s, 3.6 mi, 35 degC, 850 W/m2 solar load, 40 % RH, AC on; run after a
preconditioning drive and a 10-minute engine-off soak in the 35 degC cell (engine warm, cabin
heated by sun and cell).  Variants: no AC (warm engine, no thermal model: what the package
would do today); thermal model at 35 degC / 850 W/m2 with the engine warm (init None) and the
cabin's HVAC holding the set-point (the thermal sets' AC, COP 2); and both soaked at 35 degC
(engine cold-soaked at 35 degC: an upper bound on the warm-up part).

Cycle: /work/shared/data/cycles/sc03.csv (research only; the product would bundle it with
SOURCE.txt and the ADVISOR notice through tools/import_cycles.py).  Vehicles: EXTENDED
(defaults fitted on the old fit half, so the split reported here is the old one).

    python benchmarks/research/proto_sc03.py
"""
from __future__ import annotations

import numpy as np
import pandas as pd

from fastsim_panel import epa
from fastsim_panel.cycle import load_cycle
from fastsim_panel.engine import simulate

SC03 = "/work/shared/data/cycles/sc03.csv"


def main():
    df = epa.read_test_cars()
    fleet = epa.build_fleet(df, exclude=tuple(epa.FLEET_PARTS))
    t = fleet.tests
    sc = df[(df.category == "SC03") & df.fuel.isin(epa.testlist._FUEL_GASOLINE + epa.testlist._FUEL_DIESEL)]
    # SC03 rows are skipped tests of built vehicles: map them through the config key
    key_cols = epa.fleet._CONFIG_KEY
    tk = {tuple(str(x) for x in df.loc[df.csv_row == int(str(t.csv_rows[i]).split(",")[0]), key_cols].iloc[0]): i
          for i in range(len(t))}
    cyc = load_cycle(SC03)
    recs = []
    for r in sc.itertuples():
        i = tk.get(tuple(str(getattr(r, k)) for k in key_cols))
        if i is None or t.powertrain[i] != "Conv":
            continue
        veh = epa.engine_map.extended_vehicle(fleet.vehicles[i], t.trans_group[i], t.gears[i], epa.fitted.DEFAULT_TRANS_MAPS, epa.DEFAULT_TRANS_MODEL)
        p = epa.cold_start.engine_thermal_params(fleet.vehicles[i], t.displacement_l[i], epa.fitted.DEFAULT_COLD_START_STRENGTH)
        out = {"name": t.name[i], "split": t.split[i], "meas": r.fe_mpg, "fuel": t.fuel_kind[i]}
        out["no_ac"] = simulate(veh, cyc).summary["mpgge"]
        warm = simulate(veh, cyc, thermal=True, ambient_temp_c=35.0, solar_w_per_m2=850.0, thermal_params=p)
        out["ac_warm"] = warm.summary["mpgge"]
        out["ac_soak35"] = simulate(veh, cyc, thermal=True, ambient_temp_c=35.0, init_temp_c=35.0,
                                    solar_w_per_m2=850.0, thermal_params=p).summary["mpgge"]
        recs.append(out)
    r = pd.DataFrame(recs)
    r = r[r.fuel == "gasoline"]
    r.to_csv("/tmp/fr/sc03.csv", index=False)
    print(f"{len(r)} gasoline conventional SC03 tests of {r.name.nunique()} vehicles")
    for v in ("no_ac", "ac_warm", "ac_soak35"):
        for split in ("fit", "holdout"):
            e = 100 * (r[r.split == split].meas / r[r.split == split][v] - 1)
            print(f"  {v:10s} {split:8s} n={len(e):3d} within 10 %: {100 * (e.abs() <= 10).mean():5.1f} "
                  f"within 5 %: {100 * (e.abs() <= 5).mean():5.1f} median {e.median():+.1f} %")
    print("median AC fuel share (ac_warm vs no_ac):", round(float(np.median(1 - r.ac_warm / r.no_ac)) * 100, 1), "%")


if __name__ == "__main__":
    main()
