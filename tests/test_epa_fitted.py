"""EXTENDED physics' fitted values: the shipped data file, its provenance and its checks."""

from __future__ import annotations

import copy
import json
from pathlib import Path

import pytest

from fastsim_panel import epa
from fastsim_panel.epa import fitted
from fastsim_panel.errors import InputError


REPO = Path(__file__).resolve().parents[1]


def _doc() -> dict:
    return json.loads(fitted.FITTED_CORRECTIONS_FILE.read_text(encoding="utf-8"))


def _load(tmp_path, doc) -> fitted.FittedCorrections:
    path = tmp_path / "fitted.json"
    path.write_text(doc if isinstance(doc, str) else json.dumps(doc), encoding="utf-8")
    return fitted.load_fitted_corrections(path)


def test_shipped_file_is_package_data_with_provenance():
    assert fitted.FITTED_CORRECTIONS_FILE.parent.parent.name == "data"  # under fastsim_panel/data (the wheel)
    doc = _doc()
    for key, entry in doc["values"].items():
        assert entry["fit_half"] == "fit", key  # nothing fitted on the holdout
        # a command that fits it again, or the decision note that records how it was chosen;
        # either way the file it names exists in the repository
        named = entry["fitted_by"].split()[1] if entry["fitted_by"].startswith("python ") else entry["fitted_by"].split()[0]
        assert named.startswith(("benchmarks/", "docs/decisions/")), key
        assert (REPO / named).is_file(), (key, named)
        assert all(entry[f].strip() for f in fitted.PROVENANCE_FIELDS), key


def test_defaults_are_the_file_values():
    # read with json, independently of the loader
    v = _doc()["values"]
    assert epa.fitted.DEFAULT_COLD_START_STRENGTH == v["cold_start_strength"]["value"]
    assert epa.fitted.DEFAULT_COLD_DRIVETRAIN == v["cold_losses"]["value"]["drivetrain"]
    assert epa.fitted.DEFAULT_HEV_COLD_DRIVETRAIN == v["hybrid_cold_losses"]["value"]["drivetrain"]
    assert epa.fitted.DEFAULT_SC03_AC_COP == v["sc03_ac_cop"]["value"]
    assert epa.fitted.DEFAULT_FCEV_FC_EFF_MULT == v["fcev_fc_eff_mult"]["value"]
    assert epa.fitted.DEFAULT_FRICTION_KW_PER_L == v["friction_kw_per_l"]["value"]
    assert epa.fitted.DEFAULT_TRANS_MAPS == {g: tuple(m) for g, m in v["trans_maps_group_maps"]["value"].items()}
    assert epa.fitted.DEFAULT_MAPS[epa.TransModel.GEARS_POOLED]["stepped"] == tuple(
        v["trans_maps_gears_pooled"]["value"]["stepped"])
    # validate_fleet reports the values it used
    assert epa.FITTED.provenance["sc03_ac_cop"]["fitted_by"] == "python benchmarks/fleet_validation.py"


def _broken(change) -> dict:
    doc = copy.deepcopy(_doc())
    change(doc)
    return doc


@pytest.mark.parametrize("change, message", [
    (lambda d: d["values"].pop("sc03_ac_cop"), "values.sc03_ac_cop: missing"),
    (lambda d: d["values"]["sc03_ac_cop"].update(value="1.7"), "values.sc03_ac_cop.value: must be a finite number"),
    (lambda d: d["values"]["cold_start_strength"].pop("fitted_by"), "values.cold_start_strength.fitted_by: provenance"),
    (lambda d: d["values"]["tc_slip"].update(fit_half="holdout"), "must be 'fit'"),
    (lambda d: d["values"]["trans_maps_group_maps"]["value"]["CVT"].pop(), "values.trans_maps_group_maps.value.CVT"),
    (lambda d: d["values"]["trans_maps_gears_pooled"]["value"].pop("stepped"), "trans_maps_gears_pooled.value"),
    (lambda d: d["values"]["cold_losses"]["value"].update(drivetrain=-0.1), "values.cold_losses.value"),
    (lambda d: d["values"].update(extra={"value": 1}), "values.extra: unknown value"),
    (lambda d: d.update(format="something else"), "'format' must be"),
])
def test_malformed_file_is_named(tmp_path, change, message):
    with pytest.raises(InputError) as exc:
        _load(tmp_path, _broken(change))
    text = str(exc.value)
    assert message in text and "fitted.json" in text


def test_not_json_is_named(tmp_path):
    with pytest.raises(InputError, match="not valid JSON"):
        _load(tmp_path, "{ not json")
    with pytest.raises(InputError, match="cannot read"):
        fitted.load_fitted_corrections(tmp_path / "missing.json")


def test_a_valid_copy_loads_the_same_values(tmp_path):
    got = _load(tmp_path, _doc())
    assert got.maps == epa.FITTED.maps and got.scalars == epa.FITTED.scalars and got.pairs == epa.FITTED.pairs
