"""Fleet-scale validation against EPA's 2022 certification tests (the full run).

    python benchmarks/fleet_validation.py [--csv FILE] [--out-dir DIR] [--md benchmarks/fleet_validation.md]

Builds one base vehicle per tested configuration of the bundled EPA test-car list (or
``--csv``), simulates every vehicle on the procedures it was tested on with base, thermal and
extended physics, **refits** the extended physics' values on the ``fit`` half of the fleet
(``validate_fleet(refit=True)``; the ``holdout`` half is never used for fitting), and writes

* ``<out-dir>/fleet.xlsx`` (default out-dir: ``$TMPDIR/fastsim_panel_fleet_validation``), ``<out-dir>/validation.csv``, ``<out-dir>/validation.html``
  (the same files ``fastsim-panel import-epa`` / ``validate-fleet`` write), and
* the Markdown report ``benchmarks/fleet_validation.md`` with the numbers quoted in the
  README: share of vehicles within 5 % and 10 % for FTP and HWFET, base vs extended, on
  the holdout half and on all vehicles; percentiles; the cold-start penalty; and whether
  the refitted values agree with the defaults shipped in ``fastsim_panel.epa``.

Takes about a minute on one core (950 vehicles x 3 physics variants, the fits, and the two other
transmission models of the extended physics refitted for the comparison).
"""

from __future__ import annotations

import argparse
import datetime as _dt
import math
import sys
import tempfile
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np

from fastsim_panel import epa
from fastsim_panel._io import atomic_write_text as write_text_atomic
from fastsim_panel.cli.validate_fleet import fleet_report_html, report_tables
from fastsim_panel.cycle import load_cycle
from fastsim_panel.engine import simulate
from fastsim_panel.thermal.cold_losses import OIL_LAG_S
from fastsim_panel.vehicle import Powertrain

HERE = Path(__file__).resolve().parent


def _fmt(x: float, nd: int = 1) -> str:
    return "n/a" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.{nd}f}"


_ALL_PROCS = ("ftp", "hwfet", "us06", "bag1", "bag2", "bag3", "cold_ftp", "cold_bag1", "cold_bag2", "cold_bag3")


def _share_table(summary, split: str, powertrain: str, procedures=_ALL_PROCS) -> list[str]:
    s = summary[(summary.split == split) & (summary.powertrain == powertrain)]
    lines = ["| procedure | physics | n | within 5 % | within 10 % | median error % | median abs error % | p5 / p25 / p75 / p95 % |",
             "|---|---|---:|---:|---:|---:|---:|---|"]
    for proc in procedures:
        for ph in ("base", "thermal", "extended"):
            r = s[(s.procedure == proc) & (s.physics == ph)]
            if r.empty:
                continue
            r = r.iloc[0]
            lines.append(f"| {proc} | {ph} | {int(r.n)} | {_fmt(r.within_5_pct)} | {_fmt(r.within_10_pct)} | "
                         f"{_fmt(r.median_error_pct)} | {_fmt(r.median_abs_error_pct)} | "
                         f"{_fmt(r.p5_error_pct)} / {_fmt(r.p25_error_pct)} / {_fmt(r.p75_error_pct)} / {_fmt(r.p95_error_pct)} |")
    return lines


def _get(summary, split, pt, proc, ph, col):
    r = summary[(summary.split == split) & (summary.powertrain == pt) & (summary.procedure == proc) & (summary.physics == ph)]
    return float(r.iloc[0][col]) if len(r) else math.nan


def _residual_section(rows, tests) -> list[str]:
    """What the extended physics' remaining error correlates with, conventional fit half only."""
    import pandas as pd

    ext = rows[(rows.physics == "extended") & (rows.powertrain == "Conv") & (rows.split == "fit")]
    err = ext.pivot_table(index="name", columns="procedure", values="error_pct")
    t = tests[(tests.powertrain == "Conv") & (tests.split == "fit")].set_index("name")
    f = pd.DataFrame({"test weight": t.etw_lb, "rated power": t.rated_hp, "displacement": t.displacement_l,
                      "power / weight": t.rated_hp / t.etw_lb, "specific power": t.rated_hp / t.displacement_l,
                      "gears": t.gears}).join(err, how="inner")
    procs = [p for p in ("ftp", "bag1", "bag2", "bag3", "hwfet", "cold_ftp", "cold_bag1") if p in f.columns]
    L = ["## Remaining error of the extended physics (conventional, fit half only)", "",
         "Pearson correlation of the fuel-consumption error with the list's fields (n per column in the header); "
         "negative = the model burns too little fuel on vehicles with a larger value. Fit half only, so no "
         "design below was chosen on the holdout.", "",
         "| field | " + " | ".join(f"{p} (n={int(f[p].notna().sum())})" for p in procs) + " |",
         "|---|" + "---:|" * len(procs)]
    for x in ("test weight", "rated power", "displacement", "power / weight", "specific power", "gears"):
        cells = []
        for p in procs:
            ok = f[x].notna() & f[p].notna()
            cells.append(_fmt(float(np.corrcoef(f[x][ok].astype(float), f[p][ok])[0, 1]), 2) if ok.sum() > 5 else "n/a")
        L.append(f"| {x} | " + " | ".join(cells) + " |")
    pw = pd.qcut(f["power / weight"], 6)
    L += ["", "Median error % by power-to-weight sextile (hp/lb x 1000):", "",
          "| power / weight | n | " + " | ".join(procs) + " |", "|---|---:|" + "---:|" * len(procs)]
    for b, g in f.groupby(pw, observed=True):
        L.append(f"| {1000 * b.left:.0f}-{1000 * b.right:.0f} | {len(g)} | "
                 + " | ".join(_fmt(float(g[p].median())) for p in procs) + " |")
    L += ["", "Median error % by drive code:", "", "| drive | n | " + " | ".join(procs) + " |",
          "|---|---:|" + "---:|" * len(procs)]
    for dcode, g in f.join(t.drive_code).groupby("drive_code"):
        L.append(f"| {dcode} | {len(g)} | " + " | ".join(_fmt(float(g[p].median())) for p in procs) + " |")
    L += [""]
    return L


_MQ_ROWS = (("Conv", ("ftp", "hwfet", "us06", "cold_ftp", "sc03")), ("HEV", ("ftp", "hwfet", "us06", "cold_ftp")),
            ("BEV", ("cd_udds", "cd_hwy")))


def _fitted_args(fitted: dict) -> dict:
    """validate_fleet keywords that reproduce a refit's extended physics without refitting."""
    maps = {g: [fitted[f"map_{g}_{k:g}"] for k in epa.trans_model.MAP_KNOTS_FRAC] for g in epa.fitted.DEFAULT_MAPS[epa.DEFAULT_TRANS_MODEL]}
    return dict(trans_maps=maps, cold_start_strength=fitted["cold_start_strength"],
                cold_losses=(fitted["cold_engine_kw_per_l"], fitted["cold_drivetrain"]), tc_slip=fitted["tc_slip"],
                hybrid_cold_losses=(fitted["hev_cold_engine_kw_per_l"], fitted["hev_cold_drivetrain"]),
                sc03_ac_cop=fitted["sc03_ac_cop"], fcev_fc_eff_mult=fitted["fcev_fc_eff_mult"])


def _eer_regression(rows, tests) -> list[str]:
    """Fit half only: slope of the fuel-consumption error (uncorrected measured values) on the
    tests' Energy Economy Rating; a drive-quality effect of the tractive share s gives slope -s."""
    t = tests.set_index("name")
    L = ["| powertrain | procedure | physics | n (EER known) | slope % per EER % | standard error | "
         "expected -s (mean tractive share) |", "|---|---|---|---:|---:|---:|---:|"]
    for pt, procs in _MQ_ROWS:
        for proc in procs:
            key = proc
            if f"eer_{key}" not in t.columns:
                continue
            for ph in ("base", "extended"):
                r = rows[(rows.split == "fit") & (rows.powertrain == pt) & (rows.procedure == proc) & (rows.physics == ph)]
                eer = t.loc[r.name, f"eer_{key}"].to_numpy(float)
                err = r.error_pct.to_numpy(float)
                ok = np.isfinite(eer) & np.isfinite(err)
                if ok.sum() < 8:
                    continue
                x, y = eer[ok], err[ok]
                slope, icpt = np.polyfit(x, y, 1)
                resid = y - (slope * x + icpt)
                se = math.sqrt(float(resid @ resid) / (len(x) - 2) / float(((x - x.mean()) ** 2).sum()))
                share = float(np.nanmean(t.loc[r.name[ok], f"tractive_share_{key}"].to_numpy(float)))
                L.append(f"| {pt} | {proc} | {ph} | {int(ok.sum())} | {slope:+.2f} | {se:.2f} | {-share:+.2f} |")
    return L


def _measurement_section(variants: dict, n_adfe_vehicles: int, n_adfe_tests: int, regression: list[str]) -> list[str]:
    labels = list(variants)
    L = ["## Measured values: analytically derived tests and drive quality (SAE J2951)", "",
         f"{n_adfe_tests} of the list's tests carry `Analytically Derived FE?` = Yes: their value is computed from "
         "another tested configuration (`ADFE Test Number`, with the road-load horsepower, test weight and N/V of "
         "that test; 40 CFR 600.006), not measured. A validation of a model against measurements takes measured "
         "values only, so the fleet (and every fit on its fit half, which before also used those rows) skips them "
         f"(`epa.build_fleet(**epa.MEASURED_VALUES)`: `adfe='exclude'`); they are validated separately below ({n_adfe_vehicles} configurations, "
         "`adfe='only'`, run with the extended physics' values refitted on the measured fit half; both halves "
         "out-of-sample).", "",
         "Each test's drive quality: the list's `DT-Energy Economy Rating` (EER, SAE J2951: EER = [1 - (D_driven / "
         "CE_driven) / (D_target / CE_target)] x 100, CE the positive tractive energy of the road load A + B v + C v^2 "
         "and the ETW inertia; 99.99 = missing, |EER| > 10 % taken as a data error). A test driven with EER > 0 "
         "needed more tractive energy per mile than the schedule. Only the tractive share s of the measured fuel "
         "scales with it (the Willans-line intercept -- idle, accessories, zero-load friction -- is "
         "time-proportional): s = CE_schedule / (eta E_measured), E the measured energy per mile, eta the marginal "
         "efficiency to the wheels (`epa.drive_quality.MARGINAL_WHEEL_EFF`: 0.36 fuel, 0.5 hydrogen, 0.73 from the wall), "
         "clipped to [0, 1] (about 0.55 on a conventional FTP, 0.8 on the HWFET and US06; hybrids and "
         "battery-electric vehicles, with no idle fuel and regenerative braking, reach the clip); per test FE_schedule = FE / (1 - s EER / 100) (`epa.drive_quality.eer_corrected_fe`), then the "
         "harmonic mean of repeats (`epa.build_fleet(eer_correction=True)`). It corrects the measurement, so both "
         "physics variants compare with the same corrected values. Nothing in it is fitted.", "",
         "Check on the fit half (measured tests, uncorrected values): regression of the fuel-consumption error on "
         "the configuration's mean EER per procedure. A drive-quality effect gives a slope near -s; the EER "
         "spread (p10-p90 about -1 .. +1 %) against a 5-10 % model error leaves the slope's standard error "
         "comparable to s, so the data can confirm the sign at most, not fit s:", ""] + regression + [
         "", "Shares within 5 % (n in brackets); the headline's column is the last measured one:", "",
         "| powertrain | procedure | physics | split | " + " | ".join(labels) + " |",
         "|---|---|---|---|" + "---:|" * len(labels)]
    for pt, procs in _MQ_ROWS:
        for proc in procs:
            for ph in ("base", "extended"):
                for split in ("fit", "holdout"):
                    cells = []
                    for lab in labels:
                        tab = variants[lab]
                        r = tab[(tab.split == split) & (tab.powertrain == pt) & (tab.procedure == proc) & (tab.physics == ph)]
                        cells.append(f"{_fmt(float(r.iloc[0].within_5_pct))} ({int(r.iloc[0].n)})" if len(r) else "n/a")
                    if all(c == "n/a" for c in cells):
                        continue
                    L.append(f"| {pt} | {proc} | {ph} | {split} | " + " | ".join(cells) + " |")
    return L + [""]


def _attrs(r: SimpleNamespace, names: str) -> tuple:
    """The attributes of ``r`` named in ``names`` (blank-separated), in that order."""
    return tuple(getattr(r, n) for n in names.split())


def _run(args) -> SimpleNamespace:
    """Every run of the report: the fleet, the validation with the refit, the other transmission
    models and the measured-value variants, and what the sections read from them."""
    out_dir = Path(args.out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    df = epa.read_test_cars(args.csv)
    fleet = epa.build_fleet(df, **epa.MEASURED_VALUES)
    epa.write_fleet_workbook(fleet, out_dir / "fleet.xlsx", overwrite=True)
    vehicles, tests = epa.read_fleet_workbook(out_dir / "fleet.xlsx")  # what users validate
    t_import = time.perf_counter() - t0
    rows, fitted = epa.validate_fleet(vehicles, tests, refit=True, progress=True)
    t_run = time.perf_counter() - t0 - t_import
    # the other transmission models, refitted the same way on the fit half, for the comparison
    # on the holdout (the shipped default is the one run above)
    by_model = {epa.DEFAULT_TRANS_MODEL: (report_tables(rows)["by_split"], fitted)}
    for tm in epa.TransModel:
        if tm is not epa.DEFAULT_TRANS_MODEL:
            r_tm, f_tm = epa.validate_fleet(vehicles, tests, physics=(epa.Physics.EXTENDED,), refit=True,
                                            progress=True, trans_model=tm)
            by_model[tm] = (report_tables(r_tm)["by_split"], f_tm)
    # the measured-value choices: all tests uncorrected (as before), measured only uncorrected,
    # and the analytically derived tests alone with the values refitted above
    base_ext = (epa.Physics.BASE, epa.Physics.EXTENDED)
    variants = {}
    for label, kw in (("all tests, uncorrected", dict(adfe="include", eer_correction=False)),
                      ("measured, uncorrected", dict(adfe="exclude", eer_correction=False))):
        fl = epa.build_fleet(df, **kw)
        r_v, _f = epa.validate_fleet(fl.vehicles, fl.tests, physics=base_ext, refit=True, progress=True)
        variants[label] = report_tables(r_v)["by_split"]
        if label == "measured, uncorrected":
            regression = _eer_regression(r_v, fl.tests)
    variants["measured, EER-corrected (headline)"] = report_tables(rows)["by_split"]
    adfe_fleet = epa.build_fleet(df, adfe="only",
                                 eer_correction=True)
    r_adfe, _f = epa.validate_fleet(adfe_fleet.vehicles, adfe_fleet.tests, physics=base_ext, progress=True,
                                    **_fitted_args(fitted))
    variants["analytically derived, EER-corrected"] = report_tables(r_adfe)["by_split"]
    n_adfe_tests = int(df["adfe"].sum())
    write_text_atomic(out_dir / "validation.csv", rows.to_csv(index=False))
    write_text_atomic(out_dir / "validation.html", fleet_report_html(rows, fitted, "EPA 2022 fleet validation"))
    tabs = report_tables(rows)
    s, cold = tabs["by_split"], tabs["cold"]

    n_conv = int((tests.powertrain == "Conv").sum())
    n_hev = int((tests.powertrain == "HEV").sum())
    n_bev = int((tests.powertrain == "BEV").sum())
    n_phev = int((tests.powertrain == "PHEV").sum())
    n_fcev = int((tests.powertrain == epa.base_vehicles.FCEV).sum())
    conv_fit = tests[(tests.split == "fit") & (tests.powertrain == "Conv")]
    s_ref = float(np.median(conv_fit.rated_hp * epa.base_vehicles.KW_PER_HP / conv_fit.displacement_l))
    n_sim = rows.name.nunique()
    # agreement of the refit with the shipped defaults
    dmax = max(abs(fitted[f"map_{g}_{k:g}"] - v) for g, m in epa.fitted.DEFAULT_MAPS[epa.DEFAULT_TRANS_MODEL].items()
               for k, v in zip(epa.trans_model.MAP_KNOTS_FRAC, m, strict=True))
    dk = abs(fitted["cold_start_strength"] - epa.fitted.DEFAULT_COLD_START_STRENGTH)
    dcl = max(abs(fitted["cold_engine_kw_per_l"] - epa.fitted.DEFAULT_COLD_ENGINE_KW_PER_L),
              abs(fitted["cold_drivetrain"] - epa.fitted.DEFAULT_COLD_DRIVETRAIN),
              abs(fitted["hev_cold_engine_kw_per_l"] - epa.fitted.DEFAULT_HEV_COLD_ENGINE_KW_PER_L),
              abs(fitted["hev_cold_drivetrain"] - epa.fitted.DEFAULT_HEV_COLD_DRIVETRAIN))

    return SimpleNamespace(
        out_dir=out_dir, t0=t0, df=df, fleet=fleet, t_import=t_import, t_run=t_run, by_model=by_model,
        base_ext=base_ext, variants=variants, adfe_fleet=adfe_fleet, n_adfe_tests=n_adfe_tests, tabs=tabs,
        n_conv=n_conv, n_hev=n_hev, n_bev=n_bev, n_phev=n_phev, n_fcev=n_fcev, conv_fit=conv_fit,
        s_ref=s_ref, n_sim=n_sim, dmax=dmax, dk=dk, dcl=dcl, vehicles=vehicles, tests=tests, rows=rows,
        fitted=fitted, r_adfe=r_adfe, s=s, cold=cold, regression=regression
    )


def _intro_section(r: SimpleNamespace) -> list[str]:
    df, fleet, vehicles, tests, s, t_import, t_run = _attrs(r, "df fleet vehicles tests s t_import t_run")
    n_conv, n_hev, n_bev, n_phev, n_fcev, n_sim = _attrs(r, "n_conv n_hev n_bev n_phev n_fcev n_sim")
    variants, adfe_fleet, n_adfe_tests, regression = _attrs(r, "variants adfe_fleet n_adfe_tests regression")
    L = ["# Fleet validation against EPA 2022 certification tests",
         "",
         f"Generated by `python benchmarks/fleet_validation.py` on {_dt.date.today().isoformat()} "
         f"({t_import:.0f} s import, {t_run:.0f} s simulation and fitting).",
         "",
         f"* Input: {len(df)} tests of the bundled EPA test-car list (`fastsim_panel/data/epa_test_cars/22-tstcar.csv`).",
         f"* Vehicles built: **{len(vehicles)}** ({n_conv} conventional, {n_hev} hybrid, {n_phev} plug-in hybrid, {n_fcev} fuel-cell, "
         f"{n_bev} battery-electric); "
         f"{len(fleet.rejected)} configurations rejected, {len(fleet.skipped_tests)} tests not used "
         "(see the fleet workbook's `EPA rejected` sheet):",
    ]
    for reason, n in fleet.rejected["reason"].str.split(";").str[0].str.split(":").str[0].value_counts().items():
        L.append(f"  * {n} x {reason}")
    L += [f"* Vehicles simulated: **{n_sim}**; the `holdout` half ({int((tests.split == 'holdout').sum())} vehicles, "
          "split by a hash of the nameplate family, `epa.family`: make + nameplate with the make not repeated, "
          "rebadged twins and nameplates sharing a test vehicle joined, so no variant or twin of a holdout "
          "vehicle was seen in fitting) was used for no fitting. Every share below is marked fit half "
          "(in-sample for the extended physics) or holdout (out-of-sample).",
          "* Error = fuel-consumption error, 100 (FE measured / FE model - 1): positive = the model uses more fuel "
          "(as the report's Figure 36). Measured values: harmonic mean of a configuration's repeat tests; "
          "diesel mpg converted to mpgge (37.66 kWh/gal).",
          "",
          "## Headline (conventional vehicles, holdout half)",
          "",
          "| procedure | physics | within 5 % | within 10 % | median abs error % |",
          "|---|---|---:|---:|---:|"]
    for proc in ("ftp", "hwfet"):
        for ph in ("base", "extended"):
            L.append(f"| {proc.upper()} | {ph} | {_fmt(_get(s, 'holdout', 'Conv', proc, ph, 'within_5_pct'))} | "
                     f"{_fmt(_get(s, 'holdout', 'Conv', proc, ph, 'within_10_pct'))} | "
                     f"{_fmt(_get(s, 'holdout', 'Conv', proc, ph, 'median_abs_error_pct'))} |")
    d5 = _get(s, "holdout", "Conv", "ftp", "extended", "within_5_pct") - _get(s, "holdout", "Conv", "ftp", "base", "within_5_pct")
    d10 = _get(s, "holdout", "Conv", "ftp", "extended", "within_10_pct") - _get(s, "holdout", "Conv", "ftp", "base", "within_10_pct")
    dm = _get(s, "holdout", "Conv", "ftp", "base", "median_abs_error_pct") - _get(s, "holdout", "Conv", "ftp", "extended", "median_abs_error_pct")
    d5t = _get(s, "holdout", "Conv", "ftp", "thermal", "within_5_pct") - _get(s, "holdout", "Conv", "ftp", "base", "within_5_pct")
    d10t = _get(s, "holdout", "Conv", "ftp", "thermal", "within_10_pct") - _get(s, "holdout", "Conv", "ftp", "base", "within_10_pct")
    L += ["",
          f"Extended vs base physics on the FTP (holdout): {d5:+.1f} points within 5 %, {d10:+.1f} points within 10 %, "
          f"median absolute error {dm:.1f} points lower. The thermal model with its bundled generic set alone "
          f"changes the shares within 5 % / 10 % by {d5t:+.1f} / {d10t:+.1f} points: it over-predicts the cold "
          "start (next section), which base physics partly offsets with too much fuel in the warm bags.",
          ""]
    L += _measurement_section(variants, len(adfe_fleet.vehicles), n_adfe_tests, regression)
    return L


def _cold_penalty_section(r: SimpleNamespace) -> list[str]:
    rows, fitted, cold = _attrs(r, "rows fitted cold")
    L: list[str] = []
    if len(cold):
        c = cold[(cold.powertrain == "Conv")]
        L += ["## Cold-start penalty: bag 3 / bag 1 fuel economy (conventional)",
              "",
              "| physics | split | modelled median | measured median | median abs ratio error % |",
              "|---|---|---:|---:|---:|"]
        for r in c.itertuples():
            L.append(f"| {r.physics} | {r.split} | {r.modelled_ratio:.3f} | {r.measured_ratio:.3f} | {r.abs_ratio_error_pct:.1f} |")
        cs = epa.cold_start_penalty(rows)
        corr = {}
        for ph in ("thermal", "extended"):
            x = cs[(cs.physics == ph) & (cs.split == "holdout") & (cs.powertrain == "Conv")]
            corr[ph] = float(np.corrcoef(x.modelled_ratio, x.measured_ratio)[0, 1]) if len(x) > 2 else math.nan
        L += ["",
              "FASTSim base has no cold start (ratio 1.000); the measured 2022 fleet loses about 13 % of bag 3's "
              "fuel economy in the cold bag 1. The bundled generic warm-up set (report Table 3, a 2.5 L engine, "
              "for every engine) over-predicts the penalty and gets its trend with engine size backwards "
              f"(holdout correlation of modelled with measured ratio {corr['thermal']:+.2f}): with one thermal mass "
              "a small engine warms slowest, while in the data larger engines lose more. The extended physics "
              "scales the engine's thermal mass with displacement (and its size with displacement^1/3) and fits one "
              f"fleet-wide strength of the eq. 20 cold-efficiency loss on the fit half (k = {fitted['cold_start_strength']:.3f}); "
              f"holdout correlation {corr['extended']:+.2f}.",
              ""]
    return L


def _cold_ftp_section(r: SimpleNamespace) -> list[str]:
    tests, s = _attrs(r, "tests s")
    L: list[str] = []
    n_cold = int(tests.meas_cold_ftp.notna().sum())
    L += ["## The 20 degF FTP (\"Cold CO\" tests)", "",
          f"{n_cold} configurations were tested only at 20 degF (-6.7 degC; none of them also at 22 degC). The thermal "
          "variants soak and drive the FTP at -6.7 degC with the cabin heater and the defroster blower on "
          f"(40 CFR 1066.710; blower {epa.cold_start.DEFROST_BLOWER_KW:g} kW electrical, `epa.cold_start.cold_ftp_conditions`) and the road "
          "load at the cold air density. The extended physics adds the cold losses of "
          "`fastsim_panel.thermal.cold_losses` (`epa.ColdLosses`): engine friction growing with the sump oil's "
          "viscosity (Vogel equation of a 0W-20, friction ~ viscosity^0.24 after Shayler et al., SAE 931153; "
          "~ displacement x engine speed) and a cold drivetrain / tyres warming with distance, on both FTPs (22 degC and "
          "20 degF). Their two amplitudes are fitted on the fit half's 20 degF bags (least squares of the relative bag "
          "fuel) together with the eq. 20 strength on the fit half's 22 degC bag 3 / bag 1 ratio (`epa.cold_start.fit_cold_model`), "
          "so the fit half's 20 degF rows are in-sample, the holdout's out-of-sample. "
          "Conventional vehicles, median fuel-consumption error per bag and share within 5 % (FTP):", "",
          "| split | physics | n | FTP within 5 % | FTP within 10 % | FTP median % | bag 1 median % | bag 2 median % | bag 3 median % |",
          "|---|---|---:|---:|---:|---:|---:|---:|---:|"]
    for sp in ("holdout", "fit"):
        for ph in ("base", "thermal", "extended"):
            L.append(f"| {sp} | {ph} | {_fmt(_get(s, sp, 'Conv', 'cold_ftp', ph, 'n'), 0)} | "
                     f"{_fmt(_get(s, sp, 'Conv', 'cold_ftp', ph, 'within_5_pct'))} | "
                     f"{_fmt(_get(s, sp, 'Conv', 'cold_ftp', ph, 'within_10_pct'))} | "
                     f"{_fmt(_get(s, sp, 'Conv', 'cold_ftp', ph, 'median_error_pct'))} | "
                     + " | ".join(_fmt(_get(s, sp, 'Conv', f'cold_bag{b}', ph, 'median_error_pct')) for b in (1, 2, 3))
                     + " |")
    L += ["",
          "Base physics has no temperature and misses the cold test by about a fifth. A linear eq. 20 line "
          "fitted at 22 degC alone is too weak at -7 degC; with the viscosity-driven friction the cold-start loss "
          "grows faster than linearly as the soak temperature drops, and the drivetrain term (still cold after the "
          "10-minute key-off soak) carries bags 2 and 3. The extra fuel of the cold losses does not heat the "
          "engine in the model (post-processing of the kernel's run).", "",
          "Sump-oil lag, drivetrain warm-up distance and friction-viscosity exponent fitted on the fit half "
          "(docs/decisions/epa-cold-losses.md: each design's amplitudes and eq. 20 strength refitted "
          "as `epa.cold_start.fit_cold_model` does, fit half only): over lags 0 / 300 / 900 / 1800 s x warm-up distances 5 / 10 "
          "/ 20 km x exponents 0.24 / 0.35 / 0.5 the best mean of the fit half's 22 degC and 20 degF FTP shares "
          f"within 5 % is the literature set ({OIL_LAG_S:g} s, 10 km, 0.24: 53.5 / 51.2 %; 1800 s ties, since the "
          "engine term fits to 0 either way; exponent 0.5 gives 53.2 / 51.2 % with 20 degF bag medians nearer 0, "
          "not better on the shares), so the shipped values stay. Also tried there and not adopted (fit half): "
          "a cold-tyre rolling-resistance term ~ (22 degC - T_soak) x A v (fits to 0 with a 10 km tyre warm-up; with "
          "5 km 49.1 / 51.2 %), drivetrain cooling during the key-off soak (time constant 600 / 1200 / 2400 s: "
          "at most 52.6 / 48.8 %) and a catalyst-heating fuel ~ rated power in the first 60 s (52.2 / 44.2 %, the "
          "strength then at the grid's lower edge). The 20 degF misses of the fit half are the high power-to-weight "
          "vehicles (table in the residual section below): no cold-loss shape tried separates them.", ""]
    return L


def _trans_model_section(r: SimpleNamespace) -> list[str]:
    by_model, vehicles = _attrs(r, "by_model vehicles")
    L: list[str] = []
    hi20 = []
    for veh in [v for v in vehicles if v.powertrain is Powertrain.CONV][:100]:
        for cyc in ("udds", "hwfet"):
            r = simulate(veh, load_cycle(cyc))
            hi20.append(float(r.fuel_kw[r.fc_out_kw > 0.2 * veh.fc_max_power_kw].sum() / r.fuel_kw.sum()))
    labels = {epa.TransModel.GROUP_MAPS: "per-group fitted maps, no gear count",
              epa.TransModel.GEARS_POOLED: "gear count + residual (stepped, CVT)",
              epa.TransModel.GEARS_GROUP: "gear count + residual per group"}
    L += ["## Transmission model of the extended physics (holdout, conventional)", "",
          "`epa.TransModel`: GEARS_* build stepped transmissions with `trans_num_gears` = the tested gear count "
          "(the Vehicle-level model workbook users get: 2 %/gear vs a 6-speed from 40 % output, none at or below "
          "20 %) and fit only a residual map on the fit half: GEARS_POOLED one for all stepped transmissions and "
          "one for the CVTs, GEARS_GROUP one per group CVT / <=6 / 7-8 / 9-10. GROUP_MAPS fits one map per group "
          "and has no gear count. Each was refitted on the same fit half with the same key-off FTP; "
          f"shipped default: **{epa.DEFAULT_TRANS_MODEL.name}**.", "",
          f"Share of UDDS and HWFET fuel (base physics, first {len(hi20) // 2} conventional vehicles, per run) burnt above "
          f"20 % of rated output, where the gear-count model acts at all: median {100 * np.median(hi20):.1f} %, "
          f"max {100 * np.max(hi20):.1f} %. On these cycles the Vehicle-level model therefore hardly changes a "
          "vehicle, and the fitted group differences sit at 0-4 % output (idle and light cruise) and are not "
          "monotone in the gear count (<=6 / 7-8 / 9-10 at 1.5 % output: see the maps below). A single stepped "
          "residual therefore loses the group information; a per-group residual on top of the gear count "
          "reproduces the group maps (the gear count adds a little within-group spread on the US06).", "",
          "| procedure | transmission model | within 5 % | within 10 % | median abs error % |",
          "|---|---|---:|---:|---:|"]
    for proc in ("ftp", "hwfet", "us06", "bag3"):
        for tm, (tab, _f) in sorted(by_model.items()):
            label = labels[tm] + (" (shipped)" if tm is epa.DEFAULT_TRANS_MODEL else "")
            L.append(f"| {proc.upper()} | {label} | {_fmt(_get(tab, 'holdout', 'Conv', proc, 'extended', 'within_5_pct'))} | "
                     f"{_fmt(_get(tab, 'holdout', 'Conv', proc, 'extended', 'within_10_pct'))} | "
                     f"{_fmt(_get(tab, 'holdout', 'Conv', proc, 'extended', 'median_abs_error_pct'))} |")
    return L


def _fitted_section(r: SimpleNamespace) -> list[str]:
    by_model, dmax, dk, dcl, fitted = _attrs(r, "by_model dmax dk dcl fitted")
    L: list[str] = []
    L += ["", "## Fitted on the fit half (extended physics)", "",
          f"* Eq. 20 cold-loss strength k = {fitted['cold_start_strength']:.4f} "
          f"(target: measured median bag 3 / bag 1 = {fitted.get('measured_bag3_over_bag1_fit', math.nan):.4f}).",
          f"* Cold losses (`epa.ColdLosses`): engine friction f = {fitted.get('cold_engine_kw_per_l', math.nan):.4f} kW of "
          f"fuel per L at idle speed, drivetrain a = {fitted.get('cold_drivetrain', math.nan):.4f} "
          "(with the strength above, `epa.cold_start.fit_cold_model`); conventional vehicles, on the FTPs and the SC03.",
          f"* Cold losses of the hybrids (`epa.cold_start.fit_hybrid_cold_losses`, the fit half's hybrid FTPs at 22 degC and "
          f"20 degF, weighted values): f = {fitted.get('hev_cold_engine_kw_per_l', math.nan):.4f} kW/L, "
          f"a = {fitted.get('hev_cold_drivetrain', math.nan):.4f}; on the hybrids' FTPs and SC03.",
          f"* Torque-converter slip at stall (`epa.driveline`, codes A/SA/CVT/SCV, fitted with the maps, "
          f"`epa.engine_map.fit_tc_slip`, grid {', '.join(f'{x:g}' for x in epa.engine_map.DEFAULT_TC_SLIP_GRID)}): "
          f"s = {fitted.get('tc_slip', math.nan):g}.",
          "* Engine-map efficiency multipliers (GEARS_*: residual on top of the gear-count model) at output fractions "
          + ", ".join(f"{k:g}" for k in epa.trans_model.MAP_KNOTS_FRAC) + ":"]
    for tm, (_tab, f_tm) in sorted(by_model.items()):
        L.append(f"  * {tm.name} (k = {f_tm['cold_start_strength']:.4f}):")
        for g in epa.trans_model.map_groups(tm):
            L.append(f"    * {g}: " + ", ".join(f"{f_tm[f'map_{g}_{k:g}']:.4f}" for k in epa.trans_model.MAP_KNOTS_FRAC))
    L += [f"* Shipped defaults (`epa.fitted.DEFAULT_MAPS[{epa.DEFAULT_TRANS_MODEL.name}]`, `DEFAULT_COLD_START_STRENGTH`, "
          "`DEFAULT_COLD_ENGINE_KW_PER_L`, `DEFAULT_COLD_DRIVETRAIN`, `DEFAULT_HEV_COLD_*`) differ from this refit by at most "
          f"{dmax:.4f} (map), {dk:.4f} (k) and {dcl:.4f} (cold-loss amplitudes).", ""]
    return L


def _sc03_section(r: SimpleNamespace) -> list[str]:
    fitted, s = _attrs(r, "fitted s")
    L: list[str] = []
    # SC03
    L += ["## SC03 air-conditioning test (40 CFR 1066.835)", "",
          "As EPA runs it (`epa.sc03.sc03_mpgge`): 35 degC cell, 850 W/m2 solar load; the vehicle soaked at 35 degC drives "
          f"a {epa.sc03.SC03_PRECONDITION_S:g} s preconditioning drive (UDDS bag-1 trace) with the AC on, then a "
          f"{epa.sc03.SC03_SOAK_S:g} s key-off soak (engine off: no fuel, no heat, as the FTP's; AC off, the cabin heating "
          "under the sun: `epa.sc03.sc03_cabin`, the cabin model of `fastsim_panel.thermal`), then the SC03 with the AC "
          "holding 22 degC from the hot cabin and the engine warm from the preconditioning (the AC load reaches the "
          "kernel as an auxiliary load; only the SC03's fuel counts). Base physics has no AC (the warm SC03 alone); "
          "`sc03_no_ac` = the same sequence with the AC off. Extended: friction, maps and k as on the FTP, and one "
          f"AC COP fitted on the fit half's conventional SC03 tests (median error 0): COP = {fitted.get('sc03_ac_cop', math.nan):.3f} "
          "(thermal sets' default 2.0). Command: `python benchmarks/fleet_validation.py`.", "",
          "| powertrain | split | physics | procedure | n | within 5 % | within 10 % | median error % |",
          "|---|---|---|---|---:|---:|---:|---:|"]
    for pt in ("Conv", "HEV", "PHEV"):
        for split in ("fit", "holdout"):
            for ph in ("base", "thermal", "extended"):
                for proc in ("sc03", "sc03_no_ac"):
                    n = _get(s, split, pt, proc, ph, "n")
                    if math.isnan(n):
                        continue
                    L.append(f"| {pt} | {split}{' (in-sample)' if split == 'fit' and ph == 'extended' and proc == 'sc03' else ''} | {ph} | {proc} | {int(n)} | "
                             f"{_fmt(_get(s, split, pt, proc, ph, 'within_5_pct'))} | {_fmt(_get(s, split, pt, proc, ph, 'within_10_pct'))} | "
                             f"{_fmt(_get(s, split, pt, proc, ph, 'median_error_pct'))} |")
    return L


def _bev_section(r: SimpleNamespace) -> list[str]:
    fleet, tests, s = _attrs(r, "fleet tests s")
    L: list[str] = []
    # BEVs
    unit = fleet.skipped_tests[fleet.skipped_tests.reason.str.startswith("unit error")]
    L += ["", "## Battery-electric vehicles: charge-depleting UDDS and highway (MPGe from the wall)", "",
          "Built from the public fields only (`epa.base_vehicles.bev_vehicle`: ETW, A/B/C, rated power; aux "
          f"{epa.base_vehicles.BEV_AUX_KW} kW, charger {epa.base_vehicles.BEV_CHARGER_EFF}, FASTSim's motor map read in absolute power up to "
          f"{epa.base_vehicles.BEV_MOTOR_MAP_REF_KW:g} kW); nothing is fitted, so both halves are out-of-sample (the defaults were "
          "chosen from physics after seeing the default result on all rows). Base = FASTSim defaults (aux 0.7 kW, "
          "charger 0.86, map in fractions of rated power).", "",
          "| split | physics | procedure | n | within 5 % | within 10 % | median error % |", "|---|---|---|---:|---:|---:|---:|"]
    for split in ("fit", "holdout", "all"):
        for ph in ("base", "extended"):
            for proc in epa.validate.BEV_PROCEDURES:
                n = _get(s, split, "BEV", proc, ph, "n")
                if math.isnan(n):
                    continue
                L.append(f"| {split} | {ph} | {proc} | {int(n)} | {_fmt(_get(s, split, 'BEV', proc, ph, 'within_5_pct'))} | "
                         f"{_fmt(_get(s, split, 'BEV', proc, ph, 'within_10_pct'))} | {_fmt(_get(s, split, 'BEV', proc, ph, 'median_error_pct'))} |")
    L += ["", f"{len(unit)} battery-electric test rows carry a value in kWh/100 mi in the MPGe column "
          f"(below {epa.fleet.BEV_MPGE_RANGE[0]:g}; `epa.fleet.kwh_per_100mi_suspect`) and are listed, not compared:", ""]
    for r in unit.itertuples():
        L.append(f"* csv row {r.csv_row}: {r.name}: {r.reason}")
    notes = tests[(tests.powertrain == "BEV") & (tests.note.astype(str).str.len() > 0) & tests.note.notna()]
    for r in notes.itertuples():
        L.append(f"* {r.name}: {r.note}")
    return L


def _phev_fcev_section(r: SimpleNamespace) -> list[str]:
    fleet, s_ref, tests, fitted, s = _attrs(r, "fleet s_ref tests fitted s")
    L: list[str] = []
    # plug-in hybrids and fuel-cell vehicles
    cd_blank = fleet.skipped_tests[fleet.skipped_tests.reason.str.startswith("charge-depleting test with no value")]
    L += ["", "## Plug-in hybrids (charge-sustaining) and fuel-cell vehicles", "",
          f"Plug-in hybrids (`epa.base_vehicles.phev_vehicle`): engine = rated power, motor {epa.base_vehicles.PHEV_MC_FRAC_OF_FC} x engine, "
          f"battery {epa.base_vehicles.PHEV_ESS_KWH:g} kWh in SOC {epa.base_vehicles.PHEV_MIN_SOC}-{epa.base_vehicles.PHEV_MAX_SOC} (not in the list), the Atkinson "
          "map for a power-split (e-CVT) and the SI map for a parallel (P2, stepped gearbox) hybrid "
          "(`epa.base_vehicles.phev_architecture`); run charge-sustaining with zero net battery charge "
          "(`epa.validate.charge_sustaining_vehicle`, as EPA corrects the CS tests, SAE J1711); extended = the hybrids' "
          "extended physics (displacement-scaled cold start, cold losses; no map correction). "
          f"The list's {len(cd_blank)} charge-depleting rows of plug-in hybrids carry no value (RND_ADJ_FE, CO2 and "
          "bags blank), so no charge-depleting comparison and no battery sizing from them is possible; "
          "none of them holds a kWh/100 mi value (the unit errors are all battery-electric rows, above). "
          "Fuel-cell vehicles (`epa.base_vehicles.fcev_vehicle`, FASTSim's H2FC hybrid; the list's hydrogen 'MPG' is mi/kg, "
          f"converted with {epa.base_vehicles.KWH_PER_KG_H2:.2f} kWh/kg) have no thermal model: base = FASTSim's warm run; extended "
          "(`epa.validate.fcev_extended`) = the BEV dyno defaults (0.3 kW auxiliary load, motor map in absolute power) and "
          "FASTSim's H2FC map times one multiplier fitted on the fit half's fuel-cell FTP and HWFET (`epa.validate.fit_fcev_fc_eff`, "
          f"median error 0): m = {fitted.get('fcev_fc_eff_mult', math.nan):.3f} (peak map efficiency "
          f"{0.60 * fitted.get('fcev_fc_eff_mult', math.nan):.2f}, above the ~0.6 of a PEM fuel-cell system: the "
          "multiplier also carries what else the base model misses at light load). Fit-half FCEV extended rows are "
          "in-sample; PHEV rows and FCEV base rows are not fitted (the other fits use conventional fit-half rows only), "
          "so both halves are out-of-sample there.", "",
          "| powertrain | split | physics | procedure | n | within 5 % | within 10 % | median error % |",
          "|---|---|---|---|---:|---:|---:|---:|"]
    for pt in ("PHEV", epa.base_vehicles.FCEV):
        for split in ("fit", "holdout", "all"):
            for ph in ("base", "extended"):
                for proc in ("ftp", "hwfet", "us06", "cold_ftp"):
                    n = _get(s, split, pt, proc, ph, "n")
                    if math.isnan(n):
                        continue
                    tag = " (in-sample)" if pt == epa.base_vehicles.FCEV and split == "fit" and ph == "extended" else ""
                    L.append(f"| {pt} | {split}{tag} | {ph} | {proc} | {int(n)} | {_fmt(_get(s, split, pt, proc, ph, 'within_5_pct'))} | "
                             f"{_fmt(_get(s, split, pt, proc, ph, 'within_10_pct'))} | {_fmt(_get(s, split, pt, proc, ph, 'median_error_pct'))} |")
    notes = tests[(tests.powertrain == epa.base_vehicles.FCEV) & (tests.note.astype(str).str.len() > 0) & tests.note.notna()]
    L += [""] + [f"* {r.name}: {r.note}" for r in notes.itertuples()]
    L += ["", f"Friction (`epa.engine_map.friction_vehicle`): f = {fitted.get('friction_kw_per_l', math.nan):g} kW/L, "
          f"s_ref = {epa.fitted.REFERENCE_SPECIFIC_POWER_KW_PER_L} kW/L (fit-half median of this fleet: {s_ref:.1f} kW/L).", ""]
    return L


def _tables_section(r: SimpleNamespace) -> list[str]:
    tests, rows, fitted, s = _attrs(r, "tests rows fitted s")
    L: list[str] = []
    L += ["## Conventional vehicles, holdout half", ""] + _share_table(s, "holdout", "Conv")
    L += ["", "## Conventional vehicles, fit half (in-sample for the extended physics)", ""] + _share_table(s, "fit", "Conv")
    L += ["", "## Conventional vehicles, all", ""] + _share_table(s, "all", "Conv")
    L += ["", "## Hybrids (FTP weighted only: a hybrid's bags trade battery charge)", "",
          "Both cold-loss terms scale with the engine's running time and shaft power. In a hybrid the engine is "
          "off for much of the cold bag 1, part of its shaft power charges the battery instead of turning the "
          "cold transaxle, and a power-split transaxle has no torque converter or clutch packs: the conventional "
          f"amplitudes (a = {fitted.get('cold_drivetrain', math.nan):.3f}, fitted on conventional 20 degF bags) made the "
          "fit half's hybrid 22 degC FTP ~4 % too thirsty. The hybrids' own amplitudes are fitted on the fit "
          "half's hybrid FTPs at both temperatures (`epa.cold_start.fit_hybrid_cold_losses`, above); fit-half rows of the "
          "extended physics are in-sample, the holdout's out-of-sample.", ""]
    for sp, label in (("holdout", "holdout half"), ("fit", "fit half"), ("all", "all")):
        L += [f"### Hybrids, {label}", ""] + _share_table(s, sp, "HEV", ("ftp", "hwfet", "us06", "cold_ftp")) + [""]
    L += _residual_section(rows, tests)
    L += ["", "## Notes", "",
          "* Base vehicles are built from the list's public fields only (ETW, rated power, road-load A/B/C, fuel, "
          "transmission, drive; FASTSim defaults for the rest), as the report's ~700 partially vetted vehicles. "
          "The road-load fit drops the linear B term (FASTSim has none): over the HWFET it changes road-load work "
          "by -4 % to +4 % (median -1 %). The extended physics runs the conventional vehicles with the two-term "
          "road load that does the polynomial's positive tractive work on the UDDS and the HWFET exactly "
          "(`epa.road_load.matched_road_load_vehicle`, nothing fitted; on by default, `validate_fleet(matched_road_load=False)` "
          "for the uniform fit): fit half, maps and cold values refitted, FTP within 5 % 54.5 -> 54.0, HWFET "
          "66.4 -> 69.7 (holdout, not used to choose: 48.1 -> 48.8, 61.6 -> 62.7).",
          "* The HWFET error of base physics grows with rated power (FASTSim's one map per engine type puts a large "
          "engine cruising at 5-10 % of rated power at low efficiency); the transmission-group map correction "
          "raises efficiency at 4-10 % output (as a downsped engine with more gears runs) and, for the geared "
          "groups, lowers it near idle.",
          "* Without the cold losses the hot UDDS bags stayed ~3-5 % under-predicted while the HWFET was centred "
          "(a city-only loss a map of output fraction cannot carry, since the same output fractions occur on both "
          "cycles). The cold drivetrain term, still cold after the first UDDS and the key-off soak, carries most of "
          "it; a torque-converter slip below the lock-up speed (`epa.driveline`), fitted with the maps on the warm "
          f"procedures, came out at s = {fitted.get('tc_slip', math.nan):g}. A time-proportional parasitic load per "
          "transmission group was tried offline and explained little. On the fit half the converter vehicles are "
          "now the ones with too much modelled city fuel (regression of FTP minus HWFET error on converter, CVT, "
          "log power-to-weight, log hp/L, displacement, drive, class, gears, N/V, ETW: converter +0.84 +- 0.36 "
          "points per standard deviation), so a slip loss, which only adds city fuel to them, cannot help "
          "(docs/decisions/epa-torque-converter.md).",
          "* Hybrid inputs (motor, battery) are not in the list; defaults are documented in `fastsim_panel.epa`.",
          "* US06: FASTSim's 6 s engine power ramp misses the trace by up to ~1.2 m/s in the hardest accelerations.",
          "* FTP soak: key-off. The engine kernel has no key-off (it idles through the 600 s standstill), so "
          "`epa.run_ftp75` re-drives the run's thermal state with the engine off during the soak "
          "(`epa.ftp.key_off_fuel_kw`: no fuel, no heat; engine and catalyst cool towards the cell) and takes bag 3's "
          "fuel from that; soak fuel is in no bag. Base physics has no temperature, so key-off changes nothing "
          "there. Over 10 min the modelled engine cools only a few kelvin (e.g. 90.1 -> 87.6 degC, catalyst "
          "498 -> 236 degC for the first vehicle), so at 22 degC bag 3 is nearly as warm as after an idle soak "
          "(extended bag 3 / bag 1 holdout median 1.149, as before). Limitation: the shaft power re-used is the "
          "kernel's, so at 20 degF the heater load after a key-off soak (cabin cooled) is not fed back; a kernel "
          "key-off flag (engine off, aux off, thermal update with zero fuel over flagged steps) would remove it.",
          ""]
    return L


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--csv", default=None, help="EPA test-car list (default: the bundled 2022 list)")
    ap.add_argument("--out-dir", default=str(Path(tempfile.gettempdir()) / "fastsim_panel_fleet_validation"),
                    help="folder for fleet.xlsx / validation.csv / validation.html (default: a temp folder)")
    ap.add_argument("--md", default=str(HERE / "fleet_validation.md"), help="Markdown report to write")
    args = ap.parse_args(argv)
    r = _run(args)
    sections = (_intro_section, _cold_penalty_section, _cold_ftp_section, _trans_model_section, _fitted_section,
                _sc03_section, _bev_section, _phev_fcev_section, _tables_section)
    L = [line for section in sections for line in section(r)]
    write_text_atomic(Path(args.md), "\n".join(L))
    print("\n".join(L))
    print(f"wrote {args.md} and {r.out_dir}/{{fleet.xlsx,validation.csv,validation.html}}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
