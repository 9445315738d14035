"""Tests for the streaming-native net: one step per sample equals the sequence; ONNX state."""

import numpy as np
import pytest
import torch
from sklearn.utils.estimator_checks import parametrize_with_checks

from skcam import HorizonLabeller
from skcam.nn import StreamingLSTMClassifier, make_step_sequences
from skcam.online import StreamingPredictor, export_step_onnx, onnx_available

# as tests/test_nn.py: tiny and single-threaded, the checks fit dozens of times
TINY = dict(hidden_sizes=(4,), lr=0.05, max_epochs=3, batch_size=32, n_threads=1,
            random_state=0)


def _expected_failed_checks(estimator):
    return {
        "check_class_weight_classifiers": "class_weight is 'balanced' or None: per-step "
                                          "weights, not a dict per class",
    }


@parametrize_with_checks([StreamingLSTMClassifier(**TINY)],
                         expected_failed_checks=_expected_failed_checks)
def test_sklearn_compatible(estimator, check):
    check(estimator)


@pytest.fixture(scope="module")
def sequences(small_recordings):
    return make_step_sequences(small_recordings, length=150, burn_in=50, horizon=1.0)


@pytest.fixture(scope="module")
def fitted(sequences):
    X, y, _ = sequences
    return StreamingLSTMClassifier(hidden_sizes=(8, 5), max_epochs=2, n_threads=1,
                                   random_state=0).fit(X[:40], y[:40])


def test_step_sequences_carry_per_step_targets(small_recordings, sequences):
    X, y, groups = sequences
    assert X.shape[1:] == (200, small_recordings[0].raw_channels().shape[1])
    assert np.all(y[:, :50] == -1)                         # burn-in carries no loss
    assert set(np.unique(y[:, 50:])) == {-1.0, 0.0, 1.0}   # -1 while the camera moves
    # a positive step is followed by a masked one (the movement) within 1 s = 50 samples
    rows, cols = np.nonzero(y == 1)
    ahead = [np.any(y[r, c + 1:c + 52] == -1) for r, c in zip(rows, cols, strict=True)
             if c + 52 <= y.shape[1]]
    assert all(ahead)
    assert set(groups) == {r.surgeon for r in small_recordings}  # grouped by surgeon


def test_streaming_one_sample_at_a_time_equals_the_sequence(fitted, sequences):
    X, _, _ = sequences
    offline = fitted.predict_sequence_proba(X[40:42])
    for k in range(2):
        stream = fitted.stream()
        live = np.concatenate([stream.update(x).proba for x in X[40 + k]])
        np.testing.assert_allclose(live, offline[k], atol=1e-5)
        stream.reset()
        chunks = np.concatenate([stream.update(X[40 + k][i:i + 37]).proba
                                 for i in range(0, X.shape[1], 37)])
        np.testing.assert_allclose(chunks, offline[k], atol=1e-5)


def test_window_api_is_the_last_step(fitted, sequences, small_recordings):
    X, _, _ = sequences
    window = fitted.predict_proba(X[:3])
    np.testing.assert_allclose(window[:, 1], fitted.predict_sequence_proba(X[:3])[:, -1])
    np.testing.assert_allclose(window.sum(axis=1), 1.0)
    # trained on labeller windows, it runs in StreamingPredictor like any window model
    labeller = HorizonLabeller(history=1.0, negatives_per_positive=3, random_state=0)
    Xw, yw, _ = labeller.fit_resample(small_recordings[:2])
    net = StreamingLSTMClassifier(**TINY).fit(Xw, yw)
    stream = StreamingPredictor(net, hop=25, fs=50.0, backend="torch")
    trace = stream.predict_recording(small_recordings[0])
    first = small_recordings[0].raw_channels()[:50][None].astype(np.float32)
    assert trace.proba[0] == pytest.approx(net.predict_proba(first)[0, 1], abs=1e-5)


def test_predict_recording_carries_state_over_the_whole_recording(fitted, small_recordings):
    rec = small_recordings[1]
    trace = fitted.predict_recording(rec)
    assert trace.proba.shape == (rec.n_samples,)
    assert trace.time[0] == pytest.approx(1 / rec.fs)
    stream = fitted.stream()
    live = np.concatenate([stream.update(rec.raw_channels()[i:i + 500]).proba
                           for i in range(0, 1500, 500)])
    np.testing.assert_allclose(live, trace.proba[:1500], atol=1e-5)


@pytest.mark.skipif(not onnx_available(), reason="needs onnx, onnxscript and onnxruntime")
def test_onnx_step_state_enters_and_leaves_the_graph(fitted, sequences):
    from skcam.online._onnx import onnx_session  # same subpackage as export_step_onnx

    X, _, _ = sequences
    module = fitted.module_.eval()
    session = onnx_session(export_step_onnx(module, X.shape[2]), 1)
    names = [i.name for i in session.get_inputs()]
    assert names[0] == "sample" and len(names) == 1 + 2 + 2 * 2
    state = [s.numpy() for s in module.initial_state(2)]
    logits = []
    for t in range(60):
        out = session.run(None, dict(zip(names, [X[40:42, t], *state], strict=True)))
        logits.append(out[0])
        state = out[1:]
    with torch.inference_mode():
        expected = module.forward_sequence(torch.from_numpy(X[40:42, :60]))[0].numpy()
    np.testing.assert_allclose(np.stack(logits, axis=1), expected, atol=1e-5)


def test_bad_targets_and_input_are_rejected(sequences):
    X, y, _ = sequences
    with pytest.raises(ValueError, match="0, 1 or -1"):
        StreamingLSTMClassifier(**TINY).fit(X[:4], np.full(y[:4].shape, 2.0))
    with pytest.raises(ValueError, match="shape"):
        StreamingLSTMClassifier(**TINY).fit(X[:4], y[:4, :10])
    with pytest.raises(ValueError, match="hidden_sizes"):
        StreamingLSTMClassifier(hidden_sizes=(0,)).fit(X[:4], y[:4])
    with pytest.raises(ValueError, match="burn_in"):
        make_step_sequences([], burn_in=-1)


def test_factory_builds_it_from_raw_histories(small_recordings):
    from skcam import camera_model_names, make_camera_pipeline

    assert "streaming-lstm" in camera_model_names()
    labeller = HorizonLabeller(history=1.0, negatives_per_positive=3, random_state=0)
    X, y, _ = labeller.fit_resample(small_recordings[:2])
    pipe = make_camera_pipeline("streaming-lstm", duration=0.5, random_state=0)
    pipe.set_params(classifier__hidden_sizes=(4,), classifier__max_epochs=1)
    pipe.fit(X, y)
    assert pipe.predict_proba(X[:3]).shape == (3, 2)
    trace = StreamingPredictor(pipe, hop=25).predict_recording(small_recordings[0])
    assert trace.proba.size > 0 and np.all((trace.proba >= 0) & (trace.proba <= 1))


# -- saving and loading (skcam.persistence through get_fitted_state) ------------------------

def test_save_load_round_trip_predicts_identically(fitted, sequences, tmp_path):
    from skcam.persistence import load_model, save_model

    X, _, _ = sequences
    path = tmp_path / "net.skcam"
    save_model(fitted, path)
    loaded = load_model(path)
    assert type(loaded) is StreamingLSTMClassifier and loaded.hidden_sizes == (8, 5)
    np.testing.assert_array_equal(loaded.predict_sequence_proba(X[40:42]),
                                  fitted.predict_sequence_proba(X[40:42]))
    np.testing.assert_array_equal(loaded.predict_proba(X[:5]), fitted.predict_proba(X[:5]))
    a, b = fitted.stream(), loaded.stream()
    np.testing.assert_array_equal(np.concatenate([a.update(x).proba for x in X[41, :30]]),
                                  np.concatenate([b.update(x).proba for x in X[41, :30]]))
    assert loaded.pos_weight_ == fitted.pos_weight_ and loaded.n_iter_ == fitted.n_iter_
    # the loader's bounded-reading limits apply to it like to any model
    with pytest.raises(ValueError, match="more than the limit 10"):
        load_model(path, limits={"max_json_bytes": 10})


def _tampered(state, **changes):
    out = {"params": dict(state["params"]), "attributes": dict(state["attributes"]),
           "arrays": dict(state["arrays"])}
    for where, (key, value) in changes.items():
        if value is None:
            del out[where][key]
        else:
            out[where][key] = value
    return out


def test_tampered_fitted_states_are_refused_before_allocating(fitted):
    state = fitted.get_fitted_state()
    name = "lstms.0.weight_ih_l0"
    w = state["arrays"][name]
    cases = {
        "has shape": {"arrays": (name, np.zeros((w.shape[0] + 4, w.shape[1]), np.float32))},
        "finite floats": {"arrays": (name, np.full(w.shape, np.nan, np.float32))},
        "are not the parameters": {"arrays": ("head.extra", np.zeros(2, np.float32))},
        "'scale' must be positive": {"arrays": ("scale", np.zeros(
            state["arrays"]["scale"].shape, np.float32))},
        "Invalid parameters": {"params": ("hidden_sizes", [8, 0])},
        "unknown parameters": {"params": ("layers", 3)},
        "n_channels_in_ must be": {"attributes": ("n_channels_in_", -1)},
        "pos_weight_ must be": {"attributes": ("pos_weight_", float("inf"))},
        "classes_ must be": {"attributes": ("classes_", [0, 0])},
    }
    for message, change in cases.items():
        with pytest.raises(ValueError, match=message):
            StreamingLSTMClassifier.from_fitted_state(_tampered(state, **change))
    # a network far bigger than the arrays it brings is refused before any allocation
    with pytest.raises(ValueError, match="has shape"):
        StreamingLSTMClassifier.from_fitted_state(
            _tampered(state, params=("hidden_sizes", [50000, 5])))


# -- StreamingPredictor hosting the recurrent state ------------------------------------------

def _chunks(raw, sizes=(1, 7, 50, 3, 139)):
    i, k = 0, 0
    while i < raw.shape[0]:
        n = sizes[k % len(sizes)]
        yield raw[i:i + n]
        i, k = i + n, k + 1


def test_predictor_steps_the_net_and_equals_it_over_the_sequence(fitted, small_recordings):
    raw = small_recordings[1].raw_channels()[:1500]
    offline = fitted.predict_sequence_proba(raw[None])[0]  # the net over the sequence
    for hop in (1, 5):
        sp = StreamingPredictor(fitted, hop=hop, fs=50.0)
        assert sp.mode_ == "recurrent" and sp.compiled_ is None
        out = [sp.update(c) for c in _chunks(raw)]
        anchors = np.concatenate([o.anchor_index for o in out])
        np.testing.assert_array_equal(anchors, np.arange(hop, raw.shape[0] + 1, hop))
        # float32 steps vs one sequence call: rounding only
        np.testing.assert_allclose(np.concatenate([o.proba for o in out]),
                                   offline[anchors - 1], atol=1e-5)
        trace = sp.predict_recording(raw)
        np.testing.assert_allclose(trace.proba, offline[trace.anchor_index - 1], atol=1e-5)
    assert sp.stream_.n_samples_seen_ == raw.shape[0]  # predict_recording left it alone


def test_a_rejected_chunk_leaves_the_recurrent_state_unchanged(fitted, small_recordings):
    raw = small_recordings[0].raw_channels()[:400]
    offline = fitted.predict_sequence_proba(raw[None])[0]
    sp = StreamingPredictor(fitted, hop=1, fs=50.0)
    sp.update(raw[:200], timestamps=np.arange(200) / 50.0)
    seen, before = sp.stream_.get_state()
    bad = raw[200:210].copy()
    bad[4, 2] = np.nan
    with pytest.raises(ValueError, match="Sample 204"):
        sp.update(bad)
    with pytest.raises(ValueError, match="gap of 3 missing samples"):
        sp.update(raw[200:210], timestamps=(np.arange(200, 210) + 3) / 50.0)
    seen_after, after = sp.stream_.get_state()
    assert seen_after == seen == sp.n_samples_seen_ == 200
    assert all(torch.equal(a, b) for a, b in zip(before, after, strict=True))
    rest = sp.update(raw[200:], timestamps=np.arange(200, 400) / 50.0)  # it goes on
    np.testing.assert_allclose(rest.proba, offline[200:], atol=1e-5)


def test_hold_repairs_the_stream_the_net_steps_over(fitted, small_recordings):
    raw = small_recordings[0].raw_channels()[:300]
    bad = raw.copy()
    bad[120] = np.inf
    repaired = raw.copy()
    repaired[120] = raw[119]
    sp = StreamingPredictor(fitted, hop=1, fs=50.0, glitch="hold")
    got = np.concatenate([sp.update(c).proba for c in _chunks(bad)])
    np.testing.assert_allclose(got, fitted.predict_sequence_proba(repaired[None])[0], atol=1e-5)
    assert sp.glitches_["held"] == 1


def test_recurrent_mode_applies_calibration_and_policy(fitted, small_recordings):
    from skcam.online import AlarmPolicy, BaseRateCalibrator

    rec = small_recordings[2]
    raw = rec.raw_channels()
    p = fitted.predict_sequence_proba(raw[None])[0]
    rng = np.random.default_rng(0)
    calibrator = BaseRateCalibrator(method="prior").fit(p, (rng.random(p.size) < 0.05) * 1)
    moves = rec.metadata["camera_movements"] / rec.fs
    policy = AlarmPolicy(threshold=float(np.quantile(calibrator.transform(p), 0.99)),
                         refractory=2.0).fit([(np.arange(1, p.size + 1) / rec.fs,
                                               calibrator.transform(p), moves)])
    sp = StreamingPredictor(fitted, hop=5, fs=50.0, calibration=calibrator, policy=policy)
    trace = sp.predict_recording(rec, movements=moves)
    np.testing.assert_allclose(trace.calibrated,
                               calibrator.transform(p[trace.anchor_index - 1]), atol=1e-5)
    np.testing.assert_allclose(trace.proba, p[trace.anchor_index - 1], atol=1e-5)
    live = [sp.update(c, moving=None) for c in _chunks(raw[:3000])]
    live_alarms = np.concatenate([o.alarm for o in live])
    offline = policy.alarms(trace.time[:live_alarms.size],
                            trace.calibrated[:live_alarms.size])
    np.testing.assert_array_equal(trace.time[:live_alarms.size][live_alarms], offline)


def test_recurrent_mode_needs_samplewise_steps_and_a_stateful_net(small_recordings, fitted):
    from sklearn.pipeline import make_pipeline

    from skcam import KinematicFilter, Windower, make_camera_pipeline

    labeller = HorizonLabeller(history=1.0, negatives_per_positive=3, random_state=0)
    X, y, _ = labeller.fit_resample(small_recordings[:2])
    pipe = make_camera_pipeline("streaming-lstm", duration=0.5, random_state=0)
    pipe.set_params(classifier__hidden_sizes=(4,), classifier__max_epochs=1).fit(X, y)
    # window labels: "auto" keeps the training semantics (a fresh state per window)
    assert StreamingPredictor(pipe, hop=5).mode_ == "window"
    sp = StreamingPredictor(pipe, hop=5, mode="recurrent")  # Windower: a crop, per sample
    assert sp.mode_ == "recurrent" and sp.preprocessing_ == "pointwise"
    raw = small_recordings[0].raw_channels()[:500]
    net = pipe[-1]
    np.testing.assert_allclose(sp.predict_recording(raw).proba,
                               net.predict_sequence_proba(raw[None])[0][4::5], atol=1e-5)
    filtered = make_pipeline(KinematicFilter(mode="causal"), Windower(duration=0.5),
                             type(net)(hidden_sizes=(4,), max_epochs=1, random_state=0))
    filtered.fit(X, y)
    with pytest.raises(ValueError, match="sample by sample"):
        StreamingPredictor(filtered, mode="recurrent")
    with pytest.raises(ValueError, match="backend must be"):
        StreamingPredictor(fitted, fs=50.0, mode="recurrent", backend="onnx")
    with pytest.raises(ValueError, match="In recurrent mode"):
        StreamingPredictor(fitted, fs=50.0).predict_histories(X[:1])


# -- stateful truncated back-propagation through time ------------------------------------------

def test_stateful_tbptt_steps_once_per_chunk_and_equals_full_bptt_when_one_chunk():
    rng = np.random.default_rng(0)
    X = rng.normal(size=(8, 120, 2))
    y = np.where(np.arange(120) < 5, -1, (X[:, :, 0] > 0).astype(int))
    kw = dict(hidden_sizes=(4,), max_epochs=2, batch_size=4, n_threads=1, random_state=0)
    whole = StreamingLSTMClassifier(**kw).fit(X, y)
    one_chunk = StreamingLSTMClassifier(tbptt=120, **kw).fit(X, y)
    np.testing.assert_allclose(one_chunk.predict_sequence_proba(X),
                               whole.predict_sequence_proba(X), atol=1e-6)
    # 2 epochs x 2 batches x ceil(120 / 50) = 3 chunks: 12 Adam steps (none without one)
    chunked = StreamingLSTMClassifier(tbptt=50, **kw).fit(X, y)
    steps = {int(s["step"]) for s in chunked.net_.optimizer_.state.values()}
    assert steps == {12}
    assert {int(s["step"]) for s in whole.net_.optimizer_.state.values()} == {4}


@pytest.mark.parametrize("window", [False, True])
def test_values_beyond_float32_are_refused_not_nan(fitted, sequences, window):
    # 1e39 is finite in float64 but inf in float32, the network's dtype
    X = np.array(sequences[0][:3], dtype=np.float64)
    X[1, 4, 0] = 1e39
    with pytest.raises(ValueError, match=r"holds 1e\+39, which is not finite in float32"):
        if window:
            fitted.predict_proba(X[:, :fitted.n_features_in_])
        else:
            fitted.predict_sequence_proba(X)


def test_step_sequences_are_grouped_by_surgeon(small_recordings):
    """A grouped split on the chunks' groups holds out all of a surgeon's recordings."""
    from sklearn.model_selection import GroupKFold

    recs = small_recordings  # two surgeons, two recordings each
    X, y, groups = make_step_sequences(recs, length=150, burn_in=50)
    _, _, by_recording = make_step_sequences(recs, length=150, burn_in=50,
                                             group_by="recording")
    surgeon_of = {r.name: r.surgeon for r in recs}
    assert [surgeon_of[name] for name in by_recording] == groups.tolist()
    for train, test in GroupKFold(n_splits=2).split(X, y, groups):
        assert not {surgeon_of[n] for n in by_recording[train]} & {
            surgeon_of[n] for n in by_recording[test]}
    with pytest.raises(ValueError, match="group_by"):
        make_step_sequences(recs, length=150, burn_in=50, group_by="task")


def test_predict_recording_takes_raw_arrays_and_refuses_another_rate(fitted, sequences,
                                                                     small_recordings):
    from skcam.datasets import Recording

    rec = small_recordings[0]
    assert fitted.fs_ == 50.0  # make_step_sequences' X carries the rate
    # an array is the recording's raw channels at the training rate
    np.testing.assert_array_equal(fitted.predict_recording(rec.raw_channels()).proba,
                                  fitted.predict_recording(rec).proba)
    fast = Recording(np.repeat(rec.position, 2, axis=0), np.repeat(rec.gripper, 2, axis=0),
                     np.repeat(rec.camera, 2, axis=0), fs=100.0, name="fast")
    with pytest.raises(ValueError, match="100 Hz, but the net was trained at 50 Hz"):
        fitted.predict_recording(fast)
    with pytest.raises(ValueError, match="100 Hz, but the net was trained at 50 Hz"):
        fitted.predict_recording(fast.raw_channels(), fs=100.0)
    with pytest.raises(ValueError, match=r"shape \(n_samples, 12\)"):
        fitted.predict_recording(rec.raw_channels()[:, :5])
    with pytest.raises(ValueError, match="fs=100.0 Hz, but recording"):
        fitted.predict_recording(rec, fs=100.0)
    # the streaming predictor reads the learnt rate: no fs needed, another refused
    assert StreamingPredictor(fitted, hop=5).fs_ == 50.0
    with pytest.raises(ValueError, match="fitted at 50.0 Hz"):
        StreamingPredictor(fitted, hop=5, fs=100.0)
    # fitted on arrays that carry no rate: an array needs fs, a Recording gives its own
    X, y, _ = sequences
    bare = StreamingLSTMClassifier(**TINY).fit(np.asarray(X[:40]), y[:40])
    assert bare.fs_ is None
    with pytest.raises(ValueError, match="pass fs="):
        bare.predict_recording(rec.raw_channels())
    np.testing.assert_array_equal(bare.predict_recording(rec.raw_channels(), fs=50.0).proba,
                                  bare.predict_recording(rec).proba)
    # the rate survives the fitted state (and a state without it loads, rate unknown)
    state = fitted.get_fitted_state()
    assert StreamingLSTMClassifier.from_fitted_state(state).fs_ == 50.0
    del state["attributes"]["fs_"]
    assert StreamingLSTMClassifier.from_fitted_state(state).fs_ is None
