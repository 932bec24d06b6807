"""
Validating a fleet against EPA certification tests
==================================================

The FASTSim Validation Report (NREL/TP-5400-81097, 2021, Figure 36) compares modelled and
measured fuel economy for hundreds of vehicles of EPA's test-car list.  ``fastsim_panel.epa``
does the same from public data: :func:`~fastsim_panel.epa.read_test_cars` reads the list
(the 2022 list is bundled), :func:`~fastsim_panel.epa.build_fleet` builds one base vehicle per
tested configuration from its road-load coefficients (A, B, C), test weight and rated power,
and :func:`~fastsim_panel.epa.validate_fleet` simulates each on the procedures it was tested
on: the FTP-75 as EPA runs it (cold-start UDDS bags 1-2, 10 min key-off soak, hot bag 3,
weighted 0.43 / 0.57, 40 CFR 600.114-12), the HWFET and the US06.

To keep this page fast it validates 60 conventional vehicles of the *holdout* half (vehicles
whose nameplate family was never used to fit anything); ``fastsim-panel validate-fleet`` runs
the whole list (about 1,000 vehicles of every powertrain).
"""

import matplotlib.pyplot as plt
import numpy as np

from fastsim_panel import epa

fleet = epa.build_fleet(epa.read_test_cars())
tests = fleet.tests
print(f"{len(fleet.vehicles)} vehicles from the 2022 list; {len(fleet.rejected)} configurations rejected")

pick = tests.index[(tests["powertrain"] == "Conv") & (tests["split"] == "holdout")
                   & tests["meas_ftp"].notna() & tests["meas_hwfet"].notna()][::6][:60]
vehicles = [fleet.vehicles[i] for i in pick]
rows, fitted = epa.validate_fleet(vehicles, tests.loc[pick].reset_index(drop=True),
                                  physics=(epa.Physics.BASE, epa.Physics.EXTENDED), progress=False)

# %%
# Share of vehicles within 5 % and 10 % (fuel-consumption error
# ``100 (FE_measured / FE_model - 1)``, positive = the model uses more fuel, as in Figure 36).
print(epa.summarize(rows).round(1).to_string())

# %%
# Model vs measured: one point per vehicle, with the +-5 % and +-10 % bands.
fig, axes = plt.subplots(1, 2, figsize=(9, 4.4), sharey=False)
for ax, procedure in zip(axes, ("ftp", "hwfet"), strict=True):
    lo, hi = np.inf, 0.0
    for physics, color in (("base", "tab:red"), ("extended", "tab:blue")):
        pts = epa.fleet_points(rows, physics=physics, procedure=procedure)
        ax.scatter(pts["measured_mpgge"], pts["modelled_mpgge"], s=14, color=color, alpha=0.7,
                   label=f"{physics}: {100 * pts['within_5'].mean():.0f} % within 5 %")
        lo = min(lo, pts[["measured_mpgge", "modelled_mpgge"]].min().min())
        hi = max(hi, pts[["measured_mpgge", "modelled_mpgge"]].max().max())
    x = np.array([0.9 * lo, 1.05 * hi])
    ax.plot(x, x, color="black", lw=0.8)
    for f, ls in ((0.05, "--"), (0.10, ":")):
        # fuel-consumption error e: FE_model = FE_measured / (1 + e)
        ax.plot(x, x / (1 + f), color="grey", lw=0.8, ls=ls)
        ax.plot(x, x / (1 - f), color="grey", lw=0.8, ls=ls)
    ax.set_xlim(x)
    ax.set_ylim(x)
    ax.set_title(procedure.upper())
    ax.set_xlabel("measured fuel economy [mpgge]")
    ax.set_ylabel("modelled fuel economy [mpgge]")
    ax.legend(fontsize=8, loc="upper left")
fig.tight_layout()

# %%
# Error histograms, as the report's Figure 36.
fig, ax = plt.subplots(figsize=(7, 3.5))
bins = np.arange(-30, 31, 2.5)
for physics, color in (("base", "tab:red"), ("extended", "tab:blue")):
    err = epa.fleet_points(rows, physics=physics, procedure="hwfet")["error_pct"]
    ax.hist(err.clip(-30, 30), bins=bins, color=color, alpha=0.5, label=f"HWFET, {physics}")
ax.axvspan(-5, 5, color="green", alpha=0.08)
ax.set_xlabel("fuel-consumption error [%]")
ax.set_ylabel("vehicles")
ax.legend()
fig.tight_layout()
