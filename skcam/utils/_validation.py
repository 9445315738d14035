"""Validation of sequence input shared by every skcam estimator.

skcam estimators take windows of shape ``(n_windows, n_timesteps, n_channels)``.
scikit-learn's estimator checks silently skip estimators that refuse 2-D input, so
every estimator also accepts 2-D input under one documented convention:

    a 2-D ``X`` of shape ``(n_windows, n_timesteps)`` is read as
    ``(n_windows, n_timesteps, 1)``: each row is the history of a single channel.

Note that ``validate_data(..., allow_nd=True)`` sets ``n_features_in_`` to
``X.shape[1]``, i.e. the number of *time steps*; the number of channels is stored
separately in ``n_channels_in_``.

**Layout.** skcam's windows are ``(n, time, channels)``; aeon and sktime use
``(n, channels, time)``. :func:`check_layout` (called by :func:`validate_sequences`)
refuses an array in the other layout with a message naming the axes, and
:func:`to_aeon` / :func:`from_aeon` convert.
"""

import numpy as np
from sklearn.utils.validation import validate_data

_AEON_HINT = (
    "skcam's layout is (n_windows, n_timesteps, n_channels); aeon and sktime use "
    "(n_cases, n_channels, n_timepoints): convert with skcam.utils.from_aeon(X)."
)
_ROUGH, _SMOOTH = 0.3, 0.05  # normalised roughness: white noise ~1, 50 Hz kinematics < 0.02
_PROBE = 256  # windows inspected at fit


def _roughness(X, axis):
    """Mean squared step along ``axis`` over twice the variance along it (white noise: 1)."""
    steps = np.diff(X, axis=axis)
    var = X.var(axis=axis)
    total = 2.0 * var.sum()
    return float((steps ** 2).mean(axis=axis).sum() * X.shape[axis] / (X.shape[axis] - 1)
                 / total) if total > 0 else np.nan


def check_layout(estimator, X, *, reset):
    """Refuse windows in aeon's ``(n, channels, time)`` layout instead of skcam's.

    In ``fit`` (``reset=True``) the time axis of sampled kinematics is smooth (a
    sample differs little from the previous one) while the channel axis is not (it
    lists different quantities): an array whose axis 1 is rough and whose axis 2 is
    smooth is in aeon's layout, and is refused. Afterwards (``reset=False``) an
    array whose axes 1 and 2 have the fitted channel count and window length the
    other way round is refused. Either way the message says which axis is which.

    Parameters
    ----------
    estimator : estimator instance
        Fitted (``n_features_in_`` = time steps, ``n_channels_in_``) when ``reset``
        is False.
    X : array-like
        The input, before or after validation (only its shape and, in ``fit``, its
        values are read). Anything but a 3-D numeric array passes unchecked.
    reset : bool
        True in ``fit``, False in ``transform``/``predict``.

    Raises
    ------
    ValueError
        When ``X`` is in the other layout.

    Examples
    --------
    >>> import numpy as np
    >>> from sklearn.base import BaseEstimator
    >>> from skcam.utils import check_layout
    >>> t = np.linspace(0, 2, 100)
    >>> X = np.stack([np.sin(t + k) for k in range(12)], axis=-1)[None].repeat(4, 0)
    >>> check_layout(BaseEstimator(), X, reset=True)  # (4, 100 time steps, 12 channels)
    >>> try:
    ...     check_layout(BaseEstimator(), X.transpose(0, 2, 1), reset=True)
    ... except ValueError as exc:
    ...     print(str(exc)[:48])
    X of shape (4, 12, 100) looks like aeon's layout
    """
    shape = getattr(X, "shape", None)
    if shape is None or len(shape) != 3:
        return  # lists and array-likes are checked after validate_data made them arrays
    name = type(estimator).__name__
    if not reset:
        n_time = getattr(estimator, "n_features_in_", None)
        n_chan = getattr(estimator, "n_channels_in_", None)
        if n_time is not None and n_chan is not None and n_time != n_chan and (
                shape[1:] == (n_chan, n_time)):
            raise ValueError(
                f"X of shape {shape} has the axes of the fitted windows swapped: {name} was "
                f"fitted on {n_time} time steps (axis 1) and {n_chan} channels (axis 2), X has "
                f"{shape[1]} on axis 1 and {shape[2]} on axis 2. {_AEON_HINT}"
            )
        return
    if shape[1] < 3 or shape[2] < 3:
        return
    try:
        probe = np.asarray(X[:_PROBE], dtype=np.float64)
    except (TypeError, ValueError):
        return
    if not np.all(np.isfinite(probe)):
        return
    rough_axis1, rough_axis2 = _roughness(probe, 1), _roughness(probe, 2)
    if rough_axis1 > _ROUGH and rough_axis2 < _SMOOTH:
        raise ValueError(
            f"X of shape {shape} looks like aeon's layout: its axis 2 ({shape[2]} entries) "
            f"varies smoothly like time (normalised roughness {rough_axis2:.3f}) and its axis "
            f"1 ({shape[1]} entries) like channels ({rough_axis1:.2f}), so {name} would read "
            f"{shape[2]} channels of {shape[1]} time steps. {_AEON_HINT}"
        )


def to_aeon(X):
    """skcam windows ``(n, time, channels)`` to aeon's ``(n, channels, time)``.

    Parameters
    ----------
    X : array-like of shape (n_windows, n_timesteps, n_channels) or (n_windows, n_timesteps)
        skcam windows; 2-D is one channel (skcam's convention).

    Returns
    -------
    X_aeon : ndarray of shape (n_windows, n_channels, n_timesteps)
        A contiguous copy.

    Examples
    --------
    >>> import numpy as np
    >>> from skcam.utils import from_aeon, to_aeon
    >>> X = np.zeros((5, 100, 12))
    >>> to_aeon(X).shape, from_aeon(to_aeon(X)).shape
    ((5, 12, 100), (5, 100, 12))
    """
    X = np.asarray(X)
    if X.ndim == 2:
        X = X[:, :, np.newaxis]
    if X.ndim != 3:
        raise ValueError(f"Expected skcam windows (n, time, channels); got shape {X.shape}.")
    return np.ascontiguousarray(X.transpose(0, 2, 1))


def from_aeon(X):
    """aeon's ``(n, channels, time)`` collections to skcam windows ``(n, time, channels)``.

    Parameters
    ----------
    X : array-like of shape (n_cases, n_channels, n_timepoints) or (n_cases, n_timepoints)
        aeon collection; 2-D is univariate (aeon's convention).

    Returns
    -------
    X_skcam : ndarray of shape (n_cases, n_timepoints, n_channels)
        A contiguous copy.

    Examples
    --------
    >>> import numpy as np
    >>> from skcam.utils import from_aeon
    >>> from_aeon(np.zeros((5, 12, 100))).shape  # 12 channels of 100 time points
    (5, 100, 12)
    """
    X = np.asarray(X)
    if X.ndim == 2:
        X = X[:, np.newaxis, :]
    if X.ndim != 3:
        raise ValueError(f"Expected an aeon collection (n, channels, time); got shape {X.shape}.")
    return np.ascontiguousarray(X.transpose(0, 2, 1))


def check_window_length(estimator, X, *, min_ndim=2):
    """Refuse windows of another length than ``fit`` saw, saying so in time steps.

    For skcam's windows ``(n, n_timesteps, n_channels)`` scikit-learn's
    ``n_features_in_`` counts time steps, so its "X has 10 features, but ... is
    expecting 20 features" is about the window length. This raises that message
    (scikit-learn's estimator checks match its wording) followed by what it means.

    Parameters
    ----------
    estimator : fitted estimator
        Has ``n_features_in_`` (nothing is checked when it has none).
    X : array-like
        The windows given to ``predict``/``transform``.
    min_ndim : int, default=2
        Check only input of at least this many dimensions (3: an estimator that
        also takes 2-D feature tables, where axis 1 really is features).

    Raises
    ------
    ValueError
        When ``X.shape[1]`` differs from ``n_features_in_``.

    Examples
    --------
    >>> import numpy as np
    >>> from sklearn.base import BaseEstimator
    >>> from skcam.utils import check_window_length
    >>> est = BaseEstimator()
    >>> est.n_features_in_ = 20
    >>> check_window_length(est, np.zeros((4, 20, 3)))
    >>> check_window_length(est, np.zeros((4, 10, 3)))
    Traceback (most recent call last):
    ...
    ValueError: X has 10 features, but BaseEstimator is expecting 20 features as input: ...
    """
    fitted_steps = getattr(estimator, "n_features_in_", None)
    shape = np.shape(X) if hasattr(X, "shape") or isinstance(X, (list, tuple)) else ()
    if fitted_steps is not None and len(shape) >= min_ndim and shape[1] != fitted_steps:
        # sklearn's wording first (its estimator checks match it), then what it means here
        raise ValueError(
            f"X has {shape[1]} features, but {type(estimator).__name__} is expecting "
            f"{fitted_steps} features as input: for skcam's windows these are time steps. "
            f"The window length changed: windows of {shape[1]} time steps were given, "
            f"{fitted_steps} were seen in fit (check the history duration, the Windower and "
            "the sampling rate)."
        )


def validate_sequences(estimator, X, y="no_validation", *, reset, dtype=(np.float64, np.float32),
                       min_timesteps=1, **check_params):
    """Validate ``X`` (and optionally ``y``) as a 3-D array of sequences.

    Parameters
    ----------
    estimator : estimator instance
        The estimator validating its input; ``n_features_in_`` (time steps) and
        ``n_channels_in_`` are set on it when ``reset`` is True and checked otherwise.
    X : array-like of shape (n_windows, n_timesteps, n_channels) or (n_windows, n_timesteps)
        The windows. 2-D input is read as one channel per window.
    y : array-like of shape (n_windows,), default="no_validation"
        Targets, validated together with ``X`` when given.
    reset : bool
        True in ``fit``, False in ``transform``/``predict``.
    dtype : dtype or tuple of dtypes, default=(np.float64, np.float32)
        Accepted dtypes; other input is converted to the first.
    min_timesteps : int, default=1
        Smallest number of time steps accepted.
    **check_params : dict
        Passed to :func:`sklearn.utils.validation.validate_data`.

    Returns
    -------
    X : ndarray of shape (n_windows, n_timesteps, n_channels)
        The validated windows, always 3-D.
    y : ndarray of shape (n_windows,)
        Only returned when ``y`` is given.

    Examples
    --------
    >>> import numpy as np
    >>> from sklearn.base import BaseEstimator
    >>> from skcam.utils import validate_sequences
    >>> est = BaseEstimator()
    >>> validate_sequences(est, np.zeros((4, 10)), reset=True).shape
    (4, 10, 1)
    >>> est.n_features_in_, est.n_channels_in_
    (10, 1)
    """
    check_layout(estimator, X, reset=reset)
    if not reset:
        check_window_length(estimator, X)
    out = validate_data(estimator, X, y, reset=reset, allow_nd=True, dtype=dtype,
                        ensure_all_finite=True, **check_params)
    if reset and not hasattr(X, "shape"):
        check_layout(estimator, out if isinstance(y, str) else out[0], reset=True)
    X, y_out = (out if not (isinstance(y, str) and y == "no_validation") else (out, None))
    if X.ndim == 2:
        X = X[:, :, np.newaxis]
    if X.ndim != 3:
        raise ValueError(
            f"Expected windows of shape (n_windows, n_timesteps, n_channels) or "
            f"(n_windows, n_timesteps); got an array with {X.ndim} dimensions, shape {X.shape}."
        )
    if X.shape[1] < min_timesteps:
        raise ValueError(
            f"{type(estimator).__name__} needs at least {min_timesteps} time steps per window; "
            f"got {X.shape[1]}."
        )
    if reset:
        estimator.n_channels_in_ = X.shape[2]
    elif hasattr(estimator, "n_channels_in_") and X.shape[2] != estimator.n_channels_in_:
        raise ValueError(
            f"X has {X.shape[2]} channels, but {type(estimator).__name__} was fitted with "
            f"{estimator.n_channels_in_} channels."
        )
    return X if y_out is None else (X, y_out)


def check_finite_in_dtype(X, dtype, *, what="X", first_index=0, axis_name="row"):
    """``X`` converted to ``dtype``, refusing values that are not finite *in that dtype*.

    A float64 value such as ``1e39`` is finite, but becomes ``inf`` in float32, the
    dtype torch networks run in: checking finiteness before the conversion lets it
    through, and the network then returns NaN. This checks after converting.

    Parameters
    ----------
    X : array-like
        Values (any shape; rows along the first axis).
    dtype : dtype
        The dtype the values will be used in (e.g. ``np.float32``).
    what : str, default="X"
        Name of the input in the error message.
    first_index : int, default=0
        Index of ``X[0]`` in a longer stream, for the message.
    axis_name : str, default="row"
        What a row of ``X`` is, for the message ("sample", "window", ...).

    Returns
    -------
    X : ndarray of dtype ``dtype``
        C-contiguous.

    Raises
    ------
    ValueError
        Naming the first offending row, the value and the dtype: NaN or infinite, or
        finite only in a wider dtype.

    Examples
    --------
    >>> import numpy as np
    >>> from skcam.utils import check_finite_in_dtype
    >>> check_finite_in_dtype(np.array([1.0, 2.0]), np.float32).dtype
    dtype('float32')
    >>> check_finite_in_dtype(np.array([1.0, 1e39]), np.float32)
    Traceback (most recent call last):
    ...
    ValueError: X row 1 holds 1e+39, which is not finite in float32 (the dtype it is used in).
    """
    original = np.asarray(X)
    if original.dtype.kind == "c":
        raise ValueError(f"{what} is complex; expected real values.")
    with np.errstate(over="ignore", invalid="ignore"):
        converted = np.ascontiguousarray(original, dtype=dtype)
    finite = np.isfinite(converted)
    if finite.all():
        return converted
    rows = finite.reshape(finite.shape[0], -1).all(axis=1) if finite.ndim else finite[None]
    bad = int(np.flatnonzero(~rows)[0])
    flat_bad = np.asarray(original if original.ndim else original[None])[bad].ravel()
    flat_conv = np.asarray(converted if converted.ndim else converted[None])[bad].ravel()
    value = flat_bad[~np.isfinite(flat_conv)][0]
    if np.isfinite(float(value)):
        detail = (f"{float(value):g}, which is not finite in {np.dtype(dtype).name} (the dtype "
                  "it is used in)")
    else:
        detail = "NaN or infinite values"
    raise ValueError(f"{what} {axis_name} {first_index + bad} holds {detail}.")


class SampledArray(np.ndarray):
    """A numpy array of windows whose time axis (axis 1) is sampled at ``fs`` Hz.

    This is how the sampling rate travels with the data: :class:`~skcam.labelling.
    HorizonLabeller` returns its histories as a ``SampledArray`` carrying the
    recordings' rate, and every step with an ``fs`` parameter
    (:class:`~skcam.preprocessing.KinematicFilter`, :class:`~skcam.preprocessing.
    Windower`) checks it with :func:`check_sampling_rate` in ``fit`` and
    ``transform`` and passes it on, so a 100 Hz history cannot run silently through
    50 Hz filters, nor ``KinematicFilter(fs=50)`` feed ``Windower(fs=100)``. It
    behaves as an ndarray everywhere else: slicing and arithmetic keep ``fs``,
    ``np.asarray`` (scikit-learn's validation) drops it, reductions give plain
    scalars.

    Parameters
    ----------
    array : array-like
        The windows (no copy when already an ndarray).
    fs : float
        Sampling rate of axis 1, in Hz.

    Examples
    --------
    >>> import numpy as np
    >>> from skcam.utils import SampledArray
    >>> X = SampledArray(np.zeros((4, 100, 2)), fs=50.0)
    >>> X.fs, X[:2].fs, type(np.asarray(X)).__name__, float(X.sum())
    (50.0, 50.0, 'ndarray', 0.0)
    """

    def __new__(cls, array, fs):
        obj = np.asarray(array).view(cls)
        obj.fs = float(fs)
        return obj

    def __array_finalize__(self, obj):
        self.fs = getattr(obj, "fs", None)

    def __array_wrap__(self, arr, context=None, return_scalar=False):
        if return_scalar:  # reductions: a plain scalar, not a 0-d SampledArray
            return np.asarray(arr)[()]
        return super().__array_wrap__(arr, context, return_scalar)

    def __reduce__(self):
        constructor, args, state = super().__reduce__()
        return constructor, args, (state, self.fs)

    def __setstate__(self, state):
        state, self.fs = state
        super().__setstate__(state)


def check_sampling_rate(estimator, X):
    """Refuse windows whose carried sampling rate differs from ``estimator.fs``.

    Parameters
    ----------
    estimator : estimator with an ``fs`` parameter (Hz)
        The step about to use ``X``.
    X : array-like
        The windows; only a :class:`SampledArray` carries a rate, other input is
        accepted as it is.

    Returns
    -------
    fs : float or None
        The rate ``X`` carries (None when it carries none), to pass on with the output.

    Raises
    ------
    ValueError
        When ``X`` carries another rate than ``estimator.fs``, naming both.

    Examples
    --------
    >>> import numpy as np
    >>> from skcam.preprocessing import Windower
    >>> from skcam.utils import SampledArray, check_sampling_rate
    >>> check_sampling_rate(Windower(fs=50.0), SampledArray(np.zeros((2, 100, 1)), fs=50.0))
    50.0
    >>> check_sampling_rate(Windower(fs=50.0), SampledArray(np.zeros((2, 200, 1)), fs=100.0))
    Traceback (most recent call last):
    ...
    ValueError: X is sampled at 100 Hz ... but Windower has fs=50 Hz: ...
    """
    carried = getattr(X, "fs", None) if isinstance(X, SampledArray) else None
    fs = getattr(estimator, "fs", None)
    if carried is not None and fs is not None and not np.isclose(float(fs), carried):
        raise ValueError(
            f"X is sampled at {carried:g} Hz (the rate it carries from its recordings or the "
            f"step before), but {type(estimator).__name__} has fs={float(fs):g} Hz: its "
            f"filters and durations would be wrong. Give every step fs={carried:g}, or "
            "resample the recordings."
        )
    return carried
