"""The SC03 air-conditioning test of the EPA fleet validation, as 40 CFR 1066.835 runs it.

Subset: tests/data/epa/tstcar_subset.csv (see its SOURCE.txt): SC03 tests of three conventional
and hybrid configurations (Chevrolet Colorado ZR2, Lexus RC F, Lexus ES 300h) and of the plug-in
hybrid (Audi A7 TFSIe).  Expected values come from the subset's rows (read with pandas), from the
cycle's definition and from physical direction (a soak in the sun heats a cabin; an engine warmed
by a preconditioning drive uses less fuel than one soaked at the cell temperature).
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from fastsim_panel import epa, units
from fastsim_panel.cycle import load_cycle
from fastsim_panel.engine import simulate

SUBSET = Path(__file__).parent / "data" / "epa" / "tstcar_subset.csv"
PHEV_MODEL = "A7 55 TFSIe quattro"  # the subset's plug-in hybrid (tests/data/epa/SOURCE.txt)


@pytest.fixture(scope="module")
def fleet():
    # every part of the subset, the list's values as they are (no EER correction): the tests
    # compare with its rows
    return epa.build_fleet(epa.read_test_cars(SUBSET), eer_correction=False)


def _phev(fleet):
    i = int(fleet.tests.index[fleet.tests.model == PHEV_MODEL][0])
    return fleet.vehicles[i], fleet.tests.loc[i], i


def test_sc03_cycle_bundled():
    cyc = load_cycle("sc03")
    # EPA: 596 s of driving, 3.6 mi, top speed 54.8 mph (40 CFR 86 App. I)
    assert cyc.time_s[-1] == pytest.approx(600.0)
    assert cyc.dist_m / units.M_PER_MI == pytest.approx(3.58, abs=0.03)
    assert cyc.speed_mps.max() / units.MPS_PER_MPH == pytest.approx(54.8, abs=0.1)


def test_sc03_measured_kept_unless_left_out(fleet):
    plain = epa.build_fleet(epa.read_test_cars(SUBSET), exclude=["sc03"])
    assert "meas_sc03" not in plain.tests.columns or plain.tests.meas_sc03.isna().all()
    have = fleet.tests[fleet.tests.meas_sc03.notna()]
    assert sorted(have.model) == ["A7 55 TFSIe quattro", "COLORADO ZR2 4WD", "ES 300h", "RC F"]
    # harmonic mean of the SC03 rows of the Colorado (its csv rows, independent of the import)
    df = epa.read_test_cars(SUBSET)
    col = have[have.model == "COLORADO ZR2 4WD"].iloc[0]
    sc = df[df.csv_row.isin([int(x) for x in col.csv_rows.split(",")]) & (df.category == "SC03")].fe_mpg
    to_gge = 33.7 / 37.657 if col.fuel_kind == "diesel" else 1.0  # per gallon of diesel -> per gge
    assert col.meas_sc03 == pytest.approx(to_gge * len(sc) / (1.0 / sc).sum(), rel=1e-3)


def test_sc03_ac_costs_fuel(fleet):
    # The AC on a 35 degC, 850 W/m2 SC03 costs fuel: the FASTSim Validation Report's 2011 Ford
    # Fusion gives 26.0 mpg without and 19.6 mpg with AC (a 25 % fuel increase).  The model must
    # go the same direction with an AC share of 5-40 % of the fuel on every SC03 vehicle.
    cycles = epa.ftp.load_procedure_cycles()
    for veh, row in zip(fleet.vehicles, fleet.tests.itertuples(), strict=True):
        if not math.isfinite(row.meas_sc03) or row.powertrain != "Conv":
            continue
        p = epa.cold_start.engine_thermal_params(veh, row.displacement_l, epa.fitted.DEFAULT_COLD_START_STRENGTH)
        on = epa.sc03.sc03_mpgge(veh, cycles, None, p, ac=True)[0]
        off = epa.sc03.sc03_mpgge(veh, cycles, None, p, ac=False)[0]
        assert 0.05 < 1.0 - on / off < 0.40, (row.name, on, off)
        # a lower COP costs more fuel
        worse = epa.sc03.sc03_mpgge(veh, cycles, None, p, ac=True, ac_cop=1.0)[0]
        assert worse < on


def test_sc03_rows_in_validation(fleet):
    rows, fitted = epa.validate_fleet(fleet.vehicles, fleet.tests, progress=False)
    sc = rows[rows.procedure.isin(["sc03", "sc03_no_ac"])]
    assert set(sc.physics) == {"base", "thermal", "extended"}
    assert sc[sc.physics == "base"].procedure.unique().tolist() == ["sc03"]  # FASTSim has no AC
    w = sc[sc.physics == "extended"].pivot_table(index="name", columns="procedure", values="modelled_mpgge")
    assert len(w) == 4 and (w["sc03"] < w["sc03_no_ac"]).all()  # the four SC03 configurations, AC costs fuel
    assert fitted["sc03_ac_cop"] == epa.fitted.DEFAULT_SC03_AC_COP and fitted["friction_kw_per_l"] == epa.fitted.DEFAULT_FRICTION_KW_PER_L


def test_sc03_sequence_windows():
    cycles = epa.ftp.load_procedure_cycles()
    seq = epa.sc03.sc03_sequence(cycles)
    soak, test = epa.sc03.sc03_windows(seq.time_s)
    # 600 s key-off soak standing still, then the whole SC03 (its 600 s, 3.58 mi)
    assert soak.sum() == 600 and np.all(seq.speed_mps[soak] == 0.0)
    assert test.sum() == len(cycles.sc03.time_s) - 1
    d = np.cumsum(np.r_[0.0, np.diff(seq.time_s) * 0.5 * (seq.speed_mps[1:] + seq.speed_mps[:-1])])
    assert (d[-1] - d[np.argmax(test) - 1]) / units.M_PER_MI == pytest.approx(3.58, abs=0.03)


def test_soak_heats_the_cabin_and_the_ac_then_works_harder(fleet):
    veh, row, _ = _phev(fleet)
    veh = epa.validate.charge_sustaining_vehicle(veh)
    p = epa.cold_start.engine_thermal_params(veh, row.displacement_l, epa.fitted.DEFAULT_COLD_START_STRENGTH)
    seq = epa.sc03.sc03_sequence()
    soak, test = epa.sc03.sc03_windows(seq.time_s)
    cab, ac_kw = epa.sc03.sc03_cabin(veh, p, seq.speed_mps, seq.time_s, ac=True)
    assert cab[0] == pytest.approx(35.0)  # soaked in the 35 degC cell
    i0, i1 = int(np.argmax(soak)) - 1, int(np.flatnonzero(soak)[-1])
    assert np.all(ac_kw[soak] == 0.0)  # AC off with the key
    # the sun heats the closed cabin during the soak, monotonically, but not beyond the
    # steady state of sun against conduction at rest (sky radiation only cools)
    assert np.all(np.diff(cab[i0:i1 + 1]) > 0.0) and cab[i1] > cab[i0] + 1.0
    t_ss = 35.0 + 850.0 * p.cab_solar_area_m2 / p.cab_htc_amb_w_per_k
    assert cab[i1] < t_ss
    # the AC's first SC03 seconds work against the hotter cabin
    assert ac_kw[i1 + 1] > ac_kw[i0]


def test_preconditioned_engine_uses_less_fuel_than_one_soaked_at_35c(fleet):
    # conventional vehicle of the subset with an SC03 (Chevrolet Colorado ZR2)
    i = int(fleet.tests.index[(fleet.tests.powertrain == "Conv") & np.isfinite(fleet.tests.meas_sc03)][0])
    veh, row = fleet.vehicles[i], fleet.tests.loc[i]
    p = epa.cold_start.engine_thermal_params(veh, row.displacement_l, epa.fitted.DEFAULT_COLD_START_STRENGTH)
    seq_mpg = epa.sc03.sc03_mpgge(veh, None, None, p, ac=False)[0]
    cold = simulate(veh, load_cycle("sc03"), thermal=True, ambient_temp_c=35.0, init_temp_c=35.0,
                    solar_w_per_m2=850.0, thermal_params=dataclasses.replace(p, hvac_enabled=0.0)).summary["mpgge"]
    warm = simulate(veh, load_cycle("sc03")).summary["mpgge"]
    assert cold < seq_mpg
    # 10 minutes key-off cool a warm engine only a little: within 3 % of the fully warm run
    assert seq_mpg == pytest.approx(warm, rel=0.03)
