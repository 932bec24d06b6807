"""Air density other than the model's: altitude, heat or cold."""

from __future__ import annotations

import numpy as np

from fastsim_panel.diagnosis.effects.base import ROAD_ONLY, ScalarEffect, fmt_kw
from fastsim_panel.diagnosis.evidence import speed_bands
from fastsim_panel.units import AIR_DENSITY_KG_PER_M3


class AirDensity(ScalarEffect):
    """Air density other than the model's 1.2 kg/m3: ``air_density_kg_per_m3`` [kg/m3].

    Signature: aerodynamic power 1/2 rho Cd A v^3, growing at high speed, absent at standstill.
    """

    name = "air_density"
    label = "air density"
    signature = "power ~ v^3, growing at high speed, absent at standstill"
    #: a dynamometer cell has laboratory air
    contexts = ROAD_ONLY
    param = "air_density_kg_per_m3"
    unit = "kg/m3"
    grid = (0.85, 0.95, 1.05, 1.13, AIR_DENSITY_KG_PER_M3, 1.27, 1.35, 1.45, 1.55)
    null = AIR_DENSITY_KG_PER_M3
    #: dry air p / (R T): 1.39 kg/m3 at -20 degC at sea level, 0.90 kg/m3 at 35 degC and 1500 m
    physical = (0.90, 1.40)
    #: the base conditions of a road recording may set the air density (a known ambient), so the
    #: model's 1.2 kg/m3 is not the run's default
    null_is_engine_default = False

    def regressor(self, time_s, speed_mps, parameters, mass_kg):
        """Aerodynamic power scales with v^3 [m^3/s^3]."""
        v = np.asarray(speed_mps, float)
        return v ** 3, np.ones(len(v), bool), "v^3 [m^3/s^3]"

    def truth(self, trip):
        """May on a cold trip (dense air); never must (no air-density channel)."""
        return "may" if trip.cold else None

    def explain(self, fit, ctx, residual_kw):
        bands = speed_bands(ctx, residual_kw)
        rho = fit.parameters["air_density_kg_per_m3"]
        way = "thinner (altitude / heat)" if rho < AIR_DENSITY_KG_PER_M3 else "denser (cold)"
        return (f"left out: {way} air, density {rho:.3f} kg/m3 instead of {AIR_DENSITY_KG_PER_M3}. "
                f"Evidence: the residual grows with speed like v^3 ({fmt_kw(bands['urban'])} below "
                f"50 km/h, {fmt_kw(bands['highway'])} above 80 km/h) and is absent at standstill "
                f"({fmt_kw(bands['standstill'])}) -> air_density.")
