"""Compile the engine's numba code before the first view needs it, in a background thread.

The engine, the label and the diagnosis run numba-compiled kernels that are compiled on
their first call and then kept in numba's on-disk cache (``cache=True``; ``NUMBA_CACHE_DIR``).
On a fresh install the cache is empty and the first simulation compiles for tens of seconds
(a minute or more on a loaded machine).  :class:`Warmup` does that compilation at server
start, off the event loop, and says what it is doing (:attr:`Warmup.status`), so the first
Validation view does not start it behind an empty progress bar.  With a warm cache the
warm-up only loads the cached code (about a second).

``fastsim-panel warm-up`` runs :func:`warm_up` at install time (e.g. in a container build).
Nothing here imports Panel: the command line may use it.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable


def _vehicles():
    """One vehicle of each powertrain of the bundled workbook (every kernel branch)."""
    from fastsim_panel.workbook import load_workbook

    seen = {}
    for v in load_workbook().vehicles.values():
        seen.setdefault(v.powertrain, v)
    return list(seen.values())


def _label_runs(vehicles) -> None:
    from fastsim_panel.label import VALIDATION_ADJUSTMENT, label_many

    label_many(vehicles, VALIDATION_ADJUSTMENT, accel=True)


def _single_runs(vehicles) -> None:
    from fastsim_panel.cycle import load_cycle
    from fastsim_panel.engine import simulate

    udds = load_cycle("udds")
    simulate(vehicles[0], udds)
    simulate(vehicles[0], udds, thermal=True)


def _lag_filter(vehicles) -> None:
    import numpy as np

    from fastsim_panel.compare import first_order_lag

    first_order_lag(np.zeros(8), 2.0)


#: what is compiled, in order: (status text, function of the vehicles it runs)
STEPS: tuple[tuple[str, Callable], ...] = (
    ("EPA label cycles and 0-60 mph (Validation, Run with label values)", _label_runs),
    ("single runs, with the thermal model (Run, Thermal, Diagnose)", _single_runs),
    ("sensor-lag filter (Diagnose)", _lag_filter),
)


def warm_up(report: Callable[[int, int, str], None] | None = None) -> float:
    """Compile (or load from numba's cache) the kernels the dashboard and the commands use.

    Parameters
    ----------
    report : callable, optional
        Called as ``report(step, n_steps, text)`` before each step (1-based).

    Returns
    -------
    float
        Wall seconds taken.
    """
    t0 = time.perf_counter()
    vehicles = _vehicles()
    for i, (text, step) in enumerate(STEPS, start=1):
        if report is not None:
            report(i, len(STEPS), text)
        step(vehicles)
    return time.perf_counter() - t0


class Warmup:
    """A :func:`warm_up` run in a daemon thread, started once per process, with its status.

    The simulations that need a kernel while it compiles wait for numba's compiler lock and
    then use the compiled code: nothing is compiled twice.
    """

    def __init__(self):
        self._lock = threading.Lock()
        self._thread: threading.Thread | None = None
        self._done = threading.Event()
        self.step, self.n_steps, self.text = 0, len(STEPS), ""
        self.started_s: float | None = None
        self.seconds: float | None = None
        self.error: str | None = None

    def start(self) -> None:
        """Start the warm-up thread unless it has been started before (idempotent, thread-safe)."""
        with self._lock:
            if self._thread is not None:
                return
            self.started_s = time.perf_counter()
            self._thread = threading.Thread(target=self._run, name="fastsim-panel-warmup", daemon=True)
            self._thread.start()

    def _report(self, step: int, n_steps: int, text: str) -> None:
        self.step, self.n_steps, self.text = step, n_steps, text

    def _run(self) -> None:
        try:
            self.seconds = warm_up(self._report)
        except Exception as exc:  # a failure here must not stop the server: the view will show it
            self.error = f"{type(exc).__name__}: {exc}"
        finally:
            self._done.set()

    @property
    def running(self) -> bool:
        """Started and not finished."""
        return self._thread is not None and not self._done.is_set()

    def wait(self, timeout: float | None = None) -> bool:
        """Block until the warm-up has finished (or ``timeout`` seconds); whether it has."""
        return self._done.wait(timeout)

    def status(self) -> str:
        """One line for the page: what is being compiled and for how long so far ("" when not running)."""
        if not self.running:
            return ""
        elapsed = time.perf_counter() - (self.started_s or time.perf_counter())
        return (f"Preparing the simulation engine ({self.step}/{self.n_steps}: {self.text}; {elapsed:.0f} s so "
                "far). It is compiled once after installing and then cached; the Vehicles page works "
                "meanwhile and simulations start as soon as it is ready.")


#: the process's warm-up (one per server process, shared by its sessions)
WARMUP = Warmup()
