"""`BaseRateCalibrator`: streamed probabilities that mean what they say at the base rate."""

from numbers import Real

import numpy as np
from scipy.optimize import brentq
from scipy.special import expit, logit
from sklearn.base import BaseEstimator, TransformerMixin, _fit_context
from sklearn.isotonic import IsotonicRegression
from sklearn.linear_model import LogisticRegression
from sklearn.utils._param_validation import Interval, StrOptions
from sklearn.utils.validation import check_is_fitted, validate_data

from ..metrics import check_traces, onset_targets
from ..utils import FEATURE_NAMES_IN, Fitted

__all__ = ["BaseRateCalibrator", "trace_targets"]

# logit of probabilities clipped away from 0 and 1 (a float32 softmax reaches both)
_CLIP = 1e-7


def trace_targets(traces, *, horizon=1.0):
    """Pooled probabilities and per-tick targets of traces, outside movements.

    The target of a tick is "a camera movement begins within the next ``horizon``
    seconds" (:func:`skcam.metrics.onset_targets`); ticks while the camera moves are
    left out.

    Parameters
    ----------
    traces : iterable
        ``(times, proba, movements)`` per recording, see
        :func:`skcam.metrics.check_traces`.
    horizon : float, default=1.0
        Seconds ahead.

    Returns
    -------
    proba : ndarray of shape (n_ticks,)
    y : ndarray of int of shape (n_ticks,)

    Examples
    --------
    >>> from skcam.online import trace_targets
    >>> p, y = trace_targets([([0.0, 0.5, 1.0, 1.5], [0.1, 0.2, 0.9, 0.3], [[1.2, 1.8]])],
    ...                      horizon=0.5)
    >>> p.tolist(), y.tolist()
    ([0.1, 0.2, 0.9], [0, 0, 1])
    """
    probas, targets = [], []
    for times, proba, movements in check_traces(traces):
        y, valid = onset_targets(times, movements, horizon=horizon)
        probas.append(proba[valid])
        targets.append(y[valid])
    return np.concatenate(probas), np.concatenate(targets)


class BaseRateCalibrator(TransformerMixin, BaseEstimator):
    """Map a balanced-prior probability to the probability at the stream's base rate.

    The window members are trained on balanced subsets, so their probabilities assume
    about one positive per negative; on a stream a movement begins within the next
    second at a few percent of the ticks. Fitted on validation recordings' ticks
    (probability ``x``, target ``y``: "a movement begins within the horizon",
    :func:`trace_targets`):

    * ``"prior"``: the prior-shift correction, a shift of the log-odds,
      ``logit(p') = logit(p) + offset_``. For a calibrated balanced model
      ``offset_ = logit(base rate) - logit(train_prior)``
      (``theoretical_offset_``); the fitted one makes the mean calibrated probability
      equal the validation base rate, which also absorbs the difference between the
      window task the members learned and the per-tick event. Monotone: the ranking,
      hence the operating curve, is unchanged.
    * ``"sigmoid"``: Platt scaling on ``logit(p)`` (scikit-learn's
      :class:`~sklearn.linear_model.LogisticRegression`, unpenalised: its intercept
      makes the mean match too).
    * ``"isotonic"``: scikit-learn's :class:`~sklearn.isotonic.IsotonicRegression`
      (non-parametric, monotone; needs many validation movements).

    Parameters
    ----------
    method : {"prior", "sigmoid", "isotonic"}, default="prior"
        See above.
    train_prior : float, default=0.5
        Fraction of positives the model was trained with (for ``theoretical_offset_``).

    Attributes
    ----------
    base_rate_ : float
        Fraction of positive ticks in the fitting data.
    offset_ : float
        ``"prior"``: the fitted log-odds shift.
    theoretical_offset_ : float
        ``logit(base_rate_) - logit(train_prior)``.
    calibrator_ : LogisticRegression or IsotonicRegression or None
        The fitted scikit-learn calibrator (None for ``"prior"``).
    n_features_in_ : int
        1: one probability per tick.

    See Also
    --------
    sklearn.calibration.CalibratedClassifierCV : The same maps, for a classifier on
        ``(X, y)``; here they act on the streamed probability alone, so they compose
        with any runtime of :class:`StreamingPredictor`.

    Examples
    --------
    >>> import numpy as np
    >>> from skcam.online import BaseRateCalibrator
    >>> rng = np.random.default_rng(0)
    >>> y = (rng.random(20000) < 0.03).astype(int)              # base rate 3 %
    >>> p = np.clip(0.5 + 0.2 * (y - 0.5) + rng.normal(0, 0.15, y.size), 0, 1)  # balanced
    >>> cal = BaseRateCalibrator().fit(p, y)
    >>> round(float(p.mean()), 2), round(float(cal.transform(p).mean()), 2)
    (0.41, 0.03)
    """

    _parameter_constraints = {
        "method": [StrOptions({"prior", "sigmoid", "isotonic"})],
        "train_prior": [Interval(Real, 0, 1, closed="neither")],
    }

    _fitted_attributes = {
        "n_features_in_": Fitted("int", choices=(1,)),
        "feature_names_in_": FEATURE_NAMES_IN,
        "base_rate_": Fitted("float", positive=True,
                             check=lambda p, _: None if p < 1 else "below 1"),
        "theoretical_offset_": Fitted("float"),
        "offset_": Fitted("float"),
        "calibrator_": Fitted("estimator", none=True),
    }

    def __init__(self, method="prior", *, train_prior=0.5):
        self.method = method
        self.train_prior = train_prior

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        # like IsotonicRegression: one column of numbers, given as a 1-D array
        tags.input_tags.one_d_array = True
        tags.input_tags.two_d_array = False
        return tags

    def _probabilities(self, X, reset):
        X = np.asarray(X) if not hasattr(X, "dtype") else X
        if np.ndim(X) == 2 and np.shape(X)[1] == 1:
            X = np.asarray(X)[:, 0]
        if np.ndim(X) != 1:
            raise ValueError(f"{type(self).__name__} calibrates one probability per tick: X "
                             f"must be 1-D or one column; got shape {np.shape(X)}.")
        X = validate_data(self, X[:, None], reset=reset, dtype=np.float64)[:, 0]
        if np.any((X < 0) | (X > 1)):
            raise ValueError(f"{type(self).__name__} takes probabilities in [0, 1]; got values "
                             f"in [{X.min():g}, {X.max():g}].")
        return X

    @_fit_context(prefer_skip_nested_validation=True)
    def fit(self, X, y):
        """Fit on validation ticks.

        Parameters
        ----------
        X : array-like of shape (n_ticks,) or (n_ticks, 1)
            Streamed probabilities.
        y : array-like of shape (n_ticks,)
            Targets, 0 or 1 (both present).

        Returns
        -------
        self : BaseRateCalibrator
        """
        p = self._probabilities(X, reset=True)
        y = np.asarray(y)
        if y.shape != p.shape or not np.isin(y, (0, 1)).all() or np.unique(y).size != 2:
            raise ValueError("y must hold one 0/1 target per row of X, with both values "
                             "present.")
        self.base_rate_ = float(y.mean())
        self.theoretical_offset_ = float(logit(self.base_rate_) - logit(self.train_prior))
        z = logit(np.clip(p, _CLIP, 1 - _CLIP))
        self.offset_, self.calibrator_ = 0.0, None
        if self.method == "prior":
            # mean(expit(z + b)) increases from 0 to 1 with b: one root
            self.offset_ = float(brentq(lambda b: expit(z + b).mean() - self.base_rate_,
                                        -50.0, 50.0, xtol=1e-10))
        elif self.method == "sigmoid":
            self.calibrator_ = LogisticRegression(C=np.inf).fit(z[:, None], y)
        else:
            self.calibrator_ = IsotonicRegression(y_min=0.0, y_max=1.0,
                                                  out_of_bounds="clip").fit(p, y)
        return self

    def transform(self, X):
        """Calibrated probabilities.

        Parameters
        ----------
        X : array-like of shape (n_ticks,) or (n_ticks, 1)
            Streamed probabilities.

        Returns
        -------
        proba : ndarray of shape (n_ticks,)
        """
        check_is_fitted(self)
        p = self._probabilities(X, reset=False)
        z = logit(np.clip(p, _CLIP, 1 - _CLIP))
        if self.method == "prior":
            out = expit(z + self.offset_)
        elif self.method == "sigmoid":
            out = self.calibrator_.predict_proba(z[:, None])[:, 1]
        else:
            out = self.calibrator_.predict(p)
        return out

    def fit_traces(self, traces, *, horizon=1.0):
        """Fit on validation traces (:func:`trace_targets`).

        Parameters
        ----------
        traces : iterable
            ``(times, proba, movements)`` per validation recording.
        horizon : float, default=1.0
            Seconds ahead of the calibrated event.

        Returns
        -------
        self : BaseRateCalibrator
        """
        proba, y = trace_targets(traces, horizon=horizon)
        return self.fit(proba, y)
