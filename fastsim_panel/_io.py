"""The one place where files are replaced: atomic writes with the user's permissions.

Every output of the package (results, workbooks, cycles, reports, caches) is written
through :func:`atomic_write`: the content goes to a temporary file in the target's
folder, which is then renamed over the target with :func:`os.replace` (atomic on
POSIX and Windows when both are on one file system).  A reader never sees a
half-written file, and a failure leaves the previous file untouched.

:func:`tempfile.mkstemp` creates its file with mode 0600; the temporary file is given
the mode an ordinary ``open(path, "w")`` would give (``0o666`` less the process
umask) before the rename, so colleagues on a shared machine can read the results.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable, Iterable
from pathlib import Path

from fastsim_panel.errors import InputError, Problem

EXISTS_MESSAGE = ("output file already exists; refusing to overwrite it "
                  "(choose a new name, or pass --force / overwrite=True)")


def user_file_mode() -> int:
    """The mode a new file gets from ``open()`` under the current umask (e.g. 0o644)."""
    umask = os.umask(0)
    os.umask(umask)
    return 0o666 & ~umask


def check_output_path(path: str | os.PathLike, *, overwrite: bool = False,
                      suffixes: Iterable[str] | None = None) -> Path:
    """Check that ``path`` may be written as a new output file.

    Parameters
    ----------
    path : path-like
        The output file.
    overwrite : bool
        Allow replacing an existing file.
    suffixes : iterable of str, optional
        Allowed file-name endings (lower case, with the dot, e.g. ``(".csv", ".xlsx")``).

    Returns
    -------
    pathlib.Path
        ``path`` as a :class:`~pathlib.Path`.

    Raises
    ------
    InputError
        The file exists and ``overwrite`` is false, its folder does not exist, it is a
        folder, or its ending is not one of ``suffixes``.
    """
    path = Path(path)
    if suffixes is not None:
        allowed = tuple(suffixes)
        if path.suffix.lower() not in allowed:
            raise InputError(Problem(f"output file must end in {' or '.join(allowed)}",
                                     file=str(path)))
    if path.is_dir():
        raise InputError(Problem("output path is a folder, not a file", file=str(path)))
    if path.exists() and not overwrite:
        raise InputError(Problem(EXISTS_MESSAGE, file=str(path)))
    parent = path.resolve().parent
    if not parent.is_dir():
        raise InputError(Problem(f"output folder '{parent}' does not exist", file=str(path)))
    return path


def atomic_write(path: str | os.PathLike, write: Callable[[Path], object], *,
                 overwrite: bool = True, suffixes: Iterable[str] | None = None) -> Path:
    """Write a file atomically: ``write(tmp_path)`` fills a temporary file, then it is renamed.

    Parameters
    ----------
    path : path-like
        The target file.
    write : callable
        Called with the temporary file's path; writes the whole content there (for
        example ``workbook.save``, ``frame.to_csv`` or ``frame.to_parquet``).
    overwrite : bool
        Replace an existing target (default).  With false an existing target raises
        :class:`~fastsim_panel.errors.InputError` before anything is written.
    suffixes : iterable of str, optional
        Allowed endings of ``path``, checked first (see :func:`check_output_path`).

    Returns
    -------
    pathlib.Path
        The written path.
    """
    path = check_output_path(path, overwrite=overwrite, suffixes=suffixes)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.resolve().parent)
    os.close(fd)
    try:
        write(Path(tmp))
        os.chmod(tmp, user_file_mode())
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return path


def atomic_write_text(path: str | os.PathLike, text: str, *, overwrite: bool = True,
                      suffixes: Iterable[str] | None = None, encoding: str = "utf-8") -> Path:
    """Write ``text`` to ``path`` atomically (see :func:`atomic_write`); newlines as given."""

    def _write(tmp: Path) -> None:
        with open(tmp, "w", encoding=encoding, newline="") as fh:
            fh.write(text)

    return atomic_write(path, _write, overwrite=overwrite, suffixes=suffixes)


def atomic_write_bytes(path: str | os.PathLike, data: bytes, *, overwrite: bool = True,
                       suffixes: Iterable[str] | None = None) -> Path:
    """Write ``data`` to ``path`` atomically (see :func:`atomic_write`)."""
    return atomic_write(path, lambda tmp: tmp.write_bytes(data), overwrite=overwrite,
                        suffixes=suffixes)
