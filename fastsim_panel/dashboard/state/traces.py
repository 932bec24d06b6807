"""State of the Traces page: which runs of the Run page's last results are overlaid.

:class:`TraceSelection` follows :attr:`RunState.results
<fastsim_panel.dashboard.state.run.RunState.results>`: every run is offered by its legend
name (:func:`result_label`), up to :data:`MAX_TRACE_RUNS` are drawn at once, and the first
choice takes runs of every powertrain in turn so that a mixed fleet shows each kind.  The
drawn runs' per-second channels download as one CSV table (:meth:`TraceSelection.csv_bytes`).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pandas as pd
import param

from fastsim_panel.errors import InputError
from fastsim_panel.units import MPS_PER_MPH, S_PER_H

#: how many runs the Traces page overlays at once (the plots hold one colour per run)
MAX_TRACE_RUNS = 8

#: per-second power channels of the Traces page: (SimResult attribute, legend text)
POWER_CHANNELS = (("tractive_kw", "tractive"), ("fc_out_kw", "engine out"), ("mc_out_kw", "motor out"),
                  ("ess_kw", "battery"), ("brake_kw", "brake"))


def result_label(result) -> str:
    """Short legend text for a SimResult: ``"<vehicle> | <cycle>"``."""
    return f"{result.vehicle.name} | {result.cycle.name}"


def result_labels(results: Sequence) -> list[str]:
    """Legend name of each run, made unique with ``(2)``, ``(3)`` where two runs share one."""
    out, seen = [], {}
    for r in results:
        base = result_label(r)
        seen[base] = seen.get(base, 0) + 1
        out.append(base if seen[base] == 1 else f"{base} ({seen[base]})")
    return out


def _channel(result, name: str, n: int) -> np.ndarray:
    values = getattr(result, name, None)
    if values is None:
        return np.full(n, np.nan)
    return np.asarray(values, dtype=float)


def trace_data(result) -> dict[str, np.ndarray]:
    """Per-second channels the Traces page draws for one SimResult.

    Returns
    -------
    dict of str to ndarray
        ``time_s`` [s]; ``cyc_speed_mph`` (target) and ``speed_mph`` (achieved) [mph];
        the :data:`POWER_CHANNELS` [kW]; ``soc`` [-] (NaN without a battery); ``fuel_kw``
        [kW]; cumulative ``fuel_cum_kwh`` and battery net discharge ``ess_cum_kwh`` [kWh].
    """
    t = np.asarray(result.time_s, dtype=float)
    n = len(t)
    has_battery = result.summary.get("soc_init") is not None
    dt_s = np.diff(t, prepend=t[0])
    data = {
        "time_s": t,
        "cyc_speed_mph": _channel(result, "cyc_speed_mps", n) / MPS_PER_MPH,
        "speed_mph": _channel(result, "speed_mps", n) / MPS_PER_MPH,
        "soc": _channel(result, "soc", n) if has_battery else np.full(n, np.nan),
        "fuel_kw": _channel(result, "fuel_kw", n),
    }
    for attr, _ in POWER_CHANNELS:
        data[attr] = _channel(result, attr, n)
    data["fuel_cum_kwh"] = np.nancumsum(data["fuel_kw"] * dt_s) / S_PER_H
    data["ess_cum_kwh"] = np.nancumsum(data["ess_kw"] * dt_s) / S_PER_H
    return data


def first_choice(results: Sequence, n: int = MAX_TRACE_RUNS) -> list[int]:
    """Indices of up to ``n`` runs to draw first: one run of each powertrain in turn, in run order."""
    by_pt: dict[str, list[int]] = {}
    for i, r in enumerate(results):
        by_pt.setdefault(r.vehicle.powertrain.value, []).append(i)
    queues = list(by_pt.values())
    picked: list[int] = []
    while len(picked) < min(n, len(results)):
        for q in queues:
            if q and len(picked) < n:
                picked.append(q.pop(0))
    return sorted(picked)


class TraceSelection(param.Parameterized):
    """The runs drawn on the Traces page, chosen among the last results by legend name."""

    runs = param.ListSelector(default=[], objects=[], doc="legend names of the runs drawn")

    def __init__(self, run_state, **params):
        super().__init__(**params)
        self.run_state = run_state
        run_state.param.watch(self._on_results, "results")
        self._on_results()

    def _on_results(self, *_):
        results = self.run_state.results
        labels = result_labels(results)
        self.param.runs.objects = labels
        chosen = [labels[i] for i in first_choice(results)]
        if chosen == self.runs:  # the same names, new results (a rerun): still redraw
            self.param.trigger("runs")
        else:
            self.runs = chosen

    def chosen(self) -> tuple[list, list[str]]:
        """The chosen runs (SimResults) and their legend names, in run order, at most :data:`MAX_TRACE_RUNS`."""
        labels = result_labels(self.run_state.results)
        keep = set(self.runs)
        pairs = [(r, lab) for r, lab in zip(self.run_state.results, labels, strict=True) if lab in keep]
        pairs = pairs[:MAX_TRACE_RUNS]
        return [r for r, _ in pairs], [lab for _, lab in pairs]

    def frame(self) -> pd.DataFrame:
        """The chosen runs' per-second channels stacked in one table (columns named with their units)."""
        results, labels = self.chosen()
        if not results:
            raise InputError("no run drawn: run a simulation (Run page) and choose runs on the Traces page")
        parts = []
        for r, lab in zip(results, labels, strict=True):
            data = trace_data(r)
            head = pd.DataFrame({"run": lab, "vehicle": r.vehicle.name, "powertrain": r.vehicle.powertrain.value,
                                 "cycle": r.cycle.name}, index=range(len(data["time_s"])))
            parts.append(pd.concat([head, pd.DataFrame(data)], axis=1))
        return pd.concat(parts, ignore_index=True)

    def csv_bytes(self) -> bytes:
        """:meth:`frame` as CSV (UTF-8, no index)."""
        return self.frame().to_csv(index=False).encode()
