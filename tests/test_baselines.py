import numpy as np
import pytest
from sklearn.utils.estimator_checks import parametrize_with_checks

from skcam.baselines import (
    STATISTICS,
    MiniRocketClassifier,
    MiniRocketTransformer,
    TrackingRule,
    WindowFeatures,
)


def _tracking_expected_failures(estimator):
    reason = ("TrackingRule is a one-feature threshold rule: on the checks' 2-D blobs it "
              "reads only the last 'time step' (column), so it cannot reach the accuracy "
              "these checks demand of a general classifier.")
    return {"check_classifiers_train": reason}


@parametrize_with_checks([WindowFeatures(), TrackingRule(position_channels=[[0]])],
                         expected_failed_checks=lambda e: _tracking_expected_failures(e)
                         if isinstance(e, TrackingRule) else {})
def test_sklearn_compatible(estimator, check):
    check(estimator)


def test_window_features_compute_each_statistic():
    t = np.arange(20, dtype=float)
    X = np.stack([2.0 * t + 1.0, -np.ones(20)], axis=1)[None]  # a ramp and a constant
    feats = dict(zip(WindowFeatures().fit(X).get_feature_names_out(),
                     WindowFeatures().fit_transform(X)[0], strict=True))
    assert feats["x0_mean"] == pytest.approx(20.0)
    assert feats["x0_slope"] == pytest.approx(2.0)
    assert feats["x0_range"] == pytest.approx(38.0)
    assert feats["x0_last"] == pytest.approx(39.0)
    assert feats["x1_std"] == pytest.approx(0.0)
    assert feats["x1_mean_abs"] == pytest.approx(1.0)
    assert feats["x0_tail_mean_abs"] == pytest.approx(np.mean(2.0 * t[-5:] + 1.0))
    assert len(feats) == 2 * len(STATISTICS)


def test_tracking_rule_learns_the_radius_that_separates_the_classes():
    rng = np.random.default_rng(0)
    n, t = 400, 10
    X = np.zeros((n, t, 14))
    y = rng.integers(0, 2, n)
    radius = np.where(y == 1, rng.uniform(0.02, 0.04, n), rng.uniform(0.0, 0.015, n))
    angle = rng.uniform(0, 2 * np.pi, n)
    for arm in (0, 7):  # both tool tips at the same point: the working point is there
        X[:, -1, arm] = radius * np.cos(angle)
        X[:, -1, arm + 1] = radius * np.sin(angle)
    rule = TrackingRule().fit(X, y)
    assert 0.015 <= rule.threshold_ <= 0.02
    assert rule.score(X, y) == 1.0
    proba = rule.predict_proba(X)
    np.testing.assert_allclose(proba.sum(axis=1), 1.0)
    assert np.all((proba[:, 1] > 0.5) == (rule.predict(X) == 1))


def test_tracking_rule_finds_the_tool_tips_by_name_wherever_they_are():
    rng = np.random.default_rng(1)
    raw = rng.normal(0, 0.02, (300, 6, 12))  # raw histories of 3 arms
    wp = (raw[:, -1, [0, 1]] + raw[:, -1, [4, 5]]) / 2
    y = (np.hypot(*wp.T) > 0.02).astype(int)
    by_name = TrackingRule(channel_names="raw").fit(raw, y)
    explicit = TrackingRule(position_channels=[[0, 1], [4, 5]]).fit(raw, y)
    assert by_name.position_channels_.tolist() == [[0, 1], [4, 5]]
    assert by_name.threshold_ == explicit.threshold_
    # The same channels in another order, with their names: the same rule.
    from skcam.datasets import raw_channel_names

    order = rng.permutation(12)
    names = list(np.asarray(raw_channel_names(3))[order])
    shuffled = TrackingRule(channel_names=names).fit(raw[:, :, order], y)
    assert shuffled.threshold_ == by_name.threshold_
    np.testing.assert_array_equal(shuffled.predict(raw[:, :, order]), by_name.predict(raw))
    # Other working arms: psm3 and psm1.
    other = TrackingRule(channel_names="raw", working_arms=("psm3", "psm1")).fit(raw, y)
    assert other.position_channels_.tolist() == [[8, 9], [0, 1]]


def test_tracking_rule_bad_input():
    X = np.zeros((10, 5, 3))
    with pytest.raises(ValueError, match="TrackingRule: channel_names='filtered' expects"):
        TrackingRule().fit(X, np.tile([0, 1], 5))
    names = ["psm1_x", "psm1_y", "psm1_z", "psm2_gripper"]
    with pytest.raises(ValueError, match=r"psm2_pos_x \(or psm2_x\)"):
        TrackingRule(channel_names=names).fit(np.zeros((10, 5, 4)), np.tile([0, 1], 5))
    with pytest.raises(ValueError, match="outside the 3 channels"):
        TrackingRule(position_channels=[[0, 3]]).fit(X, np.tile([0, 1], 5))
    with pytest.raises(ValueError, match="binary rule"):
        TrackingRule(position_channels=[[0]]).fit(X, np.arange(10) % 3)


# --- MiniRocket (aeon, the `baselines` extra, installed by `dev`) ---------------------------

ROCKET = dict(n_kernels=84, random_state=0)  # aeon's minimum: fast checks


@parametrize_with_checks([MiniRocketTransformer(**ROCKET), MiniRocketClassifier(**ROCKET)])
def test_minirocket_sklearn_compatible(estimator, check):
    check(estimator)


def test_minirocket_reads_skcam_layout_as_aeon_does_in_its_own():
    from aeon.transformations.collection.convolution_based import MiniRocket

    rng = np.random.default_rng(0)
    X = rng.normal(size=(12, 30, 3)).cumsum(axis=1)
    ours = MiniRocketTransformer(n_kernels=84, random_state=0).fit(X)
    seed = ours.transformer_.random_state
    theirs = MiniRocket(n_kernels=84, random_state=seed).fit(X.transpose(0, 2, 1))
    np.testing.assert_allclose(ours.transform(X), theirs.transform(X.transpose(0, 2, 1)))
    assert ours.get_feature_names_out()[0] == "minirockettransformer0"
    with pytest.raises(ValueError, match="swapped"):
        ours.transform(X.transpose(0, 2, 1))


def test_minirocket_pads_windows_shorter_than_its_kernel():
    X = np.random.default_rng(0).normal(size=(8, 5, 2))
    mr = MiniRocketTransformer(n_kernels=84, random_state=0).fit(X)
    padded = np.concatenate([np.repeat(X[:, :1], 4, axis=1), X], axis=1)
    np.testing.assert_allclose(mr.transform(X),
                               mr.transformer_.transform(padded.transpose(0, 2, 1)))


def test_minirocket_classifier_learns_a_shape_the_mean_does_not_show():
    # class 1: a burst of oscillation in channel 0, about zero-mean
    rng = np.random.default_rng(0)
    n, T = 120, 50
    X = rng.normal(scale=0.3, size=(n, T, 2))
    y = np.tile([0, 1], n // 2)
    X[y == 1, 20:40, 0] += np.sin(np.linspace(0, 6 * np.pi, 20))
    clf = MiniRocketClassifier(n_kernels=168, random_state=0).fit(X[:80], y[:80])
    assert clf.score(X[80:], y[80:]) > 0.9  # chance is 0.5; 40 test windows
    proba = clf.predict_proba(X[80:])
    np.testing.assert_allclose(proba.sum(axis=1), 1.0)
    np.testing.assert_array_equal(clf.classes_[proba.argmax(axis=1)], clf.predict(X[80:]))
