"""``fastsim-panel diagnose`` / ``calibrate`` end to end on real recordings."""

import json

import pytest

from fastsim_panel.calibration import write_calibrated_workbook
from fastsim_panel.cli import main
from fastsim_panel.workbook import read_fastsim_csv


@pytest.fixture(scope="module")
def workbook(tmp_path_factory, calibrated_vehicles):
    path = tmp_path_factory.mktemp("wb") / "with_calibrated.xlsx"
    return write_calibrated_workbook(calibrated_vehicles["2014 BMW i3 60Ah"], path)


def test_diagnose_cli_json_html(tmp_path, workbook, capsys, i3_recordings):
    rec = i3_recordings / "TripB16.csv"
    out_json, out_html = tmp_path / "d.json", tmp_path / "d.html"
    code = main(["diagnose", str(rec), "--vehicle", "2014 BMW i3 60Ah", "--workbook", str(workbook),
                 "--hide", "heating_power_kw,ambient_temp_c,cabin_temp_c,battery_temp_c,elevation_m",
                 "--json", str(out_json), "--html", str(out_html)])
    assert code == 0
    out = capsys.readouterr().out
    assert "hvac_load" in out and "unexplained:" in out
    d = json.loads(out_json.read_text())
    assert d["vehicle"] == "2014 BMW i3 60Ah" and d["channel"] == "battery_power_kw"
    # the heater and the winter rolling resistance (tests/test_diagnose_real.py), in either order
    assert "hvac_load" in [f["effect"] for f in d["findings"]]
    assert {"rmse_kw", "energy_error_pct"} <= set(d["baseline"]) and d["mismatch"]
    assert "<html" in out_html.read_text().lower()


def test_calibrate_cli_writes_new_csv(tmp_path, capsys, camry_recordings):
    d = camry_recordings
    out = tmp_path / "cal.csv"
    code = main(["calibrate", "--vehicle", "2016 TOYOTA Camry 4cyl 2WD", "--tune", str(d / "61811012 Test Data.txt"),
                 "--holdout", str(d / "61811013 Test Data.txt"), "--params", "fc_eff_scale",
                 "--name", "Camry (cal)", "--out", str(out)])
    assert code == 0 and "holdout" in capsys.readouterr().out
    vs, problems = read_fastsim_csv(out)
    assert problems == [] and list(vs) == ["Camry (cal)"]


def test_bundled_calibrated_name_resolves_and_typo_hints(capsys, camry_recordings):
    rec = camry_recordings / "61811012 Test Data.txt"
    assert main(["diagnose", str(rec), "--vehicle", "2018 Toyota Camry XLE"]) == 0
    assert "findings: none" in capsys.readouterr().out  # the hot repeat matches the calibrated model
    assert main(["diagnose", str(rec), "--vehicle", "2018 Toyota Camri"]) == 1
    assert "did you mean '2018 Toyota Camry XLE'" in capsys.readouterr().err
