"""What ``calibrate_camry.py`` and ``calibrate_i3.py`` share: the command line and the CSV row.

Each script calibrates one vehicle from public specifications and recordings, then replaces
that vehicle's row of the bundled calibrated-vehicle CSV
(``fastsim_panel/data/calibrated_vehicles.csv``), keeping every other row.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Callable

REPO = Path(__file__).resolve().parents[1]
#: the bundled calibrated-vehicle rows both scripts write
DEFAULT_OUT = REPO / "fastsim_panel" / "data" / "calibrated_vehicles.csv"
#: the recordings, one folder per vehicle
RECORDINGS_ROOT = REPO.parent / "shared" / "data" / "recordings"


def replace_vehicle_row(vehicle, out: Path) -> Path:
    """Write ``vehicle`` into the vehicle CSV ``out``, replacing only the row of the same name.

    Rows are sorted by vehicle name; a missing ``out`` is created with this one row.
    """
    from fastsim_panel.calibration import write_vehicle_csv
    from fastsim_panel.workbook import read_fastsim_csv

    others = []
    if out.exists():
        existing, _ = read_fastsim_csv(out)
        others = [v for n, v in existing.items() if n != vehicle.name]
    vehicles = sorted(others + [vehicle], key=lambda v: v.name)
    return write_vehicle_csv(vehicles, out, overwrite=True)


def main(run: Callable[[Path, Path], dict], description: str, default_recordings: Path, argv=None) -> int:
    """Command line of a calibration script: ``[--recordings DIR] [--out CSV]``; prints ``run``'s summary."""
    p = argparse.ArgumentParser(description=description)
    p.add_argument("--recordings", type=Path, default=default_recordings)
    p.add_argument("--out", type=Path, default=DEFAULT_OUT)
    args = p.parse_args(argv)
    print(json.dumps(run(args.recordings, args.out), indent=2))
    return 0
