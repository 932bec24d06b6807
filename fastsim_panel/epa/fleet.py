"""Fleet building: one base vehicle and its measured values per tested configuration of the list.

:func:`build_fleet` groups the list's tests by configuration, tells each configuration's
powertrain, keeps the tests it can compare (harmonic mean of repeats, corrected by their drive
quality: :mod:`~fastsim_panel.epa.drive_quality`), builds the vehicle
(:mod:`~fastsim_panel.epa.base_vehicles`) and lists what it rejects or skips, with the reason.
Every part of the list is built unless left out with ``exclude`` (:data:`FLEET_PARTS`).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import TYPE_CHECKING, Iterable

from fastsim_panel import units
from fastsim_panel.epa.base_vehicles import (
    FCEV,
    FRONTAL_AREA_M2_BY_CLASS,
    KWH_PER_GAL_DIESEL,
    KWH_PER_KG_H2,
    _make_vehicle,
    bev_vehicle,
    classify_powertrain,
    fcev_vehicle,
    phev_vehicle,
    trans_group,
)
from fastsim_panel.epa.drive_quality import MEASURED_VALUES, _procedure_value, _schedules
from fastsim_panel.epa.family import family_of, nameplate_key, split_of_family
from fastsim_panel.epa.road_load import road_load_to_drag_rr
from fastsim_panel.epa.testlist import (
    _CATEGORY,
    _FE_RANGE_MPG,
    _FUEL_DIESEL,
    _FUEL_GASOLINE,
    Procedure,
    _fe_ok,
)
from fastsim_panel.vehicle import Powertrain

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd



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
        fitted drag_coef / rr_coef), ``family`` and ``split`` ("fit" or "holdout", stable hash
        of the nameplate family, :func:`family_split`), ``csv_rows`` and the measured fuel
        economy [mpgge] per procedure: ``meas_ftp``, ``meas_bag1``, ``meas_bag2``, ``meas_bag3``,
        ``meas_hwfet``, ``meas_us06``, ``meas_cold_ftp``, ``meas_cold_bag1..3`` (the 20 degF
        "Cold CO" FTP), ``meas_sc03``, ``meas_cd_udds``, ``meas_cd_hwy`` (battery-electric, MPGe)
        (NaN where not tested), the drive-quality columns ``eer_*``, ``tractive_share_*``,
        ``eer_factor_*`` and the number of tests ``n_tests``.
    rejected : pandas.DataFrame
        ``name``, ``csv_rows``, ``reason``: configurations that could not make a vehicle.
    skipped_tests : pandas.DataFrame
        ``csv_row``, ``name``, ``reason``: single tests not used (E85, an SC03 left out, an
        analytically derived value, ...) of configurations that did make a vehicle.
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


#: Parts of a test-car list :func:`build_fleet` builds unless ``exclude`` names them.
FLEET_PARTS: dict[str, str] = {
    "sc03": "the SC03 air-conditioning tests",
    "bev": "battery-electric vehicles (their charge-depleting UDDS and highway tests)",
    "phev": "plug-in hybrids (their charge-sustaining tests)",
    "fcev": "fuel-cell vehicles (their hydrogen FTP and highway tests)",
}


def check_exclude(exclude: Iterable[str]) -> frozenset[str]:
    """The parts of :data:`FLEET_PARTS` to leave out, checked.

    Parameters
    ----------
    exclude : iterable of str
        Names of :data:`FLEET_PARTS` (case-insensitive).

    Returns
    -------
    frozenset of str

    Raises
    ------
    ValueError
        A name that is not a part (or a single string instead of a list of names).
    """
    if isinstance(exclude, str):
        raise ValueError(f"exclude must be a list of part names, not the string {exclude!r}")
    names = [str(x).strip().lower() for x in exclude]
    unknown = [x for x in names if x not in FLEET_PARTS]
    if unknown:
        raise ValueError(f"cannot exclude {', '.join(map(repr, unknown))}: the parts of a fleet are "
                         + ", ".join(f"{k} ({v})" for k, v in FLEET_PARTS.items()))
    return frozenset(names)


@dataclass(frozen=True)
class _Kind:
    """What a configuration is built as: its powertrain and which tests of it count."""

    powertrain: Powertrain
    bev: bool = False
    phev: bool = False
    fcev: bool = False


#: Part of :data:`FLEET_PARTS` of each powertrain that ``exclude`` can leave out, and its name.
_PART_OF = {Powertrain.BEV: ("bev", "battery-electric vehicle"), Powertrain.PHEV: ("phev", "plug-in hybrid"),
            FCEV: ("fcev", "fuel-cell vehicle")}


def _kind_of(c, g, exclude: frozenset[str]) -> _Kind | str:
    """The configuration's :class:`_Kind`, or why it is rejected (its part left out)."""
    pt = classify_powertrain(c.model, list(g["fuel"]), list(g["category"]))
    part, label = _PART_OF.get(pt, (None, ""))
    if part in exclude:
        return f"{label}: left out (exclude {part!r})"
    if pt == FCEV:
        return _Kind(Powertrain.HEV, fcev=True)
    return _Kind(pt, bev=pt is Powertrain.BEV, phev=pt is Powertrain.PHEV)


def _vehicle_problems(c, kind: _Kind) -> tuple[list[str], float, float, float]:
    """Why the configuration's fields cannot make a vehicle, and its road load: (reasons,
    drag coefficient, rolling-resistance coefficient, frontal area [m2])."""
    reasons = []
    if not (c.etw_lb > 0):
        reasons.append(f"equivalent test weight {c.etw_lb} lb must be > 0")
    if not (c.rated_hp >= 20) and not kind.fcev:  # a fuel cell's implausible power is replaced
        reasons.append(f"rated power {c.rated_hp} hp must be >= 20")
    if not (kind.bev or kind.fcev) and not (0.5 <= c.displacement_l <= 9.0):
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
    return reasons, drag, rr, frontal


def _usable_tests(g, name: str, kind: _Kind, sc03: bool, adfe: str, skipped: list) -> tuple[list, int]:
    """The configuration's tests that are compared, and how many were left out as analytically
    derived; appends every other test to ``skipped`` with the reason."""
    usable, n_adfe = [], 0
    for r in g.itertuples():
        why = _test_usable(r, sc03=sc03, bev=kind.bev, phev=kind.phev, fcev=kind.fcev)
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
    return usable, n_adfe


def _test_count_problems(kind: _Kind, usable: list, n_adfe: int, min_tests: int) -> list[str]:
    """Why the usable tests cannot validate a vehicle (two fuels, too few tests)."""
    reasons = []
    if len(_fuel_kinds(kind, usable)) > 1:
        reasons.append("tested on both gasoline and diesel")
    if len(usable) < min_tests and n_adfe:
        reasons.append(f"{len(usable)} measured tests (< {min_tests}): its {n_adfe} usable tests are "
                       "analytically derived (reported separately)")
    elif len(usable) < min_tests:
        reasons.append(f"{len(usable)} usable charge-depleting UDDS / highway tests (< {min_tests})" if kind.bev else
                       f"{len(usable)} usable hydrogen FTP / highway tests (< {min_tests})" if kind.fcev else
                       f"{len(usable)} usable charge-sustaining FTP/HWY/US06 tests (< {min_tests}); "
                       "the list's charge-depleting tests of plug-in hybrids carry no value" if kind.phev else
                       f"{len(usable)} usable FTP/HWY/US06 gasoline or diesel tests (< {min_tests})")
    return reasons


def _fuel_kinds(kind: _Kind, usable: list) -> set[str]:
    return {("electricity" if kind.bev else "hydrogen" if kind.fcev
             else "diesel" if r.fuel in _FUEL_DIESEL else "gasoline") for r in usable}


def _measured_values(c, kind: _Kind, usable: list, fuel_kind: str, schedules: dict,
                     eer_correction: bool) -> dict[str, float]:
    """The ``meas_*`` values [mpgge] and the drive-quality columns of a configuration's tests."""
    meas = dict(_MEASURED) | dict(_MEASURED_OPTIONAL)
    by_proc: dict[Procedure, list] = {}
    for r in usable:
        if kind.bev:
            proc = _CD_PROCEDURE[r.procedure_desc]
        elif r.category == "SC03":
            proc = Procedure.SC03
        else:
            proc = Procedure.COLD_FTP if r.procedure_desc == "Cold CO" else _CATEGORY[r.category]
        by_proc.setdefault(proc, []).append(r)
    dq: dict[str, float] = {}
    road_load = (c.a_lbf, c.b_lbf_per_mph, c.c_lbf_per_mph2, c.etw_lb)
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
    return meas | dq


def _make_kind(name: str, c, kind: _Kind, fuel_kind: str, drag: float, rr: float, frontal: float):
    """The configuration's vehicle and a note of what was substituted (empty if nothing)."""
    if kind.bev:
        return bev_vehicle(name, c, drag, rr, frontal)
    if kind.fcev:
        return fcev_vehicle(name, c, drag, rr, frontal)
    if kind.phev:
        return phev_vehicle(name, c, fuel_kind, drag, rr, frontal), ""
    return _make_vehicle(name, c, kind.powertrain, fuel_kind, drag, rr, frontal), ""


def _test_row(name: str, c, kind: _Kind, fuel_kind: str, road: tuple, family_split_: tuple, note: str,
              usable: list, meas: dict) -> dict:
    """The configuration's row of :attr:`EpaFleet.tests`."""
    drag, rr, frontal = road
    family, split = family_split_
    return {
        "name": name, "make": c.make, "model": c.model, "year": int(c.year),
        "test_vehicle_id": c.test_vehicle_id, "vehicle_class": c.vehicle_class,
        "powertrain": FCEV if kind.fcev else kind.powertrain.value, "fuel_kind": fuel_kind,
        "trans_code": c.trans_code, "trans_type": c.trans_type, "gears": int(c.gears),
        "trans_group": trans_group(c.trans_code, int(c.gears)),
        "drive_code": c.drive_code, "drive": c.drive, "etw_lb": float(c.etw_lb),
        "rated_hp": float(c.rated_hp), "displacement_l": float(c.displacement_l),
        "a_lbf": float(c.a_lbf),
        "b_lbf_per_mph": float(c.b_lbf_per_mph), "c_lbf_per_mph2": float(c.c_lbf_per_mph2),
        "drag_coef": drag, "frontal_area_m2": frontal, "rr_coef": rr,
        "family": family, "split": split, "note": note, "n_tests": len(usable),
        "adfe": bool(any(r.adfe for r in usable)),
        "csv_rows": ",".join(str(r.csv_row) for r in usable), **meas,
    }


def _configurations(df: "pd.DataFrame") -> tuple["pd.DataFrame", list]:
    """The list with the optional columns filled and the configuration key ``_key``, and its
    configurations' test groups in a deterministic order: make, model, then as in the file."""
    df = df.copy()
    if "adfe" not in df.columns:
        df["adfe"] = False
    if "adfe_test_number" not in df.columns:
        df["adfe_test_number"] = ""
    if "dt_eer_pct" not in df.columns:
        df["dt_eer_pct"] = math.nan
    df["_key"] = list(zip(*[df[k].astype(str) for k in _CONFIG_KEY], strict=True))
    order = df.groupby("_key", sort=False)["csv_row"].min().sort_values()
    groups = {k: g for k, g in df.groupby("_key", sort=False)}
    keys = sorted(order.index, key=lambda k: (groups[k]["make"].iloc[0].lower(),
                                              groups[k]["model"].iloc[0].lower(), order[k]))
    return df, [groups[k] for k in keys]


def build_fleet(df: "pd.DataFrame", min_tests: int = 1, exclude: Iterable[str] = (),
                adfe: str = MEASURED_VALUES["adfe"],
                eer_correction: bool = MEASURED_VALUES["eer_correction"]) -> EpaFleet:
    """Build one base vehicle per tested configuration of a test-car list.

    Every powertrain and procedure the list has is built unless ``exclude`` names it.

    Parameters
    ----------
    df : pandas.DataFrame
        Output of :func:`~fastsim_panel.epa.testlist.read_test_cars`.
    min_tests : int
        Minimum number of usable tests for a configuration to become a vehicle.
    exclude : iterable of str
        Parts of the list to leave out (:data:`FLEET_PARTS`): ``"sc03"`` skips the SC03
        air-conditioning tests (``meas_sc03``); ``"bev"`` rejects battery-electric vehicles,
        which are otherwise built (:func:`~fastsim_panel.epa.base_vehicles.bev_vehicle`) with
        their charge-depleting UDDS and highway tests (``meas_cd_udds``, ``meas_cd_hwy`` [MPGe
        from the wall]; rows whose value is kWh/100 mi, :func:`kwh_per_100mi_suspect`, are
        skipped with a ``unit error`` reason); ``"phev"`` rejects plug-in hybrids, otherwise
        built (:func:`~fastsim_panel.epa.base_vehicles.phev_vehicle`, powertrain ``PHEV``) with
        their charge-sustaining tests (their charge-depleting rows are skipped with the reason:
        in the 2022 list they carry no value); ``"fcev"`` rejects fuel-cell vehicles, otherwise
        built (:func:`~fastsim_panel.epa.base_vehicles.fcev_vehicle`, powertrain ``FCEV``) with
        their hydrogen FTP and highway tests (mi/kg, converted to mpgge).
    adfe : {"exclude", "only", "include"}
        Tests whose value is analytically derived (``Analytically Derived FE?`` = Yes: computed
        from another tested configuration, 40 CFR 600.006, not measured): ``exclude`` (skipped
        with the reason), ``only`` (the measured tests are skipped: a fleet to report them
        separately) or ``include`` (all tests, as the list is read).  The default is that of
        :data:`~fastsim_panel.epa.drive_quality.MEASURED_VALUES` (``exclude``).
    eer_correction : bool
        Correct each test's value (and bags) to the schedule it should have driven from its
        SAE J2951 Energy Economy Rating (:func:`~fastsim_panel.epa.drive_quality.eer_corrected_fe`)
        before the harmonic mean of repeats.  The columns ``eer_<col>`` (mean EER of the tests
        behind ``meas_<col>`` [%]), ``tractive_share_<col>`` (their mean tractive share [-]) and
        ``eer_factor_<col>`` (corrected over uncorrected harmonic mean [-]) are written either
        way.  The default is that of :data:`~fastsim_panel.epa.drive_quality.MEASURED_VALUES` (True).

    Returns
    -------
    EpaFleet
        Vehicles, their measured values, rejected configurations and skipped tests.

    Raises
    ------
    ValueError
        An unknown ``adfe`` or a name in ``exclude`` that is not in :data:`FLEET_PARTS`.
    """
    import pandas as pd

    if adfe not in ("exclude", "only", "include"):
        raise ValueError(f"adfe must be 'exclude', 'only' or 'include', not {adfe!r}")
    exclude = check_exclude(exclude)
    families = family_split(df)
    schedules = _schedules()
    df, groups = _configurations(df)
    vehicles, rows, rejected, skipped = [], [], [], []
    used_names: dict[str, int] = {}
    for g in groups:
        c = g.iloc[0]
        base = (f"{int(c.year)} {c.make} {c.model} ({c.trans_code}{int(c.gears)}, "
                f"{c.drive_code}, {int(c.etw_lb)} lb)")
        n = used_names.get(base, 0) + 1
        used_names[base] = n
        name = base if n == 1 else f"{base} #{n}"
        csv_rows = ",".join(str(r) for r in g["csv_row"])
        kind = _kind_of(c, g, exclude)
        if isinstance(kind, str):
            rejected.append({"name": name, "csv_rows": csv_rows, "reason": kind})
            continue
        reasons, drag, rr, frontal = _vehicle_problems(c, kind)
        usable, n_adfe = _usable_tests(g, name, kind, "sc03" not in exclude, adfe, skipped)
        reasons += _test_count_problems(kind, usable, n_adfe, min_tests)
        if reasons:
            rejected.append({"name": name, "csv_rows": csv_rows, "reason": "; ".join(reasons)})
            continue
        fuel_kind = _fuel_kinds(kind, usable).pop()
        meas = _measured_values(c, kind, usable, fuel_kind, schedules, eer_correction)
        veh, note = _make_kind(name, c, kind, fuel_kind, drag, rr, frontal)
        vehicles.append(veh)
        rows.append(_test_row(name, c, kind, fuel_kind, (drag, rr, frontal),
                              families[nameplate_key(c.make, c.model)], note, usable, meas))
    tests = pd.DataFrame(rows, columns=None if rows else ["name"])
    return EpaFleet(
        vehicles=vehicles, tests=tests,
        rejected=pd.DataFrame(rejected, columns=["name", "csv_rows", "reason"]),
        skipped_tests=pd.DataFrame(skipped, columns=["csv_row", "name", "reason"]),
    )
