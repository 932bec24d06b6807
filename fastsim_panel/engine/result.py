"""The result of one simulation run: per-step traces, summary and energy audit."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..conditions import Conditions
from ..cycle import Cycle
from ..thermal.layout import N_STATE, STATE_NAMES
from ..units import J_PER_KWH, KWH_PER_GGE, M_PER_MI
from ..vehicle import Vehicle
from . import components as comp
from . import layout as L

_KJ_PER_KWH = J_PER_KWH / 1000.0

#: thermal state names, in the order of the thermal state vector (owned by :mod:`fastsim_panel.thermal`)
THERMAL_STATE_NAMES = list(STATE_NAMES)

#: names of the per-step arrays of a result that are read through ``traces``
_CHANNELS = frozenset([*L.HIST_NAMES, "time_s", "cyc_speed_mps", "grade"])
_HIST_ROW = {name: c for c, name in enumerate(L.HIST_NAMES)}


@dataclass(frozen=True)
class EnergyBalance:
    """Energy audit of a run [kWh]: what the sources gave vs where it went.

    sources = fuel + battery (chemical) + kinetic energy at start minus end;
    sinks = drag + rolling + ascent + friction brakes + transmission, motor,
    battery and engine losses + auxiliaries (FASTSim ``set_post_scalars`` audit).

    Parameters
    ----------
    sources_kwh : float
        Energy given by the sources: fuel, battery discharge and the kinetic-energy change
        [kWh].
    sinks_kwh : float
        Sum of ``terms_kwh`` [kWh].
    terms_kwh : dict
        Where the energy went, by name (``drag_kwh``, ``rolling_kwh``, ``ascent_kwh``,
        ``brake_kwh``, transmission / motor / battery / converter losses, ``aux_kwh``) [kWh].
    """

    sources_kwh: float
    sinks_kwh: float
    terms_kwh: dict

    @property
    def relative_error(self) -> float:
        """(sources - sinks) / sources [-] (0 when nothing was spent)."""
        return (self.sources_kwh - self.sinks_kwh) / self.sources_kwh if self.sources_kwh else 0.0


class SimResult:
    """One vehicle driven over one cycle under given conditions.

    Per-step arrays [SI, kW] are attributes (``None`` when run with ``traces=False``):
    ``time_s, cyc_speed_mps, speed_mps, dist_m, grade, tractive_kw`` (drag + inertia +
    ascent), ``drag_kw, rolling_kw, inertial_kw, ascent_kw, brake_kw`` (friction brake),
    ``fuel_kw`` (fuel power into the converter), ``fc_out_kw, fc_on, ess_kw`` (battery
    electrical output, negative = charging), ``soc, mc_out_kw`` (motor mechanical output),
    ``mc_elec_in_kw, aux_kw, trans_in_kw, trans_out_kw, ess_loss_kw, regen_kw,
    wheel_inertia_kw, trace_met``; with the thermal model on, ``temps`` (dict of
    arrays named as :data:`THERMAL_STATE_NAMES`).

    A result made by the engine keeps the kernel's history array: ``traces`` and ``temps`` are
    built on first use as views of its rows (``time_s``, ``cyc_speed_mps`` and ``grade`` as
    copies of the packed inputs, which are shared between runs), and ``summary`` is computed on
    first use; the values are those the engine computed either way.

    Parameters
    ----------
    vehicle : Vehicle
        The simulated vehicle.
    cycle : Cycle
        The driven cycle.
    conditions : Conditions
        Conditions of the run.
    raw_summary : numpy.ndarray
        The kernel's summary vector of the run (:mod:`fastsim_panel.engine.layout`, SI / kWh).
    traces : dict, optional
        Per-step arrays by name (units in the names); ``None`` when run without traces or built
        lazily from the kernel history.
    temps : dict, optional
        Thermal state arrays by name [degC]; ``None`` without the thermal model.
    """

    def __init__(self, vehicle: Vehicle, cycle: Cycle, conditions: Conditions, raw_summary: np.ndarray,
                 traces: dict | None = None, temps: dict | None = None):
        self.vehicle = vehicle
        self.cycle = cycle
        self.conditions = conditions
        self.raw_summary = raw_summary
        self._traces = traces
        self._temps = temps
        self._kernel = None
        self._summary = None
        self._mass_kg = None

    @classmethod
    def _from_kernel(cls, vehicle, cycle, conditions, raw_summary, hist, inp, columns, th_hist, mass_kg):
        """A result over the kernel's arrays: ``hist`` (N_HIST, K) and ``inp`` (N_IN, K) of the
        batch, this run's ``columns`` (a slice, ``None`` = all), ``th_hist`` (thermal states or
        ``None``); ``mass_kg`` is the packed vehicle mass [kg].  Nothing is copied here."""
        self = cls.__new__(cls)
        self.vehicle = vehicle
        self.cycle = cycle
        self.conditions = conditions
        self.raw_summary = raw_summary
        self._traces = None
        self._temps = None
        self._kernel = None if hist is None else (hist, inp, columns, th_hist)
        self._summary = None
        self._mass_kg = mass_kg
        return self

    @property
    def traces(self) -> dict | None:
        """Per-step arrays by name (``None`` when run with ``traces=False``)."""
        if self._traces is None and self._kernel is not None:
            hist, inp, sl, _ = self._kernel
            if sl is None:
                tr = dict(zip(L.HIST_NAMES, hist, strict=True))
                tr["time_s"] = inp[L.IN_TIME_S].copy()
                tr["cyc_speed_mps"] = inp[L.IN_SPEED_MPS].copy()
                tr["grade"] = inp[L.IN_GRADE].copy()
            else:
                tr = {name: hist[c, sl] for c, name in enumerate(L.HIST_NAMES)}
                tr["time_s"] = inp[L.IN_TIME_S, sl].copy()
                tr["cyc_speed_mps"] = inp[L.IN_SPEED_MPS, sl].copy()
                tr["grade"] = inp[L.IN_GRADE, sl].copy()
            self._traces = tr
        return self._traces

    @traces.setter
    def traces(self, value: dict | None) -> None:
        self._traces = value
        self._kernel = None if value is None else self._kernel

    @property
    def temps(self) -> dict | None:
        """Thermal states per step by name (``None`` with the thermal model off or no traces)."""
        if self._temps is None and self._kernel is not None and self._kernel[3] is not None:
            th_hist, sl = self._kernel[3], self._kernel[2]
            names = THERMAL_STATE_NAMES[:N_STATE]
            self._temps = (dict(zip(names, th_hist, strict=True)) if sl is None
                           else {name: th_hist[c, sl] for c, name in enumerate(names)})
        return self._temps

    @temps.setter
    def temps(self, value: dict | None) -> None:
        self._temps = value

    @property
    def summary(self) -> dict:
        """Summary values of the run (see :func:`fastsim_panel.engine.simulate`), computed once."""
        if self._summary is None:
            self._summary = self._summarize()
        return self._summary

    @summary.setter
    def summary(self, value: dict) -> None:
        self._summary = value

    def __getattr__(self, name):
        # only called for names that are not attributes: the per-step channels
        if name in _CHANNELS:
            row = _HIST_ROW.get(name)
            if row is not None and self._traces is None and self._kernel is not None:
                hist, _, sl, _ = self._kernel  # one channel: its row of the history, as in traces
                return hist[row] if sl is None else hist[row, sl]
            traces = self.traces
            return None if traces is None else traces[name]
        raise AttributeError(f"'SimResult' has no attribute '{name}'")

    # --------------------------------------------------------------- summary
    def _summarize(self) -> dict:
        s = self.raw_summary.tolist()  # Python floats: the same IEEE arithmetic as numpy's float64
        veh = self.vehicle
        cond = self.conditions
        dist_mi = s[L.S_DIST_M] / M_PER_MI
        fuel_kwh = s[L.S_FUEL_KJ] / _KJ_PER_KWH
        battery_kwh = s[L.S_ESS_DISCHG_KJ] / _KJ_PER_KWH
        has_ess = veh.ess_max_energy_kwh > 0
        mass_kg = self._mass_kg
        if mass_kg is None:  # the packed mass is this very sum; recomputed for a hand-made result
            mass_kg = comp.vehicle_mass_kg(veh) + cond.added_mass_kg
        ambient = cond.ambient_temp_c
        out = {
            "mpgge": dist_mi / (fuel_kwh / KWH_PER_GGE) if fuel_kwh > 0 else None,
            "kwh_per_mi": (battery_kwh / dist_mi if dist_mi > 0 else None) if comp.is_plug_in(veh) else None,
            "dist_mi": dist_mi,
            "fuel_kwh": fuel_kwh,
            "battery_kwh": battery_kwh,
            "soc_init": s[L.S_SOC_INIT] if has_ess else None,
            "soc_final": s[L.S_SOC_FINAL] if has_ess else None,
            "trace_miss_mps": s[L.S_TRACE_MISS_MPS],
            "soc_iterations": int(s[L.S_SOC_ITERATIONS]),
            "mass_kg": float(mass_kg),
            # conditions of the run: ambient and initial temperatures, so a summary says what it was run at
            "thermal": bool(cond.thermal),
            "ambient_temp_c": float(ambient) if isinstance(ambient, (int, float)) else float(np.mean(ambient)),
            "init_temp_c": None if cond.init_temp_c is None else float(cond.init_temp_c),
        }
        temps = self.temps
        if temps and "engine_temp_c" in temps:
            engine_temp = np.asarray(temps["engine_temp_c"], dtype=float)
            if engine_temp.size and veh.fc_max_power_kw > 0:
                out["engine_temp_init_c"] = float(engine_temp[0])
                out["engine_temp_final_c"] = float(engine_temp[-1])
        return out

    def energy_balance(self) -> EnergyBalance:
        """Energy audit of the run; see :class:`EnergyBalance`."""
        s = self.raw_summary
        terms = {name: s[getattr(L, "S_" + name.upper())] / _KJ_PER_KWH for name in (
            "drag_kj", "rolling_kj", "ascent_kj", "brake_kj", "trans_loss_kj", "mc_loss_kj",
            "ess_loss_kj", "aux_kj", "fc_loss_kj")}
        terms = {k.replace("_kj", "_kwh"): float(v) for k, v in terms.items()}
        sources = (s[L.S_FUEL_KJ] + s[L.S_ESS_DISCHG_KJ] + s[L.S_KE_KJ]) / _KJ_PER_KWH
        return EnergyBalance(float(sources), float(sum(terms.values())), terms)

    # --------------------------------------------------------------- export
    def to_dataframe(self):
        """Per-step traces as a pandas DataFrame indexed by step (thermal state columns when on)."""
        import pandas as pd  # lazily: the engine itself never needs pandas

        if self.traces is None:
            raise ValueError("this result was computed with traces=False; rerun with traces=True")
        cols = {"time_s": self.traces["time_s"], "cyc_speed_mps": self.traces["cyc_speed_mps"],
                "grade": self.traces["grade"]}
        cols.update({name: self.traces[name] for name in L.HIST_NAMES})
        if self.temps:
            cols.update(self.temps)
        return pd.DataFrame(cols)

    def __repr__(self) -> str:
        s = self.summary
        fe = f"{s['mpgge']:.2f} mpgge" if s["mpgge"] else ""
        el = f"{s['kwh_per_mi']:.4f} kWh/mi" if s["kwh_per_mi"] is not None else ""
        return (f"SimResult({self.vehicle.name!r} on {self.cycle.name!r}: "
                f"{', '.join(x for x in (fe, el) if x) or 'no energy use'}, {s['dist_mi']:.3f} mi)")
