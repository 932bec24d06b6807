"""Dashboard state: what the user has loaded, edited, chosen and run.

Everything the pages show lives here, in :class:`param.Parameterized` classes that do not
import Panel or Bokeh, so the logic is testable without a server or a browser
(``tests/test_dashboard_state.py``).  The pages (:mod:`..pages`) only bind widgets to these
parameters and draw what the methods return.  One module per page:

- :mod:`.vehicles`: :class:`VehicleStore`, the vehicles loaded from a workbook and edited;
- :mod:`.run`: :class:`RunSettings` and :class:`RunState`, vehicles x cycles and results;
- :mod:`.traces`: :class:`TraceSelection`, the runs overlaid on the Traces page and their CSV;
- :mod:`.thermal`: :class:`ThermalState`, cold versus hot start;
- :mod:`.validation`: :class:`ValidationState` (workbook vs labels) and
  :class:`FleetValidationState` (EPA test cars);
- :mod:`.diagnose`: :class:`DiagnoseState`, recordings (uploaded or bundled examples) against a
  vehicle, the findings table and each finding's evidence;
- :mod:`.export`: the results workbook and summary CSV of the last run;
- :mod:`.session`: :class:`DashboardState`, one browser session's state and messages;
- :mod:`.common`: error text, upload files, and the caches shared by every session of a
  server process (workbook, cycles, per-vehicle values).

Each analysis comes from the project API (workbook, engine, label, performance,
excel_export, recordings, diagnosis).
"""

from fastsim_panel.dashboard.state.common import (
    bytes_io,
    follow_vehicles,
    problems_text,
)
from fastsim_panel.dashboard.state.diagnose import (
    EXAMPLES,
    FORMAT_VEHICLES,
    DiagnoseResult,
    DiagnoseState,
    effect_regressor,
    evidence_data,
    evidence_for,
    example_titles,
    findings_frame,
    format_vehicle,
    results_frame,
)
from fastsim_panel.dashboard.state.export import results_workbook_bytes, summary_csv_bytes
from fastsim_panel.dashboard.state.run import (
    LABEL_COLUMNS,
    SUMMARY_COLUMNS,
    TRACE_MISS_TOL_MPS,
    RunSettings,
    RunState,
    charge_mode,
    to_metric,
)
from fastsim_panel.dashboard.state.session import DashboardState
from fastsim_panel.dashboard.state.thermal import (
    ThermalState,
    cold_and_hot,
    cold_start_penalty_pct,
    thermal_channels,
    thermal_components,
)
from fastsim_panel.dashboard.state.traces import MAX_TRACE_RUNS, TraceSelection, result_label
from fastsim_panel.dashboard.state.validation import (
    FLEET_CHUNK,
    FLEET_COLUMNS,
    FLEET_PHYSICS,
    FLEET_POWERTRAIN_NOTES,
    FLEET_PROCEDURES,
    VALIDATION_CHUNK,
    VALIDATION_METRICS,
    FleetValidationState,
    ValidationState,
    validation_frame_row,
    within_share,
)
from fastsim_panel.dashboard.state.vehicles import (
    VehicleStore,
    column_title,
    edited_vehicle,
    table_columns,
    vehicle_record,
    vehicles_frame,
)

__all__ = [
    "EXAMPLES", "FORMAT_VEHICLES", "DiagnoseResult", "effect_regressor", "evidence_data", "evidence_for",
    "example_titles", "format_vehicle", "results_frame",
    "FLEET_CHUNK", "FLEET_COLUMNS", "FLEET_PHYSICS", "FLEET_POWERTRAIN_NOTES", "FLEET_PROCEDURES", "LABEL_COLUMNS", "SUMMARY_COLUMNS",
    "VALIDATION_CHUNK", "VALIDATION_METRICS", "DashboardState", "DiagnoseState", "FleetValidationState",
    "MAX_TRACE_RUNS", "TRACE_MISS_TOL_MPS", "charge_mode", "RunSettings", "RunState", "TraceSelection", "ThermalState", "ValidationState", "VehicleStore", "bytes_io", "column_title",
    "edited_vehicle", "findings_frame", "follow_vehicles", "problems_text", "result_label",
    "results_workbook_bytes", "summary_csv_bytes", "table_columns", "thermal_channels", "thermal_components",
    "cold_and_hot", "cold_start_penalty_pct", "to_metric",
    "validation_frame_row", "vehicle_record", "vehicles_frame", "within_share",
]
