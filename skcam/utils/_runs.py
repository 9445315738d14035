"""Runs of True in a boolean mask: the one definition the labeller, the metrics and the
readers share."""

import numpy as np


def true_runs(mask):
    """Start (inclusive) and stop (exclusive) indices of the runs of True in a 1-D mask.

    Parameters
    ----------
    mask : array-like of shape (n,)
        Boolean (or 0/1) flags.

    Returns
    -------
    starts, stops : ndarray of int
        ``mask[starts[i]:stops[i]]`` is the i-th run of True, in order.

    Examples
    --------
    >>> from skcam.utils import true_runs
    >>> true_runs([False, True, True, False, True])
    (array([1, 4]), array([3, 5]))
    """
    mask = np.asarray(mask)
    if mask.ndim != 1:
        raise ValueError(f"mask must be 1-D; got shape {mask.shape}.")
    edges = np.diff(np.concatenate([[0], mask.astype(bool).astype(np.int8), [0]]))
    return np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
