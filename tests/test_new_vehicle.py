"""``fastsim-panel new-vehicle``: a vehicle from a similar one and its spec-sheet figures.

A real .xlsx round trip: the new workbook is read back by the workbook reader, the source is
byte-identical afterwards, every other cell of every sheet is unchanged, and a simulation of
the new vehicle moves the way physics says it must (a heavier car needs more energy on UDDS,
a lower drag coefficient less on the highway).
"""

from __future__ import annotations

import hashlib
import shutil

import openpyxl
import pytest

from fastsim_panel.cli import main
from fastsim_panel.vehicle import vehicle_mass_kg
from fastsim_panel.workbook import bundled_workbook_path, load_workbook, write_workbook
from fastsim_panel.workbook.new_vehicle import derive_vehicle

COROLLA = "2016 TOYOTA Corolla 4cyl 2WD"
LEAF = "2016 Leaf 24 kWh"


def _sha(path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _cells(path) -> dict:
    """Every non-empty cell value of every sheet: (sheet, coordinate) -> value (formulas as text)."""
    book = openpyxl.load_workbook(path, data_only=False)
    return {(ws.title, c.coordinate): c.value for ws in book.worksheets for row in ws.iter_rows()
            for c in row if c.value is not None}


@pytest.fixture
def source(tmp_path):
    src = tmp_path / "fleet.xlsx"
    shutil.copy(bundled_workbook_path(), src)
    return src


def _energy_kwh(vehicle, cycle_name: str, bundled_cycles) -> float:
    from fastsim_panel.engine import simulate

    s = simulate(vehicle, bundled_cycles[cycle_name]).summary
    return s["fuel_kwh"] + s["battery_kwh"]


def test_new_vehicle_round_trip(tmp_path, source, capsys, bundled_cycles):
    before_sha, before_cells = _sha(source), _cells(source)
    out = tmp_path / "mine.xlsx"
    code = main(["new-vehicle", "--workbook", str(source), "--like", COROLLA, "--name", "Heavy Corolla",
                 "--set", "veh_override_kg=1800", "drag_coef=0.27", "frontalAreaM2=2.4",
                 "--out", str(out), "--set", "wheel_rr_coef=0.009"])  # --set may be given again
    assert code == 0
    printed = capsys.readouterr().out
    assert f"copied '{COROLLA}'" in printed
    assert "veh_override_kg: (empty) -> 1800 kg" in printed and "frontal_area_m2:" in printed
    assert _sha(source) == before_sha  # the source is never touched

    src_wb, new_wb = load_workbook(source, cache=False), load_workbook(out, cache=False)
    assert new_wb.names() == src_wb.names() + ["Heavy Corolla"]
    for name in src_wb.names():
        assert new_wb.vehicles[name] == src_wb.vehicles[name]
    new, like = new_wb.vehicles["Heavy Corolla"], src_wb.vehicles[COROLLA]
    # the values typed on the command line, in the workbook's units (all SI here)
    assert (new.mass_override_kg, new.drag_coef, new.frontal_area_m2, new.wheel_rr_coef) == (
        1800.0, 0.27, 2.4, 0.009)
    assert new.fc_max_power_kw == like.fc_max_power_kw and new.fc_eff_map == like.fc_eff_map
    assert new.validation.udds_mpgge is None  # the Corolla's EPA figures are not the new car's

    # every other cell of every sheet is the source's; the new cells are all in one new row
    after = _cells(out)
    new_row = new_wb.rows["Heavy Corolla"]
    assert new_row == max(src_wb.rows.values()) + 1
    sheet = src_wb.sheet_name
    assert {k: v for k, v in after.items() if k[0] != sheet or openpyxl.utils.cell.coordinate_to_tuple(k[1])[0]
            != new_row} == before_cells


def test_new_vehicle_simulates_in_the_expected_direction(tmp_path, source, bundled_cycles):
    out = tmp_path / "mine.xlsx"
    assert main(["new-vehicle", "--workbook", str(source), "--like", COROLLA, "--name", "Heavy",
                 "--set", "veh_override_kg=2000", "--out", str(out)]) == 0
    out2 = tmp_path / "mine2.xlsx"
    assert main(["new-vehicle", "--workbook", str(out), "--like", LEAF, "--name", "Sleek Leaf",
                 "--set", "drag_coef=0.22", "--out", str(out2)]) == 0
    wb = load_workbook(out2, cache=False)
    corolla, heavy = wb.vehicles[COROLLA], wb.vehicles["Heavy"]
    assert vehicle_mass_kg(corolla) < 1600  # so 2000 kg is > 25 % heavier
    # UDDS road-load work is mostly inertia and rolling, both proportional to mass: > 25 % more
    # mass must cost clearly more energy (> 5 %) even with the engine at a better part-load
    # efficiency
    assert _energy_kwh(heavy, "udds", bundled_cycles) > 1.05 * _energy_kwh(corolla, "udds", bundled_cycles)
    # on the highway cycle aerodynamic drag is about half the road load: drag_coef 0.28 -> 0.22
    # must lower the Leaf's battery energy by several per cent
    leaf, sleek = wb.vehicles[LEAF], wb.vehicles["Sleek Leaf"]
    assert leaf.drag_coef > 0.25
    assert _energy_kwh(sleek, "hwfet", bundled_cycles) < 0.95 * _energy_kwh(leaf, "hwfet", bundled_cycles)


def _fails(args, capsys) -> str:
    code = main(args)
    err = capsys.readouterr().err
    assert code == 1, err
    assert "Traceback" not in err
    return err


@pytest.mark.parametrize("setting, words", [
    ("wheel_rr_coef=abc", ["wheel_rr_coef=abc", "must be a number"]),
    ("veh_override_kg=-5", ["veh_override_kg=-5", "must be > 0"]),
    ("drag_coeff=0.3", ["unknown workbook column 'drag_coeff'", "drag_coef"]),
    ("ess_round_trip_eff=1.5", ["ess_round_trip_eff=1.5", "[0, 1]"]),
    ("veh_pt_type=Hovercraft", ["veh_pt_type=Hovercraft", "one of"]),
    ("drag_coef", ["expected COLUMN=VALUE"]),
    ("Scenario_name=x", ["cannot be set"]),
])
def test_bad_values_are_one_line_errors(tmp_path, source, capsys, setting, words):
    out = tmp_path / "x.xlsx"
    err = _fails(["new-vehicle", "--workbook", str(source), "--like", COROLLA, "--name", "X",
                  "--set", setting, "--out", str(out)], capsys)
    assert len(err.strip().splitlines()) == 1, err
    for w in words:
        assert w in err, err
    assert not out.exists()


def test_unknown_like_lists_close_names(tmp_path, source, capsys):
    err = _fails(["new-vehicle", "--workbook", str(source), "--like", "corola", "--name", "X",
                  "--out", str(tmp_path / "x.xlsx")], capsys)
    assert "unknown vehicle 'corola'" in err and COROLLA in err


def test_refusals(tmp_path, source, capsys):
    before = _sha(source)
    err = _fails(["new-vehicle", "--workbook", str(source), "--like", COROLLA, "--name", LEAF,
                  "--out", str(tmp_path / "x.xlsx")], capsys)
    assert f"'{LEAF}' is already in the workbook" in err
    err = _fails(["new-vehicle", "--workbook", str(source), "--like", COROLLA, "--name", "X",
                  "--out", str(source), "--force"], capsys)
    assert "never overwritten" in err
    existing = tmp_path / "taken.xlsx"
    existing.write_bytes(b"keep me")
    err = _fails(["new-vehicle", "--workbook", str(source), "--like", COROLLA, "--name", "X",
                  "--out", str(existing)], capsys)
    assert "exists" in err and existing.read_bytes() == b"keep me"
    assert _sha(source) == before


def test_extra_columns_and_notes_are_kept(tmp_path, bundled_workbook, capsys):
    """A user's own column is copied from the similar vehicle, a formula as its value; a note
    below the table stays put."""
    src = tmp_path / "two.xlsx"
    write_workbook([bundled_workbook.vehicles[COROLLA], bundled_workbook.vehicles[LEAF]], src)
    book = openpyxl.load_workbook(src)
    ws = book["Vehicles"]
    extra = ws.max_column + 1
    ws.cell(2, extra, "my_notes")
    ws.cell(4, extra, "bought 2019")
    ws.cell(5, extra, "=1+1")
    ws.cell(9, extra, "a note below the table")
    glider = next(c.column for c in ws[2] if c.value == "glider_kg")
    ws.cell(4, glider, "=1000+45.5")  # a formula in the copied row: the new row gets its value
    book.save(src)
    out = tmp_path / "three.xlsx"
    assert main(["new-vehicle", "--workbook", str(src), "--like", COROLLA, "--name", "Mine",
                 "--set", "drag_coef=0.25", "--out", str(out)]) == 0
    ws2 = openpyxl.load_workbook(out)["Vehicles"]
    assert ws2.cell(4, glider).value == "=1000+45.5" and ws2.cell(6, glider).value == 1045.5
    assert ws2.cell(6, extra).value == "bought 2019"
    assert ws2.cell(5, extra).value == "=1+1" and ws2.cell(9, extra).value == "a note below the table"
    wb = load_workbook(out, cache=False)
    assert wb.rows["Mine"] == 6 and wb.vehicles["Mine"].drag_coef == 0.25


def test_derive_vehicle_notes_a_mass_override(bundled_workbook):
    leaf = bundled_workbook.vehicles[LEAF].replace(mass_override_kg=1500.0)
    result = derive_vehicle(leaf, "Bigger pack", {"ess_max_kwh": "40"})
    assert result.vehicle.ess_max_energy_kwh == 40.0
    assert any("veh_override_kg" in n for n in result.notes)
    assert not derive_vehicle(leaf, "Bigger pack", {"ess_max_kwh": "40", "veh_override_kg": ""}).notes
