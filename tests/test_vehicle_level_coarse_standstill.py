"""The base load measured at standstill on a coarse log (5 s rows interpolated to 1 s).

A synthetic stop, independent of the fit: the vehicle drives, stops, stands for 200 s drawing
0.5 kW, then drives off.  The row that logs the stop still carries -5 kW, the regeneration of the
braking before it (a row's battery power is averaged over its interval).  Interpolating the 5 s
rows to 1 s draws a straight line from that row to the next, so the first 5 s of the stop carry
regeneration that the stopped car never drew.  The model simulates 0.3 kW
at standstill, so the car's own base-load error is +0.2 kW (exact: the standstill draw is
constant, no noise).
"""

import numpy as np

from fastsim_panel.cycle import Cycle
from fastsim_panel.diagnosis.vehicle_level import TripData, standstill_draws

STEP_S = 5.0


def _stop_trip(coarse: bool) -> tuple[TripData, list, list]:
    t = np.arange(400.0)
    stopped = (t >= 100) & (t < 300)
    speed = np.where(stopped, 0.0, 10.0)
    rows_t = np.arange(0.0, 400.0, STEP_S)
    rows_kw = np.where((rows_t >= 100) & (rows_t < 300), 0.5, 8.0)
    rows_kw[rows_t == 100] = -5.0  # the braking's regeneration, averaged into the row of the stop
    measured = np.interp(t, rows_t, rows_kw)
    sim = np.where(stopped, 0.3, 8.0)
    cycle = Cycle("stop", t, speed, np.zeros(len(t)))
    trip = TripData(name="stop", cycle=cycle, measured_kw=measured, valid=np.ones(len(t), bool), tau_s=0.0,
                    attr="ess_kw", conditions={}, folds=np.zeros(len(t), int), n_eff=40.0, coarse=coarse,
                    source_step_s=STEP_S if coarse else 1.0)
    preds = [[sim], [sim]]  # two grid scales; an electric car's standstill draw does not follow the map
    cols = [np.ones((len(t), 4))]
    return trip, preds, cols


def test_coarse_log_standstill_skips_the_smeared_regeneration():
    trip, preds, cols = _stop_trip(coarse=True)
    draws = standstill_draws([trip], preds, cols)
    assert abs(draws.floor([trip.valid]) - 0.2) < 1e-9


def test_one_second_margin_would_take_the_smear_in():
    # the same seconds read as a 1 s recording: the interpolated regeneration pulls the draw down
    trip, preds, cols = _stop_trip(coarse=False)
    assert standstill_draws([trip], preds, cols).floor([trip.valid]) < 0.19
