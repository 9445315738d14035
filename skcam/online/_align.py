"""`TickAligner`: arms that arrive at their own moments, put onto one sample clock."""

import math
from collections import deque
from numbers import Integral, Real

import numpy as np
from sklearn.utils import Bunch

__all__ = ["TickAligner"]

#: Counters of :attr:`TickAligner.counts_`.
ALIGN_COUNTS = ("accepted", "duplicate", "out_of_order", "late", "overflow", "restarts",
                "gaps")


class _Arm:
    __slots__ = ("first", "held", "last", "pending", "received")

    def __init__(self, max_pending):
        self.pending = deque(maxlen=max_pending)
        self.first = self.last = self.held = self.received = None


class TickAligner:
    """Put arms streaming at their own rates and moments onto the model's sample clock.

    The dVRK's arms are sampled by their own threads and streamed each on its own UDP
    port; a model needs one sample of every arm per tick of its clock (``fs``). The
    ticks are ``t0 + k / fs`` **of the streamer's own timestamps** (never the arrival
    times, so network jitter does not move them), ``t0`` the first moment every arm has
    a sample. Each arm's value at a tick is a **zero-order hold**: its latest sample
    stamped at or before the tick (within ``tolerance``). A tick is emitted as soon as
    every arm has reached it (sent a sample stamped at or after it, within
    ``tolerance``), or has fallen silent.

    Latency this adds: none when the arms are stamped on the ticks (a console that
    samples them together); otherwise the wait for the slowest arm's next datagram, at
    most one of its update periods. An arm is **silent** once the other arms are
    ``stale_after`` seconds ahead of it (of the streamer's clock) and, when the
    arrival times are given (``received``, ``now``), nothing has come from it for
    ``stale_after`` seconds of wall time either (so that a replay faster than real time
    is not mistaken for a silence by a receiver that reads one port a little later
    than another): the ticks then go on
    without waiting for it (the first ticks of a silence wait up to ``stale_after``),
    holding its last value, and a tick whose value of an arm is older than
    ``stale_after`` is marked **stale** for that arm; the arm is used again from its
    next datagram.

    Faults are counted in ``counts_``, never raised: a datagram stamped like the
    arm's previous one is a ``"duplicate"`` (dropped); one stamped earlier is
    ``"out_of_order"`` (dropped); one stamped at or before a tick already emitted is
    ``"late"`` (kept for the next ticks). A clock that jumps back by more than
    ``max_gap`` (a streamer restarted) restarts the alignment (``"restarts"``); when
    the arms move on by more than ``max_gap`` at once (a sender paused, a clock jumped
    forward) the ticks restart at the newest sample instead of filling the gap
    (``"gaps"``), and :meth:`ready` marks the first tick after it (``restart``) so that
    the model's history restarts too. Memory is bounded: at most ``max_pending``
    samples wait per arm (``"overflow"`` counts those dropped).

    Parameters
    ----------
    arms : sequence of str
        The arms' names.
    fs : float
        The model's sampling rate, Hz.
    stale_after : float, default=0.2
        Seconds after which an arm's held value is stale (and the arm silent).
    tolerance : float or None, default=None
        Seconds a sample may be stamped after a tick and still count as at it (clock
        rounding); None: a quarter of a sampling period.
    max_gap : float, default=2.0
        Seconds of jump that restart the alignment rather than being held through.
    max_pending : int, default=4096
        Samples that may wait per arm.

    Attributes
    ----------
    counts_ : dict
        Counts since construction (:data:`ALIGN_COUNTS`), kept across :meth:`reset`.
    n_ticks_ : int
        Ticks emitted.

    Examples
    --------
    >>> import numpy as np
    >>> from skcam.online import TickAligner
    >>> aligner = TickAligner(["PSM1", "PSM2"], fs=50.0)
    >>> aligner.push("PSM1", 10.00, [1.0]), aligner.push("PSM2", 10.007, [2.0])
    (None, None)
    >>> aligner.push("PSM1", 10.02, [1.1])
    >>> ticks = aligner.ready()                 # t0 = 10.007: PSM1 held at 10.00
    >>> ticks.stamp.tolist(), ticks.samples["PSM1"].ravel().tolist()
    ([10.007], [1.0])
    >>> aligner.push("PSM2", 10.027, [2.1])
    >>> aligner.ready().stamp.size      # tick 10.027: PSM1 may still send a sample before it
    0
    >>> aligner.push("PSM1", 10.04, [1.2])
    >>> aligner.ready().samples["PSM1"].ravel().tolist()   # PSM1 held at 10.02
    [1.1]
    >>> aligner.push("PSM2", 10.027, [2.1])     # the same datagram again
    'duplicate'
    """

    def __init__(self, arms, fs, *, stale_after=0.2, tolerance=None, max_gap=2.0,
                 max_pending=4096):
        arms = tuple(str(a) for a in arms)
        if not arms or len(set(arms)) != len(arms):
            raise ValueError(f"arms must be distinct names, at least one; got {arms!r}.")
        for name, value in (("fs", fs), ("stale_after", stale_after), ("max_gap", max_gap)):
            if isinstance(value, bool) or not isinstance(value, Real) or not (
                    math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a positive number; got {value!r}.")
        if tolerance is None:
            tolerance = 0.25 / fs
        if isinstance(tolerance, bool) or not isinstance(tolerance, Real) or not (
                0 <= tolerance < 0.5 / fs):
            raise ValueError(f"tolerance must be in [0, half a sampling period); got "
                             f"{tolerance!r}.")
        if not isinstance(max_pending, Integral) or max_pending < 1:
            raise ValueError(f"max_pending must be a positive int; got {max_pending!r}.")
        self.arms, self.fs, self.stale_after = arms, float(fs), float(stale_after)
        self.tolerance, self.max_gap, self.max_pending = float(tolerance), float(max_gap), \
            int(max_pending)
        self.counts_ = dict.fromkeys(ALIGN_COUNTS, 0)
        self.n_ticks_ = 0
        self.reset()

    def reset(self):
        """Forget every arm's samples and the clock (the counts stay).

        Returns
        -------
        self : TickAligner
        """
        self._arms = {a: _Arm(self.max_pending) for a in self.arms}
        self._t0, self._k, self._last_tick, self._restart = None, 0, None, False
        return self

    def push(self, arm, stamp, values, received=None):
        """Add one sample of one arm.

        Parameters
        ----------
        arm : str
        stamp : float
            The streamer's timestamp, s.
        values : array-like of shape (d,)
            The arm's values (checked by the source).
        received : float or None, default=None
            When it arrived (s, any monotonic wall clock: ``time.perf_counter()``).

        Returns
        -------
        fault : str or None
            ``"duplicate"`` or ``"out_of_order"`` (dropped), ``"late"`` (kept), or None.
        """
        state = self._arms[arm]
        stamp = float(stamp)
        if state.last is not None and stamp <= state.last:
            if stamp == state.last:
                self.counts_["duplicate"] += 1
                return "duplicate"
            if state.last - stamp <= self.max_gap:
                self.counts_["out_of_order"] += 1
                return "out_of_order"
            self.counts_["restarts"] += 1  # the clock went back: a restarted streamer
            self.reset()
            self._restart = True
            state = self._arms[arm]
        fault = None
        if self._last_tick is not None and stamp <= self._last_tick + self.tolerance:
            self.counts_["late"] += 1
            fault = "late"
        if len(state.pending) == self.max_pending:
            self.counts_["overflow"] += 1
        state.pending.append((stamp, np.asarray(values, dtype=np.float64)))
        state.last, state.received = stamp, received
        if state.first is None:
            state.first = stamp
        self.counts_["accepted"] += 1
        return fault

    def ready(self, now=None):
        """The ticks that every arm has reached (or fell silent before), in order.

        Parameters
        ----------
        now : float or None, default=None
            The wall clock of ``received`` (None: silence by the streamer's clock alone).

        Returns
        -------
        ticks : Bunch
            ``stamp`` (ndarray (k,), s), ``samples`` (dict arm -> ndarray (k, d)),
            ``stale`` (bool ndarray (k, n_arms): the arm's value is older than
            ``stale_after``) and ``restart`` (bool ndarray (k,): the tick starts a new
            clock after a gap or a restart).
        """
        stamps, rows, stale, restart = [], [], [], []
        arms = [self._arms[a] for a in self.arms]
        tol = self.tolerance
        while True:
            if self._t0 is None:
                if any(s.first is None for s in arms):
                    break
                self._t0, self._k = max(s.first for s in arms), 0
            tick = self._t0 + self._k / self.fs
            front = max(s.last for s in arms)
            if front < tick - tol:
                break
            if front - tick > self.max_gap:  # do not hold through a long gap: restart at front
                self.counts_["gaps"] += 1
                self._t0, self._k, tick, self._restart = front, 0, front, True
            if not all(s.last >= tick - tol or (
                    s.last < front - self.stale_after and (
                        now is None or s.received is None
                        or now - s.received >= self.stale_after)) for s in arms):
                break
            row, old = [], []
            for s in arms:
                while s.pending and s.pending[0][0] <= tick + tol:
                    s.held = s.pending.popleft()
                if s.held is None:  # cannot happen once t0 is set; guard the invariant
                    s.held = s.pending[0]
                row.append(s.held[1])
                old.append(tick - s.held[0] > self.stale_after + tol)
            stamps.append(tick)
            rows.append(row)
            stale.append(old)
            restart.append(self._restart)
            self._restart = False
            self._last_tick = tick
            self._k += 1
        self.n_ticks_ += len(stamps)
        values = {a: np.array([r[i] for r in rows]).reshape(len(rows), -1) if rows
                  else np.empty((0, 0)) for i, a in enumerate(self.arms)}
        return Bunch(stamp=np.array(stamps, dtype=np.float64), samples=values,
                     stale=np.array(stale, dtype=bool).reshape(len(stamps), len(self.arms)),
                     restart=np.array(restart, dtype=bool))
