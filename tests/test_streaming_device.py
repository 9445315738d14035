"""The streaming-native net on a device and in mixed precision (``device=``, ``precision=``).

Kept apart from tests/test_streaming_net.py while another branch edits that file; fold it
in after the merge.
"""

import numpy as np
import pytest
import torch
from conftest import cpu_has_native_bfloat16

from skcam.nn import StreamingLSTMClassifier, make_step_sequences

CUDA = torch.cuda.is_available()
needs_cuda = pytest.mark.skipif(not CUDA, reason="needs a CUDA device")
TINY = dict(hidden_sizes=(8, 5), max_epochs=2, n_threads=1, random_state=0)


@pytest.fixture(scope="module")
def sequences(small_recordings):
    X, y, _ = make_step_sequences(small_recordings, length=150, burn_in=50, horizon=1.0)
    return X[:24], y[:24]


def test_device_auto_without_cuda_trains_exactly_as_the_cpu(sequences, monkeypatch):
    X, y = sequences
    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    cpu = StreamingLSTMClassifier(**TINY).fit(X, y)
    auto = StreamingLSTMClassifier(**TINY, device="auto").fit(X, y)
    assert auto.device == "auto"  # the parameter is stored unchanged
    assert auto.net_.device == "cpu" and auto.module_.mean.device.type == "cpu"
    np.testing.assert_array_equal(auto.predict_sequence_proba(X[:2]),
                                  cpu.predict_sequence_proba(X[:2]))


def test_bfloat16_trains_under_autocast_and_predicts_in_float32(sequences):
    X, y = sequences
    if not cpu_has_native_bfloat16():  # oneDNN has no bfloat16 LSTM on this CPU
        with pytest.raises(ValueError, match="this CPU lacks native bfloat16"):
            StreamingLSTMClassifier(**TINY, precision="bfloat16").fit(X, y)
        return
    ref = StreamingLSTMClassifier(**TINY).fit(X, y)
    bf16 = StreamingLSTMClassifier(**TINY, precision="bfloat16").fit(X, y)
    p_ref, p = ref.predict_sequence_proba(X[:4]), bf16.predict_sequence_proba(X[:4])
    diff = np.abs(p - p_ref).max()
    # Autocast was on in training (not bit-equal); bfloat16 keeps 8 mantissa bits
    # (relative rounding 2**-9 per product): two epochs moved the probabilities by
    # 8.5e-4 (measured); 0.05 is ~10x the 6e-3 the benchmark measured for LSTMClassifier.
    assert 0 < diff < 0.05, diff
    assert p.dtype == np.float64 and np.isfinite(p).all()
    # predictions in float32: the live stream equals the sequence
    stream = bf16.stream()
    live = np.concatenate([stream.update(s).proba for s in X[0, :40]])
    np.testing.assert_allclose(live, p[0, :40], atol=1e-5)


def test_cuda_device_without_cuda_is_refused_with_what_to_pass(sequences, monkeypatch):
    # A CPU-only torch build raised "TypeError: '<' not supported between instances of
    # 'NoneType' and 'int'" from inside torch.cuda.device (via native_precisions).
    from skcam import LSTMClassifier
    from skcam.nn import native_precisions, resolve_device

    X, y = sequences
    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    for make in (lambda: StreamingLSTMClassifier(**TINY, device="cuda").fit(X, y),
                 lambda: LSTMClassifier(hidden_sizes=(4,), max_epochs=1, n_threads=1,
                                        device="cuda").fit(X[:, -20:], y[:, -1] == 1),
                 lambda: native_precisions("cuda:0")):
        with pytest.raises(ValueError, match="CUDA is not available.*Pass device='cpu'"):
            make()
    with pytest.raises(ValueError, match="not a torch device"):
        resolve_device("gpu0")


def test_float16_needs_cuda(sequences):
    X, y = sequences
    if CUDA:
        pytest.skip("CUDA present: float16 is allowed")
    with pytest.raises(ValueError, match="precision='float16' needs a CUDA device"):
        StreamingLSTMClassifier(**TINY, precision="float16").fit(X, y)


def test_bad_precision_is_refused(sequences):
    X, y = sequences
    with pytest.raises(ValueError, match="precision"):
        StreamingLSTMClassifier(**TINY, precision="float64").fit(X, y)


def test_stateful_tbptt_refuses_mixed_precision(sequences):
    # its chunked step runs its own backward, outside autocast and the loss scaler
    X, y = sequences
    with pytest.raises(ValueError, match="tbptt=5 trains in float32 only"):
        StreamingLSTMClassifier(**TINY, tbptt=5, precision="bfloat16").fit(X, y)


@needs_cuda
def test_cuda_stream_equals_the_sequence_and_matches_a_cpu_copy(sequences):
    X, y = sequences
    torch.backends.cuda.matmul.allow_tf32 = False
    torch.backends.cudnn.allow_tf32 = False
    net = StreamingLSTMClassifier(**TINY, device="cuda").fit(X, y)
    assert net.module_.mean.device.type == "cuda" and net.net_.device == "cuda"
    offline = net.predict_sequence_proba(X[:1])
    stream = net.stream()
    live = np.concatenate([stream.update(s).proba for s in X[0]])
    np.testing.assert_allclose(live, offline[0], atol=1e-5)
    # the same weights on the CPU give the same probabilities (float rounding)
    cpu = StreamingLSTMClassifier(**TINY).fit(X, y)
    cpu.net_.module_.load_state_dict({k: v.cpu() for k, v in net.module_.state_dict().items()})
    np.testing.assert_allclose(cpu.predict_sequence_proba(X[:1]), offline, atol=1e-4)


@needs_cuda
@pytest.mark.parametrize("precision", ["bfloat16", "float16"])
def test_cuda_mixed_precision_streaming_trains_with_clipped_gradients(sequences, precision):
    X, y = sequences
    ref = StreamingLSTMClassifier(**TINY, device="cuda").fit(X, y)
    net = StreamingLSTMClassifier(**TINY, device="cuda", precision=precision).fit(X, y)
    losses = net.net_.history[:, "train_loss"]
    assert np.isfinite(losses).all()
    assert np.abs(net.predict_sequence_proba(X[:2]) - ref.predict_sequence_proba(X[:2])).max() \
        < 0.05
