"""Command line: ``skcam demo`` (the end-to-end run) and ``skcam study`` (the paper's study)."""

import argparse
import inspect
import json
import sys
import time
from pathlib import Path

from sklearn.metrics import accuracy_score
from sklearn.model_selection import GroupShuffleSplit

from .datasets import simulate_recordings
from .labelling import HorizonLabeller
from .metrics import (
    confusion_table,
    format_confusion_table,
    true_negative_rate,
    true_positive_rate,
)
from .model_selection import balanced_subset


def demo(seed=0, model="lstm-ensemble", n_estimators=None, duration=None, quick=False,
         out=sys.stdout):
    """Simulate, label, split by surgeon, fit a model and print the paper's metrics.

    The model comes from :func:`skcam.make_camera_pipeline`; beside its scores the demo
    prints the simulator's Bayes ceiling on the same test windows (the oracle that knows
    the true probability of a movement starting after each window), so the result reads
    as a share of what is achievable. Anchors are labelled on the simulator's true onsets
    (``HorizonLabeller(movements="metadata")``), for which the ceiling is exact.

    Parameters
    ----------
    seed : int, default=0
        Seeds the data, the split and the model.
    model : str, default="lstm-ensemble"
        A name of :func:`skcam.camera_model_names` (the paper's method: "lstm-ensemble",
        the package's default LSTM ensemble; "best": the recommended model).
    n_estimators : int or None, default=None
        Ensemble members, for models that are ensembles (None: the model's own).
    duration : float or None, default=None
        Window duration in seconds (None: the model's own choice).
    quick : bool, default=False
        Fewer recordings and at most 3 members, for a smoke run.
    out : file-like, default=sys.stdout
        Where to print.

    Returns
    -------
    results : dict
        ``accuracy``, ``tpr``, ``tnr`` on the balanced held-out set, the confusion table,
        ``ceiling`` (the oracle's balanced accuracy on the same windows) and timings in
        seconds.
    """
    from . import make_camera_pipeline
    from .labelling import bayes_ceiling, oracle_scores

    def say(*args):
        print(*args, file=out, flush=True)

    t0 = time.perf_counter()
    sim = dict(random_state=seed)
    if quick:
        sim.update(n_experts=2, n_novices=2, duration=300.0)
    recordings = simulate_recordings(**sim)
    say(f"Simulated {len(recordings)} recordings "
        f"({sum(len(r.metadata['true_onsets']) for r in recordings)} camera movements, "
        f"{recordings[0].fs:g} Hz, {recordings[0].duration / 60:g} min each).")

    labeller = HorizonLabeller(horizon=0.0, history=2.0, movements="metadata",
                               random_state=seed)
    X, y, groups = labeller.fit_resample(recordings)
    pipe = make_camera_pipeline(model, fs=labeller.fs_, duration=duration, random_state=seed)
    classifier = pipe.steps[-1][1]
    if "n_estimators" in classifier.get_params(deep=False):
        k = classifier.n_estimators if n_estimators is None else n_estimators
        classifier.set_params(n_estimators=min(k, 3) if quick else k)
    window = pipe.named_steps["window"].duration if "window" in pipe.named_steps else None
    say(f"Labelled {y.size} anchors: {int(y.sum())} before a camera movement, "
        f"{int((y == 0).sum())} not; 2 s histories"
        + (f", {window:g} s windows." if window else "."))

    split = GroupShuffleSplit(n_splits=1, test_size=2, random_state=seed)
    train, test = next(split.split(X, y, groups))
    held_out = sorted(set(groups[test]))
    say(f"Held-out surgeons: {', '.join(held_out)} "
        f"(train {train.size} anchors, test {test.size}).")

    fit_params = {}
    if "groups" in inspect.signature(classifier.fit).parameters:
        # the shared balanced validation set is drawn per training recording (the paper's)
        fit_params[f"{pipe.steps[-1][0]}__groups"] = labeller.anchors_.recording[train]
    say(f"Fitting {model!r}: {classifier}")
    t_fit = time.perf_counter()
    pipe.fit(X[train], y[train], **fit_params)
    t_fit = time.perf_counter() - t_fit

    balanced = test[balanced_subset(y[test], random_state=seed)]
    y_true, y_pred = y[balanced], pipe.predict(X[balanced])
    ceiling, ceiling_auc = bayes_ceiling(y_true, oracle_scores(labeller)[balanced],
                                         base_rate=y.mean())
    results = {
        "accuracy": accuracy_score(y_true, y_pred),
        "tpr": true_positive_rate(y_true, y_pred),
        "tnr": true_negative_rate(y_true, y_pred),
        "confusion": confusion_table(y_true, y_pred),
        "ceiling": ceiling,
        "ceiling_auc": ceiling_auc,
        "fit_seconds": t_fit,
    }
    share = (results["accuracy"] - 0.5) / max(ceiling - 0.5, 1e-12)
    say(f"\nBalanced test set of the held-out surgeons ({y_true.size} windows):")
    say(f"  accuracy {results['accuracy']:.3f}   TPR {results['tpr']:.3f}   "
        f"TNR {results['tnr']:.3f}")
    say(f"  Bayes ceiling on the same windows: accuracy {ceiling:.3f} (AUC {ceiling_auc:.3f});"
        f" the model reaches {share:.0%} of the gain above chance it allows")
    say("  (paper, real data, test set: accuracy 0.72 +- 0.02, TPR 0.74 +- 0.02, "
        "TNR 0.70 +- 0.04)\n")
    say(format_confusion_table(results["confusion"], decimals=0))
    results["total_seconds"] = time.perf_counter() - t0
    say(f"\nFit {t_fit:.0f} s, total {results['total_seconds']:.0f} s.")
    return results


_STUDY_EPILOG = """\
presets:
  quick     a smoke run: every experiment on tiny simulated data (4 surgeons, 2 min
            a task), 2 seeds, ensembles of 2 tiny LSTMs, 2 grouped folds; minutes on
            2 cores. It checks that the study runs and the report builds: its
            figures are noise.
  standard  every experiment at a small scale on the default simulated data set: 2
            seeds, ensembles of 5 small one-layer LSTMs, 3 folds grouped by surgeon;
            tens of minutes on 2 cores. Its report lists how it departs from the
            paper.
  paper     the paper's study: 10 seeds, 7 grouped folds, the nine architectures
            (ensemble-size curve to 30 members), a halving search over the paper's
            grid, and the paper's final network (LSTMClassifier.paper()) in the
            horizon, ablation, under-sampling, baseline and protocol experiments.
            Days on a CPU.

Estimate any preset's time first with --dry-run (with --n-jobs, the wall time).

seeds:
  --seed seeds the labeller and the simulated data; each preset repeats every cell
  over its own seeds (quick and standard: 0 1, paper: 0..9), which seed the splits
  and networks.

experiments (--experiments, default: all of the preset's):
{experiments}

data:
  without --data the study runs on the built-in simulator's data set; with --data
  it reads a folder of recordings (skcam.io.read_folder: CSV/Parquet tables and a
  manifest). The protocol and leak experiments, the model comparison's negative
  control (coupling 0) and the event level (online: its ceiling needs the simulator's
  true decision intensity) always simulate (they need a known coupling between the
  instruments and the camera).

Results go to --out: runs.csv (the rows of each cell, appended as cells finish, so a
rerun resumes), report.md and figures (PNG at 300 dpi and SVG).
"""


def _experiment_help():
    import textwrap

    try:
        from .study import EXPERIMENTS
    except ImportError:  # pragma: no cover - without the study extra
        return "  (install skcam[study] to list them)"

    lines = []
    for name, exp in EXPERIMENTS.items():
        text = textwrap.wrap(exp.help or exp.title, width=70)
        lines.append(f"  {name:<14}{text[0] if text else ''}")
        lines += [" " * 16 + t for t in text[1:]]
    return "\n".join(lines)


def build_parser():
    """The ``skcam`` argument parser (also read by the docs' CLI page)."""
    from . import __version__

    parser = argparse.ArgumentParser(
        prog="skcam", description="Predict when the endoscopic camera of a surgical robot "
        "will be moved, from instrument kinematics.")
    parser.add_argument("--version", action="version", version=f"skcam {__version__}")
    parser.add_argument("--debug", action="store_true",
                        help="show the full traceback of an error")
    # --debug is also accepted after the command (SUPPRESS keeps the top level's value).
    debug = argparse.ArgumentParser(add_help=False)
    debug.add_argument("--debug", action="store_true", default=argparse.SUPPRESS,
                       help="show the full traceback of an error")
    sub = parser.add_subparsers(dest="command", required=True, metavar="{demo,study}")
    p_demo = sub.add_parser("demo", help="end-to-end run on the built-in simulated data",
                            parents=[debug],
                            description="Simulate, label, split by surgeon, fit the LSTM "
                            "ensemble and print the paper's metrics.")
    p_demo.add_argument("--seed", type=int, default=0, help="seeds everything (default 0)")
    p_demo.add_argument("--model", default="lstm-ensemble",
                        help="a model of skcam.make_camera_pipeline (default lstm-ensemble; "
                        "'best' is the recommended one)")
    p_demo.add_argument("--members", type=int, default=None,
                        help="ensemble size (default: the model's own)")
    p_demo.add_argument("--duration", type=float, default=None,
                        help="window duration in seconds (default: the model's own)")
    p_demo.add_argument("--quick", action="store_true", help="small smoke run")
    p_study = sub.add_parser(
        "study", help="the paper's study, written to a report folder", parents=[debug],
        description="Run the paper's study as resumable cells and write a report.",
        epilog=_STUDY_EPILOG.format(experiments=_experiment_help()),
        formatter_class=argparse.RawDescriptionHelpFormatter)
    p_study.add_argument("--preset", choices=("quick", "standard", "paper"), default="quick",
                         help="what the study runs (see below; default quick)")
    p_study.add_argument("--out", default="skcam-report", help="report folder")
    p_study.add_argument("--n-jobs", type=int, default=1,
                         help="cells run in parallel (default 1)")
    p_study.add_argument("--seed", type=int, default=0,
                         help="seeds the labeller and the simulated data (default 0)")
    p_study.add_argument("--no-resume", action="store_true",
                         help="start again instead of skipping cells already in runs.csv")
    p_study.add_argument("--experiments", nargs="+", default=None, metavar="NAME",
                         help="run only these experiments (see below)")
    p_study.add_argument("--dry-run", action="store_true",
                         help="list the cells, their networks and estimated cost; train "
                              "nothing")
    p_study.add_argument("--quiet", action="store_true", help="no progress output")
    gpu = p_study.add_argument_group("device (see the GPU page of the user guide)")
    gpu.add_argument("--device", choices=("auto", "cpu", "cuda"), default="cpu",
                     help="torch device of every LSTM (default cpu; auto: CUDA when "
                          "available)")
    gpu.add_argument("--member-training", choices=("sequential", "batched"),
                     default="sequential",
                     help="train each ensemble's members one after another or as one "
                          "batched network (meant for GPUs; default sequential)")
    gpu.add_argument("--precision", choices=("float32", "bfloat16", "float16", "auto"),
                     default="float32",
                     help="LSTM compute precision (default float32; float16 needs CUDA, "
                          "bfloat16 a GPU or a CPU with native bfloat16; auto: the best "
                          "the device has)")
    gpu.add_argument("--no-calibration", action="store_true",
                     help="with --dry-run, cost the cells at the fixed development-CPU "
                          "rate instead of timing the networks on the device first")
    gpu.add_argument("--calibration-seconds", type=float, default=5.0, metavar="S",
                     help="with --dry-run, seconds to spend timing the networks (a "
                          "target; default 5)")
    own = p_study.add_argument_group("your own recordings (skcam.io.read_folder)")
    own.add_argument("--data", metavar="FOLDER", help="folder of recording tables")
    own.add_argument("--manifest", metavar="FILE", default="manifest.csv",
                     help="manifest, relative to FOLDER or absolute (default manifest.csv)")
    own.add_argument("--column-map", metavar="JSON",
                     help='file column -> channel, e.g. \'{"PSM1_X": "psm1_x"}\'')
    own.add_argument("--length-unit", choices=("m", "cm", "mm"), default="m",
                     help="unit of the position columns (default m)")
    own.add_argument("--angle-unit", choices=("rad", "deg"), default="rad",
                     help="unit of the gripper angle (default rad)")
    own.add_argument("--time-unit", choices=("s", "ms", "us", "ns"), default="s",
                     help="unit of the time column (default s)")
    own.add_argument("--fs", type=float, default=None,
                     help="sampling rate in Hz (default: the manifest's or each file's)")
    return parser


def _check_study_args(args):
    """Every argument of ``skcam study`` checked before any work; ValueError if wrong."""
    from .study import EXPERIMENTS

    if args.n_jobs == 0 or args.n_jobs < -1:
        raise ValueError(f"--n-jobs must be a positive number or -1; got {args.n_jobs}.")
    if args.seed < 0:
        raise ValueError(f"--seed must be a non-negative integer; got {args.seed}.")
    if args.experiments is not None:
        unknown = [e for e in args.experiments if e not in EXPERIMENTS]
        if unknown:
            raise ValueError(f"Unknown experiments {unknown}; choose from "
                             f"{', '.join(EXPERIMENTS)}.")
    if args.device == "cuda" and not _cuda_available():
        raise ValueError("--device cuda: torch finds no CUDA device here "
                         "(torch.cuda.is_available() is False); use --device auto or cpu.")
    from .nn import resolve_device, resolve_precision

    try:  # the rule every LSTM applies at fit, on this machine's device
        resolve_precision(args.precision, resolve_device(args.device))
    except ValueError as exc:
        raise ValueError(f"--precision {args.precision}: {exc}") from None
    if not 0 < args.calibration_seconds <= 3600:
        raise ValueError(f"--calibration-seconds must be in (0, 3600]; got "
                         f"{args.calibration_seconds}.")
    if args.fs is not None and not 0 < args.fs <= 1e5:
        raise ValueError(f"--fs must be a sampling rate in Hz; got {args.fs}.")
    column_map = None
    if args.column_map is not None:
        try:
            column_map = json.loads(args.column_map)
        except json.JSONDecodeError as exc:
            raise ValueError(f"--column-map is not valid JSON ({exc.msg}).") from None
        if not isinstance(column_map, dict) or not all(
                isinstance(k, str) and isinstance(v, str) for k, v in column_map.items()):
            raise ValueError("--column-map must be a JSON object of file column names to "
                             'channel names, e.g. \'{"PSM1_X": "psm1_x"}\'.')
    if args.data is None:
        own = [f"--{n.replace('_', '-')}" for n in ("column_map",) if getattr(args, n)]
        if own:
            raise ValueError(f"{', '.join(own)} needs --data FOLDER.")
        return column_map
    folder = Path(args.data)
    if not folder.is_dir():
        raise ValueError(f"--data {args.data!r} is not a folder.")
    manifest = Path(args.manifest)
    manifest = manifest if manifest.is_absolute() else folder / manifest
    if not manifest.is_file():
        raise ValueError(f"--manifest {str(manifest)!r} does not exist.")
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out {args.out!r} exists and is not a folder.")
    return column_map


def _cuda_available():
    import torch

    return torch.cuda.is_available()


def _study(args):
    from .study import PRESETS, Throughput, calibrate, dry_run, format_plan, run_study

    column_map = _check_study_args(args)
    config = PRESETS[args.preset].replace(device=args.device, precision=args.precision,
                                          member_training=args.member_training)
    recordings = None
    if args.data is not None:
        from .io import read_folder

        recordings = read_folder(args.data, manifest=args.manifest, column_map=column_map,
                                 fs=args.fs, length_unit=args.length_unit,
                                 angle_unit=args.angle_unit, time_unit=args.time_unit)
        if not args.quiet:
            print(f"Read {len(recordings)} recordings from {args.data}.", flush=True)
    if args.dry_run:
        if args.no_calibration:
            throughput = Throughput.nominal(config)
        else:
            if not args.quiet:
                print(f"Timing the study's networks on {args.device} for about "
                      f"{args.calibration_seconds:g} s...", flush=True)
            throughput = calibrate(config, budget=args.calibration_seconds)
        plan = dry_run(config=config, experiments=args.experiments, recordings=recordings,
                       random_state=args.seed, throughput=throughput)
        print(format_plan(plan, throughput, n_jobs=args.n_jobs))
        return
    run_study(recordings, config=config, out_dir=args.out, n_jobs=args.n_jobs,
              random_state=args.seed, resume=not args.no_resume,
              experiments=args.experiments, verbose=0 if args.quiet else 1)
    print(f"Report: {Path(args.out) / 'report.md'}")


def main(argv=None):
    """Entry point of the ``skcam`` command.

    User errors (bad arguments, unreadable data) print one line ``skcam: error: ...``
    and exit with status 2; ``--debug`` shows the traceback instead.
    """
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        if args.command == "study":
            _study(args)
        elif args.command == "demo":
            from . import camera_model_names

            if args.model not in camera_model_names():
                raise ValueError(f"--model must be one of {sorted(camera_model_names())}; "
                                 f"got {args.model!r}.")
            if args.members is not None and args.members < 1:
                raise ValueError(f"--members must be at least 1; got {args.members}.")
            if args.duration is not None and not args.duration > 0:
                raise ValueError(f"--duration must be positive; got {args.duration}.")
            demo(seed=args.seed, model=args.model, n_estimators=args.members,
                 duration=args.duration, quick=args.quick)
    except (ValueError, OSError, ImportError) as exc:
        if args.debug:
            raise
        parser.exit(2, f"skcam: error: {exc}\n")
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
