"""``fastsim-panel run`` output files: the user's umask decides their mode, and the CSV written
without pandas is byte for byte what ``simulate_batch(...).to_csv(index=False)`` writes."""

from __future__ import annotations

import dataclasses
import os
import stat
import subprocess
import sys

import pytest

from fastsim_panel.batch import simulate_batch, simulate_batch_results
from fastsim_panel.cli import main
from fastsim_panel.cli.run import summary_csv
from fastsim_panel.workbook import load_workbook

FUSION = "2012 Ford Fusion"


@pytest.fixture
def umask():
    old = os.umask(0o022)

    def set_mask(mask):
        os.umask(mask)

    yield set_mask
    os.umask(old)


@pytest.mark.parametrize("suffix", [".xlsx", ".csv"])
@pytest.mark.parametrize("mask, mode", [(0o022, 0o644), (0o027, 0o640), (0o002, 0o664)])
def test_run_output_has_the_mode_of_the_umask(tmp_path, umask, suffix, mask, mode):
    """As ``open(path, "w")`` would create it: 0o666 less the umask (not mkstemp's 0o600)."""
    umask(mask)
    out = tmp_path / f"results{suffix}"
    assert main(["run", "--vehicles", FUSION, "--cycles", "udds", "--out", str(out), "-q"]) == 0
    assert stat.S_IMODE(out.stat().st_mode) == mode
    assert not [p.name for p in tmp_path.iterdir() if p.name != out.name]  # no temporary file left


def test_summary_csv_is_what_pandas_writes():
    wb = load_workbook()
    picks = [wb[FUSION], wb["2016 Leaf 24 kWh"], wb["2016 Toyota Prius Two FWD"],
             wb["2016 CHEVROLET Volt"]]
    odd = dataclasses.replace(wb[FUSION], name='Fusion, "tuned"\u00e9')  # comma, quotes, non-ASCII
    vehicles = [*picks, odd]
    results = simulate_batch_results(vehicles, ["udds", "us06"])
    frame = simulate_batch(vehicles, ["udds", "us06"])
    assert frame.isna().any().any()  # NaN fields (no fuel / no battery) are covered
    assert summary_csv(results) == frame.to_csv(index=False, lineterminator="\n")


def test_run_with_a_warm_cache_imports_neither_pandas_nor_openpyxl(tmp_path):
    code = (
        "import sys\nfrom fastsim_panel.cli import main\n"
        f"assert main(['run', '--vehicles', {FUSION!r}, '--cycles', 'udds', '--out', sys.argv[1], "
        "'--force', '-q']) == 0\n"
        "print('LOADED', sorted({m.split('.')[0] for m in sys.modules} & {'pandas', 'openpyxl'}))\n"
    )
    out = tmp_path / "r.csv"
    for _ in range(2):  # the first run fills the workbook cache (this session's, see conftest)
        proc = subprocess.run([sys.executable, "-c", code, str(out)], capture_output=True, text=True,
                              timeout=600)
        assert proc.returncode == 0, proc.stderr[-3000:]
    assert "LOADED []" in proc.stdout, proc.stdout
    assert out.read_text().splitlines()[1].startswith(f"{FUSION},Conv,udds,")
