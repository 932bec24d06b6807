"""Every diagnosis dataset, scored by the project's shared scorers, in one command.

    python benchmarks/diagnosis_datasets.py [--i3 DIR] [--tools DIR] [--work DIR] [--jobs 2]
        [--leafspy DIR [--leafspy-vehicle NAME] [--leafspy-workbook XLSX]]
        [--kit DIR [--kit-vehicle NAME] [--kit-workbook XLSX]] [--no-synthetic] [--out STEM]

What is scored, each through ``fastsim-panel diagnose`` (this checkout's CLI) and the shared
scorers of ``--tools`` (``score_effects.py``: one recording at a time; ``score_multi.py``: all
recordings of the vehicle in one diagnosis, with its vehicle-level fit):

* **BMW i3** (TUM, the 15 development trips of ``--i3``): the concealed cases built by the shared
  ``make_i3_cases.py`` (revised rules: road grade judged by the accelerometer), diagnosed with
  the bundled calibrated row ``2014 BMW i3 60Ah`` and with a vehicle built from the i3's spec
  sheet (:func:`i3_spec_vehicle`), each single and multi-recording (``--need-vehicle`` for the
  spec vehicle: it is known to be off).
* **synthetic** (``tests/synthetic``): the concealed-effect cases of ``synthetic.cases``, each
  vehicle calibrated first on its effect-free references as ``synthetic.evaluate`` does; every
  concealed effect must be named, nothing else (no neutral effect: the generator knows the wind).
* **LeafSpy 2017** (``--leafspy DIR``, logs ``Log_*_17MMDD*`` only; the first ``--leafspy-limit``
  drives, 40 by default) and **KIT** (``--kit DIR``, files dated 2017-07 and 2018-02 only): the
  cases of ``benchmarks/make_leafspy_cases.py`` and ``benchmarks/make_kit_cases.py`` (time, speed
  and the energy channel; truth by ``docs/diagnosis_evaluation.md``), single and multi-recording
  (``--need-vehicle``: the database rows are known to be 40-60 % off).

Writes ``STEM.md`` and ``STEM.json`` (date, figures, per-case rows, the kept JSON reports'
vehicle-level fits).  Every dataset here is development data: all figures are **in-sample**.
"""
from __future__ import annotations

import argparse
import ast
import datetime as _dt
import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

DEFAULT_TOOLS = Path("/work/shared/tools")
DEFAULT_I3 = Path("/work/shared/data/recordings/bmw_i3")
DEFAULT_WORK = ROOT / "build" / "diagnosis_datasets"
DEFAULT_OUT = ROOT / "benchmarks" / "diagnosis_datasets"
I3_CALIBRATED = "2014 BMW i3 60Ah"
I3_SPEC = "2014 BMW i3 60Ah (spec sheet)"
#: the bundled row the spec-sheet i3 is copied from (a 2010s small BEV of the FASTSim database)
I3_SPEC_TEMPLATE = "2016 CHEVROLET Spark EV"

_CLI = '''#!{python}
"""fastsim-panel CLI of {root}; keeps a copy of each --json report in $DIAG_KEEP (scorer wrapper)."""
import os, shutil, sys
from pathlib import Path
sys.path.insert(0, {root!r})
os.environ.setdefault("NUMBA_CACHE_DIR", {cache!r})
from fastsim_panel.cli import main
argv = sys.argv[1:]
rc = main(argv)
keep = os.environ.get("DIAG_KEEP")
if keep and "--json" in argv and "--vehicle" in argv:
    out = Path(argv[argv.index("--json") + 1])
    recs = argv[1:argv.index("--vehicle")]
    name = Path(recs[0]).parent.name if len(recs) == 1 else "_multi"
    if out.exists():
        Path(keep).mkdir(parents=True, exist_ok=True)
        shutil.copyfile(out, Path(keep) / (name + ".json"))
sys.exit(rc)
'''


def write_cli(work: Path) -> Path:
    """An executable that runs this checkout's CLI (the scorers take one program path)."""
    path = work / "fastsim-panel"
    path.write_text(_CLI.format(python=sys.executable, root=str(ROOT), cache=str(ROOT / ".numba_cache")))
    path.chmod(0o755)
    return path


def i3_spec_vehicle():
    """The 2014 BMW i3 60Ah as a user would build it from its public spec sheet.

    A copy of the bundled ``2016 CHEVROLET Spark EV`` row (FASTSim database; motor map, tyres,
    accessory load and drivetrain as there) with the i3's published figures:

    * mass 1270 kg: 1195 kg DIN kerb weight + 75 kg driver (BMW's EU kerb weight, 1270 kg;
      BMW press figures of July 2013, e.g. automonthly.blogspot.com/2013/07 "1195kg DIN or 1270kg EU");
    * drag coefficient 0.29 and frontal area 2.38 m^2 (BMW's Cd 0.29 for the BEV; C_d A 0.690 m^2,
      ecomodder.com/forum/687854-post3.html, gives 2.38 m^2);
    * motor 125 kW (BMW i3 technical data, bmw.com.mo/en/all-models/bmw-i/i3/2016/technical-data.html);
    * battery 21.6 kWh gross, 18.8 kWh usable (60 Ah pack): state-of-charge window 0.065-0.935
      (0.87 x 21.6 = 18.8 kWh);
    * tyres 155/70 R19 (same technical data): radius 19 x 25.4 / 2 mm + 0.70 x 155 mm = 0.3498 m.

    Returns
    -------
    Vehicle
    """
    from fastsim_panel.workbook import load_workbook

    src = load_workbook(ROOT / "workbooks" / "vehicles.xlsx").vehicles[I3_SPEC_TEMPLATE]
    radius_m = (19 * 25.4 / 2 + 0.70 * 155) / 1000
    return src.replace(name=I3_SPEC, year=2014, mass_override_kg=1195.0 + 75.0, drag_coef=0.29,
                       frontal_area_m2=2.38, mc_max_power_kw=125.0, ess_max_energy_kwh=21.6,
                       min_soc=0.065, max_soc=0.935, wheel_radius_m=round(radius_m, 4))


def relabel_cases(src: Path, dst: Path, vehicle: str, workbook: Path | None) -> Path:
    """A copy of the case folders of ``src`` whose truth.json names another vehicle (and workbook)."""
    dst.mkdir(parents=True, exist_ok=True)
    for case in sorted(p for p in src.iterdir() if (p / "truth.json").exists()):
        out = dst / case.name
        out.mkdir(exist_ok=True)
        shutil.copyfile(case / "recording.csv", out / "recording.csv")
        t = json.loads((case / "truth.json").read_text())
        t["vehicle"] = vehicle
        if workbook is not None:
            t["workbook"] = os.path.relpath(workbook, out)
        (out / "truth.json").write_text(json.dumps(t, indent=1))
    return dst


def build_i3(args, work: Path) -> dict[str, Path]:
    """The i3 cases (shared builder) and their spec-sheet twin; name -> case folder."""
    from fastsim_panel.workbook import write_workbook

    cases = work / "i3_cases"
    if not any(cases.glob("*/truth.json")):
        subprocess.run([sys.executable, str(args.tools / "make_i3_cases.py"), str(args.i3), str(cases)], check=True,
                       capture_output=True, text=True)
    spec_wb = write_workbook([i3_spec_vehicle()], work / "i3_spec.xlsx", overwrite=True)
    return {"cal": cases, "spec": relabel_cases(cases, work / "i3_cases_spec", I3_SPEC, spec_wb)}


def build_synthetic(work: Path) -> Path:
    """The synthetic cases with truth.json, the vehicles calibrated on their references first."""
    from fastsim_panel.workbook import write_workbook

    sys.path.insert(0, str(ROOT / "tests"))
    from synthetic import cases as C
    from synthetic import evaluate as SE

    out = work / "synthetic"
    refs = work / "synthetic_refs"
    refs.mkdir(parents=True, exist_ok=True)
    cases = C.evaluation_cases()
    vehicles = {}
    for case in cases:
        if case.vehicle.name not in vehicles:
            veh = SE.calibrated_vehicle(case.vehicle, refs)[0]
            # calibrated on its references, as synthetic.evaluate tells diagnose (vehicle_calibrated=True);
            # through the CLI the row's name says it (vehicle_level.is_calibrated)
            vehicles[case.vehicle.name] = veh.replace(name=f"{veh.name} (calibrated)")
    wb = write_workbook(list(vehicles.values()), work / "synthetic_vehicles.xlsx", overwrite=True)
    for case in cases:
        folder = out / case.name
        folder.mkdir(parents=True, exist_ok=True)
        case.frame.to_csv(folder / "recording.csv", index=False)
        must = [e for e in case.effects if e in C.EFFECT_SETTINGS]
        truth = {"effects": must, "allowed": [], "neutral": [], "vehicle": vehicles[case.vehicle.name].name,
                 "workbook": os.path.relpath(wb, folder),
                 "parameters": {"concealed": list(case.effects)}, "source": "tests/synthetic (generated)"}
        (folder / "truth.json").write_text(json.dumps(truth, indent=1))
    return out


def build_external(src: Path, dataset: str, work: Path, vehicle: str, workbook: Path | None,
                   limit: int | None) -> tuple[Path | None, str]:
    """Case folders of a LeafSpy / KIT folder by the dataset's own case builder, or why there are none.

    ``benchmarks/make_leafspy_cases.py`` and ``benchmarks/make_kit_cases.py`` read the development
    files only (LeafSpy logs dated 2017; KIT files dated 2017-07 and 2018-02) and write each drive
    with its truth by ``docs/diagnosis_evaluation.md``.  ``limit`` keeps the first drives in name
    order (the LeafSpy logs hold 251 drives).
    """
    import contextlib
    import io

    bench = str(ROOT / "benchmarks")
    if bench not in sys.path:
        sys.path.insert(0, bench)
    import make_kit_cases
    import make_leafspy_cases

    built = work / f"{dataset}_all"
    if built.exists():
        shutil.rmtree(built)
    log = io.StringIO()
    with contextlib.redirect_stdout(log), contextlib.redirect_stderr(log):
        if dataset == "leafspy":
            rc = make_leafspy_cases.main(["--logs", str(src), "--out", str(built), "--vehicle", vehicle])
        else:
            rc = make_kit_cases.main(["--kit", str(src), "--out", str(built), "--vehicle", vehicle])
    names = sorted(p.parent.name for p in built.glob("*/truth.json")) if built.exists() else []
    if rc != 0 or not names:
        return None, (log.getvalue().strip().splitlines() or ["no case written"])[-1]
    kept = names[:limit] if limit else names
    out = work / dataset
    if out.exists():
        shutil.rmtree(out)
    out.mkdir(parents=True)
    for n in kept:
        shutil.copytree(built / n, out / n)
    for n in kept if workbook is not None else ():
        t = json.loads((out / n / "truth.json").read_text())
        t["workbook"] = os.path.relpath(Path(workbook).resolve(), out / n)
        (out / n / "truth.json").write_text(json.dumps(t, indent=1))
    return out, f"{len(kept)} of {len(names)} development drives"


_ROW = re.compile(r"^(\S+) (clean|MISS ) must=(\[.*?\]) got=(\[.*?\]) false=(\[.*?\])")


def parse_rows(text: str) -> list[dict]:
    """The per-case rows the shared scorers print."""
    rows = []
    for line in text.splitlines():
        m = _ROW.match(line)
        if m:
            rows.append({"case": m.group(1), "clean": m.group(2) == "clean", "must": ast.literal_eval(m.group(3)),
                         "got": ast.literal_eval(m.group(4)), "false": ast.literal_eval(m.group(5)),
                         "energy": line.split(" energy ")[-1].strip() if " energy " in line else None})
        elif " ERROR " in line or "MISSING" in line:
            rows.append({"case": line.split()[0], "error": line})
    return rows


def per_effect(rows: list[dict]) -> dict:
    """Recall per must-name effect and false findings per effect over the parsed rows."""
    rec: dict = {}
    false: dict = {}
    for r in rows:
        for e in r.get("must", []):
            n, d = rec.get(e, (0, 0))
            rec[e] = (n + (e in r.get("got", [])), d + 1)
        for e in r.get("false", []):
            false[e] = false.get(e, 0) + 1
    return {"recall_by_effect": {k: f"{v[0]}/{v[1]}" for k, v in sorted(rec.items())},
            "false_by_effect": dict(sorted(false.items()))}


def score(tools: Path, cli: Path, cases: Path, multi: bool, keep: Path, jobs: int, extra=()) -> dict:
    """Run one shared scorer on a case folder; its summary line, per-case rows and per-effect figures."""
    keep.mkdir(parents=True, exist_ok=True)
    tool = "score_multi.py" if multi else "score_effects.py"
    cmd = [sys.executable, str(tools / tool), str(cli), str(cases), *extra]
    if not multi:
        cmd += ["--jobs", str(jobs)]
    env = dict(os.environ, DIAG_KEEP=str(keep))
    p = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=7200)
    lines = [ln for ln in p.stdout.splitlines() if ln.strip()]
    summary = next((ln for ln in reversed(lines) if ln.startswith(("effects:", "multi-recording"))),
                   (p.stderr or p.stdout).strip()[-300:])
    rows = parse_rows(p.stdout)
    out = {"scorer": tool, "summary": summary, "rows": rows, **per_effect(rows), "exit_code": p.returncode}
    if multi and (keep / "_multi.json").exists():
        d = json.loads((keep / "_multi.json").read_text())
        out["vehicle_findings"] = [f.get("effect") for f in d.get("vehicle_findings") or []]
        out["vehicle_possible"] = [{"effect": x.get("effect"), "parameters": x.get("parameters"),
                                    "evidence": (x.get("evidence") or {}).get("heldout_loglik_gain")}
                                   for x in d.get("possible") or []]
        out["vehicle_fit"] = {k: v for k, v in (d.get("vehicle_fit") or {}).items() if k != "per_recording"}
    return out


def markdown(results: list[dict], meta: dict) -> str:
    """The report: one table of figures, then each dataset's per-case rows."""
    md = ["# Diagnosis datasets, scored by the shared scorers (development data: in-sample)", "",
          f"{meta['date']}, commit `{meta['commit']}`. Regenerate: `python benchmarks/diagnosis_datasets.py` "
          "(`--leafspy DIR [--leafspy-limit N]`, `--kit DIR` for those datasets). The code of that commit is "
          "scored; every dataset is development data, so every figure is **in-sample**.", "",
          "| dataset | vehicle | mode | sample | figures | recall by effect | false by effect | vehicle level |",
          "|---|---|---|---|---|---|---|---|"]
    for r in results:
        if "skipped" in r:
            md.append(f"| {r['dataset']} | {r.get('vehicle', '-')} | - | in-sample | {r['skipped']} | | | |")
            continue
        s = r["score"]
        vl = "-"
        if r["mode"] == "multi":
            vf = s.get("vehicle_fit") or {}
            vl = (f"found {s.get('vehicle_findings') or 'none'}; scale x{vf.get('scale')} "
                  f"(evidence {vf.get('scale_loglik_gain')}), base load {vf.get('base_load_kw')} kW "
                  f"(evidence {vf.get('base_load_loglik_gain')})")
        md.append(f"| {r['dataset']} | {r['vehicle']} | {r['mode']} | in-sample | {s['summary']} | "
                  f"{s['recall_by_effect']} | {s['false_by_effect'] or '-'} | {vl} |")
    for r in results:
        if "skipped" in r:
            continue
        md += ["", f"## {r['dataset']}, {r['vehicle']}, {r['mode']}", "",
               "| case | clean | must | named | false | energy error % |", "|---|---|---|---|---|---|"]
        for row in r["score"]["rows"]:
            if "error" in row:
                md.append(f"| {row['case']} | error | | {row['error'][:80]} | | |")
                continue
            md.append(f"| {row['case']} | {'yes' if row['clean'] else 'no'} | {', '.join(row['must']) or '-'} | "
                      f"{', '.join(row['got']) or '-'} | {', '.join(row['false']) or '-'} | {row['energy']} |")
    return "\n".join(md) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--i3", type=Path, default=DEFAULT_I3, help="raw TUM i3 development trips + Overview.xlsx")
    ap.add_argument("--tools", type=Path, default=DEFAULT_TOOLS, help="the shared scorers and case builders")
    ap.add_argument("--work", type=Path, default=DEFAULT_WORK, help="where cases and kept reports go")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--leafspy", type=Path, default=None)
    ap.add_argument("--leafspy-vehicle", default="2016 Leaf 24 kWh")
    ap.add_argument("--leafspy-workbook", type=Path, default=None)
    ap.add_argument("--leafspy-limit", type=int, default=40,
                    help="the first N LeafSpy drives in name order (default %(default)s; 0: all 251)")
    ap.add_argument("--kit", type=Path, default=None)
    ap.add_argument("--kit-vehicle", default="2020 VW Golf 1.5TSI")
    ap.add_argument("--kit-workbook", type=Path, default=None)
    ap.add_argument("--no-synthetic", action="store_true")
    ap.add_argument("--out", type=Path, default=DEFAULT_OUT, help="writes STEM.md and STEM.json")
    a = ap.parse_args(argv)
    a.work.mkdir(parents=True, exist_ok=True)
    cli = write_cli(a.work)
    i3 = build_i3(a, a.work)
    plan = [("BMW i3 (TUM, 15 development trips)", I3_CALIBRATED, i3["cal"], "single", ()),
            ("BMW i3 (TUM, 15 development trips)", I3_CALIBRATED, i3["cal"], "multi", ()),
            ("BMW i3 (TUM, 15 development trips)", I3_SPEC, i3["spec"], "single", ()),
            ("BMW i3 (TUM, 15 development trips)", I3_SPEC, i3["spec"], "multi", ("--need-vehicle",))]
    results: list[dict] = []
    if not a.no_synthetic:
        plan.append(("synthetic (tests/synthetic)", "calibrated synthetic vehicles", build_synthetic(a.work),
                     "single", ()))
    for name, src, veh, wb in (("LeafSpy 2017 (Nissan Leaf)", a.leafspy, a.leafspy_vehicle, a.leafspy_workbook),
                               ("KIT OBD-II 2017-07 / 2018-02 (Seat Leon)", a.kit, a.kit_vehicle, a.kit_workbook)):
        if src is None:
            results.append({"dataset": name, "skipped": "not given"})
            continue
        leaf = "Leaf" in name
        cases, why = build_external(src, "leafspy" if leaf else "kit", a.work, veh, wb,
                                    (a.leafspy_limit or None) if leaf else None)
        if cases is None:
            results.append({"dataset": name, "vehicle": veh, "skipped": why})
        else:
            print(f"{name}: {why}", flush=True)
            plan += [(name, veh, cases, "single", ()), (name, veh, cases, "multi", ("--need-vehicle",))]
    for name, veh, cases, mode, extra in plan:
        print(f"scoring {name}, {veh}, {mode} ...", flush=True)
        keep = a.work / "reports" / f"{cases.name}_{mode}"
        s = score(a.tools, cli, cases, mode == "multi", keep, a.jobs, extra)
        print(f"  {s['summary']}\n  {s['recall_by_effect']} false {s['false_by_effect']}", flush=True)
        results.append({"dataset": name, "vehicle": veh, "mode": mode, "cases": str(cases), "score": s})
    commit = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"], capture_output=True,
                            text=True).stdout.strip()
    meta = {"date": _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"), "commit": commit,
            "sample": "in-sample: every dataset here is development data", "tools": str(a.tools)}
    from fastsim_panel._io import atomic_write_text

    atomic_write_text(a.out.with_suffix(".json"), json.dumps({"meta": meta, "results": results}, indent=1) + "\n")
    atomic_write_text(a.out.with_suffix(".md"), markdown(results, meta))
    print(f"wrote {a.out.with_suffix('.md')} and {a.out.with_suffix('.json')}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
