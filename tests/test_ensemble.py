"""Tests for skcam.ensemble.BalancedEnsembleClassifier."""

import pickle

import numpy as np
import pytest
from sklearn.base import BaseEstimator, TransformerMixin
from sklearn.linear_model import LogisticRegression, RidgeClassifier
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import FunctionTransformer
from sklearn.tree import DecisionTreeClassifier
from sklearn.utils import get_tags
from sklearn.utils.estimator_checks import estimator_checks_generator, parametrize_with_checks

from skcam.ensemble import BalancedEnsembleClassifier
from skcam.nn import LSTMClassifier

TINY_LSTM = dict(hidden_sizes=(4,), lr=0.05, max_epochs=3, batch_size=32, n_threads=1)


def _imbalanced(n=200, n_pos=20, d=4, seed=0):
    """2-D data, ``n_pos`` positives (class 1) shifted along feature 0."""
    rng = np.random.default_rng(seed)
    X = rng.normal(size=(n, d))
    y = np.zeros(n, dtype=int)
    y[rng.choice(n, n_pos, replace=False)] = 1
    X[y == 1, 0] += 2.0
    return X, y


def _imbalanced_windows(n=160, n_pos=30, T=10, C=3, seed=0):
    """3-D windows; positives have a raised channel 0 over the last 3 steps."""
    rng = np.random.default_rng(seed)
    X = rng.normal(size=(n, T, C))
    y = np.zeros(n, dtype=int)
    y[rng.choice(n, n_pos, replace=False)] = 1
    X[y == 1, -3:, 0] += 2.0
    return X, y


# --- sklearn's estimator checks ------------------------------------------------------------

CHECKED = [
    BalancedEnsembleClassifier(DecisionTreeClassifier(), n_estimators=5, random_state=0),
    BalancedEnsembleClassifier(DecisionTreeClassifier(max_depth=3), n_estimators=4,
                               voting="soft", random_state=0),
    BalancedEnsembleClassifier(LogisticRegression(), n_estimators=5, random_state=0),
    BalancedEnsembleClassifier(LSTMClassifier(**TINY_LSTM), n_estimators=3, random_state=0),
]


def _expected_failures(estimator):
    if estimator.voting == "hard" and isinstance(estimator.estimator, LSTMClassifier):
        # decision_function ranks as predict_proba (the mean member probability), but a
        # hard-vote predict follows the majority, which can disagree with its argmax on
        # borderline samples (seen with 3 LSTM members: 2 of 300). By design (DESIGN.md 4).
        reason = "hard-vote predict is not argmax of decision_function"
        return {"check_classifiers_train": reason, "check_classifiers_classes": reason}
    return {}


@pytest.mark.filterwarnings("ignore:Too few windows")
@parametrize_with_checks(CHECKED, expected_failed_checks=_expected_failures)
def test_sklearn_compatible(estimator, check):
    check(estimator)


@pytest.mark.parametrize("estimator", CHECKED, ids=lambda e: type(e.estimator).__name__)
def test_estimator_checks_really_run(estimator):
    names = {getattr(c, "func", c).__name__
             for _, c in estimator_checks_generator(estimator, mark="skip")}
    assert len(names) > 40 and "check_classifiers_train" in names


# --- undersampling -------------------------------------------------------------------------


def test_members_get_all_minority_and_as_many_majority():
    X, y = _imbalanced()
    ens = BalancedEnsembleClassifier(DecisionTreeClassifier(), n_estimators=7,
                                     random_state=0).fit(X, y)
    minority = np.flatnonzero(y == 1)
    assert ens.minority_class_ == 1 and list(ens.class_counts_) == [180, 20]
    assert len(ens.estimators_) == len(ens.estimators_samples_) == 7
    for idx in ens.estimators_samples_:
        assert np.array_equal(np.intersect1d(idx, minority), minority)
        assert (y[idx] == 0).sum() == 20 and len(np.unique(idx)) == len(idx) == 40
    # independent draws differ between members
    assert len({tuple(idx) for idx in ens.estimators_samples_}) == 7


def test_minority_need_not_be_class_1():
    X, y = _imbalanced()
    ens = BalancedEnsembleClassifier(DecisionTreeClassifier(), n_estimators=3,
                                     random_state=0).fit(X, 1 - y)
    assert ens.minority_class_ == 0
    assert all((1 - y)[idx].sum() == 20 for idx in ens.estimators_samples_)


@pytest.mark.parametrize("per_member, expected", [(30, 30), (1.5, 30), (500, 180)])
def test_majority_per_member(per_member, expected):
    X, y = _imbalanced()
    ens = BalancedEnsembleClassifier(DecisionTreeClassifier(), n_estimators=3,
                                     majority_per_member=per_member, random_state=0).fit(X, y)
    for idx in ens.estimators_samples_:
        assert (y[idx] == 1).sum() == 20 and (y[idx] == 0).sum() == expected


def test_disjoint_subsets_are_disjoint():
    X, y = _imbalanced()  # 180 negatives, 20 positives: room for 9 disjoint members
    ens = BalancedEnsembleClassifier(DecisionTreeClassifier(), n_estimators=9,
                                     sampling="disjoint", random_state=0).fit(X, y)
    majority = [idx[y[idx] == 0] for idx in ens.estimators_samples_]
    assert all(len(m) == 20 for m in majority)
    together = np.concatenate(majority)
    assert len(np.unique(together)) == len(together) == 180  # a partition of the negatives
    minority = np.flatnonzero(y == 1)
    assert all(np.isin(minority, idx).all() for idx in ens.estimators_samples_)


def test_disjoint_with_too_few_majority_samples_raises():
    X, y = _imbalanced()
    ens = BalancedEnsembleClassifier(DecisionTreeClassifier(), n_estimators=10,
                                     sampling="disjoint")
    with pytest.raises(ValueError, match=r"10 \* 20 = 200 samples of class 0, which has 180"):
        ens.fit(X, y)


def test_multiclass_undersamples_every_class_to_the_smallest():
    rng = np.random.default_rng(0)
    X = rng.normal(size=(130, 3))
    y = np.repeat(["a", "b", "c"], [80, 15, 35])
    ens = BalancedEnsembleClassifier(DecisionTreeClassifier(), n_estimators=3,
                                     random_state=0).fit(X, y)
    assert ens.minority_class_ == "b"
    for idx in ens.estimators_samples_:
        assert {c: int((y[idx] == c).sum()) for c in "abc"} == {"a": 15, "b": 15, "c": 15}
    assert ens.predict_proba(X).shape == (130, 3)


# --- voting --------------------------------------------------------------------------------


def test_hard_vote_is_the_members_majority():
    X, y = _imbalanced()
    ens = BalancedEnsembleClassifier(DecisionTreeClassifier(max_depth=2), n_estimators=5,
                                     random_state=0).fit(X, y)
    members = ens.predict_members(X)
    assert members.shape == (5, 200)
    np.testing.assert_array_equal(ens.predict(X), (members.sum(axis=0) >= 3).astype(int))
    np.testing.assert_allclose(ens.predict_votes(X)[:, 1], members.mean(axis=0))
    # members' own predictions, in order
    for member, row in zip(ens.estimators_, members, strict=True):
        np.testing.assert_array_equal(member.predict(X), row)
    assert 0 < (ens.predict(X) != members[0]).sum()  # the vote is not just one member


def test_tie_goes_to_the_higher_mean_probability():
    X, y = _imbalanced()
    ens = BalancedEnsembleClassifier(DecisionTreeClassifier(max_depth=2), n_estimators=2,
                                     random_state=0).fit(X, y)
    members = ens.predict_members(X)
    tied = members[0] != members[1]
    assert tied.sum() > 5
    mean_proba = np.mean([m.predict_proba(X) for m in ens.estimators_], axis=0)
    pred = ens.predict(X)
    np.testing.assert_array_equal(pred[tied], np.argmax(mean_proba[tied], axis=1))
    np.testing.assert_array_equal(pred[~tied], members[0][~tied])
    np.testing.assert_allclose(ens.predict_votes(X)[tied], 0.5)


def test_tie_without_probabilities_goes_to_the_minority_class():
    X, y = _imbalanced()
    for labels in (y, 1 - y):  # the minority class is 1, then 0
        ens = BalancedEnsembleClassifier(RidgeClassifier(), n_estimators=2,
                                         random_state=0).fit(X, labels)
        members = ens.predict_members(X)
        tied = members[0] != members[1]
        assert tied.sum() > 0
        assert np.all(ens.predict(X)[tied] == ens.minority_class_)


def test_soft_vote_averages_member_probabilities():
    X, y = _imbalanced()
    ens = BalancedEnsembleClassifier(DecisionTreeClassifier(max_depth=3), n_estimators=4,
                                     voting="soft", random_state=0).fit(X, y)
    mean_proba = np.mean([m.predict_proba(X) for m in ens.estimators_], axis=0)
    np.testing.assert_allclose(ens.predict_proba(X), mean_proba)
    np.testing.assert_array_equal(ens.predict(X), np.argmax(mean_proba, axis=1))


def test_soft_vote_needs_predict_proba():
    X, y = _imbalanced()
    with pytest.raises(ValueError, match="predict_proba"):
        BalancedEnsembleClassifier(RidgeClassifier(), voting="soft").fit(X, y)


@pytest.mark.parametrize("voting", ["hard", "soft"])
def test_staged_predict_grows_the_ensemble(voting):
    X, y = _imbalanced()
    ens = BalancedEnsembleClassifier(DecisionTreeClassifier(max_depth=2), n_estimators=6,
                                     voting=voting, random_state=0).fit(X, y)
    staged = list(ens.staged_predict(X))
    staged_proba = list(ens.staged_predict_proba(X))
    assert len(staged) == len(staged_proba) == 6
    np.testing.assert_array_equal(staged[0], ens.estimators_[0].predict(X))
    np.testing.assert_array_equal(staged[-1], ens.predict(X))
    np.testing.assert_allclose(staged_proba[-1], ens.predict_proba(X))
    for k in (1, 3):  # k members == a k-member ensemble with the same members
        sub = pickle.loads(pickle.dumps(ens))
        sub.estimators_ = sub.estimators_[:k]
        np.testing.assert_array_equal(staged[k - 1], sub.predict(X))


@pytest.mark.parametrize("voting", ["hard", "soft"])
def test_predict_proba_is_the_mean_member_probability_whatever_the_voting(voting):
    X, y = _imbalanced()
    ens = BalancedEnsembleClassifier(LogisticRegression(), n_estimators=5, voting=voting,
                                     random_state=0).fit(X, y)
    mean_proba = np.mean([m.predict_proba(X) for m in ens.estimators_], axis=0)
    proba = ens.predict_proba(X)
    np.testing.assert_allclose(proba, mean_proba)
    # a continuous score, not the 6 possible vote fractions of 5 members
    assert len(np.unique(proba[:, 1])) > 50
    with np.errstate(divide="ignore"):
        np.testing.assert_allclose(ens.predict_log_proba(X), np.log(mean_proba))
    np.testing.assert_allclose(ens.decision_function(X),
                               np.log(mean_proba[:, 1]) - np.log(mean_proba[:, 0]))


def test_votes_are_separate_from_probabilities():
    X, y = _imbalanced()
    ens = BalancedEnsembleClassifier(LogisticRegression(), n_estimators=5,
                                     random_state=0).fit(X, y)
    votes = ens.predict_votes(X)
    members = ens.predict_members(X)
    np.testing.assert_allclose(votes[:, 1], members.mean(axis=0))
    assert set(np.unique(votes * 5).round(9)) <= {0.0, 1.0, 2.0, 3.0, 4.0, 5.0}
    # hard predict follows the vote, not the mean probability
    np.testing.assert_array_equal(ens.predict(X), (votes[:, 1] > 0.5).astype(int))
    assert not np.allclose(votes, ens.predict_proba(X))


def test_combine_is_the_one_rule():
    X, y = _imbalanced()
    ens = BalancedEnsembleClassifier(LogisticRegression(), n_estimators=4,
                                     random_state=0).fit(X, y)
    P = ens.predict_members_proba(X)
    assert P.shape == (4, 200, 2)
    np.testing.assert_allclose(ens.combine(P), ens.predict_proba(X))
    np.testing.assert_allclose(ens.combine(P, output="votes"), ens.predict_votes(X))
    np.testing.assert_array_equal(ens.combine(P, output="predict"), ens.predict(X))
    # hand-made case: 2 of 4 members vote for class 1 -> tie, broken by the mean probability
    P_tie = np.array([[[0.9, 0.1]], [[0.6, 0.4]], [[0.3, 0.7]], [[0.45, 0.55]]])
    np.testing.assert_allclose(ens.combine(P_tie), [[0.5625, 0.4375]])
    np.testing.assert_allclose(ens.combine(P_tie, output="votes"), [[0.5, 0.5]])
    np.testing.assert_array_equal(ens.combine(P_tie, output="predict"), [0])
    with pytest.raises(ValueError, match="output"):
        ens.combine(P, output="mean")
    with pytest.raises(ValueError, match="n_classes=2"):
        ens.combine(P[:, :, :1])


def test_members_without_predict_proba_give_vote_fractions():
    X, y = _imbalanced()
    ens = BalancedEnsembleClassifier(RidgeClassifier(), n_estimators=5,
                                     random_state=0).fit(X, y)
    members = ens.predict_members(X)
    np.testing.assert_allclose(ens.predict_proba(X)[:, 1], members.mean(axis=0))


# --- reproducibility, persistence, parallelism ---------------------------------------------


def test_same_random_state_same_ensemble():
    X, y = _imbalanced()

    def fit(seed):
        return BalancedEnsembleClassifier(DecisionTreeClassifier(), n_estimators=5,
                                          random_state=seed).fit(X, y)

    a, b, c = fit(0), fit(0), fit(1)
    np.testing.assert_array_equal(a.predict_proba(X), b.predict_proba(X))
    assert all(np.array_equal(i, j)
               for i, j in zip(a.estimators_samples_, b.estimators_samples_, strict=True))
    assert not all(np.array_equal(i, j)
                   for i, j in zip(a.estimators_samples_, c.estimators_samples_, strict=True))
    seeds = [m.random_state for m in a.estimators_]
    assert len(set(seeds)) == 5 and seeds == [m.random_state for m in b.estimators_]


def test_nested_random_states_are_seeded():
    X, y = _imbalanced()
    pipe = make_pipeline(FunctionTransformer(), DecisionTreeClassifier(random_state=7))
    ens = BalancedEnsembleClassifier(pipe, n_estimators=3, random_state=0).fit(X, y)
    seeds = {m[-1].random_state for m in ens.estimators_}
    assert len(seeds) == 3 and 7 not in seeds
    assert pipe[-1].random_state == 7  # the template is untouched


def test_lstm_members_on_3d_windows_reproducible_and_picklable():
    X, y = _imbalanced_windows()
    params = dict(estimator=LSTMClassifier(**dict(TINY_LSTM, max_epochs=8, hidden_sizes=(8,))),
                  n_estimators=3, random_state=0)
    ens = BalancedEnsembleClassifier(**params).fit(X, y)
    again = BalancedEnsembleClassifier(**params).fit(X, y)
    proba = ens.predict_proba(X)
    np.testing.assert_array_equal(proba, again.predict_proba(X))
    np.testing.assert_array_equal(pickle.loads(pickle.dumps(ens)).predict_proba(X), proba)
    assert ens.n_features_in_ == 10
    assert all(m.n_channels_in_ == 3 for m in ens.estimators_)
    assert len({m.random_state for m in ens.estimators_}) == 3
    assert ens.score(X, y) > 0.8


def test_lstm_members_accept_2d_as_one_channel():
    X, y = _imbalanced_windows()
    ens = BalancedEnsembleClassifier(LSTMClassifier(**TINY_LSTM), n_estimators=2,
                                     random_state=0).fit(X[:, :, 0], y)
    assert all(m.n_channels_in_ == 1 for m in ens.estimators_)
    assert ens.predict(X[:, :, 0]).shape == (160,)


def test_parallel_members_are_single_threaded_and_match_sequential():
    X, y = _imbalanced_windows(n=80, n_pos=20)
    lstm = LSTMClassifier(**dict(TINY_LSTM, n_threads=None))
    par = BalancedEnsembleClassifier(lstm, n_estimators=2, n_jobs=2, random_state=0).fit(X, y)
    assert [m.n_threads for m in par.estimators_] == [1, 1]
    assert lstm.n_threads is None
    seq = BalancedEnsembleClassifier(LSTMClassifier(**TINY_LSTM), n_estimators=2,
                                     random_state=0).fit(X, y)
    np.testing.assert_allclose(par.predict_proba(X), seq.predict_proba(X))
    np.testing.assert_allclose(
        [m.predict_proba(X) for m in par.estimators_],
        [m.predict_proba(X) for m in seq.estimators_],
    )


def test_pickle_round_trip_classical():
    X, y = _imbalanced()
    ens = BalancedEnsembleClassifier(LogisticRegression(), n_estimators=4,
                                     random_state=0).fit(X, y)
    np.testing.assert_array_equal(pickle.loads(pickle.dumps(ens)).predict_proba(X),
                                  ens.predict_proba(X))


# --- defaults and bad input ----------------------------------------------------------------


def test_default_estimator_is_the_lstm():
    ens = BalancedEnsembleClassifier()
    assert isinstance(ens._get_estimator(), LSTMClassifier) and ens.estimator is None
    assert get_tags(ens).input_tags.three_d_array
    assert not get_tags(BalancedEnsembleClassifier(LogisticRegression())).input_tags.three_d_array
    X, y = _imbalanced_windows(n=40, n_pos=10)
    fitted = BalancedEnsembleClassifier(n_estimators=1, random_state=0).fit(X, y)
    assert isinstance(fitted.estimators_[0], LSTMClassifier)


def test_classical_estimator_on_3d_windows_raises_informatively():
    X, y = _imbalanced_windows()
    with pytest.raises(ValueError, match="3-D windows"):
        BalancedEnsembleClassifier(LogisticRegression(), n_estimators=2).fit(X, y)


def test_flattening_pipeline_takes_3d_windows():
    X, y = _imbalanced_windows()
    flatten = FunctionTransformer(lambda W: W.reshape(len(W), -1))
    ens = BalancedEnsembleClassifier(make_pipeline(flatten, LogisticRegression()),
                                     n_estimators=3, random_state=0).fit(X, y)
    assert ens.score(X, y) > 0.8


def test_single_class_is_rejected():
    X, _ = _imbalanced()
    with pytest.raises(ValueError, match="at least 2 classes; got 1 class"):
        BalancedEnsembleClassifier(DecisionTreeClassifier()).fit(X, np.ones(len(X)))


@pytest.mark.parametrize("estimator", [None, LogisticRegression()], ids=["lstm", "logreg"])
def test_nan_is_rejected(estimator):
    X, y = _imbalanced_windows()
    if estimator is not None:
        X = X[:, :, 0]
    X[5, 2] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        BalancedEnsembleClassifier(estimator, n_estimators=2).fit(X, y)


def test_nan_passes_to_members_that_support_it():
    X, y = _imbalanced()
    X[::7, 1] = np.nan
    ens = BalancedEnsembleClassifier(DecisionTreeClassifier(), n_estimators=3,
                                     random_state=0).fit(X, y)
    assert ens.predict(X).shape == (200,)


@pytest.mark.parametrize("param, value", [
    ("voting", "mean"), ("sampling", "bootstrap"), ("n_estimators", 0),
    ("majority_per_member", 0), ("majority_per_member", "all"),
])
def test_invalid_parameters(param, value):
    X, y = _imbalanced()
    with pytest.raises(ValueError, match=param):
        BalancedEnsembleClassifier(DecisionTreeClassifier(), **{param: value}).fit(X, y)


def test_predict_with_other_shape_raises():
    X, y = _imbalanced_windows()
    ens = BalancedEnsembleClassifier(LSTMClassifier(**TINY_LSTM), n_estimators=2,
                                     random_state=0).fit(X, y)
    # for 3-D windows axis 1 is time steps: the message says the window length changed
    with pytest.raises(ValueError, match=f"windows of 5 time steps were given, {X.shape[1]} "
                                         "were seen in fit"):
        ens.predict(X[:, :5])
    with pytest.raises(ValueError, match="channels"):
        ens.predict(X[:, :, :2])
    # on 2-D tables axis 1 really is features: sklearn's message alone
    flat = BalancedEnsembleClassifier(DecisionTreeClassifier(), n_estimators=2,
                                      random_state=0).fit(X[:, :, 0], y)
    with pytest.raises(ValueError, match="features") as exc:
        flat.predict(X[:, :5, 0])
    assert "time steps" not in str(exc.value)


# --- the shared balanced validation set ----------------------------------------------------


def _windows_with_groups(n_groups=4, per_group=60, n_pos=20, seed=0):
    X, y = [], []
    for g in range(n_groups):
        Xg, yg = _imbalanced_windows(n=per_group, n_pos=n_pos, seed=seed + g)
        X.append(Xg)
        y.append(yg)
    groups = np.repeat(np.arange(n_groups), per_group)
    return np.concatenate(X), np.concatenate(y), groups


def test_shared_validation_set_is_balanced_per_group_and_trains_no_member():
    X, y, groups = _windows_with_groups()
    ens = BalancedEnsembleClassifier(LSTMClassifier(**TINY_LSTM), n_estimators=3,
                                     random_state=0).fit(X, y, groups=groups)
    valid = ens.validation_samples_
    # 15 % of each group's 20 positives = 3, and 3 negatives of the same group
    for g in range(4):
        in_g = valid[groups[valid] == g]
        assert (y[in_g] == 1).sum() == 3 and (y[in_g] == 0).sum() == 3
    for idx in ens.estimators_samples_:
        assert np.intersect1d(idx, valid).size == 0
        assert (y[idx] == 1).sum() == 80 - 12  # every other positive
    # every member stopped early on the same set: its validation batch has those 24 windows
    for member in ens.estimators_:
        assert member.net_.history[-1, "batches", -1, "valid_batch_size"] == 24


def test_member_validation_keeps_the_per_member_split():
    X, y, groups = _windows_with_groups()
    ens = BalancedEnsembleClassifier(LSTMClassifier(**TINY_LSTM), n_estimators=2,
                                     validation="member", random_state=0).fit(X, y)
    assert ens.validation_samples_.size == 0
    assert all((y[idx] == 1).sum() == 80 for idx in ens.estimators_samples_)


def test_shared_validation_without_groups_is_a_stratified_draw():
    X, y, _ = _windows_with_groups()
    ens = BalancedEnsembleClassifier(LSTMClassifier(**TINY_LSTM), n_estimators=2,
                                     random_state=0).fit(X, y)
    assert (y[ens.validation_samples_] == 1).sum() == 12  # round(0.15 * 80)
    assert (y[ens.validation_samples_] == 0).sum() == 12


def test_members_without_a_validation_parameter_use_all_samples():
    X, y = _imbalanced()
    ens = BalancedEnsembleClassifier(LogisticRegression(), n_estimators=2,
                                     random_state=0).fit(X, y)
    assert ens.validation_samples_.size == 0


@pytest.mark.parametrize("n_jobs", [0, 1.5])
def test_n_jobs_zero_is_refused_by_parameter_validation(n_jobs):
    # joblib refuses n_jobs=0 ("has no meaning") only once members are fitted
    X, y = np.random.default_rng(0).normal(size=(30, 4)), np.arange(30) % 2
    ens = BalancedEnsembleClassifier(LogisticRegression(), n_estimators=2, n_jobs=n_jobs)
    with pytest.raises(ValueError, match=r"'n_jobs' parameter of BalancedEnsembleClassifier"):
        ens.fit(X, y)
    for ok in (None, 1, 2, -1, -2):
        BalancedEnsembleClassifier(LogisticRegression(), n_estimators=2, n_jobs=ok).fit(X, y)


class _Spy(TransformerMixin, BaseEstimator):
    """Doubles its input and records the sizes it was fitted on and transformed."""

    def fit(self, X, y=None):
        self.fitted_on_ = len(X)
        self.transformed_ = []
        return self

    def transform(self, X):
        self.transformed_.append(len(X))
        return 2.0 * np.asarray(X, dtype=np.float32)


def test_shared_validation_reaches_the_last_step_of_a_pipeline_member():
    """Wrapping the LSTM in a Pipeline keeps the shared set: its last step is given the
    validation windows as the steps before it transform them."""
    X, y, groups = _windows_with_groups()
    bare = BalancedEnsembleClassifier(LSTMClassifier(**TINY_LSTM), n_estimators=2,
                                      random_state=0).fit(X, y, groups=groups)
    piped = BalancedEnsembleClassifier(
        make_pipeline(FunctionTransformer(), LSTMClassifier(**TINY_LSTM)), n_estimators=2,
        random_state=0).fit(X, y, groups=groups)
    np.testing.assert_array_equal(piped.validation_samples_, bare.validation_samples_)
    assert piped.validation_samples_.size == 24
    for a, b in zip(piped.estimators_samples_, bare.estimators_samples_, strict=True):
        np.testing.assert_array_equal(a, b)
    # an identity step: the same members, stopped on the same set
    np.testing.assert_allclose(piped.predict_proba(X), bare.predict_proba(X), atol=1e-6)
    for member in piped.estimators_:
        assert member[-1].net_.history[-1, "batches", -1, "valid_batch_size"] == 24
    # a real step is fitted on the member's samples only and transforms the validation set
    spied = BalancedEnsembleClassifier(
        make_pipeline(_Spy(), LSTMClassifier(**TINY_LSTM)), n_estimators=2,
        random_state=0).fit(X, y, groups=groups)
    for member, idx in zip(spied.estimators_, spied.estimators_samples_, strict=True):
        spy = member[0]
        assert spy.fitted_on_ == idx.size
        assert spy.transformed_[:2] == [idx.size, 24]  # training samples, then validation
    # validation="member": nothing shared, the pipeline fitted as it is
    own = BalancedEnsembleClassifier(
        make_pipeline(FunctionTransformer(), LSTMClassifier(**TINY_LSTM)), n_estimators=2,
        validation="member", random_state=0).fit(X, y, groups=groups)
    assert own.validation_samples_.size == 0
