"""Online camera-timing signal: the event-level table and the per-tick costs, in one run.

Run: ``nice -n 10 python benchmarks/bench_online.py --quick`` (about 10 minutes on the
shared 2-core machine) or without ``--quick`` (more epochs and members).

Part 1, event level (simulator v2, the default data set: 7 surgeons x 2 tasks x 10 min;
4 surgeons train, 1 validates, 2 are held out), for ``coupling=1`` and the negative
control ``coupling=0``: the fraction of camera movements anticipated with a lead time in
[0.25, 1.0] s at 0.5, 1 and 2 false alarms per minute of non-moving time, all models on
the same ticks (every 5 samples) and the same alarm rules (refractory 2 s after an
alarm, 1 s after a movement):

* the event-level ceiling: ``skcam.metrics.event_ceiling`` (the alarm plan that maximises
  expected recall minus cost x false alarms given the simulator's true decision intensity,
  reaction delays and movement history, over every alarm policy; the hull of its points):
  the share of movements predictable at all at each false-alarm rate;
* two traces from the ground truth, for reference: ``oracle_trace`` of the true per-sample
  onset probability (the old "ceiling" row: not one under these rules) and the true
  decision intensity at the current sample ("intensity now": a causal model that knew the
  simulator's cues exactly);
* the reactive working-point rule (``TrackingRule``: instruments' midpoint leaves the
  view centre), streamed;
* the window ensemble (``BalancedEnsembleClassifier`` of small LSTMs, 2 s histories) and
  the package's best window model (``make_camera_pipeline("features-hgb")``: window
  statistics + geometry, 5 x gradient boosting), both with the policy;
* the streaming-native net (``StreamingLSTMClassifier``, trained on continuous
  sequences), streamed by ``StreamingPredictor`` in recurrent mode (one step per sample);
* random alarms at the same rate (``random_alarm_recall``).

Columns "@r" (and "re-arm@1": the same rules, but a run above the threshold alarms
again every second; "hull@1": the upper concave hull of both rules' points, as the
ceiling's, so the comparison with the ceiling is on equal terms) read the held-out
operating curve (the best threshold on held-out data, as one reads a ROC curve);
"policy@1" is deployable: an ``AlarmPolicy`` fitted on the
validation surgeon to 1 false alarm/min, applied to the held-out ones (recall and the
false-alarm rate it actually gets). Calibration: the mean streamed probability before
and after ``BaseRateCalibrator`` against the held-out base rate.

Part 2, per-tick cost on one core (torch and ONNX Runtime, one sample per call, 50 Hz):
the streaming-native net at the default size and the paper's size (1100/300), against
the window ensemble of the same width re-running its whole window at each tick (the
paper's ensemble: 15 x LSTM 1100/300 over 50 steps), with real-time factors (compute
time / 20 ms) and the ratio of per-tick costs.
"""

import argparse
import time

import numpy as np
import torch
from sklearn.pipeline import make_pipeline

from skcam import make_camera_pipeline
from skcam.baselines import TrackingRule
from skcam.datasets import simulate_recordings
from skcam.ensemble import BalancedEnsembleClassifier
from skcam.labelling import HorizonLabeller
from skcam.metrics import (
    event_ceiling,
    event_curve,
    oracle_trace,
    random_alarm_recall,
    recall_at,
    upper_hull,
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


def fit_models(train, args):
    t0 = time.perf_counter()
    labeller = HorizonLabeller(horizon=0.5, history=2.0, negatives_per_positive=20,
                               movements="metadata", random_state=0)
    X, y, _ = labeller.fit_resample(train)
    member = LSTMClassifier(hidden_sizes=(32,), lr=1e-2, max_epochs=args.epochs,
                            early_stopping=False, n_threads=1, random_state=0)
    ensemble = make_pipeline(KinematicFilter(mode="causal"), Windower(duration=1.0), ZScore(),
                             BalancedEnsembleClassifier(member, n_estimators=args.members,
                                                        random_state=0)).fit(X, y)
    t_ens = time.perf_counter() - t0
    rule = make_pipeline(KinematicFilter(mode="causal"), Windower(duration=1.0),
                         TrackingRule()).fit(X, y)
    t0 = time.perf_counter()
    Xs, ys, _ = make_step_sequences(train, horizon=1.0, length=500, burn_in=100, stride=300,
                                    movements=movements_of(train))
    net = StreamingLSTMClassifier(hidden_sizes=(64,), max_epochs=args.net_epochs,
                                  batch_size=16, lr=3e-3, n_threads=1, random_state=0)
    net.fit(Xs, ys)
    t_net = time.perf_counter() - t0
    t0 = time.perf_counter()
    best = make_camera_pipeline("features-hgb", fs=FS, duration=1.0, random_state=0).fit(X, y)
    t_best = time.perf_counter() - t0
    print(f"  fitted: window ensemble ({args.members} x LSTM 32, {args.epochs} epochs, "
          f"{len(y)} windows) {t_ens:.0f} s; streaming net (LSTM 64, {args.net_epochs} "
          f"epochs, {len(Xs)} sequences of 600 steps) {t_net:.0f} s; features-hgb "
          f"{t_best:.0f} s")
    return ensemble, rule, net, best


def traces_for(models, recs):
    ensemble, rule, net, best = models
    moves = movements_of(recs)
    ens_stream = StreamingPredictor(ensemble, hop=HOP, n_threads=1)
    n_history = ens_stream.n_history_
    # recurrent mode: one step per sample, anchors HOP, 2 HOP, ...: keep the window
    # models' ticks (n_history is a multiple of HOP)
    net_stream = StreamingPredictor(net, hop=HOP, fs=FS)
    assert net_stream.mode_ == "recurrent" and n_history % HOP == 0
    out = {
        "window ensemble": recording_traces(ens_stream, recs, movements=moves),
        "features-hgb": recording_traces(StreamingPredictor(best, hop=HOP), recs,
                                         movements=moves),
        "reactive rule": recording_traces(StreamingPredictor(rule, hop=HOP), recs,
                                          movements=moves),
        "streaming net": [on_ticks(tr, n_history)
                          for tr in recording_traces(net_stream, recs, movements=moves)],
    }
    oracle, now = [], []
    for rec, tr in zip(recs, out["window ensemble"], strict=True):
        o = oracle_trace(rec.metadata["onset_probability"], rec.fs, lead_window=LEAD,
                         start=n_history, hop=HOP)
        assert np.array_equal(o.anchor_index, tr.anchor_index)
        oracle.append(dict(time=o.time, proba=o.proba, movements=tr.movements))
        lam = rec.metadata["decision_intensity"][o.anchor_index - 1]  # the last sample seen
        # as a probability: a decision within the lead window's width at that rate
        now.append(dict(time=o.time, proba=-np.expm1(-lam * (LEAD[1] - LEAD[0])),
                        movements=tr.movements))
    out["onset-prob trace"], out["intensity now"] = oracle, now
    truths = [dict(rec.metadata, fs=rec.fs) for rec in recs]
    return out, ens_stream.compiled_.backend, dict(truths=truths, start=n_history)


def event_table(coupling, args):
    recordings = simulate_recordings(coupling=coupling, random_state=0, **args.sim)
    train, validation, held_out = online_split(recordings)
    print(f"\ncoupling={coupling:g}: {len(train)} training, {len(validation)} validation, "
          f"{len(held_out)} held-out recordings "
          f"({sum(len(movements_of([r])[r.name]) for r in held_out)} held-out movements)")
    models = fit_models(train, args)
    val, backend, _ = traces_for(models, validation)
    test, _, truth = traces_for(models, held_out)
    print(f"  window ensemble runtime: {backend}")
    header = "  ".join(f"@{r:g}/min" for r in RATES)
    print(f"  {'model':16s} {header}  area<=2  re-arm@1  hull@1  policy@1: recall  FA/min  "
          f"mean p (raw -> calibrated) vs base rate")
    ceiling = event_ceiling(truth["truths"], lead_window=LEAD, start=truth["start"], hop=HOP)
    cells = "  ".join(f"{recall_at(ceiling, r):7.1%}" for r in RATES)
    print(f"  {'ceiling':16s} {cells}  {ceiling.area:7.3f}  {'':8s}  "
          f"{recall_at(ceiling, 1.0):6.1%}  (best plan given the true intensity; "
          f"{ceiling.n_onsets} movements)")
    results = {"ceiling": recall_at(ceiling, 1.0)}
    for name in ("onset-prob trace", "intensity now", "streaming net", "window ensemble",
                 "features-hgb", "reactive rule"):
        curve = event_curve(test[name], lead_window=LEAD, **RULES)
        cells = "  ".join(f"{recall_at(curve, r):7.1%}" for r in RATES)
        rearmed = event_curve(test[name], lead_window=LEAD, **REARM)
        rearm = recall_at(rearmed, 1.0)
        hx, hy = upper_hull(np.r_[curve.false_alarms_per_minute, rearmed.false_alarms_per_minute],
                            np.r_[curve.recall, rearmed.recall])
        hull = float(np.interp(1.0, hx, hy))
        policy = AlarmPolicy(target_rate=1.0, lead_window=LEAD, **RULES).fit(val[name])
        deployed = policy.score(test[name])
        calib = ""
        if name not in ("onset-prob trace", "intensity now"):
            p_test, y_test = trace_targets(test[name], horizon=1.0)
            cal = BaseRateCalibrator().fit_traces(val[name], horizon=1.0)
            calib = (f"{p_test.mean():.3f} -> {cal.transform(np.clip(p_test, 0, 1)).mean():.3f}"
                     f" vs {y_test.mean():.3f}")
        print(f"  {name:16s} {cells}  {curve.area:7.3f}  {rearm:8.1%}  {hull:6.1%}  "
              f"{deployed.detection_rate:14.1%}  "
              f"{deployed.false_alarms_per_minute:6.2f}  {calib}")
        results[name] = recall_at(curve, 1.0)
        results[name + " hull"] = hull
    cells = "  ".join(f"{random_alarm_recall(r, LEAD):7.1%}" for r in RATES)
    print(f"  {'random alarms':16s} {cells}")
    return results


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
    return costs


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help="fewer epochs and members")
    parser.add_argument("--skip-events", action="store_true", help="only the per-tick costs")
    parser.add_argument("--skip-costs", action="store_true", help="only the event-level table")
    args = parser.parse_args()
    args.sim = {}
    args.epochs, args.members, args.net_epochs = (8, 5, 6) if args.quick else (15, 15, 15)
    args.ticks = 300 if args.quick else 1000
    torch.set_num_threads(1)
    start = time.perf_counter()
    costs = {} if args.skip_costs else tick_costs(args)
    if not args.skip_events:
        results = event_table(1.0, args)
        event_table(0.0, args)
        learned = ("streaming net", "window ensemble", "features-hgb")
        ceiling = results["ceiling"]
        for suffix, what in (("", "fixed rules"), (" hull", "hull of both rules")):
            name = max(learned, key=lambda n, s=suffix: results[n + s])
            best, rule = results[name + suffix], results["reactive rule" + suffix]
            print(f"\nTargets at 1 false alarm/min (coupling 1, {what}): best online model "
                  f"({name}) {best:.1%} = {best / ceiling if ceiling else float('nan'):.0%} of "
                  f"the ceiling ({ceiling:.1%}; target >= 80 %), "
                  f"{best / rule if rule else float('inf'):.1f}x the reactive rule "
                  f"({rule:.1%}; target >= 2x)")
    if costs:
        paper = min(c for (label, _), c in costs.items() if label == "paper")
        default = min(c for (label, _), c in costs.items() if label == "default")
        print(f"Targets per tick: paper-size streaming net {1 / paper:.0f} Hz = "
              f"{1 / (paper * FS):.0f}x headroom at 50 Hz (target >= 50 Hz with >= 2x); default "
              f"{1 / (default * FS):.0f}x real time (target >= 100x)")
    print(f"total {time.perf_counter() - start:.0f} s")


if __name__ == "__main__":
    main()
