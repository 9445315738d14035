"""`AlarmPolicy`: from a probability trace to the alarms a camera controller acts on."""

import math
from numbers import Real

import numpy as np
from sklearn.base import BaseEstimator, _fit_context
from sklearn.utils._param_validation import Interval, StrOptions
from sklearn.utils.validation import check_is_fitted

from ..metrics import (
    check_traces,
    detect_alarms,
    event_scores,
    movement_mask,
    pool_event_scores,
)
from ..utils import Fitted

__all__ = ["AlarmPolicy"]

# Time comparisons tolerate float rounding of tick times (k / fs); as skcam.metrics does.
_EPS = 1e-9


_LIVE_KEYS = {"run_start": "time", "armed": "bool", "last": "time", "moving": "bool",
              "unblock": "time"}


def _check_live(live):
    """None when ``live`` is a stream state :meth:`AlarmPolicy.reset` could have made."""
    if not (isinstance(live, dict) and set(live) == set(_LIVE_KEYS)):
        return f"a dict with the keys {sorted(_LIVE_KEYS)}"
    for key, kind in _LIVE_KEYS.items():
        value = live[key]
        ok = (isinstance(value, (bool, np.bool_)) if kind == "bool" else
              (value is None and key == "run_start") or (
                  isinstance(value, (float, int, np.floating)) and not isinstance(value, bool)
                  and not math.isnan(value)))
        if not ok:
            return f"a stream state whose {key!r} is {'a bool' if kind == 'bool' else 'a time'}"
    return None


class AlarmPolicy(BaseEstimator):
    """Threshold, persistence and refractory periods, fitted to a false-alarm rate.

    A controller needs alarms, not probabilities. The policy raises one when the
    probability has stayed at or above ``threshold_`` for ``persistence_`` seconds, at
    most one per supra-threshold run, never within ``refractory`` seconds of the
    previous alarm, while the camera moves, or within ``movement_refractory`` seconds
    after a movement (the rules of :func:`skcam.metrics.detect_alarms`).

    :meth:`fit` chooses the threshold on validation traces so that the pooled false
    alarms per minute of non-moving time are at most ``target_rate`` (the lowest such
    threshold, found by bisection over the traces' probabilities: a lower threshold
    means more alarms). With ``objective="recall"`` it also chooses the persistence
    from ``persistence_grid``: the one whose threshold at the target rate anticipates
    the most movements. Without ``target_rate`` it keeps ``threshold`` and
    ``persistence``.

    Its parameters and fitted attributes are plain numbers, so it is saved with the
    model (``get_params`` plus ``threshold_``, ``persistence_``).

    Parameters
    ----------
    threshold : float, default=0.5
        Threshold when ``target_rate`` is None.
    persistence : float, default=0.0
        Seconds above the threshold before an alarm, when ``objective="rate"`` or
        ``target_rate`` is None.
    refractory : float, default=2.0
        Seconds after an alarm without another.
    movement_refractory : float, default=1.0
        Seconds after a camera movement without an alarm.
    target_rate : float or None, default=1.0
        False alarms per minute of non-moving time to fit the threshold to.
    objective : {"rate", "recall"}, default="rate"
        ``"rate"``: fit the threshold only; ``"recall"``: also the persistence.
    persistence_grid : tuple of float, default=(0.0, 0.1, 0.2, 0.4)
        Persistences tried with ``objective="recall"``.
    lead_window : tuple of 2 float, default=(0.25, 1.0)
        Lead times (s) that count as anticipated, for the fitted recall.
    rearm : {"run", "refractory"}, default="run"
        ``"run"``: one alarm per supra-threshold run; ``"refractory"``: another every
        ``refractory`` seconds while the probability stays above the threshold.

    Attributes
    ----------
    threshold_ : float
    persistence_ : float
    false_alarms_per_minute_ : float
        Pooled over the fitting traces at the fitted rules.
    recall_ : float
        Fraction of the fitting traces' movements anticipated at the fitted rules.
    n_onsets_ : int
    non_moving_minutes_ : float

    See Also
    --------
    skcam.metrics.event_curve : The whole trade-off, threshold by threshold.
    StreamingPredictor : Emits the policy's alarms live (``policy=``).

    Notes
    -----
    Like :class:`~skcam.labelling.HorizonLabeller` it is fitted on recordings (here
    their traces), not on an ``(X, y)`` array, so scikit-learn's estimator checks do
    not apply; ``get_params``/``set_params``/``clone`` do.

    Examples
    --------
    >>> import numpy as np
    >>> from skcam.online import AlarmPolicy
    >>> rng = np.random.default_rng(0)
    >>> t = np.arange(0, 600, 0.1)                        # 10 minutes at 10 Hz
    >>> moves = np.array([[o, o + 1.0] for o in np.arange(15.0, 600, 15.0)])
    >>> p = rng.uniform(0, 0.6, t.size)
    >>> for onset in moves[:, 0]:                         # rises 0.6 s before each onset
    ...     p[(t >= onset - 0.6) & (t < onset)] = rng.uniform(0.5, 1.0)
    >>> policy = AlarmPolicy(target_rate=1.0).fit([(t, p, moves)])
    >>> bool(policy.false_alarms_per_minute_ <= 1.0), round(policy.recall_, 2)
    (True, 0.64)
    >>> alarms = policy.alarms(t, p, moving=None)
    """

    _parameter_constraints = {
        "threshold": [Interval(Real, None, None, closed="neither")],
        "persistence": [Interval(Real, 0, None, closed="left")],
        "refractory": [Interval(Real, 0, None, closed="left")],
        "movement_refractory": [Interval(Real, 0, None, closed="left")],
        "target_rate": [Interval(Real, 0, None, closed="neither"), None],
        "objective": [StrOptions({"rate", "recall"})],
        "persistence_grid": [tuple, list],
        "lead_window": [tuple, list],
        "rearm": [StrOptions({"run", "refractory"})],
    }

    _fitted_attributes = {
        "threshold_": Fitted("float"),
        "persistence_": Fitted("float", minimum=0.0),
        # what the fit measured on the validation traces (NaN: nothing to measure)
        "false_alarms_per_minute_": Fitted("float", finite=False),
        "recall_": Fitted("float", finite=False),
        "n_onsets_": Fitted("int", minimum=0),
        "non_moving_minutes_": Fitted("float", finite=False),
        # a stream's state between update() calls: saved with a policy that streamed
        "_live": Fitted("object", optional=True, check=lambda v, s: _check_live(v)),
    }

    def __init__(self, threshold=0.5, *, persistence=0.0, refractory=2.0,
                 movement_refractory=1.0, target_rate=1.0, objective="rate",
                 persistence_grid=(0.0, 0.1, 0.2, 0.4), lead_window=(0.25, 1.0), rearm="run"):
        self.threshold = threshold
        self.persistence = persistence
        self.refractory = refractory
        self.movement_refractory = movement_refractory
        self.target_rate = target_rate
        self.objective = objective
        self.persistence_grid = persistence_grid
        self.lead_window = lead_window
        self.rearm = rearm

    # -- fitting --------------------------------------------------------------------------
    def _rules(self, threshold, persistence):
        return dict(threshold=threshold, persistence=persistence, refractory=self.refractory,
                    movement_refractory=self.movement_refractory, rearm=self.rearm)

    def _score(self, traces, moving, threshold, persistence):
        return pool_event_scores(
            event_scores(detect_alarms(t, p, moving=mv, **self._rules(threshold, persistence)),
                         m, span=(t[0], t[-1]), lead_window=self.lead_window)
            for (t, p, m), mv in zip(traces, moving, strict=True))

    def _fit_threshold(self, traces, moving, candidates, persistence):
        """The lowest candidate whose pooled false-alarm rate is at most the target."""
        lo, hi = 0, candidates.size - 1
        top = self._score(traces, moving, candidates[hi], persistence)
        if top.false_alarms_per_minute > self.target_rate:
            # even the highest probability alarms too often: alarm above everything seen
            return math.nextafter(float(candidates[hi]), math.inf), \
                self._score(traces, moving, math.nextafter(float(candidates[hi]), math.inf),
                            persistence)
        best = (candidates[hi], top)
        while lo < hi:  # invariant: candidates[hi] meets the target
            mid = (lo + hi) // 2
            scores = self._score(traces, moving, candidates[mid], persistence)
            if scores.false_alarms_per_minute <= self.target_rate:
                hi, best = mid, (candidates[mid], scores)
            else:
                lo = mid + 1
        return float(best[0]), best[1]

    @_fit_context(prefer_skip_nested_validation=True)
    def fit(self, traces, y=None):
        """Fit the threshold (and persistence) on validation traces.

        Parameters
        ----------
        traces : iterable
            ``(times, proba, movements)`` per validation recording (seconds), or the
            Bunches of ``StreamingPredictor.predict_recording(rec, movements=...)``;
            see :func:`skcam.metrics.check_traces`.
        y : None
            Ignored.

        Returns
        -------
        self : AlarmPolicy
        """
        grid = tuple(self.persistence_grid)
        if not grid or not all(isinstance(v, Real) and v >= 0 for v in grid):
            raise ValueError(f"persistence_grid must be non-negative seconds; got "
                             f"{self.persistence_grid!r}.")
        traces = check_traces(traces)
        moving = [movement_mask(t, m) for t, _, m in traces]
        if self.target_rate is None:
            self.threshold_, self.persistence_ = float(self.threshold), float(self.persistence)
            scores = self._score(traces, moving, self.threshold_, self.persistence_)
        else:
            candidates = np.unique(np.concatenate([p for _, p, _ in traces]))
            tried = grid if self.objective == "recall" else (float(self.persistence),)
            fits = [(*self._fit_threshold(traces, moving, candidates, float(pers)), float(pers))
                    for pers in tried]
            # the most movements anticipated; ties: the shorter persistence (listed first)
            threshold, scores, persistence = max(
                fits, key=lambda f: np.nan_to_num(f[1].detection_rate, nan=-1.0))
            self.threshold_, self.persistence_ = float(threshold), persistence
        self.false_alarms_per_minute_ = float(scores.false_alarms_per_minute)
        self.recall_ = float(scores.detection_rate)
        self.n_onsets_ = int(scores.n_onsets)
        self.non_moving_minutes_ = float(scores.non_moving_minutes)
        return self

    # -- offline --------------------------------------------------------------------------
    def alarms(self, times, proba, *, moving=None):
        """Alarm times of a whole trace.

        Parameters
        ----------
        times, proba : array-like of shape (n,)
            The trace.
        moving : array-like of bool of shape (n,), default=None
            Whether the camera moves at each time
            (:func:`skcam.metrics.movement_mask`); None: never.

        Returns
        -------
        alarms : ndarray of shape (n_alarms,)
            Seconds.
        """
        check_is_fitted(self)
        return detect_alarms(times, proba, moving=moving,
                             **self._rules(self.threshold_, self.persistence_))

    def score(self, traces, y=None):
        """Pooled event scores of the fitted rules on ``traces``.

        Parameters
        ----------
        traces : iterable
            As in :meth:`fit`.
        y : None
            Ignored.

        Returns
        -------
        scores : Bunch
            :func:`skcam.metrics.pool_event_scores` (``detection_rate``,
            ``false_alarms_per_minute``, lead times, ...).
        """
        check_is_fitted(self)
        traces = check_traces(traces)
        return self._score(traces, [movement_mask(t, m) for t, _, m in traces],
                           self.threshold_, self.persistence_)

    # -- live -------------------------------------------------------------------------------
    def reset(self):
        """Forget the stream (before the first :meth:`update`).

        Returns
        -------
        self : AlarmPolicy
        """
        self._live = dict(run_start=None, armed=False, last=-math.inf, moving=False,
                          unblock=-math.inf)
        return self

    def update(self, times, proba, moving=None):
        """Feed the next tick(s) of a stream; get which of them raise an alarm.

        The same rules as :meth:`alarms`, one tick at a time: streaming a trace in
        any chunks gives the alarms of the whole trace.

        Parameters
        ----------
        times, proba : float or array-like of shape (n,)
            Tick times (s, increasing across calls) and probabilities.
        moving : bool or array-like of bool of shape (n,), default=None
            Whether the camera moves at each tick; None: not moving.

        Returns
        -------
        alarm : ndarray of bool of shape (n,)
        """
        check_is_fitted(self)
        if not hasattr(self, "_live"):
            self.reset()
        times = np.atleast_1d(np.asarray(times, dtype=np.float64))
        proba = np.atleast_1d(np.asarray(proba, dtype=np.float64))
        moving = np.zeros(times.shape, dtype=bool) if moving is None else \
            np.broadcast_to(np.asarray(moving, dtype=bool), times.shape)
        if proba.shape != times.shape or times.ndim != 1:
            raise ValueError(f"times and proba must have the same length; got shapes "
                             f"{times.shape} and {proba.shape}.")
        state, out = self._live, np.zeros(times.shape, dtype=bool)
        for i, (t, p, mv) in enumerate(zip(times, proba, moving, strict=True)):
            if p >= self.threshold_:
                if state["run_start"] is None:
                    state["run_start"], state["armed"] = t, True
            else:
                state["run_start"], state["armed"] = None, False
            if mv:
                state["moving"], state["unblock"] = True, math.inf
            elif state["moving"]:  # the first tick after a movement
                state["moving"], state["unblock"] = False, t + self.movement_refractory
            if (state["armed"] and t >= state["run_start"] + self.persistence_ - _EPS
                    and t >= state["last"] + self.refractory - _EPS
                    and t >= state["unblock"] - _EPS):
                out[i], state["armed"], state["last"] = True, self.rearm == "refractory", t
        return out
