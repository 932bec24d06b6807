"""A ``simulate_fn`` built on the synthetic model (an oracle for testing the search only).

Diagnosing synthetic data with the very model that made it isolates the search
mechanics (alignment, windows, fitting, cross-validation) from model error.  The
honest evaluation uses the project's engine instead (test_diagnose_synthetic.py).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import model as m


@dataclass
class StandInResult:
    time_s: np.ndarray
    fuel_kw: np.ndarray
    ess_kw: np.ndarray
    ascent_kw: np.ndarray


def make_simulate(truth: m.SynthVehicle):
    """``simulate(vehicle, cycle, **conditions)`` evaluating ``truth`` under the conditions."""

    def simulate(vehicle, cycle, *, thermal=False, init_temp_c=None, ambient_temp_c=22.0, grade=None,
                 added_mass_kg=0.0, aux_kw=0.0, air_density_kg_per_m3=None, headwind_mps=0.0,
                 rolling_resistance_factor=1.0, **_):
        v = np.asarray(cycle.speed_mps, float)
        cold = 0.0
        if thermal and init_temp_c is not None:
            cold = 0.7 * max(0.0, 90.0 - init_temp_c) / 90.0
        fx = m.Effects(cold_excess=cold, cold_decay_kwh=1.5, hvac_kw=aux_kw,
                       added_mass_kg=added_mass_kg,
                       air_density_kg_per_m3=air_density_kg_per_m3 or m.RHO_REF_KG_PER_M3,
                       headwind_mps=headwind_mps, rr_factor=rolling_resistance_factor,
                       grade=cycle.grade if grade is None else grade)
        p = m.source_power_kw(truth, v, fx)
        z = np.zeros_like(v)
        asc = m.ascent_power_kw(truth, v, fx)
        if truth.kind == "conv":
            return StandInResult(cycle.time_s, p, z, asc)
        return StandInResult(cycle.time_s, z, p, asc)

    return simulate
