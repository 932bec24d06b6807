"""Standstill measurements: the sensor-lag margin and the BEV base load measured while stopped.

Truth comes from the independent synthetic generator (tests/synthetic/model.py): its BEV draws
``aux_kw`` through a 95 % DC/DC at standstill, i.e. 0.5 / 0.95 = 0.526 kW from the battery.
"""

import numpy as np
from synthetic import cases as C
from synthetic import evaluate as E
from synthetic import model as M

from fastsim_panel import compare
from fastsim_panel.diagnosis.evidence import STANDSTILL_MARGIN_S, standstill_margin_s


def test_margin_covers_three_sensor_time_constants():
    # a fast sensor keeps the 2 s minimum; a slow one needs 3 time constants (ceil)
    assert standstill_margin_s(0.0) == STANDSTILL_MARGIN_S
    assert standstill_margin_s(0.5) == STANDSTILL_MARGIN_S
    assert standstill_margin_s(3.0) == 9
    # physics of the rule: a first-order sensor still shows a step's power t seconds later as
    # exp(-t / tau) (continuous: 5 % after 3 tau); the diagnosis's backward-Euler sensor model
    # decays as (tau / (1 + tau))^t, 0.75^10 = 5.6 % at the first standstill-core second (the
    # margin's seconds stopped before it)
    tau = 3.0
    step = np.r_[np.full(20, 10.0), np.zeros(40)]  # 10 kW, then stopped from index 20
    lagged = compare.first_order_lag(step, tau)
    first_core = 20 + standstill_margin_s(tau)
    assert lagged[first_core] <= 10.0 * (tau / (1 + tau)) ** (standstill_margin_s(tau) + 1) * (1 + 1e-9)
    assert lagged[first_core] < 0.06 * 10.0  # close to the continuous 5 %: the rule's intent


def test_bev_base_load_is_measured_at_standstill(tmp_path):
    sv = M.SMALL_BEV
    paths = [c.write_csv(tmp_path) for c in C.reference_cases(sv)]
    base_kw = E.standstill_base_load_kw(E.nominal_vehicle(sv), paths)
    truth_kw = sv.aux_kw / 0.95  # the generator's accessories through its 95 % DC/DC
    # 0.1 kW: the sensor noise averages out over ~100 stopped seconds (0.25 kW / sqrt(100)), and
    # what survives of the smeared regeneration after 3 time constants (5 % of a few kW in the
    # first margin seconds) is a few tens of W on the stop mean
    assert abs(base_kw - truth_kw) < 0.1
