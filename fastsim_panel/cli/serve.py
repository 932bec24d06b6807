"""Open the dashboard in a browser (Panel server).

``fastsim-panel serve [--port P] [--show] [--workbook W.xlsx]`` serves the same
app as ``panel serve app.py``; Panel is imported only when this command runs.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from fastsim_panel.errors import InputError, Problem


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--port", type=int, default=5006, help="port to listen on (default 5006)")
    parser.add_argument("--show", action="store_true", help="open a browser tab")
    parser.add_argument("--workbook", help="vehicle workbook to start on (default: the bundled one)")
    parser.add_argument("--address", default="localhost", help="address to bind (default localhost)")


def run(args: argparse.Namespace) -> int:
    if not 0 < args.port < 65536:
        raise InputError(Problem(f"--port must be between 1 and 65535, got {args.port}"))
    if args.workbook and not Path(args.workbook).is_file():
        raise InputError(Problem("workbook file not found", file=args.workbook))
    from fastsim_panel.dashboard.warmup import WARMUP

    WARMUP.start()  # compile the engine (or load numba's cache) while Panel starts and the first page loads
    import panel as pn

    from fastsim_panel.dashboard.app import build_app

    workbook = args.workbook

    print(f"fastsim_panel dashboard on http://{args.address}:{args.port}/app  (Ctrl+C to stop)")
    pn.serve({"app": lambda: build_app(workbook)}, port=args.port, address=args.address, show=args.show,
             title="fastsim_panel", websocket_origin=[f"{args.address}:{args.port}", f"localhost:{args.port}"],
             threaded=False)
    return 0
