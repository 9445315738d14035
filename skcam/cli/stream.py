"""``skcam stream``: a recording replayed through the streaming predictor, alarms printed as
they are raised; or a live source (the dVRK socket streamer, CSV lines on stdin, a growing
table) run through :func:`skcam.online.run_stream` to a controller."""

import math
import sys
import time

from ._common import (
    add_data_options,
    add_key,
    check_sources,
    column_map,
    given,
    load_model,
    model_arms,
    positive,
    read_data,
    source_kind,
    table_units,
)

#: What the live options default to (the parser's are None, so that a replay refuses them).
_LIVE_DEFAULTS = {"speed": 1.0, "psm_frame": "camera", "send_every": "tick",
                  "stale_after": 0.2}
#: The options only a live source uses.
_LIVE_ONLY = ("psm_frame", "send_every", "stale_after", "idle_timeout")


def add_parser(sub, parents):
    p_stream = sub.add_parser(
        "stream", help="replay a recording through the streaming predictor", parents=parents,
        description="Replay a recording (CSV/Parquet table, ROS 1 .bag, ROS 2 bag folder) "
                    "through skcam.online.StreamingPredictor, printing alarms as they are "
                    "raised, then the latency per tick and the glitch counts. A live source "
                    "(the dVRK socket streamer: --udp; CSV lines on stdin: -; a growing table: "
                    "--follow) runs through skcam.online.run_stream, to a controller with "
                    "--send or --jsonl.")
    p_stream.intermixed = True  # SOURCE may come after the options: ... --jsonl -
    p_stream.add_argument("model", metavar="MODEL.skcam", help="a file written by skcam fit")
    p_stream.add_argument("source", metavar="SOURCE", nargs="?",
                          help="a table or a ROS bag; - for CSV lines on stdin")
    p_stream.add_argument("--speed", type=float, default=None,
                          help="replay speed, x real time (default 1; 0: as fast as "
                               "possible)")
    live = p_stream.add_argument_group("live (skcam.online.run_stream)")
    live.add_argument("--follow", action="store_true",
                      help="follow a growing CSV (appended to) or Parquet file (replaced by "
                           "longer versions)")
    live.add_argument("--udp", action="append", metavar="ARM=[HOST:]PORT",
                      help="the dVRK socket streamer: one per arm (PSM1, PSM2, PSM3, ECM); "
                           "HOST defaults to 127.0.0.1")
    live.add_argument("--psm-frame", choices=("camera", "base"), default=None,
                      help="frame of the PSM poses: the camera's, or the ECM's base "
                           "(default camera)")
    live.add_argument("--send", metavar="HOST:PORT",
                      help="send the controller one UDP JSON datagram per tick (or alarm)")
    live.add_argument("--send-every", choices=("tick", "alarm"), default=None,
                      help="what --send and --jsonl emit (default tick)")
    live.add_argument("--jsonl", action="store_true",
                      help="JSON lines on stdout instead of alarm lines")
    live.add_argument("--stale-after", type=float, default=None, metavar="S",
                      help="an arm silent for S seconds is stale: no alarm (default 0.2)")
    live.add_argument("--idle-timeout", type=float, default=None, metavar="S",
                      help="stop S seconds after the last data (default: run until Ctrl-C)")
    add_key(p_stream)
    add_data_options(p_stream, many=False)
    return p_stream


def run(args, argv):
    from threadpoolctl import threadpool_limits

    with threadpool_limits(1):  # a controller's core: no OpenMP/BLAS oversubscription
        return _stream(args)


def _setting(args, name):
    value = getattr(args, name)
    return _LIVE_DEFAULTS[name] if value is None else value


def _is_live(args):
    """Whether SOURCE is live: ``--udp``, ``-`` (stdin), ``--follow``, ``--send`` or
    ``--jsonl`` (or no SOURCE at all, which :func:`check_args` refuses with a reason)."""
    return bool(args.udp or args.source in ("-", None) or args.follow or args.send
                or args.jsonl)


def check_args(args):
    """The kind of SOURCE (``"table"`` or ``"bag"`` replayed, ``"live"`` for
    ``_is_live``); ValueError for what cannot stream or an option that cannot act."""
    speed = _setting(args, "speed")
    if speed < 0 or not math.isfinite(speed):
        raise ValueError(f"--speed must be >= 0 (0: as fast as possible); got {speed}.")
    if _is_live(args):
        _check_live(args)
        return "live"
    live_only = given(args, *_LIVE_ONLY)
    if live_only:
        raise ValueError(f"{', '.join(live_only)}: for a live source (--udp, - for stdin, "
                         f"--follow, --send, --jsonl); SOURCE {args.source!r} is replayed.")
    kind = source_kind(args.source)
    if kind == "folder":
        raise ValueError(f"SOURCE {args.source!r} is a folder; stream one table or one bag.")
    check_sources(args, [kind], where=f"SOURCE {args.source!r}")
    return kind


# -- a live source (skcam.online.run_stream) -------------------------------------------------
def _check_live(args):
    """The live options' checks, before the model is loaded."""
    from ..online import parse_address

    if args.udp and args.source is not None:
        raise ValueError("Give a SOURCE or --udp, not both.")
    if args.source is None and not args.udp:
        raise ValueError("Give a SOURCE (a table, a bag, - for stdin) or --udp ARM=PORT.")
    for name in ("idle_timeout", "stale_after"):
        if getattr(args, name) is not None:
            positive(f"--{name.replace('_', '-')}", getattr(args, name))
    sampled = given(args, "fs", "arms")
    if sampled:
        raise ValueError(f"{', '.join(sampled)} {'does' if len(sampled) == 1 else 'do'} not "
                         "apply to a live source: it is sampled at the model's rate, with "
                         "its arms.")
    paced = args.udp or args.source == "-" or args.follow
    if paced and args.speed is not None:
        raise ValueError("--speed paces a replay; a live source (--udp, - for stdin, "
                         "--follow) arrives at its own pace.")
    if args.udp:
        table = given(args, "column_map", "length_unit", "angle_unit", "time_unit")
        if table:
            raise ValueError(f"{', '.join(table)}: for tables; the dVRK streams metres, "
                             "radians and seconds.")
        _udp_arms(args)
    else:
        if args.psm_frame is not None:
            raise ValueError("--psm-frame is the frame of the dVRK's PSM poses (--udp); "
                             f"SOURCE {args.source!r} is a table.")
        if args.source != "-" and source_kind(args.source) != "table":
            raise ValueError(f"SOURCE {args.source!r}: --follow, --send and --jsonl stream a "
                             "CSV or Parquet table, stdin (-) or --udp.")
        if args.source == "-" and args.follow:
            raise ValueError("--follow follows a file; stdin (-) is read as it arrives anyway.")
        column_map(args.column_map)
    if args.send_every is not None and not (args.send or args.jsonl):
        raise ValueError("--send-every: what --send and --jsonl emit; give one of them.")
    if args.send:
        try:
            parse_address(args.send)
        except ValueError as exc:
            raise ValueError(f"--send: {exc}") from None


def _udp_arms(args):
    """``{arm: address}`` of the ``--udp ARM=[HOST:]PORT`` options."""
    from ..online import parse_address

    arms = {}
    for item in args.udp:
        arm, sep, address = item.partition("=")
        if not sep or arm in arms:
            raise ValueError(f"--udp {item!r}: expected ARM=[HOST:]PORT, once per arm "
                             "(PSM1, PSM2, PSM3, ECM).")
        try:
            parse_address(address)
        except ValueError as exc:
            raise ValueError(f"--udp {item!r}: {exc}") from None
        arms[arm] = address
    return arms


def _stream_live(args):
    """A live source (dVRK UDP, CSV on stdin, a growing table) to the controller."""
    from ..online import (
        AlarmPrinter,
        CameraMotion,
        JsonLinesSink,
        TableSource,
        UdpSink,
        UdpSource,
        run_stream,
    )

    model, _ = load_model(args)
    predictor = model.streaming_predictor(glitch="hold")
    every = _setting(args, "send_every")
    if args.udp:
        source = UdpSource(_udp_arms(args), psm_frame=_setting(args, "psm_frame"))
        where = ", ".join(f"{a} {h}:{p}" for a, (h, p) in source.addresses_.items())
    else:
        live = args.follow or args.source == "-"
        source = TableSource(
            sys.stdin.buffer if args.source == "-" else args.source, fs=predictor.fs_,
            follow=args.follow, speed=None if live else _setting(args, "speed"),
            column_map=column_map(args.column_map), **table_units(args))
        where = "stdin" if args.source == "-" else args.source
    sinks = []
    try:
        if args.send:
            sinks.append(UdpSink(args.send, every=every))
        sinks.append(JsonLinesSink(every=every) if args.jsonl else AlarmPrinter())
        lab = model.labeller
        motion = CameraMotion(predictor.fs_, threshold=lab.get("threshold", 0.005),
                              hysteresis=lab.get("hysteresis", 0.4))
        say = sys.stderr if args.jsonl else sys.stdout  # stdout is the JSON lines'
        print(f"Listening: {where} (a tick every {model.hop / predictor.fs_:g} s"
              + (f"; sending to {args.send}" if args.send else "") + ").", file=say,
              flush=True)
        summary = run_stream(predictor, source, sinks, motion=motion,
                             stale_after=_setting(args, "stale_after"),
                             idle_timeout=args.idle_timeout)
    finally:
        source.close()
        for sink in sinks:
            sink.close()
    lat = summary.latency_ms
    print(f"{summary.ticks} ticks, {summary.alarms} alarms, {summary.stale_ticks} stale, from "
          f"{summary.samples} samples ({summary.stopped_by}). Receive-to-send latency: p50 "
          f"{lat['median']:.3f} ms, p99 {lat['p99']:.3f} ms, max {lat['max']:.3f} ms. "
          f"Received: " + ", ".join(f"{k} {v}" for k, v in summary.received.items())
          + ". Faults: " + ", ".join(f"{k} {v}" for k, v in summary.faults.items()) + ".",
          file=say, flush=True)
    return summary


# -- a recording replayed ----------------------------------------------------------------------
def _stream(args):
    kind = check_args(args)
    if kind == "live":
        return _stream_live(args)
    model, _ = load_model(args)
    model_arms(args, model)
    args.data = [args.source]
    recordings = read_data(args, [kind], column_map(args.column_map))
    alarms, latencies, glitches = [], [], {}
    for rec in recordings:
        _replay(model, rec, _setting(args, "speed"), alarms, latencies, glitches)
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
