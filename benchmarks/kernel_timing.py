"""Median run time of the engine kernel, to compare two versions of the code on a busy machine.

Times (a) ``simulate()`` of one vehicle on UDDS (packing + kernel + unpacking), (b) the kernel
alone through ``run_serial`` for that run, and (c) ``run_batch`` over every workbook vehicle on
UDDS without traces; each is the median of many repeats after a warm-up.  Run it alternately
with two ``PYTHONPATH`` settings (old and new code) and compare the medians::

    python benchmarks/kernel_timing.py [--repeats N] [--vehicle NAME]
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np


def _median_s(fn, repeats: int) -> float:
    fn()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=200)
    ap.add_argument("--vehicle", default=None, help="workbook vehicle (default: the first)")
    args = ap.parse_args(argv)

    import fastsim_panel
    from fastsim_panel.conditions import Conditions
    from fastsim_panel.engine import kernel, simulate
    from fastsim_panel.engine import layout as L
    from fastsim_panel.engine.pack import step_inputs, thermal_vectors, vehicle_params

    wb = fastsim_panel.load_workbook()
    vehicles = list(wb.vehicles.values())
    veh = wb.vehicles[args.vehicle] if args.vehicle else vehicles[0]
    cyc = fastsim_panel.load_cycle("udds")
    cond = Conditions()

    def packed(vs):
        rows = [vehicle_params(v, cond, None) + thermal_vectors(v, cond) for v in vs]
        inp1 = step_inputs(cyc, cond)
        n = inp1.shape[1]
        off = np.arange(len(vs) + 1, dtype=np.int64) * n
        inp = np.ascontiguousarray(np.concatenate([inp1] * len(vs), axis=1))
        par, fct, mct, th0, thp = (np.stack([r[i] for r in rows]) for i in range(5))
        return par, fct, mct, inp, off, th0, thp

    par, fct, mct, inp, off, th0, thp = packed([veh])
    hist = np.zeros((L.N_HIST, off[-1]))
    th_hist = np.zeros((th0.shape[1], 0))
    summ = np.zeros((1, L.N_SUMM))

    def serial():
        kernel.run_serial(par, fct, mct, inp, off, True, hist, th0, thp, th_hist, summ)

    bp, bf, bm, binp, boff, bth0, bthp = packed(vehicles)
    bhist = np.zeros((L.N_HIST, 0))
    bsumm = np.zeros((len(vehicles), L.N_SUMM))

    def batch():
        kernel.run_batch(bp, bf, bm, binp, boff, False, bhist, bth0, bthp, th_hist, bsumm)

    out = {
        "simulate_udds_ms": 1e3 * _median_s(lambda: simulate(veh, cyc), args.repeats),
        "run_serial_udds_ms": 1e3 * _median_s(serial, args.repeats),
        "run_batch_fleet_udds_ms": 1e3 * _median_s(batch, max(5, args.repeats // 20)),
    }
    print(json.dumps(out))


if __name__ == "__main__":
    main()
