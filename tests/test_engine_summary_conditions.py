"""The run summary states the conditions it was run at (issue 4: ambient and initial temperatures)."""

from __future__ import annotations

import fastsim_csv as fc

from fastsim_panel.engine import simulate


def _fusion():
    return next(v for v in fc.db_vehicles().values() if v.name == "2012 Ford Fusion")


def test_base_run_states_warm_dyno_conditions():
    res = simulate(_fusion(), fc.load_cycle_csv("udds"))
    s = res.summary
    # base FASTSim: isothermal at the 22 degC dyno default, no initial temperature given
    assert s["thermal"] is False and s["ambient_temp_c"] == 22.0 and s["init_temp_c"] is None
    assert "engine_temp_init_c" not in s


def test_cold_start_summary_carries_ambient_initial_and_final_engine_temperature():
    res = simulate(_fusion(), fc.load_cycle_csv("udds"), thermal=True, ambient_temp_c=-7.0,
                   init_temp_c=-7.0)
    s = res.summary
    assert s["thermal"] is True and s["ambient_temp_c"] == -7.0 and s["init_temp_c"] == -7.0
    # one second after a soak at -7 degC the engine has gained at most a few kelvin
    assert -7.0 <= s["engine_temp_init_c"] < 0.0
    # a 23-minute UDDS warms the engine well above ambient (the FASTSim 2 thermal Fusion reaches
    # its thermostat range within the cycle; ours is slower, see tests/test_thermal_validation*)
    assert s["engine_temp_final_c"] > 40.0
