"""`CameraMotion`: whether the camera moves now, from the camera arm's pose, causally."""

import math
from numbers import Real

import numpy as np
from scipy import signal

__all__ = ["CameraMotion"]


class CameraMotion:
    """Whether the camera is moving at each sample, from the samples so far only.

    The alarm policy raises no alarm while the camera moves (and for its
    ``movement_refractory`` after). Offline, :func:`~skcam.labelling.detect_camera_movements`
    finds the movements on the whole trajectory (zero-phase smoothing, each onset located
    by a regression on the displacement around it); a live stream knows only the past. This is its
    causal counterpart with the same settings: the endpoint is smoothed by a causal
    2nd-order Butterworth low-pass at ``smoothing_cutoff`` (its delay, ~1/(2 pi fc)
    ≈ 30 ms at 5 Hz, is the price of not alarming on the endpoint's noise), the speed
    is its backward difference, and the camera moves from the sample whose speed
    exceeds ``threshold`` until the speed falls below ``hysteresis * threshold``. So a
    movement is flagged a little later than offline and short blips that the offline
    detector drops (``min_duration``) are flagged too: it errs towards silence.

    Parameters
    ----------
    fs : float
        Sampling rate, Hz.
    threshold : float, default=0.005
        Speed (m/s) that starts a movement.
    hysteresis : float in (0, 1], default=0.4
        The movement ends below ``hysteresis * threshold``.
    smoothing_cutoff : float or None, default=5.0
        Hz; None: no smoothing.

    Examples
    --------
    >>> import numpy as np
    >>> from skcam.online import CameraMotion
    >>> x = np.concatenate([np.zeros(50), np.linspace(0, 0.02, 50), np.full(50, 0.02)])
    >>> camera = np.stack([x, 0 * x, 0 * x], axis=1)       # 2 cm in 1 s, from sample 50
    >>> motion = CameraMotion(fs=50.0)
    >>> moving = np.concatenate([motion.update(camera[:70]), motion.update(camera[70:])])
    >>> int(np.argmax(moving)), int(moving.sum())          # flagged from sample 52
    (52, 52)
    """

    def __init__(self, fs, *, threshold=0.005, hysteresis=0.4, smoothing_cutoff=5.0):
        for name, value in (("fs", fs), ("threshold", threshold)):
            if isinstance(value, bool) or not isinstance(value, Real) or not (
                    math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a positive number; got {value!r}.")
        if isinstance(hysteresis, bool) or not isinstance(hysteresis, Real) or not (
                0 < hysteresis <= 1):
            raise ValueError(f"hysteresis must be in (0, 1]; got {hysteresis!r}.")
        if smoothing_cutoff is not None and not (
                isinstance(smoothing_cutoff, Real) and 0 < smoothing_cutoff < fs / 2):
            raise ValueError(f"smoothing_cutoff must be below the Nyquist frequency {fs / 2} "
                             f"Hz; got {smoothing_cutoff!r}.")
        self.fs, self.threshold, self.hysteresis = float(fs), float(threshold), \
            float(hysteresis)
        self.smoothing_cutoff = smoothing_cutoff
        self._sos = None if smoothing_cutoff is None else signal.butter(
            2, smoothing_cutoff, fs=fs, output="sos")
        self.reset()

    def reset(self):
        """Forget the trajectory.

        Returns
        -------
        self : CameraMotion
        """
        self._zi = self._last = None
        self._moving = False
        return self

    def update(self, camera):
        """Feed the next camera endpoint samples; get whether the camera moves at each.

        Parameters
        ----------
        camera : array-like of shape (n, 3)
            Metres, finite.

        Returns
        -------
        moving : ndarray of bool of shape (n,)
        """
        camera = np.asarray(camera, dtype=np.float64).reshape(-1, 3)
        if not np.isfinite(camera).all():
            raise ValueError("camera holds NaN or infinite values.")
        out = np.zeros(camera.shape[0], dtype=bool)
        if not camera.shape[0]:
            return out
        smooth = camera
        if self._sos is not None:
            if self._zi is None:  # start at rest at the first sample
                self._zi = signal.sosfilt_zi(self._sos)[:, :, None] * camera[0]
            smooth, self._zi = signal.sosfilt(self._sos, camera, axis=0, zi=self._zi)
        previous = smooth[:1] if self._last is None else self._last[None]
        speed = np.linalg.norm(np.diff(np.concatenate([previous, smooth]), axis=0),
                               axis=1) * self.fs
        moving, low = self._moving, self.hysteresis * self.threshold
        for i, s in enumerate(speed):
            moving = s > self.threshold or (moving and s >= low)
            out[i] = moving
        self._moving, self._last = moving, smooth[-1]
        return out
