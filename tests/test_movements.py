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


# -- onsets located, not padded (benchmarks/onset_lateness.py measures the same) --------
def _lateness(recordings, **kwargs):
    """Detected minus true onset (samples) of each true onset matched within 25 samples."""
    late = []
    for rec in recordings:
        found = detect_camera_movements(rec.camera, rec.fs, **kwargs)[:, 0]
        for t in rec.metadata["true_onsets"]:
            d = found - t
            near = d[np.abs(d) <= 25]
            if near.size:
                late.append(near[np.argmin(np.abs(near))])
    return np.asarray(late)


@pytest.fixture(scope="module")
def smooth_and_abrupt():
    from skcam import simulate_recordings

    kw = {"n_experts": 2, "n_novices": 2, "duration": 300.0, "random_state": 5}
    return simulate_recordings(**kw), simulate_recordings(camera_start="abrupt", **kw)


def test_located_onsets_of_minimum_jerk_starts_are_not_late(smooth_and_abrupt):
    smooth, _ = smooth_and_abrupt
    late = _lateness(smooth)
    assert late.size > 100
    # Measured over 1230 onsets (3 seeds): 95th percentile 0 samples, latest 2, 0.6 % late.
    # Bounds with room for another seed: 95th percentile <= 0, latest <= 3, <= 3 % late.
    assert np.percentile(late, 95) <= 0
    assert late.max() <= 3
    assert np.mean(late > 0) <= 0.03
    # ...and not early either: within one sample for nearly all (measured 99.8 %)
    assert np.mean(np.abs(late) <= 1) >= 0.95
    # the speed profile's minimum (the detector before) was late for about 10 %
    assert np.mean(_lateness(smooth, onset="speed") > 0) > 0.05


def test_abrupt_positives_end_within_one_sample_of_the_true_onset(smooth_and_abrupt):
    from skcam import HorizonLabeller

    _, abrupt = smooth_and_abrupt
    lab = HorizonLabeller(history=2.0, negatives_per_positive=1, random_state=0)
    lab.fit_resample(abrupt)
    a = lab.anchors_
    byname = {rec.name: rec for rec in abrupt}
    pos = np.flatnonzero(a.label == 1)
    assert pos.size > 100
    for i in pos:
        true = byname[a.recording[i]].metadata["true_onsets"]
        last_positive = a.anchor_index[i] - 1  # the window's last sample
        assert np.min(np.abs(true - 1 - last_positive)) <= 1
    # the speed profile's minimum was 4-16 samples early on every abrupt start
    assert np.all(_lateness(abrupt, onset="speed") <= -4)


def test_constant_velocity_ramps_are_found_at_their_first_moving_sample():
    spans = [(100, 150), (400, 480), (700, 760)]
    found = detect_camera_movements(_camera_with_ramps(spans, noise=2e-5), FS)
    # the ramp's first moving sample is its start (linspace's first value is dropped)
    assert np.all(np.abs(found[:, 0] - np.array(spans)[:, 0]) <= 1)


def test_onset_option_is_validated():
    with pytest.raises(ValueError, match="onset"):
        detect_camera_movements(_camera_with_ramps([(100, 150)]), FS, onset="late")


def test_located_ends_are_not_early(smooth_and_abrupt):
    # A window after a movement must not start in its tail, where the instruments are
    # still held. Measured (benchmarks/onset_lateness.py, 3 seeds): on minimum-jerk
    # movements 0.4 % of ends found 1 sample early, none earlier; abrupt ones exact. The
    # speed profile's ends were early for 22 % (up to 6 samples).
    for recs, share in zip(smooth_and_abrupt, (0.02, 0.0), strict=True):
        early = []
        for rec in recs:
            found = detect_camera_movements(rec.camera, rec.fs)
            for t, e in zip(rec.metadata["true_onsets"], rec.metadata["true_ends"],
                            strict=True):
                j = int(np.argmin(np.abs(found[:, 0] - t)))
                if abs(found[j, 0] - t) <= 25:
                    early.append(e - found[j, 1])
        early = np.asarray(early)
        assert early.size > 100 and early.max() <= 1 and np.mean(early > 0) <= share
