"""Event-level scores of a probability trace over a whole recording.

Window-level scores (TPR, TNR) count windows; a camera controller is judged by
events: how many camera movements it announced in time, how often it raised an alarm
for nothing, and how early it knew. Times are in seconds throughout.
"""

from numbers import Real

import numpy as np
from sklearn.utils import Bunch
from sklearn.utils._param_validation import Interval, validate_params

from ..utils import true_runs

__all__ = ["check_traces", "default_thresholds", "detect_alarms", "event_curve", "event_scores",
           "movement_mask", "onset_targets", "oracle_trace", "plot_event_curve",
           "plot_probability_trace", "pool_event_scores", "random_alarm_recall", "recall_at",
           "trace_event_scores"]


def _check_trace(times, proba):
    times = np.asarray(times, dtype=np.float64)
    proba = np.asarray(proba, dtype=np.float64)
    if times.ndim != 1 or proba.shape != times.shape:
        raise ValueError(
            f"times and proba must be 1-D arrays of equal length; got shapes {times.shape} and "
            f"{proba.shape}."
        )
    if not (np.all(np.isfinite(times)) and np.all(np.isfinite(proba))):
        raise ValueError("times and proba must be finite (no NaN or infinite values).")
    if np.any(np.diff(times) <= 0):
        raise ValueError("times must be strictly increasing.")
    return times, proba


def _check_movements(movements):
    movements = np.asarray(movements, dtype=np.float64)
    if movements.size == 0:
        return np.empty((0, 2))
    if movements.ndim != 2 or movements.shape[1] != 2:
        raise ValueError(
            f"movements must have shape (n_movements, 2): [onset, end) in seconds; got shape "
            f"{movements.shape}. Convert the labeller's sample indices with "
            "labeller.movements_[name] / fs."
        )
    if not np.all(np.isfinite(movements)) or np.any(movements[:, 1] < movements[:, 0]):
        raise ValueError("movements must be finite [onset, end) intervals with end >= onset.")
    if np.any(np.diff(movements[:, 0]) < 0):
        raise ValueError("movements must be sorted by onset.")
    return movements


def _check_nonneg(name, value, unit="seconds"):
    if not isinstance(value, Real) or not np.isfinite(value) or value < 0:
        raise ValueError(f"{name} must be a non-negative number of {unit}; got {value!r}.")
    return float(value)


def _check_moving(moving, times):
    if moving is None:
        return None
    moving = np.asarray(moving)
    if moving.shape != times.shape or moving.dtype.kind not in "biu":
        raise ValueError(
            f"moving must be a boolean array with one flag per time (shape {times.shape}); got "
            f"shape {moving.shape}, dtype {moving.dtype}. movement_mask(times, movements) "
            "builds it."
        )
    return moving.astype(bool)


def _runs(mask):
    """First and last (inclusive) index of each run of True in ``mask``."""
    starts, stops = true_runs(mask)
    return starts, stops - 1


# Tolerance on time comparisons: tick times are k / fs, sums of them are off by ulps.
_EPS = 1e-9


def _blocked_intervals(times, moving, movement_refractory):
    """``[start, stop)`` times in which no alarm may fire: a movement and its refractory."""
    if moving is None or not moving.any():
        return np.empty(0), np.empty(0)
    first, last = _runs(moving)
    after = np.append(times, np.inf)[last + 1]  # the first tick at which it has stopped
    return times[first], after + movement_refractory


def detect_alarms(times, proba, *, threshold=0.5, min_gap=0.0, persistence=0.0, refractory=0.0,
                  moving=None, movement_refractory=0.0, rearm="run"):
    """Times at which a probability trace raises an alarm.

    An alarm is raised when the trace reaches ``threshold`` (``proba >= threshold``)
    after being below it: one alarm per run of supra-threshold predictions, at the
    run's first time (a trace that starts above the threshold raises one at its first
    time). A run that begins less than ``min_gap`` seconds after the previous run's
    last time continues its alarm.

    The rules of an alarm policy (:class:`skcam.online.AlarmPolicy`) refine this: a
    run raises its alarm at its first time at least ``persistence`` seconds after the
    run began, at least ``refractory`` seconds after the previous alarm, and neither
    while the camera moves (``moving``) nor within ``movement_refractory`` seconds of
    the first time after a movement; a run that ends before all of these hold raises
    none. With ``rearm="refractory"`` a run that stays above the threshold raises
    another alarm every ``refractory`` seconds (a probability that stays high keeps
    warning) instead of one per run. The same rules run live, tick by tick, in
    :meth:`AlarmPolicy.update <skcam.online.AlarmPolicy.update>` (tested equal).

    Parameters
    ----------
    times : array-like of shape (n,)
        Prediction times in seconds, strictly increasing (e.g. ``trace.time`` of
        :meth:`skcam.online.StreamingPredictor.predict_recording`).
    proba : array-like of shape (n,)
        Probability of an upcoming camera movement at each time.
    threshold : float, default=0.5
        Alarm threshold on ``proba``.
    min_gap : float, default=0.0
        Seconds from the last supra-threshold time of a run to the first of the next
        needed to raise a new alarm. Not combined with the policy rules below.
    persistence : float, default=0.0
        Seconds the trace must have stayed at or above ``threshold``.
    refractory : float, default=0.0
        Seconds after an alarm during which no other is raised.
    moving : array-like of bool of shape (n,), default=None
        Whether the camera moves at each time (:func:`movement_mask`); None: never.
    movement_refractory : float, default=0.0
        Seconds after a movement during which no alarm is raised.
    rearm : {"run", "refractory"}, default="run"
        ``"run"``: one alarm per supra-threshold run; ``"refractory"``: another after
        each ``refractory`` period while the run lasts (needs ``refractory > 0``).

    Returns
    -------
    alarms : ndarray of shape (n_alarms,)
        Alarm times in seconds.

    Examples
    --------
    >>> from skcam.metrics import detect_alarms
    >>> detect_alarms([0, 1, 2, 3, 4, 5], [0.2, 0.7, 0.9, 0.1, 0.6, 0.6])
    array([1., 4.])
    >>> detect_alarms([0, 1, 2, 3, 4, 5], [0.2, 0.7, 0.9, 0.1, 0.6, 0.6], min_gap=3.0)
    array([1.])
    >>> detect_alarms([0, 1, 2, 3, 4, 5], [0.2, 0.7, 0.9, 0.1, 0.6, 0.6], persistence=1.0)
    array([2., 5.])
    """
    times, proba = _check_trace(times, proba)
    if not isinstance(threshold, Real) or not np.isfinite(threshold):
        raise ValueError(f"threshold must be a finite number; got {threshold!r}.")
    min_gap = _check_nonneg("min_gap", min_gap)
    persistence = _check_nonneg("persistence", persistence)
    refractory = _check_nonneg("refractory", refractory)
    movement_refractory = _check_nonneg("movement_refractory", movement_refractory)
    moving = _check_moving(moving, times)
    if rearm not in ("run", "refractory") or (rearm == "refractory" and refractory <= 0):
        raise ValueError(f"rearm must be 'run', or 'refractory' with refractory > 0; got "
                         f"rearm={rearm!r}, refractory={refractory!r}.")
    policy = persistence > 0 or refractory > 0 or moving is not None
    if min_gap > 0 and policy:
        raise ValueError("min_gap cannot be combined with persistence, refractory or moving: "
                         "the refractory period is the policy's way to space alarms.")
    above = proba >= threshold
    starts, ends = _runs(above)
    if min_gap > 0 and starts.size > 1:
        # the gap before run i is from the end of run i-1 to the start of run i
        gap = times[starts[1:]] - times[ends[:-1]]
        starts = starts[np.concatenate([[True], gap >= min_gap])]
    if not policy:
        return times[starts]
    block_start, block_stop = _blocked_intervals(times, moving, movement_refractory)
    alarms, last = [], -np.inf
    for s, e in zip(starts, ends, strict=True):
        earliest = max(times[s] + persistence, last + refractory)
        while True:  # the first tick >= earliest that is not blocked, within the run
            k = np.searchsorted(times, earliest - _EPS, side="left")
            if k > e:
                break
            i = np.searchsorted(block_start, times[k] + _EPS, side="right") - 1
            if i >= 0 and times[k] < block_stop[i] - _EPS:
                earliest = block_stop[i]
                continue
            last = times[k]
            alarms.append(last)
            if rearm == "run":
                break
            earliest = last + refractory
    return np.asarray(alarms, dtype=np.float64)


def movement_mask(times, movements):
    """Whether the camera moves at each time: ``onset < t < end`` for a movement.

    A prediction at a movement's onset is made from the samples before it, so the
    onset itself is not "moving" (the convention of :func:`event_scores`).

    Parameters
    ----------
    times : array-like of shape (n,)
        Times in seconds, strictly increasing.
    movements : array-like of shape (n_movements, 2)
        ``[onset, end)`` of each camera movement in seconds, sorted.

    Returns
    -------
    moving : ndarray of bool of shape (n,)

    Examples
    --------
    >>> from skcam.metrics import movement_mask
    >>> movement_mask([0.0, 1.0, 1.5, 2.0, 3.0], [[1.0, 2.5]]).tolist()
    [False, False, True, True, False]
    """
    times = np.asarray(times, dtype=np.float64)
    movements = _check_movements(movements)
    moving = np.zeros(times.shape, dtype=bool)
    if movements.shape[0]:
        last = np.searchsorted(movements[:, 0], times, side="left") - 1
        moving = (last >= 0) & (times < movements[np.maximum(last, 0), 1])
    return moving


def recording_trace(anchor_index, fs, proba, *, calibrated=None, alarm=None,
                    movements=None):
    """The one shape of a recording's probability trace, as every ``predict_recording`` returns.

    :meth:`skcam.online.StreamingPredictor.predict_recording`,
    :meth:`skcam.nn.StreamingLSTMClassifier.predict_recording` and
    :meth:`skcam.workflow.CameraModel.predict_recording` all return this Bunch, with
    every key present whatever the predictor has:

    * ``anchor_index`` (int): samples seen when each prediction is made (one past the
      last sample it used);
    * ``time`` (s): ``anchor_index / fs``;
    * ``proba``: the model's probability of a movement, before any calibration;
    * ``calibrated``: the probability at the stream's base rate (after a
      :class:`~skcam.online.BaseRateCalibrator`; a copy of ``proba`` without one): the
      probability alarms act on, and the one the event-level metrics and
      :class:`~skcam.online.AlarmPolicy` read (:func:`check_traces`): to calibrate a
      trace by hand, set ``calibrated``, not ``proba``;
    * ``alarm`` (bool): the policy's alarms, all False without a policy;
    * ``moving`` (bool): whether the camera moves at each tick (:func:`movement_mask`),
      None when the movements are unknown;
    * ``movements``: ``[onset, end)`` of the camera movements in seconds, or None.

    Parameters
    ----------
    anchor_index : array-like of int of shape (n,)
    fs : float
        Sampling rate in Hz.
    proba : array-like of shape (n,)
    calibrated : array-like of shape (n,) or None, default=None
        None: a copy of ``proba``.
    alarm : array-like of bool of shape (n,) or None, default=None
        None: no alarm.
    movements : array-like of shape (n_movements, 2) or None, default=None
        Seconds.

    Returns
    -------
    trace : Bunch

    Examples
    --------
    >>> from skcam.metrics import recording_trace
    >>> trace = recording_trace([50, 55, 60], 50.0, [0.1, 0.2, 0.9],
    ...                         movements=[[1.05, 1.5]])
    >>> sorted(trace)
    ['alarm', 'anchor_index', 'calibrated', 'movements', 'moving', 'proba', 'time']
    >>> trace.time.tolist(), trace.moving.tolist(), trace.alarm.any()
    ([1.0, 1.1, 1.2], [False, True, True], np.False_)
    """
    anchors = np.asarray(anchor_index, dtype=np.int64).reshape(-1)
    proba = np.asarray(proba, dtype=np.float64).reshape(-1)
    calibrated = proba.copy() if calibrated is None else \
        np.asarray(calibrated, dtype=np.float64).reshape(-1)
    alarm = np.zeros(anchors.shape, dtype=bool) if alarm is None else \
        np.asarray(alarm, dtype=bool).reshape(-1)
    if not proba.shape == calibrated.shape == alarm.shape == anchors.shape:
        raise ValueError(f"anchor_index, proba, calibrated and alarm must have one entry per "
                         f"tick; got {anchors.size}, {proba.size}, {calibrated.size} and "
                         f"{alarm.size}.")
    time = anchors / float(fs)
    if movements is not None:
        movements = np.asarray(movements, dtype=np.float64).reshape(-1, 2)
    return Bunch(anchor_index=anchors, time=time, proba=proba, calibrated=calibrated,
                 alarm=alarm, moving=None if movements is None else
                 movement_mask(time, movements), movements=movements)


def onset_targets(times, movements, *, horizon=1.0):
    """Per-time targets: "a camera movement begins within the next ``horizon`` s".

    ``y[i] = 1`` when an onset ``o`` satisfies ``times[i] <= o <= times[i] + horizon``;
    ``valid[i]`` is False while the camera moves (:func:`movement_mask`), where the
    question does not arise (mask those out of losses and base rates).

    Parameters
    ----------
    times : array-like of shape (n,)
        Times in seconds, strictly increasing.
    movements : array-like of shape (n_movements, 2)
        ``[onset, end)`` of each camera movement in seconds, sorted.
    horizon : float, default=1.0
        Seconds ahead.

    Returns
    -------
    y : ndarray of int of shape (n,)
    valid : ndarray of bool of shape (n,)

    Examples
    --------
    >>> from skcam.metrics import onset_targets
    >>> y, valid = onset_targets([0.0, 0.5, 1.0, 1.5, 2.0], [[1.2, 1.8]], horizon=0.5)
    >>> y.tolist(), valid.tolist()
    ([0, 0, 1, 0, 0], [True, True, True, False, True])
    """
    times = np.asarray(times, dtype=np.float64)
    movements = _check_movements(movements)
    horizon = _check_nonneg("horizon", horizon)
    y = np.zeros(times.shape, dtype=int)
    if movements.shape[0]:
        onsets = movements[:, 0]
        nxt = np.searchsorted(onsets, times - _EPS, side="left")
        has = nxt < onsets.size
        y[has] = onsets[nxt[has]] <= times[has] + horizon + _EPS
    return y, ~movement_mask(times, movements)


def event_scores(alarms, movements, *, span, horizon=0.0, tolerance=1.0, lead_window=None):
    """Event-level scores of alarms against the camera movements of one recording.

    With ``lead_window=(L_min, L_max)`` (the online objective, e.g. ``(0.25, 1.0)``):

    * An onset ``o`` is **anticipated** (detected) when an alarm falls within
      ``[o - L_max, o - L_min]``; its **lead time** is ``o`` minus the earliest such
      alarm.
    * An alarm at ``a`` is **true** when a movement begins within
      ``[a + L_min, a + L_max]``; **late** when the next one begins sooner (within
      ``[a, a + L_min)``: right, but too late to act on; neither true nor false), else
      a **false alarm** (including alarms too early).

    Without it, the window is ``(0, horizon + tolerance)``: ``horizon`` is the lead
    the model was trained for, ``tolerance`` the extra lead accepted. Further:

    * Alarms raised while the camera moves (``onset < a < end``) are neither: they
      are counted in ``n_alarms_during_movement`` and left out. (An alarm *at* the
      onset is a prediction made from the samples before it: with ``horizon=0`` it is
      the on-time one, so it counts.)
    * Only onsets whose whole detection window lies inside ``span`` are scored (a
      trace starts one history after the recording starts); false alarms are counted
      per minute of the non-moving time inside ``span``.

    Parameters
    ----------
    alarms : array-like of shape (n_alarms,)
        Alarm times in seconds (:func:`detect_alarms`).
    movements : array-like of shape (n_movements, 2)
        ``[onset, end)`` of each camera movement in seconds, sorted; from the labeller,
        ``labeller.movements_[recording.name] / recording.fs``.
    span : tuple of 2 float
        ``(start, end)`` in seconds of the evaluated stretch: where predictions exist.
    horizon : float, default=0.0
        The model's horizon in seconds.
    tolerance : float, default=1.0
        Seconds of extra lead accepted before ``onset - horizon``.
    lead_window : tuple of 2 float, default=None
        ``(L_min, L_max)`` in seconds, ``0 <= L_min < L_max``; replaces ``horizon`` and
        ``tolerance`` when given.

    Returns
    -------
    scores : Bunch
        ``n_onsets`` (scored), ``n_detected``, ``detection_rate`` (NaN without onsets),
        ``n_alarms`` (outside movements), ``n_true_alarms``, ``n_late_alarms``,
        ``n_false_alarms``,
        ``n_alarms_during_movement``, ``precision`` (true / alarms; NaN without
        alarms), ``non_moving_minutes``, ``false_alarms_per_minute``, ``lead_times``
        (array, s, one per detected onset), ``lead_time_median``, ``lead_time_p10``,
        ``lead_time_p90`` (NaN when none is detected).

    See Also
    --------
    trace_event_scores : From a probability trace.
    pool_event_scores : Pool the scores of several recordings.

    Examples
    --------
    >>> from skcam.metrics import event_scores
    >>> s = event_scores([9.5, 30.0, 51.0], [[10.0, 11.0], [50.0, 52.0], [80.0, 81.0]],
    ...                  span=(2.0, 100.0), horizon=0.0, tolerance=1.0)
    >>> s.n_onsets, s.n_detected, s.n_false_alarms, s.n_alarms_during_movement
    (3, 1, 1, 1)
    >>> s.lead_times
    array([0.5])
    >>> s = event_scores([9.5, 9.9, 30.0], [[10.0, 11.0]], span=(2.0, 100.0),
    ...                  lead_window=(0.25, 1.0))
    >>> s.n_detected, s.n_true_alarms, s.n_late_alarms, s.n_false_alarms
    (1, 1, 1, 1)
    """
    alarms = np.sort(np.asarray(alarms, dtype=np.float64).ravel())
    if not np.all(np.isfinite(alarms)):
        raise ValueError("alarms must be finite times in seconds.")
    movements = _check_movements(movements)
    lo, hi = _check_lead_window(lead_window, horizon, tolerance)
    try:
        start, end = (float(v) for v in span)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"span must be (start, end) in seconds; got {span!r}.") from exc
    if not (np.isfinite(start) and np.isfinite(end) and end > start):
        raise ValueError(f"span must be (start, end) with end > start; got {span!r}.")
    onsets, offsets = movements[:, 0], movements[:, 1]
    in_span = (alarms >= start) & (alarms <= end)
    moving = np.zeros(alarms.size, dtype=bool)
    if onsets.size:
        last = np.searchsorted(onsets, alarms, side="left") - 1  # last onset before a
        moving = (last >= 0) & (alarms < offsets[np.maximum(last, 0)])
    during = in_span & moving
    scored_alarms = alarms[in_span & ~moving]

    # true alarm: an onset within [a + lo, a + hi]; late: the next onset within [a, a + lo)
    true = late = np.zeros(scored_alarms.size, dtype=bool)
    if onsets.size:
        nxt = np.searchsorted(onsets, scored_alarms + lo - _EPS, side="left")
        ok = nxt < onsets.size
        true = ok & (onsets[np.minimum(nxt, onsets.size - 1)] <= scored_alarms + hi + _EPS)
        if lo > 0:
            soon = np.searchsorted(onsets, scored_alarms - _EPS, side="left")
            late = ~true & (soon < onsets.size) & (
                onsets[np.minimum(soon, onsets.size - 1)] < scored_alarms + lo - _EPS)

    scored = (onsets - hi >= start) & (onsets <= end)
    lead_times = []
    for o in onsets[scored]:
        i = np.searchsorted(scored_alarms, o - hi - _EPS, side="left")
        if i < scored_alarms.size and scored_alarms[i] <= o - lo + _EPS:
            lead_times.append(o - scored_alarms[i])
    lead_times = np.asarray(lead_times, dtype=np.float64)

    overlap = np.clip(np.minimum(offsets, end) - np.maximum(onsets, start), 0, None).sum()
    non_moving_minutes = (end - start - overlap) / 60.0
    n_onsets, n_alarms = int(scored.sum()), int(scored_alarms.size)
    n_true, n_late = int(true.sum()), int(late.sum())
    n_false = n_alarms - n_true - n_late
    return Bunch(
        n_onsets=n_onsets,
        n_detected=int(lead_times.size),
        detection_rate=lead_times.size / n_onsets if n_onsets else np.nan,
        n_alarms=n_alarms,
        n_true_alarms=n_true,
        n_late_alarms=n_late,
        n_false_alarms=n_false,
        n_alarms_during_movement=int(during.sum()),
        precision=n_true / n_alarms if n_alarms else np.nan,
        non_moving_minutes=non_moving_minutes,
        false_alarms_per_minute=n_false / non_moving_minutes if non_moving_minutes > 0
        else np.nan,
        lead_times=lead_times,
        **_lead_summary(lead_times),
    )


def _check_lead_window(lead_window, horizon, tolerance):
    """``(lo, hi)`` of the detection window: ``lead_window`` or ``(0, horizon + tolerance)``."""
    if lead_window is None:
        return 0.0, _check_nonneg("horizon", horizon) + _check_nonneg("tolerance", tolerance)
    try:
        lo, hi = (float(v) for v in lead_window)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"lead_window must be (L_min, L_max) in seconds; got "
                         f"{lead_window!r}.") from exc
    if not (np.isfinite(hi) and 0 <= lo < hi):
        raise ValueError(f"lead_window must satisfy 0 <= L_min < L_max; got {lead_window!r}.")
    return lo, hi


def _lead_summary(lead_times):
    if lead_times.size == 0:
        return {"lead_time_median": np.nan, "lead_time_p10": np.nan, "lead_time_p90": np.nan}
    p10, p50, p90 = np.percentile(lead_times, [10, 50, 90])
    return {"lead_time_median": float(p50), "lead_time_p10": float(p10),
            "lead_time_p90": float(p90)}


def trace_event_scores(times, proba, movements, *, threshold=0.5, horizon=0.0, tolerance=1.0,
                       min_gap=0.0):
    """Event-level scores of a probability trace over one recording.

    :func:`detect_alarms` on the trace, then :func:`event_scores` over the span of the
    trace (its first to its last time).

    Parameters
    ----------
    times, proba : array-like of shape (n,)
        The trace: prediction times (s) and probabilities.
    movements : array-like of shape (n_movements, 2)
        ``[onset, end)`` of each camera movement in seconds.
    threshold : float, default=0.5
        Alarm threshold.
    horizon : float, default=0.0
        The model's horizon in seconds.
    tolerance : float, default=1.0
        Extra lead accepted, in seconds.
    min_gap : float, default=0.0
        See :func:`detect_alarms`.

    Returns
    -------
    scores : Bunch
        As :func:`event_scores`, plus ``alarms`` (all alarm times).

    Examples
    --------
    >>> import numpy as np
    >>> from skcam.metrics import trace_event_scores
    >>> t = np.arange(600) / 10                            # 0.0, 0.1, ... 59.9 s
    >>> p = np.where((t >= 19.0) & (t < 20.0), 0.9, 0.1)   # announces the onset at 20 s
    >>> s = trace_event_scores(t, p, [[20.0, 21.5], [40.0, 41.0]], tolerance=1.0)
    >>> s.n_detected, s.n_onsets, s.n_false_alarms, round(float(s.lead_times[0]), 6)
    (1, 2, 0, 1.0)
    """
    times, proba = _check_trace(times, proba)
    if times.size < 2:
        raise ValueError("A trace needs at least 2 predictions.")
    alarms = detect_alarms(times, proba, threshold=threshold, min_gap=min_gap)
    scores = event_scores(alarms, movements, span=(times[0], times[-1]), horizon=horizon,
                          tolerance=tolerance)
    scores.alarms = alarms
    return scores


def pool_event_scores(scores):
    """Pool the event scores of several recordings: sums of counts, then the rates.

    Parameters
    ----------
    scores : iterable of Bunch
        :func:`event_scores` or :func:`trace_event_scores` results.

    Returns
    -------
    pooled : Bunch
        The same fields, over all recordings (lead times concatenated).

    Examples
    --------
    >>> from skcam.metrics import event_scores, pool_event_scores
    >>> a = event_scores([9.5], [[10.0, 11.0]], span=(0.0, 60.0))
    >>> b = event_scores([30.0], [[40.0, 41.0]], span=(0.0, 60.0))
    >>> pooled = pool_event_scores([a, b])
    >>> pooled.n_onsets, pooled.n_detected, pooled.detection_rate, pooled.n_false_alarms
    (2, 1, 0.5, 1)
    """
    scores = list(scores)
    if not scores:
        raise ValueError("pool_event_scores needs at least one result.")
    total = {key: sum(s.get(key, 0) for s in scores) for key in (
        "n_onsets", "n_detected", "n_alarms", "n_true_alarms", "n_late_alarms",
        "n_false_alarms", "n_alarms_during_movement", "non_moving_minutes")}
    lead_times = np.concatenate([np.asarray(s["lead_times"], dtype=np.float64) for s in scores])
    return Bunch(
        **total,
        detection_rate=total["n_detected"] / total["n_onsets"] if total["n_onsets"] else np.nan,
        precision=total["n_true_alarms"] / total["n_alarms"] if total["n_alarms"] else np.nan,
        false_alarms_per_minute=(total["n_false_alarms"] / total["non_moving_minutes"]
                                 if total["non_moving_minutes"] > 0 else np.nan),
        lead_times=lead_times,
        **_lead_summary(lead_times),
    )


def _as_trace(trace):
    """``(times, proba, movements)`` of a trace given as a tuple or a Bunch/dict."""
    if isinstance(trace, dict):
        try:
            # the probability alarms act on: calibrated, where the trace has it
            times, proba, movements = (trace["time"], trace.get("calibrated", trace["proba"]),
                                       trace["movements"])
        except KeyError as exc:
            raise ValueError(f"A trace given as a mapping needs keys 'time', 'proba' and "
                             f"'movements'; missing {exc}.") from exc
        if movements is None:
            raise ValueError("A trace has movements=None (its camera movements are unknown); "
                             "pass movements= to predict_recording to score it.")
        return times, proba, movements
    try:
        times, proba, movements = trace
    except (TypeError, ValueError) as exc:
        raise ValueError("Each trace must be (times, proba, movements) or a Bunch with "
                         "time, proba and movements.") from exc
    return times, proba, movements


def check_traces(traces):
    """Validated traces: a list of ``(times, proba, movements)`` float arrays.

    Parameters
    ----------
    traces : iterable
        Each a ``(times, proba, movements)`` tuple or a mapping with keys ``time``,
        ``proba`` and ``movements`` (seconds; a :func:`recording_trace`, as every
        ``predict_recording`` returns when given the movements). A mapping's
        ``calibrated`` probability is read where it has one (the probability alarms act
        on; a base-rate calibration is monotone, so the operating curve is the same).

    Returns
    -------
    traces : list of tuple

    Examples
    --------
    >>> from skcam.metrics import check_traces
    >>> len(check_traces([([0.0, 1.0], [0.1, 0.9], [[5.0, 6.0]])]))
    1
    """
    out = []
    for trace in traces:
        times, proba, movements = _as_trace(trace)
        times, proba = _check_trace(times, proba)
        if times.size < 2:
            raise ValueError("A trace needs at least 2 predictions.")
        out.append((times, proba, _check_movements(movements)))
    if not out:
        raise ValueError("At least one trace is needed.")
    return out


def default_thresholds(proba, n=150):
    """Candidate thresholds for an operating curve, dense where false alarms are rare.

    Quantiles ``1 - q`` of the pooled probabilities with ``q`` log-spaced from 1e-5
    to 1: on a 50 Hz stream with ~1 movement every 20 s, the useful range (a few
    false alarms per minute) lies in the top fraction of a percent.

    Parameters
    ----------
    proba : array-like
        Pooled probabilities.
    n : int, default=150
        Number of quantiles (duplicates removed).

    Returns
    -------
    thresholds : ndarray, increasing

    Examples
    --------
    >>> import numpy as np
    >>> from skcam.metrics import default_thresholds
    >>> th = default_thresholds(np.linspace(0, 1, 1001))
    >>> bool(th[0] <= 0.01 and th[-1] >= 0.999)
    True
    """
    proba = np.asarray(proba, dtype=np.float64).ravel()
    q = 1.0 - np.geomspace(1e-5, 1.0, n)
    return np.unique(np.concatenate([np.quantile(proba, q), [proba.max()]]))


@validate_params({"max_rate": [Interval(Real, 0, None, closed="neither")]},
                 prefer_skip_nested_validation=True)
def event_curve(traces, *, lead_window=(0.25, 1.0), thresholds=None, persistence=0.0,
                refractory=0.0, movement_refractory=0.0, rearm="run", max_rate=2.0):
    """The operating curve: movements anticipated vs false alarms per minute.

    For every threshold, alarms are raised on each trace (:func:`detect_alarms` with
    the policy rules given) and scored (:func:`event_scores` with ``lead_window``),
    then pooled over the traces. The **area** is that of the recall envelope (the best
    recall at a false-alarm rate at most ``x``) over ``x`` in ``[0, max_rate]``,
    divided by ``max_rate``: 1 for a perfect model, about
    ``random_alarm_recall(max_rate / 2)`` for random alarms.

    Parameters
    ----------
    traces : iterable
        ``(times, proba, movements)`` per recording, see :func:`check_traces`.
    lead_window : tuple of 2 float, default=(0.25, 1.0)
        ``(L_min, L_max)``: lead times in seconds that count as anticipated.
    thresholds : array-like, default=None
        Alarm thresholds; None: :func:`default_thresholds` of the pooled probabilities.
    persistence, refractory, movement_refractory : float, default=0.0
        Alarm rules, see :func:`detect_alarms`.
    rearm : {"run", "refractory"}, default="run"
        See :func:`detect_alarms`.
    max_rate : float, default=2.0
        Upper end (false alarms per minute) of the area.

    Returns
    -------
    curve : Bunch
        ``threshold``, ``recall``, ``false_alarms_per_minute`` (arrays, one entry per
        threshold), ``area``, ``n_onsets``, ``non_moving_minutes``, ``lead_window``,
        ``max_rate``; ``scores`` (the pooled :func:`event_scores` per threshold).

    See Also
    --------
    recall_at : Recall at a false-alarm rate.
    plot_event_curve : Draw it.

    Examples
    --------
    >>> import numpy as np
    >>> from skcam.metrics import event_curve, recall_at
    >>> t = np.arange(0, 120, 0.1)
    >>> moves = [[20.0, 21.0], [60.0, 61.0], [100.0, 101.0]]
    >>> p = np.full(t.size, 0.1)
    >>> for onset, _ in moves:                      # rises 0.5 s before each onset
    ...     p[(t >= onset - 0.5) & (t < onset)] = 0.9
    >>> curve = event_curve([(t, p, moves)], thresholds=[0.05, 0.5])
    >>> curve.recall.tolist(), np.round(curve.false_alarms_per_minute, 2).tolist()
    ([0.0, 1.0], [0.51, 0.0])
    >>> float(recall_at(curve, 1.0)), float(curve.area)
    (1.0, 1.0)
    """
    traces = check_traces(traces)
    lead_window = _check_lead_window(lead_window, 0.0, 0.0)
    if thresholds is None:
        thresholds = default_thresholds(np.concatenate([p for _, p, _ in traces]))
    thresholds = np.unique(np.asarray(thresholds, dtype=np.float64).ravel())
    if thresholds.size == 0 or not np.all(np.isfinite(thresholds)):
        raise ValueError("thresholds must be a non-empty array of finite numbers.")
    moving = [movement_mask(t, m) for t, _, m in traces]
    pooled = []
    for th in thresholds:
        pooled.append(pool_event_scores(
            event_scores(detect_alarms(t, p, threshold=th, persistence=persistence,
                                       refractory=refractory, moving=mv,
                                       movement_refractory=movement_refractory, rearm=rearm),
                         m, span=(t[0], t[-1]), lead_window=lead_window)
            for (t, p, m), mv in zip(traces, moving, strict=True)))
    recall = np.array([s.detection_rate for s in pooled])
    rate = np.array([s.false_alarms_per_minute for s in pooled])
    curve = Bunch(threshold=thresholds, recall=recall, false_alarms_per_minute=rate,
                  n_onsets=pooled[0].n_onsets, non_moving_minutes=pooled[0].non_moving_minutes,
                  lead_window=lead_window, max_rate=float(max_rate), scores=pooled)
    curve.area = _envelope_area(curve, float(max_rate))
    return curve


def _envelope(curve):
    """Sorted false-alarm rates and the best recall at a rate at most each of them."""
    rate = np.nan_to_num(np.asarray(curve["false_alarms_per_minute"], dtype=np.float64),
                         nan=np.inf)
    recall = np.nan_to_num(np.asarray(curve["recall"], dtype=np.float64), nan=0.0)
    order = np.argsort(rate, kind="stable")
    return rate[order], np.maximum.accumulate(recall[order])


def recall_at(curve, rate):
    """The best recall of an operating curve at a false-alarm rate of at most ``rate``.

    Parameters
    ----------
    curve : Bunch
        :func:`event_curve`'s result.
    rate : float
        False alarms per minute of non-moving time.

    Returns
    -------
    recall : float
        0 when no threshold is that quiet.

    Examples
    --------
    >>> from skcam.metrics import recall_at
    >>> recall_at({"recall": [0.9, 0.5, 0.1], "false_alarms_per_minute": [8.0, 1.0, 0.2]}, 2)
    0.5
    """
    rates, best = _envelope(curve)
    k = np.searchsorted(rates, float(rate) + _EPS, side="right")
    return float(best[k - 1]) if k else 0.0


def _envelope_area(curve, max_rate):
    rates, best = _envelope(curve)
    edges = np.concatenate([np.clip(rates, 0, max_rate), [max_rate]])
    return float(np.sum(best * np.diff(edges)) / max_rate)


def random_alarm_recall(rate, lead_window=(0.25, 1.0)):
    """Recall of alarms raised at random (Poisson) at ``rate`` per minute.

    A movement is anticipated when an alarm falls in a window of ``L_max - L_min``
    seconds before it: ``1 - exp(-rate * (L_max - L_min) / 60)``. The reference any
    model must beat (at coupling 0 nothing can).

    Parameters
    ----------
    rate : float or array-like
        Alarms per minute.
    lead_window : tuple of 2 float, default=(0.25, 1.0)

    Returns
    -------
    recall : float or ndarray

    Examples
    --------
    >>> from skcam.metrics import random_alarm_recall
    >>> round(float(random_alarm_recall(1.0)), 4)
    0.0124
    """
    lo, hi = _check_lead_window(lead_window, 0.0, 0.0)
    return 1.0 - np.exp(-np.asarray(rate, dtype=np.float64) * (hi - lo) / 60.0)


def rate_matched_alarm_recall(traces, rate, lead_window=(0.25, 1.0)):
    """Recall of random alarms placed in each recording at a rate proportional to its own
    movement rate, at ``rate`` false alarms per minute pooled.

    What knowing how often the camera moves in each recording (its task, its surgeon),
    and nothing of the timing, gets: the reference for a negative control whose
    recordings still differ in movement rate (simulated coupling 0 keeps the published
    per-task, per-expertise rates). Recording ``i`` with ``n_i`` scored onsets in
    ``T_i`` non-moving minutes gets alarms at ``a_i`` per minute, proportional to
    ``n_i / T_i`` with ``sum a_i T_i = rate * sum T_i``; its expected recall is
    ``sum n_i (1 - exp(-a_i (L_max - L_min) / 60)) / sum n_i``. It reads the traces'
    true movement counts. (Not the best timing-free allocation, which would put every
    alarm in the busiest recording.)

    Parameters
    ----------
    traces : iterable
        ``(times, proba, movements)`` per recording, or Bunches with those fields
        (:func:`check_traces`); onsets and non-moving minutes are counted as
        :func:`event_scores` counts them over each trace's span.
    rate : float
        Pooled false alarms per minute of non-moving time, >= 0.
    lead_window : tuple of 2 float, default=(0.25, 1.0)

    Returns
    -------
    recall : float
        NaN when the traces hold no scored onset.

    See Also
    --------
    random_alarm_recall : The same rate in every recording.

    Examples
    --------
    Two recordings of 10 minutes, one with a movement a minute, one with four: the
    busier one gets about 1.6 alarms a minute and the other 0.4, so more movements are
    anticipated than with 1 alarm a minute in each.

    >>> import numpy as np
    >>> from skcam.metrics import random_alarm_recall, rate_matched_alarm_recall
    >>> t = np.arange(0.0, 600.0, 0.1)
    >>> calm = np.array([[o, o + 1.0] for o in np.arange(30.0, 590.0, 60.0)])
    >>> busy = np.array([[o, o + 1.0] for o in np.arange(30.0, 590.0, 15.0)])
    >>> traces = [(t, np.zeros_like(t), calm), (t, np.zeros_like(t), busy)]
    >>> bool(rate_matched_alarm_recall(traces, 1.0) > random_alarm_recall(1.0))
    True
    """
    traces = check_traces(traces)
    rate = _check_nonneg("rate", rate, unit="false alarms per minute")
    counts = [event_scores([], m, span=(t[0], t[-1]), lead_window=lead_window)
              for t, _, m in traces]
    n = np.array([c.n_onsets for c in counts], dtype=np.float64)
    minutes = np.array([c.non_moving_minutes for c in counts], dtype=np.float64)
    if n.sum() == 0:
        return float("nan")
    density = np.divide(n, minutes, out=np.zeros_like(n), where=minutes > 0)
    alarms = density * rate * minutes.sum() / np.sum(density * minutes)
    return float(np.sum(n * random_alarm_recall(alarms, lead_window)) / n.sum())


def oracle_trace(onset_probability, fs, *, lead_window=(0.25, 1.0), start=0, hop=1):
    """The event-level ceiling's trace from the true per-sample onset probability.

    At anchor ``a`` (samples seen), the probability that a movement begins in the
    lead window, ``1 - prod(1 - p[s])`` over samples ``s`` in
    ``[a + L_min * fs, a + L_max * fs]``. It reads the simulator's true future
    intensity, but it is **not** an event-level ceiling: the per-sample probability is
    reset at the true onset (the trace drops inside windows that contain it), and the
    alarm rules penalise a smooth trace (measured: below the reactive rule). The
    ceiling is :func:`~skcam.metrics.event_ceiling` (its trace:
    :func:`~skcam.metrics.ceiling_trace`).

    Parameters
    ----------
    onset_probability : array-like of shape (n_samples,)
        Probability that a movement begins at each sample (a simulated recording's
        ``metadata["onset_probability"]``).
    fs : float
        Sampling rate in Hz.
    lead_window : tuple of 2 float, default=(0.25, 1.0)
    start : int, default=0
        First anchor (e.g. the predictor's ``n_history_``).
    hop : int, default=1
        Samples between anchors.

    Returns
    -------
    trace : Bunch
        ``anchor_index``, ``time`` (s) and ``proba``.

    Examples
    --------
    >>> import numpy as np
    >>> from skcam.metrics import oracle_trace
    >>> p = np.zeros(200); p[100] = 1.0           # a certain onset at sample 100 (2 s)
    >>> tr = oracle_trace(p, 50.0)
    >>> sure = tr.time[tr.proba > 0.99]
    >>> float(sure.min()), float(sure.max())
    (1.0, 1.74)
    """
    p = np.asarray(onset_probability, dtype=np.float64).ravel()
    if not (np.all(np.isfinite(p)) and np.all((p >= 0) & (p <= 1))):
        raise ValueError("onset_probability must hold probabilities in [0, 1].")
    if not isinstance(fs, Real) or not fs > 0:
        raise ValueError(f"fs must be a positive sampling rate in Hz; got {fs!r}.")
    lo, hi = _check_lead_window(lead_window, 0.0, 0.0)
    # sum of log(1 - p) over the window, by cumulative sums
    log_q = np.concatenate([[0.0], np.cumsum(np.log1p(-np.minimum(p, 1 - 1e-12)))])
    anchors = np.arange(int(start), p.size + 1, int(hop))
    # samples s with L_min <= (s - a) / fs <= L_max
    first = np.clip(anchors + int(np.ceil(lo * fs - 1e-6)), 0, p.size)
    last = np.clip(anchors + int(np.floor(hi * fs + 1e-6)) + 1, 0, p.size)
    proba = -np.expm1(log_q[last] - log_q[first])
    return Bunch(anchor_index=anchors, time=anchors / float(fs), proba=np.clip(proba, 0, 1))


def plot_event_curve(curves, *, ax=None, max_rate=None, random_reference=True):
    """Plot operating curves (recall vs false alarms per minute) on one axes.

    Parameters
    ----------
    curves : dict of str to Bunch
        Label -> :func:`event_curve` result (e.g. the ceiling, the models, the rule).
    ax : matplotlib Axes, default=None
        Where to draw; a new figure when None.
    max_rate : float, default=None
        Right end of the x axis; None: the largest ``max_rate`` of the curves.
    random_reference : bool, default=True
        Also draw :func:`random_alarm_recall` (dashed grey).

    Returns
    -------
    ax : matplotlib Axes
        One line per curve (plus the random reference), labelled with its area.

    Examples
    --------
    >>> import matplotlib
    >>> matplotlib.use("Agg")
    >>> from skcam.metrics import plot_event_curve
    >>> c = {"recall": [0.2, 0.6], "false_alarms_per_minute": [0.5, 1.5], "area": 0.3,
    ...      "max_rate": 2.0, "lead_window": (0.25, 1.0)}
    >>> ax = plot_event_curve({"model": c})
    >>> len(ax.lines)
    2
    """
    if not curves:
        raise ValueError("curves must map at least one label to an event_curve result.")
    if ax is None:
        import matplotlib.pyplot as plt

        _, ax = plt.subplots(figsize=(5, 3.6))
    top = float(max_rate or max(c["max_rate"] for c in curves.values()))
    for label, curve in curves.items():
        rates, best = _envelope(curve)
        keep = rates <= top
        x = np.concatenate([[0.0], rates[keep], [top]])
        y = np.concatenate([[0.0], best[keep], [best[keep][-1] if keep.any() else 0.0]])
        ax.step(x, y, where="post", label=f"{label} (area {curve['area']:.2f})")
    if random_reference:
        lead_window = next(iter(curves.values())).get("lead_window", (0.25, 1.0))
        x = np.linspace(0, top, 50)
        ax.plot(x, random_alarm_recall(x, lead_window), color="0.5", ls="--", lw=1,
                label="random alarms")
    ax.set_xlim(0, top)
    ax.set_ylim(0, 1.02)
    ax.set_xlabel("false alarms per minute (non-moving time)")
    ax.set_ylabel("movements anticipated (fraction)")
    ax.legend(loc="lower right", fontsize="small")
    return ax


def plot_probability_trace(times, proba, movements, *, threshold=None, alarms=None,
                           horizon=None, ax=None):
    """Plot a recording's probability trace with its camera movements shaded.

    Parameters
    ----------
    times, proba : array-like of shape (n,)
        The trace: prediction times (s) and probabilities.
    movements : array-like of shape (n_movements, 2)
        ``[onset, end)`` of each camera movement in seconds: one shaded span each.
    threshold : float, default=None
        Draw the alarm threshold as a horizontal line.
    alarms : array-like of shape (n_alarms,), default=None
        Mark alarm times (:func:`detect_alarms`) as vertical ticks.
    horizon : float, default=None
        Also mark ``onset - horizon``, the moment each movement should be announced.
    ax : matplotlib Axes, default=None
        Where to draw; a new figure when None (matplotlib is imported only then).

    Returns
    -------
    ax : matplotlib Axes
        Its ``patches`` are the shaded movements, one per movement.

    Examples
    --------
    >>> import matplotlib
    >>> matplotlib.use("Agg")
    >>> import numpy as np
    >>> from skcam.metrics import plot_probability_trace
    >>> t = np.arange(0, 30, 0.02)
    >>> ax = plot_probability_trace(t, 0.5 + 0.4 * np.sin(t), [[5.0, 6.5], [20.0, 21.0]],
    ...                             threshold=0.5)
    >>> len(ax.patches)
    2
    """
    times, proba = _check_trace(times, proba)
    movements = _check_movements(movements)
    if ax is None:
        import matplotlib.pyplot as plt

        _, ax = plt.subplots(figsize=(10, 3))
    ax.plot(times, proba, color="C0", lw=1, label="P(camera movement coming)")
    for i, (onset, end) in enumerate(movements):
        ax.axvspan(onset, end, color="C1", alpha=0.3, lw=0,
                   label="camera movement" if i == 0 else None)
        if horizon is not None:
            ax.axvline(onset - horizon, color="C1", lw=0.8, ls=":",
                       label="onset - horizon" if i == 0 else None)
    if threshold is not None:
        ax.axhline(threshold, color="k", lw=0.8, ls="--", label=f"threshold {threshold:g}")
    if alarms is not None:
        alarms = np.asarray(alarms, dtype=np.float64)
        ax.plot(alarms, np.full(alarms.shape, 1.02), "v", color="C3", ms=5, clip_on=False,
                label="alarm")
    if times.size > 1:
        ax.set_xlim(times[0], times[-1])
    ax.set_ylim(-0.02, 1.05)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("probability")
    ax.legend(loc="upper right", fontsize="small")
    return ax
