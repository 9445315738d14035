"""Kinematic and camera statistics of recordings, to compare data sets with published figures."""

import numpy as np
from scipy import signal

from ._movements import detect_camera_movements

#: The published figures :func:`describe_recordings` measures (DESIGN.md section 3):
#: JIGSAWS bench-top da Vinci kinematics for the instruments, the paper for the camera.
PUBLISHED_FIGURES = {
    "tip_speed_median_mm_s": "5-7 (public JIGSAWS copy: experts 5.2, novices 4.9)",
    "tip_speed_p95_mm_s": "38",
    "idle_fraction": "0.37 (< 5 mm/s)",
    "speed_power_below_3hz": "0.95",
    "speed_half_power_hz": "0.35",
    "workspace_span_cm": "4-6 per axis",
    "tip_distance_cm": "4-10",
    "gripper_range_rad": "-1.3 to 0.55",
    "gripper_cycles_per_min": "~5",
    "camera_movements_per_10_min": "experts 35 / 57, novices 10 / 24 (two tasks)",
}


def describe_recordings(recordings, *, working_arms=(0, 1), movement_kwargs=None):
    """Measure the figures the built-in simulator is grounded on, for any recordings.

    Instrument speeds are computed from the tool-tip positions in the world frame
    (camera frame + camera position), excluding camera movements, for the working arms
    (JIGSAWS has two tool tips). Camera movements are detected with
    :func:`detect_camera_movements`, as the labeller does.

    Parameters
    ----------
    recordings : iterable of Recording
        The recordings to describe.
    working_arms : tuple of int, default=(0, 1)
        Arms whose tool tips are measured (0-based).
    movement_kwargs : dict, default=None
        Passed to :func:`detect_camera_movements`.

    Returns
    -------
    figures : dict
        ``tip_speed_median_mm_s`` (overall, and ``..._expert`` / ``..._novice`` when
        present), ``tip_speed_p95_mm_s``, ``idle_fraction``, ``speed_power_below_3hz``,
        ``speed_half_power_hz`` (medians over recordings), ``workspace_span_cm`` (1st-99th
        percentile range per axis, mean over axes and recordings), ``tip_distance_cm``,
        ``gripper_range_rad``, ``gripper_cycles_per_min``, ``camera_movement_s`` (median
        duration) and ``camera_movements_per_10_min`` keyed by ``(expertise, task)``.

    See Also
    --------
    PUBLISHED_FIGURES : The figures to compare with.

    Examples
    --------
    >>> from skcam.datasets import simulate_recordings
    >>> from skcam.labelling import describe_recordings
    >>> recs = simulate_recordings(n_experts=1, n_novices=1, duration=120.0, random_state=0)
    >>> figures = describe_recordings(recs)
    >>> 2 < figures["tip_speed_median_mm_s"] < 15
    True
    """
    recordings = list(recordings)
    if not recordings:
        raise ValueError("describe_recordings needs at least one Recording.")
    arms = list(working_arms)
    speeds = {"all": [], "expert": [], "novice": []}
    power3, half, spans, dists, grip_lo, grip_hi, cycles, durations = ([] for _ in range(8))
    per_10 = {}
    for rec in recordings:
        if max(arms) >= rec.n_arms:
            raise ValueError(f"working_arms={working_arms} but {rec.name!r} has {rec.n_arms} arms.")
        moves = detect_camera_movements(rec.camera, rec.fs, **(movement_kwargs or {}))
        moving = np.zeros(rec.n_samples, dtype=bool)
        for start, end in moves:
            moving[start:end] = True
        world = rec.position[:, arms] + rec.camera[:, None, :]
        speed = np.linalg.norm(np.gradient(world, 1.0 / rec.fs, axis=0), axis=2) * 1000.0
        free = speed[~moving].ravel()
        speeds["all"].append(free)
        speeds.setdefault(rec.expertise, []).append(free)
        s = speed[:, 0] - speed[:, 0].mean()
        f, p = signal.welch(s, fs=rec.fs, nperseg=min(2048, rec.n_samples))
        cum = np.cumsum(p) / p.sum()
        power3.append(float(cum[np.searchsorted(f, 3.0, side="right") - 1]))
        half.append(float(f[np.searchsorted(cum, 0.5)]))
        spans.append(np.mean(np.percentile(world, 99, axis=0) - np.percentile(world, 1, axis=0))
                     * 100)
        if len(arms) >= 2:
            dists.append(np.median(np.linalg.norm(world[:, 0] - world[:, 1], axis=1)) * 100)
        g = rec.gripper[:, arms]
        grip_lo.append(g.min())
        grip_hi.append(g.max())
        closings = np.sum(np.diff((g < -0.3).astype(int), axis=0) == 1, axis=0)
        cycles.append(float(np.mean(closings)) / (rec.duration / 60))
        durations.extend((moves[:, 1] - moves[:, 0]) / rec.fs)
        per_10.setdefault((rec.expertise, rec.task), []).append(len(moves) * 600.0 / rec.duration)
    pooled = np.concatenate(speeds["all"])
    out = {
        "tip_speed_median_mm_s": float(np.median(pooled)),
        "tip_speed_p95_mm_s": float(np.percentile(pooled, 95)),
        "idle_fraction": float(np.mean(pooled < 5.0)),
        "speed_power_below_3hz": float(np.median(power3)),
        "speed_half_power_hz": float(np.median(half)),
        "workspace_span_cm": float(np.mean(spans)),
        "tip_distance_cm": float(np.median(dists)) if dists else float("nan"),
        "gripper_range_rad": (float(np.min(grip_lo)), float(np.max(grip_hi))),
        "gripper_cycles_per_min": float(np.median(cycles)),
        "camera_movement_s": float(np.median(durations)) if durations else float("nan"),
        "camera_movements_per_10_min": {k: float(np.mean(v)) for k, v in sorted(per_10.items())},
    }
    for level in ("expert", "novice"):
        if speeds.get(level):
            out[f"tip_speed_median_mm_s_{level}"] = float(np.median(np.concatenate(speeds[level])))
    return out
