"""What loading a model file costs, and what a hostile one can make the loader spend.

Run: ``python benchmarks/bench_persistence.py`` (about a minute on 2 cores). Measured in
this run:

* **many small entries**: the inner archive of a ``ZScore`` file padded with 3 400
  entries that each inflate to 1 MiB (under the per-entry ratio floor) — a 3.9 MB file
  declaring 3.4 GiB. The loader's time and peak traced memory (``tracemalloc``) until
  it refuses the file (``max_total_ratio``);
* **memory of an honest load**: a ``ZScore`` of 3 arrays of ``--values`` float64 each;
  peak traced memory over the arrays' size (the bound ``LIMITS`` implies is this factor
  times ``max_total_bytes``);
* **cost of the tree checks**: loading a HistGradientBoostingClassifier of ``--trees``
  iterations, and the share of it spent checking its trees.
"""

import argparse
import sys
import tempfile
import time
import tracemalloc
import zlib
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parents[1] / "tests"))
from _hostile import forge, raw_zip, read_inner, zeros_bomb  # noqa: E402


def _traced(fn):
    tracemalloc.start()
    start = time.perf_counter()
    try:
        result = fn()
    except ValueError as exc:
        result = exc
    seconds = time.perf_counter() - start
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    return result, seconds, peak / 2**20


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--entries", type=int, default=3400)
    parser.add_argument("--values", type=int, default=2_000_000)
    parser.add_argument("--trees", type=int, default=100)
    args = parser.parse_args()

    from sklearn.ensemble import HistGradientBoostingClassifier

    from skcam import ZScore
    from skcam.persistence import LIMITS, load_model, save_model

    folder = Path(tempfile.mkdtemp())
    rng = np.random.default_rng(0)

    small = save_model(ZScore().fit(rng.normal(size=(4, 5, 3))), folder / "z.skcam")
    stream, crc = zeros_bomb(1)
    entries = [{"name": n, "data": b, "method": 0, "crc": zlib.crc32(b), "size": len(b)}
               for n, b in read_inner(small).items()]
    entries += [{"name": f"pad{i}.bin", "data": stream, "method": 8, "crc": crc,
                 "size": 2**20} for i in range(args.entries)]
    many = forge(small, folder / "many.skcam", inner=raw_zip(entries))
    result, seconds, peak = _traced(lambda: load_model(many))
    print(f"{args.entries} entries of 1 MiB in a {many.stat().st_size / 1e6:.1f} MB file: "
          f"{type(result).__name__} after {seconds:.2f} s, peak {peak:.0f} MiB traced "
          f"(max_total_ratio={LIMITS['max_total_ratio']:g})")

    n = args.values
    big = save_model(ZScore().fit(rng.normal(size=(2, 3, n))), folder / "big.skcam")
    arrays = 3 * n * 8 / 2**20
    _, seconds, peak = _traced(lambda: load_model(big))
    print(f"honest load of {arrays:.0f} MiB of arrays ({big.stat().st_size / 2**20:.0f} MiB "
          f"file): {seconds:.2f} s, peak {peak:.0f} MiB traced = {peak / arrays:.2f} x arrays")

    X = rng.normal(size=(2000, 20))
    y = (X[:, 0] + X[:, 1] ** 2 > 1).astype(int)
    hgb = HistGradientBoostingClassifier(max_iter=args.trees, early_stopping=False,
                                         random_state=0).fit(X, y)
    path = save_model(hgb, folder / "hgb.skcam")
    from skcam.persistence._restored import check_hist_gradient_boosting

    load = min(_traced(lambda: load_model(path))[1] for _ in range(3))
    check = min(_traced(lambda: check_hist_gradient_boosting(hgb, "model"))[1]
                for _ in range(3))
    n_nodes = sum(len(p.nodes) for it in hgb._predictors for p in it)
    print(f"HistGradientBoosting, {args.trees} trees, {n_nodes} nodes: load {load:.3f} s, "
          f"of which checking the trees {check:.4f} s ({100 * check / load:.1f} %), best of 3")


if __name__ == "__main__":
    main()
