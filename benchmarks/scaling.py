"""How fastsim_panel's batch throughput scales on this machine; writes docs/img/scaling.png.

Usage (from the repository root; needs matplotlib, ``pip install -e .[bench]``)::

    python3 benchmarks/scaling.py            # about 3 minutes on 2 cores

Three panels:

1. **throughput vs batch size**: runs per second of one ``engine.simulate_many(...,
   traces=False, pairwise=True)`` call with 1 ... 1024 runs (the 70 vehicles in turn, on
   UDDS), with all numba threads.  Small batches pay the per-call packing overhead and
   cannot use both cores.
2. **throughput vs workers**: the same 512-run batch with 1 .. N numba threads in this
   process, and ``batch.run_dataset`` over trip files with a Dask ``LocalCluster`` of
   1 .. N worker processes (one thread each; cluster start-up excluded).
3. **cost vs number of trips**: CPU time (and wall time) of ``batch.run_dataset`` (in-process) for
   5 vehicles x 50 ... 800 synthetic real-world trips; a linear fit shows the cost per
   trip (it should be a straight line through about zero: no per-trip overhead that grows).

Trips are made reproducibly (seed 1) by chaining stop-to-stop pieces of the EPA UDDS,
HWFET and US06 schedules with idle periods between them, 5 to 30 minutes long.
Numbers go to ``benchmarks/scaling.json`` and ``benchmarks/scaling.md``.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
IMG = ROOT / "docs" / "img" / "scaling.png"


def micro_trips() -> list[np.ndarray]:
    """Stop-to-stop speed pieces [m/s] of UDDS, HWFET and US06 (1 s steps)."""
    from fastsim_panel.cycle import load_cycle

    pieces = []
    for name in ("udds", "hwfet", "us06"):
        v = load_cycle(name).speed_mps
        moving = np.flatnonzero(v > 0)
        splits = np.flatnonzero(np.diff(moving) > 1)
        for seg in np.split(moving, splits + 1):
            if len(seg) > 15:
                pieces.append(v[seg[0] - 1 if seg[0] > 0 else 0: seg[-1] + 2])
    return pieces


def make_trips(n: int, out_dir: Path, seed: int = 1) -> list[str]:
    """Write ``n`` synthetic trips (CSV: time_s, speed_mps) of 5-30 min; return the paths."""
    out_dir.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(seed)
    pieces = micro_trips()
    paths = []
    for k in range(n):
        target_s = rng.uniform(300, 1800)
        parts, length = [np.zeros(5)], 5
        while length < target_s:
            p = pieces[rng.integers(len(pieces))]
            idle = np.zeros(int(rng.integers(5, 60)))
            parts += [p, idle]
            length += len(p) + len(idle)
        v = np.concatenate(parts)
        path = out_dir / f"trip_{k:05d}.csv"
        with open(path, "w", encoding="utf-8") as fh:
            fh.write("time_s,speed_mps\n")
            fh.writelines(f"{t},{s:.4f}\n" for t, s in enumerate(v))
        paths.append(str(path))
    return paths


def fleet_run(n_trips: int, tmp: Path) -> dict:
    """``fastsim-panel batch`` on all bundled vehicles x ``n_trips`` trips, in a fresh process."""
    import subprocess

    trips = tmp / "fleet_trips"
    make_trips(n_trips, trips, seed=2)
    cmd = [sys.executable, "-m", "fastsim_panel", "batch", "--cycles", str(trips), "--out",
           str(tmp / "fleet.parquet"), "-q"]
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise RuntimeError(proc.stderr[-2000:])
    again = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT)
    return {"trips": n_trips, "command": "fastsim-panel batch --cycles DIR --out fleet.parquet",
            "process_wall_s": wall, "lines": proc.stderr.strip().splitlines()[-3:],
            "rerun_lines": again.stderr.strip().splitlines()[-3:]}


def _best_of(fn, repeats: int) -> float:
    """Smallest wall time of ``repeats`` calls [s]."""
    return _best_of_both(fn, repeats)[0]


def _best_of_both(fn, repeats: int) -> tuple[float, float]:
    """Smallest wall time and smallest CPU time (all threads of this process) of ``repeats`` calls [s].

    CPU time is the cost that does not depend on what else the machine is doing.
    """
    walls, cpus = [], []
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        fn()
        walls.append(time.perf_counter() - t0)
        cpus.append(time.process_time() - c0)
    return min(walls), min(cpus)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=3, help="best of N for each point")
    ap.add_argument("--max-trips", type=int, default=800)
    ap.add_argument("--no-dask", action="store_true")
    ap.add_argument("--fleet-trips", type=int, default=2000,
                    help="trips for the fleet run through the CLI (70 vehicles each); 0 = skip")
    args = ap.parse_args(argv)

    import numba

    from fastsim_panel.batch import run_dataset
    from fastsim_panel.cycle import load_cycle
    from fastsim_panel.engine import simulate_many
    from fastsim_panel.workbook import load_workbook

    cores = os.cpu_count() or 1
    load_start = os.getloadavg()
    vehicles = list(load_workbook().vehicles.values())
    udds = load_cycle("udds")
    simulate_many(vehicles[:2], [udds, udds], traces=False, pairwise=True)  # JIT / cache load
    simulate_many(vehicles[:1], [udds], traces=False, pairwise=True)

    # 1. throughput vs batch size
    sizes = [1, 2, 4, 8, 16, 32, 64, 128, 256, 512, 1024]
    by_size = []
    for n in sizes:
        vs = [vehicles[i % len(vehicles)] for i in range(n)]
        t = _best_of(lambda vs=vs, n=n: simulate_many(vs, [udds] * n, traces=False, pairwise=True),
                     args.repeats)
        by_size.append({"runs": n, "wall_s": t, "runs_per_s": n / t, "steps_per_s": n * len(udds) / t})
        print(f"batch {n:5d}: {n / t:8.0f} runs/s", file=sys.stderr)

    # 2. throughput vs threads / workers
    n = 512
    vs = [vehicles[i % len(vehicles)] for i in range(n)]
    by_threads = []
    for k in range(1, cores + 1):
        numba.set_num_threads(k)
        t = _best_of(lambda: simulate_many(vs, [udds] * n, traces=False, pairwise=True), args.repeats)
        by_threads.append({"threads": k, "runs_per_s": n / t, "steps_per_s": n * len(udds) / t})
        print(f"threads {k}: {n / t:8.0f} runs/s", file=sys.stderr)
    numba.set_num_threads(cores)

    tmp = Path(tempfile.mkdtemp(prefix="scaling-"))
    try:
        five = vehicles[:5]
        trips = make_trips(args.max_trips, tmp / "trips_all")
        by_workers = []
        dask_trips = trips[:200]
        dask_steps = sum(sum(1 for _ in open(p)) - 1 for p in dask_trips) * len(five)
        t = _best_of(lambda: run_dataset(five, dask_trips, tmp / f"local{time.perf_counter_ns()}",
                                         chunk_runs=100), args.repeats)
        local_trip_run = {"runs_per_s": len(dask_trips) * len(five) / t, "steps_per_s": dask_steps / t}
        print(f"run_dataset local: {dask_steps / t / 1e6:6.2f} M steps/s", file=sys.stderr)
        if not args.no_dask:
            from distributed import Client, LocalCluster

            for k in range(1, cores + 1):
                with LocalCluster(n_workers=k, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address="127.0.0.1:0",
                                  scheduler_kwargs={"dashboard": False}) as cluster, Client(cluster) as client:
                    client.run(lambda: __import__("fastsim_panel.engine"))  # worker warm-up
                    run_dataset(five, dask_trips[:10], tmp / f"warm{k}", scheduler=cluster.scheduler_address,
                                chunk_runs=25)
                    best = None
                    for i in range(args.repeats):
                        t0 = time.perf_counter()
                        rep = run_dataset(five, dask_trips, tmp / f"dask{k}_{i}",
                                          scheduler=cluster.scheduler_address, chunk_runs=100)
                        t = time.perf_counter() - t0
                        best = t if best is None else min(best, t)
                by_workers.append({"workers": k, "runs_per_s": rep.n_runs / best,
                                   "steps_per_s": dask_steps / best})
                print(f"dask workers {k}: {dask_steps / best / 1e6:6.2f} M steps/s", file=sys.stderr)

        # 3. cost vs number of trips (in-process, fresh output each time)
        counts = [c for c in (50, 100, 200, 400, 800, 1600) if c <= args.max_trips]
        by_trips = []
        for c in counts:
            def once(c=c):
                out = tmp / f"trips{c}"
                shutil.rmtree(out, ignore_errors=True)
                return run_dataset(five, trips[:c], out, chunk_runs=500)
            t, cpu = _best_of_both(once, args.repeats)
            steps = sum(sum(1 for _ in open(p)) - 1 for p in trips[:c])
            by_trips.append({"trips": c, "runs": c * len(five), "steps": steps * len(five), "wall_s": t,
                             "cpu_s": cpu})
            print(f"trips {c:5d}: {t:7.2f} s wall, {cpu:7.2f} s CPU", file=sys.stderr)

        # 4. a fleet through the command line: all 70 vehicles x thousands of trips
        fleet = None
        if args.fleet_trips:
            fleet = fleet_run(args.fleet_trips, tmp)
            print(f"fleet: {fleet['lines']}", file=sys.stderr)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)

    x = np.array([r["trips"] for r in by_trips], float)
    y = np.array([r["cpu_s"] for r in by_trips])  # CPU time: the cost, independent of other load
    slope, intercept = np.polyfit(x, y, 1)
    resid = y - (slope * x + intercept)
    r2 = 1 - np.sum(resid**2) / np.sum((y - y.mean()) ** 2)
    steps_per_s = statistics.median(r["steps"] / r["cpu_s"] for r in by_trips)
    result = {
        "date_utc": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
        "cores": cores, "load_average_start": load_start, "load_average_end": os.getloadavg(),
        "by_batch_size": by_size, "by_threads": by_threads, "by_dask_workers": by_workers,
        "run_dataset_local_200_trips": local_trip_run,
        "by_trips": by_trips,
        "fleet_cli": fleet,
        "trips_fit": {"s_per_trip": slope, "intercept_s": intercept, "r2": r2,
                      "vehicles": 5, "median_steps_per_s": steps_per_s},
    }
    (HERE / "scaling.json").write_text(json.dumps(result, indent=1))
    plot(result)
    (HERE / "scaling.md").write_text(render(result))
    print((HERE / "scaling.md").read_text())
    return 0


def plot(res: dict) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 3, figsize=(13, 3.8))
    b = res["by_batch_size"]
    ax[0].semilogx([r["runs"] for r in b], [r["steps_per_s"] / 1e6 for r in b], "o-")
    ax[0].set(xlabel="runs per simulate_many call (UDDS)", ylabel="M simulated vehicle-seconds / s",
              title="throughput vs batch size", ylim=(0, None))
    th = res["by_threads"]
    ax[1].plot([r["threads"] for r in th], [r["steps_per_s"] / 1e6 for r in th], "o-",
               label="simulate_many, 512 UDDS runs: numba threads")
    if res["by_dask_workers"]:
        w = res["by_dask_workers"]
        ax[1].plot([r["workers"] for r in w], [r["steps_per_s"] / 1e6 for r in w], "s--",
                   label="run_dataset, 200 trip files: Dask workers")
    loc = res["run_dataset_local_200_trips"]
    ax[1].axhline(loc["steps_per_s"] / 1e6, color="gray", ls=":", label="run_dataset, 200 trip files: local")
    ax[1].set(xlabel="threads / worker processes", ylabel="M simulated vehicle-seconds / s",
              title=f"throughput vs workers ({res['cores']} cores)", ylim=(0, None))
    ax[1].set_xticks(range(1, res["cores"] + 1))
    ax[1].legend(fontsize=7)
    t = res["by_trips"]
    f = res["trips_fit"]
    x = np.array([r["trips"] for r in t])
    ax[2].plot(x, [r["cpu_s"] for r in t], "o", label="run_dataset, 5 vehicles: CPU time")
    ax[2].plot(x, [r["wall_s"] for r in t], "x", color="gray", label="wall time (shared machine)")
    ax[2].plot(x, f["s_per_trip"] * x + f["intercept_s"], "-",
               label=f"linear fit (CPU): {f['s_per_trip'] * 1e3:.1f} ms/trip, R²={f['r2']:.4f}")
    ax[2].set(xlabel="trips (5-30 min each)", ylabel="time [s]", title="cost vs number of trips",
              xlim=(0, None), ylim=(0, None))
    ax[2].legend(fontsize=8)
    fig.suptitle(f"fastsim_panel batch scaling ({res['date_utc']}, load avg {res['load_average_start'][0]:.1f})",
                 fontsize=10)
    fig.tight_layout()
    IMG.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(IMG, dpi=110)


def render(res: dict) -> str:
    f = res["trips_fit"]
    lines = [
        "# Batch scaling on this machine",
        "",
        f"`benchmarks/scaling.py`, {res['date_utc']}, {res['cores']} cores, load average "
        f"{res['load_average_start'][0]:.1f} -> {res['load_average_end'][0]:.1f} (shared machine). "
        "Figure: `docs/img/scaling.png`.",
        "",
        "| UDDS runs per `simulate_many` call | runs/s | M vehicle-s/s |", "|---:|---:|---:|",
        *[f"| {r['runs']} | {r['runs_per_s']:.0f} | {r['steps_per_s'] / 1e6:.2f} |" for r in res["by_batch_size"]],
        "",
        "| numba threads (512 UDDS runs) | runs/s | M vehicle-s/s |", "|---:|---:|---:|",
        *[f"| {r['threads']} | {r['runs_per_s']:.0f} | {r['steps_per_s'] / 1e6:.2f} |" for r in res["by_threads"]],
        "",
        f"`run_dataset` in-process, 5 vehicles x 200 trip files: {res['run_dataset_local_200_trips']['runs_per_s']:.0f} "
        f"runs/s, {res['run_dataset_local_200_trips']['steps_per_s'] / 1e6:.2f} M vehicle-s/s (includes reading "
        "the CSV files and writing Parquet).",
    ]
    if res["by_dask_workers"]:
        lines += ["", "| Dask worker processes (5 vehicles x 200 trip files) | runs/s | M vehicle-s/s |",
                  "|---:|---:|---:|",
                  *[f"| {r['workers']} | {r['runs_per_s']:.0f} | {r['steps_per_s'] / 1e6:.2f} |"
                    for r in res["by_dask_workers"]]]
    lines += ["", "| trips | runs | CPU time | wall time |", "|---:|---:|---:|---:|",
              *[f"| {r['trips']} | {r['runs']} | {r['cpu_s']:.2f} s | {r['wall_s']:.2f} s |"
                for r in res["by_trips"]],
              "",
              f"Linear fit of CPU time: {f['s_per_trip'] * 1e3:.2f} ms per trip (5 vehicles), intercept "
              f"{f['intercept_s']:.2f} s, R² = {f['r2']:.4f}; {f['median_steps_per_s'] / 1e6:.2f} M "
              "simulated vehicle-seconds per CPU second."]
    fl = res.get("fleet_cli")
    if fl:
        lines += ["", f"## Fleet through the command line ({fl['trips']} trips x all bundled vehicles)", "",
                  f"`{fl['command']}` in a fresh process ({fl['process_wall_s']:.1f} s including start-up):", "",
                  "```", *fl["lines"], "```", "", "The same command again (resume: nothing left to do):", "",
                  "```", *fl["rerun_lines"], "```"]
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    sys.exit(main())
