"""Derived vehicle quantities against FASTSim 2.1.5's own ``Vehicle.set_derived``.

Expected values: tests/data/reference/fastsim_2_1_5_derived.json, computed by the
real FASTSim 2.1.5 package (see SOURCE.txt there), and hand calculations.
"""

from __future__ import annotations

import json
from pathlib import Path

import fastsim_csv as fc
import numpy as np
import pytest

from fastsim_panel.engine import components as comp
from fastsim_panel.vehicle import FcType, Powertrain, Vehicle

REF = json.loads((Path(__file__).parent / "data" / "reference" / "fastsim_2_1_5_derived.json").read_text())["vehicles"]
DB = fc.db_vehicles()


@pytest.mark.parametrize("ref", REF, ids=lambda r: f"{r['selection']}")
def test_derived_match_fastsim(ref):
    veh = DB[ref["selection"]]
    # float arithmetic in the same order up to reassociation: 1e-9 relative
    assert comp.vehicle_mass_kg(veh) == pytest.approx(ref["veh_kg"], rel=1e-9)
    assert comp.max_traction_accel_mps2(veh) == pytest.approx(ref["max_trac_mps2"], rel=1e-9)
    kw_out, eff = comp.fc_eff_curve(veh)
    np.testing.assert_allclose(eff, ref["fc_eff_array"], rtol=1e-12)
    assert kw_out[np.argmax(eff)] == pytest.approx(ref["max_fc_eff_kw"], rel=1e-12)
    _, kw_in, mc_eff = comp.mc_eff_curve(veh)
    np.testing.assert_allclose(mc_eff, ref["mc_full_eff_array"], rtol=1e-12)
    assert kw_in.max() == pytest.approx(ref["mc_max_elec_in_kw"], rel=1e-12)
    assert (not comp.has_electric_drive(veh)) == ref["no_elec_sys"]
    assert comp.aux_on_engine(veh) == ref["no_elec_aux"]


def test_mass_by_hand():
    veh = Vehicle(name="hand", powertrain=Powertrain.HEV, glider_mass_kg=1000.0, cargo_mass_kg=100.0,
                  trans_mass_kg=100.0, comp_mass_multiplier=1.5, fc_max_power_kw=60.0,
                  fc_specific_power_kw_per_kg=2.0, fc_base_mass_kg=50.0, mc_max_power_kw=40.0,
                  mc_specific_mass_kg_per_kw=1.0, mc_base_mass_kg=20.0, ess_max_power_kw=30.0,
                  ess_max_energy_kwh=2.0, ess_specific_mass_kg_per_kwh=10.0, ess_base_mass_kg=30.0,
                  fs_max_power_kw=2000.0, fs_energy_kwh=300.0, fs_specific_energy_kwh_per_kg=10.0)
    # 1000 + 100 + 1.5 x (100 trans + (30 + 50) fc + (20 + 40) mc + (30 + 20) ess + 30 fs) = 1580
    assert comp.vehicle_mass_kg(veh) == pytest.approx(1580.0, rel=1e-12)
    assert comp.vehicle_mass_kg(veh.replace(mass_override_kg=1234.0)) == 1234.0


def test_motor_map_blend_by_hand():
    # 41.25 kW is half-way between 7.5 and 75 kW: mean of the small curve and the large curve + 0.01
    veh = Vehicle(name="m", powertrain=Powertrain.BEV, mc_max_power_kw=41.25)
    _, eff = comp.mc_eff_map(veh)
    large = np.array([0.83, 0.85, 0.87, 0.89, 0.90, 0.91, 0.93, 0.94, 0.94, 0.93, 0.92]) + 0.01
    small = np.array([0.12, 0.16, 0.21, 0.29, 0.35, 0.42, 0.75, 0.92, 0.93, 0.93, 0.92])
    np.testing.assert_allclose(eff, 0.5 * (large + small), rtol=1e-12)
    big = Vehicle(name="m", powertrain=Powertrain.BEV, mc_max_power_kw=200.0)
    assert comp.mc_eff_map(big)[1].max() == pytest.approx(0.95, rel=1e-12)


def test_fc_default_map_per_type():
    veh = Vehicle(name="d", powertrain=Powertrain.CONV, fc_max_power_kw=100.0, fc_eff_type=FcType.DIESEL)
    _, eff = comp.fc_eff_map(veh)
    assert eff.max() == pytest.approx(0.42)  # design.md: diesel peak 0.42 at 20 % power
    kw, e = comp.fc_eff_curve(veh)
    assert kw[np.argmax(e)] == pytest.approx(20.0)


def test_check_vehicle_rules():
    bad = Vehicle(name="b", powertrain=Powertrain.BEV, fc_max_power_kw=50.0, mc_max_power_kw=0.0)
    rules = comp.check_vehicle(bad)
    assert any("fc_max_power_kw = 0" in r for r in rules)
    assert any("needs a motor" in r for r in rules)


def test_check_vehicle_division_guards():
    hev = DB[36] if 36 in DB else next(v for v in DB.values() if v.powertrain is Powertrain.HEV)
    assert comp.check_vehicle(hev) == []
    assert any("max_accel_buffer_speed_mps" in r for r in comp.check_vehicle(hev.replace(max_accel_buffer_speed_mps=0.0)))
    zero_eff = hev.replace(mc_eff_map=(0.0,) * 11)
    assert any("motor efficiencies must be > 0" in r for r in comp.check_vehicle(zero_eff))
    conv = DB[1]
    assert any("alt_eff" in r for r in comp.check_vehicle(conv.replace(alt_eff=0.0)))
