"""Keep numba's on-disk cache of the kernel consistent with the code it inlines.

numba's ``cache=True`` checks only the stamp of the file that defines a function,
not of the compiled functions it calls from other modules.  The kernel inlines
the thermal hook (``thermal/step.py``) and the layout constants, so a change
there would silently reuse stale machine code.  Before the kernel is imported
we hash those sources and, if the hash changed since the cache was written,
delete the kernel's cache files (only ``kernel.*.nbi`` / ``kernel.*.nbc``).
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

_ENGINE_DIR = Path(__file__).resolve().parent
_PKG_DIR = _ENGINE_DIR.parent
_DEPENDENCIES = [
    _ENGINE_DIR / "kernel.py",
    _ENGINE_DIR / "layout.py",
    _PKG_DIR / "units.py",
    *sorted((_PKG_DIR / "thermal").glob("*.py")),  # the hook and every numba function it calls
]
_STAMP_NAME = "kernel.deps-sha256"


def _dependency_hash() -> str:
    h = hashlib.sha256()
    for path in _DEPENDENCIES:
        try:
            h.update(path.read_bytes())
        except OSError:
            h.update(b"missing:" + str(path).encode())
    return h.hexdigest()


def _cache_dirs() -> list[Path]:
    """Directories where numba may keep the kernel's cache (user-provided, in-tree, user-wide)."""
    from numba.core import caching

    kernel_py = str(_ENGINE_DIR / "kernel.py")
    dirs = []
    for cls in caching.CacheImpl._locator_classes:
        try:
            loc = cls.from_function(_cache_dirs, kernel_py)
        except Exception:  # a locator that does not apply here (zip, IPython): skip it
            continue
        if loc is not None:
            dirs.append(Path(loc.get_cache_path()))
    return dirs


def invalidate_stale_cache() -> None:
    """Delete the kernel's numba cache files if the inlined sources changed since they were written."""
    digest = _dependency_hash()
    for d in _cache_dirs():
        stamp = d / _STAMP_NAME
        try:
            if stamp.exists() and stamp.read_text().strip() == digest:
                continue
            for f in list(d.glob("kernel.*.nbi")) + list(d.glob("kernel.*.nbc")):
                f.unlink(missing_ok=True)
            tmp = d / (_STAMP_NAME + f".{os.getpid()}.tmp")
            tmp.write_text(digest)
            os.replace(tmp, stamp)
        except OSError:
            # read-only install: numba falls back to compiling in memory
            continue
