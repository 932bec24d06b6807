"""How fast one ``panel serve app.py`` process serves the dashboard to several people.

Usage (from the repository root)::

    python3 benchmarks/dashboard_sessions.py            # about 1 minute on 2 cores
    python3 benchmarks/dashboard_sessions.py --repeat 5 --sessions 4 8

It starts ``panel serve app.py`` in a subprocess on 127.0.0.1 with a free port (loopback only),
then sends plain HTTP GETs to the app URL.  Each GET makes the Bokeh server create a new
session: it runs ``app.py`` (builds the state and the pages) and returns the page with the
serialised document, so the time of one GET is the time for a person to get the page (without
the browser's rendering).  Measured:

1. **first page**: the first GET after the server listens (imports, bundled workbook, numba
   cache, first session);
2. **new session**: ``--repeat`` further GETs one after the other (median and max);
3. **N at once**: N GETs sent at the same moment from N threads, for each N of ``--sessions``:
   the time until all N pages are served (and the slowest/fastest single one);
4. the server's resident memory after all that (``/proc/PID/status`` VmRSS).

Sessions without a websocket are discarded by the server after its unused-session lifetime,
so the count of live sessions stays bounded.  Numbers are printed and written to
``benchmarks/dashboard_sessions.json`` (``--out`` to change; ``--label`` names the run).
"""

from __future__ import annotations

import argparse
import json
import os
import socket
import statistics
import subprocess
import sys
import threading
import time
import urllib.request
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def wait_listening(port: int, proc: subprocess.Popen, timeout_s: float) -> float:
    t0 = time.perf_counter()
    while time.perf_counter() - t0 < timeout_s:
        if proc.poll() is not None:
            raise RuntimeError(f"panel serve exited with code {proc.returncode}")
        try:
            with socket.create_connection(("127.0.0.1", port), timeout=0.5):
                return time.perf_counter() - t0
        except OSError:
            time.sleep(0.1)
    raise TimeoutError(f"panel serve did not listen on port {port} within {timeout_s} s")


def get_page(url: str, timeout_s: float) -> tuple[float, int]:
    t0 = time.perf_counter()
    with urllib.request.urlopen(url, timeout=timeout_s) as resp:
        body = resp.read()
        if resp.status != 200:
            raise RuntimeError(f"GET {url}: HTTP {resp.status}")
    return time.perf_counter() - t0, len(body)


def at_once(url: str, n: int, timeout_s: float) -> dict:
    barrier = threading.Barrier(n + 1)
    times: list[float] = [float("nan")] * n
    errors: list[str] = []

    def worker(i: int) -> None:
        barrier.wait()
        try:
            times[i] = get_page(url, timeout_s)[0]
        except Exception as exc:  # noqa: BLE001 - report, do not hide
            errors.append(repr(exc))

    threads = [threading.Thread(target=worker, args=(i,)) for i in range(n)]
    for t in threads:
        t.start()
    barrier.wait()
    t0 = time.perf_counter()
    for t in threads:
        t.join()
    wall = time.perf_counter() - t0
    return {"n": n, "all_served_s": wall, "slowest_s": max(times), "fastest_s": min(times),
            "errors": errors}


def rss_mb(pid: int) -> float | None:
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    except OSError:
        return None
    return None


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5, help="sequential new sessions (default 5)")
    ap.add_argument("--sessions", type=int, nargs="+", default=[4, 8], help="N at once (default 4 8)")
    ap.add_argument("--timeout", type=float, default=120.0, help="per-request timeout [s]")
    ap.add_argument("--label", default="", help="name of this run in the JSON file")
    ap.add_argument("--out", default=str(HERE / "dashboard_sessions.json"))
    args = ap.parse_args(argv)
    if args.repeat < 1 or args.repeat > 50 or any(not 0 < n <= 16 for n in args.sessions):
        ap.error("--repeat must be 1..50 and --sessions 1..16")

    port = free_port()
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT) + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    env.setdefault("NUMBA_CACHE_DIR", str(ROOT / ".numba_cache"))
    cmd = [sys.executable, "-m", "panel", "serve", str(ROOT / "app.py"), "--address", "127.0.0.1",
           "--port", str(port), "--allow-websocket-origin", f"127.0.0.1:{port}"]
    url = f"http://127.0.0.1:{port}/app"
    t_start = time.perf_counter()
    proc = subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    result: dict = {"label": args.label, "url": "http://127.0.0.1:<port>/app",
                    "load_average": os.getloadavg()}
    try:
        result["listening_s"] = wait_listening(port, proc, args.timeout)
        first, size = get_page(url, args.timeout)
        result["first_page_s"] = first
        result["first_page_from_start_s"] = time.perf_counter() - t_start
        result["page_bytes"] = size
        seq = [get_page(url, args.timeout)[0] for _ in range(args.repeat)]
        result["new_session_s"] = {"median": statistics.median(seq), "max": max(seq), "all": seq}
        result["at_once"] = [at_once(url, n, args.timeout) for n in args.sessions]
        result["server_rss_mb"] = rss_mb(proc.pid)
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
        err = proc.stderr.read().decode(errors="replace") if proc.stderr else ""
    if "first_page_s" not in result:
        print(err[-3000:], file=sys.stderr)
        return 1

    print(f"first page          {result['first_page_s']:.2f} s  "
          f"({result['first_page_from_start_s']:.2f} s from process start, {size / 1e6:.1f} MB)")
    print(f"new session         median {result['new_session_s']['median']:.2f} s, "
          f"max {result['new_session_s']['max']:.2f} s  ({args.repeat} in a row)")
    for r in result["at_once"]:
        print(f"{r['n']:2d} at once          all served in {r['all_served_s']:.2f} s  "
              f"(fastest {r['fastest_s']:.2f} s)" + (f"  ERRORS {r['errors']}" if r["errors"] else ""))
    if result["server_rss_mb"]:
        print(f"server memory       {result['server_rss_mb']:.0f} MB RSS")
    print(f"load average        {' '.join(f'{x:.1f}' for x in result['load_average'])}")

    out = Path(args.out)
    runs = json.loads(out.read_text()) if out.is_file() else []
    runs.append(result)
    out.write_text(json.dumps(runs, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
