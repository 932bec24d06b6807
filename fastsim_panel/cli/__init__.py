"""``fastsim-panel`` command line.

Each command lives in its own module ``fastsim_panel.cli.<module>`` with two
functions::

    def add_arguments(parser: argparse.ArgumentParser) -> None: ...
    def run(args: argparse.Namespace) -> int: ...   # exit code

and a module docstring whose first line is the command's help.  Every command is
listed in :data:`COMMANDS`; a module imports what it runs (engine, Panel, ...) inside
``run()``, so ``fastsim-panel --help`` stays quick and never loads Panel or Bokeh.  Input errors (:class:`fastsim_panel.errors.InputError`)
are printed one per line and give exit code 1; bad arguments give exit code 2
with a one-line message (argparse).  No traceback reaches the user for bad input.
"""

from __future__ import annotations

import argparse
import gc
import importlib
import sys

from fastsim_panel.errors import InputError

#: command name -> module name inside fastsim_panel.cli
COMMANDS: dict[str, str] = {
    "run": "run",
    "import": "import_",
    "label": "label",
    "validate": "validate",
    "export": "export",
    "batch": "batch",
    "diagnose": "diagnose",
    "diagnose-many": "diagnose_many",
    "calibrate": "calibrate",
    "new-vehicle": "new_vehicle",
    "import-epa": "import_epa",
    "validate-fleet": "validate_fleet",
    "serve": "serve",
    "warm-up": "warm_up",
}


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2
        self.exit(2, f"{self.prog}: error: {message}\n")


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    """The ``fastsim-panel`` parser.

    Parameters
    ----------
    only : str, optional
        Define the options of this command alone (``""``: of none); every command is still
        listed with its help line.  ``None`` (default) defines every command's options.  The
        command line builds only what it parses: a command's options may import a module
        for their choices (``label``'s ``--adjustment``), which ``--help`` does not need.
    """
    from fastsim_panel import __version__

    parser = _Parser(prog="fastsim-panel", description="FASTSim-compatible vehicle energy simulator")
    parser.add_argument("--version", action="version", version=f"fastsim-panel {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name, modname in COMMANDS.items():
        # each command module imports its heavy parts (engine, Panel, ...) inside run()
        mod = importlib.import_module(f"fastsim_panel.cli.{modname}")
        help_line = (mod.__doc__ or name).strip().splitlines()[0]
        p = sub.add_parser(name, help=help_line, description=(mod.__doc__ or "").strip())
        if only is None or only == name:
            mod.add_arguments(p)
        p.set_defaults(_run=mod.run)
    return parser


def _command_of(argv: list[str]) -> str:
    """The command named in ``argv`` (the first word not starting with ``-``), or ``""``."""
    first = next((a for a in argv if not a.startswith("-")), "")
    return first if first in COMMANDS else ""


#: the garbage collector's generation-0 threshold while a command runs as the program (Python's: 700)
GC_GEN0_THRESHOLD = 50_000


def _collect_less() -> None:
    """Fewer garbage collections for a command run as the program.

    Importing numba and loading its cached kernels creates some 10^5 long-lived objects, which
    the collector's default generation-0 threshold (700 allocations) traverses over and over:
    about 0.2 s of CPU time in a diagnosis of one trip.  Cycles are still collected, in larger
    batches.
    """
    gen0, gen1, gen2 = gc.get_threshold()
    gc.set_threshold(max(gen0, GC_GEN0_THRESHOLD), gen1, gen2)


def main(argv: list[str] | None = None) -> int:
    """Run the command of ``argv`` (default: ``sys.argv[1:]``) and return its exit code.

    Run as the program (``argv`` not given), the garbage collector collects less often
    (:func:`_collect_less`) and, once the command is done, every remaining object is frozen
    (:func:`gc.freeze`): the interpreter's exit then skips its collections over the objects of
    numba and the other libraries (about 0.3 s of CPU time after a diagnosis), whose memory
    goes with the process.  Called with ``argv`` (tests, notebooks), the collector is left alone.
    """
    if argv is not None:
        return _main(list(argv))
    _collect_less()
    try:
        return _main(sys.argv[1:])
    finally:
        gc.freeze()


def _main(argv: list[str]) -> int:
    parser = build_parser(only=_command_of(argv))
    args = parser.parse_args(argv)
    if not getattr(args, "command", None):
        parser.print_help()
        return 2
    try:
        return int(args._run(args) or 0)
    except InputError as exc:
        for problem in exc.problems:
            print(f"error: {problem}", file=sys.stderr)
        return 1
    except FileNotFoundError as exc:
        print(f"error: file not found: {exc.filename or exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
