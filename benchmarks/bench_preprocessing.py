"""Labelling and filtering at scale: the default data set, and N times more in bounded memory.

Run: ``python benchmarks/bench_preprocessing.py --quick`` (N = 10) or
``python benchmarks/bench_preprocessing.py`` (N = 100; ``--one-shot`` also labels all
N x 14 recordings in one ``fit_resample`` call, which holds every history in memory).

Measured in the same run:

* ``HorizonLabeller().fit_resample`` on ``simulate_recordings(random_state=0)`` (14 x 10
  min at 50 Hz) with 4 s and 2 s histories, and ``KinematicFilter.transform`` of the
  histories (zero-phase and causal), on all windows at once and in blocks of 256
  windows (side by side: the same transform, called on blocks);
* N times the default data (the 14 recordings repeated under new names: the arrays
  are shared, so only the labeller's own memory is measured): ``fit`` alone (anchors
  only), and labelling + filtering recording block by recording block (histories of
  one block at a time), with time and the peak of traced memory (``tracemalloc``,
  which numpy reports its buffers to), measured in a second, traced run.
"""

import argparse
import dataclasses
import sys
import time
import tracemalloc
from pathlib import Path

import numpy as np

from skcam.datasets import simulate_recordings
from skcam.labelling import HorizonLabeller
from skcam.preprocessing import KinematicFilter

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import LongTable, add_out_argument  # noqa: E402

#: The figures of this run, written to the results file at the end.
TABLE = LongTable()

MiB = 2**20


def timed(fn):
    start = time.perf_counter()
    out = fn()
    return time.perf_counter() - start, out


def traced_peak(fn):
    """Peak traced memory (bytes) above what was allocated before ``fn`` ran."""
    tracemalloc.start()
    try:
        tracemalloc.reset_peak()
        base = tracemalloc.get_traced_memory()[0]
        fn()
        return tracemalloc.get_traced_memory()[1] - base
    finally:
        tracemalloc.stop()


def filter_blocks(kf, X, block=256):
    """``kf.transform`` on blocks of ``block`` windows (the output concatenated)."""
    return np.concatenate([kf.transform(X[i:i + block]) for i in range(0, len(X), block)])


def default_data(recordings):
    print("Default data set (14 recordings x 10 min at 50 Hz):")
    for history in (4.0, 2.0):
        labeller = HorizonLabeller(history=history, random_state=0)
        t_label, (X, y, _) = timed(lambda lab=labeller: lab.fit_resample(recordings))
        print(f"  history {history:g} s: fit_resample {t_label:.2f} s -> X {X.shape} "
              f"({X.nbytes / MiB:.0f} MiB)")
        part = f"default data, {history:g} s histories"
        TABLE.add(part, f"HorizonLabeller.fit_resample, X {X.shape}", t_label, "s", 2)
        for mode in ("zero-phase", "causal"):
            kf = KinematicFilter(mode=mode).fit(X[:4])
            t_all, out_all = timed(lambda kf=kf, X=X: kf.transform(X))
            t_blk, out_blk = timed(lambda kf=kf, X=X: filter_blocks(kf, X))
            assert np.array_equal(out_all, out_blk)
            print(f"    KinematicFilter({mode!r}): all at once {t_all:.2f} s, blocks of 256 "
                  f"{t_blk:.2f} s ({t_all / t_blk:.1f}x); label + filter {t_label + t_all:.2f} s "
                  f"(all at once), {t_label + t_blk:.2f} s (blocks)")
            TABLE.add(part, f"KinematicFilter({mode!r}), all windows at once", t_all, "s", 2)
            TABLE.add(part, f"KinematicFilter({mode!r}), blocks of 256 windows", t_blk, "s", 2)
            TABLE.add(part, f"label + KinematicFilter({mode!r}) in blocks", t_label + t_blk,
                      "s", 2)


def scaled(recordings, n_copies):
    """``n_copies`` x the recordings under new names; the arrays are shared, not copied."""
    out = [dataclasses.replace(rec, name=f"{rec.name}#{i}")
           for i in range(n_copies) for rec in recordings]
    assert np.shares_memory(out[-1].position, recordings[-1].position)
    return out


def label_and_filter_in_blocks(recordings, block, history):
    """Label and filter block by block of recordings; keep counts, drop the windows."""
    kf = None
    n_windows = n_pos = 0
    for start in range(0, len(recordings), block):
        X, y, _ = HorizonLabeller(history=history, random_state=start).fit_resample(
            recordings[start:start + block])
        kf = kf or KinematicFilter().fit(X[:4])
        filter_blocks(kf, X)
        n_windows += len(X)
        n_pos += int(y.sum())
    return n_windows, n_pos


def at_scale(recordings, n_copies, history, one_shot):
    many = scaled(recordings, n_copies)
    n_samples = sum(r.n_samples for r in many)
    hours = n_samples / many[0].fs / 3600
    print(f"\n{n_copies}x the default data: {len(many)} recordings, {hours:.0f} h, "
          f"{n_samples / 1e6:.0f} M samples (history {history:g} s)")
    labeller = HorizonLabeller(history=history, random_state=0)
    t_fit, _ = timed(lambda: labeller.fit(many))
    peak_fit = traced_peak(lambda: HorizonLabeller(history=history, random_state=0).fit(many))
    n_anchors = sum(s["positives"] + s["negatives"] for s in labeller.summary_)
    print(f"  fit (anchors only): {t_fit:.1f} s, {n_anchors} anchors chosen, peak traced memory "
          f"{peak_fit / MiB:.0f} MiB")
    part = f"{n_copies}x the default data, {hours:.0f} h, {history:g} s histories"
    TABLE.add(part, f"HorizonLabeller.fit (anchors only: {n_anchors})", t_fit, "s", 1)
    TABLE.add(part, "HorizonLabeller.fit, peak traced memory", f"{peak_fit / MiB:.0f}", "MiB")
    block = len(recordings)
    t_blk, (n_windows, n_pos) = timed(lambda: label_and_filter_in_blocks(many, block, history))
    peak_blk = traced_peak(lambda: label_and_filter_in_blocks(many[:3 * block], block, history))
    size = n_windows * int(history * 50) * 12 * 4
    print(f"  label + filter in blocks of {block} recordings: {t_blk:.1f} s for {n_windows} "
          f"windows ({n_pos} positives; all their histories would be {size / MiB:.0f} MiB), "
          f"peak traced memory {peak_blk / MiB:.0f} MiB ({n_windows / t_blk:.0f} windows/s)")
    TABLE.add(part, f"label + filter, {block} recordings at a time ({n_windows} windows)",
              t_blk, "s", 1)
    TABLE.add(part, "label + filter in blocks, peak traced memory", f"{peak_blk / MiB:.0f}",
              "MiB")
    if one_shot:
        lab = HorizonLabeller(history=history, random_state=0)
        holder = {}
        peak = traced_peak(lambda: holder.setdefault("X", lab.fit_resample(many)[0]))
        X = holder.pop("X")
        print(f"  one fit_resample: X {X.shape} = {X.nbytes / MiB:.0f} MiB, peak traced memory "
              f"{peak / MiB:.0f} MiB ({peak / X.nbytes:.2f}x X: only the chosen histories)")
        TABLE.add(part, f"one fit_resample, X = {X.nbytes / MiB:.0f} MiB, peak traced memory",
                  f"{peak / MiB:.0f}", "MiB")


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="N = 10 instead of 100")
    parser.add_argument("--copies", type=int, default=None, help="N")
    parser.add_argument("--history", type=float, default=2.0, help="history (s) at scale")
    parser.add_argument("--one-shot", action="store_true",
                        help="also one fit_resample over all N x 14 recordings (default with "
                             "--quick)")
    add_out_argument(parser, "bench_preprocessing")
    args = parser.parse_args(argv)
    n_copies = args.copies or (10 if args.quick else 100)
    t_sim, recordings = timed(lambda: simulate_recordings(random_state=0))
    print(f"simulate_recordings(random_state=0): {t_sim:.2f} s (not part of the budget)")
    default_data(recordings)
    at_scale(recordings, n_copies, args.history, args.one_shot or args.quick)
    TABLE.write(args.out, notes="wall times of one run; simulate_recordings not counted",
                settings={"copies": n_copies, "history": args.history, "quick": args.quick})


if __name__ == "__main__":
    main()
