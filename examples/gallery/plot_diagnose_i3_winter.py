"""
Diagnosing a real winter trip of a BMW i3
=========================================

TripB16 of the TUM dataset "Battery and Heating Data in Real Driving Cycles"
(Steinstraeter et al., IEEE DataPort 2020, doi:10.21227/6jr9-5235): 19 km around Munich in
January at about 3 degC, with the heater on.  The recording given to the diagnosis keeps only
time, speed and battery power; the heater power, temperatures and elevation were removed
(they are kept aside, in ``truth.json``, to score the answer).  The vehicle is the bundled
``2014 BMW i3 60Ah``, calibrated on two *summer* trips.

:func:`fastsim_panel.diagnose` simulates the speed trace, finds where the measured battery
power departs from the model and names the physics the model left out.
"""

import json
from pathlib import Path

import matplotlib.pyplot as plt

import fastsim_panel as fp
from fastsim_panel.compare import moving_mean
from fastsim_panel.evaluation import score_case

ROOT = Path(fp.__file__).resolve().parent.parent
case = ROOT / "tests" / "data" / "diagnosis_corpus" / "TripB16"
rec = fp.load_recording(case / "recording.csv")
rep = fp.diagnose(rec, "2014 BMW i3 60Ah")

print(f"sensor delay {rep.lag_s} s, noise {rep.noise_kw:.2f} kW")
print(f"before: energy error {rep.baseline['energy_error_pct']:+.1f} %, RMSE {rep.baseline['rmse_kw']:.2f} kW")
for f in rep.findings:
    print(f"  {f.effect}: {f.parameters} (held-out gain {f.heldout_gain_pct:.0f} %)")
    print(f"    {f.explanation}")
print(f"after:  energy error {rep.final['energy_error_pct']:+.1f} %, RMSE {rep.final['rmse_kw']:.2f} kW")
print("unexplained mismatch left:", rep.unexplained)

# %%
# The residual (measured minus simulated battery power) before and after the findings, as a
# 2-minute moving mean, with the significant mismatch windows of the baseline shaded.
fig, (ax1, ax2) = plt.subplots(2, 1, sharex=True, figsize=(8, 5.5))
ax1.plot(rep.time_s, rep.measured_kw, color="black", lw=0.6, label="measured")
ax1.plot(rep.time_s, rep.baseline_kw, color="tab:red", lw=0.6, alpha=0.7, label="model, before")
ax1.plot(rep.time_s, rep.final_kw, color="tab:blue", lw=0.6, alpha=0.7, label="model, with findings")
ax1.set_ylabel("battery power [kW]")
ax1.legend(loc="upper right", fontsize=8)
for w in rep.mismatch:
    ax2.axvspan(w.t_start_s, w.t_end_s, color="orange", alpha=0.25)
ax2.plot(rep.time_s, moving_mean(rep.measured_kw - rep.baseline_kw, 120), color="tab:red", label="before")
ax2.plot(rep.time_s, moving_mean(rep.measured_kw - rep.final_kw, 120), color="tab:blue", label="after")
ax2.axhline(0.0, color="grey", lw=0.5)
ax2.set_ylabel("residual, 2 min mean [kW]")
ax2.set_xlabel("time [s]")
ax2.legend(fontsize=8)
fig.tight_layout()

# %%
# Scoring against what was removed.  The recorded heater drew 1.46 kW on average, so
# ``hvac_load`` must be named; the trip is colder than 10 degC, so the cold-weather effects
# (``cold_start``, ``air_density``, ``rolling_resistance``) may be named without counting as
# false (rules in :mod:`fastsim_panel.evaluation`).  Winter tyres and cold air raise the i3's
# recorded shaft power at cruise by about 47 % over the summer model, which the diagnosis
# attributes to rolling resistance.
truth = json.loads((case / "truth.json").read_text())
print("recorded mean heater power:", truth["parameters"]["mean_heater_kw"], "kW")
score = score_case(truth, rep.effects, rep.baseline["energy_error_pct"], rep.final["energy_error_pct"],
                   name="TripB16")
print(f"hits {score.hits}, misses {score.misses}, false {score.false}, "
      f"energy-error gain {score.gain_pct:.0f} %, clean: {score.clean}")

# %%
# The same report as JSON (``rep.to_json(path)`` or ``fastsim-panel diagnose ... --json``),
# without the per-candidate details:
d = rep.to_dict()
d["candidates"] = f"... {len(d['candidates'])} entries"
print(json.dumps(d, indent=1, default=float)[:1800])
