"""The README's figure: a held-out surgeon's probability trace, camera movements, alarms.

Run: ``python benchmarks/trace_figure.py`` (about a minute on 2 shared cores). Trains
``make_camera_pipeline("best")`` with a causal filter (online, nothing after "now"
exists) on five surgeons of the default simulated data set, fits a
:class:`~skcam.online.BaseRateCalibrator` and an :class:`~skcam.online.AlarmPolicy`
(1 false alarm per minute) on a recording of a sixth, streams a recording of the
seventh through :class:`~skcam.online.StreamingPredictor` (10 predictions a second) and
draws two minutes of it with :func:`skcam.metrics.plot_probability_trace`.

Writes ``--figure`` (default ``docs/_static/probability_trace.png``) and the policy's
score on the whole streamed recording to ``--out`` (default
``benchmarks/results/probability_trace.csv``, with its JSON sidecar).
"""

import argparse
import os
import sys
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MPLBACKEND", "Agg")

import matplotlib.pyplot as plt  # noqa: E402

from skcam import HorizonLabeller, make_camera_pipeline, simulate_recordings  # noqa: E402
from skcam.metrics import plot_probability_trace  # noqa: E402
from skcam.online import AlarmPolicy, BaseRateCalibrator, StreamingPredictor  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import add_out_argument, fmt, write_results  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
RULES = dict(refractory=2.0, movement_refractory=1.0)


def movements(rec):
    return HorizonLabeller().fit([rec]).movements_[rec.name] / rec.fs


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--figure", type=Path, default=ROOT / "docs/_static/probability_trace.png")
    parser.add_argument("--window", type=float, nargs=2, default=(120.0, 240.0),
                        help="seconds of the streamed recording to draw")
    add_out_argument(parser, "probability_trace")
    args = parser.parse_args(argv)
    recordings = simulate_recordings(random_state=0)
    held_out, validation = "E3", "N4"
    train = [r for r in recordings if r.surgeon not in (held_out, validation)]
    X, y, _ = HorizonLabeller(horizon=0.0, history=2.0, negatives_per_positive=10,
                              random_state=0).fit_resample(train)
    pipe = make_camera_pipeline("best", random_state=0).set_params(filter__mode="causal")
    pipe.fit(X, y)

    val = next(r for r in recordings if r.surgeon == validation and r.task.startswith("sim"))
    stream = StreamingPredictor(pipe, hop=5)
    val_trace = stream.predict_recording(val, movements=movements(val))
    calibration = BaseRateCalibrator().fit_traces([val_trace], horizon=1.0)
    val_trace.calibrated = calibration.transform(val_trace.proba)  # what alarms act on
    policy = AlarmPolicy(target_rate=1.0, **RULES).fit([val_trace])

    rec = next(r for r in recordings if r.surgeon == held_out and r.task.startswith("sim"))
    moves = movements(rec)
    live = StreamingPredictor(pipe, hop=5, calibration=calibration, policy=policy)
    scored = live.predict_recording(rec, movements=moves)
    score = policy.score([scored])

    lo, hi = args.window
    shown = (scored.time >= lo) & (scored.time < hi)
    fig, ax = plt.subplots(figsize=(9, 3.0))
    plot_probability_trace(scored.time[shown], scored.calibrated[shown],
                           moves[(moves[:, 0] >= lo) & (moves[:, 0] < hi)],
                           threshold=policy.threshold_,
                           alarms=scored.time[shown][scored.alarm[shown]], ax=ax)
    ax.set(xlabel="time [s]", ylabel="P(movement within 1 s)",
           title=f'make_camera_pipeline("best") streamed over a held-out surgeon ({rec.name})')
    ax.title.set_fontsize(10)
    ax.set_ylim(-0.02, 1.3)  # the alarm marks sit at 1.02, the legend above them
    ax.set_yticks([0, 0.25, 0.5, 0.75, 1.0])
    ax.legend(loc="upper left", fontsize=7, ncols=4, frameon=False,
              bbox_to_anchor=(0.0, 1.0))
    fig.tight_layout()
    args.figure.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.figure, dpi=110)
    print(f"figure: {args.figure}")
    write_results(args.out, [{
        "recording": rec.name, "model": "best", "policy threshold": fmt(policy.threshold_),
        "movements anticipated 0.25-1 s ahead": fmt(score.detection_rate),
        "false alarms per minute": fmt(score.false_alarms_per_minute, 2)}],
        figure=str(args.figure.relative_to(ROOT)) if args.figure.is_relative_to(ROOT)
        else str(args.figure),
        notes=("trained on 5 surgeons (simulate_recordings(random_state=0)), calibration and "
               "AlarmPolicy(target_rate=1) fitted on a recording of N4, scored on the whole "
               "streamed recording of E3; one recording: a picture, not a measurement"))


if __name__ == "__main__":
    main()
