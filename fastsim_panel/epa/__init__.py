"""EPA certification test cars: import, the FTP-75 as EPA runs it, fleet validation.

Four modules, in the order data flows:

1. :mod:`~fastsim_panel.epa.testcars` -- **import** (:func:`read_test_cars`,
   :func:`build_fleet`): the EPA "Test Car List" (one row per certification test) becomes
   one base :class:`~fastsim_panel.vehicle.Vehicle` per tested configuration, built from
   the few public fields the list has -- road-load target coefficients A/B/C, equivalent
   test weight (ETW), rated power, fuel, transmission and drive -- with documented
   defaults for everything else, as the FASTSim Validation Report (section 4.2.2) builds
   its ~700 "partially vetted" vehicles.  The measured fuel economy of every usable test
   is kept beside each vehicle (harmonic mean of repeats).  Configurations that cannot
   make a vehicle are listed with the reason.
2. :mod:`~fastsim_panel.epa.ftp` -- **FTP-75** (:func:`run_ftp75`, :func:`ftp_weighted_fe`):
   cold-start UDDS (bag 1 = first 505 s, bag 2 = the rest), 10-minute key-off soak
   (engine off: no fuel, the engine cools; :func:`key_off_fuel_kw`), hot bag 3 (bag-1
   trace again), weighted 0.43 / 0.57 as 40 CFR 600.113 weights the cold and hot UDDS.
3. :mod:`~fastsim_panel.epa.corrections` -- EXTENDED physics' corrections: a cold start
   scaled to the engine's displacement with a fleet-fitted strength
   (:func:`engine_thermal_params`) plus a load-dependent, transmission-group engine-map
   correction (:func:`transmission_map`; :class:`TransModel` selects it or the
   Vehicle-level gear-count model ``trans_num_gears`` plus a residual), a displacement
   friction term (:func:`friction_vehicle`) and the SC03's AC COP, fitted on the ``fit``
   half of the fleet only (split by :mod:`~fastsim_panel.epa.family`: nameplate families
   with rebadged twins joined); EXTENDED also gives conventional vehicles the two-term road
   load that does the coast-down polynomial's tractive work on the UDDS and the HWFET
   (:func:`schedule_matched_drag_rr`, :func:`matched_road_load_vehicle`; nothing fitted).
4. :mod:`~fastsim_panel.epa.validate` -- **fleet validation** (:func:`validate_fleet`,
   :func:`summarize`): modelled vs measured per vehicle and procedure (FTP and its bags,
   HWFET, US06, the 20 degF "Cold CO" FTP, the SC03 as 40 CFR 1066.835 runs it -- preconditioning,
   10-minute key-off soak under the sun, hot-start SC03 (:func:`sc03_mpgge`) -- and, for
   battery-electric vehicles, plug-in hybrids (charge-sustaining) and fuel-cell vehicles, the
   tests the list has values for) with base physics (FASTSim-equivalent:
   warm, default maps), the thermal model with its bundled set, and extended physics,
   judged on the ``holdout`` half.  ``benchmarks/fleet_validation.py`` runs it all and
   writes the report.

Errors are fuel-consumption errors, as the report's Figure 36:
``error_pct = 100 * (FC_model - FC_measured) / FC_measured = 100 * (FE_measured / FE_model - 1)``.

References
----------
Gonder, J. et al., "FASTSim Validation Report", NREL/TP-5400-81097, 2021 (sections 3.2,
4.2.2, Figure 36).
U.S. EPA, "Data on Cars used for Testing Fuel Economy" (Test Car List), model year 2022.
40 CFR 600.113-12 (FTP weighting 0.43 / 0.57), 40 CFR 86.130/86.135 (FTP sequence,
10-minute hot soak, test-cell 20-30 degC), 40 CFR 86.230 / 1066.710 (20 degF FTP).
"""

from fastsim_panel.epa.corrections import (
    DEFAULT_COLD_DRIVETRAIN,
    DEFAULT_COLD_ENGINE_KW_PER_L,
    DEFAULT_COLD_START_STRENGTH,
    DEFAULT_FRICTION_KW_PER_L,
    DEFAULT_GROUP_RESIDUAL_MAPS,
    DEFAULT_HEV_COLD_DRIVETRAIN,
    DEFAULT_HEV_COLD_ENGINE_KW_PER_L,
    DEFAULT_MAPS,
    DEFAULT_RESIDUAL_MAPS,
    DEFAULT_SC03_AC_COP,
    DEFAULT_TC_SLIP,
    DEFAULT_TC_SLIP_GRID,
    DEFAULT_TRANS_MAPS,
    DEFAULT_TRANS_MODEL,
    DEFROST_BLOWER_KW,
    MAP_KNOTS_FRAC,
    MAP_PEAK_EFF_MAX,
    REFERENCE_DISPLACEMENT_L,
    REFERENCE_SPECIFIC_POWER_KW_PER_L,
    RESIDUAL_GROUPS,
    SC03_PRECONDITION_S,
    SC03_SOAK_S,
    TransModel,
    cold_ftp_conditions,
    engine_thermal_params,
    extended_vehicle,
    fit_cold_losses,
    fit_cold_model,
    fit_cold_start_strength,
    fit_hybrid_cold_losses,
    fit_sc03_ac_cop,
    fit_tc_slip,
    fit_transmission_maps,
    friction_vehicle,
    gear_count,
    map_features,
    map_group,
    map_groups,
    residual_group,
    sc03_cabin,
    sc03_conditions,
    sc03_mpgge,
    sc03_sequence,
    sc03_windows,
    transmission_map,
)
from fastsim_panel.epa.driveline import (
    LOCKUP_SPEED_MPS,
    TORQUE_CONVERTER_CODES,
    has_torque_converter,
    torque_converter_fuel_kw,
)
from fastsim_panel.epa.family import family_of, nameplate_key, split_of_family
from fastsim_panel.epa.ftp import (
    COLD_FTP_TEMP_C,
    FTP_BAG1_END_S,
    FTP_CELL_TEMP_C,
    FTP_COLD_WEIGHT,
    FTP_HOT_WEIGHT,
    FTP_SOAK_S,
    SC03_CELL_TEMP_C,
    SC03_SOLAR_W_PER_M2,
    ColdLosses,
    FtpResult,
    ProcedureCycles,
    ftp75_cold_terms,
    ftp75_cycle,
    ftp_bag_windows,
    ftp_from_trace,
    ftp_weighted_fe,
    ftp_weighted_fuel_per_mi,
    ftp_with_cold_losses,
    key_off_fuel_kw,
    key_off_trace,
    load_procedure_cycles,
    run_ftp75,
)
from fastsim_panel.epa.testcars import (
    BEV_AUX_KW,
    BEV_CHARGER_EFF,
    BEV_MOTOR_MAP_REF_KW,
    BEV_MPGE_RANGE,
    BUNDLED_TEST_CARS,
    DT_MISSING_PCT,
    EER_PLAUSIBLE_PCT,
    FCEV,
    FCEV_ESS_KWH,
    FCEV_FALLBACK_KW,
    FIT_SPEED_MAX_MPH,
    FRONTAL_AREA_M2_BY_CLASS,
    HEV_ESS_KWH,
    HEV_FC_FRAC_OF_RATED,
    HEV_MC_FRAC_OF_FC,
    KW_PER_HP,
    KWH_PER_GAL_DIESEL,
    KWH_PER_KG_H2,
    MARGINAL_WHEEL_EFF,
    MEASURED_VALUES,
    PHEV_ESS_KWH,
    PHEV_MAX_SOC,
    PHEV_MC_FRAC_OF_FC,
    PHEV_MIN_SOC,
    REJECTED_SHEET,
    TESTS_SHEET,
    TRANS_GROUPS,
    VARIABLE_MAP,
    EpaFleet,
    Procedure,
    absolute_motor_map,
    bev_vehicle,
    build_fleet,
    classify_powertrain,
    eer_corrected_fe,
    family_split,
    fcev_vehicle,
    kwh_per_100mi_suspect,
    nameplate_family,
    phev_architecture,
    phev_vehicle,
    read_fleet_workbook,
    read_test_cars,
    road_load_to_drag_rr,
    schedule_matched_drag_rr,
    schedule_tractive_energy_kwh_per_mi,
    tractive_share,
    trans_group,
    write_fleet_workbook,
)
from fastsim_panel.epa.validate import (
    BEV_PROCEDURES,
    DEFAULT_FCEV_FC_EFF_MULT,
    DEFAULT_MATCHED_ROAD_LOAD,
    HYBRID_POWERTRAINS,
    PROCEDURE_COLUMNS,
    Physics,
    charge_sustaining_vehicle,
    cold_start_penalty,
    fastsim_default_bev,
    fcev_extended,
    fit_fcev_fc_eff,
    fleet_points,
    matched_road_load_vehicle,
    per_nameplate,
    summarize,
    validate_fleet,
)

__all__ = [
    "DEFAULT_FCEV_FC_EFF_MULT", "absolute_motor_map", "fcev_extended", "fit_fcev_fc_eff",
    "FCEV", "FCEV_ESS_KWH", "FCEV_FALLBACK_KW", "HYBRID_POWERTRAINS", "KWH_PER_KG_H2", "PHEV_ESS_KWH",
    "PHEV_MAX_SOC", "PHEV_MC_FRAC_OF_FC", "PHEV_MIN_SOC", "SC03_PRECONDITION_S", "SC03_SOAK_S",
    "charge_sustaining_vehicle", "fcev_vehicle", "phev_architecture", "phev_vehicle", "sc03_cabin",
    "sc03_mpgge", "sc03_sequence", "sc03_windows",
    "DEFAULT_TC_SLIP", "DEFAULT_TC_SLIP_GRID", "LOCKUP_SPEED_MPS", "TORQUE_CONVERTER_CODES", "fit_tc_slip",
    "has_torque_converter", "torque_converter_fuel_kw", "ColdLosses", "DEFAULT_COLD_DRIVETRAIN", "DEFAULT_COLD_ENGINE_KW_PER_L", "DEFROST_BLOWER_KW",
    "cold_ftp_conditions", "fit_cold_losses", "fit_cold_model", "fit_hybrid_cold_losses",
    "DEFAULT_HEV_COLD_DRIVETRAIN", "DEFAULT_HEV_COLD_ENGINE_KW_PER_L", "ftp75_cold_terms", "ftp_with_cold_losses",
    "BEV_AUX_KW", "BEV_CHARGER_EFF", "BEV_MOTOR_MAP_REF_KW", "BEV_MPGE_RANGE", "BEV_PROCEDURES",
    "DEFAULT_FRICTION_KW_PER_L", "DEFAULT_SC03_AC_COP", "REFERENCE_SPECIFIC_POWER_KW_PER_L",
    "SC03_CELL_TEMP_C", "SC03_SOLAR_W_PER_M2", "bev_vehicle", "family_of", "family_split",
    "fastsim_default_bev", "fit_sc03_ac_cop", "friction_vehicle", "kwh_per_100mi_suspect",
    "nameplate_key", "sc03_conditions", "split_of_family",
    "BUNDLED_TEST_CARS", "COLD_FTP_TEMP_C", "DEFAULT_COLD_START_STRENGTH", "DEFAULT_GROUP_RESIDUAL_MAPS",
    "DEFAULT_MAPS", "DEFAULT_RESIDUAL_MAPS", "DEFAULT_TRANS_MAPS", "DEFAULT_TRANS_MODEL",
    "FIT_SPEED_MAX_MPH", "FRONTAL_AREA_M2_BY_CLASS", "FTP_BAG1_END_S", "FTP_CELL_TEMP_C",
    "FTP_COLD_WEIGHT", "FTP_HOT_WEIGHT", "FTP_SOAK_S", "HEV_ESS_KWH", "HEV_FC_FRAC_OF_RATED",
    "HEV_MC_FRAC_OF_FC", "KWH_PER_GAL_DIESEL", "KW_PER_HP", "MAP_KNOTS_FRAC", "MAP_PEAK_EFF_MAX",
    "PROCEDURE_COLUMNS", "REFERENCE_DISPLACEMENT_L", "REJECTED_SHEET", "RESIDUAL_GROUPS",
    "TESTS_SHEET", "TRANS_GROUPS", "VARIABLE_MAP",
    "EpaFleet", "FtpResult", "Physics", "Procedure", "ProcedureCycles", "TransModel",
    "build_fleet", "classify_powertrain", "cold_start_penalty", "engine_thermal_params",
    "extended_vehicle", "fit_cold_start_strength", "fit_transmission_maps", "fleet_points",
    "ftp75_cycle", "ftp_bag_windows", "ftp_from_trace", "ftp_weighted_fe", "ftp_weighted_fuel_per_mi", "gear_count",
    "key_off_fuel_kw", "key_off_trace", "load_procedure_cycles", "map_features", "map_group", "map_groups",
    "nameplate_family", "per_nameplate", "read_fleet_workbook", "read_test_cars",
    "residual_group", "road_load_to_drag_rr", "run_ftp75", "summarize", "trans_group",
    "transmission_map", "validate_fleet", "write_fleet_workbook",
    "DT_MISSING_PCT", "EER_PLAUSIBLE_PCT", "MARGINAL_WHEEL_EFF", "MEASURED_VALUES", "eer_corrected_fe",
    "schedule_tractive_energy_kwh_per_mi", "tractive_share",
    "DEFAULT_MATCHED_ROAD_LOAD", "matched_road_load_vehicle", "schedule_matched_drag_rr",
]
