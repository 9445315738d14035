"""
Choosing by what matters online: a grid search at the event level
=================================================================

A camera controller is judged on the stream: how many movements it anticipates at a
false-alarm rate it can live with, not how it scores on balanced windows. The two can
rank candidates differently, so the event level should choose. scikit-learn calls a
scorer with a test fold's *windows*; :class:`~skcam.online.EventScorer` recognises
them as the labeller's anchors, streams the *recordings* they come from through the
fitted candidate (:class:`~skcam.online.StreamingPredictor`) and returns the recall at
a false-alarm rate. So the search is scikit-learn's own
:class:`~sklearn.model_selection.GridSearchCV`, with the window-level score beside it.

Leak-free by construction: the folds hold out whole surgeons (``GroupKFold`` on the
labeller's groups), and the scorer refuses a fold that holds only part of a surgeon's
anchors (a plain ``KFold`` is refused).
"""

# %%
# Data and windows
# ----------------
import matplotlib.pyplot as plt
import numpy as np
from sklearn.model_selection import GridSearchCV, GroupKFold

from skcam import HorizonLabeller, make_camera_pipeline, simulate_recordings
from skcam.online import EventScorer

recordings = simulate_recordings(n_experts=2, n_novices=2, duration=150.0, random_state=0)
labeller = HorizonLabeller(history=2.0, negatives_per_positive=5, random_state=0)
X, y, groups = labeller.fit_resample(recordings)
print(f"{len(recordings)} recordings of {len(set(groups))} surgeons: {y.sum()} positives, "
      f"{(y == 0).sum()} negatives")

# %%
# The search: window duration and regularisation, chosen by recall at 1 FA/min
# ----------------------------------------------------------------------------
# ``refit="event"`` refits the candidate with the best event-level score; the
# window-level balanced accuracy is computed on the same folds, for comparison.
pipe = make_camera_pipeline("features-logreg", random_state=0)
grid = {"window__duration": [0.5, 1.0, 2.0], "classifier__C": [0.01, 1.0]}
scoring = {"event": EventScorer(recordings, labeller, rate=1.0),
           "window": "balanced_accuracy"}
search = GridSearchCV(pipe, grid, scoring=scoring, refit="event",
                      cv=GroupKFold(n_splits=4)).fit(X, y, groups=groups)
print("chosen by the event level:", search.best_params_)
results = search.cv_results_
best_window = int(np.argmax(results["mean_test_window"]))
print("chosen by balanced accuracy:", results["params"][best_window])

# %%
# Both scores per candidate
# -------------------------
# Each point: the mean over the four held-out surgeons (bars: their standard
# deviation). The refitted ``search.best_estimator_`` is ready to stream.
durations = grid["window__duration"]
fig, axes = plt.subplots(1, 2, figsize=(8, 3), sharex=True)
for C in grid["classifier__C"]:
    rows = [i for i, p in enumerate(results["params"]) if p["classifier__C"] == C]
    for ax, metric in zip(axes, ("event", "window"), strict=True):
        ax.errorbar(durations, results[f"mean_test_{metric}"][rows],
                    results[f"std_test_{metric}"][rows], marker="o", capsize=3,
                    label=f"C = {C:g}")
axes[0].set(xlabel="window duration [s]", ylabel="recall @ 1 FA/min",
            title="event level (streamed)")
axes[1].set(xlabel="window duration [s]", ylabel="balanced accuracy",
            title="window level")
axes[0].legend(fontsize=8)
fig.tight_layout()
