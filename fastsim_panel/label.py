"""EPA label fuel economy: 2-cycle adjustment, combined values, PHEV utility factor.

The label is built from two simulated tests, the city test (UDDS) and the
highway test (HWFET), plus the acceleration test:

* unadjusted ("lab") values are the simulated ones: mpgge = distance / fuel
  (33.7 kWh per gallon of gasoline equivalent), kWh/mi = battery energy /
  distance;
* adjusted values use EPA's derived 5-cycle relation
  ``adjusted_mpg = 1 / (intercept + slope / lab_mpg)`` (40 CFR 600.210; FASTSim
  ``simdrivelabel.get_label_fe``).  The default, ``"auto"``, picks the
  coefficient set as FASTSim does: 2008 for model years before 2017 (or an
  unknown year), else 2017; ``"2008"`` or ``"2017"`` force one set;
* for electricity, the same relation is applied to the energy-equivalent mpgge
  (33.7 / kWh_per_mi) but the adjustment may not lower fuel economy by more than
  30 % (FASTSim ``max_epa_adj = 0.3``), and wall energy is battery energy divided
  by the charger efficiency;
* combined = 55 % city / 45 % highway, harmonic for mpgge (a fuel-per-distance
  weighting) and arithmetic for kWh/mi;
* PHEVs: the city and highway tests are run charge-depleting from full and
  charge-sustaining from empty, and the two modes are weighted by the SAE J2841
  utility factor of the charge-depleting distance (:func:`phev_cycle_label`,
  FASTSim's algorithm, which it ported from the FASTSim Excel tool).

Coefficients and the utility-factor curve are in ``fastsim_panel/data/epa/``
(see its SOURCE.txt), read at first use.

References
----------
U.S. EPA, 40 CFR 600.210-12 and "Fuel Economy Labeling of Motor Vehicles: Revisions
to Improve Calculation of Fuel Economy Estimates", EPA420-R-06-017 (2006).
SAE J2841, "Utility Factor Definitions for Plug-In Hybrid Electric Vehicles Using
Travel Survey Data" (2010).
Brooker, A. et al., "FASTSim: A Model to Estimate Vehicle Efficiency, Cost and
Performance", SAE 2015-01-0973 (label procedure); FASTSim 2.1.5 ``simdrivelabel.py``.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import math
import re
from dataclasses import dataclass

import numpy as np

from fastsim_panel import units
from fastsim_panel._data import data_path
from fastsim_panel.vehicle import Powertrain, Vehicle

EPA_DIR = data_path("epa")

#: city share of the combined value [-]
CITY_WEIGHT = 0.55
#: largest fractional reduction the EPA adjustment may make to an electric fuel economy [-]
MAX_EPA_ADJ = 0.3
#: the charge-sustaining test of a PHEV starts this far above the minimum SOC (FASTSim / Excel)
PHEV_CS_SOC_MARGIN = 0.01
#: charge-depleting distance reported when the battery never depletes within the tests [mi]
PHEV_NO_DEPLETION_MI = 1000.0
#: speed of the PHEV regen SOC buffer's kinetic-energy reference, 60 mph [m/s]
_REGEN_BUFFER_SPEED_MPS = units.mph_to_mps(60.0)

#: accepted ``adjustment`` values
ADJUSTMENTS = ("2017", "2008", "auto")

#: the default everywhere (API, CLI, dashboard): FASTSim 2.1.5's choice by model year
DEFAULT_ADJUSTMENT = "auto"


# --------------------------------------------------------------------------------------
# coefficients and utility factor
# --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class AdjustmentCoefficients:
    """EPA derived 5-cycle coefficients: ``1 / adjusted = intercept + slope / lab`` [gal/mi, -].

    Parameters
    ----------
    name : str
        Name of the coefficient set.
    city_intercept : float
        City intercept [gal/mi].
    city_slope : float
        City slope [-].
    hwy_intercept : float
        Highway intercept [gal/mi].
    hwy_slope : float
        Highway slope [-].
    """

    name: str
    city_intercept: float
    city_slope: float
    hwy_intercept: float
    hwy_slope: float


@functools.lru_cache(maxsize=1)
def _epa_params() -> dict:
    with open(EPA_DIR / "longparams.json", encoding="utf-8") as fh:
        return json.load(fh)


def model_year(vehicle: Vehicle) -> int:
    """Model year as FASTSim 2.1.5 takes it: ``vehicle.year``, else the 4 digits the name
    starts with (``"2016 Leaf 24 kWh"`` -> 2016), else 0.

    Parameters
    ----------
    vehicle : Vehicle
        The vehicle (``year`` field and name).
    """
    if vehicle.year:
        return int(vehicle.year)
    m = re.match(r"\d{4}", str(vehicle.name))
    return int(m.group()) if m else 0


def adjustment_coefficients(adjustment: str = "2017", year: int | None = None) -> AdjustmentCoefficients:
    """Coefficients of an adjustment set.

    Parameters
    ----------
    adjustment : {"2017", "2008", "auto"}
        ``"auto"``: 2008 for ``year < 2017`` (including an unknown year, 0 or None),
        else 2017 -- FASTSim's rule (:func:`model_year`).
    year : int, optional
        Model year, for ``"auto"``.

    Raises
    ------
    ValueError
        Unknown adjustment name.
    """
    key = str(adjustment)
    if key not in ADJUSTMENTS:
        raise ValueError(f"adjustment must be one of {', '.join(ADJUSTMENTS)}, got {adjustment!r}")
    if key == "auto":
        key = "2008" if (not year or year < 2017) else "2017"
    c = _epa_params()["LD_FE_Adj_Coef"][key]
    return AdjustmentCoefficients(key, c["City Intercept"], c["City Slope"],
                                  c["Highway Intercept"], c["Highway Slope"])


def utility_factor(miles):
    """SAE J2841 fleet utility factor at a charge-depleting distance [-].

    Step interpolation: the value at the tabulated distance at or below ``miles``
    (FASTSim ``interp1d(kind="previous")``); beyond the table (1201 mi) the last
    value, 1.0.

    Parameters
    ----------
    miles : float or array
        Charge-depleting distance [mi], >= 0.
    """
    p = _epa_params()
    grid = np.asarray(p["rechgFreqMiles"], float)
    uf = np.asarray(p["ufArray"], float)
    x = np.asarray(miles, float)
    idx = np.clip(np.searchsorted(grid, x, side="right") - 1, 0, len(grid) - 1)
    out = uf[idx]
    return float(out) if out.ndim == 0 else out


# --------------------------------------------------------------------------------------
# the adjustment relations (pure)
# --------------------------------------------------------------------------------------


def adjust_mpgge(lab_mpgge: float, intercept: float, slope: float) -> float:
    """EPA-adjusted fuel economy, ``1 / (intercept + slope / lab_mpgge)`` [mpgge].

    Parameters
    ----------
    lab_mpgge : float
        Unadjusted (laboratory) fuel economy [mpgge].
    intercept : float
        Adjustment intercept [gal/mi].
    slope : float
        Adjustment slope [-].
    """
    return 1.0 / (intercept + slope / lab_mpgge)


def adjust_mpgge_capped(lab_mpgge: float, intercept: float, slope: float, max_adj: float = MAX_EPA_ADJ) -> float:
    """Adjusted fuel economy, not lower than ``(1 - max_adj) * lab_mpgge`` [mpgge] (electric / PHEV).

    Parameters
    ----------
    lab_mpgge : float
        Unadjusted (laboratory) fuel economy [mpgge].
    intercept : float
        Adjustment intercept [gal/mi].
    slope : float
        Adjustment slope [-].
    max_adj : float, default 0.3
        Largest allowed adjustment, as a fraction of the laboratory value [-].
    """
    return max(adjust_mpgge(lab_mpgge, intercept, slope), (1.0 - max_adj) * lab_mpgge)


def adjust_kwh_per_mi(lab_kwh_per_mi: float, intercept: float, slope: float, max_adj: float = MAX_EPA_ADJ) -> float:
    """Adjusted electricity consumption at the battery [kWh/mi].

    The lab consumption is expressed as energy-equivalent fuel economy
    ``33.7 / lab_kwh_per_mi`` [mpgge], adjusted with the cap of
    :func:`adjust_mpgge_capped`, and converted back.  Divide by the charger
    efficiency for energy from the wall.

    Parameters
    ----------
    lab_kwh_per_mi : float
        Unadjusted (laboratory) consumption [kWh/mi].
    intercept : float
        Adjustment intercept [gal/mi].
    slope : float
        Adjustment slope [-].
    max_adj : float, default 0.3
        Largest allowed adjustment, as a fraction of the laboratory value [-].
    """
    if lab_kwh_per_mi == 0:
        return 0.0
    mpgge = units.KWH_PER_GGE / lab_kwh_per_mi
    return units.KWH_PER_GGE / adjust_mpgge_capped(mpgge, intercept, slope, max_adj)


def combine_mpgge(city: float, hwy: float, city_weight: float = CITY_WEIGHT) -> float:
    """Combined fuel economy, fuel-weighted (harmonic) 55/45 [mpgge].

    Parameters
    ----------
    city : float
        City fuel economy [mpgge].
    hwy : float
        Highway fuel economy [mpgge].
    city_weight : float, default 0.55
        Weight of the city value [-].
    """
    return 1.0 / (city_weight / city + (1.0 - city_weight) / hwy)


def combine_kwh_per_mi(city: float, hwy: float, city_weight: float = CITY_WEIGHT) -> float:
    """Combined consumption, 55/45 [kWh/mi].

    Parameters
    ----------
    city : float
        City consumption [kWh/mi].
    hwy : float
        Highway consumption [kWh/mi].
    city_weight : float, default 0.55
        Weight of the city value [-].
    """
    return city_weight * city + (1.0 - city_weight) * hwy


# --------------------------------------------------------------------------------------
# PHEV
# --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class CycleRun:
    """What the label needs from one simulated test.

    Parameters
    ----------
    dist_mi : float
        Achieved distance [mi].
    fuel_kwh : float
        Fuel energy [kWh].
    battery_kwh : float
        Battery energy out, ``(soc_init - soc_final) * capacity`` [kWh].
    soc_init, soc_final, soc_min : float
        State of charge at start, end and lowest [-] (NaN without a battery).
    """

    dist_mi: float
    fuel_kwh: float
    battery_kwh: float
    soc_init: float = math.nan
    soc_final: float = math.nan
    soc_min: float = math.nan

    @property
    def mpgge(self) -> float:
        """Distance per gallon-equivalent of fuel [mpgge] (inf without fuel)."""
        return self.dist_mi / (self.fuel_kwh / units.KWH_PER_GGE) if self.fuel_kwh > 0 else math.inf

    @property
    def kwh_per_mi(self) -> float:
        """Battery energy per distance [kWh/mi]."""
        return self.battery_kwh / self.dist_mi if self.dist_mi > 0 else 0.0


@dataclass(frozen=True)
class PhevCycleLabel:
    """PHEV label values for one test (city or highway); see :func:`phev_cycle_label`.

    Parameters
    ----------
    lab_mpgge : float
        Unadjusted (laboratory) fuel economy, utility-factor weighted [mpgge].
    lab_kwh_per_mi : float
        Unadjusted electricity consumption at the battery, utility-factor weighted [kWh/mi].
    adj_mpgge : float
        Adjusted fuel economy, utility-factor weighted [mpgge].
    adj_kwh_per_mi : float
        Adjusted electricity consumption from the wall [kWh/mi].
    adj_ess_kwh_per_mi : float
        Adjusted electricity consumption at the battery [kWh/mi].
    adj_cd_mpgge : float
        Adjusted charge-depleting fuel economy [mpgge].
    adj_cs_mpgge : float
        Adjusted charge-sustaining fuel economy [mpgge].
    cd_miles : float
        Unadjusted charge-depleting distance [mi].
    adj_cd_miles : float
        Adjusted charge-depleting distance [mi].
    cd_cycles : float
        Number of test cycles in charge-depleting mode (fractional) [-].
    lab_uf : float
        Utility factor at the unadjusted charge-depleting distance [-].
    adj_uf : float
        Utility factor at the adjusted charge-depleting distance [-].
    """

    lab_mpgge: float
    lab_kwh_per_mi: float
    adj_mpgge: float
    adj_kwh_per_mi: float
    adj_ess_kwh_per_mi: float
    adj_cd_mpgge: float
    adj_cs_mpgge: float
    cd_miles: float
    adj_cd_miles: float
    cd_cycles: float
    lab_uf: float
    adj_uf: float


def phev_regen_soc_buffer(mass_kg: float, max_regen: float, mc_peak_eff: float, ess_kwh: float,
                          min_soc: float, max_soc: float) -> float:
    """SOC kept free for regeneration from 60 mph, at most half the usable window [-].

    Parameters
    ----------
    mass_kg : float
        Vehicle test mass [kg].
    max_regen : float
        Share of braking energy recoverable [-].
    mc_peak_eff : float
        Peak motor efficiency [-].
    ess_kwh : float
        Battery energy capacity [kWh].
    min_soc : float
        Minimum state of charge [-].
    max_soc : float
        Maximum state of charge [-].
    """
    ke_kwh = 0.5 * mass_kg * _REGEN_BUFFER_SPEED_MPS**2 / units.J_PER_KWH
    return min(ke_kwh * max_regen * mc_peak_eff / ess_kwh, (max_soc - min_soc) / 2.0)


def phev_cycle_label(cd: CycleRun, cs: CycleRun, *, ess_kwh: float, min_soc: float, max_soc: float,
                     regen_soc_buffer: float, intercept: float, slope: float, chg_eff: float) -> PhevCycleLabel:
    """Utility-factor-weighted label values of a PHEV on one test.

    The test is driven once charge-depleting from ``max_soc`` (``cd``) and once
    charge-sustaining from ``min_soc + 0.01`` (``cs``).  Battery use per mile is
    taken as constant while depleting, so the usable energy lasts
    ``n = usable_kwh / (cd.kwh_per_mi * cd.dist_mi)`` tests: ``floor(n)`` fully
    electric ones and a transition test that is the fraction ``n - floor(n)``
    electric and the rest charge-sustaining.  Each test *k* is weighted by the
    increase of the utility factor over its distance, ``UF(k d) - UF((k - 1) d)``,
    and the charge-sustaining remainder by ``1 - UF``.  The adjusted values repeat
    this with each test's energy use adjusted (:func:`adjust_mpgge_capped`,
    :func:`adjust_kwh_per_mi`) and so its distance stretched.  This is FASTSim
    2.1.5's ``get_label_fe`` (ported there from the FASTSim Excel tool), including
    its conventions: the transition test uses the charge-sustaining fuel for its
    non-electric part, a battery that never reaches the regen buffer counts as
    1000 mi of charge-depleting range.  FASTSim returns NaN for fewer than one
    all-electric test (``n < 1``); here ``n`` itself is the transition fraction.

    Parameters
    ----------
    cd, cs : CycleRun
        Charge-depleting and charge-sustaining runs of the test.
    ess_kwh : float
        Battery capacity [kWh].
    min_soc, max_soc : float
        SOC window [-].
    regen_soc_buffer : float
        From :func:`phev_regen_soc_buffer` [-].
    intercept, slope : float
        City or highway adjustment coefficients.
    chg_eff : float
        Charger efficiency [-].

    Returns
    -------
    PhevCycleLabel
    """
    kwh_gge = units.KWH_PER_GGE
    d_cd, d_cs = cd.dist_mi, cs.dist_mi
    b_cd = cd.kwh_per_mi  # battery kWh/mi while depleting
    usable_kwh = (max_soc - min_soc) * ess_kwh
    n_cd = usable_kwh / b_cd / d_cd  # number of tests to deplete the battery
    n_full = math.floor(n_cd)
    frac = n_cd - n_full if n_full >= 1 else n_cd  # FASTSim: n_cd % floor(n_cd)
    n_iter = n_full + 1  # all-electric tests + the transition test
    lab_iter_uf = np.asarray(utility_factor(np.arange(n_iter + 1) * d_cd), float)
    trans_kwh_per_mi = b_cd * frac

    cs_gal = cs.fuel_kwh / kwh_gge
    trans_gal = cs_gal * (1.0 - frac)
    trans_fuel_kwh = cs.fuel_kwh * (1.0 - frac)
    no_depletion = (max_soc - regen_soc_buffer - cs.soc_min) < 0.01

    # ---- lab (unadjusted) ----------------------------------------------------------
    uf_last = lab_iter_uf[-1]
    uf_gpm_trans = trans_gal * (lab_iter_uf[-1] - lab_iter_uf[-2]) / d_cs
    cd_miles = PHEV_NO_DEPLETION_MI if no_depletion else math.ceil(n_cd) * d_cs
    cs_mpg = d_cs / cs_gal
    lab_uf = utility_factor(cd_miles)
    cd_mpg = uf_last / uf_gpm_trans if uf_gpm_trans > 0 else math.inf
    lab_mpgge = 1.0 / (lab_uf / cd_mpg + (1.0 - lab_uf) / cs_mpg)
    iter_kwh_per_mi = np.array([b_cd] * n_full + [trans_kwh_per_mi])  # tests 1..n_iter
    lab_kwh_per_mi = float(np.sum(iter_kwh_per_mi * np.diff(lab_iter_uf)) / lab_iter_uf.max())

    # ---- adjusted -----------------------------------------------------------------
    def adj_mpg(fuel_kwh: float) -> float:
        return adjust_mpgge_capped(d_cs / (fuel_kwh / kwh_gge), intercept, slope)

    adj_trans_mpgge = adj_mpg(trans_fuel_kwh) if trans_fuel_kwh > 0 else math.inf
    adj_cs_test_mpgge = adj_mpg(cs.fuel_kwh)
    adj_iter_kwh = np.array([adjust_kwh_per_mi(k, intercept, slope) for k in iter_kwh_per_mi])
    # charge-depleting distance, stretched by the adjustment, at the end of each test
    step_mi = np.where(adj_iter_kwh > 0, iter_kwh_per_mi * d_cs / np.where(adj_iter_kwh > 0, adj_iter_kwh, 1.0), 0.0)
    adj_iter_cd_miles = np.concatenate([[0.0], np.cumsum(step_mi)])
    adj_cd_miles = PHEV_NO_DEPLETION_MI if no_depletion else float(adj_iter_cd_miles.max())
    adj_iter_uf = np.asarray(utility_factor(adj_iter_cd_miles), float)
    uf_end = adj_iter_uf[-1]
    gpm_trans = (adj_iter_uf[-1] - adj_iter_uf[-2]) / adj_trans_mpgge
    gpm_cs = (1.0 - uf_end) / adj_cs_test_mpgge
    uf_max = float(adj_iter_uf.max())
    adj_cd_mpgge = uf_max / gpm_trans if gpm_trans > 0 else math.inf
    adj_cs_mpgge = (1.0 - uf_max) / gpm_cs if gpm_cs > 0 else adj_cs_test_mpgge
    adj_uf = utility_factor(adj_cd_miles)
    adj_mpgge = 1.0 / (adj_uf / adj_cd_mpgge + (1.0 - adj_uf) / adj_cs_mpgge)
    adj_ess = float(np.sum(adj_iter_kwh * np.diff(adj_iter_uf)) / uf_max)
    return PhevCycleLabel(
        lab_mpgge=lab_mpgge, lab_kwh_per_mi=lab_kwh_per_mi, adj_mpgge=adj_mpgge,
        adj_kwh_per_mi=adj_ess / chg_eff, adj_ess_kwh_per_mi=adj_ess, adj_cd_mpgge=adj_cd_mpgge,
        adj_cs_mpgge=adj_cs_mpgge, cd_miles=cd_miles, adj_cd_miles=adj_cd_miles, cd_cycles=n_cd,
        lab_uf=lab_uf, adj_uf=adj_uf,
    )


# --------------------------------------------------------------------------------------
# the label
# --------------------------------------------------------------------------------------

#: columns of the ``label`` command, in order (LabelResult.as_dict keys start with these)
LABEL_COLUMNS = (
    "vehicle_name", "powertrain", "lab_udds_mpgge", "lab_hwy_mpgge", "lab_comb_mpgge",
    "adj_udds_mpgge", "adj_hwy_mpgge", "adj_comb_mpgge", "lab_udds_kwh_per_mi", "lab_hwy_kwh_per_mi",
    "lab_comb_kwh_per_mi", "adj_udds_kwh_per_mi", "adj_hwy_kwh_per_mi", "adj_comb_kwh_per_mi",
    "range_mi", "accel_0_60_s",
)


@dataclass(frozen=True)
class LabelResult:
    """EPA label values of one vehicle.  NaN where a value does not apply (mpgge of a BEV).

    Parameters
    ----------
    vehicle_name : str
        Name of the vehicle.
    powertrain : str
        Powertrain code (``Conv``, ``HEV``, ``PHEV``, ``BEV``).
    lab_udds_mpgge, lab_hwy_mpgge, lab_comb_mpgge : float
        Unadjusted fuel economy, city (UDDS), highway (HWFET), combined [mpgge].
    adj_udds_mpgge, adj_hwy_mpgge, adj_comb_mpgge : float
        Adjusted fuel economy, city, highway, combined [mpgge].
    lab_udds_kwh_per_mi, lab_hwy_kwh_per_mi, lab_comb_kwh_per_mi : float
        Unadjusted battery electricity consumption, city, highway, combined [kWh/mi].
    adj_udds_kwh_per_mi, adj_hwy_kwh_per_mi, adj_comb_kwh_per_mi : float
        Adjusted consumption from the wall (battery / charger efficiency), city, highway,
        combined [kWh/mi].
    range_mi : float
        BEV: usable battery energy / adjusted combined battery consumption.  PHEV:
        total range, charge-depleting plus the rest of the tank at the
        charge-sustaining combined fuel economy (FASTSim ``netRangeMiles``) [mi].
    cd_range_mi : float
        PHEV adjusted charge-depleting range (55/45 city/highway) [mi].
    uf : float
        PHEV utility factor at ``cd_range_mi`` [-].
    accel_0_60_s : float
        0-60 mph time of the acceleration test [s] (NaN if 60 mph is never reached).
    adj_cs_comb_mpgge, adj_cd_comb_mpgge : float
        PHEV adjusted combined fuel economy, charge-sustaining and charge-depleting [mpgge].
    adj_comb_ess_kwh_per_mi : float
        Adjusted combined consumption at the battery [kWh/mi].
    udds_trace_miss_mps, hwy_trace_miss_mps : float
        Largest difference between the achieved and the cycle speed on the city and highway
        tests [m/s] (the simulation's ``trace_miss_mps``).
    adjustment : str
        Coefficient set used ("2017" or "2008").
    """

    vehicle_name: str
    powertrain: str
    lab_udds_mpgge: float = math.nan
    lab_hwy_mpgge: float = math.nan
    lab_comb_mpgge: float = math.nan
    adj_udds_mpgge: float = math.nan
    adj_hwy_mpgge: float = math.nan
    adj_comb_mpgge: float = math.nan
    lab_udds_kwh_per_mi: float = math.nan
    lab_hwy_kwh_per_mi: float = math.nan
    lab_comb_kwh_per_mi: float = math.nan
    adj_udds_kwh_per_mi: float = math.nan
    adj_hwy_kwh_per_mi: float = math.nan
    adj_comb_kwh_per_mi: float = math.nan
    range_mi: float = math.nan
    accel_0_60_s: float = math.nan
    cd_range_mi: float = math.nan
    uf: float = math.nan
    adj_cs_comb_mpgge: float = math.nan
    adj_cd_comb_mpgge: float = math.nan
    adj_comb_ess_kwh_per_mi: float = math.nan
    udds_trace_miss_mps: float = math.nan
    hwy_trace_miss_mps: float = math.nan
    adjustment: str = "2017"

    def as_dict(self) -> dict:
        """All fields, the ``label`` command's columns first."""
        d = dataclasses.asdict(self)
        return {**{k: d[k] for k in LABEL_COLUMNS}, **{k: v for k, v in d.items() if k not in LABEL_COLUMNS}}


def label_from_runs(vehicle: Vehicle, runs: dict[str, CycleRun], adjustment: str = DEFAULT_ADJUSTMENT,
                    accel_0_60_s: float = math.nan, *, mass_kg: float | None = None,
                    mc_peak_eff: float | None = None) -> LabelResult:
    """The label from simulated tests (pure: no simulation here).

    Parameters
    ----------
    vehicle : Vehicle
    runs : dict
        ``"udds"`` and ``"hwy"`` :class:`CycleRun`; PHEVs also ``"udds_cs"`` and
        ``"hwy_cs"`` (charge-sustaining from ``min_soc + 0.01``), with ``"udds"`` /
        ``"hwy"`` driven from ``max_soc``.
    adjustment : {"2017", "2008", "auto"}
    accel_0_60_s : float
        From :func:`fastsim_panel.performance.accel_test` [s].
    mass_kg, mc_peak_eff : float, optional
        Test mass [kg] and motor peak efficiency [-] for the PHEV regen buffer.
    """
    coef = adjustment_coefficients(adjustment, model_year(vehicle))
    pt = vehicle.powertrain
    u, h = runs["udds"], runs["hwy"]
    common = dict(vehicle_name=vehicle.name, powertrain=pt.value, accel_0_60_s=accel_0_60_s,
                  adjustment=coef.name)
    if pt in (Powertrain.CONV, Powertrain.HEV):
        lu, lh = u.mpgge, h.mpgge
        au = adjust_mpgge(lu, coef.city_intercept, coef.city_slope)
        ah = adjust_mpgge(lh, coef.hwy_intercept, coef.hwy_slope)
        return LabelResult(**common, lab_udds_mpgge=lu, lab_hwy_mpgge=lh, lab_comb_mpgge=combine_mpgge(lu, lh),
                           adj_udds_mpgge=au, adj_hwy_mpgge=ah, adj_comb_mpgge=combine_mpgge(au, ah))
    if pt == Powertrain.BEV:
        lu, lh = u.kwh_per_mi, h.kwh_per_mi
        eu = adjust_kwh_per_mi(lu, coef.city_intercept, coef.city_slope)
        eh = adjust_kwh_per_mi(lh, coef.hwy_intercept, coef.hwy_slope)
        ess_comb = combine_kwh_per_mi(eu, eh)
        return LabelResult(
            **common, lab_udds_kwh_per_mi=lu, lab_hwy_kwh_per_mi=lh, lab_comb_kwh_per_mi=combine_kwh_per_mi(lu, lh),
            adj_udds_kwh_per_mi=eu / vehicle.chg_eff, adj_hwy_kwh_per_mi=eh / vehicle.chg_eff,
            adj_comb_kwh_per_mi=ess_comb / vehicle.chg_eff, adj_comb_ess_kwh_per_mi=ess_comb,
            range_mi=vehicle.ess_max_energy_kwh / ess_comb,
        )
    # PHEV
    if mass_kg is None or mc_peak_eff is None:
        from fastsim_panel.engine import components as comp

        mass_kg = comp.vehicle_mass_kg(vehicle) if mass_kg is None else mass_kg
        mc_peak_eff = float(np.max(comp.mc_eff_map(vehicle)[1])) if mc_peak_eff is None else mc_peak_eff
    buf = phev_regen_soc_buffer(mass_kg, vehicle.max_regen, mc_peak_eff, vehicle.ess_max_energy_kwh,
                                vehicle.min_soc, vehicle.max_soc)
    kw = dict(ess_kwh=vehicle.ess_max_energy_kwh, min_soc=vehicle.min_soc, max_soc=vehicle.max_soc,
              regen_soc_buffer=buf, chg_eff=vehicle.chg_eff)
    pu = phev_cycle_label(u, runs["udds_cs"], intercept=coef.city_intercept, slope=coef.city_slope, **kw)
    ph = phev_cycle_label(h, runs["hwy_cs"], intercept=coef.hwy_intercept, slope=coef.hwy_slope, **kw)
    cd_comb = combine_mpgge(pu.adj_cd_mpgge, ph.adj_cd_mpgge)
    cs_comb = combine_mpgge(pu.adj_cs_mpgge, ph.adj_cs_mpgge)
    cd_mi = combine_kwh_per_mi(pu.adj_cd_miles, ph.adj_cd_miles)  # 55/45 of distances
    fuel_gal = vehicle.fs_energy_kwh / units.KWH_PER_GGE
    return LabelResult(
        **common,
        lab_udds_mpgge=pu.lab_mpgge, lab_hwy_mpgge=ph.lab_mpgge, lab_comb_mpgge=combine_mpgge(pu.lab_mpgge, ph.lab_mpgge),
        adj_udds_mpgge=pu.adj_mpgge, adj_hwy_mpgge=ph.adj_mpgge, adj_comb_mpgge=combine_mpgge(pu.adj_mpgge, ph.adj_mpgge),
        lab_udds_kwh_per_mi=pu.lab_kwh_per_mi, lab_hwy_kwh_per_mi=ph.lab_kwh_per_mi,
        lab_comb_kwh_per_mi=combine_kwh_per_mi(pu.lab_kwh_per_mi, ph.lab_kwh_per_mi),
        adj_udds_kwh_per_mi=pu.adj_kwh_per_mi, adj_hwy_kwh_per_mi=ph.adj_kwh_per_mi,
        adj_comb_kwh_per_mi=combine_kwh_per_mi(pu.adj_kwh_per_mi, ph.adj_kwh_per_mi),
        adj_comb_ess_kwh_per_mi=combine_kwh_per_mi(pu.adj_ess_kwh_per_mi, ph.adj_ess_kwh_per_mi),
        adj_cd_comb_mpgge=cd_comb, adj_cs_comb_mpgge=cs_comb, cd_range_mi=cd_mi, uf=utility_factor(cd_mi),
        range_mi=(fuel_gal - cd_mi / cd_comb) * cs_comb + cd_mi,
    )


def _cycle_run(res) -> CycleRun:
    s = res.summary
    soc = getattr(res, "soc", None)
    soc_min = float(np.min(soc)) if soc is not None and len(soc) else math.nan

    def nan_if_none(x):
        return math.nan if x is None else float(x)

    return CycleRun(dist_mi=float(s["dist_mi"]), fuel_kwh=float(s["fuel_kwh"]), battery_kwh=float(s["battery_kwh"]),
                    soc_init=nan_if_none(s.get("soc_init")), soc_final=nan_if_none(s.get("soc_final")),
                    soc_min=soc_min)


def _run_plan(vehicle: Vehicle, udds, hwy, accel_cyc) -> list[tuple[str, object, float | None]]:
    """(key, cycle, initial SOC) of every run the label of ``vehicle`` needs (FASTSim get_label_fe)."""
    from fastsim_panel.performance import accel_init_soc

    if vehicle.powertrain == Powertrain.PHEV:
        cs_soc = vehicle.min_soc + PHEV_CS_SOC_MARGIN
        plan = [("udds", udds, vehicle.max_soc), ("udds_cs", udds, cs_soc),
                ("hwy", hwy, vehicle.max_soc), ("hwy_cs", hwy, cs_soc)]
    else:
        plan = [("udds", udds, None), ("hwy", hwy, None)]
    if accel_cyc is not None:
        plan.append(("accel", accel_cyc, accel_init_soc(vehicle)))
    return plan


def label_many(vehicles, adjustment: str = DEFAULT_ADJUSTMENT, *, accel: bool = True) -> list[LabelResult]:
    """EPA label of many vehicles, all their test runs in one parallel engine call.

    Same results as :func:`label_fe` for each vehicle (same runs, same kernel).

    Parameters
    ----------
    vehicles : sequence of Vehicle
    adjustment : {"auto", "2017", "2008"}, default "auto"
        EPA coefficient set; ``"auto"`` = FASTSim's choice by model year.
    accel : bool, default True
        Include the acceleration test.

    Returns
    -------
    list of LabelResult
        In the order of ``vehicles``.

    Raises
    ------
    InputError
        A vehicle that cannot be simulated (all such problems at once).
    """
    from fastsim_panel.cycle import accel_cycle, load_cycle
    from fastsim_panel.engine import simulate_many
    from fastsim_panel.performance import accel_from_result

    adjustment_coefficients(adjustment)  # fail early on a bad name
    vehicles = list(vehicles)
    udds, hwy = load_cycle("udds"), load_cycle("hwfet")
    accel_cyc = accel_cycle() if accel else None
    plans = [_run_plan(v, udds, hwy, accel_cyc) for v in vehicles]
    flat = [(v, cyc, soc) for v, plan in zip(vehicles, plans, strict=True) for _, cyc, soc in plan]
    if not flat:
        return []
    results = simulate_many([f[0] for f in flat], [f[1] for f in flat], pairwise=True,
                            init_soc=[f[2] for f in flat], traces=True)
    out, k = [], 0
    for veh, plan in zip(vehicles, plans, strict=True):
        res = {key: results[k + n] for n, (key, _, _) in enumerate(plan)}
        k += len(plan)
        t060 = accel_from_result(veh, res.pop("accel")).accel_0_60_s if accel else math.nan
        lab = label_from_runs(veh, {key: _cycle_run(r) for key, r in res.items()}, adjustment, t060)
        out.append(dataclasses.replace(lab, udds_trace_miss_mps=float(res["udds"].summary["trace_miss_mps"]),
                                       hwy_trace_miss_mps=float(res["hwy"].summary["trace_miss_mps"])))
    return out


def label_fe(vehicle: Vehicle, adjustment: str = DEFAULT_ADJUSTMENT, *, accel: bool = True) -> LabelResult:
    """EPA label fuel economy of a vehicle, simulating UDDS, HWFET and the acceleration test.

    Parameters
    ----------
    vehicle : Vehicle
    adjustment : {"auto", "2017", "2008"}, default "auto"
        EPA coefficient set; ``"auto"`` = FASTSim's choice by model year (2008 before
        model year 2017).
    accel : bool, default True
        Run the acceleration test (as :func:`fastsim_panel.performance.accel_test`).

    Returns
    -------
    LabelResult

    Notes
    -----
    Runs as FASTSim 2.1.5 ``get_label_fe``: conventional vehicles at their
    engine's conditions; HEVs charge-balanced (the engine's SOC iteration); BEVs
    from ``max_soc``; PHEVs from ``max_soc`` and from ``min_soc + 0.01``.  The
    transition test FASTSim also simulates is not run here: its results are not
    used by the label.
    """
    return label_many([vehicle], adjustment, accel=accel)[0]


# --------------------------------------------------------------------------- label vs sticker

#: EPA coefficients of a comparison with the stickers: by model year, as the stickers were
VALIDATION_ADJUSTMENT = DEFAULT_ADJUSTMENT

#: columns of :func:`validation_row`
VALIDATION_COLUMNS = (
    "vehicle_name", "powertrain", "metric", "model_fe", "epa_fe", "fe_err_pct",
    "model_accel_0_60_s", "epa_accel_0_60_s", "accel_err_pct",
)


def _err_pct(model: float | None, epa: float | None) -> float:
    if model is None or epa is None or not (math.isfinite(model) and math.isfinite(epa)) or epa == 0:
        return math.nan
    return 100.0 * (model / epa - 1.0)


def _nan(x) -> float:
    return math.nan if x is None else float(x)


def validation_row(vehicle: Vehicle, label: LabelResult) -> dict:
    """Modelled label values of ``vehicle`` next to its published (sticker) values.

    One fuel-economy quantity per vehicle, the one its sticker states: adjusted combined
    kWh/mi from the wall for a BEV, the charge-sustaining (gasoline-only) combined mpgge for
    a PHEV (FASTSim's ``val_comb_mpgge`` of a PHEV is its gasoline sticker value), the
    adjusted combined mpgge otherwise; and the 0-60 mph time.  The ``validate`` command and
    the dashboard's Validation page both use this row, so they count the same vehicles.

    Parameters
    ----------
    vehicle : Vehicle
        With its published values in ``vehicle.validation``.
    label : LabelResult
        Its label, e.g. :func:`label_fe` with :data:`VALIDATION_ADJUSTMENT`.

    Returns
    -------
    dict
        Keys :data:`VALIDATION_COLUMNS`: ``metric`` (``comb_mpgge``, ``cs_comb_mpgge`` or
        ``comb_kwh_per_mi``), ``model_fe`` / ``epa_fe`` [mpgge or kWh/mi], ``fe_err_pct`` =
        100 (model / published - 1) [%], ``model_accel_0_60_s`` / ``epa_accel_0_60_s`` [s],
        ``accel_err_pct`` [%]; NaN where a value is missing.
    """
    val = vehicle.validation
    if vehicle.powertrain == Powertrain.BEV:
        metric, model, epa = "comb_kwh_per_mi", label.adj_comb_kwh_per_mi, val.comb_kwh_per_mi
    elif vehicle.powertrain == Powertrain.PHEV:
        metric, model, epa = "cs_comb_mpgge", label.adj_cs_comb_mpgge, val.comb_mpgge
    else:
        metric, model, epa = "comb_mpgge", label.adj_comb_mpgge, val.comb_mpgge
    return {
        "vehicle_name": vehicle.name, "powertrain": vehicle.powertrain.value, "metric": metric,
        "model_fe": _nan(model), "epa_fe": _nan(epa), "fe_err_pct": _err_pct(model, epa),
        "model_accel_0_60_s": _nan(label.accel_0_60_s), "epa_accel_0_60_s": _nan(val.accel_0_60_s),
        "accel_err_pct": _err_pct(label.accel_0_60_s, val.accel_0_60_s),
    }


def within_shares(errors_pct) -> tuple[int, float, float]:
    """(number compared, share within 5 %, share within 10 %) of the finite errors [%].

    The bands of the FASTSim Validation Report (Gonder et al. 2021, section 3.2); NaN
    shares when no error is finite.

    Parameters
    ----------
    errors_pct : array_like
        Relative errors [%]; non-finite values are ignored.
    """
    e = [abs(x) for x in errors_pct if x is not None and math.isfinite(x)]
    if not e:
        return 0, math.nan, math.nan
    return len(e), sum(x <= 5 for x in e) / len(e), sum(x <= 10 for x in e) / len(e)


__all__ = [
    "VALIDATION_ADJUSTMENT", "VALIDATION_COLUMNS", "validation_row", "within_shares",
    "ADJUSTMENTS", "AdjustmentCoefficients", "CycleRun", "LABEL_COLUMNS", "LabelResult", "PhevCycleLabel",
    "adjust_kwh_per_mi", "adjust_mpgge", "adjust_mpgge_capped", "adjustment_coefficients", "combine_kwh_per_mi",
    "combine_mpgge", "label_fe", "label_from_runs", "label_many", "model_year", "phev_cycle_label", "phev_regen_soc_buffer", "utility_factor",
]
