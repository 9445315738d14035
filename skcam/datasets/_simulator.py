"""The built-in simulated data set: da Vinci-like training recordings with camera movements.

No camera-timing data set can be downloaded (the paper's data are proprietary), so skcam
ships a simulator whose every parameter is grounded in a published figure. See
:func:`simulate_recordings` for the figures, and ``_mechanisms.py`` for the named
mechanisms that make the simulated surgeon move the camera.
"""

from numbers import Integral, Real

import numpy as np
from scipy import signal
from sklearn.utils import check_random_state
from sklearn.utils._param_validation import Interval, StrOptions, validate_params

from ..metrics import population_survival
from . import _population
from ._mechanisms import MECHANISMS, CameraMechanism, Unprompted, check_scenario
from ._recording import Recording
from ._traits import draw_surgeon_traits

#: The paper's two tasks.
TASKS = ("uterine_horn_dissection", "simulated_cuff_closure")
#: Camera movements per ~10-minute recording, by (expertise, task): the paper's Discussion
#: ("experts made on average 35 and 57 camera movements in the Uterine Horn Dissection and
#: Simulated Cuff Closure tasks, novices 10 and 24").
MOVEMENTS_PER_10_MIN = {
    ("expert", TASKS[0]): 35,
    ("expert", TASKS[1]): 57,
    ("novice", TASKS[0]): 10,
    ("novice", TASKS[1]): 24,
}

# Per-axis RMS tool-tip velocity during active bouts (m/s). Calibrated (with the bout
# lengths below) so that the speed of the two working tool tips has a median of ~7 mm/s,
# a 95th percentile of ~35 mm/s and ~40 % idle time (DESIGN.md section 3). The 1.42
# expert/novice ratio here becomes 1.14 in v3's median speeds (idle time dilutes it);
# the public JIGSAWS copy measures 1.07 pooled, 0.98-1.43 per task
# (benchmarks/results/jigsaws_grounding.csv), so it is kept.
_ACTIVE_AXIS_RMS = {"expert": 0.0145, "novice": 0.0102}
_IDLE_AXIS_RMS = 0.0008  # hand tremor / servo noise while "idle" (< 5 mm/s)
_MEAN_ACTIVE_BOUT_S = 2.2  # active / idle bout means, exponential
_MEAN_IDLE_BOUT_S = 1.0
_MOTION_CUTOFF_HZ = 1.5  # velocity band: > 95 % of the speed power below 3 Hz
_SITE_MEAN_DWELL_S = 40.0  # a new sub-task site about every 40 s
_SITE_BOX_M = 0.02  # sub-task sites within +-2 cm: per-trial workspace ~4-6 cm per axis
_POSITION_RETURN_RATE = 1.0  # 1/s, pull of each tool tip back towards its working site
_GRIPPER_CYCLES_PER_MIN = 5.0  # JIGSAWS: ~5 open-close cycles a minute
_CAMERA_JITTER_M = 2e-5  # 0.02 mm endpoint noise of a resting camera arm
_MIN_CAMERA_SHIFT_M = 0.006
_CALIBRATION_PASSES = 4  # passes that calibrate the mechanisms' rates (see _simulate_one)
_RELAX = 1.5

# -- simulator v3's own constants (v2's above stay as they are) -------------------------
#: v3's instrument motion: shorter bouts (1.2 s active / 0.55 s idle, v2: 2.2 / 1.0), a
#: wider velocity band (2 Hz, v2: 1.5), an envelope that follows the bouts faster (3 Hz,
#: v2: 1.5), a slightly narrower per-bout amplitude spread (lognormal sigma 0.6, v2:
#: 0.65) and a weaker pull of each tip back to its working site (0.6 /s, v2: 1.0; with
#: shorter bouts the tips would otherwise stay within 3.8 cm per axis), at v2's per-axis
#: speeds: the speed's half-power frequency rises from v2's ~0.20 Hz to about the
#: ~0.32 Hz of real JIGSAWS suturing (slow bout-to-bout changes of the envelope were what
#: kept v2's speed power low), with the median and 95th-percentile speed, the idle share,
#: the power below 3 Hz, the workspace span and the tip distance held at the published
#: figures. Chosen from a small grid (bout lengths, band, envelope, pull, speed scale) on
#: those kinematic figures alone, never on a model's score;
#: ``benchmarks/simulator_grounding.py --version 3`` measures them.
_MOTION_V3 = {
    "active_axis_rms": _ACTIVE_AXIS_RMS,
    "idle_axis_rms": _IDLE_AXIS_RMS, "active_bout_s": 1.2, "idle_bout_s": 0.55,
    "cutoff_hz": 2.0, "bout_amplitude_sigma": 0.6, "envelope_hz": 3.0, "return_rate": 0.6,
}
#: v3's work per task: a task changes the work, not the surgeon. Uterine horn dissection
#: works along the horn, a new working site about every 40 s (v2's cadence); simulated
#: cuff closure is a sequence of stitches round the cuff, a new stitch site about every
#: 25 s — 40 / 25 = 1.6, about the ratio of the paper's counts (57 / 35, 24 / 10): the
#: assumption that the task's structure, not the surgeon, makes closure's extra camera
#: movements. Sites ~12 mm apart per horizontal axis in both (v2's). The paper gives no
#: sub-task timing; these keep the per-trial workspace at JIGSAWS's 4-6 cm per axis.
_WORK_V3 = {
    TASKS[0]: {"site_dwell_s": 40.0, "site_step_m": 0.012},
    TASKS[1]: {"site_dwell_s": 25.0, "site_step_m": 0.012},
}
#: Trait draws K over which v3's population ceiling marginalises the onset probability.
_POPULATION_DRAWS = 32


def _lowpass_noise(rng, n, fs, cutoff, shape=()):
    """Unit-RMS Gaussian noise band-limited below ``cutoff`` Hz, along axis 0."""
    white = rng.standard_normal((n,) + shape)
    sos = signal.butter(2, cutoff, fs=fs, output="sos")
    out = signal.sosfiltfilt(sos, white, axis=0)
    return out / out.std(axis=0, keepdims=True)


def _bouts(rng, n, fs, mean_on_s, mean_off_s):
    """Alternating on/off bouts with exponential durations; returns (state, bout_index)."""
    mean = (mean_on_s + mean_off_s) / 2
    n_bouts = int(n / fs / mean * 2) + 8
    durations = rng.exponential(np.where(np.arange(n_bouts) % 2 == 0, mean_on_s, mean_off_s))
    lengths = np.maximum(1, np.round(durations * fs).astype(int))
    while lengths.sum() < n:  # rare: extend with more bouts
        lengths = np.concatenate([lengths, lengths])
    index = np.repeat(np.arange(lengths.size), lengths)[:n]
    start_on = rng.random() < mean_on_s / (mean_on_s + mean_off_s)
    state = (index % 2 == 0) == start_on
    return state, index


def _smooth(x, fs, cutoff):
    sos = signal.butter(2, cutoff, fs=fs, output="sos")
    return signal.sosfiltfilt(sos, x, axis=0)


def _minimum_jerk(s):
    """Minimum-jerk position profile for normalised time s in [0, 1]."""
    return s**3 * (10 - 15 * s + 6 * s**2)


#: Simulator v2's instrument motion (the constants above), as :func:`_world_kinematics`
#: reads it; simulator v3 passes its own (``_MOTION_V3``).
_MOTION_V2 = {
    "active_axis_rms": _ACTIVE_AXIS_RMS, "idle_axis_rms": _IDLE_AXIS_RMS,
    "active_bout_s": _MEAN_ACTIVE_BOUT_S, "idle_bout_s": _MEAN_IDLE_BOUT_S,
    "cutoff_hz": _MOTION_CUTOFF_HZ, "bout_amplitude_sigma": 0.65, "envelope_hz": 1.5,
    "return_rate": _POSITION_RETURN_RATE,
}
#: Simulator v2's work (the same for both tasks): a new sub-task site about every
#: ``site_dwell_s`` seconds, site steps of ``site_step_m`` (sd per horizontal axis).
_WORK_V2 = {"site_dwell_s": _SITE_MEAN_DWELL_S, "site_step_m": 0.012}


def _world_kinematics(rng, n, fs, expertise, n_arms, motion=None, work=None):
    """Instrument kinematics in *motion time*, before camera movements are inserted.

    ``motion`` (the surgeon's hands: bout lengths, speeds, velocity band) and ``work``
    (the task: sub-task cadence and excursion) default to simulator v2's
    (``_MOTION_V2``, ``_WORK_V2``).

    Returns tool-tip positions (n, n_arms, 3) in a world frame, gripper (n, n_arms),
    the working point (n, 3), the midpoint of the first two (working) arms, and the
    seconds since the current sub-task began (n,).
    """
    motion = _MOTION_V2 if motion is None else motion
    work = _WORK_V2 if work is None else work
    # Sub-task sites: piecewise constant, smoothly travelled between (new sub-task sites
    # are one reason to move the camera).
    dwell = work["site_dwell_s"]
    site_state, site_index = _bouts(rng, n, fs, dwell, dwell)
    n_sites = site_index.max() + 1
    steps = rng.normal(0.0, work["site_step_m"], size=(n_sites, 3)) * np.array([1.0, 1.0, 0.5])
    sites = np.clip(np.cumsum(steps, axis=0), -_SITE_BOX_M, _SITE_BOX_M)
    site = _smooth(sites[site_index], fs, 0.15)

    position = np.empty((n, n_arms, 3))
    gripper = np.empty((n, n_arms))
    dt = 1.0 / fs
    return_rate = motion["return_rate"]
    a = 1.0 - return_rate * dt
    for arm in range(n_arms):
        working = arm < 2  # arms 1-2 hold the working tools; a third arm mostly retracts
        active, bout = _bouts(rng, n, fs, motion["active_bout_s"], motion["idle_bout_s"])
        if not working:
            active &= rng.random(bout.max() + 1)[bout] < 0.15
        amp_per_bout = motion["active_axis_rms"][expertise] * rng.lognormal(
            -0.2, motion["bout_amplitude_sigma"], bout.max() + 1)
        idle = motion["idle_axis_rms"]
        envelope = np.where(active, amp_per_bout[bout], idle)
        envelope = np.maximum(_smooth(envelope, fs, motion["envelope_hz"]), 0.2 * idle)
        velocity = envelope[:, None] * _lowpass_noise(rng, n, fs, motion["cutoff_hz"], (3,))
        # Working tips sit 2-5 cm either side of the working point (tips 4-10 cm apart);
        # the third arm holds tissue further away.
        side = (-1.0, 1.0, 0.0)[min(arm, 2)]
        offset = np.array([side * rng.uniform(0.02, 0.05), rng.uniform(-0.01, 0.01), 0.0])
        if not working:
            offset = np.array([rng.uniform(-0.02, 0.02), rng.uniform(0.06, 0.09), 0.01])
        target = site + offset
        # Ornstein-Uhlenbeck-like tracking of the site: p[k] = a p[k-1] + dt (v + rate*target)
        drive = dt * (velocity + return_rate * target)
        zi = (target[0] * a)[None, :]
        position[:, arm] = signal.lfilter([1.0], [1.0, -a], drive, axis=0, zi=zi)[0]

        # Gripper: grasps (closing to -0.6..-1.3 rad) preceded by opening (0.1..0.55 rad),
        # a few cycles a minute, each held 1-4 s.
        rate = _GRIPPER_CYCLES_PER_MIN / 60.0 * (1.0 if working else 0.3)
        n_events = rng.poisson(rate * n / fs * 1.2) + 1
        times = np.sort(rng.uniform(0, n / fs, n_events))
        level = np.full(n, rng.uniform(-0.2, 0.2))
        for t0, hold in zip(times, rng.uniform(1.0, 4.0, n_events), strict=True):
            i0, i1 = int(t0 * fs), int(min(n, (t0 + 0.6) * fs))
            i2 = int(min(n, (t0 + 0.6 + hold) * fs))
            level[i0:i1] = rng.uniform(0.1, 0.55)
            level[i1:i2] = rng.uniform(-1.3, -0.6)
        gripper[:, arm] = np.clip(_smooth(level, fs, 1.0) + rng.normal(0, 0.005, n), -1.3, 0.55)
    working_point = position[:, :2].mean(axis=1) if n_arms >= 2 else position[:, 0].copy()
    since_subtask = _since_subtask(rng, site_index, fs)
    return position, gripper, working_point, since_subtask


def _since_subtask(rng, site_index, fs):
    """Seconds since the current sub-task (working site) began, at each sample; the first
    one began 10-40 s before the recording."""
    n = site_index.size
    changes = np.flatnonzero(np.diff(site_index) != 0) + 1
    began = np.zeros(n, dtype=int)
    began[changes] = changes
    began = np.maximum.accumulate(began)
    began[: changes[0] if changes.size else n] = -int(rng.uniform(10.0, 40.0) * fs)
    return (np.arange(n) - began) / fs


def _hidden_subtasks(rng, n, fs, task):
    """A hidden sub-task clock for kinematics that have none (v3's cadence of ``task``):
    sub-tasks of exponential length with the task's mean site dwell."""
    dwell = _WORK_V3[task]["site_dwell_s"]
    _, site_index = _bouts(rng, n, fs, dwell, dwell)
    return _since_subtask(rng, site_index, fs)


def _delay_pmf(reaction_s, fs):
    """Probability of each reaction delay in samples, ``max(1, rint(R u fs))``, u ~ U(0.7, 1.3)."""
    u = np.linspace(0.7, 1.3, 20001)
    k = np.maximum(1, np.rint(reaction_s * u * fs).astype(int))
    pmf = np.bincount(k).astype(float)
    return pmf / pmf.sum()


def _draw_delay(rng, reaction_s, fs):
    return max(1, int(np.rint(reaction_s * rng.uniform(0.7, 1.3) * fs)))


class _Scene:
    """The world kinematics and one surgeon's mechanisms: drives for any camera position."""

    def __init__(self, world, working_point, since_subtask, mechanisms, params, fs):
        self.fs = fs
        self.world = world[:, : min(2, world.shape[1])]
        self.working_point = working_point
        self.since = since_subtask
        self.mechanisms = mechanisms
        self.params = params
        self.n_motion = working_point.shape[0]

    def drives(self, idx, cam):
        """Drive of every decision mechanism, (n_mechanisms, len(idx)), camera at ``cam``."""
        idx = np.clip(idx, 0, self.n_motion - 1)
        view = {"tools": self.world[idx] - cam, "working_point": self.working_point[idx] - cam,
                "since_subtask": self.since[idx], "fs": self.fs}
        return np.stack([m.drive(view, self.params.get(m.name, {})) for m in self.mechanisms])


def _camera_schedule(rng, scene, fs, n_real, rates, surgeon, camera_start, preparation):
    """Draw camera-movement decisions in real time and lay out the recording.

    The surgeon decides as a point process of intensity ``rates @ drives`` (per second)
    while no movement is pending; after a reaction delay the camera moves for 0.5-3 s
    while the instruments are held still (motion time stops). ``n_real=None``: lay out
    until the motion runs out (recorded kinematics, :func:`overlay_camera`), dropping a
    movement the motion's end cuts.

    Returns
    -------
    out : dict
        ``tau`` (n_real,) motion time at each real sample; ``camera`` (n_real, 3);
        ``drives`` (n_mechanisms, n_real), 0 during movements; ``eligible`` (n_real,)
        samples where a decision could be taken; ``onsets``, ``ends`` (real sample
        indices) and ``causes`` (mechanism index of each movement).
    """
    n_motion = scene.n_motion
    until_motion_ends = n_real is None
    if until_motion_ends:
        n_real = np.iinfo(np.int64).max
    depth = rng.uniform(0.08, 0.12)
    cam = scene.working_point[0] + np.array([0.0, 0.0, -depth])
    c = surgeon["coupling"]
    slowdown = preparation.get("slowdown", 0.0) * c
    freeze_s = preparation.get("pedal_freeze", 0.0) * c * surgeon.get("press_lag_s", 0.0)

    n_react_max = int(np.ceil(surgeon["reaction_s"] * 1.3 * fs)) + 1
    taus, cams, drives, eligible = [], [], [], []
    onsets, ends, causes = [], [], []
    t_real = 0  # real samples laid so far
    tau_i = 0  # motion-time index reached
    last = n_motion if until_motion_ends else n_motion - 1  # motion samples to lay
    while t_real < n_real and tau_i < last:
        # Integrate the decision clock from tau_i until it passes an Exp(1) draw.
        # Drives are computed over the whole free segment from tau_i (mechanisms may
        # filter them causally from the last camera movement), over a span that doubles
        # until it covers the decision and its longest reaction delay.
        threshold = rng.exponential()
        remaining = n_real - t_real
        limit = min(last, tau_i + remaining + n_react_max)
        span = int(surgeon.get("span_s", 10.0) * fs)  # ~ the mean interval: few doublings
        while True:
            stop = min(tau_i + span, limit)
            d = scene.drives(np.arange(tau_i, stop), cam)
            clock = np.cumsum(rates @ d) / fs
            j = int(np.searchsorted(clock, threshold))
            if j + n_react_max < clock.size or stop >= limit:
                break
            span *= 2
        hit = tau_i + j if j < min(clock.size, remaining) else None
        n_free = j if hit is not None else min(clock.size, remaining)
        taus.append(np.arange(tau_i, tau_i + n_free, dtype=float))
        cams.append(np.repeat(cam[None], n_free, axis=0))
        drives.append(d[:, :n_free])
        eligible.append(np.ones(n_free, dtype=bool))
        t_real += n_free
        if hit is None or t_real >= n_real:
            break
        lam = rates * d[:, j]
        causes.append(int(rng.choice(rates.size, p=lam / lam.sum())))
        # Reaction delay: by default the instruments go on as before (the paper saw no
        # preparation); opt-in mechanisms slow them down or freeze them at the pedal press.
        n_react = _draw_delay(rng, surgeon["reaction_s"], fs)
        ramp = 0.5 - 0.5 * np.cos(np.pi * np.arange(1, n_react + 1) / n_react)
        speed = 1.0 - slowdown * ramp
        n_freeze = min(n_react - 1, int(np.rint(freeze_s * fs)))
        if n_freeze > 0:
            speed[n_react - n_freeze:] = 0.0
        tau_react = hit + np.cumsum(speed) - speed[0]
        taus.append(tau_react)
        cams.append(np.repeat(cam[None], n_react, axis=0))
        drives.append(d[:, np.minimum(np.rint(tau_react).astype(int) - tau_i, d.shape[1] - 1)])
        eligible.append(np.zeros(n_react, dtype=bool))
        t_real += n_react
        tau_here = float(tau_react[-1]) + speed[-1]
        tau_i = int(np.ceil(tau_here))
        # Camera movement: re-centre on the working point (partially), adjust depth.
        move_s = rng.lognormal(np.log(1.2), 0.3)
        wp = scene.working_point[min(int(tau_here), n_motion - 1)]
        target = cam.copy()
        target[:2] += (wp[:2] - cam[:2]) * rng.uniform(0.75, 1.0) + rng.normal(0, 0.003, 2)
        target[2] = wp[2] - np.clip(depth + rng.normal(0, 0.01), 0.07, 0.13)
        # A viewpoint change worth a pedal press moves the view by >= 6 mm (a modelling
        # choice: smaller minimum-jerk moves creep under the 5 mm/s detection threshold).
        shift = target - cam
        norm = np.linalg.norm(shift)
        if norm < _MIN_CAMERA_SHIFT_M:
            target = cam + shift * (_MIN_CAMERA_SHIFT_M / max(norm, 1e-9))
        # Longer moves take longer (a power law around 1.2 s for the median 1.7 cm).
        move_s *= (max(norm, _MIN_CAMERA_SHIFT_M) / 0.017) ** 0.75
        n_move = int(round(np.clip(move_s, 0.5, 3.0) * fs))
        phase = np.arange(1, n_move + 1) / n_move
        s = _minimum_jerk(phase) if camera_start == "smooth" else phase
        onsets.append(t_real)
        taus.append(np.full(n_move, tau_here))
        cams.append(cam + s[:, None] * (target - cam))
        drives.append(np.zeros((rates.size, n_move)))
        eligible.append(np.zeros(n_move, dtype=bool))
        t_real += n_move
        ends.append(min(t_real, n_real))
        cam = target
    tau = np.concatenate(taus)
    if until_motion_ends:  # end where the motion does; a movement it cuts is dropped
        past = np.flatnonzero(tau > n_motion - 1)
        n_real = int(past[0]) if past.size else tau.size
        keep = [k for k, end in enumerate(ends) if end <= n_real]
        onsets, ends, causes = ([v[k] for k in keep] for v in (onsets, ends, causes))
    if tau.size < n_real:  # ran out of motion time (never with the simulator's headroom)
        raise RuntimeError("simulated motion time ran out; increase the headroom.")
    onsets = np.array([o for o in onsets if o < n_real], dtype=int)
    return {
        "tau": tau[:n_real],
        "camera": np.concatenate(cams)[:n_real],
        "drives": np.concatenate(drives, axis=1)[:, :n_real],
        "eligible": np.concatenate(eligible)[:n_real],
        "onsets": onsets,
        "ends": np.array(ends[: onsets.size], dtype=int),
        "causes": np.array(causes[: onsets.size], dtype=int),
    }


def _onset_probability(intensity, onsets, ends, fs, delay_pmf):
    """The true probability that a camera movement begins at each sample.

    Between movements a decision is taken at sample s with probability
    ``g(s) = (1 - exp(-lambda_s / fs)) * exp(-sum_{e <= u < s} lambda_u / fs)`` (e: the
    end of the last movement); the camera starts k samples later with probability
    ``p(k)`` (the reaction delay). So an onset falls at sample t with probability
    ``f(t) = sum_k g(t - k) p(k)``, and, given that none has fallen since e, with
    probability ``f(t) / (1 - sum_{e <= u < t} f(u))``. This is exact given the intensity
    path whenever the kinematics do not depend on a pending decision (no preparatory
    mechanism): the intensity then evolves the same whether or not a decision is pending.
    0 during movements.
    """
    n = intensity.size
    h = np.zeros(n)
    starts = np.concatenate([[0], ends])
    stops = np.concatenate([onsets + 1, [n]])
    for e, o in zip(starts, stops, strict=True):
        o = min(o, n)
        if o <= e:
            continue
        lam = intensity[e:o] / fs
        survive = np.exp(-np.concatenate([[0.0], np.cumsum(lam)[:-1]]))
        g = -np.expm1(-lam) * survive
        f = np.convolve(g, delay_pmf)[: o - e]
        s = 1.0 - np.concatenate([[0.0], np.cumsum(f)[:-1]])
        h[e:o] = np.where(s > 1e-12, f / np.maximum(s, 1e-12), 0.0)
    return np.clip(h, 0.0, 1.0)


@validate_params(
    {
        "n_experts": [Interval(Integral, 0, None, closed="left")],
        "n_novices": [Interval(Integral, 0, None, closed="left")],
        "tasks": ["array-like"],
        "duration": [Interval(Real, 10.0, None, closed="left")],
        "fs": [Interval(Real, 0.0, None, closed="neither")],
        "n_arms": [Interval(Integral, 1, None, closed="left")],
        "coupling": [Interval(Real, 0.0, 1.0, closed="both")],
        "movement_rate": [StrOptions({"paper"}), Interval(Real, 0.0, None, closed="neither")],
        "camera_start": [StrOptions({"smooth", "abrupt"})],
        "scenario": [None, dict, list, tuple, CameraMechanism],
        "random_state": ["random_state"],
        "version": [Interval(Integral, 2, 3, closed="both")],
        "trait_spread": [Interval(Real, 0.0, None, closed="left")],
    },
    prefer_skip_nested_validation=True,
)
def simulate_recordings(n_experts=3, n_novices=4, tasks=TASKS, duration=600.0, fs=50.0,
                        n_arms=3, coupling=1.0, movement_rate="paper", camera_start="smooth",
                        scenario=None, random_state=None, version=3, trait_spread=1.0):
    """Simulate da Vinci training recordings with camera movements (the built-in data set).

    Each surgeon performs each task once. Kinematics are generated in the world frame,
    camera movements are inserted (instruments held still while the camera moves), and
    instrument positions are returned in the camera frame, as the robot records them.
    Every recording carries its ground truth: the true decision intensity, the true
    probability that a movement begins at each sample and each movement's cause.

    **Grounding** (sources cited; DESIGN.md section 3 collects them):

    * Study design (the paper, Methods/Data and Discussion): 7 surgeons, 3 experts and
      4 novices, 2 tasks (uterine horn dissection, simulated cuff closure), 3 instrument
      arms, 50 Hz, ~10-minute tasks; experts make on average 35 / 57 camera movements
      per task, novices 10 / 24 (``movement_rate="paper"``), i.e. ~10^3 negative
      windows per positive.
    * Instrument motion (JIGSAWS bench-top da Vinci kinematics, both tool tips):
      speed median ~5-7 mm/s, 95th percentile ~38 mm/s, near-idle (< 5 mm/s) ~37-50 %
      of the time, half the speed power below ~0.3 Hz and 95 % below ~3 Hz, workspace
      ~4-6 cm per axis, tool tips 4-10 cm apart, gripper angles between -1.3 and
      0.55 rad with ~5 open-close cycles a minute. Experts are barely faster than
      novices: on the public copy of JIGSAWS (91 readable trials, 8 surgeons; levels from
      its meta files) the median speed is 5.24 mm/s for experts and 4.89 for novices
      pooled (ratio 1.07; 0.98-1.43 per task; between surgeons of one level it varies
      more, 4.4-6.2), measured from positions as :func:`~skcam.labelling.describe_recordings`
      measures the simulator (``benchmarks/results/jigsaws_grounding.csv``); the
      7.2 / 4.8 mm/s cited before does not reproduce there. v3's ratio, 1.14 (8.15 /
      7.13 mm/s), lies inside JIGSAWS's per-task range, so it is kept; v3's overall
      level is higher than that copy's (median 7.5 vs 5.3 mm/s, idle 0.37 vs 0.49).
      Modelled as alternating active/idle bouts (exponential; v2 2.2 s / 1.0 s means,
      v3 1.2 / 0.55 s), band-limited (v2 1.5 Hz, v3 2 Hz) velocity with a lognormal
      amplitude per bout, tool tips tracking sub-task sites that change about every
      40 s. A third arm mostly holds tissue (active in ~15 % of bouts).
    * Camera arm (da Vinci practice; Jarc & Curet 2017 on viewpoint changes): the
      camera moves for 0.5-3 s (lognormal around 1.2 s, scaled by the move's size to
      the power 0.75, so larger moves take longer; every move shifts the view by at
      least 6 mm, a modelling choice that keeps moves above the detector's 5 mm/s
      threshold) along a minimum-jerk path,
      while the instruments are held still in the world (the da Vinci freezes them while
      the camera pedal is pressed); their camera-frame positions therefore jump by the
      camera's displacement. The camera re-centres the view on the working point
      (75-100 % of the offset) and keeps an 8-12 cm working depth, with a 70 x 55 degree
      field of view (:data:`~skcam.datasets.VIEW_HALF_ANGLES`).

    **What makes the surgeon move the camera** (the *scenario*): named decision
    mechanisms, each documented with its source in :mod:`skcam.datasets` —
    :class:`~skcam.datasets.Recentre` (the working point leaves a central dead zone),
    :class:`~skcam.datasets.EdgeOfView` (a tool tip nears the edge of the view),
    :class:`~skcam.datasets.Reframe` (a new sub-task begins) and
    :class:`~skcam.datasets.Unprompted` (a Poisson process) — with surgeon-specific
    thresholds and time constants. Mechanism m has a drive ``phi_m(t) >= 0`` and a rate
    ``r_m`` calibrated per recording (two passes) so that it causes its share of the
    published movement count; the surgeon decides as a point process of intensity
    ``lambda(t) = sum_m r_m phi_m(t)`` (``metadata["decision_intensity"]``), and the
    camera starts after a surgeon-specific reaction delay ``R * U(0.7, 1.3)``, R in
    [0.3, 0.7] s. By default the instruments carry on unchanged during that delay: the
    paper found that "the instruments were not idle before camera movements, and did
    not appear to exhibit any visible patterns of preparation". A preparatory slowdown
    (:class:`~skcam.datasets.PreparatorySlowdown`) and a pedal-press freeze
    (:class:`~skcam.datasets.PedalFreeze`) are opt-in, for sensitivity studies.

    **Coupling** (c): the kinematic mechanisms' shares are multiplied by
    ``c * g`` (g, a surgeon's gain in [0.9, 1]: surgeons differ in how much the
    instruments drive their camera use); unprompted re-views take the rest. With
    ``coupling=0`` every movement is unprompted: camera timing is a Poisson process
    independent of the kinematics, the negative control.

    Parameters
    ----------
    n_experts, n_novices : int, default=3, 4
        Surgeons of each expertise level.
    tasks : sequence of str, default=("uterine_horn_dissection", "simulated_cuff_closure")
        Tasks each surgeon performs. With ``movement_rate="paper"`` they must be among
        these two, whose published rates are used.
    duration : float, default=600.0
        Length of each recording in seconds.
    fs : float, default=50.0
        Sampling rate in Hz.
    n_arms : int, default=3
        Instrument arms; the first two are the working tools.
    coupling : float in [0, 1], default=1.0
        Strength of the link between camera timing and the kinematics: the fraction of
        the kinematic mechanisms' weight kept (the rest becomes unprompted re-views);
        0 is the negative control. ``skcam.labelling.difficulty_card`` measures the
        resulting Bayes ceiling (``python benchmarks/simulator_difficulty.py``).
    movement_rate : "paper" or float, default="paper"
        Camera movements per minute, or the paper's per-expertise, per-task means.
    camera_start : {"smooth", "abrupt"}, default="smooth"
        Velocity profile of a camera movement: minimum jerk (a da Vinci camera arm
        accelerates smoothly), or constant velocity from the first sample. How abruptly
        the camera starts decides how much whole-recording zero-phase filtering (the
        paper's protocol) smears a movement into the window before it.
    scenario : None, dict or list of CameraMechanism, default=None
        The mechanisms and their weights. None is
        :func:`~skcam.datasets.default_scenario` (recentre 0.35, edge 0.2, reframe
        0.4, unprompted 0.05). A dict maps names of
        :data:`~skcam.datasets.MECHANISMS` to weights, e.g. ``{"recentre": 1.0}`` or
        ``{"recentre": 0.5, "unprompted": 0.5, "slowdown": 1.0}``; a list holds
        mechanism objects. Decision weights are normalised to sum to 1; a preparatory
        mechanism's weight is its strength in [0, 1]. A kinematic mechanism whose drive
        stays zero throughout a recording passes its share to unprompted re-views.
    random_state : int, RandomState instance or None, default=None
        Makes the data set reproducible.
    version : {2, 3}, default=3
        The simulator. **2** (the earlier simulator, kept to reproduce the figures
        measured on it before this version became the default) calibrates each
        mechanism's rate per recording, so that every recording makes exactly its share
        of the paper's mean count: every surgeon of a level makes the same expected
        count, and the rates, not the counts, vary between recordings (so its oracle
        knows per-recording quotas no model can know). **3** (the default) gives
        surgeons *traits*, drawn once per surgeon from per-level population
        distributions and kept across that surgeon's tasks
        (:func:`~skcam.datasets.draw_surgeon_traits`: a lognormal sensitivity ``s_m``
        to each decision mechanism, the mechanisms' thresholds and dwell times, the
        reaction delay and coupling gain; distributions and sources there). The
        intensity is ``sum_m b_m s_m phi_m(t)`` with base rates ``b_m`` per mechanism
        per (level, task), calibrated once over a synthetic population of 400
        surgeons per level so that the *expected* count per level and task is the
        paper's (``benchmarks/calibrate_population.py``; stored in
        ``skcam.datasets._population``); individual counts vary with the traits and
        the work (between-surgeon CV in that script's results file). Coupling moves
        the kinematic share ``1 - c g`` of each mechanism to unprompted re-views at
        the mechanism's population mean drive. A task changes the work, not the
        surgeon: uterine horn dissection starts a new working site about every 40 s,
        cuff closure about every 25 s (an assumption; the ratio is about the paper's
        57 / 35). v3's instrument motion has shorter bouts and a wider velocity band,
        bringing the speed's half-power frequency to JIGSAWS's (v2: ~0.20 Hz;
        ``benchmarks/simulator_grounding.py --version 3``). v3 needs
        ``movement_rate="paper"`` and the named decision mechanisms of
        :data:`~skcam.datasets.MECHANISMS` (base rates exist for those; a scenario's
        weights rescale them by its share over the default's, approximately matching
        the counts). v3's metadata adds the **population** ground truth (below).
    trait_spread : float >= 0, default=1.0
        v3 only: scales every between-surgeon distribution about its centre (0: every
        surgeon of a level is the same, and the population ceiling equals the oracle).
        The base rates were calibrated at 1, so other values shift the mean counts.

    Returns
    -------
    recordings : list of Recording
        ``(n_experts + n_novices) * len(tasks)`` recordings. ``metadata`` holds the true
        movements (``true_onsets``, ``true_ends``, ``camera_movements``), the ground
        truth — ``decision_intensity`` (per second, each sample; 0 during movements),
        ``intensity_by_mechanism`` (each mechanism's part ``r_m phi_m(t)`` of it, by
        name: they sum to it),
        ``onset_probability`` (the probability that a movement begins at each sample
        given the simulator's state and no onset since the last movement; 0 where none
        can), ``movement_causes`` (the mechanism name of each movement),
        ``ceiling_exact`` (False when a preparatory mechanism makes the kinematics
        reveal pending decisions) — and the simulator's settings. With ``version=3``
        these are the **oracle**'s (the surgeon's traits known) and the metadata add
        ``surgeon_sensitivity``, ``base_rates``, ``trait_spread``, ``version`` and the
        **population** ground truth, what is known of a held-out surgeon whose traits
        are not: ``population_onset_probability`` (n_samples,), the onset probability
        marginalised over the level's trait distribution — the mean over K = 32 trait
        draws (``population_draws``) of the onset probability computed, for each
        draw, from the drives recomputed on the realised camera path and kinematics,
        the intensity with the base rates and that draw's reaction-delay
        distribution; ``population_survival`` (the survival of the next onset under
        the mixture of the K draws, :func:`skcam.metrics.population_survival`: what
        the event-level population ceiling plans from);
        ``population_decision_intensity`` (the mean of the K intensities) and
        ``population_reaction_delay_pmf`` (the mixture of the K delay distributions).
        It is marginalised over the *prior* of the traits, not
        over their posterior given the recording's earlier movements: a model trained
        on other surgeons sees one window, not the held-out surgeon's history, so the
        prior is what it can know; a model that adapted to the surgeon online could do
        better, so for such a model the population ceiling is an approximation (a lower
        estimate of its reachable ceiling). The Monte Carlo error of K = 32 draws is
        small beside the spread of the anchors' probabilities.

    See Also
    --------
    skcam.labelling.HorizonLabeller : Turns these recordings into labelled windows.
    skcam.labelling.difficulty_card : The Bayes ceiling and cue AUCs of these data.

    Examples
    --------
    >>> from skcam.datasets import simulate_recordings
    >>> recs = simulate_recordings(n_experts=1, n_novices=1, duration=120.0, random_state=0)
    >>> len(recs), recs[0].n_arms, recs[0].fs
    (4, 3, 50.0)
    >>> recs[0].surgeon, recs[0].expertise, recs[0].task
    ('E1', 'expert', 'uterine_horn_dissection')
    >>> meta = recs[0].metadata
    >>> meta["onset_probability"].shape == (recs[0].n_samples,)
    True
    >>> len(meta["movement_causes"]) == len(meta["true_onsets"])
    True
    >>> only_recentre = simulate_recordings(n_experts=1, n_novices=0, duration=120.0,
    ...                                     scenario={"recentre": 1.0}, random_state=0)

    Simulator v3, surgeons with traits, with the population ceiling beside the oracle:

    >>> v3 = simulate_recordings(n_experts=1, n_novices=0, duration=60.0, version=3,
    ...                          random_state=0)
    >>> meta = v3[0].metadata
    >>> meta["population_onset_probability"].shape == meta["onset_probability"].shape
    True
    >>> v3[0].metadata["surgeon_sensitivity"] == v3[1].metadata["surgeon_sensitivity"]
    True
    """
    tasks = tuple(str(t) for t in tasks)
    if not tasks:
        raise ValueError("simulate_recordings needs at least one task.")
    if movement_rate == "paper":
        unknown = [t for t in tasks if t not in TASKS]
        if unknown:
            raise ValueError(
                f"Published camera-movement rates exist only for tasks {TASKS}; got {unknown}. "
                "Pass movement_rate (movements per minute) for other tasks."
            )
    if n_experts + n_novices < 1:
        raise ValueError("simulate_recordings needs at least one surgeon.")
    mechanisms = check_scenario(scenario)
    decision = [m for m in mechanisms if m.kind == "decision" and m.weight > 0]
    if not any(isinstance(m, Unprompted) for m in decision):
        decision.append(Unprompted(0.0))  # takes the share that coupling < 1 removes
    preparation = {m.name: float(m.weight) for m in mechanisms if m.kind == "preparatory"}
    rng = check_random_state(random_state)
    n = int(round(duration * fs))
    surgeons = [("E", i + 1, "expert") for i in range(n_experts)]
    surgeons += [("N", i + 1, "novice") for i in range(n_novices)]
    version = int(version)
    if version == 3:
        return _simulate_v3(surgeons, tasks, n, fs, n_arms, coupling, movement_rate,
                            camera_start, mechanisms, preparation, rng, float(trait_spread))
    if trait_spread != 1.0:
        raise ValueError("trait_spread is a setting of simulator v3 (surgeons with traits); "
                         f"got trait_spread={trait_spread!r} with version=2.")
    recordings = []
    for prefix, number, expertise in surgeons:
        surgeon = {
            "id": f"{prefix}{number}",
            "expertise": expertise,
            "reaction_s": rng.uniform(0.3, 0.7),
            "coupling_gain": rng.uniform(0.9, 1.0),
        }
        surgeon["coupling_setting"] = float(coupling)
        surgeon["coupling"] = coupling * surgeon["coupling_gain"]
        params = {m.name: m.surgeon_parameters(rng, expertise) for m in mechanisms}
        surgeon["press_lag_s"] = params.get("pedal_freeze", {}).get("press_lag_s", 0.0)
        for task in tasks:
            per_min = (
                MOVEMENTS_PER_10_MIN[(expertise, task)] / 10.0
                if movement_rate == "paper"
                else float(movement_rate)
            )
            rec_seed = rng.randint(np.iinfo(np.int32).max)
            recordings.append(
                _simulate_one(rec_seed, n, fs, n_arms, task, surgeon, per_min, camera_start,
                              decision, params, preparation)
            )
    return recordings


def _simulate_v3(surgeons, tasks, n, fs, n_arms, coupling, movement_rate, camera_start,
                 mechanisms, preparation, rng, spread):
    """simulate_recordings(version=3): each surgeon's traits drawn once, kept across tasks."""
    if movement_rate != "paper":
        raise ValueError(
            "simulate_recordings(version=3) has population-calibrated rates only for the "
            f"paper's tasks and movement_rate='paper'; got movement_rate={movement_rate!r}. "
            "Use version=2 for other rates."
        )
    decision, all_mechanisms = _v3_mechanisms(mechanisms)
    recordings = []
    for prefix, number, expertise in surgeons:
        traits = draw_surgeon_traits(rng, expertise, all_mechanisms, spread)
        for task in tasks:
            rec_seed = rng.randint(np.iinfo(np.int32).max)
            recordings.append(
                _simulate_one_v3(rec_seed, n, fs, n_arms, task, traits, f"{prefix}{number}",
                                 float(coupling), camera_start, decision, all_mechanisms,
                                 preparation, spread)
            )
    return recordings


def _shares(decision, c):
    """Share of the movements each decision mechanism causes at effective coupling c."""
    w = np.array([m.weight for m in decision], dtype=float)
    w /= w.sum()
    kinematic = np.array([m.kinematic for m in decision])
    shares = np.where(kinematic, c * w, 0.0)
    unprompted = next(i for i, m in enumerate(decision) if isinstance(m, Unprompted))
    shares[unprompted] = 1.0 - shares.sum()
    return shares


def _simulate_one(seed, n, fs, n_arms, task, surgeon, per_min, camera_start, decision,
                  params, preparation):
    expertise = surgeon["expertise"]
    # Motion time runs slower than real time (freezes), so simulate it with headroom.
    n_motion = int(n * 1.25) + int(20 * fs)
    world, gripper_m, working_point, since_subtask = _world_kinematics(
        np.random.RandomState(seed), n_motion, fs, expertise, n_arms
    )
    scene = _Scene(world, working_point, since_subtask, decision, params, fs)
    target = per_min / 60.0 * n / fs  # movements expected in the recording
    shares = _shares(decision, surgeon["coupling"])
    surgeon = {**surgeon, "span_s": max(5.0, 60.0 / per_min)}
    unprompted = next(i for i, m in enumerate(decision) if isinstance(m, Unprompted))
    # Pass 1: unprompted movements only, at a rate that leaves time for the movements
    # (~1.7 s each), gives a realistic camera path. Each later pass sets every mechanism's
    # rate so that its drive, integrated over the previous pass's decision-eligible
    # samples, yields its share of the target count; the drives depend on the camera path
    # (a camera moved more often is better centred), so the rates are over-relaxed
    # (exponent 1.5) and iterated.
    rates = np.zeros(len(decision))
    rates[unprompted] = per_min / 60.0 / max(0.05, 1.0 - per_min / 60.0 * 1.7)
    for calibrating in (True,) * _CALIBRATION_PASSES + (False,):
        out = _camera_schedule(np.random.RandomState(seed + 1), scene, fs, n, rates, surgeon,
                               camera_start, preparation)
        if calibrating:
            integral = out["drives"][:, out["eligible"]].sum(axis=1) / fs
            lost = (integral <= 1e-9) & (shares > 0)
            s = np.where(lost, 0.0, shares)
            s[unprompted] += shares[lost].sum()
            wanted = np.where(s > 0, s * target / np.maximum(integral, 1e-9), 0.0)
            relax = np.where(rates > 0, _RELAX, 1.0)
            # np.where evaluates both branches: where a rate is still 0 the first is
            # 0 * inf, discarded for ``wanted``; its warning said nothing about the result.
            with np.errstate(invalid="ignore", over="ignore"):
                rates = np.where(rates > 0,
                                 rates * (wanted / np.maximum(rates, 1e-300)) ** relax, wanted)
    return _assemble(seed, world, gripper_m, out, rates, surgeon, task, decision, preparation,
                     fs, {"mechanism_shares": dict(zip([m.name for m in decision],
                                                       shares.tolist(), strict=True)),
                          "surgeon_parameters": {k: dict(v) for k, v in params.items()},
                          "movements_per_min": per_min, "camera_start": camera_start})


def _assemble(seed, world, gripper_m, out, rates, surgeon, task, decision, preparation, fs,
              settings):
    """The Recording of a laid-out camera schedule, with its ground truth (v2 and v3).

    World kinematics are interpolated at the motion times and expressed in the camera
    frame (a jittered camera, generator ``seed + 2``); ``settings`` join the metadata.
    """
    n_motion = world.shape[0]
    tau, camera, onsets, ends = out["tau"], out["camera"], out["onsets"], out["ends"]
    intensity = rates @ out["drives"]
    delay = _delay_pmf(surgeon["reaction_s"], fs)
    onset_probability = _onset_probability(intensity, onsets, ends, fs, delay)
    # Interpolate world kinematics at the motion times, then express them in camera frame.
    idx = np.clip(tau, 0, n_motion - 1)
    lo = np.floor(idx).astype(int)
    hi = np.minimum(lo + 1, n_motion - 1)
    w = (idx - lo)[:, None]
    pos_world = world[lo] * (1 - w[:, :, None]) + world[hi] * w[:, :, None]
    gripper = gripper_m[lo] * (1 - w) + gripper_m[hi] * w
    rng = np.random.RandomState(seed + 2)
    camera = camera + rng.normal(0.0, _CAMERA_JITTER_M, camera.shape)
    position = pos_world - camera[:, None, :]
    names = [m.name for m in decision]
    prepared = any(v > 0 for v in preparation.values()) and surgeon["coupling"] > 0
    metadata = {
        "source": "skcam.datasets.simulate_recordings",
        "true_onsets": onsets,
        "true_ends": ends,
        "camera_movements": np.stack([onsets, ends], axis=1),
        "decision_intensity": intensity,
        "intensity_by_mechanism": {name: rate * drive for name, rate, drive in zip(
            names, rates.tolist(), out["drives"], strict=True)},
        "onset_probability": onset_probability,
        "movement_causes": np.array([names[i] for i in out["causes"]], dtype=str),
        "reaction_delay_pmf": delay,
        "ceiling_exact": not prepared,
        "mechanism_rates": dict(zip(names, rates.tolist(), strict=True)),
        "preparation": dict(preparation),
        "coupling": surgeon["coupling_setting"],
        "surgeon_coupling_gain": surgeon["coupling_gain"],
        "surgeon_reaction_s": surgeon["reaction_s"],
        **settings,
    }
    return Recording(
        position=position,
        gripper=gripper,
        camera=camera,
        fs=fs,
        surgeon=surgeon["id"],
        expertise=surgeon["expertise"],
        task=task,
        name=f"{surgeon['id']}/{task}",
        metadata=metadata,
    )


# -- simulator v3: surgeons with traits, population-calibrated rates --------------------


def _v3_mechanisms(mechanisms):
    """v3's decision mechanisms (with the unprompted one coupling needs) and all mechanisms.

    Base rates exist for the named decision mechanisms of :data:`MECHANISMS` only.
    """
    decision = [m for m in mechanisms if m.kind == "decision" and m.weight > 0]
    unknown = [m.name for m in decision if type(m) is not MECHANISMS.get(m.name)]
    if unknown:
        raise ValueError(
            f"simulate_recordings(version=3) has population base rates only for the "
            f"mechanisms {sorted(_population.SCENARIO_WEIGHTS)}; got {unknown}. Use "
            "version=2, whose rates are calibrated per recording."
        )
    if not any(isinstance(m, Unprompted) for m in decision):
        decision.append(Unprompted(0.0))  # takes the share that coupling < 1 removes
    return decision, decision + [m for m in mechanisms if m.kind == "preparatory"]


def _v3_rates(decision, traits, coupling, level, task, population=None):
    """One surgeon's rate of each decision mechanism, for ``rates @ drives``.

    The intensity is ``sum_m b_m s_m (c g phi_m(t) + (1 - c g) mean_m)`` over the
    kinematic mechanisms plus ``b_u s_u`` (unprompted): ``b`` the population base rates
    of (level, task), scaled by the scenario's share of each mechanism over the share
    it was calibrated at; ``s`` the surgeon's sensitivities; ``c g`` the effective
    coupling. The kinematic part that coupling removes fires at the mechanism's
    population mean drive ``mean_m``, as unprompted re-views (as in v2, the removed
    shares move to unprompted), so a surgeon's expected count does not depend on c.
    ``population``: ``(base_rates, mean_drive)`` dicts, default the calibrated ones.
    """
    base, mean = population or (_population.BASE_RATES[(level, task)],
                                _population.MEAN_DRIVE[(level, task)])
    weights = np.array([m.weight for m in decision], dtype=float)
    weights /= weights.sum()
    c = coupling * traits["coupling_gain"]
    unprompted = next(i for i, m in enumerate(decision) if isinstance(m, Unprompted))
    rates = np.zeros(len(decision))
    for i, m in enumerate(decision):
        r = (base[m.name] * weights[i] / _population.SCENARIO_WEIGHTS[m.name]
             * traits["sensitivity"].get(m.name, 1.0))
        if m.kinematic:
            rates[i] += c * r
            rates[unprompted] += (1.0 - c) * r * mean[m.name]
        else:
            rates[i] += r
    return rates


def _v3_world(seed, n, fs, n_arms, level, task):
    """v3's world kinematics of one recording (motion time, with v2's headroom)."""
    n_motion = int(n * 1.25) + int(20 * fs)
    return _world_kinematics(np.random.RandomState(seed), n_motion, fs, level, n_arms,
                             motion=_MOTION_V3, work=_WORK_V3[task])


def _v3_surgeon(traits, surgeon_id, coupling):
    """The surgeon dict :func:`_camera_schedule` and :func:`_assemble` read."""
    return {"id": surgeon_id, "expertise": traits["expertise"],
            "reaction_s": traits["reaction_s"], "coupling_gain": traits["coupling_gain"],
            "coupling_setting": float(coupling),
            "coupling": coupling * traits["coupling_gain"],
            "press_lag_s": traits["press_lag_s"]}


def _v3_schedule(seed, n, fs, n_arms, task, traits, surgeon_id, coupling, camera_start,
                 decision, preparation, population=None, world=None):
    """The camera schedule of one v3 recording: returns (world, scene, surgeon, rates, out).

    The counts-only path of v3 (no Recording, no ceilings): the calibration script and
    the tests call it directly. ``world``: the recording's ``_v3_world`` (world,
    gripper, working point, since_subtask), drawn from ``seed`` when None; the first
    two arms' kinematics, which alone drive the camera, are the same for any
    ``n_arms >= 2``.
    """
    if world is None:
        world = _v3_world(seed, n, fs, n_arms, traits["expertise"], task)
    positions, _, working_point, since = world
    scene = _Scene(positions, working_point, since, decision, traits["parameters"], fs)
    surgeon = _v3_surgeon(traits, surgeon_id, coupling)
    rates = _v3_rates(decision, traits, coupling, traits["expertise"], task, population)
    out = _camera_schedule(np.random.RandomState(seed + 1), scene, fs, n, rates, surgeon,
                           camera_start, preparation)
    return world, scene, surgeon, rates, out


def _path_drives(scene, out):
    """Every decision mechanism's drive along a laid-out recording, for ``scene``'s surgeon.

    Recomputes what :func:`_camera_schedule` computed on its way, on the realised camera
    path and motion times of ``out``: each stretch between movements from the camera's
    resting position, restarting the mechanisms' causal filters there; 0 during
    movements. With the schedule's own surgeon it returns ``out["drives"]``.
    """
    n_real = out["tau"].size
    drives = np.zeros((len(scene.mechanisms), n_real))
    starts = np.concatenate([[0], out["ends"]]).astype(int)
    stops = np.concatenate([out["onsets"], [n_real]]).astype(int)
    for start, stop in zip(starts, stops, strict=True):
        if stop <= start:
            continue
        t = np.rint(out["tau"][start:stop]).astype(int)
        d = scene.drives(np.arange(t[0], t[-1] + 1), out["camera"][start])
        drives[:, start:stop] = d[:, t - t[0]]
    return drives


def _population_truth(rng, world, working_point, since, out, decision, mechanisms, level, task,
                      coupling, fs, spread, n_draws=_POPULATION_DRAWS):
    """The onset probability marginalised over the surgeon's traits (the population ceiling).

    ``n_draws`` surgeons are drawn from the level's population (``spread`` as the
    recording's); for each, the drives are recomputed on the realised camera path and
    kinematics (:func:`_path_drives`), the intensity from the base rates, and the onset
    probability with that surgeon's reaction-delay distribution; the probabilities are
    averaged. Returns (onset probability, mean intensity, mixture of the delay pmfs,
    the mixture's survival per segment: :func:`skcam.metrics.population_survival`).
    """
    n = out["tau"].size
    h, intensities, pmfs = np.zeros(n), np.zeros((n_draws, n)), []
    for d in range(n_draws):
        traits = draw_surgeon_traits(rng, level, mechanisms, spread)
        scene = _Scene(world, working_point, since, decision, traits["parameters"], fs)
        intensities[d] = _v3_rates(decision, traits, coupling, level, task) @ _path_drives(
            scene, out)
        pmf = _delay_pmf(traits["reaction_s"], fs)
        h += _onset_probability(intensities[d], out["onsets"], out["ends"], fs, pmf)
        pmfs.append(pmf)
    mixture = np.zeros(max(p.size for p in pmfs))
    for pmf in pmfs:
        mixture[: pmf.size] += pmf
    survival = population_survival(intensities, np.stack([out["onsets"], out["ends"]], axis=1),
                                   fs, pmfs)
    return h / n_draws, intensities.mean(axis=0), mixture / n_draws, survival


def _simulate_one_v3(seed, n, fs, n_arms, task, traits, surgeon_id, coupling, camera_start,
                     decision, mechanisms, preparation, spread):
    (world, gripper_m, working_point, since), _, surgeon, rates, out = _v3_schedule(
        seed, n, fs, n_arms, task, traits, surgeon_id, coupling, camera_start, decision,
        preparation)
    return _assemble_v3(seed, (world, gripper_m, working_point, since), out, rates, surgeon,
                        traits, task, decision, mechanisms, coupling, fs, spread, preparation,
                        camera_start)


def _assemble_v3(seed, world, out, rates, surgeon, traits, task, decision, mechanisms, coupling,
                 fs, spread, preparation, camera_start):
    """The Recording of a v3 schedule: :func:`_assemble` plus the traits and the population
    ground truth (``world``: positions, gripper, working point, sub-task clock)."""
    world, gripper_m, working_point, since = world
    level = traits["expertise"]
    h, lam, pmf, survival = _population_truth(
        np.random.RandomState(seed + 3), world, working_point, since, out, decision,
        mechanisms, level, task, coupling, fs, spread)
    names = [m.name for m in decision]
    return _assemble(seed, world, gripper_m, out, rates, surgeon, task, decision, preparation,
                     fs, {
                         "version": 3,
                         "surgeon_parameters": {k: dict(v)
                                                for k, v in traits["parameters"].items()},
                         "surgeon_sensitivity": dict(traits["sensitivity"]),
                         "base_rates": {k: _population.BASE_RATES[(level, task)][k]
                                        for k in names},
                         "trait_spread": spread,
                         "population_onset_probability": h,
                         "population_decision_intensity": lam,
                         "population_reaction_delay_pmf": pmf,
                         "population_survival": survival,
                         "population_draws": _POPULATION_DRAWS,
                         "movements_per_min": MOVEMENTS_PER_10_MIN[(level, task)] / 10.0,
                         "camera_start": camera_start,
                     })
