"""`CameraModel`: what a controller needs from one fit, in one signed file."""

import datetime
from numbers import Integral

import numpy as np
from sklearn.base import BaseEstimator, clone
from sklearn.model_selection import GroupKFold
from sklearn.utils import Bunch
from sklearn.utils._param_validation import HasMethods, Interval
from sklearn.utils.validation import check_is_fitted
from threadpoolctl import threadpool_limits

from ..datasets import Recording
from ..labelling import HorizonLabeller
from ..metrics import movement_mask, recording_trace
from ..online import AlarmPolicy, BaseRateCalibrator, StreamingPredictor
from ..persistence import load_model, model_info, save_model
from ..utils import json_plain, library_versions
from ._compare import REFERENCES, _fit_estimator, _models, compare_models

__all__ = ["CameraModel", "camera_model_card", "fit_camera_model", "load_camera_model",
           "save_camera_model"]

#: The labeller's parameters that find camera movements (the rest define the anchors).
_DETECTION = ("threshold", "hysteresis", "min_movement", "merge_gap", "margin", "movements")


class CameraModel(BaseEstimator):
    """A deployable camera model: task definition, fitted pipeline, calibration, alarms.

    What :func:`fit_camera_model` (``skcam fit``) saves: the labelling settings the
    pipeline was trained under (a :class:`~skcam.labelling.HorizonLabeller`'s
    parameters, as plain data: the horizon, the history, the movement detection),
    the fitted pipeline, the :class:`~skcam.online.BaseRateCalibrator` and the
    :class:`~skcam.online.AlarmPolicy` fitted on cross-fitted traces, the tick
    interval, and a model card (data, folds, scores, versions). It is a container,
    not an estimator: it has no ``fit`` (scikit-learn's estimator checks do not
    apply), and it is saved with :func:`save_camera_model` through
    :mod:`skcam.persistence` (no pickle; the card also goes into the file's manifest,
    so ``skcam info`` reads it without building the model).

    Parameters
    ----------
    pipeline : fitted Pipeline
        From raw histories of ``labeller["history"]`` seconds to probabilities.
    labeller : dict
        ``HorizonLabeller.get_params()`` of the training labels.
    calibration : fitted BaseRateCalibrator or None, default=None
    policy : fitted AlarmPolicy or None, default=None
        Fitted on calibrated probabilities when ``calibration`` is given.
    hop : int, default=5
        Samples between ticks.
    card : dict or None, default=None
        The model card (JSON data).

    Examples
    --------
    >>> from skcam import HorizonLabeller, make_camera_pipeline, simulate_recordings
    >>> from skcam.workflow import CameraModel
    >>> recs = simulate_recordings(n_experts=1, n_novices=1, duration=120.0, random_state=0)
    >>> labeller = HorizonLabeller(history=2.0, negatives_per_positive=5, random_state=0)
    >>> X, y, _ = labeller.fit_resample(recs)
    >>> pipe = make_camera_pipeline("geometry-logreg", random_state=0).fit(X, y)
    >>> model = CameraModel(pipe, labeller=labeller.get_params(), hop=10)
    >>> trace = model.predict_recording(recs[0])
    >>> sorted(trace)
    ['alarm', 'anchor_index', 'calibrated', 'movements', 'moving', 'proba', 'time']
    >>> bool(trace.time[0] == 2.0), int(trace.movements.shape[1])
    (True, 2)
    """

    # A container: everything it holds is a parameter, checked like any estimator's when
    # a file restores it (skcam.persistence), and it has no fitted attributes of its own.
    _parameter_constraints = {
        "pipeline": [HasMethods(["predict_proba"]), None],
        "labeller": [dict, None],
        "calibration": [HasMethods(["transform"]), None],
        "policy": [HasMethods(["alarms"]), None],
        "hop": [Interval(Integral, 1, None, closed="left")],
        "card": [dict, None],
    }
    _fitted_attributes = {}

    def __init__(self, pipeline=None, *, labeller=None, calibration=None, policy=None, hop=5,
                 card=None):
        self.pipeline = pipeline
        self.labeller = labeller
        self.calibration = calibration
        self.policy = policy
        self.hop = hop
        self.card = card

    def _check(self):
        if self.pipeline is None:
            raise ValueError("CameraModel has no pipeline.")
        check_is_fitted(self.pipeline)
        if not isinstance(self.labeller, dict):
            raise ValueError(f"CameraModel.labeller must be a dict of HorizonLabeller "
                             f"parameters; got {type(self.labeller).__name__}.")
        unknown = sorted(set(self.labeller) - set(HorizonLabeller().get_params()))
        if unknown:
            raise ValueError(f"CameraModel.labeller holds unknown parameters {unknown}.")
        try:  # the task definition as the labeller itself would check it
            HorizonLabeller(**self.labeller)._validate_params()
        except (TypeError, ValueError) as exc:
            raise ValueError(f"CameraModel.labeller holds invalid HorizonLabeller "
                             f"parameters: {exc}") from None
        if not isinstance(self.hop, Integral) or isinstance(self.hop, bool) or self.hop < 1:
            raise ValueError(f"CameraModel.hop must be a positive int; got {self.hop!r}.")

    def make_labeller(self):
        """The :class:`~skcam.labelling.HorizonLabeller` of the training labels (unfitted)."""
        self._check()
        return HorizonLabeller(**self.labeller)

    def movements(self, recording):
        """Camera movements of a recording, ``[onset, end)`` in seconds, or None.

        Found as the training labels found them (the labeller's detection settings, or
        ``metadata["camera_movements"]``); None for an unlabelled recording (no camera
        trajectory).
        """
        if not isinstance(recording, Recording):
            raise ValueError(f"Expected a Recording; got {type(recording).__name__}.")
        if recording.metadata.get("labelled") is False:
            return None
        labeller = self.make_labeller()
        if labeller.movements == "metadata" and recording.metadata.get(
                "camera_movements") is None:
            raise ValueError(f"Recording {recording.name!r} has no "
                             "metadata['camera_movements'], which the model's labels were "
                             "read from (movements='metadata').")
        found = labeller.find_movements(recording)  # the labels' own path
        return np.asarray(found, dtype=np.float64).reshape(-1, 2) / recording.fs

    def streaming_predictor(self, **kwargs):
        """A live :class:`~skcam.online.StreamingPredictor` with the calibration and policy.

        Parameters
        ----------
        **kwargs
            Passed on (``backend``, ``glitch``, ``n_threads``...).

        Returns
        -------
        predictor : StreamingPredictor
            Emits calibrated probabilities and, with a policy, alarms.
        """
        self._check()
        return StreamingPredictor(self.pipeline, hop=self.hop, calibration=self.calibration,
                                  policy=self.policy, **kwargs)

    def predict_recording(self, recording, *, movements="auto", **kwargs):
        """The trace of a whole recording: probabilities, calibrated ones, alarms.

        Equal to streaming the recording through :meth:`streaming_predictor` (the
        same probabilities, the same alarms; tested), computed in batches.

        Parameters
        ----------
        recording : Recording
        movements : "auto", None or array-like of shape (n, 2), default="auto"
            Camera movements in seconds: ``"auto"`` finds them (:meth:`movements`);
            the policy raises no alarm while the camera moves.
        **kwargs
            Passed to :class:`~skcam.online.StreamingPredictor`.

        Returns
        -------
        trace : Bunch
            :func:`skcam.metrics.recording_trace`, the shape every ``predict_recording``
            returns: ``anchor_index``, ``time`` (s), ``proba`` (the pipeline's),
            ``calibrated`` (after the model's calibration), ``alarm`` (bool; all False
            without a policy), ``moving`` (bool, or None when the movements are unknown)
            and ``movements`` (seconds, or None).
        """
        self._check()
        if isinstance(movements, str) and movements == "auto":
            movements = self.movements(recording)
        stream = StreamingPredictor(self.pipeline, hop=self.hop, **kwargs)
        trace = stream.predict_recording(recording)
        proba = np.asarray(trace.proba, dtype=np.float64)
        calibrated = self.calibration.transform(proba) if (
            self.calibration is not None and proba.size) else proba.copy()
        moving = None if movements is None else movement_mask(trace.time, movements)
        alarm = np.zeros(proba.shape, dtype=bool)
        if self.policy is not None and proba.size >= 1:
            alarm = np.isin(trace.time, self.policy.alarms(trace.time, calibrated,
                                                           moving=moving))
        return recording_trace(trace.anchor_index, stream.fs_, proba, calibrated=calibrated,
                               alarm=alarm, movements=movements)


def _data_summary(recordings, labeller, y, groups):
    return {"recordings": len(recordings),
            "surgeons": sorted({r.surgeon for r in recordings}),
            "tasks": sorted({r.task for r in recordings}),
            "minutes": round(float(sum(r.duration for r in recordings)) / 60, 3),
            "fs": float(labeller.fs_),
            "camera_movements": int(sum(len(m) for m in labeller.movements_.values())),
            "anchors": int(y.size), "positives": int(y.sum()),
            "groups": sorted(set(map(str, groups)))}


#: Window durations (s) ``fit_camera_model(grid=True)`` searches, up to the history.
GRID_DURATIONS = (0.5, 1.0, 2.0)


def _grid_search(pipe, model, history, n_splits):
    """``GridSearchCV`` over window durations and the model's declared grid, grouped."""
    from sklearn.model_selection import GridSearchCV

    from .._factory import camera_model_grid

    grid = camera_model_grid(model) if isinstance(model, str) else {}
    if "window" in pipe.named_steps and "duration" in pipe.named_steps["window"].get_params():
        own = pipe.named_steps["window"].duration
        grid["window__duration"] = sorted({d for d in GRID_DURATIONS if d <= history} | {own})
    if not grid:
        raise ValueError(f"Model {model!r} has no grid to search (no window step and no grid "
                         "declared with register_camera_model(grid=...)).")
    return GridSearchCV(pipe, grid, scoring="balanced_accuracy", cv=GroupKFold(n_splits),
                        refit=True, error_score="raise")


def fit_camera_model(recordings, model="best", *, labeller=None, cv=None, duration=None,
                     references=REFERENCES, rates=(0.5, 1.0, 2.0), hop=5, policy_rate=1.0,
                     calibration="prior", refractory=2.0, movement_refractory=1.0,
                     lead_window=(0.25, 1.0), grid=False, n_jobs=None, random_state=0,
                     progress=None):
    """Evaluate a model by groups beside the references, refit it, bundle it to deploy.

    :func:`compare_models` on the recordings (window and event level, the tracking
    rule, a stratified guess and rate-matched random alarms on the same folds), then
    the model refitted on every anchor, a :class:`~skcam.online.BaseRateCalibrator`
    and an :class:`~skcam.online.AlarmPolicy` at ``policy_rate`` fitted on the
    **cross-fitted traces** (each recording streamed by the fold's model that did not
    see its group: a model's traces on the recordings it was fitted on are
    overconfident, so a threshold chosen there alarms too often on new surgeons), and
    a model card.

    Parameters
    ----------
    recordings : list of Recording
    model : str or (label, estimator), default="best"
        As one item of ``models`` in :func:`compare_models`.
    labeller, cv, duration, references, rates, hop, policy_rate, refractory, \
movement_refractory, lead_window, n_jobs, random_state, progress
        As in :func:`compare_models`; ``policy_rate`` is required here.
    calibration : {"prior", "sigmoid", "isotonic"} or None, default="prior"
        Method of the calibrator (None: none); its event is "a movement begins within
        ``lead_window[1]`` s".
    grid : bool, default=False
        Search window durations (:data:`GRID_DURATIONS` up to the history) and the
        model's declared grid (:func:`skcam.camera_model_grid`) with ``GridSearchCV``
        (balanced accuracy, ``GroupKFold`` by the labeller's groups, at most 3 folds),
        nested in every fold of the evaluation, then once on everything for the refit
        (its choice in ``model.card["best_params"]``).

    Returns
    -------
    model : CameraModel
        Save it with :func:`save_camera_model`.
    comparison : ModelComparison
        The grouped evaluation (also summarised in ``model.card["scores"]``).

    Examples
    --------
    >>> from skcam.datasets import simulate_recordings
    >>> from skcam.labelling import HorizonLabeller
    >>> from skcam.workflow import fit_camera_model
    >>> recs = simulate_recordings(n_experts=2, n_novices=1, duration=120.0, random_state=0)
    >>> model, comparison = fit_camera_model(recs, "geometry-logreg", hop=10, labeller=
    ...     HorizonLabeller(history=2.0, negatives_per_positive=5, random_state=0))
    >>> model.card["folds"]
    [['E1'], ['E2'], ['N1']]
    >>> model.policy.target_rate, model.calibration.method
    (1.0, 'prior')
    """
    if policy_rate is None:
        raise ValueError("fit_camera_model needs a policy_rate (false alarms per minute).")
    if calibration not in (None, "prior", "sigmoid", "isotonic"):
        raise ValueError(f"calibration must be 'prior', 'sigmoid', 'isotonic' or None; got "
                         f"{calibration!r}.")
    recordings = list(recordings)
    labeller = clone(labeller) if labeller is not None else HorizonLabeller(
        horizon=0.0, history=2.0, random_state=random_state)
    if grid:
        label = model if isinstance(model, str) else model[0]
        [(_, base)] = _models([model], labeller.fs or 50.0, duration, random_state)
        n_groups = len({r.surgeon if labeller.group_by == "surgeon" else r.name
                        for r in recordings})
        k = cv if isinstance(cv, Integral) else n_groups
        inner = min(3, n_groups - -(-n_groups // max(k, 1)))
        if inner < 2:
            raise ValueError(f"grid=True needs at least 2 groups in each training fold; "
                             f"the recordings have {n_groups} groups.")
        candidate = (label, _grid_search(base, model, float(labeller.history), inner))
    else:
        candidate = model
    comparison = compare_models(
        recordings, [candidate], labeller=labeller, cv=cv, duration=duration,
        references=references, rates=rates, hop=hop, policy_rate=policy_rate,
        refractory=refractory, movement_refractory=movement_refractory,
        lead_window=lead_window, n_jobs=n_jobs, random_state=random_state, progress=progress)
    fitted = comparison.labeller
    if grid:
        [(label, pipe)] = _models([model], fitted.fs_, duration, random_state)
        pipe = _grid_search(pipe, model, float(fitted.history), inner)
    else:
        [(label, pipe)] = _models([model], fitted.fs_, duration, random_state)
    X, y, groups = clone(fitted).fit_resample(recordings)
    with threadpool_limits(1):  # as each fold's fit (compare_models)
        final, best_params = _fit_estimator(clone(pipe), X, y, np.arange(y.size),
                                            np.asarray(fitted.anchors_.recording),
                                            np.asarray(groups))
    traces = comparison.traces[label]
    cal = None
    if calibration is not None:
        cal = BaseRateCalibrator(method=calibration).fit_traces(traces, horizon=lead_window[1])
        traces = [Bunch(time=t.time, proba=cal.transform(t.proba), movements=t.movements)
                  for t in traces]
    policy = AlarmPolicy(target_rate=policy_rate, refractory=refractory,
                         movement_refractory=movement_refractory,
                         lead_window=lead_window).fit(traces)
    card = json_plain({
        "model": label,
        "description": _describe(model),
        "created": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "data": _data_summary(recordings, fitted, y, groups),
        "labeller": fitted.get_params(),
        "group_by": fitted.group_by,
        "folds": comparison.folds,
        "scores": comparison.to_dict(),
        "policy": {"target_rate": policy_rate, "threshold": policy.threshold_,
                   "fitted_on": "cross-fitted traces of every fold",
                   "false_alarms_per_minute_fitted": policy.false_alarms_per_minute_,
                   "recall_fitted": policy.recall_,
                   "held_out": comparison.row(label)["policy"]},
        "calibration": None if cal is None else {"method": calibration,
                                                 "base_rate": cal.base_rate_,
                                                 "horizon": lead_window[1]},
        "hop": hop,
        "best_params": best_params,
        "versions": library_versions(),
    })
    bundle = CameraModel(final, labeller=json_plain(fitted.get_params()), calibration=cal,
                         policy=policy, hop=hop, card=card)
    return bundle, comparison


def _describe(model):
    if isinstance(model, str):
        from .._factory import camera_model_names

        return camera_model_names().get(model, "")
    return repr(model[1])[:500]


def save_camera_model(model, path, *, key=None):
    """Save a :class:`CameraModel` with :func:`skcam.persistence.save_model`.

    The card goes into the manifest too (``metadata={"card": ...}``), covered by the
    signature, so :func:`skcam.persistence.model_info` reads it without building the
    model.

    Parameters
    ----------
    model : CameraModel
    path : str or path-like
    key : str or bytes or None, default=None
        HMAC key to sign the file with.

    Returns
    -------
    path : pathlib.Path

    Examples
    --------
    >>> import pathlib, tempfile
    >>> from skcam import HorizonLabeller, simulate_recordings
    >>> from skcam.workflow import (CameraModel, camera_model_card, load_camera_model,
    ...                             reference_pipeline, save_camera_model)
    >>> recs = simulate_recordings(n_experts=1, n_novices=1, duration=60.0, random_state=0)
    >>> labeller = HorizonLabeller(history=1.0, random_state=0)
    >>> X, y, _ = labeller.fit_resample(recs)
    >>> model = CameraModel(reference_pipeline("tracking").fit(X, y),
    ...                     labeller=labeller.get_params(), card={"model": "tracking"})
    >>> path = save_camera_model(model, pathlib.Path(tempfile.mkdtemp()) / "m.skcam",
    ...                          key="lab-secret-2026-camera")
    >>> path.name
    'm.skcam'
    """
    if not isinstance(model, CameraModel):
        raise ValueError(f"save_camera_model saves a CameraModel; got {type(model).__name__}.")
    model._check()
    return save_model(model, path, key=key, metadata={"card": json_plain(model.card or {})})


def load_camera_model(path, *, key=None, limits=None):
    """Load a :class:`CameraModel` saved by :func:`save_camera_model` (no code runs).

    Parameters
    ----------
    path : str or path-like
    key : str or bytes or None, default=None
        Verify the HMAC signature with this key (an unsigned or modified file is then
        refused).
    limits : dict or None, default=None
        See :func:`skcam.persistence.load_model`.

    Returns
    -------
    model : CameraModel

    Examples
    --------
    >>> import pathlib, tempfile
    >>> from skcam import HorizonLabeller, simulate_recordings
    >>> from skcam.workflow import (CameraModel, camera_model_card, load_camera_model,
    ...                             reference_pipeline, save_camera_model)
    >>> recs = simulate_recordings(n_experts=1, n_novices=1, duration=60.0, random_state=0)
    >>> labeller = HorizonLabeller(history=1.0, random_state=0)
    >>> X, y, _ = labeller.fit_resample(recs)
    >>> model = CameraModel(reference_pipeline("tracking").fit(X, y),
    ...                     labeller=labeller.get_params(), card={"model": "tracking"})
    >>> path = save_camera_model(model, pathlib.Path(tempfile.mkdtemp()) / "m.skcam",
    ...                          key="lab-secret-2026-camera")
    >>> load_camera_model(path, key="lab-secret-2026-camera").card
    {'model': 'tracking'}
    """
    model = load_model(path, key=key, limits=limits)
    if not isinstance(model, CameraModel):
        raise ValueError(f"{str(path)!r} holds a {type(model).__name__}, not a camera model "
                         "written by skcam fit (skcam.workflow.save_camera_model).")
    model._check()
    for name, cls in (("calibration", BaseRateCalibrator), ("policy", AlarmPolicy)):
        value = getattr(model, name)
        if value is not None and not isinstance(value, cls):
            raise ValueError(f"{str(path)!r}: the camera model's {name} is a "
                             f"{type(value).__name__}, not a {cls.__name__}.")
    return model


def camera_model_card(path, *, key=None):
    """The manifest of a camera model file and its card, without building the model.

    Parameters
    ----------
    path : str or path-like
    key : str or bytes or None, default=None
        Verify the HMAC signature with this key.

    Returns
    -------
    manifest : dict
        :func:`skcam.persistence.model_info`'s.
    card : dict or None
        The card; None for a file not written by :func:`save_camera_model`.

    Examples
    --------
    >>> import pathlib, tempfile
    >>> from skcam import HorizonLabeller, simulate_recordings
    >>> from skcam.workflow import (CameraModel, camera_model_card, load_camera_model,
    ...                             reference_pipeline, save_camera_model)
    >>> recs = simulate_recordings(n_experts=1, n_novices=1, duration=60.0, random_state=0)
    >>> labeller = HorizonLabeller(history=1.0, random_state=0)
    >>> X, y, _ = labeller.fit_resample(recs)
    >>> model = CameraModel(reference_pipeline("tracking").fit(X, y),
    ...                     labeller=labeller.get_params(), card={"model": "tracking"})
    >>> path = save_camera_model(model, pathlib.Path(tempfile.mkdtemp()) / "m.skcam",
    ...                          key="lab-secret-2026-camera")
    >>> manifest, card = camera_model_card(path, key="lab-secret-2026-camera")
    >>> manifest["model"]["class"], card
    ('skcam.workflow.CameraModel', {'model': 'tracking'})
    """
    info = model_info(path, key=key)
    metadata = info.get("metadata")
    card = metadata.get("card") if isinstance(metadata, dict) else None
    return info, card
