"""`demo_setup`: the data, labelling, models and split ``skcam demo`` compares."""

from sklearn.model_selection import GroupShuffleSplit
from sklearn.utils import Bunch

from .._factory import BEST_MODEL, camera_model_names, make_camera_pipeline
from ..datasets import simulate_recordings
from ..labelling import HorizonLabeller

#: The models ``skcam demo`` compares by default: a small balanced LSTM ensemble
#: (``"lstm-ensemble"``: 5 x 32 units, soft vote; the paper's method at CPU size, not
#: the paper's network ``"paper"``) and the recommended model, beside the references and
#: the ceiling.
DEMO_MODELS = ("lstm-ensemble", "best")


def demo_setup(seed=0, model=None, n_estimators=None, duration=None, quick=False,
               event_level=False, simulator_version=3):
    """The demo's comparison, ready to run: simulated data, labeller, models and split.

    ``skcam demo`` runs :func:`compare_models` on what this returns and prints the
    table: the models (by default :data:`DEMO_MODELS`: a small balanced LSTM ensemble,
    the paper's method at CPU size, and ``"best"``) fitted on the same training surgeons and scored
    on the same balanced test windows of two held-out surgeons, beside the reactive
    tracking rule, a stratified guess and the simulator's Bayes ceiling (the oracle
    that knows the true probability of a movement starting after each window). Anchors
    are labelled on the simulator's true onsets (``HorizonLabeller(movements=
    "metadata")``, horizon 0 s, 2-s histories), for which the ceiling is exact.

    Parameters
    ----------
    seed : int, default=0
        Seeds the data, the labeller, the split and the models.
    model : str or None, default=None
        One name of :func:`skcam.camera_model_names` to run alone (beside the
        references); None: :data:`DEMO_MODELS`.
    n_estimators : int or None, default=None
        Ensemble members, for models that are ensembles (None: the model's own).
    duration : float or None, default=None
        Window duration in seconds (None: each model's own choice).
    quick : bool, default=False
        Fewer recordings (2 experts, 2 novices, 5 min a task) and at most 3 members,
        for a smoke run.
    event_level : bool, default=False
        Also stream the held-out recordings and score alarms (recall at 0.5, 1 and 2
        false alarms per minute, beside the event-level ceiling and rate-matched random
        alarms); slower for window networks.
    simulator_version : {2, 3}, default=3
        ``simulate_recordings(version=...)``: 3 simulates surgeons with traits, and the
        comparison adds the population ceiling beside the oracle's; 2 is the earlier
        simulator, kept to reproduce figures measured on it.

    Returns
    -------
    setup : :class:`~sklearn.utils.Bunch`
        ``recordings`` (the simulated :class:`~skcam.datasets.Recording` list),
        ``models`` (``(label, pipeline)`` pairs; ``"best"`` is labelled with the
        model it stands for), ``descriptions`` (label to the factory's description)
        and ``options``: the keyword arguments of :func:`compare_models` (labeller,
        split, references, event level, ceiling, seed), so
        ``compare_models(setup.recordings, setup.models, **setup.options)`` runs
        the demo's comparison.

    Raises
    ------
    ValueError
        If ``model`` is not a factory model.

    Examples
    --------
    >>> from skcam.workflow import compare_models, demo_setup
    >>> setup = demo_setup(model="geometry-logreg", quick=True)
    >>> len(setup.recordings), [label for label, _ in setup.models]
    (8, ['geometry-logreg'])
    >>> comparison = compare_models(setup.recordings, setup.models, **setup.options)
    >>> [row["model"] for row in comparison.rows]
    ['geometry-logreg', 'reactive tracking rule', 'stratified guess', 'Bayes ceiling (oracle)',
     'Bayes ceiling (population)']
    """
    names = DEMO_MODELS if model is None else (model,)
    for name in names:
        if name not in camera_model_names():
            raise ValueError(f"Unknown model {name!r}; choose from {list(camera_model_names())}.")
    sim = dict(random_state=seed, version=simulator_version)
    if quick:
        sim.update(n_experts=2, n_novices=2, duration=300.0)
    recordings = simulate_recordings(**sim)
    models, descriptions = [], {}
    for name in names:
        pipe = make_camera_pipeline(name, fs=recordings[0].fs, duration=duration,
                                    random_state=seed)
        classifier = pipe.steps[-1][1]
        if "n_estimators" in classifier.get_params(deep=False):
            k = classifier.n_estimators if n_estimators is None else n_estimators
            classifier.set_params(n_estimators=min(k, 3) if quick else k)
        label = f"best ({BEST_MODEL})" if name == "best" else name
        models.append((label, pipe))
        descriptions[label] = camera_model_names()[BEST_MODEL if name == "best" else name]
    options = dict(
        labeller=HorizonLabeller(horizon=0.0, history=2.0, movements="metadata",
                                 random_state=seed),
        cv=GroupShuffleSplit(n_splits=1, test_size=2, random_state=seed),
        references=("tracking", "stratified") + (("random",) if event_level else ()),
        event_level=event_level, ceiling=True, random_state=seed)
    return Bunch(recordings=recordings, models=models, descriptions=descriptions,
                 options=options)
