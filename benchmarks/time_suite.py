"""Wall time of the README's test command on this machine, and its slowest tests.

    python benchmarks/time_suite.py            # python -m pytest -n auto, as the README
    python benchmarks/time_suite.py -- -x      # extra pytest arguments after --

Runs the suite in a subprocess, prints the wall time, the closing counts and the
``--durations`` list, and writes ``benchmarks/results/suite_timing.json`` with the
command, versions, the machine (CPU, cores, load before and after) and the date. The
target (issue 20) is <= 6 min on the 2-core machine.
"""

import argparse
import json
import os
import platform
import re
import subprocess
import sys
import time
from datetime import datetime, timezone
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results" / "suite_timing.json"


def load():
    return os.getloadavg()


def cpu_model():
    for line in Path("/proc/cpuinfo").read_text().splitlines():
        if line.startswith("model name"):
            return line.split(":", 1)[1].strip()
    return platform.processor()


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("pytest_args", nargs="*", help="extra pytest arguments (after --)")
    args = parser.parse_args(argv)
    command = [sys.executable, "-m", "pytest", "-n", "auto", "-q", "-p", "no:cacheprovider",
               "--durations=15", *args.pytest_args]
    before = load()
    start = time.perf_counter()
    run = subprocess.run(command, cwd=ROOT, capture_output=True, text=True)
    seconds = time.perf_counter() - start
    after = load()
    out = run.stdout
    closing = [line for line in out.splitlines() if re.search(r"\d+ passed", line)]
    durations = re.findall(r"^(\d+\.\d+)s (call|setup|teardown)\s+(\S+)$", out, re.M)
    import torch

    record = {
        "command": "python -m pytest -n auto" + "".join(f" {a}" for a in args.pytest_args),
        "written_by": "python benchmarks/time_suite.py",
        "date": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "versions": {"python": platform.python_version(), "torch": torch.__version__},
        "machine": {"cpu": cpu_model(), "cores": len(os.sched_getaffinity(0)),
                    "torch_cpu_capability": torch.backends.cpu.get_cpu_capability(),
                    "load_before": [round(x, 2) for x in before],
                    "load_after": [round(x, 2) for x in after]},
        "exit_code": run.returncode,
        "seconds": round(seconds, 1),
        "closing_line": closing[-1].strip("= ") if closing else None,
        "failed": re.findall(r"^(?:FAILED|ERROR) (\S+)", out, re.M),
        "slowest": [{"seconds": float(s), "phase": p, "test": t} for s, p, t in durations],
    }
    RESULTS.parent.mkdir(exist_ok=True)
    RESULTS.write_text(json.dumps(record, indent=1) + "\n")
    print(f"{record['closing_line']}\nwall {seconds / 60:.1f} min on {record['machine']['cores']}"
          f" cores ({record['machine']['cpu']}), load {before[0]:.1f} before / "
          f"{after[0]:.1f} after")
    for name in record["failed"]:
        print(f"FAILED {name}")
    for row in record["slowest"]:
        print(f"{row['seconds']:8.1f} s  {row['phase']:8s} {row['test']}")
    print(f"wrote {RESULTS}")
    return run.returncode


if __name__ == "__main__":
    sys.exit(main())
