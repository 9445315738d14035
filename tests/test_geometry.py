"""Tests for skcam.preprocessing.CameraGeometry: hand-computed values on a constructed input."""

import numpy as np
import pytest
from conftest import PIPELINE_ARTEFACTS, eight_raw_channels
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import FunctionTransformer
from sklearn.utils.estimator_checks import parametrize_with_checks

from skcam.datasets import raw_channel_names
from skcam.preprocessing import SUMMARIES, CameraGeometry, KinematicFilter

FS = 10.0


def _constructed():
    """One window, 5 steps at 10 Hz, raw channels of 3 arms (the third far away).

    psm1 rests at (3, 0, 10) cm; psm2 moves along x from -3 to +1 cm, 1 cm per step,
    at depth 10 cm. So the working point moves from x = 0 to 2 cm at 5 cm/s.
    """
    X = np.zeros((1, 5, 12))
    X[0, :, 0:3] = [0.03, 0.0, 0.10]
    X[0, :, 4] = -0.03 + 0.01 * np.arange(5)
    X[0, :, 6] = 0.10
    X[0, :, 8:11] = [0.5, 0.5, 0.5]  # psm3: must not enter the working point
    X[0, :, [3, 7, 11]] = 0.2  # grippers
    return X


def _by_name(geo, Xt):
    return dict(zip(geo.get_feature_names_out(), np.moveaxis(Xt[0], -1, 0), strict=True))


def test_hand_computed_channels():
    X = _constructed()
    geo = CameraGeometry(channel_names="raw", field_of_view=90.0, fs=FS).fit(X)  # tan(45°) = 1
    g = _by_name(geo, geo.transform(X))
    np.testing.assert_allclose(g["psm1_x"], X[0, :, 0])  # input kept first
    wp_x = np.array([0.0, 0.005, 0.01, 0.015, 0.02])
    np.testing.assert_allclose(g["wp_x"], wp_x)
    np.testing.assert_allclose(g["wp_z"], 0.10)
    np.testing.assert_allclose(g["wp_centre_distance"], wp_x)
    np.testing.assert_allclose(g["wp_view_x"], wp_x / 0.10)  # fraction of the view radius
    np.testing.assert_allclose(g["wp_view_radius"], wp_x / 0.10)
    np.testing.assert_allclose(g["psm1_view_radius"], 0.3)
    np.testing.assert_allclose(g["psm1_edge_distance"], 0.7)  # 1 - 0.3, circular view
    psm2_x = -0.03 + 0.01 * np.arange(5)
    np.testing.assert_allclose(g["psm2_centre_distance"], np.abs(psm2_x))
    np.testing.assert_allclose(g["psm2_edge_distance"], 1 - np.abs(psm2_x) / 0.1, atol=1e-12)
    np.testing.assert_allclose(g["tool_distance"], [0.06, 0.05, 0.04, 0.03, 0.02])
    np.testing.assert_allclose(g["tool_distance_rate"], -0.1)  # -1 cm per 0.1 s
    np.testing.assert_allclose(g["wp_speed"], 0.05)
    np.testing.assert_allclose(g["wp_centre_distance_rate"], 0.05)
    np.testing.assert_allclose(g["wp_view_radius_rate"], 0.5)
    # edge distance 0.7, 0.8, 0.9, 1.0, 0.9: central differences, one-sided at the ends
    np.testing.assert_allclose(g["psm2_edge_distance_rate"], [1.0, 1.0, 1.0, 0.0, -1.0],
                               atol=1e-9)
    np.testing.assert_allclose(g["psm1_edge_distance_rate"], 0.0)


def test_field_of_view_scales_the_view_quantities():
    X = _constructed()
    geo = CameraGeometry(channel_names="raw", field_of_view=60.0, fs=FS, keep_input=False)
    g = _by_name(geo, geo.fit_transform(X))
    tan_half = np.tan(np.deg2rad(30.0))
    np.testing.assert_allclose(g["psm1_view_radius"], 0.3 / tan_half)
    np.testing.assert_allclose(g["psm1_edge_distance"], 1 - 0.3 / tan_half)
    assert len(g) == 20  # geometry only


def test_rectangular_view_edge_is_the_nearer_image_border():
    X = _constructed()
    X[0, :, 1] = 0.05  # psm1 at (3, 5, 10) cm
    geo = CameraGeometry(channel_names="raw", field_of_view=(90.0, 60.0), keep_input=False)
    g = _by_name(geo, geo.fit_transform(X))
    u, v = 0.3 / 1.0, 0.5 / np.tan(np.deg2rad(30.0))  # v = 0.866: nearer the top edge
    np.testing.assert_allclose(g["psm1_edge_distance"], 1 - v)
    np.testing.assert_allclose(g["psm1_view_radius"], np.hypot(u, v))
    with pytest.raises(ValueError, match="field_of_view"):
        CameraGeometry(channel_names="raw", field_of_view=(90.0, 200.0)).fit(X)


def test_summaries_are_last_mean_min_max():
    X = _constructed()
    geo = CameraGeometry(output="summary", channel_names="raw", field_of_view=90.0, fs=FS)
    Xt = geo.fit_transform(X)
    assert Xt.shape == (1, 20 * len(SUMMARIES))
    row = dict(zip(geo.get_feature_names_out(), Xt[0], strict=True))
    assert row["tool_distance_last"] == pytest.approx(0.02)
    assert row["tool_distance_mean"] == pytest.approx(0.04)
    assert row["tool_distance_min"] == pytest.approx(0.02)
    assert row["tool_distance_max"] == pytest.approx(0.06)
    assert row["wp_centre_distance_last"] == pytest.approx(0.02)


def test_channels_are_found_by_name_not_position():
    X = _constructed()
    names = np.array(raw_channel_names(3), dtype=object)
    order = np.random.default_rng(0).permutation(12)
    ref = CameraGeometry(channel_names="raw", keep_input=False).fit_transform(X)
    shuffled = CameraGeometry(channel_names=list(names[order]), keep_input=False)
    np.testing.assert_allclose(shuffled.fit_transform(X[:, :, order]), ref)


def test_reads_kinematic_filter_output_by_its_names():
    X = np.repeat(_constructed(), 2, axis=0)
    X = np.concatenate([np.repeat(X[:, :1], 20, axis=1), X], axis=1)  # 25 steps
    kf = KinematicFilter(fs=FS, position_cutoff=4.0, velocity_cutoff=4.0).fit(X)
    Xf = kf.transform(X)
    geo = CameraGeometry(channel_names="filtered", fs=FS).fit(Xf)
    np.testing.assert_array_equal(geo.position_channels_, [[0, 1, 2], [7, 8, 9]])
    named = CameraGeometry(channel_names=list(kf.get_feature_names_out()), fs=FS).fit(Xf)
    np.testing.assert_allclose(named.transform(Xf), geo.transform(Xf))


def test_missing_position_channels_raise():
    X = np.zeros((2, 5, 6))
    kf_names = KinematicFilter(features=("velocity",)).fit(np.zeros((1, 20, 8)))
    with pytest.raises(ValueError, match=r"psm1_pos_x \(or psm1_x\).*absent"):
        CameraGeometry(channel_names=list(kf_names.get_feature_names_out())).fit(X)
    with pytest.raises(ValueError, match="4 channels per arm"):
        CameraGeometry(channel_names="raw").fit(np.zeros((2, 5, 7)))
    with pytest.raises(ValueError, match="has 3 names"):
        CameraGeometry(channel_names=["a", "b", "c"]).fit(X)
    with pytest.raises(ValueError, match="two different arm names"):
        CameraGeometry(channel_names="raw", working_arms=("psm1",)).fit(np.zeros((2, 5, 8)))


@parametrize_with_checks(
    [make_pipeline(FunctionTransformer(eight_raw_channels, validate=True),
                   CameraGeometry(output=output, channel_names="raw"))
     for output in ("summary", "channels")],
    expected_failed_checks=lambda e: PIPELINE_ARTEFACTS,
)
def test_sklearn_compatible(estimator, check):
    check(estimator)
