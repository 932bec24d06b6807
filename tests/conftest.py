"""Suite-wide pytest set-up.

Browser tests run last: pytest-playwright's session-scoped sync Playwright keeps an asyncio
event loop running in the main thread from its first use to the end of the session, after
which in-process tests that drive the dashboard's async callbacks with ``asyncio.run`` would
fail ("cannot be called from a running event loop").
"""

from __future__ import annotations


def pytest_collection_modifyitems(session, config, items):
    items.sort(key=lambda item: item.get_closest_marker("browser") is not None)
