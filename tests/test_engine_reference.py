"""The engine against FASTSim 2.1.5's own outputs (tests/data/reference, SOURCE.txt there).

Expected numbers come from the real FASTSim 2.1.5 package (Rust core), never from
this code.  Our engine uses exact unit definitions (1609.344 m/mi, 0.44704 m/s per
mph) where FASTSim rounds (1609.00, 1/2.2369): distance in miles, hence mpgge and
kWh/mi, is 0.021 % lower on every row.  The largest deviation measured is 0.072 %
(Hero Splendor scooter on US06, which misses the trace: the Newton speed solve and
the rounding above compound).  Before the engine-on speed threshold got its unit-
rounding tolerance (kernel ``_SPEED_THRESHOLD_REL_TOL``), HEVs with mph_fc_on = 1
deviated by 0.29 %: FASTSim's cycles are stored as mph / 2.2369, so a "1.0 mph"
point is 1.000016 exact mph and flipped the all-electric decision.
"""

from __future__ import annotations

import math
from pathlib import Path

import fastsim_csv as fc
import numpy as np
import pandas as pd
import pytest

from fastsim_panel.engine import simulate, simulate_many

TRACE_DIR = Path(__file__).parent / "data" / "reference" / "traces"

#: rows allowed beyond 2 %, with the physical / control reason (none at present)
EXPLAINED_BEYOND_2PCT: dict[tuple[str, str], str] = {}


@pytest.fixture(scope="module")
def table():
    rows = fc.reference_rows()
    cycles = {n: fc.load_cycle_csv(n) for n in ("udds", "hwfet", "us06")}
    vehs = [fc.vehicle_for_source(r["vehicle_source"]) for r in rows]
    res = simulate_many(vehs, [cycles[r["cycle"]] for r in rows], traces=False, pairwise=True)
    return rows, res


def _rel_err_pct(mine, ref):
    if ref is None or ref == 0:
        return 0.0 if (mine is None or abs(mine) < 1e-12) else math.inf
    if mine is None:
        return math.inf
    return (mine - ref) / ref * 100.0


def _metric(row, summary):
    """The figure of merit of a row: kWh/mi for plug-ins, else mpgge; PHEVs also mpgge when fuel was used."""
    errs = []
    if row["powertrain"] in ("BEV", "PHEV"):
        errs.append(_rel_err_pct(summary["kwh_per_mi"], row["kwh_per_mi"]))
    if row["mpgge"] is not None or (summary["mpgge"] is not None and row["powertrain"] != "BEV"):
        errs.append(_rel_err_pct(summary["mpgge"], row["mpgge"]))
    return max(abs(e) for e in errs)


def test_reference_table_accuracy(table):
    rows, res = table
    errs = [_metric(r, s.summary) for r, s in zip(rows, res, strict=True)]
    n = len(errs)
    assert n == 297  # 99 vehicles x 3 cycles
    within = sum(e <= 0.5 for e in errs)
    # brief: >= 95 % of rows within 0.5 % (all powertrains); measured 297 / 297
    assert within / n >= 0.95, f"only {within}/{n} rows within 0.5 %"
    beyond = {(r["vehicle_source"], r["cycle"]): e for r, e in zip(rows, errs, strict=True) if e > 2.0}
    unexplained = set(beyond) - set(EXPLAINED_BEYOND_2PCT)
    assert not unexplained, f"rows beyond 2 % without a stated reason: {sorted(unexplained)}"


@pytest.mark.parametrize("powertrain", ["Conv", "HEV", "PHEV", "BEV"])
def test_reference_table_per_powertrain(table, powertrain):
    rows, res = table
    errs = [_metric(r, s.summary) for r, s in zip(rows, res, strict=True) if r["powertrain"] == powertrain]
    assert errs
    # the same physics must give the same answer: every row within 0.1 % (0.021 % from FASTSim's
    # 1609.00 m/mi plus trace-miss solver noise; worst measured 0.072 %, see the module docstring)
    assert max(errs) <= 0.1, f"{powertrain}: worst {max(errs):.3f} %"


def test_reference_distance_soc_and_trace_miss(table):
    rows, res = table
    for r, s in zip(rows, res, strict=True):
        sm = s.summary
        # distance in miles differs by FASTSim's 1609.00 m/mi (0.021 %) plus trace-miss solver noise
        assert sm["dist_mi"] == pytest.approx(r["dist_mi"], rel=5e-4), r["vehicle_name"]
        # trace miss: same Newton solve on the same power limit; 0.02 m/s covers the unit rounding
        assert sm["trace_miss_mps"] == pytest.approx(r["max_speed_shortfall_mps"], abs=0.02), r["vehicle_name"]
        if r["powertrain"] in ("HEV", "PHEV", "BEV"):
            # SOC is a battery energy balance; 2e-3 of SOC is < 0.3 % of the window of any vehicle here
            assert sm["soc_init"] == pytest.approx(r["soc_init"], abs=2e-3), r["vehicle_name"]
            assert sm["soc_final"] == pytest.approx(r["soc_final"], abs=2e-3), r["vehicle_name"]
        if r["powertrain"] in ("BEV", "PHEV"):
            assert sm["battery_kwh"] == pytest.approx(r["ess_chem_kwh"], rel=5e-3, abs=1e-6)


TRACES = {
    "f2_conv_2012_Ford_Fusion_udds.csv": "vehdb/2012_Ford_Fusion.csv",
    "f2_hev_2016_Toyota_Prius_Two_udds.csv": "vehdb/2016_TOYOTA_Prius_Two.csv",
    "f2_phev_2016_Chevrolet_Volt_udds.csv": "FASTSim_py_veh_db.csv#13",
    "f2_bev_2022_Renault_Zoe_ZE50_R135_udds.csv": "vehdb/2022_Renault_Zoe_ZE50_R135.csv",
    "f2_fcev_Toyota_Mirai_udds.csv": "FASTSim_py_veh_db.csv#24",
}
TRACE_COLUMNS = [  # reference column -> SimResult attribute
    ("ach_speed_mps", "speed_mps"), ("dist_m", "dist_m"), ("fuel_power_kw", "fuel_kw"),
    ("fc_out_kw", "fc_out_kw"), ("fc_on", "fc_on"), ("ess_out_elec_kw", "ess_kw"), ("soc", "soc"),
    ("mc_mech_out_kw", "mc_out_kw"), ("aux_kw", "aux_kw"), ("tractive_kw", "tractive_kw"),
    ("drag_kw", "drag_kw"), ("rr_kw", "rolling_kw"), ("accel_kw", "inertial_kw"),
    ("ascent_kw", "ascent_kw"), ("brake_kw", "brake_kw"),
]


@pytest.mark.parametrize("trace_file", sorted(TRACES))
def test_reference_traces_udds(trace_file):
    ref = pd.read_csv(TRACE_DIR / trace_file)
    res = simulate(fc.vehicle_for_source(TRACES[trace_file]), fc.load_cycle_csv("udds"))
    assert len(res.speed_mps) == len(ref)
    for ref_col, attr in TRACE_COLUMNS:
        x = ref[ref_col].to_numpy()
        y = getattr(res, attr)
        # the reference file holds 6 significant digits: 1e-4 relative + 2e-3 absolute (kW, m/s,
        # SOC) covers that rounding; distance accumulates 0.05 m of rounding over 1369 steps
        atol = 0.1 if ref_col == "dist_m" else 2e-3
        if trace_file.startswith("f2_hev") and ref_col.endswith("_kw"):
            # the charge-balanced start SOC agrees to 1e-8 but the hybrid controller carries the
            # difference into a few steps: measured up to 0.01 kW on 5 of 1370 steps
            atol = 0.02
        np.testing.assert_allclose(y, x, rtol=1e-4, atol=atol, err_msg=f"{trace_file}: {ref_col}")
    # energy over the cycle (sum of per-second power = kJ) within 0.5 % (the table's criterion)
    assert np.sum(res.fuel_kw) == pytest.approx(np.sum(ref["fuel_power_kw"]), rel=5e-3, abs=1e-6)
    assert np.sum(res.ess_kw) == pytest.approx(np.sum(ref["ess_out_elec_kw"]), rel=5e-3, abs=0.5)
    # SOC trace within 0.002 everywhere (battery energy balance; < 1 % of any SOC window here)
    np.testing.assert_allclose(res.soc, ref["soc"].to_numpy(), atol=2e-3)
