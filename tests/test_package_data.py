"""Package data: the bundled workbook and cycles live inside the package, the repository's
top-level ``workbooks/`` and ``cycles/`` folders are byte-identical copies of them."""

from __future__ import annotations

import hashlib
from pathlib import Path

import pytest

from fastsim_panel import _data
from fastsim_panel.cycle import CYCLES_DIR, list_cycles
from fastsim_panel.workbook import bundled_workbook_path

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "fastsim_panel"


def _digests(folder: Path) -> dict[str, str]:
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(folder.iterdir()) if p.is_file()}


@pytest.mark.parametrize("top, packaged", [("workbooks", "workbooks"), ("cycles", "cycles")])
def test_top_level_folder_is_a_copy_of_the_package_data(top, packaged):
    """Same file names, same bytes (rebuild: python scripts/build_workbook.py --force copies both)."""
    expected = _digests(ROOT / top)
    assert expected, f"{top}/ is empty"
    assert _digests(PACKAGE / "data" / packaged) == expected, (
        f"{top}/ and fastsim_panel/data/{packaged}/ differ: the package reads fastsim_panel/data/{packaged}; "
        f"copy the changed file to both")


def test_bundled_paths_are_inside_the_package():
    pkg = PACKAGE.resolve()
    assert bundled_workbook_path().resolve() == pkg / "data" / "workbooks" / "vehicles.xlsx"
    assert CYCLES_DIR.resolve() == pkg / "data" / "cycles"
    assert _data.data_path("epa", "longparams.json").is_file()
    # the cycle list comes from the package folder: the CSV files of cycles/
    assert list_cycles() == sorted(p.stem for p in (ROOT / "cycles").glob("*.csv"))
    assert {"udds", "hwfet", "us06", "nedc", "wltc_3b"} <= set(list_cycles())


def test_package_data_is_declared_for_the_wheel():
    """pyproject ships every file under fastsim_panel/data (the wheel check builds and runs one)."""
    tomllib = pytest.importorskip("tomllib")  # Python 3.11+

    cfg = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
    assert "data/**/*" in cfg["tool"]["setuptools"]["package-data"]["fastsim_panel"]
    # the recording readers' channel table lives beside them (fastsim_panel/recordings/channels.toml)
    assert "recordings/*.toml" in cfg["tool"]["setuptools"]["package-data"]["fastsim_panel"]
    assert (PACKAGE / "recordings" / "channels.toml").is_file()
