"""How much of the Bayes ceiling is reachable from what a model can observe.

Usage (from the repository root)::

    python benchmarks/ceiling_gap.py                 # simulator v2 defaults, 7 folds (LOSO)
    python benchmarks/ceiling_gap.py --coupling 0    # the negative control

The oracle (``skcam.labelling.oracle_scores``) knows the simulator's decision intensity
``lambda(t) = sum_m r_m phi_m(t)``: each mechanism's drive ``phi_m`` computed with the
*held-out surgeon's own* thresholds and dwell times, integrated from the last camera
movement (often long before the labeller's 2-s history), the hidden moment each
sub-task began (:class:`~skcam.datasets.Reframe`), and the per-recording rates ``r_m``
calibrated to the recording's published movement count. This script takes that
information away one piece at a time. Each row is a balanced logistic regression
(standardised inputs, ``log(1e-3 + drive)`` of each mechanism at 0.1, 0.4 and 0.8 s
before the anchor: the reaction delay spans 0.2-0.9 s) fitted leave-one-surgeon-out on
the anchors of ``compare_models.py`` (same data, same labeller, same folds), so the
rows are comparable with each other and with the models there:

* ``oracle``: the ceiling (``bayes_ceiling``, thresholded at the sample's base rate).
* ``true intensity``: logistic on ``log lambda`` (rates, parameters, sub-task known).
* ``true drives``: the three kinematic drives with the surgeon's true parameters, from
  the last camera movement, sub-task start known; the rates must be learnt (pooled).
* ``... without reframe``: the same without the sub-task drive (its start is hidden).
* ``typical parameters``: dead zone 0.2, edge margin 0.225, dwell 3 s (the population's
  middle) instead of the held-out surgeon's, still from the last camera movement.
* ``typical, last L s``: the dwell integrals restarted L seconds before the anchor
  (the first value held, as the simulator does after a movement): what a window of L
  seconds can see at best of the two geometric mechanisms.
* ``grid, last L s``: a grid of dead zones (0.10-0.35), margins (0.15-0.30) and dwell
  times (2, 4 s), integrated over the last L s: a model's reach without any parameter.
* ``... sub-task start known``: the typical 2-s drives plus the true reframe drive.
* ``... + tool travel over the last L s``: the typical 2-s drives plus the visible trace
  of a sub-task change (the working point's net displacement and straightness, the
  cosine of the two tips' displacements) over L = 2, 4, 8 s, from the recording (not
  before the last camera movement), on the same anchors: does a longer history help?

The reframe drive is recovered exactly as ``(lambda - sum of the other rates x drives) /
r_reframe`` from the recorded intensity; the recomputed intensity's agreement with the
recorded one is printed first (a check that the drives here are the simulator's).

Writes the table to ``--out`` (default ``benchmarks/results/ceiling_gap.csv``) and its
JSON sidecar (command, versions, machine, date, every fold's scores).
"""

import argparse
import os
import sys
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402
from scipy import signal  # noqa: E402
from sklearn.linear_model import LogisticRegression  # noqa: E402
from sklearn.metrics import balanced_accuracy_score, roc_auc_score  # noqa: E402
from sklearn.model_selection import GroupKFold  # noqa: E402
from sklearn.pipeline import make_pipeline  # noqa: E402
from sklearn.preprocessing import StandardScaler  # noqa: E402

from skcam.datasets import edge_distance, simulate_recordings, view_coordinates  # noqa: E402
from skcam.labelling import HorizonLabeller, bayes_ceiling, oracle_scores  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import add_out_argument, msd, write_results  # noqa: E402

LAGS_S = (0.1, 0.4, 0.8)
TYPICAL = {"dead_zone": 0.2, "margin": 0.225, "dwell_s": 3.0}
GRID = {"dead_zone": (0.10, 0.15, 0.20, 0.25, 0.35), "margin": (0.15, 0.225, 0.30),
        "dwell_s": (2.0, 4.0)}


def raw_drives(rec, dead_zone, margin):
    """Instantaneous (not yet integrated) recentre and edge drives of every sample."""
    tips = rec.position[:, :2]
    d = np.linalg.norm(view_coordinates(tips.mean(axis=1)), axis=-1)
    recentre = (np.maximum(d - dead_zone, 0.0) / dead_zone) ** 2
    e = edge_distance(tips).min(axis=-1)
    edge = (np.clip(margin - e, 0.0, margin) / margin) ** 2
    return recentre, edge


def dwell_at(raw, starts, stops, fs, tau):
    """The simulator's leaky integral of ``raw`` from each ``start`` (first value held).

    Evaluated at sample ``stop - 1`` of each (start, stop) pair.
    """
    a = 1.0 - np.exp(-1.0 / (fs * tau))
    out = np.empty(len(stops))
    for i, (s, t) in enumerate(zip(starts, stops, strict=True)):
        x = raw[s:t]
        w = a * (1.0 - a) ** np.arange(x.size - 1, -1, -1)
        w[0] = (1.0 - a) ** (x.size - 1)  # the held first value
        out[i] = w @ x
    return out


def segment_starts(rec, index):
    """First sample of the movement-free segment each sample ``index`` lies in."""
    ends = np.asarray(rec.metadata["true_ends"], dtype=int)
    k = np.searchsorted(ends, index, side="right")
    return np.where(k > 0, ends[np.maximum(k - 1, 0)], 0)


def features(recs, anchors, fs, *, params, since, reframe, include_reframe=True):
    """``log(1e-3 + drive)`` at the lags, per anchor; ``since``: None (from the movement) or s."""
    lags = [int(round(s * fs)) for s in LAGS_S]
    out = [[] for _ in range(anchors.recording.size)]
    by_name = {r.name: r for r in recs}
    for name in np.unique(anchors.recording):
        idx = np.flatnonzero(anchors.recording == name)
        rec = by_name[name]
        truth = rec.metadata["surgeon_parameters"]
        cols = []
        for lag in lags:
            stop = anchors.anchor_index[idx] - lag
            seg = segment_starts(rec, stop - 1)
            start = seg if since is None else np.maximum(seg, stop - int(round(since * fs)))
            for p in params:
                dz = truth["recentre"]["dead_zone"] if p == "true" else p["dead_zone"]
                mg = truth["edge"]["margin"] if p == "true" else p["margin"]
                t_r = truth["recentre"]["dwell_s"] if p == "true" else p["dwell_s"]
                t_e = truth["edge"]["dwell_s"] if p == "true" else p["dwell_s"]
                rc, ed = raw_drives(rec, dz, mg)
                cols.append(dwell_at(rc, start, stop, fs, t_r))
                cols.append(dwell_at(ed, start, stop, fs, t_e))
            if include_reframe:
                cols.append(reframe[name][stop - 1])
        block = np.log(1e-3 + np.column_stack(cols))
        for j, i in enumerate(idx):
            out[i] = block[j]
    return np.asarray(out)


def travel(recs, anchors, fs, span):
    """The tools' travel over the last ``span`` s (not before the last camera movement).

    Per anchor: log net displacement of the working point, its straightness (net over
    path length) and the cosine between the two tips' displacements: the visible trace
    of a move to a new working site (DwellFeatures computes the same inside a window).
    """
    by_name = {r.name: r for r in recs}
    out = np.zeros((anchors.recording.size, 3))
    for name in np.unique(anchors.recording):
        idx = np.flatnonzero(anchors.recording == name)
        rec = by_name[name]
        stop = anchors.anchor_index[idx]
        start = np.maximum(segment_starts(rec, stop - 1), stop - int(round(span * fs)))
        tips = rec.position[:, :2]
        wp = tips.mean(axis=1)
        for i, s, t in zip(idx, start, stop, strict=True):
            net = np.linalg.norm(wp[t - 1] - wp[s])
            path = np.linalg.norm(np.diff(wp[s:t], axis=0), axis=1).sum()
            d = tips[t - 1] - tips[s]
            norm = np.linalg.norm(d, axis=1).prod()
            out[i] = [np.log(1e-4 + net), net / path if path > 0 else 0.0,
                      d[0] @ d[1] / norm if norm > 0 else 0.0]
    return out


def reframe_drives(recs, fs):
    """Each recording's reframe drive, recovered from the recorded intensity."""
    out, bad, free_total = {}, 0, 0
    for rec in recs:
        meta = rec.metadata
        rates, truth = meta["mechanism_rates"], meta["surgeon_parameters"]
        rc, ed = raw_drives(rec, truth["recentre"]["dead_zone"], truth["edge"]["margin"])
        n = rec.n_samples
        lam = np.asarray(meta["decision_intensity"])
        phi_r = np.zeros(n)
        phi_e = np.zeros(n)
        # integrate each segment once (cheaper than dwell_at per sample)
        bounds = np.unique(np.concatenate([[0], meta["true_ends"], [n]]))
        for s, t in zip(bounds[:-1], bounds[1:], strict=True):
            for raw, tau, dst in ((rc, truth["recentre"]["dwell_s"], phi_r),
                                  (ed, truth["edge"]["dwell_s"], phi_e)):
                a = 1.0 - np.exp(-1.0 / (fs * tau))
                zi = np.array([(1.0 - a) * raw[s]])
                dst[s:t] = signal.lfilter([a], [1.0, -(1.0 - a)], raw[s:t], zi=zi)[0]
        known = (rates.get("recentre", 0.0) * phi_r + rates.get("edge", 0.0) * phi_e
                 + rates.get("unprompted", 0.0))
        r_f = rates.get("reframe", 0.0)
        phi_f = np.clip((lam - known) / r_f, 0.0, None) if r_f > 0 else np.zeros(n)
        free = lam > 0
        # check: the recovered reframe drive is exp(-t/T), so at most 1
        bad += int(np.sum(phi_f[free] > 1.001))
        free_total += int(free.sum())
        out[rec.name] = phi_f
    return out, (bad, free_total)


def loso(X, y, groups, splits):
    rows = []
    for train, test in splits:
        model = make_pipeline(StandardScaler(), LogisticRegression(
            C=1.0, class_weight="balanced", max_iter=5000))
        model.fit(X[train], y[train])
        rows.append((balanced_accuracy_score(y[test], model.predict(X[test])),
                     roc_auc_score(y[test], model.predict_proba(X[test])[:, 1])))
    return np.array(rows)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--coupling", type=float, default=1.0)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--folds", type=int, default=7)
    parser.add_argument("--history", type=float, default=2.0)
    add_out_argument(parser, "ceiling_gap")
    args = parser.parse_args()

    recs = simulate_recordings(coupling=args.coupling, random_state=args.seed)
    fs = recs[0].fs
    labeller = HorizonLabeller(history=args.history, movements="metadata",
                               random_state=args.seed)
    _, y, groups = labeller.fit_resample(recs)
    anchors = labeller.anchors_
    splits = list(GroupKFold(n_splits=args.folds).split(y, y, groups))
    oracle = oracle_scores(labeller)
    reframe, (bad, free) = reframe_drives(recs, fs)
    print(f"{len(y)} anchors, {int(y.sum())} positives, coupling {args.coupling}, "
          f"history {args.history} s; recovered reframe drive > 1.001 on {bad} of {free} "
          "decision-eligible samples (0 if the recomputed drives are the simulator's; "
          "a few where the 0.02-mm camera jitter meets a huge calibrated edge rate)")
    for mech in ("recentre", "edge", "reframe"):
        rates = [r.metadata["mechanism_rates"].get(mech, 0.0) for r in recs]
        print(f"calibrated {mech} rate per recording: {min(rates):.3g} to {max(rates):.3g} /s")
    since = segment_starts_since(recs, anchors, fs)
    print(f"seconds from the last camera movement (or the start) to the anchor: median "
          f"{np.median(since):.1f}, positives {np.median(since[y == 1]):.1f}; "
          f"{np.mean(since > 4):.0%} of anchors lie > 4 s after it")

    table = []
    ceil = np.array([bayes_ceiling(y[t], oracle[t], base_rate=y.mean()) for _, t in splits])
    table.append(("oracle (Bayes ceiling)", ceil))
    lam_cols = []
    by_name = {r.name: r for r in recs}
    for lag in LAGS_S:
        col = np.empty(len(y))
        for name in np.unique(anchors.recording):
            i = np.flatnonzero(anchors.recording == name)
            intensity = np.asarray(by_name[name].metadata["decision_intensity"])
            col[i] = intensity[anchors.anchor_index[i] - int(round(lag * fs)) - 1]
        lam_cols.append(np.log(1e-6 + col))
    table.append(("true intensity (rates, parameters, sub-task)",
                  loso(np.column_stack(lam_cols), y, groups, splits)))
    runs = [
        ("true drives, true parameters, from the movement", ["true"], None, True),
        ("  ... without reframe (sub-task start hidden)", ["true"], None, False),
        ("typical parameters, from the movement, no reframe", [TYPICAL], None, False),
        ("true parameters, last 2 s, no reframe", ["true"], 2.0, False),
        ("typical parameters, last 2 s, no reframe", [TYPICAL], 2.0, False),
        ("typical parameters, last 4 s, no reframe", [TYPICAL], 4.0, False),
        ("typical parameters, last 2 s, sub-task start known", [TYPICAL], 2.0, True),
    ]
    grid = [{"dead_zone": dz, "margin": mg, "dwell_s": t}
            for dz, mg in zip(GRID["dead_zone"], np.resize(GRID["margin"], 5), strict=True)
            for t in GRID["dwell_s"]]
    runs += [("grid of parameters, last 2 s, no reframe", grid, 2.0, False),
             ("grid of parameters, from the movement, no reframe", grid, None, False)]
    for label, params, window, with_reframe in runs:
        X = features(recs, anchors, fs, params=params, since=window, reframe=reframe,
                     include_reframe=with_reframe)
        table.append((label, loso(X, y, groups, splits)))
        print(f"  {label}: {table[-1][1][:, 0].mean():.3f}", flush=True)
    # the visible trace of the hidden sub-task start, over longer and longer spans
    typical = features(recs, anchors, fs, params=[TYPICAL], since=2.0, reframe=reframe,
                       include_reframe=False)
    for span in (2.0, 4.0, 8.0):
        X = np.column_stack([typical, travel(recs, anchors, fs, span)])
        label = f"typical parameters, last 2 s + tool travel over the last {span:g} s"
        table.append((label, loso(X, y, groups, splits)))
        print(f"  {label}: {table[-1][1][:, 0].mean():.3f}", flush=True)

    print("\n| information | balanced accuracy | ROC AUC |")
    print("|---|---|---|")
    rows = [{"information": label.strip(), "balanced accuracy": msd(r[:, 0]),
             "ROC AUC": msd(r[~np.isnan(r[:, 1]), 1])} for label, r in table]
    for row in rows:
        print("| " + " | ".join(row.values()) + " |")
    write_results(args.out, rows,
                  notes=(f"balanced logistic regressions on the simulator's mechanism drives, "
                         f"{args.folds} folds by surgeon, the anchors of compare_models.py "
                         f"(coupling {args.coupling:g}, seed {args.seed}, history "
                         f"{args.history:g} s); mean ± sd over folds"),
                  settings=vars(args) | {"out": str(args.out)},
                  folds={label.strip(): r for label, r in table})


def segment_starts_since(recs, anchors, fs):
    by_name = {r.name: r for r in recs}
    since = np.empty(anchors.recording.size)
    for name in np.unique(anchors.recording):
        i = np.flatnonzero(anchors.recording == name)
        a = anchors.anchor_index[i]
        since[i] = (a - segment_starts(by_name[name], a - 1)) / fs
    return since


if __name__ == "__main__":
    main()
