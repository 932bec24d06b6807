"""Excel results export: sheets, units rows, native charts, template copies kept cell by cell."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from types import SimpleNamespace

import numpy as np
import openpyxl
import pandas as pd
import pytest
from openpyxl.chart import LineChart, ScatterChart
from openpyxl.comments import Comment
from openpyxl.worksheet.datavalidation import DataValidation

from fastsim_panel.cli import main
from fastsim_panel.errors import InputError
from fastsim_panel.excel_export import trace_sheet_names, write_results
from fastsim_panel.vehicle import Powertrain, ValidationTargets, Vehicle
from fastsim_panel.workbook import load_workbook

UDDS_MI = 7.45  # published UDDS length (EPA: 7.45 mi / 11.99 km)


@dataclass
class FakeResult:
    """Minimal SimResult stand-in (architecture.md contract: vehicle, cycle, summary, to_dataframe)."""

    vehicle: Vehicle
    cycle: SimpleNamespace
    summary: dict
    n: int = 5
    conditions: object = None
    extra: dict = field(default_factory=dict)

    def to_dataframe(self):
        t = np.arange(self.n, dtype=float)
        return pd.DataFrame({"time_s": t, "cyc_speed_mps": t * 2, "speed_mps": t * 2 - 0.1,
                             "tractive_kw": t * 3, "fuel_kw": np.where(t > 2, np.nan, t),
                             "fc_on": t > 1, **self.extra})


def fake(name="Car A", cycle="udds", mpgge=30.0, n=5, **vkw):
    v = Vehicle(name=name, powertrain=Powertrain.CONV, **vkw)
    return FakeResult(v, SimpleNamespace(name=cycle), {"mpgge": mpgge, "kwh_per_mi": None, "dist_mi": 7.45,
                                                       "fuel_kwh": 8.4, "extra_metric": 1.5}, n=n)


def test_sheets_units_values_and_charts(tmp_path):
    results = [fake(cycle="udds"), fake(cycle="hwfet", mpgge=40.0, n=7)]
    out = write_results(tmp_path / "r.xlsx", results, metadata={"analyst": "Ana"})
    wb = openpyxl.load_workbook(out)
    names = trace_sheet_names(results)
    assert wb.sheetnames == ["Summary", *names, "Vehicles used", "About"]
    ws = wb["Summary"]
    header = [c.value for c in ws[1]]
    units = dict(zip(header, (c.value for c in ws[2]), strict=True))
    assert header[:4] == ["vehicle_name", "powertrain", "cycle", "mpgge"] and "extra_metric" in header
    assert units["mpgge"] == "mpgge" and units["fuel_kwh"] == "kWh" and units["dist_mi"] == "mi"
    rows = [dict(zip(header, (c.value for c in r), strict=True)) for r in ws.iter_rows(min_row=3)]
    assert [(r["cycle"], r["mpgge"], r["powertrain"]) for r in rows] == [("udds", 30.0, "Conv"), ("hwfet", 40.0, "Conv")]
    assert rows[0]["kwh_per_mi"] is None  # not applicable -> empty cell
    assert ws.cell(3, header.index("trace_sheet") + 1).hyperlink.location == f"'{names[0]}'!A1"

    tr = wb[names[1]]
    assert [c.value for c in tr[1]][:3] == ["time_s", "cyc_speed_mps", "speed_mps"]
    assert [c.value for c in tr[2]][:3] == ["s", "m/s", "m/s"]
    assert tr.max_row == 2 + 7
    fuel_col = [c.value for c in tr[1]].index("fuel_kw") + 1
    assert tr.cell(3 + 4, fuel_col).value is None  # NaN -> empty, not the text 'nan'
    charts = tr._charts
    assert len(charts) == 2 and all(isinstance(c, LineChart) for c in charts)
    speed_refs = [s.val.numRef.f for s in charts[0].series]
    # the speeds again in mph after the channels (G, H), charted as the dashboard plots them;
    # data rows only, no units row
    assert speed_refs == [f"'{names[1]}'!$G$3:$G$9", f"'{names[1]}'!$H$3:$H$9"]
    head = [c.value for c in tr[1]]
    assert head[6:8] == ["cyc_speed_mph", "speed_mph"] and [c.value for c in tr[2]][6:8] == ["mph", "mph"]
    assert tr.cell(3 + 5, 7).value == pytest.approx(10.0 / 0.44704, rel=1e-12)  # 10 m/s; 1 mph = 0.44704 m/s exactly

    about = {r[0]: r[1] for r in wb["About"].iter_rows(min_row=2, values_only=True)}
    assert about["tool"].startswith("fastsim_panel ") and about["cycles"] == "udds, hwfet"
    assert about["analyst"] == "Ana" and about["runs"] == 2


def test_vehicles_used_sheet_reads_back_as_a_vehicle_workbook(tmp_path):
    a, b = fake("Car A"), fake("Car B", glider_mass_kg=1234.5)
    out = write_results(tmp_path / "r.xlsx", [a, b, fake("Car A", cycle="hwfet")])
    back = load_workbook(out)
    assert back.sheet_name == "Vehicles used"
    assert list(back.vehicles) == ["Car A", "Car B"]
    for got, want in zip(back.vehicles.values(), (a.vehicle, b.vehicle), strict=True):
        # Vehicle's default 26.8 m/s in mph needs 17 digits; openpyxl writes 16 (see workbook tests)
        assert got.max_accel_buffer_speed_mps == pytest.approx(want.max_accel_buffer_speed_mps, rel=6.2e-16)
        assert got.replace(max_accel_buffer_speed_mps=want.max_accel_buffer_speed_mps) == want


def test_label_sheet_with_published_values_and_scatter_chart(tmp_path):
    v1 = fake("Car A", validation=ValidationTargets(comb_mpgge=31.0, accel_0_60_s=9.0))
    v2 = fake("Car B", validation=ValidationTargets(comb_mpgge=40.0))
    labels = [{"vehicle_name": "Car A", "adj_comb_mpgge": 30.2, "accel_0_60_s": 9.4, "range_mi": math.nan},
              {"vehicle_name": "Car B", "adj_comb_mpgge": 41.5, "accel_0_60_s": 8.0, "range_mi": math.nan}]
    out = write_results(tmp_path / "r.xlsx", [v1, v2], label_rows=labels)
    ws = openpyxl.load_workbook(out)["Label"]
    header = [c.value for c in ws[1]]
    assert header[:2] == ["vehicle_name", "adj_comb_mpgge"] and "val_comb_mpgge" in header
    units = dict(zip(header, (c.value for c in ws[2]), strict=True))
    assert units["adj_comb_mpgge"] == "mpgge" and units["val_comb_mpgge"] == "mpgge" and units["accel_0_60_s"] == "s"
    col = header.index("val_comb_mpgge") + 1
    assert [ws.cell(r, col).value for r in (3, 4)] == [31.0, 40.0]
    assert ws.cell(3, header.index("range_mi") + 1).value is None
    scatters = [c for c in ws._charts if isinstance(c, ScatterChart)]
    assert len(scatters) == 2  # comb_mpgge and accel_0_60_s (range has no values)
    points = scatters[0].series[0]
    assert points.xVal.numRef.f.endswith(f"${openpyxl.utils.get_column_letter(col)}$3:"
                                         f"${openpyxl.utils.get_column_letter(col)}$4")


def test_trace_sheet_names_are_excel_safe_and_unique():
    long = "2025 Polestar 2 Single Motor Standard Range: test/variant*"
    results = [fake(long, cycle="udds"), fake(long + " B", cycle="udds"), fake(long, cycle="wltc_3b")]
    names = trace_sheet_names(results, taken={"Summary"})
    assert len(set(n.lower() for n in names)) == 3
    assert all(len(n) <= 31 and not set(n) & set("[]:*?/\\'") for n in names)
    assert all(n.endswith(c) for n, c in zip(names, ("udds", "udds", "wltc_3b"), strict=True))


def test_existing_output_refused_and_overwrite(tmp_path):
    out = tmp_path / "r.xlsx"
    out.write_bytes(b"keep")
    with pytest.raises(InputError, match="already exists"):
        write_results(out, [fake()])
    assert out.read_bytes() == b"keep"
    write_results(out, [fake()], overwrite=True)
    assert "Summary" in openpyxl.load_workbook(out).sheetnames
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.xlsx"]  # no temporary file left


def _user_workbook(path):
    wb = openpyxl.Workbook()
    ws = wb.active
    ws.title = "Inputs"
    ws["A1"], ws["B1"], ws["C1"] = "mass", 1450, "=B1*2"
    ws["A2"], ws["B2"] = "fuel", "Diesel"
    ws["B1"].comment = Comment("kerb mass incl. driver", "ana")
    ws["B1"].number_format = "0.0"
    dv = DataValidation(type="list", formula1='"Petrol,Diesel,EV"', allow_blank=True)
    ws.add_data_validation(dv)
    dv.add("B2")
    wb.create_sheet("Summary")["A1"] = "my own summary"
    wb.save(path)
    return path


def _cells(ws):
    return [(c.coordinate, c.value, c.number_format, c.comment.text if c.comment else None)
            for row in ws.iter_rows() for c in row]


def test_template_copy_keeps_input_sheets_cell_by_cell(tmp_path):
    template = _user_workbook(tmp_path / "user.xlsx")
    before = template.read_bytes()
    out = write_results(tmp_path / "out.xlsx", [fake()], template=template)
    assert template.read_bytes() == before  # the user's file is not touched
    src, dst = openpyxl.load_workbook(template), openpyxl.load_workbook(out)
    assert dst.sheetnames[:2] == ["Inputs", "Summary"] and "Summary (2)" in dst.sheetnames
    for name in ("Inputs", "Summary"):
        assert _cells(dst[name]) == _cells(src[name])
    [dv] = dst["Inputs"].data_validations.dataValidation
    assert dv.formula1 == '"Petrol,Diesel,EV"' and str(dv.sqref) == "B2"
    with pytest.raises(InputError, match="new file"):
        write_results(template, [fake()], template=template, overwrite=True)


def test_real_simulation_results(tmp_path, bundled_workbook, bundled_cycles):
    from fastsim_panel import engine as fp

    vehicle = bundled_workbook.vehicles["2012 Ford Fusion"]
    cycle = bundled_cycles["udds"]
    res = fp.simulate(vehicle, cycle)
    out = write_results(tmp_path / "real.xlsx", [res])
    wb = openpyxl.load_workbook(out)
    ws = wb["Summary"]
    header = [c.value for c in ws[1]]
    dist = ws.cell(3, header.index("dist_mi") + 1).value
    assert dist == pytest.approx(UDDS_MI, rel=0.005)  # published length is rounded to 0.01 mi
    [trace] = trace_sheet_names([res])
    assert wb[trace].max_row == 2 + len(cycle.time_s)
    assert len(wb[trace]._charts) == 2
    assert load_workbook(out).vehicles == {vehicle.name: vehicle}


def test_export_command(tmp_path, capsys):
    out = tmp_path / "cli.xlsx"
    argv = ["export", "--vehicles", "2012 Ford Fusion", "--cycles", "udds", "--out", str(out), "-q"]
    assert main(argv) == 0
    assert openpyxl.load_workbook(out).sheetnames[0] == "Summary"
    assert main(argv) == 1 and "exists" in capsys.readouterr().err
    assert main(["export", "--vehicles", "No Such Car", "--out", str(tmp_path / "x.xlsx")]) == 1
    with pytest.raises(SystemExit) as exc:
        main(["export", "--out", str(tmp_path / "x.csv")])
    assert exc.value.code == 2


def test_export_command_with_label_and_template(tmp_path):
    """--label adds the EPA label beside the published values (FASTSim database: Fusion 25.6 mpgge combined)."""
    template = _user_workbook(tmp_path / "user.xlsx")
    out = tmp_path / "lab.xlsx"
    assert main(["export", "--vehicles", "2012 Ford Fusion", "--cycles", "hwfet", "--label", "--template",
                 str(template), "--out", str(out), "-q"]) == 0
    wb = openpyxl.load_workbook(out)
    assert wb.sheetnames[:2] == ["Inputs", "Summary"] and "Label" in wb.sheetnames
    ws = wb["Label"]
    header = [c.value for c in ws[1]]
    row = dict(zip(header, (c.value for c in ws[3]), strict=True))
    assert row["vehicle_name"] == "2012 Ford Fusion" and row["val_comb_mpgge"] == 25.6
    # the model's adjusted combined label is a plausible fuel economy for this car (within 25 % of EPA's)
    assert row["adj_comb_mpgge"] == pytest.approx(25.6, rel=0.25)
    assert any(isinstance(c, ScatterChart) for c in ws._charts)
    assert _cells(wb["Inputs"]) == _cells(openpyxl.load_workbook(template)["Inputs"])
