"""MiniRocket (aeon) on skcam's windows: random convolutional features and a linear classifier."""

from numbers import Integral

import numpy as np
from sklearn.base import (
    BaseEstimator,
    ClassifierMixin,
    ClassNamePrefixFeaturesOutMixin,
    TransformerMixin,
    _fit_context,
    clone,
)
from sklearn.linear_model import LogisticRegression
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import StandardScaler
from sklearn.utils import check_random_state
from sklearn.utils._param_validation import HasMethods, Interval
from sklearn.utils.multiclass import check_classification_targets
from sklearn.utils.validation import check_is_fitted

from ..utils import to_aeon, validate_sequences

_MIN_TIMEPOINTS = 9  # MiniRocket's kernels have length 9


def _minirocket():
    try:
        from aeon.transformations.collection.convolution_based import MiniRocket
    except ImportError as exc:  # pragma: no cover - the extra is installed in CI
        raise ImportError(
            "MiniRocket needs aeon: pip install 'skcam[baselines]'."
        ) from exc
    return MiniRocket


def _pad(X):
    """Repeat the first sample of windows shorter than MiniRocket's kernel (9 steps)."""
    missing = _MIN_TIMEPOINTS - X.shape[1]
    if missing <= 0:
        return X
    return np.concatenate([np.repeat(X[:, :1], missing, axis=1), X], axis=1)


class MiniRocketTransformer(ClassNamePrefixFeaturesOutMixin, TransformerMixin, BaseEstimator,
                            auto_wrap_output_keys=None):
    """MiniRocket features of skcam windows, through aeon.

    MiniRocket (Dempster et al., 2021) convolves each window with a fixed set of
    random dilated kernels of length 9 and keeps, per kernel, dilation and bias,
    the proportion of positive values (PPV). It is among the most accurate and the
    fastest classical time-series classifiers; followed by a linear model it is a
    strong baseline for the LSTM. This adapter converts skcam's ``(n, time,
    channels)`` to aeon's ``(n, channels, time)`` inside (:func:`skcam.utils.to_aeon`),
    so it sits in a Pipeline after :class:`~skcam.preprocessing.KinematicFilter` and
    :class:`~skcam.preprocessing.Windower` like any skcam step.

    Windows shorter than 9 time steps are padded at their start by repeating their
    first sample (the signal taken as constant before the window, as
    :class:`~skcam.preprocessing.KinematicFilter` does). A 2-D ``X`` is one channel.

    Parameters
    ----------
    n_kernels : int, default=10000
        Number of features (aeon rounds it down to a multiple of 84, at least 84).
    max_dilations_per_kernel : int, default=32
        Largest number of dilations per kernel.
    n_jobs : int, default=1
        Threads of aeon's numba kernels.
    random_state : int, RandomState instance or None, default=None
        Seeds the biases' quantiles.

    Attributes
    ----------
    transformer_ : aeon.transformations.collection.convolution_based.MiniRocket
        The fitted aeon transformer.
    n_features_in_ : int
        Time steps per window seen in ``fit``.
    n_channels_in_ : int
        Channels per window seen in ``fit``.

    See Also
    --------
    MiniRocketClassifier : These features and a linear classifier.

    Examples
    --------
    >>> import numpy as np
    >>> from skcam.baselines import MiniRocketTransformer
    >>> X = np.random.default_rng(0).normal(size=(10, 50, 3))
    >>> MiniRocketTransformer(n_kernels=84, random_state=0).fit_transform(X).shape
    (10, 84)
    """

    _parameter_constraints = {
        "n_kernels": [Interval(Integral, 84, None, closed="left")],
        "max_dilations_per_kernel": [Interval(Integral, 1, None, closed="left")],
        "n_jobs": [Interval(Integral, 1, None, closed="left")],
        "random_state": ["random_state"],
    }

    def __init__(self, n_kernels=10000, max_dilations_per_kernel=32, n_jobs=1, random_state=None):
        self.n_kernels = n_kernels
        self.max_dilations_per_kernel = max_dilations_per_kernel
        self.n_jobs = n_jobs
        self.random_state = random_state

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.input_tags.three_d_array = True
        return tags

    @_fit_context(prefer_skip_nested_validation=True)
    def fit(self, X, y=None):
        """Choose the biases from quantiles of the convolutions of ``X``.

        Parameters
        ----------
        X : array-like of shape (n_windows, n_timesteps, n_channels) or (n_windows, n_timesteps)
            Windows.
        y : None
            Ignored.

        Returns
        -------
        self : MiniRocketTransformer
        """
        X = validate_sequences(self, X, reset=True)
        seed = int(check_random_state(self.random_state).randint(np.iinfo(np.int32).max))
        self.transformer_ = _minirocket()(
            n_kernels=self.n_kernels, max_dilations_per_kernel=self.max_dilations_per_kernel,
            n_jobs=self.n_jobs, random_state=seed,
        ).fit(to_aeon(_pad(X)))
        self._n_features_out = self.transformer_.transform(to_aeon(_pad(X[:1]))).shape[1]
        return self

    def transform(self, X):
        """MiniRocket features (PPV per kernel, dilation and bias).

        Parameters
        ----------
        X : array-like of shape (n_windows, n_timesteps, n_channels) or (n_windows, n_timesteps)
            Windows as long as those seen in ``fit``.

        Returns
        -------
        features : ndarray of shape (n_windows, n_features_out)
            Proportions in [0, 1], float64.
        """
        check_is_fitted(self)
        X = validate_sequences(self, X, reset=False)
        return np.asarray(self.transformer_.transform(to_aeon(_pad(X))), dtype=np.float64)


class MiniRocketClassifier(ClassifierMixin, BaseEstimator):
    """MiniRocket features, standardised, then a linear classifier with probabilities.

    ``Pipeline(MiniRocketTransformer, StandardScaler, estimator)`` as one classifier
    on skcam windows ``(n, time, channels)``. The default ``estimator`` is an
    L2-regularised logistic regression (the ROCKET authors' choice for data sets
    with many windows; aeon's default ridge classifier has no ``predict_proba``).

    Parameters
    ----------
    n_kernels : int, default=10000
        Number of MiniRocket features.
    max_dilations_per_kernel : int, default=32
        Largest number of dilations per kernel.
    estimator : classifier, default=None
        Fitted on the standardised features; None means
        ``LogisticRegression(C=0.01, max_iter=1000)`` (strong regularisation: there
        are many more features than windows).
    n_jobs : int, default=1
        Threads of aeon's numba kernels.
    random_state : int, RandomState instance or None, default=None
        Seeds MiniRocket and the estimator (when it has a ``random_state``).

    Attributes
    ----------
    pipeline_ : sklearn.pipeline.Pipeline
        The fitted transformer, scaler and estimator.
    classes_ : ndarray of shape (n_classes,)
        Class labels.
    n_features_in_ : int
        Time steps per window seen in ``fit``.
    n_channels_in_ : int
        Channels per window seen in ``fit``.

    Examples
    --------
    >>> import numpy as np
    >>> from skcam.baselines import MiniRocketClassifier
    >>> rng = np.random.default_rng(0)
    >>> X = rng.normal(scale=0.3, size=(80, 40, 2))
    >>> y = np.tile([0, 1], 40)
    >>> X[y == 1, 10:30, 0] += np.sin(np.linspace(0, 6 * np.pi, 20))  # a burst in class 1
    >>> clf = MiniRocketClassifier(n_kernels=168, random_state=0).fit(X[:60], y[:60])
    >>> float(clf.score(X[60:], y[60:])) > 0.9
    True
    """

    _parameter_constraints = {
        **MiniRocketTransformer._parameter_constraints,
        "estimator": [HasMethods(["fit", "predict_proba"]), None],
    }

    def __init__(self, n_kernels=10000, max_dilations_per_kernel=32, estimator=None, n_jobs=1,
                 random_state=None):
        self.n_kernels = n_kernels
        self.max_dilations_per_kernel = max_dilations_per_kernel
        self.estimator = estimator
        self.n_jobs = n_jobs
        self.random_state = random_state

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.input_tags.three_d_array = True
        return tags

    @_fit_context(prefer_skip_nested_validation=False)
    def fit(self, X, y):
        """Fit MiniRocket, the scaler and the estimator.

        Parameters
        ----------
        X : array-like of shape (n_windows, n_timesteps, n_channels) or (n_windows, n_timesteps)
            Windows.
        y : array-like of shape (n_windows,)
            Class labels.

        Returns
        -------
        self : MiniRocketClassifier
        """
        X, y = validate_sequences(self, X, y, reset=True)
        check_classification_targets(y)
        rng = check_random_state(self.random_state)
        estimator = (LogisticRegression(C=0.01, max_iter=1000) if self.estimator is None
                     else clone(self.estimator))
        if "random_state" in estimator.get_params():
            estimator.set_params(random_state=int(rng.randint(np.iinfo(np.int32).max)))
        self.pipeline_ = make_pipeline(
            MiniRocketTransformer(self.n_kernels, self.max_dilations_per_kernel, self.n_jobs,
                                  random_state=int(rng.randint(np.iinfo(np.int32).max))),
            StandardScaler(),
            estimator,
        ).fit(X, y)
        self.classes_ = self.pipeline_.classes_
        return self

    def _checked(self, X):
        check_is_fitted(self)
        return validate_sequences(self, X, reset=False)

    def predict_proba(self, X):
        """Class probabilities of the estimator.

        Parameters
        ----------
        X : array-like of shape (n_windows, n_timesteps, n_channels) or (n_windows, n_timesteps)
            Windows.

        Returns
        -------
        proba : ndarray of shape (n_windows, n_classes)
        """
        X = self._checked(X)
        return self.pipeline_.predict_proba(X)

    def predict(self, X):
        """Predicted classes.

        Parameters
        ----------
        X : array-like of shape (n_windows, n_timesteps, n_channels) or (n_windows, n_timesteps)
            Windows.

        Returns
        -------
        y_pred : ndarray of shape (n_windows,)
        """
        X = self._checked(X)
        return self.pipeline_.predict(X)
