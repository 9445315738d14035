"""Tests for the layout guard: skcam's (n, time, channels) vs aeon's (n, channels, time)."""

import numpy as np
import pytest
from sklearn.linear_model import LogisticRegression
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import FunctionTransformer

from skcam.baselines import TrackingRule
from skcam.ensemble import BalancedEnsembleClassifier
from skcam.nn import LSTMClassifier
from skcam.preprocessing import KinematicFilter, Windower, ZScore
from skcam.utils import check_layout, from_aeon, to_aeon


def _kinematic_windows(n=40, T=100, n_arms=3, seed=0):
    """Smooth random-walk positions and grippers at 50 Hz: (n, T, 4 * n_arms)."""
    rng = np.random.default_rng(seed)
    steps = rng.normal(scale=1e-3, size=(n, T, 4 * n_arms))
    X = steps.cumsum(axis=1) + rng.normal(scale=0.05, size=(n, 1, 4 * n_arms))
    y = (X[:, -1, 0] > np.median(X[:, -1, 0])).astype(int)
    return X, y


@pytest.mark.parametrize("make", [
    lambda: KinematicFilter(), lambda: Windower(duration=1.0), lambda: ZScore(),
    lambda: LSTMClassifier(hidden_sizes=(2,), max_epochs=1, n_threads=1),
    lambda: TrackingRule(),
], ids=["KinematicFilter", "Windower", "ZScore", "LSTMClassifier", "TrackingRule"])
def test_fit_refuses_aeon_layout(make):
    X, y = _kinematic_windows()
    with pytest.raises(ValueError, match=r"looks like aeon's layout.*axis 2 \(100 entries\)"):
        make().fit(to_aeon(X), y)


def test_kinematic_filter_does_not_read_100_channels_as_25_arms():
    # the example: (252, 12, 100) from an aeon user
    X, _ = _kinematic_windows(n=252)
    with pytest.raises(ValueError, match="from_aeon"):
        KinematicFilter().fit(X.transpose(0, 2, 1))
    assert KinematicFilter().fit(X).n_arms_ == 3


@pytest.mark.parametrize("make", [
    lambda: KinematicFilter(), lambda: ZScore(),
    lambda: LSTMClassifier(hidden_sizes=(2,), max_epochs=1, n_threads=1),
], ids=["KinematicFilter", "ZScore", "LSTMClassifier"])
def test_transform_refuses_swapped_axes(make):
    X, y = _kinematic_windows()
    est = make().fit(X, y)
    method = est.transform if hasattr(est, "transform") else est.predict
    with pytest.raises(ValueError, match=r"fitted on 100 time steps \(axis 1\) and 12 channels"):
        method(X.transpose(0, 2, 1))


def test_ensemble_of_3d_members_refuses_swapped_axes():
    X, y = _kinematic_windows()
    flat = make_pipeline(FunctionTransformer(lambda Z: Z.reshape(len(Z), -1)),
                         LogisticRegression())
    ens = BalancedEnsembleClassifier(flat, n_estimators=2, random_state=0).fit(X, y)
    assert (ens.n_features_in_, ens.n_channels_in_) == (100, 12)
    with pytest.raises(ValueError, match="swapped"):
        ens.predict_proba(X.transpose(0, 2, 1))
    with pytest.raises(ValueError, match="aeon's layout"):
        BalancedEnsembleClassifier(flat, n_estimators=2).fit(X.transpose(0, 2, 1), y)


def test_white_noise_is_never_called_transposed():
    # sklearn's checks and many tests fit on white noise: both axes rough, no verdict
    rng = np.random.default_rng(0)
    check_layout(ZScore(), rng.normal(size=(30, 5, 40)), reset=True)
    check_layout(ZScore(), rng.normal(size=(30, 40, 5)), reset=True)


def test_short_windows_with_many_channels_are_accepted():
    # 0.1 s of 21 filtered channels: fewer time steps than channels, still skcam's layout
    X, _ = _kinematic_windows(T=60, n_arms=3)
    Xf = KinematicFilter().fit_transform(X)[:, -5:]
    assert ZScore().fit_transform(Xf).shape == (40, 5, 21)


def test_to_aeon_from_aeon_round_trip():
    X, _ = _kinematic_windows(n=3, T=7, n_arms=1)
    A = to_aeon(X)
    assert A.shape == (3, 4, 7)
    np.testing.assert_array_equal(A[1, 2], X[1, :, 2])
    np.testing.assert_array_equal(from_aeon(A), X)
    assert to_aeon(X[:, :, 0]).shape == (3, 1, 7)  # 2-D: one channel (skcam)
    assert from_aeon(A[:, 0]).shape == (3, 7, 1)  # 2-D: univariate (aeon)
    with pytest.raises(ValueError, match="shape"):
        to_aeon(np.zeros(3))
