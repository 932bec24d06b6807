"""Dump FASTSim 2.1.5's own parsed vehicle inputs for every vehicle of its database (reference for tests)."""
import json
import logging
import math
import sys

import fastsim
import numpy as np
import pandas as pd
from fastsim import vehicle as fv

logging.disable(logging.CRITICAL)
db = pd.read_csv(fv.DEFAULT_VEH_DB)
keys = [c for c in db.columns if c not in ("selection",)]
out = {"fastsim_version": fastsim.__version__, "vehicles": []}
for vnum in db["selection"]:
    v = fv.Vehicle.from_vehdb(int(vnum), to_rust=False)
    d = {}
    for k in keys + ["fc_pwr_out_perc"]:
        k2 = "scenario_name" if k == "Scenario name" else k
        val = getattr(v, k2)
        if isinstance(val, np.ndarray):
            val = [float(x) for x in val]
        elif isinstance(val, (np.bool_, bool)):
            val = bool(val)
        elif isinstance(val, (np.integer, int)) :
            val = int(val)
        elif isinstance(val, (np.floating, float)):
            val = None if math.isnan(val) else float(val)
        d[k2] = val
    d["veh_kg"] = float(v.veh_kg)
    out["vehicles"].append(d)
json.dump(out, open(sys.argv[1], "w"), indent=0)
print(len(out["vehicles"]))
