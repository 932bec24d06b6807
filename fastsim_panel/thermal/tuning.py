"""Tuning the engine warm-up model to a recorded cold start (report section 3.4.2).

The report tunes the nine Table 3 parameters with NSGA-III against engine temperature and fuel
rate.  Recordings without a temperature channel (e.g. the ANL D3 reductions) only identify the
warm-up *rate* (``alpha / mc``) and the cold efficiency level, so :func:`tune_warmup` fits a
chosen subset (by default the thermal mass and the eq. 20 offset) by differential evolution on
the eq. 33 objective, here applied to cumulative fuel energy, which averages out the
driver-to-driver scatter of the per-second fuel rate.

References
----------
Gonder, J. et al., "FASTSim Validation Report", NREL/TP-5400-81097, 2021, eq. 33, Table 3.
Storn, R., Price, K., "Differential Evolution", J. Global Optim. 11 (1997) 341-359.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import differential_evolution

from fastsim_panel.errors import InputError, Problem
from fastsim_panel.thermal import ThermalParams, get_param_set, simulate_on_trace
from fastsim_panel.units import S_PER_H

DEFAULT_BOUNDS = {
    "fc_thermal_mass_kj_per_k": (5.0, 200.0),
    "fc_temp_eff_offset": (0.2, 0.95),
}


@dataclass(frozen=True)
class TuningResult:
    """Tuned parameter set and the eq. 33 objective it reached [kWh].

    Parameters
    ----------
    params : ThermalParams
        The tuned parameter set.
    objective_kwh : float
        Time mean of ``|E_model(t) - E_test(t)|`` on cumulative fuel energy (eq. 33) [kWh].
    n_evaluations : int
        Number of model evaluations of the search.
    """

    params: ThermalParams
    objective_kwh: float
    n_evaluations: int


def tune_warmup(speed_mps, fc_out_kw, fc_fuel_warm_kw, fc_fuel_measured_kw, *,
                ambient_temp_c: float, init_temp_c: float, base: str | ThermalParams = "car_si",
                bounds: dict[str, tuple[float, float]] | None = None, dt_s: float = 1.0,
                seed: int = 1, max_generations: int = 60) -> TuningResult:
    """Fit warm-up parameters so the model's cold fuel matches a measured cold start.

    Parameters
    ----------
    speed_mps, fc_out_kw, fc_fuel_warm_kw : array (n,)
        Speed [m/s], engine shaft power [kW] and warm-engine fuel power [kW] on the trace.
    fc_fuel_measured_kw : array (n,)
        Measured fuel power of the cold start [kW].
    ambient_temp_c, init_temp_c : float
        Ambient and soak temperature of the test [degC].
    base : str or ThermalParams
        Parameter set providing every value not tuned.
    bounds : dict, optional
        ``{field: (low, high)}`` of the fields to tune; default thermal mass and eq. 20 offset.
    dt_s : float, default 1
        Step length of the trace [s].
    seed : int
        Seed of the differential evolution (results are deterministic).
    max_generations : int, default 60
        Generation limit of the differential evolution.

    Returns
    -------
    TuningResult
        ``objective_kwh`` = time mean of ``|E_model(t) - E_test(t)|`` (eq. 33 on cumulative fuel
        energy) [kWh].
    """
    base_p = get_param_set(base) if isinstance(base, str) else base
    bounds = dict(DEFAULT_BOUNDS if bounds is None else bounds)
    names = list(bounds)
    unknown = [n for n in names if not hasattr(base_p, n) or isinstance(getattr(base_p, n), str)]
    if unknown:
        raise InputError(Problem(f"cannot tune {unknown}: not numeric thermal parameters"))
    measured = np.asarray(fc_fuel_measured_kw, dtype=float)
    if measured.shape != np.shape(speed_mps):
        raise InputError(Problem("must have one value per step of speed_mps", column="fc_fuel_measured_kw"))
    e_test_kwh = np.cumsum(measured) * dt_s / S_PER_H

    def model(x) -> np.ndarray:
        p = base_p.replace(**dict(zip(names, (float(v) for v in x), strict=True)))
        tr = simulate_on_trace(speed_mps, fc_out_kw, fc_fuel_warm_kw, param_set=p,
                               ambient_temp_c=ambient_temp_c, init_temp_c=init_temp_c, dt_s=dt_s)
        return tr.fuel_kw

    def objective(x) -> float:
        e_model_kwh = np.cumsum(model(x)) * dt_s / S_PER_H
        return float(np.mean(np.abs(e_model_kwh - e_test_kwh)))

    res = differential_evolution(objective, [bounds[n] for n in names], seed=seed,
                                 maxiter=max_generations, popsize=12, tol=1e-10, polish=False)
    tuned = base_p.replace(**dict(zip(names, (float(v) for v in res.x), strict=True)))
    return TuningResult(params=tuned, objective_kwh=float(res.fun), n_evaluations=int(res.nfev))
