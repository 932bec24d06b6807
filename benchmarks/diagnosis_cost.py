"""Cost of one diagnosis in FASTSim-run equivalents: ``fp.diagnose`` vs FASTSim 2.1.5 on the same trip.

    python benchmarks/diagnosis_cost.py [--trips TripB16 TripA11 ...] [--repeats 5]
                                        [--fastsim2-python PY] [--out benchmarks/diagnosis_cost]

For each BMW i3 corpus trip (``tests/data/diagnosis_corpus``; default: the trips of 20-30
minutes), its recorded speed trace is written as a FASTSim cycle file and simulated by FASTSim
2.1.5 (Rust core, in its own environment: ``_fastsim_worker.py``, as ``bench_vs_fastsim.py``)
with battery-electric vehicles of FASTSim's own database; the same trip is diagnosed by
``fastsim_panel.diagnose`` in this process with the bundled ``2014 BMW i3 60Ah``.  The two
alternate, ``--repeats`` times each; medians.  A FASTSim-run equivalent is one FASTSim 2.1.5
``sim_drive`` of that trip's trace (``bench_vs_fastsim``'s "sim_drive() alone": the call
without building its objects); the cheaper of the FASTSim vehicles is the denominator, so the
ratio is the conservative one.  Equivalents are given by wall time and by CPU time
(``time.process_time`` of each process, all its threads): on a shared machine the CPU figure
is the work, the wall figure also waits for the cores.  The engine runs one diagnosis makes
(``simulate`` and each run of ``simulate_many``, counted around the engine's functions) are a
count independent of the machine and its load.

Writes ``<out>.json`` and ``<out>.md`` with the load average before and after (the machine may
be shared: the figures are labelled with it).  One BLAS thread, as ``diagnose`` uses itself.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import tempfile
import time
from datetime import datetime, timezone
from pathlib import Path

for _name in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_name, "1")

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))
if str(HERE) not in sys.path:
    sys.path.insert(0, str(HERE))

from bench_vs_fastsim import ENVS, VEH_DB, Worker, ensure_env  # noqa: E402

CORPUS = ROOT / "tests" / "data" / "diagnosis_corpus"
VEHICLE = "2014 BMW i3 60Ah"
#: FASTSim 2.1.5 database vehicles timed on each trace (battery-electric, like the i3)
FASTSIM_VEHICLES = ("2016 Nissan Leaf 30 kWh", "2016 CHEVROLET Spark EV")
TARGET = 20.0  # a diagnosis of a 25-minute trip may cost at most this many FASTSim runs


def _default_trips() -> list[str]:
    out = []
    for rec in sorted(CORPUS.glob("*/recording.csv")):
        n = sum(1 for _ in rec.open()) - 1
        if 1200 <= n <= 1800:
            out.append(rec.parent.name)
    return out


def _write_cycle(trip: str, folder: Path) -> tuple[Path, float]:
    import numpy as np
    import pandas as pd

    frame = pd.read_csv(CORPUS / trip / "recording.csv")
    t = frame["time_s"].to_numpy(float)
    v = np.clip(frame["speed_mps"].to_numpy(float), 0.0, None)
    path = folder / f"{trip}.csv"
    pd.DataFrame({"cycSecs": t - t[0], "cycMps": v, "cycGrade": 0.0, "cycRoadType": 0.0}).to_csv(path, index=False)
    return path, float(t[-1] - t[0])


class _RunCounter:
    """Counts engine runs (``simulate``: one, ``simulate_many``: one per result) while active."""

    def __init__(self):
        import fastsim_panel.engine as engine

        self.engine, self.runs = engine, 0
        self._orig = (engine.simulate, engine.simulate_many)

    def __enter__(self):
        single, many = self._orig

        def simulate(*args, **kwargs):
            self.runs += 1
            return single(*args, **kwargs)

        def simulate_many(*args, **kwargs):
            out = many(*args, **kwargs)
            self.runs += len(out)
            return out

        self.engine.simulate, self.engine.simulate_many = simulate, simulate_many
        return self

    def __exit__(self, *exc):
        self.engine.simulate, self.engine.simulate_many = self._orig


class _Profile:
    """Where one diagnosis spends its time: per effect (fits, engine runs, wall time, the kernel
    inside them), the net-climb refit, the vehicle-level fit, and the kernel's share of the whole.

    Wrappers around the effects' ``fit`` methods, the engine's kernel calls and the vehicle-level
    fit; a wrapper costs about a microsecond, so the figures are those of a normal diagnosis to a
    few percent.  The nesting is kept apart: an effect's time excludes a net-climb refit it calls.
    """

    def __init__(self):
        import fastsim_panel.engine as engine
        from fastsim_panel.diagnosis import registry, search
        from fastsim_panel.diagnosis.effects import road_grade

        # the net-climb refit is looked up in its effect's module, the vehicle-level fit in the search's
        self.engine, self.search, self.registry, self.road_grade = engine, search, registry, road_grade
        self.rows: dict = {}
        self.kernel_s = 0.0
        self.stack: list = []

    def _timed(self, label, fn):
        prof = self

        def wrapper(*args, **kwargs):
            k0, t0 = prof.kernel_s, time.perf_counter()
            prof.stack.append(label)
            try:
                return fn(*args, **kwargs)
            finally:
                prof.stack.pop()
                dt, dk = time.perf_counter() - t0, prof.kernel_s - k0
                row = prof.rows.setdefault(label, [0, 0.0, 0.0])
                row[0] += 1
                row[1] += dt
                row[2] += dk
                for outer in prof.stack[-1:]:  # the caller's own time excludes this call
                    o = prof.rows.setdefault(outer, [0, 0.0, 0.0])
                    o[1] -= dt
                    o[2] -= dk
        return wrapper

    def _kernel(self, fn):
        prof = self

        def wrapper(*args, **kwargs):
            t0 = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                prof.kernel_s += time.perf_counter() - t0
        return wrapper

    def run(self, diagnose, recording, vehicle) -> dict:
        saved = []
        for cls in {type(e) for e in self.registry.registered()}:
            saved.append((cls, cls.__dict__.get("fit")))
        try:
            for cls, _ in saved:
                cls.fit = self._timed(cls.name, cls.fit)
            orig = (self.road_grade.refit_net_climb, self.engine.run_serial, self.engine.run_batch,
                    self.search.fit_vehicle_level)
            self.road_grade.refit_net_climb = self._timed("road_grade net climb refit", orig[0])
            self.engine.run_serial, self.engine.run_batch = self._kernel(orig[1]), self._kernel(orig[2])
            self.search.fit_vehicle_level = self._timed("vehicle-level fit", orig[3])
            t0 = time.perf_counter()
            diagnose(recording, vehicle)
            total = time.perf_counter() - t0
        finally:
            for cls, own in saved:
                if own is None:
                    del cls.fit
                else:
                    cls.fit = own
            (self.road_grade.refit_net_climb, self.engine.run_serial, self.engine.run_batch,
             self.search.fit_vehicle_level) = orig
        return {"total_s": total, "kernel_s": self.kernel_s,
                "rows": {k: {"calls": v[0], "wall_s": v[1], "kernel_s": v[2]} for k, v in self.rows.items()}}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--trips", nargs="*", default=None, help="corpus trip folders (default: 20-30 min trips)")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--fastsim-n", type=int, default=10, help="FASTSim runs per repeat")
    ap.add_argument("--fastsim2-python", default=None)
    ap.add_argument("--out", type=Path, default=HERE / "diagnosis_cost")
    args = ap.parse_args(argv)

    import fastsim_panel as fp
    from fastsim_panel.recordings import load_recording
    from fastsim_panel.workbook import load_workbook

    trips = args.trips or _default_trips()
    load0 = os.getloadavg()
    f2_python = ensure_env("2.1.5", args.fastsim2_python,
                           [Path("/work/benchenv/bin/python"), ENVS / "fastsim2" / "bin" / "python"])
    tmp = Path(tempfile.mkdtemp(prefix="diag-cost-"))
    cycles, duration = {}, {}
    for trip in trips:
        path, duration[trip] = _write_cycle(trip, tmp)
        cycles[trip] = str(path)
    f2 = Worker(f2_python, 2)
    setup = f2.call(cmd="setup", veh_db=str(VEH_DB), cycles=cycles, yaml_dir="")
    vehicle = load_workbook().vehicles[VEHICLE]
    recs = {trip: load_recording(CORPUS / trip / "recording.csv", name=trip) for trip in trips}
    for trip in trips:  # warm-up: numba cache load, first-call costs
        fp.diagnose(recs[trip], vehicle)
        break

    rows = []
    try:
        for trip in trips:
            f2_times = {name: [] for name in FASTSIM_VEHICLES}
            f2_cpu = {name: [] for name in FASTSIM_VEHICLES}
            ours: list[float] = []
            ours_cpu: list[float] = []
            runs: list[int] = []
            effects = None
            for _ in range(args.repeats):
                for name in FASTSIM_VEHICLES:
                    reply = f2.call(cmd="single", vehicle=name, cycle=trip, n=args.fastsim_n)
                    f2_times[name].extend(reply["sim_only_s"])
                    f2_cpu[name].extend(reply.get("sim_only_cpu_s", reply["sim_only_s"]))
                with _RunCounter() as counter:
                    t0, c0 = time.perf_counter(), time.process_time()
                    report = fp.diagnose(recs[trip], vehicle)
                    ours.append(time.perf_counter() - t0)
                    ours_cpu.append(time.process_time() - c0)
                runs.append(counter.runs)
                effects = [f.effect for f in report.findings]
            med_f2 = {name: statistics.median(ts) for name, ts in f2_times.items()}
            med_f2_cpu = {name: statistics.median(ts) for name, ts in f2_cpu.items()}
            denom, denom_cpu = min(med_f2.values()), min(med_f2_cpu.values())
            wall, cpu = statistics.median(ours), statistics.median(ours_cpu)
            rows.append({"trip": trip, "duration_s": duration[trip], "diagnose_s": wall, "diagnose_cpu_s": cpu,
                         "engine_runs": max(runs), "fastsim_run_s": med_f2, "fastsim_run_cpu_s": med_f2_cpu,
                         "fastsim_equivalents": wall / denom, "fastsim_equivalents_cpu": cpu / denom_cpu,
                         "findings": effects})
            print(f"{trip}: {duration[trip] / 60:.1f} min, diagnose {wall * 1e3:.0f} ms ({cpu * 1e3:.0f} ms CPU, "
                  f"{max(runs)} engine runs), FASTSim run {denom * 1e3:.2f} ms ({denom_cpu * 1e3:.2f} ms CPU) -> "
                  f"{wall / denom:.1f} runs ({cpu / denom_cpu:.1f} by CPU)", file=sys.stderr)
    finally:
        f2.close()
    worst = max(rows, key=lambda r: r["fastsim_equivalents"])["trip"] if rows else None
    profile = None
    if worst is not None:
        profile = dict(_Profile().run(fp.diagnose, recs[worst], vehicle), trip=worst)
    res = {"date_utc": datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M"), "load_before": load0,
           "load_after": os.getloadavg(), "machine": f"{os.cpu_count()} cores, {platform.machine()}",
           "fastsim_version": setup.get("version"), "vehicle": VEHICLE, "repeats": args.repeats, "rows": rows,
           "profile": profile}
    args.out.with_suffix(".json").write_text(json.dumps(res, indent=1))
    args.out.with_suffix(".md").write_text(render_markdown(res))
    print(render_markdown(res))
    return 0


def render_markdown(res: dict) -> str:
    """The result table as Markdown."""
    lines = [
        "# Cost of one diagnosis in FASTSim-run equivalents",
        "",
        f"`python benchmarks/diagnosis_cost.py`, {res['date_utc']} UTC, {res['machine']}; load average "
        f"{res['load_before'][0]:.1f} before, {res['load_after'][0]:.1f} after (shared machine). "
        f"`fastsim_panel.diagnose` of each BMW i3 corpus trip with `{res['vehicle']}` (one BLAS thread) vs "
        f"FASTSim {res['fastsim_version']} `sim_drive` of the same speed trace (medians of {res['repeats']} "
        "alternating repeats; denominator: the cheaper of the FASTSim battery-electric vehicles). "
        "Wall and CPU time (`time.process_time`, all threads of the process) of each side; engine runs: "
        "`simulate` calls plus runs of `simulate_many` in one diagnosis (independent of the load).",
        "",
        "| trip | minutes | engine runs | diagnose wall / CPU [ms] | "
        + " | ".join(f"FASTSim run, {n}, wall / CPU [ms]" for n in FASTSIM_VEHICLES)
        + " | FASTSim-run equivalents, wall | by CPU | findings |",
        "|---|---:|---:|---:|" + "---:|" * len(FASTSIM_VEHICLES) + "---:|---:|---|",
    ]
    for r in res["rows"]:
        cpu_f2 = r.get("fastsim_run_cpu_s", r["fastsim_run_s"])
        f2 = " | ".join(f"{r['fastsim_run_s'][n] * 1e3:.2f} / {cpu_f2[n] * 1e3:.2f}" for n in FASTSIM_VEHICLES)
        lines.append(f"| {r['trip']} | {r['duration_s'] / 60:.1f} | {r.get('engine_runs', '-')} | "
                     f"{r['diagnose_s'] * 1e3:.0f} / {r.get('diagnose_cpu_s', float('nan')) * 1e3:.0f} | {f2} | "
                     f"{r['fastsim_equivalents']:.1f} | {r.get('fastsim_equivalents_cpu', float('nan')):.1f} | "
                     f"{', '.join(r['findings']) or '-'} |")
    worst = max(r["fastsim_equivalents"] for r in res["rows"])
    worst_cpu = max(r.get("fastsim_equivalents_cpu", float("nan")) for r in res["rows"])
    verdict = "meets it" if worst <= TARGET else "MISSES it"
    verdict_cpu = "meets it" if worst_cpu <= TARGET else "MISSES it"
    lines += ["", f"Target: one diagnosis of a 25-minute trip <= {TARGET:.0f} FASTSim-run equivalents; "
              f"worst trip here {worst:.1f} by wall time: {verdict}; {worst_cpu:.1f} by CPU time: {verdict_cpu}.", ""]
    prof = res.get("profile")
    if prof:
        total, kern = prof["total_s"], prof["kernel_s"]
        lines += [f"## Where the time goes: {prof['trip']}, one instrumented diagnosis", "",
                  f"{total * 1e3:.0f} ms in all, of which the engine's compiled kernel {kern * 1e3:.0f} ms "
                  f"({100 * kern / total:.0f} %); the rest is Python and numpy: packing and unpacking runs, "
                  "the sensor filter, moving means, fold scores, the grade profile's least squares.  Each "
                  "row's time excludes the rows it calls (a net-climb refit inside a grade fit).", "",
                  "| part | calls | wall [ms] | share | kernel inside [ms] |", "|---|---:|---:|---:|---:|"]
        rows_p = sorted(prof["rows"].items(), key=lambda kv: -kv[1]["wall_s"])
        inside = 0.0
        for name, r in rows_p:
            inside += r["wall_s"]
            lines.append(f"| {name} | {r['calls']} | {r['wall_s'] * 1e3:.1f} | {100 * r['wall_s'] / total:.0f} % | "
                         f"{r['kernel_s'] * 1e3:.1f} |")
        lines.append(f"| rest (baseline, sensor lag, mismatch windows, scoring, report) | | "
                     f"{(total - inside) * 1e3:.1f} | {100 * (total - inside) / total:.0f} % | |")
        lines.append("")
    return "\n".join(lines)


if __name__ == "__main__":
    raise SystemExit(main())
