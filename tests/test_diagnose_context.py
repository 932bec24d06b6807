"""Context rules of the diagnosis: a dynamometer test never gets road or climate candidates.

Data: tests/data/recordings/61811012 Test Data.txt (Argonne D3, 2018 Toyota Camry, hot-start
UDDS on a chassis dynamometer; see the SOURCE note in that folder) diagnosed against the
uncalibrated database row ``2016 TOYOTA Camry 4cyl 2WD``.  On a dynamometer there is no road
grade, no wind, the cell's air and no cabin climate load, so whatever the mismatch with an
uncalibrated vehicle is, it may not be named as one of those (the road context would name a
9.8 m/s tailwind for this run's uncalibrated mismatch).
"""

from pathlib import Path

import pytest

from fastsim_panel.diagnosis import diagnose
from fastsim_panel.diagnosis.prepare import air_density_kg_per_m3
from fastsim_panel.recordings import load_recording

ROOT = Path(__file__).resolve().parents[1]
HOT = ROOT / "tests" / "data" / "recordings" / "61811012 Test Data.txt"
CAMRY_DB = "2016 TOYOTA Camry 4cyl 2WD"


@pytest.fixture(scope="module")
def dyno_report():
    return diagnose(load_recording(HOT), CAMRY_DB)


def test_d3_recording_is_dyno_context(dyno_report):
    assert dyno_report.context["kind"] == "dyno"
    assert set(dyno_report.context["excluded_effects"]) == {"road_grade", "wind", "air_density", "hvac_load"}


def test_dyno_never_names_road_or_climate_effects(dyno_report):
    DYNO_EXCLUDED = {"road_grade", "wind", "air_density", "hvac_load"}  # no road, wind, outside air, cabin
    assert not set(dyno_report.effects) & set(DYNO_EXCLUDED)
    assert not {c["effect"] for c in dyno_report.candidates} & set(DYNO_EXCLUDED)
    assert not {p["effect"] for p in dyno_report.possible} & set(DYNO_EXCLUDED)
    # the uncalibrated row does not match the run: something is named, or it is unexplained
    assert dyno_report.findings or dyno_report.unexplained


def test_explicit_road_context_offers_wind():
    rep = diagnose(load_recording(HOT), CAMRY_DB, context="road", effects=["wind"])
    assert rep.context["kind"] == "road"
    assert [c["effect"] for c in rep.candidates][:1] == ["wind"]


def test_air_density_from_ambient_and_altitude():
    # ISA sea level, 15 degC: 1.225 kg/m3; 1000 m: ISA pressure 89.88 kPa at 8.5 degC -> 1.112 kg/m3
    assert air_density_kg_per_m3(15.0) == pytest.approx(1.225, abs=0.002)
    assert air_density_kg_per_m3(8.5, 1000.0) == pytest.approx(1.112, abs=0.002)


def test_known_ambient_fixes_air_density():
    rep = diagnose(load_recording(HOT), CAMRY_DB, context="road", ambient_c=-10.0, altitude_m=0.0,
                   effects=["air_density", "wind"])
    assert "air_density" in rep.context["excluded_effects"]
    assert rep.context["air_density_kg_per_m3"] == pytest.approx(101325 / (287.05 * 263.15), rel=1e-3)
    assert all(c["effect"] != "air_density" for c in rep.candidates)
