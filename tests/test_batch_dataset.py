"""run_dataset: many vehicles x many trip files into a resumable Parquet dataset.

Trips are the micro-trips (stop to stop) of the EPA UDDS and US06 schedules written
as CSV files, plus the full UDDS, whose rows are checked against FASTSim 2.1.5's
own outputs (tests/data/reference).  The dataset must hold exactly what the
in-memory :func:`simulate_batch` gives for the same trips, whatever the chunking,
the scheduler (in-process or Dask worker processes) or interruptions.
"""

from __future__ import annotations

import math
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from fastsim_panel.batch import (
    DATASET_EXTRA_COLUMNS,
    SUMMARY_COLUMNS,
    plan_chunks,
    read_dataset,
    run_dataset,
    simulate_batch,
)
from fastsim_panel.conditions import Conditions
from fastsim_panel.cycle import load_cycle
from fastsim_panel.errors import InputError

REF_DIR = Path(__file__).parent / "data" / "reference"
NAMES = ["2016 TOYOTA Corolla 4cyl 2WD", "2016 Toyota Prius Two FWD", "2016 Leaf 24 kWh"]


def _micro_trips(name: str) -> list[tuple[np.ndarray, np.ndarray]]:
    """Stop-to-stop pieces of a bundled cycle (time restarted at 0, one stopped second each end)."""
    cyc = load_cycle(name)
    v = cyc.speed_mps
    moving = v > 0
    trips, i = [], 0
    while i < len(v):
        if not moving[i]:
            i += 1
            continue
        j = i
        while j < len(v) and moving[j]:
            j += 1
        lo, hi = max(i - 1, 0), min(j + 1, len(v))
        if hi - lo > 20:
            trips.append((np.arange(hi - lo, dtype=float), v[lo:hi].copy()))
        i = j
    return trips


@pytest.fixture(scope="module")
def vehicles(bundled_workbook):
    wb = bundled_workbook
    return [wb.vehicles[n] for n in NAMES]


@pytest.fixture(scope="module")
def trips_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("trips")
    k = 0
    for name in ("udds", "us06"):
        for t, v in _micro_trips(name):
            pd.DataFrame({"time_s": t, "speed_mps": v}).to_csv(d / f"trip_{k:03d}.csv", index=False)
            k += 1
    # FASTSim's own UDDS file: its rows are compared with FASTSim 2.1.5 below
    shutil.copy(REF_DIR / "cycles" / "udds.csv", d / "zz_udds_full.csv")
    return d


@pytest.fixture(scope="module")
def trip_files(trips_dir):
    return sorted(str(p) for p in trips_dir.glob("*.csv"))


@pytest.fixture(scope="module")
def expected(vehicles, trip_files):
    """The same runs through the in-memory path, in the dataset's run order (trip-major)."""
    cycles = [load_cycle(f) for f in trip_files]
    by_vehicle = simulate_batch(vehicles, cycles)  # vehicle-major
    n_v, n_t = len(vehicles), len(cycles)
    order = [v * n_t + t for t in range(n_t) for v in range(n_v)]
    frame = by_vehicle.iloc[order].reset_index(drop=True)
    frame["run_index"] = np.arange(len(frame), dtype=np.int64)
    frame["trip_file"] = [f for f in trip_files for _ in vehicles]
    return frame


@pytest.fixture(scope="module")
def local_run(tmp_path_factory, vehicles, trip_files):
    out = tmp_path_factory.mktemp("ds") / "results.parquet"
    report = run_dataset(vehicles, trip_files, out, chunk_runs=10)
    return out, report


def test_enough_trips(trip_files):
    assert len(trip_files) > 20  # UDDS has 17 micro-trips, US06 a few more


@pytest.mark.slow
def test_dataset_equals_in_memory_batch(local_run, expected):
    out, report = local_run
    got = read_dataset(out)
    assert tuple(got.columns) == SUMMARY_COLUMNS + DATASET_EXTRA_COLUMNS
    # the same kernel on the same inputs: identical numbers
    pd.testing.assert_frame_equal(got, expected, check_exact=True)
    # pandas reads the directory as one dataset too (manifest and temp names are ignored)
    whole = pd.read_parquet(out)
    assert len(whole) == len(expected)
    assert report.n_runs == len(expected) and report.runs_computed == len(expected)
    assert report.chunks_skipped == 0 and report.n_chunks == report.chunks_run
    assert report.n_chunks == math.ceil(report.n_trips / (10 // len(NAMES)))
    assert report.peak_rss_mb > 10  # a Python process with numpy and numba loaded
    assert (out / "_manifest.json").is_file()


def test_full_udds_rows_match_fastsim(local_run):
    got = read_dataset(local_run[0])
    ref = pd.read_csv(REF_DIR / "fastsim_2_1_5_cycles.csv")
    ref = ref[ref.vehicle_source.str.startswith("FASTSim_py_veh_db.csv") & (ref.cycle == "udds")]
    ref = ref.set_index("vehicle_name")
    rows = got[got.trip_file.str.endswith("zz_udds_full.csv")]
    assert list(rows.vehicle_name) == NAMES
    for row in rows.itertuples():
        r = ref.loc[row.vehicle_name]
        # 1 %: engine-vs-FASTSim agreement is < 0.3 % on these rows (test_engine_reference);
        # a row attached to the wrong trip or vehicle is off by far more
        if row.powertrain == "BEV":
            assert row.kwh_per_mi == pytest.approx(r.kwh_per_mi, rel=0.01)
        else:
            assert row.mpgge == pytest.approx(r.mpgge, rel=0.01)
        assert row.dist_mi == pytest.approx(r.dist_mi, rel=5e-4)  # 1609.00 vs 1609.344 m/mi


def test_rerun_skips_finished_chunks(local_run, vehicles, trip_files):
    out, first = local_run
    mtimes = {p.name: p.stat().st_mtime_ns for p in out.glob("part-*.parquet")}
    again = run_dataset(vehicles, trip_files, out, chunk_runs=10)
    assert again.chunks_skipped == first.n_chunks and again.runs_computed == 0
    assert {p.name: p.stat().st_mtime_ns for p in out.glob("part-*.parquet")} == mtimes


def test_resume_after_interruption(tmp_path, vehicles, trip_files, expected):
    out = tmp_path / "r.parquet"
    seen = []

    def interrupt(done, total):
        seen.append(done)
        if len(seen) == 3:  # initial call, then after two finished chunks
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_dataset(vehicles, trip_files, out, chunk_runs=12, progress=interrupt)
    assert len(list(out.glob("part-*.parquet"))) == 2
    assert not [p for p in out.iterdir() if p.name.startswith(".tmp-")]  # no half-written file
    report = run_dataset(vehicles, trip_files, out, chunk_runs=12)
    assert report.chunks_skipped == 2 and report.chunks_run == report.n_chunks - 2
    pd.testing.assert_frame_equal(read_dataset(out), expected, check_exact=True)


def test_changed_trip_recomputes_only_its_chunk(tmp_path, vehicles, trips_dir, expected):
    src = tmp_path / "trips"
    shutil.copytree(trips_dir, src)
    files = sorted(str(p) for p in src.glob("*.csv"))
    out = tmp_path / "r.parquet"
    first = run_dataset(vehicles, files, out, chunk_runs=6)  # 2 trips per chunk
    frame = pd.read_csv(files[4])
    frame["speed_mps"] *= 0.9
    frame.to_csv(files[4], index=False)
    with pytest.raises(InputError, match="other inputs"):
        run_dataset(vehicles, files, out, chunk_runs=6)  # the old part would mix in
    second = run_dataset(vehicles, files, out, chunk_runs=6, force=True)
    assert second.chunks_run == 1 and second.chunks_skipped == first.n_chunks - 1
    got = read_dataset(out)
    changed = got.trip_file == files[4]
    assert changed.sum() == len(vehicles)
    keep = ~changed.to_numpy()
    exp = expected.copy()
    exp["trip_file"] = got["trip_file"]
    pd.testing.assert_frame_equal(got[keep].reset_index(drop=True), exp[keep].reset_index(drop=True))
    # slower trip, shorter distance
    assert (got[changed].dist_mi.to_numpy() < exp[changed].dist_mi.to_numpy()).all()


def test_chunk_keys(vehicles, trip_files):
    cond = Conditions()
    a = plan_chunks(vehicles, trip_files, cond, 9)
    assert [c.key for c in a] == [c.key for c in plan_chunks(vehicles, trip_files, Conditions(), 9)]
    assert sum(len(c.trip_files) for c in a) == len(trip_files)
    assert all(len(c.trip_files) == 3 for c in a[:-1])
    assert [c.first_run for c in a] == [i * 3 * len(vehicles) for i in range(len(a))]
    hot = plan_chunks(vehicles, trip_files, Conditions(ambient_temp_c=35.0), 9)
    assert not {c.key for c in a} & {c.key for c in hot}  # other conditions, other results
    fewer = plan_chunks(vehicles[:2], trip_files, cond, 9)
    assert not {c.key for c in a} & {c.key for c in fewer}


def test_bad_inputs(tmp_path, vehicles, trip_files):
    with pytest.raises(InputError, match="trip file not found"):
        run_dataset(vehicles, [str(tmp_path / "nope.csv")], tmp_path / "o")
    with pytest.raises(InputError, match="no trip files"):
        run_dataset(vehicles, [], tmp_path / "o")
    with pytest.raises(InputError, match="no vehicles"):
        run_dataset([], trip_files, tmp_path / "o")
    stranger = tmp_path / "mine"
    stranger.mkdir()
    (stranger / "notes.txt").write_text("user data")
    with pytest.raises(InputError, match="not a fastsim_panel batch dataset"):
        run_dataset(vehicles, trip_files, stranger)
    assert (stranger / "notes.txt").read_text() == "user data"
    a_file = tmp_path / "file.parquet"
    a_file.write_text("x")
    with pytest.raises(InputError, match="dataset directory"):
        run_dataset(vehicles, trip_files, a_file)
    with pytest.raises(ValueError, match="scheduler"):
        run_dataset(vehicles, trip_files, tmp_path / "o2", scheduler="threads")
    bad = tmp_path / "bad.csv"
    bad.write_text("time_s,speed_mps\n0,0\n1,-5\n2,0\n")
    with pytest.raises(InputError):
        run_dataset(vehicles, [bad], tmp_path / "o3")


def test_bad_trip_stops_the_run_and_keeps_finished_chunks(tmp_path, vehicles, trip_files):
    src = tmp_path / "trips"
    src.mkdir()
    for f in trip_files[:6]:
        shutil.copy(f, src)
    bad = src / "zzzz_bad.csv"  # sorted last: the chunks before it finish first
    bad.write_text("time_s,speed_mps\n0,0\n1,-5\n2,0\n")
    files = sorted(str(p) for p in src.glob("*.csv"))
    out = tmp_path / "r.parquet"
    with pytest.raises(InputError) as exc:
        run_dataset(vehicles, files, out, chunk_runs=2 * len(vehicles))
    assert "zzzz_bad.csv" in str(exc.value)
    assert len(list(out.glob("part-*.parquet"))) == 3  # 6 good trips, 2 per chunk
    bad.unlink()
    again = run_dataset(vehicles, files[:-1], out, chunk_runs=2 * len(vehicles))
    assert again.chunks_skipped == 3 and again.runs_computed == 0


@pytest.mark.slow
def test_dask_local_cluster_processes_equal_local(tmp_path, vehicles, trip_files, expected):
    out = tmp_path / "dask.parquet"
    report = run_dataset(vehicles, trip_files, out, scheduler="processes", n_workers=2, chunk_runs=10)
    assert report.chunks_run == report.n_chunks
    assert len(report.worker_peak_rss_mb) == 2
    pd.testing.assert_frame_equal(read_dataset(out), expected, check_exact=True)


@pytest.fixture(scope="module")
def cluster():
    from distributed import LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address="127.0.0.1:0",
                      scheduler_kwargs={"dashboard": False}) as c:
        yield c


@pytest.mark.slow
def test_dask_cluster_by_address_equal_local(cluster, tmp_path, vehicles, trip_files, expected):
    assert cluster.scheduler_address.startswith("tcp://127.0.0.1:")
    out = tmp_path / "tcp.parquet"
    report = run_dataset(vehicles, trip_files, out, scheduler=cluster.scheduler_address, chunk_runs=30)
    assert report.scheduler.startswith("tcp://")
    pd.testing.assert_frame_equal(read_dataset(out), expected, check_exact=True)


@pytest.mark.slow
def test_dask_workers_get_user_thermal_sets(cluster, tmp_path, vehicles, trip_files):
    """A set registered in this process only (e.g. a workbook's Thermal sheet) reaches the workers."""
    import dataclasses

    from fastsim_panel.thermal import params as tp

    base = tp.get_param_set("car_si")
    mine = dataclasses.replace(base, name="test_batch_slow_warmup",
                               fc_thermal_mass_kj_per_k=base.fc_thermal_mass_kj_per_k * 3)
    tp.register_param_set(mine)
    try:
        trips = trip_files[-3:]
        kw = dict(thermal=True, ambient_temp_c=-7.0, init_temp_c=-7.0, thermal_params=mine.name)
        local = run_dataset(vehicles[:1], trips, tmp_path / "l", **kw)
        remote = run_dataset(vehicles[:1], trips, tmp_path / "r", scheduler=cluster.scheduler_address, **kw)
        assert local.runs_computed == remote.runs_computed == 3
        got, exp = read_dataset(tmp_path / "r"), read_dataset(tmp_path / "l")
        pd.testing.assert_frame_equal(got, exp, check_exact=True)
        # and the set matters: the bundled set gives other numbers (heavier engine warms slower)
        bundled = run_dataset(vehicles[:1], trips, tmp_path / "b", **{**kw, "thermal_params": "car_si"})
        assert bundled.runs_computed == 3
        assert not np.allclose(read_dataset(tmp_path / "b").fuel_kwh, exp.fuel_kwh, rtol=1e-6)
    finally:
        tp._REGISTERED.pop(mine.name, None)
