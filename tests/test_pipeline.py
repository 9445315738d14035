"""The model side composes: Pipelines, GridSearchCV, the negative control."""

import pickle

import numpy as np
import pytest
from conftest import chance_sd
from sklearn.linear_model import LogisticRegression
from sklearn.metrics import balanced_accuracy_score
from sklearn.model_selection import GridSearchCV, GroupKFold, cross_val_predict
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import StandardScaler

from skcam import (
    PAPER_SCORING,
    BalancedEnsembleClassifier,
    HorizonLabeller,
    KinematicFilter,
    LSTMClassifier,
    Windower,
    ZScore,
    simulate_recordings,
)
from skcam.baselines import WindowFeatures
from skcam.labelling import bayes_ceiling, oracle_scores

TINY_LSTM = dict(hidden_sizes=(8,), max_epochs=4, lr=3e-3, batch_size=32, n_threads=1)


@pytest.fixture(scope="module")
def labelled(small_recordings):
    lab = HorizonLabeller(horizon=0.0, history=2.0, negatives_per_positive=4, random_state=0)
    return lab.fit_resample(small_recordings)


def _lstm_pipeline(n_estimators=3, seed=0, **lstm):
    return make_pipeline(
        KinematicFilter(), Windower(duration=1.0), ZScore(),
        BalancedEnsembleClassifier(LSTMClassifier(**{**TINY_LSTM, **lstm}),
                                   n_estimators=n_estimators, random_state=seed),
    )


def test_grid_search_over_durations_and_lstm_parameters(labelled):
    X, y, groups = labelled
    search = GridSearchCV(
        _lstm_pipeline(n_estimators=2),
        {"windower__duration": [0.5, 1.0],
         "balancedensembleclassifier__estimator__hidden_sizes": [(4,), (8,)]},
        scoring=PAPER_SCORING, refit="accuracy", cv=GroupKFold(n_splits=2),
    ).fit(X, y, groups=groups)
    results = search.cv_results_
    assert len(results["params"]) == 4
    for metric in ("accuracy", "tpr", "tnr"):
        scores = results[f"mean_test_{metric}"]
        assert np.all((scores >= 0) & (scores <= 1)), (metric, scores)
    best = search.best_estimator_
    assert best.named_steps["windower"].duration in (0.5, 1.0)
    assert search.predict(X[:5]).shape == (5,)


def test_same_seed_same_predictions_and_pickle_round_trip(labelled):
    X, y, _ = labelled
    a = _lstm_pipeline(seed=1).fit(X, y)
    b = _lstm_pipeline(seed=1).fit(X, y)
    pa = a.predict_proba(X)
    np.testing.assert_array_equal(pa, b.predict_proba(X))
    restored = pickle.loads(pickle.dumps(a))
    np.testing.assert_array_equal(restored.predict_proba(X), pa)
    np.testing.assert_array_equal(restored.predict(X), a.predict(X))


def test_feature_ablation_is_a_grid_parameter(labelled):
    X, y, _ = labelled
    for features, n_channels in ((("velocity", "gripper"), 12), (("position", "gripper"), 12),
                                 (("position", "velocity"), 18)):
        pipe = _lstm_pipeline(n_estimators=1).set_params(kinematicfilter__features=features)
        pipe.fit(X, y)
        assert pipe.named_steps["zscore"].n_channels_in_ == n_channels


# -- negative control -----------------------------------------------------------------

def _grouped_balanced_accuracy(coupling, model, seed=0, n_splits=7):
    """Grouped-CV balanced accuracy, its chance sd, and the Bayes ceiling on the same anchors."""
    recs = simulate_recordings(coupling=coupling, random_state=seed)
    # True onsets (metadata): the oracle, hence the ceiling, is then exact.
    labeller = HorizonLabeller(history=2.0, negatives_per_positive=5, movements="metadata",
                               random_state=seed)
    X, y, groups = labeller.fit_resample(recs)
    pred = cross_val_predict(model, X, y, groups=groups, cv=GroupKFold(n_splits=n_splits))
    ceiling, _ = bayes_ceiling(y, oracle_scores(labeller))
    # Balanced accuracy = (TPR + TNR) / 2: the expected accuracy on balanced test sets.
    return balanced_accuracy_score(y, pred), chance_sd(y), ceiling


def _summary_model():
    lr = make_pipeline(StandardScaler(), LogisticRegression(max_iter=1000))
    return make_pipeline(KinematicFilter(), Windower(duration=1.0), WindowFeatures(),
                         BalancedEnsembleClassifier(lr, n_estimators=5, random_state=0))


# z for a two-sided 99.9 % interval: a correct simulator fails one of these with p = 0.001.
Z = 3.29


def test_negative_control_summary_model_is_at_chance():
    score, sd, _ = _grouped_balanced_accuracy(0.0, _summary_model())
    assert abs(score - 0.5) < Z * sd, (score, sd)


def test_default_coupling_is_learnable_but_below_the_bayes_ceiling():
    # The model must beat chance clearly, and cannot beat the oracle in expectation. Both
    # are measured on the same anchors; each estimate has at most the chance sd, so
    # their difference has at most sqrt(2) sd (less: they are positively correlated).
    score, sd, ceiling = _grouped_balanced_accuracy(1.0, _summary_model())
    assert score > 0.5 + Z * sd, (score, sd)
    assert score < ceiling + Z * np.sqrt(2) * sd, (score, ceiling, sd)


def test_negative_control_lstm_ensemble_is_at_chance():
    # Early stopping on ~70 validation windows stops members after a few epochs; a fixed
    # schedule learns the default coupling reliably.
    model = _lstm_pipeline(n_estimators=3, max_epochs=20, hidden_sizes=(32,), lr=1e-2,
                           early_stopping=False)
    score, sd, _ = _grouped_balanced_accuracy(0.0, model, n_splits=3)
    assert abs(score - 0.5) < Z * sd, (score, sd)
    score, sd, ceiling = _grouped_balanced_accuracy(1.0, model, n_splits=3)
    assert 0.5 + Z * sd < score < ceiling + Z * np.sqrt(2) * sd, (score, ceiling, sd)
