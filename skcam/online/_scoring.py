"""Event-level scoring of a fitted pipeline on whole recordings.

`make_event_scorer` scores a pipeline on recordings; `EventScorer` is the same score
behind scikit-learn's scorer protocol (``scorer(estimator, X, y)``), so that
``GridSearchCV`` and ``cross_validate`` can choose by it.
"""

import hashlib
from numbers import Integral, Real

import numpy as np
from sklearn.utils._param_validation import Interval, validate_params
from sklearn.utils.validation import check_is_fitted

from ..datasets import Recording
from ..labelling import movements_of
from ..metrics import event_curve, recall_at
from ._streaming import StreamingPredictor

__all__ = ["EventScorer", "make_event_scorer", "recording_traces"]


def recording_traces(predictor, recordings, *, movements=None):
    """Traces of recordings with their movements, ready for the event-level metrics.

    Parameters
    ----------
    predictor : StreamingPredictor or object with ``predict_recording(rec, movements)``
        Makes each trace (e.g. a :class:`~skcam.nn.StreamingLSTMClassifier`).
    recordings : list of Recording
    movements : None, HorizonLabeller or dict of str to array, default=None
        Where the movements come from (:func:`skcam.labelling.movements_of`): None, as
        a default labeller finds them; a labeller, as it finds them (pass the one the
        model's labels came from); or ``[onset, end)`` sample intervals per recording
        name (a fitted labeller's ``movements_``).

    Returns
    -------
    traces : list of Bunch
        One :func:`skcam.metrics.recording_trace` per recording, with its movements.

    Examples
    --------
    >>> from sklearn.pipeline import make_pipeline
    >>> from skcam import HorizonLabeller, KinematicFilter, Windower, simulate_recordings
    >>> from skcam.baselines import TrackingRule
    >>> from skcam.online import StreamingPredictor, recording_traces
    >>> recs = simulate_recordings(n_experts=1, n_novices=0, duration=60.0, random_state=0)
    >>> X, y, _ = HorizonLabeller(history=1.0, random_state=0).fit_resample(recs)
    >>> rule = make_pipeline(KinematicFilter(), Windower(0.5), TrackingRule()).fit(X, y)
    >>> traces = recording_traces(StreamingPredictor(rule, hop=10), recs)
    >>> sorted(traces[0])
    ['alarm', 'anchor_index', 'calibrated', 'movements', 'moving', 'proba', 'time']
    """
    recordings = list(recordings)
    found = movements_of(recordings, movements)
    traces = []
    for rec in recordings:
        seconds = np.asarray(found[rec.name], dtype=np.float64).reshape(-1, 2) / rec.fs
        traces.append(predictor.predict_recording(rec, movements=seconds))
    return traces


@validate_params({"rate": [Interval(Real, 0, None, closed="neither")]},
                 prefer_skip_nested_validation=True)
def make_event_scorer(rate=1.0, *, lead_window=(0.25, 1.0), hop=5, refractory=2.0,
                      movement_refractory=1.0, backend="auto", n_threads=1, movements=None):
    """A scorer: the fraction of movements anticipated at ``rate`` false alarms/min.

    ``scorer(estimator, recordings)`` streams each recording through the fitted
    pipeline (:class:`StreamingPredictor`), builds the operating curve
    (:func:`skcam.metrics.event_curve`) and returns its recall at ``rate``. For
    recording-grouped cross-validation (by surgeon), fit on the training recordings'
    windows and score on the test recordings, fold by fold (see Examples).

    Parameters
    ----------
    rate : float, default=1.0
        False alarms per minute of non-moving time.
    lead_window : tuple of 2 float, default=(0.25, 1.0)
        Lead times (s) that count as anticipated.
    hop : int, default=5
        Samples between predictions.
    refractory, movement_refractory : float, default=2.0 and 1.0
        Alarm rules (seconds), see :class:`AlarmPolicy`.
    backend : str, default="auto"
        Network runtime, see :func:`compile_classifier`.
    n_threads : int, default=1
        Runtime threads.
    movements : None or HorizonLabeller, default=None
        Where the scored movements come from (see :func:`recording_traces`): pass the
        labeller the model's training labels came from, so both use the same onsets.

    Returns
    -------
    scorer : callable
        ``scorer(estimator, recordings, y=None) -> float``; an estimator with its own
        ``predict_recording`` (e.g. :class:`~skcam.nn.StreamingLSTMClassifier`) is
        used as it is.

    Examples
    --------
    >>> import numpy as np
    >>> from sklearn.model_selection import GroupKFold
    >>> from sklearn.pipeline import make_pipeline
    >>> from skcam import HorizonLabeller, KinematicFilter, Windower, simulate_recordings
    >>> from skcam.baselines import TrackingRule
    >>> from skcam.online import make_event_scorer
    >>> recs = simulate_recordings(n_experts=1, n_novices=1, duration=120.0, random_state=0)
    >>> scorer = make_event_scorer(rate=2.0)
    >>> surgeons = [r.surgeon for r in recs]
    >>> scores = []
    >>> for train, test in GroupKFold(n_splits=2).split(recs, groups=surgeons):
    ...     X, y, _ = HorizonLabeller(history=1.0, random_state=0).fit_resample(
    ...         [recs[i] for i in train])
    ...     rule = make_pipeline(KinematicFilter(), Windower(0.5), TrackingRule()).fit(X, y)
    ...     scores.append(scorer(rule, [recs[i] for i in test]))
    >>> all(0.0 <= s <= 1.0 for s in scores)
    True
    """

    def scorer(estimator, recordings, y=None):
        predictor = estimator if hasattr(estimator, "predict_recording") else \
            StreamingPredictor(estimator, hop=hop, backend=backend, n_threads=n_threads)
        curve = event_curve(recording_traces(predictor, list(recordings), movements=movements),
                            lead_window=lead_window, refractory=refractory,
                            movement_refractory=movement_refractory)
        return recall_at(curve, rate)

    return scorer


def _fingerprints(windows):
    """One 16-byte digest per window (row of a C-contiguous array)."""
    return [hashlib.blake2b(row.tobytes(), digest_size=16).digest() for row in windows]


class EventScorer:
    """A scikit-learn scorer at the event level: recall at ``rate`` false alarms/min.

    scikit-learn calls a scorer as ``scorer(estimator, X_test, y_test)`` with the test
    fold's *windows*, while the event level needs the test fold's *recordings*, streamed
    whole. This scorer holds the recordings and the fitted labeller whose windows the
    search is fitted on; it recognises each row of ``X_test`` as one of the labeller's
    anchors (by its content: a window is an exact copy of its recording's samples),
    streams only the held-out recordings (:meth:`recordings_of`) through the fitted estimator
    and returns :func:`make_event_scorer`'s score on them (same streaming, alarm rules
    and movements: the labeller's ``movements_``, the onsets the labels came from). So
    ``GridSearchCV``, ``RandomizedSearchCV`` and ``cross_validate`` choose window
    durations and hyperparameters by what matters online, with no change to the
    pipeline, to ``X`` or to scikit-learn's configuration (metadata routing would need
    it enabled globally and a routed anchor index; the windows already say where they
    come from).

    **Leak-free by refusal.** A scored recording must be held out: every group
    (``held_out``: surgeon, or recording) the test rows touch must have *all* its
    anchors in the test rows, or the split gave part of it to training and the call
    raises a ValueError naming it. Use a grouped splitter on the labeller's ``groups``
    (``GroupKFold``, ``LeaveOneGroupOut``); a plain ``KFold`` is refused. Inside
    ``GridSearchCV`` a scorer's error becomes ``error_score`` (NaN) with a warning;
    pass ``error_score="raise"`` to see it raised.

    Parameters
    ----------
    recordings : list of Recording
        The recordings the labeller was fitted on.
    labeller : fitted HorizonLabeller
        The labeller whose :meth:`~skcam.labelling.HorizonLabeller.fit_resample` made
        the ``X`` the search is fitted on (its ``anchors_``, ``movements_``, ``dtype``).
    rate : float, default=1.0
        False alarms per minute of non-moving time.
    held_out : {"surgeon", "recording"}, default="surgeon"
        What a test fold must hold out whole (see above). ``"surgeon"``, as every
        skcam evaluation: a surgeon's other recordings in training would flatter the
        score.
    lead_window : tuple of 2 float, default=(0.25, 1.0)
        Lead times (s) that count as anticipated.
    hop : int, default=5
        Samples between predictions.
    refractory, movement_refractory : float, default=2.0 and 1.0
        Alarm rules (s), see :class:`AlarmPolicy`.
    backend : str, default="auto"
        Network runtime, see :func:`compile_classifier`.
    n_threads : int, default=1
        Runtime threads.

    Attributes
    ----------
    n_anchors_ : int
        Anchors the scorer recognises (the labeller's).

    See Also
    --------
    make_event_scorer : The same score on a list of recordings.

    Examples
    --------
    >>> from sklearn.model_selection import GridSearchCV, GroupKFold
    >>> from sklearn.pipeline import make_pipeline
    >>> from skcam import HorizonLabeller, KinematicFilter, Windower, simulate_recordings
    >>> from skcam.baselines import TrackingRule
    >>> from skcam.online import EventScorer
    >>> recs = simulate_recordings(n_experts=1, n_novices=1, duration=120.0, random_state=0)
    >>> labeller = HorizonLabeller(history=1.0, negatives_per_positive=2, random_state=0)
    >>> X, y, groups = labeller.fit_resample(recs)
    >>> pipe = make_pipeline(KinematicFilter(), Windower(), TrackingRule())
    >>> search = GridSearchCV(pipe, {"windower__duration": [0.5, 1.0]},
    ...                       scoring=EventScorer(recs, labeller, rate=2.0),
    ...                       cv=GroupKFold(n_splits=2)).fit(X, y, groups=groups)
    >>> sorted(search.best_params_), bool(0 <= search.best_score_ <= 1)
    (['windower__duration'], True)
    """

    def __init__(self, recordings, labeller, rate=1.0, *, held_out="surgeon",
                 lead_window=(0.25, 1.0), hop=5, refractory=2.0, movement_refractory=1.0,
                 backend="auto", n_threads=1):
        self.recordings = recordings
        self.labeller = labeller
        self.rate = rate
        self.held_out = held_out
        self.lead_window = lead_window
        self.hop = hop
        self.refractory = refractory
        self.movement_refractory = movement_refractory
        self.backend = backend
        self.n_threads = n_threads
        self._setup()

    def _setup(self):
        if self.held_out not in ("surgeon", "recording"):
            raise ValueError(f"held_out must be 'surgeon' or 'recording'; got "
                             f"{self.held_out!r}.")
        if not isinstance(self.hop, Integral) or isinstance(self.hop, bool) or self.hop < 1:
            raise ValueError(f"hop must be a positive int (samples); got {self.hop!r}.")
        if not hasattr(self.labeller, "fit_resample"):
            raise ValueError(f"labeller must be a fitted HorizonLabeller; got "
                             f"{type(self.labeller).__name__}.")
        check_is_fitted(self.labeller, "anchors_")
        recordings = [self.recordings] if isinstance(self.recordings, Recording) else \
            list(self.recordings)
        bad = [type(r).__name__ for r in recordings if not isinstance(r, Recording)]
        if bad:
            raise ValueError(f"recordings must be Recording objects; got {sorted(set(bad))}.")
        by_name = {rec.name: rec for rec in recordings}
        anchors = self.labeller.anchors_
        fitted = [info["recording"] for info in self.labeller.summary_]
        missing = sorted(set(fitted) - set(by_name))
        if missing:
            raise ValueError(f"The labeller was fitted on recordings {missing}, which are "
                             "not among the recordings given: pass the recordings the "
                             "labeller was fitted on.")
        # The same score as make_event_scorer, on the labeller's own onsets.
        self._score = make_event_scorer(
            self.rate, lead_window=self.lead_window, hop=self.hop,
            refractory=self.refractory, movement_refractory=self.movement_refractory,
            backend=self.backend, n_threads=self.n_threads,
            movements=self.labeller.movements_)
        n_hist = self.labeller.n_history_
        index = {}
        for name in dict.fromkeys(anchors.recording):
            rows = np.flatnonzero(anchors.recording == name)
            raw = by_name[name].raw_channels()
            windows = np.stack([raw[a - n_hist:a] for a in anchors.anchor_index[rows]])
            windows = np.ascontiguousarray(windows, dtype=self.labeller.dtype)
            for key in _fingerprints(windows):
                other = index.setdefault(key, name)
                if other != name:
                    raise ValueError(
                        f"Recordings {other!r} and {name!r} share an identical window, so "
                        "the scorer cannot tell their rows apart; check for duplicated "
                        "recordings.")
        self._index = index
        self._group = dict(zip(anchors.recording, anchors[self.held_out], strict=True))
        self._n_windows = {}  # distinct windows per held-out group
        for group in self._index.values():
            key = self._group[group]
            self._n_windows[key] = self._n_windows.get(key, 0) + 1
        # every fitted recording, those without anchors too: a held-out surgeon's
        # recording with no movement still raises false alarms
        self._recordings = [by_name[name] for name in fitted]
        self._shape = (n_hist, len(self.labeller.channel_names_))
        self.n_anchors_ = int(anchors.recording.size)

    def recordings_of(self, X):
        """The held-out recordings whose anchors ``X`` holds.

        Parameters
        ----------
        X : array-like of shape (n_windows, n_history, n_channels)
            Rows of the labeller's ``X`` (a test fold), in any order.

        Returns
        -------
        recordings : list of Recording
            With ``held_out="surgeon"``, every recording the labeller was fitted on of
            the surgeons ``X`` holds out (those without anchors too: their false alarms
            count); with ``"recording"``, the recordings of ``X``'s anchors. In the
            order the labeller was fitted on.

        Raises
        ------
        ValueError
            A row that is none of the labeller's windows, or a group (``held_out``)
            with some of its anchors missing from ``X`` (they were in training).

        Examples
        --------
        >>> from sklearn.model_selection import GroupKFold
        >>> from skcam import HorizonLabeller, simulate_recordings
        >>> from skcam.online import EventScorer
        >>> recs = simulate_recordings(n_experts=2, n_novices=0, duration=120.0,
        ...                            random_state=0)
        >>> labeller = HorizonLabeller(history=1.0, negatives_per_positive=2,
        ...                            random_state=0)
        >>> X, y, groups = labeller.fit_resample(recs)
        >>> scorer = EventScorer(recs, labeller)
        >>> train, test = next(GroupKFold(n_splits=2).split(X, y, groups))
        >>> sorted({r.surgeon for r in scorer.recordings_of(X[test])}) == sorted(
        ...     set(groups[test]))
        True
        """
        X = np.asarray(X)
        if X.ndim != 3 or X.shape[1:] != self._shape:
            raise ValueError(
                f"EventScorer expects the labeller's windows, of shape (n, {self._shape[0]}, "
                f"{self._shape[1]}); got shape {X.shape}.")
        if X.shape[0] == 0:
            raise ValueError("EventScorer got no window to score.")
        rows = np.ascontiguousarray(X, dtype=self.labeller.dtype)
        keys = _fingerprints(rows)
        unknown = [i for i, key in enumerate(keys) if key not in self._index]
        if unknown:
            raise ValueError(
                f"Rows {unknown[:5]} of X are none of the labeller's windows ({len(unknown)} "
                "of X's rows): score rows of the X its fit_resample returned (the windows "
                "themselves, unchanged, in its dtype).")
        seen = {}
        for key in set(keys):
            group = self._group[self._index[key]]
            seen[group] = seen.get(group, 0) + 1
        partial = {g: (n, self._n_windows[g]) for g, n in seen.items()
                   if n < self._n_windows[g]}
        if partial:
            detail = ", ".join(f"{g!r}: {n} of {total} windows" for g, (n, total)
                               in sorted(partial.items()))
            raise ValueError(
                f"The test rows hold only part of {self.held_out}s {sorted(partial)} "
                f"({detail}); the rest were in training, so streaming their recordings "
                f"would score windows the model was fitted on. Split by "
                f"{self.held_out} (e.g. GroupKFold on the labeller's groups).")
        if self.held_out == "surgeon":
            return [rec for rec in self._recordings if rec.surgeon in seen]
        return [rec for rec in self._recordings if rec.name in seen]

    def __call__(self, estimator, X, y=None):
        """Recall at ``rate`` of the recordings held out in ``X``, streamed through ``estimator``.

        Parameters
        ----------
        estimator : fitted pipeline
            Fitted on the labeller's windows (raw histories).
        X : array-like of shape (n_windows, n_history, n_channels)
            The test fold's windows (see :meth:`recordings_of`).
        y : ignored
            The labels come from the recordings' movements.

        Returns
        -------
        score : float
            Recall at ``rate`` false alarms/min (higher is better).
        """
        return float(self._score(estimator, self.recordings_of(X)))

    def __repr__(self):
        return (f"EventScorer(rate={self.rate!r}, held_out={self.held_out!r}, "
                f"lead_window={self.lead_window!r}, hop={self.hop!r}, "
                f"{len(self._recordings)} recordings)")
