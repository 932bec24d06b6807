"""
Calibrating a vehicle to dynamometer tests
==========================================

A vehicle built from public specifications rarely matches a dyno test to better than
5-10 %.  :func:`fastsim_panel.calibration.calibrate` fits chosen vehicle parameters so that
the simulated fuel power follows the measured one, as the FASTSim Validation Report
(NREL/TP-5400-81097, 2021, sec. 3.4.2) did for its thermal model.  Its objective is eq. 33,
the time-averaged absolute error :math:`\\omega = \\int |x_{model} - x_{test}|\\,dt / t`
(``objective="mae"``), or the RMSE.

The recording is Argonne's Downloadable Dynamometer Database (D3) test 61811012 of a 2018
Toyota Camry: a hot-start UDDS with 10 Hz speed and fuel flow, read by
:func:`fastsim_panel.recordings.load_recording` (format detected from the header, fuel flow
converted to fuel power with gasoline's density and heating value, resampled to 1 Hz).
"""

from pathlib import Path

import matplotlib.pyplot as plt

import fastsim_panel as fp
from fastsim_panel import compare, units
from fastsim_panel.vehicle import FcType, Powertrain, Vehicle

ROOT = Path(fp.__file__).resolve().parent.parent
rec = fp.load_recording(ROOT / "tests" / "data" / "recordings" / "61811012 Test Data.txt")
print(rec.name, f"{rec.time_s[-1]:.0f} s", "channels:", ", ".join(rec.channels))

# %%
# The starting vehicle, from public data only: the EPA 2022 certification road load of the
# 2.5 L Camry XLE (target coefficients A = 26.509 lbf, B = 0.19851 lbf/mph,
# C = 0.016476 lbf/mph\ :sup:`2` at 3625 lb test weight), turned into FASTSim's drag and rolling
# resistance (C -> Cd A = 2 C / rho; A + 30 mph x B -> Crr = F / (m g)), a 151 kW engine on
# FASTSim's Atkinson map.  This is ``scripts/calibrate_camry.py``'s starting point.
etw_kg = 3625.0 * units.KG_PER_LB
cda_m2 = 2.0 * (0.016476 * units.N_PER_LBF / units.MPS_PER_MPH**2) / units.AIR_DENSITY_KG_PER_M3
roll_n = (26.509 + 0.19851 * 30.0) * units.N_PER_LBF
start = Vehicle(
    name="2018 Toyota Camry (public specs)", powertrain=Powertrain.CONV, year=2018,
    drag_coef=0.28, frontal_area_m2=cda_m2 / 0.28, mass_override_kg=etw_kg,
    wheel_rr_coef=roll_n / (etw_kg * units.GRAVITY_MPS2),
    fc_max_power_kw=151.0, fc_eff_type=FcType.ATKINSON, fs_max_power_kw=2000.0,
    fs_energy_kwh=60.0 * 33.7 / 4.0, wheel_radius_m=0.35, idle_fc_power_kw=2.5,
    aux_power_kw=0.7, trans_eff=0.92,
)

# %%
# Fit the engine efficiency scale ``fc_eff_scale`` (every point of the efficiency map times
# one factor [-]) on the RMSE of fuel power.  The sensor delay of the fuel-flow channel is
# estimated once with the starting vehicle and held fixed.  One recording pins down one
# parameter well; a second parameter such as the auxiliary load ``aux_power_kw`` [kW], which
# trades against efficiency on a single cycle, needs a second, different cycle (below).
res = fp.calibrate(start, [rec], ["fc_eff_scale"], objective="rmse",
                   name="2018 Toyota Camry (calibrated)")
for name, value in res.parameters.items():
    print(f"{name}: {res.start[name]:.3f} -> {value:.3f}")
for row in res.tune:
    print({k: (round(v, 2) if isinstance(v, float) else v) for k, v in row.items()})

# %%
# Measured and simulated fuel power, before and after, with the measured channel shifted
# by the estimated sensor delay (what the fit compared).
cyc = rec.to_cycle()
before = fp.simulate(start, cyc)
after = fp.simulate(res.vehicle, cyc)
lag_s = res.tune[0]["lag_s"]
measured = compare.shift_series(rec.channels["fuel_power_kw"], lag_s)

fig, ax = plt.subplots(figsize=(8, 3.8))
sl = slice(0, 500)
ax.plot(rec.time_s[sl], measured[sl], color="black", lw=1, label="measured (D3 61811012)")
ax.plot(before.time_s[sl], before.fuel_kw[sl], color="tab:red", lw=1, alpha=0.8, label="public specs")
ax.plot(after.time_s[sl], after.fuel_kw[sl], color="tab:blue", lw=1, alpha=0.8, label="calibrated")
ax.set_xlabel("time [s]")
ax.set_ylabel("fuel power [kW]")
ax.set_title("Hot UDDS, first 500 s")
ax.legend()
fig.tight_layout()

# %%
# The energy error (measured minus model, in % of measured) went from about +8 % to about
# -2 %.  The bundled ``2018 Toyota Camry XLE`` was calibrated the same way on the hot UDDS and
# HWFET tests with two parameters (``fc_eff_scale`` 0.898, ``aux_power_kw`` 0.50 kW) and checked
# on the held-out US06 (``holdout=[...]``: energy error +12.3 % -> +4.5 %), see
# :doc:`/guide/calibration`.  ``fastsim-panel calibrate`` runs the same fit from the command
# line and writes the calibrated vehicle into a new workbook.
