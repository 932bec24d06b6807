"""Every bad-input rule of the workbook reader gives its own message naming sheet, cell and column.

Workbooks are real .xlsx files: copies of the bundled workbook edited with openpyxl.
"""

from __future__ import annotations

import shutil
import warnings

import openpyxl
import pytest

from fastsim_panel.errors import InputError
from fastsim_panel.workbook import bundled_workbook_path, load_workbook

FUSION = "2012 Ford Fusion"
PRIUS = "2016 Toyota Prius Two FWD"


@pytest.fixture(scope="module")
def layout(bundled_workbook):
    """Column letters and vehicle rows of the bundled workbook."""
    wb = bundled_workbook
    return wb.columns, wb.rows


def edited(tmp_path, layout, edits, name="edited.xlsx"):
    """Copy of the bundled workbook with {(vehicle, column): value} written into its cells."""
    columns, rows = layout
    path = tmp_path / name
    shutil.copy(bundled_workbook_path(), path)
    book = openpyxl.load_workbook(path)
    ws = book["Vehicles"]
    for (vehicle, column), value in edits.items():
        ws[f"{columns[column]}{rows[vehicle]}"] = value
    book.save(path)
    return path


def problems_of(path):
    with pytest.raises(InputError) as info:
        load_workbook(path)
    return info.value.problems


def cell(layout, vehicle, column):
    columns, rows = layout
    return f"{columns[column]}{rows[vehicle]}"


@pytest.mark.parametrize(
    "column, value, fragment",
    [
        ("glider_kg", -3, "must be >= 0, got -3"),
        ("cargo_kg", "heavy", "must be a number, got text 'heavy'"),
        ("veh_override_kg", 0, "must be > 0, got 0"),
        ("min_soc", 1.2, "must be in [0, 1], got 1.2"),
        ("max_soc", -0.1, "must be in [0, 1], got -0.1"),
        ("trans_eff", 0, "must be in (0, 1], got 0"),
        ("alt_eff", 1.5, "must be in (0, 1], got 1.5"),
        ("drive_axle_weight_frac", 2, "must be in [0, 1], got 2"),
        ("num_wheels", 4.5, "must be a whole number, got 4.5"),
        ("veh_pt_type", "Diesel", "must be one of Conv, HEV, PHEV, BEV, got 'Diesel'"),
        ("fc_eff_type", "Steam", "must be one of SI, Atkinson, Diesel, H2FC, HD_Diesel"),
        ("stop_start", "maybe", "must be TRUE or FALSE, got 'maybe'"),
        ("drag_coef", None, "a value is required (cell is empty)"),
        ("fc_eff_map", "[0.1, abc, 0.3]", "must be a list of numbers"),
        ("fc_eff_map", "[0.1, 0.2, 0.3]", "has 3 efficiencies but the default fc_pwr_out_perc has 12"),
        ("mc_eff_map", "[0.83, 0.85, 0.87, 0.89, 0.90, 0.91, 0.93, 0.94, 0.94, 0.93, 1.2]",
         "element 11 must be in (0, 1], got 1.2"),
        ("mc_pwr_out_perc", "[0, 0.5, 0.4, 1]", "power fractions must be strictly increasing"),
        ("fc_pwr_out_perc", "[0, 0.5, 0.9]", "power fractions must run from 0 to 1"),
        ("ess_round_trip_eff", 0, "must be in (0, 1] for a vehicle with a battery"),
    ],
)
def test_rule_gives_message_at_the_right_cell(tmp_path, layout, column, value, fragment):
    vehicle = PRIUS if column in ("ess_round_trip_eff",) else FUSION
    path = edited(tmp_path, layout, {(vehicle, column): value})
    problems = problems_of(path)
    assert len(problems) == 1, [str(p) for p in problems]
    [p] = problems
    assert fragment in p.message
    assert p.cell == cell(layout, vehicle, column)
    assert p.sheet == "Vehicles" and p.column == column and p.file == str(path)
    assert f"cell {p.cell}" in str(p) and str(path) in str(p)


def test_min_soc_must_be_below_max_soc(tmp_path, layout):
    path = edited(tmp_path, layout, {(FUSION, "min_soc"): 0.9, (FUSION, "max_soc"): 0.85})
    [p] = problems_of(path)
    assert p.message == "min_soc (0.9) must be less than max_soc (0.85)"
    assert p.cell == cell(layout, FUSION, "min_soc")


def test_efficiency_map_length_must_match_its_power_fractions(tmp_path, layout):
    path = edited(tmp_path, layout, {(FUSION, "fc_pwr_out_perc"): "[0, 0.25, 0.5, 1]",
                                     (FUSION, "fc_eff_map"): "[0.1, 0.3, 0.35]"})
    [p] = problems_of(path)
    assert "has 3 efficiencies but fc_pwr_out_perc has 4" in p.message
    assert p.cell == cell(layout, FUSION, "fc_eff_map")


def test_all_problems_reported_at_once(tmp_path, layout):
    path = edited(tmp_path, layout, {
        (FUSION, "glider_kg"): -1, (FUSION, "trans_eff"): 7, (PRIUS, "veh_pt_type"): "Hybrid",
        (PRIUS, "min_soc"): "x", ("2016 TOYOTA Corolla 4cyl 2WD", "Scenario name"): FUSION,
    })
    problems = problems_of(path)
    cells = sorted(p.cell for p in problems)
    assert cells == sorted([cell(layout, FUSION, "glider_kg"), cell(layout, FUSION, "trans_eff"),
                            cell(layout, PRIUS, "veh_pt_type"), cell(layout, PRIUS, "min_soc"),
                            cell(layout, FUSION, "Scenario name")])


def test_duplicate_name_names_both_cells(tmp_path, layout):
    corolla = "2016 TOYOTA Corolla 4cyl 2WD"
    path = edited(tmp_path, layout, {(FUSION, "Scenario name"): corolla})
    [p] = problems_of(path)
    assert p.message == f"duplicate vehicle name '{corolla}' (first used at {cell(layout, corolla, 'Scenario name')})"
    assert p.cell == cell(layout, FUSION, "Scenario name")


def test_missing_required_column(tmp_path, layout):
    columns, _ = layout
    path = tmp_path / "nocol.xlsx"
    shutil.copy(bundled_workbook_path(), path)
    book = openpyxl.load_workbook(path)
    book["Vehicles"][f"{columns['wheel_radius_m']}2"] = "wheel_radius_inches"
    book["Vehicles"][cell(layout, FUSION, "glider_kg")] = -5  # cell problems are still reported too
    book.save(path)
    first, second = problems_of(path)
    assert first.message == "required column 'wheel_radius_m' is missing" and first.sheet == "Vehicles"
    assert second.cell == cell(layout, FUSION, "glider_kg") and "must be >= 0" in second.message


def test_formula_cells_are_evaluated(tmp_path, layout):
    glider = cell(layout, FUSION, "glider_kg")
    path = edited(tmp_path, layout, {(FUSION, "glider_kg"): "=1000+45.6",
                                     (FUSION, "cargo_kg"): f"={glider}/10",
                                     (FUSION, "max_soc"): "=MIN(0.9, 0.95)"})
    wb = load_workbook(path)
    v = wb.vehicles[FUSION]
    # formulas evaluates in double precision; 1e-12 relative allows only float rounding
    assert v.glider_mass_kg == pytest.approx(1045.6, rel=1e-12)
    assert v.cargo_mass_kg == pytest.approx(104.56, rel=1e-12)
    assert v.max_soc == pytest.approx(0.9, rel=1e-12)


@pytest.mark.parametrize("formula, fragment", [
    ("=FOO(1)", "evaluates to the error #NAME?"),
    ("=1/0", "evaluates to the error #DIV/0!"),
    ("=1+", "cannot be evaluated"),
    ("=NoSheet!A1", "evaluates to the error #REF!"),
])
def test_unevaluable_formula_names_its_cell(tmp_path, layout, formula, fragment):
    path = edited(tmp_path, layout, {(FUSION, "drag_coef"): formula, (PRIUS, "glider_kg"): "=2*500"})
    [p] = problems_of(path)  # the good formula elsewhere still evaluates
    assert fragment in p.message and formula in p.message
    assert p.cell == cell(layout, FUSION, "drag_coef")


def test_formula_with_wrong_type_result(tmp_path, layout):
    path = edited(tmp_path, layout, {(FUSION, "drag_coef"): '="abc"'})
    [p] = problems_of(path)
    assert "must be a number, got text 'abc'" in p.message and p.cell == cell(layout, FUSION, "drag_coef")


def test_corrupt_missing_and_wrong_files(tmp_path):
    corrupt = tmp_path / "corrupt.xlsx"
    corrupt.write_bytes(b"PK\x03\x04 this is not really a zip archive")
    [p] = problems_of(corrupt)
    assert "not a readable .xlsx workbook" in p.message and p.file == str(corrupt)

    text = tmp_path / "notes.xlsx"
    text.write_text("hello")
    [p] = problems_of(text)
    assert "not a readable .xlsx workbook" in p.message

    [p] = problems_of(tmp_path / "absent.xlsx")
    assert p.message == "file not found"

    csv_file = tmp_path / "vehicles.csv"
    csv_file.write_text("a,b\n1,2\n")
    [p] = problems_of(csv_file)
    assert "fastsim-panel import" in p.message

    [p] = problems_of(tmp_path)
    assert "is a directory" in p.message


def test_sheet_without_header_or_vehicles(tmp_path):
    book = openpyxl.Workbook()
    book.active.title = "Data"
    book.active["A1"] = "nothing here"
    path = tmp_path / "empty.xlsx"
    book.save(path)
    [p] = problems_of(path)
    assert "no sheet 'Vehicles'" in p.message and "Data" in p.message


def test_extra_sheets_and_columns_are_tolerated_without_warnings(tmp_path, layout):
    path = tmp_path / "extra.xlsx"
    shutil.copy(bundled_workbook_path(), path)
    book = openpyxl.load_workbook(path)
    ws = book["Vehicles"]
    free = ws.max_column + 1
    ws.cell(2, free, "my_notes")
    ws.cell(4, free, "checked by Ana")
    notes = book.create_sheet("My notes")
    notes["A1"], notes["B1"] = "fc_thrml_mass_kg", "=10*10"
    book.save(path)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        wb = load_workbook(path)
    assert len(wb.vehicles) == 72  # 70 FASTSim + 2 calibrated
    assert wb.extra_columns == ["my_notes"]
    assert wb.sheets == ["Vehicles", "Thermal", "Read me", "My notes"]


def test_minimal_hand_made_sheet_with_legacy_names_and_no_units_row(tmp_path, bundled_workbook):
    """A user's own sheet: header in row 1, no units row, FASTSim legacy camelCase names."""
    ref = bundled_workbook.vehicles[FUSION]
    from fastsim_panel.workbook import COLUMNS, vehicle_to_row

    row = vehicle_to_row(ref)
    book = openpyxl.Workbook()
    ws = book.active
    ws.title = "My fleet"
    cols = [c for c in COLUMNS if row[c.name] is not None]
    for i, col in enumerate(cols, start=1):
        ws.cell(1, i, col.legacy if col.legacy and col.name != "Scenario name" else col.name)
        ws.cell(2, i, row[col.name])
    path = tmp_path / "mine.xlsx"
    book.save(path)
    wb = load_workbook(path)
    assert wb.sheet_name == "My fleet" and wb.rows == {FUSION: 2}
    assert wb.vehicles[FUSION] == ref
