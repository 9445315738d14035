"""The camera overlay on real kinematics: factory models on JIGSAWS with a simulated camera.

Usage (from the repository root)::

    python benchmarks/overlay_jigsaws.py raw/suturing raw/knot_tying raw/needle_passing
    python benchmarks/overlay_jigsaws.py --constructed             # constructed kinematics
    python benchmarks/overlay_jigsaws.py --constructed --models dwell-hgb --seeds 0 1 2
    python benchmarks/overlay_jigsaws.py --constructed --margin 0 --ablate   # main's labelling
    python benchmarks/overlay_jigsaws.py raw/* --scenario mechanisms --movements metadata
    python benchmarks/overlay_jigsaws.py --constructed --constructed-size 3 2 120  # a smoke run

Data: the recordings of ``skcam.io.read_jigsaws(path, fs=--fs)`` for each path (JIGSAWS
task folders, e.g. the ``raw/`` folders of a public copy; empty or unreadable trial
files are skipped with a warning naming them) or, with ``--constructed``, smooth
random-walk kinematics built here (2 arms at 50 Hz, active/idle bouts, a working site
that drifts, gripper open-close cycles; no JIGSAWS copy is needed; ``--constructed-size
SURGEONS TRIALS SECONDS``, default 7 8 300), each given a camera controller by
``skcam.datasets.overlay_camera``.

Scenario ``independent`` (the default, the negative control): Poisson onsets
(``--rate`` per minute) after a 2-s refractory, 0.6-2.5-s movements during which the
instruments are frozen. Camera timing is independent of the kinematics, so every model
must score at chance at the window level and no better than random alarms at each
recording's own movement rate at the event level.

Scenario ``mechanisms``: simulator v3's controller
(``overlay_camera(scenario="mechanisms", coupling=--coupling, task=--task)``): camera
timing follows the recorded motion, and with ``--movements metadata`` (the true onsets,
for which they are exact) the table adds the oracle's and the population's Bayes
ceilings on the same windows and, at the event level, on the same held-out recordings
(``skcam.metrics.event_ceiling``). The controller draws traits per level, one level per
surgeon: JIGSAWS's levels from its meta files (a trial missing from them takes its
surgeon's level from the surgeon's other trials; a surgeon whose trials carry two levels
is an error naming the surgeon), its intermediate surgeons read as ``--intermediate``;
surgeons with no level at all (the constructed ones) alternate expert and novice in the
order of their names.

Evaluation: ``skcam.workflow.compare_models`` with ``HorizonLabeller(horizon=0, history=2
s, movements=--movements, negatives_per_positive=--negatives)`` (``--movements detect``,
the default, finds the movements on the camera trajectory as for real data;
``metadata`` reads the overlay's true ones), grouped by surgeon, leave one surgeon out
(``--folds N``: ``GroupKFold(N)``); every model is ``skcam.make_camera_pipeline(name)``
refitted per fold, beside the reactive tracking rule, a stratified guess and
rate-matched random alarms. Window level: accuracy on each fold's balanced held-out
windows (all positives, as many negatives; so balanced accuracy), pooled, beside its
binomial standard error at chance (``0.25 * sqrt(1 / n_pos + 1 / n_neg)``) and the z
score against it, TPR, TNR, ROC AUC, and (with ceilings) the share of the gain above
chance that the population ceiling allows (``ModelComparison.share``). Event level: each
held-out recording streamed through its fold's model (a tick every 5 samples), recall
of the movements with a lead of 0.25-1 s at 0.5, 1 and 2 false alarms per minute of
non-moving time (a threshold read off the pooled held-out curve), its standard error,
the curve's area, and a cross-fitted ``AlarmPolicy`` at 1 false alarm/min (its held-out
rate and recall). ``--ablate`` adds dwell-hgb's classifier on each group of its features
(window statistics, geometry summaries, DwellFeatures and its parts; the features are
unfitted transforms, so they are computed once), window level only: balanced accuracy
over all held-out anchors of the same grouped folds. ``positives_ending_frozen``: the
share of positive windows whose last sample shows the instruments already frozen by the
movement they are to predict. Writes ``--out`` (default
``benchmarks/results/overlay_jigsaws.csv``) and its JSON sidecar (every row of the
comparison, per fold).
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
from sklearn.metrics import balanced_accuracy_score  # noqa: E402
from sklearn.model_selection import GroupKFold, LeaveOneGroupOut  # noqa: E402
from threadpoolctl import threadpool_limits  # noqa: E402

from skcam import make_camera_pipeline  # noqa: E402
from skcam.datasets import Recording, overlay_camera  # noqa: E402
from skcam.labelling import HorizonLabeller  # noqa: E402
from skcam.workflow import compare_models  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import add_out_argument, fmt, surgeon_levels, write_results  # noqa: E402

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
    """The recordings with a level simulator v3 has traits for, one per surgeon.

    A surgeon's level is the one their recordings carry (JIGSAWS: the meta files; a
    trial missing from them takes its surgeon's), intermediates read as
    ``intermediate``; surgeons with no level at all (the constructed ones) alternate
    expert and novice in the order of their names. Two levels for one surgeon: a
    ValueError naming the surgeon.
    """
    levels = surgeon_levels(recordings)
    unknown = [s for s, level in levels.items() if level is None]
    for i, surgeon in enumerate(unknown):  # no level known: alternate by surgeon
        levels[surgeon] = "novice" if i % 2 else "expert"
    levels = {s: intermediate if level == "intermediate" else level
              for s, level in levels.items()}
    return [Recording(position=r.position, gripper=r.gripper, camera=r.camera,
                      fs=r.fs, surgeon=r.surgeon, expertise=levels[r.surgeon], task=r.task,
                      name=r.name, metadata=dict(r.metadata)) for r in recordings]


RATES = (0.5, 1.0, 2.0)  # false alarms per minute at which recall is read


def result_row(anchors, model, kind, **figures):
    """One table row: a comparison row's figures beside what its seed's anchors share."""
    row = {"seed": anchors["seed"], "model": model, "kind": kind,
           "movements": anchors["movements"], "margin": anchors["margin"],
           "balanced_accuracy": "", "fold_sd": "", "auc": "", "chance_se": "", "z": "",
           "tpr": "", "tnr": "", "share_of_ceiling": "",
           **{f"recall@{r:g}": "" for r in RATES}, "recall_se@1": "", "event_area": "",
           "policy_false_alarms_per_min": "", "policy_recall": "",
           "positives_ending_frozen": fmt(anchors["frozen"]),
           "longest_frozen_tail_s": fmt(anchors["longest_s"], 2),
           "positives": anchors["positives"], "negatives": anchors["negatives"],
           "test_windows": "", "onsets": "", "fit_seconds": ""}
    unknown = set(figures) - set(row)
    if unknown:
        raise KeyError(f"not columns of the table: {sorted(unknown)}")
    row.update(figures)
    return row


def chance_se(n_pos, n_neg):
    """Binomial standard error of balanced accuracy at chance, from the test windows."""
    # (TPR + TNR) / 2 of guesses independent of the windows, each 1 with probability 1/2
    return 0.25 * np.sqrt(1.0 / n_pos + 1.0 / n_neg)


def comparison_rows(comparison, anchors):
    """The table's rows of one seed's :class:`~skcam.workflow.ModelComparison`."""
    has_ceiling = any(r["kind"] == "ceiling" for r in comparison.rows)
    rows = []
    for r in comparison.rows:
        figures = {}
        if r["confusion"] is not None or r["kind"] == "ceiling":
            ba = r["accuracy"]
            if r["confusion"] is not None:
                (tn, fp), (fn, tp) = r["confusion"]
                se = chance_se(fn + tp, tn + fp)
            else:  # a ceiling: the same windows as the models'
                se = 0.5 / np.sqrt(comparison.n_windows)
            figures.update(balanced_accuracy=fmt(ba), auc=fmt(r.get("auc")),
                           chance_se=fmt(se), z=fmt((ba - 0.5) / se, 1),
                           tpr=fmt(r["tpr"]), tnr=fmt(r["tnr"]),
                           test_windows=comparison.n_windows)
            if len(r["accuracy_folds"]) > 1:
                figures["fold_sd"] = fmt(float(np.std(r["accuracy_folds"], ddof=1)))
            if has_ceiling and r["kind"] != "ceiling":
                figures["share_of_ceiling"] = fmt(comparison.share(r["model"])[0], 2)
        recall = {f"recall@{k}": fmt(v) for k, v in r["recall"].items()}
        if any(recall.values()):
            figures.update(recall, **{"recall_se@1": fmt(r["recall_se"].get("1")),
                                      "event_area": fmt(r.get("area")),
                                      "onsets": comparison.n_onsets})
        if r.get("policy"):
            figures.update(policy_false_alarms_per_min=fmt(
                r["policy"]["false_alarms_per_minute"], 2),
                policy_recall=fmt(r["policy"]["recall"]))
        if r["kind"] != "ceiling":
            figures["fit_seconds"] = fmt(r["fit_seconds"], 0)
        rows.append(result_row(anchors, r["model"], r["kind"], **figures))
    return rows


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


def ablation(X, y, groups, *, fs, cv, seed):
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
            for train, test in cv.split(F, y, groups):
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
    parser.add_argument("--constructed-size", nargs=3, type=float, default=(7, 8, 300.0),
                        metavar=("SURGEONS", "TRIALS", "SECONDS"),
                        help="--constructed: surgeons, trials per surgeon, seconds a trial")
    parser.add_argument("--models", nargs="+", default=MODELS)
    parser.add_argument("--seeds", nargs="+", type=int, default=[0])
    parser.add_argument("--folds", type=int, default=None,
                        help="GroupKFold folds (default: leave one surgeon out)")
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
    parser.add_argument("--no-event-level", action="store_true",
                        help="window level only (no streaming of the held-out recordings)")
    parser.add_argument("--n-jobs", type=int, default=None,
                        help="compare_models' parallel (model, fold) cells")
    add_out_argument(parser, "overlay_jigsaws")
    args = parser.parse_args(argv)
    if args.constructed == bool(args.path):
        parser.error("give a JIGSAWS folder or --constructed (not both)")
    n_surgeons, n_trials, seconds = args.constructed_size
    rows, details = [], {}
    started = time.perf_counter()
    for seed in args.seeds:
        t0 = time.perf_counter()
        if args.constructed:
            source = constructed_kinematics(int(n_surgeons), int(n_trials), seconds,
                                            random_state=seed)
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
        ceiling = args.scenario == "mechanisms" and args.movements == "metadata"
        comparison = compare_models(
            recs, args.models, labeller=labeller, cv=args.folds, rates=RATES,
            event_level=not args.no_event_level, ceiling=ceiling, n_jobs=args.n_jobs,
            random_state=seed, progress=sys.stdout)
        fitted = comparison.labeller
        y = np.asarray(fitted.anchors_.label)
        frozen, longest = frozen_tails(fitted, recs)
        fs = fitted.fs_
        print(f"seed {seed}: {len(recs)} recordings, {int(y.sum())} positives, "
              f"{int((y == 0).sum())} negatives, {len({r.surgeon for r in recs})} surgeons, "
              f"{len(comparison.folds)} folds; {100 * frozen:.1f} % of positive windows end "
              f"frozen (at most {longest} samples, {longest / fs:.2f} s); "
              f"{time.perf_counter() - t0:.0f} s", flush=True)
        print(comparison.format(confusion=False), flush=True)
        anchors = {"seed": seed, "movements": args.movements, "margin": fitted.margin,
                   "frozen": frozen, "longest_s": longest / fs,
                   "positives": int(y.sum()), "negatives": int((y == 0).sum())}
        rows += comparison_rows(comparison, anchors)
        details[str(seed)] = comparison.to_dict()
        if args.ablate:
            X, y, groups = fitted.fit_resample(recs)
            cv = LeaveOneGroupOut() if args.folds is None else GroupKFold(args.folds)
            for label, (ba, n_cols) in ablation(X, y, groups, fs=fs, cv=cv,
                                                seed=seed).items():
                se = chance_se(int(y.sum()), int((y == 0).sum()))
                print(f"  dwell-hgb [{label}] ({n_cols} features) balanced accuracy "
                      f"{ba:.3f}, {(ba - 0.5) / se:+.1f} SE", flush=True)
                rows.append(result_row(anchors, f"dwell-hgb [{label}]", "ablation",
                                       balanced_accuracy=fmt(ba), chance_se=fmt(se),
                                       z=fmt((ba - 0.5) / se, 1)))
    total = time.perf_counter() - started
    print(f"{total:.0f} s in all", flush=True)
    what = ("scenario 'independent': chance is the ceiling" if args.scenario == "independent"
            else f"scenario 'mechanisms', coupling {args.coupling:g}, rates of {args.task}")
    write_results(args.out, rows, notes="Factory models on overlaid kinematics "
                  f"(overlay_camera, {what}), "
                  f"{'constructed' if args.constructed else 'JIGSAWS'} kinematics; "
                  "skcam.workflow.compare_models, grouped by surgeon "
                  f"({'leave one surgeon out' if args.folds is None else f'{args.folds} folds'})"
                  "; window level on balanced held-out windows, event level: recall with a "
                  "lead of 0.25-1 s at false alarms per minute of non-moving time.",
                  settings={k: (str(v) if isinstance(v, Path) else v)
                            for k, v in vars(args).items() if k not in ("path", "out")},
                  comparisons=details, seconds=round(total, 1),
                  data="constructed" if args.constructed else [str(p) for p in args.path])


if __name__ == "__main__":
    main()
