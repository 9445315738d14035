"""The figures the built-in simulator is grounded on, measured, beside the published ones.

Run: ``python benchmarks/simulator_grounding.py [--seeds 0 1 2 3 4] [--version 2]``.
Simulates the default data set (7 surgeons x 2 tasks, 10 min at 50 Hz; simulator v3's
surgeons with traits by default, ``--version 2`` for the earlier simulator) at each seed,
measures it with :func:`skcam.labelling.describe_recordings` and writes one row per
figure: the mean over the seeds (and the range when there are several), beside
:data:`skcam.labelling.PUBLISHED_FIGURES` (the paper, JIGSAWS; sources in the simulator's
docstrings). The share of each movement cause comes from the recordings' metadata.
About 10 s per seed.

Writes ``--out`` (default ``benchmarks/results/simulator_grounding.csv`` for v2,
``simulator_grounding_v3.csv`` for v3) and its JSON sidecar (command, versions, machine,
date, every seed's figures). With v3 the counts vary between surgeons (their traits), so
the counts rows scatter more than v2's, whose rates are calibrated per recording.

``--jigsaws PATH [PATH ...]`` measures real recordings instead, beside the simulator in
the same run: JIGSAWS task folders (``skcam.io.read_jigsaws``, 30 Hz as recorded, levels
from the meta files; a trial missing from them takes its surgeon's level, JIGSAWS giving
one level per surgeon; unreadable trials are skipped with a warning). For each source
(JIGSAWS per task and all tasks pooled; the simulator, ``--version``, every seed's
recordings pooled), level and surgeon, :func:`describe_recordings`' tool-tip speed
figures (the same definition as the simulator's rows above: the norm of the
position's gradient, both tool tips, outside camera movements; median, 95th
percentile, share below 5 mm/s), and the median speed of JIGSAWS's own velocity
columns beside it. Writes ``--out`` (default ``benchmarks/results/jigsaws_grounding.csv``)
and its sidecar. About 30 s for the public copy's three task folders.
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
from _common import (  # noqa: E402
    LEVELS,
    RESULTS,
    add_out_argument,
    fmt,
    surgeon_levels,
    with_levels,
    write_results,
)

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


def speed_row(source, task, level, surgeon, recordings):
    """The tool-tip speed figures of ``recordings`` (describe_recordings'), one row."""
    figures = describe_recordings(recordings)
    # JIGSAWS records the tool tips' linear velocity too: its speed, for comparison
    velocity = [np.linalg.norm(r.velocity, axis=2).ravel() for r in recordings
                if r.velocity is not None]
    return {"source": source, "task": task, "level": level, "surgeon": surgeon,
            "surgeons": len({r.surgeon for r in recordings}), "recordings": len(recordings),
            "minutes": fmt(sum(r.duration for r in recordings) / 60, 1),
            "speed median (mm/s)": fmt(figures["tip_speed_median_mm_s"], 2),
            "speed p95 (mm/s)": fmt(figures["tip_speed_p95_mm_s"], 1),
            "share < 5 mm/s": fmt(figures["idle_fraction"], 3),
            "velocity columns, median (mm/s)": (
                fmt(1000 * float(np.median(np.concatenate(velocity))), 2) if velocity
                else "")}


def speed_rows(source, task, recordings, *, per_surgeon):
    """Rows per level (all levels pooled first) and, if asked, per surgeon."""
    rows = [speed_row(source, task, "all", "all", recordings)]
    by_level = {}
    for rec in recordings:
        by_level.setdefault(rec.expertise, []).append(rec)
    for level in [lv for lv in (*LEVELS, "unknown") if lv in by_level]:
        rows.append(speed_row(source, task, level, "all", by_level[level]))
    if "expert" in by_level and "novice" in by_level:
        e, n = (float(rows[[r["level"] for r in rows].index(lv)]["speed median (mm/s)"])
                for lv in ("expert", "novice"))
        print(f"  {source}, {task}: median speed experts / novices {e:.2f} / {n:.2f} mm/s, "
              f"ratio {e / n:.2f}", flush=True)
    if per_surgeon:
        for surgeon in sorted({r.surgeon for r in recordings}):
            mine = [r for r in recordings if r.surgeon == surgeon]
            rows.append(speed_row(source, task, mine[0].expertise, surgeon, mine))
    return rows


def jigsaws_grounding(args):
    """--jigsaws: real recordings' speed figures beside the simulator's, one table."""
    from skcam.io import read_jigsaws

    by_task = {}
    for path in args.jigsaws:
        for rec in read_jigsaws(path):
            by_task.setdefault(rec.task, []).append(rec)
    everything = [r for recs in by_task.values() for r in recs]
    levels = surgeon_levels(everything)
    missing = sorted(s for s, level in levels.items() if level is None)
    if missing:
        raise SystemExit(f"surgeons {missing} have no level in any meta file")
    rows = []
    for task, recs in sorted(by_task.items()):
        rows += speed_rows("JIGSAWS", task, with_levels(recs, levels), per_surgeon=True)
    rows += speed_rows("JIGSAWS", "all tasks", with_levels(everything, levels),
                       per_surgeon=True)
    from dataclasses import replace

    # every seed draws new surgeons: named apart, so that they count apart
    simulated = [replace(r, surgeon=f"{seed}/{r.surgeon}") for seed in args.seeds
                 for r in simulate_recordings(random_state=seed, version=args.version)]
    rows += speed_rows(f"simulator v{args.version}", "all tasks", simulated,
                       per_surgeon=False)
    for row in rows:
        if row["surgeon"] == "all":
            print(" | ".join(str(v) for v in row.values()))
    counts = {task: len(recs) for task, recs in by_task.items()}
    write_results(args.out, rows,
                  notes="Tool-tip speed of the two working tool tips (describe_recordings: "
                        "norm of the gradient of the positions, outside camera movements) "
                        "per source, task, level and surgeon; JIGSAWS at 30 Hz with levels "
                        "from the meta files (one per surgeon), the simulator "
                        f"(simulate_recordings(random_state=seed, version={args.version}), "
                        f"seeds {args.seeds}) at 50 Hz, every seed's recordings pooled; "
                        "'velocity columns': JIGSAWS's recorded tool-tip linear velocity",
                  data=[str(p) for p in args.jigsaws], recordings_per_task=counts,
                  surgeon_levels=levels, seeds=args.seeds, version=args.version)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    parser.add_argument("--version", type=int, choices=(2, 3), default=None,
                        help="simulator version (simulate_recordings(version=...)); "
                             "default 3, simulate_recordings' own")
    parser.add_argument("--jigsaws", type=Path, nargs="+", default=None, metavar="PATH",
                        help="JIGSAWS task folders: their speed figures beside the "
                             "simulator's (writes jigsaws_grounding.csv)")
    add_out_argument(parser, "simulator_grounding")
    args = parser.parse_args(argv)
    if args.version is None:
        args.version = 3
    if args.jigsaws is not None:
        if args.out == RESULTS / "simulator_grounding.csv":
            args.out = RESULTS / "jigsaws_grounding.csv"
        warnings.filterwarnings("ignore", category=RuntimeWarning)
        return jigsaws_grounding(args)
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
