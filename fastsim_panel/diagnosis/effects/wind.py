"""A trip-mean head- or tailwind component."""

from __future__ import annotations

import numpy as np

from fastsim_panel.diagnosis.effects.base import ROAD_ONLY, ScalarEffect, fmt_kw
from fastsim_panel.diagnosis.evidence import speed_bands


class Wind(ScalarEffect):
    """A trip-mean head- (positive) or tailwind (negative) component: ``headwind_mps`` [m/s].

    Signature: 1/2 rho Cd A ((v + w)^2 - v^2) v ~ v^2 w, aerodynamic, absent at standstill.
    """

    name = "wind"
    label = "wind"
    signature = "power ~ v^2 * w, aerodynamic, absent at standstill"
    #: a dynamometer has no wind
    contexts = ROAD_ONLY
    param = "headwind_mps"
    unit = "m/s"
    grid = (-10.0, -6.0, -3.0, -1.5, 0.0, 1.5, 3.0, 6.0, 10.0)
    #: a trip-mean head- or tailwind component: along a route that turns, the mean component of
    #: even a strong wind (10 m/s, Beaufort 5) is a fraction of it; the 10 m/s bounds of the grid
    physical = (-8.0, 8.0)

    def regressor(self, time_s, speed_mps, parameters, mass_kg):
        """Aerodynamic power grows with v^3 [m^3/s^3] (a head wind's ~ v^2 w v)."""
        v = np.asarray(speed_mps, float)
        return v ** 3, np.ones(len(v), bool), "v^3 [m^3/s^3]"

    def truth(self, trip):
        """Neutral on every trip: the evaluation data have no wind channel."""
        return "neutral"

    def explain(self, fit, ctx, residual_kw):
        bands = speed_bands(ctx, residual_kw)
        w = fit.parameters["headwind_mps"]
        kind = "headwind" if w >= 0 else "tailwind"
        return (f"left out: a {kind} of {abs(w):.1f} m/s. Evidence: the residual is aerodynamic "
                f"(~ v^2*w, {fmt_kw(bands['urban'])} below 50 km/h, {fmt_kw(bands['highway'])} above "
                f"80 km/h, none at standstill) and fits a speed offset of the air better than a change of "
                f"air density -> wind.")
