"""Small helpers shared by the browser tests (page navigation and Bokeh model access)."""

from __future__ import annotations

from pathlib import Path

SCREENSHOTS = Path(__file__).resolve().parents[2] / "artifacts" / "screenshots"

READY = "() => window.Bokeh && Bokeh.documents.length > 0"


def open_app(page, url: str) -> None:
    """Load the app and wait until Bokeh has rendered the tab headers."""
    page.goto(url)
    page.wait_for_function(READY, timeout=150_000)
    page.locator(".bk-tab").first.wait_for(timeout=150_000)


def goto_tab(page, title: str) -> None:
    """Click the tab header ``title`` (CSS locators pierce Bokeh's open shadow DOM)."""
    page.locator(".bk-tab", has_text=title).first.click()
    page.wait_for_timeout(300)
    # the served app builds a page when its tab is first shown: wait until it has arrived
    page.locator(f".page-{title.lower()}").first.wait_for(state="attached", timeout=60_000)


def model_data_js(name: str, column: str) -> str:
    """JS returning column ``column`` of the data source named ``name`` (null if absent)."""
    return ("() => { const m = Bokeh.documents[0].get_model_by_name('%s');"
            " return m ? Array.from(m.data['%s']) : null; }" % (name, column))


def screenshot(page, name: str) -> Path:
    SCREENSHOTS.mkdir(parents=True, exist_ok=True)
    path = SCREENSHOTS / f"{name}.png"
    page.screenshot(path=str(path), full_page=True)
    return path
