"""Keep numba's on-disk cache of the thermal functions consistent across source edits.

numba's ``cache=True`` re-validates a cached function only against the file that defines it,
not against the njit functions it calls from other modules (``step.thermal_demand`` inlines
``network.demand``, which inlines ``ambient`` and the ``params`` layout constants).  Before any
thermal function is compiled we hash every source they depend on; when the hash differs from the
stamp written beside the cache, the thermal package's cache files are deleted.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

_THERMAL_DIR = Path(__file__).resolve().parent
_PKG_DIR = _THERMAL_DIR.parent
_STAMP_NAME = "thermal.deps-sha256"


def _dependencies() -> list[Path]:
    return [*sorted(_THERMAL_DIR.glob("*.py")), _PKG_DIR / "units.py"]


def _digest() -> str:
    h = hashlib.sha256()
    for path in _dependencies():
        try:
            h.update(path.name.encode() + b"\0" + path.read_bytes())
        except OSError:
            h.update(b"missing:" + path.name.encode())
    return h.hexdigest()


def _cache_dirs() -> list[Path]:
    from numba.core import caching

    dirs = []
    for cls in caching.CacheImpl._locator_classes:
        try:
            loc = cls.from_function(_cache_dirs, str(_THERMAL_DIR / "step.py"))
        except Exception:  # a locator that does not apply here (zip import, IPython): skip it
            continue
        if loc is not None:
            dirs.append(Path(loc.get_cache_path()))
    return dirs


def invalidate_stale_cache() -> None:
    """Delete the thermal package's numba cache files if any source they inline changed."""
    digest = _digest()
    modules = [p.stem for p in _dependencies() if p.parent == _THERMAL_DIR] + ["__init__"]
    for d in _cache_dirs():
        stamp = d / _STAMP_NAME
        try:
            if stamp.exists() and stamp.read_text().strip() == digest:
                continue
            for m in modules:
                for f in list(d.glob(f"{m}.*.nbi")) + list(d.glob(f"{m}.*.nbc")):
                    f.unlink(missing_ok=True)
            if d.is_dir():
                tmp = d / f"{_STAMP_NAME}.{os.getpid()}.tmp"
                tmp.write_text(digest)
                os.replace(tmp, stamp)
        except OSError:  # read-only install: numba then compiles in memory
            continue
