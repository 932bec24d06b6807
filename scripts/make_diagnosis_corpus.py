"""Build the diagnosis corpus (tests/data/diagnosis_corpus) from the TUM BMW i3 development trips.

    python scripts/make_diagnosis_corpus.py [--src DIR] [--out DIR] [--revised-truth DIR]

For every ``Trip*.csv`` in ``--src`` (default ``../shared/data/recordings/bmw_i3`` beside the
repository or one of its parents) and its row of ``Overview.xlsx``, writes ``<out>/<trip>/recording.csv`` and
``<out>/<trip>/truth.json``:

* recording.csv: 1 s bins (the mean of the 10 Hz samples with ``floor(t)`` = the bin's second)
  of the channels a diagnosis may see: ``time_s`` [s], ``speed_mps`` [m/s] and
  ``battery_power_kw`` [kW, -V*I, positive = discharge], in the generic format of
  :func:`fastsim_panel.load_recording`.  Bins lacking speed or battery power are dropped; trips
  with fewer than 300 bins are skipped.  Heater, air-conditioning, temperatures, elevation and
  SoC are removed.
* truth.json: must / may / neutral effects by :func:`fastsim_panel.evaluation.truth_from_channels`
  and the summary values of the removed channels they come from (mean heater and AC power,
  elevation range and net climb, payload from the trip note, mean ambient temperature).
  With ``--revised-truth DIR`` (the case folders the shared ``make_i3_cases.py`` writes: road
  grade judged by the longitudinal accelerometer: the project's revised evaluation
  rules) the must / may / neutral effects and the grade reference are taken from
  ``DIR/<trip>/truth.json`` instead.
* accelerometer.csv: the same 1 s bins of ``Longitudinal Acceleration [m/s^2]``, for tests that
  compare a named grade profile with the road (never an input to the diagnosis).
"""

from __future__ import annotations

import argparse
import csv
import io
import json
import math
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from fastsim_panel.evaluation import heater_power_kw, payload_from_note, truth_from_channels  # noqa: E402

VEHICLE = "2014 BMW i3 60Ah"
MIN_BINS = 300
KMH_PER_MPS = 3.6

#: source header prefix (case-insensitive) -> key
COLUMNS = {
    "time": "Time [s]",
    "speed_kmh": "Velocity [km/h]",
    "voltage_v": "Battery Voltage [V]",
    "current_a": "Battery Current [A]",
    "elevation_m": "Elevation [m]",
    "heat_can_kw": "Heating Power CAN [kW]",
    "heat_lin_w": "Heating Power LIN [W]",
    "ac_kw": "AirCon Power [kW]",
    "ambient_c": "Ambient Temperature [",  # not "Ambient Temperature Sensor"
    "accel_mps2": "Longitudinal Acceleration [m/s^2]",
}

SOURCE_TEXT = """\
Diagnosis corpus: the 15 BMW i3 development trips, concealed-effect cases
=========================================================================

Dataset: "Battery and Heating Data in Real Driving Cycles" (BMW i3 60 Ah, 2014, Munich area),
  Matthias Steinstraeter, Johannes Buberger, Dimitar Trifonov, TUM Institute of Automotive Technology,
  IEEE DataPort, 19 Oct 2020, doi:10.21227/6jr9-5235
  https://ieee-dataport.org/open-access/battery-and-heating-data-real-driving-cycles
  Related paper: Steinstraeter, Lewke, Buberger, Hentrich, Lienkamp, "Range extension via electrothermal
  recuperation", World Electric Vehicle Journal 11(2), 2020.
Licence: published as IEEE DataPort open access (third-party descriptions state CC BY 4.0; verify on the
  DataPort page before redistributing further). Cite the dataset DOI and the WEVJ paper.
  Nobody on this project recorded these data.

What is here: DERIVED data, not the original files. Each <trip>/recording.csv holds 1 s averages
(mean of the 10 Hz samples in each second) of speed [m/s] and battery power [kW, -V*I, positive =
discharge] only; heater, air-conditioning, temperature, elevation and SoC channels were removed.
Each <trip>/truth.json holds the effects a diagnosis must / may name and the summary values of the
removed channels (mean heater and AC power, elevation range and net climb, payload from the trip note
of Overview.xlsx, mean ambient temperature). {rules}
Each <trip>/accelerometer.csv holds the same 1 s averages of the longitudinal accelerometer
(Longitudinal Acceleration [m/s^2]): the road-grade reference of the tests, never a diagnosis input.

Trips (the dataset's development set for diagnosis): {trips}.
The dataset's other trips are the independent evaluation and are deliberately not included.

Regenerate: python scripts/make_diagnosis_corpus.py --src <dir with the original Trip*.csv + Overview.xlsx>{regen}
"""

RULES_OLD = ("The effects follow fastsim_panel.evaluation.truth_from_channels (road grade from the recorded "
             "elevation range and net climb).")
RULES_REVISED = ("The effects follow the project's revised evaluation rules, as the shared\n"
                 "make_i3_cases.py (with i3_grade_reference.py) sets them: hvac_load must from a mean recorded\n"
                 "heater + AC power of 0.5 kW (may from 0.2 kW); road_grade must where the accelerometer grade\n"
                 "is a valid reference (it explains the battery power at physical scale) and its grade power is\n"
                 ">= 15 % of the traction energy, must-not where the road is flat by every channel, may between;\n"
                 "added_mass may from a 60 kg payload; cold effects may below 10 degC. The reference's figures\n"
                 "are kept under parameters.grade_reference.")


def _col(header: list[str], prefix: str) -> int | None:
    p = prefix.lower()
    for i, h in enumerate(header):
        if h.strip().lower().startswith(p):
            return i
    return None


def _float(cell: str) -> float:
    try:
        x = float(cell.strip().replace(",", "."))
    except (ValueError, AttributeError):
        return math.nan
    return x if math.isfinite(x) else math.nan


def read_trip(path: Path) -> dict[str, np.ndarray]:
    """The 10 Hz source columns of one trip as float arrays (NaN where empty / absent)."""
    text = path.read_bytes().decode("latin-1")
    rows = csv.reader(io.StringIO(text), delimiter=";")
    header = next(rows)
    idx = {k: _col(header, p) for k, p in COLUMNS.items()}
    data = [r for r in rows if r and r[0].strip()]
    out = {}
    for k, i in idx.items():
        out[k] = np.array([_float(r[i]) if i is not None and i < len(r) else math.nan for r in data])
    return out


def _bin_mean(sec: np.ndarray, x: np.ndarray, n_bins: int) -> np.ndarray:
    ok = np.isfinite(x)
    s = np.bincount(sec[ok], x[ok], minlength=n_bins)
    c = np.bincount(sec[ok], minlength=n_bins)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(c > 0, s / np.maximum(c, 1), np.nan)


def bin_trip(cols: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """1 s bins (floor of the time) of speed, battery power and the removed channels."""
    t = cols["time"]
    keep = np.isfinite(t)
    sec = np.floor(t[keep]).astype(int)
    sec -= sec.min()
    n_bins = int(sec.max()) + 1
    power_kw = -cols["voltage_v"][keep] * cols["current_a"][keep] / 1000.0
    out = {"time_s": np.arange(n_bins, dtype=float),
           "speed_mps": _bin_mean(sec, cols["speed_kmh"][keep] / KMH_PER_MPS, n_bins),
           "battery_power_kw": _bin_mean(sec, power_kw, n_bins)}
    for k in ("elevation_m", "heat_can_kw", "heat_lin_w", "ac_kw", "ambient_c", "accel_mps2"):
        out[k] = _bin_mean(sec, cols[k][keep], n_bins)
    use = np.isfinite(out["speed_mps"]) & np.isfinite(out["battery_power_kw"])
    return {k: v[use] for k, v in out.items()}


def _nanmean(x: np.ndarray) -> float | None:
    return float(np.nanmean(x)) if np.isfinite(x).any() else None


def read_notes(src: Path) -> dict[str, str]:
    """Trip name -> the ``Note`` cell of Overview.xlsx."""
    import openpyxl

    ws = openpyxl.load_workbook(src / "Overview.xlsx", read_only=True, data_only=True).active
    rows = ws.iter_rows(values_only=True)
    header = [str(h or "").strip().lower() for h in next(rows)]
    i_note = header.index("note")
    return {str(r[0]).strip(): str(r[i_note] or "") for r in rows if r and r[0]}


def make_case(trip: str, bins: dict[str, np.ndarray], note: str) -> tuple[list[str], dict]:
    """recording.csv lines and the truth.json dict of one trip."""
    bat_mean = float(np.mean(bins["battery_power_kw"]))
    heat_kw, fault = heater_power_kw(_nanmean(bins["heat_can_kw"]), _nanmean(bins["heat_lin_w"]), bat_mean)
    ac_kw = _nanmean(bins["ac_kw"]) or 0.0
    hvac_kw = heat_kw + ac_kw
    el = bins["elevation_m"][np.isfinite(bins["elevation_m"])]
    rng = float(el.max() - el.min()) if len(el) else 0.0
    net = float(el[-1] - el[0]) if len(el) else 0.0
    amb = _nanmean(bins["ambient_c"])
    kg = payload_from_note(note)
    truth = truth_from_channels(hvac_kw, rng, net, kg, amb)
    dt = 1.0
    doc = {
        **truth.to_dict(),
        "vehicle": VEHICLE,
        "parameters": {
            "mean_hvac_kw": round(hvac_kw, 4), "mean_heater_kw": round(heat_kw, 4),
            "mean_ac_kw": round(ac_kw, 4), "heater_channel_fault": fault,
            "elevation_range_m": round(rng, 2), "net_climb_m": round(net, 2),
            "payload_kg": kg, "mean_ambient_c": None if amb is None else round(amb, 2), "note": note,
        },
        "battery_energy_kwh": round(float(np.sum(bins["battery_power_kw"]) * dt / 3600.0), 4),
        "distance_km": round(float(np.sum(bins["speed_mps"]) * dt / 1000.0), 3),
        "duration_s": len(bins["time_s"]),
        "source": "TUM 'Battery and Heating Data in Real Driving Cycles', doi:10.21227/6jr9-5235 "
                  f"({trip}.csv, 1 s averages)",
    }
    lines = ["time_s,speed_mps,battery_power_kw"]
    lines += [f"{int(t)},{v:.3f},{p:.3f}" for t, v, p in
              zip(bins["time_s"], bins["speed_mps"], bins["battery_power_kw"], strict=True)]
    return lines, doc


def revised_truth(doc: dict, revised: dict) -> dict:
    """``doc`` with the must / may / neutral effects and the grade reference of a ``make_i3_cases.py`` truth.

    Parameters
    ----------
    doc : dict
        The truth.json of :func:`make_case`.
    revised : dict
        The trip's truth.json written by the shared ``make_i3_cases.py``.

    Returns
    -------
    dict
        A new truth document (the summary values of :func:`make_case` kept).
    """
    out = dict(doc, effects=list(revised.get("effects") or []), allowed=list(revised.get("allowed") or []),
               neutral=list(revised.get("neutral") or []))
    ref = (revised.get("parameters") or {}).get("grade_reference") or {}
    out["parameters"] = dict(doc["parameters"], grade_reference={
        k: (round(v, 4) if isinstance(v, float) else v) for k, v in ref.items()})
    return out


def accelerometer_lines(bins: dict[str, np.ndarray]) -> list[str]:
    """accelerometer.csv lines: ``time_s`` [s] and the 1 s mean longitudinal acceleration [m/s^2] (empty if none)."""
    lines = ["time_s,longitudinal_acceleration_mps2"]
    lines += [f"{int(t)}," + ("" if not np.isfinite(a) else f"{a:.4f}")
              for t, a in zip(bins["time_s"], bins["accel_mps2"], strict=True)]
    return lines


def default_src() -> Path:
    """``shared/data/recordings/bmw_i3`` beside the repository (or beside a parent: git worktrees)."""
    rel = Path("shared") / "data" / "recordings" / "bmw_i3"
    for parent in ROOT.parents:
        if (parent / rel).is_dir():
            return parent / rel
    return ROOT.parent / rel


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--src", type=Path, default=default_src(),
                    help="folder of the original Trip*.csv and Overview.xlsx (default: ../shared/data/recordings/bmw_i3 "
                         "beside the repository or a parent of it)")
    ap.add_argument("--out", type=Path, default=ROOT / "tests" / "data" / "diagnosis_corpus")
    ap.add_argument("--revised-truth", type=Path, default=None,
                    help="case folders of the shared make_i3_cases.py: take each trip's effects from there")
    a = ap.parse_args(argv)
    from fastsim_panel._io import atomic_write_text

    notes = read_notes(a.src)
    trips = []
    for path in sorted(a.src.glob("Trip*.csv")):
        trip = path.stem
        bins = bin_trip(read_trip(path))
        if len(bins["time_s"]) < MIN_BINS:
            print(f"{trip}: only {len(bins['time_s'])} s, skipped")
            continue
        lines, doc = make_case(trip, bins, notes.get(trip, ""))
        if a.revised_truth is not None:
            doc = revised_truth(doc, json.loads((a.revised_truth / trip / "truth.json").read_text()))
        out = a.out / trip
        out.mkdir(parents=True, exist_ok=True)
        atomic_write_text(out / "recording.csv", "\n".join(lines) + "\n")
        atomic_write_text(out / "accelerometer.csv", "\n".join(accelerometer_lines(bins)) + "\n")
        atomic_write_text(out / "truth.json", json.dumps(doc, indent=1) + "\n")
        trips.append(trip)
        p = doc["parameters"]
        print(f"{trip}: {doc['duration_s']} s {doc['distance_km']:.1f} km {doc['battery_energy_kwh']:.2f} kWh "
              f"hvac {p['mean_hvac_kw']:.2f} kW range {p['elevation_range_m']:.0f} m net {p['net_climb_m']:+.0f} m "
              f"payload {p['payload_kg']} kg ambient {p['mean_ambient_c']} C  must={doc['effects']} "
              f"may={doc['allowed']}")
    regen = "" if a.revised_truth is None else " --revised-truth <make_i3_cases.py output>"
    atomic_write_text(a.out / "SOURCE.txt", SOURCE_TEXT.format(
        trips=", ".join(trips), rules=RULES_OLD if a.revised_truth is None else RULES_REVISED, regen=regen))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
