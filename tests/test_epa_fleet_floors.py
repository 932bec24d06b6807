"""Regression floors of the fleet validation (bundled EPA 2022 list, shipped EXTENDED defaults).

The floors are the shares of ``benchmarks/fleet_validation.md`` (python
benchmarks/fleet_validation.py, which refits on the fit half and ships the refit as the
defaults, so a run with the defaults reproduces them); they only ever rise, except with a
change of what is compared, stated at the floor.  0.05 points of slack: floating-point noise
only (one vehicle of 285 is 0.35 points).

The fleet is built as the benchmark builds it (``epa.MEASURED_VALUES``): measured tests only --
the analytically derived tests (``Analytically Derived FE?`` = Yes, computed from another
configuration) are no measurements to validate against -- each corrected to its schedule by its
SAE J2951 Energy Economy Rating.
"""

from __future__ import annotations

import numpy as np
import pytest

from fastsim_panel import epa

pytestmark = pytest.mark.slow

#: (split, procedure) -> share within 5 % [%], conventional, EXTENDED physics.
#: Lowered where the change of compared values lowered a share (the same fleet with all tests
#: and no correction held 48.2 / 53.0, 63.1 / 66.3, 32.1 / 51.2): without the analytically
#: derived tests the holdout shares are FTP 47.4, HWFET 62.3, 20 degF 30.8 (the excluded rows
#: were on average a little easier to match) and fit 20 degF 48.7; the drive-quality correction
#: then gives FTP 48.1 and HWFET 61.6 (two vehicles of 284 cross 5 %).  EXTENDED's road load
#: matched to the polynomial's tractive work on the UDDS and HWFET (epa.road_load.matched_road_load_vehicle,
#: maps and cold values refitted) moved the fit half's FTP from 54.5 to 54.0 (two vehicles of 448)
#: and HWFET from 66.4 to 69.7, the holdout's FTP from 48.1 to 48.8 and HWFET from 61.6 to 62.7.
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


#: (split, procedure) -> share within 5 % [%], hybrids, EXTENDED physics (weighted FTPs only).
#: Hybrids have no analytically derived tests; the drive-quality correction (tractive share ~1:
#: no idle fuel) and the hybrid cold-loss amplitudes refitted on the corrected values moved the
#: fit-half FTP from 52.0 to 48.0 (one vehicle of 25), the holdout FTP from 29.2 to 33.3 and the
#: fit-half 20 degF FTP from 63.6 to 68.2.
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
