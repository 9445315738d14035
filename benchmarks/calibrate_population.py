"""Calibrate simulator v3's base rates once, over a large synthetic population of surgeons.

Run: ``python benchmarks/calibrate_population.py [--surgeons 400] [--write-module]``.

For each expertise level, ``--surgeons`` surgeons are drawn from the level's population
(:func:`skcam.datasets.draw_surgeon_traits`, spread 1) and each performs both tasks
(10 min at 50 Hz, 3 arms, default scenario, coupling 1, smooth camera starts: the
default data set's settings), the traits kept across the tasks as in
``simulate_recordings(version=3)``. The base rate ``b_m`` of each decision mechanism m
per (level, task) is then set so that the *expected* number of movements m causes,
averaged over the population, is its share ``w_m`` of the paper's mean count
(:data:`skcam.datasets.MOVEMENTS_PER_10_MIN`): ``b_m = w_m N / mean_i A_im``, with
``A_im`` the integral of ``s_im phi_im(t)`` over recording i's decision-eligible
samples (``s`` the surgeon's sensitivity, ``phi`` the drive). The drives depend on the
camera path, which depends on the rates, so the rates are iterated (``--passes``,
over-relaxed by 1.5 for the first three as in v2's per-recording calibration, then plain
fixed-point steps) from an unprompted-only first pass. ``MEAN_DRIVE[m]`` (the population
mean drive per unit sensitivity over eligible time) is what the share that
``coupling < 1`` removes fires at.

Seeds: surgeon i of level l draws its traits from ``RandomState(SEED0 + 10 * (i + P l))``
and its recordings from seeds ``SEED0 + 10 * (i + P l) + 1, + 5`` (each recording uses
its seed and the next three), ``SEED0 = 10**6``: disjoint from the tests' seeds (below
10**6 or from 2 * 10**6). The world kinematics are cached as float32 between passes
(memory; relative differences of 1e-7 in the drives).

A last pass, with the final rates, measures the realised counts: their mean per
(level, task) beside the paper's, the between-surgeon standard deviation and CV, the
CV of the expected counts (without the Poisson noise), and each mechanism's share.
Writes ``--out`` (default ``benchmarks/results/calibrate_population.csv``) and, with
``--write-module``, ``skcam/datasets/_population.py``. About 15 min at 400 surgeons (one core).
400 surgeons per level: the between-surgeon CV of the counts is up to ~0.6, so the
population mean is known to about 0.6 / sqrt(400) = 3 %.
"""

import argparse
import datetime
import shlex
import sys
from pathlib import Path

import numpy as np

from skcam.datasets import MOVEMENTS_PER_10_MIN, TASKS, default_scenario, draw_surgeon_traits
from skcam.datasets import _simulator as sim
from skcam.datasets._population import SCENARIO_WEIGHTS

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import add_out_argument, write_results  # noqa: E402

SEED0 = 10**6
LEVELS = ("expert", "novice")
FS, DURATION, N_ARMS, RELAX, RELAXED_PASSES = 50.0, 600.0, 3, 1.5, 3
MODULE = Path(__file__).resolve().parents[1] / "skcam" / "datasets" / "_population.py"


def _population(n_surgeons):
    """Every calibration recording's traits, seed and cached world kinematics."""
    decision, mechanisms = sim._v3_mechanisms(default_scenario())
    n = int(round(DURATION * FS))
    recs = []
    for li, level in enumerate(LEVELS):
        for i in range(n_surgeons):
            base = SEED0 + 10 * (i + n_surgeons * li)
            traits = draw_surgeon_traits(np.random.RandomState(base), level, mechanisms)
            for ti, task in enumerate(TASKS):
                seed = base + 1 + 4 * ti
                world, _, wp, since = sim._v3_world(seed, n, FS, N_ARMS, level, task)
                recs.append({"level": level, "task": task, "seed": seed, "traits": traits,
                             "id": f"{level[0].upper()}{i}",
                             "world": tuple(None if a is None else a.astype(np.float32)
                                            for a in (world[:, :2], None, wp, since))})
        print(f"{level}: {n_surgeons} surgeons' kinematics drawn", flush=True)
    return decision, n, recs


def _run(rec, decision, n, population):
    world = tuple(None if a is None else a.astype(float) for a in rec["world"])
    _, _, _, rates, out = sim._v3_schedule(rec["seed"], n, FS, N_ARMS, rec["task"],
                                           rec["traits"], rec["id"], 1.0, "smooth", decision,
                                           {}, population, world=world)
    eligible = out["eligible"]
    s = np.array([rec["traits"]["sensitivity"][m.name] for m in decision])
    integral = out["drives"][:, eligible].sum(axis=1) / FS  # A without the sensitivity
    return {"A": s * integral, "S": s * eligible.sum() / FS,
            "expected": float((rates @ out["drives"])[eligible].sum() / FS),
            "count": int(out["onsets"].size), "causes": out["causes"]}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--surgeons", type=int, default=400, help="surgeons per level")
    parser.add_argument("--passes", type=int, default=8, help="calibration passes")
    parser.add_argument("--write-module", action="store_true",
                        help=f"write the constants to {MODULE.relative_to(MODULE.parents[2])}")
    add_out_argument(parser, "calibrate_population")
    args = parser.parse_args(argv)
    decision, n, recs = _population(args.surgeons)
    names = [m.name for m in decision]
    weights = np.array([SCENARIO_WEIGHTS[k] for k in names])
    kinematic = np.array([m.kinematic for m in decision])
    cells = [(level, task) for level in LEVELS for task in TASKS]
    targets = {c: MOVEMENTS_PER_10_MIN[c] * DURATION / 600.0 for c in cells}
    # First pass: unprompted re-views only, at a rate that leaves time for the movements
    # (~1.7 s each): a realistic camera path to measure the drives on.
    base = {}
    for c in cells:
        per_s = targets[c] / DURATION
        base[c] = np.where(kinematic, 0.0, per_s / max(0.05, 1.0 - per_s * 1.7))
    mean = {c: np.zeros(len(names)) for c in cells}
    history = []
    for p in range(args.passes + 1):
        results = {c: [] for c in cells}
        for rec in recs:
            c = (rec["level"], rec["task"])
            population = (dict(zip(names, base[c], strict=True)),
                          dict(zip(names, mean[c], strict=True)))
            results[c].append(_run(rec, decision, n, population))
        summary = {c: float(np.mean([r["count"] for r in results[c]]) / targets[c])
                   for c in cells}
        history.append({f"{c[0]}/{c[1]}": v for c, v in summary.items()})
        print(f"pass {p}: mean count / paper " + ", ".join(
            f"{c[0]} {c[1]} {v:.3f}" for c, v in summary.items()), flush=True)
        if p == args.passes:
            break
        for c in cells:
            a = np.mean([r["A"] for r in results[c]], axis=0)
            s = np.mean([r["S"] for r in results[c]], axis=0)
            wanted = weights * targets[c] / np.maximum(a, 1e-12)
            # Over-relaxed while far off, then plain fixed-point steps: over-relaxation
            # near the fixed point made the last passes oscillate by +-5 %.
            relax = np.where(base[c] > 0, RELAX if p < RELAXED_PASSES else 1.0, 1.0)
            base[c] = np.where(base[c] > 0,
                               base[c] * (wanted / np.maximum(base[c], 1e-300)) ** relax, wanted)
            mean[c] = a / s
    rows = []
    for c in cells:
        counts = np.array([r["count"] for r in results[c]], float)
        expected = np.array([r["expected"] for r in results[c]])
        causes = np.concatenate([r["causes"] for r in results[c]])
        share = {k: float(np.mean(causes == i)) for i, k in enumerate(names)}
        row = {"level": c[0], "task": c[1], "surgeons": len(counts),
               "paper mean / 10 min": MOVEMENTS_PER_10_MIN[c],
               "simulated mean": round(float(counts.mean()), 2),
               "ratio to paper": round(float(counts.mean() / targets[c]), 3),
               "sd": round(float(counts.std(ddof=1)), 2),
               "CV of counts": round(float(counts.std(ddof=1) / counts.mean()), 3),
               "CV of expected counts": round(float(expected.std(ddof=1) / expected.mean()), 3),
               "min": int(counts.min()), "max": int(counts.max())}
        row.update({f"share {k}": round(v, 3) for k, v in share.items()})
        row.update({f"base rate {k}": float(f"{b:.6g}") for k, b in zip(names, base[c],
                                                                        strict=True)})
        rows.append(row)
        print(" | ".join(f"{k}: {v}" for k, v in row.items()), flush=True)
    # Both tasks of a surgeon together: the CV of a surgeon's total count per level.
    for level in LEVELS:
        per = [np.array([r["count"] for r in results[(level, t)]], float) for t in TASKS]
        total = per[0] + per[1]
        corr = float(np.corrcoef(per[0], per[1])[0, 1])
        print(f"{level}: CV of a surgeon's total over both tasks "
              f"{total.std(ddof=1) / total.mean():.3f}; correlation between a surgeon's two "
              f"tasks {corr:.3f}", flush=True)
        rows_level = {"level": level, "cv_total": float(total.std(ddof=1) / total.mean()),
                      "task_correlation": corr}
        history.append(rows_level)
    write_results(args.out, rows,
                  notes="simulator v3's population calibration: realised camera-movement "
                        "counts per (level, task) over the calibration population with the "
                        "final base rates (spread 1, coupling 1, 10-min recordings)",
                  surgeons_per_level=args.surgeons, passes=args.passes, seed0=SEED0,
                  history=history,
                  base_rates={f"{c[0]}/{c[1]}": dict(zip(names, base[c].tolist(),
                                                         strict=True)) for c in cells},
                  mean_drive={f"{c[0]}/{c[1]}": dict(zip(names, mean[c].tolist(),
                                                         strict=True)) for c in cells})
    if args.write_module:
        _write_module(names, cells, base, mean, args)


def _write_module(names, cells, base, mean, args):
    command = shlex.join(["python", "benchmarks/calibrate_population.py", *sys.argv[1:]])
    date = datetime.datetime.now(datetime.timezone.utc).date().isoformat()

    def table(values):
        lines = []
        for c in cells:
            inner = ", ".join(f"{k!r}: {v!r}" for k, v in zip(names, values[c].tolist(),
                                                                strict=True))
            lines.append(f"    ({c[0]!r}, {c[1]!r}): {{{inner}}},")
        return "\n".join(lines)

    text = f'''"""Simulator v3's population calibration: base rates per mechanism per (level, task).

Written by ``benchmarks/calibrate_population.py`` (its docstring says how); do not edit by
hand. Its measured counts are in ``benchmarks/results/calibrate_population.csv``.
"""

# Command: {command}
# Date: {date}
# Population: {args.surgeons} surgeons per level, both tasks each, {args.passes} passes.

#: The normalised scenario weights the base rates were calibrated for (the default).
SCENARIO_WEIGHTS = {SCENARIO_WEIGHTS!r}
#: Base rate b_m (per second per unit drive and unit sensitivity) per (level, task).
BASE_RATES = {{
{table(base)}
}}
#: Population mean drive per unit sensitivity over decision-eligible time, per
#: (level, task): the rate per unit base rate at which the share coupling < 1 removes
#: from a kinematic mechanism fires as unprompted re-views.
MEAN_DRIVE = {{
{table(mean)}
}}
'''
    MODULE.write_text(text)
    print(f"wrote {MODULE}", flush=True)


if __name__ == "__main__":
    main()
