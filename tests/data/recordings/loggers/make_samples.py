"""Write the invented-value layout samples of this folder (see SOURCE.txt); run from the repo root.

    python tests/data/recordings/loggers/make_samples.py

Every value is made up: a speed trace (the first 900 s of the EPA UDDS schedule in the project's
``cycles/udds.csv``, public domain) and battery power, current and climate channels from a toy
model with a fixed random seed.  No file here comes from a real drive.  Do not fit anything to them.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[3]


def _speed_trace(n_s: int) -> np.ndarray:
    rows = np.loadtxt(ROOT / "cycles" / "udds.csv", delimiter=",", skiprows=1)
    return rows[:n_s, 1]  # m/s


def _toy_power_kw(v: np.ndarray, mass_kg: float = 1700.0) -> np.ndarray:
    """Battery power of a made-up EV: road load / 0.85 when driving, x 0.6 when braking, +0.6 kW aux."""
    a = np.gradient(v)
    wheel_w = (mass_kg * a + 0.5 * 1.2 * 0.65 * v**2 + mass_kg * 9.81 * 0.009) * v
    return np.where(wheel_w > 0, wheel_w / 0.85, wheel_w * 0.6) / 1000.0 + 0.6


def _clock(t_s: float) -> str:
    t = t_s % 86400.0
    h, rem = divmod(t, 3600.0)
    m, s = divmod(rem, 60.0)
    return f"{int(h):02d}:{int(m):02d}:{s:06.3f}"


def carscanner(start_clock_s: float, name: str) -> None:
    """A 900 s made-up EV drive in Car Scanner's layout: one channel per row, each at its own rate."""
    rng = np.random.default_rng(23)
    v = _speed_trace(900)
    p = _toy_power_kw(v)
    volts = 395.0 - 0.002 * np.cumsum(p)
    channels = [("Ambient temperature (℃)", lambda k: 4.0), ("Battery DC Current (A)", lambda k: p[k] * 1000 / volts[k]),
                ("Battery DC Voltage (V)", lambda k: volts[k]), ("DC Battery Temperature (℃)", lambda k: 11.0),
                ("HV EV Battery Power (kW)", lambda k: p[k]), ("OBD Module Voltage (V)", lambda k: 14.4),
                ("State of charge (%)", lambda k: 71.5 - 0.0008 * k), ("Vehicle speed (km/h)", lambda k: v[k] * 3.6)]
    rows, t = [], 0.0
    while t < 898.0:
        for j, (_, f) in enumerate(channels):
            t += rng.uniform(0.05, 0.2)
            k = min(int(t), 899)
            cells = [""] * len(channels)
            cells[j] = f"{f(k):.4f}".rstrip("0").rstrip(".") if j != 7 else f"{round(f(k))}"
            rows.append([_clock(start_clock_s + t), *cells, ""])
    with open(HERE / name, "w", newline="", encoding="utf-8") as fh:
        fh.write("time," + ",".join(f'"{c}"' for c, _ in channels) + ",\n")  # quoted, as the app writes
        csv.writer(fh, lineterminator="\n").writerows(rows)


LEAFSPY_EXTRA = ["Speed1", "Speed2", "Wiper Status"]


def _leafspy_header() -> list[str]:
    import tomllib

    table = tomllib.loads((ROOT / "fastsim_panel" / "recordings" / "channels.toml").read_text(encoding="utf-8"))
    return table["formats"]["leafspy"]["headerless_layouts"][0]


def _deg_min(x: float) -> str:
    d = int(abs(x))
    return f"{'-' if x < 0 else ''}{d} {(abs(x) - d) * 60:.5f}"


def leafspy() -> None:
    """Made-up LeafSpy day: drive 1 (600 s), key-off 20 min, drive 2 (300 s); then a continuation file."""
    header = _leafspy_header()
    rng = np.random.default_rng(17)
    v = _speed_trace(900)
    p = _toy_power_kw(v, 1550.0)
    epoch0 = 1_500_000_000  # made up (2017-07-14 02:40 UTC)
    parts = [(0, 600, 0), (600, 900, 1800), (0, 300, 4000)]  # (first s, last s, clock offset)
    out = []
    for a, b, off in parts:
        rows, t = [], float(a)
        while t < b:
            k = int(t)
            volts = 370.0 - 0.01 * k
            amps = p[k] * 1000 / volts
            cells = dict.fromkeys(header, "0")
            stamp = epoch0 + off + int(t)
            import datetime as dt

            local = dt.datetime.fromtimestamp(stamp, dt.timezone(dt.timedelta(hours=-6)))
            cells.update({"Date/Time": f"{local:%m/%d/%Y} {local.hour}:{local:%M:%S}",
                          "Lat": _deg_min(9.93 + 1e-5 * k), "Long": _deg_min(-84.10 - 1e-5 * k),
                          "Elv": f"{1100 + int(10 * np.sin(k / 100))}", "Speed": f"{v[k] * 3.6:.1f}",
                          "Gids": "200", "SOC": f"{int(650000 - 40 * k)}", "Pack Volts": f"{volts:.2f}",
                          "Pack Amps": f"{amps:.3f}", "Ambient": "84", "epoch time": str(stamp),
                          "Odo(km)": str(51091 + k // 500), "A/C Pwr(250w)": "2", "Est Pwr Htr(250w)": "0",
                          "Aux Pwr(100w)": "3", "Motor Pwr(100w)": str(max(int(p[k] * 10), 0)),
                          "Pack T1 C": "28.3", "Pack T1 F": "82.9", "12v Bat Volts": "12.88", "VIN": "none",
                          "GPS Status": "578"})
            rows.append([cells[h] for h in header])
            t += rng.choice([5.0, 5.0, 6.0, 7.0])
        out.append(rows)
    with open(HERE / "leafspy_layout_sample.csv", "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(header)
        w.writerows(out[0] + out[1])
    with open(HERE / "leafspy_layout_sample_2.csv", "w", newline="", encoding="utf-8") as fh:
        csv.writer(fh, lineterminator="\n").writerows(out[2])


def torque() -> None:
    """Made-up Torque Pro trip log of a petrol car: two logs in one file (the header written again)."""
    header = ["GPS Time", " Device Time", " Longitude", " Latitude", "GPS Speed (Meters/second)",
              " Horizontal Dilution of Precision", " Altitude", " Bearing", " G(x)", " G(y)", " G(z)",
              " G(calibrated)", "Speed (OBD)(km/h)", "Engine RPM(rpm)", "Mass Air Flow Rate(g/s)",
              "Fuel flow rate/hour(l/hr)", "Engine Coolant Temperature(°C)", "Ambient air temp(°C)"]
    rng = np.random.default_rng(5)
    v = _speed_trace(900)
    wheel_kw = _toy_power_kw(v, 1400.0) - 0.6
    import datetime as dt

    t0 = dt.datetime(2019, 9, 3, 17, 13, 6, 602000)
    rows = []
    for a, b, off in ((0, 500, 0), (500, 900, 1200)):
        if a:
            rows.append(header)
        for k in range(a, b):
            when = t0 + dt.timedelta(seconds=k + off)
            fuel_kw = max(wheel_kw[k], 0.0) / 0.28 + 4.0  # toy engine: 28 % efficient, 4 kW at idle
            fuel_lph = fuel_kw / 42670.0 * 3600.0 / 0.743
            maf = fuel_kw / 42670.0 * 1000.0 * 14.7
            cells = [f"{when:%a %b %d %H:%M:%S} GMT+02:00 {when:%Y}", f"{when:%d-%b-%Y %H:%M:%S}.{when.microsecond // 1000:03d}",
                     f"{8.4 + 1e-5 * k:.6f}", f"{49.0 + 1e-5 * k:.6f}", f"{v[k]:.2f}", "4.0", "115", "0",
                     "0.01", "0.02", "0.98", "0.01", f"{v[k] * 3.6:.0f}", f"{800 + 25 * v[k]:.0f}",
                     f"{maf:.2f}", f"{fuel_lph:.3f}", f"{min(20 + k / 5, 90):.0f}", "22"]
            if rng.random() < 0.05:
                cells[15] = "-"  # a PID without a reading in this row
            rows.append(cells)
    with open(HERE / "torque_layout_sample.csv", "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(header)
        w.writerows(rows)


if __name__ == "__main__":
    carscanner(23 * 3600 + 52 * 60, "carscanner_drive_midnight.csv")
    carscanner(12 * 3600 + 52 * 60, "carscanner_drive_daytime.csv")
    leafspy()
    torque()
