"""Cold losses outside eq. 20: oil-viscosity engine friction and a cold drivetrain.

The eq. 20 line (``fc_temp_eff_factor``) is linear in the engine temperature; friction of a
cold engine grows with the oil's viscosity, which falls roughly exponentially with
temperature, so a line fitted at one soak temperature cannot serve another.  This module
gives the extra fuel power of

* **engine friction with cold oil**: ``dP_fuel = f Vd (N / N_idle) (m(T_oil) - 1)`` with the
  friction multiplier ``m(T) = (nu(T) / nu(T_w))^n`` (Shayler et al.: friction mean
  effective pressure ~ nu^0.24 over warm-up), ``nu`` the kinematic viscosity of a multigrade
  engine oil from the Vogel equation (:func:`oil_viscosity_ratio`), ``f`` the warm friction
  fuel power per litre of swept volume at idle speed and the engine speed taken as
  ``N / N_idle = 1 + v / v_N`` (a geared engine's speed rises with road speed);
* **a cold drivetrain and tyres**: the transmission / axle oil and the tyres start at the
  soak temperature and approach their warm temperature with distance driven
  (:func:`drivetrain_temp_c`); their extra loss is ``a (m(T_d) - 1)`` times the engine's
  positive shaft power, burnt at the step's efficiency.

Both terms are linear in their amplitudes (``f``, ``a``), so a fleet fit of the amplitudes
is a linear least-squares problem on the terms :func:`cold_loss_terms` returns.  They are
applied after the kernel's run (the extra fuel does not heat the engine: a second-order
effect on the warm-up), and only to thermal runs.

References
----------
Shayler, P. J., Christian, S. J., Ma, T., "A Model for the Investigation of Temperature,
Heat Flow and Friction Characteristics During Engine Warm-Up", SAE 931153, 1993.
Vogel, H., Phys. Z. 22 (1921) 645 (``ln nu = A + B / (T - T0)``).
Heywood, J. B., "Internal Combustion Engine Fundamentals", 1988, section 13.1 (friction
power = fmep Vd N / 2).
"""

from __future__ import annotations

import numpy as np

#: Vogel constants of a SAE 0W-20 engine oil, ``ln nu = A + B / (T - T0)`` [K]: T0 chosen
#: (typical of mineral and PAO base stocks), B from the grade's typical kinematic viscosities
#: 44 mm2/s at 40 degC and 8.5 mm2/s at 100 degC (SAE J300 band).
OIL_VOGEL_T0_K = 175.0
OIL_VOGEL_B_K = 749.0
#: Warm (reference) oil temperature of the friction multiplier [degC].
OIL_WARM_TEMP_C = 90.0
#: Exponent of friction on viscosity [-] (Shayler et al. 1993: fmep ~ nu^0.24; 0.35 and 0.5 fitted
#: no better on the ``fit`` half, see :data:`OIL_LAG_S`).
FRICTION_VISCOSITY_EXPONENT = 0.24
#: Road speed at which the engine turns twice its idle speed [m/s] (``N / N_idle = 1 + v / v_N``).
ENGINE_SPEED_REF_MPS = 10.0
#: Time constant of the oil sump behind the engine lump [s]: the warm-up model's single lump
#: follows the coolant and metal, the sump oil warms more slowly (it reaches its working
#: temperature some 10-20 minutes after a cold start, the coolant in 5-8).  Chosen with
#: :data:`DRIVETRAIN_WARM_DIST_M` and :data:`FRICTION_VISCOSITY_EXPONENT` on the ``fit`` half of
#: the EPA 2022 list among 0 / 300 / 900 / 1800 s, 5 / 10 / 20 km and exponents 0.24 / 0.35 / 0.5
#: (best mean of the FTP and 20 degF FTP shares within 5 %, amplitudes and eq. 20 strength
#: refitted for each; docs/decisions/epa-cold-losses.md): the literature values won.
OIL_LAG_S = 900.0
#: Warm temperature of transmission / axle oil and tyres on a dynamometer drive [degC].
DRIVETRAIN_WARM_TEMP_C = 60.0
#: Distance over which the drivetrain closes 1 - 1/e of its gap to the warm temperature [m]
#: (transmission fluid reaches operating temperature after ~20-30 min of urban driving).
DRIVETRAIN_WARM_DIST_M = 10000.0


def oil_viscosity_ratio(temp_c, ref_temp_c: float = OIL_WARM_TEMP_C):
    """Kinematic viscosity of the engine oil relative to that at ``ref_temp_c`` [-] (Vogel).

    Parameters
    ----------
    temp_c : float or ndarray
        Oil temperature [degC]; clipped below at T0 + 40 K (about -93 degC).
    ref_temp_c : float
        Reference temperature [degC].
    """
    t_k = np.maximum(np.asarray(temp_c, float) + 273.15, OIL_VOGEL_T0_K + 40.0)
    return np.exp(OIL_VOGEL_B_K * (1.0 / (t_k - OIL_VOGEL_T0_K) - 1.0 / (ref_temp_c + 273.15 - OIL_VOGEL_T0_K)))


def friction_multiplier(temp_c, ref_temp_c: float = OIL_WARM_TEMP_C,
                        exponent: float = FRICTION_VISCOSITY_EXPONENT):
    """Friction relative to the warm value, ``(nu(T) / nu(T_w))^n`` [-]; 1 at and above ``ref_temp_c``.

    Parameters
    ----------
    temp_c : float or array_like
        Oil temperature [degC].
    ref_temp_c : float
        Warm reference oil temperature ``T_w`` [degC].
    exponent : float
        Exponent ``n`` of friction on kinematic viscosity [-] (Shayler et al. 1993).

    Returns
    -------
    float or ndarray
        Friction multiplier ``m(T)`` >= 1 [-].
    """
    return np.maximum(oil_viscosity_ratio(temp_c, ref_temp_c), 1.0) ** exponent


def lagged_temp_c(temp_c, lag_s: float = OIL_LAG_S, dt_s: float = 1.0):
    """First-order lag of a temperature trace, starting at its first value [degC].

    ``T_oil[i] = T_oil[i-1] + (dt / (tau + dt)) (T[i] - T_oil[i-1])`` (implicit Euler);
    ``lag_s = 0`` returns the trace.

    Parameters
    ----------
    temp_c : array_like
        Temperature trace being followed [degC].
    lag_s : float
        Time constant ``tau`` [s]; 0 or less = no lag.
    dt_s : float
        Time step of the trace [s].

    Returns
    -------
    ndarray
        Lagged temperature [degC], same shape as ``temp_c``.
    """
    from scipy.signal import lfilter

    x = np.asarray(temp_c, float)
    if lag_s <= 0.0 or x.size == 0:
        return x.copy()
    alpha = dt_s / (lag_s + dt_s)
    y, _ = lfilter([alpha], [1.0, alpha - 1.0], x, zi=[(1.0 - alpha) * x[0]])
    return y


def drivetrain_temp_c(dist_m, soak_temp_c: float, warm_temp_c: float = DRIVETRAIN_WARM_TEMP_C,
                      warm_dist_m: float = DRIVETRAIN_WARM_DIST_M):
    """Drivetrain (transmission / axle oil, tyres) temperature vs distance driven [degC].

    ``T_d = T_w - (T_w - T_soak) exp(-d / d0)``; a soak at or above ``warm_temp_c`` stays at
    the soak temperature.

    Parameters
    ----------
    dist_m : float or ndarray
        Cumulative distance since the cold start [m].
    soak_temp_c : float
        Soak (start) temperature [degC].
    warm_temp_c : float
        Warm temperature [degC].
    warm_dist_m : float
        Warm-up distance ``d0`` [m].
    """
    d = np.maximum(np.asarray(dist_m, float), 0.0)
    if soak_temp_c >= warm_temp_c:
        return np.full_like(d, float(soak_temp_c))
    return warm_temp_c - (warm_temp_c - soak_temp_c) * np.exp(-d / warm_dist_m)


def cold_loss_terms(speed_mps, dist_m, oil_temp_c, fuel_kw, fc_out_kw, displacement_l: float,
                    soak_temp_c: float, warm_dist_m: float = DRIVETRAIN_WARM_DIST_M,
                    oil_lag_s: float = OIL_LAG_S, dt_s: float = 1.0):
    """Extra fuel power per unit amplitude of the two cold losses, per step.

    Parameters
    ----------
    speed_mps, dist_m : ndarray (n,)
        Vehicle speed [m/s] and cumulative distance [m].
    oil_temp_c : ndarray (n,)
        Temperature of the thermal model's oil lump [degC] (the warm-up model's engine lump),
        lagged by ``oil_lag_s`` (:func:`lagged_temp_c`) for the sump oil.
    fuel_kw, fc_out_kw : ndarray (n,)
        Fuel power and engine shaft power of the run [kW]; the engine counts as running where
        ``fuel_kw > 0`` (key-off and fuel cut-off steps get no friction fuel).
    displacement_l : float
        Engine displacement [L].
    soak_temp_c : float
        Soak temperature of the drivetrain [degC].
    warm_dist_m : float
        Drivetrain warm-up distance [m] (:func:`drivetrain_temp_c`).
    oil_lag_s, dt_s : float
        Oil lag [s] and time step [s].

    Returns
    -------
    engine_kw_per_kw_per_l : ndarray (n,)
        Extra fuel power [kW] per unit of ``f`` [kW of fuel per L at idle speed].
    drivetrain_kw : ndarray (n,)
        Extra fuel power [kW] per unit of ``a`` [-].
    """
    speed = np.asarray(speed_mps, float)
    fuel = np.asarray(fuel_kw, float)
    out = np.asarray(fc_out_kw, float)
    running = fuel > 0.0
    m_oil = friction_multiplier(lagged_temp_c(oil_temp_c, oil_lag_s, dt_s))
    engine = np.where(running, float(displacement_l) * (1.0 + speed / ENGINE_SPEED_REF_MPS) * (m_oil - 1.0), 0.0)
    m_d = friction_multiplier(drivetrain_temp_c(dist_m, soak_temp_c, warm_dist_m=warm_dist_m),
                              DRIVETRAIN_WARM_TEMP_C)
    with np.errstate(divide="ignore", invalid="ignore"):
        eff = np.where((out > 0.0) & running, out / fuel, 0.0)
    eff = np.clip(eff, 0.0, 0.45)
    with np.errstate(divide="ignore", invalid="ignore"):
        drive = np.where(eff > 0.05, (m_d - 1.0) * out / eff, 0.0)
    return engine, drive
