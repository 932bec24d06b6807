"""Logger files read as they come: Car Scanner, LeafSpy, Torque Pro, generic OBD-II (KIT), drives, errors.

Expected values come from the files' own cells (read here with the csv module) or from the
invented values written by tests/data/recordings/loggers/make_samples.py, never from the reader.
"""

import csv
from pathlib import Path

import numpy as np
import pytest

from fastsim_panel.errors import InputError
from fastsim_panel.recordings import (
    channels,
    detect_format,
    list_drives,
    load_drives,
    load_recording,
    maf,
)

DATA = Path(__file__).parent / "data" / "recordings"
LOGGERS = DATA / "loggers"
CARSCANNER = LOGGERS / "carscanner_layout_sample.csv"
KIT = DATA / "kit" / "2017-07-14_Seat_Leon_KA_KA_Frei_first_480s.csv"
LHV = 18344 * 2.326  # kJ/kg, gasoline (the reader's default)


def _column(path, name, encoding="utf-8"):
    """(row index, value) of the non-empty cells of a column, read with the csv module."""
    with open(path, encoding=encoding, newline="") as fh:
        rows = list(csv.reader(fh))
    j = rows[0].index(name)
    return [(k, r[j]) for k, r in enumerate(rows[1:]) if j < len(r) and r[j].strip() not in ("", "-")]


def _clock_s(text):
    h, m, s = text.split(":")
    return int(h) * 3600 + int(m) * 60 + float(s)


# ---- Car Scanner -----------------------------------------------------------------------------


def test_carscanner_sample_as_it_comes():
    rec = load_recording(CARSCANNER)
    assert rec.source_format == "carscanner" and rec.energy_channel == "battery_power_kw"
    # the file runs from 23:59:20.086 to 00:00:10.393: 50.3 s across midnight -> a 0..50 s grid
    assert rec.time_s[-1] == 50 and np.all(np.diff(rec.time_s) == 1)
    assert any("passes midnight" in n for n in rec.notes)
    # "Ambient temperature (℃)" is recognised: every reading is 4 ℃
    np.testing.assert_allclose(rec.channels["ambient_temp_c"], 4.0)
    np.testing.assert_allclose(rec.channels["soc"], 0.715)  # State of charge (%) = 71.5 in every reading
    speeds = [float(v) for _, v in _column(CARSCANNER, "Vehicle speed (km/h)")]
    # 1 s means of a trace interpolated between readings stay inside the readings' range
    assert rec.speed_mps.max() <= max(speeds) / 3.6 + 1e-9
    assert rec.speed_mps.max() > 0.95 * max(speeds) / 3.6
    # energy: the HV power readings integrated over their own clock times (trapezoid), vs the
    # recording; the recording also holds the first/last reading to the grid's ends (< 1.5 s of ~1 kW)
    pw = _column(CARSCANNER, "HV EV Battery Power (kW)")
    stamps = _column(CARSCANNER, "time")
    t = np.array([_clock_s(stamps[k][1]) for k, _ in pw])
    t = np.where(t < 43200, t + 86400, t)
    e_kwh = np.trapezoid([float(v) for _, v in pw], t) / 3600
    assert rec.energy_kwh("battery_power_kw") == pytest.approx(e_kwh, abs=1.5 * 2.0 / 3600)
    assert rec.source_step_s == pytest.approx(1.0, abs=0.1) and not rec.coarse and not rec.fuel_is_maf_proxy


def test_carscanner_midnight_changes_nothing():
    night = load_recording(LOGGERS / "carscanner_drive_midnight.csv")
    day = load_recording(LOGGERS / "carscanner_drive_daytime.csv")  # the same rows, clock 11 h earlier
    np.testing.assert_array_equal(night.time_s, day.time_s)
    # the same readings at times 11 h apart: equal to the float round-off of ~86,000 s stamps
    np.testing.assert_allclose(night.speed_mps, day.speed_mps, rtol=0, atol=1e-6)
    assert night.channels.keys() == day.channels.keys()
    for ch in night.channels:
        np.testing.assert_allclose(night.channels[ch], day.channels[ch], rtol=1e-6, atol=1e-6, err_msg=ch)
    assert any("passes midnight" in n for n in night.notes)
    assert not any("passes midnight" in n for n in day.notes)


def test_carscanner_units_from_names(tmp_path):
    # mph, W, °F and a °C spelt with a mis-decoded degree sign: 1 row per reading, clock times
    header = 'time,"Vehicle speed (mph)","HV EV Battery Power (W)","Ambient temperature (°F)","Battery DC Voltage (V)"\n'
    rows = []
    for k in range(12):
        rows += [f"10:00:{k:02d}.100,{20},,,", f"10:00:{k:02d}.400,,{15000},,", f"10:00:{k:02d}.700,,,{50},"]
    p = tmp_path / "cs.csv"
    p.write_text(header + "\n".join(rows) + "\n", encoding="utf-8")
    rec = load_recording(p)
    assert rec.source_format == "carscanner"
    np.testing.assert_allclose(rec.speed_mps, 20 * 0.44704)
    np.testing.assert_allclose(rec.channels["battery_power_kw"], 15.0)
    np.testing.assert_allclose(rec.channels["ambient_temp_c"], 10.0)  # 50 °F = 10 °C


def test_unit_parsing_table():
    assert channels.split_name_unit("Speed (OBD)(km/h)") == ("speed (obd)", "km/h")
    assert channels.split_name_unit("Engine Coolant Temperature [Â°C]") == ("engine coolant temperature", "°c")
    assert channels.split_name_unit("Pack Volts") == ("pack volts", None)
    assert channels.unit_factor("power", "250w") == (0.25, 0.0)  # LeafSpy: 250 W per count
    assert channels.unit_factor("power", "100W") == (0.1, 0.0)
    f, o = channels.unit_factor("temperature", "°F")
    assert f * 212 + o == pytest.approx(100.0) and f * 32 + o == pytest.approx(0.0, abs=1e-12)
    assert channels.unit_factor("temperature", "℃") == (1.0, 0.0)
    assert channels.unit_factor("speed", "km/h")[0] == pytest.approx(1 / 3.6)
    assert channels.unit_factor("speed", "furlongs/fortnight") is None


# ---- LeafSpy ---------------------------------------------------------------------------------


def test_leafspy_two_drives_listed_and_chosen():
    path = LOGGERS / "leafspy_layout_sample.csv"
    drives = list_drives(path)
    # make_samples.py: drive 1 covers t = 0..600 s, then 20 min off, drive 2 t = 600..900 s; rows every 5-7 s
    assert [d.number for d in drives] == [1, 2]
    assert 590 <= drives[0].duration_s < 600 and 290 <= drives[1].duration_s < 300
    assert drives[1].start_s == pytest.approx(600 + 1800, abs=7)
    with pytest.raises(InputError, match=r"holds 2 drives.*--drive N") as exc:
        load_recording(path)
    assert len(exc.value.problems) == 1 and "\n" not in str(exc.value)
    with pytest.raises(InputError, match="no drive 3"):
        load_recording(path, drive=3)
    recs = load_drives(path)
    assert [r.drive for r in recs] == [1, 2] and recs[1].name.endswith("#2")
    assert recs[1].duration_s == pytest.approx(drives[1].duration_s, abs=1.0)


def test_leafspy_channels_and_units():
    rec = load_recording(LOGGERS / "leafspy_layout_sample.csv", drive=1)
    assert rec.source_format == "leafspy" and rec.energy_channel == "battery_power_kw"
    ch = rec.channels
    np.testing.assert_allclose(ch["ambient_temp_c"], (84 - 32) * 5 / 9)  # Ambient 84 °F
    np.testing.assert_allclose(ch["ac_power_kw"], 0.5)  # A/C Pwr(250w) = 2 counts
    np.testing.assert_allclose(ch["aux_power_kw"], 0.3)  # Aux Pwr(100w) = 3 counts
    assert ch["soc"][0] == pytest.approx(0.65)  # SOC 650000 x 0.0001 % = 65 %
    assert ch["latitude_deg"][0] == pytest.approx(9 + 55.8 / 60)  # "9 55.80000"
    assert ch["longitude_deg"][0] == pytest.approx(-(84 + 6.0 / 60))  # "-84 6.00000"
    # Pack Volts x Pack Amps (positive = discharge): the first row is 370.00 V x 1.622 A
    assert ch["battery_power_kw"][0] == pytest.approx(370.0 * 1.622 / 1000, rel=1e-6)
    assert ch["battery_power_kw"][rec.speed_mps > 5].mean() > 0
    # rows every 5-7 s: coarse, brought to 1 s, the recording says so and keeps the rate
    assert rec.coarse and 5.0 <= rec.source_step_s <= 7.0
    assert np.all(np.diff(rec.time_s) == 1)
    assert any(n.startswith("coarse sampling") for n in rec.notes)


def test_leafspy_continuation_file_without_header():
    rec = load_recording(LOGGERS / "leafspy_layout_sample_2.csv")
    assert rec.source_format == "leafspy"
    assert any("no header line" in n for n in rec.notes)
    assert rec.channels["battery_voltage_v"][0] == pytest.approx(370.0)  # the first line's Pack Volts


# ---- Torque Pro ------------------------------------------------------------------------------


def test_torque_repeated_header_and_fuel_flow():
    path = LOGGERS / "torque_layout_sample.csv"
    assert [d.number for d in list_drives(path)] == [1, 2]
    rec = load_recording(path, drive=1)
    assert rec.source_format == "torque" and rec.energy_channel == "fuel_power_kw"
    assert not rec.fuel_is_maf_proxy  # a fuel-flow PID is logged: it is used, not the MAF
    # drive 1 = data rows 1-500 at 1 s; l/hr x 0.743 kg/L x LHV, rectangle sum vs the reader's
    # trapezoid over 499 s (and '-' cells interpolated): within 1 %
    flow = dict(_column(path, "Fuel flow rate/hour(l/hr)"))
    lph = np.array([float(flow[k]) if k in flow else np.nan for k in range(500)])
    lph = np.interp(np.arange(500), np.flatnonzero(~np.isnan(lph)), lph[~np.isnan(lph)])
    e_kwh = np.sum(lph[1:]) / 3600 * 0.743 * LHV / 3600
    assert rec.energy_kwh("fuel_power_kw") == pytest.approx(e_kwh, rel=0.01)
    speed = np.array([float(v) for _, v in _column(path, "Speed (OBD)(km/h)")[:500]]) / 3.6
    # rows already 1 s apart: the grid is the rows' own times, readings kept as they are
    np.testing.assert_allclose(rec.speed_mps, speed, atol=1e-12)


# ---- generic OBD-II (KIT, fuel from MAF) -----------------------------------------------------


def test_kit_obd_reads_with_maf_proxy():
    rec = load_recording(KIT)
    assert rec.source_format == "obd" and rec.energy_channel == "fuel_power_kw"
    assert rec.fuel_is_maf_proxy and any("MAF proxy" in n for n in rec.notes)
    assert {"engine_temp_c", "ambient_temp_c", "engine_speed_rpm", "pedal", "throttle"} <= rec.channels.keys()
    # the file's stamps run 08:19:47.605 .. 08:27:47.9 (10 Hz rows): 480 s
    assert rec.time_s[-1] == 480 and rec.source_step_s < 0.2
    cut = rec.channels["fuel_rate_g_per_s"] == 0
    fed = ~cut & (rec.channels["maf_g_per_s"] > 0)
    np.testing.assert_allclose(rec.channels["fuel_rate_g_per_s"][fed], rec.channels["maf_g_per_s"][fed] / 14.7)
    # the cut-off seconds obey the stated rule: above 1200 rpm, decelerating
    rpm, v = rec.channels["engine_speed_rpm"], rec.speed_mps
    assert cut.any() and np.all(rpm[cut] > 1200) and np.all(np.gradient(v)[cut] < -0.1)
    diesel = load_recording(KIT, air_fuel_ratio=14.5)
    assert diesel.energy_kwh("fuel_power_kw") == pytest.approx(rec.energy_kwh("fuel_power_kw") * 14.7 / 14.5)


def _obd_file(tmp_path, rpm):
    rows = ["Time,Vehicle Speed Sensor [km/h],Air Flow Rate from Mass Flow Sensor [g/s],Engine RPM [RPM],"
            "Accelerator Pedal Position D [%]"]
    for k in range(40):
        v = 50 if k < 20 else 50 - 2 * (k - 20)  # steady, then -2 km/h per s (-0.56 m/s2)
        pedal = 20 if k < 20 else 14  # off the pedal while decelerating
        rows.append(f"12:00:{k:02d}.000,{v},{10.0},{rpm},{pedal}")
    p = tmp_path / f"obd_{rpm}.csv"
    p.write_text("\n".join(rows) + "\n", encoding="utf-8")
    return p


def test_maf_cutoff_rule(tmp_path):
    over = load_recording(_obd_file(tmp_path, 2000))
    fuel = over.channels["fuel_rate_g_per_s"]
    # steady at 50 km/h: 10 g/s air / 14.7; decelerating off the pedal above 1200 rpm: cut
    np.testing.assert_allclose(fuel[2:18], 10 / 14.7)
    np.testing.assert_allclose(fuel[22:38], 0.0)
    idle = load_recording(_obd_file(tmp_path, 900))  # below the cut-off engine speed: fuelled
    np.testing.assert_allclose(idle.channels["fuel_rate_g_per_s"], 10 / 14.7)
    assert maf.overrun_cutoff(np.ones(5), 1.0, None, None, None) is None  # no rpm: no cut-off


# ---- unknown layouts, other formats ----------------------------------------------------------


@pytest.mark.parametrize("header", [
    "foo,bar,baz",
    "Zeit,Geschwindigkeit [km/h],Leistung [kW]",
    "Date/Time,Speed,Pack Volts",
    "time,Vehicle speed (km/h),Engine RPM (rpm)",
    "GPS Time,Device Time,Speed (OBD)(km/h)",
])
def test_unknown_layout_one_line(tmp_path, header):
    p = tmp_path / "x.csv"
    p.write_text(header + "\n" + ",".join("1" for _ in header.split(",")) + "\n"
                 + ",".join("2" for _ in header.split(",")) + "\n", encoding="utf-8")
    with pytest.raises(InputError) as exc:
        load_recording(p)
    assert len(exc.value.problems) == 1
    msg = str(exc.value)
    assert "\n" not in msg
    for col in header.split(","):
        assert col in msg  # every column found is named
    assert "energy" in msg


def test_unknown_generic_layout_names_every_format(tmp_path):
    p = tmp_path / "x.csv"
    p.write_text("foo,bar\n1,2\n3,4\n", encoding="utf-8")
    with pytest.raises(InputError) as exc:
        load_recording(p)
    msg = str(exc.value)
    for fmt in ("generic", "carscanner", "leafspy", "torque", "obd"):
        assert f"{fmt}" in msg
    assert "'vehicle speed'" in msg and "'pack volts' + 'pack amps'" in msg


def test_issue_23_car_scanner_ev_header_is_read(tmp_path):
    # the header of the issue's Car Scanner EV log, not renamed
    p = tmp_path / "ev.csv"
    p.write_text('time,"Vehicle speed (km/h)","HV EV Battery Power (kW)","Battery DC Voltage (V)",'
                 '"Battery DC Current (A)","Ambient temperature (℃)"\n'
                 "23:59:58.000,36,,,,\n23:59:58.500,,2.0,,,\n23:59:59.000,,,400,,\n23:59:59.500,,,,5,\n"
                 "00:00:00.000,,,,,7\n00:00:01.000,36,,,,\n00:00:01.500,,2.0,,,\n", encoding="utf-8")
    rec = load_recording(p)
    assert detect_format(['time', 'Vehicle speed (km/h)', 'HV EV Battery Power (kW)']) == "carscanner"
    assert rec.time_s[-1] == 3  # 23:59:58.0 -> 00:00:01.5 = 3.5 s
    np.testing.assert_allclose(rec.speed_mps, 10.0)
    np.testing.assert_allclose(rec.channels["battery_power_kw"], 2.0)  # the power column, not V x I
    np.testing.assert_allclose(rec.channels["ambient_temp_c"], 7.0)


def test_single_recording_formats_have_one_drive():
    d3 = DATA / "61811012 Test Data.txt"
    drives = list_drives(d3)
    assert len(drives) == 1 and drives[0].number == 1
    with pytest.raises(InputError, match="no drive 2"):
        load_recording(d3, drive=2)
    rec = load_recording(d3)
    assert rec.source_step_s == pytest.approx(0.1) or rec.source_step_s == pytest.approx(1.0)
    i3 = load_recording(DATA / "TripA01_first_300s.csv")
    assert i3.source_step_s == pytest.approx(0.1) and not i3.coarse and not i3.fuel_is_maf_proxy


def test_unknown_option_refused():
    with pytest.raises(TypeError, match="air_fuel_ratio"):
        load_recording(CARSCANNER, air_fuel=14.7)


def test_leafspy_reversing_and_added_columns(tmp_path):
    lines = (LOGGERS / "leafspy_layout_sample.csv").read_text(encoding="utf-8").splitlines()
    j = lines[0].split(",").index("Speed")
    rows = [r.split(",") for r in lines[1:61]]  # drive 1 only (t < 600 s)
    rows[10][j] = "-3.6"  # LeafSpy writes the speed negative when reversing
    rows[30] += ["0.0", "0.0", "1"]  # the app added columns (Speed1, Speed2, Wiper Status) mid-file
    p = tmp_path / "Log_X_170101_AAAAA.csv"
    p.write_text("\n".join([lines[0]] + [",".join(r) for r in rows]) + "\n", encoding="utf-8")
    rec = load_recording(p)
    assert rec.speed_mps.min() >= 0
    assert any("1 negative readings (reversing)" in n for n in rec.notes)
    assert any("extra cells are ignored" in n for n in rec.notes)
    # the reversing row counts as 1 m/s forward: the 1 s mean ending at its time is the mean of a
    # ramp from the previous row (>= 0, 5-7 s earlier) to 1 m/s, so at least 0.8 m/s
    epoch = lines[0].split(",").index("epoch time")
    t_row = int(rows[10][epoch]) - int(rows[0][epoch])
    assert rec.speed_mps[t_row] >= 0.8 - 1e-9


# ---- end to end: each format diagnosed as it comes -------------------------------------------


@pytest.mark.parametrize("path, vehicle, drive", [
    (LOGGERS / "carscanner_drive_midnight.csv", "2017 CHEVROLET Bolt", None),
    (LOGGERS / "leafspy_layout_sample.csv", "2016 Leaf 24 kWh", 1),
    (LOGGERS / "torque_layout_sample.csv", "2020 VW Golf 1.5TSI", 1),
    (KIT, "2020 VW Golf 1.5TSI", None),
])
def test_logger_files_get_a_baseline(path, vehicle, drive):
    import fastsim_panel as fp

    rec = load_recording(path, drive=drive)
    rep = fp.diagnose(rec, vehicle, effects=[])  # the baseline only: model vs the recorded energy
    assert np.isfinite(rep.baseline["energy_error_pct"]) and rep.baseline["rmse_kw"] > 0


def test_midnight_crossing_diagnosed_like_daytime():
    import fastsim_panel as fp

    night = fp.diagnose(load_recording(LOGGERS / "carscanner_drive_midnight.csv"), "2017 CHEVROLET Bolt", effects=[])
    day = fp.diagnose(load_recording(LOGGERS / "carscanner_drive_daytime.csv"), "2017 CHEVROLET Bolt", effects=[])
    assert night.baseline["energy_error_pct"] == pytest.approx(day.baseline["energy_error_pct"], abs=1e-6)


def test_cli_diagnose_picks_a_drive(capsys):
    from fastsim_panel.cli import main

    path = str(LOGGERS / "leafspy_layout_sample.csv")
    assert main(["diagnose", path, "--vehicle", "2016 Leaf 24 kWh", "--drive", "1", "--effects", "hvac_load"]) == 0
    assert "energy error" in capsys.readouterr().out
    assert main(["diagnose", path, "--vehicle", "2016 Leaf 24 kWh"]) != 0
    assert "holds 2 drives" in capsys.readouterr().err


def test_logger_clock_jitter_dropped_but_a_real_step_back_refused(tmp_path):
    head = "Time,Vehicle Speed Sensor [km/h],Air Flow Rate from Mass Flow Sensor [g/s]\n"
    rows = [f"12:00:{k:02d}.000,36,5" for k in range(20)]
    rows.insert(11, "12:00:09.600,36,5")  # 0.4 s before the row above it (12:00:10): clock jitter
    p = tmp_path / "j.csv"
    p.write_text(head + "\n".join(rows) + "\n", encoding="utf-8")
    rec = load_recording(p)
    assert rec.time_s[-1] == 19 and any("clock jitter" in n for n in rec.notes)
    rows[11] = "12:00:04.000,36,5"  # 6 s back: not jitter
    p.write_text(head + "\n".join(rows) + "\n", encoding="utf-8")
    with pytest.raises(InputError, match="time goes backwards") as exc:
        load_recording(p)
    assert exc.value.problems[0].row == 13  # file line of the row stamped 12:00:04


def test_torque_gps_time_when_no_device_time(tmp_path):
    # a log without 'Device Time': Java Date.toString() stamps with the phone's zone
    head = "GPS Time,Longitude,Latitude,Speed (OBD)(km/h),Mass Air Flow Rate(g/s),Engine RPM(rpm)\n"
    rows = [f"Tue Sep 03 23:59:{50 + k:02d} GMT+02:00 2019,8.4,49.0,36,5,900" for k in range(10)]
    rows += [f"Wed Sep 04 00:00:{k:02d} GMT+02:00 2019,8.4,49.0,36,5,900" for k in range(10)]
    p = tmp_path / "trackLog.csv"
    p.write_text(head + "\n".join(rows) + "\n", encoding="utf-8")
    rec = load_recording(p)
    assert rec.source_format == "torque" and rec.time_s[-1] == 19 and np.all(np.diff(rec.time_s) == 1)
    assert rec.fuel_is_maf_proxy  # no fuel-flow PID: fuel from the MAF
    from fastsim_panel.recordings._table import read_text
    from fastsim_panel.recordings.torque import gps_time_seconds

    t = gps_time_seconds(read_text(p), 0)
    assert t[0] == 1567547990.0  # 2019-09-03 21:59:50 UTC


def test_obd_fuel_rate_pid_preferred_to_maf(tmp_path):
    head = "Time,Vehicle Speed [km/h],Engine Fuel Rate [L/h],Mass Air Flow Rate [g/s]\n"
    rows = [f"08:00:{k:02d}.000,50,3.6,20" for k in range(30)]  # 3.6 L/h = 1 mL/s
    p = tmp_path / "obd.csv"
    p.write_text(head + "\n".join(rows) + "\n", encoding="utf-8")
    rec = load_recording(p)
    assert rec.source_format == "obd" and not rec.fuel_is_maf_proxy
    np.testing.assert_allclose(rec.channels["fuel_power_kw"], 1.0 * 0.743 * LHV / 1000)  # mL/s x kg/L x kJ/kg
