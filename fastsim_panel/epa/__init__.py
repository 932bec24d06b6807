"""EPA certification test cars: import, the FTP-75 as EPA runs it, fleet validation.

The public API is what the CLI, the dashboard and the fleet guide use::

    from fastsim_panel import epa

    fleet = epa.build_fleet(epa.read_test_cars(None))          # every powertrain and procedure
    epa.write_fleet_workbook(fleet, "fleet.xlsx")
    rows, fitted = epa.validate_fleet(fleet.vehicles, fleet.tests)
    epa.summarize(rows)

The modules, in the order data flows:

* :mod:`~fastsim_panel.epa.testlist` -- reading the EPA "Test Car List" (:func:`read_test_cars`).
* :mod:`~fastsim_panel.epa.base_vehicles`, :mod:`~fastsim_panel.epa.road_load` -- one base
  :class:`~fastsim_panel.vehicle.Vehicle` from the few public fields of a tested configuration
  (road-load A/B/C, equivalent test weight, rated power, fuel, transmission, drive) with
  documented defaults for the rest, as the FASTSim Validation Report (section 4.2.2) builds its
  ~700 "partially vetted" vehicles.
* :mod:`~fastsim_panel.epa.drive_quality` -- each test's value corrected to its schedule by its
  SAE J2951 drive-quality rating (:data:`MEASURED_VALUES`).
* :mod:`~fastsim_panel.epa.fleet`, :mod:`~fastsim_panel.epa.fleet_workbook` -- the fleet
  (:func:`build_fleet`, :data:`FLEET_PARTS`) and its workbook.
* :mod:`~fastsim_panel.epa.ftp` -- the FTP-75 as EPA runs it: cold-start UDDS, 10-minute
  key-off soak, hot bag 3, weighted 0.43 / 0.57 (40 CFR 600.113).
* EXTENDED physics' corrections: :mod:`~fastsim_panel.epa.trans_model` and
  :mod:`~fastsim_panel.epa.engine_map` (transmission-dependent engine map, displacement
  friction), :mod:`~fastsim_panel.epa.driveline` (torque-converter slip),
  :mod:`~fastsim_panel.epa.cold_start` (cold start sized to the engine, cold losses),
  :mod:`~fastsim_panel.epa.sc03` (the SC03 as 40 CFR 1066.835 runs it); their fitted values are
  package data read by :mod:`~fastsim_panel.epa.fitted`, fitted on the ``fit`` half of the fleet
  only (split by :mod:`~fastsim_panel.epa.family`: nameplate families with rebadged twins joined).
* :mod:`~fastsim_panel.epa.validate` -- fleet validation (:func:`validate_fleet`,
  :func:`summarize`): modelled vs measured per vehicle and procedure with base physics
  (FASTSim-equivalent: warm, default maps), the thermal model and extended physics, judged on
  the ``holdout`` half.  ``benchmarks/fleet_validation.py`` runs it all and writes the report.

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

from fastsim_panel.epa import (  # noqa: F401  (the submodules, as attributes of the package)
    base_vehicles,
    cold_start,
    drive_quality,
    driveline,
    engine_map,
    family,
    fitted,
    fleet,
    fleet_workbook,
    ftp,
    road_load,
    sc03,
    testlist,
    trans_model,
    validate,
)
from fastsim_panel.epa.base_vehicles import trans_group
from fastsim_panel.epa.drive_quality import MEASURED_VALUES
from fastsim_panel.epa.fitted import FITTED, FittedCorrections, load_fitted_corrections
from fastsim_panel.epa.fleet import FLEET_PARTS, EpaFleet, build_fleet
from fastsim_panel.epa.fleet_workbook import read_fleet_workbook, write_fleet_workbook
from fastsim_panel.epa.ftp import (
    COLD_FTP_TEMP_C,
    FTP_CELL_TEMP_C,
    ColdLosses,
    FtpResult,
    ftp_weighted_fe,
    run_ftp75,
)
from fastsim_panel.epa.testlist import read_test_cars
from fastsim_panel.epa.trans_model import DEFAULT_TRANS_MODEL, TransModel
from fastsim_panel.epa.validate import (
    PROCEDURE_COLUMNS,
    Physics,
    cold_start_penalty,
    fleet_points,
    per_nameplate,
    summarize,
    validate_fleet,
)

__all__ = [
    "read_test_cars", "build_fleet", "EpaFleet", "FLEET_PARTS", "MEASURED_VALUES", "trans_group",
    "write_fleet_workbook", "read_fleet_workbook",
    "validate_fleet", "Physics", "PROCEDURE_COLUMNS", "TransModel", "DEFAULT_TRANS_MODEL",
    "summarize", "cold_start_penalty", "per_nameplate", "fleet_points",
    "run_ftp75", "ftp_weighted_fe", "FtpResult", "ColdLosses", "FTP_CELL_TEMP_C", "COLD_FTP_TEMP_C",
    "FITTED", "FittedCorrections", "load_fitted_corrections",
]
