"""Thermal parameter sets in the workbook's ``Thermal`` sheet, referenced per vehicle."""

import shutil

import openpyxl
import pytest

import fastsim_panel as fp
from fastsim_panel.cli.run import load_vehicles
from fastsim_panel.errors import InputError
from fastsim_panel.thermal import get_param_set, use_workbook_sets
from fastsim_panel.thermal import params as thermal_params
from fastsim_panel.workbook import bundled_workbook_path, load_workbook

FUSION = "2012 Ford Fusion"
COLD = dict(thermal=True, ambient_temp_c=-7.0, init_temp_c=-7.0)


@pytest.fixture(autouse=True)
def _restore_registry():
    """The set registry is per process: leave it as found for the other tests."""
    saved = dict(thermal_params._REGISTERED)
    yield
    thermal_params._REGISTERED.clear()
    thermal_params._REGISTERED.update(saved)


@pytest.fixture(scope="module")
def udds(bundled_cycles):
    return bundled_cycles["udds"]


def _edit(tmp_path, name, thermal=None, vehicles=None, add_row=None):
    """Copy the bundled workbook and edit it: thermal = {(set, column): value}, vehicles =
    {(vehicle, column): value}, add_row = (copy of set, new name, {column: value})."""
    path = tmp_path / name
    shutil.copy(bundled_workbook_path(), path)
    wb = load_workbook(path)
    book = openpyxl.load_workbook(path)
    ws = book["Thermal"]
    head = {c.value: c.column for c in ws[1]}
    row_of = {ws.cell(r, head["name"]).value: r for r in range(3, ws.max_row + 1)}
    for (set_name, col), value in (thermal or {}).items():
        ws.cell(row_of[set_name], head[col], value)
    if add_row:
        src, new, changes = add_row
        r_new = ws.max_row + 1
        for c in head.values():
            ws.cell(r_new, c, ws.cell(row_of[src], c).value)
        ws.cell(r_new, head["name"], new)
        for col, value in changes.items():
            ws.cell(r_new, head[col], value)
    for (veh, col), value in (vehicles or {}).items():
        book["Vehicles"][wb.cell_of(veh, col)] = value
    book.save(path)
    return path, wb


def test_bundled_sheet_changes_nothing(bundled_workbook):
    wb = bundled_workbook
    assert use_workbook_sets(wb) is wb
    assert all(v.thermal_param_set is None for v in wb.vehicles.values())


def test_edited_bundled_set_changes_cold_start_fuel_for_that_workbook_only(tmp_path, udds, bundled_workbook):
    """Doubling the engine's thermal mass in the workbook's car_si row slows the warm-up: more
    fuel from a -7 degC cold start (eq. 20 penalty lasts longer); the bundled car_si is untouched."""
    base_set = get_param_set("car_si")
    path, _ = _edit(tmp_path, "edited.xlsx",
                    thermal={("car_si", "fc_thermal_mass_kj_per_k"): 2 * base_set.fc_thermal_mass_kj_per_k})
    plain = load_workbook(path)
    wb = use_workbook_sets(plain)
    veh = wb.vehicles[FUSION]
    assert veh.thermal_param_set.startswith("car_si@")
    ref = fp.simulate(plain.vehicles[FUSION], udds, **COLD).summary["fuel_kwh"]
    edited = fp.simulate(veh, udds, **COLD).summary["fuel_kwh"]
    assert edited > ref * 1.005  # at least 0.5 % more: the cold penalty is ~10 % of UDDS fuel
    assert get_param_set("car_si") == base_set
    assert fp.simulate(bundled_workbook.vehicles[FUSION], udds, **COLD).summary["fuel_kwh"] == ref
    # hot runs (thermal off) do not depend on the set
    assert fp.simulate(veh, udds).summary["fuel_kwh"] == fp.simulate(plain.vehicles[FUSION], udds).summary["fuel_kwh"]
    # the command line loads the same vehicles
    assert load_vehicles(path)[FUSION].thermal_param_set == veh.thermal_param_set


def test_new_set_referenced_per_vehicle_and_overridden_by_conditions(tmp_path, udds, bundled_workbook):
    base_set = get_param_set("car_si")
    path, _ = _edit(tmp_path, "new.xlsx",
                    add_row=("car_si", "fusion_heavy", {"fc_thermal_mass_kj_per_k": 3 * base_set.fc_thermal_mass_kj_per_k}),
                    vehicles={(FUSION, "thermal_param_set"): "fusion_heavy"})
    wb = use_workbook_sets(load_workbook(path))
    veh = wb.vehicles[FUSION]
    assert veh.thermal_param_set == "fusion_heavy"
    assert wb.vehicles["2016 TOYOTA Camry 4cyl 2WD"].thermal_param_set is None  # others keep the default
    heavy = fp.simulate(veh, udds, **COLD).summary["fuel_kwh"]
    default = fp.simulate(veh, udds, thermal_params="car_si", **COLD).summary["fuel_kwh"]
    assert heavy > default * 1.005
    assert default == fp.simulate(bundled_workbook.vehicles[FUSION], udds, **COLD).summary["fuel_kwh"]


def test_unknown_set_name_names_the_cell(tmp_path):
    path, wb = _edit(tmp_path, "bad.xlsx", vehicles={(FUSION, "thermal_param_set"): "no_such_set"})
    with pytest.raises(InputError) as exc:
        load_workbook(path)
    (problem,) = exc.value.problems
    assert problem.cell == wb.cell_of(FUSION, "thermal_param_set")
    assert "no_such_set" in problem.message and "car_si" in problem.message


def test_bad_value_in_thermal_sheet_names_row_and_column(tmp_path):
    path, _ = _edit(tmp_path, "badval.xlsx", thermal={("car_si", "fc_thermal_mass_kj_per_k"): "heavy"})
    wb = load_workbook(path)  # the vehicle sheet is fine
    with pytest.raises(InputError) as exc:
        use_workbook_sets(wb)
    (problem,) = exc.value.problems
    assert problem.sheet == "Thermal" and problem.column == "fc_thermal_mass_kj_per_k"
    assert problem.row == 3 + sorted(["bev", "bev_ptc", "camry_2018_d3", "car_diesel", "car_si"]).index("car_si")
