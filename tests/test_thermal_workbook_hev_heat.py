"""Small model fixes: FASTSim's acceleration-buffer default and HEV cabin heating from the engine."""

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import fastsim_panel as fp
from fastsim_panel.vehicle import Vehicle

REPO_ROOT = Path(__file__).resolve().parents[1]
DB = REPO_ROOT / "fastsim_panel" / "data" / "fastsim2" / "FASTSim_py_veh_db.csv"


def test_accel_buffer_default_is_fastsims_60_mph():
    """FASTSim's vehicle database: max_accel_buffer_mph = 60 for most vehicles (the rest 60.3);
    60 mph = 26.8224 m/s exactly (1 mph = 0.44704 m/s by definition)."""
    db = pd.read_csv(DB)
    assert db["max_accel_buffer_mph"].mode()[0] == 60.0
    default = Vehicle.__dataclass_fields__["max_accel_buffer_speed_mps"].default
    assert default == pytest.approx(26.8224, rel=1e-15)  # float round-off only


@pytest.fixture(scope="module")
def wb(bundled_workbook):
    return bundled_workbook


@pytest.fixture(scope="module")
def udds(bundled_cycles):
    return bundled_cycles["udds"]


def _fe_loss(veh, cyc, cold_c=-6.7, warm_c=25.0):
    w = fp.simulate(veh, cyc, thermal=True, ambient_temp_c=warm_c, init_temp_c=warm_c).summary
    c = fp.simulate(veh, cyc, thermal=True, ambient_temp_c=cold_c, init_temp_c=cold_c).summary
    return 1.0 - c["mpgge"] / w["mpgge"]


def test_hev_engine_runs_for_cabin_heat(wb, udds):
    """Report 3.3.3: a hybrid's engine is commanded on when the cabin needs heat.  Soaked at -7 degC
    the Prius's engine runs from the first second although a stopped hybrid would otherwise be off."""
    veh = wb.vehicles["2016 Toyota Prius Two FWD"]
    cold = fp.simulate(veh, udds, thermal=True, ambient_temp_c=-7.0, init_temp_c=-7.0)
    assert cold.temps["engine_on_request"][1] == 1.0
    warm = fp.simulate(veh, udds, thermal=True, ambient_temp_c=22.0, init_temp_c=22.0)
    idle = cold.cyc_speed_mps == 0.0
    asked = idle & (cold.temps["engine_on_request"] > 0.5)
    assert asked.sum() > 100
    # at those stops the engine runs (the first second of a stop, still braking, is FASTSim's
    # regen-only step: hence 90 %, not 100 %), while warm it is off at most stops
    assert np.mean(cold.fuel_kw[asked] > 0.0) > 0.9
    assert np.mean(warm.fuel_kw[idle] > 0.0) < 0.5


def test_hybrid_cold_weather_loss_near_published(wb, udds):
    """U.S. DOE VTO Fact of the Week #1164 (2020, fueleconomy.gov laboratory FTP tests): city fuel
    economy at 20 degF vs 77 degF is ~30 % lower for hybrids.  With the engine heating the cabin the
    default 'hybrid' set gives 23-31 % for the database's hybrids (19 % before, engine off at stops).
    Tolerance 30 +- 8 points: as for BEVs in test_thermal_engine_e2e (cabin parameters are estimates,
    battery temperature effects are not modelled)."""
    for name in ("2016 Toyota Prius Two FWD", "2016 FORD C-MAX HEV", "2022 Toyota Yaris Hybrid Mid"):
        assert _fe_loss(wb.vehicles[name], udds) == pytest.approx(0.30, abs=0.08), name
