"""EXTENDED physics' fitted values, read from the data file shipped in the package.

``fastsim_panel/data/epa/fitted_corrections.json`` holds every value EXTENDED physics uses by
default that was fitted or chosen on data, each with its provenance: ``fitted_by`` (the
command that fits it again), ``fit_half`` (the half of the fleet it was fitted on: ``fit``;
the ``holdout`` half is never used) and what it was fitted on.  :func:`load_fitted_corrections`
reads and checks such a file; the ``DEFAULT_*`` constants below are the shipped file's values,
and ``validate_fleet(refit=True)`` fits them again on the fleet given.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

from fastsim_panel._data import data_path
from fastsim_panel.epa.base_vehicles import TRANS_GROUPS
from fastsim_panel.epa.trans_model import MAP_KNOTS_FRAC, RESIDUAL_GROUPS, TransModel
from fastsim_panel.errors import InputError, Problem

#: The shipped file of fitted values.
FITTED_CORRECTIONS_FILE = data_path("epa", "fitted_corrections.json")
#: The file format this module reads (the file's ``format``).
FORMAT = "fastsim_panel fitted EPA corrections 1"
#: Provenance fields every value carries.
PROVENANCE_FIELDS = ("what", "unit", "fitted_by", "fit_function", "fit_half", "fitted_on")
#: Key of each transmission model's map set in the file, and the map groups it must have.
MAP_KEYS = {TransModel.GROUP_MAPS: ("trans_maps_group_maps", TRANS_GROUPS),
            TransModel.GEARS_POOLED: ("trans_maps_gears_pooled", RESIDUAL_GROUPS),
            TransModel.GEARS_GROUP: ("trans_maps_gears_group", TRANS_GROUPS)}
#: Keys of the scalar values; of the amplitude pairs ``(engine_kw_per_l, drivetrain)``.
SCALAR_KEYS = ("tc_slip", "friction_kw_per_l", "reference_specific_power_kw_per_l", "cold_start_strength",
               "sc03_ac_cop", "fcev_fc_eff_mult")
PAIR_KEYS = ("cold_losses", "hybrid_cold_losses")
_PAIR_FIELDS = ("engine_kw_per_l", "drivetrain")


@dataclass(frozen=True)
class FittedCorrections:
    """EXTENDED physics' fitted values (see the module docstring for their provenance).

    Parameters
    ----------
    maps : dict
        :class:`~fastsim_panel.epa.trans_model.TransModel` -> map group -> engine-map
        multipliers [-] at :data:`~fastsim_panel.epa.trans_model.MAP_KNOTS_FRAC`.
    scalars : dict
        Key of :data:`SCALAR_KEYS` -> value (units in the file's ``unit``).
    pairs : dict
        Key of :data:`PAIR_KEYS` -> ``(engine_kw_per_l, drivetrain)`` cold-loss amplitudes
        [kW of fuel per L at idle speed, -].
    provenance : dict
        Key -> the value's provenance fields (:data:`PROVENANCE_FIELDS`).
    """

    maps: dict
    scalars: dict
    pairs: dict
    provenance: dict


def _number(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


def _check_value(key: str, value, file: str) -> list[Problem]:
    """Problems of one entry's ``value`` (shape by its key)."""
    where = f"values.{key}.value"
    for model, (map_key, groups) in MAP_KEYS.items():
        if key != map_key:
            continue
        if not isinstance(value, dict) or set(value) != set(groups):
            return [Problem(f"{where}: must map each of {list(groups)} to multipliers "
                            f"({model.name}), got {value!r:.80}", file=file)]
        return [Problem(f"{where}.{g}: must be {len(MAP_KNOTS_FRAC)} positive numbers (one per map knot), "
                        f"got {m!r}", file=file)
                for g, m in value.items()
                if not (isinstance(m, list) and len(m) == len(MAP_KNOTS_FRAC) and all(_number(x) and x > 0 for x in m))]
    if key in PAIR_KEYS:
        if not (isinstance(value, dict) and set(value) == set(_PAIR_FIELDS)
                and all(_number(value[f]) and value[f] >= 0 for f in _PAIR_FIELDS)):
            return [Problem(f"{where}: must be {{'engine_kw_per_l': x, 'drivetrain': y}} with x, y >= 0, "
                            f"got {value!r}", file=file)]
        return []
    if not _number(value):
        return [Problem(f"{where}: must be a finite number, got {value!r}", file=file)]
    return []


def load_fitted_corrections(path: str | Path | None = None) -> FittedCorrections:
    """Read and check a file of EXTENDED's fitted values.

    Parameters
    ----------
    path : str or Path, optional
        The JSON file; ``None`` = the shipped :data:`FITTED_CORRECTIONS_FILE`.

    Returns
    -------
    FittedCorrections

    Raises
    ------
    InputError
        Unreadable or malformed file: not JSON, another ``format``, a value missing, of the
        wrong shape or not finite, or a value without its provenance.
    """
    path = Path(path) if path is not None else FITTED_CORRECTIONS_FILE
    file = str(path)
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(Problem(f"cannot read the fitted values: {exc}", file=file)) from None
    except json.JSONDecodeError as exc:
        raise InputError(Problem(f"not valid JSON: {exc}", file=file)) from None
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        got = doc.get("format") if isinstance(doc, dict) else type(doc).__name__
        raise InputError(Problem(f"'format' must be {FORMAT!r}, got {got!r}", file=file))
    values = doc.get("values")
    if not isinstance(values, dict):
        raise InputError(Problem("'values' must be an object of named values", file=file))
    keys = [k for k, _ in MAP_KEYS.values()] + list(SCALAR_KEYS) + list(PAIR_KEYS)
    problems = [Problem(f"values.{k}: missing", file=file) for k in keys if k not in values]
    problems += [Problem(f"values.{k}: unknown value (known: {', '.join(keys)})", file=file)
                 for k in values if k not in keys]
    for k in keys:
        entry = values.get(k)
        if k not in values:
            continue
        if not isinstance(entry, dict) or "value" not in entry:
            problems.append(Problem(f"values.{k}: must be an object with 'value' and its provenance", file=file))
            continue
        problems += [Problem(f"values.{k}.{f}: provenance missing (a non-empty text)", file=file)
                     for f in PROVENANCE_FIELDS if not (isinstance(entry.get(f), str) and entry[f].strip())]
        if isinstance(entry.get("fit_half"), str) and entry["fit_half"] != "fit":
            problems.append(Problem(f"values.{k}.fit_half: must be 'fit' (nothing is fitted on the holdout), "
                                    f"got {entry['fit_half']!r}", file=file))
        problems += _check_value(k, entry["value"], file)
    if problems:
        raise InputError(problems)
    return FittedCorrections(
        maps={m: {g: tuple(float(x) for x in v) for g, v in values[k]["value"].items()} for m, (k, _) in MAP_KEYS.items()},
        scalars={k: float(values[k]["value"]) for k in SCALAR_KEYS},
        pairs={k: tuple(float(values[k]["value"][f]) for f in _PAIR_FIELDS) for k in PAIR_KEYS},
        provenance={k: {f: values[k][f] for f in PROVENANCE_FIELDS} for k in keys},
    )


#: The shipped fitted values (:data:`FITTED_CORRECTIONS_FILE`).
FITTED = load_fitted_corrections()

#: Engine-map multiplier sets per transmission model (group -> multipliers at MAP_KNOTS_FRAC).
DEFAULT_MAPS: dict[TransModel, dict[str, tuple[float, ...]]] = FITTED.maps
DEFAULT_TRANS_MAPS = DEFAULT_MAPS[TransModel.GROUP_MAPS]
DEFAULT_RESIDUAL_MAPS = DEFAULT_MAPS[TransModel.GEARS_POOLED]
DEFAULT_GROUP_RESIDUAL_MAPS = DEFAULT_MAPS[TransModel.GEARS_GROUP]
#: Torque-converter slip at stall [-] (:mod:`~fastsim_panel.epa.driveline`).
DEFAULT_TC_SLIP = FITTED.scalars["tc_slip"]
#: Engine friction per litre of displacement beyond what the rated power implies [kW/L].
DEFAULT_FRICTION_KW_PER_L = FITTED.scalars["friction_kw_per_l"]
#: Specific power of an engine with no friction correction [kW/L].
REFERENCE_SPECIFIC_POWER_KW_PER_L = FITTED.scalars["reference_specific_power_kw_per_l"]
#: Eq. 20 cold-penalty strength [-].
DEFAULT_COLD_START_STRENGTH = FITTED.scalars["cold_start_strength"]
#: Cold-loss amplitudes of conventional vehicles [kW of fuel per L at idle speed], [-].
DEFAULT_COLD_ENGINE_KW_PER_L, DEFAULT_COLD_DRIVETRAIN = FITTED.pairs["cold_losses"]
#: Cold-loss amplitudes of hybrids [kW of fuel per L at idle speed], [-].
DEFAULT_HEV_COLD_ENGINE_KW_PER_L, DEFAULT_HEV_COLD_DRIVETRAIN = FITTED.pairs["hybrid_cold_losses"]
#: AC coefficient of performance on the SC03 [-].
DEFAULT_SC03_AC_COP = FITTED.scalars["sc03_ac_cop"]
#: Multiplier of FASTSim's H2FC fuel-cell map [-].
DEFAULT_FCEV_FC_EFF_MULT = FITTED.scalars["fcev_fc_eff_mult"]
