"""The one atomic-write helper: content, refusal to overwrite, the user's file mode."""

import os

import pytest

from fastsim_panel._io import atomic_write, atomic_write_text, check_output_path
from fastsim_panel.errors import InputError


def test_written_with_the_umask_mode_not_mkstemp_0600(tmp_path):
    old = os.umask(0o022)
    try:
        p = atomic_write_text(tmp_path / "r.csv", "a,b\n1,2\n")
    finally:
        os.umask(old)
    assert p.read_text() == "a,b\n1,2\n"
    # 0o666 & ~0o022: what open(path, "w") gives; mkstemp alone would leave 0o600
    assert (p.stat().st_mode & 0o777) == 0o644


def test_existing_file_refused_and_kept(tmp_path):
    p = tmp_path / "keep.txt"
    p.write_text("mine")
    with pytest.raises(InputError, match="already exists"):
        atomic_write_text(p, "theirs", overwrite=False)
    assert p.read_text() == "mine"
    atomic_write_text(p, "new", overwrite=True)
    assert p.read_text() == "new"


def test_failed_write_leaves_target_and_no_temporary(tmp_path):
    p = tmp_path / "t.bin"
    p.write_bytes(b"old")

    def boom(tmp):
        tmp.write_bytes(b"half")
        raise RuntimeError("disk full")

    with pytest.raises(RuntimeError):
        atomic_write(p, boom)
    assert p.read_bytes() == b"old" and sorted(x.name for x in tmp_path.iterdir()) == ["t.bin"]


def test_bad_folder_and_suffix_named(tmp_path):
    with pytest.raises(InputError, match="does not exist"):
        check_output_path(tmp_path / "no" / "x.csv")
    with pytest.raises(InputError, match=r"\.xlsx"):
        check_output_path(tmp_path / "x.csv", suffixes=(".xlsx",))
