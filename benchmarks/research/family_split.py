"""Old (make + first model word) vs new (fastsim_panel.epa.family) fit / holdout split."""
from __future__ import annotations

import pandas as pd

from fastsim_panel import epa
from fastsim_panel.epa import family as epa_family


def records(df: pd.DataFrame, raw: pd.DataFrame):
    tg = raw["Actual Tested Testgroup"].str.strip()
    for r in df.itertuples():
        yield {"make": r.make, "model": r.model, "test_vehicle_id": r.test_vehicle_id,
               "test_group": tg.iloc[r.csv_row - 2], "etw_lb": r.etw_lb, "trans_code": r.trans_code,
               "gears": r.gears, "a_lbf": r.a_lbf, "c_lbf_per_mph2": r.c_lbf_per_mph2}


def new_split(tests: pd.DataFrame, fam: dict) -> pd.Series:
    return pd.Series([epa_family.split_of_family(fam[epa_family.nameplate_key(m, d)])
                      for m, d in zip(tests.make, tests.model, strict=True)], index=tests.index)


def main():
    df = epa.read_test_cars()
    raw = pd.read_csv(epa.testlist.BUNDLED_TEST_CARS, encoding="utf-8-sig", dtype=str, keep_default_na=False)
    raw.columns = [c.strip() for c in raw.columns]
    fam = epa_family.family_of(records(df, raw))
    fleet = epa.build_fleet(df, exclude=tuple(epa.FLEET_PARTS))
    t = fleet.tests
    t["old_fam"] = [epa.fleet.nameplate_family(m, d) for m, d in zip(t.make, t.model, strict=True)]
    t["new_key"] = [epa_family.nameplate_key(m, d) for m, d in zip(t.make, t.model, strict=True)]
    t["new_fam"] = t.new_key.map(fam)
    t["new_split"] = new_split(t, fam)
    print("families old / new:", t.old_fam.nunique(), t.new_fam.nunique())
    joined = {k: v for k, v in fam.items() if k != v}
    comps: dict[str, list] = {}
    for k, v in fam.items():
        comps.setdefault(v, []).append(k)
    print("joined families (twins):")
    for v, ks in sorted(comps.items()):
        if len(ks) > 1:
            print("  ", v, "<-", sorted(ks))
    # twins across the old split: a family whose old keys fall on both sides
    t["old_split"] = t.split
    cross = t.groupby("new_fam").old_split.nunique()
    print("new families whose vehicles sat on both sides of the old split:", int((cross > 1).sum()),
          sorted(cross[cross > 1].index))
    for pt in ("Conv", "HEV"):
        s = t[t.powertrain == pt]
        print(pt, "old split fit/holdout:", dict(s.old_split.value_counts()), " new:", dict(s.new_split.value_counts()),
              " moved:", int((s.old_split != s.new_split).sum()))
    print("len(joined)", len(joined))
    t[["name", "make", "model", "powertrain", "old_fam", "new_fam", "old_split", "new_split"]].to_csv(
        "/tmp/fr/split.csv", index=False)


if __name__ == "__main__":
    main()
