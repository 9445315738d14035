"""
Model comparison: every named model beside the Bayes ceiling
============================================================

:func:`skcam.make_camera_pipeline` builds each of the package's named models from the
labeller's raw histories. Here three fast ones are compared on the same anchors and
folds grouped by surgeon, beside the best any model can do on these anchors: the
**Bayes ceiling**, the balanced accuracy of the simulator's own probability that a
camera movement begins (:func:`skcam.labelling.oracle_scores`). On data where the
camera timing is independent of the kinematics (``coupling=0``) every model should be
at chance.

The data set is small so that the example runs in seconds;
``benchmarks/compare_models.py`` runs the full comparison (all models, the default
data set, leave-one-surgeon-out) whose figures the user guide reports.
"""

# %%
import matplotlib.pyplot as plt
import numpy as np
from sklearn.metrics import balanced_accuracy_score
from sklearn.model_selection import GroupKFold

from skcam import make_camera_pipeline
from skcam.datasets import simulate_recordings
from skcam.labelling import HorizonLabeller, bayes_ceiling, oracle_scores

# dwell-logreg reads how long the work has stayed off-centre (DwellFeatures) in 2-s
# windows, so the histories are 2 s long; the other two keep their 1-s windows.
MODELS = ["geometry-logreg", "features-logreg", "dwell-logreg"]


def compare(coupling):
    recs = simulate_recordings(n_experts=2, n_novices=2, duration=300.0, coupling=coupling,
                               random_state=0)
    labeller = HorizonLabeller(history=2.0, negatives_per_positive=5, movements="metadata",
                               random_state=0)
    X, y, groups = labeller.fit_resample(recs)
    oracle = oracle_scores(labeller)
    scores = {name: [] for name in ["Bayes ceiling", *MODELS]}
    for train, test in GroupKFold(n_splits=4).split(X, y, groups):
        scores["Bayes ceiling"].append(bayes_ceiling(y[test], oracle[test], base_rate=y.mean())[0])
        for name in MODELS:
            pipe = make_camera_pipeline(name, random_state=0).fit(X[train], y[train])
            scores[name].append(balanced_accuracy_score(y[test], pipe.predict(X[test])))
    return {name: np.array(s) for name, s in scores.items()}


results = {coupling: compare(coupling) for coupling in (1.0, 0.0)}
for coupling, scores in results.items():
    print(f"coupling {coupling}:")
    for name, s in scores.items():
        print(f"  {name:16s} balanced accuracy {s.mean():.3f} +- {s.std(ddof=1):.3f}")

# %%
# Balanced accuracy per model, mean and sd over the 4 surgeon folds
fig, ax = plt.subplots(figsize=(6, 3))
names = list(results[1.0])
for offset, (coupling, scores) in zip((-0.2, 0.2), results.items(), strict=True):
    ax.bar(np.arange(len(names)) + offset, [scores[n].mean() for n in names], width=0.4,
           yerr=[scores[n].std(ddof=1) for n in names], label=f"coupling {coupling:g}")
ax.axhline(0.5, color="grey", lw=1, ls="--")
ax.set_xticks(np.arange(len(names)), names)
ax.set_ylabel("balanced accuracy")
ax.set_ylim(0.3, 1.0)
ax.legend()
fig.tight_layout()
