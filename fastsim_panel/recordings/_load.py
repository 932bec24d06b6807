"""Reading any supported recording file: format detection and the readers put together."""

from __future__ import annotations

from pathlib import Path

from fastsim_panel.errors import InputError, Problem
from fastsim_panel.recordings import carscanner, drives, leafspy, loggers, obd, tables, torque
from fastsim_panel.recordings._model import Recording
from fastsim_panel.recordings._pipeline import Parsed, ReadOptions, finish
from fastsim_panel.recordings._table import (
    Table,
    decode,
    first_line,
    merge_units_row,
    read_numeric_text,
    read_text,
    read_xlsx,
    sniff_separator,
    split_line,
)
from fastsim_panel.recordings.channels import formats

#: logger format -> reader (``parse(table, spec, notes) -> Parsed``)
LOGGER_READERS = {"carscanner": carscanner.parse, "leafspy": leafspy.parse, "torque": torque.parse,
                  "obd": obd.parse}
#: every format, detected in this order (``generic`` when no other matches)
FORMATS = ("tum_bmw_i3", "anl_d3", *LOGGER_READERS, "generic")


def detect_format(header: list[str]) -> str:
    """The recording format of a header: one of :data:`FORMATS` (``"generic"`` when no other fits).

    Parameters
    ----------
    header : list of str
        Column headers of the recording file.
    """
    fmt = tables.detect_table_format(header)
    if fmt != "generic":
        return fmt
    return loggers.detect(header) or "generic"


def _read_table(path: Path, sheet: str | None, source_format: str | None = None) -> Table:
    if not path.exists():
        raise InputError(Problem("file not found", file=str(path)))
    if path.is_dir():
        raise InputError(Problem("is a folder, expected a recording file", file=str(path)))
    if path.suffix.lower() in (".xlsx", ".xlsm"):
        return read_xlsx(path, sheet)
    text = decode(path.read_bytes())
    first = first_line(text)
    header = leafspy.headerless_header(first, sniff_separator(first)) if first.strip() else None
    if header is None and first.strip():
        fmt = source_format or detect_format(split_line(first, sniff_separator(first)))
        if fmt in tables.VARIABLE_MAPS:  # the readers of tables.py take float columns as they are
            numbers = read_numeric_text(path, text)
            if numbers is not None:
                return numbers
    return read_text(path, text, header=header)


def unknown_layout(table: Table, problems: list[Problem]) -> InputError:
    """One error naming the columns found and, per format, the names that would have been taken."""
    takes = ["generic: time_s (or timestamp), speed_mps / speed_mph / speed_kmh, and fuel_power_kw / "
             "fuel_rate_g_per_s / fuel_flow_cc_per_s / battery_power_kw / battery_voltage_v + battery_current_a"]
    for spec in formats().values():
        speed = " / ".join(f"'{n}'" for n in spec.display_names(("speed",)))
        time_names = " / ".join(f"'{n}'" for n in spec.time)
        takes.append(f"{spec.name} ({spec.title}): time {time_names}, speed {speed}, energy "
                     f"{loggers.energy_names(spec)}")
    what = "; ".join(p.message for p in problems)
    where = next((p for p in problems if p.column), None)
    return InputError(Problem(
        f"{what}. Columns found: {', '.join(h for h in table.header if h.strip())}. Names each format takes "
        f"(units in the name: km/h, mph, °C, °F, kW, W, V, A, %): {' | '.join(takes)}",
        file=table.path, column=where.column if where else None, row=where.row if where else None))


def parse_file(path: str | Path, *, source_format: str | None = None, sheet: str | None = None) -> Parsed:
    """The rows of a recording file in channel units (before the time axis and resampling)."""
    path = Path(path)
    table = _read_table(path, sheet, source_format)
    notes_pre: list[str] = []
    if table.note:
        notes_pre.append(table.note)
    merge_units_row(table, notes_pre)
    fmt = source_format or detect_format(table.header)
    if fmt not in FORMATS:
        raise InputError(Problem(f"unknown recording format {fmt!r}; one of {', '.join(FORMATS)}", file=str(path)))
    notes = [f"format: {fmt}", *notes_pre]
    if fmt in LOGGER_READERS:
        return LOGGER_READERS[fmt](table, formats()[fmt], notes)
    chosen, extras, problems = tables.pick_columns(table, fmt, notes)
    if problems:
        raise unknown_layout(table, problems) if source_format is None and fmt == "generic" else InputError(problems)
    if table.n_rows < 2:
        raise InputError(Problem("fewer than 2 data rows", file=str(path)))
    return tables.parse_table(table, fmt, chosen, extras, notes)


def _splits(fmt: str) -> bool:
    return fmt in formats() and formats()[fmt].split_drives


def load_recording(
    path: str | Path,
    *,
    name: str | None = None,
    source_format: str | None = None,
    sheet: str | None = None,
    dt_s: float = 1.0,
    drive: int | None = None,
    **options,
) -> Recording:
    """Read a recording in any supported format (see :mod:`fastsim_panel.recordings`).

    Parameters
    ----------
    path : str or Path
        CSV / text file or ``.xlsx`` workbook.
    name : str, optional
        Default: the file stem (with ``#N`` for drive N of a file holding several).
    source_format : str, optional
        One of :data:`FORMATS`, to force a format instead of detecting it from the header.
    sheet : str, optional
        Worksheet of an ``.xlsx`` file (default: the first).
    dt_s : float, default 1.0
        Output step [s].
    drive : int, optional
        Which drive (1, 2, ...) of a logger file holding several, split at key-off
        (:func:`list_drives`); None takes the only one and refuses a file with several.
    **options
        ``fuel_density_kg_per_l`` (default 0.743 kg/L, gasoline: NREL's value for D3),
        ``fuel_lhv_kj_per_kg`` (default 42,668 kJ/kg = 18,344 BTU/lbm), ``air_fuel_ratio``
        (default 14.7, petrol; 14.5 diesel) and ``cutoff_min_rpm`` (default 1200) for fuel from mass
        air flow (:mod:`fastsim_panel.recordings.maf`), ``keyoff_gap_s`` (default 60 s).

    Returns
    -------
    Recording

    Raises
    ------
    InputError
        Unreadable file, an unknown layout (one message listing the columns found and the names
        each format takes), no time / speed / energy channel, ``soc`` outside 0-1, text in a
        numeric channel, time going backwards, several drives and none chosen -- naming file,
        column, row.
    """
    opt = _options(name, dt_s, drive, options)
    p = parse_file(path, source_format=source_format, sheet=sheet)
    if _splits(p.fmt):
        p = drives.select(p, drive, opt.keyoff_gap_s)
    elif drive not in (None, 1):
        raise InputError(Problem(f"no drive {drive}: a {p.fmt} file holds one recording", file=str(path)))
    stem = Path(path).stem + (f"#{p.drive}" if p.drive else "")
    return finish(p, opt, stem)


def _options(name: str | None, dt_s: float, drive: int | None, options: dict) -> ReadOptions:
    known = {f for f in ReadOptions.__dataclass_fields__} - {"name", "dt_s", "drive"}
    unknown = sorted(set(options) - known)
    if unknown:
        raise TypeError(f"load_recording() got unexpected keyword argument(s) {', '.join(unknown)}; "
                        f"known: {', '.join(sorted(known))}")
    return ReadOptions(name=name, dt_s=dt_s, drive=drive, **options)


def list_drives(path: str | Path, *, source_format: str | None = None, sheet: str | None = None,
                keyoff_gap_s: float = 60.0) -> list[drives.DriveInfo]:
    """The drives of a file (split at key-off, :mod:`fastsim_panel.recordings.drives`).

    A file of a format that is not split (generic, D3, TUM) is one drive.

    Parameters
    ----------
    path : str or Path
        The file.
    source_format, sheet : str, optional
        As for :func:`load_recording`.
    keyoff_gap_s : float, default 60
        Time without readings that counts as a key-off [s].
    """
    p = parse_file(path, source_format=source_format, sheet=sheet)
    if not _splits(p.fmt):
        return [drives.whole(p)]
    return [d for d, _ in drives.drives(p, keyoff_gap_s)]


def load_drives(path: str | Path, **kwargs) -> list[Recording]:
    """Every drive of a file as its own :class:`Recording`.

    Parameters
    ----------
    path : str or Path
        The recording file.
    **kwargs
        Keywords as for :func:`load_recording` (except ``drive``).

    Returns
    -------
    list of Recording
        One per drive, in the file's order (split at key-off).
    """
    gap = kwargs.get("keyoff_gap_s", 60.0)
    found = list_drives(path, source_format=kwargs.get("source_format"), sheet=kwargs.get("sheet"),
                        keyoff_gap_s=gap)
    return [load_recording(path, drive=d.number, **kwargs) for d in found]
