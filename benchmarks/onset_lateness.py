"""How late the camera-movement detector finds each onset, by kind of start.

Run: ``python benchmarks/onset_lateness.py [--seeds 0 1 2]`` (about a minute a seed).
For each kind of start it compares the detected onsets of
``skcam.labelling.detect_camera_movements`` with the true ones, for the detector's
``onset="speed"`` (the speed profile walked back to its local minimum, the detector
before onsets were located) and ``onset="located"`` (the default: a grid-search
two-phase regression of the displacement):

* ``v3 smooth``: ``simulate_recordings(random_state=seed)`` (minimum-jerk camera moves);
* ``v3 abrupt``: the same with ``camera_start="abrupt"`` (constant velocity from the
  first sample);
* ``overlay``: ``overlay_camera(..., scenario="independent")`` on the constructed
  kinematics of ``benchmarks/overlay_jigsaws.py`` (the negative control's camera);
* ``constant acceleration``: a profile no skcam simulator draws (a resting camera with
  the simulator's endpoint noise, then 0.2-0.6 s of constant acceleration to a cruise
  speed of 10-40 mm/s, then deceleration), so the method is not only fitted to
  minimum-jerk starts.

Lateness is the detected onset minus the true one, in samples at 50 Hz (positive:
late, so a positive window's last samples would lie inside the movement); for the end,
the detected end minus the true one (negative: early, so a window after the movement
could start inside its tail, where the instruments are still held). Each true
onset is matched with the nearest detected one within 25 samples. Writes ``--out``
(default ``benchmarks/results/onset_lateness.csv``) and its JSON sidecar.
"""

import argparse
import sys
from pathlib import Path

import numpy as np

from skcam import simulate_recordings
from skcam.datasets import overlay_camera
from skcam.labelling import detect_camera_movements

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import add_out_argument, write_results  # noqa: E402
from overlay_jigsaws import constructed_kinematics  # noqa: E402

#: Endpoint noise of the simulator's resting camera (skcam.datasets._simulator).
CAMERA_JITTER_M = 2e-5


def constant_acceleration_cameras(seed, n_recordings=8, duration=300.0, fs=50.0):
    """Camera trajectories with trapezoidal speed profiles, and their true onsets."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n_recordings):
        n = int(duration * fs)
        pos, onsets, ends, t, here = [], [], [], 0, np.zeros(3)
        while True:
            rest = int(rng.uniform(3.0, 12.0) * fs)
            ramp = int(rng.uniform(0.2, 0.6) * fs)
            cruise_speed = rng.uniform(0.010, 0.040)
            cruise = int(rng.uniform(0.2, 1.0) * fs)
            if t + rest + 2 * ramp + cruise >= n:
                pos.append(np.repeat(here[None], n - t, axis=0))
                break
            pos.append(np.repeat(here[None], rest, axis=0))
            t += rest
            direction = rng.normal(size=3)
            direction /= np.linalg.norm(direction)
            k = np.arange(1, ramp + 1)
            speed = np.concatenate([cruise_speed * k / ramp, np.full(cruise, cruise_speed),
                                    cruise_speed * (1 - k / ramp)])
            path = here + np.cumsum(speed / fs)[:, None] * direction
            onsets.append(t)
            pos.append(path)
            t += path.shape[0]
            ends.append(t)
            here = path[-1]
        camera = np.concatenate(pos) + rng.normal(0.0, CAMERA_JITTER_M, (n, 3))
        out.append((camera, np.asarray(onsets), fs, np.asarray(ends)))
    return out


def cameras(kind, seed):
    """(camera, true onsets, fs) of each recording of one kind of start."""
    if kind == "constant acceleration":
        return constant_acceleration_cameras(seed)
    if kind == "overlay":
        recs = overlay_camera(constructed_kinematics(random_state=seed), scenario="independent",
                              random_state=seed)
    else:
        recs = simulate_recordings(random_state=seed,
                                   camera_start="abrupt" if kind == "v3 abrupt" else "smooth")
    return [(r.camera, np.asarray(r.metadata["true_onsets"]), r.fs,
             np.asarray(r.metadata["true_ends"])) for r in recs]


def lateness(data, onset):
    """Lateness (samples) of every matched true onset, the count of missed ones, and the
    matched movements' end lateness (negative: the end found early)."""
    late, ends, missed = [], [], 0
    for camera, true, fs, true_ends in data:
        found = detect_camera_movements(camera, fs, onset=onset)
        for t, e in zip(true, true_ends, strict=True):
            d = found[:, 0] - t
            j = int(np.argmin(np.abs(d))) if d.size else -1
            if j >= 0 and abs(d[j]) <= 25:
                late.append(int(d[j]))
                ends.append(int(found[j, 1] - e))
            else:
                missed += 1
    return np.asarray(late), missed, np.asarray(ends)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    add_out_argument(parser, "onset_lateness")
    args = parser.parse_args(argv)
    rows = []
    for kind in ("v3 smooth", "v3 abrupt", "overlay", "constant acceleration"):
        data = [rec for seed in args.seeds for rec in cameras(kind, seed)]
        for onset in ("speed", "located"):
            late, missed, ends = lateness(data, onset)
            p5, med, p95 = np.percentile(late, [5, 50, 95])
            rows.append({
                "start": kind, "detector onset": onset,
                "true onsets": int(late.size + missed), "missed": missed,
                "median, samples": float(med), "5th pct": float(p5), "95th pct": float(p95),
                "latest": int(late.max()), "earliest": int(late.min()),
                "late (> 0)": float(np.mean(late > 0)), "within 1 sample": float(
                    np.mean(np.abs(late) <= 1)),
                "end: earliest": int(ends.min()), "end found early (< 0)": float(
                    np.mean(ends < 0)),
            })
            print("  ".join(f"{k}={v}" for k, v in rows[-1].items()), flush=True)
    write_results(args.out, rows, notes=(
        "Detected minus true onset (samples at 50 Hz; positive = late) of "
        "skcam.labelling.detect_camera_movements, onset='speed' (the speed profile's local "
        "minimum) vs onset='located' (two-phase regression of the displacement), per kind of "
        "camera start, pooled over the seeds."), seeds=args.seeds)


if __name__ == "__main__":
    main()
