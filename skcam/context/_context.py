"""Causal context: what a recording's past says at each sample, beyond any window."""

import copy
from numbers import Real

import numpy as np
from scipy import signal
from sklearn.base import BaseEstimator
from sklearn.utils import Bunch

from ..datasets import Recording, raw_channel_names

#: Per-sample quantities whose leaky integrals :class:`RecordingContext` returns, in order.
QUANTITIES = ("offcentre", "edge", "speed", "idle")
#: Names of the camera pose's columns in the context's input (after the raw channels).
CAMERA_CHANNELS = ("camera_x", "camera_y", "camera_z")

_MIN_DEPTH = 1e-3  # m: a tip at or behind the lens is projected as if 1 mm in front (as
                   # skcam.preprocessing.CameraGeometry does)


def _positive_tuple(name, values):
    values = (values,) if isinstance(values, Real) else tuple(values)
    if not values or len(set(values)) != len(values) or not all(
            isinstance(v, Real) and not isinstance(v, bool) and np.isfinite(v) and v > 0
            for v in values):
        raise ValueError(f"{name} must be distinct positive numbers; got {values!r}.")
    return tuple(float(v) for v in values)


def _positive(name, value, upper=None):
    ok = isinstance(value, Real) and not isinstance(value, bool) and np.isfinite(value) \
        and value > 0 and (upper is None or value <= upper)
    if not ok:
        bound = f" and at most {upper}" if upper is not None else ""
        raise ValueError(f"{name} must be a positive number{bound}; got {value!r}.")
    return float(value)


def _last_index(flag, start, carried):
    """Absolute index of the last True of ``flag`` at or before each sample; ``carried``
    (from before the chunk) where there is none in the chunk so far."""
    idx = np.where(flag, start + np.arange(flag.size), -1)
    return np.maximum(np.maximum.accumulate(idx), carried) if flag.size else idx


class RecordingContext(BaseEstimator):
    """Causal multi-timescale context of a recording, per sample: its past beyond the window.

    A surgeon's decision to move the camera accumulates over seconds to a minute: how
    long and how far the work has stayed off the view's centre, how close a tool has
    come to the view's edge, how long since the camera last moved, whether the hands
    have paused. A window model sees only its window (and the labeller keeps no window
    that touches a camera movement), so this object computes, at every sample, causal
    summaries of the recording's past, from its kinematics and camera pose only (never
    its metadata): nothing at sample ``k`` depends on a sample after ``k``. The same
    recursions run offline (:meth:`transform`, one chunk) and live
    (:meth:`stream`, chunk by chunk or sample by sample, state carried), so the numbers
    are the same.

    Per-sample quantities, from the two ``working_arms`` (positions in the camera
    frame, image coordinates normalised so that the view's edge is at 1, as in
    :class:`skcam.preprocessing.CameraGeometry`):

    ``offcentre``
        Image radius of the working point (the tips' midpoint), ``hypot(u, v)``:
        re-centring cue (a dead-zone tracker re-centres when it leaves a central zone).
    ``edge``
        Distance of the nearer tip from the view's edge, ``1 - max(|u|, |v|)`` (1 at
        the centre, 0 on the edge): edge-of-view cue.
    ``speed``
        Mean speed of the two tips (m/s, backward differences): pace of the work.
    ``idle``
        1 while both tips are slower than ``idle_speed`` (their speed first smoothed by
        a causal exponential average of ``idle_smoothing`` s), else 0: pauses.

    Output channels, in order (:meth:`get_feature_names_out`):

    ``ctx_{q}_tau{T}``
        For each quantity ``q`` and time constant ``T`` (s), its leaky integral (an
        exponential moving average, ``y[k] = (1 - a) y[k - 1] + a x[k]``, ``a = 1 -
        exp(-1 / (fs T))``, ``scipy.signal.lfilter``), started in steady state at the
        recording's first sample. ``ctx_offcentre_tau10`` is where the work has been,
        on average, over the last ~10 s; ``ctx_idle_tau30`` the share of the last
        ~30 s the hands were still.
    ``ctx_idle_time``
        Seconds both tips have been idle without a break (0 while either moves).
    ``ctx_since_camera``
        Seconds since the camera last moved, or since the recording started. Camera
        movement is found *causally* on the camera arm's pose: its position low-passed
        by a causal Butterworth filter (order 2, ``camera_cutoff`` Hz, ``sosfilt``),
        differentiated backwards, and thresholded with hysteresis (moving from above
        ``camera_threshold`` m/s until below ``camera_hysteresis * camera_threshold``).
        It is not the labeller's detector, which looks ahead (zero-phase smoothing,
        onsets located back in time); it flags a movement a few samples late, as a
        live controller would.
    ``ctx_shift_since_camera``
        Image distance of the working point from where it was when the camera last
        stopped (or at the recording's start): how far the work has moved away from the
        view the surgeon last framed, the re-framing cue.

    The times are held at ``saturation`` seconds (beyond it the cue is saturated and a
    long stream does not leave the range seen in training).

    Parameters
    ----------
    time_constants : tuple of float, default=(1.0, 3.0, 10.0, 30.0, 60.0)
        Leaky-integral time constants, seconds.
    quantities : tuple of str, default=QUANTITIES
        Which of :data:`QUANTITIES` are integrated, in that order.
    working_arms : tuple of 2 str, default=("psm1", "psm2")
        The two working instruments (``psm{i}``, as
        :func:`skcam.datasets.raw_channel_names` names them).
    field_of_view : float or tuple of 2 float, default=(70.0, 55.0)
        Full opening angles of the image in degrees (horizontal, vertical), as for
        :class:`skcam.preprocessing.CameraGeometry`; one number: a circular view.
    idle_speed : float, default=0.005
        Speed (m/s) under which a tip counts as idle (real da Vinci tips are slower
        than 5 mm/s 37-48 % of the time).
    idle_smoothing : float, default=0.2
        Time constant (s) of the causal average of each tip's speed before the idle
        threshold (raw backward differences carry sensor noise).
    camera_threshold : float, default=0.005
        Camera endpoint speed (m/s) that starts a camera movement (the labeller's).
    camera_hysteresis : float in (0, 1], default=0.4
        A movement lasts until the speed falls below ``camera_hysteresis *
        camera_threshold``.
    camera_cutoff : float, default=5.0
        Cut-off (Hz) of the causal low-pass on the camera position.
    saturation : float, default=300.0
        Largest value of the time channels, seconds.
    restart : {"never", "camera"}, default="never"
        ``"camera"``: every leaky integral restarts, in steady state at that sample's
        value, where the causal detector sees a camera movement end: the integrals then
        summarise the current view only (a re-centred view starts afresh).
    terms : tuple, default=()
        Extra context terms, each adding channels after the built-in ones: an object
        with ``names`` (list of str), ``start()`` (its initial state) and
        ``update(signals, state)`` returning ``(values of shape (n, len(names)),
        new state)``. ``signals`` is a Bunch of the chunk's per-sample quantities
        (``index``: sample indices; ``fs``; ``wp_uv``: working point's image
        coordinates, ``(n, 2)``; ``offcentre``, ``edge``, ``speed``, ``idle``;
        ``camera_speed``; ``camera_moving`` and ``camera_stopped``: the causal
        detector's state and the samples at which a movement just ended;
        ``since_camera``): a term sees the same signals offline and live, so it is
        causal and identical in both whenever its update is (e.g. summaries of the
        surgeon's own earlier camera movements). The state must survive
        ``copy.deepcopy``.

    See Also
    --------
    skcam.labelling.HorizonLabeller : Its ``context`` parameter appends these channels.
    skcam.preprocessing.ContextUnion : Passes them on to a pipeline's model.
    skcam.online.StreamingPredictor : Computes them live, identically.

    Examples
    --------
    >>> from skcam.context import RecordingContext
    >>> from skcam.datasets import simulate_recordings
    >>> rec = simulate_recordings(n_experts=1, n_novices=0, duration=60.0,
    ...                           random_state=0)[0]
    >>> ctx = RecordingContext(time_constants=(1.0, 10.0))
    >>> values = ctx.transform(rec)
    >>> values.shape == (rec.n_samples, len(ctx.get_feature_names_out()))
    True
    >>> ctx.get_feature_names_out()[:3].tolist()
    ['ctx_offcentre_tau1', 'ctx_offcentre_tau10', 'ctx_edge_tau1']

    Streamed sample by sample, the same numbers:

    >>> import numpy as np
    >>> stream = ctx.stream(rec.fs, rec.n_arms)
    >>> inputs = ctx.inputs(rec)
    >>> live = np.concatenate([stream.update(inputs[k:k + 1]) for k in range(500)])
    >>> bool(np.allclose(live, values[:500], rtol=1e-12, atol=1e-12))
    True
    """

    def __init__(self, time_constants=(1.0, 3.0, 10.0, 30.0, 60.0), quantities=QUANTITIES,
                 working_arms=("psm1", "psm2"), field_of_view=(70.0, 55.0), idle_speed=0.005,
                 idle_smoothing=0.2, camera_threshold=0.005, camera_hysteresis=0.4,
                 camera_cutoff=5.0, saturation=300.0, restart="never", terms=()):
        self.time_constants = time_constants
        self.quantities = quantities
        self.working_arms = working_arms
        self.field_of_view = field_of_view
        self.idle_speed = idle_speed
        self.idle_smoothing = idle_smoothing
        self.camera_threshold = camera_threshold
        self.camera_hysteresis = camera_hysteresis
        self.camera_cutoff = camera_cutoff
        self.saturation = saturation
        self.restart = restart
        self.terms = terms

    # -- configuration -------------------------------------------------------------------
    def _settings(self):
        """The checked parameters (a ValueError naming the bad one)."""
        quantities = tuple(self.quantities) if not isinstance(self.quantities, str) else (
            self.quantities,)
        unknown = [q for q in quantities if q not in QUANTITIES]
        if not quantities or unknown or len(set(quantities)) != len(quantities):
            raise ValueError(f"quantities must be distinct names from {QUANTITIES}; got "
                             f"{self.quantities!r}.")
        arms = tuple(self.working_arms)
        if len(arms) != 2 or not all(isinstance(a, str) for a in arms) or arms[0] == arms[1]:
            raise ValueError(f"working_arms must be two different arm names (e.g. 'psm1'); "
                             f"got {self.working_arms!r}.")
        fov = self.field_of_view
        angles = (fov, fov) if isinstance(fov, Real) else tuple(fov)
        if len(angles) != 2 or not all(isinstance(a, Real) and 0 < a < 180 for a in angles):
            raise ValueError(f"field_of_view must be an angle or (horizontal, vertical) angles "
                             f"in (0, 180) degrees; got {fov!r}.")
        if self.restart not in ("never", "camera"):
            raise ValueError(f"restart must be 'never' or 'camera'; got {self.restart!r}.")
        terms = tuple(self.terms)
        for term in terms:
            if not (hasattr(term, "names") and callable(getattr(term, "start", None))
                    and callable(getattr(term, "update", None))):
                raise ValueError(f"Each context term needs names, start() and "
                                 f"update(signals, state); {type(term).__name__} has not.")
        return Bunch(
            time_constants=_positive_tuple("time_constants", self.time_constants),
            quantities=[q for q in QUANTITIES if q in quantities], arms=arms,
            scale=np.tan(np.deg2rad(np.asarray(angles, dtype=np.float64)) / 2.0),
            circular=isinstance(fov, Real),
            idle_speed=_positive("idle_speed", self.idle_speed),
            idle_smoothing=_positive("idle_smoothing", self.idle_smoothing),
            camera_threshold=_positive("camera_threshold", self.camera_threshold),
            camera_hysteresis=_positive("camera_hysteresis", self.camera_hysteresis, 1.0),
            camera_cutoff=_positive("camera_cutoff", self.camera_cutoff),
            saturation=_positive("saturation", self.saturation), restart=self.restart,
            terms=terms)

    def get_feature_names_out(self, input_features=None):
        """Names of the context channels, in output order (they depend on the parameters only).

        Parameters
        ----------
        input_features : None
            Ignored (the context is computed from a recording, not from features).

        Returns
        -------
        names : ndarray of str
        """
        s = self._settings()
        names = [f"ctx_{q}_tau{t:g}" for q in s.quantities for t in s.time_constants]
        names += ["ctx_idle_time", "ctx_since_camera", "ctx_shift_since_camera"]
        for term in s.terms:
            names += [str(n) for n in term.names]
        if len(set(names)) != len(names):
            raise ValueError(f"The context terms' names repeat a name: {names}.")
        return np.asarray(names, dtype=object)

    @property
    def n_channels(self):
        """Number of context channels."""
        return len(self.get_feature_names_out())

    def input_names(self, n_arms):
        """The layout of a context's input samples: raw channels, then the camera pose.

        Parameters
        ----------
        n_arms : int

        Returns
        -------
        names : list of str
            ``psm{i}_{x,y,z,gripper}`` per arm, then :data:`CAMERA_CHANNELS`.
        """
        return raw_channel_names(n_arms) + list(CAMERA_CHANNELS)

    def inputs(self, recording):
        """The samples a live stream gives: raw instrument channels and the camera pose.

        Only the kinematics and the camera pose are read, never the metadata.

        Parameters
        ----------
        recording : Recording

        Returns
        -------
        inputs : ndarray of shape (n_samples, 4 * n_arms + 3)
            Columns :meth:`input_names`.
        """
        if not isinstance(recording, Recording):
            raise ValueError(f"RecordingContext reads a Recording; got "
                             f"{type(recording).__name__}.")
        return np.concatenate([recording.raw_channels(), recording.camera], axis=1)

    # -- computation ---------------------------------------------------------------------
    def transform(self, recording):
        """The context at every sample of a recording (offline: the stream, in one chunk).

        Parameters
        ----------
        recording : Recording

        Returns
        -------
        context : ndarray of shape (n_samples, n_channels), float64
            Row ``k`` depends on samples ``0..k`` only.
        """
        inputs = self.inputs(recording)
        return self.stream(recording.fs, recording.n_arms).update(inputs)

    def stream(self, fs, n_arms):
        """A live context: feed samples (:meth:`ContextStream.update`), get their context.

        Parameters
        ----------
        fs : float
            Sampling rate in Hz.
        n_arms : int
            Instrument arms of the stream.

        Returns
        -------
        stream : ContextStream
        """
        return ContextStream(self, fs, n_arms)


class ContextStream:
    """The state of a :class:`RecordingContext` over one stream; made by its ``stream()``.

    Parameters
    ----------
    context : RecordingContext
    fs : float
        Sampling rate in Hz.
    n_arms : int
        Instrument arms.

    Attributes
    ----------
    n_samples_seen_ : int
        Samples received since the start or :meth:`reset`.
    n_inputs_ : int
        Columns of an input sample (``4 * n_arms + 3``).
    names_ : ndarray of str
        The output channels.

    Examples
    --------
    >>> import numpy as np
    >>> from skcam.context import RecordingContext
    >>> stream = RecordingContext(time_constants=(1.0,)).stream(50.0, n_arms=2)
    >>> sample = np.r_[0.01, 0.0, 0.1, 0.0, -0.01, 0.0, 0.1, 0.0, 0.0, 0.0, 0.0]
    >>> out = stream.update(np.tile(sample, (100, 1)))   # 2 s, nothing moves
    >>> row = dict(zip(stream.names_, out[-1]))
    >>> round(float(row["ctx_idle_time"]), 2), round(float(row["ctx_since_camera"]), 2)
    (1.98, 1.98)
    """

    def __init__(self, context, fs, n_arms):
        self._s = context._settings()
        self.names_ = context.get_feature_names_out()
        fs = _positive("fs", fs)
        if not isinstance(n_arms, (int, np.integer)) or n_arms < 1:
            raise ValueError(f"n_arms must be a positive int; got {n_arms!r}.")
        names = raw_channel_names(int(n_arms))
        index = {name: i for i, name in enumerate(names)}
        missing = [f"{a}_x" for a in self._s.arms if f"{a}_x" not in index]
        if missing:
            raise ValueError(f"The working arms {self._s.arms} are not among the stream's "
                             f"{n_arms} arms ({names[::4]}).")
        self.fs = fs
        self.n_arms = int(n_arms)
        self.n_inputs_ = 4 * self.n_arms + 3
        self._tips = np.array([[index[f"{a}_{c}"] for c in "xyz"] for a in self._s.arms])
        self._camera_sos = signal.butter(2, self._s.camera_cutoff, fs=fs, output="sos") \
            if self._s.camera_cutoff < fs / 2 else None
        if self._camera_sos is None:
            raise ValueError(f"camera_cutoff={self._s.camera_cutoff} Hz must be below the "
                             f"Nyquist frequency {fs / 2} Hz.")
        self.reset()

    def reset(self):
        """Forget the stream: the next sample is sample 0 (a new recording).

        Returns
        -------
        self : ContextStream
        """
        self._state = None
        self.n_samples_seen_ = 0
        return self

    def get_state(self):
        """A copy of the state (to restore with :meth:`set_state`)."""
        return copy.deepcopy((self._state, self.n_samples_seen_))

    def set_state(self, state):
        """Restore a state from :meth:`get_state`."""
        self._state, self.n_samples_seen_ = copy.deepcopy(state)

    def _view(self, p):
        """Normalised image coordinates of camera-frame positions ``(..., 3)``."""
        depth = np.maximum(p[..., 2], _MIN_DEPTH)
        return np.stack([p[..., 0] / (depth * self._s.scale[0]),
                         p[..., 1] / (depth * self._s.scale[1])], axis=-1)

    def _start(self, x0):
        """The steady state at the first sample: as if it had held for ever before."""
        s = self._s
        tips0 = x0[self._tips]
        uv0 = self._view(tips0.mean(axis=0))
        zi = signal.sosfilt_zi(self._camera_sos)[:, :, None] * x0[-3:]
        return {
            "prev_tips": tips0, "camera_zi": zi, "camera_prev": x0[-3:].copy(),
            "tip_zi": np.zeros((1, 2)), "moving": False, "last_moving": 0, "last_busy": 0,
            "ref_uv": uv0, "ema": None,
            "terms": [term.start() for term in s.terms],
        }

    def update(self, samples):
        """Feed the next sample(s); get their context rows.

        Parameters
        ----------
        samples : array-like of shape (n_inputs_,) or (n, n_inputs_)
            Raw instrument channels then the camera pose (x, y, z in m), as
            :meth:`RecordingContext.inputs` lays them out; finite.

        Returns
        -------
        context : ndarray of shape (n, n_channels), float64
        """
        x = np.asarray(samples, dtype=np.float64)
        if x.ndim == 1:
            x = x[np.newaxis]
        if x.ndim != 2 or x.shape[1] != self.n_inputs_:
            raise ValueError(f"Expected context input samples of {self.n_inputs_} columns "
                             f"(raw channels of {self.n_arms} arms, then camera x, y, z); got "
                             f"shape {np.shape(samples)}.")
        if not np.isfinite(x).all():
            raise ValueError("Context input samples must be finite; the state is unchanged.")
        if x.shape[0] == 0:
            return np.empty((0, len(self.names_)))
        state = self._start(x[0]) if self._state is None else copy.deepcopy(self._state)
        out = self._advance(x, state)
        self._state = state  # only after the chunk succeeded
        self.n_samples_seen_ += x.shape[0]
        return out

    def _advance(self, x, state):
        s, fs, n = self._s, self.fs, x.shape[0]
        start = self.n_samples_seen_
        index = start + np.arange(n)
        tips = x[:, self._tips]  # (n, 2, 3)
        previous = np.concatenate([state["prev_tips"][None], tips[:-1]])
        tip_speed = np.linalg.norm(tips - previous, axis=2) * fs  # (n, 2), backward
        uv = self._view(tips.mean(axis=1))
        tips_uv = self._view(tips)
        if s.circular:
            edge = 1.0 - np.hypot(tips_uv[..., 0], tips_uv[..., 1]).max(axis=1)
        else:
            edge = 1.0 - np.abs(tips_uv).max(axis=(1, 2))
        a = 1.0 - np.exp(-1.0 / (fs * s.idle_smoothing))
        smooth, state["tip_zi"] = signal.lfilter([a], [1.0, -(1.0 - a)], tip_speed, axis=0,
                                                 zi=state["tip_zi"])
        idle = smooth.max(axis=1) < s.idle_speed
        # the camera: causal low-pass, backward difference, hysteresis
        camera, state["camera_zi"] = signal.sosfilt(self._camera_sos, x[:, -3:], axis=0,
                                                    zi=state["camera_zi"])
        camera_prev = np.concatenate([state["camera_prev"][None], camera[:-1]])
        state["camera_prev"] = camera[-1].copy()
        camera_speed = np.linalg.norm(camera - camera_prev, axis=1) * fs
        event = np.where(camera_speed > s.camera_threshold, 1,
                         np.where(camera_speed < s.camera_hysteresis * s.camera_threshold,
                                  0, -1))
        last_event = _last_index(event >= 0, 0, -1)
        moving = np.where(last_event >= 0, event[np.maximum(last_event, 0)] == 1,
                          state["moving"])
        was_moving = np.concatenate([[state["moving"]], moving[:-1]])
        stopped = was_moving & ~moving
        last_moving = _last_index(moving, start, state["last_moving"])
        last_busy = _last_index(~idle, start, state["last_busy"])
        last_stop = _last_index(stopped, 0, -1)
        ref = np.where((last_stop >= 0)[:, None], uv[np.maximum(last_stop, 0)],
                       state["ref_uv"])
        state.update(prev_tips=tips[-1].copy(), moving=bool(moving[-1]),
                     last_moving=int(last_moving[-1]), last_busy=int(last_busy[-1]),
                     ref_uv=ref[-1].copy())
        since = np.minimum((index - last_moving) / fs, s.saturation)
        signals = Bunch(index=index, fs=fs, wp_uv=uv, offcentre=np.hypot(uv[:, 0], uv[:, 1]),
                        edge=edge, speed=tip_speed.mean(axis=1), idle=idle,
                        camera_speed=camera_speed, camera_moving=moving,
                        camera_stopped=stopped, since_camera=since)
        drives = np.column_stack([signals[q].astype(np.float64) for q in s.quantities])
        if state["ema"] is None:  # steady state at the first sample's value
            state["ema"] = [None] * len(s.time_constants)
            first = drives[0]
        # restart="camera": each integral restarts (steady state) where a movement ended
        restarts = np.flatnonzero(stopped) if s.restart == "camera" else np.empty(0, int)
        bounds = np.unique(np.r_[0, restarts, n])
        columns = []
        for j, tau in enumerate(s.time_constants):
            a = 1.0 - np.exp(-1.0 / (fs * tau))
            zi = state["ema"][j]
            zi = ((1.0 - a) * first)[None] if zi is None else zi
            y = np.empty_like(drives)
            for b0, b1 in zip(bounds[:-1], bounds[1:], strict=True):
                if b0 in restarts:
                    zi = ((1.0 - a) * drives[b0])[None]
                y[b0:b1], zi = signal.lfilter([a], [1.0, -(1.0 - a)], drives[b0:b1], axis=0,
                                              zi=zi)
            state["ema"][j] = zi
            columns.append(y)
        # channel order: quantity by quantity, each over the time constants
        integrals = np.stack(columns, axis=2).reshape(n, -1)
        parts = [integrals, np.minimum((index - last_busy) / fs, s.saturation)[:, None],
                 since[:, None],
                 np.hypot(uv[:, 0] - ref[:, 0], uv[:, 1] - ref[:, 1])[:, None]]
        for j, term in enumerate(s.terms):
            values, state["terms"][j] = term.update(signals, state["terms"][j])
            values = np.asarray(values, dtype=np.float64).reshape(n, len(term.names))
            parts.append(values)
        return np.concatenate(parts, axis=1)
