"""`fastsim-panel label` and `fastsim-panel validate` commands."""

import math

import pandas as pd
import pytest

from fastsim_panel.cli import main
from fastsim_panel.label import LABEL_COLUMNS

EXPECTED_COLUMNS = [
    "vehicle_name", "powertrain", "lab_udds_mpgge", "lab_hwy_mpgge", "lab_comb_mpgge", "adj_udds_mpgge",
    "adj_hwy_mpgge", "adj_comb_mpgge", "lab_udds_kwh_per_mi", "lab_hwy_kwh_per_mi", "lab_comb_kwh_per_mi",
    "adj_udds_kwh_per_mi", "adj_hwy_kwh_per_mi", "adj_comb_kwh_per_mi", "range_mi", "accel_0_60_s",
]
VEHS = "2016 TOYOTA Corolla 4cyl 2WD,2016 Leaf 24 kWh,2016 CHEVROLET Volt"


def test_label_csv(tmp_path, capsys):
    out = tmp_path / "label.csv"
    assert main(["label", "--vehicles", VEHS, "--out", str(out)]) == 0
    df = pd.read_csv(out)
    assert list(df.columns) == EXPECTED_COLUMNS == list(LABEL_COLUMNS)
    assert df.vehicle_name.tolist() == VEHS.split(",")
    assert df.powertrain.tolist() == ["Conv", "BEV", "PHEV"]
    corolla, leaf, volt = (df.iloc[i] for i in range(3))
    # empty cells where a value does not apply
    assert math.isnan(leaf.adj_comb_mpgge) and math.isnan(corolla.adj_comb_kwh_per_mi)
    assert math.isnan(corolla.range_mi)
    # FASTSim's rule by default: a 2016 car gets the 2008 city coefficients,
    # adjusted city = 1 / (0.003259 + 1.1805 / lab city) (longparams.json), by hand
    assert corolla.adj_udds_mpgge == pytest.approx(1 / (0.003259 + 1.1805 / corolla.lab_udds_mpgge), rel=1e-9)
    assert volt.range_mi > leaf.range_mi > 50
    err = capsys.readouterr().err
    assert "label" in err and "3/3" in err  # the progress bar went to stderr


def test_label_refuses_overwrite_and_unknown(tmp_path, capsys):
    out = tmp_path / "label.csv"
    out.write_text("keep me")
    assert main(["label", "--vehicles", "2016 Leaf 24 kWh", "--out", str(out)]) == 1
    assert out.read_text() == "keep me"
    assert "exists" in capsys.readouterr().err
    assert main(["label", "--vehicles", "2016 Leaf 24 kWh", "--out", str(out), "--force", "-q"]) == 0
    assert pd.read_csv(out).shape == (1, len(EXPECTED_COLUMNS))
    assert main(["label", "--vehicles", "No Such Car", "-q"]) == 1
    assert "unknown vehicle" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exc:
        main(["label", "--adjustment", "1999"])
    assert exc.value.code == 2


def test_label_2008_and_no_accel(tmp_path):
    out = tmp_path / "l.xlsx"
    assert main(["label", "--vehicles", "2016 TOYOTA Corolla 4cyl 2WD", "--adjustment", "2008", "--no-accel",
                 "-q", "--out", str(out)]) == 0
    df = pd.read_excel(out)
    r = df.iloc[0]
    assert r.adj_udds_mpgge == pytest.approx(1 / (0.003259 + 1.1805 / r.lab_udds_mpgge), rel=1e-9)
    assert math.isnan(r.accel_0_60_s)


def test_validate(tmp_path, capsys):
    out = tmp_path / "validation.csv"
    assert main(["validate", "--vehicles", VEHS, "-q", "--out", str(out)]) == 0
    df = pd.read_csv(out)
    assert df.metric.tolist() == ["comb_mpgge", "comb_kwh_per_mi", "cs_comb_mpgge"]
    # published values from the FASTSim vehicle database (EPA stickers): Corolla 31 mpg, Leaf 0.296 kWh/mi,
    # Volt 42 mpg on gasoline
    assert df.epa_fe.tolist() == pytest.approx([31.0, 0.296, 42.0])
    assert df.fe_err_pct.tolist() == pytest.approx((100 * (df.model_fe / df.epa_fe - 1)).tolist())
    # the model is FASTSim, which the Validation Report puts within ~10 % of labels for these
    assert (df.fe_err_pct.abs() < 10).all()
    text = capsys.readouterr().out
    assert "within 5 %" in text and "within 10 %" in text and "fuel economy: 3 vehicles" in text


def test_label_rows_reports_unsimulatable_vehicle():
    from fastsim_panel.cli.label import label_rows
    from fastsim_panel.vehicle import Powertrain, Vehicle

    good = Vehicle(name="ok car", powertrain=Powertrain.CONV, fc_max_power_kw=100.0, fs_energy_kwh=400.0)
    broken = Vehicle(name="no battery", powertrain=Powertrain.BEV)
    rows, problems = label_rows([good, broken], "2017", accel=False, progress=False)
    assert [r["vehicle_name"] for r in rows] == ["ok car"]
    assert len(problems) == 1 and problems[0].message.startswith("no battery:")


def test_public_api_names():
    import fastsim_panel as fp

    cyc = fp.load_cycle("hwfet")
    assert cyc.dist_mi == pytest.approx(10.26, abs=0.006)  # EPA: 10.26 mi
    assert callable(fp.label_fe) and callable(fp.accel_test) and callable(fp.load_recording)


@pytest.mark.slow
def test_label_all_matches_fastsim_2_1_5_by_default(tmp_path):
    """``fastsim-panel label --vehicles all`` with no options gives FASTSim 2.1.5's label values.

    Reference: tests/data/label/fastsim_2_1_5_label_fe.csv, FASTSim 2.1.5 ``get_label_fe`` on
    the same vehicle database (its SOURCE.txt).  Tolerance 1 %: the same physics; the residual
    differences are float order and FASTSim's 1609.00 m/mi (0.02 %).  Every value FASTSim
    computes is compared; its 1000 s "never reaches 60 mph" convention for the 100 cc
    motorcycle is not a computed value (this project returns an empty cell).
    """
    from pathlib import Path

    out = tmp_path / "label.csv"
    assert main(["label", "--vehicles", "all", "--out", str(out), "-q"]) == 0
    mine = pd.read_csv(out).set_index("vehicle_name")
    ref = pd.read_csv(Path(__file__).parent / "data" / "label" / "fastsim_2_1_5_label_fe.csv")
    ref = ref[ref.vehicle_source.str.startswith("FASTSim_py_veh_db.csv#")]
    assert len(ref) == 70
    compared, bad = 0, {}
    for _, r in ref.iterrows():
        m = mine.loc[r.vehicle_name]
        for col in [c for c in LABEL_COLUMNS if c.startswith(("lab_", "adj_"))] + ["accel_0_60_s", "range_mi"]:
            want = r.net_range_miles if col == "range_mi" else r[col]
            if want == 0 or (col == "accel_0_60_s" and want == 1000.0):
                continue  # FASTSim's 0 = not applicable; 1000 s = not reached
            compared += 1
            if not abs(m[col] / want - 1.0) <= 0.01:
                bad[(r.vehicle_name, col)] = (m[col], want)
    assert compared > 140 and not bad, bad


@pytest.mark.slow
def test_validate_window_sticker_shares_readme_floors(tmp_path):
    """README "Accuracy" window-sticker table, held as regression floors: ``fastsim-panel validate``
    on the bundled workbook against the EPA values in its val_* columns (EPA's published label and
    0-60 figures, independent of this code).  Counts, not rounded shares: 31 vehicles with a
    published fuel economy (10 within 5 %, 22 within 10 %), 35 with a 0-60 time (12 / 18)."""
    out = tmp_path / "validation.csv"
    assert main(["validate", "--out", str(out), "-q"]) == 0
    df = pd.read_csv(out)
    fe, acc = df.fe_err_pct.dropna().abs(), df.accel_err_pct.dropna().abs()
    assert len(fe) == 31 and len(acc) == 35
    assert (fe <= 5).sum() >= 10 and (fe <= 10).sum() >= 22
    assert (acc <= 5).sum() >= 12 and (acc <= 10).sum() >= 18
