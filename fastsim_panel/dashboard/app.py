"""Assemble the dashboard: header, message area and one tab per page.

``build_app(workbook=None)`` returns the servable layout (pages built when first
shown) and keeps the dashboard on it (``layout.dashboard``) so notebooks and tests
can drive the same objects the browser sees.
"""

from __future__ import annotations

import os

import panel as pn

from fastsim_panel import __version__
from fastsim_panel.dashboard.pages import PAGES
from fastsim_panel.dashboard.state import DashboardState
from fastsim_panel.dashboard.warmup import WARMUP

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


class _Pages(dict):
    """Page title -> page of one session; a page is built the first time it is asked for."""

    def __init__(self, state: DashboardState):
        super().__init__()
        self._state = state
        self._classes = {cls.title: cls for cls in PAGES}

    def __missing__(self, title: str):
        page = self[title] = self._classes[title](self._state)
        return page


class Dashboard:
    """The dashboard of one browser session: its state and its pages.

    ``lazy=True`` (the server: :func:`build_app`) builds a page the first time its tab is
    shown, so a new session costs only its state and the first page; the read-only data
    behind them (workbook, cycles, per-vehicle values) is shared by every session of the
    process (:mod:`.state.common`).  ``lazy=False`` (notebooks, tests) builds every page at
    once.  Showing a page the first time calls its ``shown()`` (the Validation page then
    computes and draws its points).
    """

    def __init__(self, workbook: str | os.PathLike | None = None, *, lazy: bool = False):
        _extension()
        self.state = DashboardState(workbook)
        if pn.state.curdoc is not None:  # a served session: its uploaded copies go with it
            pn.state.on_session_destroyed(lambda _ctx, store=self.state.store: store.close())
        self.lazy = lazy
        self.titles = [cls.title for cls in PAGES]
        self.pages = _Pages(self.state)
        for title in self.titles[:1] if lazy else self.titles:
            self.pages[title]  # noqa: B018 - builds the page
        self._shown: set[str] = set()
        self._slots: dict[str, pn.Column] = {}
        self.alert = pn.pane.Alert("", alert_type="info", visible=False, sizing_mode="stretch_width",
                                   css_classes=["app-message"], margin=(2, 10), stylesheets=[ALERT_CSS])
        self.state.param.watch(self._on_message, ["message", "message_kind"])
        self.compile_status = pn.pane.Alert(WARMUP.status(), alert_type="warning", visible=WARMUP.running,
                                            sizing_mode="stretch_width", css_classes=["compile-status"],
                                            margin=(2, 10), stylesheets=[ALERT_CSS])
        self._poll = None

    def _follow_warmup(self) -> None:
        """While the engine compiles (:data:`WARMUP`), say so in the page, updated every second."""
        text = WARMUP.status()
        self.compile_status.param.update(object=text, visible=bool(text))
        if not text and self._poll is not None:
            self._poll.stop()
            self._poll = None

    def _on_message(self, *_):
        self.alert.param.update(object=self.state.message, alert_type=self.state.message_kind,
                                visible=bool(self.state.message))

    def _on_tab(self, event) -> None:
        self.show(self.titles[event.new])

    def show(self, title: str) -> None:
        """Build page ``title`` into its tab if not yet there, and tell it the first time it is shown."""
        slot = self._slots.get(title)
        if slot is not None and not slot.objects:
            slot[:] = [self.pages[title].view()]
        if title not in self._shown:
            self._shown.add(title)
            self.pages[title].shown()

    def view(self) -> pn.viewable.Viewable:
        header = pn.pane.HTML(
            "<div class='fp-header'><h1>fastsim_panel</h1>"
            f"<p>FASTSim-compatible vehicle energy simulator &middot; version {__version__}</p></div>",
            sizing_mode="stretch_width", margin=(8, 10), stylesheets=[HEADER_CSS])
        self._slots = {title: pn.Column(*([self.pages[title].view()] if title in self.pages else []),
                                        sizing_mode="stretch_width") for title in self.titles}
        tabs = pn.Tabs(*self._slots.items(), dynamic=False, sizing_mode="stretch_width",
                       css_classes=["app-tabs"], stylesheets=[TABS_CSS])
        tabs.param.watch(self._on_tab, "active")
        self._shown.add(self.titles[tabs.active])
        if WARMUP.running and pn.state.curdoc is not None and pn.state.curdoc.session_context is not None:
            self._poll = pn.state.add_periodic_callback(self._follow_warmup, period=1000)
        messages = pn.Column(self.compile_status, self.alert, sizing_mode="stretch_width", margin=0)
        layout = pn.Column(header, messages, tabs, sizing_mode="stretch_width")
        layout.dashboard = self  # reach the state from the layout (notebooks, tests)
        return layout


def build_app(workbook: str | os.PathLike | None = None) -> pn.viewable.Viewable:
    """The served dashboard layout for ``workbook`` (``None`` = the bundled vehicle workbook).

    Pages are built when their tab is first shown (see :class:`Dashboard`).  The first call
    starts compiling the engine in the background (:data:`~fastsim_panel.dashboard.warmup.WARMUP`;
    ``fastsim-panel serve`` starts it before the first session), and the page says so while
    it runs.
    """
    WARMUP.start()
    return Dashboard(workbook, lazy=True).view()
