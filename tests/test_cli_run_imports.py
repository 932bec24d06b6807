"""The command line must not load Panel or Bokeh (architecture.md: start-up cost, headless use)."""

import subprocess
import sys

CHECK = r"""
import contextlib, io, sys
import fastsim_panel, fastsim_panel.cli
parser = fastsim_panel.cli.build_parser()
with contextlib.redirect_stdout(io.StringIO()) as out:
    try:
        fastsim_panel.cli.main(["run", "--help"])
    except SystemExit as exc:
        assert exc.code == 0, exc.code
    try:
        fastsim_panel.cli.main(["batch", "--help"])
    except SystemExit as exc:
        assert exc.code == 0, exc.code
assert "--vehicles" in out.getvalue() and "--scheduler" in out.getvalue()
import fastsim_panel.batch  # the batch runner is part of the CLI's import graph
loaded = sorted(m for m in sys.modules if m.split(".")[0] in ("panel", "bokeh"))
print("LOADED", loaded)
assert not loaded, loaded
"""


def test_cli_does_not_import_panel_or_bokeh():
    proc = subprocess.run([sys.executable, "-c", CHECK], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "LOADED []" in proc.stdout
