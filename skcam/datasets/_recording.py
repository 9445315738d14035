"""One recorded surgical task: instrument kinematics and the camera arm's trajectory."""

from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

#: Channels recorded per instrument arm, in the order used everywhere in skcam.
ARM_CHANNELS = ("x", "y", "z", "gripper")


def raw_channel_names(n_arms):
    """Names of the raw instrument channels, ``psm{i}_{x,y,z,gripper}`` per arm.

    Parameters
    ----------
    n_arms : int
        Number of instrument arms (patient-side manipulators).

    Returns
    -------
    names : list of str
        ``4 * n_arms`` names, arm by arm.

    Examples
    --------
    >>> raw_channel_names(1)
    ['psm1_x', 'psm1_y', 'psm1_z', 'psm1_gripper']
    """
    return [f"psm{i + 1}_{c}" for i in range(n_arms) for c in ARM_CHANNELS]


def _as_float_array(name, value, ndim):
    """A read-only float64 copy of ``value``: the caller's array cannot change it later."""
    raw = np.asarray(value)
    if raw.dtype.kind == "b":
        raise ValueError(f"Recording.{name} is boolean; expected positions in m or angles in "
                         "rad.")
    if raw.dtype.kind == "c" or (raw.dtype == object and any(
            isinstance(v, complex) for v in raw.ravel()[:1000])):
        raise ValueError(f"Recording.{name} is complex; expected real values (the imaginary "
                         "part would be dropped).")
    try:
        arr = np.array(raw, dtype=np.float64, copy=True)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"Recording.{name} must be numeric: {exc}") from exc
    if arr.ndim != ndim:
        raise ValueError(f"Recording.{name} must be {ndim}-D; got shape {arr.shape}.")
    if not np.all(np.isfinite(arr)):
        bad = np.argwhere(~np.isfinite(arr))[0]
        raise ValueError(
            f"Recording.{name} contains NaN or infinite values (first at index {tuple(bad)}); "
            "interpolate or drop them before building a Recording."
        )
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class Recording:
    """One recorded surgical task, validated on construction.

    Positions are in metres, in the camera frame for the instruments (as the da Vinci
    records them, so a camera movement shifts them) and in the robot base frame for the
    camera arm's endpoint.

    Parameters
    ----------
    position : array-like of shape (n_samples, n_arms, 3)
        Tool-tip x, y, z of each instrument arm (PSM), camera frame, metres.
    gripper : array-like of shape (n_samples, n_arms)
        Gripper (jaw) angle of each arm, radians.
    camera : array-like of shape (n_samples, 3)
        Camera arm (ECM) endpoint position, metres.
    fs : float, default=50.0
        Sampling rate in Hz.
    velocity : array-like of shape (n_samples, n_arms, 3), default=None
        Recorded tool-tip velocity in m/s, when the source has it. skcam's models
        differentiate position themselves (as the paper did), so this is optional.
    surgeon : str, default="unknown"
        Identifier of the surgeon; grouped splits use it.
    expertise : str, default="unknown"
        E.g. ``"expert"`` or ``"novice"``.
    task : str, default="unknown"
        Name of the surgical task.
    name : str, default=None
        Identifier of the recording; ``"{surgeon}/{task}"`` when omitted.
    metadata : dict, default={}
        Anything else worth keeping (source file, simulator parameters, ...).

    Attributes
    ----------
    n_samples : int
    n_arms : int
    duration : float
        Seconds covered, ``n_samples / fs``.

    See Also
    --------
    skcam.datasets.simulate_recordings : The built-in simulated data set.
    skcam.labelling.HorizonLabeller : Turns recordings into labelled windows.

    Notes
    -----
    The arrays are validated float64 *copies*, made read-only: changing the
    caller's arrays, or writing into ``rec.position``, cannot bypass the
    validation. Boolean or complex arrays, ``fs=True`` and a ``metadata`` that is
    not a dict are refused.

    Examples
    --------
    >>> import numpy as np
    >>> from skcam.datasets import Recording
    >>> rec = Recording(position=np.zeros((100, 3, 3)), gripper=np.zeros((100, 3)),
    ...                 camera=np.zeros((100, 3)), fs=50.0, surgeon="S1")
    >>> rec.n_samples, rec.n_arms, rec.duration, rec.name
    (100, 3, 2.0, 'S1/unknown')
    >>> rec.raw_channels().shape
    (100, 12)
    """

    position: np.ndarray
    gripper: np.ndarray
    camera: np.ndarray
    fs: float = 50.0
    velocity: np.ndarray | None = None
    surgeon: str = "unknown"
    expertise: str = "unknown"
    task: str = "unknown"
    name: str | None = None
    metadata: dict = field(default_factory=dict)

    def __post_init__(self):
        set_ = object.__setattr__  # frozen dataclass: validated copies replace the inputs
        if isinstance(self.fs, (bool, np.bool_)) or np.iscomplexobj(self.fs):
            raise ValueError(f"Recording.fs must be a real number in Hz; got {self.fs!r}.")
        try:
            fs = float(self.fs)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"Recording.fs must be a number in Hz; got {self.fs!r}.") from exc
        if not np.isfinite(fs) or fs <= 0:
            raise ValueError(f"Recording.fs must be a positive sampling rate in Hz; got {fs}.")
        set_(self, "fs", fs)
        position = _as_float_array("position", self.position, 3)
        if position.shape[2] != 3:
            raise ValueError(
                f"Recording.position must have shape (n_samples, n_arms, 3) for x, y, z; "
                f"got {position.shape}."
            )
        n, n_arms = position.shape[:2]
        if n < 2:
            raise ValueError(f"A Recording needs at least 2 samples; got {n}.")
        if n_arms < 1:
            raise ValueError("A Recording needs at least one instrument arm.")
        gripper = _as_float_array("gripper", self.gripper, 2)
        if gripper.shape != (n, n_arms):
            raise ValueError(
                f"Recording.gripper must have shape (n_samples, n_arms) = {(n, n_arms)}; "
                f"got {gripper.shape}."
            )
        camera = _as_float_array("camera", self.camera, 2)
        if camera.shape != (n, 3):
            raise ValueError(
                f"Recording.camera must have shape (n_samples, 3) = {(n, 3)}; got {camera.shape}."
            )
        if self.velocity is not None:
            velocity = _as_float_array("velocity", self.velocity, 3)
            if velocity.shape != position.shape:
                raise ValueError(
                    f"Recording.velocity must have the shape of position {position.shape}; "
                    f"got {velocity.shape}."
                )
            set_(self, "velocity", velocity)
        for attr in ("surgeon", "expertise", "task"):
            set_(self, attr, str(getattr(self, attr)))
        set_(self, "position", position)
        set_(self, "gripper", gripper)
        set_(self, "camera", camera)
        if self.name is None:
            set_(self, "name", f"{self.surgeon}/{self.task}")
        if not isinstance(self.metadata, Mapping):
            raise ValueError(f"Recording.metadata must be a dict; got "
                             f"{type(self.metadata).__name__} {self.metadata!r:.80}.")
        set_(self, "metadata", dict(self.metadata))

    @property
    def n_samples(self):
        """Number of samples."""
        return self.position.shape[0]

    @property
    def n_arms(self):
        """Number of instrument arms."""
        return self.position.shape[1]

    @property
    def duration(self):
        """Seconds covered, ``n_samples / fs``."""
        return self.n_samples / self.fs

    @property
    def channel_names(self):
        """Names of the columns of :meth:`raw_channels`."""
        return raw_channel_names(self.n_arms)

    def raw_channels(self):
        """Instrument channels as one ``(n_samples, 4 * n_arms)`` array.

        Columns are ``x, y, z, gripper`` per arm (see :data:`ARM_CHANNELS`): the raw
        input of :class:`skcam.preprocessing.KinematicFilter`.

        Returns
        -------
        channels : ndarray of shape (n_samples, 4 * n_arms)
        """
        return np.concatenate([self.position, self.gripper[:, :, None]], axis=2).reshape(
            self.n_samples, -1
        )

    def __repr__(self):
        return (
            f"Recording(name={self.name!r}, surgeon={self.surgeon!r}, "
            f"expertise={self.expertise!r}, task={self.task!r}, n_samples={self.n_samples}, "
            f"n_arms={self.n_arms}, fs={self.fs:g})"
        )
