"""The Panel app in-process (no browser): it builds, its Bokeh models carry the data, and the
example notebook runs end to end."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from bokeh.document import Document

from fastsim_panel.dashboard.app import Dashboard
from fastsim_panel.units import MPS_PER_MPH

REPO = Path(__file__).resolve().parents[1]
COROLLA = "2016 TOYOTA Corolla 4cyl 2WD"


@pytest.fixture(scope="module")
def dash():
    return Dashboard()


def test_layout_renders_into_a_bokeh_document(dash):
    doc = Document()
    root = dash.view().get_root(doc)
    doc.add_root(root)
    names = {m.name for m in doc.models if getattr(m, "name", None)}
    assert {"trace_0", "validation_comb_mpgge"} <= names


def test_results_flow_into_the_trace_sources(dash):
    runs = dash.state.runs
    runs.settings.param.update(vehicles=[COROLLA], cycles=["udds"], with_label=False)
    runs.run()
    traces = dash.pages["Traces"].plots
    src = traces.sources[0]
    res = runs.results[0]
    assert len(src.data["time_s"]) == len(res.time_s)
    # shown in mph: the engine's m/s divided by 0.44704 (exact definition)
    assert np.allclose(src.data["speed_mph"], res.speed_mps / MPS_PER_MPH)
    # cumulative fuel energy at the end = the engine's summary fuel energy (1 s steps)
    assert src.data["fuel_cum_kwh"][-1] == pytest.approx(res.summary["fuel_kwh"], rel=1e-6)
    assert all(not r.visible for r in traces.renderers[1])  # unused overlay slots hidden


def test_refused_edit_reverts_the_cell_and_shows_the_reason(dash):
    page = dash.pages["Vehicles"]

    class Edit:  # what Tabulator sends on a cell edit
        column, row, value = "glider_kg", 0, -1.0
        old = page.table.value.loc[0, "glider_kg"]

    page.table.value.loc[0, "glider_kg"] = -1.0
    page._on_edit(Edit)
    assert page.table.value.loc[0, "glider_kg"] == Edit.old
    assert dash.state.message_kind == "danger" and "must be >= 0" in dash.state.message


@pytest.mark.slow
def test_example_notebook_runs(tmp_path):
    import nbclient
    import nbformat

    nb = nbformat.read(REPO / "examples" / "dashboard.ipynb", as_version=4)
    nbclient.NotebookClient(nb, timeout=600, kernel_name="python3",
                            resources={"metadata": {"path": str(tmp_path)}}).execute()
    import openpyxl

    wb = openpyxl.load_workbook(tmp_path / "dashboard_results.xlsx")
    assert "Summary" in wb.sheetnames
    outputs = "".join(o.get("text", "") for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", []))
    assert "must be >= 0" in outputs  # the refused edit printed its reason


def test_app_builds_and_says_so_when_the_workbook_cannot_be_loaded(tmp_path):
    missing = tmp_path / "no_such_workbook.xlsx"
    dash = Dashboard(missing)
    layout = dash.view()
    doc = Document()
    doc.add_root(layout.get_root(doc))
    assert dash.state.store.vehicles == {} and "no_such_workbook.xlsx" in dash.state.load_error
    # the Run page refuses to run with a message instead of raising
    assert dash.state.attempt(dash.state.runs.run) is None and dash.state.message_kind == "danger"


def test_served_app_builds_a_page_when_its_tab_is_first_shown():
    from fastsim_panel.dashboard.app import build_app

    layout = build_app()
    dash = layout.dashboard
    assert list(dash.pages) == ["Vehicles"]  # only the first tab is built for a new session
    doc = Document()
    doc.add_root(layout.get_root(doc))
    assert doc.get_model_by_name("trace_0") is None
    tabs = layout[2]
    tabs.active = dash.titles.index("Traces")
    assert "Traces" in dash.pages and doc.get_model_by_name("trace_0") is not None
    tabs.active = dash.titles.index("Validation")  # first view computes and draws the comparison
    assert len(doc.get_model_by_name("validation_comb_mpgge").data["vehicle"]) > 0
    assert dash.state.validation.frame is not None and dash.state.message == ""


def test_column_group_buttons_hide_and_show_workbook_groups(dash):
    page = dash.pages["Vehicles"]
    groups = page._groups()
    assert list(groups)[:3] == ["vehicle", "fuel storage", "fuel converter"]  # the workbook's group order
    page.show_groups.value = ["vehicle", "battery"]
    hidden = set(page.table.hidden_columns)
    assert "glider_kg" not in hidden and "ess_max_kwh" not in hidden
    assert "fc_max_kw" in hidden and "val_comb_mpgge" in hidden
    page.show_groups.value = list(groups)
    assert page.table.hidden_columns == []


def test_vehicles_table_opens_on_the_first_group_and_brings_in_the_others():
    """Only the shown groups' columns are in the session's table; the values are the workbook's."""
    from fastsim_panel import workbook

    dash = Dashboard()
    page = dash.pages["Vehicles"]
    first_group = workbook.COLUMNS[0].group  # the workbook's first column group
    expected = [c.name for c in workbook.COLUMNS if c.field is not None and c.group == first_group]
    assert "glider_kg" in expected and "fc_max_kw" not in expected
    assert list(page.table.value.columns) == expected
    assert page.show_groups.value == [first_group] and "fc_max_kw" in page.table.hidden_columns
    assert len(page.table.value) == len(dash.state.store.vehicles)

    page.show_groups.value = [first_group, "fuel converter"]
    assert "fc_max_kw" in page.table.value.columns and "ess_max_kwh" not in page.table.value.columns
    full = dash.state.store.frame()
    pd.testing.assert_series_equal(page.table.value["fc_max_kw"], full["fc_max_kw"])
    # an edit of a brought-in column goes through the workbook rules like any other
    page.table.value.loc[0, "fc_max_kw"] = -3.0

    class Edit:
        column, row, value, old = "fc_max_kw", 0, -3.0, full.loc[0, "fc_max_kw"]

    page._on_edit(Edit)
    assert page.table.value.loc[0, "fc_max_kw"] == Edit.old and dash.state.message_kind == "danger"

    page.all_groups_btn.clicks += 1
    assert list(page.table.value.columns) == list(full.columns) and page.table.hidden_columns == []
    assert len(full.columns) == sum(1 for c in workbook.COLUMNS if c.field is not None)


def test_validation_button_fills_the_scatter_and_the_validate_count():
    """The page's own callback (progress in chunks of 8 vehicles) over the 72 bundled vehicles."""
    import asyncio

    dash = Dashboard()
    doc = Document()
    doc.add_root(dash.view().get_root(doc))
    page = dash.pages["Validation"]
    asyncio.run(page._on_run())
    assert dash.state.message == ""  # no error shown
    names = doc.get_model_by_name("validation_comb_mpgge").data["vehicle"]
    assert len(names) > 0
    # the count `fastsim-panel validate` prints for the bundled workbook: every vehicle with a
    # published fuel economy in its sticker's unit (workbook val_comb_mpgge; val_comb_kwh_per_mile of a BEV)
    from fastsim_panel.vehicle import Powertrain

    published = sum(1 for v in dash.state.store.vehicles.values()
                    if (v.validation.comb_kwh_per_mi if v.powertrain is Powertrain.BEV
                        else v.validation.comb_mpgge) is not None)
    assert published >= 31  # the 70 FASTSim database vehicles alone have 31
    assert f"| {published} |" in page.shares.object.splitlines()[2]


def test_fleet_mode_draws_the_loaded_points_and_follows_filters(tmp_path):
    from fastsim_panel import epa

    dash = Dashboard()
    doc = Document()
    doc.add_root(dash.view().get_root(doc))
    page = dash.pages["Validation"]
    page.mode.value = page.MODES[1]
    assert page.fleet_section.visible and not page.label_section.visible
    fleet = dash.state.fleet
    vehicles = epa.build_fleet(epa.read_test_cars(REPO / "tests" / "data" / "epa" / "tstcar_subset.csv"),
                               exclude=tuple(epa.FLEET_PARTS))  # conventional vehicles and hybrids
    rows, _ = epa.validate_fleet(vehicles.vehicles, vehicles.tests, physics=[epa.Physics.BASE], progress=False)
    fleet.load_csv_bytes(rows.to_csv(index=False).encode(), "validation.csv")
    src = doc.get_model_by_name("fleet_points")
    # SOURCE.txt: 20 configurations with a warm FTP, 2 of them (Ford Bronco, Mustang) with analytically
    # derived tests only, which the default import (measured tests) rejects
    assert len(src.data["name"]) == 18
    page.fleet_filters["powertrains"].value = ["HEV"]
    assert set(src.data["powertrain"]) == {"HEV"} and len(src.data["name"]) == 3  # SOURCE.txt: 3 hybrids
    assert "**3** of 18" in page.fleet_shares.object


def test_thermal_runs_update_the_same_figures_in_place():
    """A second run replaces the data of the same Bokeh models (no new figures in the document)."""
    dash = Dashboard()
    doc = Document()
    doc.add_root(dash.view().get_root(doc))
    page = dash.pages["Thermal"]
    import asyncio

    th = dash.state.thermal
    th.param.update(vehicle="2012 Ford Fusion", cycle="udds", ambient_temp_c=-7.0)
    asyncio.run(page._on_run())
    models = {m.id for m in doc.models}
    src = doc.get_model_by_name("thermal_cold")
    assert src.data["engine_temp_c"][0] == pytest.approx(-7.0, abs=0.5)  # soaked at ambient, one step of warm-up
    th.param.update(ambient_temp_c=10.0)
    asyncio.run(page._on_run())
    assert doc.get_model_by_name("thermal_cold") is src
    assert src.data["engine_temp_c"][0] == pytest.approx(10.0, abs=0.5)
    assert {m.id for m in doc.models} == models
    # a conventional car's battery and motor stay at ambient: hidden with their legend entries
    plots = page.plots
    assert not plots.temp_lines["cold"]["battery_temp_c"].visible and plots.temp_lines["cold"]["engine_temp_c"].visible
    assert not plots.temp_items["cold"]["motor_temp_c"].visible


def test_diagnose_plot_updates_in_place():
    from fastsim_panel.dashboard import plots

    p = plots.DiagnosePlot()
    t = np.arange(5.0)
    p.update(t, t * 2, t, improved_kw=t * 1.9, windows=[(1.0, 2.0), (3.0, 4.0)], channel="fuel power [kW]")
    src = p.source
    assert list(src.data["measured"]) == [0, 2, 4, 6, 8] and p.improved.visible
    assert list(p.windows.data["start_s"]) == [1.0, 3.0] and p.figure.yaxis[0].axis_label == "fuel power [kW]"
    p.update(t[:3], t[:3], t[:3])  # a diagnosis without findings: no improved line, no windows
    assert p.source is src and len(src.data["time_s"]) == 3 and not p.improved.visible
    assert list(p.windows.data["start_s"]) == [] and np.isnan(src.data["improved"]).all()


def test_vehicles_download_is_disabled_without_vehicles_and_a_failing_callback_sends_nothing(monkeypatch):
    import asyncio

    from fastsim_panel.errors import InputError

    dash = Dashboard()
    page, store = dash.pages["Vehicles"], dash.state.store
    assert not page.download.disabled
    good = asyncio.run(page.download.callback())  # built in a worker thread
    assert good.getvalue()[:2] == b"PK"  # an .xlsx file is a zip archive
    monkeypatch.setattr(store, "workbook_bytes", lambda: (_ for _ in ()).throw(InputError("cannot write")))
    assert asyncio.run(page.download.callback()) is None
    assert dash.state.message_kind == "danger" and "cannot write" in dash.state.message
    page.download.data = None
    page.download._sync_data(None)  # what a click then does: Panel's FileDownload raised ValueError here
    assert page.download.data is None  # nothing sent to the browser
    for name in store.names():
        store.remove(name)
    assert page.download.disabled


def test_run_and_thermal_simulate_in_a_worker_thread_and_apply_results_on_the_loop(monkeypatch):
    """The server's event loop is not blocked by a simulation (it may wait minutes for the first
    numba compilation); the pages watching the results are updated from the loop's thread."""
    import asyncio
    import threading

    from fastsim_panel import engine

    dash = Dashboard()
    real, sim_threads = engine.simulate, set()

    def simulate(*args, **kwargs):
        sim_threads.add(threading.get_ident())
        return real(*args, **kwargs)

    monkeypatch.setattr(engine, "simulate", simulate)
    loop_threads: dict[str, int] = {}
    dash.state.runs.param.watch(lambda e: loop_threads.setdefault("results", threading.get_ident()), "results")
    dash.state.thermal.param.watch(lambda e: loop_threads.setdefault("cold", threading.get_ident()), "cold")
    dash.state.runs.settings.param.update(vehicles=[COROLLA], cycles=["udds"], with_label=False)
    asyncio.run(dash.pages["Run"]._on_run())
    assert len(dash.state.runs.results) == 1 and dash.state.message_kind != "danger", dash.state.message
    dash.state.thermal.param.update(vehicle=COROLLA, cycle="udds")
    asyncio.run(dash.pages["Thermal"]._on_run())
    assert dash.state.thermal.cold is not None and dash.state.thermal.hot is not None
    here = threading.get_ident()  # asyncio.run runs its loop in this thread
    assert len(sim_threads) >= 1 and here not in sim_threads
    assert loop_threads == {"results": here, "cold": here}
    assert "Done: 1 run(s)" in dash.pages["Run"].status.object
