"""skcam.workflow: the grouped comparison with the references, and the deployable bundle."""

import math
import warnings
import zipfile

import numpy as np
import pytest

from skcam import simulate_recordings
from skcam.labelling import HorizonLabeller
from skcam.metrics import pool_event_scores, rate_matched_alarm_recall
from skcam.online import AlarmPolicy
from skcam.persistence import model_info
from skcam.workflow import (
    CameraModel,
    ModelComparison,
    compare_models,
    fit_camera_model,
    load_camera_model,
    save_camera_model,
)

pytestmark = pytest.mark.filterwarnings("ignore::RuntimeWarning",
                                        "ignore:Recording .* skipped:UserWarning")

MODEL = "geometry-logreg"  # a balanced logistic regression on geometry summaries: ~1 s


@pytest.fixture(scope="module")
def recordings():
    return simulate_recordings(n_experts=2, n_novices=1, duration=120.0, random_state=0)


def _labeller(**kw):
    return HorizonLabeller(history=2.0, negatives_per_positive=5, random_state=0, **kw)


@pytest.fixture(scope="module")
def comparison(recordings):
    return compare_models(recordings, MODEL, labeller=_labeller(), hop=10)


@pytest.fixture(scope="module")
def bundle(recordings):
    return fit_camera_model(recordings, MODEL, labeller=_labeller(), hop=10)


def test_every_row_is_scored_on_the_same_windows_and_movements(comparison):
    rows = {r["model"]: r for r in comparison.rows}
    assert list(rows) == [MODEL, "reactive tracking rule", "stratified guess",
                          "random alarms, rate-matched"]
    assert comparison.folds == [["E1"], ["E2"], ["N1"]]  # leave one surgeon out
    windowed = [r for r in comparison.rows if r["confusion"] is not None]
    assert len(windowed) == 3
    for row in windowed:
        table = np.asarray(row["confusion"])
        assert table.sum() == comparison.n_windows
        assert table[0].sum() == table[1].sum()  # balanced: as many negatives as positives
        assert math.isclose(row["accuracy"], (row["tpr"] + row["tnr"]) / 2)
        assert math.isclose(row["accuracy_se"],
                            math.sqrt(row["accuracy"] * (1 - row["accuracy"]) / table.sum()))
    # a stratified guess has no trace, random alarms no windows
    assert all(math.isnan(v) for v in rows["stratified guess"]["recall"].values())
    assert math.isnan(rows["random alarms, rate-matched"]["accuracy"])
    # the same held-out movements for the model and the tracking rule
    traces = comparison.traces
    assert {len(t) for t in traces.values()} == {6}
    for a, b in zip(traces[MODEL], traces["reactive tracking rule"], strict=True):
        np.testing.assert_array_equal(a.movements, b.movements)
        np.testing.assert_array_equal(a.time, b.time)


def test_random_alarms_row_is_rate_matched_on_the_held_out_traces(comparison):
    row = comparison.row("random alarms, rate-matched")
    for rate in comparison.rates:
        expected = rate_matched_alarm_recall(comparison.traces[MODEL], rate)
        assert row["recall"][f"{rate:g}"] == pytest.approx(expected)


def test_policy_of_each_fold_is_fitted_on_the_other_folds_traces_only(comparison):
    # Recomputed by hand: fold k's policy sees the held-out traces of the other folds.
    traces = comparison.traces[MODEL]
    # traces follow the folds, each fold's recordings in order: 2 recordings per surgeon
    per_fold = [traces[2 * k:2 * k + 2] for k in range(3)]
    assert [len(f) for f in comparison.fold_traces[MODEL]] == [2, 2, 2]
    for a, b in zip(per_fold, comparison.fold_traces[MODEL], strict=True):
        assert all(x is y for x, y in zip(a, b, strict=True))
    scores = []
    for k in range(3):
        fitting = [t for j in range(3) if j != k for t in per_fold[j]]
        policy = AlarmPolicy(target_rate=1.0).fit(fitting)
        scores.append(policy.score(per_fold[k]))
    got = comparison.row(MODEL)["policy"]
    assert got["per_fold"] == pytest.approx([s.false_alarms_per_minute for s in scores])
    assert got["false_alarms_per_minute"] == pytest.approx(
        pool_event_scores(scores).false_alarms_per_minute)


def test_format_prints_the_papers_table_beside_the_references(comparison):
    text = comparison.format()
    for needle in ("accuracy", "TPR", "TNR", "@0.5/min", "@1/min", "@2/min",
                   "reactive tracking rule", "stratified guess", "random alarms, rate-matched",
                   "Predicted class", "policy @1/min"):
        assert needle in text
    row = comparison.row(MODEL)
    assert f"{row['accuracy']:.3f}" in text
    # JSON-plain summary rebuilds the same table (skcam info prints it from the card)
    import json

    plain = json.loads(json.dumps(comparison.to_dict(), allow_nan=False))
    assert ModelComparison(**plain).format(confusion=False) == comparison.format(
        confusion=False)


def test_window_rows_carry_the_auc_of_their_probabilities(comparison):
    # the stratified guess's probabilities are its 0/1 predictions: the AUC of a binary
    # score is (TPR + TNR) / 2, its accuracy on balanced windows
    guess = comparison.row("stratified guess")
    assert math.isclose(guess["auc"], guess["accuracy"])
    assert 0.5 < comparison.row(MODEL)["auc"] <= 1.0
    assert math.isnan(comparison.row("random alarms, rate-matched")["auc"])


def test_bad_arguments_are_named(recordings):
    with pytest.raises(ValueError, match="Unknown references"):
        compare_models(recordings, MODEL, references=("coin",))
    with pytest.raises(ValueError, match="at least 2 groups"):
        compare_models([r for r in recordings if r.surgeon == "E1"], MODEL,
                       labeller=_labeller())
    with pytest.raises(ValueError, match="rates must be positive"):
        compare_models(recordings, MODEL, rates=(0.0,))
    with pytest.raises(ValueError, match="cv=9 folds"):
        compare_models(recordings, MODEL, labeller=_labeller(), cv=9)
    # n_jobs=0 has no meaning: refused before the labelling, not by joblib after it
    for bad in (0, 1.5, True):
        with pytest.raises(ValueError, match=f"n_jobs must be .* got {bad!r}"):
            compare_models(recordings, MODEL, labeller=_labeller(), n_jobs=bad)


def test_ceiling_row_needs_and_uses_the_ground_truth(recordings):
    from sklearn.model_selection import GroupShuffleSplit

    res = compare_models(recordings, MODEL, labeller=_labeller(movements="metadata"),
                         cv=GroupShuffleSplit(n_splits=1, test_size=1, random_state=0),
                         event_level=False, references=("tracking",), ceiling=True)
    ceiling = res.row("Bayes ceiling (oracle)")
    assert 0.5 < ceiling["accuracy"] <= 1.0 and 0.5 < ceiling["auc"] <= 1.0
    assert res.policy_rate is None and res.n_onsets is None
    from skcam.datasets import Recording

    real = [Recording(position=r.position, gripper=r.gripper, camera=r.camera, fs=r.fs,
                      surgeon=r.surgeon, task=r.task, name=r.name) for r in recordings]
    with pytest.raises(ValueError, match="simulated recordings"):
        compare_models(real, MODEL, labeller=_labeller(), event_level=False, ceiling=True)


def test_bundle_streams_what_it_predicts_offline(bundle, recordings):
    model, _ = bundle
    # the recording with the most alarms, so that the comparison has alarms to compare
    rec = max(recordings, key=lambda r: int(model.predict_recording(r).alarm.sum()))
    offline = model.predict_recording(rec)
    assert offline.alarm.any() and offline.moving.any()
    stream = model.streaming_predictor()
    movements = model.movements(rec)
    from skcam.metrics import movement_mask

    moving = movement_mask((np.arange(rec.n_samples) + 1) / rec.fs, movements)
    raw = rec.raw_channels()
    times, proba, alarms = [], [], []
    for i in range(0, rec.n_samples, 37):  # chunks that straddle the ticks
        out = stream.update(raw[i:i + 37], moving=moving[i:i + 37])
        times.append(out.time)
        proba.append(out.calibrated)
        alarms.append(out.alarm)
    np.testing.assert_allclose(np.concatenate(times), offline.time)
    np.testing.assert_allclose(np.concatenate(proba), offline.calibrated, rtol=0, atol=1e-6)
    np.testing.assert_array_equal(np.concatenate(alarms), offline.alarm)


def test_bundle_holds_the_policy_fitted_on_cross_fitted_traces(bundle):
    model, comparison = bundle
    traces = comparison.traces[MODEL]
    calibrated = [(t.time, model.calibration.transform(t.proba), t.movements) for t in traces]
    refit = AlarmPolicy(target_rate=1.0).fit(calibrated)
    assert model.policy.threshold_ == refit.threshold_
    assert model.policy.false_alarms_per_minute_ <= 1.0
    card = model.card
    assert card["folds"] == comparison.folds and card["data"]["recordings"] == 6
    assert card["policy"]["held_out"]["per_fold"] == pytest.approx(
        comparison.row(MODEL)["policy"]["per_fold"])
    assert card["labeller"]["history"] == 2.0 and card["hop"] == 10


def test_bundle_round_trip_is_signed_and_refuses_tampering(bundle, recordings, tmp_path):
    model, _ = bundle
    path = save_camera_model(model, tmp_path / "m.skcam", key="k1-0123456789abcdef")
    loaded = load_camera_model(path, key="k1-0123456789abcdef")
    rec = recordings[0]
    np.testing.assert_array_equal(loaded.predict_recording(rec).calibrated,
                                  model.predict_recording(rec).calibrated)
    assert model_info(path, key="k1-0123456789abcdef")["metadata"]["card"] == model.card
    with pytest.raises(ValueError, match="does not match this key"):
        load_camera_model(path, key="other-0123456789abcdef")
    unsigned = save_camera_model(model, tmp_path / "u.skcam")
    with pytest.raises(ValueError, match="not signed"):
        load_camera_model(unsigned, key="k1-0123456789abcdef")
    # a byte changed in the manifest (the card) is caught by the digest and the HMAC
    tampered = tmp_path / "t.skcam"
    with zipfile.ZipFile(path) as src, zipfile.ZipFile(tampered, "w") as dst:
        for info in src.infolist():
            data = src.read(info)
            if info.filename == "manifest.json":
                data = data.replace(b'"recordings": 6', b'"recordings": 7')
            dst.writestr(info, data)
    with pytest.raises(ValueError, match="modified"):
        load_camera_model(tampered, key="k1-0123456789abcdef")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with pytest.raises(ValueError, match="modified"):
            model_info(tampered)


def test_a_plain_pipeline_file_is_not_a_camera_model(tmp_path, bundle):
    from skcam.persistence import save_model

    path = save_model(bundle[0].pipeline, tmp_path / "p.skcam")
    with pytest.raises(ValueError, match="not a camera model"):
        load_camera_model(path)
    with pytest.raises(ValueError, match="saves a CameraModel"):
        save_camera_model(bundle[0].pipeline, tmp_path / "q.skcam")
    with pytest.raises(ValueError, match="no pipeline"):
        CameraModel().streaming_predictor()


def test_grid_search_is_nested_in_every_fold_and_refit_on_everything(recordings):
    from skcam import camera_model_grid, register_camera_model
    from skcam._factory import _geometry_logreg

    register_camera_model("test-grid-logreg", _geometry_logreg, default_duration=1.0,
                          description="x", grid={"classifier__C": [0.1, 1.0]}, overwrite=True)
    assert camera_model_grid("test-grid-logreg") == {"classifier__C": [0.1, 1.0]}
    model, comparison = fit_camera_model(
        recordings, "test-grid-logreg", labeller=HorizonLabeller(
            history=1.0, negatives_per_positive=5, random_state=0), hop=10, grid=True)
    chosen = comparison.row("test-grid-logreg")["best_params"]
    assert len(chosen) == 3  # one search per fold, on its two training surgeons
    for params in chosen + [model.card["best_params"]]:
        assert params["classifier__C"] in (0.1, 1.0)
        assert params["window__duration"] in (0.5, 1.0)  # durations up to the history
    final = model.pipeline
    assert final.named_steps["window"].duration == model.card["best_params"][
        "window__duration"]
    with pytest.raises(ValueError, match="grid must be a dict"):
        register_camera_model("test-bad-grid", _geometry_logreg, default_duration=1.0,
                              description="x", grid={"classifier__C": []})


def test_save_model_metadata_goes_into_the_signed_manifest(tmp_path):
    # skcam.persistence.save_model(metadata=...): what skcam info reads without a build
    from skcam.persistence import save_model
    from skcam.preprocessing import ZScore

    path = save_model(ZScore(), tmp_path / "z.skcam", key="k-0123456789abcdef",
                      metadata={"card": {"a": [1]}})
    assert model_info(path, key="k-0123456789abcdef")["metadata"] == {"card": {"a": [1]}}
    assert "metadata" not in model_info(save_model(ZScore(), tmp_path / "y.skcam"))
    for bad in ({"x": float("nan")}, {"x": object()}, ["not", "a", "dict"]):
        with pytest.raises(ValueError, match="metadata must be"):
            save_model(ZScore(), tmp_path / "w.skcam", metadata=bad)


def test_bundle_predicts_recordings_without_movements_or_camera(bundle, recordings):
    from skcam.datasets import Recording

    model, _ = bundle
    rec = recordings[0]
    still = Recording(position=rec.position, gripper=rec.gripper, fs=rec.fs, name="still",
                      camera=np.zeros_like(rec.camera))  # a camera that never moves
    trace = model.predict_recording(still)
    assert trace.movements.shape == (0, 2) and not trace.moving.any()
    blind = Recording(position=rec.position, gripper=rec.gripper, fs=rec.fs, name="blind",
                      camera=np.zeros_like(rec.camera), metadata={"labelled": False})
    trace = model.predict_recording(blind)
    assert trace.movements is None and trace.moving is None
    assert trace.alarm.shape == trace.time.shape


def test_card_and_file_manifest_record_the_same_versions(bundle, tmp_path):
    # Three helpers had recorded versions, disagreeing: the card lacked torch, skorch
    # and skops, which the file manifest had (issue 29); now one, library_versions.
    import importlib.metadata

    from skcam.utils import library_versions

    model, _ = bundle
    path = save_camera_model(model, tmp_path / "v.skcam")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        info = model_info(path)
    assert info["versions"] == model.card["versions"] == library_versions()
    assert model.card["versions"]["torch"] == importlib.metadata.version("torch")


def test_every_predict_recording_returns_one_shape(bundle, recordings):
    """CameraModel, StreamingPredictor and StreamingLSTMClassifier: the same Bunch keys,
    every key present whatever the predictor has (skcam.metrics.recording_trace)."""
    from skcam.metrics import recording_trace
    from skcam.nn import StreamingLSTMClassifier, make_step_sequences
    from skcam.online import StreamingPredictor

    model, _ = bundle
    rec = recordings[0]
    moves = model.movements(rec)
    X, y, _ = make_step_sequences(recordings[:2], length=100, burn_in=20)
    net = StreamingLSTMClassifier(hidden_sizes=(4,), max_epochs=1, n_threads=1,
                                  random_state=0).fit(X, y)
    traces = {"CameraModel": model.predict_recording(rec),
              "StreamingPredictor": StreamingPredictor(model.pipeline, hop=model.hop)
              .predict_recording(rec, movements=moves),
              "StreamingLSTMClassifier": net.predict_recording(rec, movements=moves)}
    keys = set(recording_trace([1], 50.0, [0.5]))
    assert keys == {"anchor_index", "time", "proba", "calibrated", "alarm", "moving",
                    "movements"}
    for name, trace in traces.items():
        assert set(trace) == keys, name
        n = trace.time.size
        assert trace.anchor_index.dtype.kind == "i" and trace.alarm.dtype == bool, name
        assert trace.proba.shape == trace.calibrated.shape == trace.moving.shape == (n,), name
        np.testing.assert_allclose(trace.time, trace.anchor_index / rec.fs)
        np.testing.assert_allclose(trace.movements, moves)
    # the model's probability before its calibration, the same pipeline either way
    np.testing.assert_allclose(traces["CameraModel"].proba,
                               traces["StreamingPredictor"].proba, atol=1e-6)
    np.testing.assert_allclose(traces["CameraModel"].calibrated,
                               model.calibration.transform(traces["CameraModel"].proba))
