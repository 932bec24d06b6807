"""Validate a fleet of EPA test cars: modelled vs measured per vehicle and test procedure.

Reads a fleet workbook written by 'fastsim-panel import-epa' (vehicle sheet + 'EPA tests'),
simulates every vehicle on the procedures it was tested on -- the FTP-75 as EPA runs it
(cold-start UDDS bags 1-2, 10-minute key-off soak, hot bag 3; weighted 0.43 / 0.57), HWFET,
US06, the 20 degF "Cold CO" FTP, the SC03 (preconditioning, key-off soak under the sun, SC03
with the AC on) and the charge-depleting UDDS / highway tests of battery-electric vehicles --
with base physics (FASTSim-equivalent, warm), thermal (bundled warm-up set) and extended physics
(cold start with the engine's size and cold losses, displacement friction, a
transmission-dependent engine map, the schedule-matched road load, a fitted AC COP), and writes
one row per vehicle x physics x procedure with the fuel-consumption error in percent
(100 * (FE_measured / FE_model - 1); positive = the model uses more fuel).

Prints the share within 5 % and 10 %, median and percentiles of the error, and the
cold-start penalty (bag 3 / bag 1 fuel economy) modelled vs measured; the 'holdout' half
was not used for any fitting (the extended physics' values are those shipped in
fastsim_panel/data/epa/fitted_corrections.json, fitted on the 'fit' half of the bundled 2022
list, or fitted on the 'fit' half of this fleet with --refit).  --html writes a Bokeh report
with Figure-36-like error histograms (per tested configuration and per nameplate),
model-vs-measured scatter with vehicle names on hover, and the cold-start penalty.

Examples:
  fastsim-panel import-epa --out fleet.xlsx
  fastsim-panel validate-fleet --fleet fleet.xlsx --out validation.csv --html report.html
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from fastsim_panel._io import atomic_write_text

_PHYSICS_NAMES = ("base", "thermal", "extended")
#: lower-case names of ``epa.TransModel`` (kept here so that building the parser imports nothing)
_TRANS_MODEL_NAMES = ("group_maps", "gears_pooled", "gears_group")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.formatter_class = argparse.RawDescriptionHelpFormatter
    parser.add_argument("--fleet", required=True, help="fleet workbook from 'import-epa'")
    parser.add_argument("--out", required=True, help="validation table to write (.csv)")
    parser.add_argument("--html", default=None, help="also write a Bokeh HTML report")
    parser.add_argument("--summary-csv", default=None, help="also write the summary table (.csv)")
    parser.add_argument("--physics", default=",".join(_PHYSICS_NAMES),
                        help="comma-separated variants: base, thermal, extended (default: all)")
    parser.add_argument("--cell-temp-c", type=float, default=None,
                        help="FTP test-cell and soak temperature [degC] (default 22)")
    parser.add_argument("--refit", action="store_true",
                        help="fit the extended physics' values (engine maps, cold start, cold losses, AC COP, ...) on the "
                             "'fit' half of this fleet (default: the values shipped in fitted_corrections.json, fitted on "
                             "the bundled 2022 list)")
    parser.add_argument("--trans-model", choices=_TRANS_MODEL_NAMES, default=None,
                        help="extended physics' transmission model: group_maps (one fitted map per "
                             "transmission group), gears_pooled / gears_group (Vehicle-level trans_num_gears "
                             "= tested gear count plus a fitted residual map); default: epa.DEFAULT_TRANS_MODEL")
    parser.add_argument("--limit", type=int, default=None,
                        help="validate only the first N vehicles (quick look)")
    parser.add_argument("--force", "--overwrite", dest="overwrite", action="store_true",
                        help="replace existing outputs")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def _check_out(path: str | None, suffixes: tuple[str, ...], overwrite: bool):
    from fastsim_panel.errors import InputError, Problem

    if path is None:
        return None
    p = Path(path)
    if p.suffix.lower() not in suffixes:
        raise InputError(Problem(f"output must end in {' or '.join(suffixes)}", file=str(p)))
    if p.exists() and not overwrite:
        raise InputError(Problem("output file already exists; choose a new name (or pass --force)",
                                 file=str(p)))
    if not p.resolve().parent.exists():
        raise InputError(Problem(f"output folder '{p.resolve().parent}' does not exist", file=str(p)))
    return p


def run(args: argparse.Namespace) -> int:
    from fastsim_panel import epa
    from fastsim_panel.errors import InputError, Problem

    out = _check_out(args.out, (".csv",), args.overwrite)
    html = _check_out(args.html, (".html", ".htm"), args.overwrite)
    summary_csv = _check_out(args.summary_csv, (".csv",), args.overwrite)
    names = [s.strip().lower() for s in args.physics.split(",") if s.strip()]
    bad = [n for n in names if n not in _PHYSICS_NAMES]
    if bad or not names:
        raise InputError(Problem(f"--physics: unknown variant(s) {bad or names}; "
                                 f"choose from {', '.join(_PHYSICS_NAMES)}"))
    physics = [epa.Physics[n.upper()] for n in names]
    vehicles, tests = epa.read_fleet_workbook(args.fleet)
    if args.limit is not None:
        if args.limit < 1:
            raise InputError(Problem(f"--limit must be >= 1, got {args.limit}"))
        vehicles, tests = vehicles[: args.limit], tests.iloc[: args.limit]
    cell = epa.FTP_CELL_TEMP_C if args.cell_temp_c is None else args.cell_temp_c
    if not (-40.0 <= cell <= 50.0):
        raise InputError(Problem(f"--cell-temp-c must lie in [-40, 50] degC, got {cell}"))
    rows, fitted = epa.validate_fleet(vehicles, tests, physics=physics, cell_temp_c=cell,
                                      refit=args.refit, progress=not args.no_progress,
                                      trans_model=(None if args.trans_model is None
                                                   else epa.TransModel[args.trans_model.upper()]))
    atomic_write_text(out, rows.to_csv(index=False))
    summary = report_tables(rows)
    print(format_summary(summary, fitted, len(vehicles)))
    if summary_csv is not None:
        atomic_write_text(summary_csv, summary["by_split"].to_csv(index=False))
    if html is not None:
        atomic_write_text(html, fleet_report_html(rows, fitted, title=f"Fleet validation: {Path(args.fleet).name}"))
        print(f"wrote {html}")
    print(f"wrote {out} ({len(rows)} rows)", file=sys.stderr)
    return 0


def report_tables(rows) -> dict:
    """Summary tables of validation rows: per physics x procedure for all vehicles and per
    split (``fit`` / ``holdout``), and the cold-start penalty medians."""
    import pandas as pd

    from fastsim_panel import epa

    allv = epa.summarize(rows, by=("powertrain", "physics", "procedure"))
    allv.insert(0, "split", "all")
    per = epa.summarize(rows, by=("split", "powertrain", "physics", "procedure"))
    cs = epa.cold_start_penalty(rows)
    if len(cs):
        cold = (cs.groupby(["powertrain", "physics", "split"])[["modelled_ratio", "measured_ratio"]]
                .median().reset_index())
        cold["abs_ratio_error_pct"] = (cs.assign(e=(cs.modelled_ratio / cs.measured_ratio - 1).abs() * 100)
                                       .groupby(["powertrain", "physics", "split"])["e"].median().to_numpy())
    else:
        cold = pd.DataFrame()
    return {"by_split": pd.concat([allv, per], ignore_index=True), "cold": cold}


def format_summary(summary: dict, fitted: dict, n_vehicles: int) -> str:
    """Plain-text summary for the terminal (FTP / HWFET / US06 / bags)."""
    s = summary["by_split"]
    lines = [f"{n_vehicles} vehicles"]
    if fitted:
        lines.append("extended physics uses: " + ", ".join(f"{k} = {v:.3f}" for k, v in fitted.items()))
    cols = ["split", "powertrain", "physics", "procedure", "n", "within_5_pct", "within_10_pct",
            "median_error_pct", "median_abs_error_pct", "p5_error_pct", "p95_error_pct"]
    shown = s[s.split.isin(["all", "holdout"]) & s.procedure.isin(["ftp", "hwfet", "us06", "cold_ftp", "sc03", "sc03_no_ac", "cd_udds", "cd_hwy"])]
    order = {"ftp": 0, "hwfet": 1, "us06": 2, "cold_ftp": 3, "sc03": 4, "sc03_no_ac": 5, "cd_udds": 6, "cd_hwy": 7}
    shown = shown.sort_values(["split", "powertrain", "procedure", "physics"],
                              key=lambda c: c.map(order) if c.name == "procedure" else c)
    lines.append(shown[cols].to_string(index=False, float_format=lambda x: f"{x:.1f}"))
    lines.append("(all procedures, bags and splits: --summary-csv / --html)")
    if len(summary["cold"]):
        lines.append("cold-start penalty, median bag 3 / bag 1 fuel economy:")
        lines.append(summary["cold"].to_string(index=False, float_format=lambda x: f"{x:.3f}"))
    return "\n".join(lines)


# --------------------------------------------------------------------------- HTML report
_COLORS = {"base": "#1f77b4", "thermal": "#ff7f0e", "extended": "#2ca02c"}


def _hist_figure(title: str, data: dict, bins):
    import numpy as np
    from bokeh.models import Span
    from bokeh.plotting import figure

    fig = figure(title=title, width=440, height=280, x_axis_label="fuel consumption error [%]",
                 y_axis_label="share [%]", toolbar_location="above")
    for ph, errs in data.items():
        errs = np.asarray(errs, float)
        errs = errs[np.isfinite(errs)]
        if not len(errs):
            continue
        hist, edges = np.histogram(np.clip(errs, bins[0], bins[-1]), bins=bins)
        share = 100.0 * hist / len(errs)
        w5 = 100.0 * np.mean(np.abs(errs) <= 5)
        fig.step(np.r_[edges[:-1], edges[-1]], np.r_[share, share[-1]], mode="after",
                 line_width=2, color=_COLORS.get(ph, "black"),
                 legend_label=f"{ph} (n={len(errs)}, {w5:.0f}% within 5%)")
    for x in (-10, -5, 5, 10):
        fig.add_layout(Span(location=x, dimension="height", line_dash="dashed",
                            line_color="grey", line_alpha=0.6))
    fig.legend.label_text_font_size = "8pt"
    fig.legend.location = "top_left"
    return fig


def _scatter_figure(title: str, frame, x: str, y: str, x_label: str, y_label: str):
    import numpy as np
    from bokeh.models import ColumnDataSource, HoverTool
    from bokeh.plotting import figure

    fig = figure(title=title, width=440, height=380, x_axis_label=x_label, y_axis_label=y_label,
                 toolbar_location="above")
    lo = float(np.nanmin([frame[x].min(), frame[y].min()])) if len(frame) else 0.0
    hi = float(np.nanmax([frame[x].max(), frame[y].max()])) if len(frame) else 1.0
    fig.line([lo, hi], [lo, hi], color="black", line_width=1)
    for band in (0.05, 0.10):
        for sgn in (-1, 1):
            fig.line([lo, hi], [lo * (1 + sgn * band), hi * (1 + sgn * band)], color="grey",
                     line_dash="dashed" if band == 0.05 else "dotted")
    for ph, g in frame.groupby("physics", sort=False):
        src = ColumnDataSource({c: g[c].tolist() for c in ("name", x, y, "trans_group", "drive_code", "powertrain")})
        fig.scatter(x, y, source=src, size=5, alpha=0.6, color=_COLORS.get(ph, "black"),
                    legend_label=str(ph))
    fig.add_tools(HoverTool(tooltips=[("vehicle", "@name"), ("measured", f"@{{{x}}}{{0.00}}"),
                                      ("model", f"@{{{y}}}{{0.00}}"), ("transmission", "@trans_group"),
                                      ("drive", "@drive_code"), ("powertrain", "@powertrain")]))
    fig.legend.location = "top_left"
    fig.legend.click_policy = "hide"
    return fig


def fleet_report_html(rows, fitted: dict, title: str = "Fleet validation") -> str:
    """A standalone Bokeh HTML report of fleet validation rows (see module docstring)."""
    import html as _html

    import numpy as np
    from bokeh.embed import file_html
    from bokeh.layouts import column, row
    from bokeh.models import Div
    from bokeh.resources import INLINE

    from fastsim_panel import epa

    summary = report_tables(rows)
    s = summary["by_split"]
    bins = np.arange(-40, 42.5, 2.5)
    parts = [Div(text=f"<h2>{_html.escape(title)}</h2><p>Fuel-consumption error = 100 (FE measured / "
                      "FE model - 1): positive = the model uses more fuel. The 'holdout' half of the "
                      "fleet was not used to fit anything. Dashed lines: +-5 %, +-10 %.</p>"
                      + ("<p>Extended physics uses: " + ", ".join(
                          f"{_html.escape(k)} = {v:.3f}" for k, v in fitted.items()) + "</p>" if fitted else ""),
                 width=900)]
    per_plate = epa.per_nameplate(rows)
    for proc in ("ftp", "hwfet", "us06", "bag1", "cold_ftp"):
        r = rows[rows.procedure == proc]
        if r.empty:
            continue
        by_cfg = {ph: g["error_pct"].to_numpy() for ph, g in r.groupby("physics", sort=False)}
        p = per_plate[per_plate.procedure == proc]
        by_plate = {ph: g["error_pct"].to_numpy() for ph, g in p.groupby("physics", sort=False)}
        parts.append(row(_hist_figure(f"{proc.upper()}: per tested configuration", by_cfg, bins),
                         _hist_figure(f"{proc.upper()}: per nameplate (make + model)", by_plate, bins)))
    ftp = rows[rows.procedure == "ftp"]
    hw = rows[rows.procedure == "hwfet"]
    parts.append(row(_scatter_figure("FTP-75 weighted", ftp, "measured_mpgge", "modelled_mpgge",
                                     "measured [mpgge]", "model [mpgge]"),
                     _scatter_figure("HWFET", hw, "measured_mpgge", "modelled_mpgge",
                                     "measured [mpgge]", "model [mpgge]")))
    cs = epa.cold_start_penalty(rows)
    if len(cs):
        cs = cs.merge(rows.drop_duplicates("name")[["name", "drive_code"]], on="name", how="left")
        parts.append(_scatter_figure("Cold-start penalty: bag 3 / bag 1 fuel economy", cs,
                                     "measured_ratio", "modelled_ratio", "measured [-]", "model [-]"))
    cols = ["split", "powertrain", "physics", "procedure", "n", "within_5_pct", "within_10_pct",
            "median_error_pct", "median_abs_error_pct", "p5_error_pct", "p25_error_pct",
            "p75_error_pct", "p95_error_pct"]
    parts.append(Div(text="<h3>Summary</h3>" + s[cols].to_html(index=False, float_format=lambda x: f"{x:.1f}"),
                     width=1100))
    if len(summary["cold"]):
        parts.append(Div(text="<h3>Cold-start penalty (median bag 3 / bag 1 fuel economy)</h3>"
                              + summary["cold"].to_html(index=False, float_format=lambda x: f"{x:.3f}"),
                         width=900))
    return file_html(column(*parts), INLINE, title)
