"""An accessory load on an engine: its fuel follows the engine's Willans line, not the map's low-load slope.

The expectation is the Willans line (fuel power linear in engine output, Heywood, "Internal
Combustion Engine Fundamentals", 1988, sec. 2.4 and fig. 15-22): a load ``P`` costs ``k P`` of fuel
at every fuelled operating point, ``k`` the line's slope, and nothing on overrun (fuel cut, the
kinetic energy carries it).  The slope is fitted here, independently of the code, to the engine
model's own fuel against its output while it drives the car.  The vehicle is the synthetic sedan's
nominal specification (tests/synthetic) on UDDS + HWFET.
"""

import numpy as np
import pandas as pd
import pytest
from synthetic import cases as C
from synthetic import evaluate as E
from synthetic import model as M

from fastsim_panel.diagnosis.effects.hvac_load import FUEL_CUT_MIN_MPS, engine_load_weights
from fastsim_panel.diagnosis.prepare import prepare_trip
from fastsim_panel.diagnosis.search import fit_context
from fastsim_panel.diagnosis.settings import DEFAULT_SETTINGS, STANDSTILL_MPS
from fastsim_panel.recordings import load_recording

LOAD_KW = 1.5


@pytest.fixture(scope="module")
def sedan_ctx(tmp_path_factory):
    v = C.drive_speed_mps()
    fuel = M.source_power_kw(M.SEDAN, v)
    path = tmp_path_factory.mktemp("engine_load") / "sedan.csv"
    pd.DataFrame({"time_s": np.arange(len(v), dtype=float), "speed_mps": v, "fuel_power_kw": fuel}).to_csv(
        path, index=False)
    prep = prepare_trip(load_recording(path), E.nominal_vehicle(M.SEDAN), DEFAULT_SETTINGS)
    return fit_context(prep)


def _increments(ctx, aux):
    base = ctx.run_result({})
    loaded = ctx.run_result({"aux_kw": aux})
    fuel0 = np.asarray(base.fuel_kw, float)
    out = np.asarray(base.fc_out_kw, float)
    demand = np.asarray(base.trans_out_kw, float)
    driving = (demand > 0) & (out > 0)
    slope = float(np.polyfit(out[driving], fuel0[driving], 1)[0])
    return np.asarray(loaded.fuel_kw, float) - fuel0, slope, demand


def test_weighted_load_costs_the_willans_slope_at_idle_and_at_cruise(sedan_ctx):
    ctx = sedan_ctx
    v = ctx.speed_mps
    weights = engine_load_weights(ctx, {})
    assert weights is not None
    delta, slope, demand = _increments(ctx, LOAD_KW * weights)
    idle = v < STANDSTILL_MPS
    cruise = (v > 20.0) & (demand > 0)
    overrun = (demand <= 0) & (v > FUEL_CUT_MIN_MPS)
    # the weights are a first-order correction from a 1 kW probe of a piecewise map: 15 % on a
    # band mean (the map's own departure is 150 %, below)
    assert np.mean(delta[idle]) == pytest.approx(LOAD_KW * slope, rel=0.15)
    assert np.mean(delta[cruise]) == pytest.approx(LOAD_KW * slope, rel=0.15)
    assert np.max(np.abs(delta[overrun])) < 1e-9


def test_map_alone_puts_the_load_at_idle(sedan_ctx):
    # why the weights exist: through the efficiency map (efficiency against output, through the
    # origin) the same load costs far more fuel at idle than the Willans slope gives
    delta, slope, _ = _increments(sedan_ctx, LOAD_KW)
    idle = sedan_ctx.speed_mps < STANDSTILL_MPS
    assert np.mean(delta[idle]) > 1.8 * LOAD_KW * slope
