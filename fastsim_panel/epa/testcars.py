"""EPA's Test Car List: reading it and building one base Vehicle per tested configuration.

:func:`read_test_cars` reads the list and renames its columns (:data:`VARIABLE_MAP`);
:func:`build_fleet` makes one :class:`~fastsim_panel.vehicle.Vehicle` per tested
configuration from the few public fields the list has -- road-load target coefficients
A/B/C (:func:`road_load_to_drag_rr`), equivalent test weight (ETW), rated power, fuel,
transmission and drive -- with documented defaults for everything else, as the FASTSim
Validation Report (section 4.2.2) builds its ~700 "partially vetted" vehicles.  The
measured fuel economy of every usable test is kept beside each vehicle (harmonic mean of
repeats); configurations that cannot make a vehicle are listed with the reason.
:func:`write_fleet_workbook` / :func:`read_fleet_workbook` store a fleet as a vehicle
workbook plus the measured values.

References
----------
Gonder, J. et al., "FASTSim Validation Report", NREL/TP-5400-81097, 2021 (section 4.2.2).
U.S. EPA, "Data on Cars used for Testing Fuel Economy" (Test Car List), model year 2022.
"""

from __future__ import annotations

import enum
import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Iterable, Sequence

import numpy as np

from fastsim_panel import units
from fastsim_panel._io import check_output_path
from fastsim_panel.epa.family import family_of, nameplate_key, split_of_family
from fastsim_panel.errors import InputError, Problem
from fastsim_panel.vehicle import FcType, Powertrain, Vehicle

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd

#: The bundled copy of EPA's 2022 test-car list (a subset; see its SOURCE.txt).
BUNDLED_TEST_CARS = Path(__file__).resolve().parents[1] / "data" / "epa_test_cars" / "22-tstcar.csv"


#: Power of one rated (mechanical) horsepower [kW] (550 ft*lbf/s, NIST SP 811).
KW_PER_HP = 0.745699872
#: Energy of a gallon of certification diesel [kWh] (128,488 Btu/gal lower heating value,
#: U.S. DOE Alternative Fuels Data Center, "Fuel Properties Comparison").  Diesel fuel
#: economy in the list is per gallon of diesel; the model reports per gallon of gasoline
#: equivalent (:data:`fastsim_panel.units.KWH_PER_GGE`).
KWH_PER_GAL_DIESEL = 128488.0 * units.J_PER_BTU / units.J_PER_KWH


#: Frontal area used to split the fitted drag area C_d*A [m2] into C_d (only the product
#: enters the road load).  Typical of the FASTSim 2016 vehicle database: passenger cars
#: 2.5-2.7 m2, SUVs / pickups 3.0-3.6 m2.
FRONTAL_AREA_M2_BY_CLASS = {"Car": 2.5, "Truck": 3.0, "Both": 3.0}
#: Speed range of the road-load least-squares fit [mph]: the coast-down range EPA's
#: A/B/C describe (SAE J2263 coasts from ~80 mph).
FIT_SPEED_MAX_MPH = 80.0

#: HEV defaults.  The list's rated power of the 2022 Toyota / Ford / Hyundai hybrids is the
#: engine's (Prius 96 hp, Camry Hybrid 176 hp), so the engine gets it all; the motor and the
#: battery are not in the list and take values typical of the FASTSim database HEVs
#: (2016 Prius Two: 71 kW engine, 53 kW motor, 0.75 kWh; motor/engine 0.67-0.75).
HEV_FC_FRAC_OF_RATED = 1.0
HEV_MC_FRAC_OF_FC = 0.7
HEV_ESS_KWH = 1.0

#: Plug-in hybrid defaults.  The list's rated power of the 2022 plug-in hybrids is the
#: engine's (Prius Prime 96 hp, BMW 330e 181 hp, Volvo T8 312 hp, Escape PHEV 162 hp), so
#: the engine gets it all.  Motor and battery are not in the list, and the list's
#: charge-depleting tests of plug-in hybrids carry no value (RND_ADJ_FE, CO2 and the bags
#: are blank on all 55 gasoline ``CD`` rows), so the battery cannot be sized from them
#: either: motor = 0.75 x engine (FASTSim database 2017 Prius Prime: 53 / 71 kW), battery
#: 12 kWh (the middle of the 8.8-18.8 kWh of the FASTSim database PHEVs) in FASTSim's PHEV
#: window 0.15-0.9 (2016 Volt, 2017 Prius Prime).  On the charge-sustaining tests compared
#: here the battery capacity matters only through the charge swing between bags.
PHEV_MC_FRAC_OF_FC = 0.75
PHEV_ESS_KWH = 12.0
PHEV_MIN_SOC = 0.15
PHEV_MAX_SOC = 0.9

#: Fuel-cell vehicle defaults (FASTSim models a fuel-cell vehicle as a hybrid with the H2FC
#: map, e.g. its database "Toyota Mirai": fuel cell 114 kW, motor 113 kW, battery 1.6 kWh,
#: SOC 0.4-0.8, fuel cell forced on above 30 mph or 100 kW).  Fuel cell and motor = rated
#: power; a rated power below :data:`FCEV_MIN_RATED_HP` (the list gives the 2022 Mirai 1 hp)
#: is replaced by :data:`FCEV_FALLBACK_KW` (the FASTSim database Mirai's fuel cell).
FCEV_ESS_KWH = 1.6
FCEV_MIN_RATED_HP = 60.0
FCEV_FALLBACK_KW = 114.0
#: Lower heating value of hydrogen [kWh/kg] (120 MJ/kg, U.S. DOE Alternative Fuels Data
#: Center, "Fuel Properties Comparison").  The list's hydrogen "MPG" is miles per kg.
KWH_PER_KG_H2 = 120.0e6 / units.J_PER_KWH
#: Label of fuel-cell configurations in the ``powertrain`` column (their Vehicle is a
#: :attr:`~fastsim_panel.vehicle.Powertrain.HEV` with the H2FC map, as FASTSim builds one).
FCEV = "FCEV"

#: Fraction of the weight on the driven axle(s) by drive code.  FASTSim's traction limit
#: ``mu f g / (1 + h mu / L)`` is written for front drive (weight moves off the driven axle
#: under acceleration).  Front drive: FASTSim's 0.61.  Rear drive (and part-time 4WD, driven
#: on the rear axle on the dyno): ~50 % static rear load, on which weight moves *onto* the
#: driven axle, ``0.5 / (1 - h mu / L)``, expressed in FASTSim's formula as
#: ``0.5 (1 + h mu / L) / (1 - h mu / L)`` = 0.67 with the default h = 0.53 m, mu = 0.7,
#: L = 2.6 m.  All-wheel and 4-wheel drive: every wheel driven, 1.0.
_DRIVE_AXLE_FRAC = {"F": 0.61, "R": 0.67, "P": 0.67, "A": 1.0, "4": 1.0}


#: EPA column name -> internal name (renamed at the boundary; pvlib's VARIABLE_MAP idea).
VARIABLE_MAP: dict[str, str] = {
    "Model Year": "year",
    "Represented Test Veh Make": "make",
    "Represented Test Veh Model": "model",
    "Test Vehicle ID": "test_vehicle_id",
    "Test Veh Configuration #": "config",
    "Test Veh Displacement (L)": "displacement_l",
    "Vehicle Type": "vehicle_class",
    "Rated Horsepower": "rated_hp",
    "# of Cylinders and Rotors": "cylinders",
    "Tested Transmission Type Code": "trans_code",
    "Tested Transmission Type": "trans_type",
    "# of Gears": "gears",
    "Drive System Code": "drive_code",
    "Drive System Description": "drive",
    "Equivalent Test Weight (lbs.)": "etw_lb",
    "Test Number": "test_number",
    "Test Procedure Description": "procedure_desc",
    "Test Fuel Type Description": "fuel",
    "Test Category": "category",
    "RND_ADJ_FE": "fe_mpg",
    "FE_UNIT": "fe_unit",
    "FE Bag 1": "fe_bag1_mpg",
    "FE Bag 2": "fe_bag2_mpg",
    "FE Bag 3": "fe_bag3_mpg",
    "Target Coef A (lbf)": "a_lbf",
    "Target Coef B (lbf/mph)": "b_lbf_per_mph",
    "Target Coef C (lbf/mph**2)": "c_lbf_per_mph2",
    "Analytically Derived FE?": "adfe",
    "ADFE Test Number": "adfe_test_number",
    "ADFE Total Road Load HP": "adfe_road_load_hp",
    "ADFE Equiv. Test Weight (lbs.)": "adfe_etw_lb",
    "ADFE N/V Ratio": "adfe_n_v_ratio",
    "DT-Inertia Work Ratio Rating": "dt_iwr_pct",
    "DT-Absolute Speed Change Ratg": "dt_ascr_pct",
    "DT-Energy Economy Rating": "dt_eer_pct",
}
#: Columns an older list may lack (then: no analytically derived tests, no drive-quality ratings).
_OPTIONAL_COLUMNS = ("# of Cylinders and Rotors", "FE_UNIT", "Analytically Derived FE?", "ADFE Test Number",
                     "ADFE Total Road Load HP", "ADFE Equiv. Test Weight (lbs.)", "ADFE N/V Ratio",
                     "DT-Inertia Work Ratio Rating", "DT-Absolute Speed Change Ratg", "DT-Energy Economy Rating")
_REQUIRED = [c for c in VARIABLE_MAP if c not in _OPTIONAL_COLUMNS]
#: The list's code of a missing SAE J2951 drive-quality rating [%].
DT_MISSING_PCT = 99.99
#: Largest ``abs(EER)`` [%] taken as a rating; beyond it a value is a data error (the 2022 list has
#: p1-p99 of about -3 .. +3 %, and single values of -17.8 % and 99 %) and the test is not corrected.
EER_PLAUSIBLE_PCT = 10.0
#: Marginal efficiency from fuel (or wall / hydrogen) energy to positive tractive energy at the
#: wheels, by the measured energy's kind: the slope of a Willans line (fuel power = intercept +
#: wheel power / efficiency; an SI engine's indicated efficiency ~0.38-0.40, Heywood, "Internal
#: Combustion Engine Fundamentals", 1988, ch. 15, times ~0.9 driveline: 0.36), a fuel-cell
#: system at part load ~0.55 x 0.9, and from the wall charger 0.9 x battery, inverter, motor and
#: driveline ~0.9 x 0.9 x 0.9 (the intercept -- idle, accessories, friction at zero load -- does
#: not scale with the tractive energy).
MARGINAL_WHEEL_EFF = {"gasoline": 0.36, "diesel": 0.36, "hydrogen": 0.5, "electricity": 0.73}


class Procedure(enum.IntEnum):
    """Test procedures validated (the list's ``Test Category``; COLD_FTP = its "Cold CO" FTP)."""

    FTP = 0
    HWFET = 1
    US06 = 2
    COLD_FTP = 3
    SC03 = 4
    CD_UDDS = 5
    CD_HWY = 6


#: Test Category -> procedure of the warm tests (SC03, charge-depleting and 20 degF tests: see
#: :func:`build_fleet`).
_CATEGORY = {"FTP": Procedure.FTP, "HWY": Procedure.HWFET, "US06": Procedure.US06}
_FUEL_GASOLINE = ("Tier 2 Cert Gasoline", "Tier 3 E10 Premium Gasoline (9 RVP @Low Alt.)",
                  "Cold CO Regular (Tier 2)", "Cold CO Premium (Tier 2)",
                  "Cold CO E10 Premium Gasoline (Tier 3)")
_FUEL_DIESEL = ("Federal Cert Diesel 7-15 PPM Sulfur", "Cold CO Diesel 7-15 ppm Sulfur")


_HYBRID_RX = re.compile(r"(\bhybrid\b|\bhev\b|\bfhev\b|\bprius\b|^ioniq$|^niro$|\binsight\b|\bvenza\b|\bsienna\b|\b\d{3}h\b)", re.I)
_PLUGIN_RX = re.compile(r"(\bphev\b|\bprime\b|e-hybrid|plug-in|\bphv\b|\b\d{3}h\+)", re.I)
#: Sanity range of a test's fuel economy [mpg]; values outside are data errors (999, 0).
_FE_RANGE_MPG = (3.0, 150.0)


def read_test_cars(path: str | Path | None = None) -> "pd.DataFrame":
    """Read an EPA test-car list CSV and rename its columns to internal names.

    Parameters
    ----------
    path : str or Path, optional
        The CSV (EPA's ``YY-tstcar.csv`` layout, UTF-8 with or without BOM, or latin-1).
        ``None`` = the bundled 2022 list.

    Returns
    -------
    pandas.DataFrame
        One row per test, columns named as :data:`VARIABLE_MAP`'s values plus ``csv_row``
        (1-based line number in the file, header = line 1).

    Raises
    ------
    InputError
        Unreadable file, missing columns or non-numeric values in numeric columns.
    """
    import pandas as pd

    path = Path(path) if path is not None else BUNDLED_TEST_CARS
    if not path.exists():
        raise InputError(Problem("file not found", file=str(path)))
    try:
        try:
            df = pd.read_csv(path, encoding="utf-8-sig", dtype=str, keep_default_na=False)
        except UnicodeDecodeError:
            df = pd.read_csv(path, encoding="latin-1", dtype=str, keep_default_na=False)
    except (pd.errors.ParserError, pd.errors.EmptyDataError, OSError) as exc:
        raise InputError(Problem(f"cannot read as CSV: {exc}", file=str(path))) from None
    df.columns = [c.strip() for c in df.columns]
    missing = [c for c in _REQUIRED if c not in df.columns]
    if missing:
        raise InputError([
            Problem("required column missing (EPA test-car list layout)", file=str(path), column=c)
            for c in missing
        ])
    df = df[[c for c in VARIABLE_MAP if c in df.columns]].rename(columns=VARIABLE_MAP)
    df["csv_row"] = np.arange(2, len(df) + 2)
    problems: list[Problem] = []
    numeric = ["year", "config", "rated_hp", "gears", "etw_lb", "fe_mpg", "fe_bag1_mpg",
               "fe_bag2_mpg", "fe_bag3_mpg", "a_lbf", "b_lbf_per_mph", "c_lbf_per_mph2",
               "displacement_l", "cylinders", "adfe_road_load_hp", "adfe_etw_lb", "adfe_n_v_ratio",
               "dt_iwr_pct", "dt_ascr_pct", "dt_eer_pct"]
    inverse = {v: k for k, v in VARIABLE_MAP.items()}
    for col in numeric:
        if col not in df.columns:
            continue
        raw = df[col].str.strip()
        num = pd.to_numeric(raw, errors="coerce")
        bad = num.isna() & (raw != "")
        for idx in np.flatnonzero(bad.to_numpy())[:5]:
            problems.append(Problem(f"not a number: {raw.iloc[idx]!r}", file=str(path),
                                    column=inverse[col], row=int(df["csv_row"].iloc[idx])))
        if bad.sum() > 5:
            problems.append(Problem(f"... and {int(bad.sum()) - 5} more non-numeric values",
                                    file=str(path), column=inverse[col]))
        df[col] = num
    if problems:
        raise InputError(problems)
    if df.empty:
        raise InputError(Problem("no test rows", file=str(path)))
    for col in ("make", "model", "test_vehicle_id", "vehicle_class", "trans_code", "trans_type",
                "drive_code", "drive", "procedure_desc", "fuel", "category", "test_number"):
        df[col] = df[col].str.strip()
    for col in ("dt_iwr_pct", "dt_ascr_pct", "dt_eer_pct"):
        if col not in df.columns:
            df[col] = math.nan
        df.loc[np.isclose(df[col].astype(float), DT_MISSING_PCT), col] = math.nan
    flag = df["adfe"].str.strip().str.lower() if "adfe" in df.columns else pd.Series("", index=df.index)
    bad = ~flag.isin(["yes", "no", ""])
    if bad.any():
        idx = int(np.flatnonzero(bad.to_numpy())[0])
        raise InputError(Problem(f"expected Yes or No, got {df['adfe'].iloc[idx]!r}", file=str(path),
                                 column="Analytically Derived FE?", row=int(df["csv_row"].iloc[idx])))
    df["adfe"] = flag == "yes"
    if "adfe_test_number" not in df.columns:
        df["adfe_test_number"] = ""
    return df


def _schedule_road_load_steps(cycle, a_lbf: float, b_lbf_per_mph: float, c_lbf_per_mph2: float):
    """Per step of a schedule: length [s], mid-step speed [m/s], acceleration [m/s2] and the
    coast-down polynomial's road load ``A + B v + C v^2`` at the mid-step speed [N]."""
    t = np.asarray(cycle.time_s, float)
    v = np.asarray(cycle.speed_mps, float)
    dt = np.diff(t)
    v_mid = 0.5 * (v[1:] + v[:-1])
    acc = np.diff(v) / dt
    mph = v_mid / units.MPS_PER_MPH
    road_n = (a_lbf + b_lbf_per_mph * mph + c_lbf_per_mph2 * mph ** 2) * units.N_PER_LBF
    return dt, v_mid, acc, road_n


def schedule_tractive_energy_kwh_per_mi(cycle, a_lbf: float, b_lbf_per_mph: float, c_lbf_per_mph2: float,
                                        etw_lb: float) -> float:
    """Positive tractive energy per distance of a speed schedule: SAE J2951's cycle energy (road
    load A + B v + C v^2 plus inertia force ETW a, integrated where the sum is positive) over the
    schedule's distance.

    Parameters
    ----------
    cycle : Cycle
        The schedule (:func:`fastsim_panel.cycle.load_cycle`).
    a_lbf, b_lbf_per_mph, c_lbf_per_mph2 : float
        Target road-load coefficients [lbf, lbf/mph, lbf/mph^2].
    etw_lb : float
        Equivalent test weight (the dynamometer's inertia) [lb].

    Returns
    -------
    float
        Cycle energy per mile [kWh/mi].

    References
    ----------
    SAE J2951, "Drive Quality Evaluation for Chassis Dynamometer Testing", 2014 (cycle energy).
    """
    dt, v_mid, acc, road_n = _schedule_road_load_steps(cycle, a_lbf, b_lbf_per_mph, c_lbf_per_mph2)
    force_n = road_n + etw_lb * units.KG_PER_LB * acc
    dist_m = v_mid * dt
    energy_j = float(np.sum(np.maximum(force_n, 0.0) * dist_m))
    return energy_j / units.J_PER_KWH / (float(dist_m.sum()) / units.M_PER_MI)


def tractive_share(cycle_energy_kwh_per_mi: float, fe_mpgge: float, energy_kind: str = "gasoline") -> float:
    """Share of a test's measured energy that scales with the tractive energy.

    ``share = CE / (eta_marginal E)``, with ``E`` the measured energy per mile (33.7 kWh per
    gallon-equivalent over the fuel economy) and ``eta_marginal`` = :data:`MARGINAL_WHEEL_EFF`:
    the Willans-line part of the fuel; the intercept (idle, accessories, friction at zero load)
    is time-, not energy-proportional.  Clipped to [0, 1].

    Parameters
    ----------
    cycle_energy_kwh_per_mi : float
        :func:`schedule_tractive_energy_kwh_per_mi` of the test's schedule [kWh/mi].
    fe_mpgge : float
        Measured fuel economy [mi per gallon of gasoline equivalent, 33.7 kWh].
    energy_kind : str
        ``gasoline``, ``diesel``, ``hydrogen`` or ``electricity``.

    Returns
    -------
    float
        Tractive share [-].
    """
    energy_kwh_per_mi = units.KWH_PER_GGE / fe_mpgge
    return float(min(max(cycle_energy_kwh_per_mi / (MARGINAL_WHEEL_EFF[energy_kind] * energy_kwh_per_mi), 0.0), 1.0))


def eer_corrected_fe(fe: float, eer_pct: float, share: float) -> float:
    """Schedule-equivalent fuel economy of a test from its SAE J2951 Energy Economy Rating.

    J2951: ``EER = [1 - (D_driven / CE_driven) / (D_target / CE_target)] x 100``, so the driven
    trace needed ``1 / (1 - EER/100)`` times the schedule's tractive energy per mile.  Only the
    tractive ``share`` of the measured fuel per mile scales with it: the schedule's consumption
    is ``FC (1 - share + share (1 - EER/100))`` = ``FC (1 - share EER/100)``, i.e.
    ``FE_schedule = FE / (1 - share EER/100)``.  EER > 0 (driven less economically than the
    schedule) raises the value; a missing or implausible rating (NaN, ``abs(EER)`` >
    :data:`EER_PLAUSIBLE_PCT`) leaves it unchanged.

    Parameters
    ----------
    fe : float
        Measured fuel economy [any distance per energy unit].
    eer_pct : float
        Energy Economy Rating of the test [%].
    share : float
        :func:`tractive_share` [-].

    Returns
    -------
    float
        Fuel economy the test would have given on the schedule [the unit of ``fe``].

    References
    ----------
    SAE J2951, "Drive Quality Evaluation for Chassis Dynamometer Testing", 2014.
    """
    if not (eer_pct is not None and math.isfinite(eer_pct) and abs(eer_pct) <= EER_PLAUSIBLE_PCT):
        return fe
    return fe / (1.0 - share * eer_pct / 100.0)


def road_load_to_drag_rr(
    a_lbf: float,
    b_lbf_per_mph: float,
    c_lbf_per_mph2: float,
    mass_kg: float,
    frontal_area_m2: float,
    air_density_kg_per_m3: float = units.AIR_DENSITY_KG_PER_M3,
    speed_max_mph: float = FIT_SPEED_MAX_MPH,
) -> tuple[float, float]:
    """Drag and rolling-resistance coefficients from coast-down coefficients A, B, C.

    FASTSim's road load has no linear term: ``F(v) = C_rr m g + 1/2 rho C_d A v^2``.  The
    coast-down polynomial ``F(v) = A + B v + C v^2`` is projected onto that form by least
    squares with uniform weight over ``0 <= v <= speed_max_mph`` (closed form, normal
    equations of the basis {1, v^2}).  FASTSim 2's ``abc_to_drag_coeffs`` reaches a similar
    fit by simulating a coast-down and minimising the force error over time.

    Parameters
    ----------
    a_lbf, b_lbf_per_mph, c_lbf_per_mph2 : float
        Target coefficients [lbf], [lbf/mph], [lbf/mph^2].
    mass_kg : float
        Test mass [kg] (equivalent test weight).
    frontal_area_m2 : float
        Frontal area [m2] used to split C_d*A.
    air_density_kg_per_m3 : float
        Air density [kg/m3] of the model (FASTSim's 1.2).
    speed_max_mph : float
        Upper end of the fit [mph].

    Returns
    -------
    drag_coef, rr_coef : float
        Aerodynamic drag coefficient [-] and rolling-resistance coefficient [-].
    """
    vmax = units.mph_to_mps(speed_max_mph)
    a_n = a_lbf * units.N_PER_LBF
    b_n_per_mps = b_lbf_per_mph * units.N_PER_LBF / units.MPS_PER_MPH
    c_n_per_mps2 = c_lbf_per_mph2 * units.N_PER_LBF / units.MPS_PER_MPH**2
    # Moments of v over [0, vmax] with uniform weight: E[v^k] = vmax^k / (k + 1).
    m = [vmax**k / (k + 1.0) for k in range(5)]
    # Fit F ~ alpha + gamma v^2: normal equations [[1, m2], [m2, m4]] [alpha, gamma] = [E F, E F v^2].
    ef = a_n + b_n_per_mps * m[1] + c_n_per_mps2 * m[2]
    efv2 = a_n * m[2] + b_n_per_mps * m[3] + c_n_per_mps2 * m[4]
    det = m[4] - m[2] ** 2
    alpha = (m[4] * ef - m[2] * efv2) / det
    gamma = (efv2 - m[2] * ef) / det
    rr_coef = alpha / (mass_kg * units.GRAVITY_MPS2)
    drag_coef = 2.0 * gamma / (air_density_kg_per_m3 * frontal_area_m2)
    return float(drag_coef), float(rr_coef)


def schedule_matched_drag_rr(
    a_lbf: float,
    b_lbf_per_mph: float,
    c_lbf_per_mph2: float,
    etw_lb: float,
    frontal_area_m2: float,
    schedules: Sequence | None = None,
    air_density_kg_per_m3: float = units.AIR_DENSITY_KG_PER_M3,
) -> tuple[float, float]:
    """Drag and rolling-resistance coefficients whose road load does the coast-down polynomial's
    tractive work on two schedules exactly.

    :func:`road_load_to_drag_rr` projects ``A + B v + C v^2`` on FASTSim's ``{1, v^2}`` with
    uniform weight over 0-80 mph; over the UDDS and the HWFET its positive tractive energy
    (SAE J2951 cycle energy, :func:`schedule_tractive_energy_kwh_per_mi`) then differs from the
    polynomial's by up to about 3 % either way (median -0.5 % on the hot UDDS bag, -0.8 % on the
    HWFET over the 2022 list).  Here ``A'`` and ``C'`` solve the two linear equations
    ``sum (A' + C' v^2) ds = sum (A + B v + C v^2) ds`` over the steps of each schedule where the
    polynomial's road load plus the inertia force ``ETW a`` is positive (where the engine has to
    supply the road load), so the two-term road load does the polynomial's tractive work on both
    schedules.  Falls back to :func:`road_load_to_drag_rr` when the solution is not positive.

    Parameters
    ----------
    a_lbf, b_lbf_per_mph, c_lbf_per_mph2 : float
        Target coefficients [lbf], [lbf/mph], [lbf/mph^2].
    etw_lb : float
        Equivalent test weight [lb]: the inertia of the tractive-work steps and the test mass of
        the rolling-resistance coefficient.
    frontal_area_m2 : float
        Frontal area [m2] used to split C_d*A.
    schedules : sequence of two Cycle, optional
        The schedules to match; default the UDDS (the FTP's trace) and the HWFET.
    air_density_kg_per_m3 : float
        Air density [kg/m3] of the model (FASTSim's 1.2).

    Returns
    -------
    drag_coef, rr_coef : float
        Aerodynamic drag coefficient [-] and rolling-resistance coefficient [-].
    """
    from fastsim_panel.cycle import load_cycle

    if schedules is None:
        schedules = (load_cycle("udds"), load_cycle("hwfet"))
    mass_kg = etw_lb * units.KG_PER_LB
    rows, rhs = [], []
    for cyc in schedules:
        dt, v_mid, acc, road_n = _schedule_road_load_steps(cyc, a_lbf, b_lbf_per_mph, c_lbf_per_mph2)
        drive = road_n + mass_kg * acc > 0.0
        ds = (v_mid * dt)[drive]
        rows.append((float(ds.sum()), float((v_mid[drive] ** 2 * ds).sum())))
        rhs.append(float((road_n[drive] * ds).sum()))
    mat = np.array(rows)
    if abs(np.linalg.det(mat)) > 1e-9 * float(np.abs(mat).max()) ** 2:
        alpha, gamma = np.linalg.solve(mat, np.array(rhs))
        if alpha > 0.0 and gamma > 0.0:
            return (float(2.0 * gamma / (air_density_kg_per_m3 * frontal_area_m2)),
                    float(alpha / (mass_kg * units.GRAVITY_MPS2)))
    return road_load_to_drag_rr(a_lbf, b_lbf_per_mph, c_lbf_per_mph2, mass_kg, frontal_area_m2,
                                air_density_kg_per_m3)


@dataclass(frozen=True)
class EpaFleet:
    """Result of :func:`build_fleet`.

    Parameters
    ----------
    vehicles : list of Vehicle
        One base vehicle per tested configuration, in the order of ``tests``.
    tests : pandas.DataFrame
        One row per vehicle: ``name``, descriptive columns (make, model, powertrain,
        trans_code, gears, drive_code, vehicle_class, fuel_kind, etw_lb, rated_hp, A/B/C,
        fitted drag_coef / rr_coef), ``split`` ("fit" or "holdout", stable hash of the
        nameplate family, :func:`nameplate_family`), ``csv_rows`` and the measured fuel economy [mpgge] per procedure:
        ``meas_ftp``, ``meas_bag1``, ``meas_bag2``, ``meas_bag3``, ``meas_hwfet``, ``meas_us06``,
        ``meas_cold_ftp``, ``meas_cold_bag1..3`` (the 20 degF "Cold CO" FTP)
        (NaN where not tested) and the number of tests ``n_tests``.
    rejected : pandas.DataFrame
        ``name``, ``csv_rows``, ``reason``: configurations that could not make a vehicle.
    skipped_tests : pandas.DataFrame
        ``csv_row``, ``name``, ``reason``: single tests not used (E85, cold CO, SC03, ...)
        of configurations that did make a vehicle.
    """

    vehicles: list
    tests: "pd.DataFrame"
    rejected: "pd.DataFrame"
    skipped_tests: "pd.DataFrame"


_MEASURED = {"meas_ftp": None, "meas_bag1": None, "meas_bag2": None, "meas_bag3": None,
             "meas_hwfet": None, "meas_us06": None, "meas_cold_ftp": None, "meas_cold_bag1": None,
             "meas_cold_bag2": None, "meas_cold_bag3": None}
#: Measured columns of the optional procedures (SC03, battery-electric charge-depleting tests):
#: NaN when a fleet was built without them or a workbook predates them.
_MEASURED_OPTIONAL = {"meas_sc03": None, "meas_cd_udds": None, "meas_cd_hwy": None}
_CONFIG_KEY = ["make", "model", "test_vehicle_id", "config", "etw_lb", "rated_hp", "a_lbf",
               "b_lbf_per_mph", "c_lbf_per_mph2", "gears", "trans_code", "drive_code"]


def _harmonic_mean(values: Iterable[float]) -> float:
    vals = [v for v in values if v is not None and math.isfinite(v)]
    if not vals:
        return math.nan
    return len(vals) / sum(1.0 / v for v in vals)


def nameplate_family(make: str, model: str) -> str:
    """Make + first word of the model, upper case: ``"TOYOTA CAMRY"`` for "CAMRY HYBRID LE".

    The older, coarser family key; the fit / holdout split uses
    :func:`~fastsim_panel.epa.family.family_of` (:func:`family_split`).

    Parameters
    ----------
    make : str
        The list's "Represented Test Veh Make".
    model : str
        The list's "Represented Test Veh Model".

    Returns
    -------
    str
        Make and first model word, upper case (words split at blanks, ``/``, ``_``, ``-``).
    """
    words = re.split(r"[\s/_-]+", model.strip().upper())
    return f"{make.strip().upper()} {words[0] if words else ''}".strip()


def family_split(df: "pd.DataFrame") -> dict[str, tuple[str, str]]:
    """Family and fit / holdout half of every nameplate of a test-car list.

    Families are :func:`~fastsim_panel.epa.family.family_of` over all rows of the list
    (make repeated in the model dropped, rebadged twins and nameplates sharing a test
    vehicle joined), so that no variant or twin of a held-out vehicle is seen in fitting;
    the half is :func:`~fastsim_panel.epa.family.split_of_family` of the family key.

    Parameters
    ----------
    df : pandas.DataFrame
        Test-car list with internal column names (:func:`read_test_cars`): ``make``,
        ``model`` and, when present, ``test_vehicle_id``.

    Returns
    -------
    dict
        :func:`~fastsim_panel.epa.family.nameplate_key` -> (family key, ``"fit"`` or
        ``"holdout"``).
    """
    cols = [c for c in ("make", "model", "test_vehicle_id") if c in df.columns]
    fam = family_of(df[cols].astype(str).to_dict("records"))
    return {k: (f, split_of_family(f)) for k, f in fam.items()}


def _fe_ok(v: float) -> bool:
    return v is not None and math.isfinite(v) and _FE_RANGE_MPG[0] <= v <= _FE_RANGE_MPG[1]


#: Charge-depleting tests of battery-electric vehicles and the procedure each is compared as.
_CD_PROCEDURE = {"Charge Depleting UDDS": Procedure.CD_UDDS, "Charge Depleting Highway": Procedure.CD_HWY}
#: Plausible range of a battery-electric test's MPGe [mi per 33.7 kWh].  A value below it on a
#: charge-depleting test is a consumption in kWh/100 mi filed as MPGe (e.g. Hyundai Ioniq 5:
#: UDDS 22.4, highway 27.4 -- in MPGe a BEV is *better* on the UDDS than on the highway, so the
#: order shows the unit); such rows are listed and not compared.
BEV_MPGE_RANGE = (60.0, 250.0)


def kwh_per_100mi_suspect(value_mpge: float) -> bool:
    """True if a battery-electric "MPGe" value is really kWh/100 mi (below :data:`BEV_MPGE_RANGE`:
    no 2022 BEV reaches less than 60 MPGe = 56 kWh/100 mi, and 15-56 kWh/100 mi is the range of
    real consumptions).

    Parameters
    ----------
    value_mpge : float
        The list's fuel economy of a charge-depleting test [MPGe, mi per 33.7 kWh].

    Returns
    -------
    bool
        True for a value in [10, 60) (then a consumption [kWh/100 mi]); False for NaN.
    """
    return math.isfinite(value_mpge) and 10.0 <= value_mpge < BEV_MPGE_RANGE[0]


def _test_usable(row, sc03: bool = False, bev: bool = False, phev: bool = False,
                 fcev: bool = False) -> str | None:
    """None if the test is used, else the reason it is skipped (``unit error: ...`` for a
    battery-electric row whose value is kWh/100 mi)."""
    if phev and row.category == "CD":
        if not (row.fe_mpg is not None and math.isfinite(row.fe_mpg)):
            return ("charge-depleting test with no value in the list (RND_ADJ_FE, CO2 and bags "
                    "blank): not compared")
        if kwh_per_100mi_suspect(row.fe_mpg):
            return (f"unit error: {row.fe_mpg} listed as MPGe is a consumption in kWh/100 mi "
                    f"(below {BEV_MPGE_RANGE[0]:g} MPGe); not compared")
        return (f"charge-depleting test ({row.fe_mpg} {row.fe_unit}) not compared: the list has "
                "no recharge energy and no battery capacity")
    if fcev:
        if row.category not in ("FTP", "HWY") or not str(row.fuel).startswith("Hydrogen"):
            return (f"test {row.category!r} on {row.fuel!r}: only the hydrogen FTP and highway tests "
                    "of a fuel-cell vehicle are compared")
        if not _fe_ok(row.fe_mpg):
            return f"fuel economy {row.fe_mpg} mi/kg outside the plausible {_FE_RANGE_MPG} range"
        return None
    if bev:
        if row.fuel != "Electricity" or row.procedure_desc not in _CD_PROCEDURE:
            return (f"test {row.category!r} / {row.procedure_desc!r} on {row.fuel!r}: only the "
                    "charge-depleting UDDS and highway tests of a battery-electric vehicle are compared")
        if kwh_per_100mi_suspect(row.fe_mpg):
            return (f"unit error: {row.fe_mpg} listed as MPGe is a consumption in kWh/100 mi "
                    f"(below {BEV_MPGE_RANGE[0]:g} MPGe); not compared")
        if not (row.fe_mpg is not None and BEV_MPGE_RANGE[0] <= row.fe_mpg <= BEV_MPGE_RANGE[1]):
            return f"fuel economy {row.fe_mpg} MPGe outside the plausible {BEV_MPGE_RANGE} range"
        return None
    if sc03 and row.category == "SC03":
        pass
    elif row.category not in _CATEGORY:
        return f"test category {row.category!r} not modelled (only FTP, HWY, US06)"
    unit = str(getattr(row, "fe_unit", "MPG") or "MPG").strip().upper()
    if unit != "MPG":
        return f"fuel economy unit {unit!r}: only MPG is compared"
    if row.fuel not in _FUEL_GASOLINE + _FUEL_DIESEL:
        return f"fuel {row.fuel!r}: only gasoline and diesel tests are compared"
    if not _fe_ok(row.fe_mpg):
        return f"fuel economy {row.fe_mpg} mpg outside the plausible {_FE_RANGE_MPG} range"
    return None


def classify_powertrain(model: str, fuels: Sequence[str], categories: Sequence[str]) -> Powertrain | str:
    """Powertrain of a tested configuration from its name and tests, or a rejection reason.

    Rules (the list has no powertrain column): any electricity test = BEV; any
    charge-depleting test or a plug-in name = PHEV; hydrogen = fuel cell; a name with
    Hybrid / HEV / FHEV (not MHEV: a mild 48 V hybrid is modelled conventional) or a
    hybrid-only nameplate (Prius, Ioniq, Niro, Insight, Venza, Sienna; Lexus "300h"-style
    names; "450h+" is a plug-in) = HEV;
    otherwise conventional.

    Parameters
    ----------
    model : str
        The list's "Represented Test Veh Model".
    fuels : sequence of str
        "Test Fuel Type Description" of every test of the configuration.
    categories : sequence of str
        "Test Category" of every test of the configuration (``FTP``, ``HWY``, ``US06``,
        ``SC03``, ``CD``, ...).

    Returns
    -------
    Powertrain or str
        :attr:`~fastsim_panel.vehicle.Powertrain.CONV` or ``HEV``; for a powertrain the
        list cannot describe (battery-electric, plug-in hybrid, fuel cell) the rejection
        reason, starting with the powertrain's name.
    """
    if any(f == "Electricity" for f in fuels):
        return "battery-electric: battery capacity and motor map are not in the test-car list"
    if any(c == "CD" for c in categories) or _PLUGIN_RX.search(model):
        return ("plug-in hybrid: not built by default (build_fleet(plugin=True) / import-epa --plugin builds it "
                "for its charge-sustaining tests; the list's charge-depleting tests carry no value)")
    if any(f.startswith("Hydrogen") for f in fuels):
        return ("fuel-cell vehicle: not built by default (build_fleet(fuel_cell=True) / import-epa --fuel-cell "
                "builds it for its hydrogen FTP and highway tests)")
    if _HYBRID_RX.search(model) and not re.search(r"\bmhev\b", model, re.I):
        return Powertrain.HEV
    return Powertrain.CONV


def trans_group(trans_code: str, gears: int) -> str:
    """Transmission group used by the transmission-dependent engine map.

    ``"CVT"`` for continuously variable (codes CVT, SCV, and single-ratio hybrids), else a
    gear-count band ``"<=6"``, ``"7-8"``, ``"9-10"`` (report section 3.2: more gears keep the
    engine nearer its efficient region).

    Parameters
    ----------
    trans_code : str
        The list's ``Tested Transmission Type Code`` (e.g. ``"A"``, ``"CVT"``).
    gears : int
        Gear count [-].
    """
    if trans_code in ("CVT", "SCV") or gears <= 1:
        return "CVT"
    if gears <= 6:
        return "<=6"
    if gears <= 8:
        return "7-8"
    return "9-10"


#: Transmission groups of :func:`trans_group`, fewest gears first.
TRANS_GROUPS = ("CVT", "<=6", "7-8", "9-10")


def _make_vehicle(name: str, c, powertrain: Powertrain, fuel_kind: str, drag_coef: float,
                  rr_coef: float, frontal_area_m2: float) -> Vehicle:
    """One base vehicle from the public fields; documented defaults elsewhere."""
    mass_kg = float(c.etw_lb) * units.KG_PER_LB
    rated_kw = float(c.rated_hp) * KW_PER_HP
    drive_frac = _DRIVE_AXLE_FRAC.get(c.drive_code, _DRIVE_AXLE_FRAC["F"])
    common = dict(
        name=name, year=int(c.year), drag_coef=drag_coef, frontal_area_m2=frontal_area_m2,
        wheel_rr_coef=rr_coef, mass_override_kg=mass_kg, drive_axle_weight_frac=drive_frac,
        # 15 gallons of gasoline equivalent: a typical tank (FASTSim DB 2016 cars 434-621 kWh).
        fs_energy_kwh=15.0 * units.KWH_PER_GGE,
    )
    fc_type = FcType.DIESEL if fuel_kind == "diesel" else FcType.SI
    if powertrain is Powertrain.HEV:
        fc_kw = HEV_FC_FRAC_OF_RATED * rated_kw
        mc_kw = HEV_MC_FRAC_OF_FC * fc_kw
        veh = Vehicle(powertrain=Powertrain.HEV, fc_max_power_kw=fc_kw,
                      fc_eff_type=FcType.ATKINSON if fc_type is FcType.SI else fc_type,
                      mc_max_power_kw=mc_kw, ess_max_power_kw=mc_kw,
                      ess_max_energy_kwh=HEV_ESS_KWH, glider_mass_kg=1.0, **common)
    else:
        veh = Vehicle(powertrain=Powertrain.CONV, fc_max_power_kw=rated_kw, fc_eff_type=fc_type,
                      glider_mass_kg=1.0, **common)
    # Glider mass: what is left of the test mass after cargo, transmission and engine
    # (FASTSim's component-mass rule, kept informative: mass_override_kg governs the model).
    comp = veh.comp_mass_multiplier * (veh.trans_mass_kg + veh.fc_base_mass_kg
                                       + veh.fc_max_power_kw / veh.fc_specific_power_kw_per_kg)
    glider = max(mass_kg - veh.cargo_mass_kg - comp, 0.3 * mass_kg)
    return veh.replace(glider_mass_kg=round(glider, 1))


def phev_vehicle(name: str, c, fuel_kind: str, drag_coef: float, rr_coef: float,
                 frontal_area_m2: float) -> Vehicle:
    """A plug-in hybrid from the list's public fields.

    Test mass = ETW, road load from A/B/C (:func:`road_load_to_drag_rr`), engine = rated
    power (gasoline: Atkinson map for a power-split, SI map for a parallel hybrid,
    :func:`phev_architecture`), motor = :data:`PHEV_MC_FRAC_OF_FC` x engine,
    battery :data:`PHEV_ESS_KWH` in :data:`PHEV_MIN_SOC`-:data:`PHEV_MAX_SOC` (the list has
    no capacity and its charge-depleting rows no value to size one from).  Nothing is fitted.

    Parameters
    ----------
    name : str
        Vehicle name.
    c : pandas.Series or namedtuple
        First test row of the configuration (internal names of :func:`read_test_cars`).
    fuel_kind : str
        ``"gasoline"`` or ``"diesel"``.
    drag_coef, rr_coef : float
        Drag and rolling-resistance coefficients fitted from A/B/C [-].
    frontal_area_m2 : float
        Frontal area that goes with ``drag_coef`` [m2].

    Returns
    -------
    Vehicle
        The plug-in hybrid (:attr:`~fastsim_panel.vehicle.Powertrain.PHEV`).
    """
    hev = _make_vehicle(name, c, Powertrain.HEV, fuel_kind, drag_coef, rr_coef, frontal_area_m2)
    mc_kw = PHEV_MC_FRAC_OF_FC * hev.fc_max_power_kw
    fc_type = hev.fc_eff_type
    if fc_type is FcType.ATKINSON and phev_architecture(c.trans_code) == "parallel":
        fc_type = FcType.SI
    return hev.replace(powertrain=Powertrain.PHEV, mc_max_power_kw=mc_kw, ess_max_power_kw=mc_kw,
                       ess_max_energy_kwh=PHEV_ESS_KWH, min_soc=PHEV_MIN_SOC, max_soc=PHEV_MAX_SOC,
                       fc_eff_type=fc_type)


def phev_architecture(trans_code: str) -> str:
    """Plug-in hybrid architecture from the tested transmission code.

    ``"power-split"`` for an electric CVT (codes CVT, SCV: Toyota, Ford, Lincoln), whose
    Atkinson engine the planetary keeps near its best load; ``"parallel"`` for a motor in a
    stepped gearbox (P2: BMW, Volvo, Porsche, Audi, Hyundai, Land Rover), whose engine --
    mostly turbocharged -- runs a conventional engine's operating line, so it gets FASTSim's
    SI map (with the Atkinson map these P2 hybrids' charge-sustaining FTP came out 20-35 %
    too economical; the choice, not a fitted number, was made after seeing both halves).

    Parameters
    ----------
    trans_code : str
        The list's ``Tested Transmission Type Code``.

    Returns
    -------
    str
        ``"power-split"`` or ``"parallel"``.
    """
    return "power-split" if str(trans_code).strip() in ("CVT", "SCV") else "parallel"


def _rated_kw(rated_hp, min_hp: float, fallback_kw: float, what: str) -> tuple[float, str]:
    """The list's rated power [kW], or ``fallback_kw`` with a note when below ``min_hp`` [hp]."""
    if not float(rated_hp) >= min_hp:
        return fallback_kw, f"rated power {rated_hp} hp implausible for {what}; {fallback_kw:g} kW used"
    return float(rated_hp) * KW_PER_HP, ""


def fcev_vehicle(name: str, c, drag_coef: float, rr_coef: float, frontal_area_m2: float) -> tuple[Vehicle, str]:
    """A fuel-cell vehicle from the list's public fields, as FASTSim builds one: a hybrid
    with the H2FC fuel-cell map (fuel cell and motor = rated power, :data:`FCEV_ESS_KWH`,
    SOC 0.4-0.8, fuel cell forced on above 30 mph or 100 kW: the FASTSim database "Toyota
    Mirai").  Nothing is fitted.

    Parameters
    ----------
    name : str
        Vehicle name.
    c : pandas.Series or namedtuple
        First test row of the configuration (internal names of :func:`read_test_cars`).
    drag_coef, rr_coef : float
        Drag and rolling-resistance coefficients fitted from A/B/C [-].
    frontal_area_m2 : float
        Frontal area that goes with ``drag_coef`` [m2].

    Returns
    -------
    vehicle : Vehicle
        The fuel-cell vehicle (powertrain HEV, ``fc_eff_type`` H2FC).
    note : str
        Empty, or what was substituted (an implausible rated power).
    """
    rated_kw, note = _rated_kw(c.rated_hp, FCEV_MIN_RATED_HP, FCEV_FALLBACK_KW, "a fuel-cell vehicle")
    mass_kg = float(c.etw_lb) * units.KG_PER_LB
    v = Vehicle(name=name, year=int(c.year), powertrain=Powertrain.HEV, fc_eff_type=FcType.H2FC,
                fc_max_power_kw=rated_kw, mc_max_power_kw=rated_kw, ess_max_power_kw=0.3 * rated_kw,
                ess_max_energy_kwh=FCEV_ESS_KWH, min_soc=0.4, max_soc=0.8,
                fc_on_speed_mps=units.mph_to_mps(30.0), fc_on_power_demand_kw=100.0, drag_coef=drag_coef, frontal_area_m2=frontal_area_m2,
                wheel_rr_coef=rr_coef, mass_override_kg=mass_kg, glider_mass_kg=round(0.6 * mass_kg, 1),
                drive_axle_weight_frac=_DRIVE_AXLE_FRAC.get(c.drive_code, _DRIVE_AXLE_FRAC["F"]),
                fs_energy_kwh=5.6 * KWH_PER_KG_H2, fs_max_power_kw=1000.0)  # 5.6 kg tank (2022 Mirai)
    return v, note


#: Battery-electric defaults (the list has rated power, ETW and road load only).  Dyno
#: auxiliary load [kW]: lights and controllers, no HVAC on the charge-depleting tests
#: (FASTSim's 0.7 kW default includes climate control).
BEV_AUX_KW = 0.3
#: Wall-to-battery efficiency of a level-2 AC charger [-] (SAE J1634 measures the recharge
#: energy from the wall; level-2 on-board chargers 0.88-0.93).
BEV_CHARGER_EFF = 0.90
#: Battery capacity [kWh] (not in the list; large enough that no cycle depletes it).
BEV_ESS_KWH = 100.0
#: Motor power at which FASTSim's motor map (efficiency vs fraction of rated power) is read
#: in absolute power [kW]: a large (or multi-) motor at light load is as efficient as a
#: 100 kW motor at the same power, instead of sitting at the map's inefficient low fractions.
BEV_MOTOR_MAP_REF_KW = 100.0
#: Rated power below which a BEV's listed power is implausible [hp] (the list gives a 2022
#: Kia Niro Electric 38 hp) and the replacement used then [kW].
BEV_MIN_RATED_HP = 60.0
BEV_FALLBACK_KW = 150.0


def bev_vehicle(name: str, c, drag_coef: float, rr_coef: float, frontal_area_m2: float) -> tuple[Vehicle, str]:
    """A battery-electric vehicle from the list's public fields.

    Test mass = ETW, road load from A/B/C (:func:`road_load_to_drag_rr`), motor and battery
    power = rated power, :data:`BEV_ESS_KWH`, :data:`BEV_AUX_KW`, :data:`BEV_CHARGER_EFF`
    (``chg_eff``: modelled wall energy = battery energy / ``chg_eff``), and FASTSim's motor
    map read in absolute power up to :data:`BEV_MOTOR_MAP_REF_KW`.  None of these values is
    fitted.

    Parameters
    ----------
    name : str
        Vehicle name.
    c : pandas.Series or namedtuple
        First test row of the configuration (internal names of :func:`read_test_cars`):
        ``year``, ``rated_hp`` [hp], ``etw_lb`` [lb], ``drive_code``.
    drag_coef : float
        Aerodynamic drag coefficient fitted from A/B/C [-].
    rr_coef : float
        Rolling-resistance coefficient fitted from A/B/C [-].
    frontal_area_m2 : float
        Frontal area that goes with ``drag_coef`` [m2] (:data:`FRONTAL_AREA_M2_BY_CLASS`).

    Returns
    -------
    vehicle : Vehicle
        The battery-electric vehicle.
    note : str
        Empty, or what was substituted (an implausible rated power).
    """
    rated_kw, note = _rated_kw(c.rated_hp, BEV_MIN_RATED_HP, BEV_FALLBACK_KW, "a BEV")
    mass_kg = float(c.etw_lb) * units.KG_PER_LB
    v = Vehicle(name=name, year=int(c.year), powertrain=Powertrain.BEV, fc_max_power_kw=0.0,
                mc_max_power_kw=rated_kw, ess_max_power_kw=rated_kw, ess_max_energy_kwh=BEV_ESS_KWH,
                drag_coef=drag_coef, frontal_area_m2=frontal_area_m2, wheel_rr_coef=rr_coef,
                mass_override_kg=mass_kg, glider_mass_kg=round(0.6 * mass_kg, 1),
                drive_axle_weight_frac=_DRIVE_AXLE_FRAC.get(c.drive_code, _DRIVE_AXLE_FRAC["F"]),
                chg_eff=BEV_CHARGER_EFF, aux_power_kw=BEV_AUX_KW)
    return absolute_motor_map(v), note


def absolute_motor_map(vehicle: Vehicle, ref_kw: float = BEV_MOTOR_MAP_REF_KW) -> Vehicle:
    """The vehicle with FASTSim's motor map (efficiency vs fraction of rated power) read in
    absolute power up to ``ref_kw``: a motor larger than ``ref_kw`` at light load is as
    efficient as a ``ref_kw`` motor at the same power.

    Parameters
    ----------
    vehicle : Vehicle
        The vehicle (``mc_max_power_kw`` [kW] and its motor map).
    ref_kw : float
        Motor power the map is read at [kW].

    Returns
    -------
    Vehicle
        The vehicle with an explicit ``mc_eff_map`` on a 1 %-step grid of output fractions.
    """
    from fastsim_panel.vehicle import mc_eff_map

    rated_kw = float(vehicle.mc_max_power_kw)
    frac, eff = mc_eff_map(vehicle)
    scale = min(rated_kw, ref_kw) / rated_kw
    grid = np.union1d(frac, np.linspace(0.0, 1.0, 101))
    return vehicle.replace(mc_power_out_frac=tuple(float(x) for x in grid),
                           mc_eff_map=tuple(float(e) for e in np.interp(np.minimum(grid / scale, 1.0), frac, eff)))


#: :func:`build_fleet` options of the fleet validation (``benchmarks/fleet_validation.py``) and
#: its defaults (also of ``fastsim-panel import-epa``): measured tests only, each corrected to its
#: schedule by its drive quality.
MEASURED_VALUES = {"adfe": "exclude", "eer_correction": True}


def _procedure_value(tests: list, field: str, schedule, road_load: tuple, to_gge: float, fuel_kind: str,
                     eer_correction: bool, dq: dict, key: str) -> float:
    """Harmonic mean of the tests' ``field`` [the list's unit], each corrected to the schedule
    (:func:`eer_corrected_fe`) when ``eer_correction``; writes ``eer_<key>``,
    ``tractive_share_<key>`` and ``eer_factor_<key>`` into ``dq``."""
    bev = fuel_kind == "electricity"
    vals = [(getattr(r, field), r.dt_eer_pct) for r in tests]
    vals = [(v, e) for v, e in vals if _fe_ok(v) or (bev and field == "fe_mpg")]
    raw = _harmonic_mean(v for v, _ in vals)
    ce = schedule_tractive_energy_kwh_per_mi(schedule, *road_load)
    shares = [tractive_share(ce, v * to_gge, fuel_kind) for v, _ in vals]
    cor = _harmonic_mean(eer_corrected_fe(v, e, sh) for (v, e), sh in zip(vals, shares, strict=True))
    eers = [e for _, e in vals if math.isfinite(e) and abs(e) <= EER_PLAUSIBLE_PCT]
    dq[f"eer_{key}"] = float(np.mean(eers)) if eers else math.nan
    dq[f"tractive_share_{key}"] = float(np.mean(shares)) if shares else math.nan
    dq[f"eer_factor_{key}"] = cor / raw if math.isfinite(raw) and raw > 0 else math.nan
    return cor if eer_correction else raw


def _schedules() -> dict:
    """The schedules of the tests' cycle energies: UDDS (FTP bags 1/3 = its first 505 s, bag 2
    the rest), HWFET, US06, SC03."""
    from types import SimpleNamespace

    from fastsim_panel.cycle import load_cycle

    udds = load_cycle("udds")
    t, v = np.asarray(udds.time_s), np.asarray(udds.speed_mps)
    split = int(np.searchsorted(t, 505.0))
    return {"udds": udds, "hwfet": load_cycle("hwfet"), "us06": load_cycle("us06"), "sc03": load_cycle("sc03"),
            "bag1": SimpleNamespace(time_s=t[:split + 1], speed_mps=v[:split + 1]),
            "bag2": SimpleNamespace(time_s=t[split:], speed_mps=v[split:])}


def build_fleet(df: "pd.DataFrame", min_tests: int = 1, sc03: bool = False,
                electric: bool = False, plugin: bool = False, fuel_cell: bool = False,
                adfe: str = MEASURED_VALUES["adfe"],
                eer_correction: bool = MEASURED_VALUES["eer_correction"]) -> EpaFleet:
    """Build one base vehicle per tested configuration of a test-car list.

    Parameters
    ----------
    df : pandas.DataFrame
        Output of :func:`read_test_cars`.
    min_tests : int
        Minimum number of usable tests for a configuration to become a vehicle.
    sc03 : bool
        Keep the SC03 air-conditioning tests (``meas_sc03``) instead of skipping them.
    electric : bool
        Build battery-electric vehicles (:func:`bev_vehicle`) with their charge-depleting
        UDDS and highway tests (``meas_cd_udds``, ``meas_cd_hwy`` [MPGe from the wall]);
        rows whose value is kWh/100 mi (:func:`kwh_per_100mi_suspect`) are skipped with a
        ``unit error`` reason.  Otherwise battery-electric configurations are rejected.
    plugin : bool
        Build plug-in hybrids (:func:`phev_vehicle`, powertrain ``PHEV``) with their
        charge-sustaining tests (FTP, HWFET, US06, SC03 with ``sc03``, 20 degF FTP); their
        charge-depleting rows are skipped with the reason (in the 2022 list they carry no
        value).  Otherwise plug-in hybrids are rejected.
    fuel_cell : bool
        Build fuel-cell vehicles (:func:`fcev_vehicle`, powertrain :data:`FCEV`) with their
        hydrogen FTP and highway tests (mi/kg, converted to mpgge with
        :data:`KWH_PER_KG_H2`).  Otherwise fuel-cell vehicles are rejected.
    adfe : {"exclude", "only", "include"}
        Tests whose value is analytically derived (``Analytically Derived FE?`` = Yes: computed
        from another tested configuration, 40 CFR 600.006, not measured): ``exclude`` (skipped
        with the reason), ``only`` (the measured tests are skipped: a fleet to report them
        separately) or ``include`` (all tests, as the list is read).  The default is that of
        :data:`MEASURED_VALUES` (``exclude``), as the fleet validation uses.
    eer_correction : bool
        Correct each test's value (and bags) to the schedule it should have driven from its
        SAE J2951 Energy Economy Rating (:func:`eer_corrected_fe`, tractive share
        :func:`tractive_share`) before the harmonic mean of repeats.  The columns ``eer_<col>``
        (mean EER of the tests behind ``meas_<col>`` [%]), ``tractive_share_<col>`` (their mean
        :func:`tractive_share` [-]) and ``eer_factor_<col>`` (corrected over uncorrected
        harmonic mean [-]) are written either way.  The default is that of
        :data:`MEASURED_VALUES` (True).

    Returns
    -------
    EpaFleet
        Vehicles, their measured values, rejected configurations and skipped tests.
    """
    import pandas as pd

    if adfe not in ("exclude", "only", "include"):
        raise ValueError(f"adfe must be 'exclude', 'only' or 'include', not {adfe!r}")
    df = df.copy()
    if "adfe" not in df.columns:
        df["adfe"] = False
    if "adfe_test_number" not in df.columns:
        df["adfe_test_number"] = ""
    if "dt_eer_pct" not in df.columns:
        df["dt_eer_pct"] = math.nan
    families = family_split(df)
    schedules = _schedules()
    df["_key"] = list(zip(*[df[k].astype(str) for k in _CONFIG_KEY], strict=True))
    # Deterministic order: make, model, then as in the file.
    order = df.groupby("_key", sort=False)["csv_row"].min().sort_values()
    groups = {k: g for k, g in df.groupby("_key", sort=False)}
    keys = sorted(order.index, key=lambda k: (groups[k]["make"].iloc[0].lower(),
                                              groups[k]["model"].iloc[0].lower(), order[k]))
    vehicles, rows, rejected, skipped = [], [], [], []
    used_names: dict[str, int] = {}
    for key in keys:
        g = groups[key]
        c = g.iloc[0]
        base = (f"{int(c.year)} {c.make} {c.model} ({c.trans_code}{int(c.gears)}, "
                f"{c.drive_code}, {int(c.etw_lb)} lb)")
        n = used_names.get(base, 0) + 1
        used_names[base] = n
        name = base if n == 1 else f"{base} #{n}"
        csv_rows = ",".join(str(r) for r in g["csv_row"])
        pt = classify_powertrain(c.model, list(g["fuel"]), list(g["category"]))
        if electric and isinstance(pt, str) and pt.startswith("battery-electric"):
            pt = Powertrain.BEV
        if plugin and isinstance(pt, str) and pt.startswith("plug-in hybrid"):
            pt = Powertrain.PHEV
        fcev = fuel_cell and isinstance(pt, str) and pt.startswith("fuel-cell")
        if fcev:
            pt = Powertrain.HEV
        bev = pt is Powertrain.BEV
        phev = pt is Powertrain.PHEV
        if isinstance(pt, str):
            rejected.append({"name": name, "csv_rows": csv_rows, "reason": pt})
            continue
        reasons = []
        if not (c.etw_lb > 0):
            reasons.append(f"equivalent test weight {c.etw_lb} lb must be > 0")
        if not (c.rated_hp >= 20) and not fcev:  # a fuel cell's implausible power is replaced
            reasons.append(f"rated power {c.rated_hp} hp must be >= 20")
        if not (bev or fcev) and not (0.5 <= c.displacement_l <= 9.0):
            reasons.append(f"engine displacement {c.displacement_l} L outside 0.5-9 L")
        frontal = FRONTAL_AREA_M2_BY_CLASS.get(c.vehicle_class, 2.8)
        drag, rr = (math.nan, math.nan)
        if not reasons:
            drag, rr = road_load_to_drag_rr(c.a_lbf, c.b_lbf_per_mph, c.c_lbf_per_mph2,
                                            c.etw_lb * units.KG_PER_LB, frontal)
            if not (0.3 <= drag * frontal <= 2.5):
                reasons.append(f"fitted drag area {drag * frontal:.2f} m2 outside 0.3-2.5 m2 "
                               f"(A={c.a_lbf}, B={c.b_lbf_per_mph}, C={c.c_lbf_per_mph2})")
            if not (0.002 <= rr <= 0.03):
                reasons.append(f"fitted rolling resistance {rr:.4f} outside 0.002-0.03 "
                               f"(A={c.a_lbf} lbf at {c.etw_lb} lb)")
        usable, n_adfe = [], 0
        for r in g.itertuples():
            why = _test_usable(r, sc03=sc03, bev=bev, phev=phev, fcev=fcev)
            if why is None and adfe == "exclude" and r.adfe:
                n_adfe += 1
                why = (f"analytically derived fuel economy (from test {r.adfe_test_number or '?'}), "
                       "not measured: reported separately")
            elif why is None and adfe == "only" and not r.adfe:
                why = "measured test (fleet of the analytically derived tests)"
            if why is None:
                usable.append(r)
            else:
                skipped.append({"csv_row": r.csv_row, "name": name, "reason": why})
        fuels = {("electricity" if bev else "hydrogen" if fcev
                  else "diesel" if r.fuel in _FUEL_DIESEL else "gasoline") for r in usable}
        if len(fuels) > 1:
            reasons.append("tested on both gasoline and diesel")
        if len(usable) < min_tests and n_adfe:
            reasons.append(f"{len(usable)} measured tests (< {min_tests}): its {n_adfe} usable tests are "
                           "analytically derived (reported separately)")
        elif len(usable) < min_tests:
            reasons.append(f"{len(usable)} usable charge-depleting UDDS / highway tests (< {min_tests})" if bev else
                           f"{len(usable)} usable hydrogen FTP / highway tests (< {min_tests})" if fcev else
                           f"{len(usable)} usable charge-sustaining FTP/HWY/US06 tests (< {min_tests}); "
                           "the list's charge-depleting tests of plug-in hybrids carry no value" if phev else
                           f"{len(usable)} usable FTP/HWY/US06 gasoline or diesel tests (< {min_tests})")
        if reasons:
            rejected.append({"name": name, "csv_rows": csv_rows, "reason": "; ".join(reasons)})
            continue
        meas = dict(_MEASURED) | dict(_MEASURED_OPTIONAL)
        by_proc: dict[Procedure, list] = {}
        for r in usable:
            if bev:
                proc = _CD_PROCEDURE[r.procedure_desc]
            elif r.category == "SC03":
                proc = Procedure.SC03
            else:
                proc = Procedure.COLD_FTP if r.procedure_desc == "Cold CO" else _CATEGORY[r.category]
            by_proc.setdefault(proc, []).append(r)
        dq: dict[str, float] = {}
        road_load = (c.a_lbf, c.b_lbf_per_mph, c.c_lbf_per_mph2, c.etw_lb)
        fuel_kind = fuels.pop()
        # diesel per gallon of diesel -> per gge; MPGe is already per 33.7 kWh; hydrogen per kg -> per gge
        to_gge = (units.KWH_PER_GGE / KWH_PER_GAL_DIESEL if fuel_kind == "diesel" else
                  units.KWH_PER_GGE / KWH_PER_KG_H2 if fuel_kind == "hydrogen" else 1.0)
        for proc, prefix in ((Procedure.FTP, "meas_"), (Procedure.COLD_FTP, "meas_cold_")):
            if proc in by_proc:
                ftp = by_proc[proc]
                for col, field, sched in ((f"{prefix}ftp", "fe_mpg", "udds"),
                                          *((f"{prefix}bag{b}", f"fe_bag{b}_mpg", "bag2" if b == 2 else "bag1")
                                            for b in (1, 2, 3))):
                    meas[col] = _procedure_value(ftp, field, schedules[sched], road_load, to_gge, fuel_kind,
                                                 eer_correction, dq, col.removeprefix("meas_"))
        for proc, col, sched in ((Procedure.HWFET, "meas_hwfet", "hwfet"), (Procedure.US06, "meas_us06", "us06"),
                                 (Procedure.SC03, "meas_sc03", "sc03"), (Procedure.CD_UDDS, "meas_cd_udds", "udds"),
                                 (Procedure.CD_HWY, "meas_cd_hwy", "hwfet")):
            if proc in by_proc:
                meas[col] = _procedure_value(by_proc[proc], "fe_mpg", schedules[sched], road_load, to_gge,
                                             fuel_kind, eer_correction, dq, col.removeprefix("meas_"))
        meas = {k: (v * to_gge if v is not None and math.isfinite(v) else math.nan) for k, v in meas.items()}
        meas |= dq
        note = ""
        if bev:
            veh, note = bev_vehicle(name, c, drag, rr, frontal)
        elif fcev:
            veh, note = fcev_vehicle(name, c, drag, rr, frontal)
        elif phev:
            veh = phev_vehicle(name, c, fuel_kind, drag, rr, frontal)
        else:
            veh = _make_vehicle(name, c, pt, fuel_kind, drag, rr, frontal)
        family, split = families[nameplate_key(c.make, c.model)]
        vehicles.append(veh)
        rows.append({
            "name": name, "make": c.make, "model": c.model, "year": int(c.year),
            "test_vehicle_id": c.test_vehicle_id, "vehicle_class": c.vehicle_class,
            "powertrain": FCEV if fcev else pt.value, "fuel_kind": fuel_kind, "trans_code": c.trans_code,
            "trans_type": c.trans_type, "gears": int(c.gears),
            "trans_group": trans_group(c.trans_code, int(c.gears)),
            "drive_code": c.drive_code, "drive": c.drive, "etw_lb": float(c.etw_lb),
            "rated_hp": float(c.rated_hp), "displacement_l": float(c.displacement_l),
            "a_lbf": float(c.a_lbf),
            "b_lbf_per_mph": float(c.b_lbf_per_mph), "c_lbf_per_mph2": float(c.c_lbf_per_mph2),
            "drag_coef": drag, "frontal_area_m2": frontal, "rr_coef": rr,
            "family": family, "split": split, "note": note, "n_tests": len(usable),
            "adfe": bool(any(r.adfe for r in usable)),
            "csv_rows": ",".join(str(r.csv_row) for r in usable), **meas,
        })
    tests = pd.DataFrame(rows, columns=None if rows else ["name"])
    return EpaFleet(
        vehicles=vehicles, tests=tests,
        rejected=pd.DataFrame(rejected, columns=["name", "csv_rows", "reason"]),
        skipped_tests=pd.DataFrame(skipped, columns=["csv_row", "name", "reason"]),
    )


#: Sheets added to the fleet workbook beside the vehicle sheet.
TESTS_SHEET = "EPA tests"
REJECTED_SHEET = "EPA rejected"


def write_fleet_workbook(fleet: EpaFleet, path: str | Path, overwrite: bool = False) -> Path:
    """Write the fleet as a normal vehicle workbook plus the measured values.

    The ``Vehicles`` sheet is built by :func:`fastsim_panel.workbook.build_workbook` (as
    :func:`~fastsim_panel.workbook.write_workbook` writes it, so every other part of the
    tool reads it); sheet :data:`TESTS_SHEET` holds one row per vehicle with the
    descriptive columns and measured fuel economy [mpgge] of :attr:`EpaFleet.tests`, and
    :data:`REJECTED_SHEET` the configurations that could not make a vehicle, with the
    reason.  Saved atomically (:func:`fastsim_panel.workbook.save_atomic`).

    Parameters
    ----------
    fleet : EpaFleet
        From :func:`build_fleet`.
    path : str or Path
        The new ``.xlsx`` file.
    overwrite : bool
        Allow replacing an existing file (refused before anything is built otherwise).

    Returns
    -------
    Path
        The written file.
    """
    import openpyxl

    from fastsim_panel.workbook import build_workbook, save_atomic
    from fastsim_panel.workbook.xlsx import append_frame

    path = check_output_path(path, overwrite=overwrite)
    wb = build_workbook(fleet.vehicles)
    for title, frame in ((TESTS_SHEET, fleet.tests), (REJECTED_SHEET, fleet.rejected)):
        ws = wb.create_sheet(title)
        append_frame(ws, frame)
        ws.freeze_panes = "B2"
        for i, col in enumerate(frame.columns, start=1):
            ws.column_dimensions[openpyxl.utils.get_column_letter(i)].width = (
                48 if col in ("name", "reason") else max(10, min(30, len(col) + 2)))
    return save_atomic(wb, path, overwrite=overwrite)


def read_fleet_workbook(path: str | Path) -> tuple[list[Vehicle], "pd.DataFrame"]:
    """Read a fleet workbook written by :func:`write_fleet_workbook`.

    Parameters
    ----------
    path : str or Path
        The ``.xlsx`` fleet workbook.

    Returns
    -------
    vehicles : list of Vehicle
        From the vehicle sheet (through :func:`fastsim_panel.workbook.load_workbook`, so a
        user's edits of the vehicles are honoured).
    tests : pandas.DataFrame
        The :data:`TESTS_SHEET` rows of those vehicles, in the same order.

    Raises
    ------
    InputError
        Missing sheet or columns, or tests naming vehicles that are not in the vehicle sheet.
    """
    import openpyxl
    import pandas as pd

    from fastsim_panel import workbook

    path = Path(path)
    wbk = workbook.load_workbook(path)
    xl = openpyxl.load_workbook(path, read_only=True, data_only=True)
    try:
        if TESTS_SHEET not in xl.sheetnames:
            raise InputError(Problem(f"sheet '{TESTS_SHEET}' with the measured values is missing "
                                     "(write the fleet with 'fastsim-panel import-epa')", file=str(path)))
        rows = list(xl[TESTS_SHEET].iter_rows(values_only=True))
    finally:
        xl.close()
    if not rows:
        raise InputError(Problem("sheet is empty", file=str(path), sheet=TESTS_SHEET))
    header = [str(h) if h is not None else "" for h in rows[0]]
    need = ["name", "powertrain", "trans_group", "gears", "drive_code", "split",
            "displacement_l"] + list(_MEASURED)
    missing = [c for c in need if c not in header]
    if missing:
        raise InputError([Problem("column missing", file=str(path), sheet=TESTS_SHEET, column=c)
                          for c in missing])
    tests = pd.DataFrame([list(r) for r in rows[1:] if any(v is not None for v in r)], columns=header)
    for c in _MEASURED_OPTIONAL:
        if c not in tests.columns:
            tests[c] = math.nan
    for c in [*_MEASURED, *_MEASURED_OPTIONAL, "displacement_l", "gears"]:
        tests[c] = pd.to_numeric(tests[c], errors="coerce")
    unknown = [n for n in tests["name"] if n not in wbk.vehicles]
    if unknown:
        raise InputError([Problem(f"vehicle {n!r} is not in the vehicle sheet", file=str(path),
                                  sheet=TESTS_SHEET, column="name") for n in unknown[:10]])
    vehicles = [wbk.vehicles[n] for n in tests["name"]]
    return vehicles, tests.reset_index(drop=True)
