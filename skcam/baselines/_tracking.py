"""The reactive "tracking" rule of autonomous camera systems, as a classifier."""

from numbers import Integral

import numpy as np
from sklearn.base import BaseEstimator, ClassifierMixin, _fit_context
from sklearn.utils._param_validation import StrOptions
from sklearn.utils.multiclass import check_classification_targets
from sklearn.utils.validation import check_is_fitted

from ..preprocessing import CameraGeometry
from ..utils import SEQUENCE_INPUT, Fitted, validate_sequences


def _channel_indices(channels, state):
    if channels.size and channels.max() < state.get("n_channels_in_", 0):
        return None
    return "indices of input channels (below n_channels_in_)"


class TrackingRule(ClassifierMixin, BaseEstimator):
    """Predict a camera movement when the working point leaves a central region of the view.

    Autonomous camera systems for laparoscopy and the da Vinci (e.g. instrument
    tracking that keeps the tools' midpoint centred) move the camera *reactively*:
    when the working point — the mean of the tool tips, in the camera frame — is
    farther than a radius from the view centre. This classifier is that rule: it
    reads the tool-tip positions at the window's last sample, computes the working
    point's distance from the view centre (the camera-frame origin) and predicts
    "before camera movement" when it exceeds ``threshold_``, the radius that maximises
    balanced accuracy on the training windows.

    Use it on unscaled windows (after :class:`~skcam.preprocessing.KinematicFilter`
    and :class:`~skcam.preprocessing.Windower`, without ``ZScore``), so distances are
    in metres. The distance is :class:`~skcam.preprocessing.CameraGeometry`'s
    ``wp_centre_distance`` at the last sample, and the channels are found by name the
    way ``CameraGeometry`` finds them (it resolves them, once, in ``fit``).

    Parameters
    ----------
    channel_names : {"filtered", "raw"} or list of str, default="filtered"
        Names of the input channels: ``"filtered"``, the default output of
        :class:`~skcam.preprocessing.KinematicFilter` (``psm{i}_pos_x, ...``, 7 per
        arm); ``"raw"``, the labeller's histories (``psm{i}_x, _y, _z, _gripper``); or
        one name per channel, e.g. ``KinematicFilter(...).get_feature_names_out()``.
        The x and y channels of each working arm are found among them.
    working_arms : tuple of 2 str, default=("psm1", "psm2")
        Name prefixes of the two working instruments.
    position_channels : list of list of int or None, default=None
        Explicit channel indices of each tool tip's coordinates (overrides
        ``channel_names`` and ``working_arms``), e.g. ``[[0, 1], [7, 8]]``; None finds
        them by name.

    Attributes
    ----------
    position_channels_ : ndarray of shape (n_tips, n_coordinates), dtype int
        Indices of the coordinates of each tool tip that the rule reads.
    threshold_ : float
        Fitted radius.
    scale_ : float
        Standard deviation of the training distances, the width of the logistic
        ``predict_proba``.
    classes_ : ndarray of shape (2,)

    See Also
    --------
    WindowFeatures : Summary features for learned classical baselines.
    skcam.preprocessing.CameraGeometry : The camera-frame geometry, ``wp_centre_distance``
        among it.

    Examples
    --------
    >>> import numpy as np
    >>> from skcam.baselines import TrackingRule
    >>> rng = np.random.default_rng(0)
    >>> X = rng.normal(0, 0.01, (200, 5, 1))
    >>> y = (np.abs(X[:, -1, 0]) > 0.012).astype(int)
    >>> rule = TrackingRule(position_channels=[[0]]).fit(X, y)
    >>> float(rule.score(X, y)) > 0.95
    True

    By name, on raw histories of three arms (``psm1_x, psm1_y, psm1_z, psm1_gripper,
    psm2_x, ...``):

    >>> X = rng.normal(0, 0.01, (200, 5, 12))
    >>> rule = TrackingRule(channel_names="raw").fit(X, rng.integers(0, 2, 200))
    >>> rule.position_channels_.tolist()
    [[0, 1], [4, 5]]
    """

    _parameter_constraints = {
        "channel_names": [StrOptions({"raw", "filtered"}), list, tuple, np.ndarray],
        "working_arms": [tuple, list],
        "position_channels": [list, None],
    }

    _fitted_attributes = {
        **SEQUENCE_INPUT,
        "classes_": Fitted("labels", shape=(2,)),
        "position_channels_": Fitted("array", dtype="iu", shape=(None, None), minimum=0,
                                     check=_channel_indices),
        "threshold_": Fitted("float"),
        "scale_": Fitted("float", positive=True),
    }

    def __init__(self, channel_names="filtered", working_arms=("psm1", "psm2"),
                 position_channels=None):
        self.channel_names = channel_names
        self.working_arms = working_arms
        self.position_channels = position_channels

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.input_tags.three_d_array = True
        tags.classifier_tags.multi_class = False
        return tags

    def _find_tips(self, X):
        """The tool tips' coordinate channels: given, or found by name (x, y per arm)."""
        n_channels = X.shape[2]
        if self.position_channels is None:
            geometry = CameraGeometry(channel_names=self.channel_names,
                                      working_arms=self.working_arms)
            try:
                geometry.fit(X[:1])
            except ValueError as exc:
                raise ValueError(f"TrackingRule: {exc}") from exc
            return geometry.position_channels_[:, :2]
        tips = self.position_channels
        if not tips or not all(isinstance(t, list | tuple) and len(t) > 0 for t in tips):
            raise ValueError(
                f"position_channels must be None or a non-empty list of lists of channel "
                f"indices; got {tips!r}."
            )
        flat = [c for tip in tips for c in tip]
        if any(not isinstance(c, Integral) or c < 0 or c >= n_channels for c in flat):
            raise ValueError(
                f"position_channels {tips} name channels outside the {n_channels} channels "
                "of X."
            )
        if len({len(t) for t in tips}) != 1:
            raise ValueError("Every tool tip in position_channels needs the same coordinates.")
        return np.asarray(tips, dtype=int)

    def _distance(self, X):
        last = X[:, -1, :].astype(np.float64)
        working_point = last[:, self.position_channels_].mean(axis=1)
        return np.linalg.norm(working_point, axis=1)

    @_fit_context(prefer_skip_nested_validation=True)
    def fit(self, X, y):
        """Choose the radius that maximises balanced accuracy on ``X, y``.

        Parameters
        ----------
        X : array-like of shape (n_windows, n_timesteps, n_channels) or (n_windows, n_timesteps)
            Unscaled windows.
        y : array-like of shape (n_windows,)
            Binary labels; the larger label is "before camera movement".

        Returns
        -------
        self : TrackingRule
        """
        X, y = validate_sequences(self, X, y, reset=True)
        check_classification_targets(y)
        self.classes_, y_enc = np.unique(y, return_inverse=True)
        if self.classes_.size != 2:
            raise ValueError(
                "Only binary classification is supported: TrackingRule is a binary rule; "
                f"y has {self.classes_.size} class(es): {self.classes_.tolist()}."
            )
        self.position_channels_ = self._find_tips(X)
        d = self._distance(X)
        order = np.argsort(d, kind="stable")
        d_sorted, y_sorted = d[order], y_enc[order]
        # Predicting 1 for the windows from sorted position k on: TN = negatives before
        # k, TP = positives from k on; pick the k of highest balanced accuracy.
        n_pos, n_neg = y_sorted.sum(), y_sorted.size - y_sorted.sum()
        tn = np.concatenate([[0], np.cumsum(1 - y_sorted)])
        tp = n_pos - np.concatenate([[0], np.cumsum(y_sorted)])
        k = int(np.argmax(0.5 * (tn / n_neg + tp / n_pos)))
        padded = np.concatenate([[d_sorted[0] - 1.0], d_sorted, [d_sorted[-1] + 1.0]])
        self.threshold_ = float((padded[k] + padded[k + 1]) / 2)
        self.scale_ = float(d.std()) or 1.0
        return self

    def decision_function(self, X):
        """Signed distance beyond the radius, in units of the training spread.

        Parameters
        ----------
        X : array-like of shape (n_windows, n_timesteps, n_channels)

        Returns
        -------
        score : ndarray of shape (n_windows,)
        """
        check_is_fitted(self)
        X = validate_sequences(self, X, reset=False)
        return (self._distance(X) - self.threshold_) / self.scale_

    def predict_proba(self, X):
        """Logistic of :meth:`decision_function`: 0.5 at the radius.

        Parameters
        ----------
        X : array-like of shape (n_windows, n_timesteps, n_channels)

        Returns
        -------
        proba : ndarray of shape (n_windows, 2)
        """
        p = 1.0 / (1.0 + np.exp(-self.decision_function(X)))
        return np.stack([1 - p, p], axis=1)

    def predict(self, X):
        """Class labels: the positive class beyond the radius.

        Parameters
        ----------
        X : array-like of shape (n_windows, n_timesteps, n_channels)

        Returns
        -------
        y_pred : ndarray of shape (n_windows,)
        """
        positive = self.decision_function(X) > 0
        return self.classes_[positive.astype(int)]
