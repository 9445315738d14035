"""Tests for skcam.preprocessing.DwellFeatures: hand-computed values on a constructed window."""

import numpy as np
import pytest
from conftest import PIPELINE_ARTEFACTS, eight_raw_channels
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import FunctionTransformer
from sklearn.utils.estimator_checks import parametrize_with_checks

from skcam.datasets import raw_channel_names
from skcam.preprocessing import DwellFeatures, KinematicFilter

FS = 10.0
TAU = 1.0 / (FS * np.log(2.0))  # leak a = 1 - exp(-1 / (fs T)) = 1/2: sums by hand
# Image radius d of the working point (90 x 90-degree view: u = x / z) at the 5 steps.
D = np.array([0.1, 0.3, 0.5, 0.5, 0.3])


def _window(d=D, spread=0.02, opposite=False):
    """Raw channels of 2 arms: tips at (d z, +-spread, z), z = 0.1 m, grippers 0."""
    z = 0.1
    X = np.zeros((1, d.size, 8))
    x = d * z
    X[0, :, 0], X[0, :, 1], X[0, :, 2] = x, spread, z
    X[0, :, 4], X[0, :, 5], X[0, :, 6] = (2 * x[0] - x) if opposite else x, -spread, z
    return X


def _features(X, **params):
    params = {"channel_names": "raw", "field_of_view": (90.0, 90.0), "fs": FS, "dead_zones": (0.2,),
              "margins": (0.6,), "time_constants": (TAU,), "travel": (0.2, 1.0), **params}
    dwell = DwellFeatures(**params).fit(X)
    return dict(zip(dwell.get_feature_names_out(), dwell.transform(X)[0], strict=True))


def test_offcentre_integral_and_time_match_the_hand_computed_dwell():
    row = _features(_window())
    tau = f"{TAU:g}"
    # drive ((d - 0.2)+ / 0.2)^2 = [0, .25, 2.25, 2.25, .25]; y0 = x0, y = y/2 + x/2:
    # 0, .125, 1.1875, 1.71875, 0.984375
    assert row[f"offcentre_r0.2_tau{tau}"] == pytest.approx(np.log(1e-3 + 0.984375))
    assert row["offcentre_r0.2_time"] == pytest.approx(4 / FS)  # outside for the last 4 steps


def test_edge_integral_and_time_match_the_hand_computed_dwell():
    row = _features(_window())
    tau = f"{TAU:g}"
    # edge distance 1 - max(|u|, |v|), v = 0.2: [.8, .7, .5, .5, .7]; margin 0.6:
    # drive [0, 0, 1/36, 1/36, 0] -> y = 0, 0, 1/72, 3/144, 3/288
    assert row[f"edge_m0.6_tau{tau}"] == pytest.approx(np.log(1e-3 + 3 / 288))
    assert row["edge_m0.6_time"] == 0.0  # back beyond the margin at the last step


def test_travel_straightness_and_tip_cosine_match_the_hand_computed_path():
    row = _features(_window())
    # wp x = [.01, .03, .05, .05, .03] m. Last 0.2 s (2 steps): net .02, path .02.
    assert row["wp_travel_0.2s"] == pytest.approx(np.log(1e-4 + 0.02))
    assert row["wp_straightness_0.2s"] == pytest.approx(1.0)
    # 1 s is longer than the window: its 4 steps, net .02, path .06
    assert row["wp_travel_1s"] == pytest.approx(np.log(1e-4 + 0.02))
    assert row["wp_straightness_1s"] == pytest.approx(1 / 3)
    assert row["tips_cosine"] == pytest.approx(1.0)  # both tips moved +x
    opposite = _features(_window(opposite=True))
    assert opposite["tips_cosine"] == pytest.approx(-1.0)
    assert opposite["wp_travel_1s"] == pytest.approx(np.log(1e-4))  # the midpoint stayed


def test_a_centred_view_has_no_dwell():
    row = _features(_window(d=np.full(5, 0.1)))
    assert row[f"offcentre_r0.2_tau{TAU:g}"] == pytest.approx(np.log(1e-3))
    assert row["offcentre_r0.2_time"] == 0.0


def test_one_column_per_grid_point_with_names():
    X = _window()
    dwell = DwellFeatures(channel_names="raw", dead_zones=(0.1, 0.2, 0.3), margins=(0.15, 0.3),
                          time_constants=(1.0, 3.0), travel=(0.5, 1.0, 2.0)).fit(X)
    names = list(dwell.get_feature_names_out())
    assert len(names) == 3 * 3 + 2 * 3 + 3 * 2 + 1 == dwell.transform(X).shape[1]
    assert names[:3] == ["offcentre_r0.1_tau1", "offcentre_r0.1_tau3", "offcentre_r0.1_time"]
    assert names[-1] == "tips_cosine"


def test_channels_are_found_by_name():
    rng = np.random.default_rng(0)
    X = _window() + rng.normal(0, 1e-3, (1, 5, 8))
    ref = _features(X)
    order = np.array([4, 5, 6, 7, 0, 1, 2, 3])
    names = np.asarray(raw_channel_names(2))
    # arms swapped on the channel axis, named accordingly: same features
    assert _features(X[:, :, order], channel_names=list(names[order])) == pytest.approx(ref)
    # KinematicFilter's output (7 channels per arm, positions first) is found by name too
    Xf = KinematicFilter(fs=50.0).fit_transform(np.repeat(X, 20, axis=1))
    filtered = DwellFeatures(channel_names="filtered", dead_zones=(0.2,)).fit_transform(Xf)
    raw = DwellFeatures(channel_names="raw", dead_zones=(0.2,)).fit_transform(
        np.repeat(X, 20, axis=1))
    assert filtered.shape == raw.shape


@pytest.mark.parametrize("param, value, match", [
    ("dead_zones", (), "dead_zones must be distinct positive"),
    ("dead_zones", (0.2, -0.1), "dead_zones must be distinct positive"),
    ("margins", (1.5,), "at most 1"),
    ("time_constants", (1.0, 1.0), "time_constants must be distinct"),
    ("travel", (0.0,), "travel must be distinct positive"),
    ("channel_names", "cooked", "channel_names must be"),
])
def test_bad_parameters_raise_a_named_error(param, value, match):
    with pytest.raises(ValueError, match=match):
        DwellFeatures(**{"channel_names": "raw", param: value}).fit(_window())


def test_missing_position_channels_raise():
    with pytest.raises(ValueError, match="camera-frame positions"):
        DwellFeatures(channel_names=[f"c{i}" for i in range(8)]).fit(_window())


@parametrize_with_checks(
    [make_pipeline(FunctionTransformer(eight_raw_channels, validate=True),
                   DwellFeatures(channel_names="raw"))],
    expected_failed_checks=lambda e: PIPELINE_ARTEFACTS,
)
def test_sklearn_compatible(estimator, check):
    check(estimator)



def test_restored_state_must_be_what_the_parameters_derive():
    # a model file may hold any attributes: the loader checks them with the declaration
    from skcam.utils import check_fitted_state

    dwell = DwellFeatures(channel_names="raw", fs=FS).fit(_window())
    assert check_fitted_state(dwell)
    dwell.grids_ = {**dwell.grids_, "dead_zones": (5.0,)}
    with pytest.raises(ValueError, match=r"DwellFeatures.grids_ must be what the parameters"):
        check_fitted_state(dwell)
    geometry = DwellFeatures(channel_names="raw", fs=FS).fit(_window()).geometry_
    geometry.position_channels_ = np.array([[0, 1, 2], [4, 5, 99]])  # 8 channels
    with pytest.raises(ValueError, match=r"position_channels_ must be channel indices below"):
        check_fitted_state(geometry)
    geometry.position_channels_ = np.array([[0, 1, 2], [4, 5, 6]])
    geometry.view_scale_ = geometry.view_scale_ * 2
    with pytest.raises(ValueError, match=r"view_scale_ must be what the parameters derive"):
        check_fitted_state(geometry)
