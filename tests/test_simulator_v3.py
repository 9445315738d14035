"""Simulator v3: surgeons with traits, population-calibrated rates, the population ceiling.

Seeds: the population calibration (benchmarks/calibrate_population.py) uses seeds from
10**6 to 10**6 + 10 * 800; the tests here use seeds below 10**3 (simulate_recordings) or
from 2 * 10**6 (the counts-only path), so no test re-uses a calibration surgeon.
"""

import numpy as np
import pytest
from scipy import stats
from sklearn.metrics import roc_auc_score

from skcam.datasets import (
    MOVEMENTS_PER_10_MIN,
    TASKS,
    CameraMechanism,
    default_scenario,
    draw_surgeon_traits,
    simulate_recordings,
)
from skcam.datasets import _simulator as sim
from skcam.labelling import HorizonLabeller, bayes_ceiling, oracle_scores
from skcam.metrics import event_ceiling, population_survival, recall_at

SHORT = dict(n_experts=1, n_novices=1, duration=120.0)


def test_version_3_is_the_default_and_version_2_stays_reachable():
    a = simulate_recordings(random_state=4, **SHORT)
    b = simulate_recordings(random_state=4, version=3, **SHORT)
    for ra, rb in zip(a, b, strict=True):
        for attr in ("position", "gripper", "camera"):
            np.testing.assert_array_equal(getattr(ra, attr), getattr(rb, attr))
        assert ra.metadata.keys() == rb.metadata.keys()
        np.testing.assert_array_equal(ra.metadata["onset_probability"],
                                      rb.metadata["onset_probability"])
        assert "population_onset_probability" in ra.metadata
    v2 = simulate_recordings(random_state=4, version=2, **SHORT)
    assert all("population_onset_probability" not in r.metadata for r in v2)
    assert not np.array_equal(v2[0].camera, a[0].camera)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(version=2, trait_spread=0.5), "trait_spread is a setting of simulator v3"),
        (dict(version=3, movement_rate=2.0, tasks=["suturing"]), "movement_rate='paper'"),
        (dict(version=4), "version"),
        (dict(version=3, trait_spread=-1.0), "trait_spread"),
    ],
)
def test_bad_v3_arguments_raise(kwargs, message):
    with pytest.raises(ValueError, match=message):
        simulate_recordings(**{**SHORT, **kwargs})


def test_v3_refuses_a_mechanism_without_population_rates():
    class ToolsMeet(CameraMechanism):
        name = "tools_meet"

        def drive(self, view, params):
            return np.zeros(len(view["since_subtask"]))

    with pytest.raises(ValueError, match="population base rates only"):
        simulate_recordings(version=3, scenario=[ToolsMeet(0.5)], **SHORT)


def test_a_surgeon_keeps_the_traits_and_a_task_changes_only_the_base_rates():
    recs = simulate_recordings(version=3, random_state=0, **SHORT)
    by_surgeon = {}
    for rec in recs:
        by_surgeon.setdefault(rec.surgeon, []).append(rec.metadata)
    for metas in by_surgeon.values():
        a, b = metas
        assert a["surgeon_sensitivity"] == b["surgeon_sensitivity"]
        assert a["surgeon_parameters"] == b["surgeon_parameters"]
        assert a["surgeon_reaction_s"] == b["surgeon_reaction_s"]
        # rate / base rate = c g s_m for a kinematic mechanism: the surgeon's, not the task's
        for name in ("recentre", "edge", "reframe"):
            ratio = [m["mechanism_rates"][name] / m["base_rates"][name] for m in metas]
            assert ratio[0] == pytest.approx(ratio[1], rel=1e-12)
    # Surgeons differ: two of them share no sensitivity.
    s = [m[0]["surgeon_sensitivity"] for m in by_surgeon.values()]
    assert all(s[0][k] != s[1][k] for k in s[0])


def test_trait_spread_zero_gives_every_surgeon_the_population_centre():
    mechanisms = default_scenario()
    a = draw_surgeon_traits(1, "expert", mechanisms, spread=0.0)
    b = draw_surgeon_traits(2, "expert", mechanisms, spread=0.0)
    assert a == b
    assert a["parameters"]["recentre"] == {"dead_zone": 0.175, "dwell_s": 3.0}
    # ... and spread scales the distribution about that centre.
    wide = [draw_surgeon_traits(s, "novice", mechanisms)["reaction_s"] for s in range(200)]
    half = [draw_surgeon_traits(s, "novice", mechanisms, spread=0.5)["reaction_s"]
            for s in range(200)]
    assert min(wide) >= 0.3 and max(wide) <= 0.7
    assert min(half) >= 0.4 and max(half) <= 0.6
    np.testing.assert_allclose(np.array(half) - 0.5, 0.5 * (np.array(wide) - 0.5))


def test_path_drives_reproduce_the_schedule_drives():
    decision, mechanisms = sim._v3_mechanisms(default_scenario())
    for seed, level, task, preparation in [(2_000_001, "expert", TASKS[0], {}),
                                           (2_000_011, "novice", TASKS[1], {"slowdown": 1.0})]:
        traits = draw_surgeon_traits(seed, level, mechanisms)
        # 5 min: a low-sensitivity surgeon may make no movement in a shorter recording
        _, scene, _, _, out = sim._v3_schedule(seed, 15000, 50.0, 2, task, traits, "S", 1.0,
                                               "smooth", decision, preparation)
        assert out["onsets"].size > 1
        np.testing.assert_array_equal(sim._path_drives(scene, out), out["drives"])


# -- the population calibration ------------------------------------------------------------

N_SURGEONS = 200  # per level


@pytest.fixture(scope="module")
def population_counts():
    """Counts of N_SURGEONS new surgeons per level, both tasks each (10 min, counts only)."""
    decision, mechanisms = sim._v3_mechanisms(default_scenario())
    counts = {key: [] for key in MOVEMENTS_PER_10_MIN}
    for li, level in enumerate(("expert", "novice")):
        for i in range(N_SURGEONS):
            seed = 2_000_000 + 10 * (i + N_SURGEONS * li)
            traits = draw_surgeon_traits(seed, level, mechanisms)
            for ti, task in enumerate(TASKS):
                *_, out = sim._v3_schedule(seed + 1 + 4 * ti, 30000, 50.0, 2, task, traits,
                                           "S", 1.0, "smooth", decision, {})
                counts[(level, task)].append(out["onsets"].size)
    return {key: np.array(v, float) for key, v in counts.items()}


def test_population_mean_counts_match_the_paper(population_counts):
    # Tolerance: the mean of n surgeons' counts has relative sd CV / sqrt(n); the
    # calibration measured between-surgeon CVs of 0.42-0.59 per (level, task)
    # (benchmarks/results/calibrate_population.csv, 400 surgeons per level), so at
    # n = 200 the sd is <= 4.2 %, and the calibration's own sampling error (its 400
    # surgeons) adds <= 3 %: the +-10 % band of the issue is >= 1.9 sd of the difference
    # in every cell. It fails for a calibration off by more than ~10 %.
    for key, target in MOVEMENTS_PER_10_MIN.items():
        mean = population_counts[key].mean()
        assert abs(mean / target - 1) <= 0.10, (key, mean, target)


def test_counts_vary_between_surgeons(population_counts):
    # A surgeon's traits, not a quota: the counts vary more than Poisson noise alone
    # (variance / mean = 1); a dispersion test at the 0.1 % level.
    for key, c in population_counts.items():
        dispersion = c.var(ddof=1) / c.mean()
        p = stats.chi2.sf(dispersion * (c.size - 1), c.size - 1)
        assert p < 1e-3, (key, dispersion)


# -- the two ceilings ----------------------------------------------------------------------


def _ceilings(recs, horizon=0.5):
    """(oracle AUC, population AUC, bootstrap sd of their difference, n_pos, n_neg)."""
    lab = HorizonLabeller(horizon=horizon, history=2.0, movements="metadata",
                          negatives_per_positive=20, random_state=0)
    _, y, _ = lab.fit_resample(recs)
    oracle = oracle_scores(lab)
    for rec in recs:  # the same anchors, scored by the population's onset probability
        lab.ground_truth_[rec.name]["onset_probability"] = (
            rec.metadata["population_onset_probability"])
    population = oracle_scores(lab)
    rng = np.random.default_rng(0)
    diffs = []
    for _ in range(200):
        i = rng.integers(0, y.size, y.size)
        if y[i].min() == y[i].max():
            continue
        diffs.append(roc_auc_score(y[i], oracle[i]) - roc_auc_score(y[i], population[i]))
    return (bayes_ceiling(y, oracle)[1], bayes_ceiling(y, population)[1], np.std(diffs),
            int(y.sum()), int((y == 0).sum()))


@pytest.fixture(scope="module")
def v3_recordings():
    return simulate_recordings(n_experts=2, n_novices=2, duration=300.0, version=3,
                               random_state=0)


def test_population_metadata_is_a_marginal_onset_probability(v3_recordings):
    for rec in v3_recordings:
        meta = rec.metadata
        h, lam = meta["population_onset_probability"], meta["population_decision_intensity"]
        pmf = meta["population_reaction_delay_pmf"]
        assert h.shape == lam.shape == (rec.n_samples,)
        assert np.all((h >= 0) & (h <= 1)) and np.all(lam >= 0)
        assert pmf.sum() == pytest.approx(1.0) and np.all(pmf >= 0)
        for start, end in meta["camera_movements"]:
            assert np.all(h[start + 1:end] == 0) and np.all(lam[start:end] == 0)
        assert meta["population_draws"] == sim._POPULATION_DRAWS
        assert meta["version"] == 3


def test_the_population_ceiling_is_below_the_oracle(v3_recordings):
    oracle, population, sd, *_ = _ceilings(v3_recordings)
    # sd: bootstrap sd of the paired AUC difference over anchors; the population ceiling
    # may exceed the oracle's by chance on a finite sample, never by 2 sd in expectation.
    assert population <= oracle + 2 * sd, (oracle, population, sd)
    assert oracle > 0.6  # the check is not vacuous: there is something to know


def test_the_ceilings_are_equal_without_trait_spread():
    recs = simulate_recordings(duration=180.0, version=3, trait_spread=0.0, random_state=1,
                               **{k: v for k, v in SHORT.items() if k != "duration"})
    for rec in recs:
        meta = rec.metadata
        np.testing.assert_allclose(meta["population_onset_probability"],
                                   meta["onset_probability"], rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(meta["population_decision_intensity"],
                                   meta["decision_intensity"], rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(meta["population_reaction_delay_pmf"],
                                   meta["reaction_delay_pmf"], rtol=1e-12, atol=1e-15)
        # ... and the event level's survival is the surgeon's own
        own = population_survival([meta["decision_intensity"]], meta["camera_movements"],
                                  rec.fs, [meta["reaction_delay_pmf"]])
        for a, b in zip(meta["population_survival"].log_survival, own.log_survival,
                        strict=True):
            np.testing.assert_allclose(a, b, rtol=1e-10, atol=1e-12)
    truths = [dict(r.metadata, fs=r.fs) for r in recs]
    np.testing.assert_array_equal(
        event_ceiling(truths, ceiling="population", start=100, hop=5).recall,
        event_ceiling(truths, start=100, hop=5).recall)


def test_the_event_population_ceiling_is_below_the_oracle(v3_recordings):
    truths = [dict(r.metadata, fs=r.fs) for r in v3_recordings]
    oracle = event_ceiling(truths, start=100, hop=5)
    population = event_ceiling(truths, ceiling="population", start=100, hop=5)
    # the oracle's plan is the best policy given the truth, the population's one policy;
    # realised, it can pass the oracle's by binomial noise on n onsets: 2 sd
    n = oracle.n_onsets
    for rate in (0.5, 1.0, 2.0):
        r = recall_at(oracle, rate)
        assert recall_at(population, rate) <= r + 2 * np.sqrt(max(r * (1 - r), 1 / n) / n)
    assert population.area < oracle.area  # the traits matter here: not vacuous


def test_both_ceilings_are_at_chance_without_coupling():
    recs = simulate_recordings(n_experts=2, n_novices=2, duration=300.0, version=3,
                               coupling=0.0, random_state=2)
    oracle, population, _, n_pos, n_neg = _ceilings(recs)
    sd = np.sqrt((n_pos + n_neg + 1) / (12 * n_pos * n_neg))  # AUC at chance (Mann-Whitney)
    assert abs(oracle - 0.5) <= 2 * sd, (oracle, sd)
    assert abs(population - 0.5) <= 2 * sd, (population, sd)


def test_at_coupling_zero_the_event_population_ceiling_reads_only_the_clock():
    # Coupling 0: every draw's intensity is its constant unprompted rate, so the
    # population's survival is the same function of the time since the last movement in
    # every segment of a recording: its plans read nothing of the kinematics (chance),
    # only the clock and the recording's level and task. What that clock and those rates
    # are worth over random alarms is on the online results page.
    recs = simulate_recordings(n_experts=1, n_novices=1, duration=300.0, version=3,
                               coupling=0.0, random_state=2)
    for rec in recs:
        logs = rec.metadata["population_survival"].log_survival
        longest = max(logs, key=len)
        for log_g in logs:
            np.testing.assert_allclose(log_g, longest[: log_g.size], rtol=1e-9, atol=1e-12)
    truths = [dict(r.metadata, fs=r.fs) for r in recs]
    oracle = event_ceiling(truths, start=100, hop=5)
    population = event_ceiling(truths, ceiling="population", start=100, hop=5)
    n = oracle.n_onsets
    r = recall_at(oracle, 1.0)
    assert recall_at(population, 1.0) <= r + 2 * np.sqrt(max(r * (1 - r), 1 / n) / n)


def test_a_logistic_model_on_the_true_drives_does_not_beat_the_population_ceiling():
    # The population ceiling is what a model trained on other surgeons can reach in
    # expectation; a balanced logistic regression on the held-out surgeon's own
    # mechanism drives (intensity_by_mechanism / rate, averaged over the last 0.25-2 s
    # before each anchor), with weights pooled over the other surgeons (leave one
    # surgeon out), must not beat it by more than 2 binomial standard errors of its
    # balanced accuracy, 0.5 sqrt(TPR (1 - TPR) / n_pos + TNR (1 - TNR) / n_neg).
    from sklearn.linear_model import LogisticRegression
    from sklearn.metrics import balanced_accuracy_score, confusion_matrix
    from sklearn.model_selection import GroupKFold, cross_val_predict

    recs = simulate_recordings(version=3, random_state=11)
    lab = HorizonLabeller(history=2.0, movements="metadata", random_state=0)
    _, y, groups = lab.fit_resample(recs)
    anchors, by_name = lab.anchors_, {r.name: r for r in recs}
    drives = {}
    for rec in recs:
        m = rec.metadata
        drives[rec.name] = [np.asarray(m["intensity_by_mechanism"][k]) / m["mechanism_rates"][k]
                            for k in m["intensity_by_mechanism"] if m["mechanism_rates"][k] > 0]
    rows = []
    for name, i in zip(anchors.recording, anchors.anchor_index, strict=True):
        fs = by_name[name].fs
        # samples before the anchor only: the anchor itself is a positive's onset
        rows.append([d[max(0, i - int(s * fs)):i].mean() for d in drives[name]
                     for s in (0.25, 0.5, 1.0, 2.0)])
    features = np.log1p(100 * np.array(rows))
    pred = cross_val_predict(LogisticRegression(class_weight="balanced", max_iter=2000),
                             features, y, groups=groups, cv=GroupKFold(len(set(groups))))
    tn, fp, fn, tp = confusion_matrix(y, pred).ravel()
    tpr, tnr = tp / (tp + fn), tn / (tn + fp)
    se = 0.5 * np.sqrt(tpr * (1 - tpr) / (tp + fn) + tnr * (1 - tnr) / (tn + fp))
    model = balanced_accuracy_score(y, pred)
    population, _ = bayes_ceiling(y, oracle_scores(lab, ceiling="population"))
    assert model <= population + 2 * se, (model, population, se)
    assert model > 0.6  # the drives do carry the timing: the check is not vacuous
