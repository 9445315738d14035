"""``skcam demo``: the models compared on the built-in simulated data, printed."""

import sys
import time
from pathlib import Path

from ._common import print_results, write_results


def add_parser(sub, parents):
    from ..workflow import DEMO_MODELS

    p = sub.add_parser("demo", help="compare models on the built-in simulated data",
                       parents=parents,
                       description="Simulate, label, hold out two surgeons, fit a small "
                       "balanced LSTM ensemble (lstm-ensemble: 5 x 32 units, soft vote; "
                       "the paper's method at CPU size) and 'best' beside the reactive "
                       "tracking rule and a stratified guess, and print the paper's "
                       "metrics beside the Bayes ceiling.")
    p.add_argument("--seed", type=int, default=0, help="seeds everything (default 0)")
    p.add_argument("--model", default=None,
                   help="run this model of skcam.make_camera_pipeline alone (default: "
                   f"{' and '.join(DEMO_MODELS)})")
    p.add_argument("--members", type=int, default=None,
                   help="ensemble size (default: the model's own)")
    p.add_argument("--duration", type=float, default=None,
                   help="window duration in seconds (default: the model's own)")
    p.add_argument("--event-level", action="store_true",
                   help="also stream the held-out recordings and score alarms (slower)")
    p.add_argument("--quick", action="store_true", help="small smoke run")
    p.add_argument("--simulator-version", type=int, choices=(2, 3), default=3,
                   help="version of the built-in simulator (default 3: surgeons with "
                        "traits, and the population ceiling beside the oracle's; 2: the "
                        "earlier simulator)")
    p.add_argument("--results", metavar="FILE.json", default=None,
                   help="also write the table (JSON with command, versions, machine and "
                        "date, and a CSV table)")
    return p


def run(args, argv):
    from .._factory import camera_model_names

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
                   duration=args.duration, quick=args.quick, event_level=args.event_level,
                   simulator_version=args.simulator_version)
    if args.results is not None:
        write_results(args.results, argv, results["comparison"])
        print_results(args.results)


def demo(seed=0, model=None, n_estimators=None, duration=None, quick=False,
         event_level=False, simulator_version=3, out=sys.stdout):
    """Simulate, label, hold out two surgeons, and compare models beside the ceiling.

    By default a small balanced LSTM ensemble (``"lstm-ensemble"``: 5 × 32 units, soft
    vote, with geometry channels; the paper's method at CPU size, not its 15-member,
    hard-voting network ``"paper"``) and ``"best"`` are fitted
    on the same training surgeons and scored on the same balanced test windows of the
    same two held-out surgeons, beside the reactive tracking rule, a stratified guess and
    the simulator's Bayes ceiling (the oracle that knows the true probability of a
    movement starting after each window), so every figure reads as a share of what is
    achievable. The data, labelling, models and split are
    :func:`skcam.workflow.demo_setup`'s; the table is
    :func:`skcam.workflow.compare_models`'s, the one ``skcam fit`` prints on your
    recordings. Anchors are labelled on the simulator's true onsets
    (``HorizonLabeller(movements="metadata")``), for which the ceiling is exact.

    Parameters
    ----------
    seed : int, default=0
        Seeds the data, the split and the models.
    model : str or None, default=None
        One name of :func:`skcam.camera_model_names` to run alone (beside the
        references); None: :data:`skcam.workflow.DEMO_MODELS`.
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
    simulator_version : {2, 3}, default=3
        ``simulate_recordings(version=...)``: 3 simulates surgeons with traits, and the
        table adds the population ceiling beside the oracle's; 2 is the earlier
        simulator, kept to reproduce figures measured on it.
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

    from ..metrics import format_confusion_table
    from ..workflow import compare_models, demo_setup

    def say(*args):
        print(*args, file=out, flush=True)

    t0 = time.perf_counter()
    setup = demo_setup(seed=seed, model=model, n_estimators=n_estimators, duration=duration,
                       quick=quick, event_level=event_level,
                       simulator_version=simulator_version)
    recordings = setup.recordings
    say(f"Simulated {len(recordings)} recordings with simulator version {simulator_version} "
        f"({sum(len(r.metadata['true_onsets']) for r in recordings)} camera movements, "
        f"{recordings[0].fs:g} Hz, {recordings[0].duration / 60:g} min each).")
    for label, _ in setup.models:
        say(f"  {label}: {setup.descriptions[label]}")
    say("Labelling 2-s histories, holding out two surgeons, fitting every model on the "
        "others" + (" and streaming the held-out recordings" if event_level else "")
        + "...")
    comparison = compare_models(
        recordings, setup.models, **setup.options,
        progress=out if getattr(out, "isatty", lambda: False)() else None)
    say(f"Held-out surgeons: {', '.join(comparison.folds[0])}.\n")
    say(comparison.format(confusion=False))
    ceiling = comparison.row("Bayes ceiling (oracle)")
    population = next((r for r in comparison.rows if r["model"] == "Bayes ceiling (population)"),
                      {"accuracy": None, "auc": None})
    say("")
    for label, _ in setup.models:
        row = comparison.row(label)
        share, against = comparison.share(label)
        which = "" if against == "Bayes ceiling (oracle)" else " population"
        say(f"{label}: {share:.0%} of the gain above chance that the{which} ceiling allows "
            f"(fit {row['fit_seconds']:.0f} s).")
    say("(the paper's own network, 15 x LSTM(1100, 300), hard vote (\"paper\"), on its "
        "real data, test set: accuracy 0.72 +- 0.02, TPR 0.74 +- 0.02, TNR 0.70 +- 0.04; "
        "other data, other model: a reference, not a comparison)")
    first_label = setup.models[0][0]
    first = comparison.row(first_label)
    say(f"\n{first_label}: confusion matrix on the held-out surgeons' balanced windows")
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
