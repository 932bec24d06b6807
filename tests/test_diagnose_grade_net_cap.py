"""The net climb a grade profile may have is bounded by roads, not by 1.5 % (issue #24).

The issue's LeafSpy drive: a fitted +177 m against +171 m of recorded GPS altitude was thrown away by
a 1.5 % cap on the trip's mean grade.  Through roads are built to at most 8-10 % sustained grade
(mountain passes), so a trip-mean climb of a few per cent is a road's; one of 12 % is none.
"""

import numpy as np

from fastsim_panel.diagnosis.context import EffectFit
from fastsim_panel.diagnosis.effects.road_grade import RoadGrade


def _profile_fit(net_climb_m: float, distance_m: float) -> EffectFit:
    elev = np.linspace(0.0, net_climb_m, 101)
    return EffectFit("road_grade", {}, {}, np.zeros(3), 1.0, np.ones(5),
                     {"elevation_m": elev, "distance_m": distance_m})


def test_recorded_size_climb_is_plausible():
    ok, why = RoadGrade().plausible(_profile_fit(177.0, 7000.0))  # 2.5 % on average
    assert ok, why


def test_climb_steeper_than_any_road_is_rejected():
    ok, _ = RoadGrade().plausible(_profile_fit(600.0, 5000.0))  # 12 % on average
    assert not ok
