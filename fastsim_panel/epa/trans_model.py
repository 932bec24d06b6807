"""How EXTENDED physics models the transmission: map groups and the gear-count alternatives.

:class:`TransModel` selects one fitted engine-map correction per transmission group
(:data:`DEFAULT_TRANS_MODEL`) or the Vehicle-level gear-count model plus a residual map;
:func:`map_group` / :func:`map_groups` name the maps each uses, :data:`MAP_KNOTS_FRAC` the output
fractions they are defined at.
"""

from __future__ import annotations

import enum
import math

from fastsim_panel.epa.base_vehicles import TRANS_GROUPS

#: Residual map groups of the gear-count model: the Vehicle-level transmission model
#: (``Vehicle.trans_num_gears``) explains the stepped gear counts; what it does not explain is
#: fitted once for all stepped transmissions (``"stepped"``) and once for the CVTs (``"CVT"``).
RESIDUAL_GROUPS = ("CVT", "stepped")


def gear_count(trans_group_name: str, gears: float) -> int | None:
    """``Vehicle.trans_num_gears`` for a tested transmission: ``None`` for a CVT (no gear
    count; the model's map stays FASTSim's), else the gear count clipped to the range the
    Vehicle-level model is defined for (:data:`fastsim_panel.vehicle.TRANS_GEARS_MIN` ..
    ``TRANS_GEARS_MAX``).

    Parameters
    ----------
    trans_group_name : str
        :func:`~fastsim_panel.epa.base_vehicles.trans_group` of the transmission.
    gears : float
        Tested gear count [-] (NaN = not known).
    """
    from fastsim_panel.vehicle import TRANS_GEARS_MAX, TRANS_GEARS_MIN

    if trans_group_name == "CVT" or not math.isfinite(float(gears)):
        return None
    return int(min(max(int(gears), TRANS_GEARS_MIN), TRANS_GEARS_MAX))


def residual_group(trans_group_name: str) -> str:
    """Residual-map group (:data:`RESIDUAL_GROUPS`) of a transmission group.

    Parameters
    ----------
    trans_group_name : str
        :func:`~fastsim_panel.epa.base_vehicles.trans_group` of the transmission.

    Returns
    -------
    str
        ``"CVT"`` for the CVT group, ``"stepped"`` for every other.
    """
    return "CVT" if trans_group_name == "CVT" else "stepped"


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
    """Key of the fitted map a transmission group uses under ``trans_model``.

    Parameters
    ----------
    trans_model : TransModel
        How the transmission is modelled.
    trans_group_name : str
        :func:`~fastsim_panel.epa.base_vehicles.trans_group` of the transmission.

    Returns
    -------
    str
        :func:`residual_group` under GEARS_POOLED, else ``trans_group_name``.
    """
    return residual_group(trans_group_name) if trans_model is TransModel.GEARS_POOLED else trans_group_name


def map_groups(trans_model: TransModel) -> tuple[str, ...]:
    """All map keys of ``trans_model``.

    Parameters
    ----------
    trans_model : TransModel
        How the transmission is modelled.

    Returns
    -------
    tuple of str
        :data:`RESIDUAL_GROUPS` under GEARS_POOLED, else
        :data:`~fastsim_panel.epa.base_vehicles.TRANS_GROUPS`.
    """
    return RESIDUAL_GROUPS if trans_model is TransModel.GEARS_POOLED else TRANS_GROUPS


#: The transmission model EXTENDED uses by default: one fitted map per transmission group.  The
#: gear-count model leaves the low-output map differences the fit finds between the groups
#: unexplained (docs/decisions/epa-transmission-model.md).
DEFAULT_TRANS_MODEL = TransModel.GROUP_MAPS


#: Output fractions [-] at which the transmission-dependent map correction is defined
#: (a subset of FASTSim's map points; linear in between, constant beyond 1).
MAP_KNOTS_FRAC = (0.0, 0.015, 0.04, 0.10, 0.20, 0.40, 1.0)
