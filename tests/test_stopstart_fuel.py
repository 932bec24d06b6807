"""Engine stop/start and deceleration fuel cut-off (report section 3.5).

Two models (``Vehicle`` docstrings): FASTSim's micro-hybrid (``stop_start`` with a small motor and
battery, motor without propulsion), checked against FASTSim 2.1.5, and stop/start on the 12 V
battery (``stop_start_aux_battery``) for conventional vehicles without a traction battery, whose
saving is checked against a hand calculation from the cycle (idle and braking time), FASTSim's
idle fuel rate and FASTSim 2.1.5's own base fuel.
"""

import csv
import math
from pathlib import Path

import numpy as np
import pytest

import fastsim_panel as fp
from fastsim_panel.cycle import Cycle
from fastsim_panel.errors import InputError
from fastsim_panel.units import AIR_DENSITY_KG_PER_M3, GRAVITY_MPS2, S_PER_H
from fastsim_panel.vehicle import (
    FC_EFF_MAP_DEFAULT,
    FC_POWER_OUT_FRAC_DEFAULT,
    STOP_START_BATTERY_RTE,
    STOP_START_BATTERY_USABLE_KJ,
    vehicle_mass_kg,
)

DATA = Path(__file__).parent / "data"
COROLLA = "2016 TOYOTA Corolla 4cyl 2WD"


@pytest.fixture(scope="module")
def wb(bundled_workbook):
    return bundled_workbook


def _reference_fuel_kj(name: str, cycle: str) -> float:
    """Base (no stop/start) fuel of FASTSim 2.1.5 from the committed reference outputs [kJ]."""
    with open(DATA / "reference" / "fastsim_2_1_5_cycles.csv", newline="") as f:
        for row in csv.DictReader(f):
            if row["vehicle_name"] == name and row["cycle"] == cycle:
                return float(row["fuel_kwh"]) * S_PER_H
    raise KeyError((name, cycle))


def _engine_off_steps(veh, cyc) -> int:
    """Steps with no positive wheel demand on the target trace (standstill or braking), by hand.

    Wheel power over a step: m (v1^2 - v0^2) / (2 dt) + 1/2 rho Cd A vbar^3 + m g Crr vbar + wheel
    inertia; <= 0 means the engine is not needed (FASTSim's conventional car then idles at the aux
    load, its friction brakes absorbing the rest).
    """
    v = np.asarray(cyc.speed_mps, float)
    dt = np.diff(np.asarray(cyc.time_s, float))
    v0, v1 = v[:-1], v[1:]
    vbar = 0.5 * (v0 + v1)
    m = vehicle_mass_kg(veh)
    iw = 0.5 * veh.wheel_inertia_kg_m2 * veh.num_wheels / veh.wheel_radius_m ** 2
    p_w = ((m + iw) * (v1 ** 2 - v0 ** 2) / (2 * dt)
           + 0.5 * AIR_DENSITY_KG_PER_M3 * veh.drag_coef * veh.frontal_area_m2 * vbar ** 3
           + m * GRAVITY_MPS2 * veh.wheel_rr_coef * vbar)
    return int(np.sum(p_w <= 0.0))


def _idle_fuel_kw(veh) -> float:
    """FASTSim's idle fuel rate: the aux load over the map efficiency tabulated just below it
    (0.1 % output steps at low load)."""
    x = veh.aux_power_kw / veh.alt_eff / veh.fc_max_power_kw
    x_tab = math.floor(x * 1000.0) / 1000.0
    eff = np.interp(x_tab, FC_POWER_OUT_FRAC_DEFAULT, FC_EFF_MAP_DEFAULT[veh.fc_eff_type])
    return veh.aux_power_kw / veh.alt_eff / eff


def _saving_range(veh, cyc, base_fuel_kj) -> tuple[float, float]:
    """Fractional fuel saving expected from stop/start on the 12 V battery.

    gross = N_off x idle fuel rate (the fuel FASTSim's conventional car burns in those steps);
    recharge = N_off x aux / (battery round-trip eff x alternator eff) of shaft work, bought at
    the engine's marginal (Willans-line) efficiency, 0.30-0.45 for spark-ignition engines
    (Guzzella & Sciarretta, Vehicle Propulsion Systems, 3rd ed., sec. 2.3/3.2: e ~ 0.4).
    """
    n_off = _engine_off_steps(veh, cyc)
    gross = n_off * _idle_fuel_kw(veh)
    shaft = n_off * veh.aux_power_kw / (STOP_START_BATTERY_RTE * veh.alt_eff)
    return (gross - shaft / 0.30) / base_fuel_kj, (gross - shaft / 0.45) / base_fuel_kj


def _stop_start(veh):
    return veh.replace(stop_start=True, stop_start_aux_battery=True)


@pytest.mark.parametrize("cycle, lo_hi_check", [("udds", (0.04, 0.10)), ("hwfet", (0.0, 0.02))])
def test_saving_matches_idle_and_braking_time(wb, cycle, lo_hi_check):
    """UDDS: 258 s standstill and ~330 s braking of 1369 s; a saving of ~6-8.5 %, around the
    report's 5.4 % for a Corolla (FASTSim's micro-hybrid also carries ~150 kg of motor and
    battery with default masses, which this 12 V model does not) and Simmons et al.'s ~5 %.
    HWFET: 5 s standstill, little braking: ~1 %, i.e. ~0."""
    veh = wb.vehicles[COROLLA]
    cyc = fp.load_cycle(cycle)
    base_kj = _reference_fuel_kj(COROLLA, cycle)
    lo, hi = _saving_range(veh, cyc, base_kj)
    assert lo_hi_check[0] <= lo < hi <= lo_hi_check[1]  # the hand range itself is as described
    res = fp.simulate(_stop_start(veh), cyc)
    # charge balance: the aux energy still owed to the 12 V battery at the end (the last stop)
    # is bought as fuel at the Willans marginal efficiency 0.4
    owed_kj = res.summary["battery_kwh"] * S_PER_H / (STOP_START_BATTERY_RTE * veh.alt_eff * 0.4)
    saving = 1.0 - (res.summary["fuel_kwh"] * S_PER_H + owed_kj) / base_kj
    assert lo <= saving <= hi, (lo, saving, hi)
    assert res.summary["trace_miss_mps"] == 0.0  # restarts do not cost trace


def test_engine_off_at_every_stop_and_while_braking(wb):
    veh = _stop_start(wb.vehicles[COROLLA])
    udds = fp.load_cycle("udds")
    res = fp.simulate(veh, udds)
    v = res.cyc_speed_mps
    stopped = np.r_[False, (v[1:] == 0.0) & (v[:-1] == 0.0)]  # standing still the whole step
    assert np.all(res.fuel_kw[stopped] == 0.0)
    assert np.all(res.fuel_kw[1:][res.trans_in_kw[1:] <= 0.0] == 0.0)
    # the count of engine-off steps is the hand count of no-demand steps (+-2: wheel-inertia and
    # rounding at the zero crossing of the demand)
    assert np.sum(res.fuel_kw[1:] == 0.0) == pytest.approx(_engine_off_steps(veh, udds), abs=2)


def test_energy_balance_closes_with_the_12v_battery(wb):
    res = fp.simulate(_stop_start(wb.vehicles[COROLLA]), fp.load_cycle("udds"))
    eb = res.energy_balance()
    assert eb.sources_kwh == pytest.approx(eb.sinks_kwh, rel=1e-9)  # float round-off
    # UDDS ends stopped: the last stop's aux energy is still owed to the battery (> 0, small)
    assert 0.0 < res.summary["battery_kwh"] < 0.7 * 60 / S_PER_H


def test_long_stop_restarts_when_usable_energy_is_spent(wb):
    """A 20-minute stop: the battery carries the 0.7 kW aux load for usable / aux = 360 / 0.7 =
    514 s, then the engine restarts and idles (recharging at most 2 kW above the aux load)."""
    veh = _stop_start(wb.vehicles[COROLLA])
    n = 1200
    cyc = Cycle("stop", np.arange(n, dtype=float), np.zeros(n), np.zeros(n), np.zeros(n))
    res = fp.simulate(veh, cyc)
    first_on = int(np.argmax(res.fuel_kw[1:] > 0.0)) + 1
    assert first_on == pytest.approx(STOP_START_BATTERY_USABLE_KJ / veh.aux_power_kw, abs=1.0)


def test_stop_start_without_battery_idles_as_fastsim(wb):
    """FASTSim 2.1.5 ignores stop_start for a car without motor and battery (the reference rows of
    the Fiat Panda, Peugeot 3008, Renault Megane and Clio need that): unchanged unless
    stop_start_aux_battery is set."""
    veh = wb.vehicles["2021 Fiat Panda Mild Hybrid"]
    assert veh.stop_start and not veh.stop_start_aux_battery
    udds = fp.load_cycle("udds")
    res = fp.simulate(veh, udds)
    assert res.summary["fuel_kwh"] * S_PER_H == pytest.approx(_reference_fuel_kj(veh.name, "udds"), rel=5e-3)
    assert res.summary["fuel_kwh"] == fp.simulate(veh.replace(stop_start=False), udds).summary["fuel_kwh"]


def test_micro_hybrid_matches_fastsim_2_1_5(wb):
    """FASTSim's own stop/start (report 3.5): Corolla with a small motor and battery and
    stop_start; 0.5 %: the engine's reference tolerance."""
    base = wb.vehicles[COROLLA]
    with open(DATA / "stopstart" / "fastsim_2_1_5_micro_hybrid.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    for row in rows:
        veh = base.replace(stop_start=True, mc_max_power_kw=float(row["mc_max_kw"]),
                           ess_max_power_kw=float(row["ess_max_kw"]), ess_max_energy_kwh=float(row["ess_max_kwh"]))
        s = fp.simulate(veh, fp.load_cycle(row["cycle"])).summary
        assert s["fuel_kwh"] * S_PER_H == pytest.approx(float(row["fuel_kj"]), rel=5e-3)
        assert s["mpgge"] == pytest.approx(float(row["mpgge"]), rel=5e-3)
        assert s["soc_final"] == pytest.approx(float(row["soc_final"]), abs=5e-3)


@pytest.mark.parametrize("changes, msg", [
    (dict(stop_start=False, stop_start_aux_battery=True), "needs stop_start"),
    (dict(stop_start=True, stop_start_aux_battery=True, mc_max_power_kw=5.0, ess_max_power_kw=5.0,
          ess_max_energy_kwh=0.5), "without motor and battery"),
])
def test_inconsistent_inputs_rejected(wb, changes, msg):
    with pytest.raises(InputError, match=msg):
        fp.simulate(wb.vehicles[COROLLA].replace(**changes), fp.load_cycle("udds"))
