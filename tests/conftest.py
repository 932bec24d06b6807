"""Suite-wide pytest set-up.

Browser tests run last: pytest-playwright's session-scoped sync Playwright keeps an asyncio
event loop running in the main thread from its first use to the end of the session, after
which in-process tests that drive the dashboard's async callbacks with ``asyncio.run`` would
fail ("cannot be called from a running event loop").
"""

from __future__ import annotations

import os

import pytest


def pytest_collection_modifyitems(session, config, items):
    items.sort(key=lambda item: item.get_closest_marker("browser") is not None)


@pytest.fixture(scope="session", autouse=True)
def _workbook_cache_dir(tmp_path_factory):
    """Parsed-workbook cache of this test session in a temporary folder, never the user's."""
    old = os.environ.get("FASTSIM_PANEL_CACHE_DIR")
    os.environ["FASTSIM_PANEL_CACHE_DIR"] = str(tmp_path_factory.mktemp("fastsim_panel_cache"))
    yield
    if old is None:
        os.environ.pop("FASTSIM_PANEL_CACHE_DIR", None)
    else:
        os.environ["FASTSIM_PANEL_CACHE_DIR"] = old
