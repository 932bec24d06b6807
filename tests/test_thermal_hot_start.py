"""A hot start is a warm vehicle: battery and motor do not start at a cold ambient.

The dashboard's Thermal page compares a cold start (every lump soaked at the ambient) with a
hot start (``init_temp_c=None``, "fully warm").  A vehicle that was just driven or
preconditioned has its battery and motor warm, not at -7 degC; the stated warm temperature is
the cabin set-point (22 degC, report section 3.3.1.4) unless the ambient is warmer.
"""

from __future__ import annotations

import pytest

from fastsim_panel.conditions import Conditions
from fastsim_panel.thermal import initial_state
from fastsim_panel.thermal.layout import BATTERY_TEMP_C, CABIN_TEMP_C, ENGINE_TEMP_C, MOTOR_TEMP_C
from fastsim_panel.vehicle import Powertrain, Vehicle

BEV = Vehicle(name="bev", powertrain=Powertrain.BEV, mc_max_power_kw=100.0, ess_max_energy_kwh=50.0)
HEV = Vehicle(name="hev", powertrain=Powertrain.HEV, fc_max_power_kw=70.0, mc_max_power_kw=50.0,
              ess_max_energy_kwh=1.5)
SETPOINT_C = 22.0  # report section 3.3.1.4: the cabin set-point


@pytest.mark.parametrize("vehicle", [BEV, HEV], ids=["BEV", "HEV"])
def test_hot_start_battery_and_motor_are_warm_in_the_cold(vehicle):
    hot = initial_state(vehicle, Conditions(thermal=True, ambient_temp_c=-7.0))
    assert hot[BATTERY_TEMP_C] == SETPOINT_C and hot[MOTOR_TEMP_C] == SETPOINT_C
    assert hot[CABIN_TEMP_C] == SETPOINT_C
    cold = initial_state(vehicle, Conditions(thermal=True, ambient_temp_c=-7.0, init_temp_c=-7.0))
    assert cold[BATTERY_TEMP_C] == cold[MOTOR_TEMP_C] == -7.0  # a cold start stays soaked


def test_hot_start_in_the_heat_keeps_the_warmer_ambient():
    hot = initial_state(BEV, Conditions(thermal=True, ambient_temp_c=35.0))
    assert hot[BATTERY_TEMP_C] == hot[MOTOR_TEMP_C] == 35.0
    assert hot[ENGINE_TEMP_C] == 35.0  # a BEV has no engine: that lump stays at the ambient
