"""Options and input/output helpers shared by the table-writing commands.

``run``, ``batch``, ``export``, ``label`` and ``validate`` read workbook vehicles
(``--workbook``, ``--vehicles``), most read cycles (``--cycles``) and run conditions
(``--ambient-c``, ``--thermal``, ...), and write a table (``--out``, ``--force``, ``-q``)
the same way: an existing ``--out`` is never overwritten without ``--force``, an input
file never, and files are written atomically through :mod:`fastsim_panel._io`.
"""

from __future__ import annotations

import argparse
import difflib
import math
import os
from pathlib import Path

from fastsim_panel._io import atomic_write
from fastsim_panel.errors import InputError, Problem

OUT_SUFFIXES = (".csv", ".xlsx")


def _finite_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be a finite number, got {text!r}")
    return value


def _out_path(text: str) -> Path:
    path = Path(text)
    if path.suffix.lower() not in OUT_SUFFIXES:
        raise argparse.ArgumentTypeError(
            f"--out must end in {' or '.join(OUT_SUFFIXES)}, got {text!r}"
        )
    return path


def add_vehicle_arguments(parser: argparse.ArgumentParser) -> None:
    """``--workbook`` and ``--vehicles`` (every command that reads workbook vehicles)."""
    parser.add_argument(
        "--workbook", metavar="W.xlsx", type=Path, default=None,
        help="vehicle workbook (default: the bundled FASTSim vehicle workbook)",
    )
    parser.add_argument(
        "--vehicles", metavar="all|NAME,NAME", default="all",
        help="vehicles to simulate: 'all' (default) or comma-separated names as in the workbook",
    )


def positive_int(text: str) -> int:
    """argparse type: a whole number >= 1 (``--workers``, ``--chunk-size``)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {value}")
    return value


def scheduler_text(text: str) -> str:
    """argparse type: a ``--scheduler`` value :func:`fastsim_panel.batch.parse_scheduler` accepts."""
    from fastsim_panel.batch import parse_scheduler

    try:
        parse_scheduler(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    return text


def add_adjustment_argument(parser: argparse.ArgumentParser) -> None:
    """``--adjustment``: the EPA 2-cycle coefficient set (default FASTSim's rule by model year)."""
    from fastsim_panel.label import ADJUSTMENTS, DEFAULT_ADJUSTMENT

    parser.add_argument("--adjustment", choices=ADJUSTMENTS, default=DEFAULT_ADJUSTMENT,
                        help="EPA adjustment coefficients (default 'auto': 2008 before model "
                             "year 2017, else 2017, as FASTSim chooses)")


def add_output_arguments(parser: argparse.ArgumentParser, metavar: str) -> None:
    """``--out`` (CSV on stdout when omitted), ``--force`` and ``-q`` for table-writing commands."""
    parser.add_argument("--out", metavar=metavar, type=_out_path, default=None,
                        help="output file; default: CSV on stdout")
    parser.add_argument("--force", action="store_true", help="overwrite an existing --out file")
    parser.add_argument("-q", "--quiet", action="store_true", help="no progress bar on stderr")


def add_conditions_arguments(parser: argparse.ArgumentParser) -> None:
    """The run-condition options (``--ambient-c``, ``--thermal``, ...); see :func:`conditions_from_args`."""
    cond = parser.add_argument_group("run conditions (defaults reproduce base FASTSim)")
    cond.add_argument("--ambient-c", metavar="X", type=_finite_float, default=None,
                      help="ambient temperature [degC] (default 22)")
    cond.add_argument("--init-temp-c", metavar="X", type=_finite_float, default=None,
                      help="initial engine/cabin/battery temperature [degC] (default: warm); "
                           "used with --thermal")
    cond.add_argument("--altitude-m", metavar="X", type=_finite_float, default=None,
                      help="altitude above sea level [m] (default 0)")
    cond.add_argument("--wind-mps", metavar="X", type=_finite_float, default=None,
                      help="headwind [m/s], negative = tailwind (default 0)")
    cond.add_argument("--thermal", action=argparse.BooleanOptionalAction, default=None,
                      help="switch the thermal model on (default off, as base FASTSim)")


def add_common_arguments(parser: argparse.ArgumentParser) -> None:
    """Workbook, vehicle selection, run conditions and ``-q`` (run, batch, export)."""
    add_vehicle_arguments(parser)
    add_conditions_arguments(parser)
    parser.add_argument("-q", "--quiet", action="store_true", help="no progress bar on stderr")


def add_cycle_arguments(parser: argparse.ArgumentParser) -> None:
    """``--cycles`` (bundled names and/or CSV files; default udds,hwfet); read with :func:`load_cycles`."""
    parser.add_argument(
        "--cycles", metavar="udds,hwfet,PATH.csv", default="udds,hwfet",
        help="comma-separated bundled cycle names and/or cycle CSV files (default udds,hwfet)",
    )


def conditions_from_args(args: argparse.Namespace) -> dict:
    """Keyword arguments for ``simulate`` / ``simulate_batch`` from the CLI options given."""
    mapping = {
        "ambient_c": "ambient_temp_c",
        "init_temp_c": "init_temp_c",
        "altitude_m": "altitude_m",
        "wind_mps": "headwind_mps",
        "thermal": "thermal",
    }
    return {key: getattr(args, opt) for opt, key in mapping.items() if getattr(args, opt) is not None}


def load_vehicles(workbook: Path | None):
    """The workbook's vehicles (name -> Vehicle); the bundled workbook when ``None``.

    The sets of the workbook's ``Thermal`` sheet take effect for these vehicles
    (:func:`fastsim_panel.thermal.use_workbook_sets`).
    """
    from fastsim_panel.thermal import use_workbook_sets
    from fastsim_panel.workbook import load_workbook

    if workbook is not None and not workbook.is_file():
        raise InputError(Problem("workbook not found", file=str(workbook)))
    wb = load_workbook(workbook) if workbook is not None else load_workbook()
    return dict(use_workbook_sets(wb).vehicles)


def bundled_workbook() -> Path:
    """Path of the bundled vehicle workbook (for messages)."""
    from fastsim_panel.workbook import bundled_workbook_path

    return bundled_workbook_path()


def select_vehicles(available: dict, spec: str, source: str) -> list:
    """Pick vehicles by a comma-separated name list (or ``all``); unknown names are errors.

    Matching is exact, then case-insensitive; an unknown name's error lists the closest
    names in the workbook.
    """
    if not available:
        raise InputError(Problem("the workbook has no vehicles", file=source))
    if spec.strip().lower() == "all":
        return list(available.values())
    from fastsim_panel.workbook.new_vehicle import find_like

    chosen, problems = [], []
    for raw in spec.split(","):
        if not raw.strip():
            continue
        try:
            chosen.append(find_like(available, raw, source, option="--vehicles"))
        except InputError as exc:
            problems.extend(exc.problems)
    if problems:
        raise InputError(problems)
    if not chosen:
        raise InputError(Problem("--vehicles names no vehicle"))
    return chosen


def close_names(query: str, names: list[str], n: int = 5, cutoff: float = 0.6) -> list[str]:
    """Names closest to ``query`` (:func:`fastsim_panel.workbook.new_vehicle.close_names`)."""
    from fastsim_panel.workbook.new_vehicle import close_names as closest

    return closest(query, names, n=n, cutoff=cutoff)


def load_cycles(spec: str) -> list:
    """Load each comma-separated bundled cycle name or CSV path; all problems at once."""
    from fastsim_panel.cycle import list_cycles, load_cycle

    items = [s.strip() for s in spec.split(",") if s.strip()]
    if not items:
        raise InputError(Problem("--cycles names no cycle"))
    cycles, problems = [], []
    bundled = list_cycles()
    for item in items:
        looks_like_file = item.lower().endswith(".csv") or os.sep in item or "/" in item
        if looks_like_file and not Path(item).is_file():
            problems.append(Problem("--cycles: cycle file not found", file=item))
            continue
        if not looks_like_file and item.lower() not in bundled:
            close = difflib.get_close_matches(item.lower(), bundled, n=3, cutoff=0.5)
            problems.append(Problem(
                f"--cycles: unknown cycle {item!r}; bundled cycles: {', '.join(bundled)}"
                + (f" (did you mean {', '.join(close)}?)" if close else ""),
            ))
            continue
        try:
            cycles.append(load_cycle(item))
        except InputError as exc:
            problems.extend(exc.problems)
    if problems:
        raise InputError(problems)
    return cycles


def check_out_path(out: Path, force: bool, inputs: list[Path]) -> None:
    """Refuse to overwrite an existing file without ``force``, and any input file ever."""
    resolved = out.resolve()
    for path in inputs:
        if path is not None and Path(path).exists() and Path(path).resolve() == resolved:
            raise InputError(Problem("--out is one of the input files; it is never overwritten", file=str(out)))
    if out.exists() and not force:
        raise InputError(Problem("output file exists; use --force to overwrite it", file=str(out)))
    if out.exists() and out.is_dir():
        raise InputError(Problem("output path is a directory", file=str(out)))
    if not out.parent.exists():
        raise InputError(Problem("output directory does not exist", file=str(out.parent)))


def write_table(frame, out: Path) -> None:
    """Write the results atomically as CSV or xlsx (:func:`fastsim_panel._io.atomic_write`)."""
    if out.suffix.lower() == ".csv":
        atomic_write(out, lambda tmp: frame.to_csv(tmp, index=False))
    else:
        atomic_write(out, lambda tmp: _write_xlsx(frame, tmp))


def _write_xlsx(frame, path: Path) -> None:
    """One sheet 'Results', header row = column names, empty cells for NaN."""
    from openpyxl import Workbook

    from fastsim_panel.workbook.xlsx import append_frame

    wb = Workbook()
    ws = wb.active
    ws.title = "Results"
    append_frame(ws, frame)
    ws.freeze_panes = "A2"
    for col, width in zip("ABC", (38, 10, 12), strict=True):
        ws.column_dimensions[col].width = width
    wb.save(path)
