"""Soak test of StreamingPredictor: an hour of glitchy 50 Hz data must never wedge the stream.

A fitted pipeline streams ``--hours`` of simulated 50 Hz kinematics in 0.5 s chunks, with
injected faults: NaN bursts, values out of range (1e39, beyond float32; 1e9 m), dropped
samples, repeated samples and clock jumps (backwards and forwards). Two clients:

* ``glitch="hold"`` with timestamps: the predictor repairs everything itself;
* ``glitch="reject"``: a chunk with a glitch is refused (state unchanged), the client
  holds the last good value itself and sends the chunk again.

Asserted: no update ever fails other than the deliberate rejections, which never repeat
for a repaired chunk (the stream never wedges); every good sample is used (samples
seen = good samples + repairs); every emitted probability is finite; the anchors follow
the schedule; memory stays flat (RSS growth between 10 % and 100 % of the run). Printed:
counts, update latency, peak RSS.

    nice -n 10 python benchmarks/soak_stream.py            # 1 hour of stream
    python benchmarks/soak_stream.py --hours 0.05          # a quick run

Writes one row per client to ``--out`` (default ``benchmarks/results/soak_stream.csv``)
and its JSON sidecar (command, versions, machine, date, the fault counts).
"""

import argparse
import resource
import sys
import time
from pathlib import Path

import numpy as np
import torch
from sklearn.pipeline import make_pipeline

from skcam import (
    HorizonLabeller,
    KinematicFilter,
    LSTMClassifier,
    Windower,
    ZScore,
    simulate_recordings,
)
from skcam.online import StreamingPredictor

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import add_out_argument, fmt, write_results  # noqa: E402

FS = 50.0
CHUNK = 25  # 0.5 s


def rss_mib():
    """Current resident set size (Linux /proc), MiB."""
    with open("/proc/self/statm") as handle:
        return int(handle.read().split()[1]) * resource.getpagesize() / 2**20


def peak_rss_mib():
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def fitted_pipeline(seed=0):
    recs = simulate_recordings(n_experts=1, n_novices=1, duration=120.0, random_state=seed)
    X, y, _ = HorizonLabeller(history=1.0, negatives_per_positive=3,
                              random_state=seed).fit_resample(recs)
    pipe = make_pipeline(KinematicFilter(mode="causal"), Windower(duration=0.5), ZScore(),
                         LSTMClassifier(hidden_sizes=(8,), max_epochs=2, n_threads=1,
                                        random_state=seed))
    return pipe.fit(X, y)


def glitchy_stream(n_samples, seed=0):
    """Raw samples and timestamps with injected faults, and what the faults were.

    Returns ``(rows, times, good, events)``: the rows as sent (repeats included, drops
    removed), their timestamps, a mask of rows that are good samples, and the counts of
    each fault.
    """
    rng = np.random.default_rng(seed)
    base = simulate_recordings(n_experts=1, n_novices=0, duration=600.0,
                               random_state=seed)[0].raw_channels()
    raw = np.concatenate([base] * int(np.ceil(n_samples / len(base))))[:n_samples].copy()
    t = np.arange(n_samples) / FS
    events = {"nan_bursts": 0, "out_of_range": 0, "dropped": 0, "repeated": 0,
              "jumps_back": 0, "jumps_forward": 0}
    bad = np.zeros(n_samples, bool)
    for start in rng.choice(n_samples - 60, size=n_samples // 3000, replace=False):
        length = int(rng.integers(1, 50))
        raw[start:start + length, rng.integers(0, raw.shape[1])] = np.nan
        bad[start:start + length] = True
        events["nan_bursts"] += 1
    for i in rng.choice(n_samples, size=n_samples // 2000, replace=False):
        raw[i, rng.integers(0, raw.shape[1])] = rng.choice([1e39, -1e39, 1e9])
        bad[i] = True
        events["out_of_range"] += 1
    bad[:5] = False  # start with good samples so that there is always one to hold
    raw[:5] = base[:5]
    # clock jumps: shift all later times back by 5 s or forward by 30 s
    jumps = np.sort(rng.choice(np.arange(1000, n_samples), size=max(2, n_samples // 40000),
                               replace=False))
    for k, i in enumerate(jumps):
        if k % 2 == 0:  # alternate: both kinds in every run
            t[i:] -= 5.0
            events["jumps_back"] += 1
        else:
            t[i:] += 30.0
            events["jumps_forward"] += 1
    keep = np.ones(n_samples, bool)
    drops = rng.choice(np.arange(10, n_samples), size=n_samples // 1000, replace=False)
    keep[drops] = False
    events["dropped"] = int((~keep).sum())
    order = np.flatnonzero(keep)
    repeats = rng.choice(order[10:], size=n_samples // 1500, replace=False)
    order = np.sort(np.concatenate([order, repeats]), kind="stable")
    events["repeated"] = len(repeats)
    rows, times, good = raw[order], t[order], ~bad[order]
    return rows, times, good, events


def soak_hold(stream, rows, times, good):
    """``glitch='hold'`` with timestamps; returns counts and latencies."""
    latencies, anchors, rss = [], [], []
    n_updates = len(rows) // CHUNK + 1
    for k, s in enumerate(range(0, len(rows), CHUNK)):
        start = time.perf_counter()
        out = stream.update(rows[s:s + CHUNK], timestamps=times[s:s + CHUNK])
        latencies.append(time.perf_counter() - start)
        assert np.isfinite(out.proba).all(), "a non-finite probability was emitted"
        anchors.append(out.anchor_index)
        if k in (n_updates // 10, n_updates - 1):
            rss.append(rss_mib())
    return np.concatenate(anchors), np.array(latencies), rss


def _bad_repeats(rows, times, good):
    """Bad rows that are repeats (skipped, so never held)."""
    same = np.r_[False, np.diff(times) == 0]
    return int((same & ~good).sum())


def soak_reject(stream, rows, good):
    """``glitch='reject'``: refused chunks are repaired by the client and sent again."""
    rejected, latencies, last = 0, [], rows[0]
    for s in range(0, len(rows), CHUNK):
        chunk, ok = rows[s:s + CHUNK], good[s:s + CHUNK]
        start = time.perf_counter()
        try:
            out = stream.update(chunk)
        except ValueError:
            rejected += 1
            seen = stream.n_samples_seen_
            repaired = chunk.copy()
            for i in range(len(repaired)):  # the client holds the last good sample
                if not ok[i]:
                    repaired[i] = last
                last = repaired[i]
            out = stream.update(repaired)  # must succeed: the stream is not wedged
            assert stream.n_samples_seen_ == seen + len(chunk)
        else:
            last = chunk[-1]
        latencies.append(time.perf_counter() - start)
        assert np.isfinite(out.proba).all()
    return rejected, np.array(latencies)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--hours", type=float, default=1.0, help="hours of 50 Hz stream")
    parser.add_argument("--seed", type=int, default=0)
    add_out_argument(parser, "soak_stream")
    args = parser.parse_args()
    torch.set_num_threads(1)
    n_samples = int(args.hours * 3600 * FS)
    pipe = fitted_pipeline(args.seed)
    rows, times, good, events = glitchy_stream(n_samples, args.seed)
    print(f"stream: {n_samples} samples ({args.hours:g} h at {FS:g} Hz), {len(rows)} rows "
          f"sent, {CHUNK}-sample chunks; faults: {events}")

    stream = StreamingPredictor(pipe, hop=5, backend="torch", glitch="hold")
    rss_start = rss_mib()
    start = time.perf_counter()
    anchors, lat, rss = soak_hold(stream, rows, times, good)
    wall = time.perf_counter() - start
    g = stream.glitches_
    # every good sample used: nothing but true repeats skipped, nothing dropped
    expected = len(rows) - g["repeated"] - g["dropped"] + g["filled"]
    print(f"hold:   {stream.n_samples_seen_} samples used = {len(rows)} rows - "
          f"{g['repeated']} repeats + {g['filled']} filled ({g['held']} bad samples held, "
          f"{g['dropped']} dropped); glitches_ {g}")
    assert stream.n_samples_seen_ == expected and g["dropped"] == 0, "samples were lost"
    assert g["repeated"] == events["repeated"], "a good sample was taken for a repeat"
    assert g["held"] == int((~good).sum()) - _bad_repeats(rows, times, good)
    n_jumps = events["jumps_back"] + events["jumps_forward"]
    assert events["dropped"] - n_jumps <= g["filled"] <= events["dropped"]
    assert g["restarts"] == events["jumps_back"] + events["jumps_forward"]
    assert np.all(np.diff(anchors) > 0) and len(anchors) > 0.9 * n_samples / 5
    print(f"        {len(anchors)} probabilities, all finite; update p50 "
          f"{np.median(lat) * 1e3:.2f} ms, p99 {np.percentile(lat, 99) * 1e3:.2f} ms, "
          f"wall {wall:.0f} s ({args.hours * 3600 / wall:.0f}x real time)")
    print(f"        RSS {rss_start:.0f} MiB at start, {rss[0]:.0f} MiB at 10 %, {rss[1]:.0f} "
          f"MiB at 100 % (growth {rss[1] - rss[0]:+.1f} MiB)")
    assert rss[1] - rss[0] < 20, "memory grows with the stream"
    results = [{"client": 'glitch="hold", timestamps', "hours of stream": f"{args.hours:g}",
                "wall s": fmt(wall, 1), "x real time": fmt(args.hours * 3600 / wall, 0),
                "samples used": stream.n_samples_seen_, "probabilities": len(anchors),
                "update p50 ms": fmt(np.median(lat) * 1e3, 2),
                "update p99 ms": fmt(np.percentile(lat, 99) * 1e3, 2),
                "RSS growth 10 % to 100 %, MiB": fmt(rss[1] - rss[0], 1),
                "chunks refused": ""}]

    stream = StreamingPredictor(pipe, hop=5, backend="torch")
    rejected, lat = soak_reject(stream, rows, good)
    assert stream.n_samples_seen_ == len(rows)
    print(f"reject: {rejected} chunks refused and re-sent repaired, every one accepted; "
          f"{stream.n_samples_seen_} samples used = every row sent; update p50 "
          f"{np.median(lat) * 1e3:.2f} ms")
    print(f"peak RSS of the process: {peak_rss_mib():.0f} MiB")
    results.append({"client": 'glitch="reject", client repairs', "hours of stream":
                    f"{args.hours:g}", "wall s": "", "x real time": "",
                    "samples used": stream.n_samples_seen_, "probabilities": "",
                    "update p50 ms": fmt(np.median(lat) * 1e3, 2), "update p99 ms":
                    fmt(np.percentile(lat, 99) * 1e3, 2), "RSS growth 10 % to 100 %, MiB": "",
                    "chunks refused": rejected})
    write_results(args.out, results, faults=events, glitches=g,
                  peak_rss_mib=peak_rss_mib(), settings={"hours": args.hours, "seed": args.seed},
                  notes=("simulated 50 Hz kinematics in 0.5 s chunks with NaN bursts, "
                         "out-of-range values, dropped and repeated samples and clock jumps, "
                         "through StreamingPredictor(hop=5, backend='torch'), one thread; "
                         "the asserts (nothing wedged, every good sample used, every "
                         "probability finite, flat memory) passed"))


if __name__ == "__main__":
    main()
