"""Mismatch diagnosis: locate where a recording departs from the model and name the missing physics.

``diagnose(recording, vehicle)`` returns a :class:`DiagnosisReport` with the
baseline error, the mismatch windows, the effects found (the registered ones,
:mod:`.registry`: ``cold_start``, ``hvac_load``, ``road_grade``, ``added_mass``,
``air_density``, ``wind``, ``rolling_resistance`` built in) with their fitted parameters and a
plain-words explanation, the final error, and whether a significant mismatch is left
unexplained.  ``report.to_json(path)`` / ``report.to_html(path)`` write it.
``diagnose([rec1, rec2, ...], vehicle)`` fits the vehicle-level corrections
(``powertrain_efficiency``, ``base_load``) once across the recordings and returns a
:class:`VehicleDiagnosisReport` (the corrected vehicle and one trip-level report per recording).
Thresholds, grids and switches: :class:`DiagnosisSettings` (``diagnose(..., settings=...)``).

Modules, in the order of the pipeline: :mod:`.prepare` (the recording checked, simulated and
aligned once), :mod:`.locate` (noise level, mismatch windows, cross-validation folds),
:mod:`.search` (screen, fit and score, accept, report), :mod:`.effects` (one module per effect)
with :mod:`.registry` (the effects tried), :mod:`.fitting` (the shared numerics),
:mod:`.evidence` (held-out evidence, signatures, intervals), :mod:`.grade` (the road-grade
profile fit), :mod:`.vehicle_level` (the shared fit of several recordings), :mod:`.report` (the
report types, JSON + Bokeh HTML), :mod:`.many` (many recordings, each on its own, in
parallel), :mod:`.settings`.  The sensor alignment and fit metrics shared with calibration are
in :mod:`fastsim_panel.compare`.
"""

from fastsim_panel.diagnosis.effects import EFFECT_NAMES
from fastsim_panel.diagnosis.many import diagnose_each
from fastsim_panel.diagnosis.report import DiagnosisReport, Finding, VehicleDiagnosisReport
from fastsim_panel.diagnosis.search import diagnose
from fastsim_panel.diagnosis.settings import DiagnosisSettings
from fastsim_panel.diagnosis.vehicle_level import VEHICLE_EFFECT_NAMES

__all__ = ["diagnose", "diagnose_each", "DiagnosisReport", "DiagnosisSettings", "VehicleDiagnosisReport",
           "Finding", "EFFECT_NAMES", "VEHICLE_EFFECT_NAMES"]
