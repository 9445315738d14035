"""`compare_models`: models beside the trivial references, on the same grouped folds."""

import inspect
import math
import time
from numbers import Integral, Real

import numpy as np
from joblib import Parallel, delayed
from sklearn.base import clone
from sklearn.dummy import DummyClassifier
from sklearn.metrics import roc_auc_score
from sklearn.model_selection import GroupKFold, LeaveOneGroupOut, check_cv
from sklearn.pipeline import Pipeline
from sklearn.utils import Bunch
from threadpoolctl import threadpool_limits

from .._factory import make_camera_pipeline
from ..baselines import TrackingRule
from ..labelling import HorizonLabeller, bayes_ceiling, oracle_scores
from ..metrics import (
    confusion_table,
    event_ceiling,
    event_curve,
    format_confusion_table,
    pool_event_scores,
    rate_matched_alarm_recall,
    recall_at,
)
from ..model_selection import balanced_subset
from ..online import AlarmPolicy, StreamingPredictor, recording_traces
from ..preprocessing import KinematicFilter, Windower
from ..utils import json_plain

__all__ = ["REFERENCES", "ModelComparison", "compare_models", "cross_fitted_policy",
           "reference_pipeline"]

#: The references every comparison can show beside the models: the reactive tracking
#: rule (window and event level), a stratified guess (window level: what the class
#: balance alone gives) and random alarms at each recording's own movement rate (event
#: level, :func:`skcam.metrics.rate_matched_alarm_recall`).
REFERENCES = ("tracking", "stratified", "random")

_LABELS = {"tracking": "reactive tracking rule", "stratified": "stratified guess",
           "random": "random alarms, rate-matched", "ceiling": "Bayes ceiling (oracle)",
           "population ceiling": "Bayes ceiling (population)"}


def reference_pipeline(name, *, fs=50.0, random_state=None):
    """The unfitted pipeline of a window-level reference of :func:`compare_models`.

    Parameters
    ----------
    name : {"tracking", "stratified"}
        ``"tracking"``: ``KinematicFilter -> Windower(0.5 s) -> TrackingRule`` (the
        reactive rule reads the working point at the window's last sample, in metres);
        ``"stratified"``: scikit-learn's ``DummyClassifier(strategy="stratified")``.
    fs : float, default=50.0
        Sampling rate of the histories, Hz.
    random_state : int or None, default=None
        Seeds the stratified guess.

    Returns
    -------
    pipeline : sklearn.pipeline.Pipeline

    Examples
    --------
    >>> from skcam.workflow import reference_pipeline
    >>> [name for name, _ in reference_pipeline("tracking").steps]
    ['filter', 'window', 'classifier']
    """
    if name == "tracking":
        return Pipeline([("filter", KinematicFilter(fs=fs)),
                         ("window", Windower(duration=0.5, fs=fs)),
                         ("classifier", TrackingRule())])
    if name == "stratified":
        return Pipeline([("classifier", DummyClassifier(strategy="stratified",
                                                        random_state=random_state))])
    raise ValueError(f"Unknown reference {name!r}; the window-level references are "
                     "'tracking' and 'stratified'.")


def _check_rates(rates):
    rates = tuple(rates)
    if not rates or not all(isinstance(r, Real) and not isinstance(r, bool) and r > 0
                            and math.isfinite(r) for r in rates):
        raise ValueError(f"rates must be positive false alarms per minute; got {rates!r}.")
    return tuple(float(r) for r in rates)


def _models(models, fs, duration, random_state):
    """``[(label, unfitted pipeline)]`` from names and ``(label, estimator)`` pairs."""
    if isinstance(models, str) or isinstance(models, tuple) and len(models) == 2 and \
            isinstance(models[0], str) and hasattr(models[1], "fit"):
        models = [models]
    out = []
    for item in models:
        if isinstance(item, str):
            out.append((item, make_camera_pipeline(item, fs=fs, duration=duration,
                                                   random_state=random_state)))
        elif (isinstance(item, tuple) and len(item) == 2 and isinstance(item[0], str)
              and hasattr(item[1], "fit") and hasattr(item[1], "predict_proba")):
            out.append((item[0], item[1]))
        else:
            raise ValueError("models must be names of skcam.make_camera_pipeline or "
                             f"(label, estimator with predict_proba) pairs; got {item!r}.")
    labels = [label for label, _ in out]
    if len(set(labels)) != len(labels) or set(labels) & set(_LABELS):
        raise ValueError(f"Model labels must be unique and differ from the references' "
                         f"{sorted(_LABELS)}; got {labels}.")
    return out


def _cv(cv, groups):
    n_groups = np.unique(groups).size
    if n_groups < 2:
        raise ValueError(f"Grouped evaluation needs at least 2 groups; the recordings have "
                         f"{n_groups} ({np.unique(groups).tolist()}). Group by recording, or "
                         "add recordings of other surgeons.")
    if cv is None:
        return LeaveOneGroupOut()
    if isinstance(cv, Integral) and not isinstance(cv, bool):
        if not 2 <= cv <= n_groups:
            raise ValueError(f"cv={cv} folds: needs 2 to {n_groups} (the number of groups).")
        return GroupKFold(n_splits=int(cv))
    return check_cv(cv)


def _fit_params(pipe, train, recording_of):
    """The shared balanced validation set of an ensemble is drawn per training recording."""
    name, last = pipe.steps[-1] if isinstance(pipe, Pipeline) else (None, pipe)
    try:
        accepts = "groups" in inspect.signature(last.fit).parameters
    except (TypeError, ValueError):  # pragma: no cover - builtins without a signature
        accepts = False
    if not accepts:
        return {}
    return {f"{name}__groups" if name else "groups": recording_of[train]}


def _is_search(est):
    return hasattr(est, "best_estimator_") or hasattr(est, "param_grid")


def _fit_estimator(est, X, y, rows, recording_of, groups):
    """``est`` fitted on ``rows``: a search gets the groups and yields its best estimator.

    Returns ``(fitted pipeline, best_params or None)``.
    """
    if _is_search(est):
        inner = est.estimator
        params = {k: v for k, v in _fit_params(inner, rows, recording_of).items()}
        est.fit(X[rows], y[rows], groups=groups[rows], **params)
        return est.best_estimator_, json_plain(dict(est.best_params_))
    return est.fit(X[rows], y[rows], **_fit_params(est, rows, recording_of)), None


def _fit_one(label, pipe, X, y, train, test_windows, recordings, movements, hop,
             recording_of, groups):
    """One (model, fold) cell: fitted on the fold's training anchors, scored held out."""
    with threadpool_limits(1):  # one thread per cell: OpenMP (gradient boosting) and BLAS
        return _fit_one_cell(label, pipe, X, y, train, test_windows, recordings, movements,
                             hop, recording_of, groups)


def _fit_one_cell(label, pipe, X, y, train, test_windows, recordings, movements, hop,
                  recording_of, groups):
    t0 = time.perf_counter()
    pipe, best_params = _fit_estimator(clone(pipe), X, y, train, recording_of, groups)
    fit_seconds = time.perf_counter() - t0
    y_pred = np.asarray(pipe.predict(X[test_windows]))
    proba = np.asarray(pipe.predict_proba(X[test_windows]))[:, 1]
    traces = None
    if recordings is not None:
        # the steps' own transform: exact, and faster than the affine compilation here
        stream = StreamingPredictor(pipe, hop=hop, n_threads=1, preprocessing="pipeline")
        traces = recording_traces(stream, recordings, movements=movements)
    return Bunch(label=label, y_pred=y_pred, proba=proba, traces=traces,
                 fit_seconds=fit_seconds, best_params=best_params,
                 seconds=time.perf_counter() - t0)


def _progress(out, done, total, started, what):
    if out is None:
        return
    elapsed = time.perf_counter() - started
    eta = elapsed / done * (total - done) if done else float("nan")
    end = "\n" if done == total or not getattr(out, "isatty", lambda: False)() else "\r"
    print(f"  [{done}/{total}] {what}; {elapsed:.0f} s elapsed, ETA {eta:.0f} s   ",
          end=end, file=out, flush=True)


class ModelComparison(Bunch):
    """The result of :func:`compare_models`: one row per model and reference.

    A :class:`~sklearn.utils.Bunch` with keys ``rows`` (list of dict, see
    :func:`compare_models`), ``folds`` (the held-out groups of each fold),
    ``group_by``, ``rates``, ``policy_rate``, ``n_windows``, ``n_onsets``,
    ``non_moving_minutes``, ``traces`` (model label to its held-out traces, each from
    the fold's model that did not see the recording's group), ``fold_traces`` (the same,
    fold by fold: :func:`cross_fitted_policy` reads them), ``labeller`` (fitted) and
    ``seconds``. :meth:`format` prints the table; :meth:`to_dict` gives JSON-plain
    data (no traces, no labeller), from which ``ModelComparison(**data)`` rebuilds a
    printable comparison (as ``skcam info`` does from a model card).

    Parameters
    ----------
    **kwargs
        The fields above.

    Examples
    --------
    >>> from skcam.workflow import ModelComparison
    >>> comparison = ModelComparison(rows=[{"model": "best", "accuracy": 0.66}],
    ...                              folds=[["S1"], ["S2"]])
    >>> comparison.row("best")["accuracy"]
    0.66
    """

    def row(self, label):
        """The row of one model or reference (its label)."""
        for row in self["rows"]:
            if row["model"] == label:
                return row
        raise KeyError(f"No row {label!r}; rows: {[r['model'] for r in self['rows']]}.")

    def share(self, label):
        """A model's share of the gain above chance that the ceiling allows.

        ``(accuracy - 0.5) / (ceiling accuracy - 0.5)``, read against the population
        ceiling where the comparison has one (simulator version 3: what a model trained
        on other surgeons can reach), else against the oracle.

        Parameters
        ----------
        label : str
            The model's row.

        Returns
        -------
        share : float
        ceiling : str
            The label of the ceiling row it is read against.

        Examples
        --------
        >>> from skcam.workflow import ModelComparison
        >>> comparison = ModelComparison(rows=[
        ...     {"model": "best", "accuracy": 0.65},
        ...     {"model": "Bayes ceiling (oracle)", "accuracy": 0.9},
        ...     {"model": "Bayes ceiling (population)", "accuracy": 0.8}], folds=[])
        >>> comparison.share("best")
        (0.5, 'Bayes ceiling (population)')
        """
        labels = [r["model"] for r in self["rows"]]
        for which in ("population ceiling", "ceiling"):
            if _LABELS[which] in labels:
                ceiling = self.row(_LABELS[which])
                gain = self.row(label)["accuracy"] - 0.5
                return float(gain / max(ceiling["accuracy"] - 0.5, 1e-12)), _LABELS[which]
        raise KeyError("The comparison has no ceiling row (compare_models(ceiling=True) on "
                       "simulated recordings).")

    def to_dict(self):
        """JSON-plain summary: rows, folds, counts (no traces, no labeller)."""
        keep = ("rows", "folds", "group_by", "rates", "policy_rate", "n_windows",
                "n_onsets", "non_moving_minutes", "seconds")
        return {k: json_plain(self[k]) for k in keep if k in self}

    def format(self, *, confusion=True):
        """The comparison as text: the window-level and event-level tables.

        Parameters
        ----------
        confusion : bool, default=True
            Also print each learned model's pooled confusion matrix.

        Returns
        -------
        text : str
        """
        return format_comparison(self, confusion=confusion)

    def __str__(self):
        return self.format()


def _fmt(value, spec=".3f"):
    return "—" if value is None or (isinstance(value, float) and not math.isfinite(value)) \
        else format(value, spec)


def format_comparison(comparison, *, confusion=True):
    """Text of a :class:`ModelComparison` (its :meth:`ModelComparison.format`)."""
    rows, rates = comparison["rows"], comparison["rates"]
    names = [r["model"] for r in rows]
    width = max(len(n) for n in names + ["model"]) + 2
    n_folds = len(comparison["folds"])
    lines = [f"Held out by {comparison['group_by']}, {n_folds} fold"
             f"{'s' if n_folds != 1 else ''}: {comparison['n_windows']} balanced test "
             "windows (window level)"
             + (f", {comparison['n_onsets']} camera movements in "
                f"{comparison['non_moving_minutes']:.1f} non-moving minutes (event level: "
                "recall with a lead of 0.25-1 s at a false-alarm rate)."
                if comparison.get("n_onsets") is not None else ".")]
    event = comparison.get("n_onsets") is not None
    shown = rates if event else []
    head = (f"{'model':<{width}}{'accuracy':>10}{'± se':>7}{'TPR':>7}{'TNR':>7}"
            + "".join(f"{'@' + format(r, 'g') + '/min':>10}" for r in shown))
    policy = comparison.get("policy_rate") if event else None
    if policy is not None:
        head += f"   policy @{policy:g}/min: FA/min, recall"
    lines += ["", head, "-" * len(head)]
    for r in rows:
        line = (f"{r['model']:<{width}}{_fmt(r['accuracy']):>10}{_fmt(r['accuracy_se']):>7}"
                f"{_fmt(r['tpr']):>7}{_fmt(r['tnr']):>7}"
                + "".join(f"{_fmt(r['recall'].get(format(rt, 'g'))):>10}" for rt in shown))
        pol = r.get("policy")
        if policy is not None and pol:
            line += (f"   {_fmt(pol['false_alarms_per_minute'], '.2f')}, "
                     f"{_fmt(pol['recall'])}")
        lines.append(line)
    if confusion:
        for r in rows:
            if r["kind"] == "model" and r.get("confusion") is not None:
                lines += ["", f"{r['model']}: confusion matrix, pooled over the folds",
                          format_confusion_table(np.asarray(r["confusion"]), decimals=0)]
    return "\n".join(lines)


def compare_models(recordings, models=("best",), *, labeller=None, cv=None, duration=None,
                   references=REFERENCES, rates=(0.5, 1.0, 2.0), event_level=True, hop=5,
                   policy_rate=1.0, refractory=2.0, movement_refractory=1.0,
                   lead_window=(0.25, 1.0), ceiling=False, n_jobs=None, random_state=0,
                   progress=None):
    """Grouped evaluation of models beside the trivial references, on the same folds.

    Real recordings have no Bayes ceiling; what a model is worth on them is read
    against what needs no model: the reactive tracking rule of autonomous camera
    systems, a stratified guess and random alarms. This labels the recordings once
    (``labeller``), splits the anchors by group (surgeon or recording, the labeller's
    ``group_by``) and, fold by fold, fits every model and the tracking rule on the
    training groups and scores them on the held-out ones:

    * **window level** (the paper's table): accuracy, TPR and TNR on a balanced test
      set of each fold's held-out anchors (all positives, as many negatives:
      :func:`skcam.model_selection.balanced_subset`, the same windows for every row),
      pooled over the folds, with the confusion matrix;
    * **event level**: each held-out recording streamed through the fold's model
      (:class:`~skcam.online.StreamingPredictor`, a tick every ``hop`` samples), the
      operating curve pooled over all held-out traces
      (:func:`~skcam.metrics.event_curve` with the alarm rules given), read at
      ``rates`` (a threshold read off the held-out curve: optimistic), and a
      deployable :class:`~skcam.online.AlarmPolicy` fitted to ``policy_rate`` **on
      cross-fitted traces**: for each fold, the held-out traces of the *other* folds
      (each from a model that did not see that recording's group), then applied to
      the fold's own traces; its pooled false-alarm rate says whether the rate asked
      for holds on groups the policy never saw.

    Parameters
    ----------
    recordings : list of Recording
        Labelled recordings (with a camera trajectory) of at least two groups.
    models : str, (label, estimator) or list of them, default=("best",)
        Names of :func:`skcam.make_camera_pipeline`, or unfitted pipelines from raw
        histories with ``predict_proba``, labelled; a search (``GridSearchCV`` over such
        a pipeline, its ``cv`` grouped) is fitted within each fold on the fold's
        training groups (nested: the held-out group never chooses a candidate), and its
        best estimator is scored (``best_params`` per fold in the row).
    labeller : HorizonLabeller or None, default=None
        The task definition (cloned); None: ``HorizonLabeller(horizon=0.0,
        history=2.0, random_state=random_state)``. Its ``group_by`` chooses the groups.
    cv : None, int or cross-validator, default=None
        None: leave one group out; an int: ``GroupKFold`` with that many folds; or a
        splitter taking ``groups`` (e.g. ``GroupShuffleSplit``; groups held out by no
        fold have no event-level trace).
    duration : float or None, default=None
        Window duration of the named models (None: each model's own).
    references : iterable of str, default=REFERENCES
        Which of :data:`REFERENCES` to show.
    rates : tuple of float, default=(0.5, 1.0, 2.0)
        False alarms per minute (of non-moving time) at which recall is read.
    event_level : bool, default=True
        Stream the held-out recordings (the slow part for window networks).
    hop : int, default=5
        Samples between ticks of the streamed traces.
    policy_rate : float or None, default=1.0
        Target false-alarm rate of the cross-fitted policy (None: no policy).
    refractory, movement_refractory : float, default=2.0 and 1.0
        Alarm rules (s), see :class:`~skcam.online.AlarmPolicy`.
    lead_window : tuple of 2 float, default=(0.25, 1.0)
        Lead times (s) that count as anticipated.
    ceiling : bool, default=False
        Add the Bayes ceiling (window level: :func:`skcam.labelling.bayes_ceiling` on
        the same windows; event level: :func:`skcam.metrics.event_ceiling` on the
        held-out recordings): simulated recordings only (they carry the ground truth).
        The row ``"Bayes ceiling (oracle)"`` knows each surgeon's own traits; on
        recordings that also carry the population's ground truth (simulator version
        3) a row ``"Bayes ceiling (population)"`` follows: the traits unknown, the
        best a model trained on other surgeons can reach in expectation, the one a
        model's share is read against (:meth:`ModelComparison.share`).
    n_jobs : int or None, default=None
        (model, fold) cells run in parallel with joblib, each limited to one thread
        (``threadpoolctl``: gradient boosting's OpenMP threads slow down many times over
        when another process holds a core) (any backend, e.g. Dask with
        ``joblib.parallel_config(backend="dask")``). None: 1; negative: joblib's
        convention (-1 every CPU); 0 is refused.
    random_state : int, default=0
        Seeds the labeller (when None is given), the models, the stratified guess and
        the balanced test sets.
    progress : file-like or None, default=None
        Where to print one progress line per finished cell, with an ETA (None: quiet).

    Returns
    -------
    comparison : ModelComparison
        ``rows``: per model and reference a dict with ``model`` (label), ``kind``
        ("model", "reference" or "ceiling"), ``accuracy``, ``accuracy_se`` (binomial
        standard error on the pooled windows), ``accuracy_folds`` (per fold),
        ``tpr``, ``tnr``, ``auc`` (ROC AUC of ``predict_proba`` on the same pooled
        windows), ``confusion`` (pooled 2x2 counts), ``recall`` (rate as
        ``"%g"`` to recall), ``recall_se``, ``area``, ``policy``
        (``false_alarms_per_minute``, ``recall`` of the cross-fitted policy held out,
        and ``per_fold`` rates) and ``fit_seconds``; NaN where a row does not apply
        (a stratified guess has no trace; random alarms no windows).

    See Also
    --------
    fit_camera_model : This comparison, then the refit and the deployable bundle.

    Examples
    --------
    >>> from skcam.datasets import simulate_recordings
    >>> from skcam.labelling import HorizonLabeller
    >>> from skcam.workflow import compare_models
    >>> recs = simulate_recordings(n_experts=2, n_novices=1, duration=120.0, random_state=0)
    >>> result = compare_models(recs, "geometry-logreg", labeller=HorizonLabeller(
    ...     history=2.0, negatives_per_positive=5, random_state=0), hop=10)
    >>> [row["model"] for row in result.rows]
    ['geometry-logreg', 'reactive tracking rule', 'stratified guess', 'random alarms, rate-matched']
    >>> len(result.folds), result.group_by
    (3, 'surgeon')
    >>> row = result.row("geometry-logreg")
    >>> bool(abs(row["accuracy"] - (row["tpr"] + row["tnr"]) / 2) < 1e-9)
    True
    """
    t_start = time.perf_counter()
    if not isinstance(random_state, Integral) or isinstance(random_state, bool):
        raise ValueError(f"random_state must be an int; got {random_state!r}.")
    recordings = list(recordings)
    rates = _check_rates(rates)
    references = tuple(references)
    unknown = [r for r in references if r not in REFERENCES]
    if unknown:
        raise ValueError(f"Unknown references {unknown}; choose from {list(REFERENCES)}.")
    if not isinstance(hop, Integral) or isinstance(hop, bool) or hop < 1:
        raise ValueError(f"hop must be a positive int (samples); got {hop!r}.")
    if policy_rate is not None and not (isinstance(policy_rate, Real) and policy_rate > 0):
        raise ValueError(f"policy_rate must be a positive rate or None; got {policy_rate!r}.")
    if n_jobs is not None and (not isinstance(n_jobs, Integral) or isinstance(n_jobs, bool)
                               or n_jobs == 0):
        raise ValueError(f"n_jobs must be a positive int, a negative one (joblib's "
                         f"convention: -1 is every CPU) or None; got {n_jobs!r}.")
    labeller = clone(labeller) if labeller is not None else HorizonLabeller(
        horizon=0.0, history=2.0, random_state=random_state)
    if not isinstance(labeller, HorizonLabeller):
        raise ValueError(f"labeller must be a HorizonLabeller; got {type(labeller).__name__}.")
    X, y, groups = labeller.fit_resample(recordings)
    fs = labeller.fs_
    if np.unique(y).size < 2:
        raise ValueError("The labelled anchors hold a single class: no camera movement was "
                         "found. Check the movement detection (threshold, min_movement).")
    models = _models(models, fs, duration, random_state)
    rows_of = [("model", label, pipe) for label, pipe in models]
    if "tracking" in references:
        rows_of.append(("reference", _LABELS["tracking"],
                        reference_pipeline("tracking", fs=fs)))
    if "stratified" in references:
        rows_of.append(("reference", _LABELS["stratified"],
                        reference_pipeline("stratified", fs=fs, random_state=random_state)))
    splitter = _cv(cv, groups)
    folds = list(splitter.split(X, y, groups))
    if not folds:
        raise ValueError("The cross-validator gave no fold.")
    group_of = {rec.name: (rec.surgeon if labeller.group_by == "surgeon" else rec.name)
                for rec in recordings}
    recording_of = np.asarray(labeller.anchors_.recording)
    movements = labeller.movements_
    by_fold = []
    for k, (_, test) in enumerate(folds):
        held = sorted(set(groups[test]))
        test_windows = test[balanced_subset(y[test], random_state=random_state + k)]
        held_recs = [r for r in recordings if group_of[r.name] in held]
        by_fold.append((held, test_windows, held_recs))

    tasks = [(kind, label, pipe, k) for kind, label, pipe in rows_of
             for k in range(len(folds))]
    started = time.perf_counter()

    def args(task):
        _, label, pipe, k = task
        held_recs = by_fold[k][2]
        streamed = event_level and label != _LABELS["stratified"] and bool(held_recs)
        return (label, pipe, X, y, folds[k][0], by_fold[k][1],
                held_recs if streamed else None, movements, hop, recording_of, groups)

    if n_jobs in (None, 1):
        results = []
        for i, task in enumerate(tasks):
            results.append(_fit_one(*args(task)))
            _progress(progress, i + 1, len(tasks), started,
                      f"{task[1]}, fold {task[3] + 1}/{len(folds)}")
    else:
        results = Parallel(n_jobs=n_jobs)(delayed(_fit_one)(*args(task)) for task in tasks)
        _progress(progress, len(tasks), len(tasks), started, "all cells")
    cells = {}
    for (_, label, _, k), res in zip(tasks, results, strict=True):
        cells.setdefault(label, [None] * len(folds))[k] = res

    y_windows = [y[tw] for _, tw, _ in by_fold]
    n_windows = int(sum(w.size for w in y_windows))
    rules = dict(refractory=refractory, movement_refractory=movement_refractory)
    rows = []
    all_traces, by_fold_traces = {}, {}
    counts = None
    for kind, label, _ in rows_of:
        per_fold = cells[label]
        y_true = np.concatenate(y_windows)
        y_pred = np.concatenate([c.y_pred for c in per_fold])
        row = _window_row(label, kind, y_true, y_pred, y_windows,
                          [c.y_pred for c in per_fold],
                          np.concatenate([c.proba for c in per_fold]))
        row["fit_seconds"] = float(sum(c.fit_seconds for c in per_fold))
        if any(c.best_params is not None for c in per_fold):
            row["best_params"] = [c.best_params for c in per_fold]
        row.update(recall={format(r, "g"): float("nan") for r in rates},
                   recall_se={format(r, "g"): float("nan") for r in rates},
                   area=float("nan"), policy=None)
        fold_traces = [c.traces for c in per_fold]
        if event_level and all(t is not None for t in fold_traces):
            flat = [t for traces in fold_traces for t in traces]
            all_traces[label] = flat
            by_fold_traces[label] = fold_traces
            curve = event_curve(flat, lead_window=lead_window, **rules)
            counts = (int(curve.n_onsets), float(curve.non_moving_minutes))
            row["recall"] = {format(r, "g"): recall_at(curve, r) for r in rates}
            row["recall_se"] = {k: _binomial_se(v, curve.n_onsets)
                                for k, v in row["recall"].items()}
            row["area"] = float(curve.area)
            if policy_rate is not None and len(folds) > 1:
                row["policy"] = cross_fitted_policy(fold_traces, policy_rate,
                                                    lead_window=lead_window, **rules)
        rows.append(row)
    if "random" in references and all_traces:
        flat = next(iter(all_traces.values()))
        matched = {format(r, "g"): rate_matched_alarm_recall(flat, r, lead_window)
                   for r in rates}
        rows.append(_empty_row(_LABELS["random"], "reference", rates,
                               recall=matched,
                               recall_se={k: _binomial_se(v, counts[0])
                                          for k, v in matched.items()}))
    if ceiling:
        if not labeller.ground_truth_:
            raise ValueError("ceiling=True needs simulated recordings (their ground truth, "
                             "metadata['onset_probability']).")
        which_ceilings = ["oracle"] + (["population"] if _has_population(labeller, by_fold)
                                       else [])
        for which in which_ceilings:
            rows.append(_ceiling_row(labeller, y_windows, by_fold, rates, hop, lead_window,
                                     event_level and bool(all_traces),
                                     next(iter(all_traces.values()), None), which))
    return ModelComparison(
        rows=rows, folds=[held for held, _, _ in by_fold], group_by=labeller.group_by,
        rates=list(rates), policy_rate=policy_rate if event_level else None,
        n_windows=n_windows, n_onsets=None if counts is None else counts[0],
        non_moving_minutes=None if counts is None else counts[1], traces=all_traces,
        fold_traces=by_fold_traces,
        labeller=labeller, seconds=time.perf_counter() - t_start)


def _binomial_se(p, n):
    return float(math.sqrt(p * (1 - p) / n)) if n and math.isfinite(p) else float("nan")


def _window_row(label, kind, y_true, y_pred, y_folds, pred_folds, proba):
    table = confusion_table(y_true, y_pred)
    (tn, fp), (fn, tp) = table
    accuracy = float((tn + tp) / table.sum())
    return {"model": label, "kind": kind, "accuracy": accuracy,
            "accuracy_se": _binomial_se(accuracy, int(table.sum())),
            "accuracy_folds": [float(np.mean(a == b)) for a, b in
                               zip(y_folds, pred_folds, strict=True)],
            "tpr": float(tp / (tp + fn)) if tp + fn else float("nan"),
            "tnr": float(tn / (tn + fp)) if tn + fp else float("nan"),
            "auc": (float(roc_auc_score(y_true, proba)) if np.unique(y_true).size == 2
                    else float("nan")),
            "confusion": table.astype(int).tolist()}


def _empty_row(label, kind, rates, **extra):
    nan = float("nan")
    row = {"model": label, "kind": kind, "accuracy": nan, "accuracy_se": nan,
           "accuracy_folds": [], "tpr": nan, "tnr": nan, "auc": nan, "confusion": None,
           "recall": {format(r, "g"): nan for r in rates},
           "recall_se": {format(r, "g"): nan for r in rates}, "area": nan, "policy": None,
           "fit_seconds": 0.0}
    row.update(extra)
    return row


def cross_fitted_policy(fold_traces, target_rate=1.0, *, fit_on="other folds",
                        refractory=2.0, movement_refractory=1.0, lead_window=(0.25, 1.0)):
    """Held-out scores of alarm policies fitted on cross-fitted traces, fold by fold.

    For each fold, an :class:`~skcam.online.AlarmPolicy` at ``target_rate`` is fitted on
    the held-out traces of other folds (each from a model that did not see that
    trace's group) and scored on the fold's own held-out traces; the scores are
    pooled. This measures whether the rate asked for holds on groups the policy never
    saw, as a deployed model's does (its policy fitted on every fold's traces).

    Parameters
    ----------
    fold_traces : list of list of trace
        Per fold, its held-out traces (``ModelComparison.fold_traces[label]``).
    target_rate : float, default=1.0
        False alarms per minute of non-moving time.
    fit_on : {"other folds", "next fold"}, default="other folds"
        Fit on every other fold's traces, or on the next fold's only (one validation
        group: the practice this replaces).
    refractory, movement_refractory : float, default=2.0 and 1.0
        Alarm rules (s).
    lead_window : tuple of 2 float, default=(0.25, 1.0)

    Returns
    -------
    result : dict
        ``target_rate``, ``false_alarms_per_minute`` and ``recall`` (pooled over the
        folds), ``per_fold`` (false alarms per minute of each fold), ``n_false_alarms``
        and ``non_moving_minutes`` (pooled, to pool further).

    Examples
    --------
    >>> import numpy as np
    >>> from skcam.workflow import cross_fitted_policy
    >>> rng = np.random.default_rng(0)
    >>> t = np.arange(0, 300, 0.1)
    >>> moves = np.array([[o, o + 1.0] for o in np.arange(10.0, 300, 20.0)])
    >>> folds = [[(t, rng.uniform(size=t.size), moves)] for _ in range(3)]
    >>> result = cross_fitted_policy(folds, 1.0)
    >>> len(result["per_fold"]), 0.5 < result["false_alarms_per_minute"] < 2.0
    (3, True)
    """
    if fit_on not in ("other folds", "next fold"):
        raise ValueError(f"fit_on must be 'other folds' or 'next fold'; got {fit_on!r}.")
    fold_traces = [list(f) for f in fold_traces]
    if len(fold_traces) < 2:
        raise ValueError("A cross-fitted policy needs at least 2 folds.")
    scores, per_fold = [], []
    for k, test in enumerate(fold_traces):
        if fit_on == "other folds":
            fitting = [t for j, traces in enumerate(fold_traces) if j != k for t in traces]
        else:
            fitting = fold_traces[(k + 1) % len(fold_traces)]
        policy = AlarmPolicy(target_rate=target_rate, lead_window=lead_window,
                             refractory=refractory,
                             movement_refractory=movement_refractory).fit(fitting)
        s = policy.score(test)
        scores.append(s)
        per_fold.append(float(s.false_alarms_per_minute))
    pooled = pool_event_scores(scores)
    return {"target_rate": float(target_rate),
            "false_alarms_per_minute": float(pooled.false_alarms_per_minute),
            "recall": float(pooled.detection_rate), "per_fold": per_fold,
            "n_false_alarms": int(pooled.n_false_alarms),
            "non_moving_minutes": float(pooled.non_moving_minutes)}


def _has_population(labeller, by_fold):
    """Whether every recording carries the population ceiling's ground truth (v3)."""
    held = [r for _, _, recs in by_fold for r in recs]
    return all("population_onset_probability" in t for t in labeller.ground_truth_.values()) \
        and all("population_survival" in r.metadata for r in held)


def _ceiling_row(labeller, y_windows, by_fold, rates, hop, lead_window, event, traces,
                 which="oracle"):
    """A ceiling (``which``) on the same windows and, at the event level, the same ticks."""
    scores = oracle_scores(labeller, ceiling=which)
    y_true = np.concatenate(y_windows)
    s = np.concatenate([scores[tw] for _, tw, _ in by_fold])
    accuracy, auc = bayes_ceiling(y_true, s, base_rate=float(np.mean(labeller.anchors_.label)))
    label = _LABELS["ceiling" if which == "oracle" else "population ceiling"]
    row = _empty_row(label, "ceiling", rates, accuracy=float(accuracy),
                     accuracy_se=_binomial_se(float(accuracy), y_true.size), auc=float(auc))
    if event:
        held = [r for _, _, recs in by_fold for r in recs]
        start = int(round(traces[0].anchor_index[0]))
        curve = event_ceiling([dict(r.metadata, fs=r.fs) for r in held], ceiling=which,
                              lead_window=lead_window, start=start, hop=hop)
        row["recall"] = {format(r, "g"): recall_at(curve, r) for r in rates}
        row["recall_se"] = {k: _binomial_se(v, curve.n_onsets)
                            for k, v in row["recall"].items()}
        row["area"] = float(curve.area)
    return row
