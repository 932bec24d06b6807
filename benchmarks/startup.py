"""Start-up time of the command line, a diagnosis and the dashboard's first Validation view
(wall clock, fresh processes).

Each case runs in a new Python process (``sys.executable``), so interpreter start, imports,
the parsed-workbook cache and the numba cache load are all inside the measured time:

    help            fastsim-panel --help
    import          python -c "import fastsim_panel"
    run             fastsim-panel run --vehicles "2012 Ford Fusion" --cycles udds --out r.csv -q
    diagnose        fastsim-panel diagnose on one 20-minute BMW i3 trip (TripB22 of the test corpus)
    load cold       fp.load_workbook() with an empty workbook cache folder
    load warm       fp.load_workbook() a second time with the same cache folder
    in-process      import fastsim_panel + load_workbook() timed inside the process (cold / warm)

The numba cache (``NUMBA_CACHE_DIR``, default ``.numba_cache`` here) is warmed by one run
before timing, and so are Python's bytecode caches (``__pycache__``; ``PYTHONDONTWRITEBYTECODE``
is dropped for the children, as an installed package has its bytecode).  Every case is repeated ``--repeat`` times; the median, min and max wall time
and the child process's CPU time (user + system, less sensitive to other load than wall time)
are printed with the 1-minute load average over the run (the machine is shared: read medians).

``--cold N`` adds the cases of a fresh install, each in a new empty ``NUMBA_CACHE_DIR``
(``N`` repeats; each takes a minute or more while numba compiles):

    diagnose, empty numba cache       the same diagnosis compiling everything it uses
    warm-up, empty numba cache        ``fastsim-panel warm-up`` (what ``serve`` starts in the background)
    first Validation view, empty      the dashboard's Validation page computing its first view
    first Validation view, warm       the same after the warm-up (cache filled)

Usage (from the repository root)::

    python benchmarks/startup.py [--repeat 7] [--cold 1] [--json benchmarks/startup.json]
    # before/after, alternating so that both see the same load:
    git archive BASE | tar -x -C /tmp/before && python benchmarks/startup.py --compare /tmp/before
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

TRIP = ROOT / "tests" / "data" / "diagnosis_corpus" / "TripB22" / "recording.csv"  # 1200 s of driving
I3 = "2014 BMW i3 60Ah"

#: the dashboard's first Validation view, in-process (as the served app builds it: lazily)
VALIDATION_SNIPPET = (
    "import time; t0 = time.perf_counter(); "
    "from fastsim_panel.dashboard.app import Dashboard; d = Dashboard(lazy=True); d.show('Validation'); "
    "assert d.state.validation.frame is not None and len(d.state.validation.frame) > 60; "
    "print(time.perf_counter() - t0)"
)

LOAD_SNIPPET = (
    "import time; t0 = time.perf_counter(); import fastsim_panel as fp; "
    "wb = fp.load_workbook(); t1 = time.perf_counter(); "
    "assert len(wb) == 72, len(wb); print(t1 - t0)"
)


def _commit(root: Path) -> str:
    """The git commit of the source tree ``root`` (``+`` when it has uncommitted changes), or ``""``."""
    try:
        head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=root, capture_output=True,
                              text=True, timeout=30)
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=root,
                               capture_output=True, text=True, timeout=30)
    except OSError:
        return ""
    if head.returncode != 0 or head.stdout.strip() == "":
        return ""
    return head.stdout.strip() + ("+" if dirty.stdout.strip() else "")


def _cpu_children() -> float:
    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    return ru.ru_utime + ru.ru_stime


def _wall(cmd: list[str], env: dict, cwd: Path) -> tuple[float, str, float]:
    """Wall seconds, stdout and CPU seconds (user + system) of one run of ``cmd``."""
    c0 = _cpu_children()
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, env=env, cwd=cwd, capture_output=True, text=True, timeout=600)
    dt = time.perf_counter() - t0
    cpu = _cpu_children() - c0
    if proc.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed ({proc.returncode}):\n{proc.stderr[-2000:]}")
    return dt, proc.stdout, cpu


def _cases(root: Path, tmp: Path, repeat_index: int) -> list[tuple[str, list[str], dict]]:
    """(name, command, environment) of each case for the source tree ``root``."""
    env = dict(os.environ)
    env.pop("PYTHONDONTWRITEBYTECODE", None)  # an installed package has its bytecode: so here
    env["NUMBA_CACHE_DIR"] = str(root / ".numba_cache") if root != ROOT else env.get(
        "NUMBA_CACHE_DIR", str(root / ".numba_cache"))
    env["PYTHONPATH"] = str(root)
    tag = hashlib.sha1(str(root).encode()).hexdigest()[:8]
    warm = tmp / f"cache-warm-{tag}"
    env_warm = dict(env, FASTSIM_PANEL_CACHE_DIR=str(warm), XDG_CACHE_HOME=str(warm))
    cold = tmp / f"cache-cold-{tag}-{repeat_index}"
    env_cold = dict(env, FASTSIM_PANEL_CACHE_DIR=str(cold), XDG_CACHE_HOME=str(cold))
    py = sys.executable
    cli = [py, "-m", "fastsim_panel"]
    run_cmd = cli + ["run", "--vehicles", "2012 Ford Fusion", "--cycles", "udds",
                     "--out", str(tmp / f"r-{tag}.csv"), "--force", "-q"]
    diagnose_cmd = cli + ["diagnose", str(root / TRIP.relative_to(ROOT)), "--vehicle", I3]
    return [
        ("fastsim-panel --help", cli + ["--help"], env_warm),
        ("import fastsim_panel", [py, "-c", "import fastsim_panel"], env_warm),
        ("run: 1 vehicle x udds", run_cmd, env_warm),
        ("diagnose: 1 i3 trip (20 min)", diagnose_cmd, env_warm),
        ("load_workbook() cold", [py, "-c", LOAD_SNIPPET], env_cold),
        ("load_workbook() warm", [py, "-c", LOAD_SNIPPET], env_cold),  # same folder, second time
    ]


def _cold_cases(root: Path, tmp: Path, index: int) -> list[tuple[str, list[str], dict]]:
    """The fresh-install cases: each starts with an empty numba cache folder of its own."""
    env = dict(os.environ, PYTHONPATH=str(root), FASTSIM_PANEL_CACHE_DIR=str(tmp / "cache-warm"),
               XDG_CACHE_HOME=str(tmp / "cache-warm"))
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    py = sys.executable
    cli = [py, "-m", "fastsim_panel"]
    shared = tmp / f"numba-shared-{index}"  # warm-up, then the view: the same folder
    return [
        ("diagnose, empty numba cache", cli + ["diagnose", str(root / TRIP.relative_to(ROOT)), "--vehicle", I3],
         dict(env, NUMBA_CACHE_DIR=str(tmp / f"numba-diagnose-{index}"))),
        ("first Validation view, empty numba cache", [py, "-c", VALIDATION_SNIPPET],
         dict(env, NUMBA_CACHE_DIR=str(tmp / f"numba-validation-{index}"))),
        ("warm-up, empty numba cache", cli + ["warm-up", "-q"], dict(env, NUMBA_CACHE_DIR=str(shared))),
        ("first Validation view, after the warm-up", [py, "-c", VALIDATION_SNIPPET],
         dict(env, NUMBA_CACHE_DIR=str(shared))),
    ]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--label", default="", help="name of this measurement (with --compare: the prefix "
                                                "of its 'before' and 'after' columns)")
    ap.add_argument("--compare", type=Path, default=None, metavar="DIR",
                    help="another source tree (e.g. an export of an older commit), measured "
                         "alternately with this one so that both see the same machine load")
    ap.add_argument("--json", type=Path, default=None, help="add the result to this JSON file")
    ap.add_argument("--only", default=None, metavar="TEXT",
                    help="measure only the cases whose name contains TEXT (e.g. diagnose)")
    ap.add_argument("--cold", type=int, default=0, metavar="N",
                    help="also measure the fresh-install cases (empty numba cache) N times each")
    args = ap.parse_args()

    trees = {args.label or "this tree": ROOT}
    if args.compare is not None:
        prefix = f"{args.label} " if args.label else ""  # a label keeps earlier results in --json
        trees = {f"{prefix}before": args.compare.resolve(), f"{prefix}after": ROOT}
    times: dict[str, dict[str, list[float]]] = {k: {} for k in trees}
    started = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())
    loads = [os.getloadavg()[0]]
    with tempfile.TemporaryDirectory(prefix="fsp-startup-") as tmp:
        tmp = Path(tmp)
        for root in trees.values():  # warm the numba cache and the workbook cache of each tree
            for name, cmd, env in _cases(root, tmp, -1)[2:4]:  # the run and the diagnosis
                if name.startswith("run") or args.only is None or args.only in name:
                    _wall(cmd, env, tmp)
        for i in range(args.repeat):
            per_tree = {k: [c for c in _cases(root, tmp, i) if args.only is None or args.only in c[0]]
                        for k, root in trees.items()}
            for c in range(len(next(iter(per_tree.values())))):
                for k, cases in per_tree.items():  # alternate trees within each case
                    name, cmd, env = cases[c]
                    dt, stdout, cpu = _wall(cmd, env, tmp)
                    times[k].setdefault(name, []).append(dt)
                    times[k].setdefault(f"{name} [CPU s]", []).append(cpu)
                    if name.startswith("load_workbook"):
                        times[k].setdefault(f"{name}: in-process import + load", []).append(
                            float(stdout.strip()))
            loads.append(os.getloadavg()[0])
        for i in range(args.cold):
            for k, root in trees.items():
                for name, cmd, env in _cold_cases(root, tmp, i):
                    dt, _, cpu = _wall(cmd, env, tmp)
                    times[k].setdefault(name, []).append(dt)
                    times[k].setdefault(f"{name} [CPU s]", []).append(cpu)
            loads.append(os.getloadavg()[0])
    result = {}
    for k, cases in times.items():
        result[k] = {name: {"median_s": statistics.median(v), "min_s": min(v), "max_s": max(v),
                            "n": len(v)} for name, v in cases.items()}
    load_text = (f"1-min load average {statistics.median(loads):.1f} (median; "
                 f"{min(loads):.1f}-{max(loads):.1f})")
    commits = {k: _commit(root) for k, root in trees.items()}
    ended = time.strftime("%H:%M UTC", time.gmtime())
    print(f"\nstart-up: {started} to {ended}; "
          + ", ".join(f"{k}: commit {c or '(not a git tree)'}" for k, c in commits.items())
          + f"; {os.cpu_count()} cores, {load_text}, {args.repeat} repeats, median wall seconds [min-max]\n")
    labels = list(result)
    print("| case | " + " | ".join(labels) + " |")
    print("|---|" + "---:|" * len(labels))
    for name in result[labels[0]]:
        cells = [f"{result[k][name]['median_s']:.2f} [{result[k][name]['min_s']:.2f}-"
                 f"{result[k][name]['max_s']:.2f}]" for k in labels]
        print(f"| {name} | " + " | ".join(cells) + " |")
    if args.json is not None:
        data = json.loads(args.json.read_text()) if args.json.exists() else {}
        data.update({k: {"date": started, "commit": commits[k], "load_average_1min": loads,
                         "cores": os.cpu_count(), "cases": v} for k, v in result.items()})
        from fastsim_panel._io import atomic_write_text

        atomic_write_text(args.json, json.dumps(data, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
