"""The Vehicles page's "new from a similar vehicle" form (in-process, no browser) and its state.

The expectations are the values typed in and physics: a heavier copy of a car needs more
energy on UDDS (inertia and rolling resistance are proportional to mass).
"""

from __future__ import annotations

import pytest

from fastsim_panel.dashboard.app import Dashboard
from fastsim_panel.dashboard.state.vehicles import VehicleStore, spec_settings
from fastsim_panel.errors import InputError

COROLLA = "2016 TOYOTA Corolla 4cyl 2WD"
LEAF = "2016 Leaf 24 kWh"


@pytest.fixture
def store():
    s = VehicleStore()
    s.load()
    return s


def test_spec_settings_keeps_only_the_figures_that_changed(store):
    corolla = store.vehicles[COROLLA]
    figures = {"veh_override_kg": 1700.0, "drag_coef": corolla.drag_coef, "aux_kw": None}
    settings = spec_settings(corolla, figures, "fc_eff_type = Atkinson  # a hybrid-style engine\n\n")
    # aux_kw None: the Corolla's aux_kw is a number, so None empties it (FASTSim default kept out)
    assert settings == {"veh_override_kg": 1700.0, "aux_kw": "", "fc_eff_type": "Atkinson"}
    with pytest.raises(InputError, match="expected COLUMN=VALUE"):
        spec_settings(corolla, {}, "just words")


def test_new_from_adds_a_checked_vehicle(store):
    n = len(store.vehicles)
    result = store.new_from(COROLLA, "  Heavy Corolla ", {"veh_override_kg": 1900.0})
    assert result.vehicle.name == "Heavy Corolla" and len(store.vehicles) == n + 1
    assert store.vehicles["Heavy Corolla"].mass_override_kg == 1900.0
    assert store.vehicles["Heavy Corolla"].validation.comb_mpgge is None
    with pytest.raises(InputError, match="already exists"):
        store.new_from(COROLLA, "Heavy Corolla", {})
    with pytest.raises(InputError, match="wheel_rr_coef=-1: must be >= 0"):
        store.new_from(COROLLA, "Other", {"wheel_rr_coef": -1.0})
    with pytest.raises(InputError, match="unknown workbook column"):
        store.new_from(COROLLA, "Other", {"wheel_rr": 0.01})
    assert len(store.vehicles) == n + 1  # refused ones add nothing


def test_form_creates_a_vehicle_that_runs():
    dash = Dashboard()
    page, runs = dash.pages["Vehicles"], dash.state.runs
    page.like.value = COROLLA
    assert page.figures["drag_coef"].value == dash.state.store.vehicles[COROLLA].drag_coef  # prefilled
    page.new_name.value = "Heavy Corolla"
    page.figures["veh_override_kg"].value = 2000.0
    page._on_create(None)
    assert dash.state.message_kind == "success", dash.state.message
    assert "veh_override_kg: (empty) -> 2000 kg" in dash.state.message
    assert "Heavy Corolla" in page.like.options  # the new vehicle can be copied in turn
    assert runs.settings.vehicles[-1] == "Heavy Corolla"  # chosen on the Run page
    runs.settings.param.update(vehicles=[COROLLA, "Heavy Corolla"], cycles=["udds"], with_label=False)
    runs.run()
    energy = {r.vehicle.name: r.summary["fuel_kwh"] for r in runs.results}
    assert energy["Heavy Corolla"] > 1.05 * energy[COROLLA]  # 2000 kg vs ~1550 kg

    page.new_name.value = "Heavy Corolla"  # the same name again: refused with the reason
    page._on_create(None)
    assert dash.state.message_kind == "danger" and "already exists" in dash.state.message
