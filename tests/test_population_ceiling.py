"""The two ceilings, oracle and population, at the window and the event level.

The recordings are hand-made: the oracle's ground truth is a known intensity, the
camera movements are drawn from it, and the population's ground truth is a known blur
of the oracle's (what a model that does not know the surgeon's traits can know). So
which key each ceiling reads, and that the population ceiling is at most the oracle's,
can be checked without the simulator (``tests/test_simulator_v3.py`` checks them on
its recordings).
"""

import numpy as np
import pytest
from conftest import make_recording

from skcam.labelling import HorizonLabeller, bayes_ceiling, difficulty_card, oracle_scores
from skcam.metrics import event_ceiling, population_survival, recall_at

FS = 50.0
N = 15000  # 300 s
MOVE = 50  # samples a movement lasts (make_recording's move_s=1.0)
HOT, COLD = 0.01, 0.0002  # onset probability per sample in hot / cold blocks


def _blocks(rng, block=75):
    """Oracle onset probability: 1.5-s blocks, hot or cold at random."""
    hot = rng.random(N // block + 1) < 0.5
    return np.where(np.repeat(hot, block)[:N], HOT, COLD)


def _blur(h, seconds=6.0):
    """The population's probability: ``h`` averaged over a centred window of ``seconds``."""
    k = int(seconds * FS)
    return np.convolve(h, np.ones(k) / k, mode="same")


def _draw_onsets(h, rng):
    """Onsets drawn sample by sample from ``h``; none while the camera moves."""
    onsets, t = [], 0
    u = rng.random(h.size)
    while t < h.size - MOVE:
        if u[t] < h[t]:
            onsets.append(t)
            t += MOVE
        t += 1
    return onsets


def _recordings(population=True, n=3, seed=0):
    rng = np.random.default_rng(seed)
    recs = []
    for i in range(n):
        h = _blocks(rng)
        onsets = _draw_onsets(h, rng)
        rec = make_recording(onsets, n_samples=N, fs=FS, seed=seed + i, name=f"r{i}",
                             surgeon=f"S{i}")
        rec.metadata.update(onset_probability=h, true_onsets=np.asarray(onsets),
                            camera_movements=np.array([[o, o + MOVE] for o in onsets]))
        if population:
            rec.metadata["population_onset_probability"] = _blur(h)
        recs.append(rec)
    return recs


def _labelled(recs):
    lab = HorizonLabeller(history=2.0, movements="metadata", dtype="float64",
                          random_state=0)
    _, y, _ = lab.fit_resample(recs)
    return lab, y


def test_each_ceiling_reads_its_own_key():
    recs = _recordings()
    lab, _ = _labelled(recs)
    a = lab.anchors_
    for ceiling, key in (("oracle", "onset_probability"),
                         ("population", "population_onset_probability")):
        scores = oracle_scores(lab, kind="event", ceiling=ceiling)
        expected = np.concatenate([
            recs[int(name[1:])].metadata[key][a.anchor_index[a.recording == name]]
            for name in np.unique(a.recording)])
        order = np.concatenate([np.flatnonzero(a.recording == name)
                                for name in np.unique(a.recording)])
        np.testing.assert_array_equal(scores[order], expected)
    # the default is the oracle: v2 behaviour unchanged
    np.testing.assert_array_equal(oracle_scores(lab), oracle_scores(lab, ceiling="oracle"))


def test_population_ceiling_is_below_the_oracle_and_equal_without_trait_spread():
    recs = _recordings()
    lab, y = _labelled(recs)
    oracle = bayes_ceiling(y, oracle_scores(lab))
    population = bayes_ceiling(y, oracle_scores(lab, ceiling="population"))
    # The oracle's score is the true probability, so no other score of the same anchors
    # has a higher AUC or balanced accuracy in expectation. Realised on these anchors,
    # a score can exceed it by chance; the Mann-Whitney AUC's sd under chance,
    # sqrt((n_pos + n_neg + 1) / (12 n_pos n_neg)), bounds that noise (and that of
    # balanced accuracy, sqrt(0.25/n_pos + 0.25/n_neg) / 2): 2 sd of tolerance.
    n_pos, n_neg = int(y.sum()), int((y == 0).sum())
    sd_auc = np.sqrt((n_pos + n_neg + 1) / (12.0 * n_pos * n_neg))
    sd_ba = np.sqrt(0.25 / n_pos + 0.25 / n_neg) / 2
    assert population[1] <= oracle[1] + 2 * sd_auc, (population, oracle)
    assert population[0] <= oracle[0] + 2 * sd_ba, (population, oracle)
    # and the blur costs something real here: a 6-s average over 1.5-s blocks mixes hot
    # and cold anchors (measured over seeds 0-2: 0.10-0.13 below the oracle's AUC, 2 sd
    # is 0.06), so the check above is not met by reading the oracle's key twice
    assert population[1] < oracle[1] - 2 * sd_auc, (population, oracle)
    # No trait spread: the population's probability is the oracle's, so are the ceilings.
    for rec in recs:
        rec.metadata["population_onset_probability"] = rec.metadata["onset_probability"].copy()
    lab, y = _labelled(recs)
    np.testing.assert_array_equal(oracle_scores(lab, ceiling="population"), oracle_scores(lab))


def test_an_uninformative_population_sits_at_chance():
    # A population probability constant in time (traits unknown, nothing else to go on):
    # every anchor is scored alike, so the AUC is 0.5 exactly and the rule accepts none.
    recs = _recordings()
    for rec in recs:
        rec.metadata["population_onset_probability"] = np.full(N, 0.002)
    lab, y = _labelled(recs)
    ba, auc = bayes_ceiling(y, oracle_scores(lab, ceiling="population"))
    assert auc == 0.5 and ba == 0.5


def test_population_asked_of_v2_recordings_says_how_to_get_it():
    recs = _recordings(population=False)
    lab, _ = _labelled(recs)
    with pytest.raises(ValueError, match=r"(?s)r0.*version=3"):
        oracle_scores(lab, ceiling="population")
    with pytest.raises(ValueError, match="ceiling"):
        oracle_scores(lab, ceiling="surgeon")
    # one recording with it, one without: the one lacking it is named
    mixed = _recordings()
    del mixed[1].metadata["population_onset_probability"]
    lab, _ = _labelled(mixed)
    with pytest.raises(ValueError, match=r"\['r1'\]"):
        oracle_scores(lab, ceiling="population")
    bad = _recordings()
    bad[0].metadata["population_onset_probability"] = np.full(N, 2.0)
    lab, _ = _labelled(bad)
    with pytest.raises(ValueError, match=r"r0.*\[0, 1\]"):
        oracle_scores(lab, ceiling="population")


def test_difficulty_card_shows_both_ceilings_when_the_data_carry_both():
    recs = _recordings()
    card = difficulty_card(recs)
    lab, y = _labelled(recs)
    assert card.ceiling_auc == bayes_ceiling(card.y, card.oracle_scores)[1]
    assert card.population_ceiling_auc == pytest.approx(
        bayes_ceiling(card.y, card.population_oracle_scores)[1])
    assert card.population_ceiling_auc < card.ceiling_auc  # as measured above
    text = str(card)
    assert "Bayes ceiling (oracle)" in text and "Bayes ceiling (population)" in text
    assert "not recorded" not in text
    assert list(card.to_frame().index[:2]) == ["Bayes ceiling (oracle)",
                                               "Bayes ceiling (population)"]
    # v2 data: the oracle only, and the card says so
    card = difficulty_card(_recordings(population=False))
    assert card.population_ceiling_auc is None and card.population_oracle_scores is None
    text = str(card)
    assert "Bayes ceiling (population)" not in text
    assert "population ceiling: not recorded" in text and "version=3" in text


# -- event level ---------------------------------------------------------------------

def _truths(seed=0, n=3):
    """Truths whose movements are drawn from the oracle's intensity and delays.

    The surgeon decides at 2/s in hot 2-s blocks (one block in ten) and 0.002/s in
    the others, and starts the camera 10 samples later; the population knows the blocks
    only blurred (6 s) and the delay only as a spread of 5 to 25 samples.
    """
    rng = np.random.default_rng(seed)
    truths = []
    for _ in range(n):
        hot = np.repeat(rng.random(N // 100 + 1) < 0.1, 100)[:N]
        lam = np.where(hot, 2.0, 0.002)
        p = -np.expm1(-lam / FS)
        moves, t = [], 0
        u = rng.random(N)
        while t < N - MOVE - 10:
            if u[t] < p[t]:  # a decision; the camera starts 10 samples later
                moves.append([t + 10, t + 10 + MOVE])
                t += 10 + MOVE
            t += 1
        pmf = np.zeros(11)
        pmf[10] = 1.0
        wide = np.zeros(26)
        wide[5:] = 1.0 / 21
        moves = np.array(moves)
        truths.append({"decision_intensity": lam, "reaction_delay_pmf": pmf,
                       "camera_movements": moves, "fs": FS,
                       "population_decision_intensity": _blur(lam),
                       "population_reaction_delay_pmf": wide,
                       "population_survival": population_survival([_blur(lam)], moves, FS,
                                                                  [wide])})
    return truths


KW = dict(start=100, hop=5)


def test_event_population_plans_from_the_population_and_scores_the_true_movements():
    truths = _truths()
    population = event_ceiling(truths, ceiling="population", **KW)
    # by definition: the oracle's computation with the population's quantities in place
    # of the surgeon's, and the same (true) movements
    swapped = [dict(t, decision_intensity=t["population_decision_intensity"],
                    reaction_delay_pmf=t["population_reaction_delay_pmf"]) for t in truths]
    same = event_ceiling(swapped, **KW)
    np.testing.assert_array_equal(population.recall, same.recall)
    np.testing.assert_array_equal(population.false_alarms_per_minute,
                                  same.false_alarms_per_minute)
    assert population.n_onsets == same.n_onsets
    # and it does not read the oracle's quantities: changing them leaves it unchanged
    blind = [dict(t, decision_intensity=np.ones(N), reaction_delay_pmf=[1.0]) for t in truths]
    np.testing.assert_array_equal(event_ceiling(blind, ceiling="population", **KW).recall,
                                  population.recall)


def test_event_population_ceiling_is_below_the_oracle_and_equal_without_spread():
    truths = _truths()
    oracle = event_ceiling(truths, **KW)
    population = event_ceiling(truths, ceiling="population", **KW)
    # The oracle's plan maximises expected recall - cost * false alarms over every alarm
    # policy given the truth, and the population's plan is one such policy, scored on
    # the same movements. Realised, it can beat the oracle's by binomial noise on the
    # recall over n onsets: 2 sd of tolerance (as tests/test_ceiling.py).
    n = oracle.n_onsets
    for rate in (0.5, 1.0, 2.0):
        r = recall_at(oracle, rate)
        tol = 2 * np.sqrt(max(r * (1 - r), 1.0 / n) / n)
        assert recall_at(population, rate) <= r + tol, rate
    # the blur and the spread of delays cost real recall here (measured over seeds 0-3:
    # areas 0.47-0.69 for the oracle, 0.10-0.21 for the population)
    assert population.area < oracle.area - 0.2, (population.area, oracle.area)
    # no trait spread: the population's quantities are the surgeon's, so is the ceiling
    equal = [dict(t, population_survival=population_survival(
        [t["decision_intensity"]], t["camera_movements"], FS, [t["reaction_delay_pmf"]]))
        for t in truths]
    np.testing.assert_array_equal(event_ceiling(equal, ceiling="population", **KW).recall,
                                  oracle.recall)


def test_event_population_asked_of_v2_truths_says_how_to_get_it():
    truths = [{k: v for k, v in t.items() if not k.startswith("population_")}
              for t in _truths(n=1)]
    with pytest.raises(ValueError, match=r"population_survival.*version=3"):
        event_ceiling(truths, ceiling="population", **KW)
    with pytest.raises(ValueError, match="ceiling must be 'oracle' or 'population'"):
        event_ceiling(truths, ceiling="surgeon", **KW)
    # the oracle needs none of the population's keys
    assert event_ceiling(truths, **KW).n_onsets > 0


def test_population_survival_is_the_mixture_of_the_draws_survivals():
    # Two draws of constant intensity 1/s and 3/s, no reaction delay: after a movement
    # ends at e, G(e + j) = (exp(-j / fs) + exp(-3 j / fs)) / 2 exactly; held past the
    # onset at the last intensity, for ``reach`` seconds.
    n, moves = 1000, np.array([[400, 450]])
    survival = population_survival([np.ones(n), 3 * np.ones(n)], moves, FS, [[1.0], [1.0]],
                                   reach=2.0)
    assert survival.n_draws == 2 and survival.reach_samples == 100
    first, second = survival.log_survival
    assert first.size == 400 + 100 and second.size == n - 450 + 100
    j = np.arange(second.size)
    np.testing.assert_allclose(np.exp(second), (np.exp(-j / FS) + np.exp(-3 * j / FS)) / 2,
                               rtol=1e-12)
    with pytest.raises(ValueError, match="one distribution per draw"):
        population_survival([np.ones(n)] * 2, moves, FS, [[1.0]])
    with pytest.raises(ValueError, match="shape"):
        population_survival(np.ones(n), moves, FS, [[1.0]])


def test_the_population_plans_from_the_mixture_not_from_an_average_surgeon():
    # Half the surgeons decide at 2/s in the hot blocks, half at 0.1/s (a trait); the
    # population knows the blocks and the two kinds, not which kind this surgeon is.
    # After a hot stretch without a movement the mixture leans to the slow kind and stops
    # alarming; one surgeon of average intensity (1.05/s) goes on. The mixture's plan is
    # the best policy given the population, so it finds more movements (areas measured
    # over seeds 0-5: 0.56-0.64 against 0.22-0.30, the oracle's 0.66-0.76).
    rng = np.random.default_rng(0)
    truths, mean_truths = [], []
    pmf = np.zeros(11)
    pmf[10] = 1.0
    for i in range(12):
        base = np.where(np.repeat(rng.random(N // 100 + 1) < 0.1, 100)[:N], 2.0, 0.002)
        kinds = (1.0, 0.05)
        lam = base * kinds[i % 2]
        p, u, moves, t = -np.expm1(-lam / FS), rng.random(N), [], 0
        while t < N - MOVE - 10:
            if u[t] < p[t]:
                moves.append([t + 10, t + 10 + MOVE])
                t += 10 + MOVE
            t += 1
        moves = np.array(moves).reshape(-1, 2)
        truth = {"decision_intensity": lam, "reaction_delay_pmf": pmf,
                 "camera_movements": moves, "fs": FS}
        truths.append(dict(truth, population_survival=population_survival(
            [base * k for k in kinds], moves, FS, [pmf, pmf])))
        mean_truths.append(dict(truth, population_survival=population_survival(
            [base * np.mean(kinds)], moves, FS, [pmf])))
    oracle = event_ceiling(truths, **KW)
    mixture = event_ceiling(truths, ceiling="population", **KW)
    average = event_ceiling(mean_truths, ceiling="population", **KW)
    assert mixture.area > average.area + 0.2, (mixture.area, average.area)
    assert mixture.area <= oracle.area, (mixture.area, oracle.area)


def test_a_malformed_population_survival_is_refused():
    truth = _truths(n=1)[0]
    good = truth["population_survival"]
    for bad, match in [
        ({"log_survival": good.log_survival}, "population_survival must be"),
        (dict(good, log_survival=good.log_survival[:-1]), "segments"),
        (dict(good, log_survival=[g[:-1] for g in good.log_survival]), "per segment"),
        (dict(good, log_survival=[g + 1.0 for g in good.log_survival]), "above 0"),
        (dict(good, reach_samples=0), "positive integers"),
        (population_survival([truth["population_decision_intensity"]],
                             truth["camera_movements"], FS,
                             [truth["population_reaction_delay_pmf"]], reach=1.0),
         "reaches 1 s past each onset"),
    ]:
        with pytest.raises(ValueError, match=match):
            event_ceiling([dict(truth, population_survival=bad)], ceiling="population", **KW)


# -- tables: compare_models ------------------------------------------------------------

def _simulated(population, blur=True):
    """Short simulated (v2) recordings, with population keys made from the oracle's."""
    from skcam import simulate_recordings

    recs = simulate_recordings(n_experts=2, n_novices=1, duration=120.0, random_state=0,
                              version=2)
    if population:
        for rec in recs:
            m = rec.metadata
            same = (lambda v: np.asarray(v).copy()) if not blur else _blur
            m["population_onset_probability"] = same(m["onset_probability"])
            m["population_decision_intensity"] = same(m["decision_intensity"])
            m["population_reaction_delay_pmf"] = np.asarray(m["reaction_delay_pmf"]).copy()
            m["population_survival"] = population_survival(
                [m["population_decision_intensity"]], m["camera_movements"], rec.fs,
                [m["population_reaction_delay_pmf"]])
    return recs


def _compare(recs):
    from sklearn.model_selection import GroupShuffleSplit

    from skcam.workflow import compare_models

    return compare_models(
        recs, "geometry-logreg", labeller=HorizonLabeller(
            history=2.0, negatives_per_positive=5, movements="metadata", random_state=0),
        cv=GroupShuffleSplit(n_splits=1, test_size=1, random_state=0), hop=10,
        references=("tracking",), ceiling=True)


@pytest.mark.filterwarnings("ignore::RuntimeWarning", "ignore::UserWarning")
def test_compare_models_shows_both_ceilings_and_reads_the_share_against_the_population():
    v2 = _compare(_simulated(population=False))
    labels = [r["model"] for r in v2.rows]
    assert "Bayes ceiling (oracle)" in labels and "Bayes ceiling (population)" not in labels
    oracle = v2.row("Bayes ceiling (oracle)")
    model = v2.row("geometry-logreg")
    assert v2.share("geometry-logreg") == (
        pytest.approx((model["accuracy"] - 0.5) / (oracle["accuracy"] - 0.5)),
        "Bayes ceiling (oracle)")
    # population quantities equal to the oracle's: the two rows agree exactly
    same = _compare(_simulated(population=True, blur=False))
    a, b = same.row("Bayes ceiling (oracle)"), same.row("Bayes ceiling (population)")
    assert (a["accuracy"], a["auc"], a["recall"], a["area"]) == (
        b["accuracy"], b["auc"], b["recall"], b["area"])
    assert a["accuracy"] == oracle["accuracy"]  # the oracle row does not change
    # blurred: both rows, the share read against the population's
    blurred = _compare(_simulated(population=True))
    pop = blurred.row("Bayes ceiling (population)")
    assert np.isfinite(pop["accuracy"]) and np.isfinite(pop["recall"]["1"])
    model = blurred.row("geometry-logreg")
    assert blurred.share("geometry-logreg") == (
        pytest.approx((model["accuracy"] - 0.5) / (pop["accuracy"] - 0.5)),
        "Bayes ceiling (population)")
    text = blurred.format(confusion=False)
    assert "Bayes ceiling (oracle)" in text and "Bayes ceiling (population)" in text
