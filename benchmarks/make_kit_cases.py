"""Scored cold-start cases from the KIT OBD-II Seat Leon drives: what the diagnosis sees, and the truth.

For every KIT OBD-II CSV of ``--kit`` dated 2017-07 or 2018-02 (the development part; other dates are
skipped unless ``--any-date``), writes ``OUT/<stem>/recording.csv`` (1 s rows: ``time_s``,
``speed_mps``, ``fuel_power_kw``: fuel from the mass air flow, as
:func:`fastsim_panel.recordings.load_recording` derives it) and ``OUT/<stem>/truth.json`` for
``score_effects.py`` / ``score_multi.py`` of the shared tools.  Concealed (not written): coolant,
intake and ambient temperature, RPM, pedal, throttle, manifold pressure and the air flow itself.

Truth, by the rules of the shared ``docs/diagnosis_evaluation.md`` (fixed in advance, the same for
every drive):

* ``cold_start``: must when the coolant at key-on (its first reading) is <= 40 degC, allowed at
  40-70 degC, false above 70 degC (a warm start);
* ``hvac_load``: no HVAC channel and no heating note: allowed when the mean ambient is < 15 degC;
* ``air_density``, ``rolling_resistance``: allowed when the mean ambient is < 10 degC;
* ``road_grade``: no elevation channel and no route note naming a mountain road, so never must;
  allowed (no sensor shows the road flat either);
* ``wind``: neutral.

Usage (from the repository root)::

    python benchmarks/make_kit_cases.py --kit /work/data/kit_dev --out /tmp/kit_cases \\
        [--vehicle "2020 VW Golf 1.5TSI"]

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

DEV_NAME = re.compile(r"^(2017-07|2018-02)-\d\d_")
#: coolant at key-on at or below which a cold start must be named [degC]
COLD_MAX_C = 40.0
#: coolant at key-on at or below which a cold start may be named [degC]
WARM_MIN_C = 70.0
SOURCE = "KIT 'Automotive OBD-II Dataset', Weber et al., doi:10.35097/1130 (CC BY 4.0)"


def truth_of(coolant_c: float, ambient_c: float, vehicle: str) -> dict:
    """The must-name and allowed effects of one drive (module notes)."""
    must, allowed = [], ["road_grade"]
    if coolant_c <= COLD_MAX_C:
        must.append("cold_start")
    elif coolant_c <= WARM_MIN_C:
        allowed.append("cold_start")
    if ambient_c < 15.0:
        allowed.append("hvac_load")
    if ambient_c < 10.0:
        allowed += ["air_density", "rolling_resistance"]
    return {"effects": must, "allowed": allowed, "neutral": ["wind"], "vehicle": vehicle,
            "parameters": {"coolant_at_key_on_c": coolant_c, "mean_ambient_c": ambient_c},
            "source": SOURCE}


def write_case(path: Path, out_dir: Path, vehicle: str, drive: int | None = None) -> str:
    """Write one drive's case folder (``<stem>_d<N>`` for drive N of a file holding several); returns
    its summary line."""
    rec = load_recording(path, source_format="obd", drive=drive)
    if "fuel_power_kw" not in rec.channels or "engine_temp_c" not in rec.channels:
        return f"{path.name}: skipped (no fuel or no coolant channel)"
    coolant = rec.channels["engine_temp_c"]
    coolant_c = float(coolant[np.isfinite(coolant)][0])
    amb = rec.channels.get("ambient_temp_c")
    ambient_c = float(np.nanmean(amb)) if amb is not None else float("nan")
    case = out_dir / (path.stem if drive is None else f"{path.stem}_d{drive}")
    case.mkdir(parents=True, exist_ok=True)
    fuel = rec.channels["fuel_power_kw"]
    with open(case / "recording.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["time_s", "speed_mps", "fuel_power_kw"])
        for t, v, p in zip(rec.time_s, rec.speed_mps, fuel):
            w.writerow([f"{t:.0f}", f"{v:.4f}", f"{p:.4f}"])
    truth = truth_of(coolant_c, ambient_c, vehicle)
    truth["fuel_energy_kwh"] = rec.energy_kwh("fuel_power_kw")
    truth["distance_km"] = float(rec.dist_m[-1]) / 1000.0 if np.ndim(rec.dist_m) else float(rec.dist_m) / 1000.0
    (case / "truth.json").write_text(json.dumps(truth, indent=1))
    return (f"{case.name:50s} {rec.duration_s / 60:5.1f} min coolant {coolant_c:5.1f} degC "
            f"ambient {ambient_c:5.1f} degC must={truth['effects']}")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--kit", type=Path, required=True, help="folder of KIT OBD-II CSV files")
    ap.add_argument("--out", type=Path, required=True, help="folder of the cases written")
    ap.add_argument("--vehicle", default="2020 VW Golf 1.5TSI", help="workbook vehicle (default: %(default)s)")
    ap.add_argument("--min-s", type=float, default=300.0,
                    help="shortest drive of a file holding several written as a case [s] (default 300)")
    ap.add_argument("--any-date", action="store_true", help="also files outside the development dates")
    a = ap.parse_args(argv)
    files = sorted(p for p in a.kit.glob("*.csv") if a.any_date or DEV_NAME.match(p.name))
    if not files:
        print(f"no KIT CSV files dated 2017-07 or 2018-02 in {a.kit}", file=sys.stderr)
        return 1
    for p in files:
        try:
            drives = list_drives(p, source_format="obd")
            numbers = [None] if len(drives) <= 1 else [d.number for d in drives if d.duration_s >= a.min_s]
            for n in numbers:
                print(write_case(p, a.out, a.vehicle, n))
        except InputError as exc:
            print(f"{p.name}: not read: {exc}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
