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
accuracy and its share of the ceiling, ``(model - 0.5) / (ceiling - 0.5)``. About 3-4
minutes on 2 shared cores (``--model-horizons`` with no value: about 30 s).
"""

import argparse
import time
import warnings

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


def _reference_model():
    lr = make_pipeline(StandardScaler(), LogisticRegression(max_iter=1000))
    return make_pipeline(KinematicFilter(), Windower(duration=1.0), WindowFeatures(),
                         BalancedEnsembleClassifier(lr, n_estimators=5, random_state=0))


def _reference_score(recordings, horizon, seed):
    """Grouped-CV balanced accuracy of the reference model and the ceiling on its anchors."""
    labeller = HorizonLabeller(horizon=horizon, history=2.0, negatives_per_positive=5,
                               movements="metadata", random_state=seed)
    X, y, groups = labeller.fit_resample(recordings)
    pred = cross_val_predict(_reference_model(), X, y, groups=groups,
                             cv=GroupKFold(n_splits=7))
    return balanced_accuracy_score(y, pred), bayes_ceiling(y, oracle_scores(labeller))[0]


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--couplings", type=float, nargs="+", default=[0.0, 0.5, 1.0])
    parser.add_argument("--horizons", type=float, nargs="+", default=[0.0, 0.25])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--model-horizons", type=float, nargs="*", default=[0.0],
                        help="horizons at which to fit the reference model (none: skip it)")
    args = parser.parse_args(argv)
    warnings.filterwarnings("ignore", message=".*rounded to whole samples.*")
    for coupling in args.couplings:
        start = time.perf_counter()
        recs = simulate_recordings(coupling=coupling, random_state=args.seed)
        for horizon in args.horizons:
            card = difficulty_card(recs, horizon=horizon, random_state=args.seed)
            print(card, flush=True)
            if horizon in args.model_horizons:
                score, ceiling = _reference_score(recs, horizon, args.seed)
                # A share of a ceiling at chance is meaningless (negative control).
                share = (f"{(score - 0.5) / (ceiling - 0.5):.2f}"
                         if ceiling > 0.5 + card.chance_interval_ba else "n/a (ceiling at chance)")
                print(f"reference model (summary logistic ensemble, grouped 7-fold CV, 5 "
                      f"negatives per positive): balanced accuracy {score:.3f}, ceiling on "
                      f"the same anchors {ceiling:.3f}, share of the ceiling {share}",
                      flush=True)
            print(flush=True)
        print(f"(coupling {coupling:g}: {time.perf_counter() - start:.0f} s)\n", flush=True)


if __name__ == "__main__":
    main()
