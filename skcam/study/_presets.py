"""Study presets: what each experiment of the study runs."""

import re
from dataclasses import dataclass, field, replace

from ..nn import PAPER_PARAMS, PRECISION_OPTIONS, resolve_precision

#: The nine architectures the paper compared for ensemble size and segment duration:
#: two LSTM layers of 100, 300 or 500 units, dropout 0.2, one batch norm between them.
PAPER_ARCHITECTURES = {
    f"lstm{a}-{b}": {"hidden_sizes": (a, b), "n_batchnorm": 1, "dropout": 0.2}
    for a in (100, 300, 500) for b in (100, 300, 500)
}

_UNITS = (100, 300, 500, 700, 900, 1100)

#: The paper's hyperparameter grid, 100 to 1100 units in each of one or two layers
#: (recurrent dropout is not offered by PyTorch's fused LSTM; the paper's final value
#: was 0).
PAPER_GRID = {
    "hidden_sizes": [(a,) for a in _UNITS] + [(a, b) for a in _UNITS for b in _UNITS],
    "dropout": [0.1, 0.2, 0.3],
    "n_batchnorm": [0, 1, 2],
    "lr": [1e-3, 1e-4],
    "lr_decay": [0.90, 0.99, 1.0],
    "batch_size": [32, 64, 128, 256],
    "l2": [0.1, 0.01, 0.001, 0.0001],
}


@dataclass(frozen=True)
class StudyConfig:
    """What the study runs. Use :data:`PRESETS` or :meth:`replace` one of them.

    Parameters
    ----------
    name : str
        Preset name, written into the report.
    seeds : tuple of int
        Repetitions (the paper: 10).
    n_estimators : int
        Ensemble members (the paper: 15).
    architectures : dict of str to dict
        LSTM architectures compared over durations; the first is used elsewhere.
    lstm : dict
        LSTMClassifier parameters shared by all architectures.
    durations, horizons : tuple of float
        Window durations and prediction horizons, seconds.
    history : float
        Labeller history, seconds (at least the longest duration).
    duration : float
        The window duration used by the horizon, ablation, baseline and protocol
        experiments (the paper's choice, 1 s).
    negatives_per_positive : int
        Negatives drawn per positive by the labeller.
    n_splits : int
        Folds of the cross-validation grouped by surgeon.
    couplings : tuple of float
        Simulator couplings for the protocol comparison (0 = negative control).
    grid : dict
        LSTM hyperparameter grid for the successive-halving search.
    halving_epochs : tuple of int
        ``(min_resources, max_resources)`` in epochs for the search.
    undersampling : tuple of float
        Majority samples per minority sample in each member.
    protocol_lstm_onsets : tuple of str
        Onset sources for which the protocol comparison also runs the LSTM ensemble (the
        summary-feature model runs for both).
    simulator : dict
        Extra arguments of ``simulate_recordings`` for the built-in data.
    experiments : tuple of str or None
        The registered experiments this preset runs (see :data:`EXPERIMENTS`), in report
        order; None runs every registered experiment.
    network : str or None
        The LSTM of the horizon, ablation, under-sampling, baseline and protocol
        experiments: a key of ``architectures``, ``"paper"`` (``LSTMClassifier.paper()``)
        or ``"search"`` (the hyperparameter search's best candidate; the search then runs
        first). None: the first architecture.
    max_members : int or None
        Largest ensemble of the ensemble-size curve (one fit, staged prediction); None:
        ``n_estimators``.
    search_candidates : int or None
        Candidates drawn at random from ``grid`` for the successive-halving search;
        None searches the whole grid.
    options : dict of str to dict
        Per-experiment parameters overriding each experiment's defaults.
    simplifications : tuple of str
        How this preset departs from the paper's study, listed in its report.
    device : str, default="cpu"
        torch device of every LSTM the study trains: ``"cpu"``, ``"cuda"``,
        ``"cuda:N"`` or ``"auto"`` (CUDA when available, resolved where each cell
        runs, so each Dask worker uses its own GPU). See :ref:`gpu`.
    member_training : {"sequential", "batched"}, default="sequential"
        How the LSTM ensembles train their members
        (``BalancedEnsembleClassifier(member_training=...)``): ``"batched"`` trains
        them as one stacked network (meant for GPUs). Single-member fits (the
        search's) always train sequentially: one member has nothing to batch with.
    precision : {"float32", "bfloat16", "float16", "auto"}, default="float32"
        ``LSTMClassifier(precision=...)`` of every LSTM, under the same rule
        (:func:`skcam.nn.resolve_precision`): a precision the device lacks natively
        is refused (``"float16"`` needs CUDA; ``"bfloat16"`` on the CPU needs native
        bfloat16), here for ``device="cpu"`` and, for ``"auto"`` or CUDA, where
        each cell runs.

    Examples
    --------
    >>> from skcam.study import PRESETS
    >>> PRESETS["standard"].n_estimators, PRESETS["paper"].n_estimators
    (5, 15)
    >>> PRESETS["paper"].network_name, PRESETS["paper"].curve_members
    ('paper', 30)
    >>> len(PRESETS["paper"].seeds)
    10
    """

    name: str
    seeds: tuple
    n_estimators: int
    architectures: dict
    lstm: dict
    durations: tuple = (0.5, 1.0, 2.0, 4.0)
    horizons: tuple = (0.0, 0.25, 0.5, 1.0)
    history: float = 4.0
    duration: float = 1.0
    negatives_per_positive: int = 20
    n_splits: int = 3
    couplings: tuple = (0.0, 1.0)
    grid: dict = field(default_factory=dict)
    halving_epochs: tuple = (4, 16)
    undersampling: tuple = (1.0, 2.0, 4.0)
    protocol_lstm_onsets: tuple = ("detected", "exact")
    simulator: dict = field(default_factory=dict)
    experiments: tuple = None
    network: str = None
    max_members: int = None
    search_candidates: int = None
    options: dict = field(default_factory=dict)
    simplifications: tuple = ()
    device: str = "cpu"
    member_training: str = "sequential"
    precision: str = "float32"

    def __post_init__(self):
        # Checked here, so that a bad value fails before any cell runs (on any backend).
        device = str(self.device)
        if not (device in ("auto", "cpu", "cuda") or re.fullmatch(r"cuda:\d+", device)):
            raise ValueError(f"device must be 'auto', 'cpu', 'cuda' or 'cuda:N'; got "
                             f"{self.device!r}.")
        if self.member_training not in ("sequential", "batched"):
            raise ValueError(f"member_training must be 'sequential' or 'batched'; got "
                             f"{self.member_training!r}.")
        if self.precision not in PRECISION_OPTIONS:
            raise ValueError(f"precision must be one of {list(PRECISION_OPTIONS)}; got "
                             f"{self.precision!r}.")
        if device == "cpu":  # elsewhere the device is known only where each cell runs
            resolve_precision(self.precision, "cpu")

    def replace(self, **changes):
        """A copy with some fields changed.

        Parameters
        ----------
        **changes : dict
            Field values.

        Returns
        -------
        config : StudyConfig
        """
        return replace(self, **changes)

    @property
    def network_name(self):
        """The network of the single-network experiments (see ``network``)."""
        return self.network or next(iter(self.architectures))

    @property
    def curve_members(self):
        """Members of the ensemble-size curve's one fit."""
        return max(self.max_members or 0, self.n_estimators)


_FAST_LSTM = {"lr": 1e-2, "max_epochs": 15, "early_stopping": False, "batch_size": 64}

_SMOKE_LSTM = {"lr": 1e-2, "max_epochs": 2, "early_stopping": False, "batch_size": 64}

#: The study presets: ``quick`` (a smoke run of every experiment on tiny data: minutes
#: on 2 cores), ``standard`` (every experiment at a small scale: 2 seeds, 5 small-LSTM
#: members, 3 grouped folds; tens of minutes on 2 cores) and ``paper`` (the paper's
#: 10 seeds, 15 members, nine architectures, hyperparameter grid and final network; days
#: on a CPU).
PRESETS = {
    "quick": StudyConfig(
        name="quick",
        seeds=(0, 1),
        n_estimators=2,
        architectures={"lstm8": {"hidden_sizes": (8,)}},
        lstm=_SMOKE_LSTM,
        durations=(0.5, 1.0),
        horizons=(0.0, 0.5),
        history=2.0,
        negatives_per_positive=2,
        n_splits=2,
        grid={"hidden_sizes": [(4,), (8,)]},
        halving_epochs=(1, 2),
        undersampling=(1.0, 2.0),
        protocol_lstm_onsets=("exact",),
        simulator={"n_experts": 2, "n_novices": 2, "duration": 120.0},
        options={"leak": {"seeds": (0,), "horizons": (0.0,), "camera_starts": ("abrupt",),
                          "derivatives": ("central",)}},
        simplifications=(
            "a smoke run: every experiment on tiny data, to check that the study runs "
            "and the report builds, not to measure anything (figures from it are noise)",
            "simulated data of 4 surgeons, 2 minutes per task (the paper: 28 real "
            "recordings of 7 surgeons)",
            "2 seeds instead of 10; 2 folds grouped by surgeon instead of 7",
            "ensembles of 2 one-layer LSTMs of 8 units, 2 epochs, instead of 15 of the "
            "paper's networks",
            "durations 0.5 and 1 s from 2-s histories (the factory's dwell models use 2-s "
            "windows); horizons 0 and 0.5 s",
            "2 negatives per positive drawn by the labeller (paper preset: 20)",
            "a 2-candidate search halving from 1 to 2 epochs",
            "the leak crossed at one seed, horizon 0, abrupt starts and central "
            "differences only",
            "the model comparison leaves out the paper's ensemble (paper preset: "
            "included)",
        ),
    ),
    "standard": StudyConfig(
        name="standard",
        seeds=(0, 1),
        n_estimators=5,
        architectures={"lstm16": {"hidden_sizes": (16,)}, "lstm32": {"hidden_sizes": (32,)}},
        lstm=_FAST_LSTM,
        durations=(0.5, 1.0, 2.0),
        history=2.0,
        negatives_per_positive=8,
        grid={"hidden_sizes": [(16,), (32,)], "lr": [3e-3, 1e-2]},
        halving_epochs=(4, 12),
        undersampling=(1.0, 3.0),
        protocol_lstm_onsets=("exact",),
        simplifications=(
            "simulated data (the paper: 28 real recordings of 7 surgeons)",
            "2 seeds instead of 10; 3 folds grouped by surgeon instead of 7",
            "ensembles of 5 members instead of 15; the curve stops at 5 (paper preset: 30)",
            "one-layer LSTMs of 16 or 32 units, lr 0.01, 15 epochs, no early stopping, "
            "instead of the nine 100-500-unit architectures and the paper's final network "
            "(1100-300 units, lr 1e-4, early stopping)",
            "durations 0.5, 1 and 2 s from 2 s histories (paper: up to 4 s)",
            "8 negatives per positive drawn by the labeller (paper preset: 20)",
            "a 4-candidate search (2 sizes x 2 learning rates) instead of the paper's grid",
            "under-sampling ratios 1 and 3 only",
            "the protocol's LSTM runs with exact onsets only; the summary-feature model "
            "with both",
            "the model comparison leaves out the paper's ensemble (15 x 1100-300 LSTM, hours "
            "a fold on a CPU; paper preset: included)",
            "the event level streams the tracking rule and two cheap window models only "
            "(paper preset: the factory's LSTM ensemble and streaming-native net too)",
        ),
    ),
    "paper": StudyConfig(
        name="paper",
        seeds=tuple(range(10)),
        n_estimators=15,
        architectures=PAPER_ARCHITECTURES,
        lstm={k: v for k, v in PAPER_PARAMS.items() if k not in ("hidden_sizes", "n_batchnorm",
                                                                 "dropout")},
        n_splits=7,
        grid=PAPER_GRID,
        halving_epochs=(5, 100),
        network="paper",
        max_members=30,
        search_candidates=512,
        # the comparison includes the paper's ensemble; the event level adds the
        # factory's LSTM ensemble and streaming-native net
        options={"models": {"slow": ()},
                 "online": {"models": ("tracking", "features-logreg", "best",
                                       "lstm-ensemble", "streaming-lstm")}},
        simplifications=(
            "simulated data unless recordings are given (the paper: 28 real recordings)",
            "the search samples 512 of the grid's candidates and halves them with epochs "
            "as the resource (the paper: the full grid); the other experiments use the "
            "paper's final network, LSTMClassifier.paper(), not the search's result",
            "recurrent dropout is not searched (PyTorch's fused LSTM has none; the paper's "
            "final value was 0)",
            "early stopping on one fixed balanced validation set (15 % of each training "
            "recording's positives and as many negatives) shared by all members, as the "
            "paper; the search's single-member fits draw it from the pooled training data",
        ),
    ),
}
