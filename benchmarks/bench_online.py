"""Online camera-timing signal: the event-level table and the per-tick costs, in one run.

Run: ``nice -n 10 python benchmarks/bench_online.py --quick`` (about 5 minutes on the
shared 2-core machine) or without ``--quick`` (more epochs and members). ``--seeds 0 1
... 9`` repeats the event-level part on new data sets (new surgeons each) and pools
them; ``--models`` picks the learned models (e.g. ``--models dwell-hgb features-hgb``:
about 30 s per seed and coupling).

``--version 3`` simulates version 3 data, which also carry the population ceiling
(``event_ceiling(..., ceiling="population")``: alarms planned from the population's
intensity and delays, the surgeon's own traits unknown, scored on the true movements);
it is then a row beside the oracle's and every ratio to "the ceiling" is read against
it. Version 2 (the default) has the oracle's alone, and the output is unchanged.

Part 1, event level (simulator v2, the default data set: 7 surgeons x 2 tasks x 10 min;
4 surgeons train, 1 validates, 2 are held out, per data seed), for ``coupling=1`` and
the negative control ``coupling=0``: the fraction of camera movements anticipated with
a lead time in [0.25, 1.0] s at 0.5, 1 and 2 false alarms per minute of non-moving
time, all models on the same ticks (every 5 samples from the 2-s history on) and the
same alarm rules (refractory 2 s after an alarm, 1 s after a movement), pooled over
every seed's held-out recordings (one curve per model, one ceiling over the same
recordings), then per seed:

* the event-level ceiling: ``skcam.metrics.event_ceiling`` (the alarm plan that maximises
  expected recall minus cost x false alarms given the simulator's true decision intensity,
  reaction delays and movement history, over every alarm policy; the hull of its points):
  the share of movements predictable at all at each false-alarm rate;
* three traces from the ground truth, for reference: ``oracle_trace`` of the true
  per-sample onset probability (not a ceiling under these rules); the true decision
  intensity at the current sample ("intensity now": a causal model that knew the
  simulator's cues, the surgeon's parameters and rates exactly); the same without the
  part driven by the hidden start of a sub-task (``Reframe``, which no window shows:
  "visible cues now", from ``metadata["intensity_by_mechanism"]``); and three steps
  from that towards what a model must learn, on the simulator's own drives of the visible
  mechanisms (recentre, edge: the surgeon's true thresholds and dwell times, integrated
  from the last movement): the same sum with each mechanism's rate the median of the
  training recordings' ("cues, median rates": only the rates pooled); a logistic
  regression on the lagged log drives times each recording's true rates, fitted on the
  training surgeons' ticks with the event-aligned target ("drives, true rates LR": only
  the form changed); and the same on the drives alone ("drives, LR": the rates learnt
  across surgeons — the reach of a model that had found the cues' exact form);
* the reactive working-point rule (``TrackingRule``: instruments' midpoint leaves the
  view centre), streamed;
* the window ensemble (``BalancedEnsembleClassifier`` of small LSTMs, 2 s histories),
  ``make_camera_pipeline("features-hgb")`` (window statistics + geometry, 5 x gradient
  boosting) and the package's ``"best"``, ``"dwell-hgb"`` (dwell summaries, chosen on
  window-level comparisons before this benchmark existed), streamed with the policy;
* the streaming-native net (``StreamingLSTMClassifier``, trained on continuous
  sequences), streamed by ``StreamingPredictor`` in recurrent mode (one step per sample);
* random alarms at the same rate (``random_alarm_recall``), and random alarms whose rate
  in each recording is proportional to its movement rate, at the same pooled rate
  (``rate_matched_alarm_recall``: what knowing each recording's task and surgeon, and
  nothing of the timing, gets — the reference for the coupling-0 control, where the
  published movement rates still differ between tasks and expertise levels).

Columns "@r" (and "re-arm@1": the same rules, but a run above the threshold alarms
again every second; "hull@1": the upper concave hull of both rules' points, as the
ceiling's, so the comparison with the ceiling is on equal terms) read the held-out
operating curve (the best threshold on held-out data, as one reads a ROC curve);
"policy@1" is deployable: an ``AlarmPolicy`` fitted on each seed's
validation surgeon to 1 false alarm/min, with either rule, applied to the held-out ones
(recall and the false-alarm rate it actually gets, pooled). Calibration: the mean
streamed probability before and after ``BaseRateCalibrator`` against the held-out base
rate. With several seeds, the targets' ratios are also given per seed (mean and
standard error: each seed is an independent replication, new surgeons and new fits).

Part 2, per-tick cost on one core (torch and ONNX Runtime, one sample per call, 50 Hz):
the streaming-native net at the default size and the paper's size (1100/300), against
the window ensemble of the same width re-running its whole window at each tick (the
paper's ensemble: 15 x LSTM 1100/300 over 50 steps), with real-time factors (compute
time / 20 ms) and the ratio of per-tick costs.
"""

import argparse
import sys
import time
from pathlib import Path

import numpy as np
import torch
from sklearn.linear_model import LogisticRegression
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import StandardScaler

from skcam import camera_model_names, make_camera_pipeline
from skcam.baselines import TrackingRule
from skcam.datasets import simulate_recordings
from skcam.ensemble import BalancedEnsembleClassifier
from skcam.labelling import HorizonLabeller
from skcam.metrics import (
    event_ceiling,
    event_curve,
    hull_recall,
    onset_targets,
    oracle_trace,
    pool_event_scores,
    random_alarm_recall,
    rate_matched_alarm_recall,
    recall_at,
)
from skcam.nn import LSTMClassifier, LSTMNetwork, StreamingLSTMClassifier, make_step_sequences
from skcam.online import (
    AlarmPolicy,
    BaseRateCalibrator,
    StreamingPredictor,
    export_members_onnx,
    export_step_onnx,
    onnx_available,
    recording_traces,
    trace_targets,
)
from skcam.preprocessing import KinematicFilter, Windower, ZScore
from skcam.study import online_split

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import RESULTS, add_out_argument, fmt, write_results  # noqa: E402

#: The rows each part appends, written to the results files at the end of a run.
TABLES = {"events": [], "ticks": []}
FS = 50.0
HOP = 5
LEAD = (0.25, 1.0)
RULES = dict(refractory=2.0, movement_refractory=1.0)
# the same with re-arming: a probability that stays high warns again every second
REARM = dict(refractory=1.0, movement_refractory=1.0, rearm="refractory")
RATES = (0.5, 1.0, 2.0)


def movements_of(recs):
    return {r.name: np.asarray(r.metadata["camera_movements"]) for r in recs}


def on_ticks(trace, n_history):
    """A per-sample trace (anchor 1, 2, ...) reduced to the ticks n_history + HOP k."""
    keep = (trace.anchor_index >= n_history) & ((trace.anchor_index - n_history) % HOP == 0)
    return dict(time=trace.time[keep], proba=trace.proba[keep], movements=trace.movements)


def fit_window_ensemble(train, windows, args):
    member = LSTMClassifier(hidden_sizes=(32,), lr=1e-2, max_epochs=args.epochs,
                            early_stopping=False, n_threads=1, random_state=0)
    return make_pipeline(KinematicFilter(mode="causal"), Windower(duration=1.0), ZScore(),
                         BalancedEnsembleClassifier(member, n_estimators=args.members,
                                                    random_state=0)).fit(*windows)


def fit_streaming_net(train, windows, args):  # trained on sequences, not the windows
    Xs, ys, _ = make_step_sequences(train, horizon=1.0, length=500, burn_in=100, stride=300,
                                    movements=movements_of(train))
    net = StreamingLSTMClassifier(hidden_sizes=(64,), max_epochs=args.net_epochs,
                                  batch_size=16, lr=3e-3, n_threads=1, random_state=0)
    return net.fit(Xs, ys)


def fit_factory(name):
    def fit(train, windows, args):
        return make_camera_pipeline(name, fs=FS, random_state=0).fit(*windows)
    return fit


def fit_rule(train, windows, args):
    return make_pipeline(KinematicFilter(mode="causal"), Windower(duration=1.0),
                         TrackingRule()).fit(*windows)


def labelled(train):
    """``(X, y)``: the training surgeons' windows, one labelling for every window model."""
    labeller = HorizonLabeller(horizon=0.5, history=N_HISTORY / FS, negatives_per_positive=20,
                               movements="metadata", random_state=0)
    X, y, _ = labeller.fit_resample(train)
    return X, y


#: the learned online models (``--models``): the window models see 2-s histories (the
#: factory's window durations: 1 s, and 2 s for the dwell models) and are trained on the
#: labeller's windows 0.5 s before each onset (the middle of the lead window)
LEARNED = {
    "streaming net": fit_streaming_net,
    "window ensemble": fit_window_ensemble,
    "features-hgb": fit_factory("features-hgb"),
    "dwell-hgb": fit_factory("dwell-hgb"),
}
#: the package's "best" model, fixed by window-level comparisons before this benchmark
#: (so the target is read for it, not for the maximum over the models shown here)
BEST = "dwell-hgb"
assert repr(BEST) in camera_model_names()["best"], camera_model_names()["best"]
N_HISTORY = 100  # every window model sees 2-s histories: its first tick is sample 100


#: the mechanisms whose drives a window can show (Reframe's hidden sub-task start and the
#: unprompted re-views cannot be seen); the lags (samples) of the logistic references
VISIBLE, DRIVE_LAGS = ("recentre", "edge"), (0, 10, 20, 40)
WIDTH = LEAD[1] - LEAD[0]


def ticks_of(rec):
    return np.arange(N_HISTORY, rec.n_samples + 1, HOP)


def visible_drives(rec):
    """The simulator's own drives of the visible mechanisms, ``(n_samples, 2)``.

    Each mechanism's part of the intensity over its calibrated rate: the surgeon's true
    thresholds and dwell times, integrated from the last movement.
    """
    parts, rates = rec.metadata["intensity_by_mechanism"], rec.metadata["mechanism_rates"]
    return np.column_stack([parts[m] / rates[m] if rates.get(m, 0) > 0 else
                            np.zeros(rec.n_samples) for m in VISIBLE])


def lagged_log(values, rec):
    """``log(1e-3 + values)`` at the lags before each tick's last sample."""
    last = ticks_of(rec) - 1
    return np.log(1e-3 + np.column_stack([values[np.maximum(last - lag, 0)]
                                          for lag in DRIVE_LAGS]))


def rates_of(rec):
    return np.array([rec.metadata["mechanism_rates"].get(m, 0.0) for m in VISIBLE])


def lead_targets(rec):
    """Per tick: times, the event-aligned target (a movement begins 0.25-1 s ahead), the
    ticks that may carry it (not while the camera moves, not when the next onset is too
    near to anticipate) and the movements in seconds."""
    t = ticks_of(rec) / rec.fs
    moves = movements_of([rec])[rec.name] / rec.fs
    target, valid = onset_targets(t, moves, horizon=LEAD[1])
    late, _ = onset_targets(t, moves, horizon=LEAD[0] - 1e-6)
    return t, target, valid & (late == 0), moves


def fit_tick_logistic(train, features):
    """Logistic regression on ``features(rec)`` at the training recordings' ticks."""
    X, y = [], []
    for rec in train:
        _, target, keep, _ = lead_targets(rec)
        X.append(features(rec)[keep])
        y.append(target[keep])
    return make_pipeline(StandardScaler(), LogisticRegression(max_iter=2000)).fit(
        np.concatenate(X), np.concatenate(y))


class DriveReference:
    """A reference on the simulator's visible drives (not a model: it reads the truth).

    ``form="additive"``: ``sum_m r_m phi_m`` as the simulator adds them, with the rates
    ``r_m`` the median of the training recordings' (rates pooled across surgeons);
    ``form="logistic"``: a logistic regression on the lagged log drives, fitted on the
    training surgeons' ticks with the event-aligned target (a movement begins 0.25-1 s
    ahead), on ``phi_m`` (rates learnt across surgeons) or on ``r_m phi_m`` with each
    recording's true rates (``true_rates=True``: the logistic form's own cost).
    """

    def __init__(self, form, true_rates=False):
        self.form, self.true_rates = form, true_rates

    def features(self, rec):
        drives = visible_drives(rec) * (rates_of(rec) if self.true_rates else 1.0)
        return lagged_log(drives, rec)

    def fit(self, train):
        if self.form == "additive":
            self.rates_ = np.median([rates_of(rec) for rec in train], axis=0)
            return self
        self.model_ = fit_tick_logistic(train, self.features)
        return self

    def trace(self, rec, movements):
        if self.form == "additive":
            lam = visible_drives(rec)[ticks_of(rec) - 1] @ self.rates_
            proba = -np.expm1(-lam * WIDTH)
        else:
            proba = self.model_.predict_proba(self.features(rec))[:, 1]
        return dict(time=ticks_of(rec) / rec.fs, proba=proba, movements=movements)


#: name -> (form, true_rates): from the additive truth towards what a model must learn
DRIVE_REFERENCES = {
    "cues, median rates": ("additive", False),
    "drives, true rates LR": ("logistic", True),
    "drives, LR": ("logistic", False),
}


def fit_models(train, names, args):
    windows = labelled(train)
    models, seconds = {"reactive rule": fit_rule(train, windows, args)}, {}
    for name, (form, true_rates) in DRIVE_REFERENCES.items():
        models[name] = DriveReference(form, true_rates).fit(train)
    for name in names:
        t0 = time.perf_counter()
        models[name] = LEARNED[name](train, windows, args)
        seconds[name] = time.perf_counter() - t0
    print("  fitted: " + "; ".join(f"{n} {t:.0f} s" for n, t in seconds.items()))
    return models


def traces_for(models, recs):
    """Held-out traces of every model and reference, on the ticks N_HISTORY + HOP k."""
    moves = movements_of(recs)
    out = {}
    for name, model in models.items():
        if isinstance(model, DriveReference):
            out[name] = [model.trace(rec, moves[rec.name] / rec.fs) for rec in recs]
            continue
        stream = StreamingPredictor(model, hop=HOP, fs=FS, n_threads=1)
        traces = recording_traces(stream, recs, movements=moves)
        if stream.mode_ == "recurrent":
            # one step per sample, anchors HOP, 2 HOP, ...: keep the window models' ticks
            traces = [on_ticks(tr, N_HISTORY) for tr in traces]
        else:
            assert stream.n_history_ == N_HISTORY, (name, stream.n_history_)
        out[name] = traces
    oracle, now, cues = [], [], []
    for rec in recs:
        seconds = moves[rec.name] / rec.fs
        o = oracle_trace(rec.metadata["onset_probability"], rec.fs, lead_window=LEAD,
                         start=N_HISTORY, hop=HOP)
        oracle.append(dict(time=o.time, proba=o.proba, movements=seconds))
        last = o.anchor_index - 1  # the last sample seen
        lam = rec.metadata["decision_intensity"][last]
        # hidden from any window: the moment a sub-task began (Reframe's drive)
        reframe = rec.metadata["intensity_by_mechanism"].get("reframe")
        hidden = 0.0 if reframe is None else reframe[last]
        # as a probability: a decision within the lead window's width at that rate
        now.append(dict(time=o.time, proba=-np.expm1(-lam * WIDTH), movements=seconds))
        cues.append(dict(time=o.time, proba=-np.expm1(-np.maximum(lam - hidden, 0) * WIDTH),
                         movements=seconds))
    out["onset-prob trace"], out["intensity now"], out["visible cues now"] = oracle, now, cues
    for name, traces in out.items():  # every row on the ceiling's ticks
        assert all(np.allclose(t["time"], o["time"]) for t, o in zip(traces, oracle,
                                                                    strict=True)), name
    return out


REFERENCES = ("onset-prob trace", "intensity now", "visible cues now", *DRIVE_REFERENCES)


def hull_at(traces, rate):
    """Both alarm rules' curves and the recall at ``rate`` on the hull of their points."""
    curve = event_curve(traces, lead_window=LEAD, **RULES)
    rearmed = event_curve(traces, lead_window=LEAD, **REARM)
    return curve, rearmed, hull_recall([curve, rearmed], rate)


def event_table(coupling, args):
    """Every seed's held-out surgeons, pooled: one curve per model over all of them."""
    test, truths, deployed, calib = {}, [], {}, {}
    per_seed = []
    for seed in args.seeds:
        recordings = simulate_recordings(coupling=coupling, random_state=seed, **args.sim)
        train, validation, held_out = online_split(recordings)
        n_moves = sum(len(movements_of([r])[r.name]) for r in held_out)
        print(f"\ncoupling={coupling:g}, data seed {seed}: {len(train)} training, "
              f"{len(validation)} validation, {len(held_out)} held-out recordings "
              f"({n_moves} held-out movements)")
        models = fit_models(train, args.models, args)
        val, tst = traces_for(models, validation), traces_for(models, held_out)
        seed_truths = [dict(rec.metadata, fs=rec.fs) for rec in held_out]
        truths += seed_truths
        row = {"ceiling": recall_at(event_ceiling(seed_truths, lead_window=LEAD,
                                                  start=N_HISTORY, hop=HOP), 1.0)}
        if _has_population(seed_truths):  # simulator version 3: the population ceiling
            row["population ceiling"] = recall_at(event_ceiling(
                seed_truths, ceiling="population", lead_window=LEAD, start=N_HISTORY,
                hop=HOP), 1.0)
        for name, traces in tst.items():
            test.setdefault(name, []).extend(traces)
            row[name] = hull_at(traces, 1.0)[2]
            # deployable: a policy fitted on this seed's validation surgeon, per alarm rule
            for rule, rules in (("fixed", RULES), ("re-arm", REARM)):
                policy = AlarmPolicy(target_rate=1.0, lead_window=LEAD, **rules)
                deployed.setdefault((name, rule), []).append(
                    policy.fit(val[name]).score(traces))
            if name not in REFERENCES:
                p_test, y_test = trace_targets(traces, horizon=1.0)
                cal = BaseRateCalibrator().fit_traces(val[name], horizon=1.0)
                parts = calib.setdefault(name, [[], [], []])
                parts[0].append(p_test)
                parts[1].append(cal.transform(np.clip(p_test, 0, 1)))
                parts[2].append(y_test)
        per_seed.append(row)
        print("  hull@1 on this seed: " + ", ".join(f"{n} {v:.1%}" for n, v in row.items()))

    n_onsets = sum(len(t["true_onsets"]) for t in truths)
    print(f"\ncoupling={coupling:g}, pooled over data seeds {list(args.seeds)}: "
          f"{len(truths)} held-out recordings, {n_onsets} movements")
    header = "  ".join(f"@{r:g}/min" for r in RATES)
    print(f"  {'model':20s} {header}  area<=2  re-arm@1  hull@1  policy@1 (fixed | re-arm): "
          f"recall @ FA/min  mean p (raw -> calibrated) vs base rate")
    ceiling = event_ceiling(truths, lead_window=LEAD, start=N_HISTORY, hop=HOP)
    cells = "  ".join(f"{recall_at(ceiling, r):7.1%}" for r in RATES)
    print(f"  {'ceiling':20s} {cells}  {ceiling.area:7.3f}  {'':8s}  "
          f"{recall_at(ceiling, 1.0):6.1%}  (best plan given the true intensity)")
    results = {"ceiling": recall_at(ceiling, 1.0), "per_seed": per_seed}
    table = TABLES["events"]
    shown = [("event-level ceiling", ceiling)]
    if _has_population(truths):
        population = event_ceiling(truths, ceiling="population", lead_window=LEAD,
                                   start=N_HISTORY, hop=HOP)
        cells = "  ".join(f"{recall_at(population, r):7.1%}" for r in RATES)
        print(f"  {'population ceiling':20s} {cells}  {population.area:7.3f}  {'':8s}  "
              f"{recall_at(population, 1.0):6.1%}  (best plan given the population's "
              "intensity and delays, not the surgeon's; the ratios below are to it)")
        results["population ceiling"] = recall_at(population, 1.0)
        shown.append(("event-level population ceiling", population))
    for label, curve in shown:
        table.append({"coupling": f"{coupling:g}", "row": label,
                      **{f"recall @ {r:g} FA/min": fmt(recall_at(curve, r)) for r in RATES},
                      "area up to 2 FA/min": fmt(curve.area),
                      "hull @ 1": fmt(recall_at(curve, 1.0)),
                      "hull @ 1 / ceiling per seed": "", "policy @ 1/min: recall": "",
                      "policy: FA/min": ""})
    for name in (*REFERENCES, "reactive rule", *args.models):
        curve, rearmed, hull = hull_at(test[name], 1.0)
        cells = "  ".join(f"{recall_at(curve, r):7.1%}" for r in RATES)
        policy = "  ".join(
            f"{s.detection_rate:5.1%} @ {s.false_alarms_per_minute:4.2f}"
            for s in (pool_event_scores(deployed[(name, rule)]) for rule in ("fixed", "re-arm")))
        line = ""
        if name in calib:
            p, c, y = (np.concatenate(v) for v in calib[name])
            line = f"{p.mean():.3f} -> {c.mean():.3f} vs {y.mean():.3f}"
        print(f"  {name:20s} {cells}  {curve.area:7.3f}  {recall_at(rearmed, 1.0):8.1%}  "
              f"{hull:6.1%}  {policy}  {line}")
        results[name] = recall_at(curve, 1.0)
        results[name + " hull"] = hull
        ratio = np.array([r[name] / _reference(r) for r in per_seed if _reference(r)])
        rearm = pool_event_scores(deployed[(name, "re-arm")])
        table.append({"coupling": f"{coupling:g}", "row": name,
                      **{f"recall @ {r:g} FA/min": fmt(recall_at(curve, r)) for r in RATES},
                      "area up to 2 FA/min": fmt(curve.area), "hull @ 1": fmt(hull),
                      "hull @ 1 / ceiling per seed": _mean_se(ratio),
                      "policy @ 1/min: recall": fmt(rearm.detection_rate),
                      "policy: FA/min": fmt(rearm.false_alarms_per_minute, 2)})
    cells = "  ".join(f"{random_alarm_recall(r, LEAD):7.1%}" for r in RATES)
    print(f"  {'random alarms':20s} {cells}")
    blank = {"area up to 2 FA/min": "", "hull @ 1": "", "hull @ 1 / ceiling per seed": "",
             "policy @ 1/min: recall": "", "policy: FA/min": ""}
    table.append({"coupling": f"{coupling:g}", "row": "random alarms",
                  **{f"recall @ {r:g} FA/min": fmt(random_alarm_recall(r, LEAD))
                     for r in RATES}, **blank})
    table.append({"coupling": f"{coupling:g}", "row": "random alarms, rate-matched",
                  **{f"recall @ {r:g} FA/min":
                     fmt(rate_matched_alarm_recall(test["reactive rule"], r, LEAD))
                     for r in RATES}, **blank})
    cells = "  ".join(f"{rate_matched_alarm_recall(test['reactive rule'], r, LEAD):7.1%}"
                      for r in RATES)
    print(f"  {'random, rate-matched':20s} {cells}  (alarm rate per recording proportional to "
          "its movement rate)")
    return results


def _has_population(truths):
    """Whether every truth carries the population ceiling's quantities (version 3)."""
    return all("population_survival" in t for t in truths)


def _reference(results):
    """The ceiling a share is read against: the population's where there is one."""
    return results.get("population ceiling", results["ceiling"])


def _mean_se(values):
    if values.size < 2:
        return fmt(float(values.mean())) if values.size else ""
    return f"{values.mean():.3f}\u00a0±\u00a0{values.std(ddof=1) / np.sqrt(values.size):.3f}"


def per_tick(fn, n):
    fn()
    times = []
    for _ in range(n):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def tick_costs(args):
    torch.set_num_threads(1)
    n_channels, n_steps = 12, 50
    print(f"\nPer-tick cost, one core (1 torch thread, 1 ONNX Runtime thread), one sample per "
          f"call; real-time factor = time per tick / {1000 / FS:.0f} ms")
    print(f"  {'model':44s} {'runtime':8s} {'ms/tick':>8s} {'RTF':>8s} {'x real time':>12s}")
    costs = {}
    for label, sizes in (("default", (64,)), ("paper", (1100, 300))):
        rng = np.random.default_rng(0)
        X = rng.normal(size=(2, 600, n_channels)).astype(np.float32)
        y = np.full((2, 600), -1.0)
        y[:, 100:] = rng.integers(0, 2, (2, 500))
        net = StreamingLSTMClassifier(hidden_sizes=sizes, max_epochs=1, n_threads=1,
                                      random_state=0).fit(X, y)
        stream = net.stream()
        sample = X[0, 0]
        costs[(label, "torch")] = per_tick(lambda s=stream, x=sample: s.update(x), args.ticks)
        if onnx_available():
            from skcam.online._onnx import onnx_session  # the benchmark reads the session

            module = net.module_.eval()
            session = onnx_session(export_step_onnx(module, n_channels), 1)
            names = [i.name for i in session.get_inputs()]
            state = [s.numpy() for s in module.initial_state(1)]
            feed = dict(zip(names, [sample[None], *state], strict=True))
            costs[(label, "onnx")] = per_tick(lambda s=session, f=feed: s.run(None, f),
                                              args.ticks)
        for runtime in ("torch", "onnx"):
            if (label, runtime) in costs:
                c = costs[(label, runtime)]
                print(f"  {'streaming net ' + label + ' ' + str(sizes):44s} {runtime:8s} "
                      f"{c * 1e3:8.3f} {c * FS:8.4f} {1 / (c * FS):11.0f}x")
                TABLES["ticks"].append({"model": f"streaming-native net {sizes}",
                                        "runtime": runtime, "ms / tick": fmt(c * 1e3),
                                        "x real time at 50 Hz": fmt(1 / (c * FS), 1)})

    # The window ensemble's members are identical networks run one after the other on
    # one core: its per-tick cost is n_members x one member's (one member is timed; the
    # paper member's ONNX export alone holds 26 MB of weights).
    for label, sizes, n_members in (("default", (32,), 15), ("paper", (1100, 300), 15)):
        member = LSTMNetwork(n_channels=n_channels, hidden_sizes=sizes, dropout=0.2,
                             n_batchnorm=1 if len(sizes) == 2 else 0, n_classes=2).eval()
        window = torch.zeros(1, n_steps, n_channels)

        def run_torch(member=member, window=window):
            with torch.inference_mode():
                return torch.softmax(member(window), -1)

        n = max(5, args.ticks // (20 if label == "paper" else 1))
        costs[(label + " window", "torch")] = n_members * per_tick(run_torch, n)
        if onnx_available():
            from skcam.online._onnx import onnx_session

            session = onnx_session(export_members_onnx([member], n_steps, n_channels), 1)
            feed = {"windows": window.numpy()}
            costs[(label + " window", "onnx")] = n_members * per_tick(
                lambda s=session, f=feed: s.run(None, f), n)
        for runtime in ("torch", "onnx"):
            key = (label + " window", runtime)
            if key in costs:
                c = costs[key]
                name = f"window ensemble {n_members} x {sizes}, {n_steps} steps"
                ratio = c / costs[(label, runtime)]
                print(f"  {name:44s} {runtime:8s} {c * 1e3:8.3f} {c * FS:8.4f} "
                      f"{1 / (c * FS):11.2f}x  ({ratio:.0f}x the streaming net's tick)")
                TABLES["ticks"].append({"model": name, "runtime": runtime,
                                        "ms / tick": fmt(c * 1e3),
                                        "x real time at 50 Hz": fmt(1 / (c * FS), 2)})
    return costs


def targets(results, models):
    """The issue's targets at 1 false alarm/min, pooled, with the spread over data seeds."""
    ceiling = _reference(results)
    which = "population ceiling" if "population ceiling" in results else "ceiling"
    for suffix, what in (("", "fixed rules"), (" hull", "hull of both rules")):
        rule = results["reactive rule" + suffix]
        for name in models:
            best = results[name + suffix]
            label = f"{name}, the package's best" if name == BEST else name
            print(f"Targets at 1 false alarm/min (coupling 1, {what}): {label} "
                  f"{best:.1%} = {best / ceiling if ceiling else float('nan'):.0%} of "
                  f"the {which} ({ceiling:.1%}; target >= 80 %), "
                  f"{best / rule if rule else float('inf'):.1f}x the reactive rule "
                  f"({rule:.1%}; target >= 2x)")
    rows = results["per_seed"]
    if len(rows) > 1:
        for name in (*REFERENCES[1:], "reactive rule", *models):
            ratio = np.array([r[name] / _reference(r) for r in rows])
            se = ratio.std(ddof=1) / np.sqrt(ratio.size)
            print(f"  {name:20s} hull@1 / {which} per data seed: "
                  f"{' '.join(f'{v:.0%}' for v in ratio)}; mean {ratio.mean():.0%} "
                  f"+- {se:.0%} (standard error over {ratio.size} seeds)")


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help="fewer epochs and members")
    parser.add_argument("--skip-events", action="store_true", help="only the per-tick costs")
    parser.add_argument("--skip-costs", action="store_true", help="only the event-level table")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0],
                        help="data seeds (new surgeons each), pooled in the event table")
    parser.add_argument("--models", nargs="+", choices=list(LEARNED), default=list(LEARNED),
                        help="the learned online models")
    parser.add_argument("--no-control", action="store_true",
                        help="skip the coupling-0 negative control")
    add_out_argument(parser, "bench_online_events")
    parser.add_argument("--out-ticks", type=Path, default=RESULTS / "bench_online_ticks.csv",
                        help="results CSV of the per-tick costs "
                             "(default: benchmarks/results/bench_online_ticks.csv)")
    parser.add_argument("--version", type=int, choices=(2, 3), default=3,
                        help="simulator version (default 3, simulate_recordings' own: it "
                             "records the population ceiling, and the ratios are read "
                             "against it; 2: the earlier simulator)")
    args = parser.parse_args()
    args.sim = {"version": args.version}
    args.epochs, args.members, args.net_epochs = (8, 5, 6) if args.quick else (15, 15, 15)
    args.ticks = 300 if args.quick else 1000
    torch.set_num_threads(1)
    start = time.perf_counter()
    costs = {} if args.skip_costs else tick_costs(args)
    if not args.skip_events:
        targets(event_table(1.0, args), args.models)
        if not args.no_control:
            event_table(0.0, args)
    if costs:
        paper = min(c for (label, _), c in costs.items() if label == "paper")
        default = min(c for (label, _), c in costs.items() if label == "default")
        print(f"Targets per tick: paper-size streaming net {1 / paper:.0f} Hz = "
              f"{1 / (paper * FS):.0f}x headroom at 50 Hz (target >= 50 Hz with >= 2x); default "
              f"{1 / (default * FS):.0f}x real time (target >= 100x)")
    wall = time.perf_counter() - start
    print(f"total {wall:.0f} s")
    settings = {"quick": args.quick, "seeds": args.seeds, "models": args.models,
                "epochs": args.epochs, "members": args.members, "net_epochs": args.net_epochs,
                "version": args.version}
    version = args.version
    against = ("the population ceiling (the event-level ceiling row: the oracle's)"
               if version >= 3 else "the ceiling")
    if TABLES["events"]:
        write_results(args.out, TABLES["events"], settings=settings, wall_seconds=wall,
                      notes=(f"simulator v{version} per data seed: 4 surgeons train, "
                             "1 validates, 2 are held out; the held-out recordings of "
                             "every seed pooled into one operating curve per row; lead "
                             "window [0.25, 1.0] s; recall as a fraction of the "
                             "movements; hull = best mix of the alarm rules; per seed = "
                             f"hull @ 1 over {against}, mean ± standard error over the "
                             "seeds; policy = AlarmPolicy fitted on each seed's "
                             "validation surgeon at 1/min, re-arming, pooled"))
    if TABLES["ticks"]:
        write_results(args.out_ticks, TABLES["ticks"], settings=settings, wall_seconds=wall,
                      notes=("median time per tick, one sample per call, one torch thread "
                             "and one ONNX Runtime thread; a window ensemble's tick is its "
                             "member count times one member's"))


if __name__ == "__main__":
    main()
