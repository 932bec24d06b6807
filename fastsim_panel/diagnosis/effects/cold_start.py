"""Engine warm-up: a cold start simulated with the engine's thermal model (or its fallback).

References
----------
Gonder, J. et al., "FASTSim Validation Report", NREL/TP-5400-81097, 2021, sec. 3.4, eqs. 29-33.
"""

from __future__ import annotations

import numpy as np

from fastsim_panel.diagnosis.context import EffectFit, merge_conditions
from fastsim_panel.diagnosis.effects.base import Effect
from fastsim_panel.diagnosis.fitting import fit_scalar
from fastsim_panel.errors import InputError
from fastsim_panel.units import S_PER_H

#: energy of a cold start from -5 degC over a hot one from which the engine's thermal model
#: counts as a warm-up model (0.5 % more) [-]
MIN_COLD_TO_HOT = 1.005


def thermal_warmup_available(simulate_fn, vehicle, cycle, base: dict, channel_attr: str) -> bool:
    """Whether the engine applies a warm-up penalty: a cold start must use more fuel than a hot one.

    Simulates the trace with ``thermal=True`` hot and from -5 degC (engine and ambient); the
    cold run must use more than ``MIN_COLD_TO_HOT`` times its energy on the channel.

    Parameters
    ----------
    simulate_fn : callable
        ``simulate_fn(vehicle, cycle, **conditions) -> SimResult``.
    vehicle : Vehicle
        The vehicle.
    cycle : Cycle
        The recording's speed trace.
    base : dict
        Base run conditions of the recording.
    channel_attr : str
        The compared ``SimResult`` attribute (``"fuel_kw"``) [kW].

    Returns
    -------
    bool
        ``False`` also when the engine rejects the thermal conditions.
    """
    try:
        hot = simulate_fn(vehicle, cycle, **merge_conditions(base, {"thermal": True}))
        cold = simulate_fn(vehicle, cycle, **merge_conditions(base, {"thermal": True, "init_temp_c": -5.0,
                                                                      "ambient_temp_c": -5.0}))
    except (TypeError, ValueError, NotImplementedError, KeyError):
        return False
    e_hot = float(np.sum(getattr(hot, channel_attr)))
    e_cold = float(np.sum(getattr(cold, channel_attr)))
    return e_cold > e_hot * MIN_COLD_TO_HOT


class ColdStart(Effect):
    """Engine warm-up: simulated with the engine's thermal model from a cold initial temperature.

    When the engine does not (yet) provide a warm-up model, a documented fallback is
    used: an auxiliary load on the engine that decays with cumulative fuel energy,
    ``aux(t) = P0 * exp(-E_fuel(t) / E0)``, which reproduces the lower efficiency of a
    cold engine (more fuel for the same work) through the engine's own efficiency map.
    """

    name = "cold_start"
    label = "cold start"
    signature = "excess largest at the start, decaying with cumulative fuel"
    temps_c = (-10.0, 0.0, 10.0, 20.0, 30.0, 45.0, 60.0, 70.0, 80.0)
    mass_scales = (0.25, 0.5, 1.0, 2.0)
    p0_grid = (0.0, 1.0, 2.0, 3.5, 5.0, 7.0, 10.0)
    e0_grid_kwh = (0.3, 0.7, 1.5, 3.0)
    #: the fallback's extra load at key-on; the thermal model's initial temperature has no single null
    nulls = {"warmup_extra_load_kw": 0.0}

    def applicable(self, ctx):
        return ctx.has_engine

    def prepare(self, ctx):
        """Whether the engine's thermal model warms up (``ctx.thermal_available``), and the vehicle's
        thermal parameter set whose engine thermal mass the fit scales (``ctx.thermal_base``)."""
        if not ctx.has_engine:
            return
        ctx.thermal_available = thermal_warmup_available(ctx.simulate_fn, ctx.vehicle, ctx.cycle,
                                                         ctx.base_conditions, ctx.channel_attr)
        if ctx.thermal_available and "thermal_params" not in ctx.base_conditions:
            try:
                from fastsim_panel.conditions import Conditions
                from fastsim_panel.thermal import resolve_param_set

                ctx.thermal_base = resolve_param_set(ctx.vehicle, Conditions(thermal=True))
            except (ImportError, InputError, KeyError):
                ctx.thermal_base = None

    def truth(self, trip):
        """May on a cold trip (a cold battery or engine); never must (no warm-up channel)."""
        return "may" if trip.cold else None

    def fit(self, ctx, current, current_pred):
        if ctx.thermal_available:
            return self._fit_thermal(ctx, current, current_pred)
        return self._fit_fallback(ctx, current, current_pred)

    def _fit_thermal(self, ctx, current, current_pred):
        """Initial engine temperature x engine thermal mass (warm-up duration), eqs. 29-32."""
        import dataclasses

        base = ctx.thermal_base
        scales = self.mass_scales if base is not None else (1.0,)
        best = None
        for scale in scales:
            extra = {}
            if base is not None:
                extra["thermal_params"] = dataclasses.replace(
                    base, fc_thermal_mass_kj_per_k=base.fc_thermal_mass_kj_per_k * scale)

            def cond(t0, extra=extra):
                return {"thermal": True, "init_temp_c": float(t0), "ambient_temp_c": ctx.ambient_temp_c, **extra}
            sf = fit_scalar(ctx, self.name, list(self.temps_c), cond, current)
            if best is None or sf.cv_sse < best[3]:
                best = (scale, sf.best, sf.predicted_kw, sf.cv_sse, sf.fold_sse, cond(sf.best), sf)
        scale, t0, pred, cv, folds, cnd, sf = best
        params = {"init_temp_c": round(t0, 1), "ambient_temp_c": ctx.ambient_temp_c,
                  "model": "engine thermal model (Validation Report eqs. 29-32)"}
        if base is not None:
            params["engine_thermal_mass_kj_per_k"] = round(base.fc_thermal_mass_kj_per_k * scale, 2)
            params["thermal_params"] = base.name
        return EffectFit(self.name, params, cnd, pred, cv, folds, {"delta_kw": pred - current_pred},
                         heldout_sq=sf.heldout_sq, fold_params=sf.fold_params)

    def _fit_fallback(self, ctx, current, current_pred):
        cum_kwh = np.concatenate([[0.0], np.cumsum(np.maximum(current_pred, 0.0))[:-1]]) / S_PER_H
        best = None
        for e0 in self.e0_grid_kwh:
            shape = np.exp(-cum_kwh / e0)

            def cond(p0, shape=shape):
                return {"aux_kw": float(p0) * shape}
            sf = fit_scalar(ctx, self.name, list(self.p0_grid), cond, current)
            if best is None or sf.cv_sse < best[3]:
                best = (e0, sf.best, sf.predicted_kw, sf.cv_sse, sf.fold_sse, cond(sf.best), sf)
        e0, p0, pred, cv, folds, cnd, sf = best
        params = {"warmup_extra_load_kw": round(p0, 3), "warmup_decay_fuel_kwh": e0,
                  "model": "fallback: engine load decaying with cumulative fuel (no warm-up model in the engine)"}
        return EffectFit(self.name, params, cnd, pred, cv, folds, {"delta_kw": pred - current_pred},
                         heldout_sq=sf.heldout_sq, fold_params=sf.fold_params)

    def explain(self, fit, ctx, residual_kw):
        r = residual_kw.copy()
        r[~ctx.valid] = 0.0
        n = len(r)
        cut = min(300, n // 3)
        early_kwh = float(np.sum(r[:cut])) / S_PER_H
        early_rate = float(np.mean(r[:cut])) if cut else 0.0
        late = ctx.valid.copy()
        late[:cut] = False
        late_rate = float(np.mean(residual_kw[late])) if late.any() else 0.0
        # decay: the re-simulated warm-up excess, first vs second half of the warm-up window
        delta = fit.detail["delta_kw"]
        d_first = float(np.mean(delta[: cut // 2])) if cut >= 2 else 0.0
        d_second = float(np.mean(delta[cut // 2 : cut])) if cut >= 2 else 0.0
        if "init_temp_c" in fit.parameters:
            mass = fit.parameters.get("engine_thermal_mass_kj_per_k")
            what = (f"the engine started cold: fitted initial engine temperature "
                    f"{fit.parameters['init_temp_c']:.0f} degC at {fit.parameters['ambient_temp_c']:.0f} degC ambient"
                    + (f", engine thermal mass {mass:.1f} kJ/K" if mass is not None else "")
                    + ", warm-up simulated with the engine thermal model (eqs. 29-32)")
        else:
            what = (f"the engine started cold: a warm-up excess equivalent to "
                    f"{fit.parameters['warmup_extra_load_kw']:.1f} kW of engine load at key-on, decaying over "
                    f"{fit.parameters['warmup_decay_fuel_kwh']:.1f} kWh of fuel")
        return (f"left out: {what}. Evidence: the excess is concentrated at the start ({early_kwh:+.3f} kWh in the "
                f"first {cut} s, a mean residual of {early_rate:+.2f} kW there against {late_rate:+.2f} kW "
                f"afterwards), decays as fuel is burnt (modelled excess {d_first:+.2f} kW in the first half of "
                f"that window, {d_second:+.2f} kW in the second) and is absent after warm-up -> cold_start.")

