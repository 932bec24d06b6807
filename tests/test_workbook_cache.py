"""The parsed-workbook cache: a hit skips openpyxl, an edited workbook is a miss, a corrupt
or foreign cache file is ignored, a failed read is never cached, and the cache can be off."""

from __future__ import annotations

import dataclasses
import pickle
import shutil

import numpy as np
import openpyxl
import pytest

from fastsim_panel.errors import InputError
from fastsim_panel.workbook import bundled_workbook_path, load_workbook, read_table
from fastsim_panel.workbook import cache as wbcache
from fastsim_panel.workbook import read as wbread

FUSION = "2012 Ford Fusion"


@pytest.fixture
def cache_dir(tmp_path, monkeypatch):
    folder = tmp_path / "cache"
    monkeypatch.setenv("FASTSIM_PANEL_CACHE_DIR", str(folder))
    return folder / "workbooks"


@pytest.fixture
def book(tmp_path):
    path = tmp_path / "mine.xlsx"
    shutil.copy(bundled_workbook_path(), path)
    return path


def _entries(folder):
    return sorted(folder.glob("*.pickle")) if folder.exists() else []


def _no_openpyxl(monkeypatch):
    def refuse(path):
        raise AssertionError(f"workbook parsed again: {path}")
    monkeypatch.setattr(wbread, "open_xlsx", refuse)


def _same_vehicle(a, b):
    for f in dataclasses.fields(a):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if isinstance(x, np.ndarray):
            assert np.array_equal(x, y), f.name
        else:
            assert x == y or (x != x and y != y), f.name  # NaN == NaN here


def test_second_read_comes_from_the_cache(cache_dir, book, monkeypatch):
    first = load_workbook(book)
    assert len(_entries(cache_dir)) == 1
    _no_openpyxl(monkeypatch)
    again = load_workbook(book)
    assert again.names() == first.names() and len(again) == 72
    for name in first.names():
        _same_vehicle(again[name], first[name])
    assert (again.rows, again.columns, again.sheets, again.header_row) == (
        first.rows, first.columns, first.sheets, first.header_row)
    assert again.path == book
    # the Thermal rows come with it, equal to a fresh read of the sheet
    monkeypatch.undo()
    assert again.thermal_table() == read_table(book, "Thermal")


def test_same_bytes_elsewhere_hit_and_get_their_own_path(cache_dir, book, tmp_path, monkeypatch):
    load_workbook(book)
    other = tmp_path / "copy.xlsx"
    shutil.copy(book, other)
    _no_openpyxl(monkeypatch)
    assert load_workbook(other).path == other


def test_edited_workbook_is_a_cache_miss(cache_dir, book):
    assert load_workbook(book)[FUSION].glider_mass_kg != 1234.5
    wb = openpyxl.load_workbook(book)
    ws = wb["Vehicles"]
    header = [c.value for c in ws[2]]
    col = header.index("glider_kg") + 1
    row = next(r for r in range(4, ws.max_row + 1) if ws.cell(r, 2).value == FUSION)
    ws.cell(row, col).value = 1234.5
    wb.save(book)
    assert load_workbook(book)[FUSION].glider_mass_kg == 1234.5  # the value just written
    assert len(_entries(cache_dir)) == 2


def test_other_sheet_argument_is_another_entry(cache_dir, book):
    load_workbook(book)
    load_workbook(book, "Vehicles")
    assert len(_entries(cache_dir)) == 2


@pytest.mark.parametrize("content", [
    b"",                                        # empty
    b"not a pickle at all",                     # garbage
    None,                                       # truncated real entry (filled below)
    pickle.dumps({"format": wbcache.CACHE_FORMAT, "key": "another key", "workbook": 1}),  # foreign
    pickle.dumps(["a list"]),                   # wrong type
])
def test_corrupt_cache_entry_is_ignored_and_replaced(cache_dir, book, content):
    expected = load_workbook(book)[FUSION]
    (entry,) = _entries(cache_dir)
    good = entry.read_bytes()
    entry.write_bytes(good[: len(good) // 2] if content is None else content)
    _same_vehicle(load_workbook(book)[FUSION], expected)
    assert entry.read_bytes() != (good[: len(good) // 2] if content is None else content)
    assert pickle.loads(entry.read_bytes())["format"] == wbcache.CACHE_FORMAT  # rewritten whole


def test_failed_read_is_never_cached(cache_dir, book):
    wb = openpyxl.load_workbook(book)
    wb["Vehicles"]["C4"].value = "not a number"  # column C: a numeric input of the first vehicle
    wb.save(book)
    for _ in range(2):
        with pytest.raises(InputError, match="C4"):
            load_workbook(book)
    assert _entries(cache_dir) == []


def test_cache_off(tmp_path, book, monkeypatch):
    monkeypatch.setenv("FASTSIM_PANEL_CACHE_DIR", "")
    assert wbcache.cache_dir() is None
    assert len(load_workbook(book)) == 72
    monkeypatch.setenv("FASTSIM_PANEL_CACHE_DIR", str(tmp_path / "c"))
    load_workbook(book, cache=False)
    assert not (tmp_path / "c").exists()


def test_default_folder_follows_xdg(monkeypatch, tmp_path):
    monkeypatch.delenv("FASTSIM_PANEL_CACHE_DIR", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    assert wbcache.cache_dir() == tmp_path / "fastsim_panel" / "workbooks"


def test_unwritable_cache_folder_only_costs_speed(tmp_path, book, monkeypatch):
    blocker = tmp_path / "file"
    blocker.write_text("a file where the cache folder would be")
    monkeypatch.setenv("FASTSIM_PANEL_CACHE_DIR", str(blocker))
    assert len(load_workbook(book)) == 72
