"""Ambient air: density at altitude and temperature, and the film properties used for convection.

Pure numeric functions of floats or numpy arrays in SI units (temperatures in degC).
The ``_nb`` twins are numba-compiled scalar versions for the per-step kernel.

References
----------
.. [1] ISO 2533:1975, Standard Atmosphere (ICAO/ISA troposphere: T0 = 288.15 K,
   p0 = 101 325 Pa, lapse rate 0.0065 K/m).
.. [2] U.S. Standard Atmosphere, 1976, NOAA/NASA/USAF, eqs. 33a (barometric formula)
   and 42 (ideal-gas density), Table 1 (R* = 8.31432 J/(mol K), M0 = 0.0289644 kg/mol).
.. [3] White, F. M., *Viscous Fluid Flow*, 3rd ed., 2006, eqs. 1-36 and 1-42 (Sutherland
   laws for air: mu0 = 1.716e-5 Pa s, k0 = 0.0241 W/(m K), T0 = 273 K, S = 111 K / 194 K).
.. [4] Incropera, F. P., DeWitt, D. P., *Fundamentals of Heat and Mass Transfer*, 5th ed.,
   2002, Table A.4 (air Pr ~ 0.71 between 250 and 400 K) and eq. 7.44 (Hilpert) with Table 7.2.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from fastsim_panel.units import ZERO_C_IN_K

SEA_LEVEL_PRESSURE_PA = 101325.0  # ISA [1]
SEA_LEVEL_TEMP_K = 288.15  # ISA [1]
LAPSE_RATE_K_PER_M = 0.0065  # ISA troposphere [1]
GAS_CONSTANT_J_PER_MOL_K = 8.31432  # US Std Atmosphere 1976 [2]
AIR_MOLAR_MASS_KG_PER_MOL = 0.0289644  # [2]
AIR_GAS_CONSTANT_J_PER_KG_K = GAS_CONSTANT_J_PER_MOL_K / AIR_MOLAR_MASS_KG_PER_MOL  # 287.05
STANDARD_GRAVITY_MPS2 = 9.80665  # the barometric formula is defined with standard gravity [2]
STEFAN_BOLTZMANN_W_PER_M2_K4 = 5.670374419e-8  # CODATA 2018
AIR_CP_J_PER_KG_K = 1006.0  # [4] Table A.4 at 300 K
_SUTH_MU0_PA_S = 1.716e-5  # [3]
_SUTH_K0_W_PER_M_K = 0.0241  # [3]
_SUTH_T0_K = 273.0  # [3]
_SUTH_S_MU_K = 111.0  # [3]
_SUTH_S_K_K = 194.0  # [3]
_TROPOPAUSE_M = 11000.0
_BARO_EXPONENT = STANDARD_GRAVITY_MPS2 * AIR_MOLAR_MASS_KG_PER_MOL / (
    GAS_CONSTANT_J_PER_MOL_K * LAPSE_RATE_K_PER_M
)  # 5.2559

# Hilpert correlation Nu = C Re^m Pr^(1/3), [4] Table 7.2: (upper Re bound, C, m)
_HILPERT_RE_UPPER = np.array([4.0, 40.0, 4000.0, 40000.0, 1.0e99])
_HILPERT_C = np.array([0.989, 0.911, 0.683, 0.193, 0.027])
_HILPERT_M = np.array([0.330, 0.385, 0.466, 0.618, 0.805])


def pressure_at_altitude_pa(altitude_m):
    """Static pressure of the ISA troposphere at a geopotential altitude.

    Parameters
    ----------
    altitude_m : float or array
        Altitude above mean sea level [m], valid from -500 to 11 000 m.

    Returns
    -------
    float or array
        Pressure [Pa], ``p0 (1 - L h / T0) ** (g0 M / (R L))`` ([2] eq. 33a).
    """
    h = np.asarray(altitude_m, dtype=float)
    if np.any(h < -500.0) or np.any(h > _TROPOPAUSE_M):
        raise ValueError(f"altitude_m must lie in [-500, 11000] m (ISA troposphere), got {altitude_m!r}")
    p = SEA_LEVEL_PRESSURE_PA * (1.0 - LAPSE_RATE_K_PER_M * h / SEA_LEVEL_TEMP_K) ** _BARO_EXPONENT
    return float(p) if p.ndim == 0 else p


def air_density_kg_per_m3(temp_c=15.0, altitude_m=0.0, pressure_pa=None):
    """Density of dry air from the ideal-gas law.

    Parameters
    ----------
    temp_c : float or array
        Air temperature [degC] (the actual temperature at the site, not the ISA one).
    altitude_m : float or array
        Altitude [m]; sets the pressure through the barometric formula when
        ``pressure_pa`` is not given.
    pressure_pa : float or array, optional
        Measured static pressure [Pa]; overrides ``altitude_m``.

    Returns
    -------
    float or array
        Density [kg/m3], ``rho = p / (R_air T)`` ([2] eq. 42). 1.225 at 15 degC and sea level,
        1.204 at 20 degC (FASTSim's constant is 1.2).
    """
    t_k = np.asarray(temp_c, dtype=float) + ZERO_C_IN_K
    if np.any(t_k <= 150.0):
        raise ValueError(f"temp_c must be above -123 degC, got {temp_c!r}")
    p = pressure_at_altitude_pa(altitude_m) if pressure_pa is None else np.asarray(pressure_pa, float)
    rho = np.asarray(p) / (AIR_GAS_CONSTANT_J_PER_KG_K * t_k)
    return float(rho) if rho.ndim == 0 else rho


@njit(cache=True)
def air_density_nb(temp_c, pressure_pa):
    """Ideal-gas density of dry air [kg/m3] from [degC] and [Pa] (scalar, numba).

    Parameters
    ----------
    temp_c : float
        Air temperature [degC].
    pressure_pa : float
        Static pressure [Pa].
    """
    return pressure_pa / (AIR_GAS_CONSTANT_J_PER_KG_K * (temp_c + ZERO_C_IN_K))


@njit(cache=True)
def air_viscosity_pa_s_nb(temp_c):
    """Dynamic viscosity of air [Pa s], Sutherland's law ([3] eq. 1-36).

    Parameters
    ----------
    temp_c : float
        Air temperature [degC].
    """
    r = (temp_c + ZERO_C_IN_K) / _SUTH_T0_K
    return _SUTH_MU0_PA_S * r * math.sqrt(r) * (_SUTH_T0_K + _SUTH_S_MU_K) / (r * _SUTH_T0_K + _SUTH_S_MU_K)


@njit(cache=True)
def air_conductivity_w_per_m_k_nb(temp_c):
    """Thermal conductivity of air [W/(m K)], Sutherland's law ([3] eq. 1-42).

    Parameters
    ----------
    temp_c : float
        Air temperature [degC].
    """
    r = (temp_c + ZERO_C_IN_K) / _SUTH_T0_K
    return _SUTH_K0_W_PER_M_K * r * math.sqrt(r) * (_SUTH_T0_K + _SUTH_S_K_K) / (r * _SUTH_T0_K + _SUTH_S_K_K)


AIR_PRANDTL = 0.71  # [4] Table A.4, within 1 % from 250 K to 400 K
_PR_CUBE_ROOT = AIR_PRANDTL ** (1.0 / 3.0)


@njit(cache=True)
def forced_convection_htc_w_per_m2_k_nb(speed_mps, length_m, film_temp_c):
    """Forced-convection coefficient of a bluff body in cross flow [W/(m2 K)].

    Hilpert's correlation ``Nu = C Re^m Pr^(1/3)`` ([4] eq. 7.44, Table 7.2), the
    correlation the FASTSim report (section 3.4.1, mode 2) cites for the engine.

    Parameters
    ----------
    speed_mps : float
        Air speed over the body (vehicle speed) [m/s], > 0.
    length_m : float
        Characteristic diameter [m].
    film_temp_c : float
        Film temperature, mean of surface and free stream [degC].
    """
    rho = air_density_nb(film_temp_c, SEA_LEVEL_PRESSURE_PA)
    mu = air_viscosity_pa_s_nb(film_temp_c)
    k = air_conductivity_w_per_m_k_nb(film_temp_c)
    re = rho * speed_mps * length_m / mu
    j = 0
    while re > _HILPERT_RE_UPPER[j]:
        j += 1
    nu = _HILPERT_C[j] * re ** _HILPERT_M[j] * _PR_CUBE_ROOT
    return nu * k / length_m


@njit(cache=True)
def sky_temp_c_nb(ambient_temp_c):
    """Effective clear-sky temperature [degC], Swinbank (1963): ``T_sky = 0.0552 T_amb^1.5`` [K].

    Swinbank, W. C., "Long-wave radiation from clear skies", Q. J. R. Meteorol. Soc. 89 (1963)
    339-348, doi:10.1002/qj.49708938105.  About 20 K below ambient at 10 degC.

    Parameters
    ----------
    ambient_temp_c : float
        Ambient air temperature [degC].
    """
    t_k = ambient_temp_c + ZERO_C_IN_K
    return 0.0552 * t_k * math.sqrt(t_k) - ZERO_C_IN_K

