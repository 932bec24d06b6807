"""The bundled workbook's vehicles through the engine reproduce FASTSim 2.1.5 (integration).

The workbook loader and the test CSV helper must give identical Vehicle objects, and the
bundled fleet on UDDS / HWFET / US06 must match the FASTSim 2.1.5 reference table
(tests/data/reference, SOURCE.txt there) as the CSV-loaded vehicles do.
"""

from __future__ import annotations

import dataclasses

import fastsim_csv as fc
import pytest

from fastsim_panel.engine import simulate_many


@pytest.fixture(scope="module")
def wb_vehicles(bundled_workbook):
    """The bundled workbook's FASTSim database vehicles (it then adds two calibrated vehicles,
    which FASTSim 2.1.5 never ran)."""
    names = {v.name for v in fc.db_vehicles().values()}
    return {n: v for n, v in bundled_workbook.vehicles.items() if n in names}


def test_workbook_vehicles_equal_csv_vehicles(wb_vehicles):
    csv_by_name = {v.name: v for v in fc.db_vehicles().values()}
    assert set(wb_vehicles) == set(csv_by_name)
    for name, veh in wb_vehicles.items():
        for f in dataclasses.fields(veh):
            if f.name == "validation":
                continue
            a, b = getattr(veh, f.name), getattr(csv_by_name[name], f.name)
            if isinstance(a, float):
                assert a == pytest.approx(b, rel=1e-12), (name, f.name)  # same cell text, same float
            else:
                assert a == b, (name, f.name)


def test_workbook_fleet_matches_fastsim(wb_vehicles):
    ref = {(r["vehicle_name"], r["cycle"]): r for r in fc.reference_rows()
           if r["vehicle_source"].startswith("FASTSim_py_veh_db.csv#")}
    cycles = [fc.load_cycle_csv(n) for n in ("udds", "hwfet", "us06")]
    res = simulate_many(list(wb_vehicles.values()), cycles, traces=False)
    assert len(res) == 210
    for r in res:
        row = ref[(r.vehicle.name, r.cycle.name)]
        key = "kwh_per_mi" if row["powertrain"] in ("BEV", "PHEV") else "mpgge"
        # 0.5 %: the brief's criterion; the worst row measured is 0.072 % (see test_engine_reference)
        assert r.summary[key] == pytest.approx(row[key], rel=5e-3), (r.vehicle.name, r.cycle.name)
