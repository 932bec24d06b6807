"""The kernel's numba cache is dropped when an inlined dependency (thermal hook, layout) changes."""

from __future__ import annotations

from fastsim_panel.engine import KERNEL_CACHE


def test_stale_cache_files_are_removed(tmp_path, monkeypatch):
    monkeypatch.setattr(KERNEL_CACHE, "cache_dirs", lambda: [tmp_path])
    (tmp_path / "kernel._walk-100.py311.nbi").write_text("x")
    (tmp_path / "kernel._walk-100.py311.1.nbc").write_text("x")
    (tmp_path / "other.f-1.py311.nbi").write_text("x")  # not the kernel's: kept
    KERNEL_CACHE.invalidate_stale()  # no stamp yet: unknown provenance, removed
    assert sorted(p.name for p in tmp_path.iterdir()) == ["kernel.deps-sha256", "other.f-1.py311.nbi"]
    (tmp_path / "kernel._walk-100.py311.nbi").write_text("x")
    KERNEL_CACHE.invalidate_stale()  # same sources: kept
    assert (tmp_path / "kernel._walk-100.py311.nbi").exists()
    monkeypatch.setattr(KERNEL_CACHE, "digest", lambda: "changed")
    KERNEL_CACHE.invalidate_stale()  # a dependency changed: removed, new stamp
    assert not (tmp_path / "kernel._walk-100.py311.nbi").exists()
    assert (tmp_path / "kernel.deps-sha256").read_text() == "changed"
