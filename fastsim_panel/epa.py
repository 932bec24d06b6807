"""EPA certification test cars: import, the FTP-75 as EPA runs it, fleet validation.

Three things live here, in the order data flows:

1. **Import** (:func:`read_test_cars`, :func:`build_fleet`): the EPA "Test Car List"
   (one row per certification test) becomes one base :class:`~fastsim_panel.vehicle.Vehicle`
   per tested configuration, built from the few public fields the list has -- road-load
   target coefficients A/B/C, equivalent test weight (ETW), rated power, fuel, transmission
   and drive -- with documented defaults for everything else, as the FASTSim Validation
   Report (section 4.2.2) builds its ~700 "partially vetted" vehicles.  The measured fuel
   economy of every usable test is kept beside each vehicle (harmonic mean of repeats).
   Configurations that cannot make a vehicle are listed with the reason.
2. **FTP-75** (:func:`run_ftp75`, :func:`ftp_weighted_fe`): cold-start UDDS (bag 1 = first
   505 s, bag 2 = the rest), 10-minute key-off soak (engine off: no fuel, the engine cools;
   :func:`key_off_fuel_kw`), hot bag 3 (bag-1 trace again), weighted 0.43 / 0.57 as
   40 CFR 600.113 weights the cold and hot UDDS.
3. **Fleet validation** (:func:`validate_fleet`, :func:`summarize`): modelled vs measured per
   vehicle and procedure (FTP and its bags, HWFET, US06, and the 20 degF "Cold CO" FTP)
   with base physics (FASTSim-equivalent: warm, default maps), the thermal model with its
   bundled set, and extended physics: a cold start scaled to the engine's displacement
   with a fleet-fitted strength (:func:`engine_thermal_params`) plus a load-dependent,
   transmission-group engine-map correction (:func:`transmission_map`; :class:`TransModel`
   selects it or the Vehicle-level gear-count model ``trans_num_gears`` plus a residual), both fitted on the
   ``fit`` half of the fleet only (split by nameplate family) and judged on the ``holdout``
   half.  ``benchmarks/fleet_validation.py`` runs it all and writes the report.

Errors are fuel-consumption errors, as the report's Figure 36:
``error_pct = 100 * (FC_model - FC_measured) / FC_measured = 100 * (FE_measured / FE_model - 1)``.

References
----------
Gonder, J. et al., "FASTSim Validation Report", NREL/TP-5400-81097, 2021 (sections 3.2,
4.2.2, Figure 36).
U.S. EPA, "Data on Cars used for Testing Fuel Economy" (Test Car List), model year 2022.
40 CFR 600.113-12 (FTP weighting 0.43 / 0.57), 40 CFR 86.130/86.135 (FTP sequence,
10-minute hot soak, test-cell 20-30 degC), 40 CFR 86.230 / 1066.710 (20 degF FTP).
"""

from __future__ import annotations

import enum
import hashlib
import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Iterable, Sequence

import numpy as np

from fastsim_panel import units
from fastsim_panel.errors import InputError, Problem
from fastsim_panel.vehicle import FcType, Powertrain, Vehicle

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd

    from fastsim_panel.cycle import Cycle

#: The bundled copy of EPA's 2022 test-car list (a subset; see its SOURCE.txt).
BUNDLED_TEST_CARS = Path(__file__).resolve().parent / "data" / "epa_test_cars" / "22-tstcar.csv"

# --------------------------------------------------------------------------- constants
#: Power of one rated (mechanical) horsepower [kW] (550 ft*lbf/s, NIST SP 811).
KW_PER_HP = 0.745699872
#: Energy of a gallon of certification diesel [kWh] (128,488 Btu/gal lower heating value,
#: U.S. DOE Alternative Fuels Data Center, "Fuel Properties Comparison").  Diesel fuel
#: economy in the list is per gallon of diesel; the model reports per gallon of gasoline
#: equivalent (:data:`fastsim_panel.units.KWH_PER_GGE`).
KWH_PER_GAL_DIESEL = 128488.0 * units.J_PER_BTU / units.J_PER_KWH

#: FTP bag boundary: bag 1 ("cold transient") is the first 505 s of the UDDS [s].
FTP_BAG1_END_S = 505.0
#: Hot soak between the cold UDDS and bag 3 [s] (40 CFR 86.135: 10 minutes).
FTP_SOAK_S = 600.0
#: Weight of the cold-start UDDS (bags 1+2) and of the hot UDDS (bags 3+2), 40 CFR 600.113.
FTP_COLD_WEIGHT = 0.43
FTP_HOT_WEIGHT = 0.57
#: Test-cell (and soak) temperature of the FTP [degC]: 40 CFR 86.130 allows 20-30 degC;
#: 22 degC is inside that range, FASTSim's reference ambient, and the thermal sets' cabin
#: set-point, so the (dyno-irrelevant) HVAC stays off.
FTP_CELL_TEMP_C = 22.0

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

#: Fraction of the weight on the driven axle(s) by drive code.  FASTSim's traction limit
#: ``mu f g / (1 + h mu / L)`` is written for front drive (weight moves off the driven axle
#: under acceleration).  Front drive: FASTSim's 0.61.  Rear drive (and part-time 4WD, driven
#: on the rear axle on the dyno): ~50 % static rear load, on which weight moves *onto* the
#: driven axle, ``0.5 / (1 - h mu / L)``, expressed in FASTSim's formula as
#: ``0.5 (1 + h mu / L) / (1 - h mu / L)`` = 0.67 with the default h = 0.53 m, mu = 0.7,
#: L = 2.6 m.  All-wheel and 4-wheel drive: every wheel driven, 1.0.
_DRIVE_AXLE_FRAC = {"F": 0.61, "R": 0.67, "P": 0.67, "A": 1.0, "4": 1.0}

# --------------------------------------------------------------------------- column map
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
}
_REQUIRED = [c for c in VARIABLE_MAP if c not in ("# of Cylinders and Rotors", "FE_UNIT")]


class Procedure(enum.IntEnum):
    """Test procedures validated (the list's ``Test Category``; COLD_FTP = its "Cold CO" FTP)."""

    FTP = 0
    HWFET = 1
    US06 = 2
    COLD_FTP = 3


#: Test Category -> procedure (SC03 and charge-depleting tests are not modelled).
_CATEGORY = {"FTP": Procedure.FTP, "HWY": Procedure.HWFET, "US06": Procedure.US06}
_FUEL_GASOLINE = ("Tier 2 Cert Gasoline", "Tier 3 E10 Premium Gasoline (9 RVP @Low Alt.)",
                  "Cold CO Regular (Tier 2)", "Cold CO Premium (Tier 2)",
                  "Cold CO E10 Premium Gasoline (Tier 3)")
_FUEL_DIESEL = ("Federal Cert Diesel 7-15 PPM Sulfur", "Cold CO Diesel 7-15 ppm Sulfur")
#: Ambient of the cold FTP ("Cold CO", 40 CFR 86.230 / 1066.710: 20 degF) [degC].
COLD_FTP_TEMP_C = units.f_to_c(20.0)
_HYBRID_RX = re.compile(r"(\bhybrid\b|\bhev\b|\bfhev\b|\bprius\b|^ioniq$|^niro$|\binsight\b|\bvenza\b|\bsienna\b|\b\d{3}h\b)", re.I)
_PLUGIN_RX = re.compile(r"(\bphev\b|\bprime\b|e-hybrid|plug-in|\bphv\b|\b\d{3}h\+)", re.I)
#: Sanity range of a test's fuel economy [mpg]; values outside are data errors (999, 0).
_FE_RANGE_MPG = (3.0, 150.0)


# --------------------------------------------------------------------------- reading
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
               "displacement_l", "cylinders"]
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
    return df


# --------------------------------------------------------------------------- road load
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


# --------------------------------------------------------------------------- FTP weighting
def ftp_weighted_fe(
    fe_bag1: float, fe_bag2: float, fe_bag3: float, dist_bag1_mi: float, dist_bag2_mi: float,
    dist_bag3_mi: float | None = None,
) -> float:
    """FTP-75 weighted fuel economy from the three bags.

    ``FC = 0.43 (F1 + F2) / (D1 + D2) + 0.57 (F3 + F2) / (D3 + D2)`` with bag fuel
    ``F_i = D_i / FE_i`` (40 CFR 600.113: the cold-start UDDS = bags 1+2, the hot UDDS =
    bags 3+2, bag 2 counted in both); ``FE = 1 / FC``.

    Parameters
    ----------
    fe_bag1, fe_bag2, fe_bag3 : float
        Bag fuel economies [mi per gallon or per gge].
    dist_bag1_mi, dist_bag2_mi : float
        Bag distances [mi]; bag 3 drives the bag-1 trace (``dist_bag3_mi`` = bag 1 if None).

    Returns
    -------
    float
        Weighted fuel economy [same unit as the bags].
    """
    d1, d2 = dist_bag1_mi, dist_bag2_mi
    d3 = d1 if dist_bag3_mi is None else dist_bag3_mi
    f1, f2, f3 = d1 / fe_bag1, d2 / fe_bag2, d3 / fe_bag3
    fc = FTP_COLD_WEIGHT * (f1 + f2) / (d1 + d2) + FTP_HOT_WEIGHT * (f3 + f2) / (d3 + d2)
    return 1.0 / fc


# --------------------------------------------------------------------------- fleet import
@dataclass(frozen=True)
class EpaFleet:
    """Result of :func:`build_fleet`.

    Attributes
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
_CONFIG_KEY = ["make", "model", "test_vehicle_id", "config", "etw_lb", "rated_hp", "a_lbf",
               "b_lbf_per_mph", "c_lbf_per_mph2", "gears", "trans_code", "drive_code"]


def _harmonic_mean(values: Iterable[float]) -> float:
    vals = [v for v in values if v is not None and math.isfinite(v)]
    if not vals:
        return math.nan
    return len(vals) / sum(1.0 / v for v in vals)


def nameplate_family(make: str, model: str) -> str:
    """Make + first word of the model, upper case: ``"TOYOTA CAMRY"`` for "CAMRY HYBRID LE"."""
    words = re.split(r"[\s/_-]+", model.strip().upper())
    return f"{make.strip().upper()} {words[0] if words else ''}".strip()


def _split_of(make: str, model: str) -> str:
    """Stable pseudo-random half split by nameplate family (:func:`nameplate_family`), so
    that variants of one nameplate (2WD / 4WD, trims, repeat test vehicles) never sit on both
    sides of the fit / holdout split."""
    digest = hashlib.sha256(nameplate_family(make, model).encode("utf-8")).digest()
    return "fit" if digest[0] % 2 == 0 else "holdout"


def _fe_ok(v: float) -> bool:
    return v is not None and math.isfinite(v) and _FE_RANGE_MPG[0] <= v <= _FE_RANGE_MPG[1]


def _test_usable(row) -> str | None:
    """None if the test is used, else the reason it is skipped."""
    if row.category not in _CATEGORY:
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
    """
    if any(f == "Electricity" for f in fuels):
        return "battery-electric: battery capacity and motor map are not in the test-car list"
    if any(c == "CD" for c in categories) or _PLUGIN_RX.search(model):
        return "plug-in hybrid: battery capacity is not in the list and charge-depleting tests are not modelled"
    if any(f.startswith("Hydrogen") for f in fuels):
        return "fuel-cell vehicle: stack and battery sizes are not in the list"
    if _HYBRID_RX.search(model) and not re.search(r"\bmhev\b", model, re.I):
        return Powertrain.HEV
    return Powertrain.CONV


def trans_group(trans_code: str, gears: int) -> str:
    """Transmission group used by the transmission-dependent engine map.

    ``"CVT"`` for continuously variable (codes CVT, SCV, and single-ratio hybrids), else a
    gear-count band ``"<=6"``, ``"7-8"``, ``"9-10"`` (report section 3.2: more gears keep the
    engine nearer its efficient region).
    """
    if trans_code in ("CVT", "SCV") or gears <= 1:
        return "CVT"
    if gears <= 6:
        return "<=6"
    if gears <= 8:
        return "7-8"
    return "9-10"


#: Residual map groups of the gear-count model: the Vehicle-level transmission model
#: (``Vehicle.trans_num_gears``) explains the stepped gear counts; what it does not explain is
#: fitted once for all stepped transmissions (``"stepped"``) and once for the CVTs (``"CVT"``).
RESIDUAL_GROUPS = ("CVT", "stepped")


def gear_count(trans_group_name: str, gears: float) -> int | None:
    """``Vehicle.trans_num_gears`` for a tested transmission: ``None`` for a CVT (no gear
    count; the model's map stays FASTSim's), else the gear count clipped to the range the
    Vehicle-level model is defined for (:data:`fastsim_panel.vehicle.TRANS_GEARS_MIN` ..
    ``TRANS_GEARS_MAX``)."""
    from fastsim_panel.vehicle import TRANS_GEARS_MAX, TRANS_GEARS_MIN

    if trans_group_name == "CVT" or not math.isfinite(float(gears)):
        return None
    return int(min(max(int(gears), TRANS_GEARS_MIN), TRANS_GEARS_MAX))


def residual_group(trans_group_name: str) -> str:
    """Residual-map group (:data:`RESIDUAL_GROUPS`) of a transmission group."""
    return "CVT" if trans_group_name == "CVT" else "stepped"


#: Transmission groups of :func:`trans_group`, fewest gears first.
TRANS_GROUPS = ("CVT", "<=6", "7-8", "9-10")


class TransModel(enum.IntEnum):
    """How EXTENDED physics models the transmission's effect on the engine map.

    GROUP_MAPS
        One fitted engine-map correction per :func:`trans_group` (:data:`DEFAULT_TRANS_MAPS`),
        no gear count.
    GEARS_POOLED
        The Vehicle-level gear-count model (``Vehicle.trans_num_gears`` = the tested gear
        count, stepped transmissions) plus a residual map per :data:`RESIDUAL_GROUPS` (all
        stepped transmissions together; the CVTs).
    GEARS_GROUP
        The gear-count model plus a residual map per :func:`trans_group`.
    """

    GROUP_MAPS = 0
    GEARS_POOLED = 1
    GEARS_GROUP = 2


def map_group(trans_model: TransModel, trans_group_name: str) -> str:
    """Key of the fitted map a transmission group uses under ``trans_model``."""
    return residual_group(trans_group_name) if trans_model is TransModel.GEARS_POOLED else trans_group_name


def map_groups(trans_model: TransModel) -> tuple[str, ...]:
    """All map keys of ``trans_model``."""
    return RESIDUAL_GROUPS if trans_model is TransModel.GEARS_POOLED else TRANS_GROUPS


def extended_vehicle(vehicle: Vehicle, trans_group_name: str, gears: float,
                     maps: dict[str, Sequence[float]], trans_model: TransModel) -> Vehicle:
    """The vehicle as EXTENDED physics runs it (conventional vehicles): with the gear count
    (``trans_num_gears``, :func:`gear_count`) unless ``trans_model`` is GROUP_MAPS, and the
    fitted map (:func:`transmission_map`) of its :func:`map_group` from ``maps``."""
    v = vehicle
    if trans_model is not TransModel.GROUP_MAPS:
        v = v.replace(trans_num_gears=gear_count(trans_group_name, gears))
    grp = map_group(trans_model, trans_group_name)
    return transmission_map(v, maps[grp]) if grp in maps else v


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


def build_fleet(df: "pd.DataFrame", min_tests: int = 1) -> EpaFleet:
    """Build one base vehicle per tested configuration of a test-car list.

    Parameters
    ----------
    df : pandas.DataFrame
        Output of :func:`read_test_cars`.
    min_tests : int
        Minimum number of usable tests for a configuration to become a vehicle.

    Returns
    -------
    EpaFleet
        Vehicles, their measured values, rejected configurations and skipped tests.
    """
    import pandas as pd

    df = df.copy()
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
        if isinstance(pt, str):
            rejected.append({"name": name, "csv_rows": csv_rows, "reason": pt})
            continue
        reasons = []
        if not (c.etw_lb > 0):
            reasons.append(f"equivalent test weight {c.etw_lb} lb must be > 0")
        if not (c.rated_hp >= 20):
            reasons.append(f"rated power {c.rated_hp} hp must be >= 20")
        if not (0.5 <= c.displacement_l <= 9.0):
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
        usable = []
        for r in g.itertuples():
            why = _test_usable(r)
            if why is None:
                usable.append(r)
            else:
                skipped.append({"csv_row": r.csv_row, "name": name, "reason": why})
        fuels = {("diesel" if r.fuel in _FUEL_DIESEL else "gasoline") for r in usable}
        if len(fuels) > 1:
            reasons.append("tested on both gasoline and diesel")
        if len(usable) < min_tests:
            reasons.append(f"{len(usable)} usable FTP/HWY/US06 gasoline or diesel tests (< {min_tests})")
        if reasons:
            rejected.append({"name": name, "csv_rows": csv_rows, "reason": "; ".join(reasons)})
            continue
        fuel_kind = fuels.pop()
        to_gge = 1.0 if fuel_kind == "gasoline" else units.KWH_PER_GGE / KWH_PER_GAL_DIESEL
        meas = dict(_MEASURED)
        by_proc: dict[Procedure, list] = {}
        for r in usable:
            proc = Procedure.COLD_FTP if r.procedure_desc == "Cold CO" else _CATEGORY[r.category]
            by_proc.setdefault(proc, []).append(r)
        for proc, prefix in ((Procedure.FTP, "meas_"), (Procedure.COLD_FTP, "meas_cold_")):
            if proc in by_proc:
                ftp = by_proc[proc]
                meas[f"{prefix}ftp"] = _harmonic_mean(r.fe_mpg for r in ftp)
                for b in (1, 2, 3):
                    vals = [getattr(r, f"fe_bag{b}_mpg") for r in ftp]
                    meas[f"{prefix}bag{b}"] = _harmonic_mean(v for v in vals if _fe_ok(v))
        if Procedure.HWFET in by_proc:
            meas["meas_hwfet"] = _harmonic_mean(r.fe_mpg for r in by_proc[Procedure.HWFET])
        if Procedure.US06 in by_proc:
            meas["meas_us06"] = _harmonic_mean(r.fe_mpg for r in by_proc[Procedure.US06])
        meas = {k: (v * to_gge if v is not None and math.isfinite(v) else math.nan) for k, v in meas.items()}
        veh = _make_vehicle(name, c, pt, fuel_kind, drag, rr, frontal)
        vehicles.append(veh)
        rows.append({
            "name": name, "make": c.make, "model": c.model, "year": int(c.year),
            "test_vehicle_id": c.test_vehicle_id, "vehicle_class": c.vehicle_class,
            "powertrain": pt.value, "fuel_kind": fuel_kind, "trans_code": c.trans_code,
            "trans_type": c.trans_type, "gears": int(c.gears),
            "trans_group": trans_group(c.trans_code, int(c.gears)),
            "drive_code": c.drive_code, "drive": c.drive, "etw_lb": float(c.etw_lb),
            "rated_hp": float(c.rated_hp), "displacement_l": float(c.displacement_l),
            "a_lbf": float(c.a_lbf),
            "b_lbf_per_mph": float(c.b_lbf_per_mph), "c_lbf_per_mph2": float(c.c_lbf_per_mph2),
            "drag_coef": drag, "frontal_area_m2": frontal, "rr_coef": rr,
            "split": _split_of(c.make, c.model), "n_tests": len(usable),
            "csv_rows": ",".join(str(r.csv_row) for r in usable), **meas,
        })
    tests = pd.DataFrame(rows, columns=None if rows else ["name"])
    return EpaFleet(
        vehicles=vehicles, tests=tests,
        rejected=pd.DataFrame(rejected, columns=["name", "csv_rows", "reason"]),
        skipped_tests=pd.DataFrame(skipped, columns=["csv_row", "name", "reason"]),
    )


# --------------------------------------------------------------------------- fleet workbook
#: Sheets added to the fleet workbook beside the vehicle sheet.
TESTS_SHEET = "EPA tests"
REJECTED_SHEET = "EPA rejected"


def write_fleet_workbook(fleet: EpaFleet, path: str | Path, overwrite: bool = False) -> Path:
    """Write the fleet as a normal vehicle workbook plus the measured values.

    The ``Vehicles`` sheet is written by :func:`fastsim_panel.workbook.write_workbook` (so
    every other part of the tool reads it); sheet :data:`TESTS_SHEET` holds one row per
    vehicle with the descriptive columns and measured fuel economy [mpgge] of
    :attr:`EpaFleet.tests`, and :data:`REJECTED_SHEET` the configurations that could not make
    a vehicle, with the reason.  Written atomically (temporary file + ``os.replace``).
    """
    import os
    import tempfile

    import openpyxl

    from fastsim_panel import workbook

    path = Path(path)
    if path.exists() and not overwrite:
        raise InputError(Problem("output file already exists; choose a new name (or pass --overwrite)",
                                 file=str(path)))
    if not path.parent.exists():
        raise InputError(Problem(f"output folder '{path.parent}' does not exist", file=str(path)))
    fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=".xlsx", dir=path.parent)
    os.close(fd)
    try:
        workbook.write_workbook(fleet.vehicles, tmp, overwrite=True)
        wb = openpyxl.load_workbook(tmp)
        for title, frame in ((TESTS_SHEET, fleet.tests), (REJECTED_SHEET, fleet.rejected)):
            ws = wb.create_sheet(title)
            ws.append(list(frame.columns))
            for row in frame.itertuples(index=False):
                ws.append([None if isinstance(v, float) and math.isnan(v) else
                           (v.item() if hasattr(v, "item") else v) for v in row])
            ws.freeze_panes = "B2"
            for i, col in enumerate(frame.columns, start=1):
                ws.column_dimensions[openpyxl.utils.get_column_letter(i)].width = (
                    48 if col in ("name", "reason") else max(10, min(30, len(col) + 2)))
        workbook.save_atomic(wb, path, overwrite=overwrite)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return path


def read_fleet_workbook(path: str | Path) -> tuple[list[Vehicle], "pd.DataFrame"]:
    """Read a fleet workbook written by :func:`write_fleet_workbook`.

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
    for c in [*_MEASURED, "displacement_l", "gears"]:
        tests[c] = pd.to_numeric(tests[c], errors="coerce")
    unknown = [n for n in tests["name"] if n not in wbk.vehicles]
    if unknown:
        raise InputError([Problem(f"vehicle {n!r} is not in the vehicle sheet", file=str(path),
                                  sheet=TESTS_SHEET, column="name") for n in unknown[:10]])
    vehicles = [wbk.vehicles[n] for n in tests["name"]]
    return vehicles, tests.reset_index(drop=True)


# --------------------------------------------------------------------------- FTP-75
@dataclass(frozen=True)
class FtpResult:
    """Bag results of one FTP-75 simulation.

    Attributes
    ----------
    bag_mpgge : tuple of float
        Bags 1 (cold transient), 2 (stabilised), 3 (hot transient) [mpgge].
    bag_dist_mi : tuple of float
        Achieved bag distances [mi].
    bag_fuel_kwh : tuple of float
        Fuel energy per bag [kWh].
    weighted_mpgge : float
        FTP-75 weighted value (:func:`ftp_weighted_fe`) [mpgge].
    trace_miss_mps : float
        Largest shortfall of achieved vs target speed [m/s].
    """

    bag_mpgge: tuple[float, float, float]
    bag_dist_mi: tuple[float, float, float]
    bag_fuel_kwh: tuple[float, float, float]
    weighted_mpgge: float
    trace_miss_mps: float

    @property
    def hot_over_cold(self) -> float:
        """Bag 3 / bag 1 fuel economy: the cold-start penalty on the same trace [-]."""
        return self.bag_mpgge[2] / self.bag_mpgge[0]


def ftp75_cycle(udds: "Cycle | None" = None) -> "Cycle":
    """The FTP-75 schedule: UDDS, 10-minute soak standing still, bag-1 trace again.

    Bag windows (end times of ``time_s``): bag 1 (0, 505], bag 2 (505, 1369],
    soak (1369, 1969], bag 3 (1969, 2474].
    """
    from fastsim_panel.cycle import clip, concat, load_cycle

    udds = load_cycle("udds") if udds is None else udds
    return concat([udds, clip(udds, 0.0, FTP_BAG1_END_S)], soak_s=FTP_SOAK_S, name="ftp75")


def ftp_bag_windows(time_s: np.ndarray, udds_end_s: float) -> list[np.ndarray]:
    """Boolean step masks of bags 1, 2, 3 on an FTP-75 time axis (a step belongs to the bag
    in which it ends)."""
    t = np.asarray(time_s, float)
    soak_end = udds_end_s + FTP_SOAK_S
    return [(t > 0.0) & (t <= FTP_BAG1_END_S + 1e-9),
            (t > FTP_BAG1_END_S + 1e-9) & (t <= udds_end_s + 1e-9),
            (t > soak_end + 1e-9) & (t <= soak_end + FTP_BAG1_END_S + 1e-9)]


def ftp_from_trace(time_s: np.ndarray, fuel_kw: np.ndarray, dist_m: np.ndarray,
                   udds_end_s: float, trace_miss_mps: float = 0.0) -> FtpResult:
    """Bag results from the per-step trace of an FTP-75 run.

    Parameters
    ----------
    time_s : ndarray
        Time [s] of the :func:`ftp75_cycle` run.
    fuel_kw : ndarray
        Fuel power [kW] per step (held over the step ending at ``time_s[i]``, as FASTSim).
    dist_m : ndarray
        Cumulative achieved distance [m].
    udds_end_s : float
        End time of the first UDDS [s] (1369 for the EPA trace).
    """
    t = np.asarray(time_s, float)
    dt = np.diff(t, prepend=t[0])
    fuel_kwh_step = np.asarray(fuel_kw, float) * dt / units.S_PER_H
    step_m = np.diff(np.asarray(dist_m, float), prepend=0.0)
    fuel, dist = [], []
    for m in ftp_bag_windows(t, udds_end_s):
        fuel.append(float(fuel_kwh_step[m].sum()))
        dist.append(float(step_m[m].sum()) / units.M_PER_MI)
    mpgge = tuple(d / (f / units.KWH_PER_GGE) if f > 0 else math.inf for d, f in zip(dist, fuel, strict=True))
    weighted = ftp_weighted_fe(*mpgge, dist[0], dist[1], dist[2])
    return FtpResult(mpgge, tuple(dist), tuple(fuel), weighted, float(trace_miss_mps))


# --------------------------------------------------------------------------- physics variants
class Physics(enum.IntEnum):
    """Model variants compared against the measurements.

    BASE
        FASTSim-equivalent base physics: isothermal (warm) engine, default maps.
    THERMAL
        BASE + the thermal model with its bundled default set for the vehicle class
        (``car_si``: the report's Table 3 warm-up model of a 2.5 L engine, for every engine):
        bag 1 starts with the engine soaked at the test-cell temperature
        (:data:`FTP_CELL_TEMP_C`); HWFET and US06 are run warm, as EPA runs them after a
        warm-up drive.
    EXTENDED
        The thermal cold start with the engine's own size (:func:`engine_thermal_params`:
        thermal mass and size from the list's displacement, eq. 20 penalty strength fitted
        once for the fleet on the ``fit`` half) and the transmission-dependent engine map
        (:func:`transmission_map`: a load-dependent efficiency correction per transmission
        group, fitted on the ``fit`` half's warm tests; conventional vehicles only;
        :class:`TransModel` / :func:`extended_vehicle` for the gear-count alternatives).
    """

    BASE = 0
    THERMAL = 1
    EXTENDED = 2


#: Procedures of the validation table and the measured column each is compared with
#: (``cold_*``: the FTP at 20 degF, :data:`COLD_FTP_TEMP_C`).
PROCEDURE_COLUMNS = {"ftp": "meas_ftp", "bag1": "meas_bag1", "bag2": "meas_bag2",
                     "bag3": "meas_bag3", "hwfet": "meas_hwfet", "us06": "meas_us06",
                     "cold_ftp": "meas_cold_ftp", "cold_bag1": "meas_cold_bag1",
                     "cold_bag2": "meas_cold_bag2", "cold_bag3": "meas_cold_bag3"}
#: EXTENDED's fitted values, from ``python benchmarks/fleet_validation.py`` on the ``fit`` half
#: of the bundled 2022 list (conventional vehicles; see benchmarks/fleet_validation.md): the
#: engine-map multipliers per transmission group at :data:`MAP_KNOTS_FRAC`
#: (:func:`fit_transmission_maps`) and the eq. 20 cold-penalty strength
#: (:func:`fit_cold_start_strength`).  ``validate_fleet(refit=True)`` fits them again on the
#: fleet given.
DEFAULT_TRANS_MAPS: dict[str, tuple[float, ...]] = {
    "CVT": (1.3136, 1.1797, 1.1976, 1.1765, 0.9715, 1.0182, 1.0419),
    "<=6": (0.6758, 0.7893, 1.0863, 1.0728, 0.8782, 0.8772, 0.8774),
    "7-8": (0.8166, 0.9483, 1.2414, 1.1182, 0.9209, 0.9014, 0.9024),
    "9-10": (0.7294, 0.8611, 1.3056, 1.0701, 0.8784, 0.9195, 0.9242),
}
#: EXTENDED's residual engine-map multipliers on top of the Vehicle-level gear-count model
#: (:func:`extended_vehicle`), per :data:`RESIDUAL_GROUPS`, fitted on the ``fit`` half as
#: above (``fit_transmission_maps(trans_model=TransModel.GEARS_POOLED)``).  ``DEFAULT_TRANS_MAPS`` (one map per
#: transmission group, no gear count) is the earlier approach, kept for the comparison.
DEFAULT_RESIDUAL_MAPS: dict[str, tuple[float, ...]] = {
    "CVT": (1.3136, 1.1797, 1.1976, 1.1765, 0.9715, 1.0182, 1.0419),
    "stepped": (0.7747, 0.9136, 1.2511, 1.0924, 0.8841, 0.8804, 0.8820),
}
#: GEARS_GROUP's residual maps (gear-count model plus one residual per transmission group),
#: fitted the same way.
DEFAULT_GROUP_RESIDUAL_MAPS: dict[str, tuple[float, ...]] = {
    "CVT": (1.3136, 1.1797, 1.1976, 1.1765, 0.9715, 1.0182, 1.0419),
    "<=6": (0.6756, 0.7893, 1.0865, 1.0721, 0.8798, 0.8816, 0.8820),
    "7-8": (0.8168, 0.9483, 1.2410, 1.1195, 0.9162, 0.8926, 0.8932),
    "9-10": (0.7300, 0.8610, 1.3045, 1.0734, 0.8663, 0.8908, 0.8940),
}
#: Shipped map sets per transmission model.
DEFAULT_MAPS = {TransModel.GROUP_MAPS: DEFAULT_TRANS_MAPS, TransModel.GEARS_POOLED: DEFAULT_RESIDUAL_MAPS,
                TransModel.GEARS_GROUP: DEFAULT_GROUP_RESIDUAL_MAPS}
#: The transmission model EXTENDED uses by default.  benchmarks/fleet_validation.md compares the
#: three on the holdout half: the gear-count model with one stepped residual (GEARS_POOLED) is
#: clearly worse (FTP within 5 % 31.5 vs 37.9, HWFET 55.6 vs 59.1): the group differences the
#: fit finds sit at low output (0-4 %), where the gear-count model changes nothing, and are not
#: monotone in the gear count.  GEARS_GROUP ties GROUP_MAPS (FTP equal; HWFET within 5 % +0.5,
#: within 10 % -0.3 points, i.e. one or two vehicles), so the existing approach stays the default.
DEFAULT_TRANS_MODEL = TransModel.GROUP_MAPS
#: Eq. 20 cold-penalty strength fitted with the default transmission model and the key-off soak
#: (GEARS_GROUP: the same; GEARS_POOLED: 0.5173, within the fit's 0.006 resolution).
DEFAULT_COLD_START_STRENGTH = 0.5229
#: Displacement of the engine the bundled warm-up set was tuned on [L] (report Table 3:
#: 2011 Ford Fusion, 2.5 L).
REFERENCE_DISPLACEMENT_L = 2.5


def engine_thermal_params(vehicle: Vehicle, displacement_l: float, penalty_strength: float = 1.0):
    """The vehicle class's thermal set resized to the engine and with a scaled cold penalty.

    * Engine thermal mass scales with displacement (a geometrically similar engine: mass
      and heat capacity ~ swept volume) and its characteristic diameter with
      displacement^(1/3) (report eqs. 29-32 use both), from the 2.5 L reference engine of
      the bundled set.
    * The eq. 20 efficiency-temperature line ``f(T) = (a + b T) / (a + b T_w)`` (``T_w`` the
      thermostat start-to-open temperature) becomes ``1 - k (1 - f(T))``: the same shape and
      the same warm value 1, the cold loss scaled by ``k = penalty_strength``; in the set's
      terms ``a' = a + (1 - k) b T_w``, ``b' = k b``.

    Parameters
    ----------
    vehicle : Vehicle
    displacement_l : float
        Engine displacement [L].
    penalty_strength : float
        ``k`` in (0, 1.5] [-]; 1 = the bundled set's penalty.

    Returns
    -------
    fastsim_panel.thermal.ThermalParams
        Pass as ``thermal_params=`` to ``simulate``.
    """
    import dataclasses

    from fastsim_panel import thermal
    from fastsim_panel.conditions import Conditions

    if not (0.0 < penalty_strength <= 1.5):
        raise ValueError(f"penalty_strength must lie in (0, 1.5], got {penalty_strength}")
    p = thermal.resolve_param_set(vehicle, Conditions(thermal=True))
    size = float(displacement_l) / REFERENCE_DISPLACEMENT_L
    a, b, tw = p.fc_temp_eff_offset, p.fc_temp_eff_slope_per_k, p.tstat_open_start_c
    k = float(penalty_strength)
    return dataclasses.replace(
        p, name=f"{p.name} x{size:.2f} size, k={k:.3f}",
        fc_thermal_mass_kj_per_k=p.fc_thermal_mass_kj_per_k * size,
        fc_diameter_m=p.fc_diameter_m * size ** (1.0 / 3.0),
        fc_temp_eff_offset=a + (1.0 - k) * b * tw, fc_temp_eff_slope_per_k=k * b)


#: Output fractions [-] at which the transmission-dependent map correction is defined
#: (a subset of FASTSim's map points; linear in between, constant beyond 1).
MAP_KNOTS_FRAC = (0.0, 0.015, 0.04, 0.10, 0.20, 0.40, 1.0)
#: Output fractions of the corrected map handed to the engine: FASTSim's points plus a dense
#: grid, so the engine's linear interpolation of efficiency follows the correction closely.
_MAP_FRAC = np.union1d(np.union1d([0.0, 0.005, 0.015, 0.04, 0.06, 0.10, 0.14, 0.20, 0.40, 0.60, 0.80, 1.0],
                                  np.linspace(0.0, 0.2, 41)), np.linspace(0.2, 1.0, 17))
#: Peak efficiency allowed after correction [-] (the best production spark-ignition engines
#: reach ~0.40-0.41 brake thermal efficiency).
MAP_PEAK_EFF_MAX = 0.45


def _hat_weights(x: np.ndarray, knots: Sequence[float] = MAP_KNOTS_FRAC) -> np.ndarray:
    """Weights of piecewise-linear interpolation on ``knots`` [shape (len(x), len(knots))]."""
    k = np.asarray(knots, float)
    x = np.clip(np.asarray(x, float), k[0], k[-1])
    j = np.clip(np.searchsorted(k, x, side="right") - 1, 0, len(k) - 2)
    u = (x - k[j]) / (k[j + 1] - k[j])
    w = np.zeros((len(x), len(k)))
    w[np.arange(len(x)), j] = 1.0 - u
    w[np.arange(len(x)), j + 1] += u
    return w


def transmission_map(vehicle: Vehicle, multipliers: float | Sequence[float]) -> Vehicle:
    """The vehicle with its engine map corrected for its transmission group.

    Report section 3.2 / Figure 17: the transmission (gear count, CVT) moves the engine's
    operating points, which FASTSim represents by transmission-dependent engine
    efficiency-vs-power curves "obtained empirically by relating FASTSim modeling results
    with real-world values".  Figure 17's curves are not available as numbers; here the
    correction is an efficiency multiplier ``m(x)`` of the output fraction ``x``, linear
    between :data:`MAP_KNOTS_FRAC`, fitted per transmission group
    (:func:`fit_transmission_maps`).  ``eff'(x) = eff(x) * m(x)``, scaled down if its peak
    exceeds :data:`MAP_PEAK_EFF_MAX`.

    Parameters
    ----------
    vehicle : Vehicle
    multipliers : float or sequence of float
        One multiplier [-] per knot, or one for all.
    """
    from fastsim_panel.vehicle import fc_eff_map

    frac0, eff0 = fc_eff_map(vehicle)
    m = np.broadcast_to(np.asarray(multipliers, float), (len(MAP_KNOTS_FRAC),))
    if not np.all(np.isfinite(m)) or np.any(m <= 0):
        raise ValueError(f"map multipliers must be positive, got {m}")
    frac = np.union1d(_MAP_FRAC, frac0)
    frac = frac[frac <= max(float(frac0[-1]), 1.0)]
    eff = np.interp(frac, frac0, eff0) * np.interp(frac, MAP_KNOTS_FRAC, m)
    peak = float(eff.max())
    if peak > MAP_PEAK_EFF_MAX:
        eff = eff * (MAP_PEAK_EFF_MAX / peak)
    return vehicle.replace(fc_eff_map=tuple(float(e) for e in eff),
                           fc_power_out_frac=tuple(float(f) for f in frac))


def map_features(vehicle: Vehicle, result, mask: np.ndarray | None = None) -> np.ndarray:
    """Fuel per mile [gge/mi] of a run split onto the map-correction knots.

    With the map corrected by ``m(x)``, the fuel of each step becomes ``fuel_t / m(x_t)``;
    writing ``g = 1/m`` linear between the knots, the run's fuel per mile is
    ``sum_k g_k F_k`` with ``F_k = sum_t w_k(x_t) fuel_t / distance`` (``w_k`` the
    interpolation weights): linear in ``g``.  ``mask`` selects steps (a bag).
    """
    t = np.asarray(result.time_s, float)
    dt = np.diff(t, prepend=t[0])
    step_m = np.diff(np.asarray(result.dist_m, float), prepend=0.0)
    fuel_gge = np.asarray(result.fuel_kw, float) * dt / units.S_PER_H / units.KWH_PER_GGE
    x = np.asarray(result.fc_out_kw, float) / vehicle.fc_max_power_kw
    if mask is None:
        mask = np.ones(len(t), bool)
    dist_mi = float(step_m[mask].sum()) / units.M_PER_MI
    return (_hat_weights(x[mask]) * fuel_gge[mask, None]).sum(axis=0) / dist_mi


def fit_transmission_maps(
    vehicles: Sequence[Vehicle], tests: "pd.DataFrame", smoothness: float = 0.003,
    min_rows: int = 40, progress: bool = False, trans_model: TransModel | None = None,
) -> dict[str, tuple[float, ...]]:
    """Engine-map multipliers per transmission group, fitted on the ``fit`` half.

    ``trans_model`` (default :data:`DEFAULT_TRANS_MODEL`): with a gear-count model every
    stepped transmission first gets the Vehicle-level model (``trans_num_gears``,
    :func:`gear_count`) and the multipliers are the *residual* per :func:`map_groups`; with
    GROUP_MAPS one map per :func:`trans_group` and no gear count.

    For every conventional ``fit`` vehicle the warm procedures (FTP bag 2 and bag 3, HWFET,
    US06: no cold start in them) are simulated once (base physics, plus the gear count), and their fuel is
    split onto the knots (:func:`map_features`).  Per group, ``g = 1/m`` minimises the
    squared relative fuel-consumption error ``sum (F g / y - 1)^2`` (``y`` the measured
    gge/mi) plus ``smoothness * n * sum (g_k+1 - g_k)^2`` (n = number of rows), a linear
    least-squares problem.  A group with fewer than ``min_rows`` rows gets the pooled fit.

    Returns
    -------
    dict
        group -> efficiency multipliers at :data:`MAP_KNOTS_FRAC` [-].
    """
    from tqdm import tqdm

    from fastsim_panel.engine import simulate

    trans_model = DEFAULT_TRANS_MODEL if trans_model is None else TransModel(trans_model)
    cycles = _load_cycles()
    t = tests.reset_index(drop=True)
    feats, ys, groups = [], [], []
    sel = np.flatnonzero(((t["split"] == "fit") & (t["powertrain"] == Powertrain.CONV.value)).to_numpy())
    for i in tqdm(sel, desc="transmission-map fit", disable=not progress, leave=False):
        veh, row = vehicles[i], t.loc[i]
        grp = map_group(trans_model, row["trans_group"])
        if trans_model is not TransModel.GROUP_MAPS:
            veh = veh.replace(trans_num_gears=gear_count(row["trans_group"], row["gears"]))
        if any(math.isfinite(row[c]) for c in ("meas_bag2", "meas_bag3")):
            res = simulate(veh, cycles.ftp75)
            win = ftp_bag_windows(res.time_s, cycles.udds_end_s)
            for col, m in (("meas_bag2", win[1]), ("meas_bag3", win[2])):
                if math.isfinite(row[col]):
                    feats.append(map_features(veh, res, m))
                    ys.append(1.0 / row[col])
                    groups.append(grp)
        for col, cyc in (("meas_hwfet", cycles.hwfet), ("meas_us06", cycles.us06)):
            if math.isfinite(row[col]):
                feats.append(map_features(veh, simulate(veh, cyc)))
                ys.append(1.0 / row[col])
                groups.append(grp)
    if not feats:
        raise ValueError("no conventional 'fit' vehicle with a warm measured procedure")
    f_all, y_all, g_all = np.array(feats), np.array(ys), np.array(groups)
    nk = len(MAP_KNOTS_FRAC)
    diff = np.diff(np.eye(nk), axis=0)

    def solve(mask: np.ndarray) -> tuple[float, ...]:
        a = f_all[mask] / y_all[mask, None]
        n = int(mask.sum())
        lhs = np.vstack([a, math.sqrt(smoothness * n) * diff])
        rhs = np.r_[np.ones(n), np.zeros(nk - 1)]
        g, *_ = np.linalg.lstsq(lhs, rhs, rcond=None)
        if np.any(g <= 0):
            raise ValueError(f"map fit gave non-positive fuel multipliers {g}; increase smoothness")
        return tuple(float(v) for v in 1.0 / g)

    pooled = solve(np.ones(len(y_all), bool))
    return {grp: (solve(g_all == grp) if np.sum(g_all == grp) >= min_rows else pooled)
            for grp in map_groups(trans_model)}


# --------------------------------------------------------------------------- fleet validation
_META = ["make", "model", "powertrain", "trans_group", "trans_code", "gears", "drive_code",
         "vehicle_class", "fuel_kind", "split"]


@dataclass(frozen=True)
class _Cycles:
    ftp75: "Cycle"
    udds_end_s: float
    hwfet: "Cycle"
    us06: "Cycle"


def _load_cycles() -> _Cycles:
    from fastsim_panel.cycle import load_cycle

    udds = load_cycle("udds")
    return _Cycles(ftp75_cycle(udds), float(udds.time_s[-1]), load_cycle("hwfet"), load_cycle("us06"))


def run_ftp75(vehicle: Vehicle, cycles: _Cycles | None = None, key_off: bool = True,
              **conditions) -> FtpResult:
    """Simulate the FTP-75 (:func:`ftp75_cycle`) and return its bags.

    ``conditions`` go to :func:`fastsim_panel.engine.simulate`; for a real cold start pass
    ``thermal=True, ambient_temp_c=T, init_temp_c=T`` (engine soaked in the cell).

    The 10-minute soak is key-off (40 CFR 86.135: engine off).  The engine kernel has no
    key-off, so it idles through the soak; with ``key_off`` and the thermal model on, the
    run's thermal state is re-driven (:func:`key_off_fuel_kw`) with the engine off during
    the soak -- no fuel, no heat, the engine and catalyst cooling towards the cell -- and
    bag 3's fuel is that of the engine as warm as it is after the soak.  Soak fuel is never
    counted in any bag.  ``key_off=False``: the engine idles through the soak and stays warm.
    """
    from fastsim_panel.engine import simulate

    cycles = _load_cycles() if cycles is None else cycles
    res = simulate(vehicle, cycles.ftp75, **conditions)
    fuel_kw = res.fuel_kw
    if key_off and res.temps:
        fuel_kw = key_off_fuel_kw(vehicle, res, cycles.udds_end_s, **conditions)
    return ftp_from_trace(res.time_s, fuel_kw, res.dist_m, cycles.udds_end_s,
                          res.summary.get("trace_miss_mps") or 0.0)


def key_off_fuel_kw(vehicle: Vehicle, result, udds_end_s: float, **conditions) -> np.ndarray:
    """Fuel power [kW] of an FTP-75 thermal run with the engine switched off during the soak.

    The kernel's run gives per step the engine's shaft power, the efficiency factor it used
    (eq. 20, ``temps["fc_eff_factor"]``) and hence the warm-engine fuel power
    ``fuel_kw * factor``.  Those traces, with shaft power, fuel and battery / motor losses
    set to zero inside the soak (key-off), drive the thermal model again from the same
    initial state (:func:`fastsim_panel.thermal.simulate_on_trace`, the kernel's step order):
    outside the soak's influence the result equals the kernel's; after it, bag 3 starts
    from the cooled engine instead of one kept warm by idling.

    Limitation: the shaft power is the kernel's, so an HVAC load that would differ after the
    soak (cabin cooled at key-off) is not fed back; at the 22 degC cell the HVAC is off.
    """
    from fastsim_panel import thermal
    from fastsim_panel.conditions import Conditions

    cond = Conditions.from_kwargs(**conditions)
    t = np.asarray(result.time_s, float)
    dt = np.diff(t)
    if not np.allclose(dt, dt[0], rtol=0.0, atol=1e-9):
        raise ValueError("key-off re-drive needs a constant time step")
    soak = (t > udds_end_s + 1e-9) & (t <= udds_end_s + FTP_SOAK_S + 1e-9)
    on = ~soak
    factor = np.asarray(result.temps["fc_eff_factor"], float)
    warm_kw = np.asarray(result.fuel_kw, float) * factor * on
    fc_out_kw = np.asarray(result.fc_out_kw, float) * on
    ess_loss_kw = np.asarray(result.ess_loss_kw, float) * on
    mc_loss_kw = (np.asarray(result.mc_elec_in_kw, float) - np.asarray(result.mc_out_kw, float)) * on
    ambient = cond.ambient_temp_c
    trace = thermal.simulate_on_trace(
        np.asarray(result.speed_mps, float), fc_out_kw, warm_kw,
        param_set=thermal.resolve_param_set(vehicle, cond), powertrain=vehicle.powertrain,
        ambient_temp_c=ambient, init_temp_c=cond.init_temp_c, solar_w_per_m2=cond.solar_w_per_m2,
        ess_loss_kw=ess_loss_kw, mc_loss_kw=mc_loss_kw, dt_s=float(dt[0]))
    return trace.fuel_kw


_FTP_NAMES = ("ftp", "bag1", "bag2", "bag3")
_COLD_NAMES = tuple(f"cold_{n}" for n in _FTP_NAMES)


def _simulate_procedures(vehicle: Vehicle, cycles: _Cycles, ftp_conditions: dict | None,
                         procedures: Iterable[str], cold_conditions: dict | None = None,
                         ) -> dict[str, tuple[float, float]]:
    """Modelled mpgge and trace miss [m/s] per procedure for one vehicle.

    ``ftp_conditions`` for the FTP at the cell temperature; ``cold_conditions`` for the
    20 degF FTP (``None``: the model has no temperature, the cold FTP equals the FTP).
    """
    from fastsim_panel.engine import simulate

    procedures = set(procedures)
    out: dict[str, tuple[float, float]] = {}

    def ftp_into(prefix: str, cond: dict):
        ftp = run_ftp75(vehicle, cycles, **cond)
        for i, name in enumerate(("bag1", "bag2", "bag3")):
            out[prefix + name] = (ftp.bag_mpgge[i], ftp.trace_miss_mps)
        out[prefix + "ftp"] = (ftp.weighted_mpgge, ftp.trace_miss_mps)

    want_cold = bool(procedures & set(_COLD_NAMES))
    if ftp_conditions is not None and (procedures & set(_FTP_NAMES) or (want_cold and cold_conditions is None)):
        ftp_into("", ftp_conditions)
    if want_cold:
        if cold_conditions is not None:
            ftp_into("cold_", cold_conditions)
        elif "ftp" in out:
            out.update({f"cold_{n}": out[n] for n in _FTP_NAMES})
    for name in ("hwfet", "us06"):
        if name in procedures:
            r = simulate(vehicle, getattr(cycles, name))
            mpg = r.summary.get("mpgge")
            out[name] = (float(mpg) if mpg else math.nan, float(r.summary.get("trace_miss_mps") or 0.0))
    return out


def fit_cold_start_strength(
    vehicles: Sequence[Vehicle], tests: "pd.DataFrame", cell_temp_c: float = FTP_CELL_TEMP_C,
    cycles: _Cycles | None = None, max_vehicles: int = 150,
    trans_maps: dict[str, Sequence[float]] | None = None, progress: bool = False,
    trans_model: TransModel | None = None,
) -> tuple[float, float]:
    """Fleet-wide eq. 20 penalty strength ``k`` from the ``fit`` half's bag 3 / bag 1 ratio.

    Finds ``k`` (bisection, monotone: a larger ``k`` means a larger cold loss) such that the
    median modelled bag 3 / bag 1 fuel-economy ratio of the conventional ``fit`` vehicles,
    each with its displacement (:func:`engine_thermal_params`), equals their measured median.
    At most ``max_vehicles`` evenly spaced vehicles are simulated per trial, with their
    transmission model when ``trans_maps`` is given (as EXTENDED runs them,
    :func:`extended_vehicle` with ``trans_model``, default :data:`DEFAULT_TRANS_MODEL`).

    Returns
    -------
    k : float
        Penalty strength [-].
    measured_median : float
        The target: measured median bag 3 / bag 1 ratio of those vehicles [-].
    """
    from tqdm import tqdm

    cycles = _load_cycles() if cycles is None else cycles
    trans_model = DEFAULT_TRANS_MODEL if trans_model is None else TransModel(trans_model)
    t = tests.reset_index(drop=True)
    ok = ((t["split"] == "fit") & (t["powertrain"] == Powertrain.CONV.value)
          & np.isfinite(t["meas_bag1"]) & np.isfinite(t["meas_bag3"]))
    idx = np.flatnonzero(ok.to_numpy())
    if len(idx) == 0:
        raise ValueError("no conventional 'fit' vehicle with measured bags 1 and 3")
    idx = idx[np.linspace(0, len(idx) - 1, min(max_vehicles, len(idx))).round().astype(int)]
    target = float(np.median(t.loc[idx, "meas_bag3"] / t.loc[idx, "meas_bag1"]))

    fleet = {i: (extended_vehicle(vehicles[i], t.loc[i, "trans_group"], t.loc[i, "gears"], trans_maps, trans_model)
                 if trans_maps is not None else vehicles[i]) for i in idx}

    def median_ratio(k: float) -> float:
        ratios = []
        for i in tqdm(idx, desc=f"cold-start fit k={k:.3f}", disable=not progress, leave=False):
            p = engine_thermal_params(vehicles[i], t.loc[i, "displacement_l"], k)
            ftp = run_ftp75(fleet[i], cycles, thermal=True, ambient_temp_c=cell_temp_c,
                            init_temp_c=cell_temp_c, thermal_params=p)
            ratios.append(ftp.hot_over_cold)
        return float(np.median(ratios))

    lo, hi = 0.05, 1.5
    for _ in range(8):  # 8 halvings: k within 0.006 (ratio within ~0.002)
        mid = 0.5 * (lo + hi)
        if median_ratio(mid) > target:
            hi = mid
        else:
            lo = mid
    return 0.5 * (lo + hi), target


def validate_fleet(
    vehicles: Sequence[Vehicle],
    tests: "pd.DataFrame",
    physics: Sequence[Physics] = (Physics.BASE, Physics.THERMAL, Physics.EXTENDED),
    cell_temp_c: float = FTP_CELL_TEMP_C,
    trans_maps: dict[str, Sequence[float]] | None = None,
    cold_start_strength: float | None = None,
    refit: bool = False,
    progress: bool = True,
    trans_model: TransModel | None = None,
) -> tuple["pd.DataFrame", dict[str, float]]:
    """Simulate every vehicle on the procedures it was tested on, per physics variant.

    Parameters
    ----------
    vehicles : sequence of Vehicle
        The fleet (same order as ``tests``).
    tests : pandas.DataFrame
        :attr:`EpaFleet.tests` (or :func:`read_fleet_workbook`'s second result).
    physics : sequence of Physics
        Variants to run.
    cell_temp_c : float
        FTP test-cell and soak temperature [degC] for the thermal variants.
    trans_maps : dict, optional
        Engine-map multipliers (:func:`transmission_map`) per :func:`map_groups` key of
        ``trans_model``; default the shipped set of that model (:data:`DEFAULT_MAPS`), or
        :func:`fit_transmission_maps` on this fleet with ``refit``.
    cold_start_strength : float, optional
        Eq. 20 penalty strength of EXTENDED; default :data:`DEFAULT_COLD_START_STRENGTH`, or
        :func:`fit_cold_start_strength` on this fleet with ``refit``.
    refit : bool
        Fit EXTENDED's values on the ``fit`` half of this fleet instead of the defaults.
    progress : bool
        Show tqdm progress bars (stderr).
    trans_model : TransModel, optional
        How EXTENDED models the transmission (:class:`TransModel`); default
        :data:`DEFAULT_TRANS_MODEL`.

    Returns
    -------
    rows : pandas.DataFrame
        One row per vehicle x physics x procedure with a measured value: ``name``, the
        descriptive columns, ``physics`` (lower-case name), ``procedure`` (ftp, bag1, bag2,
        bag3, hwfet, us06, and cold_ftp, cold_bag1..3 for the 20 degF FTP: the thermal
        variants soak and run it at :data:`COLD_FTP_TEMP_C` with the cabin heater on and the
        road load at the cold air density, as 40 CFR 1066.710 runs it), ``modelled_mpgge``, ``measured_mpgge``, ``error_pct``
        (fuel-consumption error, positive = model uses more fuel), ``trace_miss_mps``.
        HEV bag rows are left out: a hybrid's bags shift charge between each other (EPA
        corrects only the whole test for the battery's net charge).
    fitted : dict
        What EXTENDED used: ``map_<group>_<knot>`` multipliers, ``cold_start_strength`` and,
        when refitted, ``measured_bag3_over_bag1_fit`` (empty if EXTENDED was not run).
    """
    import pandas as pd
    from tqdm import tqdm

    if len(vehicles) != len(tests):
        raise ValueError(f"{len(vehicles)} vehicles but {len(tests)} test rows")
    tests = tests.reset_index(drop=True)
    cycles = _load_cycles()
    physics = sorted(set(physics))
    trans_model = DEFAULT_TRANS_MODEL if trans_model is None else TransModel(trans_model)
    records: list[dict] = []
    fitted: dict[str, float] = {}
    test_rows = tests.to_dict("records")
    if Physics.EXTENDED in physics:
        if trans_maps is None:
            trans_maps = (fit_transmission_maps(vehicles, tests, progress=progress, trans_model=trans_model)
                          if refit else dict(DEFAULT_MAPS[trans_model]))
        if cold_start_strength is None:
            if refit:
                cold_start_strength, target = fit_cold_start_strength(
                    vehicles, tests, cell_temp_c, cycles, trans_maps=trans_maps, progress=progress,
                    trans_model=trans_model)
                fitted["measured_bag3_over_bag1_fit"] = target
            else:
                cold_start_strength = DEFAULT_COLD_START_STRENGTH
        for g, m in trans_maps.items():
            fitted.update({f"map_{g}_{k:g}": float(v) for k, v in zip(MAP_KNOTS_FRAC, m, strict=True)})
        fitted["cold_start_strength"] = float(cold_start_strength)

    def add(trow: dict, ph: Physics, results: dict):
        hev = trow["powertrain"] == Powertrain.HEV.value
        for proc, col in PROCEDURE_COLUMNS.items():
            meas = trow[col]
            if proc not in results or meas is None or not math.isfinite(meas):
                continue
            if hev and proc.startswith("bag"):
                continue
            mod, miss = results[proc]
            err = 100.0 * (meas / mod - 1.0) if math.isfinite(mod) and mod > 0 else math.nan
            records.append({"name": trow["name"], **{k: trow.get(k) for k in _META},
                            "physics": ph.name.lower(), "procedure": proc,
                            "modelled_mpgge": mod, "measured_mpgge": meas, "error_pct": err,
                            "trace_miss_mps": miss})

    warm_procs = ("hwfet", "us06")
    base_results: dict[int, dict] = {}
    for ph in physics:
        bar = tqdm(total=len(vehicles), desc=f"{ph.name.lower()} physics", unit="vehicle",
                   disable=not progress)
        for i, (veh, trow) in enumerate(zip(vehicles, test_rows, strict=True)):
            procs = [p for p, c in PROCEDURE_COLUMNS.items()
                     if trow[c] is not None and math.isfinite(trow[c])]
            cool = [p for p in procs if p not in warm_procs]
            warm = [p for p in procs if p in warm_procs]
            if ph is Physics.BASE:
                res = _simulate_procedures(veh, cycles, {}, procs)
                base_results[i] = res
                add(trow, ph, res)
                bar.update(1)
                continue
            v, p = veh, None
            if ph is Physics.EXTENDED:
                if trow["powertrain"] == Powertrain.CONV.value:
                    v = extended_vehicle(veh, trow["trans_group"], trow["gears"], trans_maps, trans_model)
                p = engine_thermal_params(veh, trow["displacement_l"], cold_start_strength)
            cond = dict(thermal=True, ambient_temp_c=cell_temp_c, init_temp_c=cell_temp_c, thermal_params=p)
            cold = dict(cond, ambient_temp_c=COLD_FTP_TEMP_C, init_temp_c=COLD_FTP_TEMP_C)
            res = _simulate_procedures(v, cycles, cond, cool, cold_conditions=cold)
            if ph is Physics.THERMAL and i in base_results:  # warm procedures: as BASE
                res.update({q: base_results[i][q] for q in warm})
            else:
                res.update(_simulate_procedures(v, cycles, None, warm))
            add(trow, ph, res)
            bar.update(1)
        bar.close()
    return pd.DataFrame.from_records(records), fitted


def summarize(rows: "pd.DataFrame", by: Sequence[str] = ("physics", "procedure")) -> "pd.DataFrame":
    """Share within 5 % / 10 % and error percentiles per group of validation rows.

    Returns one row per group: ``n``, ``within_5_pct``, ``within_10_pct`` (shares of
    ``|error_pct| <= 5`` / ``<= 10``, in %), ``median_error_pct``, ``median_abs_error_pct``,
    ``p5_error_pct``, ``p25_error_pct``, ``p75_error_pct``, ``p95_error_pct``.
    """
    import pandas as pd

    r = rows[np.isfinite(rows["error_pct"])]
    out = []
    for key, g in r.groupby(list(by), sort=False):
        e = g["error_pct"].to_numpy()
        a = np.abs(e)
        key = key if isinstance(key, tuple) else (key,)
        out.append({**dict(zip(by, key, strict=True)), "n": len(e),
                    "within_5_pct": 100.0 * float(np.mean(a <= 5.0)),
                    "within_10_pct": 100.0 * float(np.mean(a <= 10.0)),
                    "median_error_pct": float(np.median(e)),
                    "median_abs_error_pct": float(np.median(a)),
                    **{f"p{p}_error_pct": float(np.percentile(e, p)) for p in (5, 25, 75, 95)}})
    return pd.DataFrame(out)


def cold_start_penalty(rows: "pd.DataFrame") -> "pd.DataFrame":
    """Bag 3 / bag 1 fuel-economy ratio per vehicle, modelled vs measured, per physics.

    Returns
    -------
    pandas.DataFrame
        One row per vehicle x physics with both bags: ``name``, ``physics``,
        ``powertrain``, ``trans_group``, ``split``, ``modelled_ratio``, ``measured_ratio``.
    """
    import pandas as pd

    b = rows[rows["procedure"].isin(["bag1", "bag3"])]
    cols = ["name", "physics", "modelled_ratio", "measured_ratio", "powertrain", "trans_group", "split"]
    if b.empty:
        return pd.DataFrame(columns=cols)
    w = b.pivot_table(index=["name", "physics"], columns="procedure",
                      values=["modelled_mpgge", "measured_mpgge"], aggfunc="first").dropna()
    out = pd.DataFrame({
        "modelled_ratio": w[("modelled_mpgge", "bag3")] / w[("modelled_mpgge", "bag1")],
        "measured_ratio": w[("measured_mpgge", "bag3")] / w[("measured_mpgge", "bag1")],
    }).reset_index()
    meta = rows.drop_duplicates("name").set_index("name")[["powertrain", "trans_group", "split"]]
    return out.join(meta, on="name")[cols]


def per_nameplate(rows: "pd.DataFrame") -> "pd.DataFrame":
    """Median error per make + model (all its tested configurations) per physics and
    procedure: a histogram that counts each nameplate once, however often it was tested."""
    r = rows[np.isfinite(rows["error_pct"])]
    return (r.groupby(["make", "model", "physics", "procedure"], sort=False)["error_pct"]
            .median().reset_index())


def fleet_points(rows: "pd.DataFrame", physics: str = "extended", procedure: str = "ftp") -> "pd.DataFrame":
    """One point per vehicle for a model-vs-measured scatter (the dashboard's Validation page).

    Parameters
    ----------
    rows : pandas.DataFrame
        :func:`validate_fleet` rows, or the ``validation.csv`` that ``validate-fleet`` writes.
    physics, procedure : str
        Which variant and procedure to show (e.g. ``"base"``, ``"hwfet"``).

    Returns
    -------
    pandas.DataFrame
        ``name`` (hover), ``make``, ``model``, ``powertrain``, ``gears``, ``trans_group``,
        ``drive_code`` (filters), ``modelled_mpgge``, ``measured_mpgge``, ``error_pct``,
        ``within_5``, ``within_10`` (bool).
    """
    r = rows[(rows["physics"] == physics) & (rows["procedure"] == procedure)]
    cols = ["name", "make", "model", "powertrain", "gears", "trans_group", "drive_code",
            "modelled_mpgge", "measured_mpgge", "error_pct"]
    out = r[cols].reset_index(drop=True).copy()
    out["within_5"] = out["error_pct"].abs() <= 5.0
    out["within_10"] = out["error_pct"].abs() <= 10.0
    return out
