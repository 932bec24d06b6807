"""Validation page, EPA fleet mode: the state behind it (no Panel, no browser).

Expected counts come from the committed EPA test-car subset itself (tests/data/epa/SOURCE.txt:
20 conventional and hybrid configurations make vehicles (the fleet leaves out the
battery-electric and plug-in vehicles and the SC03); the default import takes measured
tests only, so two configurations whose rows are all analytically derived drop out) read with the
csv module, and
shares from a hand-made table with known errors.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest

from fastsim_panel import epa
from fastsim_panel.dashboard import state as st
from fastsim_panel.errors import InputError

SUBSET = Path(__file__).parent / "data" / "epa" / "tstcar_subset.csv"
#: FTP test procedures of the EPA test-car list (its "Test Procedure Description" values)
FTP_PROCEDURES = {"Federal fuel 2-day exhaust (w/can load)", "CVS 75 and later (w/o can. load)",
                  "Federal fuel 3-day exhaust"}
#: the plug-in hybrid the fleet leaves out (SOURCE.txt)
REJECTED_MODEL = "A7 55 TFSIe quattro"
#: parts of the list the fleet leaves out: conventional vehicles and hybrids only
CONV_AND_HEV = ("sc03", "bev", "phev", "fcev")


def _ftp_configurations(drive: str | None = None) -> int:
    """Tested configurations of the subset with a warm FTP, straight from the CSV."""
    keys = set()
    with open(SUBSET, newline="", encoding="utf-8-sig") as fh:
        for row in csv.DictReader(fh):
            if row["Test Procedure Description"] not in FTP_PROCEDURES:
                continue
            if row["Represented Test Veh Model"] == REJECTED_MODEL:
                continue
            if row["Analytically Derived FE?"].strip() == "Yes":  # measured tests only (the default)
                continue
            if drive is not None and row["Drive System Code"] != drive:
                continue
            keys.add((row["Represented Test Veh Make"], row["Represented Test Veh Model"], row["Test Vehicle ID"],
                      row["Test Veh Configuration #"], row["Equivalent Test Weight (lbs.)"]))
    return len(keys)


@pytest.fixture(scope="module")
def fleet_bytes(tmp_path_factory) -> bytes:
    """The subset as an `import-epa --exclude sc03 bev phev fcev` fleet workbook."""
    fleet = epa.build_fleet(epa.read_test_cars(SUBSET), exclude=CONV_AND_HEV)
    path = tmp_path_factory.mktemp("fleet") / "fleet.xlsx"
    epa.write_fleet_workbook(fleet, path)
    return path.read_bytes()


@pytest.fixture(scope="module")
def computed(fleet_bytes) -> st.FleetValidationState:
    f = st.FleetValidationState()
    done = list(f.fleet_steps(fleet_bytes, "fleet.xlsx"))
    # 18 configurations with measured warm tests + 2 tested only on the 20 degF FTP (SOURCE.txt) make
    # vehicles; progress is reported per chunk of 10
    assert done[-1][0] == done[-1][1] == _ftp_configurations() + 2 == 20 and len(done) == 2
    return f


def test_fleet_workbook_gives_one_ftp_point_per_configuration(computed):
    assert _ftp_configurations() == 18  # SOURCE.txt: 20, of which 2 with analytically derived tests only
    pts = computed.points()
    assert len(pts) == _ftp_configurations() and pts["name"].is_unique
    assert set(computed.param.physics.objects) == {"base", "extended"} and computed.physics == "extended"
    assert sorted(computed.powertrains) == ["Conv", "HEV"]
    assert computed.trans_groups == ["CVT", "<=6", "7-8", "9-10"]  # ordered by gears
    assert computed.rejected == []


def test_filters_reduce_the_points_to_the_chosen_ones(computed):
    computed.drives = ["F"]
    try:
        pts = computed.points()
        assert len(pts) == _ftp_configurations("F") == 9
        assert set(pts["drive_code"]) == {"F"}
        computed.powertrains = ["HEV"]
        assert set(computed.points()["powertrain"]) == {"HEV"} and len(computed.points()) == 1  # the ES 300h
        computed.param.update(powertrains=["Conv", "HEV"], drives=list(computed.param.drives.objects),
                              trans_groups=["CVT"])
        assert set(computed.points()["trans_group"]) == {"CVT"}
        computed.param.update(trans_groups=list(computed.param.trans_groups.objects), gears=["10"])
        assert set(computed.points()["gears"].astype(int)) == {10}
    finally:
        computed.param.update(**{k: list(computed.param[k].objects)
                                 for k in ("powertrains", "trans_groups", "gears", "drives")})
    assert len(computed.points()) == _ftp_configurations()


def test_switching_physics_and_procedure(computed):
    computed.param.update(physics="base", procedure="hwfet")
    try:
        pts = computed.points()
        # every configuration with an FTP in this subset also has an HWFET (SOURCE.txt)
        assert len(pts) == _ftp_configurations()
        rows = computed.rows
        sel = rows[(rows.physics == "base") & (rows.procedure == "hwfet")]
        assert pts["modelled_mpgge"].tolist() == sel["modelled_mpgge"].tolist()
    finally:
        computed.param.update(physics="extended", procedure="ftp")


def test_downloaded_csv_loads_back_to_the_same_points(computed):
    again = st.FleetValidationState()
    again.load_bytes(computed.csv_bytes(), "validation.csv")
    a, b = computed.points(), again.points()
    assert a["name"].tolist() == b["name"].tolist()
    # CSV keeps 15+ significant digits
    np.testing.assert_allclose(a["error_pct"], b["error_pct"], rtol=1e-12)


def _csv(rows: list[list], header=st.FLEET_COLUMNS) -> bytes:
    lines = [",".join(header)] + [",".join(str(v) for v in r) for r in rows]
    return ("\n".join(lines) + "\n").encode()


def test_shares_by_hand():
    # error_pct = 100 (measured / modelled - 1): 2, -7 and 15 %: within 5 %: 1 of 3, within 10 %: 2 of 3
    rows = [["a", "M", "A", "Conv", 6, "<=6", "F", "base", "ftp", 30.0, 30.6, 2.0],
            ["b", "M", "B", "Conv", 8, "7-8", "R", "base", "ftp", 30.0, 27.9, -7.0],
            ["c", "M", "C", "HEV", 1, "CVT", "F", "base", "ftp", 40.0, 46.0, 15.0],
            ["c", "M", "C", "HEV", 1, "CVT", "F", "base", "hwfet", 40.0, 40.0, 0.0]]
    f = st.FleetValidationState()
    f.load_csv_bytes(_csv(rows), "validation.csv")
    assert f.param.physics.objects == ["base"] and f.physics == "base"
    sh = f.shares()
    assert sh["n"] == 3 and sh["within_5"] == pytest.approx(1 / 3) and sh["within_10"] == pytest.approx(2 / 3)
    f.powertrains = ["Conv"]
    assert f.shares() == {"n": 2, "within_5": 0.5, "within_10": 1.0}


def test_bad_tables_are_clear_errors():
    f = st.FleetValidationState()
    with pytest.raises(InputError) as exc:
        f.load_csv_bytes(_csv([["a"] * 11], header=[c for c in st.FLEET_COLUMNS if c != "drive_code"]), "v.csv")
    assert any(p.column == "drive_code" and p.file == "v.csv" for p in exc.value.problems)
    row = ["a", "M", "A", "Conv", 6, "<=6", "F", "base", "ftp", "lots", 30.6, 2.0]
    with pytest.raises(InputError) as exc:
        f.load_csv_bytes(_csv([row]), "v.csv")
    p = exc.value.problems[0]
    assert p.column == "modelled_mpgge" and p.row == 2 and "must be a number" in p.message
    with pytest.raises(InputError, match="fleet workbook"):
        f.load_bytes(b"x", "notes.txt")
    with pytest.raises(InputError) as exc:
        f.load_bytes(b"not a workbook", "fleet.xlsx")
    assert all(p.file in ("fleet.xlsx", "", None) for p in exc.value.problems)
    assert f.rows is None  # nothing half-loaded


def test_dashboard_state_has_the_fleet_mode():
    assert isinstance(st.DashboardState().fleet, st.FleetValidationState)


def test_a_second_table_with_other_variants_replaces_the_choices():
    base = ["a", "M", "A", "Conv", 6, "<=6", "F", "base", "ftp", 30.0, 30.6, 2.0]
    ext = ["b", "M", "B", "HEV", 1, "CVT", "R", "extended", "ftp", 40.0, 40.0, 0.0]
    f = st.FleetValidationState()
    f.load_csv_bytes(_csv([base]), "one.csv")
    f.load_csv_bytes(_csv([ext]), "two.csv")
    assert f.param.physics.objects == ["extended"] and f.physics == "extended"
    assert f.powertrains == ["HEV"] and f.drives == ["R"] and f.points()["name"].tolist() == ["b"]


def test_sc03_and_bev_rows_are_offered():
    # a validation.csv with an SC03 (AC) row and a battery-electric charge-depleting row: both
    # procedures are choices and the BEV powertrain is a filter value.  Errors 100 (meas/mod - 1):
    # 20 / 19 - 1 = 5.26 % (outside 5 %), 110 / 100 - 1 = 10 % (within 10 %).
    rows = [["a", "M", "A", "Conv", 6, "<=6", "F", "extended", "sc03", 19.0, 20.0, 100 * (20 / 19 - 1)],
            ["b", "L", "B", "BEV", 1, "CVT", "A", "extended", "cd_udds", 100.0, 110.0, 10.0]]
    f = st.FleetValidationState()
    f.load_csv_bytes(_csv(rows), "validation.csv")
    assert {"sc03", "sc03_no_ac", "cd_udds", "cd_hwy"} <= set(f.param.procedure.objects)
    assert f.param.powertrains.objects == ["BEV", "Conv"]
    f.procedure = "sc03"
    assert f.points()["name"].tolist() == ["a"] and f.shares() == {"n": 1, "within_5": 0.0, "within_10": 1.0}
    f.procedure = "cd_udds"
    assert f.points()["powertrain"].tolist() == ["BEV"] and f.shares()["within_10"] == 1.0


def test_phev_and_fcev_rows_are_filter_values_and_summarised():
    # errors 100 (meas / mod - 1): PHEV ftp 3 % and -12 %, PHEV hwfet 8 %, FCEV ftp 30 %
    rows = [["p1", "BMW", "330e", "PHEV", 8, "7-8", "R", "extended", "ftp", 34.0, 35.02, 3.0],
            ["p2", "Volvo", "S60", "PHEV", 8, "7-8", "A", "extended", "ftp", 40.0, 35.2, -12.0],
            ["p1", "BMW", "330e", "PHEV", 8, "7-8", "R", "extended", "hwfet", 40.0, 43.2, 8.0],
            ["f1", "TOYOTA", "MIRAI", "FCEV", 1, "CVT", "R", "extended", "ftp", 80.0, 104.0, 30.0],
            ["c1", "Ford", "F150", "Conv", 10, "9-10", "4", "extended", "ftp", 20.0, 20.0, 0.0]]
    f = st.FleetValidationState()
    f.load_csv_bytes(_csv(rows), "validation.csv")
    assert f.param.powertrains.objects == ["Conv", "FCEV", "PHEV"]
    f.powertrains = ["PHEV"]
    assert sorted(f.points()["name"]) == ["p1", "p2"]
    assert f.shares() == {"n": 2, "within_5": 0.5, "within_10": 0.5}
    s = f.summary()
    assert s[["powertrain", "procedure", "n"]].values.tolist() == [["PHEV", "FTP-75 (city)", 2],
                                                                   ["PHEV", "HWFET (highway)", 1]]
    assert s["within 5 %"].tolist() == [50.0, 0.0] and s["within 10 %"].tolist() == [50.0, 100.0]
    assert s["median error %"].tolist() == [-4.5, 8.0]
    f.powertrains = ["PHEV", "FCEV", "Conv"]
    assert f.summary()["powertrain"].tolist() == ["Conv", "PHEV", "PHEV", "FCEV"]
    assert set(st.FLEET_POWERTRAIN_NOTES) >= {"Conv", "HEV", "PHEV", "FCEV", "BEV"}


def test_the_fleet_upload_simulates_in_a_worker_thread_and_shows_the_rows_on_the_loop(fleet_bytes):
    import asyncio
    import threading

    from fastsim_panel.dashboard.app import Dashboard

    dash = Dashboard()
    page, f = dash.pages["Validation"], dash.state.fleet
    threads = {}
    f.param.watch(lambda e: threads.setdefault("rows", threading.get_ident()), "rows")
    real = f.fleet_rows
    f.fleet_rows = lambda *a, **k: _tracked(real(*a, **k), threads)

    async def upload():
        page.fleet_upload.param.update(value=fleet_bytes, filename="fleet.xlsx")
        for _ in range(3000):  # the watcher's coroutine runs as a task of this loop
            await asyncio.sleep(0.05)
            if not page.fleet_upload.disabled and "rows" in threads:
                return

    asyncio.run(upload())
    here = threading.get_ident()
    assert threads.get("rows") == here and threads.get("simulated") not in (None, here)
    assert f.rows is not None and "Loaded **fleet.xlsx**" in page.fleet_status.object


def _tracked(work, threads):
    """``work`` (a generator) noting the thread each step runs in; its return value kept."""
    import threading

    while True:
        try:
            step = next(work)
        except StopIteration as stop:
            return stop.value
        threads.setdefault("simulated", threading.get_ident())
        yield step
