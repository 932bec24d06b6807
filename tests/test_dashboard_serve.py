"""The ``serve`` command: argument checks, and that it really serves the app."""

from __future__ import annotations

import socket
import subprocess
import sys
import time
import urllib.request

import pytest

from fastsim_panel.cli import main


def test_serve_help_lists_its_options(capsys):
    with pytest.raises(SystemExit) as exit_:
        main(["serve", "--help"])
    assert exit_.value.code == 0
    out = capsys.readouterr().out
    assert "--port" in out and "--show" in out and "--workbook" in out


def test_bad_arguments_are_one_line_errors(capsys, tmp_path):
    assert main(["serve", "--port", "70000"]) == 1
    assert "--port must be between 1 and 65535" in capsys.readouterr().err
    assert main(["serve", "--workbook", str(tmp_path / "missing.xlsx")]) == 1
    assert "missing.xlsx" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exit_:
        main(["serve", "--port", "eighty"])
    assert exit_.value.code == 2


@pytest.mark.slow
def test_serve_answers_http(tmp_path):
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    log = open(tmp_path / "serve.log", "w")
    proc = subprocess.Popen([sys.executable, "-m", "fastsim_panel", "serve", "--port", str(port)],
                            stdout=log, stderr=subprocess.STDOUT)
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:
            assert proc.poll() is None, (tmp_path / "serve.log").read_text()
            with socket.socket() as s:
                if s.connect_ex(("127.0.0.1", port)) == 0:
                    break
            time.sleep(0.3)
        with urllib.request.urlopen(f"http://localhost:{port}/app", timeout=180) as r:
            assert r.status == 200 and b"bokeh" in r.read().lower()
    finally:
        proc.terminate()
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(5)
        log.close()
