"""The event-level ceiling (skcam.metrics.ceiling_trace / ceiling_alarms / event_ceiling)."""

import numpy as np
import pytest
from sklearn.pipeline import make_pipeline

from skcam import HorizonLabeller, KinematicFilter, Windower, make_camera_pipeline
from skcam.baselines import TrackingRule
from skcam.datasets import simulate_recordings
from skcam.metrics import (
    ceiling_alarms,
    ceiling_trace,
    default_thresholds,
    event_ceiling,
    event_curve,
    hull_recall,
    oracle_trace,
    random_alarm_recall,
    recall_at,
    upper_hull,
)
from skcam.online import StreamingPredictor, recording_traces

FS = 50.0
START, HOP = 100, 5


def _fixed_delay(k):
    pmf = np.zeros(k + 1)
    pmf[k] = 1.0
    return pmf


def test_ceiling_trace_is_the_lead_window_probability_of_a_constant_intensity():
    # intensity 2/s, delay 10 samples, window [13, 50] samples: an onset there needs a
    # decision in [a + 3, a + 40] (38 samples) and none in the 13 samples before.
    lam, pmf = np.full(4000, 2.0), _fixed_delay(10)
    tr = ceiling_trace(lam, [[3000, 3100]], FS, pmf)
    per = -np.expm1(-2.0 / FS)  # decision probability per sample
    expected = (1 - per) ** 13 * (1 - (1 - per) ** 38)
    np.testing.assert_allclose(tr.proba[500:2900], expected, rtol=1e-9)
    assert np.all(tr.proba[3001:3100] == 0.0)  # the camera moves
    # right after the movement no decision can be pending, so none can start the camera
    # before the window: only the 3 samples [e, e + 3) must pass without a decision
    np.testing.assert_allclose(tr.proba[3100], (1 - per) ** 3 * (1 - (1 - per) ** 38),
                               rtol=1e-9)


def test_sure_decision_gives_one_alarm_in_the_window_and_costs_nothing_else():
    lam = np.zeros(3000)
    lam[[800, 2000]] = 1e4  # two sure decisions; delay 30 samples
    moves = [[830, 900], [2030, 2100]]
    for cost in (0.1, 1.0, 100.0):
        a = ceiling_alarms(lam, moves, FS, _fixed_delay(30), cost=cost, start=START, hop=HOP)
        lead = np.array([830, 2030]) / FS - a
        assert a.size == 2 and np.all((lead >= 0.25 - 1e-9) & (lead <= 1.0 + 1e-9))


def test_upper_hull_is_concave_through_the_origin_and_non_decreasing():
    rng = np.random.default_rng(0)
    x, y = rng.random(50) * 5, rng.random(50)
    hx, hy = upper_hull(x, y)
    assert hx[0] == 0 and hy[0] == 0 and np.all(np.diff(hx) > 0) and np.all(np.diff(hy) >= 0)
    slopes = np.diff(hy) / np.diff(hx)
    assert np.all(np.diff(slopes) <= 1e-12)  # concave
    # every point lies on or below the hull
    assert np.all(y <= np.interp(x, hx, hy) + 1e-12)


def test_hull_recall_dominates_each_curve_and_mixes_them():
    rng = np.random.default_rng(1)
    curves = [{"false_alarms_per_minute": np.sort(rng.random(30) * 4),
               "recall": np.sort(rng.random(30))} for _ in range(2)]
    for rate in (0.0, 0.3, 1.0, 2.5, 10.0):
        both = hull_recall(curves, rate)
        # the hull holds every point: never below either curve's best point at that rate
        assert both >= max(recall_at(c, rate) for c in curves) - 1e-12
        assert both >= hull_recall(curves[:1], rate) - 1e-12
        # and it is the hull of all points: the interpolation of upper_hull's vertices
        hx, hy = upper_hull(np.r_[curves[0]["false_alarms_per_minute"],
                                  curves[1]["false_alarms_per_minute"]],
                            np.r_[curves[0]["recall"], curves[1]["recall"]])
        assert both == pytest.approx(np.interp(rate, hx, hy))
    assert hull_recall(curves, 0.0) == 0.0  # through the origin: no alarm, no recall
    with pytest.raises(ValueError, match="at least one"):
        hull_recall([], 1.0)
    with pytest.raises(ValueError, match="non-negative"):
        hull_recall(curves, -1.0)
    with pytest.raises(ValueError, match="false_alarms_per_minute"):
        hull_recall([{"recall": [0.1]}], 1.0)
    with pytest.raises(ValueError, match="same length"):
        hull_recall([{"false_alarms_per_minute": [1.0, 2.0], "recall": [0.1]}], 1.0)


def test_validation_names_the_problem():
    with pytest.raises(ValueError, match="delay_pmf"):
        ceiling_trace(np.ones(100), [], FS, [0.5, 0.2])
    with pytest.raises(ValueError, match="decision_intensity"):
        ceiling_trace(-np.ones(100), [], FS, [0.0, 1.0])
    with pytest.raises(ValueError, match="movements"):
        ceiling_trace(np.ones(100), [[50, 40]], FS, [0.0, 1.0])
    with pytest.raises(ValueError, match="cost"):
        ceiling_alarms(np.ones(100), [], FS, [0.0, 1.0], cost=-1.0)
    with pytest.raises(ValueError, match="camera_movements"):
        event_ceiling([{"decision_intensity": np.ones(100)}])


@pytest.fixture(scope="module")
def coupled():
    return simulate_recordings(n_experts=1, n_novices=1, duration=600.0, random_state=5)


def test_ceiling_tops_ground_truth_scores_and_fitted_models(coupled):
    # The ceiling maximises expected recall - cost * false alarms over every alarm policy
    # given the intensity path, so in expectation no score computed from that path (or
    # from less: kinematics) does better at any false-alarm rate, whatever its rule. The
    # curves below pick their best threshold on the scored data, which lifts a realized
    # recall above its expectation by about a binomial sd at most: tolerance 2 sd.
    truths = [dict(r.metadata, fs=r.fs) for r in coupled]
    ceiling = event_ceiling(truths, start=START, hop=HOP)
    scores = {"q": [], "intensity now": [], "onset probability": []}
    for r in coupled:
        m = r.metadata
        q = ceiling_trace(m["decision_intensity"], m["camera_movements"], r.fs,
                          m["reaction_delay_pmf"], start=START, hop=HOP)
        moves = m["camera_movements"] / r.fs
        scores["q"].append((q.time, q.proba, moves))
        scores["intensity now"].append(
            (q.time, m["decision_intensity"][np.maximum(q.anchor_index - 1, 0)], moves))
        o = oracle_trace(m["onset_probability"], r.fs, start=START, hop=HOP)
        scores["onset probability"].append((o.time, o.proba, moves))
    # and two fitted models, streamed: the reactive rule and a window model (fitted on these
    # very recordings: in-sample, so if anything optimistic)
    labeller = HorizonLabeller(horizon=0.5, history=2.0, movements="metadata",
                               random_state=0)
    X, y, _ = labeller.fit_resample(coupled)
    moves = {r.name: r.metadata["camera_movements"] for r in coupled}
    for name, model in (
            ("reactive rule", make_pipeline(KinematicFilter(mode="causal"),
                                            Windower(duration=1.0), TrackingRule())),
            ("features-logreg", make_camera_pipeline("features-logreg", random_state=0))):
        model.fit(X, y)
        scores[name] = [(t.time, t.proba, t.movements) for t in recording_traces(
            StreamingPredictor(model, hop=HOP), coupled, movements=moves)]
    n = ceiling.n_onsets
    for name, traces in scores.items():
        th = default_thresholds(np.concatenate([p for _, p, _ in traces]), n=60)
        for rule in ({"refractory": 2.0, "movement_refractory": 1.0},
                     {"refractory": 0.5, "rearm": "refractory"}):
            curve = event_curve(traces, thresholds=th, **rule)
            for rate in (0.5, 1.0, 2.0):
                r = recall_at(curve, rate)
                tol = 2 * np.sqrt(max(r * (1 - r), 1.0 / n) / n)
                assert recall_at(ceiling, rate) >= r - tol, (name, rule, rate)
    # and the ceiling is far above random alarms here (coupling 1)
    assert recall_at(ceiling, 1.0) > 5 * random_alarm_recall(1.0)


def test_ceiling_equals_random_alarms_at_coupling_zero():
    # Coupling 0 with one movement rate for every surgeon: the intensity is the same
    # constant everywhere, so the ceiling knows only the movement history. Its curve is
    # the chord from (0, 0) to alarms tiling the stream, whose slope exceeds random
    # alarms' ((L_max - L_min) / 60 per false alarm per minute) by two first-order
    # effects, each at most nu * L_max / 60 (nu: onsets per non-moving minute): the axis
    # counts false alarms only (that share of random alarms is true or late), and after
    # each movement the ceiling skips the stretch where no onset can come yet (< L_max).
    # Noise: the tiled point's recall is binomial over n onsets (relative sd
    # sqrt((1 - R) / (R n))) and its false alarms Poisson (relative sd 1 / sqrt(N)).
    recs = simulate_recordings(n_experts=2, n_novices=0, duration=600.0, coupling=0.0,
                               movement_rate=4.0, random_state=0, version=2)
    curve = event_ceiling([dict(r.metadata, fs=r.fs) for r in recs], start=START, hop=HOP)
    nu = curve.n_onsets / curve.non_moving_minutes
    tiled = curve.vertices[-1]
    n_fa = tiled.rate * curve.non_moving_minutes
    sd = np.hypot(np.sqrt((1 - tiled.recall) / (tiled.recall * curve.n_onsets)),
                  1 / np.sqrt(n_fa))
    for rate in (0.5, 1.0, 2.0):
        ratio = recall_at(curve, rate) / random_alarm_recall(rate)
        assert 1 - 3 * sd <= ratio <= 1 + 2 * nu * 1.0 / 60 + 3 * sd, (rate, ratio)
