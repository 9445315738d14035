"""Tests of skcam.preprocessing: KinematicFilter, Windower, ZScore."""

import re
import warnings
from functools import partial

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose, assert_array_equal
from scipy import signal
from sklearn.base import clone
from sklearn.exceptions import SkipTestWarning
from sklearn.linear_model import LogisticRegression
from sklearn.model_selection import GridSearchCV, StratifiedKFold
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import FunctionTransformer, StandardScaler
from sklearn.utils.estimator_checks import (
    check_param_validation,
    estimator_checks_generator,
    parametrize_with_checks,
)

from skcam.preprocessing import FEATURES, KinematicFilter, Windower, ZScore

FS = 50.0

# --------------------------------------------------------------------------------------
# scikit-learn compatibility
# --------------------------------------------------------------------------------------

# sklearn's checks feed 2-D arrays, i.e. one channel per window under the 2-D convention,
# with as few as 1-5 time steps. One channel needs channel_layout="position"; so few
# samples need padlen=0 in zero-phase mode (scipy's default padding needs 10 samples).
CHECKED_ESTIMATORS = [
    KinematicFilter(channel_layout="position", features=("position", "velocity"), padlen=0),
    KinematicFilter(channel_layout="position", features=("position", "velocity"),
                    mode="causal"),
    KinematicFilter(channel_layout="position", features=("position",), padlen=0),
    Windower(duration=None),
    Windower(duration=1.0, fs=1.0),
    ZScore(),
]


def _expected_failed_checks(estimator):
    if isinstance(estimator, KinematicFilter) and "velocity" in estimator.features:
        return {
            "check_fit2d_1feature": (
                "Under the 2-D convention one feature is a window of a single time step, "
                "which has no derivative: fit raises a ValueError saying velocity 'needs at "
                "least 2 time steps per window', not the 'n_features = 1' the check matches."
            )
        }
    return {}


@parametrize_with_checks(CHECKED_ESTIMATORS, expected_failed_checks=_expected_failed_checks,
                         xfail_strict=True)
def test_sklearn_compatible(estimator, check):
    check(estimator)


def _check_name(check):
    while isinstance(check, partial):
        check = check.func
    return check.__name__


@pytest.mark.parametrize("estimator", CHECKED_ESTIMATORS, ids=repr)
def test_sklearn_checks_really_run(estimator):
    # sklearn silently yields only the clone check for estimators whose tags refuse
    # 2-D input; make sure the full transformer suite is generated.
    with warnings.catch_warnings():
        warnings.simplefilter("error", SkipTestWarning)
        names = [_check_name(check) for _, check in estimator_checks_generator(estimator)]
    assert len(names) >= 40
    assert {"check_transformer_general", "check_transformer_preserve_dtypes",
            "check_estimators_nan_inf", "check_fit2d_1sample", "check_n_features_in",
            "check_methods_subset_invariance", "check_fit_idempotent"} <= set(names)


def test_sklearn_checks_count_detects_skipping():
    # The guard above can fail: the same estimator declaring "no 2-D input" gets 1 check.
    class ThreeDOnly(ZScore):
        def __sklearn_tags__(self):
            tags = super().__sklearn_tags__()
            tags.input_tags.two_d_array = False
            return tags

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SkipTestWarning)
        assert len(list(estimator_checks_generator(ThreeDOnly()))) == 1


@pytest.mark.parametrize("estimator", CHECKED_ESTIMATORS[::2] + [KinematicFilter()], ids=repr)
def test_param_validation(estimator):
    # Not part of parametrize_with_checks in sklearn 1.9: run it explicitly.
    check_param_validation(type(estimator).__name__, estimator)


@pytest.mark.parametrize("estimator", [KinematicFilter(), Windower(), ZScore()], ids=repr)
def test_tags_declare_3d_input_and_dtypes(estimator):
    tags = estimator.__sklearn_tags__()
    assert tags.input_tags.three_d_array and tags.input_tags.two_d_array
    assert not tags.input_tags.allow_nan
    assert set(tags.transformer_tags.preserves_dtype) == {"float64", "float32"}
    # 3-D output cannot be a DataFrame, so set_output is not offered.
    assert not hasattr(estimator, "set_output")


# --------------------------------------------------------------------------------------
# KinematicFilter
# --------------------------------------------------------------------------------------


def _random_walk(n_windows=4, n_timesteps=200, n_arms=3, seed=0, dtype=np.float64):
    rng = np.random.default_rng(seed)
    X = rng.normal(scale=1e-3, size=(n_windows, n_timesteps, 4 * n_arms)).cumsum(axis=1)
    return X.astype(dtype)


def _digital_butter_power(f, cutoff, order, fs):
    """|H(f)|^2 of a digital Butterworth low-pass designed by the bilinear transform.

    The analog response 1 / (1 + (f/fc)^(2n)) holds at the pre-warped frequency
    tan(pi f / fs) / tan(pi fc / fs).
    """
    ratio = np.tan(np.pi * f / fs) / np.tan(np.pi * cutoff / fs)
    return 1.0 / (1.0 + ratio ** (2 * order))


@pytest.mark.parametrize("mode", ["zero-phase", "causal"])
def test_position_filter_attenuation_matches_butterworth_response(mode):
    cutoff, order = 5.0, 2
    t = np.arange(int(40 * FS)) / FS
    slow, fast = 0.01, 0.002  # amplitudes in metres of the 1 Hz and 20 Hz components
    x = slow * np.sin(2 * np.pi * 1.0 * t) + fast * np.sin(2 * np.pi * 20.0 * t)
    kf = KinematicFilter(fs=FS, features=("position",), mode=mode, position_cutoff=cutoff,
                         order=order, channel_layout="position")
    out = kf.fit_transform(x[np.newaxis, :, np.newaxis])[0, :, 0]

    # Steady state, away from both window ends: 20 s, a whole number of periods.
    middle = slice(int(10 * FS), int(30 * FS))
    tm = t[middle]
    design = np.column_stack([np.sin(2 * np.pi * 1.0 * tm), np.cos(2 * np.pi * 1.0 * tm),
                              np.sin(2 * np.pi * 20.0 * tm), np.cos(2 * np.pi * 20.0 * tm),
                              np.ones_like(tm)])
    coef, *_ = np.linalg.lstsq(design, out[middle], rcond=None)
    gain_slow = np.hypot(coef[0], coef[1]) / slow
    gain_fast = np.hypot(coef[2], coef[3]) / fast

    power = {f: _digital_butter_power(f, cutoff, order, FS) for f in (1.0, 20.0)}
    # Cross-check the closed form against scipy's frequency response of the designed filter.
    _, h = signal.sosfreqz(kf.position_sos_, worN=[1.0, 20.0], fs=FS)
    assert_allclose(np.abs(h) ** 2, [power[1.0], power[20.0]], rtol=1e-9)

    # sosfiltfilt applies the filter twice: |H|^2; sosfilt once: |H|.
    expected = {f: p if mode == "zero-phase" else np.sqrt(p) for f, p in power.items()}
    assert gain_slow > 0.99
    assert_allclose(gain_slow, expected[1.0], rtol=1e-3)
    assert_allclose(gain_fast, expected[20.0], rtol=2e-2)
    # The analog formula bounds the digital attenuation above the cut-off (the bilinear
    # transform warps 20 Hz towards the Nyquist zero), squared for filtfilt.
    analog = 1.0 / (1.0 + (20.0 / cutoff) ** (2 * order))
    assert gain_fast < (analog if mode == "zero-phase" else np.sqrt(analog))
    if mode == "zero-phase":  # no phase shift: the sine stays a sine
        assert abs(coef[1]) < 1e-4 * slow
    else:  # the causal filter lags
        assert coef[1] < -1e-3 * slow


@pytest.mark.parametrize("mode", ["zero-phase", "causal"])
def test_filter_matches_scipy_applied_to_each_window_alone(mode):
    X = _random_walk(n_windows=2, n_timesteps=80, n_arms=1)
    out = KinematicFilter(mode=mode).fit_transform(X)
    position_sos = signal.butter(2, 5.0, fs=FS, output="sos")
    velocity_sos = signal.butter(2, 8.0, fs=FS, output="sos")
    for i in range(len(X)):
        for c in range(3):
            x = X[i, :, c]
            if mode == "zero-phase":
                position = signal.sosfiltfilt(position_sos, x)
                velocity = signal.sosfiltfilt(velocity_sos, np.gradient(x, 1 / FS))
            else:
                d = np.concatenate([[0.0], np.diff(x)]) * FS
                position, _ = signal.sosfilt(position_sos, x,
                                             zi=signal.sosfilt_zi(position_sos) * x[0])
                velocity, _ = signal.sosfilt(velocity_sos, d, zi=np.zeros((1, 2)))
            assert_allclose(out[i, :, c], position, rtol=1e-12)
            assert_allclose(out[i, :, 3 + c], velocity, rtol=1e-10, atol=1e-15)
        assert_array_equal(out[i, :, 6], X[i, :, 3])


@pytest.mark.parametrize("mode", ["zero-phase", "causal"])
def test_velocity_of_a_ramp_is_its_slope(mode):
    n_arms = 3
    rng = np.random.default_rng(1)
    t = np.arange(150) / FS
    slopes = rng.uniform(-0.05, 0.05, size=3 * n_arms)  # m/s
    X = rng.normal(size=(2, t.size, 4 * n_arms))  # gripper channels stay random
    for k in range(n_arms):
        X[:, :, 4 * k:4 * k + 3] = 0.1 + slopes[3 * k:3 * k + 3] * t[:, np.newaxis]
    kf = KinematicFilter(fs=FS, features=("velocity",), mode=mode).fit(X)
    velocity = kf.transform(X)
    assert velocity.shape == (2, t.size, 3 * n_arms)
    if mode == "zero-phase":
        assert_allclose(velocity, np.broadcast_to(slopes, velocity.shape), rtol=1e-9)
    else:
        # Backward differences, the signal taken as constant before the window: the first
        # velocity is 0, then the 8 Hz low-pass settles (error ~0.5**k after k samples).
        assert_array_equal(velocity[:, 0], 0.0)
        assert_allclose(velocity[:, 50:], np.broadcast_to(slopes, velocity[:, 50:].shape),
                        rtol=1e-9)


@pytest.mark.parametrize("mode", ["zero-phase", "causal"])
def test_constant_position_passes_unchanged(mode):
    X = np.tile(np.array([0.01, -0.02, 0.15, 0.3]), (3, 40, 2))
    out = KinematicFilter(mode=mode).fit_transform(X)
    position = out[:, :, [0, 1, 2, 7, 8, 9]]
    velocity = out[:, :, [3, 4, 5, 10, 11, 12]]
    assert_allclose(position, X[:, :, [0, 1, 2, 4, 5, 6]], rtol=1e-12)
    assert_allclose(velocity, 0.0, atol=1e-12)


def test_causal_output_never_uses_a_later_sample():
    X = _random_walk(n_timesteps=60)
    kf = KinematicFilter(mode="causal").fit(X)
    changed = X.copy()
    changed[:, -1] += 1.0
    out, out_changed = kf.transform(X), kf.transform(changed)
    assert_array_equal(out_changed[:, :-1], out[:, :-1])
    assert not np.allclose(out_changed[:, -1], out[:, -1])


def test_zero_phase_output_depends_on_later_samples():
    # The contrast with the test above: zero-phase filtering looks ahead inside the window.
    X = _random_walk(n_timesteps=60)
    kf = KinematicFilter(mode="zero-phase").fit(X)
    changed = X.copy()
    changed[:, -1] += 1.0
    assert not np.allclose(kf.transform(changed)[:, :-1], kf.transform(X)[:, :-1])


@settings(max_examples=25, deadline=None)
@given(k=st.integers(min_value=1, max_value=39), seed=st.integers(0, 2**16))
def test_causal_outputs_before_a_change_are_unchanged(k, seed):
    X = _random_walk(n_windows=2, n_timesteps=40, n_arms=1, seed=seed)
    kf = KinematicFilter(mode="causal").fit(X)
    changed = X.copy()
    changed[:, k:] += np.random.default_rng(seed).normal(size=changed[:, k:].shape)
    assert_array_equal(kf.transform(changed)[:, :k], kf.transform(X)[:, :k])


@pytest.mark.parametrize("mode", ["zero-phase", "causal"])
def test_windows_are_filtered_independently(mode):
    X = _random_walk(n_windows=3, n_timesteps=80)
    kf = KinematicFilter(mode=mode).fit(X)
    together = kf.transform(X)
    alone = np.concatenate([kf.transform(X[i:i + 1]) for i in range(len(X))])
    assert_allclose(together, alone, rtol=1e-12, atol=1e-15)
    changed = X.copy()
    changed[0] += 1.0
    assert_array_equal(kf.transform(changed)[1:], together[1:])


@pytest.mark.parametrize(
    ("features", "n_channels"),
    [
        (("velocity", "gripper"), 12),
        (("position", "gripper"), 12),
        (("position", "velocity"), 18),
        (FEATURES, 21),
        (("position",), 9),
        (("gripper",), 3),
    ],
)
def test_feature_ablation_channel_counts_and_names(features, n_channels):
    X = _random_walk(n_arms=3)
    kf = KinematicFilter(features=features).fit(X)
    out = kf.transform(X)
    names = kf.get_feature_names_out()
    assert out.shape == (X.shape[0], X.shape[1], n_channels)
    assert kf.n_channels_out_ == n_channels and len(names) == n_channels
    assert kf.n_arms_ == 3
    expected = [f"psm{arm}_{kind}" for arm in (1, 2, 3) for kind in
                [f"pos_{a}" for a in "xyz" if "position" in features]
                + [f"vel_{a}" for a in "xyz" if "velocity" in features]
                + ["gripper" for _ in range("gripper" in features)]]
    assert names.tolist() == expected


def test_output_channels_hold_what_their_names_say():
    X = _random_walk(n_arms=2)
    kf = KinematicFilter().fit(X)
    out = kf.transform(X)
    names = kf.get_feature_names_out().tolist()
    # gripper: unfiltered pass-through
    assert_array_equal(out[:, :, names.index("psm2_gripper")], X[:, :, 7])
    # position and velocity of psm2_y come from input channel 5 alone
    alone = KinematicFilter(channel_layout="position", features=("position", "velocity"))
    alone = alone.fit_transform(X[:, :, [5]])
    assert_allclose(out[:, :, names.index("psm2_pos_y")], alone[:, :, 0], rtol=1e-12)
    assert_allclose(out[:, :, names.index("psm2_vel_y")], alone[:, :, 1], rtol=1e-12)


def test_feature_order_in_parameter_does_not_change_output_order():
    X = _random_walk()
    a = KinematicFilter(features=("gripper", "velocity", "position")).fit_transform(X)
    b = KinematicFilter(features=("position", "velocity", "gripper")).fit_transform(X)
    assert_array_equal(a, b)


def test_features_are_checked_once_in_fit_and_kept_in_output_order():
    X = _random_walk()
    kf = KinematicFilter(features=["velocity", "position"]).fit(X)
    assert kf.features_ == ("position", "velocity")
    # transform and the names read the checked features_, not the parameter again
    kf.features = "not checked again"
    assert kf.transform(X).shape[2] == len(kf.get_feature_names_out()) == 6 * X.shape[2] // 4


def test_position_layout_and_2d_convention():
    X = _random_walk(n_arms=1)[:, :, 0]  # (n_windows, n_timesteps)
    kf = KinematicFilter(channel_layout="position", features=["position", "velocity"])
    out = kf.fit_transform(X)
    assert out.shape == (X.shape[0], X.shape[1], 2)
    assert kf.n_arms_ is None
    assert_array_equal(out, clone(kf).fit_transform(X[:, :, np.newaxis]))
    assert kf.get_feature_names_out().tolist() == ["x0_pos", "x0_vel"]
    assert kf.get_feature_names_out(["left_x"]).tolist() == ["left_pos_x", "left_vel_x"]


def test_custom_input_feature_names():
    X = _random_walk(n_arms=1)
    kf = KinematicFilter().fit(X)
    names = kf.get_feature_names_out(["a_x", "a_y", "a_z", "a_jaw"])
    assert names.tolist() == ["a_pos_x", "a_pos_y", "a_pos_z", "a_vel_x", "a_vel_y", "a_vel_z",
                              "a_jaw"]
    with pytest.raises(ValueError, match="n_channels_in_=4"):
        kf.get_feature_names_out(["a_x", "a_y"])


@pytest.mark.parametrize("mode", ["zero-phase", "causal"])
@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_kinematic_filter_preserves_dtype(mode, dtype):
    X = _random_walk()
    out = KinematicFilter(mode=mode).fit_transform(X.astype(dtype))
    assert out.dtype == dtype
    reference = KinematicFilter(mode=mode).fit_transform(X)
    assert_allclose(out, reference, rtol=1e-4, atol=1e-4 * np.abs(reference).max())


@pytest.mark.parametrize(
    ("params", "n_channels", "n_timesteps", "match"),
    [
        ({}, 6, 50, "multiple of 4; got 6 channels"),
        ({}, 1, 50, "channel_layout='position'"),
        ({"fs": 0.0}, 4, 50, "'fs' parameter"),
        ({"fs": -50.0}, 4, 50, "'fs' parameter"),
        ({"position_cutoff": 25.0}, 4, 50, r"position_cutoff=25.0 Hz .* Nyquist .* 25.0 Hz"),
        ({"fs": 12.0}, 4, 50, r"position_cutoff=5.0 Hz .*fs/2 = 6.0 Hz|velocity_cutoff"),
        ({"velocity_cutoff": 30.0}, 4, 50, "velocity_cutoff=30.0 Hz must be below the Nyquist"),
        ({}, 4, 9, "at least 10 time steps; got 9"),
        ({"order": 4}, 4, 15, "at least 16 time steps; got 15"),
        ({"padlen": 20}, 4, 20, "at least 21 time steps"),
        ({"mode": "causal"}, 4, 1, "at least 2 time steps per window; got 1"),
        ({"features": ()}, 4, 50, "features is empty"),
        ({"features": ("position", "speed")}, 4, 50, r"Unknown features \['speed'\]"),
        ({"features": ("velocity", "velocity")}, 4, 50, r"\['velocity'\] more than once"),
        ({"features": "position"}, 4, 50, "'features' parameter"),
        ({"channel_layout": "position"}, 4, 50, "no gripper channel"),
        ({"mode": "acausal"}, 4, 50, "'mode' parameter"),
    ],
)
def test_kinematic_filter_rejects_bad_input(params, n_channels, n_timesteps, match):
    X = np.zeros((3, n_timesteps, n_channels))
    with pytest.raises(ValueError, match=match):
        KinematicFilter(**params).fit(X)


def test_short_windows_work_with_causal_mode_or_smaller_padding():
    X = _random_walk(n_timesteps=9)
    assert KinematicFilter(mode="causal").fit_transform(X).shape == (4, 9, 21)
    assert KinematicFilter(padlen=3).fit_transform(X).shape == (4, 9, 21)
    assert KinematicFilter(features=("gripper",)).fit_transform(X[:, :1]).shape == (4, 1, 3)


def test_transform_checks_channels_and_length_against_fit():
    kf = KinematicFilter().fit(_random_walk(n_arms=3))
    with pytest.raises(ValueError, match="8 channels, but KinematicFilter was fitted with 12"):
        kf.transform(_random_walk(n_arms=2))
    with pytest.raises(ValueError, match="X has 100 features, but KinematicFilter is expecting"):
        kf.transform(_random_walk(n_timesteps=100))


# --------------------------------------------------------------------------------------
# Windower
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize(("duration", "n_keep"), [(0.5, 25), (1.0, 50), (2.0, 100), (4.0, 200)])
def test_windower_keeps_the_trailing_samples(duration, n_keep):
    X = np.arange(3 * 200 * 2, dtype=float).reshape(3, 200, 2)
    windower = Windower(duration=duration, fs=FS).fit(X)
    out = windower.transform(X)
    assert windower.n_timesteps_out_ == n_keep
    assert out.shape == (3, n_keep, 2)
    assert_array_equal(out, X[:, 200 - n_keep:])
    assert_array_equal(out[:, -1], X[:, -1])  # the window still ends at the anchor


@settings(max_examples=40, deadline=None)
@given(n_windows=st.integers(1, 4), n_timesteps=st.integers(1, 60),
       n_channels=st.integers(1, 5), fs=st.floats(1.0, 500.0), data=st.data())
def test_windower_output_is_the_last_samples(n_windows, n_timesteps, n_channels, fs, data):
    n_keep = data.draw(st.integers(1, n_timesteps))
    X = np.random.default_rng(n_keep).normal(size=(n_windows, n_timesteps, n_channels))
    out = Windower(duration=n_keep / fs, fs=fs).fit_transform(X)
    assert_array_equal(out, X[:, -n_keep:])


def test_windower_none_keeps_everything_and_returns_a_copy():
    X = np.random.default_rng(0).normal(size=(2, 30, 3)).astype(np.float32)
    out = Windower(duration=None).fit_transform(X)
    assert out.dtype == np.float32
    assert_array_equal(out, X)
    out[:] = 0
    assert np.any(X != 0)


def test_windower_2d_input_is_one_channel():
    X = np.arange(40, dtype=float).reshape(2, 20)
    out = Windower(duration=0.1, fs=FS).fit_transform(X)
    assert_array_equal(out, X[:, -5:, np.newaxis])


@pytest.mark.parametrize(
    ("params", "match"),
    [
        ({"duration": 4.0}, r"keeps the last 200 samples, but the windows have only 100"),
        ({"duration": 0.0}, "'duration' parameter"),
        ({"duration": -1.0}, "'duration' parameter"),
        ({"duration": 0.001}, "rounds to 0"),
        ({"fs": 0.0}, "'fs' parameter"),
    ],
)
def test_windower_rejects_bad_input(params, match):
    with pytest.raises(ValueError, match=match):
        Windower(**params).fit(np.zeros((2, 100, 4)))


@pytest.mark.parametrize("mode", ["zero-phase", "causal"])
def test_windower_crops_the_filter_start_up_transient(mode):
    # Filtering a 4 s history and keeping its last 1 s gives what a much longer history
    # would: the start-up transient falls before the window.
    long = _random_walk(n_windows=3, n_timesteps=600, n_arms=1, seed=3)
    short = long[:, -200:]
    pipe = make_pipeline(KinematicFilter(mode=mode), Windower(duration=1.0))
    from_long = clone(pipe).fit_transform(long)
    from_short = clone(pipe).fit_transform(short)
    assert_allclose(from_short, from_long, rtol=0, atol=1e-9 * np.abs(from_long).max())
    # ...whereas the first samples of the history do differ.
    kf = KinematicFilter(mode=mode)
    assert not np.allclose(clone(kf).fit_transform(short)[:, :5],
                           clone(kf).fit_transform(long)[:, -200:-195])


# --------------------------------------------------------------------------------------
# ZScore
# --------------------------------------------------------------------------------------


def test_zscore_gives_zero_mean_unit_std_per_channel():
    rng = np.random.default_rng(0)
    X = rng.normal(loc=[0.1, -3.0, 20.0], scale=[1e-3, 2.0, 50.0], size=(30, 40, 3))
    zscore = ZScore().fit(X)
    out = zscore.transform(X)
    flat = out.reshape(-1, 3)
    assert_allclose(flat.mean(axis=0), 0.0, atol=1e-12)
    assert_allclose(flat.std(axis=0), 1.0, rtol=1e-12)
    assert zscore.mean_.shape == zscore.scale_.shape == (3,)
    assert zscore.n_samples_seen_ == 30 * 40


def test_zscore_matches_standard_scaler_on_windows_times_time_steps():
    X = np.random.default_rng(1).gamma(2.0, size=(12, 25, 4))
    zscore = ZScore().fit(X)
    scaler = StandardScaler().fit(X.reshape(-1, 4))
    assert_allclose(zscore.mean_, scaler.mean_)
    assert_allclose(zscore.scale_, scaler.scale_)
    X_new = np.random.default_rng(2).gamma(2.0, size=(5, 25, 4))
    assert_allclose(zscore.transform(X_new),
                    scaler.transform(X_new.reshape(-1, 4)).reshape(X_new.shape))


def test_zscore_constant_channel_gets_scale_one():
    X = np.random.default_rng(0).normal(size=(5, 10, 3))
    X[:, :, 1] = 0.1  # not exactly representable: its computed variance may not be 0
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        zscore = ZScore().fit(X)
        out = zscore.transform(X)
    assert zscore.scale_[1] == 1.0
    assert_allclose(out[:, :, 1], 0.0, atol=1e-15)
    assert np.all(np.isfinite(out))


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_zscore_inverse_transform_and_dtype(dtype):
    X = np.random.default_rng(0).normal(loc=5.0, size=(6, 20, 2)).astype(dtype)
    zscore = ZScore().fit(X)
    out = zscore.transform(X)
    assert out.dtype == dtype
    back = zscore.inverse_transform(out)
    assert back.dtype == dtype
    assert_allclose(back, X, rtol=1e-5 if dtype == np.float32 else 1e-12)


def test_zscore_transform_uses_the_training_statistics():
    rng = np.random.default_rng(0)
    train, test = rng.normal(size=(10, 15, 2)), rng.normal(loc=3.0, size=(4, 15, 2))
    zscore = ZScore().fit(train)
    assert_allclose(zscore.transform(test), (test - zscore.mean_) / zscore.scale_)
    assert zscore.transform(test).mean() > 2.0


def test_feature_names_pass_through_the_pipeline():
    X = _random_walk(n_arms=3)
    pipe = make_pipeline(KinematicFilter(features=("velocity", "gripper")),
                         Windower(duration=1.0), ZScore()).fit(X)
    names = pipe.get_feature_names_out()
    assert names.tolist() == pipe[0].get_feature_names_out().tolist()
    assert len(names) == pipe.transform(X).shape[2] == 12
    assert all(re.fullmatch(r"psm[123]_(vel_[xyz]|gripper)", name) for name in names)
    with pytest.raises(ValueError, match="n_channels_in_=12"):
        pipe[-1].get_feature_names_out(names[:3])


# --------------------------------------------------------------------------------------
# The pipeline of the design: KinematicFilter -> Windower -> ZScore -> classifier
# --------------------------------------------------------------------------------------


def _flatten(X):
    return X.reshape(len(X), -1)


def test_grid_search_over_window_duration():
    rng = np.random.default_rng(0)
    n, history = 60, int(4 * FS)
    X = rng.normal(scale=1e-4, size=(n, history, 4)).cumsum(axis=1)
    y = np.repeat([0, 1], n // 2)
    X[y == 1, -10:, 0] += np.linspace(0, 0.01, 10)  # positives start moving at the anchor
    pipe = make_pipeline(KinematicFilter(), Windower(), ZScore(),
                         FunctionTransformer(_flatten), LogisticRegression(max_iter=200))
    search = GridSearchCV(pipe, {"windower__duration": [0.5, 1, 2, 4]}, error_score="raise",
                          cv=StratifiedKFold(3, shuffle=True, random_state=0)).fit(X, y)
    assert len(search.cv_results_["params"]) == 4
    assert np.all(np.isfinite(search.cv_results_["mean_test_score"]))
    assert search.best_score_ > 0.9
    too_long = clone(pipe).set_params(windower__duration=5.0)
    with pytest.raises(ValueError, match="last 250 samples, but the windows have only 200"):
        too_long.fit(X, y)


# --- the sampling rate travels with the data and is checked at fit ---------------------------


def test_histories_carry_their_sampling_rate_and_steps_check_it(small_recordings):
    import pickle

    from skcam import HorizonLabeller
    from skcam.utils import SampledArray

    X, y, _ = HorizonLabeller(history=1.0, random_state=0).fit_resample(small_recordings[:1])
    assert isinstance(X, SampledArray) and X.fs == 50.0 and X[:3].fs == 50.0
    assert pickle.loads(pickle.dumps(X)).fs == 50.0 and isinstance(float(X.mean()), float)
    fast = SampledArray(np.asarray(X), fs=100.0)  # 100 Hz histories
    with pytest.raises(ValueError, match=r"sampled at 100 Hz .*KinematicFilter has fs=50 Hz"):
        KinematicFilter().fit(fast)  # before: 50 Hz filters on 100 Hz data, silently
    with pytest.raises(ValueError, match=r"sampled at 100 Hz .*Windower has fs=50 Hz"):
        Windower(duration=0.5).fit(fast)  # before: kept 0.25 s instead of 0.5 s
    mixed = make_pipeline(KinematicFilter(fs=50.0), Windower(duration=0.5, fs=100.0), ZScore())
    for data in (X, np.asarray(X)):  # KinematicFilter's output carries its fs either way
        with pytest.raises(ValueError, match=r"sampled at 50 Hz .*Windower has fs=100 Hz"):
            mixed.fit(data)  # before: fitted
    fitted = make_pipeline(KinematicFilter(), Windower(duration=0.5), ZScore()).fit(X)
    with pytest.raises(ValueError, match="sampled at 100 Hz"):
        fitted.transform(fast)  # and at predict
    np.testing.assert_array_equal(fitted.transform(np.asarray(X)), fitted.transform(X))
def test_derivative_option_chooses_central_or_backward_differences():
    rng = np.random.default_rng(0)
    X = rng.normal(size=(3, 60, 4)).cumsum(axis=1)
    kw = dict(features=("velocity",), velocity_cutoff=24.0, fs=50.0)
    back = KinematicFilter(mode="causal", derivative="backward", **kw).fit_transform(X)
    assert_allclose(back, KinematicFilter(mode="causal", **kw).fit_transform(X))
    # Central differences look one sample ahead, also in causal mode: changing the last
    # sample changes the previous output only with them.
    Y = X.copy()
    Y[:, -1] += 1.0
    for derivative, changes in (("backward", False), ("central", True)):
        kf = KinematicFilter(mode="causal", derivative=derivative, **kw).fit(X)
        diff = np.abs(kf.transform(Y)[:, -2] - kf.transform(X)[:, -2]).max()
        assert (diff > 1e-9) == changes, (derivative, diff)
    zp = KinematicFilter(derivative="central", **kw).fit_transform(X)
    assert_allclose(zp, KinematicFilter(**kw).fit_transform(X))
