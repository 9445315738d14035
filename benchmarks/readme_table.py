"""Write the README's headline and timing tables from their results files.

Run: ``python benchmarks/readme_table.py`` after ``benchmarks/compare_models.py`` has
written its results file; ``--check`` only compares, and exits 1 when the README's block
differs from what the file gives (``tests/test_figures_are_data.py`` checks the same).

The source is the first of :data:`SOURCES` in ``benchmarks/results/``: the comparison
over three data seeds (21 folds) when it has been run, else the one-seed run. The block
between ``<!-- results:headline -->`` and ``<!-- /results:headline -->`` in README.md is
replaced by a Markdown table of four rows of that file — the model
``make_camera_pipeline("best")`` stands for, a small balanced LSTM ensemble
(``"lstm-ensemble"``: 5 x 32 units, soft vote, with camera-frame geometry channels: the
paper's method at CPU size, not the paper's network, which is ``"paper"``: 15 members,
hard vote), the reactive rule
(``ref:tracking-rule``) and the Bayes ceiling — and a line with the command, machine and
date recorded beside the file. GitHub renders the README as plain Markdown, so the
table is written into it rather than included at build time.
"""

import argparse
import csv
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"
BEGIN, END = "<!-- results:headline -->", "<!-- /results:headline -->"
TIMING_BEGIN, TIMING_END = "<!-- results:timing -->", "<!-- /results:timing -->"
COLUMNS = ("balanced accuracy", "ROC AUC", "share of the ceiling", "share of the oracle")
#: The results files the headline may come from, in order of preference.
SOURCES = ("compare_models_seeds012.csv", "compare_models.csv")


def best_name(names):
    """The name among ``names`` whose pipeline is the one ``"best"`` builds."""
    from skcam import make_camera_pipeline

    best = repr(make_camera_pipeline("best", random_state=0))
    for name in names:
        try:
            if repr(make_camera_pipeline(name, random_state=0)) == best:
                return name
        except ValueError:  # a reference row, not a factory name
            continue
    raise ValueError(f"no row of the results file is the model 'best' builds: {names}")


def headline_block(results=RESULTS):
    """The README block (markers included) rendered from the first of :data:`SOURCES`."""
    found = [Path(results) / name for name in SOURCES if (Path(results) / name).exists()]
    path = found[0] if found else None
    if path is None:
        body = ("*Not yet measured: run `python benchmarks/compare_models.py`, then "
                "`python benchmarks/readme_table.py`.*")
        return f"{BEGIN}\n{body}\n{END}"
    with path.open(newline="") as fh:
        rows = {r["model"]: r for r in csv.DictReader(fh)}
    meta = json.loads(path.with_suffix(".json").read_text())
    best = best_name([n for n in rows if not n.startswith("Bayes ceiling")])
    shown = [(f'`"best"` (currently `{best}`)', best),
             ("a small balanced LSTM ensemble (`\"lstm-ensemble\"`: 5 × 32 units, soft vote; "
              "the paper's method at CPU size)", "lstm-ensemble"),
             ("the reactive dead-zone rule (`TrackingRule`)", "ref:tracking-rule"),
             ("**Bayes ceiling** (the simulator's oracle)", "Bayes ceiling (oracle)"),
             ("**population ceiling** (the surgeon's traits unknown)",
              "Bayes ceiling (population)")]  # version 3 data only
    columns = [c for c in COLUMNS if c in rows[best]]
    lines = ["| model | " + " | ".join(columns) + " |", "|---" * (len(columns) + 1) + "|"]
    for label, name in shown:
        if name in rows:
            lines.append(f"| {label} | " + " | ".join(rows[name][c] for c in columns) + " |")
    machine = meta.get("machine", {})
    load = machine.get("load_average_1_5_15")
    seeds = meta.get("settings", {}).get("seeds", [0])
    version = meta.get("settings", {}).get("version", 2)
    lines += ["", f"Leave-one-surgeon-out on simulator v{version}'s default data, "
                  f"{len(seeds)} data seed{'s' if len(seeds) > 1 else ''} (mean ± sd over "
                  f"{rows[best]['folds']} folds), measured by `{meta['command']}` on "
                  f"{meta['date'][:10]} ({machine.get('cpu', '?')}, {machine.get('cores', '?')}"
                  f" cores" + (f", load {load[0]:g}" if load else "") + "). Every model: "
                  "[Results → Model comparison](docs/results/models.rst)."]
    return "\n".join([BEGIN, *lines, END])


def _load(machine):
    load = machine.get("loadavg") or machine.get("load_average_1_5_15")
    return f"{load[0]:.1f}" if load else "?"


def timing_block(results=RESULTS):
    """The README's timing block: the test suite and the quick study, beside the dry run.

    From ``suite_timing.csv`` (``benchmarks/time_suite.py``) and
    ``time_study_quick_run.json`` / ``time_study_standard_dry_run.json``
    (``benchmarks/time_study.py``).
    """
    results = Path(results)
    lines = ["| what | wall time | estimate | cores, load | measured by |", "|---|---|---|---|---|"]
    suite = results / "suite_timing.csv"
    if suite.exists():
        with suite.open(newline="") as fh:
            row = next(csv.DictReader(fh))
        meta = json.loads(suite.with_suffix(".json").read_text())
        lines.append(f"| the test suite (`{row['command']}`) | {meta['seconds']:.1f} s | — | "
                     f"{row['cores']}, {row['load before (1/5/15 min)'].split(' / ')[0]} | "
                     f"`{meta['command']}` |")
    dates = [meta["date"][:10]] if suite.exists() else []
    for name, what in (("time_study_quick_run.json", "`skcam study --preset quick --n-jobs 2`"),
                       ("time_study_standard_dry_run.json",
                        "`skcam study --preset standard --n-jobs 2`")):
        path = results / name
        if not path.exists():
            continue
        meta = json.loads(path.read_text())
        estimate = meta["estimate_calibrated"]["wall_seconds"]
        measured = meta.get("measured", {}).get("wall_seconds")
        wall = f"{measured:.1f} s" if measured is not None else "not run"
        machine = meta["machine_before"]
        lines.append(f"| {what} | {wall} | {estimate:.1f} s (dry run) | "
                     f"{machine['cores']}, {_load(machine)} | `{meta['command']}` |")
        dates.append(meta["date"][:10])
    if len(lines) == 2:
        return (f"{TIMING_BEGIN}\n*Not yet measured: run `python benchmarks/time_suite.py` and "
                f"`python benchmarks/time_study.py --preset quick --n-jobs 2`.*\n{TIMING_END}")
    machine = json.loads(suite.with_suffix(".json").read_text())["machine"] \
        if suite.exists() else {}
    isa = machine.get("torch_cpu_capability")
    lines += ["", f"On {machine.get('cpu', 'the development CPU')}"
                  + (f" (torch kernels: {isa})" if isa else "") + ", no GPU; load: the "
                  "1-minute load average when the run started (2 cores: 2.0 is both busy); "
                  f"measured {', '.join(sorted(set(dates)))}."]
    return "\n".join([TIMING_BEGIN, *lines, TIMING_END])


def replace_block(text, block, begin=BEGIN, end=END):
    """``text`` with its block between ``begin`` and ``end`` replaced by ``block``."""
    if text.count(begin) != 1 or text.count(end) != 1:
        raise ValueError(f"README.md must hold exactly one {begin} ... {end} block")
    start, stop = text.index(begin), text.index(end) + len(end)
    return text[:start] + block + text[stop:]


def render(text, results=RESULTS):
    """The README with both generated blocks rendered from the results files."""
    text = replace_block(text, headline_block(results))
    return replace_block(text, timing_block(results), TIMING_BEGIN, TIMING_END)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true",
                        help="exit 1 when README.md's block differs from the results file")
    parser.add_argument("--readme", type=Path, default=ROOT / "README.md")
    args = parser.parse_args(argv)
    text = args.readme.read_text(encoding="utf-8")
    new = render(text)
    if args.check:
        if new != text:
            print(f"{args.readme} is stale: run python benchmarks/readme_table.py")
            return 1
        return 0
    args.readme.write_text(new, encoding="utf-8")
    print(f"{args.readme}: headline and timing tables written")
    return 0


if __name__ == "__main__":
    sys.exit(main())
