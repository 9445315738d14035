"""The simulator's ground truth and the Bayes ceiling: calibrated, at chance without coupling,
in the issue's band at the default coupling, and no single cue gives the task away.

Tolerances. A balanced accuracy at chance has sd sqrt(0.25/n_pos + 0.25/n_neg) / 2 and an
AUC at chance sd sqrt((n_pos + n_neg + 1) / (12 n_pos n_neg)) (Mann-Whitney); "within
chance" is within Z = 3.29 sd (two-sided 99.9 %). The default-coupling targets (ceiling
balanced accuracy in [0.75, 0.92], speed cues <= 0.65, every cue <= 0.85) are the issue's.
Over seeds 0-3 the measured ceiling is 0.79-0.82 (mean 0.80, sd of one estimate ~0.015)
and the final-speed AUC 0.58-0.62 (mean 0.595, sd ~0.017 with ~300 positives), so their
expected values lie >= 3 sd inside the limits: the checks fail for a simulator whose
expectation is outside a limit, not by bad luck at this seed.
"""

import warnings

import numpy as np
import pytest
from sklearn.exceptions import NotFittedError

from skcam.datasets import simulate_recordings
from skcam.labelling import HorizonLabeller, bayes_ceiling, difficulty_card, oracle_scores
from skcam.labelling._difficulty import _cue_values

Z = 3.29


@pytest.fixture(scope="module")
def default_card(default_recordings):
    return difficulty_card(default_recordings, horizon=0.0)


def test_onset_probability_sums_to_the_number_of_movements(default_recordings):
    # Summed over a recording, the onset probability is the expected number of onsets
    # given the intensity path; counts are Poisson around it.
    expected = sum(r.metadata["onset_probability"].sum() for r in default_recordings)
    observed = sum(len(r.metadata["true_onsets"]) for r in default_recordings)
    assert abs(observed - expected) < Z * np.sqrt(expected), (observed, expected)


def test_onset_probability_is_zero_where_no_movement_can_begin(default_recordings):
    for rec in default_recordings:
        h = rec.metadata["onset_probability"]
        pmf = rec.metadata["reaction_delay_pmf"]
        k_min = int(np.flatnonzero(pmf)[0])
        assert np.all((h >= 0) & (h <= 1))
        for start, end in rec.metadata["camera_movements"]:
            # During a movement, and before the shortest reaction delay after it has ended.
            assert np.all(h[start + 1:end] == 0)
            assert np.all(h[end:end + k_min] == 0)
            assert h[start] > 0  # every true onset was possible


def test_intensity_and_causes_are_recorded(default_recordings):
    names = {"recentre", "edge", "reframe", "unprompted"}
    causes = np.concatenate([r.metadata["movement_causes"] for r in default_recordings])
    assert set(causes) == names  # the default scenario uses every mechanism
    for rec in default_recordings:
        lam = rec.metadata["decision_intensity"]
        assert lam.shape == (rec.n_samples,) and np.all(lam >= 0)
        assert len(rec.metadata["movement_causes"]) == len(rec.metadata["true_onsets"])
        assert rec.metadata["ceiling_exact"]


def test_oracle_probabilities_are_calibrated_on_the_labelled_sample(default_recordings):
    # Binned by the oracle's probability, the fraction of positives matches the mean
    # probability within the binomial error of each bin.
    lab = HorizonLabeller(history=2.0, movements="metadata", negatives_per_positive=10,
                          random_state=0)
    _, y, _ = lab.fit_resample(default_recordings)
    q = oracle_scores(lab)
    edges = np.quantile(q, [0, 0.5, 0.8, 0.9, 0.95, 1.0])
    bins = np.clip(np.searchsorted(edges, q, side="right") - 1, 0, edges.size - 2)
    for b in range(edges.size - 1):
        m = bins == b
        p = q[m].mean()
        assert abs(y[m].mean() - p) < Z * np.sqrt(p * (1 - p) / m.sum()) + 1e-3, (b, p)


def test_default_coupling_ceiling_lies_in_the_issue_band(default_card):
    assert 0.75 <= default_card.ceiling_balanced_accuracy <= 0.92, default_card
    assert default_card.ceiling_auc > default_card.ceiling_balanced_accuracy


def test_no_single_cue_gives_the_default_task_away(default_card):
    card = default_card
    assert card.cue_auc["speed_ratio"] <= 0.65, card
    assert card.cue_auc["final_speed"] <= 0.65, card
    assert max(card.cue_auc.values()) <= 0.85, card
    # The ceiling beats every cue: they are functions of what the oracle knows.
    assert card.ceiling_auc > max(card.cue_auc.values())


def test_final_speed_adds_nothing_beyond_the_mechanisms(default_recordings):
    # If the oracle's probability q is the true posterior of the labelled sample, no
    # covariate v of the window adds to it: in the logistic model logit P = logit q + b v
    # the score statistic for b = 0, sum (y - q)(v - mean_w v) / sqrt(sum w (v - mean_w v)^2)
    # with w = q (1 - q), is standard normal. The test is two-sided at Z (0.1 %).
    lab = HorizonLabeller(history=2.0, movements="metadata", negatives_per_positive=20,
                          dtype="float64", random_state=0)
    X, y, _ = lab.fit_resample(default_recordings)
    q = oracle_scores(lab)
    v = np.log(_cue_values(X, lab, lab.fs_)["final_speed"])
    w = q * (1 - q)
    centred = v - np.sum(w * v) / w.sum()
    z = np.sum((y - q) * centred) / np.sqrt(np.sum(w * centred**2))
    assert abs(z) < Z, z


def test_negative_control_ceiling_and_cues_are_at_chance():
    card = difficulty_card(simulate_recordings(coupling=0.0, random_state=0))
    assert abs(card.ceiling_balanced_accuracy - 0.5) < card.chance_interval_ba, card
    assert abs(card.ceiling_auc - 0.5) < card.chance_interval_auc, card
    for cue, auc in card.cue_auc.items():  # two-sided AUCs: max(AUC, 1 - AUC)
        assert auc - 0.5 < card.chance_interval_auc, (cue, card)


def test_bayes_rule_maximises_balanced_accuracy():
    # Synthetic calibrated scores: the likelihood-ratio-1 threshold (score > base rate)
    # must match the best threshold of a grid, up to the grid's optimism (< 2 sd of a
    # balanced accuracy with these sample sizes, sd ~0.0015).
    rng = np.random.default_rng(0)
    x = rng.normal(size=200_000)
    p = 1 / (1 + np.exp(-(2 * x - 3)))
    y = (rng.random(x.size) < p).astype(int)
    ba, auc = bayes_ceiling(y, p)
    grid = np.quantile(p, np.linspace(0.01, 0.99, 197))
    best = max((np.mean(p[y == 1] > t) + np.mean(p[y == 0] <= t)) / 2 for t in grid)
    assert ba >= best - 0.004, (ba, best)
    assert 0.5 < ba < auc < 1


def test_ceiling_on_a_balanced_subset_needs_the_whole_samples_base_rate():
    # Balanced accuracy does not depend on the class ratio, so the oracle's ceiling on a
    # balanced test subset (all positives, as many negatives) must match the whole
    # sample's: TPR is the same, TNR is a binomial estimate over n_sub negatives, so the
    # two differ by at most 3.29 sd = 3.29 * sqrt(0.25 / n_sub) / 2. Thresholding at the
    # subset's own rate (0.5) instead lands far below (the bug this guards against).
    rng = np.random.default_rng(1)
    x = rng.normal(size=100_000)
    p = 1 / (1 + np.exp(-(2 * x - 3)))
    y = (rng.random(x.size) < p).astype(int)
    full, _ = bayes_ceiling(y, p)
    pos, neg = np.flatnonzero(y == 1), np.flatnonzero(y == 0)
    sub = np.concatenate([pos, rng.choice(neg, pos.size, replace=False)])
    tol = 3.29 * np.sqrt(0.25 / pos.size) / 2
    right, _ = bayes_ceiling(y[sub], p[sub], base_rate=y.mean())
    wrong, _ = bayes_ceiling(y[sub], p[sub])
    assert abs(right - full) < tol, (right, full, tol)
    assert wrong < full - 5 * tol, (wrong, full)
    with pytest.raises(ValueError, match=r"'base_rate' parameter of bayes_ceiling must be a "
                                         r"float in the range \(0.0, 1.0\)"):
        bayes_ceiling(y[sub], p[sub], base_rate=1.5)


def test_oracle_with_detected_movements_is_an_informative_lower_estimate(small_recordings):
    results = {}
    for movements in ("metadata", "detect"):
        lab = HorizonLabeller(history=2.0, movements=movements, negatives_per_positive=10,
                              random_state=0)
        _, y, _ = lab.fit_resample(small_recordings)
        sd = np.sqrt((y.size + 1) / (12.0 * y.sum() * (y == 0).sum()))
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            results[movements] = bayes_ceiling(y, oracle_scores(lab))[1]
        assert any("lower estimate" in str(w.message) for w in caught) == (
            movements == "detect")
    # The lag-smeared oracle of detected onsets is documented as below the exact one,
    # yet well above chance (~50 positives: AUC sd ~0.04).
    assert results["detect"] > 0.5 + Z * sd, results
    assert results["detect"] < results["metadata"] + Z * sd, results


def test_card_prints_a_table_and_converts_to_a_frame(default_card):
    text = str(default_card)
    assert "Bayes ceiling" in text and "final_speed" in text
    pd = pytest.importorskip("pandas")
    frame = default_card.to_frame()
    assert isinstance(frame, pd.DataFrame)
    assert frame.loc["final_speed", "auc"] == pytest.approx(default_card.cue_auc["final_speed"])
    assert default_card.n_positives + default_card.n_negatives == default_card.y.size


def test_preparatory_slowdown_is_flagged_and_reappears_as_a_tell():
    recs = simulate_recordings(n_experts=2, n_novices=0, duration=300.0,
                               scenario={"recentre": 0.5, "unprompted": 0.5, "slowdown": 1.0},
                               random_state=0)
    assert not recs[0].metadata["ceiling_exact"]
    with pytest.warns(UserWarning, match="preparatory"):
        card = difficulty_card(recs)
    # The old simulator's tell: windows end slower before a movement.
    assert card.cue_direction["final_speed"] == "lower"
    assert card.cue_auc["final_speed"] > 0.5 + card.chance_interval_auc, card


def test_bad_inputs_raise(small_recordings):
    with pytest.raises(NotFittedError):
        oracle_scores(HorizonLabeller())
    from conftest import make_recording

    lab = HorizonLabeller(history=1.0, negatives_per_positive=2, random_state=0)
    lab.fit_resample([make_recording([300, 900])])
    with pytest.raises(ValueError, match="ground truth"):
        oracle_scores(lab)
    with pytest.raises(ValueError, match="equal length"):
        bayes_ceiling([0, 1], [0.5])
    with pytest.raises(ValueError, match="both classes"):
        bayes_ceiling([1, 1], [0.5, 0.6])
    with pytest.raises(ValueError, match="NaN"):
        bayes_ceiling([0, 1], [0.5, np.nan])
