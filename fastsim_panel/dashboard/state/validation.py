"""State of the Validation page: model versus published values.

Two views: the workbook's vehicles against their published label values (as
``fastsim-panel validate``), and EPA certification test cars, model versus measured (as
``fastsim-panel validate-fleet``).
"""

from __future__ import annotations

import io
import math
from collections.abc import Generator, Iterator
from pathlib import Path

import numpy as np
import pandas as pd
import param

from fastsim_panel import epa, label
from fastsim_panel.dashboard.state.common import (
    PER_VEHICLE,
    _num,
    problems_text,
    read_upload,
)
from fastsim_panel.dashboard.state.run import RunState
from fastsim_panel.dashboard.state.vehicles import VehicleStore
from fastsim_panel.errors import InputError, Problem
from fastsim_panel.vehicle import Powertrain, Vehicle

VALIDATION_METRICS = {
    # plotted metric: (validation_row metrics shown in it, ValidationTargets field, axis title)
    "comb_mpgge": (("comb_mpgge", "cs_comb_mpgge"), "comb_mpgge", "combined fuel economy [mpgge]"),
    "comb_kwh_per_mi": (("comb_kwh_per_mi",), "comb_kwh_per_mi", "combined consumption [kWh/mi]"),
    "accel_0_60_s": ((), "accel_0_60_s", "0-60 mph [s]"),
}

#: vehicles labelled per engine call of the fleet validation (one progress step each)
VALIDATION_CHUNK = 8


def within_share(model: np.ndarray, published: np.ndarray, tol: float) -> float:
    """Share [-] of finite pairs with ``|model/published - 1| <= tol`` (NaN with no pairs)."""
    model, published = np.asarray(model, float), np.asarray(published, float)
    ok = np.isfinite(model) & np.isfinite(published) & (published != 0)
    if not ok.any():
        return float("nan")
    return float(np.mean(np.abs(model[ok] / published[ok] - 1.0) <= tol))


def validation_frame_row(vehicle: Vehicle, comparison: dict) -> dict:
    """One Validation-page row from ``label.validation_row`` output.

    Keeps the comparison's columns (``metric, model_fe, epa_fe, fe_err_pct, ...``) and adds
    ``model_<m>`` / ``label_<m>`` for each plotted metric of :data:`VALIDATION_METRICS`: the
    fuel-economy pair lands in the plot of its unit (mpgge, incl. a PHEV's charge-sustaining
    value; kWh/mi for a BEV), NaN in the other.
    """
    row = {"vehicle": vehicle.name, "powertrain": vehicle.powertrain.value, **comparison}
    for metric, (fe_metrics, _, _) in VALIDATION_METRICS.items():
        if metric == "accel_0_60_s":
            model, published = comparison.get("model_accel_0_60_s"), comparison.get("epa_accel_0_60_s")
        elif comparison.get("metric") in fe_metrics:
            model, published = comparison.get("model_fe"), comparison.get("epa_fe")
        else:
            model, published = None, None
        row[f"model_{metric}"], row[f"label_{metric}"] = _num(model), _num(published)
    return row


class ValidationState(param.Parameterized):
    """Model versus published label values for the whole fleet.

    The same comparison as ``fastsim-panel validate``: EPA coefficients by model year
    (:data:`fastsim_panel.label.VALIDATION_ADJUSTMENT`), one fuel-economy quantity per vehicle
    (:func:`fastsim_panel.label.validation_row`) and the shares of
    :func:`fastsim_panel.label.within_shares`, so both count the same vehicles.
    """

    frame = param.DataFrame(default=None, allow_None=True)
    powertrains = param.ListSelector(default=[p.value for p in Powertrain], objects=[p.value for p in Powertrain],
                                     doc="powertrains shown and counted")
    progress = param.Integer(default=0)
    total = param.Integer(default=0)

    def __init__(self, store: VehicleStore, runs: RunState, **params):
        super().__init__(**params)
        self.store, self.runs = store, runs
        self.failures: dict[str, str] = {}  # vehicle -> why its label values could not be computed

    def _label_chunk(self, vehicles: list[Vehicle]) -> dict[Vehicle, dict]:
        """Compare ``vehicles`` (one engine call; one at a time if one cannot be simulated).

        ``label.validation_row`` of each vehicle, computed once per server process (Vehicles are
        immutable); a vehicle that cannot be simulated is left out and named in :attr:`failures`.
        """
        mod = label
        done = {v: PER_VEHICLE.peek(("validation_row", v)) for v in vehicles}
        todo = [v for v, row in done.items() if row is None]
        if not todo:
            return done
        try:
            labels = list(zip(todo, mod.label_many(todo, mod.VALIDATION_ADJUSTMENT, accel=True), strict=True))
        except InputError:
            labels = []
            for v in todo:
                try:
                    labels.append((v, mod.label_fe(v, mod.VALIDATION_ADJUSTMENT, accel=True)))
                except (InputError, ValueError, ArithmeticError) as exc:  # one bad vehicle does not stop the fleet
                    self.failures[v.name] = problems_text(exc)
        for v, lab in labels:
            done[v] = mod.validation_row(v, lab)
            PER_VEHICLE.put(("validation_row", v), done[v])
        return done

    def steps(self) -> Iterator[tuple[int, int]]:
        """Compare every vehicle with its published values, yielding ``(done, total)``."""
        vehicles = list(self.store.vehicles.values())
        self.param.update(progress=0, total=len(vehicles))
        self.failures = {}
        found: dict[Vehicle, dict | None] = {}
        for start in range(0, len(vehicles), VALIDATION_CHUNK):
            chunk = vehicles[start:start + VALIDATION_CHUNK]
            found.update(self._label_chunk(chunk))
            self.progress = start + len(chunk)
            yield self.progress, len(vehicles)
        empty = {"metric": None, "model_fe": math.nan, "epa_fe": math.nan, "fe_err_pct": math.nan,
                 "model_accel_0_60_s": math.nan, "epa_accel_0_60_s": math.nan, "accel_err_pct": math.nan}
        rows = []
        for v in vehicles:
            comparison = found.get(v)
            if comparison is None:  # could not be simulated: published values only
                comparison = dict(empty, vehicle_name=v.name, powertrain=v.powertrain.value,
                                  epa_fe=_num(v.validation.comb_kwh_per_mi if v.powertrain is Powertrain.BEV
                                              else v.validation.comb_mpgge),
                                  epa_accel_0_60_s=_num(v.validation.accel_0_60_s))
                comparison["metric"] = {Powertrain.BEV: "comb_kwh_per_mi",
                                        Powertrain.PHEV: "cs_comb_mpgge"}.get(v.powertrain, "comb_mpgge")
            rows.append(validation_frame_row(v, comparison))
        self.frame = pd.DataFrame(rows)

    def run(self) -> pd.DataFrame:
        for _ in self.steps():
            pass
        return self.frame

    def shown(self) -> pd.DataFrame | None:
        """The computed rows of the chosen powertrains (``None`` before a computation)."""
        if self.frame is None:
            return None
        return self.frame[self.frame["powertrain"].isin(self.powertrains)].reset_index(drop=True)

    def shares(self, metric: str) -> dict[str, float]:
        """Share of shown vehicles within 5 % and 10 % of the published value, and the pair count.

        ``metric`` is a plotted metric of :data:`VALIDATION_METRICS`, or ``"fe"``: every shown
        vehicle's fuel-economy quantity, the count ``fastsim-panel validate`` prints.
        """
        frame = self.shown()
        if frame is None or frame.empty:
            return {"n": 0, "within_5": float("nan"), "within_10": float("nan"), "no_model": []}
        if metric == "fe":
            m, p = frame["model_fe"].to_numpy(float), frame["epa_fe"].to_numpy(float)
            n, s5, s10 = label.within_shares(frame["fe_err_pct"].to_numpy(float).tolist())
        else:
            m = frame[f"model_{metric}"].to_numpy(float)
            p = frame[f"label_{metric}"].to_numpy(float)
            n = int(np.sum(np.isfinite(m) & np.isfinite(p)))
            s5, s10 = within_share(m, p, 0.05), within_share(m, p, 0.10)
        no_model = list(frame.loc[np.isfinite(p) & ~np.isfinite(m), "vehicle"])
        return {"n": n, "within_5": s5, "within_10": s10, "no_model": no_model}


# --------------------------------------------------------------------------- EPA fleet validation

#: columns a ``validation.csv`` (``fastsim-panel validate-fleet``) must have for the fleet view
FLEET_COLUMNS = ("name", "make", "model", "powertrain", "gears", "trans_group", "drive_code",
                 "physics", "procedure", "modelled_mpgge", "measured_mpgge", "error_pct")
#: procedures offered in the fleet view (label: EPA test)
FLEET_PROCEDURES = {"ftp": "FTP-75 (city)", "hwfet": "HWFET (highway)", "us06": "US06",
                    "cold_ftp": "FTP at 20 °F", "sc03": "SC03 (AC, 35 °C, after the soak)",
                    "sc03_no_ac": "SC03 without AC", "cd_udds": "BEV UDDS (MPGe)", "cd_hwy": "BEV highway (MPGe)"}
#: what each powertrain's rows are (the fleet view's notes), in the order the filters show them
FLEET_POWERTRAIN_NOTES = {
    "Conv": "conventional",
    "HEV": "hybrid (whole FTP only: the bags trade battery charge)",
    "PHEV": "plug-in hybrid, charge-sustaining tests (the list's charge-depleting rows carry no value)",
    "FCEV": "fuel cell, hydrogen mi/kg as mpgge (120 MJ/kg); no thermal model: every physics is the warm run",
    "BEV": "battery-electric, charge-depleting UDDS / highway, MPGe from the wall",
}
#: physics variants offered, in this order, when the rows have them
FLEET_PHYSICS = ("base", "thermal", "extended")
#: vehicles simulated per call of ``epa.validate_fleet`` (one progress step each)
FLEET_CHUNK = 10


#: transmission groups of ``epa.trans_group`` in the order of their gear counts
_TRANS_ORDER = {"CVT": 0, "<=6": 1, "7-8": 2, "9-10": 3}


def _choices(values) -> list[str]:
    """Distinct filter values as text, sorted naturally (numbers by value, groups by gears)."""
    def key(v: str):
        if v in _TRANS_ORDER:
            return (0, float(_TRANS_ORDER[v]), v)
        return (1, float(v), v) if v.replace(".", "", 1).isdigit() else (2, 0.0, v)
    return sorted({str(v) for v in values}, key=key)


def _gears_text(value) -> str:
    """Number of gears as filter text (``"8"``; a CVT's 1 as written in the rows)."""
    try:
        return str(int(float(value)))
    except (TypeError, ValueError):
        return str(value)


class FleetValidationState(param.Parameterized):
    """EPA test cars, model versus measured, one point per tested configuration.

    Rows are :func:`fastsim_panel.epa.validate_fleet` rows: loaded from the ``validation.csv``
    that ``fastsim-panel validate-fleet`` writes, or computed here from a fleet workbook that
    ``fastsim-panel import-epa`` writes (base and extended physics, the extended values the
    bundled 2022 list fitted: no refit, so each vehicle is independent of the others).
    :meth:`points` is :func:`fastsim_panel.epa.fleet_points` of the chosen physics and
    procedure, filtered by powertrain, transmission group and drive.
    """

    rows = param.DataFrame(default=None, allow_None=True, doc="validate_fleet rows")
    source = param.String(default="", doc="file the rows came from")
    physics = param.Selector(default="extended", objects=list(FLEET_PHYSICS))
    procedure = param.Selector(default="ftp", objects=list(FLEET_PROCEDURES))
    powertrains = param.ListSelector(default=[], objects=[], doc="powertrains shown")
    trans_groups = param.ListSelector(default=[], objects=[], doc="transmission groups shown (CVT, <=6, ...)")
    gears = param.ListSelector(default=[], objects=[], doc="numbers of gears shown")
    drives = param.ListSelector(default=[], objects=[], doc="drive codes shown (F, R, A, 4, P)")
    progress = param.Integer(default=0)
    total = param.Integer(default=0)

    def __init__(self, **params):
        super().__init__(**params)
        self.rejected: list[str] = []  # fleet-workbook vehicles that could not be validated, with the reason

    # ---- loading
    def set_rows(self, rows: pd.DataFrame, source: str) -> None:
        """Show ``rows`` (checked as :meth:`load_csv_bytes` checks a file); every filter value on."""
        rows = self._checked(rows, source)
        have = [p for p in FLEET_PHYSICS if p in set(rows["physics"])]
        if not have:
            raise InputError(Problem(f"no rows of physics {', '.join(FLEET_PHYSICS)}", file=source, column="physics"))
        physics = self.physics if self.physics in have else ("extended" if "extended" in have else have[0])
        # value before objects, so that a widget bound to the parameter never holds a value
        # outside its options (it would send None back)
        self.param.physics.objects = list(dict.fromkeys([*self.param.physics.objects, *have]))
        self.physics = physics
        self.param.physics.objects = have
        one = rows.drop_duplicates("name")
        filters = {"powertrains": _choices(one["powertrain"]), "trans_groups": _choices(one["trans_group"]),
                   "gears": _choices(_gears_text(g) for g in one["gears"]), "drives": _choices(one["drive_code"])}
        with param.parameterized.batch_call_watchers(self):
            self.param.update(**{name: [] for name in filters})
        for name, values in filters.items():
            self.param[name].objects = values
        self.param.update(rows=rows, source=source, **filters)

    @staticmethod
    def _checked(rows: pd.DataFrame, source: str) -> pd.DataFrame:
        missing = [c for c in FLEET_COLUMNS if c not in rows.columns]
        if missing:
            raise InputError([Problem("column missing (write the table with 'fastsim-panel validate-fleet')",
                                      file=source, column=c) for c in missing])
        rows = rows.copy()
        problems = []
        for c in ("modelled_mpgge", "measured_mpgge", "error_pct"):
            num = pd.to_numeric(rows[c], errors="coerce")
            bad = rows.index[num.isna() & rows[c].notna() & (rows[c].astype(str).str.strip() != "")]
            problems += [Problem(f"must be a number, got {rows.at[i, c]!r}", file=source, column=c, row=int(i) + 2)
                         for i in bad[:5]]
            rows[c] = num
        if problems:
            raise InputError(problems)
        for c in ("name", "powertrain", "trans_group", "drive_code", "physics", "procedure"):
            rows[c] = rows[c].astype(str).str.strip()
        return rows

    def load_csv_bytes(self, data: bytes, filename: str) -> None:
        """Load an uploaded ``validation.csv`` (``fastsim-panel validate-fleet --out``)."""
        try:
            rows = pd.read_csv(io.BytesIO(data))
        except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as exc:
            raise InputError(Problem(f"not a readable CSV table: {exc}", file=filename)) from None
        self.set_rows(rows, filename)

    def fleet_rows(self, data: bytes, filename: str, physics: tuple[str, ...] = ("base", "extended")
                   ) -> Generator[tuple[int, int], None, tuple[pd.DataFrame, list[str]]]:
        """Validate an uploaded fleet workbook (``fastsim-panel import-epa --out``), yielding
        ``(done, total)`` and returning ``(rows, rejected)`` for :meth:`finish`.

        ``epa.validate_fleet`` on chunks of :data:`FLEET_CHUNK` vehicles without refitting
        (the same rows as one call: each vehicle uses only the fitted defaults).  A chunk
        whose simulation fails is redone per vehicle; a vehicle that still fails is listed
        in ``rejected``.  Sets no parameter, so a worker thread may run it while the page
        stays on the server's event loop.
        """
        vehicles, tests = read_upload(data, filename, epa.read_fleet_workbook, default_suffix=".xlsx")
        variants = [epa.Physics[p.upper()] for p in physics]
        parts, rejected = [], []

        def one(vs, ts):
            return epa.validate_fleet(vs, ts, physics=variants, progress=False)[0]

        for start in range(0, len(vehicles), FLEET_CHUNK):
            vs, ts = vehicles[start:start + FLEET_CHUNK], tests.iloc[start:start + FLEET_CHUNK]
            try:
                parts.append(one(vs, ts))
            except (InputError, ValueError, ArithmeticError):
                for k, v in enumerate(vs):
                    try:
                        parts.append(one([v], ts.iloc[k:k + 1]))
                    except (InputError, ValueError, ArithmeticError) as exc:  # one bad car does not stop the fleet
                        rejected.append(f"{v.name}: {problems_text(exc)}")
            yield start + len(vs), len(vehicles)
        rows = pd.concat([p for p in parts if len(p)], ignore_index=True) if any(len(p) for p in parts) else None
        if rows is None:
            raise InputError(Problem("no vehicle of the fleet has a measured FTP or HWFET that could be simulated",
                                     file=filename))
        return rows, rejected

    def finish(self, found: tuple[pd.DataFrame, list[str]], filename: str) -> None:
        """Show the ``(rows, rejected)`` of :meth:`fleet_rows` (on the thread that owns the page)."""
        rows, rejected = found
        self.set_rows(rows, filename)
        self.rejected = rejected

    def fleet_steps(self, data: bytes, filename: str,
                    physics: tuple[str, ...] = ("base", "extended")) -> Iterator[tuple[int, int]]:
        """:meth:`fleet_rows`, its progress in :attr:`progress`, the rows then shown (:meth:`finish`)."""
        work = self.fleet_rows(data, filename, physics)
        while True:
            try:
                done, total = next(work)
            except StopIteration as stop:
                found = stop.value
                break
            self.param.update(progress=done, total=total)
            yield done, total
        self.finish(found, filename)

    def load_fleet_bytes(self, data: bytes, filename: str) -> None:
        """Validate an uploaded fleet workbook to completion (no progress reporting)."""
        for _ in self.fleet_steps(data, filename):
            pass

    def load_bytes(self, data: bytes, filename: str) -> None:
        """An uploaded ``validation.csv`` or fleet workbook (``.xlsx``), by its extension."""
        suffix = Path(filename).suffix.lower()
        if suffix == ".csv":
            self.load_csv_bytes(data, filename)
        elif suffix in (".xlsx", ".xlsm"):
            self.load_fleet_bytes(data, filename)
        else:
            raise InputError(Problem("upload the validation.csv of 'fastsim-panel validate-fleet' or the "
                                     "fleet workbook (.xlsx) of 'fastsim-panel import-epa'", file=filename))

    # ---- what is shown
    def points(self) -> pd.DataFrame | None:
        """``epa.fleet_points`` of the chosen physics and procedure, filtered (``None`` before loading)."""
        if self.rows is None:
            return None
        pts = epa.fleet_points(self.rows, self.physics, self.procedure)
        keep = (pts["powertrain"].astype(str).isin(self.powertrains)
                & pts["trans_group"].astype(str).isin(self.trans_groups)
                & pts["gears"].map(_gears_text).isin(self.gears)
                & pts["drive_code"].astype(str).isin(self.drives))
        return pts[keep].reset_index(drop=True)

    def shares(self) -> dict:
        """Shown points with a finite error: count and shares within 5 % and 10 % (``epa.fleet_points`` flags)."""
        pts = self.points()
        if pts is None:
            return {"n": 0, "within_5": float("nan"), "within_10": float("nan")}
        ok = pts[np.isfinite(pts["error_pct"].to_numpy(float))]
        if ok.empty:
            return {"n": 0, "within_5": float("nan"), "within_10": float("nan")}
        return {"n": len(ok), "within_5": float(ok["within_5"].mean()), "within_10": float(ok["within_10"].mean())}

    def summary(self) -> pd.DataFrame | None:
        """Shares per powertrain and procedure of the chosen physics, under the powertrain,
        transmission, gear and drive filters (every procedure, not only the chosen one).

        Returns
        -------
        pandas.DataFrame or None
            ``powertrain``, ``procedure`` (the :data:`FLEET_PROCEDURES` label), ``n``,
            ``within 5 %``, ``within 10 %`` [% of n], ``median error %``; ``None`` before loading.
        """
        if self.rows is None:
            return None
        r = self.rows[self.rows["physics"] == self.physics]
        keep = (r["powertrain"].astype(str).isin(self.powertrains)
                & r["trans_group"].astype(str).isin(self.trans_groups)
                & r["gears"].map(_gears_text).isin(self.gears)
                & r["drive_code"].astype(str).isin(self.drives)
                & r["procedure"].isin(list(FLEET_PROCEDURES)))
        cols = ["powertrain", "procedure", "n", "within 5 %", "within 10 %", "median error %"]
        r = r[keep]
        if r.empty:
            return pd.DataFrame(columns=cols)
        s = epa.summarize(r, by=("powertrain", "procedure"))
        if s.empty:
            return pd.DataFrame(columns=cols)
        order = {p: i for i, p in enumerate(FLEET_PROCEDURES)}
        pt_order = {p: i for i, p in enumerate(FLEET_POWERTRAIN_NOTES)}
        s = s.assign(_p=s["powertrain"].map(lambda x: pt_order.get(x, 99)), _q=s["procedure"].map(order))
        s = s.sort_values(["_p", "_q"])
        return pd.DataFrame({"powertrain": s["powertrain"], "procedure": s["procedure"].map(FLEET_PROCEDURES),
                             "n": s["n"].astype(int), "within 5 %": s["within_5_pct"].round(1),
                             "within 10 %": s["within_10_pct"].round(1),
                             "median error %": s["median_error_pct"].round(1)}).reset_index(drop=True)

    def csv_bytes(self) -> bytes:
        """The loaded rows as a ``validation.csv`` (the format ``validate-fleet`` writes)."""
        if self.rows is None:
            raise InputError("load or compute a fleet validation first")
        return self.rows.to_csv(index=False).encode()
