"""Start-up time of the command line and of the first workbook load (wall clock, fresh processes).

Each case runs in a new Python process (``sys.executable``), so interpreter start, imports,
the parsed-workbook cache and the numba cache load are all inside the measured time:

    help            fastsim-panel --help
    import          python -c "import fastsim_panel"
    run             fastsim-panel run --vehicles "2012 Ford Fusion" --cycles udds --out r.csv -q
    load cold       fp.load_workbook() with an empty workbook cache folder
    load warm       fp.load_workbook() a second time with the same cache folder
    import+load     the time of the load_workbook() call alone, in-process (cold / warm)

The numba cache (``NUMBA_CACHE_DIR``, default ``.numba_cache`` here) is warmed by one run
before timing.  Every case is repeated ``--repeat`` times; the median, min and max are printed
with the 1-minute load average before and after (the machine is shared: read medians).

Usage (from the repository root)::

    python benchmarks/startup.py [--repeat 7] [--label after] [--json benchmarks/startup.json]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

LOAD_SNIPPET = (
    "import time; t0 = time.perf_counter(); import fastsim_panel as fp; "
    "wb = fp.load_workbook(); t1 = time.perf_counter(); "
    "assert len(wb) == 72, len(wb); print(t1 - t0)"
)


def _wall(cmd: list[str], env: dict, cwd: Path) -> tuple[float, str]:
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, env=env, cwd=cwd, capture_output=True, text=True, timeout=600)
    dt = time.perf_counter() - t0
    if proc.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed ({proc.returncode}):\n{proc.stderr[-2000:]}")
    return dt, proc.stdout


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--label", default="", help="name of this measurement (e.g. before / after)")
    ap.add_argument("--json", type=Path, default=None, help="append the result to this JSON file")
    args = ap.parse_args()

    env = dict(os.environ)
    env.setdefault("NUMBA_CACHE_DIR", str(ROOT / ".numba_cache"))
    env["PYTHONPATH"] = str(ROOT) + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    py = sys.executable
    cli = [py, "-m", "fastsim_panel"]
    times: dict[str, list[float]] = {}

    with tempfile.TemporaryDirectory(prefix="fsp-startup-") as tmp:
        tmp = Path(tmp)
        out = tmp / "r.csv"
        run_cmd = cli + ["run", "--vehicles", "2012 Ford Fusion", "--cycles", "udds",
                         "--out", str(out), "--force", "-q"]
        warm_cache = tmp / "cache-warm"
        env_warm = dict(env, FASTSIM_PANEL_CACHE_DIR=str(warm_cache), XDG_CACHE_HOME=str(warm_cache))
        _wall(run_cmd, env_warm, tmp)  # numba cache + workbook cache warm
        print(f"load average before: {os.getloadavg()[0]:.2f}", file=sys.stderr)
        for i in range(args.repeat):
            for name, cmd, e in [
                ("fastsim-panel --help", cli + ["--help"], env_warm),
                ("import fastsim_panel", [py, "-c", "import fastsim_panel"], env_warm),
                ("run: 1 vehicle x udds", run_cmd, env_warm),
            ]:
                dt, _ = _wall(cmd, e, tmp)
                times.setdefault(name, []).append(dt)
            cold = tmp / f"cache-cold-{i}"
            env_cold = dict(env, FASTSIM_PANEL_CACHE_DIR=str(cold), XDG_CACHE_HOME=str(cold))
            for name in ("load_workbook() cold", "load_workbook() warm"):
                dt, stdout = _wall([py, "-c", LOAD_SNIPPET], env_cold, tmp)
                times.setdefault(f"process: {name}", []).append(dt)
                times.setdefault(f"in-process: import + {name}", []).append(float(stdout.strip()))
    load = os.getloadavg()[0]
    print(f"load average after: {load:.2f}", file=sys.stderr)

    rows = {k: {"median_s": statistics.median(v), "min_s": min(v), "max_s": max(v), "n": len(v)}
            for k, v in times.items()}
    label = f" ({args.label})" if args.label else ""
    print(f"\nstart-up{label}: {os.cpu_count()} cores, 1-min load average {load:.2f}, "
          f"{args.repeat} repeats, wall seconds\n")
    print("| case | median | min | max |")
    print("|---|---:|---:|---:|")
    for k, r in rows.items():
        print(f"| {k} | {r['median_s']:.2f} | {r['min_s']:.2f} | {r['max_s']:.2f} |")
    if args.json is not None:
        data = json.loads(args.json.read_text()) if args.json.exists() else {}
        data[args.label or "run"] = {"load_average_1min": load, "cores": os.cpu_count(), "cases": rows}
        from fastsim_panel._io import atomic_write_text

        atomic_write_text(args.json, json.dumps(data, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
