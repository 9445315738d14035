import numpy as np
import pytest

from skcam.labelling import detect_camera_movements

FS = 50.0


def _camera_with_ramps(spans, n=1000, noise=0.0, seed=0):
    """Camera moving 2 cm in a straight line over each (start, end) span."""
    x = np.zeros(n)
    offset = 0.0
    for start, end in spans:
        x[start:end] = offset + np.linspace(0, 0.02, end - start + 1)[1:]
        offset += 0.02
        x[end:] = offset
    cam = np.stack([x, np.zeros(n), np.zeros(n)], axis=1)
    return cam + np.random.default_rng(seed).normal(0, noise, cam.shape)


def test_detects_each_ramp_within_a_few_samples():
    spans = [(100, 150), (400, 480), (700, 760)]
    found = detect_camera_movements(_camera_with_ramps(spans, noise=2e-5), FS)
    assert found.shape == (3, 2)
    # An instantaneous speed step is the worst case: the 5 Hz zero-phase smoothing spreads
    # it over ~0.2 s each side (10 samples at 50 Hz), and the onset walk follows that
    # spread down to the noise floor. The error is one-sided for onsets (early, never
    # inside the movement), so a window before the onset cannot contain it.
    np.testing.assert_allclose(found, np.array(spans), atol=12)
    assert np.all(found[:, 0] <= np.array(spans)[:, 0] + 1)


def test_resting_camera_with_jitter_has_no_movement():
    assert detect_camera_movements(_camera_with_ramps([], noise=2e-5), FS).shape == (0, 2)


def test_close_movements_are_merged_and_short_ones_dropped():
    merged = detect_camera_movements(_camera_with_ramps([(100, 150), (155, 200)]), FS,
                                     merge_gap=0.3)
    assert merged.shape == (1, 2)
    separate = detect_camera_movements(_camera_with_ramps([(100, 150), (200, 250)]), FS,
                                       merge_gap=0.1)
    assert separate.shape == (2, 2)
    # A 0.1 s twitch, spread to ~0.5 s by the smoothing, is shorter than 0.8 s.
    twitch = _camera_with_ramps([(100, 105)])
    assert detect_camera_movements(twitch, FS, min_duration=0.8).shape == (0, 2)
    assert detect_camera_movements(twitch, FS, min_duration=0.2).shape == (1, 2)


def test_slow_drift_below_threshold_is_not_a_movement():
    n = 1000
    cam = np.zeros((n, 3))
    cam[:, 1] = np.linspace(0, 0.002 * n / FS, n)  # 2 mm/s, below the 5 mm/s threshold
    assert detect_camera_movements(cam, FS).shape == (0, 2)


@pytest.mark.parametrize(
    "camera, kwargs, message",
    [
        (np.zeros((10, 2)), {}, "shape"),
        (np.full((10, 3), np.nan), {}, "NaN"),
        (np.zeros((10, 3)), {"smoothing_cutoff": 30.0}, "Nyquist"),
        (np.zeros((10, 3)), {"threshold": -1.0}, "threshold"),
    ],
)
def test_bad_input_raises(camera, kwargs, message):
    with pytest.raises(ValueError, match=message):
        detect_camera_movements(camera, FS, **kwargs)


def test_onsets_of_the_simulator_are_found(small_recordings):
    for rec in small_recordings:
        found = detect_camera_movements(rec.camera, rec.fs)[:, 0]
        true = rec.metadata["true_onsets"]
        # Every detected onset lies within 0.2 s of a true one ...
        nearest = np.abs(found[:, None] - true[None, :]).min(axis=1)
        assert np.all(nearest <= 0.2 * rec.fs)
        # ... and at most a few tiny re-centring movements (below 5 mm/s) are missed.
        assert len(found) >= 0.85 * len(true)


def test_margin_widens_found_movements_within_the_recording():
    s = np.linspace(0, 1, 50)
    move = 0.02 * s**3 * (10 - 15 * s + 6 * s**2)
    x = np.concatenate([np.zeros(5), move, np.full(100, 0.02)])  # starts near sample 0
    camera = np.stack([x, np.zeros_like(x), np.zeros_like(x)], axis=1)
    plain = detect_camera_movements(camera, 50.0)
    wide = detect_camera_movements(camera, 50.0, margin=0.2)
    assert plain.shape == wide.shape == (1, 2)
    assert wide[0, 0] == max(plain[0, 0] - 10, 0) == 0  # clipped at the start
    assert wide[0, 1] == plain[0, 1] + 10
    with pytest.raises(ValueError, match="margin"):
        detect_camera_movements(camera, 50.0, margin=-0.1)
