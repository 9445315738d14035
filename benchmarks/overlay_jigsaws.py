"""The camera overlay on real kinematics: factory models on JIGSAWS with a simulated camera.

Usage (from the repository root)::

    python benchmarks/overlay_jigsaws.py /data/JIGSAWS/Suturing /data/JIGSAWS/Knot_Tying
    python benchmarks/overlay_jigsaws.py --constructed             # constructed kinematics
    python benchmarks/overlay_jigsaws.py --constructed --models dwell-hgb --seeds 0 1 2
    python benchmarks/overlay_jigsaws.py --constructed --margin 0 --ablate   # main's labelling
    python benchmarks/overlay_jigsaws.py --constructed --scenario mechanisms --movements metadata

Data: the recordings of ``skcam.io.read_jigsaws(path, fs=--fs)`` for each path (or,
with ``--constructed``, smooth random-walk kinematics built here: 2 arms at 50 Hz,
active/idle bouts, a working site that drifts, gripper open-close cycles; no JIGSAWS
copy is needed), each given a camera controller by
``skcam.datasets.overlay_camera(scenario="independent")``: Poisson onsets (``--rate``
per minute) after a 2-s refractory, 0.6-2.5-s movements during which the instruments
are frozen. Camera timing is independent of the kinematics, so every model must score
at chance: this is the negative control on real instrument motion.

The anchors come from ``HorizonLabeller(horizon=0, history=2 s, movements=...)``
(``--movements detect``, the default, finds the movements on the camera trajectory as
for real data; ``metadata`` reads the overlay's true ones), grouped by surgeon; every
model is ``skcam.make_camera_pipeline(name)``, refitted per training fold of
``GroupKFold(--folds)`` and scored on the held-out surgeons' anchors: balanced accuracy
of ``predict``, pooled over the folds, beside its binomial standard error at chance,
``0.25 * sqrt(1 / n_pos + 1 / n_neg)`` (the Bayes ceiling of this scenario is chance),
and ROC AUC. ``--ablate`` adds dwell-hgb's classifier on each group of its features
(window statistics, geometry summaries, DwellFeatures and its parts; the features are
unfitted transforms, so they are computed once). ``positives_ending_frozen``: the share
of positive windows whose last sample shows the instruments already frozen by the
movement they are to predict. Writes ``--out`` (default
``benchmarks/results/overlay_jigsaws.csv``) and its JSON sidecar.

``--scenario mechanisms`` overlays simulator v3's controller instead
(``overlay_camera(scenario="mechanisms", coupling=--coupling, task=--task)``): camera
timing follows the recorded motion, and the table adds the oracle's and the
population's Bayes ceilings on the same anchors (``--movements metadata``: the true
onsets, for which they are exact). The controller draws traits per level: JIGSAWS's
intermediate surgeons are read as ``--intermediate``; surgeons of unknown level (the
constructed ones) alternate expert and novice in the order of their names.
"""

import argparse
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402
from scipy import signal  # noqa: E402
from sklearn.base import clone  # noqa: E402
from sklearn.metrics import balanced_accuracy_score, roc_auc_score  # noqa: E402
from sklearn.model_selection import GroupKFold  # noqa: E402
from threadpoolctl import threadpool_limits  # noqa: E402

from skcam import make_camera_pipeline  # noqa: E402
from skcam.datasets import Recording, overlay_camera  # noqa: E402
from skcam.labelling import HorizonLabeller, bayes_ceiling, oracle_scores  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import add_out_argument, fmt, msd, write_results  # noqa: E402

MODELS = ["dwell-hgb", "dwell-logreg", "features-hgb", "features-logreg", "geometry-logreg"]


def _lowpass(rng, n, fs, cutoff, shape):
    sos = signal.butter(2, cutoff, fs=fs, output="sos")
    out = signal.sosfiltfilt(sos, rng.standard_normal((n, *shape)), axis=0)
    return out / out.std(axis=0, keepdims=True)


def constructed_kinematics(n_surgeons=7, n_trials=8, duration=300.0, fs=50.0, random_state=0):
    """Unlabelled JIGSAWS-like recordings: 2 arms, camera-frame positions, no camera.

    Each tool tip tracks a working site (drifting ~1.5 cm, slow) with band-limited
    (1.5 Hz) velocity whose amplitude switches between active (~12 mm/s per axis) and
    idle (~1 mm/s) bouts of exponential length (2.2 s / 1.0 s); the tips sit 3-5 cm
    either side of the site at ~10 cm depth; the gripper opens and closes ~5 times a
    minute. Surgeon ``S{i}`` performs ``n_trials`` trials.
    """
    rng = np.random.RandomState(random_state)
    n = int(round(duration * fs))
    dt = 1.0 / fs
    recordings = []
    for s in range(n_surgeons):
        speed = rng.uniform(0.7, 1.3)  # the surgeon's pace
        for k in range(n_trials):
            site = 0.015 * _lowpass(rng, n, fs, 0.02, (3,)) * [1.0, 1.0, 0.5]
            position = np.empty((n, 2, 3))
            gripper = np.empty((n, 2))
            for arm in range(2):
                lengths = rng.exponential(np.tile([2.2, 1.0], n // 50 + 4)) * fs
                bouts = np.repeat(np.arange(lengths.size), np.maximum(1, lengths.astype(int)))[:n]
                scale = 0.012 * speed * rng.lognormal(-0.2, 0.5, bouts.max() + 1)
                amp = np.where(bouts % 2 == 0, scale[bouts], 0.001)
                velocity = amp[:, None] * _lowpass(rng, n, fs, 1.5, (3,))
                target = site + [(2 * arm - 1) * rng.uniform(0.03, 0.05), 0.0, 0.1]
                # Ornstein-Uhlenbeck pull towards the site, 1/s: p += dt (v + target - p)
                position[:, arm] = signal.lfilter([dt], [1.0, dt - 1.0], velocity + target,
                                                  axis=0, zi=(1 - dt) * target[:1])[0]
                level = np.zeros(n)
                for t0 in np.sort(rng.uniform(0, duration, rng.poisson(5 * duration / 60) + 1)):
                    i0, i1 = int(t0 * fs), int((t0 + 0.6) * fs)
                    level[i0:i1] = rng.uniform(0.1, 0.55)
                    level[i1:i1 + int(rng.uniform(1, 4) * fs)] = rng.uniform(-1.3, -0.6)
                kernel = np.ones(int(0.2 * fs)) / int(0.2 * fs)
                gripper[:, arm] = np.convolve(level, kernel, mode="same")
            recordings.append(Recording(
                position=position, gripper=gripper, camera=np.zeros((n, 3)), fs=fs,
                surgeon=f"S{s + 1}", expertise="unknown", task="constructed",
                name=f"S{s + 1}/trial{k + 1}",
                metadata={"labelled": False, "source": "benchmarks/overlay_jigsaws.py"}))
    return recordings


def levelled(recordings, intermediate="novice"):
    """The recordings with a level simulator v3 has traits for: JIGSAWS's own (its
    intermediates read as ``intermediate``), constructed surgeons' alternating."""
    order = {name: i for i, name in enumerate(sorted({r.surgeon for r in recordings}))}
    out = []
    for r in recordings:
        level = r.expertise
        if level == "intermediate":
            level = intermediate
        elif level not in ("expert", "novice"):  # no level known: alternate by surgeon
            level = "novice" if order[r.surgeon] % 2 else "expert"
        out.append(Recording(position=r.position, gripper=r.gripper, camera=r.camera,
                             fs=r.fs, surgeon=r.surgeon, expertise=level, task=r.task,
                             name=r.name, metadata=dict(r.metadata)))
    return out


def result_row(anchors, model, ba, fold_sd="", auc="", seconds=""):
    """One table row: a model's scores beside what its seed's anchors share."""
    se = anchors["se"]
    return {"seed": anchors["seed"], "model": model, "movements": anchors["movements"],
            "margin": anchors["margin"], "balanced_accuracy": fmt(ba), "fold_sd": fold_sd,
            "auc": auc, "chance_se": fmt(se), "z": fmt((ba - 0.5) / se, 1),
            "positives_ending_frozen": fmt(anchors["frozen"]),
            "longest_frozen_tail_s": fmt(anchors["longest_s"], 2),
            "positives": anchors["positives"], "negatives": anchors["negatives"],
            "seconds": seconds}


def grouped_scores(X, y, groups, model, *, fs, folds, seed):
    """Balanced accuracy and AUC of ``model`` over grouped folds (pooled predictions)."""
    pred = np.empty(y.size, dtype=int)
    proba = np.empty(y.size)
    per_fold = []
    for train, test in GroupKFold(n_splits=folds).split(X, y, groups):
        pipe = make_camera_pipeline(model, fs=fs, random_state=seed)
        with threadpool_limits(1):
            est = clone(pipe).fit(X[train], y[train])
        pred[test] = est.predict(X[test])
        proba[test] = est.predict_proba(X[test])[:, 1]
        per_fold.append(balanced_accuracy_score(y[test], pred[test]))
    return balanced_accuracy_score(y, pred), roc_auc_score(y, proba), per_fold


def chance_se(y):
    """Binomial standard error of balanced accuracy at chance, from the test windows."""
    n_pos, n_neg = int((y == 1).sum()), int((y == 0).sum())
    # (TPR + TNR) / 2 of guesses independent of the windows, each 1 with probability 1/2
    return 0.25 * np.sqrt(1.0 / n_pos + 1.0 / n_neg)


def frozen_tails(labeller, recordings):
    """Share of positive windows whose last sample shows the instruments frozen, and the
    longest frozen run at a positive window's end (samples): how late the latest onset
    was found."""
    byname = {rec.name: rec for rec in recordings}
    a = labeller.anchors_
    rows = np.flatnonzero(a.label == 1)
    runs = []
    for i in rows:
        # source_index repeats while the overlay holds the instruments (frozen samples)
        steps = np.diff(byname[a.recording[i]].metadata["source_index"][:a.anchor_index[i]])
        moving = np.flatnonzero(steps != 0)
        runs.append(steps.size - 1 - moving[-1] if moving.size else steps.size)
    runs = np.asarray(runs)
    return float(np.mean(runs > 0)), int(runs.max(initial=0))


#: Feature groups of dwell-hgb for --ablate: name -> test on the feature's name.
GROUPS = {
    "statistics": lambda n: n.startswith("statistics__"),
    "geometry": lambda n: n.startswith("geometry__"),
    "dwell": lambda n: n.startswith("dwell__"),
    "dwell offcentre+edge": lambda n: n.startswith(("dwell__offcentre", "dwell__edge")),
    "dwell travel+cosine": lambda n: n.startswith(("dwell__wp_", "dwell__tips_")),
}


def ablation(X, y, groups, *, fs, folds, seed):
    """Balanced accuracy of dwell-hgb's classifier on each feature group alone."""
    from sklearn.pipeline import Pipeline

    pipe = make_camera_pipeline("dwell-hgb", fs=fs, random_state=seed)
    features = Pipeline(pipe.steps[:-1]).fit(X)
    F, names = features.transform(X), list(features[-1].get_feature_names_out())
    out = {}
    for label, keep in {"all": lambda n: True, **GROUPS}.items():
        cols = [j for j, n in enumerate(names) if keep(n)]
        pred = np.empty(y.size, dtype=int)
        with threadpool_limits(1):
            for train, test in GroupKFold(n_splits=folds).split(F, y, groups):
                est = clone(pipe.steps[-1][1]).fit(F[train][:, cols], y[train])
                pred[test] = est.predict(F[test][:, cols])
        out[label] = (balanced_accuracy_score(y, pred), len(cols))
    return out


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("path", nargs="*", type=Path,
                        help="JIGSAWS kinematics files or (task) folders")
    parser.add_argument("--fs", type=float, default=50.0,
                        help="rate the JIGSAWS kinematics are interpolated to (Hz)")
    parser.add_argument("--ablate", action="store_true",
                        help="also dwell-hgb on each feature group alone")
    parser.add_argument("--constructed", action="store_true",
                        help="constructed kinematics instead of a JIGSAWS folder")
    parser.add_argument("--models", nargs="+", default=MODELS)
    parser.add_argument("--seeds", nargs="+", type=int, default=[0])
    parser.add_argument("--folds", type=int, default=7)
    parser.add_argument("--rate", type=float, default=3.0, help="onsets per minute")
    parser.add_argument("--movements", choices=["detect", "metadata"], default="detect")
    parser.add_argument("--negatives", type=int, default=20, help="negatives per positive")
    parser.add_argument("--margin", type=float, default=None,
                        help="HorizonLabeller's margin, s (default: the labeller's)")
    parser.add_argument("--scenario", choices=["independent", "mechanisms"],
                        default="independent", help="overlay_camera's scenario")
    parser.add_argument("--coupling", type=float, default=1.0,
                        help="--scenario mechanisms: the controller's coupling")
    parser.add_argument("--task", default="simulated_cuff_closure",
                        help="--scenario mechanisms: the paper task whose rates it uses")
    parser.add_argument("--intermediate", choices=["expert", "novice"], default="novice",
                        help="--scenario mechanisms: the level of JIGSAWS's intermediates")
    add_out_argument(parser, "overlay_jigsaws")
    args = parser.parse_args(argv)
    if args.constructed == bool(args.path):
        parser.error("give a JIGSAWS folder or --constructed (not both)")
    rows, folds_out = [], {}
    for seed in args.seeds:
        if args.constructed:
            source = constructed_kinematics(random_state=seed)
        else:
            from skcam.io import read_jigsaws

            source = [rec for path in args.path for rec in read_jigsaws(path, fs=args.fs)]
        if args.scenario == "independent":
            recs = overlay_camera(source, movements_per_min=args.rate, random_state=seed)
        else:
            recs = overlay_camera(levelled(source, args.intermediate), "mechanisms",
                                  coupling=args.coupling, task=args.task, random_state=seed)
        margin = {} if args.margin is None else {"margin": args.margin}
        labeller = HorizonLabeller(horizon=0.0, history=2.0, movements=args.movements,
                                   negatives_per_positive=args.negatives, random_state=seed,
                                   **margin)
        X, y, groups = labeller.fit_resample(recs)
        fs = labeller.fs_
        se = chance_se(y)
        frozen, longest = frozen_tails(labeller, recs)
        print(f"seed {seed}: {len(recs)} recordings, {int(y.sum())} positives, "
              f"{int((y == 0).sum())} negatives, {len(set(groups))} surgeons; chance SE "
              f"{se:.3f}; {100 * frozen:.1f} % of positive windows end frozen (at most "
              f"{longest} samples, {longest / fs:.2f} s)", flush=True)
        anchors = {"seed": seed, "movements": args.movements, "margin": labeller.margin,
                   "se": se, "frozen": frozen, "longest_s": longest / fs,
                   "positives": int(y.sum()), "negatives": int((y == 0).sum())}
        if args.scenario == "mechanisms" and args.movements == "metadata":
            for which in ("oracle", "population"):
                ba, auc = bayes_ceiling(y, oracle_scores(labeller, ceiling=which))
                print(f"  Bayes ceiling ({which}) balanced accuracy {ba:.3f}, AUC {auc:.3f}")
                rows.append(result_row(anchors, f"Bayes ceiling ({which})", ba, auc=fmt(auc)))
        for model in args.models:
            start = time.perf_counter()
            ba, auc, per_fold = grouped_scores(X, y, groups, model, fs=fs, folds=args.folds,
                                               seed=seed)
            secs = time.perf_counter() - start
            print(f"  {model:18s} balanced accuracy {ba:.3f} (folds {msd(per_fold)}), "
                  f"AUC {auc:.3f}, {(ba - 0.5) / se:+.1f} SE, {secs:.0f} s", flush=True)
            rows.append(result_row(anchors, model, ba,
                                   fold_sd=fmt(float(np.std(per_fold, ddof=1))),
                                   auc=fmt(auc), seconds=fmt(secs, 0)))
            folds_out[f"{seed}/{model}"] = per_fold
        if args.ablate:
            for label, (ba, n_cols) in ablation(X, y, groups, fs=fs, folds=args.folds,
                                                seed=seed).items():
                print(f"  dwell-hgb [{label}] ({n_cols} features) balanced accuracy "
                      f"{ba:.3f}, {(ba - 0.5) / se:+.1f} SE", flush=True)
                rows.append(result_row(anchors, f"dwell-hgb [{label}]", ba))
    what = ("scenario 'independent': chance is the ceiling" if args.scenario == "independent"
            else f"scenario 'mechanisms', coupling {args.coupling:g}, rates of {args.task}")
    write_results(args.out, rows, notes="Factory models on overlaid kinematics "
                  f"(overlay_camera, {what}), "
                  f"{'constructed' if args.constructed else 'JIGSAWS'} kinematics.",
                  folds=folds_out, data="constructed" if args.constructed else str(args.path))


if __name__ == "__main__":
    main()
