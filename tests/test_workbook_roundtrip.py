"""Writing vehicles and reading them back gives the same Vehicle objects; atomic, non-clobbering writes."""

from __future__ import annotations

import openpyxl
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from fastsim_panel.errors import InputError
from fastsim_panel.vehicle import FcType, Powertrain, ValidationTargets, Vehicle
from fastsim_panel.workbook import COLUMNS, load_workbook, vehicle_to_row, write_workbook


def test_round_trip_all_bundled_vehicles(tmp_path, bundled_workbook):
    original = bundled_workbook.vehicles
    out = write_workbook(original, tmp_path / "copy.xlsx")
    again = load_workbook(out).vehicles
    assert list(again) == list(original)
    for name in original:
        assert again[name] == original[name], name  # dataclass equality: every field identical


def test_round_trip_of_every_optional_field(tmp_path):
    """A vehicle using every optional input (maps, power fractions, override, year, targets)."""
    v = Vehicle(
        name="Test HEV, all options", powertrain=Powertrain.HEV, year=2024, mass_override_kg=1650.5,
        fc_eff_type=FcType.ATKINSON, fc_power_out_frac=(0.0, 0.1, 0.5, 1.0), fc_eff_map=(0.1, 0.3, 0.38, 0.35),
        mc_power_out_frac=tuple(i / 10 for i in range(11)), mc_eff_map=tuple(0.8 + 0.01 * i for i in range(11)),
        mc_max_power_kw=60.0, ess_max_power_kw=30.0, ess_max_energy_kwh=1.3, fc_max_power_kw=73.0,
        fc_on_speed_mps=13.4112, max_accel_buffer_speed_mps=27.0, stop_start=True, force_aux_on_fc=True,
        cg_height_m=-0.53, validation=ValidationTargets(udds_mpgge=54.0, accel_0_60_s=10.1, msrp_usd=25000.0),
    )
    out = write_workbook([v], tmp_path / "one.xlsx")
    back = load_workbook(out).vehicles[v.name]
    assert back == v  # exact, including the m/s -> mph -> m/s columns


def test_unit_converted_columns_round_trip(tmp_path):
    """SI speeds survive m/s -> mph (workbook) -> m/s: decimals exactly, any double to 16 digits."""
    rng = __import__("random").Random(7)
    typed_mph = [60, 55.5, 47, 0.1, 85.25]  # what a user types into the mph columns
    speeds = [rng.uniform(0.0, 60.0) for _ in range(40)] + [26.8, 24.6] + [m * 0.44704 for m in typed_mph]
    vehicles = [Vehicle(name=f"v{i}", powertrain=Powertrain.CONV, fc_on_speed_mps=s, max_accel_buffer_speed_mps=s)
                for i, s in enumerate(speeds)]
    back = load_workbook(write_workbook(vehicles, tmp_path / "s.xlsx")).vehicles
    # openpyxl writes numbers with 16 significant digits: a random double (17 digits) comes
    # back within half a unit of the 16th digit (<= 5e-16 relative) plus one rounding (1.1e-16)
    for b, s in zip(back.values(), speeds, strict=True):
        assert b.fc_on_speed_mps == pytest.approx(s, rel=6.2e-16, abs=0)
        assert b.max_accel_buffer_speed_mps == pytest.approx(s, rel=6.2e-16, abs=0)
    # values typed in mph (all of FASTSim's) come back bit for bit, and are shown as typed
    assert [b.fc_on_speed_mps for b in back.values()][-5:] == speeds[-5:]
    assert [vehicle_to_row(v)["mph_fc_on"] for v in vehicles[-5:]] == typed_mph


def test_vehicle_to_row_uses_workbook_units_and_names():
    v = Vehicle(name="x", powertrain=Powertrain.CONV, fc_on_speed_mps=0.44704 * 55)
    row = vehicle_to_row(v)
    assert list(row) == [c.name for c in COLUMNS]
    assert row["mph_fc_on"] == 55  # m/s -> mph, float noise removed
    assert row["veh_pt_type"] == "Conv" and row["stop_start"] is False
    assert row["veh_override_kg"] is None and row["fc_eff_map"] is None


def test_existing_file_is_never_silently_overwritten(tmp_path, bundled_workbook):
    vehicles = list(bundled_workbook.vehicles.values())[:2]
    path = tmp_path / "v.xlsx"
    path.write_bytes(b"user data")
    with pytest.raises(InputError, match="already exists"):
        write_workbook(vehicles, path)
    assert path.read_bytes() == b"user data"
    write_workbook(vehicles, path, overwrite=True)
    assert list(load_workbook(path).vehicles) == [v.name for v in vehicles]
    assert [p.name for p in tmp_path.iterdir()] == ["v.xlsx"]  # no temporary file left behind


def test_duplicate_names_refused_on_write(tmp_path):
    v = Vehicle(name="same", powertrain=Powertrain.CONV)
    with pytest.raises(InputError, match="duplicate vehicle name 'same'"):
        write_workbook([v, v], tmp_path / "d.xlsx")
    assert not (tmp_path / "d.xlsx").exists()


def test_template_keeps_other_sheets(tmp_path, bundled_workbook):
    template = tmp_path / "user.xlsx"
    vehicles = list(bundled_workbook.vehicles.values())
    write_workbook(vehicles[:3], template)
    book = openpyxl.load_workbook(template)
    notes = book.create_sheet("Thermal")
    notes["A1"], notes["B1"], notes["B2"] = "mass", 12.5, "=B1*2"
    from openpyxl.comments import Comment
    notes["B1"].comment = Comment("engine thermal mass", "ana")
    book.save(template)
    out = write_workbook(vehicles[3:5], tmp_path / "edited.xlsx", template=template)
    result = openpyxl.load_workbook(out)
    assert result.sheetnames == ["Vehicles", "Thermal"]
    assert result["Thermal"]["B2"].value == "=B1*2" and result["Thermal"]["B1"].comment.text == "engine thermal mass"
    assert list(load_workbook(out).vehicles) == [v.name for v in vehicles[3:5]]
    assert list(load_workbook(template).vehicles) == [v.name for v in vehicles[:3]]  # template untouched


def test_parameter_tables_written_read_with_formulas_and_replaced_in_templates(tmp_path, bundled_workbook):
    from fastsim_panel.workbook import Table, TableColumn, read_table

    table = Table((TableColumn("name"), TableColumn("mass_kg", "kg", "a mass")),
                  ({"name": "a", "mass_kg": 12.5}, {"name": "b", "mass_kg": None}))
    vehicles = list(bundled_workbook.vehicles.values())[:1]
    path = write_workbook(vehicles, tmp_path / "t.xlsx", tables={"Params": table})
    book = openpyxl.load_workbook(path)
    assert book.sheetnames == ["Vehicles", "Params"]
    assert [c.value for c in book["Params"][2]] == ["-", "kg"]
    book["Params"]["B4"] = "=B3*2"
    book.save(path)
    rows = read_table(path, "Params")
    assert [(r.row, r.values, r.cells["mass_kg"]) for r in rows] == [
        (3, {"name": "a", "mass_kg": 12.5}, "B3"), (4, {"name": "b", "mass_kg": 25.0}, "B4")]
    assert load_workbook(path).table("Params") == rows and load_workbook(path).table("Nope") == []

    book["Params"]["B4"] = "=NOPE(1)"
    book.save(path)
    with pytest.raises(InputError) as info:
        read_table(path, "Params")
    [p] = info.value.problems
    assert p.cell == "B4" and p.sheet == "Params" and p.column == "mass_kg" and "#NAME?" in p.message
    with pytest.raises(InputError, match="no sheet named 'Other'"):
        read_table(path, "Other")

    new = Table((TableColumn("name"),), ({"name": "only"},))
    out = write_workbook(vehicles, tmp_path / "t2.xlsx", template=path, tables={"Params": new})
    assert [r.values for r in read_table(out, "Params")] == [{"name": "only"}]
    assert openpyxl.load_workbook(out).sheetnames == ["Vehicles", "Params"]


# --- property test: any valid vehicle survives write -> read --------------------------------

_names = st.text(st.characters(min_codepoint=32, max_codepoint=0x2FFF, exclude_characters="\x7f"),
                 min_size=1, max_size=40).map(str.strip).filter(bool)
_pos = st.floats(1e-6, 1e6, allow_nan=False, allow_infinity=False)
_frac = st.floats(0.0, 1.0, allow_nan=False)
_eff = st.floats(1e-3, 1.0, allow_nan=False)


@st.composite
def vehicles(draw):
    lo = draw(st.floats(0.0, 0.98))
    n_fc = draw(st.integers(2, 15))
    fc_frac = tuple(sorted({0.0, 1.0, *draw(st.lists(st.floats(0.001, 0.999), min_size=n_fc - 2,
                                                      max_size=n_fc - 2))}))
    return Vehicle(
        name=draw(_names), powertrain=draw(st.sampled_from(list(Powertrain))),
        year=draw(st.none() | st.integers(1990, 2050)), drag_coef=draw(_pos), glider_mass_kg=draw(_pos),
        cg_height_m=draw(st.floats(-2, 2)), drive_axle_weight_frac=draw(_frac),
        mass_override_kg=draw(st.none() | _pos), fc_eff_type=draw(st.sampled_from(list(FcType))),
        fc_power_out_frac=fc_frac, fc_eff_map=tuple(draw(st.lists(_eff, min_size=len(fc_frac),
                                                                   max_size=len(fc_frac)))),
        min_soc=lo, max_soc=draw(st.floats(lo + 0.01, 1.0)), trans_eff=draw(_eff),
        fc_on_speed_mps=draw(st.floats(0, 60)), stop_start=draw(st.booleans()),
        validation=ValidationTargets(comb_mpgge=draw(st.none() | _pos)),
    )


def _same(a, b, rel=6.2e-16):
    """Field by field; floats within openpyxl's 16 significant digits (see the speed test above)."""
    import dataclasses

    for f in dataclasses.fields(a):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if dataclasses.is_dataclass(x):
            _same(x, y, rel)
        elif isinstance(x, float):
            assert y == pytest.approx(x, rel=rel, abs=0), f.name
        elif isinstance(x, tuple):
            assert y == pytest.approx(x, rel=rel, abs=0), f.name
        else:
            assert y == x, f.name


@pytest.mark.slow
@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(v=vehicles())
def test_property_any_valid_vehicle_round_trips(tmp_path, v):
    path = tmp_path / "p.xlsx"
    write_workbook([v], path, overwrite=True)
    [back] = load_workbook(path).vehicles.values()
    _same(v, back)


@pytest.mark.parametrize("name", ["=0", "=:", '=HYPERLINK("http://x","y")', "=SUM(A1:A3)"])
def test_vehicle_named_like_a_formula_round_trips_as_text(tmp_path, name):
    # found by the property test above: openpyxl writes any text starting with "=" as a formula,
    # which came back as its evaluation (or a formula error) instead of the name
    path = tmp_path / "f.xlsx"
    write_workbook([Vehicle(name=name, powertrain=Powertrain.CONV)], path)
    assert list(load_workbook(path).vehicles) == [name]
    ws = openpyxl.load_workbook(path)["Vehicles"]
    names = [c for c in ws["B"] if c.value == name]
    assert names and all(c.data_type == "s" for c in names)  # stored as text, not a live formula


def test_a_formula_typed_in_the_sheet_is_still_evaluated(tmp_path, bundled_workbook):
    # the other side: a user's formula (type "f") is evaluated as before
    path = tmp_path / "g.xlsx"
    v = next(iter(bundled_workbook.vehicles.values()))
    write_workbook([v], path)
    wb = openpyxl.load_workbook(path)
    ws = wb["Vehicles"]
    col = next(c.column for c in ws[2] if c.value == "cargo_kg")
    ws.cell(4, col).value = "=100+36"
    wb.save(path)
    assert load_workbook(path).vehicles[v.name].cargo_mass_kg == pytest.approx(136.0)


@pytest.mark.parametrize("name", ["NaN", "None", "nan"])
def test_vehicle_named_like_a_missing_value_round_trips(tmp_path, name):
    # found by the property test above: the reader took the text "NaN" for an empty name cell
    path = tmp_path / "n.xlsx"
    write_workbook([Vehicle(name=name, powertrain=Powertrain.CONV)], path)
    assert list(load_workbook(path).vehicles) == [name]


def test_control_characters_are_an_input_error_not_a_traceback(tmp_path):
    v = Vehicle(name="bad\x01name", powertrain=Powertrain.CONV)
    with pytest.raises(InputError, match="control characters"):
        write_workbook([v], tmp_path / "c.xlsx")
    assert not (tmp_path / "c.xlsx").exists()


def test_results_rows_keep_formula_like_text_as_text(tmp_path):
    # the results writers (excel_export, the CLI's xlsx, the fleet workbook) append rows with
    # append_literal: a name such as "=1+1" stays text in the file (no formula injection)
    from fastsim_panel.workbook.xlsx import append_literal

    wb = openpyxl.Workbook()
    ws = wb.active
    append_literal(ws, ["=1+1", 2.5, None, "plain"])
    path = tmp_path / "r.xlsx"
    wb.save(path)
    back = openpyxl.load_workbook(path).active
    assert [c.value for c in back[1]] == ["=1+1", 2.5, None, "plain"]
    assert back["A1"].data_type == "s"
