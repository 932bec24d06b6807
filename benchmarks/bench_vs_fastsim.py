"""Speed and agreement of fastsim_panel against the real FASTSim 2.1.5 and 3.1.0, side by side.

Usage (from the repository root, with the project installed)::

    python3 benchmarks/bench_vs_fastsim.py                # 5 repeats, writes benchmarks/results.md
    python3 benchmarks/bench_vs_fastsim.py --repeats 3 --no-fastsim3
    python3 benchmarks/bench_vs_fastsim.py --repeats 5 --with-diagnosis   # + issue #15's diagnosis figures

What is measured
----------------
* **single run**: one conventional vehicle (2016 Toyota Corolla) on UDDS, ``--single-n``
  runs per repeat; the wall time of one run from vehicle and cycle objects to results.
  fastsim_panel: ``engine.simulate(...).summary`` (per-step traces kept, like FASTSim; the
  summary is computed on first use, so it is read inside the timing).  ``simulate`` packs a
  vehicle and a cycle once and reuses them; the row "new objects" times runs on a fresh copy of
  the vehicle and the cycle each time (nothing cached), FASTSim's ``RustSimDrive(cyc, veh)``
  being its own per-run set-up;
  FASTSim 2.1.5: ``RustSimDrive(cyc, veh)`` + ``sim_drive()``;
  FASTSim 3.1.0: ``SimDrive(veh, cyc, params)`` + ``walk()``.
* **batch**: every vehicle of the FASTSim 2 vehicle database (70) on UDDS, HWFET and
  US06 (216 runs).  fastsim_panel: one ``engine.simulate_many(..., traces=False)`` call
  (numba-parallel over runs) with every run's ``summary`` read, and ``batch.simulate_batch``
  (the same plus the table), each ``--batch-calls`` times per repeat (median; one call is
  ~30 ms, FASTSim's loop ~5 s);
  FASTSim 2.1.5: a Python loop over ``RustSimDrive`` and ``SimDriveVec.sim_drive
  (parallelize=True)`` (Rust threads); FASTSim 3.1.0: a loop (no batch API).
* **JIT**: numba compile time in a fresh process with an empty cache, and the
  cache-load time of a second fresh process (reported apart from the run times).
* **agreement**: every batch row against FASTSim 2.1.5 from the same run (mpgge for
  vehicles that use fuel, kWh/mi for plug-ins), so a speed-up never hides a wrong answer.

The tools run alternately (the order rotates every repeat, with a ``--pause`` before each
tool's turn so that the previous one has gone idle) in separate processes:
FASTSim in its own virtual environment (``_fastsim_worker.py``), this project in this
process, so each has its interpreter warm and only simulation is timed.  Medians over
the repeats are reported.  The machine may be shared: its load average is recorded.

Environments: FASTSim 2.1.5 from ``/work/benchenv`` if present (or ``--fastsim2-python``),
else created under ``benchmarks/.envs/fastsim2``; FASTSim 3.1.0 under
``benchmarks/.envs/fastsim3`` (``pip install fastsim==3.1.0``).  FASTSim 3 reads its own
vehicle format; the 70 vehicles are converted with its ``Vehicle.from_f2_file`` from
FASTSim-2 YAML files that FASTSim 2.1.5 writes; it is run with
``trace_miss_opts = "Allow"`` (FASTSim 2's behaviour; its default stops at a trace miss).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
ENVS = HERE / ".envs"
WORKER = HERE / "_fastsim_worker.py"
VEH_DB = ROOT / "fastsim_panel" / "data" / "fastsim2" / "FASTSim_py_veh_db.csv"
CYCLE_DIR = ROOT / "cycles"
CYCLES = ("udds", "hwfet", "us06")
SINGLE_VEHICLE = "2016 TOYOTA Corolla 4cyl 2WD"
SINGLE_CYCLE = "udds"
TARGET_SINGLE = 50.0  # required speed-up of one UDDS run over FASTSim 2.1.5's Rust core
TARGET_BATCH = 200.0  # required speed-up per simulation of the 72 x 3 batch


# --------------------------------------------------------------------------- environments


def _has_fastsim(python: Path, version: str) -> bool:
    if not python.exists():
        return False
    proc = subprocess.run([str(python), "-c", "import importlib.metadata as m; print(m.version('fastsim'))"],
                          capture_output=True, text=True)
    return proc.returncode == 0 and proc.stdout.strip() == version


def ensure_env(version: str, given: str | None, candidates: list[Path]) -> Path:
    """Python of an environment with ``fastsim==version``; created under benchmarks/.envs if none."""
    if given:
        python = Path(given)
        if not _has_fastsim(python, version):
            sys.exit(f"error: {python} has no fastsim {version}")
        return python
    for python in candidates:
        if _has_fastsim(python, version):
            return python
    env = ENVS / f"fastsim{version.split('.')[0]}"
    print(f"creating {env} with fastsim=={version} ...", file=sys.stderr)
    subprocess.run([sys.executable, "-m", "venv", str(env)], check=True)
    subprocess.run([str(env / "bin" / "python"), "-m", "pip", "install", "-q", f"fastsim=={version}"], check=True)
    return env / "bin" / "python"


class Worker:
    """A FASTSim worker process speaking JSON lines."""

    def __init__(self, python: Path, major: int):
        self.name = f"FASTSim {major}"
        env = dict(os.environ, PYTHONWARNINGS="ignore")
        self.proc = subprocess.Popen([str(python), str(WORKER), str(major)], stdin=subprocess.PIPE,
                                     stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True, env=env)

    def call(self, **cmd) -> dict:
        self.proc.stdin.write(json.dumps(cmd) + "\n")
        self.proc.stdin.flush()
        line = self.proc.stdout.readline()
        if not line:
            raise RuntimeError(f"{self.name} worker died")
        reply = json.loads(line)
        if not reply.get("ok"):
            raise RuntimeError(f"{self.name}: {reply.get('error')}")
        return reply

    def close(self) -> None:
        try:
            self.proc.stdin.write(json.dumps({"cmd": "quit"}) + "\n")
            self.proc.stdin.flush()
            self.proc.wait(timeout=30)
        except (OSError, subprocess.TimeoutExpired):
            self.proc.kill()


# --------------------------------------------------------------------------- this project


class Ours:
    """fastsim_panel in this process."""

    name = "fastsim_panel"

    def __init__(self):
        from fastsim_panel.cycle import load_cycle
        from fastsim_panel.workbook import load_workbook

        wb = load_workbook()
        self.vehicles = wb.vehicles
        self.cycles = {c: load_cycle(CYCLE_DIR / f"{c}.csv", name=c) for c in CYCLES}

    def single(self, n: int) -> dict:
        from fastsim_panel.engine import simulate

        veh, cyc = self.vehicles[SINGLE_VEHICLE], self.cycles[SINGLE_CYCLE]
        times, cold = [], []
        for _ in range(n):
            t0 = time.perf_counter()
            summary = simulate(veh, cyc).summary
            times.append(time.perf_counter() - t0)
        for _ in range(n):  # a new vehicle and cycle object each run: packed from scratch
            v2, c2 = veh.replace(name=veh.name), cyc.replace(name=cyc.name)
            t0 = time.perf_counter()
            simulate(v2, c2).summary  # noqa: B018
            cold.append(time.perf_counter() - t0)
        return {"times_s": times, "cold_times_s": cold, "summary": summary}

    def batch(self, how: str) -> dict:
        from fastsim_panel.batch import simulate_batch
        from fastsim_panel.engine import simulate_many

        vehs = list(self.vehicles.values())
        cycs = [self.cycles[c] for c in CYCLES]
        t0, c0 = time.perf_counter(), time.process_time()
        if how == "simulate_many":
            results = simulate_many(vehs, cycs, traces=False)
            summaries = [r.summary for r in results]
            wall = time.perf_counter() - t0
            cpu = time.process_time() - c0
            runs = [{"vehicle": r.vehicle.name, "cycle": r.cycle.name, **s} for r, s in zip(results, summaries, strict=True)]
        else:
            frame = simulate_batch(vehs, cycs)
            wall = time.perf_counter() - t0
            runs = [{"vehicle": r.vehicle_name, "cycle": r.cycle,
                     **{k: (None if isinstance(v, float) and math.isnan(v) else v)
                        for k, v in r._asdict().items()}} for r in frame.itertuples(index=False)]
        out = {"wall_s": wall, "n_runs": len(runs), "runs": runs}
        if how == "simulate_many":
            out["cpu_s"] = cpu  # both numba threads together
        return out


def measure_jit() -> dict:
    """Compile time with an empty numba cache, then cache-load time, each in a fresh process."""
    code = r"""
import json, sys, time
t0 = time.perf_counter()
from fastsim_panel.engine import simulate, simulate_many
from fastsim_panel.cycle import load_cycle
from fastsim_panel.workbook import load_workbook
t1 = time.perf_counter()
v = load_workbook().vehicles[sys.argv[1]]; c = load_cycle("udds")
t2 = time.perf_counter(); simulate(v, c); t3 = time.perf_counter()
simulate_many([v, v], [c], traces=False); t4 = time.perf_counter()
simulate(v, c); t5 = time.perf_counter()
print(json.dumps({"import_s": t1 - t0, "first_single_s": t3 - t2, "first_batch_s": t4 - t3, "warm_single_s": t5 - t4}))
"""
    out = {}
    with tempfile.TemporaryDirectory(prefix="numba-cache-") as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        for label in ("cold", "cached"):
            proc = subprocess.run([sys.executable, "-c", code, SINGLE_VEHICLE], capture_output=True,
                                  text=True, env=env, cwd=ROOT)
            if proc.returncode != 0:
                raise RuntimeError(proc.stderr[-2000:])
            out[label] = json.loads(proc.stdout.strip().splitlines()[-1])
    return out


# --------------------------------------------------------------------------- comparison


def _rel(a, b) -> float:
    if a is None and b is None:
        return 0.0
    if a is None or b is None:
        return math.inf
    if b == 0:
        return 0.0 if abs(a) < 1e-12 else math.inf
    return abs(a - b) / abs(b)


def compare(runs: list[dict], ref_runs: list[dict], powertrains: dict) -> dict:
    """Largest relative difference per run (mpgge if fuel used, kWh/mi for plug-ins)."""
    ref = {(r["vehicle"], r["cycle"]): r for r in ref_runs}
    rows = []
    for r in runs:
        f2 = ref.get((r["vehicle"], r["cycle"]))
        if f2 is None or "error" in f2 or "error" in r:
            continue
        pt = powertrains.get(r["vehicle"], "")
        errs = []
        if pt in ("PHEV", "BEV"):
            errs.append(("kwh_per_mi", _rel(r.get("kwh_per_mi"), f2.get("kwh_per_mi"))))
        if pt != "BEV":
            errs.append(("mpgge", _rel(r.get("mpgge"), f2.get("mpgge"))))
        errs.append(("dist_mi", _rel(r.get("dist_mi"), f2.get("dist_mi"))))
        metric, err = max(errs[:-1] or errs, key=lambda e: e[1])
        rows.append({"vehicle": r["vehicle"], "cycle": r["cycle"], "powertrain": pt, "metric": metric,
                     "rel_diff": err, "dist_rel_diff": errs[-1][1]})
    rows.sort(key=lambda x: -x["rel_diff"])
    diffs = [x["rel_diff"] for x in rows]
    return {
        "n_compared": len(rows),
        "max_rel_diff": diffs[0] if diffs else math.nan,
        "median_rel_diff": statistics.median(diffs) if diffs else math.nan,
        "n_over_1pct": sum(d > 0.01 for d in diffs),
        "n_over_0p1pct": sum(d > 0.001 for d in diffs),
        "worst": rows[:5],
    }


def _median(xs):
    return statistics.median(xs) if xs else math.nan


def machine_info() -> dict:
    cpu = ""
    try:
        for line in open("/proc/cpuinfo", encoding="utf-8"):
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {"cpu": cpu or platform.processor(), "cores": os.cpu_count(), "python": platform.python_version(),
            "platform": platform.platform()}


# --------------------------------------------------------------------------- main


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--single-n", type=int, default=20, help="single runs per repeat")
    ap.add_argument("--pause", type=float, default=0.5,
                    help="seconds of pause before each tool's turn in a repeat [s]")
    ap.add_argument("--batch-calls", type=int, default=5,
                    help="fastsim_panel batch calls per repeat (their median is the repeat's time)")
    ap.add_argument("--fastsim2-python", default=None)
    ap.add_argument("--fastsim3-python", default=None)
    ap.add_argument("--no-fastsim3", action="store_true")
    ap.add_argument("--no-jit", action="store_true", help="skip the fresh-process JIT measurement")
    ap.add_argument("--out", type=Path, default=HERE / "results.md")
    ap.add_argument("--render-only", action="store_true", help="rewrite --out from its .json, no runs")
    ap.add_argument("--with-diagnosis", action="store_true",
                    help="after the runs, in the same invocation: benchmarks/diagnosis_cost.py (one diagnosis in "
                         "FASTSim-run equivalents) and benchmarks/diagnose_many.py --n 1000 --no-serial (1,000 "
                         "trips); their figures go into --out as issue #15's table")
    args = ap.parse_args(argv)
    if args.render_only:
        args.out.write_text(render_markdown(json.loads(args.out.with_suffix(".json").read_text())))
        return 0

    import numba

    from fastsim_panel import __version__

    load_start = os.getloadavg()
    f2_python = ensure_env("2.1.5", args.fastsim2_python,
                           [Path("/work/benchenv/bin/python"), ENVS / "fastsim2" / "bin" / "python"])
    f3_python = None if args.no_fastsim3 else ensure_env("3.1.0", args.fastsim3_python,
                                                         [ENVS / "fastsim3" / "bin" / "python"])
    cycles = {c: str(CYCLE_DIR / f"{c}.csv") for c in CYCLES}
    yaml_dir = tempfile.mkdtemp(prefix="f2-yaml-")
    tools: dict[str, object] = {}
    setup: dict[str, dict] = {}
    f2 = Worker(f2_python, 2)
    setup["FASTSim 2.1.5"] = f2.call(cmd="setup", veh_db=str(VEH_DB), cycles=cycles, yaml_dir=yaml_dir)
    tools["FASTSim 2.1.5"] = f2
    if f3_python:
        f3 = Worker(f3_python, 3)
        setup["FASTSim 3.1.0"] = f3.call(cmd="setup", veh_db=str(VEH_DB), cycles=cycles, yaml_dir=yaml_dir)
        tools["FASTSim 3.1.0"] = f3
    ours = Ours()
    tools["fastsim_panel"] = ours
    missing = [n for n in setup["FASTSim 2.1.5"]["vehicles"] if n not in ours.vehicles]
    if missing:
        print(f"warning: not in the bundled workbook: {missing}", file=sys.stderr)
    powertrains = {n: v.powertrain.value for n, v in ours.vehicles.items()}

    print("warming up (numba JIT / cache load) ...", file=sys.stderr)
    ours.single(2)
    ours.batch("simulate_many")

    single = {name: [] for name in tools}
    sim_only = {name: [] for name in tools if name != "fastsim_panel"}
    single_cold: list[float] = []
    batch_keys = ["fastsim_panel simulate_many", "fastsim_panel simulate_batch",
                  "FASTSim 2.1.5 loop", "FASTSim 2.1.5 SimDriveVec"]
    if "FASTSim 3.1.0" in tools:
        batch_keys.append("FASTSim 3.1.0 loop")
    batch: dict[str, list] = {k: [] for k in batch_keys}
    batch_cpu: list[float] = []
    last_runs: dict[str, list] = {}
    single_summary: dict[str, dict] = {}
    names = list(tools)
    for rep in range(args.repeats):
        order = names[rep % len(names):] + names[:rep % len(names)]
        print(f"repeat {rep + 1}/{args.repeats}: {' -> '.join(order)}", file=sys.stderr)
        for name in order:
            tool = tools[name]
            # the previous tool's process may still be busy for a moment after its reply (thread
            # pools spinning down, garbage collection); a pause keeps that out of the next timing
            time.sleep(args.pause)
            if name == "fastsim_panel":
                r = tool.single(args.single_n)
                single[name].append(_median(r["times_s"]))
                single_cold.append(_median(r["cold_times_s"]))
                single_summary[name] = r["summary"]
                for how in ("simulate_many", "simulate_batch"):
                    # one call takes ~30 ms (FASTSim's loop ~5 s): the median of a few calls, so a
                    # single time slice lost to another process on the shared machine does not decide
                    calls = [tool.batch(how) for _ in range(args.batch_calls)]
                    batch[f"fastsim_panel {how}"].append(_median([c["wall_s"] for c in calls]))
                    if "cpu_s" in calls[0]:
                        batch_cpu.append(_median([c["cpu_s"] for c in calls]))
                    last_runs[f"fastsim_panel {how}"] = calls[-1]["runs"]
            else:
                r = tool.call(cmd="single", vehicle=SINGLE_VEHICLE, cycle=SINGLE_CYCLE, n=args.single_n)
                single[name].append(_median(r["times_s"]))
                sim_only[name].append(_median(r["sim_only_s"]))
                single_summary[name] = r["summary"]
                modes = ("loop", "vec") if name.startswith("FASTSim 2") else ("loop",)
                for mode in modes:
                    b = tool.call(cmd="batch", mode=mode)
                    key = f"{name} {'SimDriveVec' if mode == 'vec' else 'loop'}"
                    batch[key].append(b["wall_s"])
                    last_runs[key] = b["runs"]
    for tool in tools.values():
        if isinstance(tool, Worker):
            tool.close()

    sys.path.insert(0, str(HERE))
    import profile_simulate

    prof = profile_simulate.profile(ours.vehicles[SINGLE_VEHICLE], ours.cycles[SINGLE_CYCLE], 300)
    prof.update(vehicle=SINGLE_VEHICLE, cycle=SINGLE_CYCLE, repeats=300, load_average=os.getloadavg())
    jit = None if args.no_jit else measure_jit()
    n_batch = len(last_runs["fastsim_panel simulate_many"])
    ref = last_runs["FASTSim 2.1.5 loop"]
    agreement = {k: compare(v, ref, powertrains) for k, v in last_runs.items() if not k.startswith("FASTSim 2")}
    agreement["FASTSim 2.1.5 SimDriveVec"] = compare(last_runs["FASTSim 2.1.5 SimDriveVec"], ref, powertrains)
    f3_errors = [r for r in last_runs.get("FASTSim 3.1.0 loop", []) if "error" in r]
    results = {
        "date_utc": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
        "machine": machine_info(),
        "load_average_start": load_start,
        "load_average_end": os.getloadavg(),
        "versions": {"fastsim_panel": __version__, "numba": numba.__version__,
                     **{k: v["version"] for k, v in setup.items()}},
        "numba_threads": numba.get_num_threads(),
        "repeats": args.repeats,
        "single_n": args.single_n,
        "batch_calls": args.batch_calls,
        "single_median_s": {k: _median(v) for k, v in single.items()},
        "single_all_s": single,
        "single_sim_call_only_median_s": {k: _median(v) for k, v in sim_only.items()},
        "single_new_objects_median_s": _median(single_cold),
        "single_summary": single_summary,
        "batch_runs": n_batch,
        "batch_median_s": {k: _median(v) for k, v in batch.items()},
        "batch_all_s": batch,
        "batch_simulate_many_cpu_median_s": _median(batch_cpu),
        "jit": jit,
        "simulate_profile": prof,
        "agreement_vs_fastsim_2_1_5": agreement,
        "fastsim3_vehicles_converted": len(setup.get("FASTSim 3.1.0", {}).get("vehicles", [])),
        "fastsim3_conversion_failures": setup.get("FASTSim 3.1.0", {}).get("failed", []),
        "fastsim3_run_errors": [{"vehicle": r["vehicle"], "cycle": r["cycle"], "error": r["error"][:200]}
                                for r in f3_errors],
    }
    if args.with_diagnosis:
        results["diagnosis"] = run_diagnosis_benchmarks(args.repeats, f2_python)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    json_path = args.out.with_suffix(".json")
    json_path.write_text(json.dumps(results, indent=1, default=str))
    args.out.write_text(render_markdown(results))
    print(args.out.read_text())
    return 0


TARGET_DIAGNOSIS_EQUIV = 20.0  # one diagnosis of a ~25-minute trip, in FASTSim 2.1.5 runs of its trace
TARGET_THOUSAND_TRIPS_S = 600.0  # 1,000 trips diagnosed on this machine [s]


def run_diagnosis_benchmarks(repeats: int, f2_python: Path) -> dict:
    """Run the diagnosis benchmarks right after the simulation runs (each in its own process).

    ``diagnosis_cost.py`` (its FASTSim 2.1.5 from ``f2_python``) and ``diagnose_many.py --n 1000
    --no-serial`` write their own ``.md`` / ``.json`` next to this script; the summary of both
    is returned for ``results.json`` and the target table of ``results.md``.
    """
    import subprocess

    out: dict = {}
    cost = subprocess.run([sys.executable, str(HERE / "diagnosis_cost.py"), "--repeats", str(repeats),
                           "--fastsim2-python", str(f2_python)], capture_output=True, text=True)
    if cost.returncode == 0:
        d = json.loads((HERE / "diagnosis_cost.json").read_text())
        out["cost"] = {"date_utc": d["date_utc"], "load_before": d["load_before"], "load_after": d["load_after"],
                       "rows": [{k: r[k] for k in ("trip", "duration_s", "engine_runs", "diagnose_s",
                                                   "fastsim_equivalents", "fastsim_equivalents_cpu")}
                                for r in d["rows"]]}
    else:
        out["cost_error"] = cost.stderr[-2000:]
    many = subprocess.run([sys.executable, str(HERE / "diagnose_many.py"), "--n", "1000", "--no-serial",
                           "--out", str(HERE / "diagnose_many_1000")], capture_output=True, text=True)
    if many.returncode == 0:
        e = json.loads((HERE / "diagnose_many_1000.json").read_text())
        out["thousand_trips"] = {"when_utc": e["when_utc"], **{k: e["runs"][0][k] for k in
                                                                ("run", "trips", "ok", "wall_s", "load_before",
                                                                 "load_after")}}
    else:
        out["thousand_trips_error"] = many.stderr[-2000:]
    return out


def _issue15_lines(res: dict) -> list[str]:
    """The table of issue #15's four figures (when ``--with-diagnosis`` ran)."""
    diag = res.get("diagnosis")
    if not diag:
        return []
    s, b = res["single_median_s"], res["batch_median_s"]
    single = s["FASTSim 2.1.5"] / s["fastsim_panel"]
    batch = min(b["FASTSim 2.1.5 loop"], b["FASTSim 2.1.5 SimDriveVec"]) / b["fastsim_panel simulate_many"]

    def ok(flag: bool) -> str:
        return "met" if flag else "NOT met"

    lines = ["## Issue #15's figures, this invocation", "",
             "| figure | target | measured | |", "|---|---|---:|---|",
             f"| one UDDS run, speed-up vs FASTSim 2.1.5 | >= {TARGET_SINGLE:.0f}x | {single:.0f}x | "
             f"{ok(single >= TARGET_SINGLE)} |",
             f"| 72 x 3 batch, speed-up per simulation | >= {TARGET_BATCH:.0f}x | {batch:.0f}x | "
             f"{ok(batch >= TARGET_BATCH)} |"]
    if "cost" in diag:
        rows = diag["cost"]["rows"]
        worst = max(rows, key=lambda r: r["fastsim_equivalents"])
        worst_cpu = max(r["fastsim_equivalents_cpu"] for r in rows)
        lines.append(f"| one diagnosis of a 20-30 min real trip, FASTSim 2.1.5 runs of its trace (worst of "
                     f"{len(rows)} trips; `diagnosis_cost.md`) | <= {TARGET_DIAGNOSIS_EQUIV:.0f} | "
                     f"{worst['fastsim_equivalents']:.1f} ({worst['trip']}; by CPU {worst_cpu:.1f}) | "
                     f"{ok(worst['fastsim_equivalents'] <= TARGET_DIAGNOSIS_EQUIV)} |")
    else:
        lines.append(f"| one diagnosis | <= {TARGET_DIAGNOSIS_EQUIV:.0f} | failed to run | NOT met |")
    if "thousand_trips" in diag:
        t = diag["thousand_trips"]
        lines.append(f"| 1,000 trips diagnosed ({t['run']}; `diagnose_many_1000.md`) | <= "
                     f"{TARGET_THOUSAND_TRIPS_S / 60:.0f} min | {t['wall_s']:.0f} s ({t['ok']} of {t['trips']} ok; "
                     f"load {t['load_before']:.1f} -> {t['load_after']:.1f}) | "
                     f"{ok(t['wall_s'] <= TARGET_THOUSAND_TRIPS_S and t['ok'] == t['trips'])} |")
    else:
        lines.append("| 1,000 trips | <= 10 min | failed to run | NOT met |")
    return lines + [""]


def render_markdown(res: dict) -> str:
    s = res["single_median_s"]
    b = res["batch_median_s"]
    n = res["batch_runs"]
    ours_single = s["fastsim_panel"]
    ours_batch = b["fastsim_panel simulate_many"]
    f2_single = s["FASTSim 2.1.5"]
    f2_batch = min(b["FASTSim 2.1.5 loop"], b["FASTSim 2.1.5 SimDriveVec"])
    lines = [
        "# fastsim_panel vs FASTSim 2.1.5 and 3.1.0",
        "",
        f"Measured {res['date_utc']} by `benchmarks/bench_vs_fastsim.py` ({res['repeats']} alternating repeats, "
        f"medians; fastsim_panel's batch: median of {res.get('batch_calls', 1)} calls per repeat). Machine: {res['machine']['cpu']}, {res['machine']['cores']} cores, numba threads "
        f"{res['numba_threads']}; load average {res['load_average_start'][0]:.1f} at start, "
        f"{res['load_average_end'][0]:.1f} at end (shared machine: absolute times are noisy, "
        "ratios less so because the tools alternate).",
        "",
        "Versions: " + ", ".join(f"{k} {v}" for k, v in res["versions"].items()) + ".",
        "",
        *_issue15_lines(res),
        f"## Single run: {SINGLE_VEHICLE} on UDDS",
        "",
        "| tool | median wall time per run | runs/s | fastsim_panel speed-up |",
        "|---|---:|---:|---:|",
    ]
    for name, t in s.items():
        lines.append(f"| {name} | {t * 1e3:.3f} ms | {1 / t:.0f} | {t / ours_single:.1f}x |")
    if res.get("single_new_objects_median_s"):
        t = res["single_new_objects_median_s"]
        lines.append(f"| fastsim_panel, new vehicle and cycle objects each run (nothing cached) | "
                     f"{t * 1e3:.3f} ms | {1 / t:.0f} | {t / ours_single:.1f}x |")
    for name, t in res.get("single_sim_call_only_median_s", {}).items():
        call = "sim_drive()" if name.startswith("FASTSim 2") else "walk()"
        lines.append(f"| {name}, `{call}` alone (object built beforehand) | {t * 1e3:.3f} ms | {1 / t:.0f} | "
                     f"{t / ours_single:.1f}x |")
    verdict = "meets" if f2_single / ours_single >= TARGET_SINGLE else "MISSES"
    lines += [
        "",
        f"Target >= {TARGET_SINGLE:.0f}x FASTSim 2.1.5's Rust core: {f2_single / ours_single:.1f}x, {verdict} it"
        + (f" (new objects each run: {f2_single / res['single_new_objects_median_s']:.1f}x)."
           if res.get("single_new_objects_median_s") else "."),
        "",
        f"## Batch: {n // len(CYCLES)} vehicles x UDDS, HWFET, US06 ({n} runs)",
        "",
        "| tool | median wall time | per simulation | simulations/s | fastsim_panel speed-up |",
        "|---|---:|---:|---:|---:|",
    ]
    for name, t in b.items():
        lines.append(f"| {name} | {t:.3f} s | {t / n * 1e3:.3f} ms | {n / t:.0f} | {t / ours_batch:.1f}x |")
    verdict = "meets" if f2_batch / ours_batch >= TARGET_BATCH else "MISSES"
    lines += [
        "",
        f"Speed-up = tool time / `simulate_many` time (the same runs, so also the ratio per simulation). "
        f"Target >= {TARGET_BATCH:.0f}x FASTSim 2.1.5 per simulation (its faster batch mode): "
        f"{f2_batch / ours_batch:.1f}x, {verdict} it.",
    ]
    if res.get("batch_simulate_many_cpu_median_s"):
        cpu = res["batch_simulate_many_cpu_median_s"]
        lines += ["", f"CPU time of `simulate_many` (both numba threads together): {cpu:.3f} s, "
                      f"{cpu / n * 1e3:.3f} ms per simulation, {b['FASTSim 2.1.5 loop'] / cpu:.0f}x less than "
                      f"FASTSim 2.1.5's single-threaded loop; wall time / CPU time = {ours_batch / cpu:.2f} "
                      "(0.5 would be two cores fully ours)."]
    if b["FASTSim 2.1.5 SimDriveVec"] > b["FASTSim 2.1.5 loop"]:
        lines += ["", "FASTSim 2.1.5's parallel `SimDriveVec` was slower than its plain loop here: with the "
                      "machine's cores busy with other work, its Rust threads wait for each other."]
    if res.get("simulate_profile"):
        sys.path.insert(0, str(HERE))
        import profile_simulate

        lines += ["", "## Where the time of one `simulate()` goes", "",
                  "Measured in this process right after the repeats, with the timers of:", "",
                  profile_simulate.render(res["simulate_profile"])]
    if res.get("jit"):
        cold, cached = res["jit"]["cold"], res["jit"]["cached"]
        lines += [
            "",
            "## JIT compile time (not in the times above)",
            "",
            "| fresh process | import engine | first `simulate` | first `simulate_many` | then one `simulate` |",
            "|---|---:|---:|---:|---:|",
            f"| empty numba cache (compile) | {cold['import_s']:.2f} s | {cold['first_single_s']:.2f} s | "
            f"{cold['first_batch_s']:.2f} s | {cold['warm_single_s'] * 1e3:.2f} ms |",
            f"| cache written (load) | {cached['import_s']:.2f} s | {cached['first_single_s']:.2f} s | "
            f"{cached['first_batch_s']:.2f} s | {cached['warm_single_s'] * 1e3:.2f} ms |",
        ]
    lines += [
        "",
        "## Agreement with FASTSim 2.1.5 (same batch, same run)",
        "",
        "Relative difference per run of mpgge (vehicles that burn fuel) or kWh/mi (plug-ins; the larger "
        "of the two for PHEVs).",
        "",
        "| results of | runs compared | largest | median | > 0.1 % | > 1 % | largest at |",
        "|---|---:|---:|---:|---:|---:|---|",
    ]
    for name, a in res["agreement_vs_fastsim_2_1_5"].items():
        w = a["worst"][0] if a["worst"] else {}
        where = f"{w.get('vehicle')} / {w.get('cycle')} ({w.get('metric')})" if w else ""
        largest = (f"{a['max_rel_diff'] * 100:.3f} %" if math.isfinite(a["max_rel_diff"])
                   else "n/a: fuel used where FASTSim 2 used none (or the reverse)")
        lines.append(f"| {name} | {a['n_compared']} | {largest} | "
                     f"{a['median_rel_diff'] * 100:.4f} % | {a['n_over_0p1pct']} | {a['n_over_1pct']} | {where} |")
    lines += [
        "",
        "fastsim_panel uses the exact 1609.344 m/mi where FASTSim 2 uses 1609.00: every distance and mpgge "
        "differs by 0.021 % for that reason alone; HEV engine on/off decisions can amplify such tiny "
        "differences (see tests/test_engine_reference.py).",
    ]
    n3 = res.get("fastsim3_vehicles_converted")
    if n3:
        lines += [
            "",
            f"FASTSim 3.1.0: {n3} of the 70 vehicles converted with `Vehicle.from_f2_file`; "
            f"{len(res['fastsim3_run_errors'])} of {n} runs failed in FASTSim 3 "
            + ("(" + "; ".join(f"{e['vehicle']} / {e['cycle']}" for e in res["fastsim3_run_errors"][:5]) + ")"
               if res["fastsim3_run_errors"] else "")
            + ". FASTSim 3 is a different model (its own component and control logic), so its numbers "
              "are not expected to match FASTSim 2.1.5; its row above is for information.",
        ]
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    sys.exit(main())
