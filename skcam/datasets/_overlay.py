"""A simulated camera controller put onto recordings that have none (e.g. JIGSAWS)."""

from numbers import Real

import numpy as np
from sklearn.utils import check_random_state

from ._mechanisms import default_scenario
from ._recording import Recording

# The simulator's camera (endpoint noise, smallest viewpoint change, move profile) and
# its v3 controller (surgeon traits, population base rates, the schedule, the truth).
from ._simulator import (
    _CAMERA_JITTER_M,
    _MIN_CAMERA_SHIFT_M,
    TASKS,
    _assemble_v3,
    _camera_schedule,
    _hidden_subtasks,
    _minimum_jerk,
    _Scene,
    _v3_mechanisms,
    _v3_rates,
    _v3_surgeon,
)
from ._traits import draw_surgeon_traits

#: Scenarios of :func:`overlay_camera`.
OVERLAY_SCENARIOS = ("independent", "mechanisms")

#: Expertise levels whose surgeon traits and base rates simulator v3 has.
_LEVELS = ("expert", "novice")

_MIN_PEAK_SPEED = 0.01  # m/s: twice the default detection threshold (5 mm/s)


def _check_overlay_args(scenario, movements_per_min, refractory, move_duration):
    if not (isinstance(scenario, str) and scenario in OVERLAY_SCENARIOS):
        raise ValueError(f"scenario must be one of {OVERLAY_SCENARIOS} ('independent': camera "
                         "timing independent of the kinematics, the negative control; "
                         "'mechanisms': simulator v3's controller on the kinematics); got "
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


def overlay_camera(recordings, scenario="independent", *, movements_per_min=None,
                   refractory=None, move_duration=None, coupling=None, task=None,
                   trait_spread=None, random_state=None):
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

    Scenario ``"mechanisms"``: simulator v3's camera controller
    (``simulate_recordings(version=3)``) driven by the recorded motion. Each surgeon
    (``Recording.surgeon``) gets traits drawn once from its level's population
    (:func:`draw_surgeon_traits`, ``trait_spread`` as in the simulator) and kept across
    its recordings; the default mechanisms (re-centring, the view's edge, re-framing at
    a sub-task start, unprompted) decide from the tools and the working point in the
    camera's view at the population base rates of (level, ``task``), with ``coupling``
    as the simulator's; the camera re-centres on the working point after the surgeon's
    reaction delay. The recordings' sub-task starts are unknown, so re-framing follows a
    hidden sub-task clock at the task's cadence. Positions are read with their z axis
    along the camera's view (as the simulator's and the da Vinci's camera-frame
    kinematics), the camera starting 8-12 cm above the first working point. The base
    rates were calibrated on simulated motion, so the counts on real motion follow from
    how often it triggers the mechanisms: they are not calibrated to the paper's. The
    ground truth and both ceilings (the oracle's and the population's) are recorded as
    simulator v3 records them.

    Parameters
    ----------
    recordings : Recording or iterable of Recording
        Instrument kinematics; their camera trajectory (if any) is replaced.
    scenario : {"independent", "mechanisms"}, default="independent"
        What drives camera timing (see above).
    movements_per_min : float, default=None
        ``"independent"``: onset hazard outside movements and refractory periods, per
        minute (None: 3.0).
    refractory : float, default=None
        ``"independent"``: seconds after a movement (and after the recording's start)
        without an onset (None: 2.0).
    move_duration : tuple of 2 float, default=None
        ``"independent"``: shortest and longest movement, seconds, uniform in between
        (None: (0.6, 2.5)).
    coupling : float in [0, 1], default=None
        ``"mechanisms"``: how much camera timing depends on the kinematics, as
        :func:`simulate_recordings`' (None: 1.0; 0: the negative control).
    task : {"uterine_horn_dissection", "simulated_cuff_closure"}, default=None
        ``"mechanisms"``: the paper's task whose base rates and sub-task cadence the
        controller uses (None: each recording's own task, which must be one of them).
    trait_spread : float >= 0, default=None
        ``"mechanisms"``: scales the trait distributions' spread, as
        ``simulate_recordings(trait_spread=...)`` (None: 1.0).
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
        (they would lack the camera's motion). ``"mechanisms"``: the ground truth
        simulator v3 records instead (the surgeon's intensity per mechanism, reaction
        delays, traits, the population's onset probability and survival; see
        :func:`simulate_recordings`), with ``source_index`` and ``overlay``.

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
    given = {"movements_per_min": movements_per_min, "refractory": refractory,
             "move_duration": move_duration, "coupling": coupling, "task": task,
             "trait_spread": trait_spread}
    own = {"independent": ("movements_per_min", "refractory", "move_duration"),
           "mechanisms": ("coupling", "task", "trait_spread")}.get(
               scenario if isinstance(scenario, str) else None, ())
    other = [k for k, v in given.items() if v is not None and k not in own]
    if scenario in OVERLAY_SCENARIOS and other:
        raise ValueError(f"{other} are not settings of scenario {scenario!r} (its settings: "
                         f"{list(own)}).")
    movements_per_min = 3.0 if movements_per_min is None else movements_per_min
    refractory = 2.0 if refractory is None else refractory
    move_duration = (0.6, 2.5) if move_duration is None else move_duration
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
    if scenario == "mechanisms":
        return _overlay_mechanisms(recordings, rng, coupling, task, trait_spread)
    settings = {"scenario": scenario, "movements_per_min": float(movements_per_min),
                "refractory": float(refractory), "move_duration": (low, high)}
    return [_overlay_one(rec, rng, settings) for rec in recordings]


def _check_mechanism_args(recordings, coupling, task, spread):
    coupling = 1.0 if coupling is None else coupling
    spread = 1.0 if spread is None else spread
    for name, value, top in (("coupling", coupling, 1.0), ("trait_spread", spread, np.inf)):
        if (not isinstance(value, Real) or isinstance(value, bool) or not np.isfinite(value)
                or not 0 <= value <= top):
            raise ValueError(f"{name} must be a finite number in [0, {top:g}]; got {value!r}.")
    if task is not None and task not in TASKS:
        raise ValueError(f"task must be one of the paper's tasks {TASKS} (their population "
                         f"base rates drive the controller) or None; got {task!r}.")
    levels = {}
    for rec in recordings:
        if rec.expertise not in _LEVELS:
            raise ValueError(f"scenario 'mechanisms' draws surgeon traits per level {_LEVELS}; "
                             f"recording {rec.name!r} has expertise {rec.expertise!r} "
                             "(relabel it, e.g. an intermediate surgeon as one of them).")
        if levels.setdefault(rec.surgeon, rec.expertise) != rec.expertise:
            raise ValueError(f"surgeon {rec.surgeon!r} has recordings of two levels "
                             f"({levels[rec.surgeon]!r}, {rec.expertise!r}): a surgeon's traits "
                             "are drawn once, from one level.")
        if task is None and rec.task not in TASKS:
            raise ValueError(f"recording {rec.name!r} is of task {rec.task!r}, which has no "
                             f"population base rates; pass task= (one of {TASKS}).")
        if rec.n_arms < 2:
            raise ValueError(f"recording {rec.name!r} has {rec.n_arms} arm; the controller "
                             "follows the working point of the first two.")
    return float(coupling), float(spread)


def _overlay_mechanisms(recordings, rng, coupling, task, spread):
    """Scenario "mechanisms": simulator v3's controller on each recording's motion."""
    coupling, spread = _check_mechanism_args(recordings, coupling, task, spread)
    decision, mechanisms = _v3_mechanisms(default_scenario())
    traits_of, out = {}, []
    for rec in recordings:
        if rec.surgeon not in traits_of:  # drawn once per surgeon, kept across recordings
            traits_of[rec.surgeon] = draw_surgeon_traits(rng, rec.expertise, mechanisms,
                                                         spread)
        traits = traits_of[rec.surgeon]
        work = rec.task if task is None else task
        seed = int(rng.randint(np.iinfo(np.int32).max - 3))
        fs, world = rec.fs, rec.position
        working_point = world[:, :2].mean(axis=1)
        since = _hidden_subtasks(np.random.RandomState(seed), rec.n_samples, fs, work)
        scene = _Scene(world, working_point, since, decision, traits["parameters"], fs)
        surgeon = _v3_surgeon(traits, rec.surgeon, coupling)
        rates = _v3_rates(decision, traits, coupling, rec.expertise, work)
        schedule = _camera_schedule(np.random.RandomState(seed + 1), scene, fs, None, rates,
                                    surgeon, "smooth", {})
        sim = _assemble_v3(seed, (world, rec.gripper, working_point, since), schedule, rates,
                           surgeon, traits, work, decision, mechanisms, coupling, fs, spread,
                           {}, "smooth")
        # Back to the recording's frame with the camera at rest where it began.
        start = schedule["camera"][0]
        metadata = {**rec.metadata, **sim.metadata}
        metadata.update({
            "labelled": True,
            "source": rec.metadata.get("source", "unknown") + " + skcam.datasets.overlay_camera",
            "camera_movements_unit": "samples",
            "source_index": np.rint(schedule["tau"]).astype(int),
            "overlay": {"scenario": "mechanisms", "coupling": coupling, "task": work,
                        "trait_spread": spread},
        })
        out.append(Recording(position=sim.position + start, gripper=sim.gripper,
                             camera=sim.camera - start, fs=fs, surgeon=rec.surgeon,
                             expertise=rec.expertise, task=rec.task, name=rec.name,
                             metadata=metadata))
    return out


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

