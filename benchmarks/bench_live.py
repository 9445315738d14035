"""Live from the dVRK socket streamer: receive-to-send latency per tick, and a soak with faults.

A sender **process** replays a simulated recording as the dVRK console's socket streamer
would (one UDP port per arm: PSM1, PSM2, PSM3 and the ECM, JSON datagrams, 50 Hz real
time, ``skcam.online.replay_streamer``); this process runs ``skcam.online.run_stream``
(``UdpSource`` -> ``TickAligner`` -> ``StreamingPredictor`` -> ``UdpSink`` to a controller
socket) on one core (1 torch thread, BLAS limited to 1, pinned to CPU 0 where allowed).

* ``latency``: receive-to-send per tick (from reading the datagram that completed a
  tick to the controller's datagram sent), median, p99 and max over ``--seconds`` of
  stream, for the streaming-native net at the default size (64) and the paper's
  (1100/300), each beside the model's own time for one tick's 5 samples at once, measured
  in the same run (``StreamingPredictor.update``, no network; live, the samples are
  stepped as they arrive, so a tick's latency holds one step). Goal: p99 <= 5 ms
  (default) and <= 20 ms (paper size).
* ``soak``: ``--soak-minutes`` (the issue asks for 60) of stream with injected faults:
  1 % of the datagrams lost, send-time jitter up to 3 ms, PSM2 silent for 0.5 s every
  30 s, 0.5 % duplicated and 0.5 % malformed. Counted: every datagram sent, dropped by
  the injection, received, refused, and every tick and alarm; asserted: every datagram
  that arrived is accounted for (accepted, or refused as a named fault), none was lost
  by the receiver (received = sent - injected losses), and memory is flat (RSS sampled
  every 5 s; growth from 10 % into the run to its end).

    nice -n 10 python benchmarks/bench_live.py                          # 30 s x 2 + 60 min
    python benchmarks/bench_live.py --seconds 20 --soak-minutes 3       # a short run

Writes ``live_latency.csv`` and ``live_soak.csv`` (``--out-dir``) with their JSON sidecars.
"""

import argparse
import json
import os
import resource
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np
import torch
from threadpoolctl import threadpool_limits

from skcam import simulate_recordings
from skcam.io import write_table
from skcam.nn import StreamingLSTMClassifier
from skcam.online import (
    AlarmPolicy,
    StreamingPredictor,
    UdpSink,
    UdpSource,
    replay_streamer,
    run_stream,
)

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import RESULTS, fmt, write_results  # noqa: E402

FS = 50.0
HOP = 5
ARMS = ("PSM1", "PSM2", "PSM3", "ECM")
SIZES = {"default": (64,), "paper": (1100, 300)}


def rss_mib():
    with open("/proc/self/statm") as handle:
        return int(handle.read().split()[1]) * resource.getpagesize() / 2**20


def streaming_predictor(sizes):
    """The streaming-native net (one LSTM step per sample) with a fixed-threshold policy.

    Timing does not depend on what the weights learnt: one epoch on random sequences,
    as ``bench_online.py``'s per-tick costs.
    """
    rng = np.random.default_rng(0)
    X = rng.normal(size=(2, 600, 12)).astype(np.float32)
    y = np.full((2, 600), -1.0)
    y[:, 100:] = rng.integers(0, 2, (2, 500))
    net = StreamingLSTMClassifier(hidden_sizes=sizes, max_epochs=1, n_threads=1,
                                  random_state=0).fit(X, y)
    t = np.arange(0, 60, 0.1)
    policy = AlarmPolicy(threshold=0.5, target_rate=None).fit(
        [(t, rng.uniform(size=t.size), np.empty((0, 2)))])
    return StreamingPredictor(net, hop=HOP, fs=FS, mode="recurrent", policy=policy,
                              glitch="hold")


def model_tick_ms(predictor, rec, n=200):
    """Median ms of one tick of samples through the predictor alone (no network)."""
    raw = rec.raw_channels()
    predictor.reset()
    predictor.update(raw[:HOP])
    times = []
    for k in range(1, n + 1):
        chunk = raw[(k * HOP) % (raw.shape[0] - HOP):][:HOP]
        t0 = time.perf_counter()
        predictor.update(chunk)
        times.append(time.perf_counter() - t0)
    return 1e3 * float(np.median(times))


def sender_main(argv):
    """``bench_live.py sender TABLE PORTS_JSON OPTIONS_JSON``: the sender process."""
    from skcam.io import read_table

    table, ports, options = argv[0], json.loads(argv[1]), json.loads(argv[2])
    [rec] = read_table(table)
    rng = np.random.default_rng(options.get("seed", 0))
    counts = dict.fromkeys(("lost", "duplicated", "malformed", "silenced", "sent"), 0)
    loss, dup, bad = options.get("loss", 0), options.get("duplicate", 0), \
        options.get("malformed", 0)
    jitter = options.get("jitter_ms", 0) / 1e3
    silent = options.get("silent")  # [arm, seconds, every]

    def faults(k, arm, data):
        t = k / FS
        if silent and arm == silent[0] and t % silent[2] >= silent[2] - silent[1]:
            counts["silenced"] += 1
            return []
        if jitter and arm == "PSM1":
            time.sleep(rng.uniform(0, jitter))
        u = rng.uniform()
        if u < loss:
            counts["lost"] += 1
            return []
        out = [data]
        if u < loss + dup:
            counts["duplicated"] += 1
            out.append(data)
        elif u < loss + dup + bad:
            counts["malformed"] += 1
            out.append(data[: len(data) // 2])
        counts["sent"] += len(out)
        return out

    replay_streamer(rec, {a: tuple(p) for a, p in ports.items()}, speed=1.0,
                    duration=options.get("duration"), faults=faults)
    print(json.dumps(counts), flush=True)


def stream(predictor, table, seconds, options=None, rss_every=None):
    """Sender process -> run_stream (this process) -> a controller socket; the summary."""
    source = UdpSource({a: "127.0.0.1:0" for a in ARMS})
    controller = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    controller.bind(("127.0.0.1", 0))
    controller.settimeout(0.2)
    got = {"n": 0, "alarms": 0}
    done = threading.Event()

    def read():
        while not done.is_set():
            try:
                message = json.loads(controller.recv(65536))
            except TimeoutError:
                continue
            got["n"] += 1
            got["alarms"] += message["alarm"]

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    sink = UdpSink(controller.getsockname())
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        [str(Path(__file__).resolve().parents[1]), os.environ.get("PYTHONPATH", "")])}
    sender = subprocess.Popen(
        [sys.executable, __file__, "sender", str(table), json.dumps(source.addresses_),
         json.dumps({**(options or {}), "duration": seconds})],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    rss, next_rss, started = [], [0.0], time.perf_counter()

    def sample_rss():
        now = time.perf_counter() - started
        if rss_every and now >= next_rss[0]:
            rss.append((now, rss_mib()))
            next_rss[0] += rss_every
        return False

    try:
        summary = run_stream(predictor, source, [sink], idle_timeout=2.0,
                             duration=seconds + 120, stop=sample_rss)
        out, err = sender.communicate(timeout=120)
    finally:
        sender.kill()
        source.close()
        sink.close()
        time.sleep(0.5)
        done.set()
        reader.join(2)
        controller.close()
    if sender.returncode:
        raise RuntimeError(f"the sender failed: {err[-2000:]}")
    summary.sender = json.loads(out.strip().splitlines()[-1])
    summary.controller = got
    summary.rss = rss
    return summary


def main():
    if len(sys.argv) > 1 and sys.argv[1] == "sender":
        return sender_main(sys.argv[2:])
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=30.0,
                        help="seconds of stream per model for the latency (default 30)")
    parser.add_argument("--soak-minutes", type=float, default=60.0,
                        help="minutes of the soak (default 60; 0 skips it)")
    parser.add_argument("--models", nargs="+", default=list(SIZES), choices=list(SIZES))
    parser.add_argument("--out-dir", type=Path, default=RESULTS)
    args = parser.parse_args()
    torch.set_num_threads(1)
    try:
        os.sched_setaffinity(0, {0})
        pinned = "CPU 0"
    except (AttributeError, OSError):
        pinned = "not pinned"
    minutes = max(args.soak_minutes, args.seconds / 60) + 0.5
    [rec] = simulate_recordings(n_experts=1, n_novices=0, tasks=("simulated_cuff_closure",),
                                duration=max(60.0, minutes * 60), random_state=0)
    table = write_table(rec, Path(tempfile.mkdtemp()) / "recording.csv")
    rows = []
    try:
        with threadpool_limits(1):
            print(f"Receive-to-send latency per tick at {FS:g} Hz ({args.seconds:g} s of "
                  f"stream, 4 arms, a tick every {HOP} samples; one core, {pinned})")
            print(f"  {'model':28s} {'ticks':>6s} {'p50 ms':>8s} {'p99 ms':>8s} "
                  f"{'max ms':>8s} {'model ms/5 s.':>14s} {'goal p99':>9s}")
            for label in args.models:
                predictor = streaming_predictor(SIZES[label])
                own = model_tick_ms(predictor, rec)
                s = stream(predictor, table, args.seconds)
                lat = s.latency_ms
                goal = 5.0 if label == "default" else 20.0
                print(f"  {label + ' ' + str(SIZES[label]):28s} {s.ticks:6d} "
                      f"{lat['median']:8.3f} {lat['p99']:8.3f} {lat['max']:8.3f} "
                      f"{own:14.3f} {'<= ' + format(goal, 'g'):>9s}"
                      f" {'met' if lat['p99'] <= goal else 'MISSED'}", flush=True)
                rows.append({"model": f"streaming-native net {SIZES[label]}",
                             "seconds": fmt(args.seconds, 0), "ticks": s.ticks,
                             "p50 ms": fmt(lat["median"]), "p99 ms": fmt(lat["p99"]),
                             "max ms": fmt(lat["max"]), "model alone ms / 5 samples": fmt(own),
                             "goal p99 ms": fmt(goal, 0),
                             "met": "yes" if lat["p99"] <= goal else "no",
                             "faults": s.n_faults})
            write_results(args.out_dir / "live_latency.csv", rows, notes=(
                "Receive-to-send latency per tick: from reading the UDP datagram that "
                "completed a tick to the controller's datagram sent, a sender process "
                f"replaying the dVRK socket streamer at 50 Hz real time ({pinned}, 1 torch "
                "thread); 'model alone' is StreamingPredictor.update of one tick's 5 samples "
                "at once in the same run, no network (live, the samples come one per "
                "datagram batch and are stepped as they arrive, so a tick's latency holds "
                "one step, not five)."), pinned=pinned)
            if args.soak_minutes > 0:
                soak(args, rec, table, pinned)
    finally:
        table.unlink(missing_ok=True)


def soak(args, rec, table, pinned):
    seconds = args.soak_minutes * 60
    options = dict(loss=0.01, duplicate=0.005, malformed=0.005, jitter_ms=3.0,
                   silent=["PSM2", 0.5, 30.0], seed=0)
    print(f"\nSoak: {args.soak_minutes:g} min of stream with faults {options}", flush=True)
    predictor = streaming_predictor(SIZES["default"])
    s = stream(predictor, table, seconds, options, rss_every=5.0)
    sent = s.sender
    received = sum(s.received.values())
    refused = sum(v for k, v in s.faults.items()
                  if k in ("malformed", "wrong_type", "non_finite", "oversize", "out_of_range",
                           "invalid"))
    dropped_aligned = s.faults.get("duplicate", 0) + s.faults.get("out_of_order", 0)
    n_expected = int(round(seconds * FS)) * len(ARMS)
    accounted = received - refused - dropped_aligned
    times, mem = np.array([r[0] for r in s.rss]), np.array([r[1] for r in s.rss])
    later = mem[times >= 0.1 * times[-1]] if mem.size else mem
    growth = float(later[-1] - later[0]) if later.size else float("nan")
    rows = [{"measurement": k, "value": v} for k, v in [
        ("minutes of stream (the issue asks for 60)", fmt(seconds / 60, 1)),
        ("datagrams the streamer would send (4 arms x 50 Hz)", n_expected),
        ("datagrams lost by the injection", sent["lost"]),
        ("datagrams silenced (PSM2 0.5 s every 30 s)", sent["silenced"]),
        ("datagrams duplicated / malformed by the injection",
         f"{sent['duplicated']} / {sent['malformed']}"),
        ("datagrams sent", sent["sent"]),
        ("datagrams received", received),
        ("received - sent (lost by the receiver: 0 expected)", received - sent["sent"]),
        ("refused as named faults (malformed...)", refused),
        ("dropped by the aligner as duplicate / out of order",
         f"{s.faults.get('duplicate', 0)} / {s.faults.get('out_of_order', 0)}"),
        ("late (kept)", s.faults.get("late", 0)),
        ("received - refused - dropped", accounted),
        ("samples accepted by the aligner (equal expected)", s.accepted),
        ("aligned samples fed to the model", s.samples),
        ("ticks sent / received by the controller", f"{s.ticks} / {s.controller['n']}"),
        ("stale ticks (no alarm)", s.stale_ticks),
        ("alarms sent / received by the controller",
         f"{s.alarms} / {s.controller['alarms']}"),
        ("latency p50 / p99 / max (ms)", f"{fmt(s.latency_ms['median'])} / "
         f"{fmt(s.latency_ms['p99'])} / {fmt(s.latency_ms['max'])}"),
        ("RSS at 10 % of the run / end (MiB)",
         f"{fmt(float(later[0]), 1)} / {fmt(float(later[-1]), 1)}" if later.size else ""),
        ("RSS growth from 10 % of the run to its end (MiB)", fmt(growth, 1)),
        ("faults counted in the closing summary", json.dumps(s.faults, sort_keys=True)),
    ]]
    for row in rows:
        print(f"  {row['measurement']:58s} {row['value']}")
    ok = received == sent["sent"] and accounted == s.accepted
    print(f"  every datagram that arrived accounted for, none lost by the receiver: "
          f"{'yes' if ok else 'NO'}; memory flat (< 5 MiB growth): "
          f"{'yes' if growth < 5 else 'NO'}")
    write_results(args.out_dir / "live_soak.csv", rows, notes=(
        f"A soak of {seconds / 60:g} minutes (the issue's goal is 60; run short on a shared "
        "2-core machine: pass --soak-minutes 60) of the dVRK socket streamer replayed by a "
        "sender process with injected faults, received by run_stream with the default "
        f"streaming-native net ({pinned})."), options=options, rss_mib=s.rss,
        soak_minutes=seconds / 60)


if __name__ == "__main__":
    main()
