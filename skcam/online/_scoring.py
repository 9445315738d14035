"""`make_event_scorer`: event-level scoring of a fitted pipeline on whole recordings."""

from numbers import Real

import numpy as np
from sklearn.utils._param_validation import Interval, validate_params

from ..labelling import movements_of
from ..metrics import event_curve, recall_at
from ._streaming import StreamingPredictor

__all__ = ["make_event_scorer", "recording_traces"]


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
        ``time``, ``proba``, ``movements`` (seconds) per recording.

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
    ['anchor_index', 'movements', 'proba', 'time']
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
