"""The figures the built-in simulator is grounded on, measured, beside the published ones.

Run: ``python benchmarks/simulator_grounding.py [--seeds 0 1 2 3 4] [--version 2]``.
Simulates the default data set (7 surgeons x 2 tasks, 10 min at 50 Hz; simulator v2 by
default, ``--version 3`` for v3's surgeons with traits) at each seed,
measures it with :func:`skcam.labelling.describe_recordings` and writes one row per
figure: the mean over the seeds (and the range when there are several), beside
:data:`skcam.labelling.PUBLISHED_FIGURES` (the paper, JIGSAWS; sources in the simulator's
docstrings). The share of each movement cause comes from the recordings' metadata.
About 10 s per seed.

Writes ``--out`` (default ``benchmarks/results/simulator_grounding.csv`` for v2,
``simulator_grounding_v3.csv`` for v3) and its JSON sidecar (command, versions, machine,
date, every seed's figures). With v3 the counts vary between surgeons (their traits), so
the counts rows scatter more than v2's, whose rates are calibrated per recording.
"""

import argparse
import sys
import warnings
from collections import Counter
from pathlib import Path

import numpy as np

from skcam.datasets import simulate_recordings
from skcam.labelling import PUBLISHED_FIGURES, describe_recordings

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import RESULTS, add_out_argument, write_results  # noqa: E402

LABELS = {
    "tip_speed_median_mm_s": ("tool-tip speed, median", "mm/s"),
    "tip_speed_median_mm_s_expert": ("tool-tip speed, median, experts", "mm/s"),
    "tip_speed_median_mm_s_novice": ("tool-tip speed, median, novices", "mm/s"),
    "tip_speed_p95_mm_s": ("tool-tip speed, 95th percentile", "mm/s"),
    "idle_fraction": ("near-idle share (< 5 mm/s)", ""),
    "speed_power_below_3hz": ("speed power below 3 Hz", ""),
    "speed_half_power_hz": ("half of the speed power below", "Hz"),
    "workspace_span_cm": ("workspace span per axis", "cm"),
    "tip_distance_cm": ("tool-tip distance", "cm"),
    "gripper_cycles_per_min": ("gripper cycles", "/min"),
    "camera_movement_s": ("camera movement duration, median", "s"),
}


def _flatten(figures):
    """describe_recordings' dict as {row name: float}."""
    out = {}
    for key, value in figures.items():
        if key == "camera_movements_per_10_min":
            for (expertise, task), n in sorted(value.items()):
                out[f"camera movements / 10 min, {expertise}s, {task}"] = (float(n), "")
        elif key == "gripper_range_rad":
            out["gripper range, lower"] = (float(value[0]), "rad")
            out["gripper range, upper"] = (float(value[1]), "rad")
        else:
            label, unit = LABELS.get(key, (key, ""))
            out[label] = (float(value), unit)
    return out


def _published(label):
    for key, (name, _) in LABELS.items():
        if name == label:
            return PUBLISHED_FIGURES.get(key, "")
    if label.startswith("camera movements"):
        return PUBLISHED_FIGURES["camera_movements_per_10_min"]
    if label.startswith("gripper range"):
        return PUBLISHED_FIGURES["gripper_range_rad"]
    return ""


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    parser.add_argument("--version", type=int, choices=(2, 3), default=2,
                        help="simulator version (simulate_recordings(version=...))")
    add_out_argument(parser, "simulator_grounding")
    args = parser.parse_args(argv)
    if args.version == 3 and args.out == RESULTS / "simulator_grounding.csv":
        args.out = RESULTS / "simulator_grounding_v3.csv"
    warnings.filterwarnings("ignore", category=RuntimeWarning)
    per_seed, causes, counts = [], Counter(), {}
    for seed in args.seeds:
        recs = simulate_recordings(random_state=seed, version=args.version)
        per_seed.append(_flatten(describe_recordings(recs)))
        for rec in recs:
            causes.update(rec.metadata.get("movement_causes", []))
            # Each recording's simulated count per 10 min: a surgeon's count in a task.
            n = len(rec.metadata.get("movement_causes", []))
            key = (rec.expertise, rec.task)
            counts.setdefault(key, []).append(n * 600.0 * rec.fs / rec.n_samples)
        print(f"seed {seed}: done", flush=True)
    rows = []
    for label, (_, unit) in per_seed[0].items():
        values = np.array([s[label][0] for s in per_seed if label in s])
        spread = (f"{values.min():.3g} … {values.max():.3g}" if len(values) > 1 else "")
        rows.append({"figure": label, "unit": unit, "simulator, mean over seeds":
                     f"{values.mean():.3g}", "range over seeds": spread,
                     "published": _published(label)})
    # Between-surgeon spread of the counts, every seed's surgeons pooled: v2 gives every
    # surgeon of a level the same expected count (Poisson spread only), v3 lets the
    # surgeon's traits and work move it.
    for (level, task), values in sorted(counts.items()):
        values = np.asarray(values)
        rows.append({"figure": f"camera movements / 10 min, between-surgeon CV, {level}s, "
                               f"{task}", "unit": "",
                     "simulator, mean over seeds": f"{values.std(ddof=1) / values.mean():.3g}",
                     "range over seeds": f"counts {values.min():.3g} … {values.max():.3g}, "
                                         f"{values.size} surgeons", "published": ""})
    total = sum(causes.values())
    for cause, n in causes.most_common():
        rows.append({"figure": f"movement cause: {cause}", "unit": "share",
                     "simulator, mean over seeds": f"{n / total:.2f}", "range over seeds": "",
                     "published": ""})
    for row in rows:
        print(" | ".join(row.values()))
    write_results(args.out, rows,
                  notes=f"describe_recordings(simulate_recordings(random_state=seed, "
                        f"version={args.version})) for each seed; published figures from "
                        "skcam.labelling.PUBLISHED_FIGURES",
                  seeds=args.seeds, version=args.version, per_seed=per_seed,
                  counts_per_10_min={f"{k[0]}/{k[1]}": v for k, v in counts.items()},
                  causes=dict(causes))


if __name__ == "__main__":
    main()
