"""Conditions of a run that are not properties of the vehicle.

The same vehicle can be driven cold or hot, at altitude, into a headwind, up a
hill, carrying extra mass or with the heater on.  These enter ``simulate`` and
``simulate_batch`` as keyword arguments (collected here), so calibration and
diagnosis can inject any effect without editing the vehicle.

All defaults reproduce base FASTSim (22 degC dyno, sea level, no wind, thermal
model off).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Conditions:
    """Ambient and test conditions of one run.

    Parameters
    ----------
    ambient_temp_c : float or array
        Ambient air temperature [degC], constant or one value per second.
    init_temp_c : float, optional
        Initial temperature of engine / battery / cabin [degC]; ``None`` = fully warm
        (hot start) when the thermal model is on.
    thermal : bool
        Switch the thermal model on (``False`` = base FASTSim, isothermal and warm).
    thermal_params : str or None
        Name of the thermal parameter set (workbook sheet ``Thermal``) to use.
    altitude_m : float
        Altitude above sea level [m]; sets air density together with temperature
        unless ``air_density_kg_per_m3`` is given.
    air_density_kg_per_m3 : float, optional
        Air density [kg/m3]; ``None`` = FASTSim's 1.2 (or from altitude and temperature
        when ``altitude_m`` or ``ambient_temp_c`` differ from the defaults and thermal is on).
    headwind_mps : float or array
        Wind speed against the direction of travel [m/s] (negative = tailwind).
    grade : float or array, optional
        Road grade [rise/run] overriding the cycle's grade, constant or per second.
    added_mass_kg : float
        Mass added to the vehicle (passengers, cargo) [kg].
    aux_kw : float or array
        Extra auxiliary load (HVAC, accessories) on top of the vehicle's [kW].
    rolling_resistance_factor : float
        Multiplier on the vehicle's rolling resistance coefficient [-].
    solar_w_per_m2 : float
        Solar irradiance on the cabin [W/m2] (thermal model).
    """

    ambient_temp_c: float | np.ndarray = 22.0
    init_temp_c: float | None = None
    thermal: bool = False
    thermal_params: str | None = None
    altitude_m: float = 0.0
    air_density_kg_per_m3: float | None = None
    headwind_mps: float | np.ndarray = 0.0
    grade: float | np.ndarray | None = None
    added_mass_kg: float = 0.0
    aux_kw: float | np.ndarray = 0.0
    rolling_resistance_factor: float = 1.0
    solar_w_per_m2: float = 0.0

    @classmethod
    def from_kwargs(cls, **kwargs) -> "Conditions":
        """Build from keyword arguments, rejecting unknown names with a clear message.

        Parameters
        ----------
        **kwargs
            Field names of :class:`Conditions` and their values (units as the fields).
        """
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(kwargs) - names)
        if unknown:
            raise TypeError(
                f"unknown condition(s) {', '.join(unknown)}; known: {', '.join(sorted(names))}"
            )
        return cls(**kwargs)
