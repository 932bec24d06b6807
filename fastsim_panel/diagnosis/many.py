"""Diagnose many recordings of one vehicle, each on its own, in parallel.

:func:`diagnose_each` runs one :func:`fastsim_panel.diagnosis.diagnose` per recording
(independent diagnoses: nothing is shared between the recordings) on a pool of worker
processes of this machine, or on Dask, with the scheduler strings of
:func:`fastsim_panel.batch.parse_scheduler`:

``"local"`` (default)
    a process pool of ``n_workers`` (default :func:`os.cpu_count`) processes; each
    worker receives the vehicle once, when it starts.
``"processes"``
    a Dask ``LocalCluster`` of worker processes started for the call.
``"tcp://HOST:PORT"``
    an existing Dask cluster; the recordings are read here and sent to the workers
    (which need fastsim_panel installed, not the files).

With ``out_dir`` every finished diagnosis is written at once as
``out_dir/<name>.json`` (the report's :meth:`~fastsim_panel.diagnosis.DiagnosisReport.to_dict`)
and the table as ``out_dir/summary.csv``.  A recording whose JSON already exists is not
diagnosed again, so an interrupted run resumes where it stopped.  A recording that
cannot be read or diagnosed becomes an error row naming the file and never stops the
others (it has no JSON, so the next run tries it again).
"""

from __future__ import annotations

import contextlib
import json
import os
import sys
import time
from collections.abc import Iterable
from pathlib import Path

from fastsim_panel._io import atomic_write, atomic_write_text
from fastsim_panel.errors import InputError, Problem

#: columns of the summary table, in order
SUMMARY_COLUMNS = (
    "recording", "vehicle", "status", "baseline_energy_error_pct", "final_energy_error_pct",
    "effects", "possible", "unexplained", "seconds", "error", "json",
)

SUMMARY_NAME = "summary.csv"


def report_names(paths: Iterable[str | os.PathLike]) -> list[str]:
    """A distinct file-name stem for each recording path.

    The file stem when it is unique among ``paths``; otherwise the shortest run of
    trailing path parts that tells the files apart, joined by ``"__"`` (so
    ``trips/TripA01/recording.csv`` and ``trips/TripA03/recording.csv`` become
    ``TripA01__recording`` and ``TripA03__recording``).

    Parameters
    ----------
    paths : iterable of path-like
        Recording files (each listed once).

    Returns
    -------
    list of str
        One name per path, same order.
    """
    parts = [Path(p).resolve().with_suffix("").parts for p in paths]
    names: list[str | None] = [None] * len(parts)
    depth = 1
    while any(n is None for n in names):
        cand = ["__".join(p[-depth:]) for p in parts]
        counts: dict[str, int] = {}
        for c in cand:
            counts[c] = counts.get(c, 0) + 1
        for i, c in enumerate(cand):
            if names[i] is None and (counts[c] == 1 or depth >= len(parts[i])):
                names[i] = c
        depth += 1
    return [str(n) for n in names]


# --------------------------------------------------------------------------- rows


def _row_from_dict(recording: str, report: dict, seconds: float, status: str, json_path) -> dict:
    return {
        "recording": recording,
        "vehicle": report.get("vehicle", ""),
        "status": status,
        "baseline_energy_error_pct": float(report["baseline"]["energy_error_pct"]),
        "final_energy_error_pct": float(report["final"]["energy_error_pct"]),
        "effects": ";".join(f["effect"] for f in report.get("findings", [])),
        "possible": ";".join(p["effect"] for p in report.get("possible", [])),
        "unexplained": bool(report.get("unexplained", False)),
        "seconds": seconds,
        "error": "",
        "json": "" if json_path is None else str(json_path),
    }


def _error_row(recording: str, vehicle: str, message: str, seconds: float = float("nan")) -> dict:
    return {
        "recording": recording, "vehicle": vehicle, "status": "error",
        "baseline_energy_error_pct": float("nan"), "final_energy_error_pct": float("nan"),
        "effects": "", "possible": "", "unexplained": None, "seconds": seconds,
        "error": message, "json": "",
    }


def _error_text(exc: BaseException) -> str:
    if isinstance(exc, InputError):
        return "; ".join(str(p) for p in exc.problems)
    return f"{type(exc).__name__}: {exc}"


# --------------------------------------------------------------------------- workers

_WORKER_VEHICLE = None


def _init_worker(vehicle) -> None:
    """Process-pool initializer: keep the vehicle; one numba thread per worker process."""
    global _WORKER_VEHICLE
    _WORKER_VEHICLE = vehicle
    try:
        import numba

        numba.set_num_threads(1)
    except Exception:  # noqa: BLE001 - numba threading is an optimisation only
        pass


def _diagnose_one(recording, vehicle, kwargs: dict) -> tuple[str, dict | None, str, float]:
    """One diagnosis; ``(label, report dict or None, error text, seconds)``, never raises.

    ``recording`` is a path (read here) or a :class:`~fastsim_panel.recordings.Recording`.
    """
    from fastsim_panel.diagnosis import diagnose
    from fastsim_panel.diagnosis.report import _jsonable

    label = str(getattr(recording, "path", None) or recording)
    t0 = time.perf_counter()
    try:
        report = diagnose(recording, vehicle, **kwargs)
        return label, _jsonable(report.to_dict()), "", time.perf_counter() - t0
    except Exception as exc:  # noqa: BLE001 - a failing recording is an error row, the batch goes on
        return label, None, _error_text(exc), time.perf_counter() - t0


def _pool_task(recording, kwargs: dict):
    return _diagnose_one(recording, _WORKER_VEHICLE, kwargs)


# --------------------------------------------------------------------------- runners


def _run_serial(todo, vehicle, kwargs, done) -> None:
    for i, path in todo:
        done(i, _diagnose_one(path, vehicle, kwargs))


#: thread-pool sizes of numpy's BLAS / OpenMP libraries, read when a worker imports numpy
_THREAD_ENV = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


@contextlib.contextmanager
def _single_threaded_children():
    """One BLAS / OpenMP thread in the worker processes started inside this block.

    The pool already runs one worker per core; a multi-threaded BLAS in each worker
    oversubscribes the cores (Dask's nanny sets the same variables for its workers).
    Variables the user has set are kept; the parent's environment is restored on exit.
    """
    added = [name for name in _THREAD_ENV if name not in os.environ]
    for name in added:
        os.environ[name] = "1"
    try:
        yield
    finally:
        for name in added:
            os.environ.pop(name, None)


def _run_pool(todo, vehicle, kwargs, n_workers, done) -> None:
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed

    # spawn, not fork: the parent may hold numba / tqdm threads; a forked copy of a
    # multi-threaded process can deadlock
    ctx = multiprocessing.get_context("spawn")
    with _single_threaded_children(), ProcessPoolExecutor(
            max_workers=n_workers, mp_context=ctx, initializer=_init_worker, initargs=(vehicle,)) as pool:
        futures = {pool.submit(_pool_task, path, kwargs): i for i, path in todo}
        labels = dict(todo)
        for fut in as_completed(futures):
            i = futures[fut]
            try:
                result = fut.result()
            except Exception as exc:  # noqa: BLE001 - a worker that died is an error row too
                result = (labels[i], None, _error_text(exc), float("nan"))
            done(i, result)


def _load_or_error(path: str):
    """The recording read here (for a remote cluster), or the path when it cannot be read.

    A path that cannot be read is sent as it is: the worker fails on it the same way and
    the failure becomes an error row.
    """
    from fastsim_panel.recordings import load_recording

    try:
        return load_recording(path)
    except Exception:  # noqa: BLE001 - reported by the worker as an error row
        return path


def _run_dask(kind, address, todo, vehicle, kwargs, n_workers, done) -> None:
    from distributed import as_completed

    from fastsim_panel.batch import Scheduler, dask_client

    with dask_client(kind, address, n_workers) as client:
        n_slots = max(1, len(client.scheduler_info().get("workers", {})) or 1)
        veh_future = client.scatter(vehicle, broadcast=True)
        pending = iter(todo)
        futures = {}
        labels = dict(todo)

        def submit(item):
            i, path = item
            # a LocalCluster shares this file system: its workers read the files; a remote
            # cluster may not see them, so they are sent already read
            rec = path if kind is Scheduler.PROCESSES else _load_or_error(path)
            fut = client.submit(_diagnose_one, rec, veh_future, kwargs, pure=False,
                                key=f"fastsim-diagnose-{i}-{os.getpid()}-{time.monotonic_ns()}")
            futures[fut.key] = i
            return fut

        initial = [submit(item) for item in _take(pending, 2 * n_slots)]
        queue = as_completed(initial)
        for fut in queue:
            i = futures.pop(fut.key)
            try:
                result = fut.result()
            except Exception as exc:  # noqa: BLE001 - a lost worker is an error row too
                result = (labels[i], None, _error_text(exc), float("nan"))
            done(i, result)
            nxt = next(pending, None)
            if nxt is not None:
                queue.add(submit(nxt))


def _take(it, n):
    out = []
    for _ in range(n):
        item = next(it, None)
        if item is None:
            break
        out.append(item)
    return out


# --------------------------------------------------------------------------- API


def diagnose_each(recordings, vehicle, *, workbook=None, scheduler: str = "local",
                  n_workers: int | None = None, out_dir=None, progress: bool = True,
                  **diagnose_kwargs):
    """Diagnose every recording on its own with one vehicle, in parallel; one summary row each.

    Parameters
    ----------
    recordings : iterable of path-like
        Recording files (any format :func:`fastsim_panel.recordings.load_recording` reads).
    vehicle : Vehicle or str
        The vehicle, or its name in ``workbook`` (resolved once, here, as
        :func:`fastsim_panel.diagnosis.diagnose` does).
    workbook : path, optional
        Workbook to look the vehicle name up in (default: the bundled one).
    scheduler : str
        ``"local"`` (a process pool on this machine), ``"processes"`` (a Dask LocalCluster)
        or a Dask scheduler address ``"tcp://HOST:PORT"``
        (:func:`fastsim_panel.batch.parse_scheduler`).
    n_workers : int, optional
        Worker processes for ``"local"`` and ``"processes"`` [-] (default
        :func:`os.cpu_count`); ``1`` with ``"local"`` runs in this process.
    out_dir : path, optional
        Folder (created) for ``<name>.json`` per recording (names from :func:`report_names`)
        and ``summary.csv``.  Existing JSON files of the same vehicle are read instead of
        diagnosing again (resume).  ``None``: nothing is written.
    progress : bool
        Show a tqdm progress bar on stderr.
    **diagnose_kwargs
        Passed to every :func:`fastsim_panel.diagnosis.diagnose` call (``channel``,
        ``effects``, ``context``, ``ambient_c``, ...).

    Returns
    -------
    pandas.DataFrame
        Columns :data:`SUMMARY_COLUMNS`, one row per recording in the given order:
        ``baseline_energy_error_pct`` and ``final_energy_error_pct`` [%] (measured minus
        simulated energy before and after the findings), ``effects`` and ``possible``
        (effect names joined by ``;``), ``unexplained`` (bool), ``seconds`` [s] (time of
        the diagnosis; NaN for a resumed row), ``status`` (``ok``, ``resumed`` or
        ``error``), ``error`` (the reason, naming the file) and ``json`` (the file written).

    Notes
    -----
    The local pool starts its workers with ``spawn`` (never ``fork``: a copy of a
    process running numba or tqdm threads can deadlock), so a script that calls this
    function must guard its top level with ``if __name__ == "__main__":``, as for any
    :mod:`multiprocessing` pool.

    Raises
    ------
    InputError
        An unknown vehicle, a bad scheduler or worker count, or ``out_dir`` is a file.
    """
    import pandas as pd

    from fastsim_panel.batch import Scheduler, parse_scheduler

    try:
        kind, address = parse_scheduler(scheduler)
    except ValueError as exc:
        raise InputError(Problem(str(exc))) from None
    if n_workers is not None and int(n_workers) < 1:
        raise InputError(Problem(f"n_workers must be >= 1, got {n_workers}"))
    if isinstance(vehicle, str):
        from fastsim_panel.calibration import find_vehicle

        vehicle = find_vehicle(vehicle, workbook)
    paths = list({os.path.abspath(p): str(p) for p in map(str, recordings)}.values())  # each once
    out = None if out_dir is None else Path(out_dir)
    json_paths, rows, todo = _plan(paths, out, vehicle.name)

    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(paths), initial=len(paths) - len(todo), unit="trip", file=sys.stderr,
                   dynamic_ncols=True, mininterval=0.5)

    def done(i: int, result) -> None:
        _label, report, error, seconds = result
        path, jp = paths[i], json_paths[i]
        if report is None:
            message = error if path in error else f"{path}: {error}"
            rows[i] = _error_row(path, vehicle.name, message, seconds)
        else:
            if jp is not None:
                atomic_write_text(jp, json.dumps(report, indent=2))
            rows[i] = _row_from_dict(path, report, seconds, "ok", jp)
        if bar is not None:
            bar.update(1)

    workers = int(n_workers or os.cpu_count() or 1)
    try:
        if not todo:
            pass
        elif kind is Scheduler.LOCAL and (workers == 1 or len(todo) == 1):
            _run_serial(todo, vehicle, diagnose_kwargs, done)
        elif kind is Scheduler.LOCAL:
            _run_pool(todo, vehicle, diagnose_kwargs, min(workers, len(todo)), done)
        else:
            _run_dask(kind, address, todo, vehicle, diagnose_kwargs, workers, done)
    finally:
        if bar is not None:
            bar.close()
    frame = pd.DataFrame([r for r in rows if r is not None], columns=list(SUMMARY_COLUMNS))
    if out is not None:
        atomic_write(out / SUMMARY_NAME, lambda tmp: frame.to_csv(tmp, index=False))
    return frame


def _plan(paths: list[str], out: Path | None, vehicle_name: str):
    """The JSON file of each recording, the rows resumed from those already written, and what is left to do.

    Returns
    -------
    json_paths : list of Path or None
        ``<out>/<name>.json`` per recording (``None`` without ``out``).
    rows : list of dict or None
        The resumed rows, ``None`` where a recording is to be diagnosed.
    todo : list of (int, str)
        Index and path of each recording to diagnose.
    """
    if out is not None:
        if out.exists() and not out.is_dir():
            raise InputError(Problem("output folder is a file", file=str(out)))
        out.mkdir(parents=True, exist_ok=True)
    json_paths = [None if out is None else out / f"{name}.json" for name in report_names(paths)]
    rows: list[dict | None] = [None] * len(paths)
    todo = []
    for i, (path, jp) in enumerate(zip(paths, json_paths, strict=True)):
        if jp is not None and jp.is_file():
            rows[i] = _resumed_row(path, jp, vehicle_name)
            if rows[i] is not None:
                continue
        todo.append((i, path))
    return json_paths, rows, todo


def _resumed_row(path: str, json_path: Path, vehicle_name: str) -> dict | None:
    """The row of a diagnosis already written, or an error row when the file is not one of ours."""
    try:
        report = json.loads(json_path.read_text(encoding="utf-8"))
        if report.get("vehicle") != vehicle_name:
            return _error_row(path, vehicle_name,
                              f"{json_path}: holds a diagnosis for vehicle {report.get('vehicle')!r}, "
                              f"not {vehicle_name!r}; remove it or choose another output folder")
        return _row_from_dict(path, report, float("nan"), "resumed", json_path)
    except (OSError, ValueError, KeyError, TypeError):
        return None  # unreadable or incomplete: diagnose again and replace it
