"""The library of missing-physics effects a diagnosis can name: one module per effect.

Every effect is modelled through the engine's own run conditions
(:class:`fastsim_panel.conditions.Conditions`): fitting an effect means re-simulating the
recording's speed trace with that condition changed, never fitting a curve to the residual.
What an effect declares is :class:`.base.Effect`; :mod:`fastsim_panel.diagnosis.registry` holds
the effects a diagnosis tries, these built-in ones first, in the order of :data:`BUILTIN`.

Physical signature of each effect in the residual r(t) (design notes, table "Diagnosing a
mismatch"):

============================  ==========================================  ==============================
effect                        physics                                     signature in r(t)
============================  ==========================================  ==============================
cold_start                    lower engine efficiency until warm          positive, largest at the start,
                              (Validation Report eqs. 20, 29-32)          decays with cumulative fuel
hvac_load                     constant auxiliary power                    offset, present at standstill
road_grade                    m g sin(theta) v                            ~ v, changes sign along distance
added_mass                    m (a + g Crr) v                             concentrated in accelerations
air_density                   1/2 rho Cd A v^3                            ~ v^3, high speed
wind                          1/2 rho Cd A ((v+w)^2 - v^2) v              ~ v^2 w, high speed
rolling_resistance            Crr m g v                                   ~ v at all speeds
============================  ==========================================  ==============================

References
----------
Gonder, J. et al., "FASTSim Validation Report", NREL/TP-5400-81097, 2021, sec. 3.4, eqs. 29-33.
"""

from fastsim_panel.diagnosis.effects.added_mass import AddedMass
from fastsim_panel.diagnosis.effects.air_density import AirDensity
from fastsim_panel.diagnosis.effects.base import Effect, ScalarEffect
from fastsim_panel.diagnosis.effects.cold_start import ColdStart
from fastsim_panel.diagnosis.effects.hvac_load import HvacLoad
from fastsim_panel.diagnosis.effects.road_grade import RoadGrade
from fastsim_panel.diagnosis.effects.rolling_resistance import RollingResistance
from fastsim_panel.diagnosis.effects.wind import Wind

#: the built-in effects, in the order the search tries them (ties are broken by this order)
BUILTIN = (ColdStart(), HvacLoad(), RoadGrade(), AddedMass(), AirDensity(), Wind(), RollingResistance())
#: their names (the output vocabulary of a diagnosis without registered extras)
EFFECT_NAMES = tuple(e.name for e in BUILTIN)

__all__ = ["BUILTIN", "EFFECT_NAMES", "Effect", "ScalarEffect", "AddedMass", "AirDensity", "ColdStart", "HvacLoad",
           "RoadGrade", "RollingResistance", "Wind"]
