"""Bad input to diagnose / calibrate gives a clear InputError (never a traceback)."""

import pandas as pd
import pytest

from fastsim_panel.calibration import calibrate
from fastsim_panel.cli import main
from fastsim_panel.diagnosis import diagnose
from fastsim_panel.errors import InputError
from fastsim_panel.recordings import load_recording
from fastsim_panel.vehicle import Powertrain, Vehicle

CONV = Vehicle(name="c", powertrain=Powertrain.CONV, fc_max_power_kw=100.0)
BEV = Vehicle(name="b", powertrain=Powertrain.BEV, mc_max_power_kw=80.0, ess_max_power_kw=80.0,
              ess_max_energy_kwh=30.0)


def _csv(tmp_path, **cols):
    n = 200
    data = {"time_s": range(n), "speed_mps": [5.0] * n}
    data.update({k: [v] * n for k, v in cols.items()})
    path = tmp_path / "rec.csv"
    pd.DataFrame(data).to_csv(path, index=False)
    return path


def test_no_energy_channel(tmp_path):
    path = _csv(tmp_path, soc=0.5)
    with pytest.raises(InputError, match="energy channel"):
        diagnose(load_recording(path), CONV)


def test_fuel_channel_for_bev_is_mismatch(tmp_path):
    path = _csv(tmp_path, fuel_power_kw=20.0)
    with pytest.raises(InputError, match="mismatched"):
        diagnose(load_recording(path), BEV)


def test_unknown_vehicle_name(tmp_path):
    path = _csv(tmp_path, fuel_power_kw=20.0)
    with pytest.raises(InputError, match="not in the workbook|no vehicle named"):
        diagnose(load_recording(path), "No Such Car 2099")


def test_unknown_effect(tmp_path):
    path = _csv(tmp_path, fuel_power_kw=20.0)
    with pytest.raises(InputError, match="unknown effect"):
        diagnose(load_recording(path), CONV, effects=["gremlins"])


def test_calibrate_unknown_parameter(tmp_path):
    path = _csv(tmp_path, fuel_power_kw=20.0)
    with pytest.raises(InputError, match="unknown calibration parameter"):
        calibrate(CONV, [path], ["warp_factor"])


def test_cli_reports_error_without_traceback(tmp_path, capsys):
    path = _csv(tmp_path, soc=0.5)
    code = main(["diagnose", str(path), "--vehicle", "2016 TOYOTA Camry 4cyl 2WD"])
    err = capsys.readouterr().err
    assert code == 1 and "energy channel" in err and "Traceback" not in err


def test_cli_refuses_to_overwrite(tmp_path, capsys):
    path = _csv(tmp_path, fuel_power_kw=20.0)
    out = tmp_path / "x.json"
    out.write_text("{}")
    code = main(["diagnose", str(path), "--vehicle", "2016 TOYOTA Camry 4cyl 2WD", "--json", str(out)])
    assert code == 1 and "refusing to overwrite" in capsys.readouterr().err
    assert out.read_text() == "{}"


def _drive_csv(tmp_path, power_kw, speed_scale=1.0):
    import numpy as np

    t = np.arange(600.0)
    v = 12.0 * np.clip(np.sin(t / 60.0), 0, None) * speed_scale
    path = tmp_path / "drive.csv"
    pd.DataFrame({"time_s": t, "speed_mps": v, "fuel_power_kw": power_kw}).to_csv(path, index=False)
    return path


def test_power_in_watts_is_a_unit_mismatch(tmp_path):
    # fuel power written in W under a kW name: 1000x the model's ~10-20 kW
    path = _drive_csv(tmp_path, 15000.0)
    with pytest.raises(InputError, match="mismatched units"):
        diagnose(load_recording(path), CONV)


def test_speed_in_kmh_under_mps_name(tmp_path):
    # 12 m/s peak scaled as if km/h were written as m/s and then x 3.6 twice: 155 m/s
    path = _drive_csv(tmp_path, 15.0, speed_scale=12.96)
    with pytest.raises(InputError, match="speed column's unit"):
        diagnose(load_recording(path), CONV)


def test_public_api_callables():
    # importing the calibration and diagnosis modules binds fp.calibration / fp.diagnosis, never
    # fp.calibrate / fp.diagnose: those stay the API functions
    import fastsim_panel as fp
    import fastsim_panel.calibration  # noqa: F401
    import fastsim_panel.diagnosis.locate  # noqa: F401

    assert callable(fp.diagnose) and callable(fp.calibrate)
    with pytest.raises(InputError, match="unknown calibration parameter"):
        fp.calibrate(CONV, ["x.csv"], ["warp_factor"])


def test_api_names_are_functions_not_modules():
    import importlib.machinery
    import types

    import fastsim_panel as fp
    import fastsim_panel.calibration
    import fastsim_panel.diagnosis

    assert fp.calibrate is fastsim_panel.calibration.calibrate
    assert fp.diagnose is fastsim_panel.diagnosis.diagnose
    assert isinstance(fp.calibrate, types.FunctionType) and isinstance(fp.diagnose, types.FunctionType)
    # no module of the package shares a name with the API functions (searched in the package's
    # own folder: an installed copy of an older version elsewhere does not count)
    for name in ("calibrate", "diagnose"):
        assert importlib.machinery.PathFinder.find_spec(f"fastsim_panel.{name}", fp.__path__) is None


def test_too_short_to_diagnose(tmp_path):
    path = _csv(tmp_path, fuel_power_kw=20.0)  # 200 s < 5 folds x 60 s
    with pytest.raises(InputError, match="at least 300 s"):
        diagnose(load_recording(path), CONV)
