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


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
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
