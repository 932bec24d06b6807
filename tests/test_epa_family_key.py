"""Nameplate family key and fit / holdout split of the EPA test-car list."""

import hashlib

import pandas as pd
import pytest

from fastsim_panel import epa
from fastsim_panel.epa.family import family_of, nameplate_key, split_of_family


@pytest.mark.parametrize(("make", "model", "key"), [
    ("Ford", "Ford Explorer Timberline", "FORD EXPLORER"),  # make repeated in the model
    ("Ford", "EXPLORER AWD", "FORD EXPLORER"),
    ("Ford", "F-150 Raptor", "FORD F150"),                  # hyphen spellings agree
    ("Ford", "F150 HYBRID", "FORD F150"),
    ("Jaguar", "F-PACE MHEV", "JAGUAR FPACE"),              # not merged with F-TYPE
    ("Jaguar", "F-TYPE P450", "JAGUAR FTYPE"),
    ("Jeep", "GRAND CHEROKEE 4X4", "JEEP GRAND CHEROKEE"),  # two-word nameplate
    ("Jeep", "GRAND WAGONEER", "JEEP GRAND WAGONEER"),
    ("Mercedes-Benz", "AMG GLE 53 4MATIC+", "MERCEDES-BENZ GLE"),
    ("Mercedes-Benz", "GLE 350 4MATIC", "MERCEDES-BENZ GLE"),
    ("Range Rover", "Evoque", "LAND ROVER EVOQUE"),         # make alias
    ("BMW", "MINI COOPER HARDTOP", "MINI"),                  # brand from the model
    ("2022", "Lucid Air Dream R", "LUCID AIR"),              # make column holds the year
    ("AUDI", "RS3", "AUDI A3"),
    ("AUDI", "SQ5 PREMIUM", "AUDI Q5"),
    ("BMW", "M340i xDrive", "BMW 3"),
    ("BMW", "330e", "BMW 3"),
])
def test_nameplate_key(make, model, key):
    assert nameplate_key(make, model) == key


def test_twins_join_through_table_and_shared_test_vehicle():
    recs = [
        {"make": "CHEVROLET", "model": "TAHOE 2WD", "test_vehicle_id": "A1"},
        {"make": "GMC", "model": "YUKON XL 2WD", "test_vehicle_id": "A2"},      # table twin
        {"make": "INFINITI", "model": "Q50 LUXE", "test_vehicle_id": "T9"},
        {"make": "INFINITI", "model": "Q60 LUXE", "test_vehicle_id": "T9"},     # same test car
        {"make": "HONDA", "model": "CIVIC 4DR", "test_vehicle_id": "H1"},
        {"make": "FORD", "model": "Ford Explorer", "test_vehicle_id": "F1"},
        {"make": "LINCOLN", "model": "AVIATOR", "test_vehicle_id": "F2"},
    ]
    fam = family_of(recs, twins=(("CHEVROLET TAHOE", "GMC YUKON"), ("FORD EXPLORER", "LINCOLN AVIATOR")))
    assert fam["GMC YUKON"] == fam["CHEVROLET TAHOE"] == "CHEVROLET TAHOE"
    assert fam["INFINITI Q60"] == fam["INFINITI Q50"] == "INFINITI Q50"
    assert fam["LINCOLN AVIATOR"] == fam["FORD EXPLORER"] == "FORD EXPLORER"
    assert fam["HONDA CIVIC"] == "HONDA CIVIC"
    assert len(set(fam.values())) == 4


def test_split_is_first_sha256_byte_parity():
    for key in ("FORD EXPLORER", "CHEVROLET TAHOE", "HONDA CIVIC"):
        expected = "fit" if hashlib.sha256(key.encode()).digest()[0] % 2 == 0 else "holdout"
        assert split_of_family(key) == expected
    # every member of a family gets the family's side
    fam = family_of([{"make": "GMC", "model": "SIERRA 4WD"}, {"make": "CHEVROLET", "model": "SILVERADO 2WD"}])
    assert len({split_of_family(v) for v in fam.values()}) == 1


def test_family_split_joins_twins():
    df = pd.DataFrame({"make": ["Chevrolet", "GMC", "Ford", "Lincoln"],
                       "model": ["Tahoe 4WD", "Yukon 2WD", "Ford Explorer", "Aviator AWD"],
                       "test_vehicle_id": ["a", "b", "c", "d"]})
    fs = epa.fleet.family_split(df)
    assert fs["CHEVROLET TAHOE"] == fs["GMC YUKON"]
    assert fs["FORD EXPLORER"][0] == fs["LINCOLN AVIATOR"][0] == "FORD EXPLORER"
    assert fs["FORD EXPLORER"][1] == epa.family.split_of_family("FORD EXPLORER")
