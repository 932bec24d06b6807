"""Where the time of one ``engine.simulate()`` goes: conditions, packing, kernel, result, summary.

Runs the steps of ``simulate`` (as ``engine._run_single`` does them) one by one with
``time.perf_counter`` around each, many times, and prints the median of each step, for a warm
call (vehicle and cycle already packed: the cached path of a repeated ``simulate``) and for a
cold one (a new vehicle and cycle object each time, so both are packed from scratch), next to
the median of ``simulate(veh, cyc).summary`` itself::

    python benchmarks/profile_simulate.py [--repeats N] [--vehicle NAME] [--cycle NAME] [--json]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time


def profile(veh, cyc, repeats: int) -> dict:
    """Median time [ms] of each step of one warm and one cold ``simulate``, and of the whole call."""
    import numpy as np

    from fastsim_panel.conditions import Conditions
    from fastsim_panel.engine import SimResult, simulate
    from fastsim_panel.engine import layout as L
    from fastsim_panel.engine.kernel import run_serial
    from fastsim_panel.engine.pack import (
        packed_cycle,
        packed_thermal,
        packed_vehicle,
        step_inputs,
        thermal_vectors,
        vehicle_params,
    )
    from fastsim_panel.thermal.layout import N_STATE

    def steps(veh, cyc, cold: bool) -> dict:
        t = {}
        t0 = time.perf_counter()
        cond = Conditions.from_kwargs() if cold else Conditions()
        t1 = time.perf_counter()
        if cold:
            p, fc, mc = vehicle_params(veh, cond, None)
            th0, thp = thermal_vectors(veh, cond)
        else:
            p, fc, mc = packed_vehicle(veh, cond, None)
            th0, thp = packed_thermal(veh, cond)
        t2 = time.perf_counter()
        inp = step_inputs(cyc, cond) if cold else packed_cycle(cyc, cond)
        t3 = time.perf_counter()
        n = inp.shape[1]
        off = np.array([0, n], dtype=np.int64)
        hist = np.empty((L.N_HIST, n))
        th_hist = np.zeros((N_STATE, 0))
        summ = np.zeros((1, L.N_SUMM))
        t4 = time.perf_counter()
        run_serial(p[None], fc[None], mc[None], inp, off, True, hist, th0[None], thp[None], th_hist, summ)
        t5 = time.perf_counter()
        res = SimResult._from_kernel(veh, cyc, cond, summ[0], hist, inp, None, None, p[L.P_MASS_KG])
        t6 = time.perf_counter()
        res.summary  # noqa: B018 - computed on first use
        t7 = time.perf_counter()
        t.update(conditions=t1 - t0, pack_vehicle=t2 - t1, pack_cycle=t3 - t2, output_arrays=t4 - t3,
                 kernel=t5 - t4, result_object=t6 - t5, summary=t7 - t6, sum_of_steps=t7 - t0)
        return t

    def median_ms(samples: list[dict]) -> dict:
        return {k: 1e3 * statistics.median(s[k] for s in samples) for k in samples[0]}

    simulate(veh, cyc).summary  # noqa: B018 - JIT / cache load and packing outside the timing
    warm = [steps(veh, cyc, cold=False) for _ in range(repeats)]
    cold = []
    for _ in range(max(5, repeats // 10)):
        v2 = veh.replace(name=veh.name)  # a new object: nothing cached for it
        c2 = cyc.replace(name=cyc.name)
        cold.append(steps(v2, c2, cold=True))
    whole = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        simulate(veh, cyc).summary  # noqa: B018
        whole.append(time.perf_counter() - t0)
    return {"warm_ms": median_ms(warm), "cold_ms": median_ms(cold),
            "simulate_summary_ms": 1e3 * statistics.median(whole)}


def render(out: dict) -> str:
    warm, cold = out["warm_ms"], out["cold_ms"]
    lines = [
        f"`python benchmarks/profile_simulate.py --repeats {out['repeats']}`: {out['vehicle']} on "
        f"{out['cycle']}, median of each step [ms]; load average {out['load_average'][0]:.1f}.",
        "",
        "| step | warm (vehicle and cycle packed before) | cold (new objects, packed from scratch) |",
        "|---|---:|---:|",
    ]
    for k in warm:
        lines.append(f"| {k.replace('_', ' ')} | {warm[k]:.4f} | {cold[k]:.4f} |")
    share = 100 * warm["kernel"] / out["simulate_summary_ms"]
    lines += ["", f"`simulate(veh, cyc).summary` as a whole: {out['simulate_summary_ms']:.4f} ms "
                  f"(kernel {share:.0f} % of it)."]
    return "\n".join(lines)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=500)
    ap.add_argument("--vehicle", default="2016 TOYOTA Corolla 4cyl 2WD")
    ap.add_argument("--cycle", default="udds")
    ap.add_argument("--json", action="store_true", help="print JSON instead of a markdown table")
    args = ap.parse_args(argv)

    import fastsim_panel

    veh = fastsim_panel.load_workbook().vehicles[args.vehicle]
    cyc = fastsim_panel.load_cycle(args.cycle)
    out = {"vehicle": args.vehicle, "cycle": args.cycle, "repeats": args.repeats,
           **profile(veh, cyc, args.repeats), "load_average": os.getloadavg()}
    print(json.dumps(out, indent=1) if args.json else render(out))


if __name__ == "__main__":
    main()
