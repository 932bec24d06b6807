"""Layout of the thermal state vector (float64, one per run, copied into the history each step).

Temperatures [degC]; the last entries are the HVAC outputs of the last step and cumulative
energy terms [kJ] for conservation checks:
``sum_i C_i (T_i - T_i0) = HEAT_SOURCES_KJ - HEAT_TO_AMB_KJ``.
"""

ENGINE_TEMP_C = 0  # engine lump (warm-up model) / coolant (network model)
OIL_TEMP_C = 1  # oil + block lump (network model); equals ENGINE_TEMP_C in the warm-up model
CATALYST_TEMP_C = 2
CABIN_TEMP_C = 3
BATTERY_TEMP_C = 4
MOTOR_TEMP_C = 5
HVAC_KW = 6  # HVAC auxiliary (electric / compressor) load of the last step [kW]
FC_EFF_FACTOR = 7  # engine efficiency factor of the last step [-]
HVAC_HEAT_KW = 8  # heat the HVAC delivered to the cabin in the last step [kW] (+ heat, - cool)
ENGINE_ON_REQUEST = 9  # PHEV / HEV: 1.0 when the cabin asks the engine for heat (report 3.3.3), else 0
HEAT_SOURCES_KJ = 10  # cumulative heat into the lumps from outside the network [kJ]
HEAT_TO_AMB_KJ = 11  # cumulative heat from the lumps to ambient [kJ]
N_STATE = 12

STATE_NAMES = (
    "engine_temp_c", "oil_temp_c", "catalyst_temp_c", "cabin_temp_c", "battery_temp_c",
    "motor_temp_c", "hvac_kw", "fc_eff_factor", "hvac_heat_kw", "engine_on_request",
    "heat_sources_kj", "heat_to_amb_kj",
)
