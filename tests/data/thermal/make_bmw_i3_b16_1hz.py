"""Reduce TUM's BMW i3 TripB16 (10 Hz, ';', latin-1) to the 1 Hz columns the thermal tests use.

Run from the repository root:  python3 tests/data/thermal/make_bmw_i3_b16_1hz.py
Source: ../shared/data/recordings/bmw_i3/TripB16.csv (see SOURCE.txt here).  Each output row is
the mean of the ten 0.1 s samples of that second.
"""

import os
import sys
import tempfile

import pandas as pd

SRC = sys.argv[1] if len(sys.argv) > 1 else "../shared/data/recordings/bmw_i3/TripB16.csv"
DST = os.path.join(os.path.dirname(__file__), "bmw_i3_TripB16_1hz.csv")
COLUMNS = {
    "Velocity [km/h]": "speed_kmh",
    "Ambient Temperature [°C]": "ambient_temp_c",
    "Cabin Temperature Sensor [°C]": "cabin_temp_c",
    "Heating Power CAN [kW]": "heating_power_kw",
}

d = pd.read_csv(SRC, sep=";", encoding="latin-1")
sec = (d["Time [s]"] // 1).astype(int)
out = d[list(COLUMNS)].groupby(sec).mean().rename(columns=COLUMNS)
out.index.name = "time_s"
fd, tmp = tempfile.mkstemp(dir=os.path.dirname(DST), suffix=".tmp")
os.close(fd)
out.round(4).to_csv(tmp)
os.replace(tmp, DST)
