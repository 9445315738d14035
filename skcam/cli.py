"""Command line: ``skcam demo | study | fit | predict | stream | info``.

Each command composes the public Python API (:mod:`skcam.workflow`, :mod:`skcam.io`,
:mod:`skcam.online`, :mod:`skcam.persistence`, :mod:`skcam.study`): nothing here is
reachable only from the shell.
"""

import argparse
import json
import math
import os
import sys
import time
import warnings
from pathlib import Path

#: The models ``skcam demo`` compares by default: the package's LSTM ensemble (the
#: paper's method) and the recommended model, beside the references and the ceiling.
DEMO_MODELS = ("lstm-ensemble", "best")

#: Environment variable holding the HMAC key of ``skcam fit | predict | stream | info``.
KEY_ENV = "SKCAM_MODEL_KEY"


def demo(seed=0, model=None, n_estimators=None, duration=None, quick=False,
         event_level=False, simulator_version=2, out=sys.stdout):
    """Simulate, label, hold out two surgeons, and compare models beside the ceiling.

    By default the package's LSTM ensemble (the paper's method) and ``"best"`` are fitted
    on the same training surgeons and scored on the same balanced test windows of the
    same two held-out surgeons, beside the reactive tracking rule, a stratified guess and
    the simulator's Bayes ceiling (the oracle that knows the true probability of a
    movement starting after each window), so every figure reads as a share of what is
    achievable. The table is :func:`skcam.workflow.compare_models`'s, the one ``skcam
    fit`` prints on your recordings. Anchors are labelled on the simulator's true onsets
    (``HorizonLabeller(movements="metadata")``), for which the ceiling is exact.

    Parameters
    ----------
    seed : int, default=0
        Seeds the data, the split and the models.
    model : str or None, default=None
        One name of :func:`skcam.camera_model_names` to run alone (beside the
        references); None: :data:`DEMO_MODELS`.
    n_estimators : int or None, default=None
        Ensemble members, for models that are ensembles (None: the model's own).
    duration : float or None, default=None
        Window duration in seconds (None: each model's own choice).
    quick : bool, default=False
        Fewer recordings and at most 3 members, for a smoke run.
    event_level : bool, default=False
        Also stream the held-out recordings and score alarms (recall at 0.5, 1 and 2
        false alarms per minute, beside the event-level ceiling and rate-matched random
        alarms); slower for window networks.
    simulator_version : {2, 3}, default=2
        ``simulate_recordings(version=...)``: 3 simulates surgeons with traits, and the
        table adds the population ceiling beside the oracle's.
    out : file-like, default=sys.stdout
        Where to print.

    Returns
    -------
    results : dict
        ``comparison`` (the :class:`~skcam.workflow.ModelComparison`), ``rows`` (label
        to row), and for the first model ``accuracy``, ``tpr``, ``tnr``, ``confusion``
        (on the balanced held-out set), ``ceiling`` and ``ceiling_auc`` (the oracle on
        the same windows), ``population_ceiling`` and ``population_ceiling_auc`` (the
        population ceiling, None on simulator version 2 data, which carry only the
        oracle), ``fit_seconds`` and ``total_seconds``. The shares printed are read
        against the population ceiling where the data carry it, else the oracle.
    """
    import numpy as np
    from sklearn.model_selection import GroupShuffleSplit

    from . import camera_model_names, make_camera_pipeline
    from ._factory import BEST_MODEL
    from .datasets import simulate_recordings
    from .labelling import HorizonLabeller
    from .workflow import compare_models

    def say(*args):
        print(*args, file=out, flush=True)

    t0 = time.perf_counter()
    names = DEMO_MODELS if model is None else (model,)
    for name in names:
        if name not in camera_model_names():
            raise ValueError(f"Unknown model {name!r}; choose from {list(camera_model_names())}.")
    sim = dict(random_state=seed, version=simulator_version)
    if quick:
        sim.update(n_experts=2, n_novices=2, duration=300.0)
    recordings = simulate_recordings(**sim)
    say(f"Simulated {len(recordings)} recordings with simulator version {simulator_version} "
        f"({sum(len(r.metadata['true_onsets']) for r in recordings)} camera movements, "
        f"{recordings[0].fs:g} Hz, {recordings[0].duration / 60:g} min each).")
    labeller = HorizonLabeller(horizon=0.0, history=2.0, movements="metadata",
                               random_state=seed)
    pipes = []
    for name in names:
        pipe = make_camera_pipeline(name, fs=recordings[0].fs, duration=duration,
                                    random_state=seed)
        classifier = pipe.steps[-1][1]
        if "n_estimators" in classifier.get_params(deep=False):
            k = classifier.n_estimators if n_estimators is None else n_estimators
            classifier.set_params(n_estimators=min(k, 3) if quick else k)
        label = f"best ({BEST_MODEL})" if name == "best" else name
        pipes.append((label, pipe))
        say(f"  {label}: {camera_model_names()[BEST_MODEL if name == 'best' else name]}")
    split = GroupShuffleSplit(n_splits=1, test_size=2, random_state=seed)
    say("Labelling 2-s histories, holding out two surgeons, fitting every model on the "
        "others" + (" and streaming the held-out recordings" if event_level else "")
        + "...")
    comparison = compare_models(
        recordings, pipes, labeller=labeller, cv=split,
        references=("tracking", "stratified") + (("random",) if event_level else ()),
        event_level=event_level, ceiling=True, random_state=seed,
        progress=out if getattr(out, "isatty", lambda: False)() else None)
    say(f"Held-out surgeons: {', '.join(comparison.folds[0])}.\n")
    say(comparison.format(confusion=False))
    ceiling = comparison.row("Bayes ceiling (oracle)")
    population = next((r for r in comparison.rows if r["model"] == "Bayes ceiling (population)"),
                      {"accuracy": None, "auc": None})
    say("")
    for label, _ in pipes:
        row = comparison.row(label)
        share, against = comparison.share(label)
        which = "" if against == "Bayes ceiling (oracle)" else " population"
        say(f"{label}: {share:.0%} of the gain above chance that the{which} ceiling allows "
            f"(fit {row['fit_seconds']:.0f} s).")
    say("(paper, real data, test set: accuracy 0.72 +- 0.02, TPR 0.74 +- 0.02, "
        "TNR 0.70 +- 0.04)")
    first = comparison.row(pipes[0][0])
    say(f"\n{pipes[0][0]}: confusion matrix on the held-out surgeons' balanced windows")
    from .metrics import format_confusion_table

    say(format_confusion_table(np.asarray(first["confusion"]), decimals=0))
    total = time.perf_counter() - t0
    say(f"\nTotal {total:.0f} s on {_cpu_description()}. Figures from training differ "
        "slightly between CPUs (another instruction set rounds the networks' sums in "
        "another order).")
    return {"comparison": comparison, "rows": {r["model"]: r for r in comparison.rows},
            "accuracy": first["accuracy"], "tpr": first["tpr"], "tnr": first["tnr"],
            "confusion": np.asarray(first["confusion"]), "ceiling": ceiling["accuracy"],
            "ceiling_auc": ceiling["auc"], "population_ceiling": population["accuracy"],
            "population_ceiling_auc": population["auc"], "fit_seconds": first["fit_seconds"],
            "total_seconds": total}


# -- your recordings: reading, checked before any work -------------------------------------
_TABLES = (".csv", ".parquet")


def _source_kind(path):
    """``"folder"`` (tables + manifest), ``"bag"`` (ROS 1 file or ROS 2 folder), ``"table"``."""
    path = Path(path)
    if path.is_dir():
        return "bag" if (path / "metadata.yaml").is_file() else "folder"
    if path.is_file():
        if path.suffix.lower() == ".bag":
            return "bag"
        if path.suffix.lower() in _TABLES:
            return "table"
        raise ValueError(f"--data {str(path)!r}: not a folder, a ROS bag (.bag, or a ROS 2 "
                         "bag folder with metadata.yaml) or a table (.csv, .parquet).")
    raise ValueError(f"--data {str(path)!r} does not exist.")


def _column_map(text):
    if text is None:
        return None
    try:
        column_map = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ValueError(f"--column-map is not valid JSON ({exc.msg}).") from None
    if not isinstance(column_map, dict) or not all(
            isinstance(k, str) and isinstance(v, str) for k, v in column_map.items()):
        raise ValueError("--column-map must be a JSON object of file column names to "
                         'channel names, e.g. \'{"PSM1_X": "psm1_x"}\'.')
    return column_map


def _check_data(args, *, need_surgeons):
    """The kinds of ``--data`` sources; ValueError naming a missing surgeon column."""
    from .io import read_manifest

    if args.fs is not None and not 0 < args.fs <= 1e5:
        raise ValueError(f"--fs must be a sampling rate in Hz; got {args.fs}.")
    kinds = []
    for path in args.data:
        kind = _source_kind(path)
        kinds.append(kind)
        if kind == "folder":
            manifest = Path(args.manifest)
            manifest = manifest if manifest.is_absolute() else Path(path) / manifest
            if not manifest.is_file():
                raise ValueError(f"--data {path!r}: no manifest {str(manifest)!r} (columns "
                                 "file, surgeon, expertise, task; --manifest names another).")
            rows = read_manifest(manifest)
            if need_surgeons and not all("surgeon" in row for row in rows):
                missing = [row["file"] for row in rows if "surgeon" not in row][:3]
                raise ValueError(
                    f"--data {path!r}: the manifest {str(manifest)!r} has no 'surgeon' column "
                    f"(or empty cells, e.g. for {missing}): grouping by surgeon needs it. "
                    "Add it, or pass --groups recording.")
        elif need_surgeons:
            raise ValueError(f"--data {path!r}: a {'ROS bag' if kind == 'bag' else 'single table'}"
                             " carries no surgeon, and grouping by surgeon needs one; put "
                             "tables in a folder with a manifest 'surgeon' column, or pass "
                             "--groups recording.")
    return kinds


def _read_data(args, kinds, column_map=None, say=None):
    """Recordings of every ``--data`` source, through :mod:`skcam.io`."""
    from .io import read_folder, read_rosbag, read_table

    units = dict(length_unit=args.length_unit, angle_unit=args.angle_unit,
                 time_unit=args.time_unit)
    recordings = []
    for path, kind in zip(args.data, kinds, strict=True):
        if kind == "folder":
            recs = read_folder(path, manifest=args.manifest, column_map=column_map,
                               fs=args.fs, **units)
        elif kind == "bag":
            arms = getattr(args, "arms", None) or ("PSM1", "PSM2")
            recs = read_rosbag(path, fs=args.fs, arms=tuple(arms))
        else:
            recs = read_table(path, column_map=column_map, fs=args.fs, **units)
        recordings.extend(recs)
    names = [r.name for r in recordings]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise ValueError(f"Recording names must be unique across --data; repeated: {dup}.")
    if say is not None:
        minutes = sum(r.duration for r in recordings) / 60
        say(f"Read {len(recordings)} recordings ({minutes:.1f} min; surgeons "
            f"{', '.join(sorted({r.surgeon for r in recordings}))}) from "
            f"{', '.join(map(str, args.data))}.")
    return recordings


def _key(args):
    """The HMAC key: ``--key``, else the environment variable, else None."""
    from .persistence import MIN_KEY_BYTES

    key = args.key if args.key is not None else os.environ.get(KEY_ENV) or None
    if key is not None and len(key.encode("utf-8")) < MIN_KEY_BYTES:
        raise ValueError(f"--key (or {KEY_ENV}) must be at least {MIN_KEY_BYTES} bytes "
                         "(e.g. python -c 'import secrets; print(secrets.token_hex(16))').")
    return key


def _positive(name, value, *, integer=False, allow_zero=False):
    ok = value >= 0 if allow_zero else value > 0
    if not ok or not math.isfinite(value) or integer and value != int(value):
        kind = "integer" if integer else "number"
        raise ValueError(f"{name} must be a {'non-negative' if allow_zero else 'positive'} "
                         f"{kind}; got {value}.")


def _labeller(args):
    from .labelling import HorizonLabeller

    return HorizonLabeller(
        horizon=args.horizon, history=args.history,
        negatives_per_positive=args.negatives, threshold=args.threshold,
        hysteresis=args.hysteresis, min_movement=args.min_movement, merge_gap=args.merge_gap,
        movements=args.movements, group_by=args.groups, random_state=args.seed)


def _check_fit_args(args):
    from . import camera_model_names

    if args.model not in camera_model_names():
        raise ValueError(f"--model must be one of {sorted(camera_model_names())}; got "
                         f"{args.model!r}.")
    if args.folds is not None and args.folds < 2:
        raise ValueError(f"--folds must be at least 2; got {args.folds}.")
    _positive("--horizon", args.horizon, allow_zero=True)
    _positive("--history", args.history)
    _positive("--alarm-rate", args.alarm_rate)
    _positive("--hop", args.hop, integer=True)
    _positive("--negatives", args.negatives, integer=True)
    if args.duration is not None:
        _positive("--duration", args.duration)
        if args.duration > args.history:
            raise ValueError(f"--duration {args.duration} s is longer than --history "
                             f"{args.history} s.")
    if args.seed < 0:
        raise ValueError(f"--seed must be a non-negative integer; got {args.seed}.")
    if args.n_jobs is not None and (args.n_jobs == 0 or args.n_jobs < -1):
        raise ValueError(f"--n-jobs must be a positive number or -1; got {args.n_jobs}.")
    from . import make_camera_pipeline

    windows = [step.get_params()["duration"] for _, step in make_camera_pipeline(
        args.model, duration=args.duration).steps if "duration" in step.get_params()]
    if windows and max(windows) > args.history:
        raise ValueError(f"--model {args.model} uses {max(windows):g}-s windows, longer than "
                         f"--history {args.history:g} s; pass a longer --history or a "
                         "shorter --duration.")
    if not 0 < args.hysteresis <= 1:
        raise ValueError(f"--hysteresis must be in (0, 1]; got {args.hysteresis}.")
    _positive("--threshold", args.threshold)
    _positive("--min-movement", args.min_movement, allow_zero=True)
    _positive("--merge-gap", args.merge_gap, allow_zero=True)
    out = Path(args.out)
    if out.is_dir():
        raise ValueError(f"--out {args.out!r} is a folder; name the model file "
                         "(e.g. camera.skcam).")
    if not out.parent.is_dir():
        raise ValueError(f"--out {args.out!r}: the folder {str(out.parent)!r} does not exist.")
    if args.results is not None and not Path(args.results).parent.is_dir():
        raise ValueError(f"--results {args.results!r}: its folder does not exist.")
    column_map = _column_map(args.column_map)
    kinds = _check_data(args, need_surgeons=args.groups == "surgeon")
    return column_map, kinds


def _cpu_description():
    """This CPU as the demo names it: model, cores and torch's instruction set."""
    import os
    import platform

    import torch

    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo", encoding="utf-8", errors="replace") as lines:
            cpu = next((line.split(":", 1)[1].strip() for line in lines
                        if line.startswith("model name")), cpu)
    except OSError:
        pass
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    return f"{cpu} ({cores} cores, torch CPU capability {torch.backends.cpu.get_cpu_capability()})"


def _results_header(argv):
    """Command, versions, machine and date of a results file."""
    import datetime
    import platform

    import numpy as np
    import sklearn

    from . import __version__

    return {"command": "skcam " + " ".join(argv),
            "versions": {"skcam": __version__, "scikit-learn": sklearn.__version__,
                         "numpy": np.__version__, "python": platform.python_version()},
            "machine": {"platform": platform.platform(), "processor": platform.machine(),
                        "cpus": os.cpu_count()},
            "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")}


def _write_results(path, argv, comparison):
    """The comparison as JSON (with command, versions, machine, date) and as a CSV table."""
    import csv

    path = Path(path)
    data = {**_results_header(argv), **comparison.to_dict()}
    path.write_text(json.dumps(data, indent=1, allow_nan=False))
    rates = [format(r, "g") for r in comparison.rates]

    def cell(value, spec=".3f"):
        return "" if value is None or isinstance(value, float) and not math.isfinite(
            value) else format(value, spec)

    with open(path.with_suffix(".csv"), "w", newline="", encoding="utf-8") as handle:
        writer = csv.writer(handle)
        writer.writerow(["model", "accuracy", "± se", "TPR", "TNR",
                         *[f"recall @{r}/min" for r in rates], "policy FA/min held out",
                         "policy recall"])
        for row in comparison.rows:
            policy = row.get("policy") or {}
            writer.writerow([row["model"], cell(row["accuracy"]), cell(row["accuracy_se"]),
                             cell(row["tpr"]), cell(row["tnr"]),
                             *[cell(row["recall"].get(r)) for r in rates],
                             cell(policy.get("false_alarms_per_minute"), ".2f"),
                             cell(policy.get("recall"))])


def _dask_client(address):
    """A ``distributed.Client`` on an existing scheduler, for joblib's dask backend."""
    from .utils import import_optional

    distributed = import_optional("distributed", "dask", purpose="--dask ADDRESS")
    try:
        return distributed.Client(address, timeout=5)
    except (OSError, TimeoutError) as exc:
        raise ValueError(f"--dask {address!r}: cannot reach the scheduler ({exc}).") from exc


def _on_cluster(address):
    """A context: joblib runs on the Dask cluster at ``address`` (or locally when None)."""
    import contextlib

    import joblib

    if address is None:
        return contextlib.nullcontext()
    stack = contextlib.ExitStack()
    client = stack.enter_context(_dask_client(address))
    stack.enter_context(joblib.parallel_config(backend="dask"))
    stack.client = client
    return stack


def _fit(args, argv):
    from .workflow import fit_camera_model, save_camera_model

    column_map, kinds = _check_fit_args(args)
    key = _key(args)
    say = (lambda *a: None) if args.quiet else (lambda *a: print(*a, flush=True))
    recordings = _read_data(args, kinds, column_map, say)
    labeller = _labeller(args)
    n_groups = len({r.surgeon if args.groups == "surgeon" else r.name for r in recordings})
    folds = args.folds if args.folds is not None else n_groups
    say(f"Evaluating {args.model!r} by {args.groups} ({folds} folds: "
        + ("leave one out" if args.folds is None else "GroupKFold") + f"; {args.horizon:g}-s "
        f"horizon, {args.history:g}-s histories) beside the reactive tracking rule, a "
        "stratified guess and rate-matched random alarms...")
    progress = None if args.quiet else sys.stderr
    with _on_cluster(args.dask):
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
        _write_results(args.results, argv, comparison)
        print(f"Results: {args.results} and {Path(args.results).with_suffix('.csv')}")
    return model, comparison
def _load(args):
    from .workflow import load_camera_model

    path = Path(args.model)
    if not path.is_file():
        raise ValueError(f"No model file at {args.model!r}.")
    key = _key(args)
    with warnings.catch_warnings():
        if key is None:  # say it once, in our words, below
            warnings.filterwarnings("ignore", message=".*is signed; pass its key")
        model = load_camera_model(path, key=key)
    return model, key


def _model_arms(args, model):
    """Without ``--arms``, a bag is read with the arms the model was trained on."""
    if args.arms is None:
        first = model.pipeline[0] if hasattr(model.pipeline, "steps") else model.pipeline
        n_arms = int(getattr(first, "n_channels_in_", 8)) // 4
        args.arms = [f"PSM{i + 1}" for i in range(n_arms)]


def _check_out_dir(out):
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out {str(out)!r} exists and is not a folder.")
    if not out.exists() and not out.parent.is_dir():
        raise ValueError(f"--out {str(out)!r}: the folder {str(out.parent)!r} does not exist.")
    return out


def _safe_stem(name):
    import re

    return re.sub(r"[^A-Za-z0-9_.-]+", "_", name).strip("._") or "recording"


def _predict(args):
    import numpy as np

    from .metrics import event_scores, plot_probability_trace, pool_event_scores

    column_map = _column_map(args.column_map)
    kinds = _check_data(args, need_surgeons=False)
    out = _check_out_dir(args.out)
    model, _ = _load(args)
    _model_arms(args, model)
    recordings = _read_data(args, kinds, column_map,
                            None if args.quiet else (lambda *a: print(*a, flush=True)))
    out.mkdir(exist_ok=True)
    if args.plot != "none":
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    import pandas as pd

    rows, scored = [], []
    lead = tuple(model.policy.lead_window) if model.policy is not None else (0.25, 1.0)
    for rec in recordings:
        trace = model.predict_recording(rec)
        table = {"time": trace.time, "probability": trace.proba,
                 "calibrated_probability": trace.calibrated, "alarm": trace.alarm}
        if trace.moving is not None:
            table["camera_moving"] = trace.moving
        stem = _safe_stem(rec.name)
        frame = pd.DataFrame(table)
        if args.format == "parquet":
            frame.to_parquet(out / f"{stem}.parquet", index=False)
        else:
            frame.to_csv(out / f"{stem}.csv", index=False)
        alarms = trace.time[trace.alarm]
        row = {"recording": rec.name, "surgeon": rec.surgeon, "minutes": rec.duration / 60,
               "ticks": int(trace.time.size), "alarms": int(alarms.size)}
        if trace.movements is not None and trace.time.size >= 2:
            s = event_scores(alarms, trace.movements, span=(trace.time[0], trace.time[-1]),
                             lead_window=lead)
            scored.append(s)
            row.update(movements=int(s.n_onsets), anticipated=int(s.n_detected),
                       recall=s.detection_rate, false_alarms=int(s.n_false_alarms),
                       false_alarms_per_minute=s.false_alarms_per_minute,
                       median_lead=s.get("lead_time_median", float("nan")))
        rows.append(row)
        if args.plot != "none" and trace.time.size >= 2:
            ax = plot_probability_trace(
                trace.time, trace.calibrated,
                trace.movements if trace.movements is not None else np.empty((0, 2)),
                threshold=model.policy.threshold_ if model.policy is not None else None,
                alarms=alarms)
            ax.set_title(f"{rec.name}: calibrated probability, camera movements shaded, "
                         "alarms marked", fontsize="small")
            ax.figure.savefig(out / f"{stem}.{args.plot}", dpi=150, bbox_inches="tight")
            plt.close(ax.figure)
    if scored:
        pooled = pool_event_scores(scored)
        rows.append({"recording": "all", "surgeon": "", "minutes": sum(
            r["minutes"] for r in rows), "ticks": sum(r["ticks"] for r in rows),
            "alarms": sum(r["alarms"] for r in rows), "movements": int(pooled.n_onsets),
            "anticipated": int(pooled.n_detected), "recall": pooled.detection_rate,
            "false_alarms": int(pooled.n_false_alarms),
            "false_alarms_per_minute": pooled.false_alarms_per_minute,
            "median_lead": pooled.get("lead_time_median", float("nan"))})
    summary = pd.DataFrame(rows)
    summary.to_csv(out / "summary.csv", index=False)
    with pd.option_context("display.width", 120, "display.max_columns", 20,
                           "display.float_format", "{:.3f}".format):
        print(summary.to_string(index=False))
    print(f"Wrote {len(recordings)} traces ({args.format}"
          + (f" + {args.plot}" if args.plot != "none" else "") + f") and summary.csv to {out}.")
    return summary


# -- skcam stream, live (skcam.online.run_stream): --udp, "-", --follow, --send, --jsonl.
# Kept together so that it moves as one block into skcam/cli/stream.py.
def _stream_live(args):
    """A live source (dVRK UDP, CSV on stdin, a growing table) to the controller."""
    from .online import (
        AlarmPrinter,
        CameraMotion,
        JsonLinesSink,
        TableSource,
        UdpSink,
        UdpSource,
        run_stream,
    )

    if args.udp and args.source is not None:
        raise ValueError("Give a SOURCE or --udp, not both.")
    if args.source is None and not args.udp:
        raise ValueError("Give a SOURCE (a table, a bag, - for stdin) or --udp ARM=PORT.")
    for name, value in (("--idle-timeout", args.idle_timeout),
                        ("--stale-after", args.stale_after)):
        if value is not None:
            _positive(name, value)
    if args.fs is not None or args.arms is not None:
        raise ValueError(f"{'--fs' if args.fs is not None else '--arms'} does not apply to a "
                         "live source: it is sampled at the model's rate, with its arms.")
    table_options = args.column_map is not None or (args.length_unit, args.angle_unit,
                                                     args.time_unit) != ("m", "rad", "s")
    model, _ = _load(args)
    predictor = model.streaming_predictor(glitch="hold")
    if args.udp:
        if table_options:
            raise ValueError("--column-map and the unit options are for tables; the dVRK "
                             "streams metres, radians and seconds.")
        arms = {}
        for item in args.udp:
            arm, sep, address = item.partition("=")
            if not sep or arm in arms:
                raise ValueError(f"--udp {item!r}: expected ARM=[HOST:]PORT, once per arm "
                                 "(PSM1, PSM2, PSM3, ECM).")
            arms[arm] = address
        source = UdpSource(arms, psm_frame=args.psm_frame)
        where = ", ".join(f"{a} {h}:{p}" for a, (h, p) in source.addresses_.items())
    else:
        if args.source != "-" and _source_kind(args.source) != "table":
            raise ValueError(f"SOURCE {args.source!r}: --follow, --send and --jsonl stream a "
                             "CSV or Parquet table, stdin (-) or --udp.")
        if args.source == "-" and args.follow:
            raise ValueError("--follow follows a file; stdin (-) is read as it arrives anyway.")
        live = args.follow or args.source == "-"
        source = TableSource(
            sys.stdin.buffer if args.source == "-" else args.source, fs=predictor.fs_,
            follow=args.follow, speed=None if live else args.speed,
            column_map=_column_map(args.column_map), length_unit=args.length_unit,
            angle_unit=args.angle_unit, time_unit=args.time_unit)
        where = "stdin" if args.source == "-" else args.source
    sinks = [UdpSink(args.send, every=args.send_every)] if args.send else []
    sinks.append(JsonLinesSink(every=args.send_every) if args.jsonl else AlarmPrinter())
    lab = model.labeller
    motion = CameraMotion(predictor.fs_, threshold=lab.get("threshold", 0.005),
                          hysteresis=lab.get("hysteresis", 0.4))
    say = sys.stderr if args.jsonl else sys.stdout
    print(f"Listening: {where} (a tick every {model.hop / predictor.fs_:g} s"
          + (f"; sending to {args.send}" if args.send else "") + ").", file=say, flush=True)
    try:
        summary = run_stream(predictor, source, sinks, motion=motion,
                             stale_after=args.stale_after or 0.2,
                             idle_timeout=args.idle_timeout)
    finally:
        source.close()
        for sink in sinks:
            sink.close()
    lat = summary.latency_ms
    print(f"{summary.ticks} ticks, {summary.alarms} alarms, {summary.stale_ticks} stale, from "
          f"{summary.samples} samples ({summary.stopped_by}). Receive-to-send latency: p50 "
          f"{lat['median']:.3f} ms, p99 {lat['p99']:.3f} ms, max {lat['max']:.3f} ms. "
          f"Received: " + ", ".join(f"{k} {v}" for k, v in summary.received.items())
          + ". Faults: " + ", ".join(f"{k} {v}" for k, v in summary.faults.items()) + ".",
          file=say, flush=True)
    return summary


def _stream(args):
    import numpy as np

    from .metrics import movement_mask

    if args.speed < 0 or not math.isfinite(args.speed):
        raise ValueError(f"--speed must be >= 0 (0: as fast as possible); got {args.speed}.")
    if args.udp or args.source in ("-", None) or args.follow or args.send or args.jsonl:
        return _stream_live(args)
    kind = _source_kind(args.source)
    if kind == "folder":
        raise ValueError(f"SOURCE {args.source!r} is a folder; stream one table or one bag.")
    model, _ = _load(args)
    _model_arms(args, model)
    args.data = [args.source]
    recordings = _read_data(args, [kind], _column_map(args.column_map))
    alarms, latencies, glitches = [], [], {}
    for rec in recordings:
        movements = model.movements(rec)
        predictor = model.streaming_predictor(glitch="hold")
        raw = rec.raw_channels()
        # what the controller knows at each sample: whether the camera moves (the same
        # convention as the offline trace: the state at the anchor's time)
        moving = None if movements is None else movement_mask(
            (np.arange(rec.n_samples) + 1) / rec.fs, movements)
        onsets = None if movements is None else movements[:, 0]
        print(f"Streaming {rec.name} ({rec.duration:.1f} s at {rec.fs:g} Hz, a tick every "
              f"{model.hop / rec.fs:g} s, "
              + ("as fast as possible" if args.speed == 0 else f"{args.speed:g}x real time")
              + ")...", flush=True)
        step = model.hop
        started = time.perf_counter()
        for i in range(0, rec.n_samples, step):
            if args.speed > 0:
                due = started + i / rec.fs / args.speed
                pause = due - time.perf_counter()
                if pause > 0:
                    time.sleep(pause)
            t0 = time.perf_counter()
            res = predictor.update(raw[i:i + step], moving=None if moving is None
                                   else moving[i:i + step])
            if res.proba.size:
                latencies.append((time.perf_counter() - t0) / res.proba.size)
            for t, p in zip(res.time[res.alarm], res.proba[res.alarm], strict=True):
                lead = ""
                if onsets is not None:
                    ahead = onsets[onsets >= t - 1e-9]
                    lead = (f"   next movement in {ahead[0] - t:.2f} s" if ahead.size
                            else "   no later movement")
                alarms.append({"recording": rec.name, "time": float(t), "probability": float(p)})
                print(f"ALARM  t={t:.3f} s  p={p:.3f}{lead}", flush=True)
        for name, n in predictor.glitches_.items():
            glitches[name] = glitches.get(name, 0) + n
    if latencies:
        q = np.percentile(np.asarray(latencies) * 1e3, [50, 90, 99])
        print(f"{len(alarms)} alarms. Latency per tick: p50 {q[0]:.3f} ms, p90 {q[1]:.3f} ms, "
              f"p99 {q[2]:.3f} ms. Glitches: "
              + ", ".join(f"{k} {v}" for k, v in glitches.items()) + ".")
    return alarms


def _num(value):
    return f"{value:.4g}" if isinstance(value, (int, float)) and not isinstance(
        value, bool) else repr(value)


def _info(args):
    from .persistence import FORMAT_VERSION
    from .workflow import ModelComparison, camera_model_card

    path = Path(args.model)
    if not path.is_file():
        raise ValueError(f"No model file at {args.model!r}.")
    key = _key(args)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        info, card = camera_model_card(path, key=key)
    signed_unverified = any("is signed" in str(w.message) for w in caught)
    status = ("signed, verified with the key" if key is not None else
              "signed; not verified (pass --key or set " + KEY_ENV + ")"
              if signed_unverified else "unsigned")
    if args.json:
        print(json.dumps({"signature": status, **info}, indent=1))
        return info
    print(f"File {path}: {info['format']} format version {info['format_version']} "
          f"(this skcam reads {FORMAT_VERSION}); signature: {status}.")
    versions = info.get("versions") if isinstance(info.get("versions"), dict) else {}
    current = _results_header([])["versions"]
    print("Saved with " + ", ".join(
        f"{lib} {v}" + (f" (now {current[lib]})" if lib in current and current[lib] != v
                        else "") for lib, v in versions.items()) + ".")
    if not isinstance(card, dict):
        print(f"No model card: saved by skcam.persistence.save_model, not skcam fit "
              f"(model {info.get('model', {}).get('class')}).")
        return info
    data = card.get("data") if isinstance(card.get("data"), dict) else {}
    print(f"Model {card.get('model')!r}: {card.get('description', '')}; created "
          f"{card.get('created')}.")
    print(f"Data: {data.get('recordings')} recordings, {data.get('minutes')} min at "
          f"{data.get('fs')} Hz, surgeons {data.get('surgeons')}, tasks {data.get('tasks')}; "
          f"{data.get('camera_movements')} camera movements, {data.get('anchors')} anchors "
          f"({data.get('positives')} positive).")
    lab = card.get("labeller") if isinstance(card.get("labeller"), dict) else {}
    print(f"Labelling: horizon {lab.get('horizon')} s, history {lab.get('history')} s, "
          f"movements {lab.get('movements')!r}, groups by {card.get('group_by')!r}.")
    try:
        print("\n" + ModelComparison(**card["scores"]).format(confusion=False) + "\n")
    except (KeyError, TypeError, ValueError, AttributeError, IndexError):
        print("(the card's scores are unreadable)")
    policy = card.get("policy") if isinstance(card.get("policy"), dict) else {}
    held = policy.get("held_out") if isinstance(policy.get("held_out"), dict) else {}
    print(f"Alarm policy: {_num(policy.get('target_rate'))} false alarms/min asked, "
          f"threshold {_num(policy.get('threshold'))}, fitted on {policy.get('fitted_on')}; "
          f"on held-out folds {_num(held.get('false_alarms_per_minute'))} false alarms/min, "
          f"recall {_num(held.get('recall'))}.")
    print(f"Calibration: {card.get('calibration')}; a tick every {card.get('hop')} samples.")
    return info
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
  instruments and the camera). --simulator-version 3 simulates surgeons with traits
  (simulate_recordings(version=3)); its report adds the population ceiling beside the
  oracle's.

Results go to --out: runs.csv (the rows of each cell, appended as cells finish, so a
rerun resumes), report.md and figures (PNG at 300 dpi and SVG).
"""


def _experiment_help():
    import textwrap

    try:
        from .study import EXPERIMENTS
    except ImportError:  # pragma: no cover - without the study extra
        return "  (install skcam[study] to list them)"

    # Names padded to the longest plus two spaces ('undersampling' had touched its text).
    width = max(len(name) for name in EXPERIMENTS) + 2
    lines = []
    for name, exp in EXPERIMENTS.items():
        text = textwrap.wrap(exp.help or exp.title, width=70)
        lines.append(f"  {name:<{width}}{text[0] if text else ''}")
        lines += [" " * (width + 2) + t for t in text[1:]]
    return "\n".join(lines)


_FIT_EPILOG = """\
what it does:
  reads the recordings (skcam.io), labels them (HorizonLabeller: --horizon, --history,
  the movement detection), evaluates the model by leave-one-surgeon-out (or --groups
  recording, --folds K) beside the reactive tracking rule, a stratified guess and
  random alarms at each recording's movement rate, on the same folds, at the window
  level (the paper's accuracy, TPR, TNR, confusion matrix) and the event level (recall
  with a 0.25-1 s lead at 0.5, 1 and 2 false alarms per minute); fits an alarm policy
  at --alarm-rate on cross-fitted traces (each recording streamed by a fold's model
  that did not see its surgeon) and reports the rate it holds on held-out folds; then
  refits on everything and saves one signed bundle (skcam.workflow.CameraModel): the
  labelling settings, the fitted pipeline, the calibration, the alarm policy and a
  model card.

signing:
  --key KEY or the environment variable {key_env} signs the file with HMAC-SHA256;
  predict, stream and info given the same key refuse a modified or unsigned file.
"""


def _add_data_options(parser, *, many=True):
    own = parser.add_argument_group("recordings (skcam.io)")
    if many:
        own.add_argument("--data", nargs="+", required=True, metavar="PATH",
                         help="folders of tables with a manifest, ROS 1 .bag files, ROS 2 bag "
                              "folders, or single CSV/Parquet tables")
    own.add_argument("--manifest", metavar="FILE", default="manifest.csv",
                     help="manifest of a folder, relative to it or absolute (default "
                          "manifest.csv)")
    _add_table_options(own)
    own.add_argument("--arms", nargs="+", default=None, metavar="ARM",
                     help="instrument arms of ROS bags (default PSM1 PSM2 for fit; the "
                          "model's arms PSM1 ... PSMn for predict and stream)")


def _add_key(parser):
    parser.add_argument("--key", default=None,
                        help=f"HMAC key to sign or verify the model file (default: the "
                             f"environment variable {KEY_ENV})")


def _add_table_options(group):
    """How recording tables are read (skcam.io.read_folder / read_table): the options
    ``skcam study --data`` and ``skcam fit/predict --data`` share."""
    group.add_argument("--column-map", metavar="JSON",
                       help='file column -> channel, e.g. \'{"PSM1_X": "psm1_x"}\'')
    group.add_argument("--length-unit", choices=("m", "cm", "mm"), default="m",
                       help="unit of the position columns (default m)")
    group.add_argument("--angle-unit", choices=("rad", "deg"), default="rad",
                       help="unit of the gripper angle (default rad)")
    group.add_argument("--time-unit", choices=("s", "ms", "us", "ns"), default="s",
                       help="unit of the time column (default s)")
    group.add_argument("--fs", type=float, default=None,
                       help="sampling rate in Hz (default: the manifest's or each file's)")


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
    sub = parser.add_subparsers(dest="command", required=True,
                                metavar="{demo,study,fit,predict,stream,info}")
    p_demo = sub.add_parser("demo", help="compare models on the built-in simulated data",
                            parents=[debug],
                            description="Simulate, label, hold out two surgeons, fit the "
                            "paper's method (lstm-ensemble) and 'best' beside the reactive "
                            "tracking rule and a stratified guess, and print the paper's "
                            "metrics beside the Bayes ceiling.")
    p_demo.add_argument("--seed", type=int, default=0, help="seeds everything (default 0)")
    p_demo.add_argument("--model", default=None,
                        help="run this model of skcam.make_camera_pipeline alone (default: "
                        f"{' and '.join(DEMO_MODELS)})")
    p_demo.add_argument("--members", type=int, default=None,
                        help="ensemble size (default: the model's own)")
    p_demo.add_argument("--duration", type=float, default=None,
                        help="window duration in seconds (default: the model's own)")
    p_demo.add_argument("--event-level", action="store_true",
                        help="also stream the held-out recordings and score alarms (slower)")
    p_demo.add_argument("--quick", action="store_true", help="small smoke run")
    p_demo.add_argument("--simulator-version", type=int, choices=(2, 3), default=2,
                        help="version of the built-in simulator (default 2; 3: surgeons "
                             "with traits, and the population ceiling beside the oracle's)")
    p_demo.add_argument("--results", metavar="FILE.json", default=None,
                        help="also write the table (JSON with command, versions, machine and "
                             "date, and a CSV table)")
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
    p_study.add_argument("--dask", metavar="ADDRESS", default=None,
                         help="run the cells on the Dask cluster whose scheduler is at "
                              "ADDRESS (e.g. tcp://10.0.0.5:8786; needs skcam[dask])")
    p_study.add_argument("--seed", type=int, default=0,
                         help="seeds the labeller and the simulated data (default 0)")
    p_study.add_argument("--simulator-version", type=int, choices=(2, 3), default=2,
                         help="version of the built-in simulator (default 2; 3: surgeons "
                              "with traits, and the population ceiling beside the "
                              "oracle's; see the simulator page)")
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
    _add_table_options(own)

    p_fit = sub.add_parser(
        "fit", help="evaluate a model on your recordings beside the references, save it",
        parents=[debug], formatter_class=argparse.RawDescriptionHelpFormatter,
        description="Label your recordings, evaluate a model by grouped folds beside the "
                    "trivial references, refit it and save a signed model file.",
        epilog=_FIT_EPILOG.format(key_env=KEY_ENV))
    _add_data_options(p_fit)
    p_fit.add_argument("--model", default="best",
                       help="a model of skcam.make_camera_pipeline (default best)")
    p_fit.add_argument("--out", required=True, metavar="MODEL.skcam",
                       help="the model file to write")
    _add_key(p_fit)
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
                     help="seconds of kinematics per anchor (default 2)")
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

    p_predict = sub.add_parser(
        "predict", help="probability traces, alarms and plots of new recordings",
        parents=[debug],
        description="Run a model file over recordings: per recording a table (time, "
                    "probability, calibrated probability, alarm, camera moving) and a plot "
                    "of the trace; a summary of the event-level scores where the camera "
                    "movements are known.")
    p_predict.add_argument("model", metavar="MODEL.skcam", help="a file written by skcam fit")
    _add_data_options(p_predict)
    p_predict.add_argument("--out", required=True, metavar="DIR", help="output folder")
    _add_key(p_predict)
    p_predict.add_argument("--format", choices=("csv", "parquet"), default="csv",
                           help="table format (default csv)")
    p_predict.add_argument("--plot", choices=("png", "svg", "none"), default="png",
                           help="plot format (default png)")
    p_predict.add_argument("--quiet", action="store_true", help="no progress output")

    p_stream = sub.add_parser(
        "stream", help="replay a recording through the streaming predictor", parents=[debug],
        description="Replay a recording (CSV/Parquet table, ROS 1 .bag, ROS 2 bag folder) "
                    "through skcam.online.StreamingPredictor, printing alarms as they are "
                    "raised, then the latency per tick and the glitch counts.")
    p_stream.add_argument("model", metavar="MODEL.skcam", help="a file written by skcam fit")
    p_stream.add_argument("source", metavar="SOURCE", nargs="?",
                          help="a table or a ROS bag; - for CSV lines on stdin")
    p_stream.add_argument("--speed", type=float, default=1.0,
                          help="replay speed, x real time (default 1; 0: as fast as "
                               "possible)")
    # -- live (skcam.online.run_stream); kept together for skcam/cli/stream.py
    live = p_stream.add_argument_group("live (skcam.online.run_stream)")
    live.add_argument("--follow", action="store_true",
                      help="follow a growing CSV (appended to) or Parquet file (replaced by "
                           "longer versions)")
    live.add_argument("--udp", action="append", metavar="ARM=[HOST:]PORT",
                      help="the dVRK socket streamer: one per arm (PSM1, PSM2, PSM3, ECM); "
                           "HOST defaults to 127.0.0.1")
    live.add_argument("--psm-frame", choices=("camera", "base"), default="camera",
                      help="frame of the PSM poses: the camera's, or the ECM's base "
                           "(default camera)")
    live.add_argument("--send", metavar="HOST:PORT",
                      help="send the controller one UDP JSON datagram per tick (or alarm)")
    live.add_argument("--send-every", choices=("tick", "alarm"), default="tick",
                      help="what --send and --jsonl emit (default tick)")
    live.add_argument("--jsonl", action="store_true",
                      help="JSON lines on stdout instead of alarm lines")
    live.add_argument("--stale-after", type=float, default=None, metavar="S",
                      help="an arm silent for S seconds is stale: no alarm (default 0.2)")
    live.add_argument("--idle-timeout", type=float, default=None, metavar="S",
                      help="stop S seconds after the last data (default: run until Ctrl-C)")
    _add_key(p_stream)
    _add_data_options(p_stream, many=False)

    p_info = sub.add_parser("info", help="a model file's card, signature and versions",
                            parents=[debug],
                            description="Print a model file's card, signature status and "
                                        "library versions, without building the model.")
    p_info.add_argument("model", metavar="MODEL.skcam", help="a model file")
    _add_key(p_info)
    p_info.add_argument("--json", action="store_true", help="print the manifest as JSON")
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
    column_map = _column_map(args.column_map)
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
    config = PRESETS[args.preset]
    config = config.replace(device=args.device, precision=args.precision,
                            member_training=args.member_training,
                            simulator={**config.simulator, "version": args.simulator_version})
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
    with _on_cluster(args.dask):
        run_study(recordings, config=config, out_dir=args.out,
                  n_jobs=-1 if args.dask and args.n_jobs == 1 else args.n_jobs,
                  random_state=args.seed, resume=not args.no_resume,
                  experiments=args.experiments, verbose=0 if args.quiet else 1)
    print(f"Report: {Path(args.out) / 'report.md'}")


def main(argv=None):
    """Entry point of the ``skcam`` command.

    User errors (bad arguments, unreadable data, a refused model file) print one line
    ``skcam: error: ...`` and exit with status 2; ``--debug`` shows the traceback
    instead.
    """
    parser = build_parser()
    argv = sys.argv[1:] if argv is None else list(argv)
    args = parser.parse_args(argv)
    try:
        if args.command == "study":
            _study(args)
        elif args.command == "demo":
            from . import camera_model_names

            if args.model is not None and args.model not in camera_model_names():
                raise ValueError(f"--model must be one of {sorted(camera_model_names())}; "
                                 f"got {args.model!r}.")
            if args.members is not None and args.members < 1:
                raise ValueError(f"--members must be at least 1; got {args.members}.")
            if args.duration is not None and not args.duration > 0:
                raise ValueError(f"--duration must be positive; got {args.duration}.")
            if args.results is not None and not Path(args.results).parent.is_dir():
                raise ValueError(f"--results {args.results!r}: its folder does not exist.")
            results = demo(seed=args.seed, model=args.model, n_estimators=args.members,
                           duration=args.duration, quick=args.quick,
                           event_level=args.event_level,
                           simulator_version=args.simulator_version)
            if args.results is not None:
                _write_results(args.results, argv, results["comparison"])
                print(f"Results: {args.results} and {Path(args.results).with_suffix('.csv')}")
        elif args.command == "fit":
            _fit(args, argv)
        elif args.command in ("predict", "stream"):
            from threadpoolctl import threadpool_limits

            with threadpool_limits(1):  # a controller's core: no OpenMP/BLAS oversubscription
                (_predict if args.command == "predict" else _stream)(args)
        elif args.command == "info":
            _info(args)
    except (ValueError, OSError, ImportError) as exc:
        if args.debug:
            raise
        message = " ".join(str(exc).split())  # one line, whatever the message holds
        parser.exit(2, f"skcam: error: {message}\n")
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
