"""Camera-movement detection on the camera arm's endpoint trajectory."""

from numbers import Real

import numpy as np
from scipy import signal
from sklearn.utils._param_validation import Interval, StrOptions, validate_params

from ..utils import true_runs

#: Powers of the displacement's first term after the onset, tried by :func:`_locate_onset`:
#: 1 a start at constant velocity (abrupt), 3 a minimum-jerk start; each model also has
#: the next power, so a constant-acceleration start (power 2) is covered by the first.
_ONSET_POWERS = (1, 3)
#: The fit runs from the rest before a movement to where it has covered this share of
#: its displacement: enough of the start's shape to extrapolate it back under the noise
#: (measured in ``benchmarks/onset_lateness.py``: 0.3 leaves more late onsets, 0.5 fits
#: a constant-acceleration start worse).
_ONSET_FIT_SHARE = 0.4
#: Longest rest before the rough onset that enters the fit, in seconds.
_ONSET_REST_S = 1.0
#: The onset taken is the earliest candidate inside the 99 % profile-likelihood interval
#: of the change point (chi-squared, 1 degree of freedom): where the data cannot tell
#: two onsets apart, the earlier one, so that a window never ends inside the movement.
_ONSET_CHI2 = 6.63


def _locate_onset(raw, start, end, rest_from, fs):
    """The first moving sample of one movement: a two-phase regression of its displacement.

    The displacement from the resting pose, projected on the movement's direction, is
    modelled as constant at rest and as ``c + a tau**p + b tau**(p + 1)`` from the onset
    on (``tau`` samples since the onset, counting the onset as 1), over up to 1 s of rest
    before the movement and its first 40 % of the way. Every candidate onset and power is
    fitted by least squares: the grid search of segmented regression (Lerman 1980,
    "Fitting segmented regression models by grid search", Applied Statistics 29:77-84);
    the onset is the earliest candidate whose residual sum of squares lies within the 99 %
    profile-likelihood interval of the best (Hinkley 1970, "Inference about the
    change-point in a sequence of random variables", Biometrika 57:1-17). A threshold on
    speed or displacement must wait until the movement rises above the endpoint noise;
    the fitted start extrapolates the rise back to where it began. ``raw`` is the
    unsmoothed position (smoothing would spread the start backwards); ``start`` is the
    speed profile's rough onset, ``rest_from`` where the rest before it began.
    """
    a = max(rest_from, start - int(round(_ONSET_REST_S * fs)))
    if start - a < 5:  # too little rest to fit: keep the speed profile's estimate
        return start
    rest = raw[a:start].mean(axis=0)
    total = raw[end - 1] - rest
    amplitude = np.linalg.norm(total)
    if amplitude <= 0:
        return start
    d = (raw[a:end] - rest) @ (total / amplitude)
    reached = np.flatnonzero(d[start - a:] > _ONSET_FIT_SHARE * amplitude)
    b = (start - a) + (int(reached[0]) + 1 if reached.size else end - start)
    y = d[:b]
    t0 = np.arange(3, b - 2)  # candidate onsets (offsets from a), 3 samples either side
    if t0.size == 0:
        return start
    t = np.arange(b, dtype=np.float64)
    tau = np.maximum(t[None, :] - t0[:, None] + 1.0, 0.0) / b  # scaled: well conditioned
    rss = np.inf
    for p in _ONSET_POWERS:
        basis = np.stack([np.ones_like(tau), tau ** p, tau ** (p + 1)], axis=2)
        gram = np.einsum("kti,ktj->kij", basis, basis)
        rhs = np.einsum("kti,t->ki", basis, y)
        coef = np.linalg.solve(gram + 1e-12 * np.eye(3), rhs[..., None])[..., 0]
        rss = np.minimum(rss, y @ y - np.einsum("ki,ki->k", coef, rhs))
    best = int(np.argmin(rss))
    sigma2 = max(rss[best], 0.0) / max(b - 4, 1)  # residual variance of the best fit
    return a + int(t0[np.flatnonzero(rss <= rss[best] + _ONSET_CHI2 * sigma2)[0]])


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
        "onset": [StrOptions({"located", "speed"})],
    },
    prefer_skip_nested_validation=True,
)
def detect_camera_movements(camera, fs, *, threshold=0.005, hysteresis=0.4, min_duration=0.2,
                            merge_gap=0.3, smoothing_cutoff=5.0, margin=0.0,
                            onset="located"):
    """Find camera movements in the camera arm's endpoint trajectory, and where each began.

    The endpoint speed is thresholded with hysteresis: a movement is a run of samples
    whose speed exceeds ``hysteresis * threshold`` and that somewhere exceeds
    ``threshold`` (jitter around one threshold does not split a movement). Each run is
    extended back and forward along the falling speed profile to the local speed minima.
    Runs closer than ``merge_gap`` seconds are merged, then runs shorter than
    ``min_duration`` seconds are discarded. The speed is computed on the position
    smoothed by a zero-phase low-pass filter (labelling is offline; this only denoises
    the detector and never enters a window).

    A threshold finds a smooth start late: the first part of a minimum-jerk start is
    slower than the endpoint noise, and the smoothing spreads an abrupt start early.
    So each onset is then **located** (``onset="located"``) on the unsmoothed position:
    a two-phase regression of the displacement (constant at rest, then a power law of
    the time since the onset, powers 1 and 3 with the next term) is fitted by grid
    search over every candidate onset (Lerman 1980, Applied Statistics 29:77-84), and
    the onset is the earliest candidate inside the 99 % profile-likelihood interval of
    the change point (Hinkley 1970, Biometrika 57:1-17): where the data cannot tell two
    onsets apart, the earlier. Each end is located the same way in reversed time (the
    latest end the data allow, one past the last displaced sample, so that a window
    after a movement does not start in its tail, where the instruments are still held).
    Measured against true onsets
    (``benchmarks/onset_lateness.py``; lateness in samples at 50 Hz, the table on the
    simulator results page), the located onset is exact on abrupt starts and within one
    sample of minimum-jerk ones, where the speed profile's minimum was up to 0.14 s
    late or early; its ends were found early for 22-30 % of movements (up to 8 samples),
    the located ones for under 0.5 % (1 sample).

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
        the recording; widened movements are not merged).
    onset : {"located", "speed"}, default="located"
        ``"located"``: each onset located by the two-phase regression above;
        ``"speed"``: the local minimum of the smoothed speed profile before the
        threshold crossing (the detector before onsets were located, kept to reproduce
        earlier figures).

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
    >>> camera += np.random.default_rng(0).normal(0, 2e-5, camera.shape)  # endpoint noise
    >>> detect_camera_movements(camera, fs)  # the first moving sample is 101
    array([[101, 150]])
    >>> detect_camera_movements(camera, fs, onset="speed")
    array([[ 99, 150]])
    """
    camera = np.asarray(camera, dtype=np.float64)
    if camera.ndim != 2 or camera.shape[1] != 3 or camera.shape[0] < 2:
        raise ValueError(
            f"camera must have shape (n_samples >= 2, 3) for x, y, z; got {camera.shape}."
        )
    if not np.all(np.isfinite(camera)):
        raise ValueError("camera contains NaN or infinite values.")
    raw = camera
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
    starts, ends = true_runs(speed > hysteresis * threshold)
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
    if onset == "located":
        n, rough = speed.size, starts.copy()
        reverse = raw[::-1]
        for i in range(starts.size):
            starts[i] = _locate_onset(raw, rough[i], ends[i], ends[i - 1] if i else 0, fs)
            # The end is a start in reversed time: where the camera comes to rest, found
            # as late as the data allow (a window after it must not start in its tail).
            # The sample at which the camera arrives still belongs to the movement (it is
            # the first at the resting pose): one past the last displaced sample.
            rest_to = rough[i + 1] if i + 1 < rough.size else n
            last = n - _locate_onset(reverse, n - ends[i], n - starts[i], n - rest_to, fs)
            ends[i] = min(last + 1, n)
    pad = int(round(margin * fs))
    if pad:
        starts, ends = np.maximum(starts - pad, 0), np.minimum(ends + pad, speed.size)
    return np.stack([starts, ends], axis=1).astype(int).reshape(-1, 2)
