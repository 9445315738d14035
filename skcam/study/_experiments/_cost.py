"""The dry run's cost model: LSTM training by its FLOPs, the other models by what a fold
was measured to take."""


# Cost model of the dry run: the LSTM layers' floating-point operations, forward and
# backward (x3), at 100 GFLOP/s per core: calibrated on the measured 13.6 s per epoch of
# 682 one-second windows for LSTMClassifier.paper() on one thread of the development
# machine (docs/user_guide/choosing.rst; benchmarks/bench_training.py).
_FLOPS_PER_SECOND = 1e11


#: The study's LSTMs see every channel of the kinematic filter (sin/cos angles included).
N_CHANNELS = 21


def forward_flops(hidden_sizes, n_steps, n_channels=N_CHANNELS):
    """Multiply-add FLOPs of one window's forward pass through the LSTM layers.

    The dry run's cost model (the head and the gates' nonlinearities are negligible):
    ``2 * 4 * h * (width + h)`` per step and layer of ``h`` units on ``width`` inputs.

    Parameters
    ----------
    hidden_sizes : tuple of int
    n_steps : int
        Time steps per window.
    n_channels : int, default=21

    Returns
    -------
    flops : float

    Examples
    --------
    >>> from skcam.study import forward_flops
    >>> forward_flops((32,), 50) == 8 * 32 * (21 + 32) * 50
    True
    """
    flops, width = 0.0, n_channels
    for h in hidden_sizes:
        flops += 8.0 * h * (width + h)
        width = h
    return flops * n_steps



#: CPU seconds of one fold of each model the dry run does not cost by its FLOPs,
#: ``(fixed, per_1000_windows)``: fitting on the fold's training windows and predicting
#: its test windows (the model's own filtering and features included) takes ``fixed +
#: per_1000_windows * n / 1000`` for a data set of ``n`` windows. Measured on one core
#: of the development machine (2-core AMD EPYC, AVX2, shared: load 9-11) with
#: ``python benchmarks/time_study.py --preset P --cells K``: the quick preset (132
#: windows) gives the fixed part, the standard preset (2 970 windows) the slope.
MODEL_SECONDS = {
    "lstm-ensemble": (0.85, 1.89),
    "minirocket": (0.05, 2.35),
    "features-logreg": (0.05, 0.19),
    "geometry-logreg": (0.04, 0.14),
    "features-hgb": (0.35, 1.54),
    "dwell-logreg": (0.055, 0.26),
    "dwell-hgb": (0.38, 1.62),
    "streaming-lstm": (0.05, 8.4),
    # guesses, not measured: the study does not run them (they read the recording context)
    "context-hgb": (0.4, 1.7),
    "context-lstm": (0.9, 2.0),
    "tracking": (0.03, 0.155),
    # the study's own: dummy and tracking as in the baselines (a per-window filter, the
    # fold's ceiling), the ensemble as in the protocol and leak (filtered per window or
    # beforehand); the single logistic regression and the boostings are guesses
    "dummy": (0.01, 0.11),
    "logreg_ensemble": (0.04, 0.16),
    "logreg": (0.03, 0.15),
    "hgb": (0.3, 1.5),
    "hgb_ensemble": (0.35, 1.6),
}

#: CPU seconds of a leak or protocol cell's share of its scenario, ``(fixed, per_1000_windows)`` as
#: :data:`MODEL_SECONDS`: each (seed, coupling, camera start) simulates new recordings
#: (4.5 s for the default data set), each horizon and onsets labels them, and two of
#: the three filterings filter whole recordings; the standard preset's first cell took
#: 4.6 s for all of it, its 288 cells about 0.8 s each on average, the quick preset's
#: 0.15 s.
SCENARIO_SECONDS = (0.12, 0.22)

#: A model not in :data:`MODEL_SECONDS` (registered by the user): a guess.
DEFAULT_MODEL_SECONDS = (1.0, 2.0)


def model_seconds(model, n_windows, n_folds=1):
    """Estimated CPU seconds of ``n_folds`` folds of ``model`` on ``n_windows`` windows.

    Parameters
    ----------
    model : str
        A name of :data:`MODEL_SECONDS` (others cost :data:`DEFAULT_MODEL_SECONDS`).
    n_windows : float
        Windows of the cell's data set (training and test together).
    n_folds : int, default=1

    Returns
    -------
    seconds : float

    Examples
    --------
    >>> from skcam.study._experiments._cost import model_seconds
    >>> model_seconds("streaming-lstm", 3000) > model_seconds("features-logreg", 3000)
    True
    """
    fixed, per_1000 = MODEL_SECONDS.get(model, DEFAULT_MODEL_SECONDS)
    return n_folds * (fixed + per_1000 * n_windows / 1000)


def scenario_seconds(n_windows):
    """Estimated CPU seconds of a leak or protocol cell's share of its scenario (see
    :data:`SCENARIO_SECONDS`)."""
    fixed, per_1000 = SCENARIO_SECONDS
    return fixed + per_1000 * n_windows / 1000
