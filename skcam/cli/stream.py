"""``skcam stream``: a recording replayed through the streaming predictor, alarms printed as
they are raised."""

import math
import time

from ._common import (
    add_data_options,
    add_key,
    check_sources,
    column_map,
    load_model,
    model_arms,
    read_data,
    source_kind,
)


def add_parser(sub, parents):
    p_stream = sub.add_parser(
        "stream", help="replay a recording through the streaming predictor", parents=parents,
        description="Replay a recording (CSV/Parquet table, ROS 1 .bag, ROS 2 bag folder) "
                    "through skcam.online.StreamingPredictor, printing alarms as they are "
                    "raised, then the latency per tick and the glitch counts.")
    p_stream.add_argument("model", metavar="MODEL.skcam", help="a file written by skcam fit")
    p_stream.add_argument("source", metavar="SOURCE", help="a table or a ROS bag")
    p_stream.add_argument("--speed", type=float, default=1.0,
                          help="replay speed, x real time (default 1; 0: as fast as "
                               "possible)")
    p_stream.add_argument("--follow", action="store_true",
                          help="follow a growing CSV (not supported yet)")
    add_key(p_stream)
    add_data_options(p_stream, many=False)
    return p_stream


def run(args, argv):
    from threadpoolctl import threadpool_limits

    with threadpool_limits(1):  # a controller's core: no OpenMP/BLAS oversubscription
        return _stream(args)


def check_args(args):
    """The kind of SOURCE (``"table"`` or ``"bag"``); ValueError for what cannot stream."""
    if args.speed < 0 or not math.isfinite(args.speed):
        raise ValueError(f"--speed must be >= 0 (0: as fast as possible); got {args.speed}.")
    kind = source_kind(args.source)
    if kind == "folder":
        raise ValueError(f"SOURCE {args.source!r} is a folder; stream one table or one bag.")
    check_sources(args, [kind], where=f"SOURCE {args.source!r}")
    if args.follow:
        raise ValueError("--follow is not supported yet: replay a finished recording.")
    return kind


def _stream(args):
    kind = check_args(args)
    model, _ = load_model(args)
    model_arms(args, model)
    args.data = [args.source]
    recordings = read_data(args, [kind], column_map(args.column_map))
    alarms, latencies, glitches = [], [], {}
    for rec in recordings:
        _replay(model, rec, args.speed, alarms, latencies, glitches)
    _print_summary(alarms, latencies, glitches)
    return alarms


def _replay(model, rec, speed, alarms, latencies, glitches):
    """One recording through a fresh streaming predictor, paced at ``speed`` x real time
    (0: as fast as possible), alarms printed as raised; appends to the three tallies."""
    import numpy as np

    from ..metrics import movement_mask

    movements = model.movements(rec)
    predictor = model.streaming_predictor(glitch="hold")
    raw = rec.raw_channels()
    # what the controller knows at each sample: whether the camera moves (the same
    # convention as the offline trace: the state at the anchor's time)
    moving = None if movements is None else movement_mask(
        (np.arange(rec.n_samples) + 1) / rec.fs, movements)
    onsets = None if movements is None else movements[:, 0]
    print(f"Streaming {rec.name} ({rec.duration:.1f} s at {rec.fs:g} Hz, a tick every "
          f"{model.hop / rec.fs:g} s, "
          + ("as fast as possible" if speed == 0 else f"{speed:g}x real time")
          + ")...", flush=True)
    step = model.hop
    started = time.perf_counter()
    for i in range(0, rec.n_samples, step):
        if speed > 0:
            due = started + i / rec.fs / speed
            pause = due - time.perf_counter()
            if pause > 0:
                time.sleep(pause)
        t0 = time.perf_counter()
        res = predictor.update(raw[i:i + step], moving=None if moving is None
                               else moving[i:i + step])
        if res.proba.size:
            latencies.append((time.perf_counter() - t0) / res.proba.size)
        for t, p in zip(res.time[res.alarm], res.calibrated[res.alarm], strict=True):
            lead = ""
            if onsets is not None:
                ahead = onsets[onsets >= t - 1e-9]
                lead = (f"   next movement in {ahead[0] - t:.2f} s" if ahead.size
                        else "   no later movement")
            alarms.append({"recording": rec.name, "time": float(t), "probability": float(p)})
            print(f"ALARM  t={t:.3f} s  p={p:.3f}{lead}", flush=True)
    for name, n in predictor.glitches_.items():
        glitches[name] = glitches.get(name, 0) + n


def _print_summary(alarms, latencies, glitches):
    import numpy as np

    if latencies:
        q = np.percentile(np.asarray(latencies) * 1e3, [50, 90, 99])
        print(f"{len(alarms)} alarms. Latency per tick: p50 {q[0]:.3f} ms, p90 {q[1]:.3f} ms, "
              f"p99 {q[2]:.3f} ms. Glitches: "
              + ", ".join(f"{k} {v}" for k, v in glitches.items()) + ".")
