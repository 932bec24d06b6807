"""Schedule-matched two-term road load of EXTENDED (epa.road_load.schedule_matched_drag_rr)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from fastsim_panel import epa, units
from fastsim_panel.cycle import load_cycle
from fastsim_panel.vehicle import Powertrain

SUBSET = Path(__file__).parent / "data" / "epa" / "tstcar_subset.csv"
AF = 2.5  # frontal area [m2]; only splits Cd*A


def _as_lbf(drag, rr, etw_lb):
    """Two-term road load back in the list's units: A' [lbf], C' [lbf/mph^2]."""
    m = etw_lb * units.KG_PER_LB
    a_n = rr * m * units.GRAVITY_MPS2
    c_si = 0.5 * units.AIR_DENSITY_KG_PER_M3 * drag * AF
    return a_n / units.N_PER_LBF, c_si * units.MPS_PER_MPH**2 / units.N_PER_LBF


def _positive_work_j(cycle, a, b, c, etw_lb):
    """Positive tractive work of road load + inertia over a schedule [J], written out here."""
    t, v = np.asarray(cycle.time_s, float), np.asarray(cycle.speed_mps, float)
    vm = 0.5 * (v[1:] + v[:-1])
    mph = vm / units.MPS_PER_MPH
    f = (a + b * mph + c * mph**2) * units.N_PER_LBF + etw_lb * units.KG_PER_LB * np.diff(v) / np.diff(t)
    return float(np.sum(np.maximum(f, 0.0) * vm * np.diff(t)))


def test_polynomial_without_linear_term_is_returned_exactly():
    # F = A + C v^2 is FASTSim's own form: the matched fit must give back A and C.
    a, c, etw = 30.0, 0.02, 4000.0
    drag, rr = epa.road_load.schedule_matched_drag_rr(a, 0.0, c, etw, AF)
    a2, c2 = _as_lbf(drag, rr, etw)
    assert a2 == pytest.approx(a, rel=1e-9) and c2 == pytest.approx(c, rel=1e-9)


@pytest.mark.parametrize("abc", [(38.0, 0.35, 0.021), (25.0, -0.2, 0.025), (45.0, 0.9, 0.015)])
def test_matched_road_load_does_the_polynomial_work_on_udds_and_hwfet(abc):
    a, b, c = abc
    etw = 4500.0
    drag, rr = epa.road_load.schedule_matched_drag_rr(a, b, c, etw, AF)
    a2, c2 = _as_lbf(drag, rr, etw)
    m = etw * units.KG_PER_LB
    d_u, r_u = epa.road_load.road_load_to_drag_rr(a, b, c, m, AF)
    a_u, c_u = _as_lbf(d_u, r_u, etw)
    for name in ("udds", "hwfet"):
        cyc = load_cycle(name)
        exact = _positive_work_j(cyc, a, b, c, etw)
        # the steps with positive force are the polynomial's; a two-term load that does the same work
        # may tip a few coasting steps across zero: 0.2 % bounds that
        assert _positive_work_j(cyc, a2, 0.0, c2, etw) == pytest.approx(exact, rel=2e-3), name
    # and the uniform 0-80 mph projection misses the work by more on at least one schedule
    miss = max(abs(_positive_work_j(load_cycle(n), a_u, 0.0, c_u, etw) / _positive_work_j(load_cycle(n), a, b, c, etw) - 1)
               for n in ("udds", "hwfet"))
    assert miss > 2e-3


def test_extended_physics_uses_the_matched_road_load_for_conventional_vehicles():
    fleet = epa.build_fleet(epa.read_test_cars(SUBSET))
    t = fleet.tests.reset_index(drop=True)
    i = int(t.index[(t.powertrain == "Conv") & t.meas_hwfet.notna()][0])
    v = epa.road_load.matched_road_load_vehicle(fleet.vehicles[i], t.loc[i].to_dict())
    drag, rr = epa.road_load.schedule_matched_drag_rr(t.a_lbf[i], t.b_lbf_per_mph[i], t.c_lbf_per_mph2[i], t.etw_lb[i],
                                            fleet.vehicles[i].frontal_area_m2)
    assert (v.drag_coef, v.wheel_rr_coef) == (drag, rr)
    assert fleet.vehicles[i].powertrain is Powertrain.CONV
    one = [fleet.vehicles[i]], t.iloc[[i]]
    on, _ = epa.validate_fleet(*one, physics=[epa.Physics.EXTENDED], progress=False)
    off, _ = epa.validate_fleet(*one, physics=[epa.Physics.EXTENDED], progress=False, matched_road_load=False)
    hw_on = on[on.procedure == "hwfet"].modelled_mpgge.iloc[0]
    hw_off = off[off.procedure == "hwfet"].modelled_mpgge.iloc[0]
    assert hw_on != hw_off
    # the same vehicle with the road load swapped in by hand, EXTENDED without the switch: the same value
    swapped = [v], t.iloc[[i]]
    ref, _ = epa.validate_fleet(*swapped, physics=[epa.Physics.EXTENDED], progress=False, matched_road_load=False)
    assert ref[ref.procedure == "hwfet"].modelled_mpgge.iloc[0] == pytest.approx(hw_on, rel=1e-12)
    # base physics keeps the base vehicle's road load
    b_on, _ = epa.validate_fleet(*one, physics=[epa.Physics.BASE], progress=False)
    b_ref, _ = epa.validate_fleet(*one, physics=[epa.Physics.BASE], progress=False, matched_road_load=False)
    assert b_on.modelled_mpgge.tolist() == b_ref.modelled_mpgge.tolist()
