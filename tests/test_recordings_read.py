"""Recordings: the real D3 and BMW i3 files, the generic format, gaps/NaN, and bad input."""

from pathlib import Path

import numpy as np
import openpyxl
import pytest

from fastsim_panel import units
from fastsim_panel.errors import InputError
from fastsim_panel.recordings import GASOLINE_LHV_KJ_PER_KG, detect_format, load_recording

DATA = Path(__file__).parent / "data" / "recordings"
CAMRY_HOT_UDDS = DATA / "61811012 Test Data.txt"
I3_EXCERPT = DATA / "TripA01_first_300s.csv"


def test_lhv_constant():
    # 1 BTU/lbm = 2.326 kJ/kg exactly (International Table BTU): 18,344 BTU/lbm = 42,668.1 kJ/kg
    assert GASOLINE_LHV_KJ_PER_KG == pytest.approx(18344 * 2.326, rel=1e-9)


def test_camry_hot_udds():
    rec = load_recording(CAMRY_HOT_UDDS)
    assert rec.source_format == "anl_d3"
    assert rec.energy_channel == "fuel_power_kw"
    np.testing.assert_allclose(np.diff(rec.time_s), 1.0)
    s = rec.summary()
    # a UDDS on the dyno (7.45 mi schedule) driven within the +-2 mph trace tolerance: within 2 %
    assert s["dist_mi"] == pytest.approx(7.45, rel=0.02)
    # fuel volume straight from the file (plain sum of cc/s at 1 Hz) vs the energy chain
    import pandas as pd

    cc = pd.read_csv(CAMRY_HOT_UDDS).iloc[:, 1].to_numpy(float)
    gal = cc[1:].sum() / 1000 / units.L_PER_GAL
    kwh_per_gal = 0.743 * units.L_PER_GAL * 18344 * 2.326 / 3600  # kg/gal x kJ/kg / (kJ/kWh)
    assert s["fuel_kwh"] == pytest.approx(gal * kwh_per_gal, rel=1e-9)
    # physical range: a 2018 Camry 2.5 L has an EPA label of 29 mpg city (adjusted); unadjusted
    # (lab) UDDS values are ~1.3x label, so a hot UDDS at 30-45 mpg is plausible; outside is an error
    mpg = s["dist_mi"] / gal
    assert 30 < mpg < 45
    # a hot engine idles at ~0.2-0.6 cc/s; the file's idle (speed 0 after warm-up) must be in that band
    idle = (rec.speed_mps == 0) & (rec.time_s > 100)
    assert 0.1 < np.median(rec.channels["fuel_flow_cc_per_s"][idle]) < 0.8


def test_i3_excerpt_discharge_positive_and_resampled():
    rec = load_recording(I3_EXCERPT)
    assert rec.source_format == "tum_bmw_i3"
    np.testing.assert_allclose(np.diff(rec.time_s), 1.0)
    assert rec.time_s[-1] == 299
    p = rec.channels["battery_power_kw"]
    moving = rec.speed_mps > 1
    # driving draws from the battery: mean power positive, and peaks of a 125 kW motor car < 150 kW
    assert p[moving].mean() > 0 and p.max() < 150
    # regen (negative) appears in decelerations
    decel = np.diff(rec.speed_mps, prepend=0) < -1.0
    assert np.any(p[decel] < 0)
    # 10 Hz -> 1 Hz keeps the energy: compare with the raw file integral of -V*I (rectangular 0.1 s)
    import pandas as pd

    raw = pd.read_csv(I3_EXCERPT, sep=";", encoding="latin-1")
    t, v, i = raw.iloc[:, 0].to_numpy(), raw["Battery Voltage [V]"].to_numpy(), raw["Battery Current [A]"].to_numpy()
    keep = t <= 299.0 + 1e-6  # the 1 s grid ends at 299 s; the last 0.9 s is not a whole step
    e_raw_kwh = np.trapezoid(-v[keep] * i[keep], t[keep]) / 3.6e6
    # the same integral, only regrouped: equal to float round-off (1e-9 for the 0.1 s time stamps)
    assert rec.energy_kwh("battery_power_kw") == pytest.approx(e_raw_kwh, rel=1e-9)
    assert 0 < rec.channels["soc"].min() <= rec.channels["soc"].max() <= 1
    assert "elevation_m" in rec.channels and "ambient_temp_c" in rec.channels


def test_i3_full_trips_plausible(i3_recordings):
    # trip list of the dataset (Overview.xlsx): A01 7.4 km, B16 19.2 km
    for trip, km in (("TripA01", 7.4), ("TripB16", 19.2)):
        rec = load_recording(i3_recordings / f"{trip}.csv")
        s = rec.summary()
        # odometer km are given to 0.1 km; speed integration differs by wheel slip / rounding: 3 %
        assert s["dist_mi"] * units.M_PER_MI / 1000 == pytest.approx(km, rel=0.03)
        # an i3 uses 11-25 kWh/100 km on the road (EPA label 27 kWh/100 mi = 17 kWh/100 km at the wall)
        kwh_100km = s["battery_kwh"] / (s["dist_mi"] * units.M_PER_MI / 1e5)
        assert 10 < kwh_100km < 25
        # SOC drop x ~18.8 kWh usable (60 Ah x 360 V nominal ~ 21.6 kWh gross) agrees with the energy within 35 %
        dsoc = rec.channels["soc"][0] - rec.channels["soc"][-1]
        assert s["battery_kwh"] == pytest.approx(dsoc * 21.6, rel=0.35)


def test_to_cycle_and_without():
    rec = load_recording(I3_EXCERPT)
    cyc = rec.to_cycle()
    assert len(cyc) == len(rec.time_s)
    # net climb of the trace ~ net elevation change of the recording (within 1 m, the smoothing edges)
    elev = rec.channels["elevation_m"]
    assert cyc.elevation_m[-1] == pytest.approx(elev[-1] - elev[0], abs=1.5)
    hidden = rec.without("elevation_m", "ambient_temp_c")
    assert "elevation_m" not in hidden.channels and "elevation_m" in rec.channels
    assert np.all(hidden.to_cycle().grade == 0)
    assert np.all(rec.to_cycle(use_grade=False).grade == 0)
    assert "hidden: elevation_m, ambient_temp_c" in hidden.notes
    with pytest.raises(InputError, match="not a channel"):
        rec.without("no_such_channel")
    df = rec.to_dataframe()
    assert {"time_s", "speed_mps", "battery_power_kw"} <= set(df.columns) and len(df) == len(rec.time_s)


def _csv(tmp_path, text, name="rec.csv"):
    p = Path(tmp_path) / name
    p.write_text(text, encoding="utf-8")
    return p


def test_generic_units_and_energy_channels(tmp_path):
    # 2 Hz, speed in km/h, fuel mass flow: 1 g/s for 10 s = 10 g = 0.4267 MJ = 0.11852 kWh
    rows = "\n".join(f"{k / 2},{36},{1.0}" for k in range(21))
    rec = load_recording(_csv(tmp_path, "time_s,speed_kmh,fuel_rate_g_per_s\n" + rows))
    assert rec.source_format == "generic"
    np.testing.assert_allclose(rec.speed_mps, 10.0)
    assert rec.energy_kwh("fuel_power_kw") == pytest.approx(10 * 42.6681 / 3600, rel=1e-5)
    assert any("resampled" in n for n in rec.notes)
    # battery voltage x current, positive current = discharge: 400 V x 25 A = 10 kW for 10 s
    rows = "\n".join(f"{k},{20},{400},{25}" for k in range(11))
    rec = load_recording(_csv(tmp_path, "time_s,speed_mph,battery_voltage_v,battery_current_a\n" + rows))
    assert rec.speed_mps[3] == pytest.approx(20 * 0.44704)
    assert rec.energy_kwh("battery_power_kw") == pytest.approx(10 * 10 / 3600)


def test_generic_fuel_flow_uses_given_fuel(tmp_path):
    rows = "\n".join(f"{k},10,1.0" for k in range(11))  # 1 cc/s for 10 s = 10 mL
    p = _csv(tmp_path, "time_s,speed_mps,fuel_flow_cc_per_s\n" + rows)
    diesel = load_recording(p, fuel_density_kg_per_l=0.832, fuel_lhv_kj_per_kg=42_800.0)
    assert diesel.energy_kwh("fuel_power_kw") == pytest.approx(10 * 0.832 * 42.8 / 3600, rel=1e-12)


def test_nan_and_gap_reported(tmp_path):
    lines = ["time_s,speed_mps,battery_power_kw,ambient_temp_c"]
    for k in range(30):
        if 10 <= k < 20:
            continue  # 10 s gap
        p = "" if k == 5 else "5"
        lines.append(f"{k},{10},{p},{20 if k != 7 else 'NaN'}")
    rec = load_recording(_csv(tmp_path, "\n".join(lines)))
    assert any("gap of 11 s" in n for n in rec.notes)
    assert any("battery_power_kw: 1 missing" in n for n in rec.notes)
    assert any("ambient_temp_c: 1 missing" in n for n in rec.notes)
    np.testing.assert_allclose(rec.channels["battery_power_kw"], 5.0)
    np.testing.assert_allclose(np.diff(rec.time_s), 1.0)
    assert len(rec.time_s) == 30


def test_xlsx(tmp_path):
    wb = openpyxl.Workbook()
    ws = wb.active
    ws.title = "log"
    ws.append(["time_s", "speed_mps", "fuel_power_kw", "soc_pct"])
    for k in range(11):
        ws.append([k, 5.0, 20.0, 50])
    ws.append([11, 5.0, "oops", 50])
    p = Path(tmp_path) / "r.xlsx"
    wb.save(p)
    with pytest.raises(InputError) as exc:
        load_recording(p)
    prob = exc.value.problems[0]
    assert prob.sheet == "log" and prob.cell == "C13" and "not a number" in prob.message
    ws.delete_rows(13)
    wb.save(p)
    rec = load_recording(p)
    assert rec.energy_kwh("fuel_power_kw") == pytest.approx(20 * 10 / 3600)
    np.testing.assert_allclose(rec.channels["soc"], 0.5)


@pytest.mark.parametrize("text, what", [
    ("time_s,fuel_power_kw\n0,1\n1,1\n", "no speed column"),
    ("time_s,speed_mps\n0,1\n1,1\n", "no measured energy channel"),
    ("time_s,speed,fuel_power_kw\n0,1,1\n1,1,1\n", "no unit"),
    ("time_s,speed_fps,fuel_power_kw\n0,1,1\n1,1,1\n", "unknown unit"),
    ("time_s,speed_mps,fuel_power_kw\n0,1,1\n1,x,1\n", "not a number"),
    ("time_s,speed_mps,fuel_power_kw\n0,1,1\n2,1,1\n1,1,1\n", "backwards"),
    ("time_s,speed_mps,battery_power_kw,soc\n0,1,1,80\n1,1,1,79\n", "soc_pct"),
    ("", "empty"),
])
def test_bad_input(tmp_path, text, what):
    with pytest.raises(InputError, match=what):
        load_recording(_csv(tmp_path, text))


def test_unparsable_xlsx(tmp_path):
    p = Path(tmp_path) / "broken.xlsx"
    p.write_bytes(b"not a zip file")
    with pytest.raises(InputError, match="cannot open"):
        load_recording(p)


def test_detect_format():
    assert detect_format(["Time[s]", "Eng_FuelFlow_Direct_DI[ccps]", "Dyno_Spd[mph]"]) == "anl_d3"
    assert detect_format(["time_s", "speed_mps", "fuel_power_kw"]) == "generic"


def test_camry_cold_start_costs_fuel(camry_recordings):
    # 61811011: cold-start UDDS, key-off soak, the same UDDS hot.  Bag 1 (first 505 s) cold vs the same
    # 505 s hot: published FTP cold-start penalties of gasoline cars are ~5-20 % more fuel on bag 1
    rec = load_recording(camry_recordings / "61811011 Test Data.txt")
    v = rec.speed_mps
    # locate the hot repeat: the lag at which the speed trace best matches bag 1 (dyno idle speed is
    # not exactly zero, so standstill detection alone is fragile)
    lags = np.arange(1369, len(v) - 505)
    sse = [np.sum((v[lag:lag + 506] - v[:506]) ** 2) for lag in lags]
    t_hot = rec.time_s[lags[int(np.argmin(sse))]]
    assert 1369 + 500 < t_hot < 1369 + 800  # after a ~10 min soak
    cold = rec.clip(0, 505)
    hot = rec.clip(t_hot, t_hot + 505)
    # both bags drive the same trace: distances agree within 1 %
    assert cold.dist_m == pytest.approx(hot.dist_m, rel=0.01)
    penalty = cold.energy_kwh("fuel_power_kw") / hot.energy_kwh("fuel_power_kw") - 1
    assert 0.05 < penalty < 0.20


def test_datetime_time_column(tmp_path):
    # loggers often write wall-clock stamps: 0.5 s apart here, 5 kW for 10 s = 0.013889 kWh
    rows = "\n".join(f"2024-03-01 10:00:{k * 0.5:06.3f},{10},{5}" for k in range(21))
    rec = load_recording(_csv(tmp_path, "timestamp,speed_mps,battery_power_kw\n" + rows))
    assert rec.time_s[-1] == 10 and len(rec.time_s) == 11
    assert rec.energy_kwh("battery_power_kw") == pytest.approx(5 * 10 / 3600)
    assert any("date-time" in n for n in rec.notes)
    bad = "timestamp,speed_mps,battery_power_kw\nmonday,1,1\ntuesday,1,1\n"
    with pytest.raises(InputError, match="not a number"):
        load_recording(_csv(tmp_path, bad))


def test_units_header_row(tmp_path):
    text = "time,speed,fuel_power\ns,km/h,kW\n0,36,10\n1,36,10\n2,36,10\n"
    rec = load_recording(_csv(tmp_path, text))
    np.testing.assert_allclose(rec.speed_mps, 10.0)
    assert rec.energy_kwh("fuel_power_kw") == pytest.approx(20 / 3600)
    assert "second header row read as units" in rec.notes
    with pytest.raises(InputError) as exc:
        load_recording(_csv(tmp_path, "time,speed,fuel_power\ns,km/h,kW\n0,36,10\n1,x,10\n"))
    assert exc.value.problems[0].row == 4  # file line of the bad cell, counting both header rows
