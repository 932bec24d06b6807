"""An independent, deliberately simple vehicle energy model for synthetic recordings.

This is NOT the project's engine and shares no code with it: it exists so the
diagnosis can be evaluated on data that its own model did not produce.  The
differences from FASTSim / ``fastsim_panel.engine`` are intentional:

* acceleration from central differences of the speed trace (FASTSim: backward);
* rotating inertia as a 3 % equivalent-mass factor (FASTSim: wheel inertia);
* an analytic engine efficiency curve ``eta(x) = eta_peak * x / (x + x_half) * (1 - k x)``
  of the load fraction x (FASTSim: a 12-point interpolated table);
* decel fuel cut-off (no fuel while braking at speed) and a fixed idle fuel rate;
* a battery path with one constant drive efficiency and one constant regen efficiency
  below a regen speed fade (FASTSim: size-blended motor map and an exponential regen curve);
* cold start as a multiplicative fuel excess that decays with cumulative fuel energy
  (FASTSim Hot: a thermal network and a temperature-dependent efficiency).

All quantities SI; power in kW.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

G_MPS2 = 9.81
RHO_REF_KG_PER_M3 = 1.2


@dataclass(frozen=True)
class SynthVehicle:
    """Parameters of the synthetic model.

    Parameters
    ----------
    name : str
    kind : str
        ``"conv"`` (fuel channel) or ``"bev"`` (battery channel).
    mass_kg : float
        Test mass [kg].
    drag_coef, frontal_area_m2, rr_coef : float
        Road load [-], [m2], [-].
    aux_kw : float
        Base accessory load [kW].
    peak_kw : float
        Engine or motor rated power [kW].
    eta_peak, x_half, k_load : float
        Engine efficiency curve parameters (conv) [-].
    idle_fuel_kw : float
        Fuel power at idle (conv) [kW].
    drivetrain_eff : float
        Transmission efficiency (conv) or motor+inverter efficiency (bev) [-].
    regen_eff : float
        Fraction of braking wheel power returned to the battery above the fade speed (bev) [-].
    regen_fade_mps : float
        Speed below which regeneration fades linearly to zero (bev) [m/s].
    """

    name: str
    kind: str
    mass_kg: float
    drag_coef: float
    frontal_area_m2: float
    rr_coef: float
    aux_kw: float
    peak_kw: float
    eta_peak: float = 0.40
    x_half: float = 0.026
    k_load: float = 0.12
    idle_fuel_kw: float = 3.2
    drivetrain_eff: float = 0.92
    regen_eff: float = 0.62
    regen_fade_mps: float = 3.0


#: a midsize conventional sedan (public-spec-like numbers, not any project vehicle)
SEDAN = SynthVehicle(name="synthetic sedan", kind="conv", mass_kg=1600.0, drag_coef=0.29,
                     frontal_area_m2=2.25, rr_coef=0.0085, aux_kw=0.7, peak_kw=150.0)
#: a small battery-electric car
SMALL_BEV = SynthVehicle(name="synthetic bev", kind="bev", mass_kg=1300.0, drag_coef=0.29,
                         frontal_area_m2=2.38, rr_coef=0.0080, aux_kw=0.5, peak_kw=125.0,
                         drivetrain_eff=0.88)


@dataclass(frozen=True)
class Effects:
    """Concealed effects injected into a synthetic recording (defaults: none).

    Parameters
    ----------
    cold_excess : float
        Initial relative fuel excess of a cold engine [-] (0.6 = +60 % at key-on).
    cold_decay_kwh : float
        Cumulative fuel energy over which the excess decays by 1/e [kWh].
    hvac_kw : float
        Extra constant accessory load [kW].
    elevation_m : ndarray or None
        Road elevation per second [m] (grade derived from it along distance).
    added_mass_kg : float
    air_density_kg_per_m3 : float
    headwind_mps : float
    rr_factor : float
        Multiplier on the rolling resistance coefficient [-].
    grade : ndarray or float, optional
        Road grade per second [rise/run]; overrides ``elevation_m``.
    regen_lost_after_s : float, optional
        Regenerative braking fails from this time on [s] (bev): an effect outside the
        diagnosis library, for testing that a mismatch is reported unexplained.
    """

    cold_excess: float = 0.0
    cold_decay_kwh: float = 1.0
    hvac_kw: float = 0.0
    elevation_m: np.ndarray | None = None
    added_mass_kg: float = 0.0
    air_density_kg_per_m3: float = RHO_REF_KG_PER_M3
    headwind_mps: float = 0.0
    rr_factor: float = 1.0
    grade: np.ndarray | float | None = None
    regen_lost_after_s: float | None = None


def grade_from_elevation(speed_mps: np.ndarray, elevation_m: np.ndarray) -> np.ndarray:
    """Road grade [rise/run] per second from elevation and distance travelled."""
    dist = np.concatenate([[0.0], np.cumsum(0.5 * (speed_mps[1:] + speed_mps[:-1]))])
    d_dist = np.gradient(dist)
    d_elev = np.gradient(elevation_m)
    with np.errstate(divide="ignore", invalid="ignore"):
        grade = np.where(d_dist > 0.05, d_elev / np.maximum(d_dist, 1e-9), 0.0)
    return np.clip(grade, -0.15, 0.15)


def wheel_power_kw(veh: SynthVehicle, speed_mps: np.ndarray, fx: Effects) -> np.ndarray:
    """Tractive power at the wheels [kW] (positive = propelling)."""
    v = np.asarray(speed_mps, float)
    accel = np.gradient(v)  # central differences, 1 s steps
    mass = veh.mass_kg + fx.added_mass_kg
    if fx.grade is not None:
        grade = np.broadcast_to(np.asarray(fx.grade, float), v.shape)
    elif fx.elevation_m is not None:
        grade = grade_from_elevation(v, fx.elevation_m)
    else:
        grade = np.zeros_like(v)
    theta = np.arctan(grade)
    v_air = v + fx.headwind_mps
    f_aero = 0.5 * fx.air_density_kg_per_m3 * veh.drag_coef * veh.frontal_area_m2 * v_air * np.abs(v_air)
    f_roll = np.where(v > 0.01, veh.rr_coef * fx.rr_factor * mass * G_MPS2 * np.cos(theta), 0.0)
    f_grade = mass * G_MPS2 * np.sin(theta)
    f_inert = 1.03 * mass * accel
    return (f_aero + f_roll + f_grade + f_inert) * v / 1000.0


def engine_efficiency(veh: SynthVehicle, out_kw: np.ndarray) -> np.ndarray:
    """Analytic engine efficiency of output power [-] (see module docstring)."""
    x = np.clip(out_kw / veh.peak_kw, 0.0, 1.0)
    return veh.eta_peak * x / (x + veh.x_half) * (1.0 - veh.k_load * x)


def source_power_kw(veh: SynthVehicle, speed_mps: np.ndarray, fx: Effects = Effects()) -> np.ndarray:
    """Fuel power (conv) or battery power, positive = discharging (bev) [kW] per second."""
    v = np.asarray(speed_mps, float)
    p_wheel = wheel_power_kw(veh, v, fx)
    aux = veh.aux_kw + fx.hvac_kw
    if veh.kind == "conv":
        out = np.maximum(p_wheel, 0.0) / veh.drivetrain_eff + aux
        out = np.minimum(out, veh.peak_kw)
        eff = engine_efficiency(veh, out)
        fuel = np.where(out > 0, out / np.maximum(eff, 1e-3), 0.0)
        fuel = np.maximum(fuel, veh.idle_fuel_kw)
        braking_at_speed = (p_wheel < -1.0) & (v > 4.0)
        fuel = np.where(braking_at_speed, 0.0, fuel)  # decel fuel cut-off
        if fx.cold_excess > 0:
            cum_kwh = np.concatenate([[0.0], np.cumsum(fuel)[:-1]]) / 3600.0
            fuel = fuel * (1.0 + fx.cold_excess * np.exp(-cum_kwh / fx.cold_decay_kwh))
        return fuel
    fade = np.clip(v / veh.regen_fade_mps, 0.0, 1.0)
    drive = np.maximum(p_wheel, 0.0) / veh.drivetrain_eff
    regen = np.minimum(p_wheel, 0.0) * veh.regen_eff * fade
    if fx.regen_lost_after_s is not None:
        regen = np.where(np.arange(len(v)) >= fx.regen_lost_after_s, 0.0, regen)
    return drive + regen + aux / 0.95  # accessories through a 95 % DC/DC


def add_sensor(signal_kw: np.ndarray, rng: np.random.Generator, lag_s: int = 2, tau_s: float = 1.5,
               noise_rel: float = 0.03, noise_abs_kw: float = 0.25) -> np.ndarray:
    """Measured channel: pure delay, first-order sensor lag and Gaussian noise."""
    x = np.asarray(signal_kw, float)
    delayed = np.concatenate([np.full(lag_s, x[0]), x[:-lag_s]]) if lag_s > 0 else x.copy()
    out = np.empty_like(delayed)
    a = 1.0 / (1.0 + tau_s)
    acc = delayed[0]
    for i, val in enumerate(delayed):
        acc += a * (val - acc)
        out[i] = acc
    sigma = noise_abs_kw + noise_rel * np.abs(out)
    return out + rng.normal(0.0, 1.0, out.shape) * sigma


def ascent_power_kw(veh: SynthVehicle, speed_mps: np.ndarray, fx: Effects) -> np.ndarray:
    """Power spent climbing [kW] (m g sin(theta) v)."""
    v = np.asarray(speed_mps, float)
    zero = Effects(added_mass_kg=fx.added_mass_kg, grade=0.0)
    return wheel_power_kw(veh, v, replace(zero, grade=fx.grade, elevation_m=fx.elevation_m)) - wheel_power_kw(veh, v, zero)


def with_(veh: SynthVehicle, **changes) -> SynthVehicle:
    """Copy of a synthetic vehicle with changes."""
    return replace(veh, **changes)
