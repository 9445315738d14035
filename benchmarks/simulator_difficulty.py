"""The difficulty card of the simulated task: the Bayes ceiling beside single-cue AUCs.

Run: ``python benchmarks/simulator_difficulty.py [--couplings 0 0.5 1] [--horizons 0 0.25]
[--seed 0] [--model-horizons 0]``. For each coupling it simulates the default data set and, for
each horizon, prints :func:`skcam.labelling.difficulty_card`: the balanced accuracy and
AUC of the oracle that scores every anchor by the true probability that a camera
movement begins ``horizon`` s after it (the ceiling no model beats in expectation), and
the two-sided AUC of each interpretable cue alone (true onsets, 2 s histories, 20
negatives per positive). At ``--model-horizons`` it also fits one cheap reference model
(a balanced ensemble of 5 logistic regressions on 1-s window summaries) under 7-fold
cross-validation grouped by surgeon, on the same anchors, and prints its balanced
accuracy and its share of the ceiling, ``(model - 0.5) / (ceiling - 0.5)``; with
``--version 3`` (data that carry the population ceiling) the card shows both ceilings
and the share is read against the population ceiling. About 3-4
minutes on 2 shared cores (``--model-horizons`` with no value: about 30 s).

Writes one row per coupling and horizon to ``--out`` (default
``benchmarks/results/simulator_difficulty.csv``) and its JSON sidecar (command, versions,
machine, date, the cards' chance intervals and directions).
"""

import argparse
import sys
import time
import warnings
from pathlib import Path

from sklearn.linear_model import LogisticRegression
from sklearn.metrics import balanced_accuracy_score
from sklearn.model_selection import GroupKFold, cross_val_predict
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import StandardScaler

from skcam import (
    BalancedEnsembleClassifier,
    HorizonLabeller,
    KinematicFilter,
    Windower,
    simulate_recordings,
)
from skcam.baselines import WindowFeatures
from skcam.labelling import bayes_ceiling, difficulty_card, oracle_scores

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import add_out_argument, fmt, write_results  # noqa: E402


def _reference_model():
    lr = make_pipeline(StandardScaler(), LogisticRegression(max_iter=1000))
    return make_pipeline(KinematicFilter(), Windower(duration=1.0), WindowFeatures(),
                         BalancedEnsembleClassifier(lr, n_estimators=5, random_state=0))


def _reference_score(recordings, horizon, seed, ceiling="oracle"):
    """Grouped-CV balanced accuracy of the reference model and the ceiling on its anchors
    (``ceiling="population"``: the population ceiling, version 3 data)."""
    labeller = HorizonLabeller(horizon=horizon, history=2.0, negatives_per_positive=5,
                               movements="metadata", random_state=seed)
    X, y, groups = labeller.fit_resample(recordings)
    pred = cross_val_predict(_reference_model(), X, y, groups=groups,
                             cv=GroupKFold(n_splits=7))
    return balanced_accuracy_score(y, pred), bayes_ceiling(
        y, oracle_scores(labeller, ceiling=ceiling))[0]


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--couplings", type=float, nargs="+", default=[0.0, 0.5, 1.0])
    parser.add_argument("--horizons", type=float, nargs="+", default=[0.0, 0.25])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--version", type=int, choices=(2, 3), default=3,
                        help="simulator version (default 3, simulate_recordings' own: it "
                             "records the population ceiling; 2: the earlier simulator)")
    parser.add_argument("--model-horizons", type=float, nargs="*", default=[0.0],
                        help="horizons at which to fit the reference model (none: skip it)")
    add_out_argument(parser, "simulator_difficulty")
    args = parser.parse_args(argv)
    rows, cards = [], []
    warnings.filterwarnings("ignore", message=".*rounded to whole samples.*")
    for coupling in args.couplings:
        start = time.perf_counter()
        version = {} if args.version is None else {"version": args.version}
        recs = simulate_recordings(coupling=coupling, random_state=args.seed, **version)
        for horizon in args.horizons:
            card = difficulty_card(recs, horizon=horizon, random_state=args.seed)
            print(card, flush=True)
            row = {"coupling": f"{coupling:g}", "horizon, s": f"{horizon:g}",
                   "ceiling balanced accuracy": fmt(card.ceiling_balanced_accuracy),
                   "ceiling AUC": fmt(card.ceiling_auc),
                   **({} if card.population_ceiling_auc is None else {
                       "population ceiling balanced accuracy":
                           fmt(card.population_ceiling_balanced_accuracy),
                       "population ceiling AUC": fmt(card.population_ceiling_auc)}),
                   **{f"{cue} AUC": fmt(auc) for cue, auc in card.cue_auc.items()},
                   "reference model": "", "reference share of ceiling": ""}
            cards.append({"coupling": coupling, "horizon": horizon,
                          "n_positives": card.n_positives, "n_negatives": card.n_negatives,
                          "chance_interval_ba": card.chance_interval_ba,
                          "chance_interval_auc": card.chance_interval_auc,
                          "cue_direction": card.cue_direction})
            if horizon in args.model_horizons:
                # the share is read against the population ceiling where there is one
                which = "oracle" if card.population_ceiling_auc is None else "population"
                score, ceiling = _reference_score(recs, horizon, args.seed, which)
                # A share of a ceiling at chance is meaningless (negative control).
                share = (f"{(score - 0.5) / (ceiling - 0.5):.2f}"
                         if ceiling > 0.5 + card.chance_interval_ba else "n/a (ceiling at chance)")
                print(f"reference model (summary logistic ensemble, grouped 7-fold CV, 5 "
                      f"negatives per positive): balanced accuracy {score:.3f}, "
                      + ("" if which == "oracle" else "population ")
                      + f"ceiling on the same anchors {ceiling:.3f}, share of the ceiling "
                      f"{share}",
                      flush=True)
                row["reference model"] = fmt(score)
                row["reference share of ceiling"] = share if "n/a" not in share else "n/a"
            rows.append(row)
            print(flush=True)
        print(f"(coupling {coupling:g}: {time.perf_counter() - start:.0f} s)\n", flush=True)
    write_results(args.out, rows,
                  notes=(f"difficulty_card(simulate_recordings(coupling, random_state="
                         f"{args.seed}), horizon): true onsets, 2 s histories, 20 negatives "
                         "per positive; cue AUCs two-sided; reference model: 5 balanced "
                         "logistic regressions on 1-s window summaries, 7 folds by surgeon"),
                  seed=args.seed, cards=cards,
                  **({} if args.version is None else {"version": args.version}))


if __name__ == "__main__":
    main()
