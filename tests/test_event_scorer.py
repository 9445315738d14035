"""EventScorer: the event-level score behind scikit-learn's scorer protocol.

It must give make_event_scorer's score on the same fold, drive GridSearchCV and
cross_validate, and refuse folds that are not held out whole.
"""

import numpy as np
import pytest
from sklearn.exceptions import NotFittedError
from sklearn.linear_model import LogisticRegression
from sklearn.model_selection import GridSearchCV, GroupKFold, KFold, cross_validate
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import StandardScaler

from skcam import HorizonLabeller, KinematicFilter, Windower, simulate_recordings
from skcam.baselines import WindowFeatures
from skcam.datasets import Recording
from skcam.online import EventScorer, make_event_scorer

RATE = 2.0  # false alarms/min: high enough that these short recordings score above 0


@pytest.fixture(scope="module")
def data():
    # 240 s: enough held-out movements per fold for a recall above 0 at this rate
    recs = simulate_recordings(n_experts=2, n_novices=1, duration=240.0, random_state=0)
    labeller = HorizonLabeller(history=2.0, negatives_per_positive=3, random_state=0)
    X, y, groups = labeller.fit_resample(recs)
    return recs, labeller, X, y, groups


def _pipe():
    return make_pipeline(KinematicFilter(), Windower(duration=1.0), WindowFeatures(),
                         StandardScaler(),
                         LogisticRegression(class_weight="balanced", max_iter=2000))


def test_score_equals_make_event_scorer_on_the_same_fold(data):
    recs, labeller, X, y, groups = data
    scorer = EventScorer(recs, labeller, rate=RATE)
    reference = make_event_scorer(RATE, movements=labeller)
    scores = []
    for train, test in GroupKFold(n_splits=3).split(X, y, groups):
        pipe = _pipe().fit(X[train], y[train])
        held_out = [r for r in recs if r.surgeon in set(groups[test])]
        assert [r.name for r in scorer.recordings_of(X[test])] == [r.name for r in held_out]
        # rows in any order, in float64: the same recordings, the same score
        shuffled = np.asarray(X[test], dtype=np.float64)[::-1]
        score = scorer(pipe, shuffled, y[test][::-1])
        assert score == reference(pipe, held_out)
        scores.append(score)
    assert max(scores) > 0  # a score that can tell candidates apart


def test_grid_search_chooses_by_the_event_score(data):
    recs, labeller, X, y, groups = data
    durations = [0.25, 1.0, 2.0]
    cv = list(GroupKFold(n_splits=3).split(X, y, groups))
    search = GridSearchCV(_pipe(), {"windower__duration": durations},
                          scoring=EventScorer(recs, labeller, rate=RATE), cv=cv,
                          error_score="raise").fit(X, y, groups=groups)
    # the same choice, computed by hand with make_event_scorer, fold by fold
    reference = make_event_scorer(RATE, movements=labeller)
    means = []
    for d in durations:
        fold = []
        for train, test in cv:
            pipe = _pipe().set_params(windower__duration=d).fit(X[train], y[train])
            fold.append(reference(pipe, [r for r in recs if r.surgeon in set(groups[test])]))
        means.append(np.mean(fold))
    np.testing.assert_allclose(search.cv_results_["mean_test_score"], means)
    assert len(set(np.round(means, 12))) > 1, "the candidates must differ for a real choice"
    assert search.best_params_ == {"windower__duration": durations[int(np.argmax(means))]}
    assert search.best_estimator_.named_steps["windower"].duration == search.best_params_[
        "windower__duration"]


def test_cross_validate_with_a_window_metric_beside_it(data):
    recs, labeller, X, y, groups = data
    scorer = EventScorer(recs, labeller, rate=RATE)
    out = cross_validate(_pipe(), X, y, groups=groups, cv=GroupKFold(n_splits=3),
                         scoring={"event": scorer, "accuracy": "balanced_accuracy"},
                         error_score="raise")
    assert out["test_event"].shape == (3,) and np.all((out["test_event"] >= 0)
                                                       & (out["test_event"] <= 1))
    assert out["test_accuracy"].shape == (3,)


def test_a_split_that_is_not_held_out_whole_is_refused(data):
    recs, labeller, X, y, groups = data
    scorer = EventScorer(recs, labeller, rate=RATE)
    _, test = next(KFold(n_splits=3, shuffle=True, random_state=0).split(X))
    with pytest.raises(ValueError, match="only part of surgeons"):
        scorer(_pipe().fit(X, y), X[test])
    # grouped by recording, while the scorer holds out surgeons: still a leak
    recording = labeller.anchors_.recording
    _, test = next(GroupKFold(n_splits=3).split(X, y, recording))
    with pytest.raises(ValueError, match="only part of surgeons"):
        scorer.recordings_of(X[test])
    # the same split is whole when recordings are what must be held out
    by_recording = EventScorer(recs, labeller, rate=RATE, held_out="recording")
    assert {r.name for r in by_recording.recordings_of(X[test])} == set(recording[test])
    # inside GridSearchCV, with error_score="raise", the refusal surfaces
    search = GridSearchCV(_pipe(), {"windower__duration": [1.0]}, scoring=scorer,
                          cv=KFold(n_splits=3), error_score="raise")
    with pytest.raises(ValueError, match="only part of surgeons"):
        search.fit(X, y)


def test_bad_input_is_refused(data):
    recs, labeller, X, y, groups = data
    scorer = EventScorer(recs, labeller)
    with pytest.raises(ValueError, match="none of the labeller's windows"):
        scorer.recordings_of(X[:5] + 1.0)
    with pytest.raises(ValueError, match=r"shape \(n, 100, 12\)"):
        scorer.recordings_of(X[:, :50])
    with pytest.raises(ValueError, match="no window"):
        scorer.recordings_of(X[:0])
    with pytest.raises(ValueError, match="not among the recordings given"):
        EventScorer(recs[:2], labeller)
    with pytest.raises(ValueError, match="held_out"):
        EventScorer(recs, labeller, held_out="task")
    with pytest.raises(ValueError, match="hop"):
        EventScorer(recs, labeller, hop=0)
    with pytest.raises(ValueError, match="'rate' parameter"):
        EventScorer(recs, labeller, rate=0.0)
    with pytest.raises(NotFittedError):  # a ValueError: not fitted
        EventScorer(recs, HorizonLabeller())
    with pytest.raises(ValueError, match="Recording objects"):
        EventScorer([recs[0].raw_channels()], labeller)
    # the same samples under two names: the rows cannot be told apart
    twin = Recording(recs[0].position, recs[0].gripper, recs[0].camera, recs[0].fs,
                     name="twin", surgeon="T9")
    lab = HorizonLabeller(history=2.0, negatives_per_positive="all")
    lab.fit_resample([recs[0], twin])
    with pytest.raises(ValueError, match="share an identical window"):
        EventScorer([recs[0], twin], lab)


def test_a_held_out_surgeons_recording_without_anchors_is_scored(data):
    recs, _, _, _, _ = data
    first = recs[0]
    still = Recording(first.position, first.gripper,
                      np.repeat(first.camera[:1], first.n_samples, axis=0), first.fs,
                      name="still", surgeon=first.surgeon)
    labeller = HorizonLabeller(history=2.0, negatives_per_positive=3, random_state=0)
    with pytest.warns(UserWarning, match="'still' skipped"):
        X, y, groups = labeller.fit_resample(recs + [still])
    test = np.flatnonzero(groups == first.surgeon)
    # its false alarms count: held out with its surgeon
    names = [r.name for r in EventScorer(recs + [still], labeller).recordings_of(X[test])]
    assert names == [r.name for r in recs if r.surgeon == first.surgeon] + ["still"]
    # by recording, only the recordings of the anchors are known to be held out
    names = EventScorer(recs + [still], labeller, held_out="recording").recordings_of(X[test])
    assert "still" not in [r.name for r in names]
