"""The recording's causal context: causal, metadata-free, the same offline and streamed."""

import numpy as np
import pytest
from conftest import PIPELINE_ARTEFACTS
from sklearn.linear_model import LogisticRegression
from sklearn.pipeline import Pipeline, make_pipeline
from sklearn.preprocessing import FunctionTransformer, StandardScaler
from sklearn.utils.estimator_checks import parametrize_with_checks

from skcam import HorizonLabeller, make_camera_pipeline, simulate_recordings
from skcam.context import RecordingContext
from skcam.datasets import Recording
from skcam.online import StreamingPredictor
from skcam.preprocessing import (
    ContextUnion,
    DwellFeatures,
    KinematicFilter,
    Windower,
    pipeline_context,
)

# Offline and streamed run the same recursions in the same order; what can differ between
# a chunk of 1 and of n samples is numpy's elementwise kernels (vector body or scalar
# tail: exp, hypot, division may differ by 1 ulp). A leaky integral with leak a carries
# such an error on with gain (1 - a) per step, so it sums to at most eps / a: for the
# slowest time constant (60 s at 50 Hz, a = 3.3e-4) 3000 eps = 7e-13. Ten times that:
TOL = dict(rtol=1e-11, atol=1e-11)


@pytest.fixture(scope="module")
def recordings():
    return simulate_recordings(n_experts=2, n_novices=1, duration=240.0, random_state=3)


@pytest.fixture(scope="module")
def busiest(recordings):
    return max(recordings, key=lambda r: len(HorizonLabeller().find_movements(r)))


def _truncated(rec, n, **changes):
    fields = dict(position=rec.position[:n], gripper=rec.gripper[:n], camera=rec.camera[:n],
                  fs=rec.fs, surgeon=rec.surgeon, expertise=rec.expertise, task=rec.task,
                  name=rec.name, metadata=rec.metadata)
    return Recording(**{**fields, **changes})


def test_streamed_sample_by_sample_equals_offline(busiest):
    ctx = RecordingContext()
    offline = ctx.transform(busiest)
    inputs = ctx.inputs(busiest)
    n = 4000  # 80 s: several camera movements (the timers restart), every integral warm
    stream = ctx.stream(busiest.fs, busiest.n_arms)
    live = np.concatenate([stream.update(inputs[k]) for k in range(n)])
    since = offline[:n, list(ctx.get_feature_names_out()).index("ctx_since_camera")]
    assert (since == 0).any() and since.max() > 5  # the camera moved, and stood still
    np.testing.assert_allclose(live, offline[:n], **TOL)
    # and in chunks of random sizes, to the end (also with the integrals restarting at
    # each camera movement: the restarts fall on the same samples whatever the chunks)
    restarting = RecordingContext(restart="camera")
    stream = restarting.stream(busiest.fs, busiest.n_arms)
    again = np.concatenate([stream.update(inputs[a:a + 13]) for a in range(0, n, 13)])
    np.testing.assert_allclose(again[:n], restarting.transform(busiest)[:n], **TOL)
    assert not np.allclose(again[:n], offline[:n])  # a control: restarting differs
    stream = ctx.stream(busiest.fs, busiest.n_arms)
    rng = np.random.default_rng(0)
    cuts = np.unique(np.r_[0, rng.integers(1, busiest.n_samples, 60), busiest.n_samples])
    chunked = np.concatenate([stream.update(inputs[a:b])
                              for a, b in zip(cuts[:-1], cuts[1:], strict=True)])
    np.testing.assert_allclose(chunked, offline, **TOL)
    assert stream.n_samples_seen_ == busiest.n_samples


def test_context_up_to_t_depends_on_nothing_after_t(busiest):
    ctx = RecordingContext()
    full = ctx.transform(busiest)
    for t in (2, 777, 5000):
        np.testing.assert_allclose(ctx.transform(_truncated(busiest, t)), full[:t], **TOL)
    # the future changed (the tools jump, the camera moves): the past stays
    t = 3000
    position = busiest.position.copy()
    position[t:] += 0.03
    camera = busiest.camera.copy()
    camera[t:] += np.linspace(0, 0.05, busiest.n_samples - t)[:, None]
    changed = ctx.transform(_truncated(busiest, busiest.n_samples, position=position,
                                       camera=camera))
    np.testing.assert_allclose(changed[:t], full[:t], **TOL)
    assert not np.allclose(changed[t + 50:], full[t + 50:])  # a control: it did change


def test_context_never_reads_metadata(busiest):
    ctx = RecordingContext()
    stripped = _truncated(busiest, busiest.n_samples, metadata={}, surgeon="X", expertise="?",
                          task="other", name="anonymous")
    assert busiest.metadata  # the simulator's ground truth was there
    np.testing.assert_array_equal(ctx.transform(stripped), ctx.transform(busiest))


def test_time_since_the_camera_moved_restarts_after_each_movement():
    # a still scene; the camera moves 2 cm over 1 s from sample 500 (10 s at 50 Hz)
    fs, n = 50.0, 1500
    position = np.tile([[0.01, 0.0, 0.1], [-0.01, 0.0, 0.1]], (n, 1, 1))
    camera = np.zeros((n, 3))
    s = np.linspace(0, 1, 50)
    camera[500:550, 0] = 0.02 * s ** 3 * (10 - 15 * s + 6 * s ** 2)
    camera[550:, 0] = 0.02
    rec = Recording(position=position, gripper=np.zeros((n, 2)), camera=camera, fs=fs)
    ctx = RecordingContext(time_constants=(1.0,))
    row = dict(zip(ctx.get_feature_names_out(), ctx.transform(rec).T, strict=True))
    since = row["ctx_since_camera"]
    assert since[499] == pytest.approx(499 / fs)  # since the start, before any movement
    moving = np.flatnonzero(since == 0)
    # flagged causally: late (filter and threshold) but within the movement's span + 0.3 s
    assert 500 < moving[1] < 550 and 540 < moving[-1] < 565
    assert since[-1] == pytest.approx((n - 1 - moving[-1]) / fs)
    # the tools never moved: idle all along, and the idle time the recording's age
    assert row["ctx_idle_time"][-1] == pytest.approx((n - 1) / fs)
    np.testing.assert_allclose(row["ctx_idle_tau1"], 1.0)


class _CameraMovementsSoFar:
    """An extra term: camera movements so far (what a personalisation term would read)."""

    names = ["ctx_camera_movements"]

    def start(self):
        return 0

    def update(self, signals, count):
        counts = count + np.cumsum(signals.camera_stopped)
        return counts[:, None], int(counts[-1]) if counts.size else count


def test_extra_terms_see_the_same_signals_offline_and_streamed(busiest):
    ctx = RecordingContext(time_constants=(3.0,), terms=(_CameraMovementsSoFar(),))
    assert ctx.get_feature_names_out()[-1] == "ctx_camera_movements"
    offline = ctx.transform(busiest)
    stream = ctx.stream(busiest.fs, busiest.n_arms)
    inputs = ctx.inputs(busiest)
    live = np.concatenate([stream.update(inputs[a:a + 7]) for a in range(0, 2996, 7)])
    np.testing.assert_array_equal(live[:, -1], offline[:live.shape[0], -1])
    detected = len(HorizonLabeller().find_movements(busiest))
    assert abs(offline[-1, -1] - detected) <= 2  # the causal detector finds them too
    with pytest.raises(ValueError, match="needs names, start"):
        RecordingContext(terms=(object(),)).get_feature_names_out()


def test_bad_parameters_and_inputs_are_refused():
    with pytest.raises(ValueError, match="time_constants must be distinct positive"):
        RecordingContext(time_constants=(1.0, -3.0)).get_feature_names_out()
    with pytest.raises(ValueError, match="quantities must be distinct names"):
        RecordingContext(quantities=("offcentre", "nope")).get_feature_names_out()
    with pytest.raises(ValueError, match="working arms"):
        RecordingContext(working_arms=("psm1", "psm4")).stream(50.0, 2)
    stream = RecordingContext().stream(50.0, 2)
    with pytest.raises(ValueError, match="11 columns"):
        stream.update(np.zeros((3, 8)))
    with pytest.raises(ValueError, match="finite"):
        stream.update(np.full((1, 11), np.nan))
    assert stream.n_samples_seen_ == 0
    with pytest.raises(ValueError, match="reads a Recording"):
        RecordingContext().transform(np.zeros((10, 11)))


# --- the labeller and the pipelines -----------------------------------------------------

def test_the_labeller_appends_the_context_and_keeps_the_anchors(recordings):
    ctx = RecordingContext(time_constants=(1.0, 30.0))
    plain = HorizonLabeller(history=2.0, negatives_per_positive=5, random_state=0)
    with_ctx = HorizonLabeller(history=2.0, negatives_per_positive=5, random_state=0,
                               context=ctx)
    X, y, groups = plain.fit_resample(recordings)
    Xc, yc, groups_c = with_ctx.fit_resample(recordings)
    k = ctx.n_channels
    np.testing.assert_array_equal(yc, y)
    np.testing.assert_array_equal(with_ctx.anchors_.anchor_index, plain.anchors_.anchor_index)
    np.testing.assert_array_equal(Xc[:, :, :-k], X)
    assert with_ctx.channel_names_[-k:] == list(ctx.get_feature_names_out())
    assert Xc.fs == 50.0
    # each window's context is the recording's at those samples
    for rec in recordings:
        full = ctx.transform(rec).astype(np.float32)
        rows = np.flatnonzero(with_ctx.anchors_.recording == rec.name)
        for i in rows[:: max(1, rows.size // 5)]:
            a = with_ctx.anchors_.anchor_index[i]
            np.testing.assert_array_equal(Xc[i, :, -k:], full[a - 100:a])
    # label() keeps the layout
    X_new, *_ = with_ctx.label(recordings[:1])
    assert X_new.shape[2] == Xc.shape[2]


def _small_context_pipeline(ctx):
    kinematics = make_pipeline(KinematicFilter(), Windower(duration=1.0), DwellFeatures())
    return Pipeline([("context", ContextUnion(kinematics, context=ctx)),
                     ("scale", StandardScaler()),
                     ("classifier", LogisticRegression(C=0.1, max_iter=2000,
                                                       class_weight="balanced"))])


def test_context_union_splits_the_channels_and_joins_the_context(recordings):
    ctx = RecordingContext(time_constants=(10.0,))
    lab = HorizonLabeller(history=2.0, negatives_per_positive=3, random_state=0, context=ctx)
    X, y, _ = lab.fit_resample(recordings)
    k = ctx.n_channels
    kinematics = make_pipeline(KinematicFilter(), Windower(duration=1.0), DwellFeatures())
    alone = kinematics.fit(X[:, :, :-k], y).transform(X[:, :, :-k])
    last = ContextUnion(kinematics, context=ctx).fit(X, y).transform(X)
    np.testing.assert_allclose(last[:, :-k], alone)
    np.testing.assert_array_equal(last[:, -k:], X[:, -1, -k:])
    drop = ContextUnion(kinematics, context=ctx, output="drop").fit(X, y)
    np.testing.assert_allclose(drop.transform(X), alone)
    seq = ContextUnion(make_pipeline(KinematicFilter(), Windower(duration=0.5)),
                       context=ctx, output="window").fit(X, y)
    out = seq.transform(X)
    assert out.shape == (X.shape[0], 25, 21 + k)
    np.testing.assert_array_equal(out[:, :, -k:], X[:, -25:, -k:])
    assert list(seq.get_feature_names_out()[-k:]) == list(ctx.get_feature_names_out())
    with pytest.raises(ValueError, match=r"HorizonLabeller\(context=...\)"):
        ContextUnion(kinematics, context=ctx).fit(X[:, :, :4], y)
    with pytest.raises(ValueError, match="output='window' for sequences"):
        ContextUnion(make_pipeline(Windower()), context=ctx).fit(X, y).transform(X)


def test_streaming_predictor_computes_the_context_live_as_the_labeller(recordings, busiest):
    ctx = RecordingContext(time_constants=(3.0, 30.0))
    lab = HorizonLabeller(history=2.0, negatives_per_positive=5, random_state=0, context=ctx)
    X, y, _ = lab.fit_resample(recordings)
    pipe = _small_context_pipeline(ctx).fit(X, y)
    stream = StreamingPredictor(pipe, hop=1)
    assert stream.context_ is ctx and stream.n_inputs_ == 12 + 3
    # offline: the labeller's windows, through the pipeline
    rows = np.flatnonzero(lab.anchors_.recording == busiest.name)
    anchors = lab.anchors_.anchor_index[rows]
    offline = pipe.predict_proba(X[rows])[:, 1]
    trace = stream.predict_recording(busiest)
    np.testing.assert_allclose(trace.proba[anchors - 100], offline, rtol=1e-6, atol=1e-9)
    # streamed sample by sample, then in chunks: the same as the trace
    inputs = ctx.inputs(busiest)
    n = anchors[anchors < 3000].max() + 1 if (anchors < 3000).any() else 3000
    live = [stream.update(inputs[k]) for k in range(n)]
    proba = np.concatenate([r.proba for r in live])
    np.testing.assert_allclose(proba, trace.proba[:proba.size], rtol=1e-6, atol=1e-9)
    # a rejected chunk leaves the live context unchanged
    bad = inputs[n:n + 10].copy()
    bad[4, -1] = np.nan
    with pytest.raises(ValueError, match="holds NaN"):
        stream.update(bad)
    rest = stream.update(inputs[n:n + 400])
    np.testing.assert_allclose(rest.proba, trace.proba[n - 99:n - 99 + 400], rtol=1e-6,
                               atol=1e-9)
    with pytest.raises(ValueError, match="15 channels"):
        stream.update(busiest.raw_channels()[:3])


def test_a_pipeline_trained_without_the_context_streams_raw_channels(recordings):
    X, y, _ = HorizonLabeller(history=2.0, negatives_per_positive=3,
                              random_state=0).fit_resample(recordings)
    pipe = make_pipeline(KinematicFilter(), Windower(duration=1.0), DwellFeatures(),
                         LogisticRegression(max_iter=500)).fit(X, y)
    stream = StreamingPredictor(pipe)
    assert stream.context_ is None and stream.n_inputs_ == 12
    with pytest.raises(ValueError, match="not 4 per arm"):
        StreamingPredictor(pipe, context=RecordingContext(time_constants=(1.0,)))


def test_the_factory_models_read_the_default_context():
    for name in ("context-hgb", "context-lstm"):
        ctx = pipeline_context(make_camera_pipeline(name))
        assert list(ctx.get_feature_names_out()) == list(
            RecordingContext().get_feature_names_out())
    assert pipeline_context(make_camera_pipeline("dwell-hgb")) is None


def test_context_hgb_is_at_chance_when_camera_timing_ignores_the_kinematics():
    # the negative control: coupling 0, leave-one-surgeon-out; the grouped balanced
    # accuracy of the pooled held-out predictions within 2 SE of 0.5, SE = 0.25
    # sqrt(1/n_pos + 1/n_neg) (each rate a binomial proportion at p = 0.5)
    from sklearn.metrics import balanced_accuracy_score
    from sklearn.model_selection import LeaveOneGroupOut
    from threadpoolctl import threadpool_limits

    recs = simulate_recordings(n_experts=2, n_novices=2, duration=300.0, coupling=0.0,
                               random_state=0)
    pipe = make_camera_pipeline("context-hgb", random_state=0)
    lab = HorizonLabeller(history=2.0, negatives_per_positive=5, random_state=0,
                          context=pipeline_context(pipe))
    X, y, groups = lab.fit_resample(recs)
    pred = np.empty_like(y)
    with threadpool_limits(1):
        for train, test in LeaveOneGroupOut().split(X, y, groups):
            pred[test] = make_camera_pipeline("context-hgb", random_state=0).fit(
                X[train], y[train]).predict(X[test])
    se = 0.25 * np.sqrt(1 / y.sum() + 1 / (y == 0).sum())
    assert abs(balanced_accuracy_score(y, pred) - 0.5) < 2 * se


# sklearn's checks: 2-D (n, T) rows made into two arms' raw channels and the context's
_CTX = RecordingContext(time_constants=(1.0,), quantities=("offcentre",))


class _WithContextChannels:
    def __call__(self, X):
        raw = [X, X ** 2, X + 1, X * 0, -X, X, X - 1, X * 0]
        return np.stack(raw + [X * (j + 1) for j in range(_CTX.n_channels)], axis=-1)

    def __repr__(self):
        return "with_context_channels"


@parametrize_with_checks(
    [make_pipeline(FunctionTransformer(_WithContextChannels(), validate=True),
                   ContextUnion(DwellFeatures(channel_names="raw"), context=_CTX))],
    expected_failed_checks=lambda e: PIPELINE_ARTEFACTS,
)
def test_sklearn_compatible(estimator, check):
    check(estimator)
