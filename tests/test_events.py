"""Tests for the event-level metrics: alarms, detection, false alarms, lead times, the plot."""

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from skcam.metrics import (  # noqa: E402
    detect_alarms,
    event_scores,
    plot_probability_trace,
    pool_event_scores,
    trace_event_scores,
)

MOVES = [[10.0, 11.0], [50.0, 52.0], [80.0, 81.0]]


# --- alarms -------------------------------------------------------------------------------


def test_one_alarm_per_supra_threshold_run_at_its_first_time():
    t = np.arange(10.0)
    p = [0.6, 0.7, 0.1, 0.5, 0.2, 0.2, 0.9, 0.9, 0.9, 0.1]
    assert detect_alarms(t, p, threshold=0.5).tolist() == [0.0, 3.0, 6.0]
    assert detect_alarms(t, p, threshold=0.95).size == 0
    # the run at 3 begins 2 s after the last supra-threshold time (1): merged for min_gap > 2
    assert detect_alarms(t, p, threshold=0.5, min_gap=2.5).tolist() == [0.0, 6.0]
    assert detect_alarms(t, p, threshold=0.5, min_gap=2.0).tolist() == [0.0, 3.0, 6.0]


def test_trace_validation():
    with pytest.raises(ValueError, match="equal length"):
        detect_alarms([0, 1, 2], [0.1, 0.2])
    with pytest.raises(ValueError, match="strictly increasing"):
        detect_alarms([0, 2, 1], [0.1, 0.2, 0.3])
    with pytest.raises(ValueError, match="finite"):
        detect_alarms([0, 1, 2], [0.1, np.nan, 0.3])
    with pytest.raises(ValueError, match="min_gap"):
        detect_alarms([0, 1], [0.1, 0.2], min_gap=-1)


# --- event scores ---------------------------------------------------------------------------


def test_detection_window_is_onset_minus_horizon_minus_tolerance_to_onset():
    # onset 10, horizon 2, tolerance 1: alarms in [7, 10] detect it
    for alarm, detected in [(6.99, False), (7.0, True), (8.5, True), (10.0, True),
                            (10.5, False)]:
        s = event_scores([alarm], [[10.0, 11.0]], span=(0.0, 60.0), horizon=2.0,
                         tolerance=1.0)
        assert s.n_detected == int(detected), alarm
        if detected:
            assert s.lead_times.tolist() == [pytest.approx(10.0 - alarm)]
            assert s.n_false_alarms == 0 and s.precision == 1.0
    # 10.5 lies inside the movement: ignored, not a false alarm
    s = event_scores([10.5], [[10.0, 11.0]], span=(0.0, 60.0), horizon=2.0, tolerance=1.0)
    assert s.n_alarms == 0 and s.n_alarms_during_movement == 1 and s.n_false_alarms == 0


def test_counts_rates_and_lead_time_summary():
    alarms = [9.5, 20.0, 30.0, 48.6, 49.9, 51.0, 85.0]
    s = event_scores(alarms, MOVES, span=(2.0, 100.0), horizon=0.0, tolerance=1.5)
    assert s.n_onsets == 3
    assert s.n_detected == 2  # 10 (by 9.5) and 50 (by 48.6, the earliest)
    assert s.lead_times.tolist() == pytest.approx([0.5, 1.4])
    assert s.lead_time_median == pytest.approx(0.95)
    assert s.n_alarms == 6 and s.n_alarms_during_movement == 1  # 51.0
    assert s.n_true_alarms == 3 and s.n_false_alarms == 3  # 20, 30, 85
    non_moving = (98.0 - 4.0) / 60.0
    assert s.non_moving_minutes == pytest.approx(non_moving)
    assert s.false_alarms_per_minute == pytest.approx(3 / non_moving)
    assert s.detection_rate == pytest.approx(2 / 3) and s.precision == pytest.approx(0.5)


def test_onsets_outside_the_span_are_not_scored():
    # onset 10 needs [9, 10] inside the span; the span starts at 9.5
    s = event_scores([], MOVES, span=(9.5, 60.0), tolerance=1.0)
    assert s.n_onsets == 1  # only 50
    assert np.isnan(s.precision) and np.isnan(s.lead_time_median)
    assert event_scores([], np.empty((0, 2)), span=(0, 60)).n_onsets == 0
    assert np.isnan(event_scores([], np.empty((0, 2)), span=(0, 60)).detection_rate)


def test_event_scores_validation():
    with pytest.raises(ValueError, match=r"shape \(n_movements, 2\)"):
        event_scores([1.0], [1.0, 2.0, 3.0], span=(0, 10))
    with pytest.raises(ValueError, match="sorted"):
        event_scores([1.0], [[5.0, 6.0], [2.0, 3.0]], span=(0, 10))
    with pytest.raises(ValueError, match="end >= onset"):
        event_scores([1.0], [[5.0, 4.0]], span=(0, 10))
    with pytest.raises(ValueError, match="span"):
        event_scores([1.0], MOVES, span=(10, 0))
    with pytest.raises(ValueError, match="tolerance"):
        event_scores([1.0], MOVES, span=(0, 10), tolerance=-0.5)


def test_trace_scores_and_pooling():
    t = np.arange(0, 6000) / 50  # 2 minutes at 50 Hz
    p = np.full(t.shape, 0.1)
    p[(t >= 9.0) & (t < 10.0)] = 0.8  # announces 10 s, 1 s ahead
    p[(t >= 30.0) & (t < 30.5)] = 0.8  # a false alarm
    s = trace_event_scores(t, p, MOVES, threshold=0.5, tolerance=1.0)
    assert s.alarms.tolist() == [9.0, 30.0]
    assert (s.n_onsets, s.n_detected, s.n_false_alarms) == (3, 1, 1)
    assert s.lead_times.tolist() == pytest.approx([1.0])
    other = trace_event_scores(t, np.full(t.shape, 0.9), MOVES, tolerance=1.0)
    assert other.n_alarms == 1 and other.n_detected == 0  # on from the start: not a warning
    pooled = pool_event_scores([s, other])
    assert pooled.n_onsets == 6 and pooled.n_detected == 1
    assert pooled.n_false_alarms == 2
    assert pooled.false_alarms_per_minute == pytest.approx(
        2 / (s.non_moving_minutes + other.non_moving_minutes))
    assert pooled.lead_times.tolist() == pytest.approx([1.0])
    with pytest.raises(ValueError, match="at least one"):
        pool_event_scores([])


@settings(max_examples=60, deadline=None)
@given(alarms=st.lists(st.floats(0, 100), max_size=20),
       onsets=st.lists(st.floats(0, 95), max_size=6, unique=True),
       horizon=st.floats(0, 3), tolerance=st.floats(0, 3))
def test_event_invariants(alarms, onsets, horizon, tolerance):
    onsets = np.sort(onsets)
    moves = np.column_stack([onsets, onsets + 0.5]) if len(onsets) else np.empty((0, 2))
    s = event_scores(alarms, moves, span=(0.0, 100.0), horizon=horizon, tolerance=tolerance)
    assert s.n_true_alarms + s.n_false_alarms == s.n_alarms
    assert s.n_alarms + s.n_alarms_during_movement <= len(alarms)
    assert 0 <= s.n_detected <= s.n_onsets <= len(onsets)
    assert s.lead_times.size == s.n_detected
    assert np.all((s.lead_times >= 0) & (s.lead_times <= horizon + tolerance + 1e-9))
    # a detected onset has a true alarm before it
    assert (s.n_detected == 0) or (s.n_true_alarms >= 1)


# --- the plot --------------------------------------------------------------------------------


def test_plot_shades_one_span_per_movement_and_draws_threshold_and_alarms():
    t = np.arange(0, 6000) / 50
    p = 0.5 + 0.4 * np.sin(t / 5)
    alarms = detect_alarms(t, p, threshold=0.7)
    ax = plot_probability_trace(t, p, MOVES, threshold=0.7, alarms=alarms, horizon=1.0)
    assert len(ax.patches) == len(MOVES)
    spans = sorted((patch.get_x(), patch.get_x() + patch.get_width()) for patch in ax.patches)
    np.testing.assert_allclose(spans, MOVES)
    labels = [line.get_label() for line in ax.get_lines()]
    assert "threshold 0.7" in labels and "alarm" in labels
    alarm_line = ax.get_lines()[labels.index("alarm")]
    assert alarm_line.get_xdata().tolist() == alarms.tolist()
    assert ax.get_xlabel() == "time (s)"
    plt.close(ax.figure)


def test_plot_draws_on_a_given_axes():
    fig, axes = plt.subplots(2)
    out = plot_probability_trace([0, 1, 2], [0.1, 0.2, 0.3], np.empty((0, 2)), ax=axes[1])
    assert out is axes[1] and len(out.patches) == 0 and len(axes[0].get_lines()) == 0
    plt.close(fig)


# --- the online objective: lead window, alarm rules, operating curve ------------------------

from skcam.metrics import (  # noqa: E402
    event_curve,
    movement_mask,
    onset_targets,
    oracle_trace,
    plot_event_curve,
    random_alarm_recall,
    rate_matched_alarm_recall,
    recall_at,
)


def test_lead_window_separates_anticipated_late_and_false_alarms():
    moves = [[10.0, 11.0], [30.0, 31.0]]
    # 9.2: lead 0.8 (anticipates 10); 9.9: lead 0.1 (late); 28.0: lead 2.0 (too early: false)
    s = event_scores([9.2, 9.9, 28.0], moves, span=(0.0, 60.0), lead_window=(0.25, 1.0))
    assert (s.n_detected, s.n_true_alarms, s.n_late_alarms, s.n_false_alarms) == (1, 1, 1, 1)
    assert s.lead_times.tolist() == pytest.approx([0.8])
    with pytest.raises(ValueError, match="L_min < L_max"):
        event_scores([1.0], moves, span=(0.0, 60.0), lead_window=(1.0, 0.5))


def test_persistence_refractory_and_movement_block():
    t = np.round(np.arange(0, 20, 0.1), 10)
    p = np.zeros(t.size)
    p[(t >= 2) & (t < 2.25)] = 0.9        # too short for persistence 0.3
    p[(t >= 5) & (t < 6)] = 0.9           # fires at 5.3
    p[(t >= 6.5) & (t < 8)] = 0.9         # within 2 s of 5.3: waits until 7.3
    p[(t >= 12) & (t < 14)] = 0.9         # starts while moving (11.5-12.5) + 1 s refractory
    moving = movement_mask(t, [[11.5, 12.5]])
    alarms = detect_alarms(t, p, threshold=0.5, persistence=0.3, refractory=2.0,
                           moving=moving, movement_refractory=1.0)
    assert alarms == pytest.approx([5.3, 7.3, 13.5])
    with pytest.raises(ValueError, match="min_gap cannot be combined"):
        detect_alarms(t, p, min_gap=1.0, refractory=1.0)
    with pytest.raises(ValueError, match="moving must be a boolean array"):
        detect_alarms(t, p, moving=[True])


def test_onset_targets_and_movement_mask_conventions():
    t = np.arange(0, 5, 0.5)
    y, valid = onset_targets(t, [[2.0, 3.0]], horizon=1.0)
    assert t[y == 1].tolist() == [1.0, 1.5, 2.0]      # the onset is at most 1 s ahead
    assert t[~valid].tolist() == [2.5]                # moving strictly inside (onset, end)


def _bump_trace(seed, lead=0.6, minutes=10, fs=10.0):
    """A trace that rises ``lead`` s before every onset, with noise elsewhere."""
    rng = np.random.default_rng(seed)
    t = np.arange(0, minutes * 60, 1 / fs)
    onsets = np.arange(15.0, minutes * 60 - 5, 15.0) + rng.uniform(-3, 3)
    moves = np.stack([onsets, onsets + 1.0], axis=1)
    p = rng.uniform(0, 0.7, t.size)
    for o in onsets:
        p[(t >= o - lead) & (t < o)] = rng.uniform(0.6, 1.0)
    return t, p, moves


def test_curve_recall_rises_with_false_alarms_and_area_is_normalised():
    traces = [_bump_trace(0), _bump_trace(1)]
    curve = event_curve(traces, refractory=1.0)
    # above the noise (p < 0.7) only the bumps alarm: no false alarm, most onsets announced
    quiet = curve.threshold > 0.7
    assert np.all(curve.false_alarms_per_minute[quiet] == 0)
    assert recall_at(curve, 0.0) == pytest.approx(curve.recall[quiet].max())
    assert 0.5 < curve.area <= 1
    assert recall_at(curve, 2.0) >= recall_at(curve, 0.5)
    perfect = event_curve([(t, _bumps_only(t, m), m) for t, _, m in traces])
    assert perfect.area == pytest.approx(1.0)
    assert recall_at(perfect, 0.01) == 1.0


def _bumps_only(t, moves):
    p = np.zeros(t.size)
    for o, _ in moves:
        p[(t >= o - 0.6) & (t < o - 0.3)] = 1.0
    return p


def test_random_alarms_get_the_random_reference_recall():
    # Poisson alarms at 2/min over 300 min of non-moving time, 1 s movements every 15 s:
    # recall = 1 - exp(-rate * 0.75 / 60) = 2.47 %; n = 1200 onsets, so the binomial sd is
    # sqrt(p (1 - p) / n) = 0.45 points: 4 sd = 1.8 points.
    rng = np.random.default_rng(0)
    onsets = np.arange(10.0, 300 * 60 * 16 / 15, 16.0)
    moves = np.stack([onsets, onsets + 1.0], axis=1)
    alarms = np.sort(rng.uniform(0, onsets[-1] + 5, size=int(2.0 * (onsets[-1] + 5) / 60)))
    s = event_scores(alarms, moves, span=(0.0, onsets[-1] + 5), lead_window=(0.25, 1.0))
    expected = random_alarm_recall(2.0 * (onsets[-1] + 5) / 60 / s.non_moving_minutes)
    sd = np.sqrt(expected * (1 - expected) / s.n_onsets)
    assert abs(s.detection_rate - expected) < 4 * sd


def test_rate_matched_alarms_follow_each_recordings_movement_rate():
    t = np.arange(0.0, 1200.0, 0.1)
    zeros = np.zeros_like(t)
    every = {gap: np.array([[o, o + 1.0] for o in np.arange(20.0, 1190.0, gap)])
             for gap in (15.0, 60.0)}
    # equal movement rates: the same rate everywhere, the closed form of the random reference
    same = [(t, zeros, every[15.0]), (t, zeros, every[15.0])]
    assert rate_matched_alarm_recall(same, 2.0) == pytest.approx(random_alarm_recall(2.0))
    # unequal: Poisson alarms at the allocated rates anticipate what it says, within 4
    # binomial sd (n onsets over 30 repeats), and more than the same rate everywhere
    traces = [(t, zeros, every[15.0]), (t, zeros, every[60.0])]
    scores = [event_scores([], m, span=(t[0], t[-1]), lead_window=(0.25, 1.0))
              for _, _, m in traces]
    n = np.array([c.n_onsets for c in scores])
    minutes = np.array([c.non_moving_minutes for c in scores])
    alarms_per_min = (n / minutes) * 2.0 * minutes.sum() / n.sum()  # sum a T = 2 sum T
    rng = np.random.default_rng(0)
    hits = total = 0
    for _ in range(30):
        for (tt, _, m), a in zip(traces, alarms_per_min, strict=True):
            k = rng.poisson(a * tt[-1] / 60)
            s = event_scores(np.sort(rng.uniform(0, tt[-1], k)), m, span=(tt[0], tt[-1]),
                             lead_window=(0.25, 1.0))
            hits, total = hits + s.n_detected, total + s.n_onsets
    expected = rate_matched_alarm_recall(traces, 2.0)
    assert abs(hits / total - expected) < 4 * np.sqrt(expected * (1 - expected) / total)
    assert expected > random_alarm_recall(2.0) * 1.2  # densities 4:1
    assert np.isnan(rate_matched_alarm_recall([(t, zeros, np.empty((0, 2)))], 1.0))
    with pytest.raises(ValueError, match="non-negative"):
        rate_matched_alarm_recall(traces, -1.0)


def test_oracle_trace_is_the_window_probability_and_tops_the_curve():
    fs = 50.0
    p = np.zeros(3000)
    p[[500, 1500, 2500]] = 1.0
    tr = oracle_trace(p, fs, lead_window=(0.25, 1.0), start=100)
    assert tr.anchor_index[0] == 100
    sure = tr.anchor_index[tr.proba > 0.99]
    # onset at 500 is certain from anchor 450 (lead 1 s) to 487 (lead 0.26 s)
    assert sure[(sure > 400) & (sure < 600)].tolist() == list(range(450, 488))
    moves = np.stack([[10.0, 30.0, 50.0], [11.0, 31.0, 51.0]], axis=1)
    curve = event_curve([(tr.time, tr.proba, moves)])
    assert recall_at(curve, 0.1) == 1.0
    with pytest.raises(ValueError, match="probabilities"):
        oracle_trace([0.5, 1.5], fs)


def test_plot_event_curve_draws_one_line_per_curve_and_the_reference():
    curve = event_curve([_bump_trace(0)])
    ax = plot_event_curve({"model": curve, "other": curve})
    assert len(ax.lines) == 3
    assert "false alarms per minute" in ax.get_xlabel()
    plt.close(ax.figure)


def test_rearm_on_refractory_keeps_warning_while_the_run_lasts():
    t = np.round(np.arange(0, 10, 0.1), 10)
    p = np.where((t >= 1) & (t < 6), 0.9, 0.1)
    assert detect_alarms(t, p, refractory=2.0).tolist() == [1.0]
    assert detect_alarms(t, p, refractory=2.0, rearm="refractory") == pytest.approx([1, 3, 5])
    with pytest.raises(ValueError, match="rearm"):
        detect_alarms(t, p, rearm="refractory")
