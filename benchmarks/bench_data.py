"""Time to generate and label the default built-in data set.

Run: ``python benchmarks/bench_data.py [--repeat 3]``. Prints the median wall time of
``simulate_recordings()`` (14 recordings x 10 min at 50 Hz) and of
``HorizonLabeller().fit_resample`` on it, and the size of the labelled array, and writes
them to ``--out`` (default ``benchmarks/results/bench_data.csv``) with a JSON sidecar.
"""

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from skcam.datasets import simulate_recordings
from skcam.labelling import HorizonLabeller

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import add_out_argument, fmt, write_results  # noqa: E402


def _median_time(fn, repeat):
    times, out = [], None
    for _ in range(repeat):
        start = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - start)
    return float(np.median(times)), out


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    add_out_argument(parser, "bench_data")
    args = parser.parse_args(argv)
    t_sim, recs = _median_time(lambda: simulate_recordings(random_state=0), args.repeat)
    n_samples = sum(r.n_samples for r in recs)
    print(f"simulate_recordings(): {t_sim:.2f} s for {len(recs)} recordings, "
          f"{n_samples} samples ({n_samples / t_sim / 1e3:.0f} k samples/s)")
    labeller = HorizonLabeller(random_state=0)
    t_lab, (X, y, _) = _median_time(lambda: labeller.fit_resample(recs), args.repeat)
    print(f"HorizonLabeller().fit_resample: {t_lab:.2f} s -> X {X.shape} {X.dtype} "
          f"({X.nbytes / 2**20:.0f} MiB), {int(y.sum())} positives, {int((y == 0).sum())} "
          "negatives")
    write_results(args.out, [
        {"step": "simulate_recordings()", "median s": fmt(t_sim, 2),
         "output": f"{len(recs)} recordings, {n_samples} samples"},
        {"step": "HorizonLabeller().fit_resample", "median s": fmt(t_lab, 2),
         "output": f"X {X.shape}, {X.nbytes / 2**20:.0f} MiB; {int(y.sum())} positives"}],
        repeat=args.repeat, notes="median wall time over --repeat runs, default data set")


if __name__ == "__main__":
    main()
