"""Low-pass filtering and differentiation of instrument kinematics, window by window."""

import re
from numbers import Integral, Real

import numpy as np
from scipy import signal
from sklearn.base import BaseEstimator, TransformerMixin, _fit_context
from sklearn.utils._param_validation import Interval, StrOptions
from sklearn.utils.validation import check_is_fitted

from ..datasets import ARM_CHANNELS
from ..utils import SEQUENCE_INPUT, Fitted, SampledArray, check_sampling_rate, validate_sequences
from ._windower import _channel_names_in, _sequence_tags

FEATURES = ("position", "velocity", "gripper")
"""Feature groups :class:`KinematicFilter` can output, in output order."""

_BLOCK = 256  # windows filtered per call
_AXIS_NAME = re.compile(r"(.*)_([xyz])")


def _tagged(name, tag):
    """``psm1_x`` -> ``psm1_{tag}_x``; a name without an axis suffix gets ``_{tag}``."""
    match = _AXIS_NAME.fullmatch(name)
    if match:
        return f"{match[1]}_{tag}_{match[2]}"
    return f"{name}_{tag}"


def _default_padlen(sos):
    """The padding scipy's ``sosfiltfilt`` uses when ``padlen=None``."""
    n_taps = 2 * sos.shape[0] + 1
    n_taps -= min(int((sos[:, 2] == 0).sum()), int((sos[:, 5] == 0).sum()))
    return 3 * n_taps


def _sosfilt_causal(sos, x):
    """Filter ``x`` along axis 1 with ``sosfilt``, starting in steady state at ``x[:, 0]``.

    The initial conditions are ``sosfilt_zi`` scaled by each window's first sample,
    i.e. the signal is assumed constant before the window: a constant passes
    unchanged and no output depends on a later sample.
    """
    zi = signal.sosfilt_zi(sos)
    zi = zi.reshape((zi.shape[0], 1, 2) + (1,) * (x.ndim - 2)) * x[np.newaxis, :, :1]
    out, _ = signal.sosfilt(sos, x, axis=1, zi=zi)
    return out


def _as_fit_sets(name):
    """Check a restored attribute that ``fit`` derives from the parameters and the input
    shape alone: it must equal what ``fit`` sets on windows of that shape."""
    def check(value, state):
        try:
            params = {k: state[k] for k in KinematicFilter._get_param_names()}
            shape = (1, state["n_features_in_"], state["n_channels_in_"])
            expected = getattr(KinematicFilter(**params).fit(np.zeros(shape)), name)
        except (KeyError, TypeError, ValueError):
            return "what fit derives from the parameters (which do not fit the input shape)"
        return None if value == expected else f"{expected!r}, which fit derives from the parameters"
    return check


def _designed_by(cutoff):
    """Check that restored second-order sections are the filter the parameters design."""
    def check(sos, state):
        try:
            expected = signal.butter(state["order"], state[cutoff], fs=state["fs"],
                                     output="sos")
        except (KeyError, TypeError, ValueError):
            return f"the Butterworth filter of order, {cutoff} and fs (which are invalid)"
        if sos.shape != expected.shape or not np.allclose(sos, expected, rtol=1e-9, atol=1e-12):
            return f"the Butterworth filter that order, {cutoff} and fs design"
        return None
    return check


class KinematicFilter(TransformerMixin, BaseEstimator, auto_wrap_output_keys=None):
    """Differentiate and low-pass filter instrument kinematics, window by window.

    Every window (the history ending at one anchor) is processed on its own, along its
    time axis, so nothing computed for a window uses a sample from outside it:

    * velocity is the time derivative of position, in m/s;
    * position and velocity are low-passed with Butterworth filters designed by
      ``scipy.signal.butter(order, cutoff, fs=fs, output="sos")`` (the paper: 2nd
      order, 5 Hz for position, 8 Hz for velocity);
    * the gripper angle is passed through unfiltered.

    ``mode="zero-phase"`` differentiates with central differences (``np.gradient``)
    and filters forward and backward (``scipy.signal.sosfiltfilt``, odd padding of
    ``padlen`` samples) inside the window: no phase lag, but every output sample
    depends on the whole window. ``mode="causal"`` differentiates with backward
    differences and filters forward only (``scipy.signal.sosfilt``, initial
    conditions from ``sosfilt_zi`` scaled by the window's first sample): an output
    sample never depends on a later sample, as in an online controller. Both modes
    treat the signal as constant before the window's first sample, so the first
    causal velocity is 0. Either way the filter has a start-up transient at the
    beginning of the window; place a :class:`Windower` after this step to crop it.

    Input is ``(n_windows, n_timesteps, n_channels)``, sampled at ``fs``.
    ``channel_layout`` says what the channels are:

    * ``"psm"`` (default): 4 channels per instrument arm ``i = 1..n_arms``,
      ``psm{i}_x, psm{i}_y, psm{i}_z, psm{i}_gripper`` (positions in metres in the
      camera frame, gripper angle in rad). Output channels per arm are
      ``pos_x, pos_y, pos_z, vel_x, vel_y, vel_z, gripper``, keeping the selected
      ``features`` only (in that fixed order, whatever the order of ``features``).
    * ``"position"``: every channel is one position coordinate, with no gripper. The
      output is the filtered positions of all channels, then their velocities.

    2-D convention: a 2-D ``X`` of shape ``(n_windows, n_timesteps)`` is read as one
    channel (see :func:`skcam.utils.validate_sequences`). One channel cannot be the
    ``"psm"`` layout, so 2-D input needs ``channel_layout="position"``, which gives
    ``(n_windows, n_timesteps, 2)``: position and velocity of that coordinate. The
    output is always 3-D. As for every skcam estimator, ``n_features_in_`` counts time
    steps, so ``transform`` expects windows of the length seen in ``fit``.

    The transform is stateless (each window is filtered on its own), but ``fit``
    checks the layout and window length and designs the filters.

    Parameters
    ----------
    fs : float, default=50.0
        Sampling rate in Hz.
    features : tuple or list of str, default=("position", "velocity", "gripper")
        Non-empty subset of ``"position"``, ``"velocity"`` and ``"gripper"`` to output,
        each at most once; this is the paper's feature ablation as a grid parameter.
        ``"gripper"`` needs ``channel_layout="psm"``.
    mode : {"zero-phase", "causal"}, default="zero-phase"
        Zero-phase (``sosfiltfilt``) or causal (``sosfilt``) filtering inside each
        window, see above.
    position_cutoff : float, default=5.0
        Cut-off frequency of the position low-pass, in Hz, below ``fs / 2``.
    velocity_cutoff : float, default=8.0
        Cut-off frequency of the velocity low-pass, in Hz, below ``fs / 2``.
    order : int, default=2
        Order of both Butterworth filters. ``sosfiltfilt`` applies it twice, so the
        zero-phase magnitude response is ``1 / (1 + (f / cutoff) ** (2 * order))``.
    padlen : int or None, default=None
        Samples of odd extension ``sosfiltfilt`` adds at both ends of each window in
        zero-phase mode; ``None`` is scipy's default ``3 * (2 * n_sections + 1)``
        (9 for ``order=2``). Windows need more than ``padlen`` samples. Ignored in
        causal mode.
    channel_layout : {"psm", "position"}, default="psm"
        Meaning of the input channels, see above.
    derivative : {"auto", "central", "backward"}, default="auto"
        Differences giving velocity: ``"auto"`` is central in zero-phase mode and
        backward in causal mode (as described above). ``"central"`` uses the next
        sample (one sample of look-ahead, also in causal mode); ``"backward"`` never
        does. The study's leak experiment crosses it with the filtering.

    Attributes
    ----------
    n_features_in_ : int
        Number of time steps of the windows seen in ``fit``.
    n_channels_in_ : int
        Number of input channels.
    n_arms_ : int or None
        Number of instrument arms (``n_channels_in_ // 4``) for the ``"psm"`` layout,
        None for ``"position"``.
    features_ : tuple of str
        The feature groups of ``features``, checked, in output order.
    n_channels_out_ : int
        Number of output channels.
    position_sos_ : ndarray of shape (n_sections, 6)
        Second-order sections of the position low-pass.
    velocity_sos_ : ndarray of shape (n_sections, 6)
        Second-order sections of the velocity low-pass.
    padlen_ : int
        Padding used by ``sosfiltfilt`` (0 in causal mode).
    feature_names_in_ : ndarray of shape (n_features_in_,)
        Column names, only when ``fit`` was given a DataFrame (2-D convention: they
        name time steps).

    See Also
    --------
    Windower : Keep the last seconds of each window, after filtering.
    ZScore : Standardise each channel over windows and time steps.

    Examples
    --------
    >>> import numpy as np
    >>> from skcam.preprocessing import KinematicFilter
    >>> rng = np.random.default_rng(0)
    >>> X = rng.normal(scale=1e-3, size=(8, 200, 12)).cumsum(axis=1)  # 3 arms
    >>> kf = KinematicFilter(fs=50.0).fit(X)
    >>> kf.n_arms_, kf.transform(X).shape
    (3, (8, 200, 21))
    >>> kf.get_feature_names_out()[:7].tolist()
    ['psm1_pos_x', 'psm1_pos_y', 'psm1_pos_z', 'psm1_vel_x', 'psm1_vel_y', 'psm1_vel_z',
     'psm1_gripper']
    >>> KinematicFilter(features=("velocity",), mode="causal").fit_transform(X).shape
    (8, 200, 9)
    """

    _parameter_constraints = {
        "fs": [Interval(Real, 0, None, closed="neither")],
        "features": [list, tuple],
        "mode": [StrOptions({"zero-phase", "causal"})],
        "position_cutoff": [Interval(Real, 0, None, closed="neither")],
        "velocity_cutoff": [Interval(Real, 0, None, closed="neither")],
        "order": [Interval(Integral, 1, None, closed="left")],
        "padlen": [Interval(Integral, 0, None, closed="left"), None],
        "channel_layout": [StrOptions({"psm", "position"})],
        "derivative": [StrOptions({"auto", "central", "backward"})],
    }

    _fitted_attributes = {
        **SEQUENCE_INPUT,
        "features_": Fitted("strings", choices=FEATURES, check=_as_fit_sets("features_")),
        "n_arms_": Fitted("int", minimum=1, none=True, check=_as_fit_sets("n_arms_")),
        "n_channels_out_": Fitted("int", minimum=1, check=_as_fit_sets("n_channels_out_")),
        "position_sos_": Fitted("array", dtype="float64", shape=(None, 6),
                                check=_designed_by("position_cutoff")),
        "velocity_sos_": Fitted("array", dtype="float64", shape=(None, 6),
                                check=_designed_by("velocity_cutoff")),
        "padlen_": Fitted("int", minimum=0, check=_as_fit_sets("padlen_")),
    }

    def __init__(self, fs=50.0, features=FEATURES, mode="zero-phase", position_cutoff=5.0,
                 velocity_cutoff=8.0, order=2, padlen=None, channel_layout="psm",
                 derivative="auto"):
        self.fs = fs
        self.features = features
        self.mode = mode
        self.position_cutoff = position_cutoff
        self.velocity_cutoff = velocity_cutoff
        self.order = order
        self.padlen = padlen
        self.channel_layout = channel_layout
        self.derivative = derivative

    def __sklearn_tags__(self):
        return _sequence_tags(super().__sklearn_tags__())

    def _selected_features(self):
        features = list(self.features)
        if not features:
            raise ValueError(f"features is empty; select at least one of {FEATURES}.")
        unknown = [name for name in features if name not in FEATURES]
        if unknown:
            raise ValueError(f"Unknown features {unknown}; choose from {FEATURES}.")
        duplicated = sorted({name for name in features if features.count(name) > 1})
        if duplicated:
            raise ValueError(f"features lists {duplicated} more than once: {self.features}.")
        if self.channel_layout == "position" and "gripper" in features:
            raise ValueError(
                "features includes 'gripper', but channel_layout='position' has no gripper "
                "channel; select 'position' and/or 'velocity', or use channel_layout='psm'."
            )
        return [name for name in FEATURES if name in features]

    def _design(self, cutoff, name):
        nyquist = self.fs / 2
        if cutoff >= nyquist:
            raise ValueError(
                f"{name}={cutoff} Hz must be below the Nyquist frequency fs/2 = {nyquist} Hz "
                f"(fs={self.fs} Hz)."
            )
        return signal.butter(self.order, cutoff, fs=self.fs, output="sos")

    @_fit_context(prefer_skip_nested_validation=True)
    def fit(self, X, y=None):
        """Check the channel layout and window length, and design the filters.

        Parameters
        ----------
        X : array-like of shape (n_windows, n_timesteps, n_channels) or \
                (n_windows, n_timesteps)
            The windows.
        y : None
            Ignored.

        Returns
        -------
        self : KinematicFilter
            The fitted transformer.
        """
        features = self._selected_features()
        position_sos = self._design(self.position_cutoff, "position_cutoff")
        velocity_sos = self._design(self.velocity_cutoff, "velocity_cutoff")
        check_sampling_rate(self, X)
        X = validate_sequences(self, X, reset=True)
        n_windows, n_timesteps, n_channels = X.shape

        if self.channel_layout == "psm":
            if n_channels % len(ARM_CHANNELS):
                raise ValueError(
                    "channel_layout='psm' expects 4 channels per instrument arm "
                    "(psm{i}_x, psm{i}_y, psm{i}_z, psm{i}_gripper), i.e. a multiple of 4; "
                    f"got {n_channels} channels. Use channel_layout='position' when every "
                    "channel is a position coordinate."
                )
            n_arms = n_channels // len(ARM_CHANNELS)
            per_arm = 3 * (("position" in features) + ("velocity" in features))
            n_channels_out = n_arms * (per_arm + ("gripper" in features))
        else:
            n_arms = None
            n_channels_out = n_channels * len(features)

        filtered = "position" in features or "velocity" in features
        padlen = 0
        if filtered and self.mode == "zero-phase":
            padlen = max(_default_padlen(position_sos), _default_padlen(velocity_sos))
            padlen = padlen if self.padlen is None else self.padlen
            if n_timesteps <= padlen:
                raise ValueError(
                    f"mode='zero-phase' pads each window by padlen={padlen} samples for "
                    f"sosfiltfilt, so windows need at least {padlen + 1} time steps; got "
                    f"{n_timesteps}. Use longer windows, a smaller padlen, or mode='causal'."
                )
        if "velocity" in features and n_timesteps < 2:
            raise ValueError(
                "Differentiating position into velocity needs at least 2 time steps per "
                f"window; got {n_timesteps}."
            )

        self.features_ = tuple(features)
        self.n_arms_ = n_arms
        self.n_channels_out_ = n_channels_out
        self.position_sos_ = position_sos
        self.velocity_sos_ = velocity_sos
        self.padlen_ = padlen
        return self

    def _lowpass(self, sos, x):
        # scipy's filters need writable coefficients; a fitted filter loaded with
        # joblib's mmap_mode has read-only attributes.
        sos = np.array(sos, dtype=np.float64)
        if self.mode == "causal":
            return _sosfilt_causal(sos, x)
        return signal.sosfiltfilt(sos, x, axis=1, padlen=self.padlen_)

    def _derivative(self, position):
        backward = self.derivative == "backward" or (
            self.derivative == "auto" and self.mode == "causal")
        if backward:
            return np.diff(position, axis=1, prepend=position[:, :1]) * self.fs
        return np.gradient(position, 1.0 / self.fs, axis=1)

    def transform(self, X):
        """Filter (and differentiate) each window.

        Parameters
        ----------
        X : array-like of shape (n_windows, n_timesteps, n_channels) or \
                (n_windows, n_timesteps)
            The windows, as long as those seen in ``fit``.

        Returns
        -------
        X_out : SampledArray of shape (n_windows, n_timesteps, n_channels_out_)
            The selected features, in the input's dtype, ordered as
            :meth:`get_feature_names_out`; an ndarray carrying ``fs``
            (:class:`skcam.utils.SampledArray`), checked by the next step.
        """
        check_is_fitted(self)
        check_sampling_rate(self, X)
        X = validate_sequences(self, X, reset=False)
        features = self.features_
        # Blocks of windows keep the float64 temporaries cache-sized: on the default data
        # set with 4 s histories this is ~4.7x faster than one call over every window
        # (benchmarks/bench_preprocessing.py) and bounds the extra memory.
        parts = [self._transform_block(X[i:i + _BLOCK], features)
                 for i in range(0, X.shape[0], _BLOCK)]
        out = parts[0] if len(parts) == 1 else np.concatenate(parts)
        out = out.astype(X.dtype, copy=False)
        return SampledArray(out, self.fs)  # its rate travels on to the next step

    def _transform_block(self, X, features):
        n_windows, n_timesteps, _ = X.shape
        values = X.astype(np.float64, copy=False)
        if self.channel_layout == "psm":
            arms = values.reshape(n_windows, n_timesteps, self.n_arms_, len(ARM_CHANNELS))
            position, gripper = arms[..., :3], arms[..., 3:]
        else:
            position, gripper = values[:, :, np.newaxis, :], None

        blocks = []
        if "position" in features:
            blocks.append(self._lowpass(self.position_sos_, position))
        if "velocity" in features:
            blocks.append(self._lowpass(self.velocity_sos_, self._derivative(position)))
        if "gripper" in features:
            blocks.append(gripper)
        return np.concatenate(blocks, axis=-1).reshape(n_windows, n_timesteps, -1)

    def get_feature_names_out(self, input_features=None):
        """Get the output channel names.

        Parameters
        ----------
        input_features : array-like of str or None, default=None
            Names of the input channels (the last axis). ``None`` gives
            ``psm{i}_x, psm{i}_y, psm{i}_z, psm{i}_gripper`` for the ``"psm"`` layout
            and ``x0, x1, ...`` for ``"position"``.

        Returns
        -------
        feature_names_out : ndarray of str objects
            One name per output channel: a position channel ``psm1_x`` gives
            ``psm1_pos_x`` and ``psm1_vel_x`` (a name without an ``_x``/``_y``/``_z``
            suffix gets ``_pos``/``_vel`` appended), a gripper channel keeps its name.
        """
        check_is_fitted(self)
        if input_features is None and self.channel_layout == "psm":
            input_features = [f"psm{arm + 1}_{channel}" for arm in range(self.n_arms_)
                              for channel in ARM_CHANNELS]
        names = _channel_names_in(self, input_features)
        features = self.features_
        if self.channel_layout == "psm":
            groups = [(names[4 * arm:4 * arm + 3], names[4 * arm + 3])
                      for arm in range(self.n_arms_)]
        else:
            groups = [(names, None)]
        out = []
        for position, gripper in groups:
            if "position" in features:
                out.extend(_tagged(name, "pos") for name in position)
            if "velocity" in features:
                out.extend(_tagged(name, "vel") for name in position)
            if "gripper" in features:
                out.append(gripper)
        return np.asarray(out, dtype=object)
