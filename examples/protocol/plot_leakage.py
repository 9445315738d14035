"""
What the paper's protocol leaks, measured
=========================================

Two steps of the paper's protocol can let information from *after* a window's end
into the window, or from the test set into training:

1. **Processing whole recordings.** The paper differentiated and zero-phase filtered
   each recording as a whole, then cut windows. A zero-phase filter runs backwards in
   time and central differences use the next sample, so the start of a camera
   movement (which shifts the camera-frame instrument positions) can reach the last
   samples of the window just before it. skcam processes each window on its own
   (:class:`~skcam.preprocessing.KinematicFilter` in the pipeline), which uses no
   sample after the window's end.
2. **Random window-level splits.** The paper drew its test windows at random from
   every recording, so every surgeon is in both the training and the test set. skcam's
   default holds out whole surgeons.

Both are measured here on simulated data, with a classical model (an ensemble of
logistic regressions on window summary features) so that it runs in seconds.
"""

# %%
# The leak, crossed, on a negative control
# ----------------------------------------
# With ``coupling=0`` the simulated camera timing is independent of the kinematics: no
# honest model can beat 0.5, so any score above it is leaked. The study's ``leak``
# experiment crosses the four factors the leak could come from: how the camera starts
# (``abrupt``: constant speed from the first sample; ``smooth``: minimum jerk), how the
# onsets are known (``exact``: the simulator's true movements, as a camera-pedal signal
# would give them; ``detected``: found on the camera trajectory by the labeller), the
# velocity's differences (central or backward) and the filtering (zero-phase over the
# whole recording as the paper, zero-phase inside each window as skcam, or causal over
# the whole recording). Here one seed at horizon 0; the study runs 3 seeds, horizons 0
# and 0.25 s and the default coupling too (``skcam study --experiments leak``).
import tempfile

import numpy as np
import pandas as pd
from sklearn.linear_model import LogisticRegression
from sklearn.model_selection import GroupKFold, cross_validate
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import StandardScaler

from skcam import (
    PAPER_SCORING,
    BalancedEnsembleClassifier,
    HorizonLabeller,
    KinematicFilter,
    Windower,
    simulate_recordings,
)
from skcam.baselines import WindowFeatures
from skcam.model_selection import PaperSplit, balanced_subset
from skcam.study import PRESETS, run_study, whole_recording_windows

config = PRESETS["standard"].replace(options={"leak": {
    "seeds": (0,), "couplings": (0.0,), "horizons": (0.0,)}})
with tempfile.TemporaryDirectory() as out:
    run_study(config=config, experiments=["leak"], out_dir=out, verbose=0)
    runs = pd.read_csv(f"{out}/runs.csv")
table = runs.pivot_table(index=["camera_start", "onsets"],
                         columns=["filtering", "derivative"], values="accuracy")
print(table.round(2).to_string())

# %%
# The rows with abrupt camera starts and exact onsets are where whole-recording
# processing scores above chance; per-window filtering stays at chance everywhere.
# The 3-seed table with both couplings and horizons is on :ref:`protocol`.
#
# Where the leak is
# -----------------
# The worst case again (abrupt starts, exact onsets), filtered as the paper did.
recordings = simulate_recordings(coupling=0.0, camera_start="abrupt", random_state=0)
labeller = HorizonLabeller(history=2.0, negatives_per_positive=5, movements="metadata",
                           random_state=0)
X, y, groups = labeller.fit_resample(recordings)
# The same anchors, filtered the paper's way: over each whole recording.
X_paper = whole_recording_windows(recordings, labeller)


def classifier():
    return BalancedEnsembleClassifier(
        make_pipeline(StandardScaler(), LogisticRegression(max_iter=1000)),
        n_estimators=5, random_state=0)


def grouped_balanced_folds(y, groups):
    return [(train, test[balanced_subset(y[test], random_state=0)])
            for train, test in GroupKFold(n_splits=3).split(y, y, groups)]


per_window = make_pipeline(KinematicFilter(), Windower(duration=1.0), WindowFeatures(),
                           classifier())

# %%
# At a camera movement, the instruments' camera-frame positions move opposite to the
# camera. Project each positive window's instrument velocity onto that direction (the
# direction of the movement that follows the window, known only because this is a
# diagnostic) and average over the positives: filtered inside each window, the
# projection stays at zero up to the anchor, as it must under the negative control;
# filtered over the whole recording, it rises in the last ~0.1 s. That is the camera
# movement that has not happened yet, smeared backwards by the zero-phase filter.
# (The slow drift further back is the same in both: the camera re-centres the view
# where the instruments went, which says where it will move, not when.)
import matplotlib.pyplot as plt

kf = KinematicFilter().fit(X)
features = {"filter each window (skcam)": kf.transform(X),
            "filter whole recording (paper)": X_paper}
names = list(kf.get_feature_names_out())
vel = [[names.index(f"psm{a}_vel_{c}") for c in "xyz"] for a in (1, 2)]
by_name = {rec.name: rec for rec in recordings}
pos = np.flatnonzero(y == 1)
direction = np.empty((pos.size, 3))
for k, i in enumerate(pos):  # camera displacement over the first 0.2 s of the movement
    rec, onset = by_name[labeller.anchors_.recording[i]], labeller.anchors_.anchor_index[i]
    step = rec.camera[min(onset + 10, rec.n_samples - 1)] - rec.camera[onset]
    direction[k] = -step / np.linalg.norm(step)
n_show = 25
t = (np.arange(n_show) - n_show + 1) / labeller.fs_
fig, ax = plt.subplots(figsize=(6.5, 3.4))
for (title, F), colour in zip(features.items(), ("tab:blue", "tab:orange"), strict=True):
    v = np.stack([F[pos][:, -n_show:, idx] for idx in vel]).mean(axis=0)  # (n, t, 3)
    along = np.einsum("ntc,nc->nt", v, direction) * 1000  # mm/s
    mean, se = along.mean(axis=0), along.std(axis=0) / np.sqrt(len(along))
    ax.plot(t, mean, color=colour, label=title)
    ax.fill_between(t, mean - 1.96 * se, mean + 1.96 * se, color=colour, alpha=0.2)
ax.axhline(0, color="0.3", lw=0.8)
ax.set(xlabel="time before the anchor (= movement onset) [s]",
       ylabel="instrument velocity along\nthe coming movement [mm/s]",
       title="Positives of the negative control, mean and 95 % band")
ax.legend(fontsize=8, loc="upper left")
fig.tight_layout()

# %%
# How much the paper's processing leaked on its real data depends on how its camera
# movements started and on how exactly its onsets sit on them. The paper found its
# onsets on the camera arm's trajectory (METHODS: "we used the camera arm's endpoint
# Cartesian position to identify the timestamps in which the camera moved"), i.e.
# detected onsets; how abruptly its camera started is not reported.
#
# Random splits: every surgeon on both sides
# ------------------------------------------
# Now with the default simulator (camera timing linked to the kinematics, differently
# for each surgeon) and per-window filtering. :class:`~skcam.model_selection.PaperSplit`
# reproduces the paper's split: per recording, 15 % of its positives and as many
# negatives form a balanced test set. Grouped folds hold out whole surgeons.
# Three grouped folds train on two thirds of the surgeons, the paper's split on 85 % of
# every recording, so each training set is sub-sampled to the smallest class counts of
# both schemes: the comparison is then at matched training sizes.
recordings = simulate_recordings(random_state=0)
labeller = HorizonLabeller(history=2.0, negatives_per_positive=5, random_state=0)
X, y, groups = labeller.fit_resample(recordings)
splits = {
    "grouped by surgeon\n(skcam)": grouped_balanced_folds(y, groups),
    "random per recording\n(paper)": list(PaperSplit(n_splits=3, random_state=0)
                                          .split(X, y, labeller.anchors_.recording)),
}
n_pos = min(int(y[tr].sum()) for folds in splits.values() for tr, _ in folds)
n_neg = min(int((y[tr] == 0).sum()) for folds in splits.values() for tr, _ in folds)
rng = np.random.default_rng(0)


def matched(train):
    return np.sort(np.concatenate([rng.choice(train[y[train] == 1], n_pos, replace=False),
                                   rng.choice(train[y[train] == 0], n_neg, replace=False)]))


split_results = {name: cross_validate(per_window, X, y, scoring=PAPER_SCORING,
                                      cv=[(matched(tr), te) for tr, te in folds])
                 for name, folds in splits.items()}
print(f"training sets: {n_pos} positives and {n_neg} negatives each")
for name, r in split_results.items():
    print(f"{name.splitlines()[0]:<24} accuracy {r['test_accuracy'].mean():.2f} ± "
          f"{r['test_accuracy'].std():.2f}")

# %%
# Compare the two: a model that has seen a surgeon's other windows knows that
# surgeon's style, which it will not know for a new surgeon; whether that shows beyond
# the spread over folds is what the matched comparison measures.
fig, ax = plt.subplots(figsize=(4.5, 3.2))
names = list(split_results)
means = [split_results[n]["test_accuracy"].mean() for n in names]
sds = [split_results[n]["test_accuracy"].std() for n in names]
ax.bar(names, means, yerr=sds, capsize=4, color=["tab:blue", "tab:orange"])
ax.axhline(0.5, color="0.3", ls="--", lw=0.8, label="chance (0.5)")
ax.set(title="default data, matched training sizes", ylim=(0.3, 1.0),
       ylabel="balanced accuracy\n(mean ± sd over 3 folds)")
ax.tick_params(axis="x", labelsize=8)
ax.legend(fontsize=8, loc="lower right")
fig.tight_layout()
