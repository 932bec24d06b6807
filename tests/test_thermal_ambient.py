"""Ambient air helpers against published tables (U.S. Standard Atmosphere 1976, Incropera)."""

import numpy as np
import pytest

from fastsim_panel.thermal import air_density_kg_per_m3, pressure_at_altitude_pa
from fastsim_panel.thermal.ambient import (
    AIR_PRANDTL,
    air_conductivity_w_per_m_k_nb,
    air_viscosity_pa_s_nb,
    forced_convection_htc_w_per_m2_k_nb,
    sky_temp_c_nb,
)

# U.S. Standard Atmosphere 1976, Table I (geopotential altitude): altitude [m], T [degC], p [Pa], rho [kg/m3]
US_STD_ATM_1976 = [
    (0.0, 15.0, 101325.0, 1.2250),
    (1000.0, 8.50, 89874.6, 1.1117),
    (2000.0, 2.00, 79495.2, 1.0066),
    (5000.0, -17.50, 54019.9, 0.73612),
    (10000.0, -50.00, 26436.3, 0.41271),
]


@pytest.mark.parametrize("alt_m, temp_c, p_pa, rho", US_STD_ATM_1976)
def test_standard_atmosphere_pressure_and_density(alt_m, temp_c, p_pa, rho):
    # 0.05 %: the table's constants are those used here; what is left is rounding of the table
    assert pressure_at_altitude_pa(alt_m) == pytest.approx(p_pa, rel=5e-4)
    assert air_density_kg_per_m3(temp_c, alt_m) == pytest.approx(rho, rel=5e-4)


def test_density_vectorised_and_measured_pressure():
    rho = air_density_kg_per_m3(np.array([-20.0, 0.0, 40.0]), 0.0)
    # ideal gas: rho ~ 1/T at fixed pressure (exact relation, float tolerance)
    assert rho[0] / rho[2] == pytest.approx((40 + 273.15) / (-20 + 273.15), rel=1e-12)
    # measured pressure overrides altitude: 1.2 kg/m3 (FASTSim's constant) at 20 degC needs ~100.97 kPa
    assert air_density_kg_per_m3(20.0, 3000.0, pressure_pa=100970.0) == pytest.approx(1.2, rel=5e-4)


def test_density_rejects_out_of_range():
    with pytest.raises(ValueError, match="altitude_m"):
        air_density_kg_per_m3(15.0, 20000.0)
    with pytest.raises(ValueError, match="temp_c"):
        air_density_kg_per_m3(-300.0, 0.0)


# Incropera & DeWitt, 5th ed., Table A.4 (air at 1 atm): T [K], mu [N s/m2], k [W/(m K)]
INCROPERA_A4 = [(250.0, 159.6e-7, 22.3e-3), (300.0, 184.6e-7, 26.3e-3), (350.0, 208.2e-7, 30.0e-3)]


@pytest.mark.parametrize("t_k, mu, k", INCROPERA_A4)
def test_air_properties_sutherland(t_k, mu, k):
    # Sutherland's laws reproduce air tables within ~2 % over 250-400 K (White, Viscous Fluid Flow, 1-36/1-42)
    assert air_viscosity_pa_s_nb(t_k - 273.15) == pytest.approx(mu, rel=0.02)
    assert air_conductivity_w_per_m_k_nb(t_k - 273.15) == pytest.approx(k, rel=0.025)


@pytest.mark.parametrize("speed_mps", [0.2, 2.0, 10.0, 30.0])
def test_hilpert_agrees_with_churchill_bernstein(speed_mps):
    """Two independent cross-flow correlations (Incropera eqs. 7.52 and 7.54) agree within their
    accuracy: Incropera (section 7.4) warns not to expect either to be much better than 20 %, so two
    of them may differ by up to ~30 % (largest near the top of Hilpert's range, Re ~ 2e5)."""
    d_m, film_c = 0.109, 40.0
    h = forced_convection_htc_w_per_m2_k_nb(speed_mps, d_m, film_c)
    rho = air_density_kg_per_m3(film_c, 0.0)
    mu = air_viscosity_pa_s_nb(film_c)
    k = air_conductivity_w_per_m_k_nb(film_c)
    re = rho * speed_mps * d_m / mu
    pr = AIR_PRANDTL
    nu_cb = 0.3 + 0.62 * re ** 0.5 * pr ** (1 / 3) / (1 + (0.4 / pr) ** (2 / 3)) ** 0.25 * (
        1 + (re / 282000.0) ** (5 / 8)) ** (4 / 5)
    assert h == pytest.approx(nu_cb * k / d_m, rel=0.30)


def test_sky_temperature_matches_swinbank_longwave_formula():
    """Swinbank (1963) published the clear-sky downward long-wave flux as R = 5.31e-13 T^6 [W/m2];
    the sky temperature used here must radiate that flux.  1.5 %: 0.0552 is 0.0553 rounded (0.9 % in T^4)."""
    sigma = 5.670374419e-8
    for t_c in (-20.0, 0.0, 15.0, 35.0):
        t_k = t_c + 273.15
        t_sky_k = sky_temp_c_nb(t_c) + 273.15
        assert sigma * t_sky_k ** 4 == pytest.approx(5.31e-13 * t_k ** 6, rel=0.015)
        assert t_sky_k < t_k
