"""The dashboard state behind issue #25's fixes, without a server or a browser.

Run (trace-miss warning, a plug-in's CD/CS), Traces (which runs are drawn, their CSV), Thermal
(components per powertrain, penalty in %), Export (nothing to export) and the message area
(an error goes with a later success).  Expected values come from definitions outside the code:
the cycle files, unit definitions, FASTSim's 1 m/s trace-miss tolerance, what each powertrain has.
"""

from __future__ import annotations

import csv
import io
from pathlib import Path
from types import SimpleNamespace

import pytest

from fastsim_panel.dashboard import state as st
from fastsim_panel.errors import InputError
from fastsim_panel.vehicle import Powertrain

CYCLES = Path(st.__file__).resolve().parents[2] / "data" / "cycles"  # the bundled cycle files
MPS_PER_MPH = 0.44704  # exact by definition of the mile and the hour
BEV, CONV, PHEV = "2017 CHEVROLET Bolt", "2016 TOYOTA Corolla 4cyl 2WD", "2016 CHEVROLET Volt"


@pytest.fixture(scope="module")
def app():
    return st.DashboardState()


@pytest.fixture(scope="module")
def ran(app):
    """Corolla, Bolt and Volt on US06 and accel (6 runs, no label values)."""
    app.runs.settings.param.update(vehicles=[CONV, BEV, PHEV], cycles=["us06", "accel"], with_label=False)
    app.runs.run()
    return app


def _cycle_mps(name: str) -> list[float]:
    with open(CYCLES / f"{name}.csv", newline="", encoding="utf-8-sig") as fh:
        return [float(r["cycMps"]) for r in csv.DictReader(fh)]


def test_runs_that_miss_their_trace_are_named(ran):
    misses = dict(ran.runs.trace_misses())
    # accel asks for 0 to 90 mph at once (its file): no car follows it within 1 m/s
    assert max(_cycle_mps("accel")) > 35.0
    assert {f"{v} | accel" for v in (CONV, BEV, PHEV)} <= set(misses)
    assert f"{BEV} | us06" not in misses  # a 150 kW motor follows US06
    assert all(m > st.TRACE_MISS_TOL_MPS for m in misses.values())
    summary = {(r.vehicle, r.cycle): r.trace_miss_mps for r in ran.runs.summary_frame().itertuples()}
    assert {k for k, m in summary.items() if m > 1.0} == {tuple(k.split(" | ")) for k in misses}
    assert st.TRACE_MISS_TOL_MPS == 1.0  # FASTSim 2's SimDriveParams.trace_miss_speed_mps_tol
    assert "could not follow the cycle's speed trace" in ran.runs.message


def test_a_plugin_from_a_full_battery_is_charge_depleting(ran):
    frame = ran.runs.summary_frame()
    modes = {(r.vehicle, r.cycle): r.charge_mode for r in frame.itertuples()}
    # the engine starts a PHEV at its maximum SOC: on US06 the battery supplies energy (CD)
    assert modes[(PHEV, "us06")] == "CD"
    assert modes[(CONV, "us06")] == "" and modes[(BEV, "us06")] == ""
    # CS by the J1711 criterion: net battery discharge at most 1 % of the fuel energy
    fake = SimpleNamespace(vehicle=SimpleNamespace(powertrain=Powertrain.PHEV),
                           summary={"fuel_kwh": 10.0, "battery_kwh": 0.09})
    assert st.charge_mode(fake) == "CS"
    fake.summary["battery_kwh"] = 0.11
    assert st.charge_mode(fake) == "CD"


def test_traces_first_choice_has_every_powertrain_and_the_choice_is_drawn(ran):
    # 6 runs in workbook order; the first choice holds them all (fewer than 8)
    assert len(ran.traces.runs) == 6
    results = [SimpleNamespace(vehicle=SimpleNamespace(powertrain=pt)) for pt in
               [Powertrain.CONV] * 10 + [Powertrain.BEV] * 3]
    picked = st.traces.first_choice(results, 8)
    assert len(picked) == 8 and {10, 11, 12} <= set(picked)  # the BEVs after ten conventional cars
    ran.traces.runs = [f"{BEV} | us06", f"{CONV} | us06"]
    results, labels = ran.traces.chosen()
    assert set(labels) == {f"{BEV} | us06", f"{CONV} | us06"}
    rows = list(csv.DictReader(io.StringIO(ran.traces.csv_bytes().decode())))
    assert {r["run"] for r in rows} == set(labels)
    target = _cycle_mps("us06")
    bolt = [r for r in rows if r["run"] == f"{BEV} | us06"]
    assert len(bolt) == len(target)
    assert all(abs(float(r["cyc_speed_mph"]) * MPS_PER_MPH - t) < 1e-9 for r, t in zip(bolt, target, strict=True))
    assert bolt[0]["powertrain"] == "BEV" and "speed_mph" in bolt[0] and "fuel_cum_kwh" in bolt[0]


def test_thermal_components_and_penalty_per_powertrain(app):
    assert not {"engine_temp_c", "catalyst_temp_c", "fc_eff_factor"} & set(st.thermal_components(Powertrain.BEV))
    assert not {"battery_temp_c", "motor_temp_c"} & set(st.thermal_components(Powertrain.CONV))
    assert {"engine_temp_c", "battery_temp_c"} <= set(st.thermal_components(Powertrain.PHEV))
    th = app.thermal
    th.param.update(vehicle=BEV, cycle="udds", ambient_temp_c=-7.0)
    th.run()
    penalty = st.cold_start_penalty_pct(th.cold, th.hot)
    assert set(penalty) == {"electricity"}
    # by its definition: 100 (cold / hot - 1) of the battery's net discharge
    assert penalty["electricity"] == pytest.approx(
        100.0 * (th.cold.summary["battery_kwh"] / th.hot.summary["battery_kwh"] - 1.0), rel=1e-12)
    assert penalty["electricity"] > 0.0  # heating a cold cabin costs electricity
    hot = st.thermal_channels(th.hot)
    assert hot["battery_temp_c"][0] == 22.0 and hot["motor_temp_c"][0] == 22.0  # warm, not -7


def test_nothing_to_export_is_an_error_message_and_an_error_goes_with_a_later_success():
    app = st.DashboardState()
    with pytest.raises(InputError):
        st.summary_csv_bytes(app.runs)
    assert app.attempt(lambda: st.results_workbook_bytes(app.runs)) is None
    assert app.message_kind == "danger" and "run a simulation first" in app.message
    assert app.attempt(lambda: 42) == 42  # a later success
    assert app.message == ""


def test_a_rerun_of_the_same_runs_redraws_the_traces():
    app = st.DashboardState()
    app.runs.settings.param.update(vehicles=[CONV], cycles=["udds"], with_label=False)
    app.runs.run()
    seen = []
    app.traces.param.watch(lambda e: seen.append(e.new), "runs")
    app.runs.run()  # same vehicle and cycle: same legend names, new results
    assert seen == [[f"{CONV} | udds"]]
    assert app.traces.chosen()[0][0] is app.runs.results[0]
