"""Extra mass (passengers, cargo) on top of the vehicle's test mass."""

from __future__ import annotations

import numpy as np

from fastsim_panel.diagnosis.effects.base import ScalarEffect, corr, fmt_kw

#: payload from which an evaluation trip must name ``added_mass`` [kg]
PAYLOAD_MUST_KG = 100.0
#: payload from which an evaluation trip may name ``added_mass`` [kg]
PAYLOAD_MAY_KG = 60.0
#: the explanation's accelerating seconds: acceleration above this [m/s2]
ACCELERATING_MPS2 = 0.3
#: its steady-speed seconds: acceleration below this [m/s2] at a speed above ``CRUISE_MIN_MPS``
CRUISE_MAX_MPS2 = 0.1
CRUISE_MIN_MPS = 5.0


class AddedMass(ScalarEffect):
    """Extra mass (passengers, cargo): ``added_mass_kg`` [kg] on top of the vehicle's test mass.

    Signature: power ~ m (a + g Crr) v, concentrated in accelerations.
    """

    name = "added_mass"
    label = "added mass"
    signature = "power ~ acceleration (m a v), concentrated in accelerations"
    param = "added_mass_kg"
    unit = "kg"
    grid = (0.0, 100.0, 200.0, 350.0, 500.0, 700.0, 1000.0)

    def regressor(self, time_s, speed_mps, parameters, mass_kg):
        """The inertial power of the vehicle's own mass, m a v [kW], shown while accelerating."""
        t = np.asarray(time_s, float)
        v = np.asarray(speed_mps, float)
        a = np.gradient(v, t) if len(v) > 1 else np.zeros(len(v))
        return mass_kg * a * v / 1000.0, a > 0, "inertial power m a v [kW]"

    def truth(self, trip):
        """Must with a payload of ``PAYLOAD_MUST_KG`` or more, may from ``PAYLOAD_MAY_KG``."""
        kg = trip.payload_kg or 0.0
        return "must" if kg >= PAYLOAD_MUST_KG else "may" if kg >= PAYLOAD_MAY_KG else None

    def explain(self, fit, ctx, residual_kw):
        accel = np.gradient(ctx.speed_mps)
        acc = ctx.valid & (accel > ACCELERATING_MPS2)
        cruise = ctx.valid & (np.abs(accel) < CRUISE_MAX_MPS2) & (ctx.speed_mps > CRUISE_MIN_MPS)
        r_acc = float(residual_kw[acc].mean()) if acc.any() else float("nan")
        r_cru = float(residual_kw[cruise].mean()) if cruise.any() else float("nan")
        c = corr(residual_kw[ctx.valid], fit.detail["delta_kw"][ctx.valid])
        return (f"left out: {fit.parameters['added_mass_kg']:.0f} kg of extra mass (passengers, cargo). "
                f"Evidence: the residual is concentrated in accelerations ({fmt_kw(r_acc)} mean while "
                f"accelerating vs {fmt_kw(r_cru)} at steady speed), following the inertial power m*a*v "
                f"(correlation {c:.2f} with the re-simulated mass effect) -> added_mass.")
