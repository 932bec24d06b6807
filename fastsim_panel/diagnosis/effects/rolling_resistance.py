"""Rolling resistance off by a factor (tyres, pressure, road surface)."""

from __future__ import annotations

import numpy as np

from fastsim_panel.diagnosis.effects.base import ScalarEffect, fmt_kw
from fastsim_panel.diagnosis.evidence import speed_bands


class RollingResistance(ScalarEffect):
    """Rolling resistance off by a factor: ``rolling_resistance_factor`` [-] x the vehicle's Crr.

    Signature: power Crr m g v, proportional to speed at all speeds, absent at standstill.
    """

    name = "rolling_resistance"
    label = "rolling resistance"
    signature = "power ~ v at all speeds, absent at standstill"
    param = "rolling_resistance_factor"
    unit = "-"
    grid = (0.6, 0.8, 0.9, 1.0, 1.1, 1.25, 1.5, 1.8, 2.2)
    null = 1.0

    def regressor(self, time_s, speed_mps, parameters, mass_kg):
        """Rolling-resistance power scales with speed [m/s]."""
        v = np.asarray(speed_mps, float)
        return v, np.ones(len(v), bool), "speed v [m/s]"

    def truth(self, trip):
        """May on a cold trip (cold tyres); never must (no tyre data)."""
        return "may" if trip.cold else None

    def explain(self, fit, ctx, residual_kw):
        bands = speed_bands(ctx, residual_kw)
        f = fit.parameters["rolling_resistance_factor"]
        return (f"left out: rolling resistance {f:.2f} x the vehicle's (tyres, pressure, road surface). "
                f"Evidence: the residual is proportional to speed at all speeds ({fmt_kw(bands['urban'])} "
                f"below 50 km/h, {fmt_kw(bands['highway'])} above 80 km/h, none at standstill), not "
                f"concentrated in accelerations or at high speed -> rolling_resistance.")
