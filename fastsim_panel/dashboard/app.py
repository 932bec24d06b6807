"""Assemble the dashboard: header, message area and one tab per page.

``build_app(workbook=None)`` returns the servable layout and keeps the state on
it (``layout.state``) so notebooks and tests can drive the same objects the
browser sees.
"""

from __future__ import annotations

import os

import panel as pn

from fastsim_panel import __version__
from fastsim_panel.dashboard.pages import PAGES
from fastsim_panel.dashboard.state import DashboardState

HEADER_CSS = """
.fp-header {background: linear-gradient(90deg, #0b3d2e, #14694f); color: white; padding: 12px 20px;
            border-radius: 6px; font-family: system-ui, -apple-system, 'Segoe UI', Roboto, sans-serif;}
.fp-header h1 {margin: 0; font-size: 22px; font-weight: 600; letter-spacing: 0.3px;}
.fp-header p {margin: 3px 0 0 0; font-size: 13px; opacity: 0.85;}
"""
ALERT_CSS = """
:host .alert {padding: 6px 14px; margin: 0; font-size: 13px; white-space: pre-line;}
:host p {margin: 0.2em 0;}
"""
TABS_CSS = """
:host .bk-header {border-bottom: 2px solid #14694f;}
:host .bk-tab {font-size: 14px; padding: 6px 16px;}
:host .bk-tab.bk-active {background: #14694f; color: white; border-color: #14694f;}
"""

_EXTENSION_LOADED = False


def _extension() -> None:
    global _EXTENSION_LOADED
    if not _EXTENSION_LOADED:
        pn.extension("tabulator", notifications=False)
        _EXTENSION_LOADED = True


class Dashboard:
    """The dashboard of one browser session: the shared state and its pages."""

    def __init__(self, workbook: str | os.PathLike | None = None):
        _extension()
        self.state = DashboardState(workbook)
        self.pages = {cls.title: cls(self.state) for cls in PAGES}
        self.alert = pn.pane.Alert("", alert_type="info", visible=False, sizing_mode="stretch_width",
                                   css_classes=["app-message"], margin=(2, 10), stylesheets=[ALERT_CSS])
        self.state.param.watch(self._on_message, ["message", "message_kind"])

    def _on_message(self, *_):
        self.alert.param.update(object=self.state.message, alert_type=self.state.message_kind,
                                visible=bool(self.state.message))

    def view(self) -> pn.viewable.Viewable:
        header = pn.pane.HTML(
            "<div class='fp-header'><h1>fastsim_panel</h1>"
            f"<p>FASTSim-compatible vehicle energy simulator &middot; version {__version__}</p></div>",
            sizing_mode="stretch_width", margin=(8, 10), stylesheets=[HEADER_CSS])
        tabs = pn.Tabs(*[(title, page.view()) for title, page in self.pages.items()],
                       dynamic=False, sizing_mode="stretch_width", css_classes=["app-tabs"],
                       stylesheets=[TABS_CSS])
        layout = pn.Column(header, self.alert, tabs, sizing_mode="stretch_width")
        layout.dashboard = self  # reach the state from the layout (notebooks, tests)
        return layout


def build_app(workbook: str | os.PathLike | None = None) -> pn.viewable.Viewable:
    """The dashboard layout for ``workbook`` (``None`` = the bundled vehicle workbook)."""
    return Dashboard(workbook).view()
