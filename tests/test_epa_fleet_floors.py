"""Regression floors of the fleet validation (bundled EPA 2022 list, shipped EXTENDED defaults).

The floors are the shares of ``benchmarks/fleet_validation.md`` (python
benchmarks/fleet_validation.py, which refits on the fit half and ships the refit as the
defaults, so a run with the defaults reproduces them); they only ever rise, except with a
change of what is compared (recorded in the CHANGELOG).  0.05 points of slack: floating-point noise
only (one vehicle of 285 is 0.35 points).

The conventional vehicles and hybrids are built as the benchmark builds them (``epa.MEASURED_VALUES``; the other parts of the list left out): measured tests only --
the analytically derived tests (``Analytically Derived FE?`` = Yes, computed from another
configuration) are no measurements to validate against -- each corrected to its schedule by its
SAE J2951 Energy Economy Rating.
"""

from __future__ import annotations

import numpy as np
import pytest

from fastsim_panel import epa

pytestmark = pytest.mark.slow

#: (split, procedure) -> share within 5 % [%], conventional, EXTENDED physics: the shares of
#: benchmarks/fleet_validation.md (fit half in-sample, holdout out-of-sample).
FLOORS = {
    ("holdout", "ftp"): 48.8, ("fit", "ftp"): 54.0,
    ("holdout", "hwfet"): 62.7, ("fit", "hwfet"): 69.7,
    ("holdout", "cold_ftp"): 30.8, ("fit", "cold_ftp"): 48.7,
}


@pytest.fixture(scope="module")
def fleet():
    return epa.build_fleet(epa.read_test_cars(None), exclude=tuple(epa.FLEET_PARTS), **epa.MEASURED_VALUES)


@pytest.fixture(scope="module")
def summary(fleet):
    t = fleet.tests.reset_index(drop=True)
    sel = np.flatnonzero((t["powertrain"] == "Conv").to_numpy())
    tests = t.loc[sel].drop(columns=["meas_us06", "meas_sc03"], errors="ignore")
    rows, _ = epa.validate_fleet([fleet.vehicles[i] for i in sel], tests,
                                 physics=(epa.Physics.EXTENDED,), progress=False)
    return epa.summarize(rows, by=("split", "procedure")).set_index(["split", "procedure"])


@pytest.mark.parametrize("key", sorted(FLOORS))
def test_extended_share_within_5_pct_does_not_fall(summary, key):
    assert summary.loc[key, "within_5_pct"] >= FLOORS[key] - 0.05


#: (split, procedure) -> share within 5 % [%], hybrids, EXTENDED physics (weighted FTPs only), as above.
HEV_FLOORS = {
    ("holdout", "ftp"): 33.3, ("fit", "ftp"): 48.0,
    ("holdout", "cold_ftp"): 38.9, ("fit", "cold_ftp"): 68.2,
}


@pytest.fixture(scope="module")
def hev_summary(fleet):
    t = fleet.tests.reset_index(drop=True)
    sel = np.flatnonzero((t["powertrain"] == "HEV").to_numpy())
    tests = t.loc[sel].drop(columns=["meas_us06", "meas_sc03", "meas_hwfet"], errors="ignore")
    rows, _ = epa.validate_fleet([fleet.vehicles[i] for i in sel], tests,
                                 physics=(epa.Physics.EXTENDED,), progress=False)
    return epa.summarize(rows, by=("split", "procedure")).set_index(["split", "procedure"])


@pytest.mark.parametrize("key", sorted(HEV_FLOORS))
def test_extended_hybrid_share_within_5_pct_does_not_fall(hev_summary, key):
    assert hev_summary.loc[key, "within_5_pct"] >= HEV_FLOORS[key] - 0.05
