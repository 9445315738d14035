"""
Online prediction: the probability trace of a held-out recording
================================================================

A controller would run the model continuously: at every moment, the window that ends
*now* goes through the pipeline and the ensemble says whether the camera is about to
move. This example trains on five surgeons, then streams a recording of a held-out surgeon
through :class:`~skcam.online.StreamingPredictor`, 10 predictions a second, plots
the ensemble's output over time with the camera movements shaded, its event-level
operating curve, and the alarms of a policy fitted on the other held-out surgeon.

Online, nothing after "now" exists, so the filter must be causal:
``KinematicFilter(mode="causal")`` filters forward only, inside each window.
"""

# %%
# Train on five surgeons
# ----------------------
import matplotlib.pyplot as plt
import numpy as np
from sklearn.pipeline import make_pipeline

from skcam import (
    BalancedEnsembleClassifier,
    HorizonLabeller,
    KinematicFilter,
    LSTMClassifier,
    Windower,
    ZScore,
    simulate_recordings,
)

recordings = simulate_recordings(random_state=0)
held_out = {"E3", "N4"}
train_recordings = [r for r in recordings if r.surgeon not in held_out]
labeller = HorizonLabeller(horizon=0.0, history=2.0, negatives_per_positive=10,
                           random_state=0)
X, y, _ = labeller.fit_resample(train_recordings)
pipe = make_pipeline(
    KinematicFilter(mode="causal"), Windower(duration=1.0), ZScore(),
    BalancedEnsembleClassifier(
        LSTMClassifier(hidden_sizes=(32,), lr=1e-2, max_epochs=20, early_stopping=False,
                       n_threads=1),
        n_estimators=5, voting="soft", random_state=0),
).fit(X, y)
print(f"trained on {len(train_recordings)} recordings, {y.sum()} positives")

# %%
# Stream a recording of a held-out surgeon
# ----------------------------------------
# :class:`~skcam.online.StreamingPredictor` keeps the last 2 s of raw samples and,
# every ``hop`` samples, runs the pipeline on the history that ends *now*. Its output
# equals the pipeline's offline prediction on the same history.
# :meth:`~skcam.online.StreamingPredictor.predict_recording` streams a whole
# recording in batches; :meth:`~skcam.online.StreamingPredictor.update` takes samples
# as they arrive.
from skcam.online import StreamingPredictor

stream = StreamingPredictor(pipe, hop=5, backend="torch")  # a prediction every 0.1 s
rec = next(r for r in recordings if r.surgeon == "E3" and r.task.startswith("simulated"))
trace = stream.predict_recording(rec)
print(f"{trace.proba.size} predictions over {rec.duration:.0f} s of {rec.name}")

raw = rec.raw_channels()
live = [stream.update(raw[k:k + 7]) for k in range(0, 700, 7)]  # 7 samples at a time
live_proba = np.concatenate([out.proba for out in live])
print("sample by sample == whole recording:",
      np.allclose(live_proba, trace.proba[:live_proba.size], atol=1e-5))

# %%
# The trace
# ---------
# Grey: camera movements (detected on the camera trajectory, as the labeller does).
# The model is trained to say "a movement begins right after this window": the
# probability should rise at the left edge of each grey band, and stay low elsewhere.
from skcam.metrics import plot_probability_trace

movements = HorizonLabeller().fit([rec]).movements_[rec.name] / rec.fs  # seconds
shown = (trace.time >= 120) & (trace.time < 240)
fig, (ax_p, ax_cam) = plt.subplots(2, 1, sharex=True, figsize=(9, 4.4),
                                   height_ratios=(2, 1))
plot_probability_trace(trace.time[shown], trace.proba[shown],
                       movements[(movements[:, 0] >= 120) & (movements[:, 0] < 240)],
                       threshold=0.5, ax=ax_p)
ax_p.set(xlabel="", ylabel="P(camera moves next)",
         title=f"{rec.name}: ensemble output every 0.1 s (held-out surgeon)")
t_cam = np.arange(int(120 * rec.fs), int(240 * rec.fs))
ax_cam.plot(t_cam / rec.fs, rec.camera[t_cam, 0] * 100, color="k", lw=1)
ax_cam.set(xlabel="time [s]", ylabel="camera x [cm]")
fig.tight_layout()

# %%
# The operating curve
# -------------------
# A controller acts on *alarms*, so the trace is judged per camera movement: was each
# onset anticipated with a lead time in [0.25, 1.0] s, and how many alarms per minute of
# non-moving time came when no movement followed? Sweeping the threshold gives the
# operating curve (:func:`~skcam.metrics.event_curve`), read at 1 false alarm per
# minute (:func:`~skcam.metrics.recall_at`) and against alarms raised at random.
from skcam.metrics import event_curve, plot_event_curve, random_alarm_recall, recall_at

rules = dict(refractory=2.0, movement_refractory=1.0)
curve = event_curve([(trace.time, trace.proba, movements)], lead_window=(0.25, 1.0),
                    **rules)
print(f"anticipated at 1 false alarm/min: {recall_at(curve, 1.0):.0%} "
      f"(random alarms: {random_alarm_recall(1.0):.1%}); area up to 2/min {curve.area:.2f}")
ax = plot_event_curve({"window ensemble": curve})
ax.set_title(f"{rec.name}: movements anticipated vs false alarms")
ax.figure.tight_layout()

# %%
# A fitted alarm policy, calibrated probabilities
# -----------------------------------------------
# The threshold a controller uses is chosen on *validation* recordings, not on the
# recording it is judged on: :class:`~skcam.online.AlarmPolicy` fits it to 1 false alarm
# per minute on a recording of the other held-out surgeon, and
# :class:`~skcam.online.BaseRateCalibrator` maps the ensemble's balanced-prior
# probability to the stream's base rate. Both go into the predictor, which then emits
# calibrated probabilities (``calibrated``, beside the pipeline's ``proba``) and alarms.
from skcam.online import AlarmPolicy, BaseRateCalibrator

val_rec = next(r for r in recordings if r.surgeon == "N4" and r.task.startswith("simulated"))
val_moves = HorizonLabeller().fit([val_rec]).movements_[val_rec.name] / val_rec.fs
val_trace = stream.predict_recording(val_rec, movements=val_moves)
calibration = BaseRateCalibrator().fit_traces([val_trace], horizon=1.0)
val_trace.calibrated = calibration.transform(val_trace.proba)  # what alarms act on
policy = AlarmPolicy(target_rate=1.0, **rules).fit([val_trace])
live = StreamingPredictor(pipe, hop=5, backend="torch", calibration=calibration,
                          policy=policy)
scored = live.predict_recording(rec, movements=movements)
achieved = policy.score([scored])
print(f"policy (threshold {policy.threshold_:.3f} on the calibrated probability): "
      f"{achieved.detection_rate:.0%} anticipated, {achieved.false_alarms_per_minute:.1f} "
      f"false alarms/min on {rec.name}; mean probability {scored.calibrated.mean():.3f}")

fig, ax = plt.subplots(figsize=(9, 2.8))
plot_probability_trace(scored.time[shown], scored.calibrated[shown],
                       movements[(movements[:, 0] >= 120) & (movements[:, 0] < 240)],
                       threshold=policy.threshold_, alarms=scored.time[shown][scored.alarm[shown]],
                       ax=ax)
ax.set(ylabel="P(movement within 1 s)", title="Calibrated trace and the policy's alarms")
ax.set_ylim(-0.02, max(0.3, float(scored.calibrated[shown].max()) * 1.1))
fig.tight_layout()

# %%
# Window-level accuracy does not say how useful this trace is to a controller: moments
# away from a camera movement vastly outnumber the moments right before one (about 10³
# to 1 in the paper's data), so the false-alarm rate, not balanced accuracy, decides
# whether a camera can act on the signal. ``benchmarks/bench_online.py`` puts this model
# on one curve with the Bayes ceiling, the reactive working-point rule and a
# streaming-native network.
