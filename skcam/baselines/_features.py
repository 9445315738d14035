"""Summary statistics of each window: the input of classical baselines."""

from numbers import Real

import numpy as np
from sklearn.base import BaseEstimator, TransformerMixin, _fit_context
from sklearn.utils._param_validation import Interval
from sklearn.utils.validation import check_is_fitted

from ..utils import SEQUENCE_INPUT, validate_sequences

#: Statistics :class:`WindowFeatures` computes per channel, in output order.
STATISTICS = ("mean", "std", "range", "last", "slope", "mean_abs", "tail_mean_abs")


def _statistics(X, tail):
    """(n, T, C) -> dict of (n, C) arrays, one per statistic."""
    n_t = X.shape[1]
    t = np.arange(n_t, dtype=np.float64) - (n_t - 1) / 2.0
    denom = float(np.sum(t**2)) or 1.0
    absx = np.abs(X)
    n_tail = max(1, int(round(tail * n_t)))
    return {
        "mean": X.mean(axis=1),
        "std": X.std(axis=1),
        "range": X.max(axis=1) - X.min(axis=1),
        "last": X[:, -1],
        # Least-squares slope per time step: sum(t * x) / sum(t^2) with centred t.
        "slope": np.einsum("t,ntc->nc", t, X) / denom,
        "mean_abs": absx.mean(axis=1),
        "tail_mean_abs": absx[:, -n_tail:].mean(axis=1),
    }


class WindowFeatures(TransformerMixin, BaseEstimator, auto_wrap_output_keys=None):
    """Per-channel summary statistics of each window, for classical classifiers.

    Turns windows ``(n_windows, n_timesteps, n_channels)`` into a 2-D table
    ``(n_windows, n_channels * n_statistics)``: per channel its mean, standard
    deviation, range, last value, least-squares slope (per time step), mean absolute
    value and mean absolute value over the last ``tail`` fraction of the window
    (after :class:`~skcam.preprocessing.KinematicFilter`, the absolute velocity near
    the anchor: whether the instruments are slowing down). Placed after
    ``KinematicFilter`` and ``Windower``, it gives logistic regression or gradient
    boosting the same anchors and splits as the LSTM.

    Parameters
    ----------
    tail : float in (0, 1], default=0.25
        Fraction of the window, at its end, for ``tail_mean_abs``.

    Attributes
    ----------
    n_features_in_ : int
        Time steps per window seen in ``fit``.
    n_channels_in_ : int
        Channels per window seen in ``fit``.

    See Also
    --------
    TrackingRule : The reactive rule of autonomous camera systems.

    Examples
    --------
    >>> import numpy as np
    >>> from skcam.baselines import WindowFeatures
    >>> X = np.stack([np.linspace(0, 1, 10), np.ones(10)], axis=1)[None]  # 1 window, 2 ch
    >>> wf = WindowFeatures().fit(X)
    >>> wf.transform(X).shape
    (1, 14)
    >>> list(wf.get_feature_names_out()[:3])
    ['x0_mean', 'x1_mean', 'x0_std']
    """

    _parameter_constraints = {"tail": [Interval(Real, 0.0, 1.0, closed="right")]}
    _fitted_attributes = SEQUENCE_INPUT

    def __init__(self, tail=0.25):
        self.tail = tail

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.input_tags.three_d_array = True
        return tags

    @_fit_context(prefer_skip_nested_validation=True)
    def fit(self, X, y=None):
        """Record the window shape.

        Parameters
        ----------
        X : array-like of shape (n_windows, n_timesteps, n_channels) or (n_windows, n_timesteps)
            Windows; 2-D input is one channel per window.
        y : None
            Ignored.

        Returns
        -------
        self : WindowFeatures
        """
        validate_sequences(self, X, reset=True)
        return self

    def transform(self, X):
        """Compute the statistics.

        Parameters
        ----------
        X : array-like of shape (n_windows, n_timesteps, n_channels) or (n_windows, n_timesteps)
            Windows as long as those seen in ``fit``.

        Returns
        -------
        features : ndarray of shape (n_windows, n_channels * 7)
            Statistic-major: all channels' means, then all standard deviations, ...
        """
        check_is_fitted(self)
        X = validate_sequences(self, X, reset=False)
        stats = _statistics(X.astype(np.float64, copy=False), self.tail)
        return np.concatenate([stats[name] for name in STATISTICS], axis=1).astype(X.dtype)

    def get_feature_names_out(self, input_features=None):
        """Names ``{channel}_{statistic}``.

        Parameters
        ----------
        input_features : array-like of str, default=None
            Channel names; ``x0, x1, ...`` when None.

        Returns
        -------
        names : ndarray of str
        """
        check_is_fitted(self)
        if input_features is None:
            input_features = [f"x{j}" for j in range(self.n_channels_in_)]
        if len(input_features) != self.n_channels_in_:
            raise ValueError(
                f"input_features has {len(input_features)} names; expected "
                f"n_channels_in_={self.n_channels_in_}."
            )
        return np.asarray([f"{c}_{s}" for s in STATISTICS for c in input_features],
                          dtype=object)
