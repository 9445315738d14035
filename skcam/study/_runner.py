"""The study runner: the registered experiments' cells, resumable, in parallel."""

import csv
import json
import math
from pathlib import Path

from joblib import Parallel, delayed

from ..datasets import simulate_recordings
from . import _experiments  # noqa: F401  (registers the built-in experiments)
from ._data import StudyData
from ._presets import PRESETS, StudyConfig
from ._registry import EXPERIMENTS, cell_key, selected

#: Columns of the study's CSV, one row per (cell, voting, n_members).
COLUMNS = ("experiment", "model", "arch", "duration", "horizon", "features", "voting",
           "n_members", "undersampling", "coupling", "filtering", "derivative",
           "camera_start", "split", "onsets", "seed", "accuracy", "tpr", "tnr", "ceiling",
           "n_test_pos", "n_test_neg", "fit_seconds", "detail")


#: Seconds of a run besides its cells, for :func:`plan_seconds`: starting (imports, 5.4
#: CPU s on the development CPU) and simulating the study's data; starting the workers
#: (each imports skcam and torch) when cells run side by side; writing one experiment's
#: report section and figures (10.9 CPU s for the ten experiments of the test fixture).
RUN_SECONDS = 7.0
WORKER_SECONDS = 5.5
REPORT_SECONDS = 1.1

#: The settings that change a study's numbers without being part of any cell's key: a
#: folder's rows must all have been computed under the same ones (the simulator's
#: arguments among them: its version changes the data).
RUN_SETTINGS = ("device", "precision", "member_training", "simulator")


def _check_run_settings(out, config, resume):
    """Record the run settings in ``out/study.json``; refuse to resume under others."""
    path = out / "study.json"
    settings = {name: getattr(config, name) for name in RUN_SETTINGS}
    if resume and path.exists() and (out / "runs.csv").exists():
        try:
            recorded = json.loads(path.read_text())
        except (OSError, ValueError) as exc:
            raise ValueError(f"{path} is not readable JSON ({exc}); remove it or use "
                             "resume=False.") from exc
        differ = {k: (recorded.get(k), v) for k, v in settings.items()
                  if k in recorded and recorded[k] != v}
        if differ:
            said = ", ".join(f"{k}={old!r} (now {new!r})" for k, (old, new) in differ.items())
            raise ValueError(f"{out / 'runs.csv'} was computed with {said}; resuming would "
                             "mix rows of both. Use another output folder, resume=False, or "
                             "the recorded settings.")
    path.write_text(json.dumps(settings, indent=1))


def _resolve(config, preset):
    if config is None:
        if preset not in PRESETS:
            raise ValueError(f"Unknown preset {preset!r}; choose from {list(PRESETS)}.")
        config = PRESETS[preset]
    if not isinstance(config, StudyConfig):
        raise ValueError(f"config must be a StudyConfig; got {type(config).__name__}.")
    return config


def study_cells(config, experiments=None):
    """The cells of the study: one dict of conditions per fit-and-evaluate unit.

    Parameters
    ----------
    config : StudyConfig
        The study to run.
    experiments : list of str, default=None
        Registered experiments (default: the preset's, see ``StudyConfig.experiments``).

    Returns
    -------
    cells : list of dict
        Each names its ``experiment``, its conditions and a ``seed``, in run order
        (experiments of a lower stage first).

    Examples
    --------
    >>> from skcam.study import PRESETS, study_cells
    >>> cells = study_cells(PRESETS["quick"])
    >>> sorted({c["experiment"] for c in cells})  # doctest: +NORMALIZE_WHITESPACE
    ['ablation', 'baselines', 'horizon', 'leak', 'lstm_core', 'models', 'online',
     'protocol', 'search', 'undersampling']
    """
    exps = sorted(selected(config, experiments), key=lambda e: e.stage)
    return [{"experiment": e.name, **c} for e in exps for c in e.cells(config)]


def _with_search(config, rows):
    """Put the search's best candidate into the config as the ``"search"`` network."""
    found = [r for r in rows if r.get("experiment") == "search" and r.get("detail")]
    if not found:
        return config
    best = json.loads(found[-1]["detail"])["best_params"]
    best = {k: tuple(v) if isinstance(v, list) else v for k, v in best.items()}
    return config.replace(architectures={**config.architectures, "search": best})


def _run(experiment, cell, data, config):
    from threadpoolctl import threadpool_limits

    # One BLAS/OpenMP thread per cell, as the LSTMs' one torch thread: cells run side by
    # side (n_jobs), and gradient boosting's threads fought over the cores otherwise.
    with threadpool_limits(limits=1):
        return experiment.run(cell, data, config)


def dry_run(config=None, *, preset="quick", experiments=None, recordings=None,
            random_state=0, throughput=None):
    """The cells of a study, their networks and estimated cost, without training.

    Each cell's cost is an estimate of its seconds on one core. LSTM training counts
    every epoch (an upper bound where early stopping ends sooner; the search counts its
    halving resources): training FLOPs divided by ``throughput`` at each cell's network
    size. Without ``throughput`` the rate is the fixed 100 GFLOP/s measured for
    ``LSTMClassifier.paper()`` on one core of the development machine; :func:`calibrate`
    measures it on the study's device in a few seconds (small networks train far below
    that rate). The other models cost what they were measured to take a fold on the
    development CPU, scaled by the number of windows (``MODEL_SECONDS`` in the
    experiments' cost model), and the event level what its cell took, scaled by the
    recorded minutes. :func:`plan_seconds` projects the wall time for ``n_jobs``.

    Parameters
    ----------
    config : StudyConfig, default=None
        Overrides ``preset``.
    preset : str, default="quick"
    experiments : list of str, default=None
    recordings : list of Recording, default=None
        The data (labelled once to count the windows); the built-in simulator's when None.
    random_state : int, default=0
    throughput : Throughput, default=None
        Training throughput (:func:`calibrate`); None: the fixed estimate.

    Returns
    -------
    plan : list of dict
        One per cell: ``experiment``, ``cell`` (the conditions), ``network`` and
        ``seconds``.

    Examples
    --------
    >>> from skcam.study import dry_run
    >>> plan = dry_run(preset="paper", experiments=["horizon"])
    >>> plan[0]["network"]  # doctest: +ELLIPSIS
    '15 x LSTM 1100-300 (LSTMClassifier.paper(); ...'
    """
    config = _resolve(config, preset)
    cells = study_cells(config, experiments)
    if recordings is None:
        recordings = simulate_recordings(**{**config.simulator, "random_state": random_state})
    d = StudyData(config, list(recordings), random_state).get()
    sizes = {"n_pos": int(d.y.sum()), "n_neg": int((d.y == 0).sum()),
             "throughput": throughput}
    plan = []
    for cell in cells:
        exp = EXPERIMENTS[cell["experiment"]]
        conditions = {k: v for k, v in cell.items() if k != "experiment"}
        if cell.get("arch") == "search" and "search" not in config.architectures:
            network, seconds = "the search's best network (known after the search)", math.nan
        else:
            try:
                network, seconds = exp.describe(conditions, config, sizes)
            except TypeError:  # an experiment whose describe takes no sizes
                network, seconds = exp.describe(conditions, config)
        plan.append({"experiment": exp.name, "cell": conditions, "network": network,
                     "seconds": float(seconds)})
    return plan


def plan_seconds(plan, n_jobs=1):
    """The wall time a plan projects with ``n_jobs`` cells side by side.

    The runner runs the stages one after another (the search first) and hands each
    stage's cells, in order, to the first free of ``n_jobs`` workers; the projection
    does the same with each cell's estimated seconds (cells of unknown cost count
    nothing), then adds the run's own work: :data:`RUN_SECONDS` to start and simulate
    the data, :data:`WORKER_SECONDS` to start the workers (with ``n_jobs`` > 1) and
    :data:`REPORT_SECONDS` per experiment to write its report.

    Parameters
    ----------
    plan : list of dict
        What :func:`dry_run` returns.
    n_jobs : int, default=1
        Workers (``skcam study --n-jobs``); -1: every core.

    Returns
    -------
    seconds : float

    Examples
    --------
    >>> from skcam.study import plan_seconds
    >>> plan = [{"experiment": "horizon", "cell": {"seed": s}, "network": "LSTM",
    ...          "seconds": 60.0} for s in range(3)]
    >>> plan_seconds(plan, n_jobs=2) - plan_seconds(plan, n_jobs=3)  # two rounds, or one
    60.0
    """
    import heapq
    import os

    if not isinstance(n_jobs, int) or n_jobs == 0 or n_jobs < -1:
        raise ValueError(f"n_jobs must be a positive int or -1; got {n_jobs!r}.")
    workers = (os.cpu_count() or 1) if n_jobs == -1 else n_jobs
    total = (RUN_SECONDS + (WORKER_SECONDS if workers > 1 else 0.0)
             + REPORT_SECONDS * len({p["experiment"] for p in plan}))
    stages = {}
    for p in plan:
        exp = EXPERIMENTS.get(p["experiment"])
        stages.setdefault(getattr(exp, "stage", 1), []).append(p["seconds"])
    for stage in sorted(stages):
        free = [0.0] * workers
        for seconds in stages[stage]:
            heapq.heappush(free, heapq.heappop(free) + (0.0 if math.isnan(seconds)
                                                        else seconds))
        total += max(free)
    return total


def _duration(seconds):
    if seconds < 3600:
        return f"{seconds / 60:.1f} min"
    return f"{seconds / 3600:.1f} h" + (f" = {seconds / 86400:.1f} days"
                                         if seconds >= 86400 else "")


def format_plan(plan, throughput=None, n_jobs=None):
    """The dry run as text: one line per cell and the total per experiment.

    Parameters
    ----------
    plan : list of dict
        What :func:`dry_run` returns.
    throughput : Throughput, default=None
        The one the plan was costed with: its device and rates head the text, and
        the totals are hours on that device.
    n_jobs : int, default=None
        With it, the last line projects the wall time with that many cells side by
        side (:func:`plan_seconds`).

    Returns
    -------
    text : str

    Examples
    --------
    >>> from skcam.study import format_plan
    >>> print(format_plan([{"experiment": "horizon", "cell": {"seed": 0}, "network": "LSTM",
    ...                     "seconds": 7200.0}]))  # doctest: +NORMALIZE_WHITESPACE
    horizon        seed=0 | LSTM | ~7200 s
    <BLANKLINE>
    horizon        1 cells, ~2.0 core-hours
    total          1 cells, ~2.0 core-hours (an estimate; see skcam.study.dry_run)
    """
    lines = []
    totals = {}
    for p in plan:
        conditions = ", ".join(f"{k}={v}" for k, v in p["cell"].items())
        cost = "?" if math.isnan(p["seconds"]) else f"{p['seconds']:.0f} s"
        lines.append(f"{p['experiment']:<14} {conditions} | {p['network']} | ~{cost}")
        totals.setdefault(p["experiment"], [0, 0.0])
        totals[p["experiment"]][0] += 1
        if not math.isnan(p["seconds"]):
            totals[p["experiment"]][1] += p["seconds"]
    lines.append("")
    unit = "core-hours" if throughput is None or not throughput.measured else (
        f"hours on {throughput.device}")
    for name, (n, s) in totals.items():
        lines.append(f"{name:<14} {n} cells, ~{s / 3600:.1f} {unit}")
    total = sum(s for _, s in totals.values())
    lines.append(f"{'total':<14} {len(plan)} cells, ~{total / 3600:.1f} {unit}"
                 + (f" = {total / 86400:.1f} days" if total >= 86400 else "")
                 + " (an estimate; see skcam.study.dry_run)")
    if n_jobs is not None:
        lines.append(f"{'wall time':<14} ~{_duration(plan_seconds(plan, n_jobs))} with "
                     f"--n-jobs {n_jobs}, report included")
    return "\n".join(([str(throughput), ""] if throughput is not None else []) + lines)


def run_study(recordings=None, *, preset="quick", config=None, out_dir="skcam-report",
              n_jobs=1, random_state=0, resume=True, verbose=1, experiments=None):
    """Run the study's registered experiments, write ``runs.csv``, ``report.md`` and figures.

    Every experiment (see :data:`EXPERIMENTS`) is a list of *cells* (conditions x
    seed). Each cell is fitted and scored on its own (most on the folds of a
    cross-validation grouped by surgeon, the leak-free default) and appends its rows to
    ``runs.csv`` as soon as it finishes, so an interrupted study resumes where it
    stopped (``resume=True`` skips cells already in the CSV). "accuracy" is the mean of
    TPR and TNR, the expected accuracy on a balanced test set such as the paper's; on
    simulated data every row also carries the simulator's Bayes ceiling.

    Parameters
    ----------
    recordings : list of Recording, default=None
        The data; the built-in simulator's default data set when None. The protocol and
        leak experiments always use simulated data (they need a known coupling).
    preset : {"quick", "standard", "paper"}, default="quick"
        See :data:`PRESETS`. ``quick`` is a smoke run of every experiment on tiny data
        (minutes on 2 cores); ``standard`` runs every experiment at a small scale (tens
        of minutes); ``paper`` runs the paper's architectures, grid, final network and
        10 seeds (days on a CPU).
    config : StudyConfig, default=None
        Overrides ``preset``.
    out_dir : str or Path, default="skcam-report"
        Output folder.
    n_jobs : int, default=1
        Cells run in parallel (joblib; each cell uses one torch thread). Under
        ``joblib.parallel_config(backend="dask")`` they run on a Dask cluster.
    random_state : int, default=0
        Seeds the labeller and the simulated data.
    resume : bool, default=True
        Skip cells already in ``out_dir/runs.csv``.
    verbose : int, default=1
        0: silent; 1: a progress bar with ETA on an interactive terminal and a line at
        the start and end.
    experiments : list of str, default=None
        Run only these registered experiments (default: the preset's).

    Returns
    -------
    rows : list of dict
        Every row of ``runs.csv``.

    Examples
    --------
    >>> import tempfile
    >>> from skcam.study import PRESETS, run_study
    >>> cfg = PRESETS["quick"].replace(seeds=(0,), n_estimators=1, architectures={
    ...     "lstm4": {"hidden_sizes": (4,)}}, durations=(1.0,), simulator={
    ...     "n_experts": 1, "n_novices": 1, "duration": 120.0}, n_splits=2,
    ...     lstm={"max_epochs": 1})
    >>> from skcam.datasets import simulate_recordings
    >>> recs = simulate_recordings(**cfg.simulator, random_state=0)
    >>> with tempfile.TemporaryDirectory() as out:
    ...     rows = run_study(recs, config=cfg, out_dir=out, verbose=0,
    ...                      experiments=["lstm_core"])
    >>> sorted({r["voting"] for r in rows})
    ['hard', 'soft']
    """
    from tqdm.auto import tqdm

    config = _resolve(config, preset)
    cells = study_cells(config, experiments)  # validates the names before any work
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    csv_path = out / "runs.csv"
    _check_run_settings(out, config, resume)
    if recordings is None:
        recordings = simulate_recordings(**{**config.simulator, "random_state": random_state})
    recordings = list(recordings)
    surgeons = {r.surgeon for r in recordings}
    if recordings and len(surgeons) < config.n_splits:
        raise ValueError(f"The study's folds are grouped by surgeon: {config.n_splits} folds "
                         f"need at least {config.n_splits} surgeons; the recordings have "
                         f"{len(surgeons)}.")
    store = StudyData(config, recordings, random_state)
    done, rows = set(), []
    if resume and csv_path.exists():
        with open(csv_path, newline="") as fh:
            for row in csv.DictReader(fh):
                rows.append(row)
                done.add(row["cell"])
    todo = [c for c in cells if cell_key(c) not in done]
    say = print if verbose else (lambda *a, **k: None)
    say(f"skcam study ({config.name}): {len(cells)} cells, {len(cells) - len(todo)} already "
        f"in {csv_path}, {len(todo)} to run with n_jobs={n_jobs}.", flush=True)
    new_file = not csv_path.exists() or not resume
    # tqdm's disable=None: a bar only on an interactive terminal.
    bar = tqdm(total=len(todo), unit="cell", disable=None if verbose else True,
               dynamic_ncols=True)
    with open(csv_path, "w" if new_file else "a", newline="") as fh, bar:
        writer = csv.DictWriter(fh, fieldnames=("cell",) + COLUMNS, extrasaction="ignore")
        if new_file:
            writer.writeheader()
        for stage in sorted({EXPERIMENTS[c["experiment"]].stage for c in todo}):
            config = _with_search(config, rows)
            batch = [c for c in todo if EXPERIMENTS[c["experiment"]].stage == stage]
            jobs = (delayed(_run)(EXPERIMENTS[c["experiment"]], c,
                                  EXPERIMENTS[c["experiment"]].data(c, store), config)
                    for c in batch)
            results = Parallel(n_jobs=n_jobs, return_as="generator")(jobs)
            for cell, cell_rows in zip(batch, results, strict=True):
                for row in cell_rows:
                    row["cell"] = cell_key(cell)
                    writer.writerow(row)
                    rows.append({k: row.get(k, "") for k in ("cell",) + COLUMNS})
                fh.flush()
                bar.set_postfix_str(f"{cell['experiment']} {cell_rows[-1]['accuracy']:.3f}")
                bar.update()
    from ._report import write_report

    path = write_report(out, _with_search(config, rows), experiments)
    say(f"skcam study ({config.name}): report in {path}.", flush=True)
    return rows
