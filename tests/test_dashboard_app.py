"""The Panel app in-process (no browser): it builds, its Bokeh models carry the data, and the
example notebook runs end to end."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

pn = pytest.importorskip("panel")
from bokeh.document import Document  # noqa: E402

from fastsim_panel.dashboard.app import Dashboard  # noqa: E402
from fastsim_panel.units import MPS_PER_MPH  # noqa: E402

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
    nbformat = pytest.importorskip("nbformat")
    nbclient = pytest.importorskip("nbclient")
    nb = nbformat.read(REPO / "examples" / "dashboard.ipynb", as_version=4)
    nbclient.NotebookClient(nb, timeout=600, kernel_name="python3",
                            resources={"metadata": {"path": str(tmp_path)}}).execute()
    import openpyxl

    wb = openpyxl.load_workbook(tmp_path / "dashboard_results.xlsx")
    assert "Summary" in wb.sheetnames
    outputs = "".join(o.get("text", "") for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", []))
    assert "must be >= 0" in outputs  # the refused edit printed its reason


def test_app_builds_and_says_so_when_a_part_is_missing(monkeypatch):
    from fastsim_panel.dashboard import state as st

    monkeypatch.setitem(st.PARTS, "workbook", ("fastsim_panel.no_such_part", "load_workbook", "vehicle workbook reader"))
    monkeypatch.setitem(st.PARTS, "diagnose", ("fastsim_panel.no_such_diag", "diagnose", "mismatch diagnosis"))
    dash = Dashboard()
    layout = dash.view()
    doc = Document()
    doc.add_root(layout.get_root(doc))
    text = st.missing_part("workbook", "diagnose")
    assert "vehicle workbook reader" in text and "mismatch diagnosis" in text
    assert dash.state.store.vehicles == {} and dash.state.load_error
    # the Run page refuses to run with a message instead of raising
    assert dash.state.attempt(dash.state.runs.run) is None and dash.state.message_kind == "danger"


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
