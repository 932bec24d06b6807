"""Keep numba's on-disk cache consistent with the sources a compiled function inlines.

numba's ``cache=True`` re-validates a cached function only against the stamp of the file that
defines it, not against the njit functions and module constants it inlines from other files
(the engine kernel inlines the thermal step and the layout constants; ``thermal.step`` inlines
``thermal.network``, which inlines ``thermal.ambient`` and the ``thermal.params`` layout).  A
change there would silently reuse stale machine code.  A :class:`CacheGuard` hashes every
source its functions depend on before they are compiled; when the hash differs from the stamp
written beside numba's cache files, it deletes the cache files of its modules (and only those)
and writes the new stamp.
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

from fastsim_panel._io import atomic_write_text


@dataclass
class CacheGuard:
    """The numba cache files of a group of modules and the sources they were compiled from.

    Parameters
    ----------
    stamp_name : str
        File name of the stamp (the dependency hash) written into each cache folder.
    anchor : pathlib.Path
        A source file of the group; numba's cache locators find the cache folder from it.
    modules : sequence of str
        Module names (file stems, e.g. ``"kernel"``) whose ``.nbi`` / ``.nbc`` files are dropped.
    dependencies : callable returning a sequence of pathlib.Path
        Every source the group's compiled code depends on (called at each check, so files
        added to a folder are seen).
    """

    stamp_name: str
    anchor: Path
    modules: Sequence[str]
    dependencies: Callable[[], Sequence[Path]]

    def digest(self) -> str:
        """SHA-256 of the dependencies' names and contents (a missing file hashes its name)."""
        h = hashlib.sha256()
        for path in self.dependencies():
            try:
                h.update(path.name.encode() + b"\0" + path.read_bytes())
            except OSError:
                h.update(b"missing:" + path.name.encode())
        return h.hexdigest()

    def cache_dirs(self) -> list[Path]:
        """Folders where numba may keep the group's cache (``NUMBA_CACHE_DIR``, in-tree, user-wide)."""
        from numba.core import caching

        dirs = []
        for cls in caching.CacheImpl._locator_classes:
            try:
                loc = cls.from_function(self.cache_dirs, str(self.anchor))
            except Exception:  # a locator that does not apply here (zip import, IPython): skip it
                continue
            if loc is not None:
                dirs.append(Path(loc.get_cache_path()))
        return dirs

    def invalidate_stale(self) -> None:
        """Delete the group's cache files in every cache folder whose stamp differs from the
        current digest (or has none), then stamp the folder."""
        digest = self.digest()
        for d in self.cache_dirs():
            stamp = d / self.stamp_name
            try:
                if stamp.exists() and stamp.read_text().strip() == digest:
                    continue
                for m in self.modules:
                    for f in list(d.glob(f"{m}.*.nbi")) + list(d.glob(f"{m}.*.nbc")):
                        f.unlink(missing_ok=True)
                if d.is_dir():
                    atomic_write_text(stamp, digest)
            except OSError:  # read-only install: numba then compiles in memory
                continue
