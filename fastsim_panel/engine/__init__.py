"""The simulation engine: ``simulate`` one run or ``simulate_many`` in one compiled batch.

Both go through the same numba kernel (:func:`.kernel.run_batch`), a
reimplementation of FASTSim 2.1.5's backward/forward 1-s model for conventional
(incl. stop/start), HEV, PHEV, BEV and fuel-cell (H2FC on an HEV) powertrains.

Initial battery SOC (unless ``init_soc`` is given): HEVs are iterated to charge
balance (FASTSim ``sim_drive(init_soc=None)``), PHEVs and BEVs start at
``max_soc``, conventional vehicles at the middle of the SOC window (unused).

Stop/start (report 3.5): ``stop_start`` with a small motor and battery is FASTSim's
micro-hybrid (motor without propulsion; matches FASTSim 2.1.5); ``stop_start`` alone idles at
stops exactly as FASTSim 2.1.5 does; ``stop_start`` with ``stop_start_aux_battery`` switches the
engine off (or cuts its fuel) whenever the wheels ask for no positive power, the 12 V battery
carrying the aux load and the alternator returning it (``vehicle.STOP_START_*``); the energy still
owed to that battery at the end is in ``summary["battery_kwh"]``.

Not modelled (as in base FASTSim with default ``SimDriveParams``): time dilation
for missed traces, coasting / IDM following, roadway charging (``road_type``).
"""

from __future__ import annotations

import dataclasses
import itertools
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from .._numba_cache import CacheGuard, import_array_math
from ..conditions import Conditions
from ..cycle import Cycle
from ..errors import InputError, Problem
from ..thermal.layout import N_STATE
from ..vehicle import Vehicle
from . import layout as L
from .result import EnergyBalance, SimResult

_ENGINE_DIR = Path(__file__).resolve().parent
#: the kernel's numba cache, dropped when the kernel or a source it inlines changes (the layout
#: constants, units, the thermal step and every numba function it calls)
KERNEL_CACHE = CacheGuard(
    stamp_name="kernel.deps-sha256",
    anchor=_ENGINE_DIR / "kernel.py",
    modules=("kernel",),
    dependencies=lambda: [_ENGINE_DIR / "kernel.py", _ENGINE_DIR / "layout.py",
                          _ENGINE_DIR.parent / "units.py",
                          *sorted((_ENGINE_DIR.parent / "thermal").glob("*.py"))],
)
KERNEL_CACHE.invalidate_stale()
import_array_math()  # before the first kernel loads: numba's BLAS check without all of scipy.linalg

from .kernel import run_batch, run_serial  # noqa: E402  (after the cache check, on purpose)
from .pack import packed_cycle, packed_thermal, packed_vehicle  # noqa: E402

__all__ = ["simulate", "simulate_many", "SimResult", "EnergyBalance"]


_DEFAULT_CONDITIONS = Conditions()
_EMPTY_TH_HIST = np.zeros((N_STATE, 0))
_EMPTY_HIST = np.zeros((L.N_HIST, 0))
_OFF_CACHE: dict[int, np.ndarray] = {}


def _as_conditions(conditions) -> Conditions:
    if conditions is None:
        return _DEFAULT_CONDITIONS
    if isinstance(conditions, Conditions):
        return conditions
    if isinstance(conditions, dict):
        return Conditions.from_kwargs(**conditions)
    raise TypeError(f"conditions must be a Conditions, a dict or None, got {type(conditions).__name__}")


def _run_single(veh: Vehicle, cyc: Cycle, cond: Conditions, init_soc: float | None) -> SimResult:
    """One run through ``run_serial``, with no per-call packing beyond the output arrays."""
    p, fc, mc = packed_vehicle(veh, cond, init_soc)
    inp = packed_cycle(cyc, cond)
    th0, thp = packed_thermal(veh, cond)
    n = inp.shape[1]
    off = _OFF_CACHE.get(n)
    if off is None:
        off = _OFF_CACHE.setdefault(n, np.array([0, n], dtype=np.int64))
    hist = np.empty((L.N_HIST, n))  # every column of the run is written by the kernel
    th_hist = np.zeros((N_STATE, n)) if cond.thermal else _EMPTY_TH_HIST
    summ = np.zeros((1, L.N_SUMM))
    run_serial(p[None], fc[None], mc[None], inp, off, True, hist, th0[None], thp[None], th_hist, summ)
    return SimResult._from_kernel(veh, cyc, cond, summ[0], hist, inp, None,
                                  th_hist if cond.thermal else None, p[L.P_MASS_KG])


def _run(pairs: list[tuple[Vehicle, Cycle, Conditions, float | None]], traces: bool) -> list[SimResult]:
    """Pack runs, call the kernel once, unpack results."""
    if not pairs:
        return []
    if len(pairs) == 1 and traces:
        veh, cyc, cond, init_soc = pairs[0]
        try:
            return [_run_single(veh, cyc, cond, init_soc)]
        except InputError as exc:
            raise InputError(list(dict.fromkeys(exc.problems))) from None
    n_runs = len(pairs)
    pars, fcs, mcs, inps, th0, thp = [], [], [], [], [], []
    problems: list[Problem] = []
    cyc_memo: dict = {}  # a batch repeats its cycles: check each (cycle, conditions) once
    veh_memo: dict = {}  # ... and its vehicles
    for veh, cyc, cond, init_soc in pairs:
        try:
            key_v = (id(veh), id(cond), init_soc)
            packed = veh_memo.get(key_v)
            if packed is None:
                packed = veh_memo[key_v] = (*packed_vehicle(veh, cond, init_soc), *packed_thermal(veh, cond))
            p, fc, mc, s0, sp = packed
            key_c = (id(cyc), id(cond))
            inp = cyc_memo.get(key_c)
            if inp is None:
                inp = cyc_memo[key_c] = packed_cycle(cyc, cond)
        except InputError as exc:
            problems.extend(exc.problems)
            continue
        pars.append(p)
        fcs.append(fc)
        mcs.append(mc)
        inps.append(inp)
        th0.append(s0)
        thp.append(sp)
    if problems:
        raise InputError(list(dict.fromkeys(problems)))  # one line per distinct problem
    lens = np.array([x.shape[1] for x in inps], dtype=np.int64)
    off = np.zeros(n_runs + 1, dtype=np.int64)
    off[1:] = np.cumsum(lens)
    inp_all = np.concatenate(inps, axis=1)
    n_thp = max(x.size for x in thp)
    if n_thp == 1:
        th_par = np.stack(thp)
    else:
        th_par = np.zeros((n_runs, n_thp))
        for r, x in enumerate(thp):
            th_par[r, :x.size] = x
    any_thermal = any(c.thermal for _, _, c, _ in pairs)
    hist = np.empty((L.N_HIST, off[-1])) if traces else _EMPTY_HIST  # every column is written
    th_hist = np.zeros((N_STATE, off[-1])) if (traces and any_thermal) else _EMPTY_TH_HIST
    summ = np.zeros((n_runs, L.N_SUMM))
    args = (np.stack(pars), np.stack(fcs), np.stack(mcs), inp_all, off, bool(traces),
            hist, np.stack(th0), th_par, th_hist, summ)
    if n_runs == 1:  # same per-run code; threads only pay off for batches
        run_serial(*args)
    else:
        run_batch(*args)  # its threads take the runs from a queue, longest first
    from_kernel = SimResult._from_kernel
    results = []
    for r, (veh, cyc, cond, _) in enumerate(pairs):
        if traces:
            sl = slice(off[r], off[r + 1])
            results.append(from_kernel(veh, cyc, cond, summ[r], hist, inp_all, sl,
                                       th_hist if cond.thermal else None, pars[r][L.P_MASS_KG]))
        else:
            results.append(from_kernel(veh, cyc, cond, summ[r], None, None, None, None, pars[r][L.P_MASS_KG]))
    return results


def simulate(vehicle: Vehicle, cycle: Cycle, *, init_soc: float | None = None, **conditions) -> SimResult:
    """Drive one vehicle over one cycle (FASTSim 2.1.5 ``sim_drive``).

    Parameters
    ----------
    vehicle : Vehicle
        The vehicle (masses [kg], powers [kW], efficiency maps [-], battery [kWh], ...).
    cycle : Cycle
        Target speed trace: time [s] (strictly increasing, any step), speed [m/s] and road
        grade [rise/run].
    init_soc : float, optional
        Initial battery state of charge [-] (0..1); ``None`` = HEVs iterated to charge
        balance, PHEVs and BEVs at ``max_soc``, conventional vehicles mid-window.
    **conditions
        Fields of :class:`fastsim_panel.conditions.Conditions`, each in its unit:
        ``ambient_temp_c`` [degC], ``init_temp_c`` [degC], ``thermal`` (bool),
        ``thermal_params`` (set name), ``altitude_m`` [m], ``air_density_kg_per_m3``
        [kg/m3], ``headwind_mps`` [m/s], ``grade`` [rise/run], ``added_mass_kg`` [kg],
        ``aux_kw`` [kW], ``rolling_resistance_factor`` [-], ``solar_w_per_m2`` [W/m2];
        per-second arrays where the field allows.  A whole ``conditions=Conditions(...)``
        (or dict) is accepted too; other keywords then override its fields.

    Returns
    -------
    SimResult
        ``summary`` (``mpgge`` [mi/gal gasoline equivalent], ``kwh_per_mi`` [kWh/mi],
        ``dist_mi`` [mi], ``fuel_kwh`` and ``battery_kwh`` [kWh], ``soc_init`` /
        ``soc_final`` [-], ...), the energy balance [kJ] and per-step ``traces`` (powers
        [kW], speeds [m/s], SOC [-]; thermal states in ``temps`` when the model is on).

    Raises
    ------
    InputError
        For a vehicle, cycle or condition that cannot be simulated (naming the field),
        or an unknown condition name.

    References
    ----------
    Brooker, A. et al., "FASTSim: A Model to Estimate Vehicle Efficiency, Cost and
    Performance", SAE 2015-01-0973; FASTSim 2.1.5 ``simdrive.SimDrive.sim_drive``.
    """
    base = conditions.pop("conditions", None)
    if base is None:
        cond = Conditions.from_kwargs(**conditions) if conditions else _DEFAULT_CONDITIONS
    else:
        cond = _as_conditions(base)
        if conditions:
            Conditions.from_kwargs(**conditions)  # reject unknown names with the usual message
            cond = dataclasses.replace(cond, **conditions)
    return _run([(vehicle, cycle, cond, init_soc)], traces=True)[0]


def simulate_many(vehicles: Sequence[Vehicle] | Vehicle, cycles: Sequence[Cycle] | Cycle,
                  conditions=None, traces: bool = True, pairwise: bool = False,
                  init_soc=None) -> list[SimResult]:
    """Simulate many runs in one parallel kernel call (runs in parallel over threads).

    Parameters
    ----------
    vehicles : sequence of Vehicle, or a Vehicle
        The vehicles (as in :func:`simulate`).
    cycles : sequence of Cycle, or a Cycle
        Target speed traces (time [s], speed [m/s], grade [rise/run]).  By default every
        vehicle runs on every cycle (cartesian product, vehicle-major:
        ``[(v0, c0), (v0, c1), ..., (v1, c0), ...]``); with ``pairwise=True``
        ``vehicles[i]`` runs on ``cycles[i]``.
    conditions : Conditions, dict, or a sequence of these, optional
        One set for all runs or one per run (in the order above); fields and units as
        in :func:`simulate` (``ambient_temp_c`` [degC], ``aux_kw`` [kW], ...).
        ``None`` = the defaults (22 degC, FASTSim's air density 1.2 kg/m3, thermal off).
    traces : bool
        Keep the per-step traces; ``False`` keeps only the summaries (much less memory
        for large batches).
    pairwise : bool
        Pair vehicles and cycles element-wise (equal lengths) instead of the product.
    init_soc : float or sequence of (float or None), optional
        Initial battery state of charge [-] (0..1) for all runs or one per run;
        ``None`` = the default rule of :func:`simulate`.  FASTSim's acceleration test,
        e.g., starts HEVs at (min_soc + max_soc) / 2 without charge balancing.

    Returns
    -------
    list of SimResult
        One per run, in the order described above.

    Raises
    ------
    InputError
        For any run that cannot be simulated (all problems in one error).
    ValueError
        If ``pairwise`` lengths, or per-run ``conditions`` / ``init_soc`` lengths, do
        not match the number of runs.
    """
    vehicles = [vehicles] if isinstance(vehicles, Vehicle) else list(vehicles)
    cycles = [cycles] if isinstance(cycles, Cycle) else list(cycles)
    if pairwise:
        if len(vehicles) != len(cycles):
            raise ValueError(f"pairwise needs as many vehicles ({len(vehicles)}) as cycles ({len(cycles)})")
        combos = list(zip(vehicles, cycles, strict=True))
    else:
        combos = list(itertools.product(vehicles, cycles))
    if isinstance(conditions, (list, tuple)):
        if len(conditions) != len(combos):
            raise ValueError(f"{len(conditions)} conditions for {len(combos)} runs")
        conds = [_as_conditions(c) for c in conditions]
    else:
        conds = [_as_conditions(conditions)] * len(combos)
    if init_soc is None or np.isscalar(init_soc):
        socs = [init_soc] * len(combos)
    else:
        socs = list(init_soc)
        if len(socs) != len(combos):
            raise ValueError(f"{len(socs)} initial SOCs for {len(combos)} runs")
    return _run([(v, c, cond, soc) for (v, c), cond, soc in zip(combos, conds, socs, strict=True)], traces=traces)
