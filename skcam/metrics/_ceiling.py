"""The event-level ceiling: how many camera movements can be announced at all.

:func:`ceiling_trace` is the true probability, at every anchor, that the next camera
movement begins within the lead window ``[t + L_min, t + L_max]``, computed from the
simulator's ground truth; :func:`event_ceiling` turns such traces into the best
operating curve that the alarm-rule family (:func:`~skcam.metrics.detect_alarms`) can
reach with them, mixing operating points where a mixture does better (time sharing).

What the ceiling assumes it knows (and a model does not):

- the surgeon's **decision intensity** ``lambda(t)`` (``metadata["decision_intensity"]``,
  per second) over the whole segment from the last movement's end to the next onset,
  *including its future* up to that onset (a model sees only the kinematics so far);
  beyond the next onset, where the recorded intensity is that of the movement and
  the new camera view, the intensity is held at its last value before the onset;
- the surgeon's **reaction-delay distribution** ``p(k)``
  (``metadata["reaction_delay_pmf"]``, samples);
- the **movement history**: the onsets and ends of past movements (a camera controller
  knows when its camera moved).

The simulator decides as a point process of intensity ``lambda`` while no decision is
pending and starts the camera ``k ~ p`` samples later; by default the kinematics do
not depend on a pending decision (no preparation), so the intensity path up to the
next onset is the same whether or not a decision is pending. Within a segment from the
end ``e`` of a movement, the first decision falls at sample ``s`` with probability
``g(s) = (1 - exp(-lambda_s / fs)) exp(-sum_{e <= u < s} lambda_u / fs)`` and the
next onset at ``u`` with probability ``f(u) = sum_k g(u - k) p(k)``. Having seen the
samples before anchor ``a`` (no onset among them), the probability that the next
onset falls in the lead window is::

    q(a) = sum_{u = a + ceil(L_min fs)}^{a + floor(L_max fs)} f(u) / (1 - sum_{e <= u < a} f(u))

exactly, given the intensity path (the held continuation only enters windows that
contain the true onset). It is the posterior of the event "a movement begins in the
lead window" given an information set that contains every model's (kinematics,
camera, movement history), hence no score has a better per-tick operating curve in
expectation. The event-level curve adds the alarm rules, under which no such theorem
holds for a fixed rule; :func:`event_ceiling` therefore takes the best of a grid of
rules (refractory periods, re-arming, movement refractory) and the upper concave hull
of all the points (a controller may alternate between two operating points in any
proportion, so any mixture of two reachable points is reachable): the **share of
movements predictable at all** at a false-alarm rate. It is exact only with
``metadata["ceiling_exact"]`` (no preparatory mechanism).

Two ceilings (``event_ceiling(..., ceiling=...)``). The **oracle** ceiling plans with
the individual surgeon's intensity and delays (``decision_intensity``,
``reaction_delay_pmf``): the surgeon's traits and the hidden state known. The
**population** ceiling plans with ``population_survival``
(:func:`population_survival`): the survival of the next onset under a surgeon drawn
from the population, the mechanisms and the population distributions of the traits
known, the held-out surgeon's own traits not (the simulator averages the survivals of
its trait draws), i.e. what the best model trained on *other* surgeons can reach in
expectation. Both plans are scored against the **true** movements: a plan made
from the population's quantities is a policy like any model's, and its recall is what
such a policy achieves on this surgeon. It is therefore at most the oracle's in
expectation (the oracle's plan is the best of all policies), and equal to it when the
traits do not vary. Only simulator version 3 recordings
(``simulate_recordings(version=3)``) carry the population's quantities.
"""

from numbers import Integral, Real

import numpy as np
from sklearn.utils import Bunch

from ._events import _check_lead_window, _check_nonneg, event_scores, pool_event_scores

__all__ = ["ceiling_alarms", "ceiling_trace", "event_ceiling", "population_survival",
           "upper_hull"]

def _check_movements_samples(movements, n):
    m = np.asarray(movements, dtype=np.int64).reshape(-1, 2) if np.size(movements) else (
        np.zeros((0, 2), dtype=np.int64))
    if m.size and (np.any(m[:, 1] < m[:, 0]) or np.any(m < 0) or np.any(m[:, 0] > n)
                   or np.any(np.diff(m[:, 0]) <= 0)):
        raise ValueError("movements must be (onset, end) sample indices within the recording, "
                         "onsets strictly increasing and end >= onset.")
    return m


def ceiling_trace(decision_intensity, movements, fs, delay_pmf, *, lead_window=(0.25, 1.0),
                  start=0, hop=1):
    """The true probability that the next movement begins within the lead window.

    At anchor ``a`` (the samples before ``a`` seen), ``q(a)`` of the module docstring:
    the probability, given the simulator's decision intensity and reaction delays, that
    the next camera movement begins ``L_min`` to ``L_max`` seconds later. 0 while the
    camera moves.

    Parameters
    ----------
    decision_intensity : array-like of shape (n_samples,)
        Decision intensity per second (a simulated recording's
        ``metadata["decision_intensity"]``).
    movements : array-like of shape (n_movements, 2)
        ``(onset, end)`` sample indices (``metadata["camera_movements"]``).
    fs : float
        Sampling rate in Hz.
    delay_pmf : array-like of shape (n_delays,)
        Probability of each reaction delay in samples (``metadata["reaction_delay_pmf"]``).
    lead_window : tuple of 2 float, default=(0.25, 1.0)
        ``(L_min, L_max)`` in seconds.
    start : int, default=0
        First anchor (e.g. a predictor's ``n_history_``).
    hop : int, default=1
        Samples between anchors.

    Returns
    -------
    trace : Bunch
        ``anchor_index``, ``time`` (s) and ``proba``.

    See Also
    --------
    event_ceiling : The best operating curve of such traces.
    oracle_trace : The per-sample onset probability summed over the window (leaks the
        next onset's position; not a ceiling).

    Examples
    --------
    A constant intensity of 1 decision per second and a fixed delay of 10 samples
    (0.2 s at 50 Hz): long after a movement, an onset in samples ``[a + 13, a + 50]``
    needs a decision in ``[a + 3, a + 40]`` (38 samples) and none in the 13 before
    (pending or not): ``exp(-13 / 50) (1 - exp(-38 / 50))``.

    >>> import numpy as np
    >>> from skcam.metrics import ceiling_trace
    >>> pmf = np.zeros(11); pmf[10] = 1.0
    >>> tr = ceiling_trace(np.ones(3000), [[2000, 2050]], 50.0, pmf)
    >>> round(float(tr.proba[1000]), 2), round(float(np.exp(-0.26) * -np.expm1(-0.76)), 2)
    (0.41, 0.41)
    >>> float(tr.proba[2025])                      # the camera moves
    0.0
    """
    lam, m, fs, pmf, first_off, last_off = _check_truth(decision_intensity, movements, fs,
                                                        delay_pmf, lead_window)
    n = lam.size
    q = np.zeros(n + 1)  # q at anchors 0..n
    for e, o, log_g in _segment_log_survival(lam, m, fs, pmf, last_off + 2):
        j = np.arange(0, o - e + 1)  # anchors e..o
        # P(onset in [a + first, a + last] | none before a)
        #   = (G(a + first) - G(a + last + 1)) / G(a)
        window = np.exp(log_g[j + first_off] - log_g[j]) - np.exp(log_g[j + last_off + 1]
                                                                  - log_g[j])
        q[e: o + 1] = np.clip(np.nan_to_num(window), 0.0, 1.0)
    for onset, end in m:  # the camera moves: no alarm is possible, none is needed
        q[onset + 1: end] = 0.0
    anchors = np.arange(int(start), n + 1, int(hop))
    return Bunch(anchor_index=anchors, time=anchors / float(fs), proba=q[anchors])


def upper_hull(rate, recall):
    """The upper concave hull through (0, 0) of operating points, non-decreasing.

    Parameters
    ----------
    rate, recall : array-like of shape (n_points,)
        False alarms per minute and recall of each point.

    Returns
    -------
    rate, recall : ndarray
        The hull's vertices, by increasing rate.

    Examples
    --------
    >>> from skcam.metrics import upper_hull
    >>> upper_hull([1.0, 2.0, 4.0], [0.1, 0.5, 0.6])
    (array([0., 2., 4.]), array([0. , 0.5, 0.6]))
    """
    x = np.concatenate([[0.0], np.asarray(rate, dtype=np.float64).ravel()])
    y = np.concatenate([[0.0], np.asarray(recall, dtype=np.float64).ravel()])
    keep = np.isfinite(x) & np.isfinite(y)
    order = np.lexsort((-y[keep], x[keep]))
    x, y = x[keep][order], y[keep][order]
    hull = []
    for p in zip(x, y, strict=True):
        if hull and p[0] == hull[-1][0]:
            continue  # same rate, lower recall (sorted by recall descending)
        while len(hull) >= 2:
            (x1, y1), (x2, y2) = hull[-2], hull[-1]
            if (x2 - x1) * (p[1] - y1) - (y2 - y1) * (p[0] - x1) >= 0:
                hull.pop()  # hull[-1] lies on or below the chord
            else:
                break
        hull.append(p)
    hx, hy = np.array([h[0] for h in hull]), np.array([h[1] for h in hull])
    top = int(np.argmax(hy))
    return hx[: top + 1], hy[: top + 1]


def hull_recall(curves, rate):
    """Recall at a false-alarm rate on the upper concave hull of several operating curves.

    Alternating between the alarm rules behind the curves (say one alarm per
    supra-threshold run, and re-arming) reaches any chord between their points, so the
    hull of all their points is what the rules achieve together: the terms
    :func:`event_ceiling` (a hull over alarm plans) is read on.

    Parameters
    ----------
    curves : sequence of Bunch or dict
        :func:`~skcam.metrics.event_curve` results (``false_alarms_per_minute`` and
        ``recall`` of each point).
    rate : float
        False alarms per minute of non-moving time, >= 0.

    Returns
    -------
    recall : float
        The hull's recall at ``rate`` (its last recall beyond its last point).

    See Also
    --------
    upper_hull : The hull of a set of points.
    recall_at : One curve's best recall at a rate, without mixing.

    Examples
    --------
    Two rules, one better at low, one at high rates: mixing them is better than either
    between their points.

    >>> from skcam.metrics import hull_recall
    >>> one_per_run = {"false_alarms_per_minute": [0.5, 3.0], "recall": [0.2, 0.3]}
    >>> re_arming = {"false_alarms_per_minute": [2.0], "recall": [0.4]}
    >>> round(hull_recall([one_per_run, re_arming], 1.0), 3)      # on the chord
    0.267
    >>> round(hull_recall([one_per_run], 1.0), 3)   # time-sharing two of its thresholds
    0.22
    """
    curves = list(curves)
    if not curves:
        raise ValueError("hull_recall needs at least one operating curve.")
    rate = _check_nonneg("rate", rate, unit="false alarms per minute")
    try:
        rates = [np.asarray(c["false_alarms_per_minute"], dtype=np.float64).ravel()
                 for c in curves]
        recalls = [np.asarray(c["recall"], dtype=np.float64).ravel() for c in curves]
    except (KeyError, TypeError, ValueError) as exc:
        raise ValueError("Each curve needs 'false_alarms_per_minute' and 'recall' arrays "
                         f"(skcam.metrics.event_curve's result): {exc}") from exc
    if any(a.shape != b.shape for a, b in zip(rates, recalls, strict=True)):
        raise ValueError("Each curve's 'false_alarms_per_minute' and 'recall' must have "
                         "the same length.")
    hx, hy = upper_hull(np.concatenate(rates), np.concatenate(recalls))
    return float(np.interp(rate, hx, hy))


def _segment_log_survival(lam, m, fs, pmf, extra, keep_empty=False):
    """Per segment (a movement's end e to the next onset o): e, o and log G.

    ``G(e + j) = P(next onset at or after e + j) = sum_k p(k) exp(-Lambda(e + j - k))``,
    ``Lambda(s)`` the decision intensity integrated from e to s (0 before e: no decision
    falls before the movement ends). In logs, so that ratios of tiny survivals (after
    a burst of intensity) keep their precision: ``Lambda(s - k_max)``, the smallest
    exponent's, is factored out, so that every term left is ``p(k)`` times at most 1
    and the sum at least ``p(k_max)`` (no overflow, no cancellation).
    """
    n = lam.size
    k = np.flatnonzero(pmf > 0)
    p = pmf[k]
    starts = np.concatenate([[0], m[:, 1]])
    stops = np.concatenate([m[:, 0], [n]])  # the next onset (n: none in the recording)
    for e, o in zip(starts, stops, strict=True):
        if o < e:  # the next movement began before this one ended
            if keep_empty:
                yield e, o, np.zeros(0)
            continue
        held = lam[o - 1] if o > e else (lam[e] if e < n else 0.0)
        path = np.concatenate([lam[e:o], np.full(extra, held)]) / fs
        # padded[k_max + i] = Lambda(e + i); before e, Lambda = 0: so Lambda(e + j - k)
        # is the slice starting at k_max - k
        size, top = path.size, k[-1]
        padded = np.concatenate([np.zeros(top + 1), np.cumsum(path)])
        base = padded[:size]  # Lambda(e + j - k_max)
        total = np.zeros(size)
        for delay, p_k in zip(k, p, strict=True):
            total += p_k * np.exp(base - padded[top - delay: top - delay + size])
        yield e, o, np.log(total) - base


def _check_truth(decision_intensity, movements, fs, delay_pmf, lead_window):
    lam = np.asarray(decision_intensity, dtype=np.float64).ravel()
    if lam.size < 2 or not (np.all(np.isfinite(lam)) and np.all(lam >= 0)):
        raise ValueError("decision_intensity must be a 1-D array (>= 2 samples) of finite, "
                         "non-negative rates per second.")
    fs, first, last = _lead_offsets(fs, lead_window)
    pmf = np.asarray(delay_pmf, dtype=np.float64).ravel()
    if pmf.size == 0 or not (np.all(np.isfinite(pmf)) and np.all(pmf >= 0)) or not (
            abs(pmf.sum() - 1.0) < 1e-6):
        raise ValueError("delay_pmf must hold non-negative probabilities summing to 1.")
    m = _check_movements_samples(movements, lam.size)
    return lam, m, fs, pmf, first, last


def _lead_offsets(fs, lead_window):
    """``fs`` checked, and the lead window's first and last offsets in whole samples."""
    if not isinstance(fs, Real) or not fs > 0:
        raise ValueError(f"fs must be a positive sampling rate in Hz; got {fs!r}.")
    lo, hi = _check_lead_window(lead_window, 0.0, 0.0)
    return float(fs), int(np.ceil(lo * fs - 1e-6)), int(np.floor(hi * fs + 1e-6))


def ceiling_alarms(decision_intensity, movements, fs, delay_pmf, *, cost,
                   lead_window=(0.25, 1.0), start=0, hop=1, horizon=5.0):
    """The alarm plan that maximises expected recall minus ``cost`` times false alarms.

    Given the intensity path (module docstring), the only chance left in a segment
    (from a movement's end ``e`` to the next onset) is when the onset falls, so every
    alarm policy, causal or not, is a *plan*: a set of anchors, each raised if no
    onset came before it. An alarm at ``a`` anticipates the onset with probability
    ``R(a) = F(a + L_max) - F(a + L_min)`` (``F``: the onset CDF from ``e``) and is
    raised and false with probability ``C(a) = 1 - F(a + L_max)`` (no onset before it
    nor in its window; a late alarm is neither). Two alarms whose windows overlap can
    be moved later to tile the union of their windows, which covers at least as much
    and costs no more (``C`` decreases), so the best plan's windows are disjoint and
    its expected gain is ``sum R(a) - cost * C(a)``: a weighted interval scheduling,
    solved exactly by dynamic programming over the anchors. The plan is laid over
    ``horizon`` s past the true onset (on the held intensity) so that it does not use
    where the onset falls; the alarms after the onset are dropped (never raised).

    Parameters
    ----------
    decision_intensity, movements, fs, delay_pmf, lead_window, start, hop
        As for :func:`ceiling_trace`.
    cost : float
        Price of a false alarm in anticipated movements (the Lagrange multiplier:
        larger, fewer alarms).
    horizon : float, default=5.0
        Seconds of held intensity the plan looks past each onset.

    Returns
    -------
    alarms : ndarray
        Alarm times in seconds.

    Examples
    --------
    A sure decision at sample 1000 and a fixed delay of 30 samples (0.6 s): one alarm
    0.25 to 1.0 s before the onset at 1030, none elsewhere, whatever the cost.

    >>> import numpy as np
    >>> from skcam.metrics import ceiling_alarms
    >>> lam = np.zeros(2000); lam[1000] = 1e4
    >>> pmf = np.zeros(31); pmf[30] = 1.0
    >>> a = ceiling_alarms(lam, [[1030, 1100]], 50.0, pmf, cost=1.0)
    >>> a.size, bool(0.25 <= 1030 / 50.0 - a[0] <= 1.0)
    (1, True)
    """
    lam, m, fs, pmf, first, last = _check_truth(decision_intensity, movements, fs, delay_pmf,
                                                lead_window)
    if not isinstance(cost, Real) or not cost >= 0:
        raise ValueError(f"cost must be a non-negative number; got {cost!r}.")
    costs = np.atleast_1d(np.asarray(cost, dtype=np.float64))
    extra = _plan_reach(fs, last, horizon) + pmf.size
    return _plans(_segment_log_survival(lam, m, fs, pmf, extra), fs, first, last, costs,
                  int(start), int(hop), horizon)[0]


def _plan_reach(fs, last, horizon):
    """Samples of survival past a segment's onset that a plan reads (anchors up to
    ``horizon`` s past it, each reading ``G(a + last + 1)``)."""
    return int(np.ceil(horizon * fs)) + last + 2


def _plans(segments, fs, first, last, costs, start, hop, horizon):
    """Alarm times (s) of the best plan at each cost, with disjoint windows.

    ``segments``: ``(e, o, log G)`` of each segment (:func:`_segment_log_survival`),
    ``log G`` reaching :func:`_plan_reach` samples past ``o``.
    """
    span = last - first + 1  # anchors this far apart have disjoint windows
    out = [[] for _ in costs]
    for e, o, log_g in segments:
        lo_a = start + max(0, -(-(e - start) // hop)) * hop  # first anchor >= e
        anchors = np.arange(lo_a, o + int(np.ceil(horizon * fs)) + 1, hop)
        if anchors.size == 0:
            continue
        j = anchors - e
        beyond = np.exp(log_g[np.minimum(j + last + 1, log_g.size - 1)])  # G(a + last + 1)
        gain = np.exp(log_g[np.minimum(j + first, log_g.size - 1)]) - beyond  # R(a)
        value = gain[:, None] - costs[None, :] * beyond[:, None]  # R(a) - cost C(a)
        prev = np.searchsorted(anchors, anchors - span, side="right") - 1
        best = np.zeros((anchors.size + 1, costs.size))  # best[i + 1]: anchors <= i
        take = np.zeros((anchors.size, costs.size), dtype=bool)
        for i in range(anchors.size):
            with_it = value[i] + best[prev[i] + 1]
            take[i] = with_it > best[i]
            best[i + 1] = np.where(take[i], with_it, best[i])
        for c in range(costs.size):
            i = anchors.size - 1
            while i >= 0:
                if take[i, c]:
                    if anchors[i] <= o:
                        out[c].append(anchors[i] / fs)
                    i = prev[i]
                else:
                    i -= 1
    return [np.sort(np.asarray(a, dtype=np.float64)) for a in out]


def population_survival(decision_intensities, movements, fs, delay_pmfs, *, reach=10.0):
    """The survival of the next onset for a surgeon drawn from a population, per segment.

    A held-out surgeon's traits are unknown: to a policy that knows the population, the
    next onset falls as under a surgeon drawn from it. With ``K`` equally likely draws
    (intensity ``lambda_d`` and reaction delays ``p_d`` each), the onset's survival
    from a movement's end ``e`` is the mixture ``G(s) = (1/K) sum_d G_d(s)``, where
    ``G_d(s) = sum_k p_d(k) exp(-Lambda_d(s - k))`` (module docstring). Every quantity
    the alarm plans of :func:`event_ceiling` read is linear in ``G``, so the plans made
    from this mixture are the best policy of one who knows the population and the
    segment so far, exactly; planning from the mean intensity and the mixture of the
    delays instead (one surgeon of average traits) is not, and finds fewer movements.
    Like the oracle's, the mixture is taken over the segment since the last movement:
    a surgeon's earlier movements do not sharpen it.

    Parameters
    ----------
    decision_intensities : array-like of shape (n_draws, n_samples)
        Each draw's decision intensity per second along the recording.
    movements : array-like of shape (n_movements, 2)
        ``(onset, end)`` sample indices of the true movements.
    fs : float
        Sampling rate in Hz.
    delay_pmfs : sequence of n_draws array-like
        Each draw's reaction-delay probabilities (samples).
    reach : float, default=10.0
        Seconds past each onset the survival is laid over (on each draw's intensity
        held at its last value), which bounds what :func:`event_ceiling` may ask:
        ``horizon + lead_window[1]`` must stay below it.

    Returns
    -------
    survival : Bunch
        ``log_survival`` (list of n_movements + 1 arrays: per segment, from the
        recording's start or a movement's end ``e`` to the next onset ``o`` or the
        recording's end, ``log G(e + j)`` for ``j = 0 .. o - e + reach_samples - 1``),
        ``reach_samples``, ``n_samples``, ``n_draws``; what ``event_ceiling(...,
        ceiling="population")`` reads from ``truth["population_survival"]``.

    Examples
    --------
    One draw is that surgeon: the population's ceiling is the oracle's.

    >>> import numpy as np
    >>> from skcam.metrics import event_ceiling, population_survival, recall_at
    >>> from skcam.datasets import simulate_recordings
    >>> rec = simulate_recordings(n_experts=1, n_novices=0, duration=300.0,
    ...                           random_state=0)[0]
    >>> m = rec.metadata
    >>> truth = dict(m, fs=rec.fs, population_survival=population_survival(
    ...     [m["decision_intensity"]], m["camera_movements"], rec.fs,
    ...     [m["reaction_delay_pmf"]]))
    >>> oracle = event_ceiling([truth], start=100, hop=5)
    >>> same = event_ceiling([truth], ceiling="population", start=100, hop=5)
    >>> bool(recall_at(same, 1.0) == recall_at(oracle, 1.0))
    True
    """
    lams = np.asarray(decision_intensities, dtype=np.float64)
    if lams.ndim != 2 or lams.shape[0] < 1:
        raise ValueError("decision_intensities must be an array of shape (n_draws, "
                         f"n_samples); got shape {lams.shape}.")
    pmfs = list(delay_pmfs)
    if len(pmfs) != lams.shape[0]:
        raise ValueError(f"delay_pmfs must hold one distribution per draw: {lams.shape[0]} "
                         f"draws, {len(pmfs)} distributions.")
    if not isinstance(reach, Real) or not reach > 0:
        raise ValueError(f"reach must be a positive number of seconds; got {reach!r}.")
    total = None
    for lam, pmf in zip(lams, pmfs, strict=True):
        lam, m, fs_, pmf, _, _ = _check_truth(lam, movements, fs, pmf, (0.0, 1.0))
        r = int(np.ceil(reach * fs_))
        logs = [log_g for _, _, log_g in _segment_log_survival(lam, m, fs_, pmf, r,
                                                               keep_empty=True)]
        total = logs if total is None else [
            np.logaddexp(t, g) for t, g in zip(total, logs, strict=True)]
    log_k = np.log(lams.shape[0])
    return Bunch(log_survival=[t - log_k for t in total], reach_samples=r,
                 n_samples=int(lams.shape[1]), n_draws=int(lams.shape[0]))


def _population_segments(survival, movements):
    """``(e, o, log G)`` of each segment of a :func:`population_survival` result, the
    movements, the reach and the length, checked (they are read from metadata)."""
    try:
        logs, reach, n = (survival["log_survival"], survival["reach_samples"],
                          survival["n_samples"])
    except (KeyError, TypeError) as exc:
        raise ValueError("population_survival must be skcam.metrics.population_survival's "
                         f"result (log_survival, reach_samples, n_samples); missing {exc}."
                         ) from exc
    if not (isinstance(reach, Integral) and reach >= 1 and isinstance(n, Integral) and n >= 2):
        raise ValueError("population_survival's reach_samples and n_samples must be positive "
                         f"integers; got {reach!r} and {n!r}.")
    m = _check_movements_samples(movements, n)
    starts = np.concatenate([[0], m[:, 1]])
    stops = np.concatenate([m[:, 0], [n]])
    if len(logs) != starts.size:
        raise ValueError(f"population_survival holds {len(logs)} segments; the movements make "
                         f"{starts.size} (one more than the movements).")
    segments = []
    for e, o, log_g in zip(starts, stops, logs, strict=True):
        log_g = np.asarray(log_g, dtype=np.float64)
        want = (o - e + reach) if o >= e else 0
        if log_g.ndim != 1 or log_g.size != want or not np.all(log_g <= 1e-12) or (
                np.any(np.isnan(log_g))):
            raise ValueError("population_survival's log_survival must hold, per segment, "
                             "o - e + reach_samples log probabilities (<= 0); segment "
                             f"{int(e)}-{int(o)} has {log_g.size} ({want} expected) or "
                             "values above 0.")
        if o >= e:
            segments.append((int(e), int(o), log_g))
    return segments, m, int(reach), int(n)


def _truth_segments(truth, ceiling, lead_window, horizon):
    """One recording's truth: its segments' log survival and what scoring needs."""
    if not hasattr(truth, "keys"):
        raise ValueError("Each truth must be a mapping (a simulated recording's metadata "
                         f"plus fs); got {type(truth).__name__}.")
    if ceiling == "population":
        if "population_survival" not in truth:
            raise ValueError(
                "event_ceiling with ceiling='population' needs population_survival in each "
                "truth; one has none. Simulator version 2 recordings (simulate_recordings' "
                "default) carry only the oracle's ground truth; "
                "simulate_recordings(version=3) records the population ceiling's too "
                "(or build it with skcam.metrics.population_survival).")
        try:
            movements, fs = truth["camera_movements"], truth["fs"]
        except KeyError as exc:
            raise ValueError("Each truth must hold camera_movements and fs (a simulated "
                             f"recording's metadata plus fs); missing {exc}.") from exc
        fs, first, last = _lead_offsets(fs, lead_window)
        segments, m, reach, n = _population_segments(truth["population_survival"], movements)
        if _plan_reach(fs, last, horizon) > reach:
            raise ValueError(
                f"population_survival reaches {reach / fs:g} s past each onset; planning "
                f"with horizon={horizon:g} and lead_window ending at {lead_window[1]:g} s needs "
                f"{_plan_reach(fs, last, horizon) / fs:g} s (lower horizon, or build the "
                "survival with a larger reach).")
        return segments, m, fs, n, first, last
    try:
        lam, movements = truth["decision_intensity"], truth["camera_movements"]
        pmf, fs = truth["reaction_delay_pmf"], truth["fs"]
    except KeyError as exc:
        raise ValueError("Each truth must be a mapping with decision_intensity, "
                         "camera_movements, reaction_delay_pmf and fs (a simulated "
                         f"recording's metadata plus fs); missing {exc}.") from exc
    lam, m, fs, pmf, first, last = _check_truth(lam, movements, fs, pmf, lead_window)
    extra = _plan_reach(fs, last, horizon) + pmf.size
    return _segment_log_survival(lam, m, fs, pmf, extra), m, fs, lam.size, first, last


def event_ceiling(truths, *, ceiling="oracle", lead_window=(0.25, 1.0), start=0, hop=1,
                  costs=None, max_rate=2.0, resolution=0.01, horizon=5.0):
    """The event-level ceiling: the best recall at each false-alarm rate.

    For each cost of a false alarm, the best plan of :func:`ceiling_alarms` on every
    recording, scored against the true movements (:func:`~skcam.metrics.event_scores`
    with ``lead_window``, pooled); then the upper concave hull of these points through
    (0, 0) (:func:`upper_hull`: alternating two plans in a proportion reaches the
    chord between them). Each point maximises expected recall minus cost times false
    alarms over *all* alarm policies given the ground truth, so no model, whatever
    its alarm rule, has a higher expected recall at the same expected false-alarm
    rate: the share of movements predictable at all. Scored on finite data, a model
    can exceed it by chance (binomial noise on both).

    Parameters
    ----------
    truths : iterable of mapping
        Per recording: ``decision_intensity``, ``camera_movements`` (onset, end sample
        indices), ``reaction_delay_pmf`` (a simulated recording's ``metadata``) and
        ``fs``; e.g. ``dict(rec.metadata, fs=rec.fs)``. With
        ``ceiling="population"``: ``population_survival``
        (:func:`population_survival`; simulator version 3 records it), the movements
        and ``fs``.
    ceiling : {"oracle", "population"}, default="oracle"
        Whose quantities the alarms are planned from: the surgeon's own (the oracle)
        or the population's (the trait prior, not the surgeon's traits: the best a
        model trained on other surgeons can reach; module docstring). Either plan is
        scored against the true ``camera_movements``.
    lead_window : tuple of 2 float, default=(0.25, 1.0)
    start, hop : int, default=0, 1
        Anchors (samples seen) at which alarms may be raised, and the span scored
        (``start / fs`` to the recording's end): use the models' (e.g. a
        ``StreamingPredictor``'s ``n_history_`` and ``hop``) to compare on equal terms.
    costs : array-like, default=None
        Costs of a false alarm to sweep; None: 80 log-spaced from 1e-2 to 1e4.
    max_rate : float, default=2.0
        Upper end (false alarms per minute) of the area.
    resolution : float, default=0.01
        The hull is returned sampled every ``resolution`` false alarms per minute, so
        that :func:`~skcam.metrics.recall_at` reads it to within that.
    horizon : float, default=5.0
        See :func:`ceiling_alarms`.

    Returns
    -------
    curve : Bunch
        ``recall``, ``false_alarms_per_minute`` (the sampled hull; read it with
        :func:`~skcam.metrics.recall_at`), ``area`` (under the hull up to
        ``max_rate``, / ``max_rate``), ``vertices`` (cost, false-alarm rate and recall
        of each hull vertex), ``points`` (every cost's), ``n_onsets``,
        ``non_moving_minutes``, ``lead_window``, ``max_rate``.

    Examples
    --------
    Constant intensity (every movement unprompted, coupling 0): the ceiling is about
    random alarms' recall.

    >>> import numpy as np
    >>> from skcam.metrics import event_ceiling, recall_at, random_alarm_recall
    >>> from skcam.datasets import simulate_recordings
    >>> recs = simulate_recordings(n_experts=1, n_novices=0, coupling=0.0, random_state=0)
    >>> curve = event_ceiling([dict(r.metadata, fs=r.fs) for r in recs], start=100, hop=5)
    >>> bool(recall_at(curve, 1.0) < 3 * random_alarm_recall(1.0))
    True

    The population ceiling plans from the population's survival and scores against the
    same movements; below the oracle's (version 3 recordings carry both):

    >>> v3 = simulate_recordings(n_experts=2, n_novices=0, duration=300.0, version=3,
    ...                          random_state=0)
    >>> truths = [dict(r.metadata, fs=r.fs) for r in v3]
    >>> oracle = event_ceiling(truths, start=100, hop=5)
    >>> population = event_ceiling(truths, ceiling="population", start=100, hop=5)
    >>> bool(population.area <= oracle.area)
    True
    """
    if ceiling not in ("oracle", "population"):
        raise ValueError(f"ceiling must be 'oracle' or 'population'; got {ceiling!r}.")
    lead_window = _check_lead_window(lead_window, 0.0, 0.0)
    for name, v in (("max_rate", max_rate), ("resolution", resolution), ("horizon", horizon)):
        if not isinstance(v, Real) or not v > 0:
            raise ValueError(f"{name} must be a positive number; got {v!r}.")
    costs = np.geomspace(1e-2, 1e4, 80) if costs is None else np.asarray(costs, np.float64)
    costs = np.atleast_1d(costs).ravel()
    if costs.size == 0 or not (np.all(np.isfinite(costs)) and np.all(costs >= 0)):
        raise ValueError("costs must be a non-empty array of non-negative numbers.")
    per_cost = [[] for _ in costs]
    n_rec = 0
    for truth in truths:
        segments, m, fs, n, first, last = _truth_segments(truth, ceiling, lead_window, horizon)
        if not 0 <= start < n or not (isinstance(hop, Integral) and hop >= 1):
            raise ValueError(f"start must be a sample index and hop a positive integer; got "
                             f"start={start!r}, hop={hop!r}.")
        plans = _plans(segments, fs, first, last, costs, int(start), int(hop), horizon)
        end = start + ((n - start) // hop) * hop  # the last anchor
        span = (start / fs, end / fs)
        for c, alarms in enumerate(plans):
            per_cost[c].append(event_scores(alarms, m / fs, span=span, lead_window=lead_window))
        n_rec += 1
    if n_rec == 0:
        raise ValueError("At least one recording's ground truth is needed.")
    pooled = [pool_event_scores(s) for s in per_cost]
    rate = np.array([p.false_alarms_per_minute for p in pooled], dtype=np.float64)
    recall = np.nan_to_num(np.array([p.detection_rate for p in pooled], np.float64), nan=0.0)
    hx, hy = upper_hull(rate, recall)
    vertices = []
    for x, y in zip(hx[1:], hy[1:], strict=True):
        k = int(np.flatnonzero((rate == x) & (recall == y))[0])
        vertices.append(Bunch(cost=float(costs[k]), rate=float(x), recall=float(y)))
    grid = np.arange(0.0, max(float(hx[-1]), float(max_rate)) + resolution, resolution)
    sampled = np.interp(grid, hx, hy)  # flat after the last vertex
    curve = Bunch(recall=sampled, false_alarms_per_minute=grid, vertices=vertices,
                  points=Bunch(cost=costs, false_alarms_per_minute=rate, recall=recall),
                  n_onsets=pooled[0].n_onsets, non_moving_minutes=pooled[0].non_moving_minutes,
                  lead_window=lead_window, max_rate=float(max_rate))
    inside = grid <= max_rate + 1e-12
    curve.area = float(np.trapezoid(sampled[inside], grid[inside]) / max_rate)
    return curve
