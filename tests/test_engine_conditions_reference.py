"""Run conditions against FASTSim 2.1.5 itself with the equivalent modified inputs.

tests/data/reference/fastsim_2_1_5_conditions.csv (SOURCE.txt there): FASTSim 2.1.5 run
with cycle grade 0.02, vehicle mass + 200 kg, air density 1.0 kg/m3 and rolling
resistance x 1.2 -- the physics our ``grade``, ``added_mass_kg``,
``air_density_kg_per_m3`` and ``rolling_resistance_factor`` conditions must reproduce.
"""

from __future__ import annotations

import csv
from pathlib import Path

import fastsim_csv as fc
import pytest

from fastsim_panel.engine import simulate_many

REF = Path(__file__).parent / "data" / "reference" / "fastsim_2_1_5_conditions.csv"
CASES = {"base": {}, "grade_0.02": {"grade": 0.02}, "added_mass_200": {"added_mass_kg": 200.0},
         "air_density_1.0": {"air_density_kg_per_m3": 1.0}, "rrf_1.2": {"rolling_resistance_factor": 1.2}}


def _rows():
    with open(REF, newline="", encoding="utf-8") as f:
        return list(csv.DictReader(f))


def test_conditions_match_fastsim_modified_inputs():
    rows = _rows()
    cycles = {n: fc.load_cycle_csv(n) for n in ("udds", "hwfet")}
    vehs = [fc.vehicle_for_source(r["vehicle_source"]) for r in rows]
    res = simulate_many(vehs, [cycles[r["cycle"]] for r in rows], pairwise=True, traces=False,
                        conditions=[CASES[r["case"]] for r in rows])
    assert len(res) == 30
    for r, s in zip(rows, res, strict=True):
        assert s.summary["mass_kg"] == pytest.approx(float(r["veh_kg"]), rel=1e-9)
        if r["mpgge"]:
            # 0.05 %: FASTSim's 1609.00 m/mi (0.021 %) with margin for the HEV controller (worst measured 0.0216 %)
            assert s.summary["mpgge"] == pytest.approx(float(r["mpgge"]), rel=5e-4), (r["vehicle_source"], r["case"])
        else:
            assert s.summary["kwh_per_mi"] == pytest.approx(float(r["battery_kwh_per_mi"]), rel=5e-4), r["case"]
        # battery chemical energy (HEVs: the charge-balance residual) within 0.1 % of the fuel energy
        assert s.summary["battery_kwh"] == pytest.approx(
            float(r["ess_chem_kwh"]), abs=1e-3 * max(float(r["fuel_kwh"]), abs(float(r["ess_chem_kwh"])))), r["case"]
