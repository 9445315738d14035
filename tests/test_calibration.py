"""Tests for BaseRateCalibrator: streamed probabilities at the stream's base rate."""

import numpy as np
import pytest
from sklearn.linear_model import LogisticRegression
from sklearn.pipeline import make_pipeline
from sklearn.utils.estimator_checks import parametrize_with_checks

from skcam import HorizonLabeller, KinematicFilter, Windower, simulate_recordings
from skcam.baselines import WindowFeatures
from skcam.metrics import event_curve, recall_at
from skcam.online import BaseRateCalibrator, StreamingPredictor, recording_traces, trace_targets

HORIZON = 1.0


@parametrize_with_checks([BaseRateCalibrator(), BaseRateCalibrator("isotonic")])
def test_sklearn_compatible(estimator, check):
    check(estimator)


@pytest.fixture(scope="module")
def split_traces():
    """A balanced window model's traces on validation and held-out surgeons."""
    # one expert and one novice per split: experts move the camera more often, so the
    # validation and held-out streams share a base rate only with the same mix. Simulator
    # v2: every surgeon of a level has the same expected rate, so the splits' base rates
    # differ only by Poisson noise (the bound below); v3's surgeons differ in rate
    # (between-surgeon CV 0.3-0.5), which no calibrator fitted on others can know.
    recs = simulate_recordings(n_experts=3, n_novices=3, duration=240.0, random_state=1,
                               version=2)
    by = {}
    for rec in recs:
        by.setdefault(rec.surgeon, []).append(rec)
    experts = sorted(s for s in by if s.startswith("E"))
    novices = sorted(s for s in by if s.startswith("N"))
    train, validation, held_out = ([*by[e], *by[n]] for e, n in zip(experts, novices,
                                                                    strict=True))
    X, y, _ = HorizonLabeller(history=1.0, negatives_per_positive=1,
                              random_state=0).fit_resample(train)  # 1:1, as the members
    pipe = make_pipeline(KinematicFilter(mode="causal"), Windower(0.5), WindowFeatures(),
                         LogisticRegression(max_iter=1000)).fit(X, y)
    stream = StreamingPredictor(pipe, hop=5)
    return recording_traces(stream, validation), recording_traces(stream, held_out)


@pytest.mark.parametrize("method", ["prior", "sigmoid", "isotonic"])
def test_calibrated_mean_matches_the_held_out_base_rate(split_traces, method):
    validation, held_out = split_traces
    cal = BaseRateCalibrator(method).fit_traces(validation, horizon=HORIZON)
    p_test, y_test = trace_targets(held_out, horizon=HORIZON)
    base_rate = y_test.mean()
    # Ticks are correlated within a movement (every tick of the last second before an
    # onset is positive), so a base rate is as uncertain as the number of movements
    # behind it: a Poisson count gives a relative sd of 1 / sqrt(n). Validation and
    # held-out base rates then differ by a relative sd of sqrt(1/n_val + 1/n_test): 3 sd.
    n_val = sum(len(tr.movements) for tr in validation)
    n_test = sum(len(tr.movements) for tr in held_out)
    tolerance = 3 * base_rate * np.sqrt(1 / n_val + 1 / n_test)
    assert abs(cal.transform(p_test).mean() - base_rate) < tolerance
    # the balanced model itself is far off: the test can fail
    assert abs(p_test.mean() - base_rate) > 3 * tolerance


def test_prior_shift_keeps_the_ranking_and_the_event_curve(split_traces):
    validation, held_out = split_traces
    cal = BaseRateCalibrator("prior").fit_traces(validation, horizon=HORIZON)
    t, p, m = held_out[0].time, held_out[0].proba, held_out[0].movements
    q = cal.transform(p)
    assert np.all(np.diff(q[np.argsort(p)]) >= 0)
    raw, calibrated = event_curve([(t, p, m)]), event_curve([(t, q, m)])
    assert recall_at(calibrated, 1.0) == pytest.approx(recall_at(raw, 1.0))
    # the fitted shift has the sign of the theoretical one: a rarer event than 1:1
    assert cal.offset_ < 0 and cal.theoretical_offset_ < 0


def test_streaming_predictor_emits_calibrated_probabilities(split_traces, small_recordings):
    validation, _ = split_traces
    rec = small_recordings[0]
    X, y, _ = HorizonLabeller(history=1.0, random_state=0).fit_resample(small_recordings)
    pipe = make_pipeline(KinematicFilter(mode="causal"), Windower(0.5), WindowFeatures(),
                         LogisticRegression(max_iter=1000)).fit(X, y)
    cal = BaseRateCalibrator().fit_traces(validation, horizon=HORIZON)
    raw = StreamingPredictor(pipe, hop=10).predict_recording(rec).proba
    trace = StreamingPredictor(pipe, hop=10, calibration=cal).predict_recording(rec)
    np.testing.assert_allclose(trace.calibrated, cal.transform(raw))
    np.testing.assert_array_equal(trace.proba, raw)  # proba: the pipeline's, before it


def test_bad_input_is_rejected():
    with pytest.raises(ValueError, match=r"probabilities in \[0, 1\]"):
        BaseRateCalibrator().fit([0.2, 1.5], [0, 1])
    with pytest.raises(ValueError, match="both values"):
        BaseRateCalibrator().fit([0.2, 0.5], [0, 0])
    with pytest.raises(ValueError, match="1-D or one column"):
        BaseRateCalibrator().fit(np.zeros((4, 2)), [0, 1, 0, 1])


@pytest.mark.parametrize("method", ["prior", "isotonic"])
def test_fitted_calibrator_saves_and_loads(tmp_path, method):
    pytest.importorskip("skops")
    from skcam.persistence import load_model, save_model

    rng = np.random.default_rng(0)
    p = rng.random(500)
    cal = BaseRateCalibrator(method).fit(p, (rng.random(500) < p / 4).astype(int))
    loaded = load_model(save_model(cal, tmp_path / "calibrator.skcam"))
    np.testing.assert_array_equal(loaded.transform(p), cal.transform(p))
