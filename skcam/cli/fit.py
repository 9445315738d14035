"""``skcam fit``: a model evaluated on your recordings beside the references, refitted
and saved."""

import sys
from pathlib import Path

from ._common import (
    KEY_ENV,
    add_data_options,
    add_key,
    check_data,
    column_map,
    model_key,
    on_cluster,
    positive,
    print_results,
    read_data,
    say_for,
    write_results,
)

EPILOG = """\
what it does:
  reads the recordings (skcam.io), labels them (HorizonLabeller: --horizon, --history,
  the movement detection), evaluates the model by leave-one-surgeon-out (or --groups
  recording, --folds K) beside the reactive tracking rule, a stratified guess and
  random alarms at each recording's movement rate, on the same folds, at the window
  level (the paper's accuracy, TPR, TNR, confusion matrix) and the event level (recall
  with a 0.25-1 s lead at 0.5, 1 and 2 false alarms per minute); fits an alarm policy
  at --alarm-rate on cross-fitted traces (each recording streamed by a fold's model
  that did not see its surgeon) and reports the rate it holds on held-out folds; then
  refits on everything and saves one bundle (skcam.workflow.CameraModel), signed when
  a key is given: the labelling settings, the fitted pipeline, the calibration, the
  alarm policy and a model card.

signing:
  --key KEY or the environment variable {key_env} signs the file with HMAC-SHA256;
  without either the file is saved unsigned. predict, stream and info given the same
  key refuse a modified or unsigned file.
"""


def add_parser(sub, parents):
    import argparse

    p_fit = sub.add_parser(
        "fit", help="evaluate a model on your recordings beside the references, save it",
        parents=parents, formatter_class=argparse.RawDescriptionHelpFormatter,
        description="Label your recordings, evaluate a model by grouped folds beside the "
                    "trivial references, refit it and save a model file (signed with "
                    "--key).",
        epilog=EPILOG.format(key_env=KEY_ENV))
    add_data_options(p_fit)
    p_fit.add_argument("--model", default="best",
                       help="a model of skcam.make_camera_pipeline (default best)")
    p_fit.add_argument("--out", required=True, metavar="MODEL.skcam",
                       help="the model file to write")
    add_key(p_fit)
    p_fit.add_argument("--groups", choices=("surgeon", "recording"), default="surgeon",
                       help="what a fold holds out (default surgeon)")
    p_fit.add_argument("--folds", type=int, default=None, metavar="K",
                       help="GroupKFold with K folds (default: leave one group out)")
    p_fit.add_argument("--duration", type=float, default=None,
                       help="window duration in seconds (default: the model's own)")
    p_fit.add_argument("--alarm-rate", type=float, default=1.0, metavar="PER_MIN",
                       help="false alarms per minute the alarm policy is fitted to (default 1)")
    p_fit.add_argument("--calibration", choices=("prior", "sigmoid", "isotonic", "none"),
                       default="prior", help="probability calibration (default prior)")
    p_fit.add_argument("--grid", action="store_true",
                       help="search window durations and the model's declared grid "
                            "(GridSearchCV, grouped folds), nested in every fold")
    p_fit.add_argument("--hop", type=int, default=5,
                       help="samples between predictions of the stream (default 5)")
    p_fit.add_argument("--seed", type=int, default=0, help="seeds everything (default 0)")
    p_fit.add_argument("--n-jobs", type=int, default=None,
                       help="folds fitted in parallel (default 1)")
    p_fit.add_argument("--dask", metavar="ADDRESS", default=None,
                       help="fit the folds (with --grid, each fold's search) on the Dask "
                            "cluster whose scheduler is at ADDRESS")
    p_fit.add_argument("--results", metavar="FILE.json", default=None,
                       help="also write the table, with command, versions, machine and date")
    p_fit.add_argument("--quiet", action="store_true", help="no progress output")
    lab = p_fit.add_argument_group("labelling (skcam.labelling.HorizonLabeller)")
    lab.add_argument("--horizon", type=float, default=0.0,
                     help="seconds between a window's end and the movement it announces "
                          "(default 0)")
    lab.add_argument("--history", type=float, default=2.0,
                     help="seconds of kinematics per anchor (default 2, the longest "
                          "window of the factory's models; HorizonLabeller's own default, "
                          "4, is the paper's longest segment)")
    lab.add_argument("--negatives", type=int, default=20,
                     help="negatives drawn per positive of each recording (default 20)")
    lab.add_argument("--movements", choices=("detect", "metadata"), default="detect",
                     help="camera movements detected on the camera trajectory, or read "
                          "from the recordings' metadata (default detect)")
    lab.add_argument("--threshold", type=float, default=0.005,
                     help="camera speed (m/s) of a movement (default 0.005)")
    lab.add_argument("--hysteresis", type=float, default=0.4,
                     help="end threshold as a fraction of --threshold (default 0.4)")
    lab.add_argument("--min-movement", type=float, default=0.2,
                     help="shortest movement in seconds (default 0.2)")
    lab.add_argument("--merge-gap", type=float, default=0.3,
                     help="movements closer than this (s) are merged (default 0.3)")
    return p_fit


def check_args(args):
    from .._factory import camera_model_names, make_camera_pipeline

    if args.model not in camera_model_names():
        raise ValueError(f"--model must be one of {sorted(camera_model_names())}; got "
                         f"{args.model!r}.")
    if args.folds is not None and args.folds < 2:
        raise ValueError(f"--folds must be at least 2; got {args.folds}.")
    positive("--horizon", args.horizon, allow_zero=True)
    positive("--history", args.history)
    positive("--alarm-rate", args.alarm_rate)
    positive("--hop", args.hop, integer=True)
    positive("--negatives", args.negatives, integer=True)
    if args.duration is not None:
        positive("--duration", args.duration)
        if args.duration > args.history:
            raise ValueError(f"--duration {args.duration} s is longer than --history "
                             f"{args.history} s.")
    if args.seed < 0:
        raise ValueError(f"--seed must be a non-negative integer; got {args.seed}.")
    if args.n_jobs is not None and (args.n_jobs == 0 or args.n_jobs < -1):
        raise ValueError(f"--n-jobs must be a positive number or -1; got {args.n_jobs}.")
    windows = [step.get_params()["duration"] for _, step in make_camera_pipeline(
        args.model, duration=args.duration).steps if "duration" in step.get_params()]
    if windows and max(windows) > args.history:
        raise ValueError(f"--model {args.model} uses {max(windows):g}-s windows, longer than "
                         f"--history {args.history:g} s; pass a longer --history or a "
                         "shorter --duration.")
    if not 0 < args.hysteresis <= 1:
        raise ValueError(f"--hysteresis must be in (0, 1]; got {args.hysteresis}.")
    positive("--threshold", args.threshold)
    positive("--min-movement", args.min_movement, allow_zero=True)
    positive("--merge-gap", args.merge_gap, allow_zero=True)
    out = Path(args.out)
    if out.is_dir():
        raise ValueError(f"--out {args.out!r} is a folder; name the model file "
                         "(e.g. camera.skcam).")
    if not out.parent.is_dir():
        raise ValueError(f"--out {args.out!r}: the folder {str(out.parent)!r} does not exist.")
    if args.results is not None and not Path(args.results).parent.is_dir():
        raise ValueError(f"--results {args.results!r}: its folder does not exist.")
    mapping = column_map(args.column_map)
    kinds = check_data(args, need_surgeons=args.groups == "surgeon")
    return mapping, kinds


def _labeller(args):
    from ..labelling import HorizonLabeller

    return HorizonLabeller(
        horizon=args.horizon, history=args.history,
        negatives_per_positive=args.negatives, threshold=args.threshold,
        hysteresis=args.hysteresis, min_movement=args.min_movement, merge_gap=args.merge_gap,
        movements=args.movements, group_by=args.groups, random_state=args.seed)


def run(args, argv):
    from ..workflow import fit_camera_model, save_camera_model

    mapping, kinds = check_args(args)
    key = model_key(args)
    say = say_for(args)
    recordings = read_data(args, kinds, mapping, say)
    labeller = _labeller(args)
    n_groups = len({r.surgeon if args.groups == "surgeon" else r.name for r in recordings})
    folds = args.folds if args.folds is not None else n_groups
    say(f"Evaluating {args.model!r} by {args.groups} ({folds} folds: "
        + ("leave one out" if args.folds is None else "GroupKFold") + f"; {args.horizon:g}-s "
        f"horizon, {args.history:g}-s histories) beside the reactive tracking rule, a "
        "stratified guess and rate-matched random alarms...")
    progress = None if args.quiet else sys.stderr
    with on_cluster(args.dask):
        model, comparison = fit_camera_model(
            recordings, args.model, labeller=labeller, cv=args.folds, duration=args.duration,
            hop=args.hop, policy_rate=args.alarm_rate, grid=args.grid,
            calibration=None if args.calibration == "none" else args.calibration,
            n_jobs=-1 if args.dask else args.n_jobs, random_state=args.seed,
            progress=progress)
    print(comparison.format())
    policy = comparison.row(args.model)["policy"]
    print(f"\nAlarm policy fitted on cross-fitted traces, scored on each held-out fold: asked "
          f"{args.alarm_rate:g} false alarms/min, got {policy['false_alarms_per_minute']:.2f} "
          f"(per fold {', '.join(f'{v:.2f}' for v in policy['per_fold'])}), anticipating "
          f"{policy['recall']:.1%} of the movements.")
    if args.grid:
        print(f"Grid search, chosen on every recording: {model.card['best_params']}.")
    path = save_camera_model(model, args.out, key=key)
    signed = "signed (HMAC-SHA256)" if key else f"unsigned: pass --key or set {KEY_ENV} to sign"
    print(f"Refitted on all {len(recordings)} recordings; saved {path} ({signed}"
          f"; threshold {model.policy.threshold_:.4g} on calibrated probabilities).")
    if args.results is not None:
        write_results(args.results, argv, comparison)
        print_results(args.results)
    return model, comparison
