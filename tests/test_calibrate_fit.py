"""Calibration: recovers known parameters, scores held-out data, writes new rows only."""

from pathlib import Path

import pytest
from engine_recordings import fuel_recording

from fastsim_panel.calibration import (
    apply_parameters,
    calibrate,
    write_calibrated_workbook,
    write_vehicle_csv,
)
from fastsim_panel.engine import simulate
from fastsim_panel.errors import InputError
from fastsim_panel.recordings import load_recording
from fastsim_panel.workbook import load_workbook, read_fastsim_csv

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def camry16(bundled_workbook):
    return bundled_workbook["2016 TOYOTA Camry 4cyl 2WD"]


def _recording(tmp_path, vehicle, cycle_name, seed):
    """A recording of a vehicle whose true parameters we set (engine output + 0.5 kW noise)."""
    return fuel_recording(tmp_path, vehicle, cycle_name, seed)


def test_recovers_known_parameters(tmp_path, camry16):
    truth = {"fc_eff_scale": 0.88, "aux_power_kw": 1.3}
    true_vehicle = apply_parameters(camry16, truth)
    tune = [_recording(tmp_path, true_vehicle, "udds", 1), _recording(tmp_path, true_vehicle, "hwfet", 2)]
    hold = [_recording(tmp_path, true_vehicle, "us06", 3)]
    res = calibrate(camry16, tune, list(truth), holdout=hold)
    # the optimiser stops at xtol 1e-3 of the normalised range; noise of 0.5 kW over ~2100 s moves the
    # optimum by well under 1 %: 1 % on the scale, 0.05 kW on the aux load
    assert res.parameters["fc_eff_scale"] == pytest.approx(0.88, rel=0.01)
    assert res.parameters["aux_power_kw"] == pytest.approx(1.3, abs=0.05)
    # held-out recording (US06) was not used but is matched too: energy within 1 %
    assert abs(res.holdout[0]["after"]["energy_error_pct"]) < 1.0
    assert abs(res.holdout[0]["before"]["energy_error_pct"]) > 5.0


def test_nsga2_multi_objective_recovers_parameters(tmp_path, camry16):
    truth = {"fc_eff_scale": 0.88, "aux_power_kw": 1.3}
    true_vehicle = apply_parameters(camry16, truth)
    tune = [_recording(tmp_path, true_vehicle, "udds", 4), _recording(tmp_path, true_vehicle, "hwfet", 5)]
    res = calibrate(camry16, tune, list(truth), method="nsga2", maxiter=15, pop_size=16)
    # a 16 x 15 genetic search resolves the unit box to ~1 %; the noise adds well under that:
    # 2 % on the scale, 0.1 kW on the aux load
    assert res.parameters["fc_eff_scale"] == pytest.approx(0.88, rel=0.02)
    assert res.parameters["aux_power_kw"] == pytest.approx(1.3, abs=0.1)


def test_rows_written_as_new_files(tmp_path, camry16, bundled_workbook):
    v = apply_parameters(camry16, {"fc_eff_scale": 0.9}).replace(name="Calibrated Camry")
    csv_path = write_vehicle_csv([v], tmp_path / "cal.csv")
    back, problems = read_fastsim_csv(csv_path)
    assert problems == [] and back["Calibrated Camry"].fc_eff_map == pytest.approx(v.fc_eff_map)
    with pytest.raises(InputError, match="overwrite"):
        write_vehicle_csv([v], csv_path)
    wb_path = write_calibrated_workbook(v, tmp_path / "wb.xlsx")
    wb = load_workbook(wb_path)
    assert "Calibrated Camry" in wb.vehicles and len(wb) == len(bundled_workbook) + 1


def test_bundled_rows_readable():
    vs, problems = read_fastsim_csv(ROOT / "fastsim_panel" / "data" / "calibrated_vehicles.csv")
    assert problems == []
    assert set(vs) == {"2018 Toyota Camry XLE", "2014 BMW i3 60Ah"}


def test_camry_calibration_improves_holdout(camry_recordings):
    import sys

    sys.path.insert(0, str(ROOT / "scripts"))
    from calibrate_camry import public_spec_vehicle

    d = camry_recordings
    res = calibrate(public_spec_vehicle(), [d / "61811012 Test Data.txt", d / "61811013 Test Data.txt"],
                    ["fc_eff_scale", "aux_power_kw"], holdout=[d / "61811014 Test Data.txt"], objective="rmse")
    h = res.holdout[0]
    # the held-out US06 energy error shrinks; the report's calibrated Fusion reached 2.4 % RMSE on the
    # dyno, so within 6 % on a held-out cycle is the bar here
    assert abs(h["after"]["energy_error_pct"]) < abs(h["before"]["energy_error_pct"])
    assert abs(h["after"]["energy_error_pct"]) < 6.0
    assert h["after"]["rmse_kw"] < h["before"]["rmse_kw"]


def test_thermal_parameters_calibrated_on_cold_start(calibrated_vehicles, camry_recordings):
    """Warm-up model parameters fitted to the cold-start FTP with the known soak temperature.

    The D3 test cell runs at ~22-25 degC (SOURCE.txt), so the engine starts soaked at 22 degC;
    the default thermal set is not tuned to this engine, and fitting its thermal mass and
    efficiency offset (Table 3 quantities) must improve the fit of the fuel trace.
    """
    vs = calibrated_vehicles
    d = camry_recordings
    res = calibrate(vs["2018 Toyota Camry XLE"], [d / "61811011 Test Data.txt"],
                    ["thermal.fc_thermal_mass_kj_per_k", "thermal.fc_temp_eff_offset"], objective="rmse",
                    conditions={"thermal": True, "init_temp_c": 22.0, "ambient_temp_c": 22.0}, maxiter=20)
    r = res.tune[0]
    assert r["after"]["rmse_kw"] < r["before"]["rmse_kw"] and r["after"]["mae_kw"] < r["before"]["mae_kw"]
    # bag 1 (0-505 s, the cold phase): the fitted warm-up matches its fuel better than the default
    rec = load_recording(d / "61811011 Test Data.txt")
    cyc, meas = rec.to_cycle(), rec.channels["fuel_power_kw"][:505].sum()
    cold = {"thermal": True, "init_temp_c": 22.0, "ambient_temp_c": 22.0}
    err = [abs(meas - simulate(vs["2018 Toyota Camry XLE"], cyc, **cold, **extra).fuel_kw[:505].sum()) / meas
           for extra in ({}, {"thermal_params": res.thermal_params})]
    assert err[1] < err[0]
    assert res.thermal_params.fc_thermal_mass_kj_per_k == pytest.approx(res.parameters["thermal.fc_thermal_mass_kj_per_k"])
    assert res.to_dict()["parameters"]["thermal.fc_thermal_mass_kj_per_k"]["unit"] == "kJ/K"
