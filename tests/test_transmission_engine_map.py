"""Transmission-dependent engine efficiency (report section 3.2, Figure 17).

The report: "engine efficiency is improved for moderate and high power levels, although the engine
efficiency is similar during operation points at roughly 20% of engine output power".  Figure 17's
curves are not given as numbers; the model's magnitude is the documented 2 %/gear relative change
from 40 % output up (``vehicle.TRANS_EFF_GAIN_PER_GEAR``, from the EPA-fleet fit).  Expected values
below are hand calculations of that definition and of steady-state fuel = output / efficiency.
"""

import numpy as np
import openpyxl
import pytest

import fastsim_panel as fp
from fastsim_panel.cycle import Cycle
from fastsim_panel.errors import InputError
from fastsim_panel.units import MPS_PER_MPH
from fastsim_panel.vehicle import fc_eff_curve, transmission_eff_multiplier
from fastsim_panel.workbook import load_workbook, write_workbook


@pytest.fixture(scope="module")
def corolla(bundled_workbook):
    return bundled_workbook.vehicles["2016 TOYOTA Corolla 4cyl 2WD"]


def _steady(speed_mph: float, grade: float, n: int = 300) -> Cycle:
    t = np.arange(n, dtype=float)
    return Cycle(f"steady {speed_mph} mph, grade {grade}", t, np.full(n, speed_mph * MPS_PER_MPH),
                 np.full(n, grade), np.zeros(n))


def test_multiplier_by_hand():
    x = np.array([0.0, 0.1, 0.2, 0.3, 0.4, 0.7, 1.0])
    # 8 gears: 0 at and below 20 %, half way (1 %/gear x 2) at 30 %, 2 %/gear x 2 from 40 %
    np.testing.assert_allclose(transmission_eff_multiplier(x, 8), [1, 1, 1, 1.02, 1.04, 1.04, 1.04], rtol=1e-12)
    np.testing.assert_allclose(transmission_eff_multiplier(x, 4), [1, 1, 1, 0.98, 0.96, 0.96, 0.96], rtol=1e-12)
    np.testing.assert_array_equal(transmission_eff_multiplier(x, 6), np.ones_like(x))
    np.testing.assert_array_equal(transmission_eff_multiplier(x, None), np.ones_like(x))


def test_off_and_reference_gear_count_leave_fastsim_unchanged(corolla):
    """None (default) and the 6-speed reference give FASTSim's map and identical results."""
    udds = fp.load_cycle("udds")
    base = fp.simulate(corolla, udds).summary
    six = fp.simulate(corolla.replace(trans_num_gears=6), udds).summary
    assert six["fuel_kwh"] == base["fuel_kwh"]  # exactly: the multiplier is 1.0
    assert corolla.trans_num_gears is None
    _, eff_off = fc_eff_curve(corolla)
    _, eff_six = fc_eff_curve(corolla.replace(trans_num_gears=6))
    np.testing.assert_array_equal(eff_off, eff_six)


def test_no_change_at_low_power(corolla):
    """Steady 45 mph on the flat: the engine runs below 20 % of rated power throughout, so the
    gear count changes nothing (exact equality)."""
    cyc = _steady(45.0, 0.0)
    base = fp.simulate(corolla, cyc)
    assert np.max(base.fc_out_kw) / corolla.fc_max_power_kw <= 0.20
    for n in (4, 8, 10):
        assert fp.simulate(corolla.replace(trans_num_gears=n), cyc).summary["fuel_kwh"] == base.summary["fuel_kwh"]


def test_more_gears_save_fuel_at_high_power(corolla):
    """Steady 60 mph up an 8 % grade: the engine runs above 40 % of rated power every second, so the
    fuel is the base fuel divided by the multiplier: 1/1.04 with 8 gears, 1/0.96 with 4 (float
    round-off tolerance only)."""
    cyc = _steady(60.0, 0.08)
    base = fp.simulate(corolla, cyc)
    hold = slice(10, None)  # after the engine's 6 s ramp from rest (FASTSim's transient limit)
    x = base.fc_out_kw[hold] / corolla.fc_max_power_kw
    assert x.min() >= 0.40
    for n, m in ((8, 1.04), (4, 0.96), (10, 1.08)):
        run = fp.simulate(corolla.replace(trans_num_gears=n), cyc)
        np.testing.assert_array_equal(run.fc_out_kw, base.fc_out_kw)  # same shaft power (backward model)
        assert run.fuel_kw[hold].sum() == pytest.approx(base.fuel_kw[hold].sum() / m, rel=1e-12)


def test_us06_gain_bounded_by_the_multiplier(corolla):
    """US06 mixes all loads: 8 gears save fuel, but less than the 4 % of the high-power band, and
    4 gears cost fuel, less than 4 %."""
    us06 = fp.load_cycle("us06")
    base = fp.simulate(corolla, us06).summary["fuel_kwh"]
    eight = fp.simulate(corolla.replace(trans_num_gears=8), us06).summary["fuel_kwh"]
    four = fp.simulate(corolla.replace(trans_num_gears=4), us06).summary["fuel_kwh"]
    assert base / 1.04 < eight < base
    assert base < four < base / 0.96


def test_workbook_column(tmp_path, corolla):
    path = write_workbook([corolla.replace(trans_num_gears=8)], tmp_path / "v.xlsx")
    wb = load_workbook(path)
    assert wb.vehicles[corolla.name].trans_num_gears == 8
    book = openpyxl.load_workbook(path)
    ws = book["Vehicles"]
    cell = wb.cell_of(corolla.name, "trans_num_gears")
    ws[cell] = 3
    book.save(tmp_path / "bad.xlsx")
    with pytest.raises(InputError) as exc:
        load_workbook(tmp_path / "bad.xlsx")
    text = str(exc.value)
    assert cell in text and "trans_num_gears" in text


def test_bad_gear_count_rejected(corolla):
    with pytest.raises(InputError, match="trans_num_gears"):
        fp.simulate(corolla.replace(trans_num_gears=2), fp.load_cycle("udds"))
