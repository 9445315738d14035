"""Tests for skcam.online: StreamingPredictor equals offline prediction; fast runtimes agree."""

import numpy as np
import pytest
import torch
from sklearn.exceptions import NotFittedError
from sklearn.linear_model import LogisticRegression
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import FunctionTransformer

from skcam import (
    BalancedEnsembleClassifier,
    HorizonLabeller,
    KinematicFilter,
    LSTMClassifier,
    Recording,
    Windower,
    ZScore,
)
from skcam.online import AffinePreprocessing, StreamingPredictor, compile_classifier
from skcam.online import onnx_available as _onnx_available

TINY = dict(hidden_sizes=(8,), max_epochs=2, lr=1e-2, batch_size=32, n_threads=1,
            early_stopping=False)
needs_onnx = pytest.mark.skipif(not _onnx_available(), reason="needs onnx and onnxruntime")


@pytest.fixture(scope="module")
def labelled(small_recordings):
    labeller = HorizonLabeller(horizon=0.0, history=2.0, negatives_per_positive=4,
                               random_state=0)
    X, y, _ = labeller.fit_resample(small_recordings)
    return labeller, X, y


def _pipeline(mode, classifier):
    return make_pipeline(KinematicFilter(mode=mode), Windower(duration=1.0), ZScore(),
                         classifier)


@pytest.fixture(scope="module", params=["causal", "zero-phase"])
def fitted(request, labelled):
    """A hard-voting ensemble of 3 tiny LSTMs on each filter mode."""
    _, X, y = labelled
    ens = BalancedEnsembleClassifier(LSTMClassifier(**TINY), n_estimators=3, random_state=0)
    return _pipeline(request.param, ens).fit(X, y)


@pytest.fixture(scope="module")
def fitted_soft(labelled):
    _, X, y = labelled
    ens = BalancedEnsembleClassifier(LSTMClassifier(**TINY), n_estimators=3, voting="soft",
                                     random_state=1)
    return _pipeline("causal", ens).fit(X, y)


N_STREAMED = 3000  # stream the first minute of a recording: keeps the tests short


def _offline(labeller, X, pipe, recording, n_samples=N_STREAMED):
    """Anchors of ``recording`` up to ``n_samples`` in the labeller's layout (X[i] ==
    raw[a_i - n_history:a_i]) and the pipeline's offline probabilities there."""
    mine = (labeller.anchors_.recording == recording.name) & (
        labeller.anchors_.anchor_index <= n_samples)
    assert mine.sum() >= 5
    return labeller.anchors_.anchor_index[mine], pipe.predict_proba(X[mine])[:, 1]


def _stream_in_chunks(stream, raw, seed=0):
    """Feed ``raw`` in random chunk sizes (1 to 120 samples); collect the emissions."""
    rng = np.random.default_rng(seed)
    anchors, proba, start = [], [], 0
    while start < raw.shape[0]:
        stop = min(raw.shape[0], start + int(rng.choice([1, 1, 2, 7, 50, 120])))
        out = stream.update(raw[start:stop] if stop - start > 1 else raw[start])
        anchors.append(out.anchor_index)
        proba.append(out.proba)
        start = stop
    return np.concatenate(anchors), np.concatenate(proba)


# --- equivalence with offline prediction ----------------------------------------------------


@pytest.mark.parametrize("backend, preprocessing", [
    ("sklearn", "pipeline"),
    ("torch", "affine"),
    pytest.param("onnx", "affine", marks=needs_onnx),
])
def test_streamed_probability_equals_offline_prediction_of_same_history(
        labelled, small_recordings, fitted, backend, preprocessing):
    labeller, X, _ = labelled
    rec = small_recordings[0]
    anchors, offline = _offline(labeller, X, fitted, rec)
    stream = StreamingPredictor(fitted, backend=backend, preprocessing=preprocessing)
    assert stream.n_history_ == labeller.n_history_ == 100
    assert stream.preprocessing_ == preprocessing and stream.compiled_.backend == backend
    emitted_at, emitted = _stream_in_chunks(stream, rec.raw_channels()[:N_STREAMED])
    # every sample from the first full history on is an anchor (hop=1)
    assert np.array_equal(emitted_at, np.arange(100, N_STREAMED + 1))
    got = emitted[anchors - 100]
    # the mean member probability (the ensemble's combine rule); the members' float32
    # networks see the windows in other batches than offline: equal to float32 rounding
    np.testing.assert_allclose(got, offline, rtol=0, atol=1e-5)


@pytest.mark.parametrize("backend", ["torch", pytest.param("onnx", marks=needs_onnx)])
def test_soft_probabilities_equal_offline_to_float32_rounding(
        labelled, small_recordings, fitted_soft, backend):
    labeller, X, _ = labelled
    rec = small_recordings[1]
    anchors, offline = _offline(labeller, X, fitted_soft, rec)
    trace = StreamingPredictor(fitted_soft, backend=backend).predict_recording(
        rec.raw_channels()[:N_STREAMED])
    got = trace.proba[anchors - 100]
    np.testing.assert_allclose(got, offline, rtol=0, atol=1e-5)
    assert np.ptp(got) > 0.05  # a real signal, not a constant


def test_exact_with_sklearn_backend_and_pipeline_preprocessing(labelled, small_recordings,
                                                              fitted_soft):
    labeller, X, _ = labelled
    rec = small_recordings[0]  # simulator v2: the first minute of [0] holds >= 5 anchors
    anchors, offline = _offline(labeller, X, fitted_soft, rec)
    stream = StreamingPredictor(fitted_soft, backend="sklearn", preprocessing="pipeline",
                                batch_size=64)
    mine = (labeller.anchors_.recording == rec.name) & (
        labeller.anchors_.anchor_index <= N_STREAMED)
    got = stream.predict_histories(X[mine])
    # the same transforms and skorch calls on the same windows in the same batches
    np.testing.assert_array_equal(got, offline)
    trace = stream.predict_recording(rec.raw_channels()[:N_STREAMED])
    np.testing.assert_allclose(trace.proba[anchors - 100], offline, rtol=0, atol=1e-6)


def test_predict_recording_equals_streaming_and_respects_hop(small_recordings, fitted):
    rec = small_recordings[3]
    stream = StreamingPredictor(fitted, hop=7, backend="torch")
    trace = stream.predict_recording(rec)  # a Recording: its fs is checked
    assert np.array_equal(trace.anchor_index, np.arange(100, rec.n_samples + 1, 7))
    np.testing.assert_allclose(trace.time, trace.anchor_index / 50.0)
    assert stream.n_samples_seen_ == 0  # predict_recording leaves the stream alone
    anchors, proba = _stream_in_chunks(stream, rec.raw_channels(), seed=3)
    assert np.array_equal(anchors, trace.anchor_index)
    # float32 network: chunks of other sizes may take other kernel blockings, which
    # round differently in the last bits (seen: 1.5e-8 with other training anchors)
    np.testing.assert_allclose(proba, trace.proba, atol=4 * np.finfo(np.float32).eps)
    assert stream.n_samples_seen_ == rec.n_samples
    # reset: the stream starts again at sample 0
    stream.reset()
    assert stream.update(rec.raw_channels()[:99]).proba.size == 0
    first = stream.update(rec.raw_channels()[99])
    assert first.anchor_index.tolist() == [100]
    assert first.proba[0] == pytest.approx(trace.proba[0], abs=float(4 * np.finfo(np.float32).eps))


def test_single_lstm_classifier_and_threads_restored(labelled, small_recordings):
    labeller, X, y = labelled
    pipe = _pipeline("causal", LSTMClassifier(**TINY, random_state=0)).fit(X, y)
    rec = small_recordings[0]
    anchors, offline = _offline(labeller, X, pipe, rec)
    before = torch.get_num_threads()
    trace = StreamingPredictor(pipe, backend="torch", n_threads=1).predict_recording(
        rec.raw_channels()[:N_STREAMED])
    assert torch.get_num_threads() == before
    np.testing.assert_allclose(trace.proba[anchors - 100], offline, rtol=0, atol=1e-5)


@needs_onnx
def test_int8_agrees_with_float_within_stated_tolerance(labelled, fitted_soft):
    _, X, _ = labelled
    steps, ens = fitted_soft[:-1], fitted_soft[-1]
    windows = steps.transform(X)
    reference = compile_classifier(ens, "torch").predict_members_proba(windows)
    int8 = compile_classifier(ens, "onnx-int8").predict_members_proba(windows)
    diff = np.abs(int8 - reference)[:, :, 1]
    same_class = np.mean(np.argmax(int8, axis=2) == np.argmax(reference, axis=2))
    # the stated tolerance of int8 weights for these tiny (8-unit) members; the paper's
    # network is measured in benchmarks/bench_online.py
    assert diff.mean() < 0.01 and diff.max() < 0.15 and same_class >= 0.97, (
        diff.mean(), diff.max(), same_class)
    assert diff.max() > 0  # really quantised


@needs_onnx
def test_onnx_members_equal_torch_members_to_float32_rounding(labelled, fitted):
    _, X, _ = labelled
    windows = fitted[:-1].transform(X[:300])
    ens = fitted[-1]
    onnx = compile_classifier(ens, "onnx").predict_members_proba(windows)
    ref = np.stack([m.predict_proba(windows) for m in ens.estimators_])
    np.testing.assert_allclose(onnx, ref, rtol=0, atol=1e-5)


# --- the affine preprocessing ---------------------------------------------------------------


@pytest.mark.parametrize("mode", ["causal", "zero-phase"])
def test_affine_preprocessing_reproduces_the_steps(labelled, mode):
    _, X, _ = labelled
    steps = make_pipeline(KinematicFilter(mode=mode, features=("velocity", "gripper")),
                          Windower(duration=0.5), ZScore()).fit(X)
    affine = AffinePreprocessing(steps, 100, 12)
    assert affine.max_error < 1e-9
    expected = steps.transform(X[:64])
    got = affine.transform(X[:64])
    assert got.shape == expected.shape == (64, 25, 12) and got.dtype == np.float32
    np.testing.assert_allclose(got, expected, rtol=1e-6, atol=1e-6)


def test_non_affine_preprocessing_falls_back_to_the_pipeline(labelled, small_recordings):
    labeller, X, y = labelled
    pipe = make_pipeline(KinematicFilter(), FunctionTransformer(np.square), ZScore(),
                         LSTMClassifier(**TINY, random_state=0)).fit(X, y)
    with pytest.raises(ValueError, match="not affine"):
        AffinePreprocessing(pipe[:-1], 100, 12)
    with pytest.raises(ValueError, match="not affine"):
        StreamingPredictor(pipe, preprocessing="affine")
    stream = StreamingPredictor(pipe, backend="torch")
    assert stream.preprocessing_ == "pipeline"
    anchors, offline = _offline(labeller, X, pipe, small_recordings[0])
    got = stream.predict_recording(small_recordings[0].raw_channels()[:N_STREAMED])
    np.testing.assert_allclose(got.proba[anchors - 100], offline, rtol=0, atol=1e-5)


# --- validation -----------------------------------------------------------------------------


def test_clear_errors_for_wrong_channels_nan_and_sampling_rate(fitted, small_recordings):
    stream = StreamingPredictor(fitted, backend="torch")
    with pytest.raises(ValueError, match="12 channels"):
        stream.update(np.zeros(11))
    with pytest.raises(ValueError, match="12 channels"):
        stream.update(np.zeros((5, 13)))
    chunk = np.zeros((5, 12))
    chunk[3, 2] = np.nan
    stream.update(np.zeros((10, 12)))
    with pytest.raises(ValueError, match="Sample 13 .*NaN"):
        stream.update(chunk)
    assert stream.n_samples_seen_ == 10  # a rejected chunk is not consumed
    with pytest.raises(ValueError, match="fitted at 50.0 Hz"):
        StreamingPredictor(fitted, fs=100.0)
    rec = small_recordings[0]
    fast = Recording(position=rec.position, gripper=rec.gripper, camera=rec.camera, fs=100.0)
    with pytest.raises(ValueError, match="sampled at 100.0 Hz"):
        stream.predict_recording(fast)
    assert StreamingPredictor(fitted, fs=50, backend="torch").fs_ == 50.0


def test_invalid_parameters_and_unfitted_pipeline(fitted):
    for kwargs, match in [({"hop": 0}, "hop"), ({"hop": 1.5}, "hop"),
                          ({"backend": "tpu"}, "backend"), ({"pos_label": 7}, "pos_label"),
                          ({"preprocessing": "fast"}, "preprocessing"),
                          ({"dtype": "int8"}, "dtype")]:
        with pytest.raises(ValueError, match=match):
            StreamingPredictor(fitted, **kwargs)
    with pytest.raises(NotFittedError):
        StreamingPredictor(_pipeline("causal", LSTMClassifier()))


def test_non_lstm_classifier_runs_on_sklearn_backend(labelled, small_recordings):
    labeller, X, y = labelled
    flat = FunctionTransformer(lambda Z: Z.reshape(len(Z), -1))
    pipe = make_pipeline(KinematicFilter(), Windower(duration=0.5), ZScore(), flat,
                         LogisticRegression(max_iter=200)).fit(X, y)
    with pytest.raises(ValueError, match="backend='sklearn'"):
        StreamingPredictor(pipe, backend="torch")
    stream = StreamingPredictor(pipe)
    assert stream.compiled_.backend == "sklearn"
    anchors, offline = _offline(labeller, X, pipe, small_recordings[0])
    got = stream.predict_recording(small_recordings[0].raw_channels()[:N_STREAMED])
    np.testing.assert_allclose(got.proba[anchors - 100], offline, rtol=0, atol=1e-6)


# --- glitches: never wedge, nothing dropped silently ---------------------------------------


@pytest.fixture(scope="module")
def raw_stream(small_recordings):
    return small_recordings[0].raw_channels()[:400]


def _feed(stream, raw, chunk=7, timestamps=None):
    """Stream ``raw`` in chunks; anchors and probabilities of every update."""
    anchors, proba = [], []
    for s in range(0, len(raw), chunk):
        t = None if timestamps is None else timestamps[s:s + chunk]
        out = stream.update(raw[s:s + chunk], timestamps=t)
        anchors.append(out.anchor_index)
        proba.append(out.proba)
    return np.concatenate(anchors), np.concatenate(proba)


def test_value_beyond_float32_is_rejected_and_the_stream_never_wedges(fitted_soft, raw_stream):
    # before: 1e39 passed the float64 check, stayed in the buffer, and every later
    # update raised until reset() (336 of 339 updates)
    stream = StreamingPredictor(fitted_soft, hop=10, backend="torch")
    reference = _feed(StreamingPredictor(fitted_soft, hop=10, backend="torch"), raw_stream)
    stream.update(raw_stream[:98])
    glitch = raw_stream[98:103].copy()
    glitch[2, 4] = 1e39
    with pytest.raises(ValueError, match=r"Sample 100 .*1e\+39, which is not finite in float32"):
        stream.update(glitch)
    assert stream.n_samples_seen_ == 98  # state unchanged: nothing of the chunk used
    rest = _feed(stream, raw_stream[98:])
    np.testing.assert_array_equal(rest[0], reference[0])  # every later anchor is emitted
    np.testing.assert_allclose(rest[1], reference[1], rtol=0, atol=1e-6)
    with pytest.raises(ValueError, match="beyond max_abs=1e"):
        stream.update(np.full(12, 5e7))


def test_hold_replaces_bad_samples_by_the_last_good_one_and_counts(fitted_soft, raw_stream):
    bad = raw_stream.copy()
    bad[[120, 121, 250], 3] = [np.nan, 1e39, -np.inf]
    bad[300] = 1e9  # out of range
    repaired = bad.copy()
    for i in (120, 121, 250, 300):  # in order: 121 holds the repaired 120, i.e. 119
        repaired[i] = repaired[i - 1]
    held = StreamingPredictor(fitted_soft, hop=10, backend="torch", glitch="hold")
    got = _feed(held, bad)
    want = _feed(StreamingPredictor(fitted_soft, hop=10, backend="torch"), repaired)
    np.testing.assert_array_equal(got[0], want[0])
    np.testing.assert_allclose(got[1], want[1], rtol=0, atol=1e-6)
    assert held.glitches_["held"] == 4 and held.n_samples_seen_ == len(raw_stream)
    assert np.isfinite(got[1]).all()


def test_hold_counts_bad_samples_before_any_good_one_as_dropped(fitted_soft, raw_stream):
    held = StreamingPredictor(fitted_soft, hop=10, backend="torch", glitch="hold")
    held.update(np.full((3, 12), np.nan))
    assert held.glitches_["dropped"] == 3 and held.n_samples_seen_ == 0
    held.update(raw_stream[:5])
    assert held.n_samples_seen_ == 5


def test_timestamps_reveal_repeats_gaps_and_clock_jumps(fitted_soft, raw_stream):
    t = np.arange(len(raw_stream)) / 50.0
    stream = StreamingPredictor(fitted_soft, hop=10, backend="torch")
    stream.update(raw_stream[:50], timestamps=t[:50])
    for times, match in [(t[[49, 50]], "repeated sample"), (t[[52, 53]], "gap of 2 missing"),
                         (t[[10, 11]], "clock jump backwards")]:
        with pytest.raises(ValueError, match=match):
            stream.update(raw_stream[50:52], timestamps=times)
        assert stream.n_samples_seen_ == 50
    with pytest.raises(ValueError, match="timestamps must be 2 finite"):
        stream.update(raw_stream[50:52], timestamps=[np.nan, 1.0])


def test_hold_skips_repeats_fills_gaps_and_restarts_after_clock_jumps(fitted_soft, raw_stream):
    t = np.arange(len(raw_stream)) / 50.0
    # a repeated sample (index 60 sent twice) and 3 samples lost (150-152)
    keep = np.r_[0:61, 60, 61:150, 153:len(raw_stream)]
    held = StreamingPredictor(fitted_soft, hop=10, backend="torch", glitch="hold")
    got = _feed(held, raw_stream[keep], timestamps=t[keep])
    filled = raw_stream.copy()
    filled[150:153] = raw_stream[149]
    want = _feed(StreamingPredictor(fitted_soft, hop=10, backend="torch"), filled)
    np.testing.assert_array_equal(got[0], want[0])
    np.testing.assert_allclose(got[1], want[1], rtol=0, atol=1e-6)
    assert held.glitches_ == {"held": 0, "dropped": 0, "repeated": 1, "filled": 3,
                              "restarts": 0}
    # a clock jump back by 10 s: the history restarts, the next anchor is a full one later
    jumped = StreamingPredictor(fitted_soft, hop=10, backend="torch", glitch="hold")
    jumped.update(raw_stream[:120], timestamps=t[:120])
    out = jumped.update(raw_stream[120:260], timestamps=t[120:260] - 10.0)
    assert jumped.glitches_["restarts"] == 1
    assert out.anchor_index[0] == 120 + 100 and np.isfinite(out.proba).all()


def test_glitch_parameters_are_validated(fitted_soft):
    for kwargs, match in [({"glitch": "ignore"}, "glitch"), ({"max_abs": 0}, "max_abs"),
                          ({"max_abs": 1e30}, "max_abs")]:
        with pytest.raises(ValueError, match=match):
            StreamingPredictor(fitted_soft, **kwargs)
    with pytest.raises(ValueError, match="real-valued"):
        StreamingPredictor(fitted_soft, backend="torch").update(np.zeros(12, dtype=complex))


def test_a_short_soak_of_glitchy_stream_never_wedges_and_uses_every_good_sample(
        fitted_soft, small_recordings):
    # the short version of benchmarks/soak_stream.py (which streams 1 hour)
    raw = small_recordings[0].raw_channels()[:3000].copy()
    t = np.arange(len(raw)) / 50.0
    raw[500:530, 2] = np.nan  # a NaN burst
    raw[900, 5], raw[1400, 0] = 1e39, 1e9  # out of range
    t[2000:] -= 5.0  # a clock jump backwards
    keep = np.ones(len(raw), bool)
    keep[[700, 701, 1800]] = False  # dropped samples
    order = np.sort(np.r_[np.flatnonzero(keep), 1200, 1201], kind="stable")  # repeats
    rows, times = raw[order], t[order]
    stream = StreamingPredictor(fitted_soft, hop=10, backend="torch", glitch="hold")
    anchors = []
    for s in range(0, len(rows), 25):
        out = stream.update(rows[s:s + 25], timestamps=times[s:s + 25])  # never raises
        assert np.isfinite(out.proba).all()
        anchors.append(out.anchor_index)
    assert stream.glitches_ == {"held": 32, "dropped": 0, "repeated": 2, "filled": 3,
                                "restarts": 1}
    assert stream.n_samples_seen_ == len(raw)  # every good sample used, gaps filled
    anchors = np.concatenate(anchors)
    # anchors every 10 samples from the first full history, restarting after the jump
    expected = np.r_[np.arange(100, 2001, 10), np.arange(2100, len(raw) + 1, 10)]
    np.testing.assert_array_equal(anchors, expected)
