"""`make_camera_pipeline`: every named model of skcam, from raw histories to probabilities."""

from numbers import Real

from sklearn.ensemble import HistGradientBoostingClassifier
from sklearn.linear_model import LogisticRegression
from sklearn.pipeline import FeatureUnion, Pipeline
from sklearn.preprocessing import StandardScaler
from sklearn.utils import check_random_state
from sklearn.utils._param_validation import Interval, validate_params

from .baselines import MiniRocketClassifier, WindowFeatures
from .context import RecordingContext
from .ensemble import BalancedEnsembleClassifier
from .nn import LSTMClassifier, StreamingLSTMClassifier
from .preprocessing import (
    CameraGeometry,
    ContextUnion,
    DwellFeatures,
    KinematicFilter,
    Windower,
    ZScore,
)

__all__ = ["BEST_MODEL", "camera_model_grid", "camera_model_names", "make_camera_pipeline",
           "register_camera_model"]

#: The model "best" stands for, chosen by benchmarks/compare_models.py on simulator v2,
#: leave-one-surgeon-out, 3 data seeds x 7 folds (figures in the user guide, "Choosing
#: durations and hyperparameters"): the balanced HGB ensemble on window statistics,
#: geometry summaries and dwell summaries had the highest mean balanced accuracy (0.697
#: vs 0.679 for "features-hgb" and 0.681 for "dwell-logreg"; paired fold sd 0.03-0.04,
#: ahead on 14 of 21 folds) and the highest AUC (0.770 vs 0.742, ahead on 18 of 21). On
#: seed 0 alone the three tie (0.695-0.697). benchmarks/ceiling_gap.py shows why no
#: model gets much closer to the ceiling (0.81): the rest is in unobservable state.
BEST_MODEL = "dwell-hgb"

_MODELS = {}
_GRIDS = {}


def register_camera_model(name, builder, *, default_duration, description, overwrite=False,
                          grid=None):
    """Add a named model to :func:`make_camera_pipeline`.

    Parameters
    ----------
    name : str
        The name users pass as ``model``.
    builder : callable
        ``builder(*, fs, duration, random_state)`` returning the list of
        ``(name, step)`` pairs of an unfitted Pipeline that takes raw histories
        ``(n, n_timesteps, 4 * n_arms)`` and ends in a classifier with
        ``predict_proba``. ``duration`` is already resolved (never None).
    default_duration : float or None
        Window duration in seconds used when ``duration=None`` (None: the whole
        history).
    description : str
        One line for the list of models.
    overwrite : bool, default=False
        Replace an existing name instead of raising.
    grid : dict of str to list or None, default=None
        A small hyperparameter grid of the pipeline (step parameters by
        ``step__param``), searched by ``skcam fit --grid`` beside the window durations
        (:func:`camera_model_grid`); None: durations only.

    Examples
    --------
    >>> from sklearn.dummy import DummyClassifier
    >>> from skcam import make_camera_pipeline, register_camera_model
    >>> register_camera_model(
    ...     "prior", lambda *, fs, duration, random_state: [("dummy", DummyClassifier())],
    ...     default_duration=None, description="class prior (a floor)", overwrite=True)
    >>> make_camera_pipeline("prior").steps[-1][0]
    'dummy'
    """
    if not isinstance(name, str) or not name or name == "best":
        raise ValueError(f"A model name must be a non-empty str other than 'best'; got {name!r}.")
    if name in _MODELS and not overwrite:
        raise ValueError(f"Model {name!r} is already registered; pass overwrite=True.")
    if not callable(builder):
        raise ValueError("builder must be callable(*, fs, duration, random_state).")
    if grid is not None and not (isinstance(grid, dict) and all(
            isinstance(k, str) and isinstance(v, (list, tuple)) and len(v) > 0
            for k, v in grid.items())):
        raise ValueError("grid must be a dict of 'step__param' names to non-empty lists of "
                         f"values; got {grid!r}.")
    _MODELS[name] = (builder, default_duration, description)
    _GRIDS[name] = {k: list(v) for k, v in (grid or {}).items()}


def camera_model_grid(model):
    """The small hyperparameter grid declared for a model (``register_camera_model``).

    Parameters
    ----------
    model : str
        A name of :func:`camera_model_names` (``"best"``: the model it stands for).

    Returns
    -------
    grid : dict of str to list
        ``step__param`` to candidate values (empty: none declared); window durations
        are not in it (``skcam fit --grid`` adds them).

    Examples
    --------
    >>> from skcam import camera_model_grid
    >>> camera_model_grid("geometry-logreg")
    {'classifier__C': [0.01, 0.1, 1.0]}
    """
    names = camera_model_names()
    if model not in names:
        raise ValueError(f"Unknown model {model!r}; choose one of "
                         f"{', '.join(repr(n) for n in names)}.")
    return {k: list(v) for k, v in _GRIDS[BEST_MODEL if model == "best" else model].items()}


def camera_model_names():
    """Names :func:`make_camera_pipeline` accepts, with a one-line description each.

    Returns
    -------
    names : dict of str to str
        ``"best"`` first, then the registered models in registration order.

    Examples
    --------
    >>> from skcam import camera_model_names
    >>> list(camera_model_names())[:3]
    ['best', 'lstm-ensemble', 'paper']
    """
    return {"best": f"the recommended model, currently {BEST_MODEL!r}",
            **{name: desc for name, (_, _, desc) in _MODELS.items()}}


def _seed(rng):
    return int(rng.randint(2**31 - 1))


def _features(fs):
    """Per-channel window statistics and camera-frame geometry summaries."""
    return FeatureUnion([
        ("statistics", WindowFeatures()),
        ("geometry", CameraGeometry(output="summary", channel_names="filtered", fs=fs)),
    ])


def _lstm_ensemble(*, fs, duration, random_state):
    # units, lr, epochs/patience, 1-s window and geometry channels: ranked first of 36 by
    # the grouped search of benchmarks/search_lstm.py, none of its runners-up better on
    # held-out surgeons (user guide, "The LSTM ensemble's defaults")
    rng = check_random_state(random_state)
    member = LSTMClassifier(hidden_sizes=(32,), lr=3e-3, max_epochs=30, patience=4,
                            n_threads=1)
    return [
        ("filter", KinematicFilter(fs=fs)),
        ("geometry", CameraGeometry(output="channels", channel_names="filtered", fs=fs)),
        ("window", Windower(duration=duration, fs=fs)),
        ("zscore", ZScore()),
        ("classifier", BalancedEnsembleClassifier(member, n_estimators=5, voting="soft",
                                                  random_state=_seed(rng))),
    ]


def _paper(*, fs, duration, random_state):
    rng = check_random_state(random_state)
    return [
        ("filter", KinematicFilter(fs=fs)),
        ("window", Windower(duration=duration, fs=fs)),
        ("zscore", ZScore()),
        ("classifier", BalancedEnsembleClassifier(LSTMClassifier.paper(), n_estimators=15,
                                                  voting="hard", random_state=_seed(rng))),
    ]


def _minirocket(*, fs, duration, random_state):
    rng = check_random_state(random_state)
    return [
        ("filter", KinematicFilter(fs=fs)),
        ("window", Windower(duration=duration, fs=fs)),
        ("classifier", MiniRocketClassifier(
            n_kernels=10000,
            estimator=LogisticRegression(C=0.01, class_weight="balanced", max_iter=1000),
            random_state=_seed(rng))),
    ]


def _features_logreg(*, fs, duration, random_state):
    rng = check_random_state(random_state)
    return [
        ("filter", KinematicFilter(fs=fs)),
        ("window", Windower(duration=duration, fs=fs)),
        ("features", _features(fs)),
        ("scale", StandardScaler()),
        ("classifier", LogisticRegression(C=0.1, class_weight="balanced", max_iter=2000,
                                          random_state=_seed(rng))),
    ]


def _geometry_logreg(*, fs, duration, random_state):
    rng = check_random_state(random_state)
    return [
        ("filter", KinematicFilter(fs=fs)),
        ("window", Windower(duration=duration, fs=fs)),
        ("geometry", CameraGeometry(output="summary", channel_names="filtered", fs=fs)),
        ("scale", StandardScaler()),
        ("classifier", LogisticRegression(C=0.1, class_weight="balanced", max_iter=2000,
                                          random_state=_seed(rng))),
    ]


def _features_hgb(*, fs, duration, random_state):
    rng = check_random_state(random_state)
    return [
        ("filter", KinematicFilter(fs=fs)),
        ("window", Windower(duration=duration, fs=fs)),
        ("features", _features(fs)),
        # balanced members (all positives, as many negatives each), mean probability: one
        # HGB with class weights overfits the few positives (balanced accuracy 0.59 vs
        # AUC 0.75 in benchmarks/compare_models.py)
        ("classifier", BalancedEnsembleClassifier(
            HistGradientBoostingClassifier(max_iter=100, learning_rate=0.05,
                                           max_leaf_nodes=15, min_samples_leaf=20),
            n_estimators=5, voting="soft", random_state=_seed(rng))),
    ]


def _dwell(fs, *, statistics):
    """Dwell summaries (DwellFeatures) and geometry summaries, with window statistics or not."""
    parts = [("statistics", WindowFeatures())] if statistics else []
    return FeatureUnion(parts + [
        ("geometry", CameraGeometry(output="summary", channel_names="filtered", fs=fs)),
        ("dwell", DwellFeatures(channel_names="filtered", fs=fs)),
    ])


def _dwell_logreg(*, fs, duration, random_state):
    rng = check_random_state(random_state)
    return [
        ("filter", KinematicFilter(fs=fs)),
        ("window", Windower(duration=duration, fs=fs)),
        ("features", _dwell(fs, statistics=False)),
        ("scale", StandardScaler()),
        ("classifier", LogisticRegression(C=0.1, class_weight="balanced", max_iter=2000,
                                          random_state=_seed(rng))),
    ]


def _dwell_hgb(*, fs, duration, random_state):
    rng = check_random_state(random_state)
    return [
        ("filter", KinematicFilter(fs=fs)),
        ("window", Windower(duration=duration, fs=fs)),
        ("features", _dwell(fs, statistics=True)),
        ("classifier", BalancedEnsembleClassifier(
            HistGradientBoostingClassifier(max_iter=100, learning_rate=0.05,
                                           max_leaf_nodes=15, min_samples_leaf=20),
            n_estimators=5, voting="soft", random_state=_seed(rng))),
    ]


def _context_hgb(*, fs, duration, random_state):
    # dwell-hgb's features of the window, and the recording's causal context at the anchor
    *kinematics, classifier = _dwell_hgb(fs=fs, duration=duration, random_state=random_state)
    return [("context", ContextUnion(Pipeline(kinematics), context=RecordingContext(),
                                     output="last")), classifier]


def _context_lstm(*, fs, duration, random_state):
    # lstm-ensemble's members and channels, the context channels beside them at each step
    *kinematics, zscore, classifier = _lstm_ensemble(fs=fs, duration=duration,
                                                     random_state=random_state)
    return [("context", ContextUnion(Pipeline(kinematics), context=RecordingContext(),
                                     output="window")), zscore, classifier]


def _streaming_lstm(*, fs, duration, random_state):
    rng = check_random_state(random_state)
    # raw channels in: the net normalises samples and their differences itself
    return [
        ("window", Windower(duration=duration, fs=fs)),
        ("classifier", StreamingLSTMClassifier(hidden_sizes=(64,), max_epochs=20, n_threads=1,
                                               random_state=_seed(rng))),
    ]


register_camera_model(
    "lstm-ensemble", _lstm_ensemble, default_duration=1.0,
    description="5 x LSTM(32) balanced ensemble on filtered kinematics + geometry channels, "
                "shared balanced validation set, soft vote",
    grid={"classifier__estimator__hidden_sizes": [(16,), (32,)]})
register_camera_model(
    "paper", _paper, default_duration=1.0,
    description="the paper: 15 x LSTMClassifier.paper() (1100-300 units), hard vote, 1-s windows")
register_camera_model(
    "minirocket", _minirocket, default_duration=1.0,
    description="aeon's MiniRocket (10 000 features) + balanced logistic regression")
register_camera_model(
    "features-logreg", _features_logreg, default_duration=1.0,
    description="window statistics + camera-frame geometry summaries, balanced logistic "
                "regression",
    grid={"classifier__C": [0.01, 0.1, 1.0]})
register_camera_model(
    "geometry-logreg", _geometry_logreg, default_duration=1.0,
    description="camera-frame geometry summaries only, balanced logistic regression",
    grid={"classifier__C": [0.01, 0.1, 1.0]})
register_camera_model(
    "features-hgb", _features_hgb, default_duration=1.0,
    description="window statistics + geometry summaries, 5 x histogram gradient boosting "
                "balanced ensemble, soft vote",
    grid={"classifier__estimator__learning_rate": [0.05, 0.1]})
register_camera_model(
    "dwell-logreg", _dwell_logreg, default_duration=2.0,
    description="dwell off-centre / near the edge and tool travel (DwellFeatures) + geometry "
                "summaries, balanced logistic regression, 2-s windows",
    grid={"classifier__C": [0.01, 0.1, 1.0]})
register_camera_model(
    "dwell-hgb", _dwell_hgb, default_duration=2.0,
    description="window statistics + geometry summaries + DwellFeatures, 5 x histogram "
                "gradient boosting balanced ensemble, soft vote, 2-s windows",
    grid={"classifier__estimator__learning_rate": [0.05, 0.1]})
register_camera_model(
    "context-hgb", _context_hgb, default_duration=2.0,
    description="dwell-hgb's window features + the recording's causal context at the anchor "
                "(RecordingContext: 1-60 s leaky integrals, time since the camera moved; "
                "label with HorizonLabeller(context=...)), 5 x HGB balanced ensemble",
    grid={"classifier__estimator__learning_rate": [0.05, 0.1]})
register_camera_model(
    "context-lstm", _context_lstm, default_duration=1.0,
    description="lstm-ensemble with the recording's causal context channels at every step "
                "(label with HorizonLabeller(context=...)), 5 x LSTM(32), soft vote")
register_camera_model(
    "streaming-lstm", _streaming_lstm, default_duration=2.0,
    description="streaming-native LSTM(64), one step per sample (skcam.nn."
                "StreamingLSTMClassifier; window labels: the last step's loss)")


@validate_params(
    {"model": [str], "fs": [Interval(Real, 0, None, closed="neither")],
     "duration": [Interval(Real, 0, None, closed="neither"), None],
     "random_state": ["random_state"]},
    prefer_skip_nested_validation=True,
)
def make_camera_pipeline(model="best", *, fs=50.0, duration=None, random_state=None):
    """An unfitted Pipeline from raw histories to the probability of a camera movement.

    Every model takes what :class:`~skcam.labelling.HorizonLabeller` returns: raw
    instrument histories ``(n, n_timesteps, 4 * n_arms)`` (``psm{i}_x, _y, _z,
    _gripper`` per arm, camera-frame positions in metres), of any length at least
    ``duration`` seconds (the filter runs on the whole history; the window step
    then keeps the last ``duration`` seconds, dropping the filter's start-up
    transient). Predict on histories as long as those of ``fit``.

    Parameters
    ----------
    model : str, default="best"
        ``"best"`` (the recommended model: :data:`BEST_MODEL`), ``"lstm-ensemble"``,
        ``"paper"``, ``"minirocket"`` (needs ``skcam[baselines]``),
        ``"features-logreg"``, ``"features-hgb"``, ``"geometry-logreg"``,
        ``"dwell-logreg"``, ``"dwell-hgb"``, ``"context-hgb"``, ``"context-lstm"``
        (these two read the recording's causal context: label with
        ``HorizonLabeller(context=skcam.preprocessing.pipeline_context(pipe))``),
        ``"streaming-lstm"``, or a name added with :func:`register_camera_model`.
        :func:`camera_model_names` describes them.
    fs : float, default=50.0
        Sampling rate of the histories, Hz.
    duration : float or None, default=None
        Window duration in seconds; None: the model's own choice (1 s for most
        built-in models, the paper's best; 2 s for ``"dwell-logreg"`` and
        ``"dwell-hgb"``, whose dwell integrals need the longer view, so their
        histories must be at least 2 s long; on exactly 2-s histories their window
        keeps the filter's start, a zero-phase filter's small edge effect).
    random_state : int, RandomState instance or None, default=None
        Seeds every random step of the model.

    Returns
    -------
    pipeline : sklearn.pipeline.Pipeline
        Unfitted; its last step has ``predict_proba``.

    Examples
    --------
    >>> from skcam import make_camera_pipeline
    >>> from skcam.datasets import simulate_recordings
    >>> from skcam.labelling import HorizonLabeller
    >>> recs = simulate_recordings(n_experts=1, n_novices=1, duration=180.0, random_state=0)
    >>> X, y, groups = HorizonLabeller(history=2.0, negatives_per_positive=5,
    ...                                random_state=0).fit_resample(recs)
    >>> pipe = make_camera_pipeline("features-logreg", random_state=0).fit(X, y)
    >>> pipe.predict_proba(X[:3]).shape
    (3, 2)
    >>> make_camera_pipeline("nope")
    Traceback (most recent call last):
    ...
    ValueError: Unknown model 'nope'; choose one of 'best', 'lstm-ensemble', 'paper', ...
    """
    names = camera_model_names()
    if model not in names:
        raise ValueError(
            f"Unknown model {model!r}; choose one of "
            f"{', '.join(repr(n) for n in names)}."
        )
    builder, default_duration, _ = _MODELS[BEST_MODEL if model == "best" else model]
    steps = builder(fs=float(fs), duration=default_duration if duration is None else duration,
                    random_state=random_state)
    return Pipeline(steps)
