"""
The built-in simulator and the paper's data-preparation figure
==============================================================

The paper's data are proprietary and no camera-timing data set can be downloaded, so
skcam ships a simulator of da Vinci training recordings. Every parameter is grounded
in a published figure (see :func:`~skcam.datasets.simulate_recordings`), and
:func:`~skcam.labelling.describe_recordings` measures those figures on any recordings,
simulated or real.

This example redraws the paper's Fig. "Data Preparation" on a simulated recording:
(a) the camera position on one axis, camera movements shaded and labelled with their
cause; (b) one instrument coordinate in the camera frame, with the windows that end
right before a camera movement in red and some of the others in black; (c) one sample
as the network sees it, 21 features by N time steps. It then shows the simulator's
ground truth — the true probability that a movement begins at each sample — and the
difficulty card: the Bayes ceiling beside single-cue AUCs.
"""

# %%
# One recording, its camera movements and its windows
# ---------------------------------------------------
import matplotlib.pyplot as plt
import numpy as np

from skcam import HorizonLabeller, simulate_recordings

recordings = simulate_recordings(random_state=0)
rec = recordings[1]  # an expert, simulated cuff closure
labeller = HorizonLabeller(horizon=0.0, history=1.0, negatives_per_positive=3,
                           random_state=0)
X, y, groups = labeller.fit_resample([rec])
movements = labeller.movements_[rec.name]
print(rec)
print(f"{len(movements)} camera movements detected "
      f"({len(rec.metadata['true_onsets'])} simulated), {y.sum()} usable positives")

# %%
t = np.arange(rec.n_samples) / rec.fs
start, stop = 60.0, 150.0  # seconds shown
shown = (t >= start) & (t < stop)
fig, (ax_cam, ax_psm) = plt.subplots(2, 1, sharex=True, figsize=(8, 4.6))
ax_cam.plot(t[shown], rec.camera[shown, 0] * 100, color="k", lw=1)
ax_psm.plot(t[shown], rec.position[shown, 0, 0] * 100, color="0.55", lw=0.8)
for onset, end in movements:
    if start <= onset / rec.fs < stop:
        for ax in (ax_cam, ax_psm):
            ax.axvspan(onset / rec.fs, end / rec.fs, color="0.85", lw=0)
true_onsets = rec.metadata["true_onsets"]
for onset, cause in zip(true_onsets, rec.metadata["movement_causes"], strict=True):
    if start <= onset / rec.fs < stop:
        ax_cam.annotate(cause, (onset / rec.fs, 1.0), xycoords=("data", "axes fraction"),
                        fontsize=6, rotation=90, va="top", ha="right")
n_win = labeller.n_history_
for anchor, label in zip(labeller.anchors_.anchor_index, y, strict=True):
    if start <= (anchor - n_win) / rec.fs and anchor / rec.fs < stop:
        seg = slice(anchor - n_win, anchor)
        ax_psm.plot(t[seg], rec.position[seg, 0, 0] * 100,
                    color="tab:red" if label else "k", lw=1.8)
ax_cam.set(ylabel="camera x [cm]", title="(a) camera position, movements shaded")
ax_psm.set(xlabel="time [s]", ylabel="PSM1 x [cm]\n(camera frame)",
           title="(b) instrument position: red = before camera movement, "
                 "black = not before")
fig.tight_layout()

# %%
# Note how the instrument's camera-frame position jumps during each camera movement:
# the instruments are held still while the camera moves, but their coordinates are
# relative to the camera. No window overlaps a movement: the labeller drops anchors
# whose history touches one.
#
# One sample, as the network sees it
# ----------------------------------
# After :class:`~skcam.preprocessing.KinematicFilter` and
# :class:`~skcam.preprocessing.ZScore`, a sample is 21 features (position, velocity
# and gripper angle of 3 arms) by N time steps; here N = 50 (1 s).
from sklearn.pipeline import make_pipeline

from skcam import KinematicFilter, ZScore

prep = make_pipeline(KinematicFilter(fs=rec.fs), ZScore()).fit(X)
sample = prep.transform(X[np.flatnonzero(y == 1)[:1]])[0]
names = prep[0].get_feature_names_out()
fig, ax = plt.subplots(figsize=(7, 4.2))
im = ax.imshow(sample.T, aspect="auto", cmap="RdBu_r", vmin=-3, vmax=3,
               extent=(-1.0, 0.0, len(names) - 0.5, -0.5))
ax.set_yticks(range(len(names)), names, fontsize=7)
ax.set(xlabel="time before the anchor [s]",
       title="(c) one 'before camera movement' sample, z-scored")
fig.colorbar(im, ax=ax, label="z-score")
fig.tight_layout()

# %%
# The simulator against the published figures
# --------------------------------------------
# :func:`~skcam.labelling.describe_recordings` measures the figures the simulator is
# grounded on; :data:`~skcam.labelling.PUBLISHED_FIGURES` holds the published values
# (JIGSAWS da Vinci kinematics for the instruments, the paper for the camera).
from skcam.labelling import PUBLISHED_FIGURES, describe_recordings

measured = describe_recordings(recordings)
per_10 = measured["camera_movements_per_10_min"]
tasks = ("uterine_horn_dissection", "simulated_cuff_closure")
simulated = dict(measured)
simulated["tip_speed_median_mm_s"] = (
    f"{measured['tip_speed_median_mm_s']:.1f} (experts "
    f"{measured['tip_speed_median_mm_s_expert']:.1f}, novices "
    f"{measured['tip_speed_median_mm_s_novice']:.1f})")
simulated["camera_movements_per_10_min"] = ", ".join(
    f"{level}s " + " / ".join(f"{per_10[(level, task)]:.0f}" for task in tasks)
    for level in ("expert", "novice"))
simulated["gripper_range_rad"] = "{:.2f} to {:.2f}".format(*measured["gripper_range_rad"])
print(f"{'figure':<32} {'simulated':<32} published")
for key, published in PUBLISHED_FIGURES.items():
    value = simulated[key]
    value = value if isinstance(value, str) else f"{value:.3g}"
    print(f"{key:<32} {value:<32} {published}")

# %%
# The ground truth: why and when the camera moves
# ------------------------------------------------
# The simulated surgeon moves the camera for named reasons (the *scenario*): re-centring
# a working point that stayed outside a central dead zone, a tool nearing the edge of
# the view, re-framing after a new sub-task began, and unprompted re-views. During the
# reaction delay before the camera starts, the instruments carry on unchanged — the
# paper saw no preparation. The simulator records the true probability that a movement
# begins at each sample; it rises before most movements, and its peaks are where any
# model should fire.
prob = rec.metadata["onset_probability"]
fig, ax = plt.subplots(figsize=(8, 2.4))
ax.plot(t[shown], prob[shown] * rec.fs, color="tab:blue", lw=0.8)
for onset in true_onsets:
    if start <= onset / rec.fs < stop:
        ax.axvline(onset / rec.fs, color="tab:red", lw=0.6, ls="--")
ax.set(xlabel="time [s]", ylabel="onset probability\nper second",
       title="true onset probability (dashed: camera movements begin)")
fig.tight_layout()

# %%
# The difficulty card
# -------------------
# Scoring every window by that probability gives the oracle, whose balanced accuracy
# and AUC are the Bayes ceiling: no model beats it in expectation. Beside it, the AUC of
# single interpretable cues shows that none gives the task away (compare the early/final
# speed ratio, the tell of skcam's first simulator: AUC 0.92).
from skcam.labelling import difficulty_card

print(difficulty_card(recordings, horizon=0.0))
