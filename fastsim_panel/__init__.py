"""fastsim_panel: a FASTSim-compatible vehicle energy simulator.

Public API (stable; other work is checked through it)::

    import fastsim_panel as fp
    wb = fp.load_workbook()                 # bundled workbook; .vehicles: name -> Vehicle
    cyc = fp.load_cycle("udds")             # bundled cycle name or a CSV path
    res = fp.simulate(wb.vehicles["2012 Ford Fusion"], cyc)   # one SimResult
    df = fp.simulate_batch(list(wb.vehicles.values()), [cyc])  # one row per vehicle x cycle
    lab = fp.label_fe(vehicle)              # EPA label fuel economy
    rep = fp.diagnose(recording, vehicle)   # mismatch diagnosis

Run conditions (ambient temperature, grade, added mass, aux load, air density,
wind, ...) are keyword arguments of ``simulate`` / ``simulate_batch``; see
:class:`fastsim_panel.conditions.Conditions`.

Imports are lazy so that the command line never loads Panel or Bokeh.
"""

from __future__ import annotations

import importlib

__version__ = "0.1.0"

_API = {
    "load_workbook": "fastsim_panel.workbook",
    "load_cycle": "fastsim_panel.cycle",
    "Cycle": "fastsim_panel.cycle",
    "Vehicle": "fastsim_panel.vehicle",
    "Powertrain": "fastsim_panel.vehicle",
    "Conditions": "fastsim_panel.conditions",
    "InputError": "fastsim_panel.errors",
    "simulate": "fastsim_panel.engine",
    "SimResult": "fastsim_panel.engine",
    "simulate_batch": "fastsim_panel.batch",
    "label_fe": "fastsim_panel.label",
    "accel_test": "fastsim_panel.performance",
    "load_recording": "fastsim_panel.recordings",
    "calibrate": "fastsim_panel.calibration",
    "diagnose": "fastsim_panel.diagnosis",
    "diagnose_each": "fastsim_panel.diagnosis.many",
}

__all__ = sorted(_API) + ["__version__"]


def __getattr__(name: str):
    try:
        module = _API[name]
    except KeyError:
        raise AttributeError(f"module 'fastsim_panel' has no attribute '{name}'") from None
    return getattr(importlib.import_module(module), name)


def __dir__():
    return __all__
