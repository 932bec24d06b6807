"""Suite-wide pytest set-up: test data locations and the shared read-only inputs.

Everything a test reads is in the repository: the bundled workbook, cycles and calibrated
vehicles of the package, and ``tests/data/`` (each folder with its SOURCE.txt naming origin and
licence).  No test reads anything beside the checkout.

Fixtures (session-scoped, each input parsed once per run; treat them as read-only):

``bundled_workbook``
    :func:`fastsim_panel.workbook.load_workbook` of the bundled workbook.
``bundled_cycles``
    Name -> :class:`fastsim_panel.cycle.Cycle` of every bundled drive cycle.
``calibrated_vehicles``
    Name -> vehicle of ``fastsim_panel/data/calibrated_vehicles.csv``.
``camry_recordings``
    Folder of the Argonne D3 2018 Toyota Camry tests ``6181101{1,2,3,4} Test Data.txt``.
``i3_recordings``
    Folder of the BMW i3 trips ``TripA01.csv``, ``TripA06.csv``, ``TripB16.csv``.

Browser tests run last: pytest-playwright's session-scoped sync Playwright keeps an asyncio
event loop running in the main thread from its first use to the end of the session, after
which in-process tests that drive the dashboard's async callbacks with ``asyncio.run`` would
fail ("cannot be called from a running event loop").
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
DATA_DIR = Path(__file__).resolve().parent / "data"
RECORDINGS_DIR = DATA_DIR / "recordings"
CALIBRATED_VEHICLES_CSV = REPO / "fastsim_panel" / "data" / "calibrated_vehicles.csv"


def pytest_collection_modifyitems(session, config, items):
    items.sort(key=lambda item: item.get_closest_marker("browser") is not None)


@pytest.fixture(scope="session", autouse=True)
def _workbook_cache_dir(tmp_path_factory):
    """Parsed-workbook cache of this test session in a temporary folder, never the user's."""
    old = os.environ.get("FASTSIM_PANEL_CACHE_DIR")
    os.environ["FASTSIM_PANEL_CACHE_DIR"] = str(tmp_path_factory.mktemp("fastsim_panel_cache"))
    yield
    if old is None:
        os.environ.pop("FASTSIM_PANEL_CACHE_DIR", None)
    else:
        os.environ["FASTSIM_PANEL_CACHE_DIR"] = old


@pytest.fixture(scope="session")
def bundled_workbook():
    """The bundled vehicle workbook, parsed once."""
    from fastsim_panel.workbook import load_workbook

    return load_workbook()


@pytest.fixture(scope="session")
def bundled_cycles():
    """Every bundled drive cycle by its (lower-case) name, loaded once."""
    from fastsim_panel.cycle import list_cycles, load_cycle

    return {name: load_cycle(name) for name in list_cycles()}


@pytest.fixture(scope="session")
def calibrated_vehicles():
    """The bundled calibrated vehicles (``calibrated_vehicles.csv``), read once; must read cleanly."""
    from fastsim_panel.workbook import read_fastsim_csv

    vehicles, problems = read_fastsim_csv(CALIBRATED_VEHICLES_CSV)
    assert problems == []
    return vehicles


@pytest.fixture(scope="session")
def camry_recordings() -> Path:
    """Folder of the Argonne D3 2018 Toyota Camry dynamometer tests (tests/data/recordings)."""
    return RECORDINGS_DIR


@pytest.fixture(scope="session")
def i3_recordings() -> Path:
    """Folder of the BMW i3 road trips TripA01, TripA06, TripB16 (tests/data/recordings/bmw_i3)."""
    return RECORDINGS_DIR / "bmw_i3"
