"""The dry run's cost model of LSTM training: forward FLOPs and the nominal rate."""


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

