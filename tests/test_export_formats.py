"""The results workbook reads well on screen and on paper: number formats with units, charts
whose axis labels sit below the data and whose markers have a colour, a print layout per sheet.

Read back with openpyxl and, for the chart details openpyxl does not load back, from the chart
XML inside the .xlsx (Office Open XML, ECMA-376 part 1, DrawingML charts: ``c:tickLblPos``,
``c:marker/c:spPr/a:solidFill``).
"""

from __future__ import annotations

import re
import zipfile
from dataclasses import dataclass
from types import SimpleNamespace
from xml.etree import ElementTree as ET

import numpy as np
import openpyxl
import pandas as pd

from fastsim_panel.excel_export import write_results
from fastsim_panel.vehicle import Powertrain, ValidationTargets, Vehicle


@dataclass
class _Result:
    vehicle: Vehicle
    cycle: SimpleNamespace
    summary: dict
    conditions: object = None

    def to_dataframe(self):
        t = np.arange(20, dtype=float)
        return pd.DataFrame({"time_s": t, "cyc_speed_mps": 0.5 * t, "speed_mps": 0.5 * t - 0.01,
                             "tractive_kw": 3.0 * t - 20.0, "fuel_kw": 10.0 + t / 3.0})


def _results():
    v = Vehicle(name="Car A", powertrain=Powertrain.CONV,
                validation=ValidationTargets(comb_mpgge=31.0, accel_0_60_s=8.1))
    summary = {"mpgge": 30.123456789, "kwh_per_mi": None, "dist_mi": 7.4512345678, "fuel_kwh": 8.412345678,
               "trace_miss_mps": 0.123456789}
    label = {"vehicle_name": "Car A", "adj_comb_mpgge": 29.87654321, "accel_0_60_s": 8.3456789}
    return [_Result(v, SimpleNamespace(name="udds"), summary)], [label], v


def _xml(path, pattern: str) -> dict[str, str]:
    with zipfile.ZipFile(path) as z:
        return {n: z.read(n).decode() for n in z.namelist() if re.fullmatch(pattern, n)}


def test_numbers_have_formats_of_their_units(tmp_path):
    results, labels, _ = _results()
    out = write_results(tmp_path / "r.xlsx", results, label_rows=labels)
    wb = openpyxl.load_workbook(out)
    ws = wb["Summary"]
    head = [c.value for c in ws[1]]
    fmt = {h: ws.cell(3, i + 1).number_format for i, h in enumerate(head)}
    # a reader's precision per unit: mpgge to 0.1, energy to the Wh, distance to 0.01 mi
    assert fmt["mpgge"] == "0.0" and fmt["fuel_kwh"] == "0.000" and fmt["dist_mi"] == "0.00"
    assert fmt["trace_miss_mps"] == "0.00"
    assert ws.cell(3, head.index("mpgge") + 1).value == 30.123456789  # the value itself is kept
    trace = wb[next(n for n in wb.sheetnames if n.startswith("1 "))]
    th = [c.value for c in trace[1]]
    assert trace.cell(3, th.index("time_s") + 1).number_format == "0"
    assert trace.cell(3, th.index("speed_mph") + 1).number_format == "0.0"
    assert trace.cell(3, th.index("tractive_kw") + 1).number_format == "0.0"
    lab = wb["Label"]
    lh = [c.value for c in lab[1]]
    assert lab.cell(3, lh.index("adj_comb_mpgge") + 1).number_format == "0.0"
    assert lab.cell(3, lh.index("val_comb_mpgge") + 1).number_format == "0.0"


def test_every_new_sheet_prints_landscape_fit_to_width(tmp_path):
    results, labels, _ = _results()
    out = write_results(tmp_path / "r.xlsx", results, label_rows=labels)
    wb = openpyxl.load_workbook(out)
    for ws in wb.worksheets:
        assert ws.page_setup.orientation == "landscape", ws.title
        # one page wide, or one per 45 columns of a wide sheet (the 83 vehicle-input columns: 2)
        assert ws.sheet_properties.pageSetUpPr.fitToPage, ws.title
        assert ws.page_setup.fitToWidth == (2 if ws.title == "Vehicles used" else 1), ws.title
        assert ws.page_setup.fitToHeight == 0, ws.title  # as many pages down as the rows need
        assert ws.print_area, ws.title
    trace = wb[next(n for n in wb.sheetnames if n.startswith("1 "))]
    # the print area reaches past the table to the charts beside it
    last_col = re.search(r":\$?([A-Z]+)\$?\d+$", trace.print_area).group(1)
    assert openpyxl.utils.column_index_from_string(last_col) > trace.max_column
    assert wb["Summary"].print_title_rows == "$1:$2"  # names and units on every page


C = "{http://schemas.openxmlformats.org/drawingml/2006/chart}"
A = "{http://schemas.openxmlformats.org/drawingml/2006/main}"


def test_chart_axes_labels_low_and_markers_coloured(tmp_path):
    results, labels, _ = _results()
    out = write_results(tmp_path / "r.xlsx", results, label_rows=labels)
    charts = {name: ET.fromstring(xml) for name, xml in _xml(out, r"xl/charts/chart\d+\.xml").items()}
    assert len(charts) >= 3  # speed and power of the trace sheet, model vs label
    for name, root in charts.items():
        axes = [ax for tag in ("catAx", "valAx") for ax in root.iter(C + tag)]
        positions = [ax.find(C + "tickLblPos").get("val") for ax in axes]
        assert len(axes) == 2 and positions == ["low", "low"], name  # labels at the low end, not over the data
    scatter = [r for r in charts.values() if r.find(f".//{C}scatterChart") is not None]
    assert len(scatter) == 2  # combined fuel economy and 0-60 mph, the two published values given
    for root in scatter:
        marker = root.find(f".//{C}ser/{C}marker")
        fill = marker.find(f"{C}spPr/{A}solidFill/{A}srgbClr").get("val")
        line = marker.find(f"{C}spPr/{A}ln/{A}solidFill/{A}srgbClr").get("val")
        assert fill == "1F77B4" and line == "0B3D5E"  # explicit colours: not LibreOffice's default white
    titles = ["".join(t.text or "" for t in r.iter(A + "t")) for r in charts.values()
              if r.find(f".//{C}lineChart") is not None]
    assert any("speed [mph]" in t for t in titles)  # the dashboard's unit


def test_a_plugins_label_point_is_its_charge_sustaining_value(tmp_path):
    """A PHEV's published combined mpgge is its gasoline-only, charge-sustaining figure
    (fueleconomy.gov; the FASTSim database's ``val_comb_mpgge`` of the Volt is 42), so the
    chart compares it with the model's charge-sustaining value, not the utility-weighted one."""
    v = Vehicle(name="Plug", powertrain=Powertrain.PHEV, validation=ValidationTargets(comb_mpgge=42.0))
    res = _Result(v, SimpleNamespace(name="udds"), {"mpgge": 300.0, "dist_mi": 7.45, "fuel_kwh": 0.8,
                                                    "battery_kwh": 1.9})
    label = {"vehicle_name": "Plug", "adj_comb_mpgge": 153.6, "adj_cs_comb_mpgge": 45.1, "adj_cd_comb_mpgge": 2293.0}
    out = write_results(tmp_path / "r.xlsx", [res], label_rows=[label])
    ws = openpyxl.load_workbook(out)["Label"]
    head = [c.value for c in ws[1]]
    assert ws.cell(3, head.index("validation_comb_mpgge") + 1).value == 45.1
    charts = [ET.fromstring(x) for x in _xml(out, r"xl/charts/chart\d+\.xml").values()]
    refs = [f.text for r in charts for f in r.iter(C + "f")]
    col = openpyxl.utils.get_column_letter(head.index("validation_comb_mpgge") + 1)
    assert any(f"${col}$3" in ref for ref in refs)  # the points' model values
    # and its Summary row says the run was charge-depleting (the 300 mpgge counts the fuel only)
    summary = openpyxl.load_workbook(out)["Summary"]
    sh = [c.value for c in summary[1]]
    assert summary.cell(2, sh.index("charge_mode") + 1).value == "CD/CS"
    assert summary.cell(3, sh.index("charge_mode") + 1).value == "CD"
