"""Thermal parameter sets defined in a vehicle workbook's ``Thermal`` sheet.

The workbook layer (:mod:`fastsim_panel.workbook`) reads the sheet as a raw table and checks that
every vehicle's ``thermal_param_set`` names one of its rows or a bundled set; this module gives
the rows their meaning and makes them the sets that workbook's vehicles run with.

Rules (:func:`use_workbook_sets`):

* a row identical to the bundled set of the same name changes nothing;
* a row with a new name is registered under that name (:func:`~.params.register_param_set`);
* a row that redefines a bundled set (e.g. the user edited ``car_si``), or a name another workbook
  already registered with other values, is registered under ``"<name>@<digest>"`` (the first 8 hex
  digits of a SHA-256 of its values), so that neither the bundled set nor other workbooks'
  vehicles change;
* every vehicle whose set (its ``thermal_param_set``, or the class default when empty) is
  defined by the sheet gets that registered name in ``thermal_param_set``.

``Conditions.thermal_params`` still overrides all of this per run.  The registry lives in the
process: a distributed run whose workers are other processes should pass the
:class:`~.params.ThermalParams` itself as ``thermal_params``.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json

from fastsim_panel.errors import InputError, Problem
from fastsim_panel.thermal import params as _params
from fastsim_panel.thermal.params import ThermalParams, default_set_name, param_set_from_mapping

#: Sheet name of the workbook's thermal parameter sets (same as ``workbook.THERMAL_SHEET``).
THERMAL_SHEET = "Thermal"


def _digest(p: ThermalParams) -> str:
    values = {k: v for k, v in dataclasses.asdict(p).items() if k != "name"}
    return hashlib.sha256(json.dumps(values, sort_keys=True).encode()).hexdigest()[:8]


def _same_values(a: ThermalParams, b: ThermalParams) -> bool:
    return dataclasses.replace(a, name=b.name) == b


def workbook_param_sets(workbook) -> dict[str, ThermalParams]:
    """The sets of a workbook's ``Thermal`` sheet, by the name written in the sheet.

    Parameters
    ----------
    workbook : fastsim_panel.workbook.VehicleWorkbook

    Raises
    ------
    InputError
        One problem per bad entry (file, sheet, row, column); duplicate names with the cells.
    """
    file = str(workbook.path)
    problems: list[Problem] = []
    sets: dict[str, ThermalParams] = {}
    first_row: dict[str, int] = {}
    for row in workbook.thermal_table():
        try:
            p = param_set_from_mapping(row.values, file=file, sheet=THERMAL_SHEET, row=row.row)
        except InputError as exc:
            problems.extend(exc.problems)
            continue
        if p.name in sets:
            problems.append(Problem(f"thermal set '{p.name}' is defined twice (also in row {first_row[p.name]})",
                                    file=file, sheet=THERMAL_SHEET, cell=row.cells.get("name"), column="name"))
            continue
        sets[p.name] = p
        first_row[p.name] = row.row
    if problems:
        raise InputError(problems)
    return sets


def use_workbook_sets(workbook):
    """Register a workbook's thermal sets and point its vehicles at them (rules in the module docstring).

    Parameters
    ----------
    workbook : fastsim_panel.workbook.VehicleWorkbook
        As read by :func:`fastsim_panel.workbook.load_workbook` (not modified).

    Returns
    -------
    VehicleWorkbook
        A copy whose vehicles' ``thermal_param_set`` names the registered sets; the same object
        when the sheet changes nothing.
    """
    bundled = _params._bundled_sets()
    effective: dict[str, str] = {}
    for name, p in workbook_param_sets(workbook).items():
        if name in bundled and _same_values(p, bundled[name]):
            continue
        taken = _params._REGISTERED.get(name)
        if name not in bundled and (taken is None or _same_values(p, taken)):
            reg_name = name
        else:
            reg_name = f"{name}@{_digest(p)}"
        _params._REGISTERED[reg_name] = dataclasses.replace(p, name=reg_name)
        effective[name] = reg_name
    if not effective:
        return workbook
    vehicles = {}
    for key, veh in workbook.vehicles.items():
        own = veh.thermal_param_set or default_set_name(veh.powertrain, veh.fc_eff_type)
        new = effective.get(own)
        vehicles[key] = veh if new is None or new == veh.thermal_param_set else veh.replace(thermal_param_set=new)
    return dataclasses.replace(workbook, vehicles=vehicles)
