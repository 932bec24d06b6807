"""The command line run as the program collects garbage less often and skips the exit's collection;
called as a function (``main(argv)``, tests, notebooks) it leaves the collector alone."""

import contextlib
import gc
import io
import subprocess
import sys

from fastsim_panel.cli import GC_GEN0_THRESHOLD, main

PROGRAM = r"""
import gc, sys
from fastsim_panel.cli import main
sys.argv = ["fastsim-panel"]  # no command: prints the help, exit code 2
code = main()
print("RESULT", code, gc.get_threshold()[0], gc.get_freeze_count())
"""


def test_main_as_program_raises_the_threshold_and_freezes_at_the_end():
    proc = subprocess.run([sys.executable, "-c", PROGRAM], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    line = next(x for x in proc.stdout.splitlines() if x.startswith("RESULT"))
    code, threshold, frozen = map(int, line.split()[1:])
    assert code == 2
    assert threshold == GC_GEN0_THRESHOLD > 700  # Python's default generation-0 threshold is 700
    assert frozen > 1000  # the interpreter's and the CLI's objects, at least


def test_main_with_argv_leaves_the_collector_alone():
    before, frozen = gc.get_threshold(), gc.get_freeze_count()
    with contextlib.redirect_stdout(io.StringIO()):
        assert main([]) == 2
    assert gc.get_threshold() == before
    assert gc.get_freeze_count() == frozen
