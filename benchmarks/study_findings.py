"""The study's findings as results files: one table per experiment, from its ``runs.csv``.

Run: ``python benchmarks/study_findings.py --experiments models online`` (the quick
preset; ``--preset paper`` for the paper's, days on a CPU). It runs
:func:`skcam.study.run_study` into ``--study-dir`` (resumable: cells already in its
``runs.csv`` are skipped, so the report and these tables come from the same rows), then
summarises each experiment's rows: one row per condition (the columns of
:data:`skcam.study.COLUMNS` that vary within the experiment, the seed excepted), with
the mean ± sd over seeds and folds of accuracy (the mean of TPR and TNR: balanced
accuracy), TPR, TNR and the simulator's Bayes ceiling on the same test sets.

Writes ``benchmarks/results/study_<experiment>.csv`` for each experiment (``--results``
folder), each with its JSON sidecar (command, versions, machine, date, the preset).
``--summarise-only`` re-reads an existing ``runs.csv`` without running a cell.
``--simulator-version 3`` runs the study on simulator v3 (``skcam study
--simulator-version 3``) and writes ``study_<experiment>_v3.csv``.
"""

import argparse
import json
import sys
import time
from pathlib import Path

import pandas as pd

from skcam.study import COLUMNS, EXPERIMENTS, PRESETS, run_study

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import RESULTS, msd, write_results  # noqa: E402

METRICS = ("accuracy", "tpr", "tnr", "ceiling")
#: Numbers in a row's ``detail`` that describe the run rather than score it.
NOT_SCORES = {"fold", "stream_seconds", "non_moving_minutes", "n_onsets", "policy.target_rate",
              "predict_seconds"}
NOT_CONDITIONS = {"experiment", "seed", *METRICS, "n_test_pos", "n_test_neg", "fit_seconds",
                  "detail"}


def flat_detail(text):
    """The numbers of a row's JSON ``detail`` (two levels deep), keyed ``a`` or ``a.b``."""
    try:
        detail = json.loads(text) if isinstance(text, str) and text else {}
    except ValueError:
        return {}
    out = {}
    for key, value in detail.items() if isinstance(detail, dict) else ():
        items = value.items() if isinstance(value, dict) else [(None, value)]
        for sub, v in items:
            name = key if sub is None else f"{key}.{sub}"
            if isinstance(v, int | float) and not isinstance(v, bool) and name not in NOT_SCORES:
                out[name] = float(v)
    return out


def summarise(runs, experiment):
    """One row per condition of ``experiment``: mean ± sd of the metrics over its rows.

    The scores are the columns of :data:`METRICS` and the numbers of each row's ``detail``
    (ROC AUC, event-level recall, ...); a score no row of the experiment has is left out.
    """
    df = runs[runs["experiment"] == experiment].copy()
    details = [flat_detail(t) for t in df["detail"]]
    extra = sorted({k for d in details for k in d})
    for key in extra:
        df[key] = [d.get(key) for d in details]
    conditions = [c for c in COLUMNS if c not in NOT_CONDITIONS
                  and df[c].fillna("").astype(str).nunique() > 1]
    rows = []
    groups = df.groupby(conditions, sort=False, dropna=False) if conditions else [((), df)]
    for key, part in groups:
        key = key if isinstance(key, tuple) else (key,)
        row = {c: "" if pd.isna(v) else str(v) for c, v in zip(conditions, key, strict=True)}
        for metric in (*METRICS, *extra):
            values = pd.to_numeric(part[metric], errors="coerce").dropna()
            row[metric if metric != "accuracy" else "balanced accuracy"] = (
                msd(values) if len(values) else "")
        row["rows"] = len(part)
        rows.append(row)
    empty = [c for c in rows[0] if all(r[c] == "" for r in rows)] if rows else []
    return [{k: v for k, v in r.items() if k not in empty} for r in rows]


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--experiments", nargs="+", default=None, choices=list(EXPERIMENTS),
                        help="experiments to run and summarise (default: all)")
    parser.add_argument("--preset", default="standard")
    parser.add_argument("--study-dir", type=Path, default=Path("skcam-report"))
    parser.add_argument("--n-jobs", type=int, default=1)
    parser.add_argument("--results", type=Path, default=RESULTS,
                        help="folder of the results files (default: benchmarks/results)")
    parser.add_argument("--summarise-only", action="store_true")
    parser.add_argument("--simulator-version", type=int, choices=(2, 3), default=3,
                        help="simulator version of the study's data (default 3, skcam "
                             "study's own, writes study_<experiment>_v3.csv; 2: the earlier "
                             "simulator, study_<experiment>.csv)")
    args = parser.parse_args(argv)
    start = time.perf_counter()
    config = PRESETS[args.preset]
    config = config.replace(simulator={**config.simulator, "version": args.simulator_version})
    if not args.summarise_only:
        run_study(config=config, out_dir=args.study_dir, n_jobs=args.n_jobs,
                  experiments=args.experiments)
    recorded = args.study_dir / "study.json"
    if recorded.exists():  # the folder's own record of its data (skcam study writes it)
        version = json.loads(recorded.read_text()).get("simulator", {}).get("version", 2)
        if version != args.simulator_version:
            parser.error(f"{args.study_dir} holds a study on simulator version {version}; "
                         f"--simulator-version says {args.simulator_version}.")
    suffix = "" if args.simulator_version == 2 else f"_v{args.simulator_version}"
    wall = time.perf_counter() - start
    runs = pd.read_csv(args.study_dir / "runs.csv", dtype=str)
    for experiment in args.experiments or list(EXPERIMENTS):
        rows = summarise(runs, experiment)
        if rows and not (len(rows) == 1 and rows[0]["rows"] == 0):
            write_results(args.results / f"study_{experiment}{suffix}.csv", rows,
                          preset=args.preset, experiment=experiment, wall_seconds=wall,
                          simulator_version=args.simulator_version,
                          notes=(f"skcam study --preset {args.preset}, experiment "
                                 f"{experiment!r}: mean ± sd over seeds and folds of the "
                                 "rows of runs.csv; accuracy = (TPR + TNR) / 2"))


if __name__ == "__main__":
    main()
