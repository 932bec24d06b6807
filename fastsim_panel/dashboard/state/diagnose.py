"""State of the Diagnose page: a measured recording, the vehicle it is compared with, the diagnosis."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import param

from fastsim_panel import recordings
from fastsim_panel.dashboard.state.common import (
    _as_dict,
    _atomic_bytes_to_file,
    _rename_file,
    follow_vehicles,
)
from fastsim_panel.dashboard.state.vehicles import VehicleStore
from fastsim_panel.errors import InputError


class DiagnoseState(param.Parameterized):
    """A measured recording, the vehicle it is compared with, and the diagnosis."""

    vehicle = param.Selector(default=None, objects=[], allow_None=True)
    recording_name = param.String(default="")
    report = param.Parameter(default=None, doc="diagnosis report of the last run")

    def __init__(self, store: VehicleStore, **params):
        super().__init__(**params)
        self.store = store
        self.recording = None
        follow_vehicles(store, self, "vehicle")

    def load_bytes(self, data: bytes, filename: str) -> None:
        """Read an uploaded recording with ``recordings.load_recording``."""
        path = _atomic_bytes_to_file(data, Path(filename).suffix or ".csv")
        try:
            rec = recordings.load_recording(path)
        except InputError as exc:
            raise _rename_file(exc, filename) from None
        finally:
            path.unlink(missing_ok=True)
        self.recording = rec
        self.param.update(recording_name=filename, report=None)

    def run(self):
        """Diagnose the loaded recording against the chosen vehicle."""
        if self.recording is None:
            raise InputError("upload a recording first")
        if self.vehicle is None:
            raise InputError("choose a vehicle")
        from fastsim_panel.diagnosis import diagnose

        self.report = diagnose(self.recording, self.store.vehicles[self.vehicle])
        return self.report


def findings_frame(report) -> pd.DataFrame:
    """The report's findings as a table (one row per finding, scalar fields only)."""
    if report is None:
        return pd.DataFrame()
    findings = getattr(report, "findings", None)
    if findings is None and isinstance(report, dict):
        findings = report.get("findings")
    rows = []
    for f in findings or []:
        d = _as_dict(f)
        row = {k: v for k, v in d.items() if isinstance(v, (str, int, float, bool, type(None)))}
        params = d.get("parameters")
        if isinstance(params, dict):  # fitted parameters as text; per-second arrays left out
            row["parameters"] = ", ".join(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}"
                                          for k, v in params.items() if np.ndim(v) == 0)
        rows.append(row)
    return pd.DataFrame(rows)
