"""torch's process-wide thread count, set for the length of a block."""

from contextlib import contextmanager

import torch

__all__ = ["torch_threads"]


@contextmanager
def torch_threads(n_threads):
    """Run the block with ``n_threads`` torch threads, then restore the previous count.

    torch's thread count is process-wide, so skcam changes it only for the duration of a
    fit or a prediction: oversubscribed cores slow small torch operations 5-50x.

    Parameters
    ----------
    n_threads : int or None
        Threads inside the block; None leaves the count unchanged.

    Examples
    --------
    >>> import torch
    >>> from skcam.utils import torch_threads
    >>> before = torch.get_num_threads()
    >>> with torch_threads(1):
    ...     torch.get_num_threads()
    1
    >>> torch.get_num_threads() == before
    True
    """
    if n_threads is None:
        yield
        return
    previous = torch.get_num_threads()
    torch.set_num_threads(n_threads)
    try:
        yield
    finally:
        torch.set_num_threads(previous)
