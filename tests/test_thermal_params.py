"""Thermal parameter sets: bundled data, Table 3 values, validation messages, field catalogue."""

import dataclasses

import numpy as np
import pytest

from fastsim_panel.conditions import Conditions
from fastsim_panel.errors import InputError
from fastsim_panel.thermal import (
    N_PARAMS,
    ThermalParams,
    get_param_set,
    list_param_sets,
    pack_params,
    param_set_fields,
)
from fastsim_panel.thermal.params import P_MODEL_ON, default_set_name
from fastsim_panel.vehicle import FcType, Powertrain, Vehicle


def test_bundled_sets_cover_the_vehicle_classes():
    names = set(list_param_sets())
    assert {"car_si", "car_diesel", "hybrid", "phev", "bev", "fusion_2011_tuned"} <= names
    for name in names:
        p = get_param_set(name)
        assert p.name == name
        assert p.source, f"set {name} must say where its values come from"


def test_fusion_set_is_table_3_verbatim():
    """FASTSim Validation Report (NREL/TP-5400-81097) Table 3, the nine tuned values."""
    p = get_param_set("fusion_2011_tuned")
    assert p.engine_model == "warmup"
    assert p.fc_thermal_mass_kj_per_k == 50.2
    assert p.fc_diameter_m == 0.109
    assert p.fc_comb_heat_frac == 0.248
    assert p.fc_htc_stop_w_per_m2_k == 62.3
    assert p.rad_fin_effectiveness == 46.1
    assert p.fc_temp_eff_offset == 0.382
    assert p.fc_temp_eff_slope_per_k == 6.31e-3
    assert p.tstat_open_start_c == 89.4
    assert p.tstat_open_full_c == 90.9


def test_unknown_set_names_the_known_ones():
    with pytest.raises(InputError) as e:
        get_param_set("no_such_set")
    msg = str(e.value)
    assert "no_such_set" in msg and "car_si" in msg and "fusion_2011_tuned" in msg


@pytest.mark.parametrize("field, value, rule", [
    ("fc_thermal_mass_kj_per_k", -1.0, "> 0"),
    ("fc_comb_heat_frac", 1.5, "[0, 1]"),
    ("tstat_open_full_c", 80.0, "must exceed tstat_open_start_c"),
    ("engine_model", "magic", "'warmup' or 'network'"),
    ("cab_htc_amb_w_per_k", float("nan"), "finite"),
    ("hvac_enabled", 0.5, "1 (on) or 0 (off)"),
])
def test_bad_values_give_problems_naming_the_column(field, value, rule):
    with pytest.raises(InputError) as e:
        get_param_set("car_si").replace(**{field: value})
    probs = e.value.problems
    assert any(p.column == field and rule in p.message for p in probs), [str(p) for p in probs]
    assert all(p.sheet == "Thermal" for p in probs)


def test_field_catalogue_supports_a_thermal_sheet():
    fields = param_set_fields()
    names = [f["name"] for f in fields]
    assert names == [f.name for f in dataclasses.fields(ThermalParams)]
    assert len(set(names)) == len(names)
    for f in fields:
        assert f["unit"] and f["doc"] and f["group"], f
        assert f["type"] in ("str", "float")
    # a sheet row built from the defaults reproduces the default set
    row = {f["name"]: f["default"] for f in fields}
    assert ThermalParams(**row) == ThermalParams()


def test_default_set_per_vehicle_class():
    assert default_set_name(Powertrain.CONV, FcType.SI) == "car_si"
    assert default_set_name(Powertrain.CONV, FcType.DIESEL) == "car_diesel"
    assert default_set_name(Powertrain.HEV, FcType.ATKINSON) == "hybrid"
    assert default_set_name(Powertrain.PHEV) == "phev"
    assert default_set_name(Powertrain.BEV) == "bev"


def test_pack_params_layout_and_switch():
    veh = Vehicle(name="t", powertrain=Powertrain.CONV, fc_max_power_kw=100.0)
    on = pack_params(veh, Conditions(thermal=True))
    off = pack_params(veh, Conditions(thermal=False))
    assert on.shape == (N_PARAMS,) and on.dtype == np.float64 and np.all(np.isfinite(on))
    assert on[P_MODEL_ON] == 1.0 and off[P_MODEL_ON] == 0.0
    with pytest.raises(InputError, match="unknown thermal parameter set"):
        pack_params(veh, Conditions(thermal=True, thermal_params="nope"))
    with pytest.raises(InputError, match="solar_w_per_m2"):
        pack_params(veh, Conditions(thermal=True, solar_w_per_m2=-5.0))


def test_sheet_row_to_param_set_and_registry():
    from fastsim_panel.thermal import param_set_from_mapping, register_param_set, resolve_param_set

    row = {"name": "my_car", "fc_thermal_mass_kj_per_k": "60", "cab_setpoint_c": 21.0, "source": "",
           "ac_cop": None}
    p = param_set_from_mapping(row, file="fleet.xlsx", row=3)
    assert p.fc_thermal_mass_kj_per_k == 60.0 and p.cab_setpoint_c == 21.0
    assert p.ac_cop == ThermalParams().ac_cop  # empty cell -> default
    register_param_set(p)
    assert "my_car" in list_param_sets()
    veh = Vehicle(name="t", powertrain=Powertrain.CONV, fc_max_power_kw=100.0)
    assert resolve_param_set(veh, Conditions(thermal=True, thermal_params="my_car")) == p
    # the object itself works too (picklable for distributed runs)
    assert resolve_param_set(veh, Conditions(thermal=True, thermal_params=p)) == p
    with pytest.raises(InputError, match="bundled"):
        register_param_set(get_param_set("car_si"))
    from fastsim_panel.thermal import params as thermal_params

    thermal_params._REGISTERED.pop("my_car")  # the registry is per process: leave it clean for other tests


def test_sheet_row_problems_name_file_sheet_row_column():
    from fastsim_panel.thermal import param_set_from_mapping

    with pytest.raises(InputError) as e:
        param_set_from_mapping({"name": "x", "fc_diameter_m": "wide", "colour": "red"}, file="f.xlsx", row=7)
    probs = {p.column: p for p in e.value.problems}
    assert set(probs) == {"fc_diameter_m", "colour"}
    for p in probs.values():
        assert p.file == "f.xlsx" and p.sheet == "Thermal" and p.row == 7
    assert "[m]" in probs["fc_diameter_m"].message
    with pytest.raises(InputError) as e:
        param_set_from_mapping({"name": "x", "tstat_open_start_c": 95.0}, row=4)
    assert e.value.problems[0].row == 4 and e.value.problems[0].column == "tstat_open_full_c"
    with pytest.raises(InputError, match="needs a name"):
        param_set_from_mapping({"fc_diameter_m": 0.1})
