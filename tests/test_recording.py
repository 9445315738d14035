import numpy as np
import pytest

from skcam.datasets import Recording, raw_channel_names


def _arrays(n=50, arms=3):
    return dict(position=np.zeros((n, arms, 3)), gripper=np.zeros((n, arms)),
                camera=np.zeros((n, 3)))


def test_valid_recording_exposes_its_shape_and_channels():
    rec = Recording(**_arrays(n=120, arms=2), fs=40.0, surgeon="E1", task="t")
    assert (rec.n_samples, rec.n_arms, rec.duration, rec.name) == (120, 2, 3.0, "E1/t")
    raw = rec.raw_channels()
    assert raw.shape == (120, 8)
    assert rec.channel_names == raw_channel_names(2)


def test_raw_channels_interleave_position_and_gripper_per_arm():
    a = _arrays(n=5, arms=2)
    a["position"] = np.arange(30, dtype=float).reshape(5, 2, 3)
    a["gripper"] = -np.arange(10, dtype=float).reshape(5, 2)
    raw = Recording(**a).raw_channels()
    np.testing.assert_array_equal(raw[:, 0:3], a["position"][:, 0])
    np.testing.assert_array_equal(raw[:, 3], a["gripper"][:, 0])
    np.testing.assert_array_equal(raw[:, 4:7], a["position"][:, 1])
    np.testing.assert_array_equal(raw[:, 7], a["gripper"][:, 1])


@pytest.mark.parametrize(
    "change, message",
    [
        (dict(fs=0.0), "positive sampling rate"),
        (dict(fs=-50.0), "positive sampling rate"),
        (dict(fs="fast"), "fs must be a number"),
        (dict(position=np.zeros((50, 3, 2))), "x, y, z"),
        (dict(position=np.zeros((50, 9))), "must be 3-D"),
        (dict(gripper=np.zeros((49, 3))), "gripper must have shape"),
        (dict(camera=np.zeros((50, 2))), "camera must have shape"),
        (dict(velocity=np.zeros((50, 3, 2))), "velocity must have the shape"),
        (dict(position=np.zeros((1, 3, 3)), gripper=np.zeros((1, 3)), camera=np.zeros((1, 3))),
         "at least 2 samples"),
    ],
)
def test_invalid_recordings_raise_a_named_value_error(change, message):
    with pytest.raises(ValueError, match=message):
        Recording(**{**_arrays(), **change})


@pytest.mark.parametrize("field", ["position", "gripper", "camera"])
def test_nan_anywhere_is_rejected_with_its_location(field):
    a = _arrays()
    a[field] = a[field].copy()
    a[field].flat[7] = np.nan
    with pytest.raises(ValueError, match=f"{field} contains NaN"):
        Recording(**a)


def test_recording_copies_metadata_and_stores_float64():
    meta = {"source": "x"}
    rec = Recording(**{**_arrays(), "position": np.zeros((50, 3, 3), dtype=np.float32)},
                    metadata=meta)
    meta["source"] = "changed"
    assert rec.metadata["source"] == "x"
    assert rec.position.dtype == np.float64


# --- hardening: copies, read-only arrays, clear refusals ------------------------------------


def test_arrays_are_read_only_copies_of_the_callers():
    arrays = _arrays(n=20, arms=1)
    rec = Recording(**arrays)
    arrays["position"][0, 0, 0] = np.nan  # the caller's array changes afterwards
    assert np.isfinite(rec.position).all()
    for name in ("position", "gripper", "camera"):
        with pytest.raises(ValueError, match="read-only"):
            getattr(rec, name)[0] = 1.0  # validation cannot be bypassed after construction


@pytest.mark.parametrize("field, value, match", [
    ("fs", True, "real number in Hz; got True"),
    ("fs", 50 + 0j, "real number in Hz"),
    ("position", np.zeros((20, 1, 3), dtype=complex), "complex"),
    ("gripper", np.zeros((20, 1), dtype=bool), "boolean"),
    ("camera", [[1j, 0, 0]] * 20, "complex"),
    ("metadata", [1, 2], "metadata must be a dict; got list"),
])
def test_ambiguous_types_are_refused_clearly(field, value, match):
    with pytest.raises(ValueError, match=match):
        Recording(**{**_arrays(n=20, arms=1), field: value})
