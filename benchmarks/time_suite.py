"""Wall time of the README's test command on this machine, and its slowest tests.

    python benchmarks/time_suite.py            # python -m pytest -n auto, as the README
    python benchmarks/time_suite.py -- -x      # extra pytest arguments after --

Runs the suite in a subprocess and writes ``benchmarks/results/suite_timing.csv`` (one
row: wall time, closing counts, load average before and after; the sidecar holds the
provenance, the failures and the 15 slowest tests) and ``suite_slowest.csv``. The
target (issue 20) is <= 6 min on the 2-core machine.
"""

import argparse
import os
import re
import subprocess
import sys
import time
from pathlib import Path

from _common import RESULTS, write_results

ROOT = Path(__file__).resolve().parents[1]


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("pytest_args", nargs="*", help="extra pytest arguments (after --)")
    args = parser.parse_args(argv)
    command = [sys.executable, "-m", "pytest", "-n", "auto", "-q", "-p", "no:cacheprovider",
               "--durations=15", *args.pytest_args]
    before = [round(v, 2) for v in os.getloadavg()]
    start = time.perf_counter()
    run = subprocess.run(command, cwd=ROOT, capture_output=True, text=True)
    seconds = time.perf_counter() - start
    after = [round(v, 2) for v in os.getloadavg()]
    out = run.stdout
    closing = [line.strip("= ") for line in out.splitlines() if re.search(r"\d+ passed", line)]
    failed = re.findall(r"^(?:FAILED|ERROR) (\S+)", out, re.M)
    slowest = [{"seconds": float(s), "phase": p, "test": t} for s, p, t in
               re.findall(r"^(\d+\.\d+)s (call|setup|teardown)\s+(\S+)$", out, re.M)]
    pytest_command = "python -m pytest -n auto" + "".join(f" {a}" for a in args.pytest_args)
    write_results(RESULTS / "suite_timing.csv", [{
        "command": pytest_command, "wall, min": f"{seconds / 60:.1f}",
        "result": closing[-1] if closing else f"exit code {run.returncode}",
        "cores": len(os.sched_getaffinity(0)),
        "load before (1/5/15 min)": " / ".join(f"{v:.1f}" for v in before),
        "load after": " / ".join(f"{v:.1f}" for v in after)}],
        notes="The README's test command on this machine, from a warm venv.",
        exit_code=run.returncode, seconds=round(seconds, 1), failed=failed)
    write_results(RESULTS / "suite_slowest.csv",
                  [{"test": r["test"], "phase": r["phase"], "seconds": f"{r['seconds']:.1f}"}
                   for r in slowest] or [{"test": "", "phase": "", "seconds": ""}],
                  notes=f"The slowest tests of `{pytest_command}` (pytest --durations).")
    print(f"{closing[-1] if closing else run.returncode}\nwall {seconds / 60:.1f} min, load "
          f"{before[0]:.1f} before / {after[0]:.1f} after")
    for name in failed:
        print(f"FAILED {name}")
    return run.returncode


if __name__ == "__main__":
    sys.exit(main())
