"""A simulated camera controller put onto recordings that have none (e.g. JIGSAWS)."""

from numbers import Real

import numpy as np
from sklearn.utils import check_random_state

from ._recording import Recording

# The simulator's camera: its endpoint noise, smallest viewpoint change and move profile.
from ._simulator import _CAMERA_JITTER_M, _MIN_CAMERA_SHIFT_M, _minimum_jerk

#: Scenarios of :func:`overlay_camera`.
OVERLAY_SCENARIOS = ("independent",)

_MIN_PEAK_SPEED = 0.01  # m/s: twice the default detection threshold (5 mm/s)


def _check_overlay_args(scenario, movements_per_min, refractory, move_duration):
    if not (isinstance(scenario, str) and scenario in OVERLAY_SCENARIOS):
        raise ValueError(f"scenario must be one of {OVERLAY_SCENARIOS} (camera timing "
                         f"independent of the kinematics: the negative control); got "
                         f"{scenario!r}.")
    for name, value in (("movements_per_min", movements_per_min), ("refractory", refractory)):
        if (not isinstance(value, Real) or isinstance(value, bool) or not np.isfinite(value)
                or value < 0 or (name == "movements_per_min" and value == 0)):
            raise ValueError(f"{name} must be a finite number > 0 (>= 0 for refractory); "
                             f"got {value!r}.")
    try:
        low, high = (float(v) for v in move_duration)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"move_duration must be a pair (shortest, longest) of seconds; got "
                         f"{move_duration!r}.") from exc
    if not (np.isfinite(low) and np.isfinite(high) and 0 < low <= high):
        raise ValueError(f"move_duration must satisfy 0 < shortest <= longest; got "
                         f"{move_duration!r}.")
    return low, high


def overlay_camera(recordings, scenario="independent", *, movements_per_min=3.0,
                   refractory=2.0, move_duration=(0.6, 2.5), random_state=None):
    """Put a simulated camera controller onto recordings that have none.

    Real instrument kinematics without a camera arm (JIGSAWS, :func:`skcam.io.read_jigsaws`)
    become labelled recordings: camera movements are laid over the recorded motion as
    the da Vinci would make them. While the camera moves the instruments are held
    still: samples with the instruments frozen where they were are **inserted** at each
    movement and the rest of the recording is shifted later (nothing recorded is
    dropped). Positions are read as camera-frame positions with the camera at rest where
    the recording began; after each movement they are shifted by the camera's
    displacement (the instruments stay put in the world, the view moves), also during
    the movement (a frozen tool moves across the image as the camera moves).

    Scenario ``"independent"`` (the negative control): onsets form a Poisson process of
    ``movements_per_min`` per minute (the hazard outside movements and refractory
    periods), no onset within ``refractory`` seconds after a movement ends (nor of the
    recording's start), so camera timing is **independent of the kinematics**. Each
    movement lasts ``U(move_duration)`` seconds along a minimum-jerk path; the camera's
    displacement from its starting point is redrawn at each movement from a normal
    distribution with, per axis, the standard deviation of the recording's working
    point (the midpoint of the first two arms): a shift of the size of the trial's own
    excursions. A shift is enlarged to at least 6 mm and to a peak speed of at least
    10 mm/s (twice :func:`~skcam.labelling.detect_camera_movements`' default threshold),
    so that every movement is one the default detector finds.

    Parameters
    ----------
    recordings : Recording or iterable of Recording
        Instrument kinematics; their camera trajectory (if any) is replaced.
    scenario : {"independent"}, default="independent"
        What drives camera timing (see above).
    movements_per_min : float, default=3.0
        Onset hazard outside movements and refractory periods, per minute.
    refractory : float, default=2.0
        Seconds after a movement (and after the recording's start) without an onset.
    move_duration : tuple of 2 float, default=(0.6, 2.5)
        Shortest and longest movement, seconds (uniform in between).
    random_state : int, RandomState instance or None, default=None
        Makes the overlay reproducible.

    Returns
    -------
    overlaid : list of Recording
        One per input, longer by the inserted samples, labelled
        (``metadata["labelled"]`` True). ``metadata`` keeps the input's entries and adds
        the ground truth as the simulator records it: ``true_onsets``, ``true_ends``
        and ``camera_movements`` (``[onset, end)`` sample indices,
        ``camera_movements_unit="samples"``), ``decision_intensity`` (per second, each
        sample: the hazard where an onset can fall, else 0), ``onset_probability`` (the
        probability that a movement begins at each sample), ``movement_causes``
        (``"unprompted"``), ``ceiling_exact`` (True), ``coupling`` (0.0),
        ``source_index`` (the input sample each output sample shows; frozen samples
        repeat one) and ``overlay`` (the settings). Recorded velocities are dropped
        (they would lack the camera's motion).

    See Also
    --------
    simulate_recordings : Simulated kinematics with their own camera controller.
    skcam.labelling.HorizonLabeller : Labels the overlaid recordings.

    Examples
    --------
    >>> import numpy as np
    >>> from skcam.datasets import Recording, overlay_camera
    >>> rng = np.random.RandomState(0)
    >>> t = np.arange(6000) / 50.0  # 2 minutes at 50 Hz
    >>> phase = 6 * rng.rand(1, 2, 3)
    >>> tips = 0.01 * np.sin(0.4 * t[:, None, None] + phase) + [[-0.03, 0, 0.1], [0.03, 0, 0.1]]
    >>> rec = Recording(position=tips, gripper=np.zeros((6000, 2)),
    ...                 camera=np.zeros((6000, 3)), metadata={"labelled": False})
    >>> [out] = overlay_camera(rec, random_state=0)
    >>> moves = out.metadata["camera_movements"]
    >>> bool(out.n_samples == rec.n_samples + (moves[:, 1] - moves[:, 0]).sum())
    True
    >>> out.metadata["labelled"], str(out.metadata["movement_causes"][0])
    (True, 'unprompted')
    """
    low, high = _check_overlay_args(scenario, movements_per_min, refractory, move_duration)
    if isinstance(recordings, Recording):
        recordings = [recordings]
    recordings = list(recordings)
    if not recordings:
        raise ValueError("overlay_camera needs at least one Recording; got none.")
    for i, rec in enumerate(recordings):
        if not isinstance(rec, Recording):
            raise ValueError(f"overlay_camera takes skcam.datasets.Recording objects; item {i} "
                             f"is {type(rec).__name__}.")
    rng = check_random_state(random_state)
    settings = {"scenario": scenario, "movements_per_min": float(movements_per_min),
                "refractory": float(refractory), "move_duration": (low, high)}
    return [_overlay_one(rec, rng, settings) for rec in recordings]


def _overlay_one(rec, rng, settings):
    fs, n = rec.fs, rec.n_samples
    hazard = settings["movements_per_min"] / 60.0  # per second
    n_refractory = int(round(settings["refractory"] * fs))
    low, high = settings["move_duration"]
    wp = rec.position[:, :2].mean(axis=1)
    spread = wp.std(axis=0)
    # Lay the output out: free segments of the input, separated by movements (frozen).
    source, camera, onsets, ends, eligible = [], [], [], [], []
    displacement = np.zeros(3)
    i = 0  # next input sample
    t = 0  # output samples laid
    while i < n:
        # A free segment: the refractory period, then an exponential wait (in samples).
        wait = n_refractory + int(np.floor(rng.exponential(fs / hazard)))
        n_free = min(wait, n - i)
        source.append(np.arange(i, i + n_free))
        camera.append(np.repeat(displacement[None], n_free, axis=0))
        flag = np.zeros(n_free, dtype=bool)
        flag[n_refractory:] = True  # an onset may fall at these samples
        eligible.append(flag)
        i += n_free
        t += n_free
        if i >= n:
            break
        # The movement: the instruments hold input sample i - 1 while the camera moves.
        move_s = rng.uniform(low, high)
        n_move = max(2, int(round(move_s * fs)))
        target = spread * rng.standard_normal(3)
        shift = target - displacement
        size = max(_MIN_CAMERA_SHIFT_M, _MIN_PEAK_SPEED * (n_move / fs) / 1.875)
        norm = np.linalg.norm(shift)
        if norm < size:
            shift = shift * (size / norm) if norm > 0 else np.array([size, 0.0, 0.0])
        s = _minimum_jerk(np.arange(1, n_move + 1) / n_move)
        source.append(np.full(n_move, i - 1))
        camera.append(displacement + s[:, None] * shift)
        flag = np.zeros(n_move, dtype=bool)
        flag[0] = n_free >= n_refractory  # the onset sample itself
        eligible.append(flag)
        onsets.append(t)
        t += n_move
        ends.append(t)
        displacement = displacement + shift
    source = np.concatenate(source)
    camera = np.concatenate(camera) + rng.normal(0.0, _CAMERA_JITTER_M, (source.size, 3))
    eligible = np.concatenate(eligible)
    position = rec.position[source] - camera[:, None, :]
    gripper = rec.gripper[source]
    intensity = np.where(eligible, hazard, 0.0)
    onset_probability = np.where(eligible, -np.expm1(-hazard / fs), 0.0)
    onsets = np.asarray(onsets, dtype=int)
    ends = np.asarray(ends, dtype=int)
    metadata = {**rec.metadata}
    metadata.update({
        "labelled": True,
        "source": metadata.get("source", "unknown") + " + skcam.datasets.overlay_camera",
        "true_onsets": onsets,
        "true_ends": ends,
        "camera_movements": np.stack([onsets, ends], axis=1).reshape(-1, 2),
        "camera_movements_unit": "samples",
        "decision_intensity": intensity,
        "intensity_by_mechanism": {"unprompted": intensity},
        "onset_probability": onset_probability,
        "movement_causes": np.array(["unprompted"] * onsets.size, dtype="<U10"),
        "ceiling_exact": True,
        "coupling": 0.0,
        "source_index": source,
        "overlay": dict(settings),
    })
    return Recording(position=position, gripper=gripper, camera=camera, fs=fs,
                     surgeon=rec.surgeon, expertise=rec.expertise, task=rec.task,
                     name=rec.name, metadata=metadata)

