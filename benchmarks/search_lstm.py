"""A grouped search for the defaults of the factory's ``"lstm-ensemble"``, then a held-out check.

Usage (from the repository root)::

    python benchmarks/search_lstm.py                      # the documented run (~25 min, 1 core)
    python benchmarks/search_lstm.py --search-seed 10 --cv 3 --eval-seeds 0 1 2
    python benchmarks/search_lstm.py --eval-seeds          # the search only
    python benchmarks/search_lstm.py --stopping            # the early-stopping arm (~10 min)
    python benchmarks/search_lstm.py --quick               # a smoke run (~2 min)

**Search.** ``GridSearchCV`` over the pipeline ``make_camera_pipeline("lstm-ensemble")``
(filter -> camera-geometry channels -> window -> z-score -> 5 balanced LSTM members,
shared balanced validation set per surgeon, soft voting), scored by balanced accuracy with
``GroupKFold(--cv)`` by surgeon, on its own data draw ``simulate_recordings(random_state=
--search-seed)`` labelled as benchmarks/compare_models.py does (``HorizonLabeller(horizon=0,
history=2 s, movements="metadata")``). Grid (36 candidates):

- ``hidden_sizes`` (16,), (32,), (64,);
- ``lr`` / ``max_epochs`` / ``patience``: 3e-3 / 30 / 4, 1e-3 / 30 / 4, 1e-3 / 60 / 8
  (at 3e-3 the members reach their lowest validation loss after 7-10 epochs and stop by
  epoch 14, so 60 epochs or patience 8 restore the same weights there; at 1e-3 the best
  epoch lies at 18-28, so 30 epochs can cut training short);
- window duration 1 s, 2 s (the labeller's histories are 2 s, so both see the same
  anchors);
- camera-geometry channels on (``CameraGeometry(output="channels")``) or off
  (``geometry="passthrough"``: the 12 filtered kinematic channels only).

Class weights are not searched: every member is trained on a balanced subsample (all
positives, as many negatives), where ``class_weight="balanced"`` gives both classes
weight 1.

``--stopping`` scores, the same way, the default with a shared validation set of 30 % of
the positives instead of 15 %, and without early stopping (no validation set: 5 or 10
epochs on all positives), then checks all of them held out: a test of whether the small
validation set (about 85 windows per fold) makes early stopping arbitrary.

**Held-out check.** The search's data seed is not one of the evaluation seeds, so the
chosen candidate is not selected on the folds it is scored on. The chosen candidate, the
current default (when it differs) and the search's next ``--compare`` candidates are then
fitted leave-one-surgeon-out on ``--eval-seeds`` (the anchors, folds and
``random_state=seed`` of compare_models.py, so the default's rows reproduce its
``lstm-ensemble`` figures), and each one's per-fold balanced accuracy and AUC are compared
with the chosen one's, paired (mean difference, its sd and standard error over folds,
folds ahead). The runners-up are a check of the choice, not a second selection: picking
among them on these folds would be selection on the reported folds.

Writes the ranking to ``--out`` (default ``benchmarks/results/search_lstm.csv``; with
``--stopping`` ``search_lstm_stopping.csv``) and the held-out check beside it
(``..._held_out.csv``), each with its JSON sidecar.
"""

import argparse
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import torch  # noqa: E402
from sklearn.metrics import balanced_accuracy_score, roc_auc_score  # noqa: E402
from sklearn.model_selection import GridSearchCV, GroupKFold, cross_val_score  # noqa: E402

from skcam import make_camera_pipeline  # noqa: E402
from skcam.datasets import simulate_recordings  # noqa: E402
from skcam.labelling import HorizonLabeller  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import RESULTS, fmt, msd, write_results  # noqa: E402

#: The tables of this run, written to the results files at the end.
TABLES = {"search": [], "held_out": []}

#: The factory's current settings, in the grid's terms.
DEFAULT = {"units": 32, "lr": 3e-3, "max_epochs": 30, "patience": 4, "duration": 1.0,
           "geometry": True}

_M = "classifier__estimator__"


def grid(units=(16, 32, 64)):
    """The candidates, as a list of GridSearchCV grids (lr, epochs and patience tied)."""
    common = {f"{_M}hidden_sizes": [(u,) for u in units], "window__duration": [1.0, 2.0],
              "geometry": ["on", "passthrough"]}
    schedules = [(3e-3, 30, 4), (1e-3, 30, 4), (1e-3, 60, 8)]
    return [{**common, f"{_M}lr": [lr], f"{_M}max_epochs": [e], f"{_M}patience": [p]}
            for lr, e, p in schedules]


def plain(params):
    """A candidate's parameters in the DEFAULT dict's terms."""
    return {"units": params[f"{_M}hidden_sizes"][0], "lr": params[f"{_M}lr"],
            "max_epochs": params[f"{_M}max_epochs"], "patience": params[f"{_M}patience"],
            "duration": params["window__duration"], "geometry": params["geometry"] == "on"}


def text(c):
    out = (f"{c['units']} units, lr {c['lr']:g}, {c['max_epochs']}/{c['patience']}, "
           f"{c['duration']:g} s, geometry {'on' if c['geometry'] else 'off'}")
    if not c.get("early_stopping", True):
        return out.replace(f"{c['max_epochs']}/{c['patience']}",
                           f"{c['max_epochs']} epochs, no early stopping")
    if c.get("validation_fraction", 0.15) != 0.15:
        out += f", validation {c['validation_fraction']:g} of the positives"
    return out


#: ``--stopping``: the default with a larger shared validation set, or without early
#: stopping (no validation set drawn, a fixed number of epochs).
STOPPING = [DEFAULT, {**DEFAULT, "validation_fraction": 0.3},
            {**DEFAULT, "early_stopping": False, "max_epochs": 5},
            {**DEFAULT, "early_stopping": False, "max_epochs": 10}]


def pipeline(candidate, seed):
    """The factory's lstm-ensemble with a candidate's settings."""
    pipe = make_camera_pipeline("lstm-ensemble", duration=candidate["duration"],
                                random_state=seed)
    pipe.set_params(**{f"{_M}hidden_sizes": (candidate["units"],), f"{_M}lr": candidate["lr"],
                       f"{_M}max_epochs": candidate["max_epochs"],
                       f"{_M}patience": candidate["patience"]})
    if not candidate["geometry"]:
        pipe.set_params(geometry="passthrough")
    if not candidate.get("early_stopping", True):
        # no validation set at all: every positive trains the members
        pipe.set_params(classifier__validation="member", **{f"{_M}early_stopping": False})
    elif "validation_fraction" in candidate:
        pipe.set_params(classifier__validation_fraction=candidate["validation_fraction"])
    return pipe


def stopping(args):
    """The early-stopping arm: STOPPING scored like the search (same seed and folds)."""
    X, y, groups = data(args.search_seed, args.sim_duration)
    print(f"early-stopping arm, data seed {args.search_seed}, GroupKFold({args.cv})")
    print("| candidate | balanced accuracy (mean +- sd over folds) |\n|---|---|")
    for cand in STOPPING:
        score = cross_val_score(pipeline(cand, 0), X, y, groups=groups,
                                cv=GroupKFold(args.cv), scoring="balanced_accuracy",
                                params={"classifier__groups": groups})
        print(f"| {text(cand)} | {score.mean():.3f} +- {score.std():.3f} |", flush=True)
        TABLES["search"].append({"rank": "", "candidate": text(cand),
                                 "search balanced accuracy": msd(score), "fit s": ""})
    return STOPPING


def data(seed, sim_duration):
    recs = simulate_recordings(duration=sim_duration, random_state=seed)
    labeller = HorizonLabeller(horizon=0, history=2.0, movements="metadata", random_state=seed)
    return labeller.fit_resample(recs)


def search(args):
    X, y, groups = data(args.search_seed, args.sim_duration)
    print(f"search data seed {args.search_seed}: {len(y)} anchors, {int(y.sum())} positives, "
          f"{len(set(groups))} surgeons, GroupKFold({args.cv})", flush=True)
    base = make_camera_pipeline("lstm-ensemble", random_state=0)
    geometry = base.named_steps["geometry"]
    grids = [{**g, "geometry": [geometry if v == "on" else v for v in g["geometry"]]}
             for g in grid(units=(16,) if args.quick else (16, 32, 64))]
    t0 = time.perf_counter()
    gs = GridSearchCV(base, grids, scoring="balanced_accuracy", cv=GroupKFold(args.cv),
                      refit=False, n_jobs=1, verbose=args.verbose)
    gs.fit(X, y, groups=groups, classifier__groups=groups)
    res = gs.cv_results_
    rows = []
    for i, params in enumerate(res["params"]):
        params = {**params, "geometry": "passthrough" if params["geometry"] == "passthrough"
                  else "on"}
        rows.append((plain(params), res["mean_test_score"][i], res["std_test_score"][i],
                     res["mean_fit_time"][i]))
    rows.sort(key=lambda r: -r[1])
    print(f"\nsearch: {len(rows)} candidates x {args.cv} folds in "
          f"{time.perf_counter() - t0:.0f} s\n")
    print("| rank | candidate | balanced accuracy (mean +- sd over folds) | fit s |")
    print("|---|---|---|---|")
    for rank, (c, m, s, t) in enumerate(rows, start=1):
        mark = " (current default)" if c == DEFAULT else ""
        print(f"| {rank} | {text(c)}{mark} | {m:.3f} +- {s:.3f} | {t:.0f} |")
        TABLES["search"].append({"rank": rank, "candidate": text(c) + mark,
                                 "search balanced accuracy": f"{m:.3f}\u00a0±\u00a0{s:.3f}",
                                 "fit s": fmt(t, 0)})
    return [c for c, *_ in rows]


def held_out(candidates, args):
    """Per-fold LOSO balanced accuracy and AUC of each candidate on the evaluation seeds."""
    scores = {name: [] for name in candidates}
    for seed in args.eval_seeds:
        X, y, groups = data(seed, args.sim_duration)
        splits = list(GroupKFold(n_splits=7).split(X, y, groups))
        for name, cand in candidates.items():
            for k, (train, test) in enumerate(splits, start=1):
                pipe = pipeline(cand, seed)
                t0 = time.perf_counter()
                pipe.fit(X[train], y[train], classifier__groups=groups[train])
                fit = time.perf_counter() - t0
                ba = balanced_accuracy_score(y[test], pipe.predict(X[test]))
                auc = roc_auc_score(y[test], pipe.predict_proba(X[test])[:, 1])
                scores[name].append((ba, auc, fit))
                print(f"    seed {seed} {name} fold {k}: bal.acc {ba:.3f} AUC {auc:.3f} "
                      f"fit {fit:.0f} s", flush=True)
    print(f"\nleave-one-surgeon-out, seeds {args.eval_seeds} "
          f"({7 * len(args.eval_seeds)} folds)\n")
    print("| model | balanced accuracy | ROC AUC | fit s / fold |")
    print("|---|---|---|---|")
    for name, rows in scores.items():
        r = np.array(rows)
        print(f"| {name}: {text(candidates[name])} | {r[:, 0].mean():.3f} +- "
              f"{r[:, 0].std(ddof=1):.3f} | {r[:, 1].mean():.3f} +- {r[:, 1].std(ddof=1):.3f} "
              f"| {r[:, 2].mean():.1f} |")
    first, *others = scores
    a = np.array(scores[first])
    for name in scores:
        b = np.array(scores[name])
        row = {"model": f"{name}: {text(candidates[name])}",
               "balanced accuracy": msd(b[:, 0]), "ROC AUC": msd(b[:, 1]),
               "fit s / fold": fmt(b[:, 2].mean(), 1), "paired − first, balanced accuracy": "",
               "its standard error": "", "folds ahead": ""}
        if name != first:
            d = b[:, 0] - a[:, 0]
            row.update({"paired − first, balanced accuracy": f"{d.mean():+.3f}",
                        "its standard error": fmt(d.std(ddof=1) / np.sqrt(len(d))),
                        "folds ahead": f"{int((d > 0).sum())} of {len(d)}"})
        TABLES["held_out"].append(row)
    for name in others:
        b = np.array(scores[name])
        for j, metric in enumerate(["balanced accuracy", "ROC AUC"]):
            d = b[:, j] - a[:, j]
            print(f"paired {name} - {first}, {metric}: {d.mean():+.3f} "
                  f"(sd {d.std(ddof=1):.3f}, se {d.std(ddof=1) / np.sqrt(len(d)):.3f}; "
                  f"ahead on {int((d > 0).sum())} of {len(d)} folds)")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--search-seed", type=int, default=10,
                        help="data seed of the search (not an evaluation seed)")
    parser.add_argument("--cv", type=int, default=3, help="grouped folds of the search")
    parser.add_argument("--eval-seeds", type=int, nargs="*", default=[0, 1, 2],
                        help="data seeds of the held-out LOSO check (none: skip it)")
    parser.add_argument("--compare", type=int, default=3,
                        help="also check the search's next COMPARE candidates held out")
    parser.add_argument("--sim-duration", type=float, default=600.0)
    parser.add_argument("--verbose", type=int, default=2, help="GridSearchCV's verbosity")
    parser.add_argument("--stopping", action="store_true",
                        help="instead of the grid: the default with a larger validation set "
                             "(30 %% of the positives) or without early stopping (5 or 10 "
                             "epochs), scored the same way, all checked held out")
    parser.add_argument("--quick", action="store_true",
                        help="a smoke run: 3-min recordings, 16 units only, 2 folds, "
                             "seed 0, one runner-up (figures meaningless)")
    parser.add_argument("--out", type=Path, default=None,
                        help="results CSV of the ranking (default: benchmarks/results/"
                             "search_lstm.csv, or search_lstm_stopping.csv with --stopping)")
    args = parser.parse_args()
    args.out = args.out or RESULTS / ("search_lstm_stopping.csv" if args.stopping
                                      else "search_lstm.csv")
    if args.quick:
        args.sim_duration, args.cv, args.eval_seeds, args.compare = 180.0, 2, [0], 1
    torch.set_num_threads(1)
    if args.search_seed in args.eval_seeds:
        parser.error("--search-seed must differ from the --eval-seeds (selection bias)")
    if args.stopping:
        ranked, args.compare = stopping(args), len(STOPPING) - 1
    else:
        ranked = search(args)
    if args.eval_seeds:
        candidates = {"chosen": ranked[0]}
        if ranked[0] != DEFAULT:
            candidates["default"] = DEFAULT
        for rank, cand in enumerate(ranked[1:1 + args.compare], start=2):
            name = "default" if cand == DEFAULT else ("variant" if args.stopping else "rank")
            candidates.setdefault(name if name == "default" else f"{name} {rank}", cand)
        held_out(candidates, args)
    settings = {k: v for k, v in vars(args).items() if k != "out"}
    write_results(args.out, TABLES["search"], settings=settings,
                  notes=(f"GridSearchCV, GroupKFold({args.cv}) by surgeon, data seed "
                         f"{args.search_seed}; balanced accuracy mean ± sd over folds"))
    if TABLES["held_out"]:
        write_results(args.out.with_name(args.out.stem + "_held_out.csv"), TABLES["held_out"],
                      settings=settings,
                      notes=(f"leave-one-surgeon-out on data seeds {args.eval_seeds} (the "
                             "anchors and folds of compare_models.py); mean ± sd over folds; "
                             "paired differences against the first row, per fold"))


if __name__ == "__main__":
    main()
