"""Mismatch diagnosis: locate where a recording departs from the model and name the missing physics.

``diagnose(recording, vehicle)`` returns a :class:`DiagnosisReport` with the
baseline error, the mismatch windows, the effects found (``cold_start``,
``hvac_load``, ``road_grade``, ``added_mass``, ``air_density``, ``wind``,
``rolling_resistance``) with their fitted parameters and a plain-words
explanation, the final error, and whether a significant mismatch is left
unexplained.  ``report.to_json(path)`` / ``report.to_html(path)`` write it.

Modules: :mod:`.locate` (residual, alignment, windows), :mod:`.effects` (the
effect library), :mod:`.core` (the search), :mod:`.report` (JSON + Bokeh HTML).
"""

import sys
import types

from fastsim_panel.diagnose.core import DiagnosisReport, Finding, diagnose
from fastsim_panel.diagnose.effects import EFFECT_NAMES

__all__ = ["diagnose", "DiagnosisReport", "Finding", "EFFECT_NAMES"]


class _CallableModule(types.ModuleType):
    """Importing this subpackage binds ``fastsim_panel.diagnose`` to the module, which would
    shadow the lazily exported function; calling the module calls :func:`diagnose`, so
    ``fastsim_panel.diagnose(recording, vehicle)`` works however it was reached."""

    def __call__(self, *args, **kwargs) -> DiagnosisReport:
        return diagnose(*args, **kwargs)


sys.modules[__name__].__class__ = _CallableModule
