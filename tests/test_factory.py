"""Tests for skcam.make_camera_pipeline: every named model from raw histories."""

import numpy as np
import pytest
from sklearn.base import clone

import skcam
from skcam import camera_model_names, make_camera_pipeline, register_camera_model
from skcam.datasets import simulate_recordings
from skcam.labelling import HorizonLabeller

BUILT_IN = ("best", "lstm-ensemble", "paper", "minirocket", "features-logreg", "features-hgb",
            "geometry-logreg", "dwell-logreg", "dwell-hgb")


@pytest.fixture(scope="module")
def histories():
    # ~80 positives: gradient boosting's leaves need 20 samples (16 left it unsplit)
    recs = simulate_recordings(n_experts=2, n_novices=1, duration=240.0, random_state=0)
    X, y, groups = HorizonLabeller(history=1.5, negatives_per_positive=3,
                                   random_state=0).fit_resample(recs)
    return X, y, groups


def test_every_built_in_name_is_listed():
    assert set(BUILT_IN) <= set(camera_model_names())
    assert list(camera_model_names())[0] == "best"


@pytest.mark.parametrize("model", BUILT_IN)
def test_each_model_is_an_unfitted_pipeline_with_predict_proba(model):
    pipe = make_camera_pipeline(model, random_state=0)
    assert hasattr(pipe, "predict_proba")
    assert not hasattr(pipe.steps[-1][1], "classes_")
    clone(pipe)  # sklearn-clonable


def test_best_is_the_documented_choice():
    best = make_camera_pipeline("best", random_state=0)
    chosen = make_camera_pipeline(skcam._factory.BEST_MODEL, random_state=0)
    assert repr(best) == repr(chosen)


@pytest.mark.parametrize("model", ["features-logreg", "features-hgb", "geometry-logreg"])
def test_classical_models_fit_raw_histories_longer_than_their_window(histories, model):
    X, y, _ = histories
    pipe = make_camera_pipeline(model, random_state=0).fit(X, y)
    proba = pipe.predict_proba(X)
    assert proba.shape == (len(X), 2)
    np.testing.assert_allclose(proba.sum(axis=1), 1.0)
    # a history of 1.5 s, a window of 1 s: the window step kept the last 50 samples
    assert pipe.named_steps["window"].n_timesteps_out_ == 50
    again = make_camera_pipeline(model, random_state=0).fit(X, y)
    np.testing.assert_array_equal(again.predict_proba(X), proba)


@pytest.mark.parametrize("model", ["dwell-logreg", "dwell-hgb"])
def test_dwell_models_choose_two_second_windows(histories, model):
    X, y, _ = histories
    pipe = make_camera_pipeline(model, random_state=0)
    assert pipe.named_steps["window"].duration == 2.0
    # a 1.5-s history is shorter than the model's own 2-s window: a clear error, never a crop
    with pytest.raises(ValueError, match="longer history"):
        pipe.fit(X, y)
    short = make_camera_pipeline(model, duration=1.0, random_state=0).fit(X, y)
    features = list(short.named_steps["features"].get_feature_names_out())
    assert any("offcentre_r0.2_tau3" in f for f in features)
    assert any("wp_travel_2s" in f for f in features)
    proba = short.predict_proba(X)
    np.testing.assert_allclose(proba.sum(axis=1), 1.0)
    # the dwell summaries carry signal on the training data: positives score higher
    assert proba[y == 1, 1].mean() > proba[y == 0, 1].mean()


def test_lstm_ensemble_fits_with_its_shared_validation_set(histories):
    X, y, groups = histories
    pipe = make_camera_pipeline("lstm-ensemble", duration=0.5, random_state=0)
    pipe.set_params(classifier__n_estimators=2, classifier__estimator__max_epochs=2)
    pipe.fit(X, y, classifier__groups=groups)
    ens = pipe.named_steps["classifier"]
    assert ens.validation_samples_.size > 0
    assert ens.n_features_in_ == 25  # 0.5 s at 50 Hz
    assert pipe.predict_proba(X[:5]).shape == (5, 2)


def test_lstm_ensemble_defaults_are_those_the_grouped_search_chose():
    # benchmarks/search_lstm.py ranked these first (user guide, "The LSTM ensemble's
    # defaults"); a change here must come with a new search and new docs
    pipe = make_camera_pipeline("lstm-ensemble")
    geometry = pipe.named_steps["geometry"]
    assert isinstance(geometry, skcam.preprocessing.CameraGeometry)
    assert geometry.output == "channels"
    assert pipe.named_steps["window"].duration == 1.0
    ens = pipe.named_steps["classifier"]
    assert (ens.n_estimators, ens.voting, ens.validation) == (5, "soft", "shared")
    member = ens.estimator
    assert (member.hidden_sizes, member.lr, member.max_epochs, member.patience) == (
        (32,), 3e-3, 30, 4)
    assert member.class_weight is None  # balanced members: class weights would all be 1


def test_paper_model_is_the_paper_configuration():
    ens = make_camera_pipeline("paper").named_steps["classifier"]
    assert ens.n_estimators == 15 and ens.voting == "hard"
    assert ens.estimator.hidden_sizes == (1100, 300)
    assert make_camera_pipeline("paper").named_steps["window"].duration == 1.0
    assert make_camera_pipeline("paper", duration=2.0).named_steps["window"].duration == 2.0


def test_unknown_model_lists_the_valid_names():
    with pytest.raises(ValueError, match="'lstm-ensemble', 'paper', 'minirocket'"):
        make_camera_pipeline("lstm")
    with pytest.raises(ValueError, match="fs"):
        make_camera_pipeline("paper", fs=0)
    with pytest.raises(ValueError, match="duration"):
        make_camera_pipeline("paper", duration=-1.0)


def test_another_module_can_register_a_model(monkeypatch):
    from sklearn.dummy import DummyClassifier

    import skcam._factory as factory

    # the registration goes to a copy of the registry, restored after the test: tests
    # that list every registered model (the dry run's costs) must not see "test-dummy"
    monkeypatch.setattr(factory, "_MODELS", dict(factory._MODELS))

    def build(*, fs, duration, random_state):
        return [("dummy", DummyClassifier(strategy="prior"))]

    register_camera_model("test-dummy", build, default_duration=None,
                          description="for the test", overwrite=True)
    assert "test-dummy" in camera_model_names()
    assert make_camera_pipeline("test-dummy").steps[0][0] == "dummy"
    with pytest.raises(ValueError, match="already registered"):
        register_camera_model("test-dummy", build, default_duration=None, description="x")
    with pytest.raises(ValueError, match="other than 'best'"):
        register_camera_model("best", build, default_duration=None, description="x")


def test_the_small_lstm_ensemble_is_described_as_what_it_is():
    """``"lstm-ensemble"`` (5 x LSTM(32), soft vote, geometry channels) is the paper's method
    at CPU size, not the paper's network (``"paper"``: 15 members, hard vote): no text of the
    package, its docs, benchmarks or CLI help calls it "the paper's method" unqualified.
    (README.md's table block is written by benchmarks/readme_table.py, scanned here.)"""
    import re
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    files = [p for pattern in ("skcam/**/*.py", "docs/**/*.rst", "benchmarks/*.py",
                               "examples/**/*.py", "tests/data/cli_help/*.txt")
             for p in root.glob(pattern)]
    bare = re.compile(r"paper's\s+method(?!\s+at\s+(CPU\s+size|a\s+size\s+a\s+CPU))")
    found = [f"{p.relative_to(root)}: ...{m.group(0)}{p.read_text()[m.end():m.end() + 30]!r}"
             for p in files for m in bare.finditer(p.read_text())]
    assert not found, found
    described = camera_model_names()
    assert "5 x LSTM(32)" in described["lstm-ensemble"] and "soft" in described["lstm-ensemble"]
    assert "15 x" in described["paper"] and "hard vote" in described["paper"]
