"""Trim TUM's BMW i3 trips to the columns the recording reader maps (rows and cell bytes unchanged).

Run from the repository root:  python3 tests/data/recordings/bmw_i3/make_trimmed.py SRC_DIR
SRC_DIR holds the original TripA01.csv, TripA06.csv, TripB16.csv (10 Hz, ';', latin-1; see
SOURCE.txt here).  Every column whose normalised header is in
``fastsim_panel.recordings.VARIABLE_MAP_TUM_BMW_I3`` is kept, in its original order, with its
header and every cell byte for byte; the other columns (throttle-independent thermocouples,
coolant temperatures, heater signals, ...) are removed.  :func:`fastsim_panel.recordings.load_recording`
reads only the mapped columns of this format, so it returns the same recording from either file.
"""

import os
import sys
import tempfile
from pathlib import Path

from fastsim_panel.cycle import normalize_column_name
from fastsim_panel.recordings import VARIABLE_MAP_TUM_BMW_I3

TRIPS = ("TripA01.csv", "TripA06.csv", "TripB16.csv")
HERE = Path(__file__).resolve().parent


def trim(src: Path, dst: Path) -> None:
    lines = src.read_bytes().decode("latin-1").split("\n")
    header = lines[0].rstrip("\r").split(";")
    keep = [j for j, h in enumerate(header) if normalize_column_name(h) in VARIABLE_MAP_TUM_BMW_I3]
    out = []
    for line in lines:
        if not line:
            out.append(line)
            continue
        end = "\r" if line.endswith("\r") else ""
        cells = line.rstrip("\r").split(";")
        out.append(";".join(cells[j] for j in keep) + end)
    fd, tmp = tempfile.mkstemp(dir=dst.parent, suffix=".tmp")
    with os.fdopen(fd, "wb") as fh:
        fh.write("\n".join(out).encode("latin-1"))
    os.replace(tmp, dst)


if __name__ == "__main__":
    src_dir = Path(sys.argv[1])
    for name in TRIPS:
        trim(src_dir / name, HERE / name)
