"""How hard a simulated task is: the Bayes ceiling and the AUCs of interpretable cues.

The simulator records, for every sample, the true probability that a camera movement
begins there (``metadata["onset_probability"]``, see
:func:`~skcam.datasets.simulate_recordings`). Scoring each labelled anchor by that
probability gives the *oracle*; its balanced accuracy and AUC are the ceiling no model
beats in expectation.

Why the oracle is a ceiling. A model sees the window of kinematics before the anchor.
The oracle conditions on the simulator's whole state: the decision intensity path
(which the simulator computes from the kinematics, the camera, the surgeon's
thresholds and the sub-task schedule) and the movement history. Given that intensity
path, the simulator draws decisions and reaction delays independently of everything
else, so the label is conditionally independent of the window: the oracle's score is
the posterior given (intensity path, window), an information set that contains the
model's. No score computed from less information has a higher expected balanced
accuracy under the likelihood-ratio rule, nor a higher expected AUC. The ceiling is
*tight* (the Bayes score of the window itself) only where the window determines the
intensity: :class:`~skcam.datasets.Recentre` and :class:`~skcam.datasets.EdgeOfView`
are functions of the camera-frame positions in the window; the moment a sub-task began
(:class:`~skcam.datasets.Reframe`) is only partly visible, through the tools' travel to
the new site; and with a horizon > 0 part of the intensity that matters lies after the
anchor. With an opt-in preparatory mechanism (slowdown, pedal freeze) the kinematics
reveal a pending decision that the intensity does not, and the oracle is no longer an
upper bound (``metadata["ceiling_exact"]`` is False; :func:`difficulty_card` warns).

Two ceilings. The **oracle** ceiling (``ceiling="oracle"``) scores with
``metadata["onset_probability"]``: the individual surgeon's traits (sensitivities,
thresholds, dwell times, reaction delay) and the simulator's hidden state known. The
**population** ceiling (``ceiling="population"``) scores with
``metadata["population_onset_probability"]``: what the best model trained on *other*
surgeons can reach in expectation. It knows the mechanisms and the population
distributions of the traits per expertise level, but not the held-out surgeon's own
traits: the simulator marginalises the onset probability over the trait prior. A
model fitted on other surgeons cannot know the held-out one's traits, so the
population ceiling is the one its score is read against ("share of the ceiling"); it
is at most the oracle in expectation (the oracle conditions on more), and equal to it
when the traits do not vary between surgeons. Simulator version 2 records (the
default of :func:`~skcam.datasets.simulate_recordings`) calibrate rates per recording
and carry only the oracle; version 3 (``simulate_recordings(version=3)``) carries both.

The decision rule (derivation). Let ``h`` be the event probability of an anchor and
``pi`` the base rate of its recording's population of valid anchors (the mean of ``h``
over them). Positives are the anchors whose event happened, negatives are drawn
uniformly from the others, so ``p(x | pos) = h p(x) / pi`` and
``p(x | neg) = (1 - h) p(x) / (1 - pi)``: the likelihood ratio is
``LR = h (1 - pi) / ((1 - h) pi)``. Balanced accuracy, ``(TPR + TNR) / 2``, is
``1/2 + 1/2 * integral over the accepted set of (p(x | pos) - p(x | neg))``, largest
when the accepted set is exactly ``LR > 1``. In the labelled sample a recording with
``n_pos`` positives and ``n_neg`` negatives has posterior odds ``(n_pos / n_neg) LR``;
:func:`oracle_scores` returns that posterior, and ``LR > 1`` is then "score above the
sample's base rate" whenever every recording keeps the same class ratio (the
labeller's default), which is what :func:`bayes_ceiling` thresholds.
"""

import warnings
from numbers import Integral, Real

import numpy as np
from sklearn.metrics import balanced_accuracy_score, roc_auc_score
from sklearn.utils import Bunch
from sklearn.utils._param_validation import Interval, StrOptions, validate_params
from sklearn.utils.validation import check_is_fitted

from ..datasets import Recording, edge_distance
from ._labeller import HorizonLabeller

#: The interpretable cues :func:`difficulty_card` scores, with what each measures.
CUES = {
    "speed_ratio": "mean tool-tip speed over the window's first 0.5 s / over its last 0.2 s",
    "final_speed": "mean tool-tip speed over the window's last 0.2 s (mm/s)",
    "working_point_offset": "distance of the working point from the view centre (cm)",
    "edge_distance_tool1": "tool 1's distance to the edge of the view (normalised image units)",
    "edge_distance_tool2": "tool 2's distance to the edge of the view (normalised image units)",
    "tool_distance": "distance between the two working tool tips (cm)",
    "time_since_movement": "seconds since the last camera movement ended (or the start)",
}


def _valid_anchors(n, movements, n_hist, n_horizon):
    """Anchors whose [a - n_hist, a + n_horizon) lies inside and touches no movement."""
    moving = np.zeros(n, dtype=bool)
    for start, end in movements:
        moving[start:end] = True
    busy = np.concatenate([[0], np.cumsum(moving)])
    anchors = np.arange(n_hist, n - n_horizon + 1)
    return anchors[busy[anchors + n_horizon] - busy[anchors - n_hist] == 0]


def _detection_lags(detected, true, fs):
    """Lags (samples) of detected onsets behind the true onsets they match (within 0.5 s)."""
    if len(detected) == 0 or len(true) == 0:
        return np.empty(0, int)
    gaps = detected[:, None] - true[None, :]
    nearest = gaps[np.arange(len(detected)), np.abs(gaps).argmin(axis=1)]
    return nearest[np.abs(nearest) <= 0.5 * fs].astype(int)


# The two ceilings: the ground-truth key each reads from a simulated recording's metadata.
_CEILING_KEYS = {"oracle": "onset_probability", "population": "population_onset_probability"}


def _population_missing(names, what):
    """The ValueError for recordings without the population ground truth."""
    return ValueError(
        f"{what} with ceiling='population' needs "
        f"metadata['population_onset_probability']; recordings {sorted(names)} have none. "
        "Simulator version 2 recordings (simulate_recordings' default) carry only the "
        "oracle's ground truth; simulate_recordings(version=3) records the population "
        "ceiling's too."
    )


@validate_params(
    {"labeller": [HorizonLabeller], "kind": [StrOptions({"sample", "event"})],
     "ceiling": [StrOptions(set(_CEILING_KEYS))]},
    prefer_skip_nested_validation=True,
)
def oracle_scores(labeller, *, kind="sample", ceiling="oracle"):
    """The true probability of each labelled anchor's event: the Bayes-optimal score.

    Parameters
    ----------
    labeller : HorizonLabeller
        Fitted (``fit_resample``) on recordings of
        :func:`~skcam.datasets.simulate_recordings`, whose ground truth it keeps in
        ``ground_truth_``.
    kind : {"sample", "event"}, default="sample"
        ``"event"``: the probability that a camera movement begins ``horizon`` s after
        the anchor (``metadata["onset_probability"]`` there). ``"sample"``: the
        probability that the anchor is a positive of the labelled sample, i.e. the event
        odds re-weighted by the recording's sampling of negatives (module docstring);
        with ``negatives_per_positive="all"`` the two agree up to the base rate.
        :func:`bayes_ceiling` needs ``"sample"``.
    ceiling : {"oracle", "population"}, default="oracle"
        Whose probability: the oracle's (``metadata["onset_probability"]``: the
        surgeon's own traits and the hidden state known) or the population's
        (``metadata["population_onset_probability"]``: the mechanisms and the
        population distributions of the traits known, the surgeon's own traits not,
        i.e. the best a model trained on other surgeons can do in expectation; module
        docstring). Only simulator version 3 recordings carry the population's
        (``simulate_recordings(version=3)``); asking it of others raises.

    Returns
    -------
    scores : ndarray of shape (n_anchors,)
        In the order of ``labeller.anchors_``.

    Notes
    -----
    With ``movements="detect"`` the labelled onsets differ from the true ones by a few
    samples (the detector smooths the camera trajectory and thresholds its speed). The
    event probability is then ``sum_d P(d) h(t - d)``, ``P(d)`` the distribution of the
    lags ``d`` of detected onsets behind the true onsets they match (within 0.5 s),
    pooled over the labeller's recordings. The lag of a movement is not random (it
    depends on the movement's size and speed), and the onset probability drops to 0
    once a movement has begun, so this smeared score is below the Bayes score of the
    detected task: with detected movements the measured ceiling is a lower estimate.
    Use ``movements="metadata"`` (exact) to compare models with the ceiling.

    Examples
    --------
    >>> from skcam.datasets import simulate_recordings
    >>> from skcam.labelling import HorizonLabeller, bayes_ceiling, oracle_scores
    >>> recs = simulate_recordings(n_experts=1, n_novices=1, duration=300.0, random_state=0)
    >>> lab = HorizonLabeller(history=2.0, movements="metadata", random_state=0)
    >>> X, y, groups = lab.fit_resample(recs)
    >>> scores = oracle_scores(lab)
    >>> scores.shape == y.shape
    True
    >>> ba, auc = bayes_ceiling(y, scores)
    >>> 0.5 < auc <= 1.0
    True

    Simulator v3 (the default) also carries the population ceiling, which knows the
    population's traits but not the surgeon's:

    >>> population = oracle_scores(lab, ceiling="population")
    >>> bool(bayes_ceiling(y, population)[1] <= auc + 0.05)
    True
    """
    check_is_fitted(labeller, "anchors_")
    truth = getattr(labeller, "ground_truth_", {})
    anchors = labeller.anchors_
    missing = sorted(set(anchors.recording) - set(truth))
    if missing:
        raise ValueError(
            f"oracle_scores needs the simulator's ground truth "
            f"(metadata['onset_probability']); recordings {missing} have none. It exists "
            "only for recordings of skcam.datasets.simulate_recordings."
        )
    key = _CEILING_KEYS[ceiling]
    lacking = {name for name in anchors.recording if key not in truth[name]}
    if lacking:
        raise _population_missing(lacking, "oracle_scores")
    scores = np.full(anchors.label.size, np.nan)
    n_hist, n_horizon = labeller.n_history_, labeller.n_horizon_
    names = np.unique(anchors.recording)
    lags, weights = np.zeros(1, int), np.ones(1)
    if labeller.movements == "detect":
        warnings.warn(
            "oracle_scores on detected movements smears the true onset probability over the "
            "detection lags: a lower estimate of the Bayes ceiling. Label with "
            "movements='metadata' to compare models with the exact ceiling.",
            UserWarning, stacklevel=2,
        )
        found = np.concatenate([
            _detection_lags(labeller.movements_[name][:, 0], truth[name]["true_onsets"],
                            labeller.fs_) for name in names])
        if found.size:
            lags, counts = np.unique(found, return_counts=True)
            weights = counts / counts.sum()
    for name in names:
        rows = np.flatnonzero(anchors.recording == name)
        h = np.asarray(truth[name][key], dtype=float)
        if ceiling == "population" and (h.shape != np.shape(
                truth[name]["onset_probability"]) or not (np.all(h >= 0.0) and np.all(h <= 1.0))):
            raise ValueError(
                f"Recording {name!r}: metadata[{key!r}] must be probabilities in [0, 1], "
                "one per sample (the shape of metadata['onset_probability']); got shape "
                f"{h.shape}.")
        movements = labeller.movements_[name]

        def event(a, h=h):
            # P(labelled onset at a + horizon) = sum over lags d of P(d) h(a + horizon - d).
            t = a[:, None] + n_horizon - lags[None, :]
            return h[np.clip(t, 0, h.size - 1)] @ weights

        p = event(anchors.anchor_index[rows])
        if kind == "event":
            scores[rows] = p
            continue
        base = float(np.mean(event(_valid_anchors(h.size, movements, n_hist, n_horizon))))
        labels = anchors.label[rows]
        n_pos, n_neg = int(labels.sum()), int((labels == 0).sum())
        if base <= 0.0 or n_neg == 0:
            scores[rows] = labels.mean()  # no information: the recording's own rate
            continue
        with np.errstate(divide="ignore"):
            log_lr = (np.log(p) - np.log1p(-p)) + (np.log1p(-base) - np.log(base))
        log_odds = log_lr + np.log(max(n_pos, 1e-300) / n_neg)
        scores[rows] = 1.0 / (1.0 + np.exp(-np.clip(log_odds, -700, 700)))
    return scores


def _check_binary_scores(y, scores):
    y = np.asarray(y)
    scores = np.asarray(scores, dtype=float)
    if y.ndim != 1 or scores.shape != y.shape:
        raise ValueError(f"y and scores must be 1-D and of equal length; got shapes {y.shape} "
                         f"and {scores.shape}.")
    if not np.isin(y, (0, 1)).all():
        raise ValueError(f"y must hold binary labels 0/1; found {np.unique(y)[:5].tolist()}.")
    if y.min() == y.max():
        raise ValueError("y must contain both classes to measure a ceiling.")
    if not np.all(np.isfinite(scores)):
        raise ValueError("scores contain NaN or infinite values.")
    return y.astype(int), scores


@validate_params(
    {"y": ["array-like"], "oracle_scores": ["array-like"],
     "base_rate": [Interval(Real, 0.0, 1.0, closed="neither"), None]},
    prefer_skip_nested_validation=True,
)
def bayes_ceiling(y, oracle_scores, *, base_rate=None):
    """Balanced accuracy and AUC of the oracle: the ceiling of any model on these anchors.

    The oracle classifies an anchor positive when its calibrated probability exceeds the
    sample's base rate, i.e. when its likelihood ratio exceeds 1: the rule that
    maximises balanced accuracy (derivation in the Notes of :func:`difficulty_card`).

    Parameters
    ----------
    y : array-like of shape (n_anchors,)
        Labels 0/1.
    oracle_scores : array-like of shape (n_anchors,)
        Probabilities calibrated to the labelled sample, as
        :func:`oracle_scores` returns with ``kind="sample"``.
    base_rate : float in (0, 1) or None, default=None
        The positive rate of the sample the scores are calibrated to: the labeller's
        whole output (``y_all.mean()``). The likelihood ratio exceeds 1 where a score
        exceeds it. None takes ``y.mean()``, right only when ``y`` *is* that sample;
        for a subset of it (a balanced test set, one fold) pass the whole sample's rate,
        or the threshold lands at the subset's rate and the "ceiling" drops.

    Returns
    -------
    balanced_accuracy : float
    auc : float

    Examples
    --------
    >>> import numpy as np
    >>> bayes_ceiling(np.array([0, 0, 1, 1]), np.array([0.1, 0.6, 0.4, 0.9]))
    (0.5, 0.75)
    """
    y, scores = _check_binary_scores(y, oracle_scores)
    if base_rate is None:
        base_rate = y.mean()
    pred = (scores > base_rate).astype(int)
    return float(balanced_accuracy_score(y, pred)), float(roc_auc_score(y, scores))


def _cue_values(X, labeller, fs):
    """The :data:`CUES` of each window of raw channels ``X`` (n, T, 4 * n_arms)."""
    if X.shape[2] < 8:
        raise ValueError("difficulty_card needs two working arms (8 raw channels or more).")
    tools = np.stack([X[:, :, 0:3], X[:, :, 4:7]], axis=2).astype(float)  # (n, T, 2, 3)
    step = max(1, int(round(0.1 * fs)))  # 0.1 s differences: the camera jitter averages out
    coarse = tools[:, ::-1][:, ::step][:, ::-1]  # subsampled, keeping the last sample
    speed = np.linalg.norm(np.diff(coarse, axis=1), axis=3).mean(axis=2) * 1000 / (step / fs)
    n_final = max(1, int(round(0.2 * fs / step)))
    n_early = max(1, int(round(0.5 * fs / step)))
    final = speed[:, -n_final:].mean(axis=1)
    early = speed[:, :n_early].mean(axis=1)
    last = tools[:, -1]  # (n, 2, 3)
    anchors = labeller.anchors_
    since = np.empty(anchors.label.size)
    for name in np.unique(anchors.recording):
        rows = np.flatnonzero(anchors.recording == name)
        ends = np.sort(labeller.movements_[name][:, 1])
        a = anchors.anchor_index[rows]
        k = np.searchsorted(ends, a, side="right")
        previous = np.where(k > 0, ends[np.maximum(k - 1, 0)], 0)
        since[rows] = (a - previous) / fs
    return {
        "speed_ratio": early / np.maximum(final, 0.1),
        "final_speed": final,
        "working_point_offset": np.linalg.norm(last[:, :, :2].mean(axis=1), axis=1) * 100,
        "edge_distance_tool1": edge_distance(last[:, 0]),
        "edge_distance_tool2": edge_distance(last[:, 1]),
        "tool_distance": np.linalg.norm(last[:, 0] - last[:, 1], axis=1) * 100,
        "time_since_movement": since,
    }


class DifficultyCard(Bunch):
    """The result of :func:`difficulty_card`: a Bunch that prints as a table.

    Parameters
    ----------
    **kwargs
        The card's fields (see :func:`difficulty_card`, Returns).

    Examples
    --------
    >>> from skcam.labelling import DifficultyCard
    >>> card = DifficultyCard(ceiling_balanced_accuracy=0.8, ceiling_auc=0.88,
    ...                       cue_auc={"final_speed": 0.6}, cue_direction={"final_speed": "higher"},
    ...                       n_positives=300, n_negatives=6000, chance_interval_ba=0.05,
    ...                       chance_interval_auc=0.055, horizon=0.0, history=2.0, coupling=1.0,
    ...                       ceiling_exact=True)
    >>> print(str(card).splitlines()[2])
    Bayes ceiling (oracle)     0.800  0.880
    >>> card.update(population_ceiling_balanced_accuracy=0.7, population_ceiling_auc=0.77)
    >>> print(str(card).splitlines()[3])
    Bayes ceiling (population)   0.700  0.770
    """

    def to_frame(self):
        """The card as a pandas DataFrame: one row for the ceiling, one per cue.

        Returns
        -------
        frame : pandas.DataFrame
            Columns ``score`` (balanced accuracy for the ceiling, AUC otherwise),
            ``auc``, ``direction`` and ``description``.
        """
        try:
            import pandas as pd
        except ImportError as exc:  # pragma: no cover - pandas is in the io/study extras
            raise ImportError("DifficultyCard.to_frame needs pandas "
                              "(pip install 'skcam[study]').") from exc
        return pd.DataFrame(self._rows(), columns=["name", "balanced_accuracy", "auc",
                                                   "direction", "description"]
                            ).set_index("name")

    def _has_population(self):
        return self.get("population_ceiling_auc") is not None

    def _rows(self):
        rows = [("Bayes ceiling (oracle)", self.ceiling_balanced_accuracy, self.ceiling_auc,
                 "", "true onset probability, positive when LR > 1")]
        if self._has_population():
            rows.append(("Bayes ceiling (population)",
                         self.population_ceiling_balanced_accuracy,
                         self.population_ceiling_auc, "",
                         "onset probability marginalised over the surgeon trait prior, "
                         "positive when LR > 1"))
        for cue, auc in self.cue_auc.items():
            rows.append((cue, np.nan, auc, self.cue_direction[cue], CUES[cue]))
        return rows

    def __str__(self):
        head = (f"difficulty card: horizon {self.horizon:g} s, history {self.history:g} s, "
                f"coupling {self.coupling}, {self.n_positives} positives / "
                f"{self.n_negatives} negatives")
        rows = self._rows()
        width = max(24, *(len(r[0]) for r in rows))
        lines = [head, f"{'':{width}s} {'bal.acc':>7s} {'AUC':>6s}  direction"]
        for name, ba, auc, direction, _ in rows:
            ba_s = "" if np.isnan(ba) else f"{ba:.3f}"
            lines.append(f"{name:{width}s} {ba_s:>7s} {auc:6.3f}  {direction}")
        lines.append(f"chance (99.9 %): balanced accuracy 0.5 +- {self.chance_interval_ba:.3f}, "
                     f"AUC 0.5 +- {self.chance_interval_auc:.3f}")
        if not self._has_population():
            lines.append("population ceiling: not recorded (simulator version 2 data carry "
                         "only the oracle; simulate_recordings(version=3) records both)")
        if not self.ceiling_exact:
            lines.append("warning: a preparatory mechanism is on; the oracle is not an upper "
                         "bound (the kinematics reveal pending decisions).")
        return "\n".join(lines)

    def __repr__(self):
        return str(self)


@validate_params(
    {
        "recordings": ["array-like", Recording],
        "horizon": [Interval(Real, 0.0, None, closed="left")],
        "history": [Interval(Real, 0.0, None, closed="neither")],
        "negatives_per_positive": [Interval(Integral, 1, None, closed="left"),
                                   StrOptions({"all"})],
        "movements": [StrOptions({"detect", "metadata"})],
        "random_state": ["random_state"],
    },
    prefer_skip_nested_validation=True,
)
def difficulty_card(recordings, *, horizon=0.0, history=2.0, negatives_per_positive=20,
                    movements="metadata", random_state=0):
    """How hard a simulated task is: the Bayes ceiling beside single-cue AUCs.

    Labels ``recordings`` with :class:`HorizonLabeller`, scores every anchor with the
    oracle (:func:`oracle_scores`: the true probability that a camera movement begins
    ``horizon`` s after it) and with each interpretable cue of :data:`CUES` alone.

    Two ceilings: the **oracle** knows the surgeon's own traits and the simulator's
    hidden state; the **population** ceiling knows the mechanisms and the population
    distributions of the traits but not the held-out surgeon's own (the onset
    probability marginalised over the trait prior): what the best model trained on
    other surgeons can reach in expectation, the one a model's share is read against.
    Version 3 recordings (``simulate_recordings(version=3)``) carry both and the card
    shows both; version 2 recordings (the default) carry only the oracle, and the card
    says so.

    The ceiling's balanced accuracy thresholds the oracle at likelihood ratio 1 (its
    calibrated probability above the base rate), the rule that maximises balanced
    accuracy; no model beats it in expectation (module docstring). A cue's AUC is
    two-sided, ``max(AUC, 1 - AUC)`` (its ``direction`` says which end predicts a
    movement): a cue with AUC near 0.5 carries no information on its own.

    Parameters
    ----------
    recordings : sequence of Recording
        Recordings of :func:`~skcam.datasets.simulate_recordings` (any coupling).
    horizon, history : float, default=0.0, 2.0
        The task, as in :class:`HorizonLabeller`.
    negatives_per_positive : int or "all", default=20
        Negatives drawn per positive of each recording.
    movements : {"detect", "metadata"}, default="metadata"
        Label the true onsets (default) or the detected ones.
    random_state : int, RandomState instance or None, default=0
        Draw of the negatives.

    Returns
    -------
    card : DifficultyCard
        A Bunch with ``ceiling_balanced_accuracy``, ``ceiling_auc`` (the oracle
        ceiling), ``population_ceiling_balanced_accuracy``, ``population_ceiling_auc``
        and ``population_oracle_scores`` (the population ceiling, when every recording
        carries ``metadata["population_onset_probability"]``, simulator version 3; None
        otherwise, and the table says so), ``cue_auc`` (dict
        cue -> two-sided AUC), ``cue_direction`` (dict cue -> "higher"/"lower" predicts
        a movement), ``n_positives``, ``n_negatives``, ``chance_interval_ba`` and
        ``chance_interval_auc`` (half-widths of the two-sided 99.9 % chance intervals:
        3.29 sd of balanced accuracy, sqrt(0.25/n_pos + 0.25/n_neg) / 2, and of the
        Mann-Whitney AUC, sqrt((n_pos + n_neg + 1) / (12 n_pos n_neg))), ``horizon``,
        ``history``, ``coupling``, ``ceiling_exact`` and ``oracle_scores`` / ``y`` (per
        anchor); ``to_frame()`` and ``str(card)`` give the table.

    See Also
    --------
    oracle_scores, bayes_ceiling

    Notes
    -----
    *Why the oracle is a ceiling.* The oracle conditions on the simulator's state: the
    decision-intensity path (computed from the kinematics, the camera, the surgeon's
    thresholds and the sub-task schedule) and the movement history. Given that path the
    simulator draws decisions and reaction delays independently of everything else, so
    the label is conditionally independent of the window: the oracle's score is the
    posterior given (intensity path, window), more than a model sees, and no score
    computed from less has a higher expected balanced accuracy (under the rule below) or
    AUC. The ceiling is tight only where the window determines the intensity:
    re-centring and edge drives are functions of the camera-frame positions; the moment a
    sub-task began (re-framing) is visible only through the tools' travel to the new
    site; at a horizon > 0 part of the relevant intensity lies after the anchor. With an
    opt-in preparatory mechanism the kinematics reveal pending decisions and the oracle
    is no longer an upper bound (the card warns).

    *The decision rule.* With ``h`` an anchor's event probability and ``pi`` its
    recording's base rate (mean of ``h`` over the valid anchors), positives have density
    ``h p(x) / pi`` and negatives ``(1 - h) p(x) / (1 - pi)``, so the likelihood ratio is
    ``LR = h (1 - pi) / ((1 - h) pi)``. Balanced accuracy is ``1/2 + 1/2 (P(accept |
    pos) - P(accept | neg))``, largest when exactly the anchors with ``LR > 1`` are
    accepted. :func:`oracle_scores` returns the posterior of the labelled sample,
    ``odds = (n_pos / n_neg) LR`` per recording, so with the labeller's equal class ratio
    in every recording ``LR > 1`` is "score above the sample's base rate".

    Examples
    --------
    >>> from skcam.datasets import simulate_recordings
    >>> from skcam.labelling import difficulty_card
    >>> recs = simulate_recordings(n_experts=1, n_novices=1, duration=300.0, random_state=0)
    >>> card = difficulty_card(recs)
    >>> sorted(card.cue_auc) == sorted(
    ...     ["speed_ratio", "final_speed", "working_point_offset", "edge_distance_tool1",
    ...      "edge_distance_tool2", "tool_distance", "time_since_movement"])
    True
    >>> 0.5 <= card.ceiling_auc <= 1.0
    True
    """
    recordings = [recordings] if isinstance(recordings, Recording) else list(recordings)
    labeller = HorizonLabeller(horizon=horizon, history=history,
                               negatives_per_positive=negatives_per_positive,
                               movements=movements, dtype="float64", random_state=random_state)
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*valid anchors exist.*")
        X, y, _ = labeller.fit_resample(recordings)
    scores = oracle_scores(labeller)
    ba, auc = bayes_ceiling(y, scores)
    population = {"population_ceiling_balanced_accuracy": None,
                  "population_ceiling_auc": None, "population_oracle_scores": None}
    if all(_CEILING_KEYS["population"] in truth for truth in labeller.ground_truth_.values()):
        p_scores = oracle_scores(labeller, ceiling="population")
        p_ba, p_auc = bayes_ceiling(y, p_scores)
        population = {"population_ceiling_balanced_accuracy": p_ba,
                      "population_ceiling_auc": p_auc, "population_oracle_scores": p_scores}
    cue_auc, cue_direction = {}, {}
    for name, values in _cue_values(X, labeller, labeller.fs_).items():
        raw = float(roc_auc_score(y, values))
        cue_auc[name] = max(raw, 1.0 - raw)
        cue_direction[name] = "higher" if raw >= 0.5 else "lower"
    n_pos, n_neg = int(y.sum()), int((y == 0).sum())
    z = 3.29  # two-sided 99.9 %
    couplings = sorted({rec.metadata.get("coupling") for rec in recordings}, key=str)
    exact = all(rec.metadata.get("ceiling_exact", True) for rec in recordings)
    if not exact:
        warnings.warn("A preparatory mechanism is on: the kinematics reveal pending decisions, "
                      "so the oracle is not an upper bound of what a model can reach.",
                      UserWarning, stacklevel=2)
    return DifficultyCard(
        ceiling_balanced_accuracy=ba,
        ceiling_auc=auc,
        cue_auc=cue_auc,
        cue_direction=cue_direction,
        n_positives=n_pos,
        n_negatives=n_neg,
        chance_interval_ba=z * np.sqrt(0.25 / n_pos + 0.25 / n_neg) / 2,
        chance_interval_auc=z * np.sqrt((n_pos + n_neg + 1) / (12.0 * n_pos * n_neg)),
        horizon=float(horizon),
        history=float(history),
        coupling=couplings[0] if len(couplings) == 1 else couplings,
        ceiling_exact=exact,
        oracle_scores=scores,
        y=y,
        **population,
    )
