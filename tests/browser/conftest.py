"""Browser-test fixtures: one ``panel serve app.py`` per session, driven by Debian's chromium.

Follows the verified recipe (``shared/recipes/panel-browser``): ``playwright install``
cannot download a browser here, so pytest-playwright is pointed at /usr/bin/chromium
through ``browser_type_launch_args``; the app runs in a ``panel serve`` subprocess on a
free port.  Without chromium every browser test is skipped with the reason.
"""

from __future__ import annotations

import contextlib
import os
import re
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
CHROMIUM = os.environ.get("CHROMIUM", "/usr/bin/chromium")
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync", "--no-first-run"]
ARTIFACTS = REPO / "artifacts"
SCREENSHOTS = ARTIFACTS / "screenshots"


def pytest_collection_modifyitems(config, items):
    here = Path(__file__).parent
    for item in items:
        if here in Path(str(item.fspath)).parents:
            item.add_marker(pytest.mark.browser)


@pytest.fixture(scope="session")
def browser_type_launch_args(browser_type_launch_args):
    if not os.access(CHROMIUM, os.X_OK):
        pytest.skip(f"browser tests need Debian's chromium at {CHROMIUM} (apt-get install chromium)")
    return {**browser_type_launch_args, "executable_path": CHROMIUM, "args": CHROMIUM_ARGS}


@pytest.fixture(scope="session")
def browser_context_args(browser_context_args):
    return {**browser_context_args, "viewport": {"width": 1400, "height": 900}, "accept_downloads": True}


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _wait_http(url: str, port: int, proc: subprocess.Popen, timeout: float = 240.0) -> None:
    """Wait for the port to accept connections, then for ONE full page load.

    One request only: every GET of /app builds a new session (workbook load, pages), so
    polling with short timeouts on a loaded machine would pile up sessions.
    """
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            raise RuntimeError(f"panel serve exited early with rc={proc.returncode} "
                               f"(log: {ARTIFACTS / 'panel-serve.log'})")
        with socket.socket() as s:
            if s.connect_ex(("127.0.0.1", port)) == 0:
                break
        time.sleep(0.3)
    remaining = max(deadline - time.monotonic(), 10.0)
    with urllib.request.urlopen(url, timeout=remaining) as r:
        if r.status != 200:
            raise RuntimeError(f"{url} answered HTTP {r.status}")


#: a server-log line that reports a failure: a traceback, a logged error or an exception
SERVER_PROBLEM = re.compile(r"Traceback \(most recent call last\)|\bERROR\b|^\w*(Error|Exception)\b|"
                            r"\b\w+(Error|Exception): ")


#: what tornado logs when a browser page closes while the server is still sending to it (the
#: next test's page replaces it): the client went away, no failure of the app
CLIENT_GONE = re.compile(r"^.*Task exception was never retrieved\n.*WebSocketProtocol13\.write_message.*\n"
                         r"(?:.*\n){0,16}?tornado\.websocket\.WebSocketClosedError *(?:\n|$)", re.M)


class ServerLog:
    """The ``panel serve`` log (its stdout and stderr); :meth:`problems` lists the failure lines
    written since the last :meth:`mark`."""

    def __init__(self, path: Path):
        self.path = path
        self.offset = 0

    def mark(self) -> None:
        self.offset = self.path.stat().st_size

    def text(self) -> str:
        with open(self.path, encoding="utf-8", errors="replace") as fh:
            fh.seek(self.offset)
            return fh.read()

    def problems(self) -> list[str]:
        text = CLIENT_GONE.sub("", self.text())
        return [line for line in text.splitlines() if SERVER_PROBLEM.search(line)]


@pytest.fixture(scope="session")
def server_log(app_url) -> ServerLog:
    return app_url.log


class _AppUrl(str):
    """The app's URL (a str), carrying the server's :class:`ServerLog`."""

    log: ServerLog


@pytest.fixture(autouse=True)
def _server_log_stays_clean(request):
    """Every test that uses the served app fails if the server logged a traceback or an error
    while it ran (a callback's exception never reaches the browser: only the log shows it)."""
    if "app_url" not in request.fixturenames:
        yield
        return
    log = request.getfixturevalue("server_log")
    log.mark()
    yield
    time.sleep(0.5)  # let the server finish writing what the test's last actions caused
    problems = log.problems()
    assert not problems, "server log:\n" + log.text()[-6000:]


@contextlib.contextmanager
def _panel_serve(log_path: Path, **env_extra):
    """``panel serve app.py`` on a free port (environment + ``env_extra``); yields the app's URL."""
    port = _free_port()
    log = open(log_path, "w")
    env = {**os.environ, "PYTHONWARNINGS": "ignore", **env_extra}
    proc = subprocess.Popen(
        [sys.executable, "-m", "panel", "serve", str(REPO / "app.py"), "--port", str(port),
         "--address", "127.0.0.1", "--allow-websocket-origin", f"127.0.0.1:{port}"],
        stdout=log, stderr=subprocess.STDOUT, cwd=REPO, env=env)
    url = _AppUrl(f"http://127.0.0.1:{port}/app")
    url.log = ServerLog(log_path)
    try:
        _wait_http(url, port, proc)
        yield url
    finally:
        proc.terminate()
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:  # e.g. a compiling thread slows the shutdown: reap it all the same
            proc.kill()
            proc.wait(10)
        log.close()


@pytest.fixture(scope="session")
def app_url():
    if not os.access(CHROMIUM, os.X_OK):
        pytest.skip(f"browser tests need Debian's chromium at {CHROMIUM}")
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    SCREENSHOTS.mkdir(parents=True, exist_ok=True)
    with _panel_serve(ARTIFACTS / "panel-serve.log") as url:
        yield url


@pytest.fixture
def fresh_app_url(tmp_path):
    """A server of its own as on a fresh install: an empty numba cache folder."""
    if not os.access(CHROMIUM, os.X_OK):
        pytest.skip(f"browser tests need Debian's chromium at {CHROMIUM}")
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    with _panel_serve(ARTIFACTS / "panel-serve-fresh.log", NUMBA_CACHE_DIR=str(tmp_path / "numba_cache")) as url:
        yield url


class Console:
    """Browser console errors and uncaught page errors seen during a test."""

    def __init__(self, page):
        self.errors: list[str] = []
        page.on("console", lambda msg: self.errors.append(f"console.{msg.type}: {msg.text}")
                if msg.type == "error" else None)
        page.on("pageerror", lambda exc: self.errors.append(f"pageerror: {exc}"))


@pytest.fixture
def console(page):
    return Console(page)
