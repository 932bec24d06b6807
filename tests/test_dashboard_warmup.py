"""The engine warm-up at server start: every step runs, once per process, and says what it does."""

from __future__ import annotations

import threading

from fastsim_panel.dashboard import warmup


def test_warm_up_runs_every_step_in_order_and_reports_it():
    seen = []
    seconds = warmup.warm_up(lambda i, n, text: seen.append((i, n, text)))
    assert [s[0] for s in seen] == list(range(1, len(warmup.STEPS) + 1))
    assert all(n == len(warmup.STEPS) for _, n, _ in seen) and seconds > 0
    assert "EPA label" in seen[0][2]


def test_warmup_thread_starts_once_and_reports_while_running(monkeypatch):
    release, calls = threading.Event(), []

    def slow(vehicles):
        calls.append(len(vehicles))
        assert release.wait(30)

    monkeypatch.setattr(warmup, "STEPS", (("compiling the test step", slow),))
    w = warmup.Warmup()
    assert w.status() == "" and not w.running
    w.start()
    w.start()  # idempotent: one thread
    for _ in range(300):
        if calls:
            break
        threading.Event().wait(0.05)
    assert w.running and "compiling the test step" in w.status() and "1/1" in w.status()
    release.set()
    assert w.wait(30) and not w.running and w.status() == "" and w.error is None
    assert calls == [4]  # one vehicle of each powertrain (Conv, HEV, PHEV, BEV)


def test_warmup_failure_is_kept_not_raised(monkeypatch):
    def broken(vehicles):
        raise RuntimeError("no compiler")

    monkeypatch.setattr(warmup, "STEPS", (("broken", broken),))
    w = warmup.Warmup()
    w.start()
    assert w.wait(30) and "no compiler" in w.error and not w.running
