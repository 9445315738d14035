"""Every factory model on the same anchors, leave-one-surgeon-out, beside the Bayes ceiling.

Usage (from the repository root)::

    python benchmarks/compare_models.py                       # all fast models, coupling 1
    python benchmarks/compare_models.py --coupling 0          # the negative control
    python benchmarks/compare_models.py --models features-logreg lstm-ensemble --folds 4
    python benchmarks/compare_models.py --models "features-logreg@classifier__C=0.01"
    python benchmarks/compare_models.py --history 4 --models "dwell-logreg@window__duration=4.0"

Data: ``simulate_recordings(random_state=seed, version=--version)`` (simulator v3, the
default: 7 surgeons x 2 tasks, 10 min each; ``--version 2``: the earlier simulator),
labelled by ``HorizonLabeller(horizon=0, history=2 s, movements="metadata")``
(``--history``: longer histories drop the anchors that lie within that many seconds of a
camera movement, so every model and the ceiling are then measured on the new, smaller
set of anchors). Each model is ``skcam.make_camera_pipeline(name)`` refitted on
each training fold (grouped by surgeon: ``--folds 7`` is leave-one-surgeon-out) and
scored on the held-out surgeon's anchors: balanced accuracy of ``predict`` and ROC AUC
of ``predict_proba``, mean +- sd over folds (and seeds), with fit and predict seconds
per fold. The ceiling is the oracle (``skcam.labelling.oracle_scores``: the simulator's
true probability of each anchor's event, the surgeon's own traits known) on the same
test folds. On data that carry the population ceiling too (version 3: the trait prior
known, not the held-out surgeon's traits; what a model trained on other surgeons can
reach) both ceilings are rows, "share of the ceiling" is read against the population
ceiling and "share of the oracle" against the oracle; on version 2 data the table is the
oracle's alone. The anchors come from the true onsets (``movements="metadata"``), for
which the ceilings are exact, so the detector's settings do not enter this table.

Models that read the recording's causal context (``context-hgb``, ``context-lstm``: their
first step is a ``ContextUnion``) get the same anchors labelled with that context
(``HorizonLabeller(context=...)``: the context only adds channels, it chooses no anchor);
the others get the raw channels of the same windows.

Reference rows: logistic regression on the camera-frame geometry summaries alone
(``CameraGeometry(output="summary")``), and ``TrackingRule`` (the dead-zone rule).

Writes the table to ``--out`` (default ``benchmarks/results/compare_models.csv``) and a
JSON sidecar with the command, versions, machine, date and every fold's scores.
"""

import argparse
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import torch  # noqa: E402
from sklearn.linear_model import LogisticRegression  # noqa: E402
from sklearn.metrics import balanced_accuracy_score, roc_auc_score  # noqa: E402
from sklearn.model_selection import GroupKFold  # noqa: E402
from sklearn.pipeline import Pipeline  # noqa: E402
from sklearn.preprocessing import StandardScaler  # noqa: E402

from skcam import make_camera_pipeline  # noqa: E402
from skcam.baselines import TrackingRule  # noqa: E402
from skcam.datasets import simulate_recordings  # noqa: E402
from skcam.labelling import HorizonLabeller, bayes_ceiling, oracle_scores  # noqa: E402
from skcam.preprocessing import (  # noqa: E402
    CameraGeometry,
    KinematicFilter,
    Windower,
    pipeline_context,
)

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import add_out_argument, fmt, msd, write_results  # noqa: E402

FAST = ["dwell-logreg", "dwell-hgb", "geometry-logreg", "features-logreg", "features-hgb",
        "minirocket", "lstm-ensemble"]


def geometry_logreg(duration, C=0.1):
    return Pipeline([
        ("filter", KinematicFilter()), ("window", Windower(duration=duration)),
        ("geometry", CameraGeometry(output="summary")), ("scale", StandardScaler()),
        ("classifier", LogisticRegression(C=C, class_weight="balanced", max_iter=2000)),
    ])


def tracking_rule(duration):
    return Pipeline([("filter", KinematicFilter()), ("window", Windower(duration=duration)),
                     ("classifier", TrackingRule())])


def build(name, duration, seed):
    """A factory model or a reference row; ``name@step__param=value,...`` overrides params."""
    name, _, overrides = name.partition("@")
    params = {k: _number(v) for k, v in (o.split("=", 1) for o in overrides.split(",") if o)}
    pipe = _build(name, duration, seed)
    return pipe.set_params(**params) if params else pipe


def _number(text):
    try:
        return int(text)
    except ValueError:
        try:
            return float(text)
        except ValueError:
            return text


def _build(name, duration, seed):
    if name == "ref:geometry-logreg":
        return geometry_logreg(duration or 1.0)
    if name == "ref:tracking-rule":
        return tracking_rule(duration or 1.0)
    return make_camera_pipeline(name, duration=duration, random_state=seed)


def evaluate(name, X, y, groups, splits, duration, seed):
    rows = []
    for train, test in splits:
        pipe = build(name, duration, seed)
        params = {}
        if "classifier__groups" in _fit_params(pipe):
            params["classifier__groups"] = groups[train]  # shared validation set per surgeon
        t0 = time.perf_counter()
        pipe.fit(X[train], y[train], **params)
        t1 = time.perf_counter()
        proba = pipe.predict_proba(X[test])[:, 1]
        pred = pipe.predict(X[test])
        t2 = time.perf_counter()
        rows.append((balanced_accuracy_score(y[test], pred), roc_auc_score(y[test], proba),
                     t1 - t0, t2 - t1))
        print(f"    {name} fold {len(rows)}: bal.acc {rows[-1][0]:.3f} AUC {rows[-1][1]:.3f} "
              f"fit {t1 - t0:.0f} s", flush=True)
    return np.array(rows)


def _fit_params(pipe):
    import inspect

    last = pipe.steps[-1][1]
    return {"classifier__groups"} if "groups" in inspect.signature(last.fit).parameters else set()


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--models", nargs="+",
                        default=FAST + ["ref:geometry-logreg", "ref:tracking-rule"])
    parser.add_argument("--folds", type=int, default=7, help="grouped folds (7 = LOSO)")
    parser.add_argument("--coupling", type=float, default=1.0)
    parser.add_argument("--duration", type=float, default=None)
    parser.add_argument("--history", type=float, default=2.0,
                        help="labeller history, s (the anchors depend on it)")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0])
    parser.add_argument("--sim-duration", type=float, default=600.0)
    parser.add_argument("--version", type=int, choices=(2, 3), default=3,
                        help="simulator version (default 3, simulate_recordings' own: it "
                             "records the population ceiling; 2: the earlier simulator)")
    add_out_argument(parser, "compare_models")
    args = parser.parse_args()
    torch.set_num_threads(1)

    results = {name: [] for name in args.models}
    # the context a model reads: one for all that read one (the anchors are the same)
    reads = {name: pipeline_context(build(name, args.duration, 0)) for name in args.models}
    contexts = [c for c in reads.values() if c is not None]
    context = contexts[0] if contexts else None
    if any(c.get_params() != context.get_params() for c in contexts):
        raise SystemExit("The models read different contexts; compare them in separate runs.")
    ceilings, population_ceilings = [], []
    data = []
    for seed in args.seeds:
        version = {} if args.version is None else {"version": args.version}
        recs = simulate_recordings(duration=args.sim_duration, coupling=args.coupling,
                                   random_state=seed, **version)
        labeller = HorizonLabeller(history=args.history, movements="metadata",
                                   random_state=seed, context=context)
        X, y, groups = labeller.fit_resample(recs)
        n_raw = X.shape[2] - (0 if context is None else context.n_channels)
        oracle = oracle_scores(labeller)
        population = (oracle_scores(labeller, ceiling="population") if all(
            "population_onset_probability" in r.metadata for r in recs) else None)
        splits = list(GroupKFold(n_splits=args.folds).split(X, y, groups))
        data.append({"seed": seed, "anchors": len(y), "positives": int(y.sum())})
        print(f"seed {seed}: {len(y)} anchors, {int(y.sum())} positives, "
              f"{len(set(groups))} surgeons, {args.folds} grouped folds, coupling {args.coupling}, "
              f"history {args.history} s")
        for _, test in splits:
            ceilings.append(bayes_ceiling(y[test], oracle[test], base_rate=y.mean()))
            if population is not None:
                population_ceilings.append(bayes_ceiling(y[test], population[test],
                                                         base_rate=y.mean()))
        for name in args.models:
            t0 = time.perf_counter()
            X_model = X if reads[name] is not None else X[:, :, :n_raw]
            results[name].append(evaluate(name, X_model, y, groups, splits, args.duration,
                                          seed))
            r = results[name][-1]
            print(f"  {name:22s} bal.acc {r[:, 0].mean():.3f} +- {r[:, 0].std(ddof=1):.3f}  "
                  f"AUC {r[:, 1].mean():.3f}  ({time.perf_counter() - t0:.0f} s)", flush=True)

    ceilings = np.array(ceilings)
    both = len(population_ceilings) == len(ceilings)  # every seed's data carry both
    population_ceilings = np.array(population_ceilings) if both else None
    # "share of the ceiling" is read against the population ceiling where there is one
    ceiling = (population_ceilings if both else ceilings)[:, 0].mean()
    oracle_mean = ceilings[:, 0].mean()

    def share(ba, against=ceiling):  # of the gain above chance; none at chance
        return fmt((ba - 0.5) / (against - 0.5), 2) if against > 0.55 else "n/a"

    def shares(ba):
        return {"share of the ceiling": share(ba),
                **({"share of the oracle": share(ba, oracle_mean)} if both else {})}

    ceiling_rows = [("Bayes ceiling (oracle)", ceilings)] + (
        [("Bayes ceiling (population)", population_ceilings)] if both else [])
    rows = [{"model": label, "balanced accuracy": msd(c[:, 0]), "ROC AUC": msd(c[:, 1]),
             **shares(c[:, 0].mean()), "fit s / fold": "", "predict s / fold": "",
             "folds": len(c)} for label, c in ceiling_rows]
    for name, runs in results.items():
        r = np.concatenate(runs)
        rows.append({"model": name, "balanced accuracy": msd(r[:, 0]), "ROC AUC": msd(r[:, 1]),
                     **shares(r[:, 0].mean()),
                     "fit s / fold": fmt(r[:, 2].mean(), 1),
                     "predict s / fold": fmt(r[:, 3].mean(), 2), "folds": len(r)})
    print("\n| " + " | ".join(rows[0]) + " |")
    print("|" + "---|" * len(rows[0]))
    for row in rows:
        print("| " + " | ".join(str(v) for v in row.values()) + " |")
    write_results(
        args.out, rows,
        notes=(f"simulate_recordings(coupling={args.coupling:g}), HorizonLabeller(horizon=0, "
               f"history={args.history:g} s, true onsets); {args.folds} folds grouped by "
               f"surgeon per data seed; mean ± sd over folds (and seeds); share of the "
               f"ceiling = (balanced accuracy - 0.5) / (ceiling - 0.5), of the means"
               + (", the ceiling being the population ceiling (share of the oracle: the "
                  "same against the oracle)" if both else "")
               + "; fit and predict seconds per fold on one thread"),
        settings={"coupling": args.coupling, "history": args.history, "folds": args.folds,
                  "seeds": args.seeds, "duration": args.duration,
                  **({} if args.version is None else {"version": args.version})},
        data=data,
        folds={**{label: c[:, :2] for label, c in ceiling_rows},
               **{name: np.concatenate(runs)[:, :2] for name, runs in results.items()}})

if __name__ == "__main__":
    main()
