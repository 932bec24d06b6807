"""State of the Traces page: the per-second channels of the Run page's last results.

The page has no inputs of its own: it overlays :attr:`RunState.results
<fastsim_panel.dashboard.state.run.RunState.results>` and names each run as below.
"""

from __future__ import annotations


def result_label(result) -> str:
    """Short legend text for a SimResult: ``"<vehicle> | <cycle>"``."""
    return f"{result.vehicle.name} | {result.cycle.name}"
