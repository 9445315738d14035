"""overlay_camera: a camera controller on kinematics without one, and its negative control."""

import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
from sklearn.base import clone
from sklearn.metrics import balanced_accuracy_score
from sklearn.model_selection import GroupKFold
from threadpoolctl import threadpool_limits

from skcam import make_camera_pipeline
from skcam.datasets import Recording, overlay_camera
from skcam.labelling import HorizonLabeller, bayes_ceiling, detect_camera_movements, oracle_scores
from skcam.metrics import event_ceiling

# benchmarks/overlay_jigsaws.py builds the constructed kinematics its results were
# measured on; the tests use the same ones.
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
import overlay_jigsaws as _benchmark  # noqa: E402

FS = 50.0


def constructed_kinematics(n_surgeons=7, n_trials=8, duration=300.0, seed=0):
    """JIGSAWS-like kinematics without a camera: the benchmark's own generator."""
    return _benchmark.constructed_kinematics(n_surgeons, n_trials, duration, FS,
                                             random_state=seed)


@pytest.fixture(scope="module")
def overlaid():
    return overlay_camera(constructed_kinematics(), random_state=0)


def _frozen_tail(rec, anchor, n_hist):
    """Samples at the end of the window ending at ``anchor`` that repeat a frozen input."""
    src = rec.metadata["source_index"][anchor - n_hist:anchor]
    repeats = np.diff(src) == 0
    return int(np.argmin(repeats[::-1])) if not repeats.all() else repeats.size


# -- the overlay itself ---------------------------------------------------------------
def test_overlay_inserts_frozen_samples_and_shifts_positions_by_the_camera():
    [src] = constructed_kinematics(n_surgeons=1, n_trials=1, duration=120.0, seed=1)
    [out] = overlay_camera(src, random_state=3)
    meta = out.metadata
    moves = meta["camera_movements"]
    assert len(moves) >= 2 and meta["labelled"] is True
    # nothing dropped: the recording grows by exactly the movements' samples
    assert out.n_samples == src.n_samples + (moves[:, 1] - moves[:, 0]).sum()
    index = meta["source_index"]
    assert np.all(np.diff(index) >= 0) and index[-1] == src.n_samples - 1
    # in the world (camera-frame position + camera) the instruments are what was recorded,
    # held still throughout each movement
    world = out.position + out.camera[:, None, :]
    np.testing.assert_allclose(world, src.position[index], atol=1e-12)
    np.testing.assert_array_equal(out.gripper, src.gripper[index])
    for onset, end in moves:
        assert np.all(index[onset:end] == index[onset - 1])
        # the camera-frame positions move by the camera's displacement meanwhile
        shift = out.camera[end - 1] - out.camera[onset - 1]
        np.testing.assert_allclose(out.position[end - 1] - out.position[onset - 1],
                                   -np.broadcast_to(shift, (2, 3)), atol=1e-12)


def test_overlay_timing_is_a_poisson_process_after_the_refractory(overlaid):
    fs, n_moves, eligible = FS, 0, 0.0
    for rec in overlaid:
        onsets, ends = rec.metadata["true_onsets"], rec.metadata["true_ends"]
        starts = np.concatenate([[0], ends[:-1]])
        assert np.all(onsets - starts >= 2.0 * fs)  # the refractory, after the start too
        n_moves += onsets.size
        eligible += (rec.metadata["onset_probability"] > 0).sum() / fs
    expected = 3.0 / 60.0 * eligible
    # a Poisson count: within 4 standard deviations of its mean
    assert abs(n_moves - expected) < 4 * np.sqrt(expected)


def test_every_overlaid_movement_is_detectable(overlaid):
    for rec in overlaid[:8]:
        true = rec.metadata["camera_movements"]
        found = detect_camera_movements(rec.camera, rec.fs)
        assert len(found) == len(true)
        assert np.all(np.abs(found - true) <= 0.5 * rec.fs)


@pytest.mark.parametrize("kwargs, match", [
    ({"scenario": "recentre"}, "scenario must be one of"),
    ({"movements_per_min": 0.0}, "movements_per_min"),
    ({"refractory": -1.0}, "refractory"),
    ({"move_duration": (2.0, 1.0)}, "move_duration"),
    ({"move_duration": 1.0}, "move_duration must be a pair"),
])
def test_overlay_refuses_bad_arguments(kwargs, match):
    [src] = constructed_kinematics(n_surgeons=1, n_trials=1, duration=30.0)
    with pytest.raises(ValueError, match=match):
        overlay_camera(src, **kwargs)
    with pytest.raises(ValueError, match="Recording objects"):
        overlay_camera([np.zeros(3)])


# -- the negative control ------------------------------------------------------------
def test_no_positive_window_ends_inside_the_movement_it_predicts(overlaid):
    # The detector finds a smooth start late by the part hidden under the camera's
    # endpoint noise; the instruments are frozen from the true onset. Without the
    # labeller's margin (margin=0) 15 % of positives ended in 1-7 frozen samples of their
    # own movement.
    lab = HorizonLabeller(horizon=0.0, history=2.0, negatives_per_positive=5,
                          random_state=0)
    lab.fit_resample(overlaid)
    byname = {rec.name: rec for rec in overlaid}
    anchors = lab.anchors_
    tails = np.array([_frozen_tail(byname[r], a, lab.n_history_)
                      for r, a in zip(anchors.recording, anchors.anchor_index, strict=True)])
    assert tails.size > 4000
    assert np.all(tails == 0)
    # every anchor also lies before its movement's true onset (not just before a frozen
    # sample): at or before the first true onset after it
    for name in np.unique(anchors.recording):
        rows = anchors.recording == name
        onsets = byname[name].metadata["true_onsets"]
        nxt = np.searchsorted(onsets, anchors.anchor_index[rows])
        assert np.all(onsets[np.minimum(nxt, onsets.size - 1)][nxt < onsets.size]
                      >= anchors.anchor_index[rows][nxt < onsets.size])


def test_dwell_hgb_is_at_chance_on_the_overlaid_negative_control(overlaid):
    # Camera timing independent of the kinematics: no model can beat chance. dwell-hgb
    # (the factory's "best") scored 0.528 here without the labeller's margin (2.8 SE).
    lab = HorizonLabeller(horizon=0.0, history=2.0, negatives_per_positive=5,
                          random_state=0)
    X, y, groups = lab.fit_resample(overlaid)
    n_pos, n_neg = int(y.sum()), int((y == 0).sum())
    assert n_pos > 600
    pred = np.empty_like(y)
    pipe = make_camera_pipeline("dwell-hgb", fs=FS, random_state=0)
    with threadpool_limits(1), warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for train, test in GroupKFold(n_splits=7).split(X, y, groups):
            pred[test] = clone(pipe).fit(X[train], y[train]).predict(X[test])
    score = balanced_accuracy_score(y, pred)
    # (TPR + TNR) / 2 of guesses independent of the windows: binomial SE at chance
    se = 0.25 * np.sqrt(1.0 / n_pos + 1.0 / n_neg)
    assert abs(score - 0.5) < 2 * se, (score, se)


# -- scenario "mechanisms": simulator v3's controller on the recorded motion -----------
def _levelled(recordings, task="simulated_cuff_closure"):
    """The constructed recordings with a level per surgeon (odd: expert) and a paper task."""
    return [Recording(position=r.position, gripper=r.gripper, camera=r.camera, fs=r.fs,
                      surgeon=r.surgeon, expertise="expert" if int(r.surgeon[1:]) % 2 else
                      "novice", task=task, name=r.name, metadata=dict(r.metadata))
            for r in recordings]


@pytest.fixture(scope="module")
def mechanised():
    source = _levelled(constructed_kinematics(n_surgeons=4, n_trials=2, duration=300.0))
    return source, overlay_camera(source, "mechanisms", random_state=0)


def test_mechanisms_overlay_holds_the_instruments_and_keeps_every_sample(mechanised):
    source, out = mechanised
    for src, rec in zip(source, out, strict=True):
        meta = rec.metadata
        moves = meta["camera_movements"]
        assert len(moves) >= 5 and meta["version"] == 3 and meta["labelled"] is True
        assert rec.n_samples == src.n_samples + (moves[:, 1] - moves[:, 0]).sum()
        index = meta["source_index"]
        assert index[0] == 0 and index[-1] == src.n_samples - 1
        # held only while moving: the movement's samples repeat the sample at its onset,
        # and the motion resumes from that same sample after it
        assert set(np.flatnonzero(np.diff(index) == 0) + 1) == {
            i for onset, end in moves for i in range(onset + 1, end + 1) if i < rec.n_samples}
        world = rec.position + rec.camera[:, None, :]
        np.testing.assert_allclose(world, src.position[index], atol=1e-12)
        # at rest before the first movement the camera is where it began (endpoint noise)
        assert np.abs(rec.camera[: moves[0, 0]]).max() < 5e-4
        assert rec.surgeon == src.surgeon and rec.task == src.task and rec.name == src.name


def test_mechanisms_overlay_draws_traits_per_surgeon_and_records_both_ceilings(mechanised):
    _, out = mechanised
    by_surgeon = {}
    for rec in out:
        by_surgeon.setdefault(rec.surgeon, []).append(rec.metadata["surgeon_sensitivity"])
    assert all(s[0] == s[1] for s in by_surgeon.values())  # kept across a surgeon's trials
    assert len({tuple(sorted(s[0].items())) for s in by_surgeon.values()}) == 4
    assert all(np.isin(rec.metadata["movement_causes"],
                       ["recentre", "edge", "reframe", "unprompted"]).all() for rec in out)
    lab = HorizonLabeller(horizon=0.0, history=2.0, movements="metadata",
                          negatives_per_positive=20, random_state=0)
    _, y, _ = lab.fit_resample(out)
    oracle, _ = bayes_ceiling(y, oracle_scores(lab))
    population, _ = bayes_ceiling(y, oracle_scores(lab, ceiling="population"))
    # camera timing follows the recorded motion: there is something to predict, and the
    # population knows less of it than the oracle (binomial noise on the balanced
    # accuracy: 2 sd over the anchors)
    sd = 0.5 * np.sqrt(1.0 / (y == 1).sum() + 1.0 / (y == 0).sum())
    assert oracle > 0.6 and population <= oracle + 2 * sd, (oracle, population)
    curve = event_ceiling([dict(r.metadata, fs=r.fs) for r in out], ceiling="population",
                          start=100, hop=5)
    total = sum(len(r.metadata["camera_movements"]) for r in out)
    assert 0.9 * total <= curve.n_onsets <= total  # those after the first anchors


def test_mechanisms_overlay_at_coupling_zero_is_a_negative_control():
    source = _levelled(constructed_kinematics(n_surgeons=2, n_trials=2, duration=300.0,
                                              seed=4))
    out = overlay_camera(source, "mechanisms", coupling=0.0, random_state=1)
    for rec in out:  # every draw's intensity is constant between movements
        lam = rec.metadata["decision_intensity"]
        moving = np.zeros(rec.n_samples, dtype=bool)
        for onset, end in rec.metadata["camera_movements"]:
            moving[onset:end] = True
        assert np.ptp(lam[~moving]) < 1e-12 * lam[~moving].max()
    again = overlay_camera(source, "mechanisms", coupling=0.0, random_state=1)
    np.testing.assert_array_equal(again[0].camera, out[0].camera)  # reproducible


@pytest.mark.parametrize("kwargs, match", [
    (dict(scenario="mechanisms", movements_per_min=3.0), "not settings of scenario"),
    (dict(scenario="independent", coupling=0.5), "not settings of scenario"),
    (dict(scenario="mechanisms", coupling=1.5), "coupling must be"),
    (dict(scenario="mechanisms", trait_spread=-1.0), "trait_spread must be"),
    (dict(scenario="mechanisms", task="suturing"), "task must be one of"),
    (dict(scenario=["mechanisms"]), "scenario must be one of"),
])
def test_mechanisms_overlay_refuses_bad_arguments(kwargs, match):
    source = _levelled(constructed_kinematics(n_surgeons=1, n_trials=1, duration=60.0))
    with pytest.raises(ValueError, match=match):
        overlay_camera(source, random_state=0, **kwargs)


def test_mechanisms_overlay_needs_a_level_and_a_task_it_has_rates_for():
    [src] = constructed_kinematics(n_surgeons=1, n_trials=1, duration=60.0)
    with pytest.raises(ValueError, match="expertise 'unknown'"):
        overlay_camera(src, "mechanisms", random_state=0)
    [levelled] = _levelled([src], task="constructed")
    with pytest.raises(ValueError, match="pass task="):
        overlay_camera(levelled, "mechanisms", random_state=0)
    [out] = overlay_camera(levelled, "mechanisms", task="uterine_horn_dissection",
                           random_state=0)
    assert out.metadata["overlay"]["task"] == "uterine_horn_dissection"
    assert out.task == "constructed"  # the recording keeps its own


# -- benchmarks/overlay_jigsaws.py: one level per surgeon --------------------------------
def test_the_benchmark_gives_each_surgeon_the_level_of_their_meta_entries():
    from dataclasses import replace

    recs = constructed_kinematics(n_surgeons=4, n_trials=3, duration=10.0)
    # JIGSAWS-like: S1 a novice with one trial missing from the meta files (as surgeon H
    # of the public copy), S2 an intermediate, S3 and S4 with no level at all
    given = {("S1", 0): "novice", ("S1", 1): "unknown", ("S1", 2): "novice",
             ("S2", 0): "intermediate", ("S2", 1): "intermediate", ("S2", 2): "unknown"}
    recs = [replace(r, expertise=given.get((r.surgeon, k % 3), "unknown"))
            for k, r in enumerate(recs)]
    levels = {r.surgeon: set() for r in recs}
    for r in _benchmark.levelled(recs, intermediate="expert"):
        levels[r.surgeon].add(r.expertise)
    assert levels == {"S1": {"novice"}, "S2": {"expert"}, "S3": {"expert"},
                      "S4": {"novice"}}
    # the level-less surgeons alternate, so every overlay has both levels' traits
    assert {r.surgeon: r.expertise for r in _benchmark.levelled(recs)}["S2"] == "novice"
    conflicting = [replace(r, expertise="expert") if r.name == "S1/trial2" else r
                   for r in recs]
    with pytest.raises(ValueError, match=r"'S1': \['expert', 'novice'\]"):
        _benchmark.levelled(conflicting)
