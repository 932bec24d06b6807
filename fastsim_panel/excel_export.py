"""Simulation results as one Excel workbook with native charts.

:func:`write_results` writes

* ``Summary`` -- one row per vehicle x cycle run (names row, units row, a link to
  each run's trace sheet);
* ``Label`` -- EPA label / acceleration values per vehicle when given, beside the
  published values of the vehicle (``Vehicle.validation``), with a scatter chart
  model vs label and the 1:1 line;
* one trace sheet per run (per-second channels with units, a line chart of the
  speed traces and one of the power flows);
* ``Vehicles used`` -- the vehicle inputs in the vehicle-workbook format, so the
  file can be read back with :func:`fastsim_panel.workbook.load_workbook`;
* ``About`` -- tool version, date, cycles, conditions and any caller metadata.

With ``template=`` the sheets are added to a copy of the user's workbook, whose
own sheets stay as they were (values, formulas, validation, comments).  The file
is written atomically and an existing file is never replaced unless asked.
"""

from __future__ import annotations

import dataclasses
import datetime as _dt
import math
import os
import re
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

from fastsim_panel import units
from fastsim_panel.errors import InputError, Problem
from fastsim_panel.workbook.xlsx import append_literal, literal

__all__ = ["write_results", "trace_sheet_names", "charge_mode", "SUMMARY_SHEET", "LABEL_SHEET", "VEHICLE_SHEET", "ABOUT_SHEET"]

SUMMARY_SHEET = "Summary"
LABEL_SHEET = "Label"
VEHICLE_SHEET = "Vehicles used"
ABOUT_SHEET = "About"
_MAX_SHEET = 31  # Excel's limit on sheet-name length
_BAD_SHEET_CHARS = re.compile(r"[\[\]:*?/\\']")

#: Summary columns in order (others found in ``SimResult.summary`` follow) and their units.
SUMMARY_UNITS = {
    "vehicle_name": "-", "powertrain": "-", "cycle": "-", "mpgge": "mpgge", "kwh_per_mi": "kWh/mi",
    "dist_mi": "mi", "fuel_kwh": "kWh", "battery_kwh": "kWh", "soc_init": "-", "soc_final": "-",
    "trace_miss_mps": "m/s", "soc_iterations": "-", "mass_kg": "kg",
}
#: (label column, published-value field of ValidationTargets) pairs for the Label sheet
LABEL_TARGETS = (
    ("adj_udds_mpgge", "udds_mpgge"), ("adj_hwy_mpgge", "hwy_mpgge"), ("adj_comb_mpgge", "comb_mpgge"),
    ("adj_udds_kwh_per_mi", "udds_kwh_per_mi"), ("adj_hwy_kwh_per_mi", "hwy_kwh_per_mi"),
    ("adj_comb_kwh_per_mi", "comb_kwh_per_mi"), ("range_mi", "range_mi"), ("accel_0_60_s", "accel_0_60_s"),
)
SPEED_CHANNELS = ("cyc_speed_mps", "speed_mps")
#: speed channels added to each trace sheet in mph, the unit of the dashboard's speed plot and of
#: the US drive cycles' definitions; the speed chart draws them
MPH_CHANNELS = {"cyc_speed_mps": "cyc_speed_mph", "speed_mps": "speed_mph"}
#: chart colours (RGB hex): the label chart's markers and the 1:1 line
MARKER_FILL, MARKER_LINE, ONE_TO_ONE_LINE = "1F77B4", "0B3D5E", "404040"
POWER_CHANNELS = ("tractive_kw", "fuel_kw", "fc_out_kw", "mc_out_kw", "ess_kw", "brake_kw", "aux_kw")

_SUFFIX_UNITS = (
    ("_mpgge", "mpgge"), ("_kwh_per_mi", "kWh/mi"), ("_mps", "m/s"), ("_mph", "mph"), ("_kwh", "kWh"),
    ("_kw", "kW"), ("_kj", "kJ"), ("_pct", "%"),
    ("_mi", "mi"), ("_kg", "kg"), ("_m", "m"), ("_s", "s"), ("_c", "degC"), ("_usd", "USD"),
)


#: Excel number format of each unit (the precision a reader of that quantity uses)
UNIT_FORMATS = {
    "mpgge": "0.0", "kWh/mi": "0.000", "mi": "0.00", "kWh": "0.000", "kW": "0.0", "kJ": "0", "m/s": "0.00",
    "mph": "0.0", "kg": "0", "m": "0.0", "s": "0.0", "degC": "0.0", "USD": "#,##0", "-": "0.000", "%": "0.0",
}
#: columns whose format is not their unit's
COLUMN_FORMATS = {"time_s": "0", "soc_iterations": "0", "mass_kg": "0", "trace_miss_mps": "0.00"}


def number_format_of(name: str) -> str:
    """Excel number format of a result column: by column (:data:`COLUMN_FORMATS`), else by unit
    (:data:`UNIT_FORMATS`, :func:`unit_of`); ``General`` for a unit without one.

    Parameters
    ----------
    name : str
        Result column name (``mpgge``, ``speed_mps``, ...).
    """
    if name in COLUMN_FORMATS:
        return COLUMN_FORMATS[name]
    return UNIT_FORMATS.get(unit_of(name), "General")


def unit_of(name: str) -> str:
    """Unit of a result column from its name suffix (``speed_mps`` -> ``m/s``); ``-`` otherwise.

    Parameters
    ----------
    name : str
        Result column name (``speed_mps``, ``fuel_kw``, ...).
    """
    if name in SUMMARY_UNITS:
        return SUMMARY_UNITS[name]
    for suffix, unit in _SUFFIX_UNITS:
        if name.endswith(suffix):
            return unit
    return "-"


#: a plug-in's run is charge-sustaining when its battery's net discharge is at most this share
#: of its fuel energy (SAE J1711's net-energy-change criterion for a charge-sustaining test)
CS_NET_ENERGY_SHARE = 0.01


def charge_mode(result: Any) -> str:
    """``"CD"`` (charge-depleting: the battery supplies part of the energy, so the run's mpgge
    counts the fuel only) or ``"CS"`` (charge-sustaining) for a PHEV run; ``""`` for another
    powertrain.

    CS when the battery's net discharge [kWh] is at most :data:`CS_NET_ENERGY_SHARE` of the
    fuel energy [kWh].

    Parameters
    ----------
    result : SimResult
        A run (``.vehicle.powertrain``, ``.summary`` with ``fuel_kwh`` and ``battery_kwh``).
    """
    from fastsim_panel.vehicle import Powertrain

    if getattr(result.vehicle, "powertrain", None) is not Powertrain.PHEV:
        return ""

    def num(key):
        value = result.summary.get(key)
        return float(value) if isinstance(value, (int, float)) and math.isfinite(value) else math.nan

    fuel, battery = num("fuel_kwh"), num("battery_kwh")
    if not math.isfinite(battery):
        return ""
    return "CS" if battery <= CS_NET_ENERGY_SHARE * (fuel if math.isfinite(fuel) else 0.0) else "CD"


def _cell_value(value: Any) -> Any:
    """A value Excel can store: numpy scalars to Python, NaN / inf to an empty cell, enums to text."""
    if value is None:
        return None
    if hasattr(value, "item") and not isinstance(value, (str, bytes)):
        try:
            value = value.item()
        except (ValueError, TypeError):
            return str(value)
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, (bool, int, float, str, _dt.datetime, _dt.date)):
        return value
    enum_value = getattr(value, "value", None)
    if isinstance(enum_value, str):
        return enum_value
    return str(value)


def _sheet_name(text: str, taken: set[str]) -> str:
    """Excel-safe sheet name: no []:*?/\\', at most 31 characters, unique (case-insensitive)."""
    base = _BAD_SHEET_CHARS.sub("_", text).strip() or "Sheet"
    base = base[:_MAX_SHEET].rstrip()
    lower = {t.lower() for t in taken}
    name, n = base, 2
    while name.lower() in lower:
        tail = f" ({n})"
        name = base[: _MAX_SHEET - len(tail)].rstrip() + tail
        n += 1
    taken.add(name)
    return name


def trace_sheet_names(results: Sequence[Any], taken: Iterable[str] = ()) -> list[str]:
    """The trace-sheet name of each run: ``"<n> <vehicle> <cycle>"``, Excel-safe and unique.

    Parameters
    ----------
    results : sequence of SimResult
        The runs, in sheet order.
    taken : iterable of str, optional
        Sheet names already used in the workbook.
    """
    used = set(taken)
    width = len(str(len(results)))
    names = []
    for i, res in enumerate(results, start=1):
        cycle = str(getattr(res.cycle, "name", "cycle"))[:10]
        room = _MAX_SHEET - width - len(cycle) - 2
        vehicle = str(res.vehicle.name)[: max(room, 4)].rstrip()
        names.append(_sheet_name(f"{i:0{width}d} {vehicle} {cycle}", used))
    return names


def _style_header(ws, row: int, ncols: int, fill: str = "DDEBF7") -> None:
    from openpyxl.styles import Font, PatternFill

    for c in range(1, ncols + 1):
        cell = ws.cell(row, c)
        cell.font = Font(bold=True)
        cell.fill = PatternFill("solid", fgColor=fill)
        unit = ws.cell(row + 1, c)
        unit.font = Font(italic=True, color="595959")


def _write_table(ws, columns: Sequence[str], rows: Iterable[Sequence[Any]], units_row: Sequence[str],
                 formats: Sequence[str] | None = None) -> int:
    """Names row 1, units row 2, data from row 3; returns the last data row.

    Numbers get the number format of their column (``formats``, default
    :func:`number_format_of` of each column name).
    """
    append_literal(ws, list(columns))
    append_literal(ws, list(units_row))
    formats = list(formats) if formats is not None else [number_format_of(str(c)) for c in columns]
    last = 2
    for row in rows:
        append_literal(ws, [_cell_value(v) for v in row])
        last += 1
        for cell, fmt in zip(ws[last], formats, strict=False):
            if fmt != "General" and isinstance(cell.value, (int, float)) and not isinstance(cell.value, bool):
                cell.number_format = fmt
    _style_header(ws, 1, len(columns))
    ws.freeze_panes = "A3"
    for i, name in enumerate(columns, start=1):
        ws.column_dimensions[_letter(i)].width = max(10, min(34, len(str(name)) + 2))
    return last


def _letter(i: int) -> str:
    from openpyxl.utils import get_column_letter

    return get_column_letter(i)


def _run_conditions(res: Any) -> str:
    """Non-default run conditions of a result as text (``ambient_temp_c=-7, thermal=True``)."""
    cond = getattr(res, "conditions", None)
    if cond is None or not dataclasses.is_dataclass(cond):
        return "" if cond is None else str(cond)
    parts = []
    for f in dataclasses.fields(cond):
        value = getattr(cond, f.name)
        default = f.default if f.default is not dataclasses.MISSING else None
        if hasattr(value, "shape") and getattr(value, "shape", ()) != ():
            parts.append(f"{f.name}=per-step array")
        elif value != default:
            parts.append(f"{f.name}={value}")
    return ", ".join(parts)


# ---------------------------------------------------------------------------------------------
# Sheets
# ---------------------------------------------------------------------------------------------


def _summary_sheet(ws, results: Sequence[Any], trace_names: Sequence[str | None]) -> None:
    from openpyxl.styles import Font
    from openpyxl.worksheet.hyperlink import Hyperlink

    extra = []
    for res in results:
        for key in res.summary:
            if key not in SUMMARY_UNITS and key not in extra:
                extra.append(key)
    keys = [k for k in SUMMARY_UNITS if k not in ("vehicle_name", "powertrain", "cycle")] + extra
    columns = ["vehicle_name", "powertrain", "cycle", *keys, "charge_mode", "conditions", "trace_sheet"]
    rows = []
    for res in results:
        powertrain = getattr(res.vehicle, "powertrain", None)
        rows.append([res.vehicle.name, powertrain, getattr(res.cycle, "name", None),
                     *(res.summary.get(k) for k in keys), charge_mode(res) or None, _run_conditions(res), None])
    _write_table(ws, columns, rows, [unit_of(c) if c not in ("charge_mode", "conditions", "trace_sheet")
                                     else "CD/CS" if c == "charge_mode" else "-" for c in columns])
    link_col = len(columns)
    for r, name in enumerate(trace_names, start=3):
        if name:
            cell = literal(ws.cell(r, link_col, name))
            cell.hyperlink = Hyperlink(ref=cell.coordinate, location=f"'{name}'!A1", display=name)  # in-book link
            cell.font = Font(color="0563C1", underline="single")
    ws.column_dimensions["A"].width = 38


#: Label-sheet column of the model value compared with the published combined mpgge: a PHEV's
#: adjusted charge-sustaining value (its label's gasoline-only figure, as ``fastsim-panel
#: validate`` compares it), another vehicle's adjusted combined value
VALIDATION_COMB = "validation_comb_mpgge"


def _with_validation_value(row: Mapping[str, Any]) -> dict:
    """A label row with :data:`VALIDATION_COMB` added when it has a charge-sustaining value."""
    out = dict(row)
    cs = out.get("adj_cs_comb_mpgge")
    if isinstance(cs, (int, float)) and math.isfinite(cs):
        out[VALIDATION_COMB] = cs
    elif isinstance(out.get("adj_comb_mpgge"), (int, float)):
        out[VALIDATION_COMB] = out["adj_comb_mpgge"]
    return out


def _label_sheet(ws, label_rows: Sequence[Mapping[str, Any]], vehicles: Mapping[str, Any]) -> None:
    """Label values as given, then the published values (``val_*``) and a model-vs-label chart."""
    from openpyxl.chart import Reference, ScatterChart, Series
    from openpyxl.chart.shapes import GraphicalProperties

    label_rows = [_with_validation_value(row) for row in label_rows]
    columns: list[str] = []
    for row in label_rows:
        for key in row:
            if key not in columns:
                columns.append(key)
    name_key = next((k for k in ("vehicle_name", "vehicle", "name") if k in columns), None)
    targets = [(model, field) for model, field in LABEL_TARGETS if model in columns]
    val_columns = [f"val_{field}" for _, field in targets]
    data = []
    for row in label_rows:
        vehicle = vehicles.get(row.get(name_key)) if name_key else None
        published = [getattr(getattr(vehicle, "validation", None), field, None) for _, field in targets]
        data.append([row.get(c) for c in columns] + published)
    all_columns = columns + val_columns
    last = _write_table(ws, all_columns, data, [unit_of(c.removeprefix("val_")) for c in all_columns],
                        [number_format_of(c.removeprefix("val_")) for c in all_columns])
    ws.column_dimensions["A"].width = 38
    if last < 3:
        return
    anchor_col = _letter(len(all_columns) + 2)
    chart_row, n_charts = 1, 0
    for model, field in targets:
        if field not in ("comb_mpgge", "comb_kwh_per_mi", "accel_0_60_s"):
            continue
        if field == "comb_mpgge" and VALIDATION_COMB in all_columns:
            model = VALIDATION_COMB  # a PHEV's published value is its charge-sustaining one
        mcol = all_columns.index(model) + 1
        vcol = all_columns.index(f"val_{field}") + 1
        pairs = [(ws.cell(r, vcol).value, ws.cell(r, mcol).value) for r in range(3, last + 1)]
        pairs = [(x, y) for x, y in pairs if isinstance(x, (int, float)) and isinstance(y, (int, float))]
        if not pairs:
            continue
        chart = ScatterChart()
        chart.title = f"Model vs label: {field}"
        chart.style = 13
        chart.x_axis.title = f"published (EPA label) [{unit_of(field)}]"
        chart.y_axis.title = (f"model (PHEV: charge-sustaining) [{unit_of(field)}]" if model == VALIDATION_COMB
                              else f"model [{unit_of(field)}]")
        _axes_low(chart)
        xs = Reference(ws, min_col=vcol, min_row=3, max_row=last)
        ys = Reference(ws, min_col=mcol, min_row=3, max_row=last)
        points = Series(ys, xs, title="vehicles")
        points.marker.symbol = "circle"
        points.marker.size = 7
        # explicit colours: without them LibreOffice draws the markers white (invisible)
        points.marker.graphicalProperties = GraphicalProperties(solidFill=MARKER_FILL)
        points.marker.graphicalProperties.line.solidFill = MARKER_LINE
        points.graphicalProperties.line.noFill = True
        chart.series.append(points)
        # 1:1 line from two helper cells below the table
        lo = min(min(p) for p in pairs)
        hi = max(max(p) for p in pairs)
        helper_row = last + 3 + 3 * n_charts
        ws.cell(helper_row, vcol, lo)
        ws.cell(helper_row + 1, vcol, hi)
        ws.cell(helper_row, mcol, lo)
        ws.cell(helper_row + 1, mcol, hi)
        ws.cell(helper_row, 1, f"1:1 line ({field})")
        one = Series(Reference(ws, min_col=mcol, min_row=helper_row, max_row=helper_row + 1),
                     Reference(ws, min_col=vcol, min_row=helper_row, max_row=helper_row + 1), title="1:1")
        one.marker.symbol = "none"
        one.graphicalProperties.line.solidFill = ONE_TO_ONE_LINE
        one.graphicalProperties.line.prstDash = "dash"
        chart.series.append(one)
        chart.height, chart.width = 9, 14
        ws.add_chart(chart, f"{anchor_col}{chart_row}")
        chart_row += 19
        n_charts += 1


def _axes_low(chart) -> None:
    """Show both axes with their tick labels at the low end of the other axis (below the plot),
    not where it crosses zero: a power-flow chart has negative values and its time labels would
    sit over the data."""
    for axis in (chart.x_axis, chart.y_axis):
        axis.delete = False
        axis.tickLblPos = "low"


def _trace_sheet(ws, res: Any) -> None:
    """Per-second channels (names, units, data), the speeds again in mph, and two line charts."""
    from openpyxl.chart import LineChart, Reference, Series

    frame = res.to_dataframe()
    columns = [str(c) for c in frame.columns]
    # column-wise conversion to Python values once (much faster than per cell through pandas)
    arrays = [frame[c].to_numpy().tolist() for c in frame.columns]
    for mps, mph in MPH_CHANNELS.items():
        if mps in columns and mph not in columns:
            columns.append(mph)
            arrays.append([None if v is None else v / units.MPS_PER_MPH for v in arrays[columns.index(mps)]])
    first_data = 3  # row 1 names, row 2 units
    n = len(frame)
    rows = ([a[i] for a in arrays] for i in range(n))
    last = _write_table(ws, columns, rows, [unit_of(c) for c in columns])
    if n == 0:
        return
    anchor = _letter(len(columns) + 2)
    x_col = columns.index("time_s") + 1 if "time_s" in columns else None
    speeds = tuple(MPH_CHANNELS.values()) if any(c in columns for c in MPH_CHANNELS.values()) else SPEED_CHANNELS
    speed_unit = unit_of(speeds[0])
    for title, channels, y_title, row in (
        (f"Speed: {res.vehicle.name} on {getattr(res.cycle, 'name', '')}", speeds, f"speed [{speed_unit}]", 1),
        ("Power flows", POWER_CHANNELS, "power [kW]", 20),
    ):
        present = [c for c in channels if c in columns]
        if not present:
            continue
        chart = LineChart()
        chart.title = title
        chart.y_axis.title = y_title
        chart.x_axis.title = "time [s]"
        _axes_low(chart)
        chart.height, chart.width = 9, 22
        for name in present:
            c = columns.index(name) + 1
            series = Series(Reference(ws, min_col=c, min_row=first_data, max_row=last),
                            title=f"{name} [{unit_of(name)}]")
            series.graphicalProperties.line.width = 12700  # 1 pt in EMU
            series.smooth = False
            chart.series.append(series)
        if x_col is not None:
            chart.set_categories(Reference(ws, min_col=x_col, min_row=first_data, max_row=last))
            chart.x_axis.tickLblSkip = max(1, n // 10)
            chart.x_axis.tickMarkSkip = max(1, n // 10)
        ws.add_chart(chart, f"{anchor}{row}")


#: columns a chart anchored right of a table spans (22 cm at the default ~1.7 cm column width)
_CHART_COLUMNS = 14
#: most columns printed side by side on one landscape page (wider sheets print on more pages
#: across rather than too small to read)
_COLUMNS_PER_PAGE = 45


def _page_setup(ws, *, title_rows: str | None = "1:2") -> None:
    """Print layout of a result sheet: landscape, fit to the page width (one page, or one per
    :data:`_COLUMNS_PER_PAGE` columns of a wide sheet), the used range (and any chart beside it)
    as print area, names and units rows repeated on each page."""
    from openpyxl.worksheet.properties import PageSetupProperties

    max_col = ws.max_column + (_CHART_COLUMNS + 1 if ws._charts else 0)
    ws.print_area = f"A1:{_letter(max(max_col, 1))}{max(ws.max_row, 1)}"
    ws.page_setup.orientation = "landscape"
    ws.page_setup.paperSize = ws.PAPERSIZE_A4
    ws.page_setup.fitToWidth = -(-max_col // _COLUMNS_PER_PAGE)
    ws.page_setup.fitToHeight = 0  # as many pages down as needed
    ws.sheet_properties.pageSetUpPr = PageSetupProperties(fitToPage=True)
    if title_rows and ws.max_row > 2:
        ws.print_title_rows = title_rows
    ws.print_options.gridLines = False
    ws.oddFooter.center.text = "&A, page &P of &N"


def _about_sheet(ws, results: Sequence[Any], metadata: Mapping[str, Any] | None, n_traces: int) -> None:
    from openpyxl.styles import Font

    from fastsim_panel import __version__

    cycles = list(dict.fromkeys(str(getattr(r.cycle, "name", "")) for r in results))
    conditions = list(dict.fromkeys(_run_conditions(r) or "base FASTSim (defaults)" for r in results))
    info: list[tuple[str, Any]] = [
        ("tool", f"fastsim_panel {__version__}"),
        ("written (UTC)", _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d %H:%M:%S")),
        ("runs", len(results)),
        ("vehicles", len({r.vehicle.name for r in results})),
        ("cycles", ", ".join(cycles)),
        ("conditions", "; ".join(conditions)),
        ("trace sheets", n_traces),
        ("units", f"SI inside; fuel economy in mpgge ({units.KWH_PER_GGE} kWh per gallon gasoline equivalent)"),
        ("model", "FASTSim 2.1.5-compatible backward/forward 1 s simulation (NREL FASTSim, Apache-2.0)"),
    ]
    for key, value in (metadata or {}).items():
        info.append((str(key), value))
    append_literal(ws, ["item", "value"])
    for key, value in info:
        append_literal(ws, [key, _cell_value(value)])
    ws["A1"].font = ws["B1"].font = Font(bold=True)
    ws.column_dimensions["A"].width = 18
    ws.column_dimensions["B"].width = 90


# ---------------------------------------------------------------------------------------------
# Public entry
# ---------------------------------------------------------------------------------------------


def write_results(
    path: str | os.PathLike,
    results: Sequence[Any],
    label_rows: Sequence[Mapping[str, Any]] | None = None,
    vehicles: Iterable[Any] | Mapping[str, Any] | None = None,
    metadata: Mapping[str, Any] | None = None,
    template: str | os.PathLike | None = None,
    *,
    traces: bool = True,
    overwrite: bool = False,
) -> Path:
    """Write simulation results to a new Excel workbook.

    Parameters
    ----------
    path : str or path-like
        New .xlsx file; an existing file is refused unless ``overwrite`` is true.
    results : sequence of SimResult
        Runs (``.vehicle``, ``.cycle``, ``.conditions``, ``.summary``, ``.to_dataframe()``).
    label_rows : sequence of dict or LabelResult, optional
        One per vehicle (``LabelResult`` or its ``as_dict()``) with a ``vehicle_name``
        (or ``vehicle``) key; written to the ``Label`` sheet with the published values.
    vehicles : iterable of Vehicle, optional
        The vehicle inputs to record; default: the distinct vehicles of ``results``.
    metadata : dict, optional
        Extra lines for the ``About`` sheet (source workbook, user, notes).
    template : str or path-like, optional
        A user's workbook to copy; its sheets are kept unchanged and the result
        sheets are added (renamed ``... (2)`` if a name is taken).
    traces : bool
        Write one trace sheet per run (needs per-step traces in the results).
    overwrite : bool
        Allow replacing ``path``.

    Returns
    -------
    Path
        The written file.

    Raises
    ------
    InputError
        Output exists / bad template / nothing to write.
    """
    import openpyxl

    from fastsim_panel.workbook import open_xlsx as _open_xlsx
    from fastsim_panel.workbook import save_atomic, write_vehicle_sheet

    results = list(results)
    path = Path(path)
    if label_rows is not None:  # LabelResult objects or dicts
        label_rows = [r.as_dict() if hasattr(r, "as_dict") else dict(r) for r in label_rows]
    if not results and not label_rows:
        raise InputError(Problem("nothing to export: no results and no label rows", file=str(path)))
    if path.exists() and not overwrite:
        raise InputError(Problem("output file already exists; choose a new name (or pass overwrite=True)",
                                 file=str(path)))
    if template is not None and Path(template).resolve() == path.resolve():
        raise InputError(Problem("the output must be a new file, not the template", file=str(path)))
    if vehicles is None:
        vehicle_list = list({id(r.vehicle): r.vehicle for r in results}.values())
    elif isinstance(vehicles, Mapping):
        vehicle_list = list(vehicles.values())
    else:
        vehicle_list = list(vehicles)
    unique: dict[str, Any] = {}
    for v in vehicle_list:
        unique.setdefault(v.name, v)
    vehicle_list = list(unique.values())
    by_name = dict(unique)
    for r in results:
        by_name.setdefault(r.vehicle.name, r.vehicle)

    if template is not None:
        wb = _open_xlsx(Path(template))
        first_new = len(wb.sheetnames)
    else:
        wb = openpyxl.Workbook()
        wb.remove(wb.active)
        first_new = 0
    taken = set(wb.sheetnames)
    summary_name = _sheet_name(SUMMARY_SHEET, taken)
    label_name = _sheet_name(LABEL_SHEET, taken) if label_rows else None
    names = trace_sheet_names(results, taken) if traces else []
    taken.update(names)
    vehicles_name = _sheet_name(VEHICLE_SHEET, taken) if vehicle_list else None
    about_name = _sheet_name(ABOUT_SHEET, taken)

    if results:
        _summary_sheet(wb.create_sheet(summary_name), results, names or [None] * len(results))
    if label_rows:
        _label_sheet(wb.create_sheet(label_name), list(label_rows), by_name)
    for name, res in zip(names, results, strict=False):
        try:
            _trace_sheet(wb.create_sheet(name), res)
        except ValueError as exc:  # results computed without traces
            raise InputError(Problem(f"run '{res.vehicle.name}' on '{getattr(res.cycle, 'name', '')}' has no "
                                     f"per-step traces ({exc}); export with traces=False", file=str(path))) from None
    if vehicles_name:
        write_vehicle_sheet(wb.create_sheet(vehicles_name), vehicle_list)
    _about_sheet(wb.create_sheet(about_name), results, metadata, len(names))
    for ws in wb.worksheets[first_new:]:  # the new sheets only: a template's sheets stay as they were
        _page_setup(ws, title_rows={about_name: None, vehicles_name: "1:3"}.get(ws.title, "1:2"))
    wb.active = first_new
    return save_atomic(wb, path, overwrite=overwrite)
