"""
A cold start and what it costs
==============================

Base FASTSim simulates every run with a fully warm engine.  With ``thermal=True`` the engine,
cabin and (for electric vehicles) battery carry a temperature, and a cold engine burns more
fuel until it has warmed up (FASTSim Hot, FASTSim Validation Report, NREL/TP-5400-81097, 2021,
eqs. 29-32).  Here the 2012 Ford Fusion (the vehicle for which the report tuned its engine
warm-up model, Table 3) drives one UDDS cycle three ways:

* ``hot``: thermal model on, engine fully warm (``init_temp_c`` left at ``None``) at 22 degC;
* ``cold 22``: the FTP's cold start, engine soaked at the 22 degC test-cell temperature;
* ``cold -7``: the -7 degC (20 degF) cold FTP of 40 CFR 86.244, engine soaked at -7 degC.
"""

import matplotlib.pyplot as plt
import numpy as np

import fastsim_panel as fp

veh = fp.load_workbook().vehicles["2012 Ford Fusion"]
udds = fp.load_cycle("udds")

runs = {
    "hot, 22 degC": fp.simulate(veh, udds, thermal=True, ambient_temp_c=22.0),
    "cold start, 22 degC": fp.simulate(veh, udds, thermal=True, ambient_temp_c=22.0, init_temp_c=22.0),
    "cold start, -7 degC": fp.simulate(veh, udds, thermal=True, ambient_temp_c=-7.0, init_temp_c=-7.0),
}
base = fp.simulate(veh, udds)  # base FASTSim: thermal model off

# %%
# Fuel economy and fuel energy of each run.  ``summary`` holds the run's totals
# (``mpgge`` in miles per gallon of gasoline equivalent, ``fuel_kwh`` the fuel energy [kWh]).
hot_kwh = runs["hot, 22 degC"].summary["fuel_kwh"]
print(f"{'run':22s} {'mpgge':>7s} {'fuel kWh':>9s} {'extra fuel':>10s}")
print(f"{'base FASTSim':22s} {base.summary['mpgge']:7.2f} {base.summary['fuel_kwh']:9.3f}")
for name, res in runs.items():
    s = res.summary
    print(f"{name:22s} {s['mpgge']:7.2f} {s['fuel_kwh']:9.3f} {100 * (s['fuel_kwh'] / hot_kwh - 1):+9.1f} %")

# %%
# Where the fuel goes: the cumulative extra fuel energy over the hot run, and the engine
# temperature.  The penalty grows while the engine is cold and stops growing once it is
# warm, so it weighs most on short trips.  ``temps`` holds the thermal states per second
# (``engine_temp_c``, ``cabin_temp_c``, ``fc_eff_factor``, ... :data:`fastsim_panel.engine.result.THERMAL_STATE_NAMES`).
fig, (ax1, ax2) = plt.subplots(2, 1, sharex=True, figsize=(7, 5.5))
t = runs["hot, 22 degC"].time_s
hot_fuel = np.cumsum(runs["hot, 22 degC"].fuel_kw) / 3600.0
for name, res in runs.items():
    ax1.plot(t, np.cumsum(res.fuel_kw) / 3600.0 - hot_fuel, label=name)
    ax2.plot(t, res.temps["engine_temp_c"], label=name)
ax1.set_ylabel("extra fuel energy\nover hot run [kWh]")
ax1.legend()
ax2.set_ylabel("engine temperature [degC]")
ax2.set_xlabel("time [s]")
fig.suptitle("2012 Ford Fusion, UDDS")
fig.tight_layout()

# %%
# Over the whole FTP-75 (UDDS bags 1-2, 10 min key-off soak, bag 3) EPA weights the cold
# bag 1 and the hot bag 3 at 0.43 and 0.57 (40 CFR 600.114-12); ``fastsim_panel.epa.ftp``
# implements that procedure, see :doc:`/guide/fleets`.
