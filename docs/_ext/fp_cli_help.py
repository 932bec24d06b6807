"""Sphinx directive ``.. fp-cli-help:: COMMAND``: the ``--help`` text of a command, at build time.

The text comes from :func:`fastsim_panel.cli.build_parser` (the parser ``fastsim-panel``
itself uses), so the documented options cannot drift from the program.  Without an
argument the top-level ``fastsim-panel --help`` is shown.
"""

from __future__ import annotations

import argparse
import os

from docutils import nodes
from sphinx.util.docutils import SphinxDirective

_WIDTH = "96"


def _subparsers(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    for action in parser._actions:  # argparse keeps sub-commands in a private action
        if isinstance(action, argparse._SubParsersAction):
            return dict(action.choices)
    return {}


def help_text(command: str | None) -> str:
    from fastsim_panel.cli import build_parser

    old = os.environ.get("COLUMNS")
    os.environ["COLUMNS"] = _WIDTH  # argparse wraps to the terminal width: fix it
    try:
        parser = build_parser()
        if command:
            subs = _subparsers(parser)
            if command not in subs:
                raise ValueError(f"unknown fastsim-panel command {command!r}; known: {', '.join(subs)}")
            parser = subs[command]
        return parser.format_help()
    finally:
        if old is None:
            os.environ.pop("COLUMNS", None)
        else:
            os.environ["COLUMNS"] = old


class CliHelp(SphinxDirective):
    optional_arguments = 1
    has_content = False

    def run(self):
        command = self.arguments[0] if self.arguments else None
        try:
            text = help_text(command)
        except ValueError as exc:
            raise self.error(str(exc)) from None
        block = nodes.literal_block(text, text)
        block["language"] = "text"
        return [block]


def setup(app):
    app.add_directive("fp-cli-help", CliHelp)
    return {"parallel_read_safe": True, "version": "1"}
