"""Prototype: standstill-pinned auxiliary drift, then grade visibility in the moving residual."""
import sys
from pathlib import Path

import numpy as np

from fastsim_panel import compare
from fastsim_panel.compare import moving_mean
from fastsim_panel.cycle import grade_from_elevation
from fastsim_panel.diagnosis.prepare import prepare_trip
from fastsim_panel.diagnosis.search import _resolve_vehicle
from fastsim_panel.diagnosis.settings import DEFAULT_SETTINGS
from fastsim_panel.engine import simulate
from fastsim_panel.recordings import load_recording

veh = _resolve_vehicle("2014 BMW i3 60Ah", None)
trips = sys.argv[1:] or [p.name for p in sorted(Path("tests/data/diagnosis_corpus").iterdir()) if p.is_dir()]
for t in trips:
    rec = load_recording(f"tests/data/diagnosis_corpus/{t}/recording.csv")
    raw = load_recording(f"/work/shared/data/recordings/bmw_i3/{t}.csv")
    td = prepare_trip(rec, veh, DEFAULT_SETTINGS).trip_data()
    cyc = td.cycle
    sim0 = compare.first_order_lag(np.asarray(simulate(veh, cyc, **td.conditions).ess_kw, float), td.tau_s)
    g = grade_from_elevation(cyc.step_dist_m, raw.channels["elevation_m"], 300.0)
    simg = compare.first_order_lag(np.asarray(simulate(veh, cyc.replace(grade=g), **td.conditions).ess_kw, float), td.tau_s)
    hv = np.nan_to_num(raw.channels.get("heating_power_kw", 0*sim0)) + np.nan_to_num(raw.channels.get("ac_power_kw", 0*sim0))
    v = cyc.speed_mps
    valid = td.valid
    r = td.measured_kw - sim0
    dg = simg - sim0
    # standstill: stopped, with 5 s margin either side
    stop = v < 0.05
    core = stop.copy()
    for k in range(1, 6):
        core[k:] &= stop[:-k]
        core[:-k] &= stop[k:]
    core &= valid
    # aux estimate: interpolate standstill residual medians per stop episode, in time
    idx = np.flatnonzero(core)
    ep = np.split(idx, np.flatnonzero(np.diff(idx) > 1) + 1) if len(idx) else []
    tc = np.array([e.mean() for e in ep])
    pc = np.array([np.median(r[e]) for e in ep])
    n = len(v)
    tt = np.arange(n)
    aux = np.interp(tt, tc, pc) if len(tc) >= 2 else np.full(n, pc.mean() if len(pc) else 0.0)
    mov = valid & (v > 1.0)
    def lp(x):
        return moving_mean(x, 15)
    rm = lp(r - aux)
    dgl = lp(dg)
    hvl = lp(hv - np.mean(hv))
    # regression of the moving residual on dg plus nuisance v and v^3 (road load) and a*v
    a = np.gradient(v)
    X = np.column_stack([dgl, lp(v), lp(v**3)/1000, lp(np.maximum(a*v,0))])[mov]
    y = rm[mov]
    beta, *_ = np.linalg.lstsq(X, y, rcond=None)
    X0 = X[:, 1:]
    b0, *_ = np.linalg.lstsq(X0, y, rcond=None)
    sse1 = np.sum((y - X @ beta)**2)
    sse0 = np.sum((y - X0 @ b0)**2)
    # oracle using the true HVAC instead of pinned aux
    ro = lp(r - hv)[mov]
    Xo = np.column_stack([dgl, lp(v), lp(v**3)/1000, lp(np.maximum(a*v,0)), np.ones(len(v))])[mov]
    bo, *_ = np.linalg.lstsq(Xo, ro, rcond=None)
    bo0, *_ = np.linalg.lstsq(Xo[:, 1:], ro, rcond=None)
    so1 = np.sum((ro - Xo @ bo)**2)
    so0 = np.sum((ro - Xo[:, 1:] @ bo0)**2)
    el = raw.channels["elevation_m"]
    aux_err = np.sqrt(np.mean((aux - (hv - hv.mean() + (pc.mean() if len(pc) else 0)))[mov]**2)) if len(pc) else np.nan
    print(f"{t}: elev range {np.nanmax(el)-np.nanmin(el):.0f} net {el[-1]-el[0]:+.0f}; stops {len(ep)}; hvac mean {hv.mean():.2f} "
          f"| pinned: grade scale {beta[0]:+.2f} gain {100*(1-sse1/sse0):.1f}% | oracle-HVAC: scale {bo[0]:+.2f} gain {100*(1-so1/so0):.1f}% "
          f"| corr(aux,hv) {np.corrcoef(aux, hv)[0,1]:+.2f}")
