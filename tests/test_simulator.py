"""Simulator v2 (the earlier simulator, ``version=2``) reproduces the published figures it
is grounded on. v3, the default, has its own tests (``tests/test_simulator_v3.py``); the
figures measured on v2 are kept reproducible, so its grounding stays tested.

Tolerances: the published figures are the ranges of issue #2 (themselves the JIGSAWS and
paper figures with a margin for a different task); where a figure is a mean count the
tolerance is derived from the Poisson sampling error of that mean.
"""

import functools

import numpy as np
import pytest
from scipy import signal, stats

from skcam.datasets import (
    MOVEMENTS_PER_10_MIN,
    TASKS,
    EdgeOfView,
    PedalFreeze,
    Recentre,
    Unprompted,
)
from skcam.datasets import simulate_recordings as _simulate

simulate_recordings = functools.partial(_simulate, version=2)


@pytest.fixture(scope="module")
def default_recordings():
    """Simulator v2's default data set, seed 0."""
    return simulate_recordings(random_state=0)


@pytest.fixture(scope="module")
def small_recordings():
    """Simulator v2: two surgeons x two tasks, 3 minutes each."""
    return simulate_recordings(n_experts=1, n_novices=1, duration=180.0, random_state=0)


def _moving_mask(rec):
    mask = np.zeros(rec.n_samples, dtype=bool)
    for start, end in zip(rec.metadata["true_onsets"], rec.metadata["true_ends"], strict=True):
        mask[start:end] = True
    return mask


def _world(rec):
    """Instrument positions back in the world frame (camera frame + camera position)."""
    return rec.position + rec.camera[:, None, :]


def _tip_speed_mm_s(rec):
    """Speed of the two working tool tips outside camera movements, mm/s."""
    v = np.gradient(_world(rec)[:, :2], 1.0 / rec.fs, axis=0)
    return np.linalg.norm(v, axis=2)[~_moving_mask(rec)] * 1000.0


def test_default_design_matches_the_paper(default_recordings):
    recs = default_recordings
    assert len(recs) == 14
    assert {r.fs for r in recs} == {50.0} and {r.n_arms for r in recs} == {3}
    assert {r.duration for r in recs} == {600.0}
    surgeons = {(r.surgeon, r.expertise) for r in recs}
    assert sum(e == "expert" for _, e in surgeons) == 3
    assert sum(e == "novice" for _, e in surgeons) == 4
    assert sorted({r.task for r in recs}) == sorted(TASKS)


def test_camera_movement_counts_match_the_published_means():
    # Counts are Poisson: the mean of m recordings with rate L has relative sd 1/sqrt(L m).
    # Over 5 seeds the least frequent cell (novices, task 1: L=10, m=20) has sd 7 %, so the
    # issue's +-20 % band is > 2.8 sd for every cell.
    counts = {}
    for seed in range(5):
        for rec in simulate_recordings(random_state=seed):
            counts.setdefault((rec.expertise, rec.task), []).append(
                len(rec.metadata["true_onsets"]))
    for key, target in MOVEMENTS_PER_10_MIN.items():
        assert abs(np.mean(counts[key]) / target - 1) < 0.20, (key, np.mean(counts[key]))


def test_tool_tip_speed_matches_jigsaws(default_recordings):
    speed = np.concatenate([_tip_speed_mm_s(r) for r in default_recordings])
    assert 4.0 <= np.median(speed) <= 10.0
    assert 25.0 <= np.percentile(speed, 95) <= 50.0
    assert 0.25 <= np.mean(speed < 5.0) <= 0.50


def test_experts_move_faster_than_novices(default_recordings):
    med = {e: np.median(np.concatenate([_tip_speed_mm_s(r) for r in default_recordings
                                        if r.expertise == e])) for e in ("expert", "novice")}
    # JIGSAWS: 7.2 vs 4.8 mm/s, a ratio of 1.5; accept 1.15-2.
    assert 1.15 <= med["expert"] / med["novice"] <= 2.0


def test_speed_power_lies_below_3_hz(default_recordings):
    fractions = []
    for rec in default_recordings:
        v = np.gradient(_world(rec)[:, 0], 1.0 / rec.fs, axis=0)
        speed = np.linalg.norm(v, axis=1)
        f, p = signal.welch(speed - speed.mean(), fs=rec.fs, nperseg=2048)
        fractions.append(p[f < 3.0].sum() / p.sum())
    assert min(fractions) >= 0.90


def test_workspace_tip_distance_and_gripper_are_plausible(default_recordings):
    for rec in default_recordings:
        world = _world(rec)
        span_cm = (np.percentile(world[:, :2], 99, axis=0)
                   - np.percentile(world[:, :2], 1, axis=0)) * 100
        assert np.all((span_cm > 1.5) & (span_cm < 9.0)), span_cm
        tips_cm = np.median(np.linalg.norm(world[:, 0] - world[:, 1], axis=1)) * 100
        assert 4.0 <= tips_cm <= 10.0
        g = rec.gripper[:, :2]
        assert g.min() >= -1.3 - 1e-9 and g.max() <= 0.55 + 1e-9
        # Grasps: count closings through -0.3 rad per minute on the working arms.
        closings = np.sum(np.diff((g < -0.3).astype(int), axis=0) == 1, axis=0)
        per_min = closings / (rec.duration / 60)
        assert np.all((per_min > 2.0) & (per_min < 10.0)), per_min


def test_instruments_are_still_in_the_world_while_the_camera_moves(small_recordings):
    for rec in small_recordings:
        world = _world(rec)
        onsets, ends = rec.metadata["true_onsets"], rec.metadata["true_ends"]
        assert len(onsets) > 0
        durations = (ends - onsets) / rec.fs
        assert np.all((durations >= 0.5 - 1e-9) & (durations <= 3.0 + 1e-9))
        for start, end in zip(onsets, ends, strict=True):
            held = world[start:end]
            np.testing.assert_allclose(held, np.broadcast_to(world[start], held.shape), atol=1e-12)
            # ... so the camera-frame positions shift by minus the camera displacement.
            shift = rec.position[end - 1] - rec.position[start]
            moved = rec.camera[end - 1] - rec.camera[start]
            np.testing.assert_allclose(shift, np.broadcast_to(-moved, shift.shape), atol=1e-12)


def test_same_seed_same_data_other_seed_other_data():
    a = simulate_recordings(n_experts=1, n_novices=0, duration=60.0, random_state=3)
    b = simulate_recordings(n_experts=1, n_novices=0, duration=60.0, random_state=3)
    c = simulate_recordings(n_experts=1, n_novices=0, duration=60.0, random_state=4)
    for ra, rb, rc in zip(a, b, c, strict=True):
        np.testing.assert_array_equal(ra.position, rb.position)
        np.testing.assert_array_equal(ra.camera, rb.camera)
        assert not np.array_equal(ra.position, rc.position)


def _off_centre_at(rec, idx):
    """Distance (m) of the working point from the view centre at samples idx."""
    wp = rec.position[idx, :2, :2].mean(axis=1)
    return np.linalg.norm(wp, axis=1)


def _onset_vs_random_off_centre(coupling, seed=0):
    """Off-centre distance 0.1 s before true onsets, and at random free samples."""
    rng = np.random.default_rng(seed)
    at_onset, at_random = [], []
    for rec in simulate_recordings(coupling=coupling, random_state=seed):
        onsets = rec.metadata["true_onsets"]
        onsets = onsets[onsets > 10]
        at_onset.append(_off_centre_at(rec, onsets - 5))
        free = np.flatnonzero(~_moving_mask(rec))
        at_random.append(_off_centre_at(rec, rng.choice(free, 2000)))
    return np.concatenate(at_onset), np.concatenate(at_random)


def test_coupling_links_camera_timing_to_an_off_centre_view():
    onset, random = _onset_vs_random_off_centre(coupling=1.0)
    assert np.median(onset) > 1.08 * np.median(random)
    assert stats.mannwhitneyu(onset, random, alternative="greater").pvalue < 1e-4


def test_zero_coupling_makes_camera_timing_independent_of_the_view():
    onset, random = _onset_vs_random_off_centre(coupling=0.0)
    # Two-sided test at a fixed seed: independence predicts a uniform p-value; the test
    # fails only if it is below 0.001.
    assert stats.mannwhitneyu(onset, random).pvalue > 1e-3


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(tasks=["suturing"]), "Published camera-movement rates"),
        (dict(tasks=[]), "at least one task"),
        (dict(n_experts=0, n_novices=0), "at least one surgeon"),
        (dict(coupling=1.5), "coupling"),
        (dict(fs=-1.0), "fs"),
    ],
)
def test_bad_simulator_arguments_raise(kwargs, message):
    with pytest.raises(ValueError, match=message):
        simulate_recordings(**kwargs)


def test_custom_task_with_an_explicit_rate():
    recs = simulate_recordings(n_experts=1, n_novices=0, tasks=["suturing"], duration=300.0,
                               movement_rate=4.0, random_state=0)
    # 20 expected; Poisson 99.9 % interval for a mean of 20 is about [7, 36].
    assert 7 <= len(recs[0].metadata["true_onsets"]) <= 36


def test_describe_recordings_matches_the_published_figures(default_recordings):
    from skcam.labelling import describe_recordings

    f = describe_recordings(default_recordings)
    assert 4.0 <= f["tip_speed_median_mm_s"] <= 10.0
    assert 25.0 <= f["tip_speed_p95_mm_s"] <= 50.0
    assert 0.25 <= f["idle_fraction"] <= 0.50
    assert f["speed_power_below_3hz"] >= 0.90
    assert 0.5 <= f["camera_movement_s"] <= 3.0
    # Detected movements per 10 min follow the published order: experts > novices, and
    # cuff closure > uterine horn dissection within each level.
    per = f["camera_movements_per_10_min"]
    for level in ("expert", "novice"):
        assert per[(level, TASKS[1])] > per[(level, TASKS[0])]
    assert per[("expert", TASKS[0])] > per[("novice", TASKS[0])]


# -- scenarios ------------------------------------------------------------------------

SHORT = dict(n_experts=1, n_novices=1, tasks=TASKS[1:], duration=120.0)


def test_a_dict_scenario_equals_the_same_mechanism_objects():
    a = simulate_recordings(scenario={"recentre": 0.7, "edge": 0.3}, random_state=0, **SHORT)
    b = simulate_recordings(scenario=[Recentre(0.7), EdgeOfView(0.3)], random_state=0, **SHORT)
    for ra, rb in zip(a, b, strict=True):
        np.testing.assert_array_equal(ra.camera, rb.camera)
        np.testing.assert_array_equal(ra.metadata["movement_causes"],
                                      rb.metadata["movement_causes"])


def test_a_single_mechanism_causes_the_movements_coupling_leaves_to_it():
    recs = simulate_recordings(scenario={"recentre": 1.0}, random_state=0, **SHORT)
    causes = np.concatenate([r.metadata["movement_causes"] for r in recs])
    # At coupling 1 a surgeon's gain (0.9-1) leaves at most 10 % unprompted.
    assert set(causes) <= {"recentre", "unprompted"}
    assert np.mean(causes == "recentre") > 0.7, causes


def test_zero_coupling_leaves_only_unprompted_poisson_movements():
    for rec in simulate_recordings(coupling=0.0, random_state=0, **SHORT):
        assert set(rec.metadata["movement_causes"]) <= {"unprompted"}
        lam = rec.metadata["decision_intensity"]
        # A constant intensity between movements (0 during them): a Poisson process.
        assert np.ptp(lam[lam > 0]) < 1e-12 * lam.max()


def test_intensity_by_mechanism_sums_to_the_decision_intensity():
    for coupling in (1.0, 0.0):
        for rec in simulate_recordings(coupling=coupling, random_state=1, **SHORT):
            meta = rec.metadata
            parts = meta["intensity_by_mechanism"]
            assert set(parts) == set(meta["mechanism_rates"])
            np.testing.assert_allclose(sum(parts.values()), meta["decision_intensity"],
                                       rtol=1e-12, atol=1e-15)
            assert all(p.shape == (rec.n_samples,) and np.all(p >= 0) for p in parts.values())
            if coupling == 0:
                # the negative control: nothing but the unprompted part
                assert not any(np.any(p > 0) for n, p in parts.items() if n != "unprompted")


def test_default_has_no_preparation_and_pedal_freeze_is_opt_in():
    plain = simulate_recordings(random_state=0, **SHORT)
    frozen = simulate_recordings(scenario={"recentre": 1.0, "unprompted": 0.2,
                                           "pedal_freeze": 1.0}, random_state=0, **SHORT)
    assert all(r.metadata["ceiling_exact"] for r in plain)
    assert not any(r.metadata["ceiling_exact"] for r in frozen)
    # With the freeze, the instruments are still in the world for a while before onsets.
    for rec in frozen:
        world = rec.position + rec.camera[:, None, :]
        for onset in rec.metadata["true_onsets"][rec.metadata["true_onsets"] > 10]:
            np.testing.assert_allclose(world[onset - 2], world[onset - 1], atol=1e-12)


@pytest.mark.parametrize(
    "scenario, message",
    [
        ({"zoom": 1.0}, "unknown mechanisms"),
        ({"recentre": -1.0}, "weight >= 0"),
        ({"slowdown": 2.0}, "weight in \\[0, 1\\]"),
        ([Recentre(), Recentre()], "repeats"),
        ([PedalFreeze()], "at least one decision mechanism"),
        ({"recentre": 0.0, "unprompted": 0.0}, "at least one decision mechanism"),
        ([Unprompted(), "edge"], "CameraMechanism objects"),
        ("recentre", "scenario"),
    ],
)
def test_bad_scenarios_raise(scenario, message):
    with pytest.raises(ValueError, match=message):
        simulate_recordings(scenario=scenario, **SHORT)
