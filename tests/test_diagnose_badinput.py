"""Bad input to diagnose / calibrate gives a clear InputError (never a traceback)."""

import pandas as pd
import pytest

from fastsim_panel.calibrate import calibrate
from fastsim_panel.cli import main
from fastsim_panel.diagnose import diagnose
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
