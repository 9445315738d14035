"""
Quickstart: from recordings to camera-movement predictions
==========================================================

This is the whole skcam workflow on the built-in simulated data set: label the
recordings, hold out surgeons, fit the paper's pipeline (filter, window, z-score,
balanced LSTM ensemble) and score it as the paper does, on a balanced test set.

It is the code of the :ref:`quickstart` page, with pictures. To keep the build fast,
the ensemble has 5 small members instead of the paper's 15 large ones.
"""

# %%
# Simulate the data set
# ---------------------
# The default data set mirrors the paper's: 7 surgeons (3 experts, 4 novices), each
# performing 2 tasks, 10 minutes at 50 Hz, 3 instrument arms. Instrument positions are
# in the camera frame; the camera arm's endpoint trajectory is recorded too.
from skcam import simulate_recordings

recordings = simulate_recordings(random_state=0)
print(len(recordings), "recordings;", recordings[0])

# %%
# Label: one sample per anchor
# ----------------------------
# :class:`~skcam.labelling.HorizonLabeller` detects the camera movements and turns the
# recordings into samples. A sample is an *anchor*, a moment at which a window ends:
# positive when a camera movement begins ``horizon`` seconds later (0: right after the
# window), negative otherwise. ``X`` holds the raw ``history`` seconds before each
# anchor; the pipeline crops them later.
from skcam import HorizonLabeller

labeller = HorizonLabeller(horizon=0.0, history=2.0, negatives_per_positive=10,
                           random_state=0)
X, y, groups = labeller.fit_resample(recordings)
print("X:", X.shape, " positives:", y.sum(), " negatives:", (y == 0).sum())
print("channels:", labeller.channel_names_[:4], "...")

# %%
# What distinguishes the two classes? Not the instruments' speed: as the paper saw on
# its real data ("the instruments were not idle before camera movements"), simulator v2
# has no preparatory slowdown, and the two speed profiles below overlap. What predicts a
# movement is where the instruments are in the view (see ``CameraGeometry`` and the
# simulator's difficulty card), which is why the task needs a classifier.
import matplotlib.pyplot as plt
import numpy as np

fs = labeller.fs_
speed = np.linalg.norm(np.diff(X.reshape(len(X), X.shape[1], -1, 4)[..., :3], axis=1),
                       axis=-1)[..., :2].mean(axis=-1) * fs * 1000  # mm/s, arms 1-2
t = (np.arange(speed.shape[1]) - speed.shape[1]) / fs
fig, ax = plt.subplots(figsize=(6, 3.2))
for label, colour, name in ((0, "0.3", "not before camera movement"),
                            (1, "tab:red", "before camera movement")):
    m = speed[y == label]
    ax.plot(t, np.median(m, axis=0), color=colour, label=f"{name} (median)")
    ax.fill_between(t, *np.percentile(m, [25, 75], axis=0), color=colour, alpha=0.15)
ax.set(xlabel="time before the anchor [s]", ylabel="tool-tip speed [mm/s]",
       title="Instrument speed in the 2 s before each anchor")
ax.legend(loc="upper left", fontsize=8)
fig.tight_layout()

# %%
# Hold out surgeons
# -----------------
# Windows overlap and each surgeon has a style, so a random window-level split is
# optimistic. Here two surgeons are held out entirely: the score says how the model
# does for a surgeon it has never seen.
from sklearn.model_selection import GroupShuffleSplit

train, test = next(GroupShuffleSplit(n_splits=1, test_size=2, random_state=0)
                   .split(X, y, groups))
print("held-out surgeons:", sorted(set(groups[test])))

# %%
# The pipeline
# ------------
# :class:`~skcam.preprocessing.KinematicFilter` differentiates position into velocity
# and low-passes both (the paper's 2nd-order Butterworth, 5 Hz and 8 Hz), inside each
# history, so nothing after the anchor can reach the window.
# :class:`~skcam.preprocessing.Windower` keeps the last second (the paper's choice),
# :class:`~skcam.preprocessing.ZScore` standardises each of the 21 features, and
# :class:`~skcam.ensemble.BalancedEnsembleClassifier` trains each member on all
# positives and its own equal-sized subset of negatives, then takes a majority vote.
from sklearn.pipeline import make_pipeline

from skcam import BalancedEnsembleClassifier, KinematicFilter, LSTMClassifier, Windower, ZScore

lstm = LSTMClassifier(hidden_sizes=(32,), lr=1e-2, max_epochs=20, early_stopping=False,
                      n_threads=1)
pipe = make_pipeline(
    KinematicFilter(fs=fs),
    Windower(duration=1.0, fs=fs),
    ZScore(),
    BalancedEnsembleClassifier(lstm, n_estimators=5, random_state=0),
)
pipe.fit(X[train], y[train])

# %%
# Score it as the paper does
# --------------------------
# The paper reports accuracy, TPR and TNR on a *balanced* test set (as many
# negatives as positives, drawn at random), and the confusion matrix in window counts.
from sklearn.metrics import accuracy_score

from skcam import confusion_table, format_confusion_table, true_negative_rate, true_positive_rate
from skcam.model_selection import balanced_subset

balanced = test[balanced_subset(y[test], random_state=0)]
y_true, y_pred = y[balanced], pipe.predict(X[balanced])
print(f"accuracy {accuracy_score(y_true, y_pred):.2f}  "
      f"TPR {true_positive_rate(y_true, y_pred):.2f}  "
      f"TNR {true_negative_rate(y_true, y_pred):.2f}  ({y_true.size} windows)")
print(format_confusion_table(confusion_table(y_true, y_pred), decimals=0))

# %%
# The paper's final ensemble (15 members of 1100 + 300 LSTM units, on its own data)
# scored 0.72 ± 0.02 accuracy, TPR 0.74 ± 0.02 and TNR 0.70 ± 0.04. The simulated
# data are not the paper's, so the comparison only says the task is about as hard.
from sklearn.metrics import ConfusionMatrixDisplay

from skcam.metrics import CLASS_NAMES

disp = ConfusionMatrixDisplay(confusion_table(y_true, y_pred),
                              display_labels=["not before", "before"])
disp.plot(cmap="Blues", colorbar=False)
disp.ax_.set(xlabel="predicted class", ylabel="true class",
             title="Balanced test set of the held-out surgeons")
disp.figure_.set_size_inches(4.2, 3.6)
disp.figure_.tight_layout()
print("classes:", CLASS_NAMES)
