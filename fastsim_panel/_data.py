"""Files shipped inside the package (``fastsim_panel/data``), found with :mod:`importlib.resources`.

The bundled vehicle workbook, the drive cycles and the reference tables are package data:
they are installed with the package (wheel or editable), so nothing here depends on a
source checkout.  The repository's top-level ``workbooks/`` and ``cycles/`` folders hold
byte-identical copies for people browsing the repository (a test keeps them in step).
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path


def data_path(*parts: str) -> Path:
    """Path of a file or folder under ``fastsim_panel/data`` (e.g. ``data_path("cycles")``).

    Raises
    ------
    RuntimeError
        The package is not installed as files on disk (e.g. imported from a zip archive),
        so its data files have no path.
    """
    ref = resources.files("fastsim_panel").joinpath("data", *parts)
    if not isinstance(ref, Path):
        raise RuntimeError(f"fastsim_panel's data files are not on disk ({ref!r}): "
                           "install the package from a wheel or a source folder, not a zip archive")
    return ref


def bundled_workbook_path() -> Path:
    """The bundled vehicle workbook ``fastsim_panel/data/workbooks/vehicles.xlsx``."""
    return data_path("workbooks", "vehicles.xlsx")


def bundled_cycles_dir() -> Path:
    """The folder of the bundled drive-cycle CSV files ``fastsim_panel/data/cycles``."""
    return data_path("cycles")
