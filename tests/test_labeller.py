import warnings

import numpy as np
import pytest
from conftest import make_recording
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from sklearn.base import clone

from skcam.labelling import HorizonLabeller

FS = 50.0


def _moving(labeller, name, n):
    mask = np.zeros(n, dtype=bool)
    for start, end in labeller.movements_[name]:
        mask[start:end] = True
    return mask


@st.composite
def recording_and_labeller(draw):
    n = 1500
    n_moves = draw(st.integers(1, 4))
    gaps = draw(st.lists(st.integers(60, 400), min_size=n_moves, max_size=n_moves))
    onsets = list(np.cumsum(gaps) + np.arange(n_moves) * 50)
    onsets = [o for o in onsets if o < n - 60]
    rec = make_recording(onsets or [700], n_samples=n, seed=draw(st.integers(0, 100)))
    labeller = HorizonLabeller(
        horizon=draw(st.sampled_from([0.0, 0.02, 0.25, 0.5, 1.0])),
        history=draw(st.sampled_from([0.5, 1.0, 2.0])),
        negatives_per_positive=draw(st.sampled_from([1, 3, "all"])),
        guard=draw(st.sampled_from([0.0, 0.1, 0.5])),
        random_state=draw(st.integers(0, 2**16)),
    )
    return rec, labeller


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(recording_and_labeller())
def test_labelling_invariants(case):
    rec, labeller = case
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        try:
            X, y, groups = labeller.fit_resample(rec)
        except ValueError as exc:  # every onset too close to the start or another movement
            assert "No positive anchor" in str(exc) or "No negative anchor" in str(exc)
            return
    a = labeller.anchors_
    n_hist, n_hor = labeller.n_history_, labeller.n_horizon_
    onsets = labeller.movements_[rec.name][:, 0]
    moving = _moving(labeller, rec.name, rec.n_samples)
    raw = rec.raw_channels()
    assert X.shape == (y.size, n_hist, 12) and groups.shape == y.shape
    for i, anchor in enumerate(a.anchor_index):
        # X is exactly the recording slice it claims to be.
        np.testing.assert_array_equal(X[i], raw[anchor - n_hist:anchor].astype(np.float32))
        # No history (nor the horizon gap after it) touches a movement or the start.
        assert anchor - n_hist >= 0
        assert not moving[anchor - n_hist:anchor + n_hor].any()
    pos = y == 1
    # A positive's onset is exactly `horizon` after its anchor, and is a detected onset.
    assert np.all(np.isin(a.anchor_index[pos] + n_hor, onsets))
    np.testing.assert_allclose(a.onset_time[pos] - a.anchor_time[pos], n_hor / FS)
    assert np.all(np.isnan(a.onset_time[~pos]))
    # Negatives respect the guard band around anchor + horizon.
    n_guard = int(round(labeller.guard * FS))
    target = a.anchor_index[~pos] + n_hor
    if target.size:
        assert np.abs(target[:, None] - onsets[None, :]).min() > n_guard
    # Class balance as requested, anchors unique.
    if labeller.negatives_per_positive != "all":
        assert (~pos).sum() <= labeller.negatives_per_positive * pos.sum()
    assert np.unique(a.anchor_index).size == a.anchor_index.size
    # Same random_state, same anchors.
    again = clone(labeller)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        again.fit_resample(rec)
    np.testing.assert_array_equal(again.anchors_.anchor_index, a.anchor_index)


def test_every_movement_with_a_free_history_becomes_a_positive():
    rec = make_recording([300, 700, 800, 1200], n_samples=1500)
    lab = HorizonLabeller(horizon=0.0, history=2.0, negatives_per_positive=2, random_state=0)
    X, y, _ = lab.fit_resample(rec)
    # 800 starts 1 s after the movement at 700 ends: its 2 s history overlaps it.
    summary = lab.summary_[0]
    assert summary["movements"] == 4
    assert summary["positives"] == 3 and summary["positives_dropped_overlap"] == 1
    assert y.sum() == 3 and (y == 0).sum() == 6


def test_negatives_are_drawn_per_recording_in_proportion(small_recordings):
    lab = HorizonLabeller(history=1.0, negatives_per_positive=7, random_state=0)
    _, y, groups = lab.fit_resample(small_recordings)
    for rec in small_recordings:
        mine = lab.anchors_.recording == rec.name
        assert (y[mine] == 0).sum() == 7 * (y[mine] == 1).sum()
    assert set(groups) == {r.surgeon for r in small_recordings}


def test_all_negatives_scales_with_the_recording_but_default_does_not(small_recordings):
    rec = small_recordings[0]
    lab_all = HorizonLabeller(history=1.0, negatives_per_positive="all").fit(rec)
    n_valid = lab_all.summary_[0]["valid_negative_anchors"]
    _, y_all, _ = lab_all.fit_resample(rec)
    assert (y_all == 0).sum() == n_valid > 50 * y_all.sum()
    _, y, _ = HorizonLabeller(history=1.0, random_state=0).fit_resample(rec)
    assert (y == 0).sum() == 20 * y.sum()


def test_group_by_recording_and_dtype():
    recs = [make_recording([500], name="a"), make_recording([600], name="b", seed=1)]
    X, _, groups = HorizonLabeller(history=1.0, negatives_per_positive=1, group_by="recording",
                                   dtype="float64", random_state=0).fit_resample(recs)
    assert set(groups) == {"a", "b"} and X.dtype == np.float64


def test_a_recording_without_camera_movement_is_skipped_with_a_warning():
    recs = [make_recording([600], name="moves"), make_recording([], name="still")]
    lab = HorizonLabeller(history=1.0, negatives_per_positive=1, random_state=0)
    with pytest.warns(UserWarning, match="'still' skipped: no camera movement detected"):
        X, y, _ = lab.fit_resample(recs)
    assert set(lab.anchors_.recording) == {"moves"}
    assert [s["skipped"] for s in lab.summary_] == ["", "no camera movement detected"]
    assert "still" in lab.summary_table()


def test_no_camera_movement_anywhere_is_an_error():
    with pytest.warns(UserWarning), pytest.raises(ValueError, match="No positive anchor"):
        HorizonLabeller(history=1.0).fit_resample([make_recording([], name="still")])


def test_history_longer_than_the_recording():
    short = make_recording([100], n_samples=200, name="short")
    with pytest.warns(UserWarning, match="longer than the recording"), \
            pytest.raises(ValueError, match="No positive anchor"):
        HorizonLabeller(history=5.0).fit_resample(short)


@pytest.mark.parametrize(
    "recs, kwargs, message",
    [
        ([], {}, "at least one Recording"),
        (["not a recording"], {}, "takes skcam.datasets.Recording objects"),
        ("mixed_fs", {}, "share one sampling rate"),
        ("one", {"fs": 100.0}, "expects recordings sampled at fs=100.0"),
        ("duplicate", {}, "names must be unique"),
        ("one", {"horizon": -1.0}, "horizon"),
        ("one", {"negatives_per_positive": "some"}, "negatives_per_positive"),
    ],
)
def test_bad_input_raises_a_named_value_error(recs, kwargs, message):
    if recs == "mixed_fs":
        recs = [make_recording([600], name="a"), make_recording([1200], fs=100.0, name="b",
                                                                n_samples=3000)]
    elif recs == "one":
        recs = [make_recording([600])]
    elif recs == "duplicate":
        recs = [make_recording([600]), make_recording([600])]
    with pytest.raises(ValueError, match=message):
        HorizonLabeller(**kwargs).fit_resample(recs)


def test_mixed_arm_counts_are_an_unknown_layout():
    from skcam.datasets import Recording
    a = make_recording([600], name="a")
    b = Recording(position=a.position[:, :2], gripper=a.gripper[:, :2], camera=a.camera,
                  name="b")
    with pytest.raises(ValueError, match="same instrument arms"):
        HorizonLabeller().fit_resample([a, b])


def test_horizon_rounding_is_announced():
    with pytest.warns(UserWarning, match="rounded to whole samples"):
        HorizonLabeller(horizon=0.013, history=1.0, random_state=0).fit_resample(
            make_recording([600]))


def test_labeller_follows_sklearns_parameter_conventions():
    # HorizonLabeller takes a list of Recording objects, not an array, so sklearn's
    # estimator checks that fit on arrays cannot apply; these check what clone,
    # get_params/set_params and GridSearchCV-style use rely on.
    from sklearn.utils.estimator_checks import (
        check_get_params_invariance,
        check_no_attributes_set_in_init,
        check_parameters_default_constructible,
        check_set_params,
    )

    lab = HorizonLabeller()
    for check in (check_get_params_invariance, check_no_attributes_set_in_init,
                  check_parameters_default_constructible, check_set_params):
        check("HorizonLabeller", lab)
    assert clone(HorizonLabeller(horizon=0.5)).horizon == 0.5


def test_movements_from_metadata_replace_detection(small_recordings):
    rec = small_recordings[0]
    lab = HorizonLabeller(history=1.0, movements="metadata", negatives_per_positive=1,
                          random_state=0)
    lab.fit_resample(rec)
    np.testing.assert_array_equal(lab.movements_[rec.name], rec.metadata["camera_movements"])
    bare = make_recording([600])
    with pytest.raises(ValueError, match="no metadata\\['camera_movements'\\]"):
        HorizonLabeller(movements="metadata").fit_resample(bare)


# --- movement metadata: explicit units, no silent truncation --------------------------------


def _with_movements(rec, movements, unit=None):
    from skcam.datasets import Recording

    meta = {**rec.metadata, "camera_movements": movements}
    if unit is not None:
        meta["camera_movements_unit"] = unit
    return Recording(position=rec.position, gripper=rec.gripper, camera=rec.camera, fs=rec.fs,
                     surgeon=rec.surgeon, task=rec.task, name=rec.name, metadata=meta)


def test_movement_metadata_in_seconds_needs_its_unit(small_recordings):
    rec = small_recordings[0]
    samples = np.asarray(rec.metadata["camera_movements"])
    seconds = samples / rec.fs + 0.001  # times, not indices
    lab = HorizonLabeller(movements="metadata", history=1.0)
    with pytest.raises(ValueError, match="fractional values .*camera_movements_unit"):
        lab.fit([_with_movements(rec, seconds)])  # before: truncated to samples silently
    lab.fit([_with_movements(rec, seconds, unit="seconds")])
    np.testing.assert_array_equal(lab.movements_[rec.name], samples)
    lab.fit([_with_movements(rec, samples.astype(float), unit="samples")])
    np.testing.assert_array_equal(lab.movements_[rec.name], samples)


@pytest.mark.parametrize("movements, unit, match", [
    ([[10, np.nan]], None, "NaN or infinite"),  # before: "cannot convert float NaN to integer"
    ([[10, 20]], "minutes", "camera_movements_unit'\\] must be one of"),
    ([["a", "b"]], None, "must be an \\(n, 2\\) array"),
])
def test_movement_metadata_errors_are_clear(small_recordings, movements, unit, match):
    rec = _with_movements(small_recordings[0], movements, unit)
    with pytest.raises(ValueError, match=match):
        HorizonLabeller(movements="metadata", history=1.0).fit([rec])


# -- a fitted labeller labels new recordings (HorizonLabeller.label) ---------------------
def test_label_repeats_fit_resample_on_the_same_recordings_and_keeps_the_fit(small_recordings):
    lab = HorizonLabeller(history=1.0, negatives_per_positive=2, random_state=0)
    X, y, groups = lab.fit_resample(small_recordings)
    fitted = {k: v.copy() for k, v in lab.anchors_.items()}
    X2, y2, groups2, anchors = lab.label(small_recordings)
    np.testing.assert_array_equal(X, X2)
    np.testing.assert_array_equal(y, y2)
    np.testing.assert_array_equal(groups, groups2)
    np.testing.assert_array_equal(anchors.anchor_index, fitted["anchor_index"])
    # labelling a subset leaves the fitted anchors as they were
    lab.label(small_recordings[:1])
    np.testing.assert_array_equal(lab.anchors_.anchor_index, fitted["anchor_index"])


def test_label_refuses_an_unfitted_labeller_and_another_layout(small_recordings):
    from sklearn.exceptions import NotFittedError

    from skcam.datasets import Recording

    lab = HorizonLabeller(history=1.0, negatives_per_positive=2, random_state=0)
    with pytest.raises(NotFittedError):
        lab.label(small_recordings)
    lab.fit_resample(small_recordings)
    rec = small_recordings[0]
    faster = Recording(position=rec.position, gripper=rec.gripper, camera=rec.camera,
                       fs=100.0, surgeon=rec.surgeon, name="fast")
    with pytest.raises(ValueError, match="fitted on recordings at 50.0 Hz"):
        lab.label([faster])
    two_arms = Recording(position=rec.position[:, :2], gripper=rec.gripper[:, :2],
                         camera=rec.camera, fs=rec.fs, surgeon=rec.surgeon, name="two")
    with pytest.raises(ValueError, match="fitted on channels"):
        lab.label([two_arms])
