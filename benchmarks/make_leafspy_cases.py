"""Scored cases from LeafSpy logs of a Nissan Leaf: what the diagnosis sees, and the truth.

For every LeafSpy log of ``--logs`` dated 2017 (``Log_*_17MMDD*``, the development part; other
files are skipped unless ``--any-date``) and every drive of it (split at key-off) of at least
``--min-s`` seconds, writes ``OUT/<stem>_d<N>/recording.csv`` (1 s rows: ``time_s``, ``speed_mps``,
``battery_power_kw``) and ``truth.json`` for ``score_effects.py`` / ``score_multi.py`` of the shared
tools.  Concealed (not written): A/C power, the heater estimate, auxiliary power, GPS altitude,
ambient and battery temperature, SoC.  The real logs carry no licence: the cases stay outside the
repository (``--out`` names a folder of the user's).

Truth, by the rules of the shared ``docs/diagnosis_evaluation.md`` (the same for every drive):

* ``road_grade``: the GPS altitude smoothed over 300 m of distance driven; must when its
  |net climb| >= 60 m or its range >= 100 m, allowed from 30 m (net or range), false below;
* ``hvac_load``: must when the mean A/C + heater power >= 0.5 kW, allowed from 0.2 kW;
* ``air_density``: allowed when the mean altitude is > 800 m or the mean ambient < 10 degC;
  ``cold_start``, ``rolling_resistance``: allowed when the mean ambient is < 10 degC;
* ``wind``: neutral.

Usage (from the repository root)::

    python benchmarks/make_leafspy_cases.py --logs /work/data/leafspy_2017 --out /tmp/leafspy_cases

Every figure scored on these cases is in-sample (development data).
"""

from __future__ import annotations

import argparse
import csv
import json
import re
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from fastsim_panel.errors import InputError  # noqa: E402
from fastsim_panel.recordings import list_drives, load_recording  # noqa: E402

DEV_NAME = re.compile(r"^Log_[^_]+_17\d{4}")
#: distance over which the GPS altitude is smoothed [m]
SMOOTH_M = 300.0
SOURCE = "LeafSpy logs, github:euw15/NissanLeafSpy_DataCapture (no licence: not redistributed)"


def smoothed_altitude_m(elevation_m: np.ndarray, speed_mps: np.ndarray) -> np.ndarray:
    """GPS altitude [m] as a ``SMOOTH_M`` moving mean over distance driven, on a 10 m distance grid."""
    dist = np.concatenate([[0.0], np.cumsum(np.asarray(speed_mps, float)[1:])])
    ok = np.isfinite(elevation_m)
    if ok.sum() < 2 or dist[-1] < SMOOTH_M:
        return np.zeros(1)
    grid = np.arange(0.0, dist[-1], 10.0)
    d, idx = np.unique(dist[ok], return_index=True)
    elev = np.interp(grid, d, np.asarray(elevation_m, float)[ok][idx])
    n = max(int(SMOOTH_M / 10.0), 1)
    kernel = np.ones(n) / n
    return np.convolve(elev, kernel, mode="valid") if len(elev) > n else elev


def truth_of(rec, vehicle: str) -> dict:
    """The must-name and allowed effects of one drive (module notes)."""
    ch = rec.channels
    alt = smoothed_altitude_m(ch.get("elevation_m", np.full(len(rec.time_s), np.nan)), rec.speed_mps)
    net, rng = float(alt[-1] - alt[0]), float(alt.max() - alt.min())
    hvac = float(np.nanmean(ch.get("ac_power_kw", 0.0)) + np.nanmean(ch.get("heating_power_kw", 0.0)))
    amb = float(np.nanmean(ch["ambient_temp_c"])) if "ambient_temp_c" in ch else float("nan")
    alt_mean = float(np.nanmean(ch["elevation_m"])) if "elevation_m" in ch else 0.0
    must, allowed = [], []
    if abs(net) >= 60.0 or rng >= 100.0:
        must.append("road_grade")
    elif abs(net) >= 30.0 or rng >= 30.0:
        allowed.append("road_grade")
    if hvac >= 0.5:
        must.append("hvac_load")
    elif hvac >= 0.2:
        allowed.append("hvac_load")
    if alt_mean > 800.0 or amb < 10.0:
        allowed.append("air_density")
    if amb < 10.0:
        allowed += ["cold_start", "rolling_resistance"]
    return {"effects": must, "allowed": allowed, "neutral": ["wind"], "vehicle": vehicle,
            "parameters": {"net_climb_m": net, "altitude_range_m": rng, "mean_hvac_kw": hvac,
                           "mean_ambient_c": amb, "mean_altitude_m": alt_mean,
                           "source_step_s": float(rec.source_step_s)},
            "source": SOURCE}


def write_case(path: Path, drive: int | None, out_dir: Path, vehicle: str) -> str:
    """Write one drive's case folder; returns its summary line."""
    rec = load_recording(path, source_format="leafspy", drive=drive)
    if "battery_power_kw" not in rec.channels:
        return f"{path.name} drive {drive}: skipped (no battery power)"
    case = out_dir / f"{path.stem}_d{drive or 1}"
    case.mkdir(parents=True, exist_ok=True)
    p = rec.channels["battery_power_kw"]
    with open(case / "recording.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["time_s", "speed_mps", "battery_power_kw"])
        for t, v, pk in zip(rec.time_s, rec.speed_mps, p):
            w.writerow([f"{t:.0f}", f"{v:.4f}", f"{pk:.4f}"])
    truth = truth_of(rec, vehicle)
    (case / "truth.json").write_text(json.dumps(truth, indent=1))
    q = truth["parameters"]
    return (f"{case.name:40s} {rec.duration_s / 60:5.1f} min net {q['net_climb_m']:+6.0f} m range "
            f"{q['altitude_range_m']:5.0f} m hvac {q['mean_hvac_kw']:4.2f} kW must={truth['effects']}")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--logs", type=Path, required=True, help="folder of LeafSpy CSV logs")
    ap.add_argument("--out", type=Path, required=True, help="folder of the cases written")
    ap.add_argument("--vehicle", default="2016 Leaf 24 kWh", help="workbook vehicle (default: %(default)s)")
    ap.add_argument("--min-s", type=float, default=300.0, help="shortest drive written [s] (default 300)")
    ap.add_argument("--any-date", action="store_true", help="also logs outside the development dates")
    a = ap.parse_args(argv)
    files = sorted(p for p in a.logs.glob("*.csv") if a.any_date or DEV_NAME.match(p.name))
    if not files:
        print(f"no LeafSpy logs dated 2017 in {a.logs}", file=sys.stderr)
        return 1
    for p in files:
        try:
            found = list_drives(p, source_format="leafspy")
            for d in found:
                if d.duration_s >= a.min_s:
                    print(write_case(p, d.number if len(found) > 1 else None, a.out, a.vehicle))
        except InputError as exc:
            print(f"{p.name}: not read: {exc}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
