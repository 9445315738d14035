"""`AffinePreprocessing`: a fitted chain of affine transformers as one small matrix product."""

import numpy as np

__all__ = ["AffinePreprocessing"]


class AffinePreprocessing:
    """A fitted chain of affine transformers, compiled to one small matrix product.

    ``KinematicFilter`` (differentiation and Butterworth filtering inside each history,
    zero-phase or causal: linear in the history), ``Windower`` (a crop) and ``ZScore``
    (per-channel affine) together map a raw history ``x`` of shape ``(T, C)`` to
    ``A x + b`` of shape ``(K, F)``. Built by probing the fitted steps with the zero
    history and with every unit impulse (``T * C`` histories, in float64), then
    checked on random histories against the steps themselves; each output channel
    depends on few input channels, so the product is one ``(K, T)`` matrix per
    (output, input) channel pair, the identical ones grouped into one matmul.

    At one history per call (online prediction) this skips the steps' input
    validation and filter set-up, which cost ~10x the arithmetic.

    Parameters
    ----------
    steps : fitted transformer (e.g. a Pipeline slice)
        The preprocessing; its ``transform`` takes ``(n, T, C)`` histories.
    n_timesteps, n_channels : int
        ``T`` and ``C``.
    rtol : float, default=1e-9
        Largest relative difference to ``steps.transform`` allowed in the check.
    random_state : int, default=0
        Seeds the check's random histories.

    Attributes
    ----------
    bias : ndarray of shape (K, F)
        Output of the zero history.
    groups : list of (matrix, input_channels, output_channels)
        ``out[:, :, output_channels] += matrix @ x[:, :, input_channels]``.
    max_error : float
        Relative difference to ``steps.transform`` measured in the check.

    Raises
    ------
    ValueError
        When the steps are not affine (the check fails) or do not return 3-D windows.

    Examples
    --------
    >>> import numpy as np
    >>> from sklearn.pipeline import make_pipeline
    >>> from skcam.online import AffinePreprocessing
    >>> from skcam.preprocessing import KinematicFilter, Windower, ZScore
    >>> X = np.random.default_rng(0).normal(size=(20, 100, 12))
    >>> steps = make_pipeline(KinematicFilter(), Windower(1.0), ZScore()).fit(X)
    >>> affine = AffinePreprocessing(steps, n_timesteps=100, n_channels=12)
    >>> bool(np.allclose(affine.transform(X, dtype=np.float64), steps.transform(X)))
    True
    """

    def __init__(self, steps, n_timesteps, n_channels, *, rtol=1e-9, random_state=0):
        T, C = int(n_timesteps), int(n_channels)
        self.n_timesteps, self.n_channels = T, C
        zero = np.asarray(steps.transform(np.zeros((1, T, C))), dtype=np.float64)
        if zero.ndim != 3:
            raise ValueError(
                f"The preprocessing returns {zero.ndim}-D output; AffinePreprocessing compiles "
                "steps that return (n, n_timesteps, n_channels) windows."
            )
        zero = zero[0]
        self.bias = zero
        pairs = []  # (input channel, output channel, (K, T) matrix)
        impulses = np.zeros((T, T, C))
        for c in range(C):  # the T unit impulses of channel c, one history each
            impulses[:] = 0.0
            impulses[np.arange(T), np.arange(T), c] = 1.0
            response = np.asarray(steps.transform(impulses), dtype=np.float64) - zero
            for f in range(zero.shape[1]):
                matrix = response[:, :, f].T  # (k, t)
                if np.any(matrix != 0.0):
                    pairs.append((c, f, np.ascontiguousarray(matrix)))
        # groups in which each output channel appears once: one batched matmul each
        self.groups = []
        while pairs:
            seen, take, rest = set(), [], []
            for pair in pairs:
                (rest if pair[1] in seen else take).append(pair)
                seen.add(pair[1])
            self.groups.append((np.stack([m for _, _, m in take]),
                                np.array([c for c, _, _ in take]),
                                np.array([f for _, f, _ in take])))
            pairs = rest
        rng = np.random.default_rng(random_state)
        check = rng.normal(scale=1e-2, size=(4, T, C)).cumsum(axis=1) + rng.normal(size=(4, 1, C))
        expected = np.asarray(steps.transform(check), dtype=np.float64)
        got = self.transform(check, dtype=np.float64)
        self.max_error = float(np.abs(got - expected).max() / (np.abs(expected).max() or 1.0))
        if not self.max_error <= rtol:
            raise ValueError(
                f"The preprocessing is not affine in the history (relative difference "
                f"{self.max_error:.3g} > {rtol:g} on random histories); run its steps instead."
            )

    def pointwise(self, rtol=1e-9):
        """The map as one affine map per sample, when it is one (else None).

        A crop (``Windower``) and per-channel affine steps (``ZScore``) map the sample
        at each kept time to an affine function of the input sample at the same time
        only, the same at every time; filters and differences do not.

        Returns
        -------
        weights, bias : ndarray of shape (C, F) and (F,), or None
            ``out[k] = x[T - K + k] @ weights + bias``.
        """
        K, F = self.bias.shape
        T, C = self.n_timesteps, self.n_channels
        if not np.allclose(self.bias, self.bias[:1], rtol=rtol, atol=0.0):
            return None
        weights = np.zeros((C, F))
        diagonal = (np.arange(K), T - K + np.arange(K))
        for matrices, cs, fs in self.groups:
            for matrix, c, f in zip(matrices, cs, fs, strict=True):
                w = matrix[K - 1, T - 1]
                expected = np.zeros_like(matrix)
                expected[diagonal] = w
                if w == 0.0 or not np.allclose(matrix, expected, rtol=rtol,
                                               atol=rtol * abs(w)):
                    return None
                weights[c, f] = w
        return weights, self.bias[0].copy()

    def transform(self, X, dtype=np.float32):
        """``A x + b`` for each history of ``X`` (n, T, C), as ``dtype``."""
        X = np.asarray(X, dtype=np.float64)
        out = np.broadcast_to(self.bias, (X.shape[0], *self.bias.shape)).copy()
        for matrices, cs, fs in self.groups:
            # (p, K, T) @ (p, T, n) -> (p, K, n): one product per (input, output) pair
            product = np.matmul(matrices, np.ascontiguousarray(X[:, :, cs].transpose(2, 1, 0)))
            out[:, :, fs] += product.transpose(2, 1, 0)
        return out.astype(dtype, copy=False)
