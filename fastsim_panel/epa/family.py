"""Nameplate families of the EPA test-car list and the fit / holdout split over them.

The fleet validation fits the extended physics on one half of the list and validates on the
other.  A family is every configuration that is physically the same vehicle line, so that no
variant of a held-out vehicle is seen in fitting:

* :func:`nameplate_key`: make + model nameplate, normalised (make aliases, the make repeated
  at the start of the model dropped -- "Ford" / "Ford Explorer Timberline" is
  ``"FORD EXPLORER"`` --, hyphens removed so "F-150" = "F150" and "F-PACE" != "F-TYPE",
  Mercedes' "AMG" prefix dropped, two-word nameplates such as "GRAND CHEROKEE").
  Performance variants named by a prefix join their base line: Audi "S3" / "RS3" = "A3",
  "SQ5" = "Q5"; BMW "M340i" / "330e" = the 3 Series, "M4" = the 4 Series.
* :func:`family_of`: rebadged twins joined (union-find) when one test vehicle represents
  several nameplates (the list's ``Test Vehicle ID``; e.g. one Silverado test car stands for
  a Sierra) or when they are listed in :data:`REBADGED_TWINS` (same body and powertrain
  sold under two badges or names).
* :func:`split_of_family`: stable hash of the family's key, "fit" or "holdout".
"""

from __future__ import annotations

import hashlib
import re
from collections.abc import Iterable, Mapping

#: Make spellings of the list -> one brand name (upper case).
MAKE_ALIASES: dict[str, str] = {
    "RANGE ROVER": "LAND ROVER",
    "ROLLS ROYCE": "ROLLS-ROYCE",
    "POLESTAR2 DUAL MOTOR": "POLESTAR",
    "MERCEDES BENZ": "MERCEDES-BENZ",
}
#: A model starting with one of these words belongs to that brand whatever the make column
#: says (the list files BMW-built MINIs under BMW).
MODEL_BRANDS: dict[str, str] = {"MINI": "MINI"}
#: Brands whose model names are trims of few body lines, kept as one family.
SINGLE_FAMILY_BRANDS = frozenset({"MINI"})
#: Leading model words that are a sub-brand or performance prefix, not a nameplate.
PREFIX_WORDS = frozenset({"AMG", "NEW"})
#: Leading model words that only make a nameplate with the next word.
TWO_WORD_PREFIXES = frozenset({"GRAND", "SANTA", "RANGE", "MODEL", "JOHN", "POLICE"})
#: Corporate twins: nameplates (:func:`nameplate_key`) that share body and powertrain.
#: Each group becomes one family.  Only nameplates of the 2022 list are named; the list also
#: files a few under the wrong make ("Ford Navigator", "Lincoln Explorer", "Toyota NX 250",
#: "BMW Supra").
REBADGED_TWINS: tuple[tuple[str, ...], ...] = (
    ("CHEVROLET TAHOE", "CHEVROLET SUBURBAN", "GMC YUKON", "CADILLAC ESCALADE"),
    ("CHEVROLET SILVERADO", "GMC SIERRA", "GMC K10"),
    ("CHEVROLET COLORADO", "GMC CANYON"),
    ("CHEVROLET TRAILBLAZER", "BUICK ENCORE"),
    ("CHEVROLET EQUINOX", "GMC TERRAIN"),
    ("CHEVROLET TRAVERSE", "BUICK ENCLAVE"),
    ("FORD EXPEDITION", "LINCOLN NAVIGATOR", "FORD NAVIGATOR"),
    ("FORD EXPLORER", "LINCOLN AVIATOR", "LINCOLN EXPLORER", "FORD POLICE INTERCEPTOR"),
    ("FORD ESCAPE", "LINCOLN CORSAIR"),
    ("NISSAN ARMADA", "INFINITI QX80"),
    ("NISSAN PATHFINDER", "INFINITI QX60"),
    ("NISSAN ROGUE", "MITSUBISHI OUTLANDER"),
    ("INFINITI Q50", "INFINITI Q60"),
    ("INFINITI QX50", "INFINITI QX55"),
    ("TOYOTA AVALON", "LEXUS ES"),
    ("TOYOTA NX", "LEXUS NX"),
    ("TOYOTA 4RUNNER", "LEXUS GX"),
    ("TOYOTA TUNDRA", "TOYOTA SEQUOIA", "LEXUS LX"),
    ("BMW SUPRA", "TOYOTA SUPRA", "BMW Z4"),
    ("BMW 3", "BMW 4"),
    ("BMW X1", "BMW X2"),
    ("BMW X5", "BMW X6"),
    ("AUDI Q7", "AUDI Q8"),
    ("AUDI A6", "AUDI A7"),
    ("PORSCHE BOXSTER", "PORSCHE CAYMAN", "PORSCHE 718"),
    ("KIA TELLURIDE", "HYUNDAI PALISADE"),
    ("KIA SORENTO", "HYUNDAI SANTA FE"),
    ("KIA SPORTAGE", "HYUNDAI TUCSON"),
    ("KIA K5", "HYUNDAI SONATA"),
    ("KIA FORTE", "HYUNDAI ELANTRA"),
    ("KIA NIRO", "HYUNDAI IONIQ"),
    ("HYUNDAI KONA", "KIA SELTOS"),
    ("MAZDA CX30", "MAZDA MAZDA3"),
    ("FIAT 500X", "JEEP RENEGADE"),
    ("JEEP WRANGLER", "JEEP GLADIATOR"),
    ("DODGE CHALLENGER", "DODGE CHARGER"),
    ("HONDA PILOT", "HONDA PASSPORT"),
    ("SUBARU LEGACY", "SUBARU OUTBACK"),
    ("SUBARU IMPREZA", "SUBARU CROSSTREK"),
    ("MERCEDES-BENZ E", "MERCEDES-BENZ CLS"),
    ("MERCEDES-BENZ GLE", "MERCEDES-BENZ GLS"),
    ("MERCEDES-BENZ A", "MERCEDES-BENZ CLA"),
    ("MERCEDES-BENZ GLA", "MERCEDES-BENZ GLB"),
    ("VOLKSWAGEN JETTA", "VOLKSWAGEN GLI"),
    ("CADILLAC CT4", "CADILLAC CT5"),
    ("MASERATI GHIBLI", "MASERATI QUATTROPORTE"),
)
_AUDI_RX = re.compile(r"^R?S(Q?\d)$")
_BMW_SERIES_RX = re.compile(r"^M?(\d)(\d\d)?[IED]?$")

_SPLIT_RX = re.compile(r"[\s/_,()]+")


def _norm_make(make: str, model_words: list[str]) -> str:
    m = re.sub(r"\s+", " ", str(make).strip().upper())
    if model_words and model_words[0] in MODEL_BRANDS:
        return MODEL_BRANDS[model_words[0]]
    if not m or m.isdigit():  # the list has make "2022" for the Lucid Air
        return model_words[0] if model_words else m
    return MAKE_ALIASES.get(m, m)


def nameplate_key(make: str, model: str) -> str:
    """Normalised make + nameplate, upper case.

    Parameters
    ----------
    make, model : str
        The list's "Represented Test Veh Make" / "Represented Test Veh Model".

    Returns
    -------
    str
        e.g. ``"FORD EXPLORER"`` for ("Ford", "Ford Explorer Timberline"), ``"FORD F150"``
        for "F-150 Raptor", ``"JEEP GRAND CHEROKEE"``, ``"MERCEDES-BENZ GLE"`` for
        "AMG GLE 53", ``"MINI"`` for any MINI.
    """
    words = [w for w in _SPLIT_RX.split(str(model).strip().upper()) if w]
    brand = _norm_make(make, words)
    brand_words = set(brand.split()) | set(str(make).strip().upper().split())
    # drop the make repeated at the start of the model ("Ford Explorer", "Audi e-tron",
    # "Lucid Air", "Bugatti Chiron") and sub-brand prefixes ("AMG GLE 53")
    while words and (words[0] in brand_words or words[0] in PREFIX_WORDS):
        words = words[1:]
    if brand in SINGLE_FAMILY_BRANDS or not words:
        return brand
    words = [w.replace("-", "").replace(".", "") or w for w in words]
    plate = " ".join(words[:2]) if words[0] in TWO_WORD_PREFIXES and len(words) > 1 else words[0]
    if brand == "AUDI" and (m := _AUDI_RX.match(plate)):  # S3 / RS3 -> A3, SQ5 -> Q5
        plate = m.group(1) if m.group(1).startswith("Q") else "A" + m.group(1)
    if brand == "BMW" and (m := _BMW_SERIES_RX.match(plate)):  # M340I, 330E, M4 -> 3 / 4 Series
        plate = m.group(1)
    return f"{brand} {plate}"


class _UnionFind:
    def __init__(self):
        self.parent: dict[str, str] = {}

    def find(self, x: str) -> str:
        self.parent.setdefault(x, x)
        while self.parent[x] != x:
            self.parent[x] = self.parent[self.parent[x]]
            x = self.parent[x]
        return x

    def union(self, a: str, b: str) -> None:
        ra, rb = self.find(a), self.find(b)
        if ra != rb:  # the smaller key represents the family (stable, order-free)
            lo, hi = sorted((ra, rb))
            self.parent[hi] = lo


def family_of(records: Iterable[Mapping], twins: Iterable[Iterable[str]] = REBADGED_TWINS) -> dict[str, str]:
    """Family (representative :func:`nameplate_key`) of every nameplate in the list.

    Parameters
    ----------
    records : iterable of mapping
        One per test (or configuration), with ``make``, ``model`` and optionally
        ``test_vehicle_id``: nameplates sharing a test vehicle are one family.
    twins : iterable of iterable of str
        Groups of nameplate keys that are one family (default :data:`REBADGED_TWINS`).

    Returns
    -------
    dict
        :func:`nameplate_key` -> family key (the smallest key of the joined nameplates),
        for every nameplate of ``records``.
    """
    uf = _UnionFind()
    by_vehicle: dict[str, str] = {}
    keys = set()
    for r in records:
        key = nameplate_key(r["make"], r["model"])
        keys.add(key)
        uf.find(key)
        tv = str(r.get("test_vehicle_id") or "").strip()
        if tv:
            if tv in by_vehicle:
                uf.union(by_vehicle[tv], key)
            else:
                by_vehicle[tv] = key
    for group in twins:
        group = [g for g in group if g in keys]
        for other in group[1:]:
            uf.union(group[0], other)
    return {k: uf.find(k) for k in sorted(keys)}


def split_of_family(family_key: str) -> str:
    """``"fit"`` or ``"holdout"``: first byte of the SHA-256 of the family key, even = fit
    (a stable hash: the same family lands in the same half on every machine and run).

    Parameters
    ----------
    family_key : str
        Family key (:func:`family_of`, a normalised :func:`nameplate_key`).

    Returns
    -------
    str
        ``"fit"`` or ``"holdout"``; the same key always gets the same half.
    """
    digest = hashlib.sha256(family_key.encode("utf-8")).digest()
    return "fit" if digest[0] % 2 == 0 else "holdout"
