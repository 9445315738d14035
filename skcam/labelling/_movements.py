"""Camera-movement detection on the camera arm's endpoint trajectory."""

from numbers import Real

import numpy as np
from scipy import signal
from sklearn.utils._param_validation import Interval, validate_params


def _runs(mask):
    """Start (inclusive) and end (exclusive) indices of the True runs of a 1-D mask."""
    padded = np.concatenate([[False], mask, [False]])
    edges = np.flatnonzero(np.diff(padded.astype(np.int8)))
    return edges[0::2], edges[1::2]


@validate_params(
    {
        "camera": ["array-like"],
        "fs": [Interval(Real, 0.0, None, closed="neither")],
        "threshold": [Interval(Real, 0.0, None, closed="neither")],
        "hysteresis": [Interval(Real, 0.0, 1.0, closed="right")],
        "min_duration": [Interval(Real, 0.0, None, closed="left")],
        "merge_gap": [Interval(Real, 0.0, None, closed="left")],
        "smoothing_cutoff": [Interval(Real, 0.0, None, closed="neither"), None],
        "margin": [Interval(Real, 0.0, None, closed="left")],
    },
    prefer_skip_nested_validation=True,
)
def detect_camera_movements(camera, fs, *, threshold=0.005, hysteresis=0.4, min_duration=0.2,
                            merge_gap=0.3, smoothing_cutoff=5.0, margin=0.0):
    """Find camera movements in the camera arm's endpoint trajectory.

    The endpoint speed is thresholded with hysteresis: a movement is a run of samples
    whose speed exceeds ``hysteresis * threshold`` and that somewhere exceeds
    ``threshold`` (so the onset is found where the camera *starts* to move, not where it
    is already fast, and jitter around one threshold does not split a movement). Each
    run is then extended back and forward along the falling speed profile to the local
    speed minima, where the camera starts and stops. Runs
    closer than ``merge_gap`` seconds are merged, then runs shorter than
    ``min_duration`` seconds are discarded.

    Labelling is offline, so the position is smoothed with a zero-phase low-pass filter
    before differentiation; this only denoises the detector and never enters a window.

    Parameters
    ----------
    camera : array-like of shape (n_samples, 3)
        Camera endpoint position in metres.
    fs : float
        Sampling rate in Hz.
    threshold : float, default=0.005
        Speed (m/s) a movement must reach. 5 mm/s is well above the endpoint noise of a
        resting da Vinci camera arm and well below a deliberate camera movement.
    hysteresis : float in (0, 1], default=0.4
        The run is extended to where the speed falls below ``hysteresis * threshold``.
    min_duration : float, default=0.2
        Shortest movement kept, in seconds.
    merge_gap : float, default=0.3
        Movements separated by less than this many seconds are merged into one.
    smoothing_cutoff : float or None, default=5.0
        Cut-off (Hz) of the 2nd-order zero-phase Butterworth smoothing; None disables.
    margin : float >= 0, default=0.0
        Seconds by which each found movement is then widened on both sides (clipped to
        the recording; widened movements are not merged). A smooth start is found late
        by the part of it hidden under the endpoint noise:
        :class:`~skcam.labelling.HorizonLabeller` widens by its ``margin`` (0.2 s).

    Returns
    -------
    movements : ndarray of shape (n_movements, 2), dtype int
        ``[onset, end)`` sample indices of each movement, in time order.

    Examples
    --------
    >>> import numpy as np
    >>> from skcam.labelling import detect_camera_movements
    >>> fs = 50.0
    >>> s = np.linspace(0, 1, 50)  # a 2 cm minimum-jerk move over samples 100-149
    >>> x = np.concatenate([np.zeros(100), 0.02 * s**3 * (10 - 15 * s + 6 * s**2),
    ...                     np.full(100, 0.02)])
    >>> camera = np.stack([x, np.zeros_like(x), np.zeros_like(x)], axis=1)
    >>> detect_camera_movements(camera, fs)
    array([[ 99, 151]])
    >>> detect_camera_movements(camera, fs, margin=0.2)
    array([[ 89, 161]])
    """
    camera = np.asarray(camera, dtype=np.float64)
    if camera.ndim != 2 or camera.shape[1] != 3 or camera.shape[0] < 2:
        raise ValueError(
            f"camera must have shape (n_samples >= 2, 3) for x, y, z; got {camera.shape}."
        )
    if not np.all(np.isfinite(camera)):
        raise ValueError("camera contains NaN or infinite values.")
    if smoothing_cutoff is not None:
        if smoothing_cutoff >= fs / 2:
            raise ValueError(
                f"smoothing_cutoff={smoothing_cutoff} Hz must be below the Nyquist frequency "
                f"{fs / 2} Hz."
            )
        sos = signal.butter(2, smoothing_cutoff, fs=fs, output="sos")
        if camera.shape[0] > 3 * (2 * sos.shape[0] + 1):
            camera = signal.sosfiltfilt(sos, camera, axis=0)
    speed = np.linalg.norm(np.gradient(camera, 1.0 / fs, axis=0), axis=1)
    starts, ends = _runs(speed > hysteresis * threshold)
    keep = np.array([speed[s:e].max() >= threshold for s, e in zip(starts, ends, strict=True)],
                    dtype=bool)
    starts, ends = starts[keep], ends[keep]
    if starts.size > 1:
        gap_ok = (starts[1:] - ends[:-1]) >= merge_gap * fs
        first = np.concatenate([[True], gap_ok])
        last = np.concatenate([gap_ok, [True]])
        starts, ends = starts[first], ends[last]
    # The hysteresis threshold is crossed a little after the camera starts (a smooth
    # start is slow at first). Walk each onset back down the speed profile to the local
    # minimum, and each end forward likewise, so windows before an onset do not end
    # inside the movement's slow start.
    # Endpoint noise makes small bumps on that profile: keep walking while the speed is
    # above twice the resting noise floor (the median speed; the camera rests most of
    # the time), at least a tenth of the threshold, at most the hysteresis level.
    floor = min(max(2.0 * np.median(speed), 0.1 * threshold), hysteresis * threshold)
    for i in range(starts.size):
        while starts[i] > 0 and (speed[starts[i] - 1] < speed[starts[i]]
                                 or speed[starts[i] - 1] > floor):
            starts[i] -= 1
        while ends[i] < speed.size and (speed[ends[i]] < speed[ends[i] - 1]
                                        or speed[ends[i]] > floor):
            ends[i] += 1
    long_enough = (ends - starts) >= min_duration * fs
    starts, ends = starts[long_enough], ends[long_enough]
    pad = int(round(margin * fs))
    if pad:
        starts, ends = np.maximum(starts - pad, 0), np.minimum(ends + pad, speed.size)
    return np.stack([starts, ends], axis=1).astype(int).reshape(-1, 2)
