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


#: JS returning the first Bokeh model whose css_classes include the class given as argument
MODEL_BY_CLASS = ("(cls) => Array.from(Bokeh.documents[0]._all_models.values())"
                  ".find(m => m.css_classes && m.css_classes.includes(cls))")


def set_model(page, css_class: str, attr: str, value) -> None:
    """Set ``attr`` of the widget model carrying ``css_class`` as a user's input would (synced to the server)."""
    page.evaluate("([cls, attr, value]) => { const m = (%s)(cls); m[attr] = value; }" % MODEL_BY_CLASS,
                  [css_class, attr, value])


def get_model(page, css_class: str, attr: str):
    """``attr`` of the widget model carrying ``css_class`` (arrays as lists)."""
    return page.evaluate("([cls, attr]) => { const m = (%s)(cls); const v = m[attr];"
                         " return (v && typeof v !== 'string' && v.length !== undefined) ? Array.from(v) : v; }"
                         % MODEL_BY_CLASS, [css_class, attr])


def table_column(page, css_class: str, column: str) -> list:
    """Column ``column`` of the data of the Tabulator carrying ``css_class``."""
    return page.evaluate("([cls, col]) => Array.from((%s)(cls).source.data[col])" % MODEL_BY_CLASS,
                         [css_class, column])


def renderer_of(page, source: str, field: str) -> dict:
    """Visibility and line style of the glyph renderer drawing ``field`` of the data source named ``source``."""
    return page.evaluate(
        "([src, field]) => { const r = Array.from(Bokeh.documents[0]._all_models.values()).find(m =>"
        " m.glyph && m.data_source && m.data_source.name === src && m.glyph.y && m.glyph.y.field === field);"
        " if (!r) return null; const g = r.glyph;"
        " const val = (p) => (p && typeof p === 'object' && 'value' in p) ? p.value : p;"
        " return {visible: r.visible, color: val(g.line_color), width: val(g.line_width),"
        " dash: val(g.line_dash)}; }", [source, field])
