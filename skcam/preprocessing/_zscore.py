"""Per-channel standardisation of windows."""

import numpy as np
from sklearn.base import BaseEstimator, TransformerMixin, _fit_context
from sklearn.utils.validation import check_is_fitted

from ..utils import SEQUENCE_INPUT, Fitted, validate_sequences
from ._windower import _channel_names_in, _sequence_tags


def _is_constant(var, mean, n_samples):
    """True where ``var`` is zero up to the rounding error of computing it.

    The same bound as scikit-learn's ``StandardScaler`` uses, so a channel that
    holds one value gets scale 1 even when its computed variance is a tiny positive
    number.
    """
    eps = np.finfo(np.float64).eps
    upper_bound = n_samples * eps * var + (n_samples * mean * eps) ** 2
    return var <= upper_bound


class ZScore(TransformerMixin, BaseEstimator, auto_wrap_output_keys=None):
    """Standardise each channel over all windows and time steps seen in ``fit``.

    For channel ``c``, ``mean_[c]`` and ``scale_[c]`` are the mean and standard
    deviation (``ddof=0``) of ``X[:, :, c]`` taken over windows *and* time steps
    together, so every time step of a window is scaled the same way and the shape of
    each trajectory is kept. ``transform`` returns ``(X - mean_) / scale_``.

    A constant channel (zero variance, up to rounding) gets ``scale_ = 1``, as in
    :class:`sklearn.preprocessing.StandardScaler`: it is centred to 0 rather than
    divided by zero.

    Input is ``(n_windows, n_timesteps, n_channels)``; a 2-D ``X`` is read as one
    channel (see :func:`skcam.utils.validate_sequences`), so it is standardised with a
    single mean and scale. The output is always 3-D and has the input's dtype
    (statistics are computed in float64).

    Attributes
    ----------
    mean_ : ndarray of shape (n_channels_in_,)
        Per-channel mean, float64.
    var_ : ndarray of shape (n_channels_in_,)
        Per-channel variance, float64.
    scale_ : ndarray of shape (n_channels_in_,)
        Per-channel standard deviation, 1 for constant channels, float64.
    n_samples_seen_ : int
        Number of values per channel the statistics are over,
        ``n_windows * n_timesteps``.
    n_features_in_ : int
        Number of time steps of the windows seen in ``fit``.
    n_channels_in_ : int
        Number of channels of the windows seen in ``fit``.
    feature_names_in_ : ndarray of shape (n_features_in_,)
        Column names, only when ``fit`` was given a DataFrame (2-D convention: they
        name time steps).

    See Also
    --------
    KinematicFilter : Filter and differentiate the instrument kinematics.
    Windower : Keep the last seconds of each window.
    sklearn.preprocessing.StandardScaler : The 2-D counterpart.

    Examples
    --------
    >>> import numpy as np
    >>> from skcam.preprocessing import ZScore
    >>> rng = np.random.default_rng(0)
    >>> X = rng.normal(loc=[0.0, 5.0], scale=[1.0, 0.01], size=(20, 50, 2))
    >>> zscore = ZScore().fit(X)
    >>> zscore.mean_.round(1)
    array([0., 5.])
    >>> Xt = zscore.transform(X)
    >>> Xt.reshape(-1, 2).std(axis=0).round(6)
    array([1., 1.])
    >>> bool(np.allclose(zscore.inverse_transform(Xt), X))
    True
    """

    _parameter_constraints = {}
    _fitted_attributes = {
        **SEQUENCE_INPUT,
        "n_samples_seen_": Fitted("int", minimum=1),
        "mean_": Fitted("array", dtype="float64", shape=("n_channels_in_",)),
        "var_": Fitted("array", dtype="float64", shape=("n_channels_in_",), minimum=0.0),
        "scale_": Fitted("array", dtype="float64", shape=("n_channels_in_",), positive=True),
    }

    def __init__(self):
        pass

    def __sklearn_tags__(self):
        return _sequence_tags(super().__sklearn_tags__())

    @_fit_context(prefer_skip_nested_validation=True)
    def fit(self, X, y=None):
        """Compute the per-channel mean and scale.

        Parameters
        ----------
        X : array-like of shape (n_windows, n_timesteps, n_channels) or \
                (n_windows, n_timesteps)
            The training windows.
        y : None
            Ignored.

        Returns
        -------
        self : ZScore
            The fitted transformer.
        """
        X = validate_sequences(self, X, reset=True)
        values = X.reshape(-1, X.shape[2]).astype(np.float64, copy=False)
        self.n_samples_seen_ = values.shape[0]
        self.mean_ = values.mean(axis=0)
        self.var_ = values.var(axis=0)
        scale = np.sqrt(self.var_)
        scale[_is_constant(self.var_, self.mean_, self.n_samples_seen_)] = 1.0
        self.scale_ = scale
        return self

    def transform(self, X):
        """Standardise the windows with the statistics seen in ``fit``.

        Parameters
        ----------
        X : array-like of shape (n_windows, n_timesteps, n_channels) or \
                (n_windows, n_timesteps)
            The windows.

        Returns
        -------
        X_out : ndarray of shape (n_windows, n_timesteps, n_channels)
            ``(X - mean_) / scale_`` in the input's dtype.
        """
        check_is_fitted(self)
        X = validate_sequences(self, X, reset=False)
        return ((X - self.mean_) / self.scale_).astype(X.dtype, copy=False)

    def inverse_transform(self, X):
        """Undo the standardisation: ``X * scale_ + mean_``.

        Parameters
        ----------
        X : array-like of shape (n_windows, n_timesteps, n_channels) or \
                (n_windows, n_timesteps)
            Standardised windows.

        Returns
        -------
        X_out : ndarray of shape (n_windows, n_timesteps, n_channels)
            The windows in their original units, in the input's dtype.
        """
        check_is_fitted(self)
        X = validate_sequences(self, X, reset=False)
        return (X * self.scale_ + self.mean_).astype(X.dtype, copy=False)

    def get_feature_names_out(self, input_features=None):
        """Get the output channel names: the input channel names, unchanged.

        Parameters
        ----------
        input_features : array-like of str or None, default=None
            Names of the input channels (the last axis); ``None`` gives
            ``x0, x1, ...``.

        Returns
        -------
        feature_names_out : ndarray of str objects
            One name per output channel.
        """
        return _channel_names_in(self, input_features)
