"""Validation of sequence input shared by every skcam estimator.

skcam estimators take windows of shape ``(n_windows, n_timesteps, n_channels)``.
scikit-learn's estimator checks silently skip estimators that refuse 2-D input, so
every estimator also accepts 2-D input under one documented convention:

    a 2-D ``X`` of shape ``(n_windows, n_timesteps)`` is read as
    ``(n_windows, n_timesteps, 1)``: each row is the history of a single channel.

Note that ``validate_data(..., allow_nd=True)`` sets ``n_features_in_`` to
``X.shape[1]``, i.e. the number of *time steps*; the number of channels is stored
separately in ``n_channels_in_``.
"""

import numpy as np
from sklearn.utils.validation import validate_data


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
    fitted_steps = getattr(estimator, "n_features_in_", None)
    shape = np.shape(X) if hasattr(X, "shape") or isinstance(X, (list, tuple)) else ()
    if not reset and fitted_steps is not None and len(shape) >= 2 and shape[1] != fitted_steps:
        # sklearn's wording first (its estimator checks match it), then what it means here
        raise ValueError(
            f"X has {shape[1]} features, but {type(estimator).__name__} is expecting "
            f"{fitted_steps} features as input: for skcam's windows these are time steps. "
            f"The window length changed: windows of {shape[1]} time steps were given, "
            f"{fitted_steps} were seen in fit (check the history duration, the Windower and "
            "the sampling rate)."
        )
    out = validate_data(estimator, X, y, reset=reset, allow_nd=True, dtype=dtype,
                        ensure_all_finite=True, **check_params)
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
