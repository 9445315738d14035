"""Can a model learn a new surgeon's rates online? Three causal adaptations, measured.

Usage (from the repository root)::

    python benchmarks/online_adaptation.py                    # data seeds 0-9, ~3 min
    python benchmarks/online_adaptation.py --seeds 0 1 2

``benchmarks/bench_online.py`` finds that the event-level ceiling's edge over the learned
models is each recording's calibrated mechanism rates (the simulator sets them so that
every recording makes its published number of movements; they span four orders of
magnitude, and the ceiling knows them): the simulator's own visible drives, with the
rates learnt across the training surgeons by a logistic regression ("drives, LR"), reach
about half of the ceiling, and the same with each recording's true rates nearly all of
it. A controller does see how often and when the current surgeon moved the camera, so it
could learn that surgeon's rates as the recording goes. This script tries three causal
ways, on the same data, split, ticks and alarm rules as ``bench_online.py`` (coupling 1;
the hull of both alarm rules at 1 false alarm per minute over the ceiling, per data seed,
mean ± standard error over the seeds):

* ``running rank``: the score replaced by its rank among the recording's own past scores
  (no alarm in the first 12 s): each recording then alarms on its own top quantile;
* ``running-mean drives``: each drive divided by its running mean over the recording's
  past (the calibration divides a drive by its recording's integral), then the logistic
  regression refitted on the training surgeons' normalised drives;
* ``online refit``: every 30 s from the second minute, a logistic regression on the
  recording's own ticks whose outcome is known (more than 1 s old), on the pooled
  model's logit and the standardised drives (C = 0.1, toward small corrections),
  predicts the next 30 s.

All three read the simulator's own drives, so they bound what such an adaptation gives a
model that has found the cues' exact form; the learned models sit below "drives, LR".
"""

import argparse
import sys
import time
from bisect import bisect_left, insort
from pathlib import Path

import bench_online as B
import numpy as np
from scipy.special import logit
from sklearn.linear_model import LogisticRegression

from skcam.datasets import simulate_recordings
from skcam.metrics import event_ceiling, recall_at
from skcam.study import online_split

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import add_out_argument, write_results  # noqa: E402

WARM_TICKS = 120  # 12 s of ticks before the running rank alarms
REFIT_S, FIRST_REFIT_S = 30.0, 120.0


def running_rank(proba):
    """Each score's rank among the same recording's earlier scores (0 while warming up)."""
    out, seen = np.zeros(proba.size), []
    for i, value in enumerate(proba):
        if len(seen) >= WARM_TICKS:
            out[i] = bisect_left(seen, value) / len(seen)
        insort(seen, value)
    return out


def running_mean_features(rec):
    drives = B.visible_drives(rec)
    mean = np.cumsum(drives, axis=0) / np.arange(1, drives.shape[0] + 1)[:, None]
    return B.lagged_log(drives / np.maximum(mean, 1e-6), rec)


def online_refit(model, X, t, y, keep):
    """The pooled model's probabilities, corrected every REFIT_S s on the recording's past."""
    p0 = model.predict_proba(X)[:, 1]
    z = np.column_stack([logit(np.clip(p0, 1e-6, 1 - 1e-6)), model[0].transform(X)])
    p = p0.copy()
    for start in np.arange(FIRST_REFIT_S, t[-1], REFIT_S):
        known = keep & (t <= start - B.LEAD[1])  # outcomes already seen
        if y[known].sum() < 3:
            continue
        local = LogisticRegression(C=0.1, max_iter=2000).fit(z[known], y[known])
        ahead = (t > start) & (t <= start + REFIT_S)
        p[ahead] = local.predict_proba(z[ahead])[:, 1]
    return p


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=list(range(10)))
    add_out_argument(parser, "online_adaptation")
    args = parser.parse_args()
    start = time.perf_counter()
    names = ("drives, true rates LR", "drives, LR", "running rank", "running-mean drives",
             "online refit")
    ratios = {n: [] for n in names}
    for seed in args.seeds:
        recordings = simulate_recordings(coupling=1.0, random_state=seed)
        train, _, held_out = online_split(recordings)
        ceiling = recall_at(event_ceiling([dict(r.metadata, fs=r.fs) for r in held_out],
                                          lead_window=B.LEAD, start=B.N_HISTORY,
                                          hop=B.HOP), 1.0)
        true_rates = B.DriveReference("logistic", true_rates=True).fit(train)
        pooled = B.DriveReference("logistic").fit(train)
        normalised = B.fit_tick_logistic(train, running_mean_features)
        traces = {n: [] for n in names}
        for rec in held_out:
            t, y, keep, moves = B.lead_targets(rec)
            X = pooled.features(rec)
            p = pooled.model_.predict_proba(X)[:, 1]
            for name, proba in (
                    ("drives, true rates LR",
                     true_rates.model_.predict_proba(true_rates.features(rec))[:, 1]),
                    ("drives, LR", p),
                    ("running rank", running_rank(p)),
                    ("running-mean drives",
                     normalised.predict_proba(running_mean_features(rec))[:, 1]),
                    ("online refit", online_refit(pooled.model_, X, t, y, keep))):
                traces[name].append(dict(time=t, proba=proba, movements=moves))
        for name in names:
            ratios[name].append(B.hull_at(traces[name], 1.0)[2] / ceiling)
        print(f"data seed {seed}: ceiling {ceiling:.1%}; hull@1 / ceiling: " + ", ".join(
            f"{n} {ratios[n][-1]:.0%}" for n in names), flush=True)
    print(f"\nhull@1 / ceiling at 1 false alarm/min, coupling 1, data seeds {args.seeds}:")
    rows = []
    for name in names:
        r = np.array(ratios[name])
        se = r.std(ddof=1) / np.sqrt(r.size) if r.size > 1 else float("nan")
        print(f"  {name:22s} {r.mean():5.0%} +- {se:.0%}")
        rows.append({"adaptation": name, "hull @ 1 / ceiling, mean": f"{r.mean():.3f}",
                     "standard error over seeds": "" if np.isnan(se) else f"{se:.3f}",
                     "seeds": r.size})
    wall = time.perf_counter() - start
    print(f"total {wall:.0f} s")
    write_results(args.out, rows, wall_seconds=wall, seeds=args.seeds, per_seed=ratios,
                  notes=("coupling 1; the data, split, ticks and alarm rules of "
                         "bench_online.py; recall at 1 false alarm per minute on the hull "
                         "of both alarm rules over the event-level ceiling, per data seed"))


if __name__ == "__main__":
    main()
