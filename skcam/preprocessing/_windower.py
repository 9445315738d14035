"""Crop each history to the samples that end at its anchor."""

from numbers import Real

import numpy as np
from sklearn.base import BaseEstimator, TransformerMixin, _fit_context
from sklearn.utils._param_validation import Interval
from sklearn.utils.validation import check_is_fitted

from ..utils import SEQUENCE_INPUT, Fitted, SampledArray, check_sampling_rate, validate_sequences


def _channel_names_in(estimator, input_features):
    """Return the input *channel* names of a fitted sequence transformer.

    ``input_features`` names the channels (the last axis of the windows), not the
    time steps that scikit-learn's ``n_features_in_`` counts. ``None`` gives
    ``x0, x1, ...``.
    """
    check_is_fitted(estimator, "n_channels_in_")
    n_channels = estimator.n_channels_in_
    if input_features is None:
        return np.asarray([f"x{j}" for j in range(n_channels)], dtype=object)
    input_features = np.asarray(input_features, dtype=object)
    if input_features.ndim != 1 or len(input_features) != n_channels:
        raise ValueError(
            f"input_features should have length equal to the number of channels, "
            f"n_channels_in_={n_channels}; got {np.shape(input_features)}."
        )
    if not all(isinstance(name, str) for name in input_features):
        raise ValueError("input_features must be strings, one name per channel.")
    return input_features


def _sequence_tags(tags):
    """Declare the tags every skcam sequence transformer shares."""
    tags.input_tags.three_d_array = True
    tags.input_tags.allow_nan = False
    tags.transformer_tags.preserves_dtype = ["float64", "float32"]
    return tags


def _check_n_keep(n_keep, state):
    """A restored ``n_timesteps_out_`` is what ``fit`` computes from the parameters."""
    duration, n_in = state.get("duration"), state.get("n_features_in_")
    expected = n_in if duration is None else round(duration * state.get("fs"))
    if n_keep != expected or (n_in is not None and n_keep > n_in):
        return "round(duration * fs) (n_features_in_ for duration=None), at most n_features_in_"
    return None


class Windower(TransformerMixin, BaseEstimator, auto_wrap_output_keys=None):
    """Keep the last ``duration`` seconds of every window.

    A window ends at its anchor (the moment the prediction is made), so the kept
    samples are the ``round(duration * fs)`` samples *ending* at the anchor. Placed
    after :class:`KinematicFilter`, it crops the filter's start-up transient away, and
    ``windower__duration`` compares window durations on the same anchors.

    Input is ``(n_windows, n_timesteps, n_channels)``; a 2-D ``X`` of shape
    ``(n_windows, n_timesteps)`` is read as one channel (see
    :func:`skcam.utils.validate_sequences`). The output is always 3-D. As for every
    skcam estimator, ``n_features_in_`` counts time steps, so ``transform`` expects
    windows of the length seen in ``fit``.

    Parameters
    ----------
    duration : float or None, default=1.0
        Seconds to keep, counted back from the end of each window. ``None`` keeps the
        whole window.
    fs : float, default=50.0
        Sampling rate in Hz.

    Attributes
    ----------
    n_features_in_ : int
        Number of time steps of the windows seen in ``fit``.
    n_channels_in_ : int
        Number of channels of the windows seen in ``fit``.
    n_timesteps_out_ : int
        Number of time steps kept, ``round(duration * fs)`` or all of them.
    feature_names_in_ : ndarray of shape (n_features_in_,)
        Column names, only when ``fit`` was given a DataFrame (2-D convention: they
        name time steps).

    See Also
    --------
    KinematicFilter : Filter and differentiate the instrument kinematics.
    ZScore : Standardise each channel over windows and time steps.

    Examples
    --------
    >>> import numpy as np
    >>> from skcam.preprocessing import Windower
    >>> X = np.arange(2 * 100 * 3, dtype=float).reshape(2, 100, 3)
    >>> Xt = Windower(duration=0.5, fs=50.0).fit_transform(X)
    >>> Xt.shape
    (2, 25, 3)
    >>> bool(np.array_equal(Xt, X[:, -25:]))
    True
    """

    _parameter_constraints = {
        "duration": [Interval(Real, 0, None, closed="neither"), None],
        "fs": [Interval(Real, 0, None, closed="neither")],
    }
    _fitted_attributes = {
        **SEQUENCE_INPUT,
        "n_timesteps_out_": Fitted("int", minimum=1, check=_check_n_keep),
    }

    def __init__(self, duration=1.0, fs=50.0):
        self.duration = duration
        self.fs = fs

    def __sklearn_tags__(self):
        return _sequence_tags(super().__sklearn_tags__())

    def _n_keep(self, n_timesteps):
        if self.duration is None:
            return n_timesteps
        n_keep = round(self.duration * self.fs)
        if n_keep < 1:
            raise ValueError(
                f"duration={self.duration} s at fs={self.fs} Hz is "
                f"{self.duration * self.fs:g} samples, which rounds to 0: keep at least one "
                "sample."
            )
        if n_keep > n_timesteps:
            raise ValueError(
                f"Windower(duration={self.duration}, fs={self.fs}) keeps the last {n_keep} "
                f"samples, but the windows have only {n_timesteps} samples of history. "
                "Use a shorter duration or a longer history in the labeller."
            )
        return n_keep

    @_fit_context(prefer_skip_nested_validation=True)
    def fit(self, X, y=None):
        """Check that the windows are long enough for ``duration``.

        Parameters
        ----------
        X : array-like of shape (n_windows, n_timesteps, n_channels) or \
                (n_windows, n_timesteps)
            The windows.
        y : None
            Ignored.

        Returns
        -------
        self : Windower
            The fitted transformer.
        """
        check_sampling_rate(self, X)
        X = validate_sequences(self, X, reset=True)
        self.n_timesteps_out_ = self._n_keep(X.shape[1])
        return self

    def transform(self, X):
        """Keep the last ``n_timesteps_out_`` samples of each window.

        Parameters
        ----------
        X : array-like of shape (n_windows, n_timesteps, n_channels) or \
                (n_windows, n_timesteps)
            The windows, as long as those seen in ``fit``.

        Returns
        -------
        X_out : SampledArray of shape (n_windows, n_timesteps_out_, n_channels)
            A copy of the trailing samples, in the input's dtype; an ndarray carrying
            ``fs`` (:class:`skcam.utils.SampledArray`), checked by the next step.
        """
        check_is_fitted(self)
        check_sampling_rate(self, X)
        X = validate_sequences(self, X, reset=False)
        out = X[:, X.shape[1] - self.n_timesteps_out_:, :].copy()
        return SampledArray(out, self.fs)  # its rate travels on to the next step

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
