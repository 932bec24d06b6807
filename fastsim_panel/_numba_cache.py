"""numba's on-disk cache kept consistent with the sources a compiled function inlines; numba's start.

numba's ``cache=True`` re-validates a cached function only against the stamp of the file that
defines it, not against the njit functions and module constants it inlines from other files
(the engine kernel inlines the thermal step and the layout constants; ``thermal.step`` inlines
``thermal.network``, which inlines ``thermal.ambient`` and the ``thermal.params`` layout).  A
change there would silently reuse stale machine code.  A :class:`CacheGuard` hashes every
source its functions depend on before they are compiled; when the hash differs from the stamp
written beside numba's cache files, it deletes the cache files of its modules (and only those)
and writes the new stamp.

When the first compiled or cached function loads, numba imports its array-math registry
(``numba.np.arraymath``), which checks for BLAS by importing ``scipy.linalg.cython_blas``. That
import runs ``scipy/linalg/__init__.py`` first, the whole of ``scipy.linalg`` (0.15-0.2 s of CPU
time), while numba needs only the one extension module whose function pointers it reads.
:func:`import_array_math` loads that extension module from its file under its full name, imports
``numba.np.arraymath`` (whose check then finds it) and takes the name out of ``sys.modules``
again, so a later ``import scipy.linalg`` runs as always and gets the same module object (a
Cython module is created once per interpreter). Without SciPy, or when its layout differs, numba
imports as usual.
"""

from __future__ import annotations

import hashlib
import importlib.machinery
import importlib.util
import sys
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


_BLAS = "scipy.linalg.cython_blas"


def _blas_extension_file() -> Path | None:
    """The file of SciPy's ``cython_blas`` extension module, or None."""
    scipy = sys.modules.get("scipy")  # imported by numba's own version check
    origin = getattr(getattr(scipy, "__spec__", None), "origin", None)
    if not origin:
        return None
    folder = Path(origin).parent / "linalg"
    return next((folder / f"cython_blas{s}" for s in importlib.machinery.EXTENSION_SUFFIXES
                 if (folder / f"cython_blas{s}").is_file()), None)


def import_array_math() -> None:
    """Import ``numba.np.arraymath`` with SciPy's BLAS extension module loaded on its own.

    Call before the first numba function of the package is compiled or loaded from the cache;
    afterwards (or when numba's array math is already imported) it does nothing.
    """
    if "numba.np.arraymath" in sys.modules:
        return
    added = False
    if _BLAS not in sys.modules and "scipy.linalg" not in sys.modules:
        try:
            import numba  # noqa: F401  (imports scipy for its version check)

            path = _blas_extension_file()
            if path is not None:
                loader = importlib.machinery.ExtensionFileLoader(_BLAS, str(path))
                module = importlib.util.module_from_spec(importlib.util.spec_from_loader(_BLAS, loader))
                sys.modules[_BLAS] = module
                added = True
                loader.exec_module(module)
        except Exception:  # any other layout: numba's own import of scipy.linalg below
            if added:
                sys.modules.pop(_BLAS, None)
                added = False
    try:
        import numba.np.arraymath  # noqa: F401
    finally:
        if added:
            sys.modules.pop(_BLAS, None)
