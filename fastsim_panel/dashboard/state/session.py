"""The state of one browser session: every page's state, and the message area."""

from __future__ import annotations

import os
from collections.abc import Callable

import param

from fastsim_panel.dashboard.state.common import problems_text
from fastsim_panel.dashboard.state.diagnose import DiagnoseState
from fastsim_panel.dashboard.state.run import RunState
from fastsim_panel.dashboard.state.thermal import ThermalState
from fastsim_panel.dashboard.state.traces import TraceSelection
from fastsim_panel.dashboard.state.validation import FleetValidationState, ValidationState
from fastsim_panel.dashboard.state.vehicles import VehicleStore
from fastsim_panel.errors import InputError


class DashboardState(param.Parameterized):
    """Everything the dashboard holds, shared by its pages."""

    message = param.String(default="", doc="last message shown in the page header")
    message_kind = param.Selector(default="info", objects=["info", "success", "warning", "danger"])

    def __init__(self, workbook: str | os.PathLike | None = None, **params):
        super().__init__(**params)
        self.store = VehicleStore()
        self.load_error: str | None = None
        try:
            self.store.load(workbook)
        except Exception as exc:  # any failure is shown in the page; the app keeps running
            self.load_error = problems_text(exc)
        self.runs = RunState(self.store)
        self.traces = TraceSelection(self.runs)
        self.thermal = ThermalState(self.store, self.runs)
        self.validation = ValidationState(self.store, self.runs)
        self.fleet = FleetValidationState()
        self.diagnose = DiagnoseState(self.store)

    def notify(self, text: str, kind: str = "info") -> None:
        """Show ``text`` in the message area (``kind``: info, success, warning, danger)."""
        self.param.update(message=text, message_kind=kind)

    def clear_error(self) -> None:
        """Take down an error message: a later action succeeded, so the error is no longer current."""
        if self.message_kind == "danger" and self.message:
            self.param.update(message="", message_kind="info")

    def attempt(self, action: Callable[[], object], success: str | None = None):
        """Run ``action``; show its error (or ``success``) as a message instead of raising."""
        try:
            out = action()
        except InputError as exc:
            self.notify(problems_text(exc), "danger")
            return None
        except (OSError, ValueError, KeyError, TypeError, RuntimeError) as exc:
            self.notify(problems_text(exc), "danger")
            return None
        if success:
            self.notify(success, "success")
        else:
            self.clear_error()
        return out
