"""State of the Thermal page: cold versus hot start of one vehicle with the thermal model."""

from __future__ import annotations

import numpy as np
import param

from fastsim_panel import engine
from fastsim_panel.dashboard.state.common import follow_vehicles
from fastsim_panel.dashboard.state.run import RunState
from fastsim_panel.dashboard.state.vehicles import VehicleStore
from fastsim_panel.errors import InputError
from fastsim_panel.vehicle import Powertrain

_ENGINE = ("engine_temp_c", "oil_temp_c", "catalyst_temp_c", "fc_eff_factor")
_ELECTRIC = ("battery_temp_c", "motor_temp_c")
_CABIN = ("cabin_temp_c", "hvac_kw")
#: the thermal channels (``thermal_channels`` names) of the components each powertrain has
COMPONENTS = {
    Powertrain.CONV: _ENGINE + _CABIN,
    Powertrain.HEV: _ENGINE + _ELECTRIC + _CABIN,
    Powertrain.PHEV: _ENGINE + _ELECTRIC + _CABIN,
    Powertrain.BEV: _ELECTRIC + _CABIN,
}


def thermal_components(powertrain: Powertrain) -> tuple[str, ...]:
    """Thermal channels of the components ``powertrain`` has: no engine lumps for a BEV, no
    battery or motor for a conventional car."""
    return COMPONENTS.get(powertrain, _ENGINE + _ELECTRIC + _CABIN)


def cold_start_penalty_pct(cold, hot) -> dict[str, float]:
    """Extra energy of the cold start over the hot start [%], per energy source the vehicle uses.

    ``fuel``: ``100 (fuel_cold / fuel_hot - 1)`` of the fuel energy [kWh] (vehicles with an
    engine); ``electricity``: the same of the battery's net discharge [kWh] (vehicles with a
    plug: PHEV, BEV).  A source with no use in the hot start is left out.
    """
    out: dict[str, float] = {}
    pt = cold.vehicle.powertrain
    keys = {"fuel": "fuel_kwh", "electricity": "battery_kwh"}
    wanted = {Powertrain.CONV: ("fuel",), Powertrain.HEV: ("fuel",), Powertrain.BEV: ("electricity",)}.get(
        pt, ("fuel", "electricity"))
    for name in wanted:
        c, h = cold.summary.get(keys[name]), hot.summary.get(keys[name])
        if c is not None and h is not None and float(h) > 0.0:
            out[name] = 100.0 * (float(c) / float(h) - 1.0)
    return out


class ThermalState(param.Parameterized):
    """Cold versus hot start of one vehicle on one cycle with the thermal model on."""

    vehicle = param.Selector(default=None, objects=[], allow_None=True)
    cycle = param.String(default="udds")
    ambient_temp_c = param.Number(default=-7.0, bounds=(-40.0, 50.0), doc="ambient and cold-soak temperature [°C]")
    cold = param.Parameter(default=None, doc="SimResult, cold start")
    hot = param.Parameter(default=None, doc="SimResult, hot start")

    def __init__(self, store: VehicleStore, runs: RunState, **params):
        super().__init__(**params)
        self.store, self.runs = store, runs
        follow_vehicles(store, self, "vehicle", prefer="Fusion")  # a vehicle with a thermal set first

    def inputs(self) -> tuple:
        """``(vehicle, cycle, ambient_temp_c)`` of the comparison asked for, for :func:`cold_and_hot`."""
        if self.vehicle is None:
            raise InputError("choose a vehicle")
        return self.store.vehicles[self.vehicle], self.runs.cycle(self.cycle), float(self.ambient_temp_c)

    def run(self) -> None:
        """Simulate the cold and the hot start (:func:`cold_and_hot`) and keep them."""
        cold, hot = cold_and_hot(*self.inputs())
        self.param.update(cold=cold, hot=hot)


def cold_and_hot(vehicle, cyc, ambient_temp_c: float) -> tuple:
    """Cold start (soaked at ``ambient_temp_c`` [°C]) and hot start (fully warm) of ``vehicle``
    on ``cyc`` at the same ambient, with the thermal model: ``(cold, hot)`` SimResults.

    The hot start is the thermal model's warm start (``init_temp_c=None``): engine at the
    open thermostat, catalyst lit, cabin at the set-point, battery and motor warm
    (:func:`fastsim_panel.thermal.initial_state`).  Touches no state: any thread may run it.
    """
    t = float(ambient_temp_c)
    cold = engine.simulate(vehicle, cyc, thermal=True, ambient_temp_c=t, init_temp_c=t)
    hot = engine.simulate(vehicle, cyc, thermal=True, ambient_temp_c=t, init_temp_c=None)
    return cold, hot


def thermal_channels(result) -> dict[str, np.ndarray]:
    """Temperature channels [°C] (and HVAC power [kW]) of a SimResult, by name."""
    temps = getattr(result, "temps", None)
    out: dict[str, np.ndarray] = {}
    if temps is None:
        return out
    if isinstance(temps, dict):
        items = temps.items()
    elif hasattr(temps, "columns"):
        items = ((c, temps[c].to_numpy()) for c in temps.columns)
    else:
        arr = np.asarray(temps, dtype=float)
        from fastsim_panel.thermal import step as st

        names = {getattr(st, k): k.lower() for k in dir(st) if k.isupper() and k != "N_STATE"
                 and isinstance(getattr(st, k), int)}
        if arr.ndim == 2 and arr.shape[0] != len(result.time_s):
            arr = arr.T
        items = ((names.get(j, f"state_{j}"), arr[:, j]) for j in range(arr.shape[1] if arr.ndim == 2 else 0))
    for name, values in items:
        out[str(name)] = np.asarray(values, dtype=float)
    return out
