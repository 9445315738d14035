"""The study's labelled data sets, built on demand and cached by scenario."""

from collections import OrderedDict, namedtuple

import numpy as np

from .. import labelling
from ..datasets import simulate_recordings
from ..labelling import HorizonLabeller
from ..preprocessing import KinematicFilter
from ._protocol import whole_recording_windows

#: One labelled data set: windows ``X``, labels ``y``, surgeon ``groups``, the
#: ``recording`` of each window, the fitted ``labeller``, the labeller's anchor index
#: of each row (``rows``) and the Bayes-optimal score of each row (``oracle``, None
#: when the recordings carry no ground truth or the onsets are detected); ``exact``:
#: ``(y, recording, oracle, population)`` of the same recordings labelled with exact
#: onsets, which gives the ceiling of a scenario with detected onsets; ``population``:
#: the population ceiling's score of each row (the surgeon's traits unknown; None
#: where the recordings carry only the oracle's ground truth, simulator version 2).
Data = namedtuple("Data", "X y groups recording labeller rows oracle exact population",
                  defaults=(None,))

FILTERINGS = ("window", "recording", "causal")

#: Scenarios kept in memory: cells come grouped by scenario, so a small cache labels each
#: scenario once while the leak experiment's 48 scenarios x 6 variants (tens of MB each)
#: do not all stay in memory.
CACHE_SIZE = 32


def _oracle(labeller, ceiling="oracle"):
    """The true probability of each anchor's event, where the simulator recorded it
    (``ceiling="population"``: the population's, where it recorded that)."""
    oracle_scores = getattr(labelling, "oracle_scores", None)
    if oracle_scores is None:
        return None
    try:
        return np.asarray(oracle_scores(labeller, ceiling=ceiling), dtype=float)
    except (ValueError, KeyError):  # recordings without that ground truth (real data, v2)
        return None


def _has_ground_truth(labeller):
    """Whether the simulator recorded the truth of every labelled recording."""
    return set(labeller.anchors_.recording) <= set(getattr(labeller, "ground_truth_", {}))


def held_out_ceiling(data, test):
    """The Bayes ceiling on the test windows ``test`` of ``data`` (nan when unknown).

    The oracle's scores are calibrated to the whole labelled sample, so its
    likelihood-ratio-1 threshold is that sample's base rate, not the test subset's.
    """
    return held_out_ceiling_scores(data, test)[0]


def held_out_ceiling_scores(data, test, ceiling="oracle"):
    """``(balanced_accuracy, roc_auc)`` of the Bayes-optimal scores on ``test`` (nans when
    unknown); see :func:`held_out_ceiling`. ``ceiling="population"``: the population
    ceiling's (nans where the data carry only the oracle's ground truth)."""
    scores = data.oracle if ceiling == "oracle" else data.population
    if scores is not None:
        return ceiling_scores(data.y[test], scores[test], base_rate=float(np.mean(data.y)))
    if data.exact is not None and data.exact[2 if ceiling == "oracle" else 3] is not None:
        y, recording = data.exact[:2]
        exact = data.exact[2 if ceiling == "oracle" else 3]
        keep = np.isin(recording, np.unique(data.recording[test]))
        return ceiling_scores(y[keep], exact[keep], base_rate=float(np.mean(y)))
    return float("nan"), float("nan")


def ceiling(y, oracle, base_rate=None):
    """Balanced accuracy of the Bayes-optimal scores on ``y`` (nan when unknown).

    ``base_rate``: the positive rate of the labelled sample the scores are calibrated to,
    when ``y`` is a subset of it (a test fold, a balanced test set).
    """
    return ceiling_scores(y, oracle, base_rate)[0]


def ceiling_scores(y, oracle, base_rate=None):
    """``(balanced_accuracy, roc_auc)`` of the Bayes-optimal scores (nans when unknown)."""
    bayes_ceiling = getattr(labelling, "bayes_ceiling", None)
    if oracle is None or bayes_ceiling is None:
        return float("nan"), float("nan")
    ba, auc = bayes_ceiling(y, oracle, base_rate=base_rate)
    return float(ba), float(auc)


class StudyData:
    """Labelled data of the study's scenarios; each scenario is labelled once.

    Parameters
    ----------
    config : StudyConfig
    recordings : list of Recording
        The study's data (scenarios with ``coupling=None`` use them).
    random_state : int
        Seeds the labeller and the simulated scenarios.
    """

    def __init__(self, config, recordings, random_state):
        self.config = config
        self.recordings = recordings
        self.random_state = random_state
        self._cache = OrderedDict()

    def _put(self, key, value):
        self._cache[key] = value
        while len(self._cache) > CACHE_SIZE:
            self._cache.popitem(last=False)
        return value

    def _hit(self, key):
        if key in self._cache:
            self._cache.move_to_end(key)
            return True
        return False

    def recordings_for(self, coupling=None, camera_start="smooth", data_seed=0):
        """The study's recordings (``coupling=None``) or a simulated scenario."""
        if coupling is None:
            return self.recordings
        key = ("recordings", coupling, camera_start, data_seed)
        if not self._hit(key):
            self._put(key, simulate_recordings(**{
                **self.config.simulator, "coupling": coupling, "camera_start": camera_start,
                "random_state": self.random_state + data_seed}))
        return self._cache[key]

    def _labelled(self, horizon, coupling, onsets, camera_start, data_seed):
        key = ("labelled", horizon, coupling, onsets, camera_start, data_seed)
        if not self._hit(key):
            cfg = self.config
            recs = self.recordings_for(coupling, camera_start, data_seed)
            # The labeller's default detection: located onsets, no pad.
            lab = HorizonLabeller(horizon=horizon, history=cfg.history,
                                  negatives_per_positive=cfg.negatives_per_positive,
                                  movements="metadata" if onsets == "exact" else "detect",
                                  random_state=self.random_state)
            X, y, groups = lab.fit_resample(recs)
            oracle, exact = (_oracle(lab) if onsets == "exact" else None), None
            population = _oracle(lab, "population") if onsets == "exact" else None
            if onsets != "exact" and _has_ground_truth(lab):
                # The simulator's oracle is defined for exact onsets; with detected ones it
                # measured 0.01 balanced accuracy on the negative control (not a ceiling),
                # so the ceiling comes from the same recordings labelled with exact onsets.
                ex = HorizonLabeller(horizon=horizon, history=cfg.history,
                                     negatives_per_positive=cfg.negatives_per_positive,
                                     movements="metadata", random_state=self.random_state)
                _, ye, _ = ex.fit_resample(recs)
                exact = (ye, ex.anchors_.recording, _oracle(ex), _oracle(ex, "population"))
            self._put(key, (recs, lab, X, y, groups, oracle, exact, population))
        return self._cache[key]

    def get(self, *, horizon=0.0, coupling=None, onsets="detected", camera_start=None,
            filtering="window", derivative="central", data_seed=0, common_onsets=None):
        """The :class:`Data` of one scenario; its variants share the scenario's labels.

        ``filtering="window"`` returns raw histories (the pipeline filters each window);
        ``"recording"`` and ``"causal"`` return features filtered over whole recordings
        (zero-phase or causal) with ``derivative`` differences, for a pipeline without
        a ``KinematicFilter``. ``camera_start`` defaults to abrupt for exact onsets and
        smooth for detected ones.
        """
        if camera_start is None:
            camera_start = "abrupt" if onsets == "exact" else "smooth"
        key = (horizon, coupling, onsets, camera_start, filtering, derivative, data_seed,
               common_onsets)
        if self._hit(key):
            return self._cache[key]
        recs, lab, X, y, groups, oracle, exact, population = self._labelled(
            horizon, coupling, onsets, camera_start, data_seed)
        recording = lab.anchors_.recording
        if filtering != "window":
            mode = "causal" if filtering == "causal" else "zero-phase"
            X = whole_recording_windows(recs, lab, KinematicFilter(
                fs=lab.fs_, mode=mode, derivative=derivative))
        rows = np.arange(y.size)
        if common_onsets is not None:
            # Advance prediction: keep only the positives whose movement is predictable at
            # every horizon, so the horizons compare on the same events (the paper did).
            keep = y == 0
            pos = np.flatnonzero(y == 1)
            onset = np.round(lab.anchors_.onset_time[pos] * lab.fs_).astype(int)
            keep[pos] = [f"{r}@{o}" in common_onsets for r, o in zip(recording[pos], onset,
                                                                     strict=True)]
            rows = rows[keep]
        if rows.size == y.size:  # no copy of the full scenario
            out = Data(X, y, groups, recording, lab, rows, oracle, exact, population)
        else:
            out = Data(X[rows], y[rows], groups[rows], recording[rows], lab, rows,
                       None if oracle is None else oracle[rows], exact,
                       None if population is None else population[rows])
        return self._put(key, out)

    def common_onsets(self, horizons):
        """Onsets (recording@sample) that are positives at every horizon."""
        key = ("common", tuple(horizons))
        if not self._hit(key):
            sets = []
            for h in horizons:
                d = self.get(horizon=h)
                pos = d.y == 1
                onset = np.round(d.labeller.anchors_.onset_time[d.rows[pos]]
                                 * d.labeller.fs_).astype(int)
                sets.append({f"{r}@{o}" for r, o in zip(d.recording[pos], onset,
                                                        strict=True)})
            self._put(key, frozenset(set.intersection(*sets)))
        return self._cache[key]
