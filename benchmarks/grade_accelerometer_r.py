"""Does the diagnosis' road-grade profile follow the road? Correlation with the i3's accelerometer grade.

    python benchmarks/grade_accelerometer_r.py --cases DIR [--raw DIR] [--tools DIR]
        [--vehicle NAME] [--workbook XLSX] [--named DIR] [--out STEM]

For every case folder of DIR (``recording.csv`` + ``truth.json``, built by the shared
``make_i3_cases.py`` from the raw trips of ``--raw``) the grade reference of the shared
``i3_grade_reference.py`` (longitudinal accelerometer minus dv/dt, 200 m on distance) is
compared with three grade profiles of the diagnosis, each on a 1 km scale:

* ``named``: the profile of a ``road_grade`` finding of the untouched diagnosis (read from the
  JSON reports in ``--named``, one ``<case>.json`` per case, as ``diagnosis_datasets.py`` keeps
  them); absent where the diagnosis named no grade;
* ``forced``: the profile the grade fit produces at step 1 when it is the only candidate and every
  acceptance rule is switched off in this process (evidence thresholds, the energy-worsening veto,
  the mean-grade bound ``RoadGrade.max_net_grade``, the significance of the baseline mismatch):
  what the fitter itself recovers, whether or not the search would keep it;
* ``forced_hvac``: the same with the recorded heater + AC power given as a known auxiliary load
  (``full.csv`` of the case: the larger-mean heater channel, zero when stuck, plus AC), so that
  the profile is not asked to explain the HVAC load.

Scale: both grades are integrated over distance to a height, put on a 10 m grid, and the slope
over 1 km (centred, (h(x+500 m) - h(x-500 m)) / 1000 m) is correlated (Pearson r over the grid
points); ``r_bins`` is the same over consecutive 1 km bins (their mean grades). ``k`` is the least-
squares slope of the diagnosis grade on the reference (1 = the same magnitude).

Development trips only: in-sample figures.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

DEFAULT_TOOLS = Path("/work/shared/tools")
DEFAULT_RAW = Path("/work/shared/data/recordings/bmw_i3")
GRID_M = 10.0
SCALE_M = 1000.0


def height_on_grid(grade: np.ndarray, speed_mps: np.ndarray, step_m: float = GRID_M) -> np.ndarray:
    """Height [m] from a per-second grade [-] and speed [m/s], as bin means on a ``step_m`` distance grid."""
    s = np.concatenate([[0.0], np.cumsum(0.5 * (speed_mps[1:] + speed_mps[:-1]))])
    h = np.concatenate([[0.0], np.cumsum(0.5 * (grade[1:] + grade[:-1]) * np.diff(s))])
    nb = int(s[-1] // step_m) + 1
    b = np.minimum((s // step_m).astype(int), nb - 1)
    cnt = np.bincount(b, minlength=nb)
    ok = cnt > 0
    gx = np.arange(nb) * step_m
    return np.interp(gx, gx[ok], np.bincount(b, weights=h, minlength=nb)[ok] / cnt[ok])


def compare_1km(grade_diag: np.ndarray, grade_ref: np.ndarray, speed_mps: np.ndarray) -> dict:
    """Pearson r and slope k of two grades at the 1 km scale (see the module notes)."""
    hd, hr = height_on_grid(grade_diag, speed_mps), height_on_grid(grade_ref, speed_mps)
    half = int(round(SCALE_M / 2 / GRID_M))
    out: dict = {"km": round(len(hd) * GRID_M / 1000, 1)}
    if len(hd) > 2 * half + 10:
        sd = (hd[2 * half:] - hd[:-2 * half]) / SCALE_M
        sr = (hr[2 * half:] - hr[:-2 * half]) / SCALE_M
        out["r"] = round(float(np.corrcoef(sd, sr)[0, 1]), 3) if sd.std() > 0 and sr.std() > 0 else None
        out["k"] = round(float(np.dot(sd - sd.mean(), sr - sr.mean()) / np.dot(sr - sr.mean(), sr - sr.mean())), 2)
    per = int(round(SCALE_M / GRID_M))
    nb = len(hd) // per
    if nb >= 4:
        bd = np.diff(hd[::per][: nb + 1]) / SCALE_M
        br = np.diff(hr[::per][: nb + 1]) / SCALE_M
        out["r_bins"] = round(float(np.corrcoef(bd, br)[0, 1]), 3) if bd.std() > 0 and br.std() > 0 else None
    out["net_diag_m"] = round(float(hd[-1]), 1)
    out["net_ref_m"] = round(float(hr[-1]), 1)
    return out


def reference_grade(raw_csv: Path, tools: Path, time_s: np.ndarray) -> np.ndarray:
    """The shared tool's accelerometer grade sin(theta) [-] on the recording's seconds."""
    sys.path.insert(0, str(tools))
    import i3_grade_reference as ref

    d = ref.read_trip(raw_csv)
    a = np.gradient(d["v"])
    g = ref.accel_grade(d["ax"], d["v"], a)
    t = d["t"] - d["t"][0]
    return np.interp(np.asarray(time_s, float), t, g)


def recorded_hvac_kw(case: Path, n: int) -> np.ndarray:
    """Recorded heater (larger-mean channel, zero when stuck, as the truth) + AC power [kW] per second."""
    import pandas as pd

    f = pd.read_csv(case / "full.csv")
    truth = json.loads((case / "truth.json").read_text())
    lin, can = f["heating_lin_kw"].fillna(0.0).to_numpy(), f["heating_can_kw"].fillna(0.0).to_numpy()
    heat = lin if lin.mean() >= can.mean() else can
    if truth["parameters"].get("heater_channel_fault"):
        heat = np.zeros_like(heat)
    out = heat + f["ac_kw"].fillna(0.0).to_numpy()
    return np.resize(out, n) if len(out) != n else out


def forced_profile(rec, vehicle, conditions: dict | None = None) -> np.ndarray | None:
    """Step-1 grade profile with every acceptance rule off (in this process only)."""
    import fastsim_panel as fp
    from fastsim_panel.diagnosis import effects as E
    from fastsim_panel.diagnosis import search as S

    orig_global, orig_bound = S.locate.global_mismatch, E.RoadGrade.max_net_grade

    def always(time_s, measured_kw, simulated_kw, valid, scale_kw, window_s=120, z=4.0, rel_floor=0.05):
        w = orig_global(time_s, measured_kw, simulated_kw, valid, scale_kw, window_s, z, rel_floor)
        r = (np.asarray(measured_kw, float) - np.asarray(simulated_kw, float))[valid]
        return w or S.locate.MismatchWindow(float(time_s[0]), float(time_s[-1]), float(r.sum()) / 3600.0)

    S.locate.global_mismatch, E.RoadGrade.max_net_grade = always, math.inf
    try:
        rep = fp.diagnose(rec, vehicle, effects=["road_grade"], conditions=conditions, min_evidence=-1e9,
                          strong_evidence=-1e9, possible_evidence=-1e9, max_findings=1,
                          max_energy_worsening_pct=1e9)
    finally:
        S.locate.global_mismatch, E.RoadGrade.max_net_grade = orig_global, orig_bound
    f = [x for x in rep.findings if x.effect == "road_grade"]
    return np.asarray(f[0].parameters["grade"], float) if f else None


def analyse(cases_dir: Path, raw: Path, tools: Path, vehicle_name: str | None, workbook: Path | None,
            named_dir: Path | None) -> list[dict]:
    """One row per case: must/may class, accelerometer validity, r of each profile."""
    import fastsim_panel as fp
    from fastsim_panel.calibration import find_vehicle

    rows = []
    for case in sorted(p for p in cases_dir.iterdir() if (p / "truth.json").exists()):
        truth = json.loads((case / "truth.json").read_text())
        wb = workbook or ((case / truth["workbook"]).resolve() if truth.get("workbook") else None)
        name = vehicle_name or truth["vehicle"]
        veh = fp.load_workbook(wb).vehicles[name] if wb else find_vehicle(name)
        rec = fp.load_recording(case / "recording.csv")
        v = np.asarray(rec.speed_mps, float)
        gref = reference_grade(raw / f"{case.name}.csv", tools, rec.time_s)
        gr = truth["parameters"]["grade_reference"]
        row = {"trip": case.name, "class": gr["road_grade"], "acc_valid": gr["acc_valid"], "GT": gr["GT"],
               "k_acc": gr["k_acc"], "recorded_net_m": truth["parameters"].get("net_climb_m")}
        if named_dir is not None and (named_dir / f"{case.name}.json").exists():
            d = json.loads((named_dir / f"{case.name}.json").read_text())
            f = [x for x in d.get("findings") or [] if x.get("effect") == "road_grade"]
            if f:
                row["named"] = compare_1km(np.asarray(f[0]["parameters"]["grade"], float), gref, v)
        g = forced_profile(rec, veh)
        if g is not None:
            row["forced"] = compare_1km(g, gref, v)
        g = forced_profile(rec, veh, {"aux_kw": recorded_hvac_kw(case, len(v))}) if (case / "full.csv").exists() else None
        if g is not None:
            row["forced_hvac"] = compare_1km(g, gref, v)
        print(json.dumps(row), flush=True)
        rows.append(row)
    return rows


def median_r(rows: list[dict], key: str, valid_only: bool = False) -> tuple[float | None, int]:
    rs = [r[key]["r"] for r in rows if key in r and r[key].get("r") is not None
          and (r["acc_valid"] or not valid_only)]
    return (round(float(np.median(rs)), 3) if rs else None), len(rs)


def markdown(rows: list[dict], meta: dict) -> str:
    def cell(r, k):
        x = r.get(k)
        if not x:
            return "-"
        return f"{x.get('r')} / {x.get('r_bins', '-')} / k {x.get('k')} / net {x['net_diag_m']:+.0f}"
    lines = ["# Road-grade profile of the diagnosis vs the i3 accelerometer grade (development trips, in-sample)", "",
             f"Vehicle `{meta['vehicle']}`; cases `{meta['cases']}`; {meta['date']}. "
             "Regenerate: `python benchmarks/grade_accelerometer_r.py --cases ... --named ...`.", "",
             "Cells: r at 1 km (centred slopes on a 10 m grid) / r of 1 km bins / slope k of diagnosis on "
             "reference / net climb of the diagnosis profile [m]. The reference has its offset removed (no net "
             "climb of its own): compare net climbs with the recorded elevation's.", "",
             "| trip | class | acc. valid | GT | recorded net climb m | named | forced | forced, HVAC known |",
             "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        net = r.get("recorded_net_m")
        lines.append(f"| {r['trip']} | {r['class']} | {'yes' if r['acc_valid'] else 'no'} | {r['GT']} | "
                     f"{'-' if net is None else f'{net:+.0f}'} | {cell(r, 'named')} | {cell(r, 'forced')} | "
                     f"{cell(r, 'forced_hvac')} |")
    lines.append("")
    for key in ("named", "forced", "forced_hvac"):
        m_all, n_all = median_r(rows, key)
        m_val, n_val = median_r(rows, key, valid_only=True)
        lines.append(f"* median r `{key}`: {m_all} over {n_all} trips; {m_val} over the {n_val} with a valid "
                     "accelerometer reference")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    import datetime as _dt

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=Path, required=True)
    ap.add_argument("--raw", type=Path, default=DEFAULT_RAW)
    ap.add_argument("--tools", type=Path, default=DEFAULT_TOOLS)
    ap.add_argument("--vehicle", default=None, help="vehicle name (default: each truth.json's)")
    ap.add_argument("--workbook", type=Path, default=None, help="workbook holding --vehicle")
    ap.add_argument("--named", type=Path, default=None, help="folder of <case>.json diagnosis reports")
    ap.add_argument("--out", type=Path, default=None, help="write STEM.json and STEM.md")
    a = ap.parse_args(argv)
    rows = analyse(a.cases, a.raw, a.tools, a.vehicle, a.workbook, a.named)
    meta = {"cases": str(a.cases), "vehicle": a.vehicle or "each truth.json's",
            "date": _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"), "sample": "in-sample (development)"}
    md = markdown(rows, meta)
    print(md)
    if a.out:
        from fastsim_panel._io import atomic_write_text

        atomic_write_text(a.out.with_suffix(".json"), json.dumps({"meta": meta, "rows": rows}, indent=1) + "\n")
        atomic_write_text(a.out.with_suffix(".md"), md)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
