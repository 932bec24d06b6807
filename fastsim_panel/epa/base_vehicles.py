"""Base vehicles: one :class:`~fastsim_panel.vehicle.Vehicle` from the few public fields of a tested configuration.

Equivalent test weight, rated power, fuel, transmission and drive come from the list (road
load: :mod:`~fastsim_panel.epa.road_load`); everything else takes the documented defaults
below, as the FASTSim Validation Report (section 4.2.2) builds its ~700 "partially vetted"
vehicles.  :func:`classify_powertrain` tells the powertrain from a configuration's name and
tests, :func:`trans_group` its transmission group.

References
----------
Gonder, J. et al., "FASTSim Validation Report", NREL/TP-5400-81097, 2021 (section 4.2.2).
"""

from __future__ import annotations

import re
from typing import Sequence

import numpy as np

from fastsim_panel import units
from fastsim_panel.vehicle import FcType, Powertrain, Vehicle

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


_HYBRID_RX = re.compile(r"(\bhybrid\b|\bhev\b|\bfhev\b|\bprius\b|^ioniq$|^niro$|\binsight\b|\bvenza\b|\bsienna\b|\b\d{3}h\b)", re.I)


_PLUGIN_RX = re.compile(r"(\bphev\b|\bprime\b|e-hybrid|plug-in|\bphv\b|\b\d{3}h\+)", re.I)


def classify_powertrain(model: str, fuels: Sequence[str], categories: Sequence[str]) -> Powertrain | str:
    """Powertrain of a tested configuration from its name and tests.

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
        :class:`~fastsim_panel.vehicle.Powertrain` ``CONV``, ``HEV``, ``PHEV`` or ``BEV``, or
        :data:`FCEV` for a fuel-cell vehicle (built as an HEV with the H2FC map).
    """
    if any(f == "Electricity" for f in fuels):
        return Powertrain.BEV
    if any(c == "CD" for c in categories) or _PLUGIN_RX.search(model):
        return Powertrain.PHEV
    if any(f.startswith("Hydrogen") for f in fuels):
        return FCEV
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
    SI map (docs/decisions/epa-phev-engine-map.md).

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
