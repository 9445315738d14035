"""Tests for AlarmPolicy: it reaches its false-alarm target, runs live as offline, streams."""

import json

import numpy as np
import pytest
from sklearn.base import clone
from sklearn.linear_model import LogisticRegression
from sklearn.pipeline import make_pipeline

from skcam import HorizonLabeller, KinematicFilter, Windower
from skcam.baselines import WindowFeatures
from skcam.metrics import movement_mask
from skcam.online import AlarmPolicy, StreamingPredictor, recording_traces


def _trace(seed, minutes=10, fs=10.0):
    """Noise with a bump before each onset: a trace whose false-alarm rate falls with the
    threshold over a wide range (the noise is uniform on [0, 0.8])."""
    rng = np.random.default_rng(seed)
    t = np.round(np.arange(0, minutes * 60, 1 / fs), 10)
    onsets = np.cumsum(rng.uniform(8, 25, size=60))
    onsets = onsets[onsets < minutes * 60 - 5]
    moves = np.stack([onsets, onsets + rng.uniform(0.5, 2.0, onsets.size)], axis=1)
    p = rng.uniform(0, 0.8, t.size)
    for o in onsets:
        p[(t >= o - rng.uniform(0.3, 1.0)) & (t < o)] = rng.uniform(0.5, 1.0)
    return t, p, moves


VALIDATION = [_trace(seed) for seed in range(3)]


@pytest.mark.parametrize("target", [0.5, 1.0, 2.0])
@pytest.mark.parametrize("objective", ["rate", "recall"])
def test_policy_reaches_its_false_alarm_target_on_validation_data(target, objective):
    policy = AlarmPolicy(target_rate=target, objective=objective).fit(VALIDATION)
    scores = policy.score(VALIDATION)
    assert scores.false_alarms_per_minute == pytest.approx(policy.false_alarms_per_minute_)
    # Tolerance: the fitted threshold is the lowest candidate meeting the target and the
    # next lower candidate (one more supra-threshold tick) misses it. One tick starts or
    # merges one run (alarm count +-1; refractory chains alternate +1/-1), and may re-time
    # later alarms between true and false: at most 2 false alarms over the validation
    # minutes separate the fit from the target.
    tolerance = 2 / scores.non_moving_minutes
    assert target - tolerance <= scores.false_alarms_per_minute <= target


def test_recall_objective_is_at_least_the_rate_objective():
    by_rate = AlarmPolicy(target_rate=1.0).fit(VALIDATION)
    by_recall = AlarmPolicy(target_rate=1.0, objective="recall").fit(VALIDATION)
    assert by_recall.recall_ >= by_rate.recall_
    assert by_recall.persistence_ in by_recall.persistence_grid


def test_unreachable_target_alarms_never():
    t, p, moves = VALIDATION[0]
    policy = AlarmPolicy(target_rate=1e-6).fit([(t, np.full(t.size, 0.3), moves)])
    assert policy.false_alarms_per_minute_ == 0
    assert policy.alarms(t, np.full(t.size, 0.3)).size == 0


@pytest.mark.parametrize("seed", range(4))
def test_live_updates_equal_the_offline_alarms(seed):
    rng = np.random.default_rng(seed)
    t, p, moves = _trace(seed + 10, minutes=3)
    policy = AlarmPolicy(rng.uniform(0.5, 0.75), persistence=rng.choice([0.0, 0.2]),
                         rearm="refractory" if seed % 2 else "run",
                         refractory=1.5 if seed % 2 else rng.choice([0.0, 1.5]),
                         movement_refractory=rng.choice([0.0, 1.0]), target_rate=None)
    policy.fit([(t, p, moves)])
    moving = movement_mask(t, moves)
    offline = policy.alarms(t, p, moving=moving)
    policy.reset()
    flags, start = [], 0
    while start < t.size:
        stop = start + int(rng.choice([1, 3, 40]))
        flags.append(policy.update(t[start:stop], p[start:stop], moving[start:stop]))
        start = stop
    assert np.array_equal(t[np.concatenate(flags)], offline)
    assert offline.size > 3


def test_parameters_and_fit_are_plain_data():
    policy = AlarmPolicy(target_rate=1.0).fit(VALIDATION)
    fitted = {k: v for k, v in vars(policy).items() if k.endswith("_") and not k.startswith("_")}
    json.dumps({"params": policy.get_params(), "fitted": fitted})
    assert clone(policy).get_params() == policy.get_params()
    with pytest.raises(ValueError, match="target_rate"):
        AlarmPolicy(target_rate=-1.0).fit(VALIDATION)
    with pytest.raises(ValueError, match="times and proba must be 1-D"):
        AlarmPolicy().fit([np.zeros(3)])


@pytest.fixture(scope="module")
def feature_pipeline(small_recordings):
    labeller = HorizonLabeller(history=1.0, negatives_per_positive=4, random_state=0)
    X, y, _ = labeller.fit_resample(small_recordings[:2])
    pipe = make_pipeline(KinematicFilter(mode="causal"), Windower(0.5), WindowFeatures(),
                         LogisticRegression(max_iter=500)).fit(X, y)
    return labeller, pipe


def test_streaming_predictor_emits_the_policy_alarms(small_recordings, feature_pipeline):
    labeller, pipe = feature_pipeline
    rec = small_recordings[2]
    traces = recording_traces(StreamingPredictor(pipe, hop=5), small_recordings[2:])
    policy = AlarmPolicy(target_rate=4.0).fit(traces)
    stream = StreamingPredictor(pipe, hop=5, policy=policy)
    moves = traces[0].movements
    trace = stream.predict_recording(rec, movements=moves)
    moving_at = movement_mask(trace.time, moves)
    expected = policy.alarms(trace.time, trace.proba, moving=moving_at)
    assert np.array_equal(trace.time[trace.alarm], expected) and expected.size > 0
    # live, 9 samples at a time, with the camera's state per sample
    raw = rec.raw_channels()
    sample_moving = movement_mask(np.arange(1, rec.n_samples + 1) / rec.fs, moves)
    stream.reset()
    live = [stream.update(raw[k:k + 9], moving=sample_moving[k:k + 9])
            for k in range(0, rec.n_samples, 9)]
    assert np.array_equal(np.concatenate([o.alarm for o in live]), trace.alarm)


def test_fitted_policy_saves_and_loads_with_the_model_files(tmp_path):
    pytest.importorskip("skops")
    from skcam.persistence import load_model, save_model

    policy = AlarmPolicy(target_rate=1.0, objective="recall").fit(VALIDATION)
    loaded = load_model(save_model(policy, tmp_path / "policy.skcam"))
    t, p, moves = VALIDATION[0]
    moving = movement_mask(t, moves)
    assert loaded.get_params() == policy.get_params()
    np.testing.assert_array_equal(loaded.alarms(t, p, moving=moving),
                                  policy.alarms(t, p, moving=moving))
