"""State of the Export page: the files made from the Run page's last results."""

from __future__ import annotations

from fastsim_panel import excel_export
from fastsim_panel.dashboard.state.common import _read_back
from fastsim_panel.errors import InputError


def results_workbook_bytes(runs) -> bytes:
    """The results workbook (``excel_export.write_results``) of ``runs``' last run."""
    if not runs.results:
        raise InputError("run a simulation first (Run page)")
    from fastsim_panel import __version__

    metadata = {"tool": f"fastsim_panel {__version__} dashboard",
                "vehicles source": runs.store.source,
                "cycles": ", ".join(dict.fromkeys(r.cycle.name for r in runs.results)),
                "conditions": ", ".join(f"{k}={v}" for k, v in runs.settings.conditions().items()) or "base FASTSim"}
    vehicles = list(dict.fromkeys(r.vehicle for r in runs.results))
    return _read_back(lambda p: excel_export.write_results(p, runs.results, label_rows=runs.label_rows or None,
                                                           vehicles=vehicles, metadata=metadata), ".xlsx")


def summary_csv_bytes(runs) -> bytes:
    """The summary table of ``runs``' last run as CSV (one row per vehicle x cycle)."""
    if not runs.results:
        raise InputError("run a simulation first (Run page)")
    return runs.summary_frame().to_csv(index=False).encode()
