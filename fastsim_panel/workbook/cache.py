"""Cache of parsed workbooks, keyed by the file's content, so a second read skips openpyxl.

Parsing the 72-vehicle bundled workbook (openpyxl, every cell checked) takes several tenths
of a second; the command line reads it on every run.  :func:`load_workbook
<fastsim_panel.workbook.read.load_workbook>` therefore keeps the parsed
:class:`~fastsim_panel.workbook.read.VehicleWorkbook` (vehicles, rows, columns and the
``Thermal`` sheet's rows) as a pickle in a per-user cache folder:

* the key is the SHA-256 of the workbook file's bytes, the requested sheet, the package
  version and a digest of the source of the code that parses it (this package, the vehicle
  model, the bundled thermal set names), so an edited workbook or other code is a cache
  miss and never a stale result;
* a failed read is never cached (its errors are reported on every read);
* an unreadable, truncated or foreign cache file is ignored (and replaced);
* files are written atomically through :func:`fastsim_panel._io.atomic_write_bytes`, so a
  concurrent reader sees either no entry or a whole one; the folder keeps the
  :data:`MAX_ENTRIES` most recently written entries.

The folder is ``$FASTSIM_PANEL_CACHE_DIR`` if set (an empty value switches the cache off),
else ``$XDG_CACHE_HOME/fastsim_panel/workbooks``, else ``~/.cache/fastsim_panel/workbooks``.
Cache files are pickles: the folder is the user's own, like the numba cache, and is
created with mode 0700.
"""

from __future__ import annotations

import functools
import hashlib
import os
import pickle
from pathlib import Path

#: version of the cache file's layout
CACHE_FORMAT = 1
#: most entries kept in the cache folder (oldest removed first)
MAX_ENTRIES = 64
#: sources whose change can change a parsed workbook (relative to the package folder)
_PARSER_SOURCES = ("workbook", "vehicle.py", "units.py", "errors.py", "data/thermal/param_sets.json")


def cache_dir() -> Path | None:
    """The cache folder, or ``None`` when switched off (``FASTSIM_PANEL_CACHE_DIR=""``)."""
    env = os.environ.get("FASTSIM_PANEL_CACHE_DIR")
    if env is not None:
        return Path(env).expanduser() / "workbooks" if env.strip() else None
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "fastsim_panel" / "workbooks"


@functools.lru_cache(maxsize=1)
def code_digest() -> str:
    """SHA-256 of the package version and of the parser's source files."""
    from fastsim_panel import __version__
    from fastsim_panel._data import data_path

    pkg = data_path().parent  # the installed fastsim_panel package folder
    h = hashlib.sha256(f"{CACHE_FORMAT}\0{__version__}\0".encode())
    for entry in _PARSER_SOURCES:
        path = pkg / entry
        files = sorted(path.rglob("*.py")) if path.is_dir() else [path]
        for f in files:
            h.update(str(f.relative_to(pkg)).encode() + b"\0")
            try:
                h.update(f.read_bytes())
            except OSError:
                h.update(b"missing")
    return h.hexdigest()


def cache_key(content: bytes, sheet_name: str | None) -> str:
    """Key of a workbook's parsed form: its bytes, the sheet asked for and :func:`code_digest`.

    Parameters
    ----------
    content : bytes
        The workbook file's bytes.
    sheet_name : str or None
        The vehicle sheet asked for (``None``: the default).
    """
    h = hashlib.sha256(code_digest().encode())
    h.update(b"\0" + repr(sheet_name).encode() + b"\0")
    h.update(content)
    return h.hexdigest()


def _entry(key: str) -> Path | None:
    folder = cache_dir()
    return None if folder is None else folder / f"{key}.pickle"


def load(key: str):
    """The cached workbook of ``key``, or ``None`` (no entry, cache off, or an unreadable entry).

    Parameters
    ----------
    key : str
        Key from :func:`cache_key`.
    """
    path = _entry(key)
    if path is None:
        return None
    try:
        data = path.read_bytes()
    except OSError:
        return None
    try:
        entry = pickle.loads(data)
    except Exception:  # noqa: BLE001 - a corrupt or foreign cache file is a miss, never an error
        return None
    if not isinstance(entry, dict) or entry.get("format") != CACHE_FORMAT or entry.get("key") != key:
        return None
    return entry.get("workbook")


def store(key: str, workbook) -> Path | None:
    """Write ``workbook`` under ``key``; ``None`` when the cache is off or cannot be written.

    Parameters
    ----------
    key : str
        Key from :func:`cache_key`.
    workbook : VehicleWorkbook
        The parsed workbook.
    """
    from fastsim_panel._io import atomic_write_bytes

    path = _entry(key)
    if path is None:
        return None
    try:
        path.parent.mkdir(mode=0o700, parents=True, exist_ok=True)
        data = pickle.dumps({"format": CACHE_FORMAT, "key": key, "workbook": workbook},
                            protocol=pickle.HIGHEST_PROTOCOL)
        atomic_write_bytes(path, data)
        _prune(path.parent)
    except Exception:  # noqa: BLE001 - a read-only or full cache folder only costs speed
        return None
    return path


def _prune(folder: Path) -> None:
    entries = []
    for p in folder.glob("*.pickle"):
        try:
            entries.append((p.stat().st_mtime, p))
        except OSError:  # removed meanwhile by another process
            continue
    for _, old in sorted(entries, reverse=True)[MAX_ENTRIES:]:
        try:
            old.unlink()
        except OSError:
            pass
