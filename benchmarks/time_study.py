"""Time the study: the dry run's estimate beside the measured run of a preset.

Three modes, each writing one JSON file under ``benchmarks/results/`` (the command, the
versions, the machine with its CPU model and ``uptime`` load before and after, the date,
and the estimated and measured seconds)::

    # the dry run, then the real run (`skcam study`, a subprocess, timed like `time`)
    python benchmarks/time_study.py --preset quick --n-jobs 2
    # the dry run only (a preset too long to run here)
    python benchmarks/time_study.py --preset standard --n-jobs 2 --dry-run-only
    # each cell's CPU seconds beside its estimate, in this process, one cell at a time:
    # the first K cells of each (experiment, model) of the preset (all with --cells 0)
    python benchmarks/time_study.py --preset standard --cells 1

The estimate is the dry run's (:func:`skcam.study.dry_run`, as ``skcam study --dry-run``):
its total core-seconds, the time it projects on one core and the wall time it projects
for ``--n-jobs`` on an idle machine (:func:`skcam.study.plan_seconds`), with the fixed
development-CPU LSTM rate (``--no-calibration``) and with the rate calibrated on this
machine (the CLI's default). The real run measures wall seconds and the CPU seconds
(user + sys) of the process and its workers. On a shared machine the wall time grows
with the others' load (recorded before and after): there, compare the CPU seconds with
the one-core projection, and the wall time with the projection on an idle machine.
"""

import argparse
import json
import os
import platform
import resource
import subprocess
import sys
import tempfile
import time
from datetime import datetime, timezone
from pathlib import Path

RESULTS = Path(__file__).parent / "results"


def _run(cmd):
    try:
        return subprocess.run(cmd, capture_output=True, text=True, check=False,
                              timeout=60).stdout.strip()
    except (OSError, subprocess.TimeoutExpired):
        return ""


def machine():
    """CPU model, cores, memory and load of this machine, now."""
    model = ""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        model = platform.processor()
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        cores = os.cpu_count()
    return {"cpu_model": model or platform.machine(), "cores": cores,
            "cpu_count": os.cpu_count(), "platform": platform.platform(),
            "uptime": _run(["uptime"]), "loadavg": list(os.getloadavg())}


def versions():
    import numpy
    import sklearn
    import torch

    import skcam

    root = Path(__file__).resolve().parents[1]
    commit = _run(["git", "-C", str(root), "rev-parse", "HEAD"])
    dirty = bool(_run(["git", "-C", str(root), "status", "--porcelain", "--", "skcam"]))
    return {"skcam": skcam.__version__, "git_commit": commit, "git_dirty_skcam": dirty,
            "python": platform.python_version(), "numpy": numpy.__version__,
            "scikit-learn": sklearn.__version__, "torch": torch.__version__,
            "torch_cpu_capability": torch.backends.cpu.get_cpu_capability()}


def estimate(config, n_jobs, calibrated):
    """The dry run's plan and its totals (nominal or calibrated LSTM rate)."""
    from skcam.study import Throughput, calibrate, dry_run, plan_seconds

    start = time.perf_counter()
    throughput = calibrate(config) if calibrated else Throughput.nominal(config)
    plan = dry_run(config=config, throughput=throughput)
    seconds = time.perf_counter() - start
    by = {}
    for p in plan:
        by.setdefault(p["experiment"], [0, 0.0])
        by[p["experiment"]][0] += 1
        by[p["experiment"]][1] += p["seconds"]
    return plan, {"throughput": str(throughput), "dry_run_seconds": round(seconds, 2),
                  "cells": len(plan), "core_seconds": round(sum(v[1] for v in by.values()), 1),
                  "one_core_seconds": round(plan_seconds(plan, 1), 1),
                  "wall_seconds": round(plan_seconds(plan, n_jobs), 1),
                  "by_experiment": {k: {"cells": n, "core_seconds": round(s, 1)}
                                    for k, (n, s) in by.items()}}


def measure(preset, n_jobs, out):
    """``skcam study --preset P --n-jobs N`` from scratch: wall and CPU seconds."""
    cmd = [sys.executable, "-m", "skcam.cli", "study", "--preset", preset, "--n-jobs",
           str(n_jobs), "--out", str(out), "--no-resume", "--quiet"]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    done = subprocess.run(cmd, capture_output=True, text=True, check=False)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if done.returncode:
        sys.exit(f"{' '.join(cmd)} failed ({done.returncode}):\n{done.stderr[-4000:]}")
    report = (Path(out) / "report.md").read_text()
    return {"command": "skcam " + " ".join(cmd[3:]), "wall_seconds": round(wall, 1),
            "cpu_seconds": round(after.ru_utime - before.ru_utime
                                 + after.ru_stime - before.ru_stime, 1),
            "report_sections": sum(line.startswith("## ") for line in report.splitlines())}


def _key(cell):
    return json.dumps({k: cell[k] for k in sorted(cell)}, default=str)


def _timed(method, what, timing):
    """``method`` (an experiment's data or run) adding its CPU and wall seconds to
    ``timing[cell]``; the runner calls both in this process with n_jobs=1."""
    def wrapper(cell, *args):
        cpu, wall = time.process_time(), time.perf_counter()
        try:
            return method(cell, *args)
        finally:
            t = timing.setdefault(_key(cell), {"data": 0.0, "run": 0.0, "wall": 0.0})
            t[what] += time.process_time() - cpu
            t["wall"] += time.perf_counter() - wall
    return wrapper


def profile(config, per_model, experiments=None):
    """CPU seconds of each cell (its data and its fit), one at a time in this process,
    beside the dry run's estimate (calibrated, and nominal): the first ``per_model``
    cells of each (experiment, model) (every cell with 0)."""
    from skcam.study import EXPERIMENTS, Throughput, calibrate, dry_run, run_study, study_cells

    plan = dry_run(config=config, throughput=Throughput.nominal(config))
    calibrated = dry_run(config=config, throughput=calibrate(config))
    wanted, seen = [], {}
    for cell, p, q in zip(study_cells(config), plan, calibrated, strict=True):
        if experiments and cell["experiment"] not in experiments:
            continue
        key = (cell["experiment"], cell.get("model"))
        seen[key] = seen.get(key, 0) + 1
        if not per_model or seen[key] <= per_model:
            wanted.append((cell, (p["seconds"], q["seconds"])))
    rows = []
    for name in dict.fromkeys(c["experiment"] for c, _ in wanted):
        exp = EXPERIMENTS[name]
        cells = [(c, s) for c, s in wanted if c["experiment"] == name]
        timing = {}
        original = (exp.cells, exp.data, exp.run)

        exp.cells = lambda config, cells=cells: [
            {k: v for k, v in c.items() if k != "experiment"} for c, _ in cells]
        exp.data, exp.run = (_timed(exp.data, "data", timing),
                             _timed(exp.run, "run", timing))
        try:
            with tempfile.TemporaryDirectory() as out:
                run_study(config=config, out_dir=out, verbose=0, experiments=[name])
        finally:
            exp.cells, exp.data, exp.run = original
        for cell, est in cells:
            key = _key(cell)
            t = timing[key]
            rows.append({"experiment": name, "model": cell.get("model"), "cell": key,
                         "estimated_seconds": round(est[1], 2),
                         "estimated_nominal_seconds": round(est[0], 2),
                         "cpu_data_seconds": round(t["data"], 2),
                         "cpu_run_seconds": round(t["run"], 2),
                         "wall_seconds": round(t["wall"], 2)})
            print(f"{name:14s} {str(cell.get('model')):16s} est {est[1]:7.2f} s  cpu "
                  f"{t['data']:6.2f} + {t['run']:7.2f} s  wall {t['wall']:7.2f} s",
                  flush=True)
    return rows


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--preset", default="quick")
    parser.add_argument("--n-jobs", type=int, default=2)
    parser.add_argument("--dry-run-only", action="store_true",
                        help="estimate only; do not run the study")
    parser.add_argument("--cells", type=int, default=None, metavar="K",
                        help="profile the first K cells of each (experiment, model); 0: all")
    parser.add_argument("--experiments", nargs="+", default=None, metavar="NAME",
                        help="with --cells: only these experiments")
    parser.add_argument("--out", default=None, help="results JSON (default: under "
                        "benchmarks/results/)")
    args = parser.parse_args(argv)

    import warnings

    warnings.filterwarnings("ignore", category=RuntimeWarning)
    from skcam.study import PRESETS

    config = PRESETS[args.preset]
    mode = "profile" if args.cells is not None else (
        "dry_run" if args.dry_run_only else "run")
    result = {"script": "benchmarks/time_study.py",
              "command": "python benchmarks/time_study.py " + " ".join(
                  argv if argv is not None else sys.argv[1:]),
              "date": datetime.now(timezone.utc).isoformat(timespec="seconds"),
              "preset": args.preset, "n_jobs": args.n_jobs, "mode": mode,
              "versions": versions(), "machine_before": machine()}
    if mode == "profile":
        result["cells"] = profile(config, args.cells, args.experiments)
        est = sum(r["estimated_seconds"] for r in result["cells"])
        cpu = sum(r["cpu_data_seconds"] + r["cpu_run_seconds"] for r in result["cells"])
        result["summary"] = {"estimated_seconds": round(est, 1), "cpu_seconds": round(cpu, 1),
                             "ratio_cpu_to_estimate": round(cpu / est, 2) if est else None}
        print(json.dumps(result["summary"]))
    else:
        for calibrated in (False, True):
            _, totals = estimate(config, args.n_jobs, calibrated)
            result["estimate_calibrated" if calibrated else "estimate_nominal"] = totals
            print(f"dry run ({'calibrated' if calibrated else 'nominal'}): "
                  f"{totals['cells']} cells, {totals['core_seconds']:.0f} core-s, "
                  f"~{totals['wall_seconds']:.0f} s wall at n_jobs={args.n_jobs}",
                  flush=True)
        if mode == "run":
            with tempfile.TemporaryDirectory() as out:
                result["measured"] = measure(args.preset, args.n_jobs, out)
            m = result["measured"]
            m["ratio_wall_to_estimate"] = round(
                m["wall_seconds"] / result["estimate_calibrated"]["wall_seconds"], 2)
            # CPU seconds do not grow with the others' load as wall seconds do: beside
            # the estimate on one core (cells and serial work, no workers)
            m["ratio_cpu_to_one_core_estimate"] = round(
                m["cpu_seconds"] / result["estimate_calibrated"]["one_core_seconds"], 2)
            print(f"measured: {m['wall_seconds']:.0f} s wall, {m['cpu_seconds']:.0f} CPU s "
                  f"({m['report_sections']} report sections)", flush=True)
        result["machine_after"] = machine()
    path = Path(args.out) if args.out else RESULTS / f"time_study_{args.preset}_{mode}.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(result, indent=1) + "\n")
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
