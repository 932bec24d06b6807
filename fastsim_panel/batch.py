"""Fleets of vehicles x cycles: the summary table and the chunked, resumable runner.

Two entry points:

* :func:`simulate_batch` -- every vehicle on every cycle, one summary row each, in
  memory (a :class:`pandas.DataFrame`).  This is what the dashboard and the ``run``
  command call.
* :func:`run_dataset` -- many vehicles x many trip files (thousands of real-world
  trips), cut into chunks, each chunk simulated in summary-only mode and written as
  one Parquet part file of a dataset directory.  A chunk is named by a hash of
  everything that determines its result (package version, run conditions, each
  vehicle's inputs, each trip file's bytes), so a re-run skips the chunks already
  written and a changed input recomputes only the chunks it touches.  Chunks run
  in-process (numba-parallel over runs), on a Dask ``LocalCluster`` started for the
  run, or on an existing Dask cluster at ``tcp://HOST:PORT``.

Both go through :func:`fastsim_panel.engine.simulate_many` with ``traces=False``,
the same kernel as a single :func:`fastsim_panel.engine.simulate`.

Results are summary values only (no per-second traces), so memory stays
proportional to the number of runs in flight, not to the length of the trips.
"""

from __future__ import annotations

import contextlib
import dataclasses
import enum
import hashlib
import itertools
import json
import math
import os
import resource
import sys
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from fastsim_panel._io import atomic_write, atomic_write_text
from fastsim_panel.conditions import Conditions
from fastsim_panel.cycle import Cycle
from fastsim_panel.errors import InputError, Problem
from fastsim_panel.vehicle import Vehicle

if TYPE_CHECKING:  # pandas is imported where a frame is built: `fastsim-panel run` needs none
    import pandas as pd

#: columns of :func:`simulate_batch`, in order
SUMMARY_COLUMNS: tuple[str, ...] = (
    "vehicle_name",
    "powertrain",
    "cycle",
    "mpgge",
    "kwh_per_mi",
    "dist_mi",
    "fuel_kwh",
    "battery_kwh",
    "soc_init",
    "soc_final",
    "trace_miss_mps",
)

#: numeric columns taken from ``SimResult.summary`` (NaN where the engine gives None)
_SUMMARY_VALUES: tuple[str, ...] = SUMMARY_COLUMNS[3:]

#: extra columns of a :func:`run_dataset` part file
DATASET_EXTRA_COLUMNS: tuple[str, ...] = ("run_index", "trip_file")

#: default number of runs handed to the engine at once by :func:`simulate_batch`
DEFAULT_CHUNK_RUNS = 256

ProgressCallback = Callable[[int, int], None]

_MANIFEST = "_manifest.json"
_PART_PREFIX = "part-"
_DATASET_FORMAT = "fastsim_panel batch dataset 1"


# --------------------------------------------------------------------------- in memory


def simulate_batch(
    vehicles: Iterable[Vehicle] | Mapping[str, Vehicle],
    cycles: Iterable[Cycle | str | os.PathLike],
    *,
    progress: ProgressCallback | None = None,
    progress_bar: bool = False,
    chunk_runs: int = DEFAULT_CHUNK_RUNS,
    **conditions,
) -> pd.DataFrame:
    """Simulate every vehicle on every cycle; one summary row per run.

    Parameters
    ----------
    vehicles : iterable of Vehicle, or mapping name -> Vehicle
        The vehicles (a workbook's ``.vehicles`` mapping can be passed directly).
    cycles : iterable of Cycle or str or path
        Drive cycles; a string or path is loaded with
        :func:`fastsim_panel.cycle.load_cycle` (bundled name such as ``"udds"`` or a
        CSV file).
    progress : callable(done, total), optional
        Called after each chunk with the number of runs finished and the total
        (for a dashboard progress bar).
    progress_bar : bool
        Show a tqdm progress bar on stderr.
    chunk_runs : int
        Runs handed to the engine at once (the engine is parallel within a chunk).
    **conditions
        Run conditions, the field names of :class:`fastsim_panel.conditions.Conditions`
        (``ambient_temp_c``, ``thermal``, ``altitude_m``, ``headwind_mps``, ...).

    Returns
    -------
    pandas.DataFrame
        Columns :data:`SUMMARY_COLUMNS`, rows vehicle-major (all cycles of the first
        vehicle, then the next).  ``mpgge`` [mi/gge], ``kwh_per_mi`` [kWh/mi],
        ``dist_mi`` [mi], ``fuel_kwh`` [kWh], ``battery_kwh`` [kWh], ``soc_init`` and
        ``soc_final`` [-], ``trace_miss_mps`` [m/s]; NaN where not applicable (no fuel
        used, no battery).

    Raises
    ------
    TypeError
        An unknown condition name.
    fastsim_panel.errors.InputError
        A cycle that cannot be loaded.
    """
    results = simulate_batch_results(
        vehicles, cycles, progress=progress, progress_bar=progress_bar, chunk_runs=chunk_runs,
        **conditions,
    )
    return _rows_frame([_summary_row(r.vehicle, r.cycle, r.summary) for r in results], SUMMARY_COLUMNS)


def simulate_batch_results(
    vehicles: Iterable[Vehicle] | Mapping[str, Vehicle],
    cycles: Iterable[Cycle | str | os.PathLike],
    *,
    progress: ProgressCallback | None = None,
    progress_bar: bool = False,
    chunk_runs: int = DEFAULT_CHUNK_RUNS,
    **conditions,
) -> list:
    """As :func:`simulate_batch`, but return the summary-only ``SimResult`` objects.

    For writers that take results (e.g. :func:`fastsim_panel.excel_export.write_results`
    with ``traces=False``).  Same order as the rows of :func:`simulate_batch`.

    Parameters
    ----------
    vehicles : iterable of Vehicle or mapping of str to Vehicle
        Vehicles to simulate.
    cycles : iterable of Cycle, str or os.PathLike
        Cycles, or names / files of cycles.
    progress : callable, optional
        Called as ``progress(done, total)`` after each chunk.
    progress_bar : bool, default False
        Show a text progress bar.
    chunk_runs : int, default 256
        Runs per chunk given to the engine at once.
    **conditions
        Fields of :class:`~fastsim_panel.conditions.Conditions` (units as the fields).
    """
    if chunk_runs < 1:
        raise ValueError(f"chunk_runs must be >= 1, got {chunk_runs}")
    cond = Conditions.from_kwargs(**conditions)
    vehs = _as_vehicle_list(vehicles)
    cycs = [_as_cycle(c) for c in cycles]
    pairs = [(v, c) for v in vehs for c in cycs]
    total = len(pairs)
    results: list = []
    bar = _progress_bar(total, progress_bar)
    try:
        for start in range(0, total, chunk_runs):
            chunk = pairs[start : start + chunk_runs]
            results.extend(_simulate_pairs([p[0] for p in chunk], [p[1] for p in chunk], cond))
            if bar is not None:
                bar.update(len(chunk))
            if progress is not None:
                progress(min(start + chunk_runs, total), total)
    finally:
        if bar is not None:
            bar.close()
    return results


def _simulate_pairs(vehicles: Sequence[Vehicle], cycles: Sequence[Cycle], cond: Conditions) -> list:
    """Run ``vehicles[i]`` on ``cycles[i]`` for every i in one engine call, summary only."""
    from fastsim_panel.engine import simulate_many

    if not vehicles:
        return []
    results = simulate_many(list(vehicles), list(cycles), conditions=cond, traces=False, pairwise=True)
    if len(results) != len(vehicles):  # pragma: no cover - engine contract
        raise RuntimeError(
            f"engine.simulate_many returned {len(results)} results for {len(vehicles)} runs"
        )
    return results


def _summary_row(vehicle: Vehicle, cycle: Cycle, summary: Mapping) -> dict:
    row = {
        "vehicle_name": vehicle.name,
        "powertrain": _enum_value(vehicle.powertrain),
        "cycle": cycle.name,
    }
    for key in _SUMMARY_VALUES:
        value = summary.get(key)
        row[key] = math.nan if value is None else float(value)
    return row


def _rows_frame(rows: list[dict], columns: Sequence[str]) -> pd.DataFrame:
    """Row dicts -> DataFrame, built column-wise (float64 for the summary values)."""
    import pandas as pd

    data = {}
    for key in columns:
        values = [row[key] for row in rows]
        if key in _SUMMARY_VALUES:
            data[key] = np.array(values, dtype=np.float64)
        elif key == "run_index":
            data[key] = np.array(values, dtype=np.int64)
        else:
            data[key] = values
    return pd.DataFrame(data, columns=list(columns))


def _enum_value(value) -> str:
    return value.value if isinstance(value, enum.Enum) else str(value)


def _as_vehicle_list(vehicles) -> list[Vehicle]:
    if isinstance(vehicles, Mapping):
        vehicles = vehicles.values()
    elif isinstance(vehicles, Vehicle):
        vehicles = [vehicles]
    out = list(vehicles)
    bad = [type(v).__name__ for v in out if not isinstance(v, Vehicle)]
    if bad:
        raise TypeError(f"vehicles must be fastsim_panel.vehicle.Vehicle objects, got {bad[0]}")
    return out


def _as_cycle(cycle) -> Cycle:
    if isinstance(cycle, Cycle):
        return cycle
    if isinstance(cycle, (str, os.PathLike)):
        from fastsim_panel.cycle import load_cycle

        return load_cycle(cycle)
    raise TypeError(f"cycles must be Cycle objects, names or paths, got {type(cycle).__name__}")


def _progress_bar(total: int, enabled: bool):
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(total=total, unit="run", file=sys.stderr, dynamic_ncols=True, mininterval=0.5)


# --------------------------------------------------------------------------- datasets


class Scheduler(enum.Enum):
    """Where :func:`run_dataset` runs its chunks."""

    LOCAL = "local"  #: in this process, numba-parallel over the runs of a chunk
    PROCESSES = "processes"  #: a Dask LocalCluster of worker processes started for the run
    ADDRESS = "address"  #: an existing Dask scheduler, ``tcp://HOST:PORT``


def parse_scheduler(text: str) -> tuple[Scheduler, str | None]:
    """Parse ``local``, ``processes`` or ``tcp://HOST:PORT`` (also ``tls://``, ``inproc://``).

    Parameters
    ----------
    text : str
        ``local``, ``processes`` or a scheduler address (``tcp://HOST:PORT``, ``tls://``,
        ``inproc://``).
    """
    if text == Scheduler.LOCAL.value:
        return Scheduler.LOCAL, None
    if text == Scheduler.PROCESSES.value:
        return Scheduler.PROCESSES, None
    if "://" in text and text.split("://", 1)[1]:
        return Scheduler.ADDRESS, text
    raise ValueError(f"scheduler must be 'local', 'processes' or tcp://HOST:PORT, got {text!r}")


@dataclass(frozen=True)
class Chunk:
    """A block of consecutive trips, each run with every vehicle.

    Parameters
    ----------
    key : str
        Hash of the chunk's trip files (names and contents), vehicles and conditions; names its
        part file, so an unchanged chunk is skipped on a rerun.
    first_run : int
        Run number of the chunk's first run in the whole dataset.
    trip_files : tuple of str
        Trip (cycle) files of the chunk.
    """

    key: str  #: hex digest identifying the chunk's inputs
    first_run: int  #: run index of the chunk's first row
    trip_files: tuple[str, ...]

    @property
    def part_name(self) -> str:
        return f"{_PART_PREFIX}{self.key[:24]}.parquet"


@dataclass
class DatasetReport:
    """What :func:`run_dataset` did.

    Parameters
    ----------
    out_dir : pathlib.Path
        Dataset directory.
    n_vehicles : int
        Number of vehicles.
    n_trips : int
        Number of trips.
    n_runs : int
        Number of runs (trips x vehicles).
    n_chunks : int
        Number of chunks.
    chunks_skipped : int
        Chunks already present from an earlier run.
    chunks_run : int
        Chunks computed by this call.
    runs_computed : int
        Runs computed by this call.
    wall_s : float
        Wall-clock time of the call [s].
    peak_rss_mb : float
        Peak resident memory of this process [MB].
    worker_peak_rss_mb : dict of str to float, optional
        Peak resident memory per Dask worker [MB].
    scheduler : str, default "local"
        Scheduler the chunks ran on (see :func:`parse_scheduler`).
    """

    out_dir: Path
    n_vehicles: int
    n_trips: int
    n_runs: int
    n_chunks: int
    chunks_skipped: int  #: already present from an earlier run
    chunks_run: int
    runs_computed: int
    wall_s: float
    peak_rss_mb: float  #: peak resident memory of this process [MB]
    worker_peak_rss_mb: dict[str, float] = field(default_factory=dict)  #: per Dask worker [MB]
    scheduler: str = "local"

    def summary_lines(self) -> list[str]:
        rate = self.runs_computed / self.wall_s if self.wall_s > 0 else math.nan
        lines = [
            f"{self.n_runs} runs ({self.n_vehicles} vehicles x {self.n_trips} trips) in "
            f"{self.n_chunks} chunks -> {self.out_dir}",
            f"computed {self.runs_computed} runs in {self.chunks_run} chunks, "
            f"skipped {self.chunks_skipped} finished chunks; {self.wall_s:.2f} s wall "
            f"({rate:.0f} runs/s), scheduler {self.scheduler}",
            f"peak memory: this process {self.peak_rss_mb:.0f} MB",
        ]
        if self.worker_peak_rss_mb:
            per = ", ".join(f"{v:.0f}" for v in self.worker_peak_rss_mb.values())
            lines[-1] += f"; workers {per} MB"
        return lines


def peak_rss_mb() -> float:
    """Peak resident set size of this process [MB] (``getrusage``; kB on Linux)."""
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return peak / 1024.0 if sys.platform != "darwin" else peak / 1024.0**2


def plan_chunks(
    vehicles: Sequence[Vehicle],
    trip_files: Sequence[str | os.PathLike],
    conditions: Conditions,
    chunk_runs: int,
) -> list[Chunk]:
    """Cut ``trips x vehicles`` into chunks of about ``chunk_runs`` runs (whole trips).

    Runs are numbered trip-major: run ``i`` is trip ``i // n_vehicles`` with vehicle
    ``i % n_vehicles``.  Each chunk's key hashes the package version and model code
    (:func:`model_code_digest`), the conditions, user thermal parameter sets, every
    vehicle's inputs and each trip's file name and bytes.

    Parameters
    ----------
    vehicles : sequence of Vehicle
        Vehicles; each trip is run with every one.
    trip_files : sequence of str or os.PathLike
        Trip (cycle) files, in run order.
    conditions : Conditions
        Conditions of every run (part of the chunk key).
    chunk_runs : int
        Target number of runs per chunk.
    """
    from fastsim_panel import __version__

    if chunk_runs < 1:
        raise ValueError(f"chunk size must be >= 1, got {chunk_runs}")
    n_veh = len(vehicles)
    trips_per_chunk = max(1, chunk_runs // max(n_veh, 1))
    common = hashlib.sha256()
    common.update(f"{_DATASET_FORMAT}|{__version__}|{model_code_digest()}|".encode())
    common.update(_stable_repr(conditions).encode())
    for p in _user_thermal_sets():
        common.update(_stable_repr(p).encode())
    for veh in vehicles:
        common.update(_stable_repr(veh).encode())
    chunks = []
    files = [str(f) for f in trip_files]
    for start in range(0, len(files), trips_per_chunk):
        block = tuple(files[start : start + trips_per_chunk])
        h = common.copy()
        for path in block:
            h.update(Path(path).name.encode() + b"\0")
            h.update(_file_digest(path))
        chunks.append(Chunk(h.hexdigest(), start * n_veh, block))
    return chunks


def run_dataset(
    vehicles: Sequence[Vehicle] | Mapping[str, Vehicle],
    trip_files: Sequence[str | os.PathLike],
    out_dir: str | os.PathLike,
    *,
    scheduler: str = "local",
    chunk_runs: int = 1024,
    n_workers: int | None = None,
    progress: ProgressCallback | None = None,
    progress_bar: bool = False,
    force: bool = False,
    **conditions,
) -> DatasetReport:
    """Simulate every vehicle on every trip file into a Parquet dataset directory.

    Parameters
    ----------
    vehicles : sequence of Vehicle or mapping name -> Vehicle
    trip_files : sequence of path
        Trip (cycle) CSV files, loaded with :func:`fastsim_panel.cycle.load_cycle`.
        Sorted by path so that chunking does not depend on the order given.
    out_dir : path
        Dataset directory (created).  Holds ``part-<hash>.parquet`` files (columns
        :data:`SUMMARY_COLUMNS` + ``run_index``, ``trip_file``) and ``_manifest.json``;
        ``pandas.read_parquet(out_dir)`` reads it whole.
    scheduler : str
        ``"local"`` (this process), ``"processes"`` (a Dask LocalCluster started for
        the run, ``n_workers`` processes, one thread each) or ``"tcp://HOST:PORT"``.
    chunk_runs : int
        Approximate runs per chunk (rounded to whole trips).
    n_workers : int, optional
        Worker processes for ``"processes"`` (default: CPU count).
    progress, progress_bar
        As in :func:`simulate_batch`; counts runs, including skipped ones.
    force : bool
        Delete part files in ``out_dir`` left by a run with other inputs; without it
        such files are an error (they would mix into the dataset).
    **conditions
        Run conditions (field names of :class:`~fastsim_panel.conditions.Conditions`).

    Returns
    -------
    DatasetReport
    """
    t0 = time.perf_counter()
    kind, address = parse_scheduler(scheduler)
    cond = Conditions.from_kwargs(**conditions)
    vehs = _as_vehicle_list(vehicles)
    if not vehs:
        raise InputError(Problem("no vehicles to simulate"))
    files = sorted({str(f) for f in trip_files})
    if not files:
        raise InputError(Problem("no trip files to simulate"))
    missing = [f for f in files if not Path(f).is_file()]
    if missing:
        raise InputError([Problem("trip file not found", file=f) for f in missing[:20]])
    out = Path(out_dir)
    chunks = plan_chunks(vehs, files, cond, chunk_runs)
    _prepare_out_dir(out, chunks, force)
    todo = [c for c in chunks if not (out / c.part_name).exists()]
    n_veh = len(vehs)
    total = len(files) * n_veh
    done_runs = (len(files) - sum(len(c.trip_files) for c in todo)) * n_veh
    bar = _progress_bar(total, progress_bar)
    if bar is not None:
        bar.update(done_runs)
    if progress is not None:
        progress(done_runs, total)

    def finished(chunk: Chunk, table) -> None:
        nonlocal done_runs
        _write_part(out, chunk, table)
        done_runs += len(chunk.trip_files) * n_veh
        if bar is not None:
            bar.update(len(chunk.trip_files) * n_veh)
        if progress is not None:
            progress(done_runs, total)

    worker_rss: dict[str, float] = {}
    try:
        if kind is Scheduler.LOCAL:
            for chunk in todo:
                finished(chunk, run_chunk(vehs, _load_trips(chunk), cond, chunk.first_run))
        else:
            worker_rss = _run_dask(kind, address, n_workers, vehs, todo, cond, finished)
    finally:
        if bar is not None:
            bar.close()
    _write_manifest(out, chunks, vehs, files, cond, scheduler)
    return DatasetReport(
        out_dir=out,
        n_vehicles=n_veh,
        n_trips=len(files),
        n_runs=total,
        n_chunks=len(chunks),
        chunks_skipped=len(chunks) - len(todo),
        chunks_run=len(todo),
        runs_computed=sum(len(c.trip_files) for c in todo) * n_veh,
        wall_s=time.perf_counter() - t0,
        peak_rss_mb=peak_rss_mb(),
        worker_peak_rss_mb=worker_rss,
        scheduler=scheduler,
    )


def run_chunk(
    vehicles: Sequence[Vehicle],
    trips: Sequence[tuple[str, Cycle | None]],
    conditions: Conditions,
    first_run: int,
    num_threads: int | None = None,
    thermal_sets: Sequence = (),
) -> pd.DataFrame:
    """Simulate one chunk (every trip with every vehicle); the part file's rows.

    Top-level so Dask can ship it to worker processes.  ``num_threads`` caps numba's
    threads in a worker (one thread per worker process avoids oversubscription);
    ``thermal_sets`` are user thermal parameter sets to register in the worker first.
    A trip given as ``(path, None)`` is read here (a worker on the same file system).

    Parameters
    ----------
    vehicles : sequence of Vehicle
        Vehicles; each trip is run with every one.
    trips : sequence of (str, Cycle or None)
        Trip file and its cycle (``None``: read from the file).
    conditions : Conditions
        Conditions of every run.
    first_run : int
        Run number of the chunk's first run in the whole dataset.
    num_threads : int, optional
        Numba threads for the chunk; ``None`` keeps the current setting.
    thermal_sets : sequence, optional
        Thermal parameter sets to register in the worker before running (workbook sets).
    """
    if thermal_sets:
        _register_thermal_sets(thermal_sets)
    if num_threads is not None:
        import numba

        numba.set_num_threads(max(1, min(num_threads, numba.config.NUMBA_NUM_THREADS)))
    if any(c is None for _, c in trips):
        from fastsim_panel.cycle import load_cycle

        trips = [(f, load_cycle(f) if c is None else c) for f, c in trips]
    run_vehs = [v for _ in trips for v in vehicles]
    run_cycs = [c for _, c in trips for _ in vehicles]
    results = _simulate_pairs(run_vehs, run_cycs, conditions)
    rows = [_summary_row(r.vehicle, r.cycle, r.summary) for r in results]
    files = [f for f, _ in trips for _ in vehicles]
    for i, (row, path) in enumerate(zip(rows, files, strict=True)):
        row["run_index"] = first_run + i
        row["trip_file"] = path
    return _rows_frame(rows, SUMMARY_COLUMNS + DATASET_EXTRA_COLUMNS)


def read_dataset(out_dir: str | os.PathLike) -> pd.DataFrame:
    """Read a :func:`run_dataset` directory, rows in run order.

    Parameters
    ----------
    out_dir : str or os.PathLike
        Directory written by :func:`run_dataset`.
    """
    import pyarrow.dataset as ds

    out = Path(out_dir)
    parts = sorted(out.glob(f"{_PART_PREFIX}*.parquet"))
    if not parts:
        return _rows_frame([], SUMMARY_COLUMNS + DATASET_EXTRA_COLUMNS)
    table = ds.dataset([str(p) for p in parts], format="parquet").to_table()
    frame = table.to_pandas()
    return frame.sort_values("run_index", kind="stable").reset_index(drop=True)


# --------------------------------------------------------------------------- internals


#: sources whose change can change a summary row (the model, the cycle reader, this module)
_MODEL_SOURCES = ("engine", "thermal", "vehicle.py", "conditions.py", "cycle.py", "units.py", "batch.py")


def model_code_digest() -> str:
    """SHA-256 of the model's source files, so results of other code are never reused."""
    pkg = Path(__file__).resolve().parent
    h = hashlib.sha256()
    for entry in _MODEL_SOURCES:
        path = pkg / entry
        files = sorted(path.rglob("*.py")) if path.is_dir() else [path]
        for f in files:
            h.update(str(f.relative_to(pkg)).encode() + b"\0")
            h.update(f.read_bytes())
    return h.hexdigest()


def _user_thermal_sets() -> tuple:
    """Thermal parameter sets registered in this process (e.g. a workbook's Thermal sheet).

    The registry lives in one process; Dask workers get these objects with every chunk.
    """
    from fastsim_panel.thermal import params as tp

    bundled = set(tp._bundled_sets())
    return tuple(tp.get_param_set(n) for n in tp.list_param_sets() if n not in bundled)


def _register_thermal_sets(sets) -> None:
    from fastsim_panel.thermal import params as tp

    known = set(tp.list_param_sets())
    for p in sets:
        if p.name not in known or tp.get_param_set(p.name) != p:
            tp.register_param_set(p)


def _load_trips(chunk: Chunk) -> list[tuple[str, Cycle]]:
    from fastsim_panel.cycle import load_cycle

    return [(path, load_cycle(path)) for path in chunk.trip_files]


@contextlib.contextmanager
def dask_client(kind: Scheduler, address: str | None = None, n_workers: int | None = None):
    """A Dask client for a run, closed (with its cluster) afterwards.

    Parameters
    ----------
    kind : Scheduler
        ``Scheduler.PROCESSES``: a LocalCluster of ``n_workers`` single-threaded worker
        processes started for the run; otherwise the existing scheduler at ``address``.
    address : str, optional
        ``tcp://HOST:PORT`` of an existing scheduler.
    n_workers : int, optional
        Worker processes of the LocalCluster [-] (default :func:`os.cpu_count`).
    """
    from distributed import Client, LocalCluster

    cluster = None
    if kind is Scheduler.PROCESSES:
        # no Bokeh dashboard (the CLI never loads Bokeh); the scheduler's small HTTP server
        # (health, metrics) on a free port: the default 8787 may be taken by another cluster
        cluster = LocalCluster(
            n_workers=n_workers or os.cpu_count() or 1, threads_per_worker=1, processes=True,
            host="127.0.0.1", dashboard_address="127.0.0.1:0", scheduler_kwargs={"dashboard": False},
        )
        client = Client(cluster)
    else:
        client = Client(address)
    try:
        yield client
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def _run_dask(kind, address, n_workers, vehs, todo, cond, finished) -> dict[str, float]:
    """Run chunks on Dask, at most two per worker in flight; returns worker peak RSS [MB]."""
    from distributed import as_completed

    with dask_client(kind, address, n_workers) as client:
        n_slots = max(1, len(client.scheduler_info().get("workers", {})) or 1)
        threads = 1 if kind is Scheduler.PROCESSES else None
        vehs_future = client.scatter(list(vehs), broadcast=True)
        thermal_sets = _user_thermal_sets()
        pending = iter(todo)
        futures = {}

        def submit(chunk: Chunk):
            # a LocalCluster shares this file system: its workers parse the trip files in
            # parallel; a remote cluster may not see them, so they are sent already read
            trips = ([(f, None) for f in chunk.trip_files] if kind is Scheduler.PROCESSES
                     else _load_trips(chunk))
            fut = client.submit(
                run_chunk, vehs_future, trips, cond, chunk.first_run, threads, thermal_sets,
                key=f"fastsim-chunk-{chunk.key[:24]}", pure=False,
            )
            futures[fut.key] = chunk
            return fut

        initial = [submit(c) for c in itertools.islice(pending, 2 * n_slots)]
        queue = as_completed(initial)
        for fut in queue:
            chunk = futures.pop(fut.key)
            finished(chunk, fut.result())
            nxt = next(pending, None)
            if nxt is not None:
                queue.add(submit(nxt))
        return {str(k): float(v) for k, v in client.run(peak_rss_mb).items()}


def _prepare_out_dir(out: Path, chunks: list[Chunk], force: bool) -> None:
    if out.exists() and not out.is_dir():
        raise InputError(Problem("output must be a dataset directory; a file of that name exists", file=str(out)))
    if out.is_dir():
        entries = [p for p in out.iterdir()]
        ours = (out / _MANIFEST).exists() or all(
            p.name.startswith(_PART_PREFIX) for p in entries if not p.name.startswith(".")
        )
        if entries and not ours:
            raise InputError(
                Problem("output directory exists and is not a fastsim_panel batch dataset "
                        "(no _manifest.json); choose a new --out", file=str(out))
            )
        wanted = {c.part_name for c in chunks}
        stale = [p for p in out.glob(f"{_PART_PREFIX}*.parquet") if p.name not in wanted]
        if stale and not force:
            raise InputError(
                Problem(f"output directory holds {len(stale)} part file(s) of a run with other "
                        "inputs (vehicles, trips, conditions or version); use --force to delete "
                        "them or choose a new --out", file=str(out))
            )
        for p in stale:
            p.unlink()
    out.mkdir(parents=True, exist_ok=True)


def _write_part(out: Path, chunk: Chunk, frame: pd.DataFrame) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    table = pa.Table.from_pandas(frame, schema=_dataset_schema(), preserve_index=False)
    atomic_write(out / chunk.part_name, lambda tmp: pq.write_table(table, tmp))


def _dataset_schema():
    import pyarrow as pa

    fields = [pa.field(name, pa.string()) for name in ("vehicle_name", "powertrain", "cycle")]
    fields += [pa.field(name, pa.float64()) for name in _SUMMARY_VALUES]
    fields += [pa.field("run_index", pa.int64()), pa.field("trip_file", pa.string())]
    return pa.schema(fields)


def _write_manifest(out, chunks, vehs, files, cond, scheduler) -> None:
    from fastsim_panel import __version__

    manifest = {
        "format": _DATASET_FORMAT,
        "fastsim_panel_version": __version__,
        "model_code_sha256": model_code_digest(),
        "written_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "scheduler": scheduler,
        "conditions": _stable_repr(cond),
        "vehicles": [v.name for v in vehs],
        "n_trips": len(files),
        "run_order": "run_index = trip_position * n_vehicles + vehicle_position; trips sorted by path",
        "chunks": [
            {"part": c.part_name, "key": c.key, "first_run": c.first_run,
             "n_runs": len(c.trip_files) * len(vehs), "first_trip": c.trip_files[0],
             "last_trip": c.trip_files[-1]}
            for c in chunks
        ],
    }
    atomic_write_text(out / _MANIFEST, json.dumps(manifest, indent=1))


def _file_digest(path: str) -> bytes:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.digest()


def _stable_repr(obj) -> str:
    """A repr that is identical across processes and runs (arrays by content)."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        inner = ", ".join(
            f"{f.name}={_stable_repr(getattr(obj, f.name))}" for f in dataclasses.fields(obj)
        )
        return f"{type(obj).__name__}({inner})"
    if isinstance(obj, np.ndarray):
        return f"array({obj.dtype.str},{obj.shape},{hashlib.sha256(np.ascontiguousarray(obj).tobytes()).hexdigest()})"
    if isinstance(obj, enum.Enum):
        return f"{type(obj).__name__}.{obj.name}"
    if isinstance(obj, (list, tuple)):
        return "(" + ",".join(_stable_repr(x) for x in obj) + ")"
    if isinstance(obj, float):
        return repr(float(obj))
    return repr(obj)
