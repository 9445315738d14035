"""One onset path: the labels, the event scores, the step targets and a saved model's
streamed events find a recording's camera movements the same way."""

import numpy as np
import pytest
from sklearn.pipeline import make_pipeline

from skcam import HorizonLabeller, KinematicFilter, Windower, simulate_recordings
from skcam.baselines import TrackingRule
from skcam.labelling import movements_of
from skcam.nn import make_step_sequences
from skcam.online import StreamingPredictor, recording_traces
from skcam.workflow import CameraModel


@pytest.fixture(scope="module")
def recs():
    return simulate_recordings(n_experts=1, n_novices=1, duration=120.0, random_state=3)


# A labeller whose detection settings differ from the defaults: every path must follow it.
SETTINGS = {"threshold": 0.004, "merge_gap": 0.5, "margin": 0.06}


def test_every_path_uses_the_labellers_onsets(recs):
    lab = HorizonLabeller(history=1.0, negatives_per_positive=2, random_state=0, **SETTINGS)
    X, y, _ = lab.fit_resample(recs)
    labels = lab.movements_
    assert sum(len(m) for m in labels.values()) > 10
    # the labels' own onsets differ from a default labeller's (the settings matter)
    default = movements_of(recs)
    assert any(not np.array_equal(default[r.name], labels[r.name]) for r in recs)
    # positives are anchored at the labels' onsets
    onsets = np.concatenate([labels[r] for r in lab.anchors_.recording[y == 1]])[:, 0]
    assert set(lab.anchors_.anchor_index[y == 1]) <= set(onsets)
    # event scores
    rule = make_pipeline(KinematicFilter(), Windower(0.5), TrackingRule()).fit(X, y)
    traces = recording_traces(StreamingPredictor(rule, hop=10), recs, movements=lab)
    for rec, trace in zip(recs, traces, strict=True):
        np.testing.assert_allclose(trace.movements * rec.fs, labels[rec.name])
    # step targets: the labeller gives the same sequences as its movements_
    Xa, ya, _ = make_step_sequences(recs, length=200, burn_in=50, movements=lab)
    Xb, yb, _ = make_step_sequences(recs, length=200, burn_in=50, movements=labels)
    np.testing.assert_array_equal(ya, yb)
    # a saved model's streamed events (CameraModel keeps the labeller's parameters)
    model = CameraModel(pipeline=rule, labeller=lab.get_params())
    for rec in recs:
        np.testing.assert_allclose(model.movements(rec) * rec.fs, labels[rec.name])


def test_default_paths_agree_with_the_default_labeller(recs):
    lab = HorizonLabeller(history=1.0, negatives_per_positive=2, random_state=0)
    X, y, _ = lab.fit_resample(recs)
    rule = make_pipeline(KinematicFilter(), Windower(0.5), TrackingRule()).fit(X, y)
    for rec, trace in zip(recs, recording_traces(StreamingPredictor(rule, hop=10), recs),
                          strict=True):
        np.testing.assert_allclose(trace.movements * rec.fs, lab.movements_[rec.name])
    _, y_default, _ = make_step_sequences(recs, length=200, burn_in=50)
    _, y_lab, _ = make_step_sequences(recs, length=200, burn_in=50,
                                      movements=lab.movements_)
    np.testing.assert_array_equal(y_default, y_lab)


def test_movements_of_refuses_what_it_cannot_use(recs):
    with pytest.raises(ValueError, match="no intervals"):
        movements_of(recs, {recs[0].name: np.zeros((0, 2))})
    with pytest.raises(ValueError, match="HorizonLabeller or a dict"):
        movements_of(recs, [1, 2])
    with pytest.raises(ValueError, match="Recording"):
        HorizonLabeller().find_movements(np.zeros((10, 3)))
