"""`run_stream`: a live source through the aligner and the model to the controller."""

import math
import time

import numpy as np
from sklearn.utils import Bunch

from ._align import TickAligner
from ._sinks import tick_message
from ._streaming import StreamingPredictor

__all__ = ["run_stream"]

#: Latencies kept for the closing percentiles (a day of ticks at 10 Hz fits; memory flat).
_MAX_LATENCIES = 1_000_000


def run_stream(predictor, source, sinks=(), *, motion=None, stale_after=0.2, max_gap=2.0,
               duration=None, idle_timeout=None, poll_interval=0.02, stop=None):
    """Run a live source through a streaming predictor; send every tick to the sinks.

    The loop: the source's samples (datagrams of each arm, CSV rows) go into a
    :class:`TickAligner` on the model's clock (zero-order hold on the streamer's
    timestamps; see there for the latency it adds); the aligned samples go through
    ``predictor`` (calibrated probability and the policy's alarm at every ``hop``-th
    sample); each output is a :func:`tick_message` handed to every sink. Whether the
    camera moves comes from the camera's pose (``motion``, causal); a tick whose data
    of some arm are older than ``stale_after`` is **stale**: its health says which
    arm, and the policy treats it as camera motion, so no alarm is raised on stale
    data (nor for the policy's ``movement_refractory`` after the arm returns). A gap
    or clock jump beyond ``max_gap`` restarts the predictor's history.

    Nothing a source delivers can crash or wedge the loop: every refusal is counted
    (source, aligner, predictor and sinks), the loop waits at most ``poll_interval``
    at a time, and it ends when the source is exhausted, after ``duration`` seconds,
    ``idle_timeout`` seconds after the last sample (once one has come), when ``stop()``
    returns True, or
    on KeyboardInterrupt (Ctrl-C).

    Parameters
    ----------
    predictor : StreamingPredictor
        With the model's calibration and policy
        (:meth:`skcam.workflow.CameraModel.streaming_predictor`). Reset first.
    source : UdpSource or TableSource
        Or any object with ``arms``, ``n_channels_``, ``has_camera_``, ``faults_``,
        ``received_``, ``exhausted``, ``poll(timeout)`` and ``assemble(samples)``.
    sinks : sequence, default=()
        Objects with ``send(message)`` (:class:`UdpSink`, :class:`JsonLinesSink`,
        :class:`AlarmPrinter`).
    motion : CameraMotion or None, default=None
        Whether the camera moves, from the source's camera endpoint (ignored when the
        source has none).
    stale_after, max_gap : float, default=0.2, 2.0
        Seconds; see :class:`TickAligner`.
    duration, idle_timeout : float or None, default=None
        Seconds of wall time in all, and without a sample once samples have come,
        before stopping.
    poll_interval : float, default=0.02
        Longest wait for the source at a time (s).
    stop : callable or None, default=None
        Stops the loop when it returns True (checked every poll).

    Returns
    -------
    summary : Bunch
        ``ticks`` (messages made), ``alarms``, ``stale_ticks``, ``samples`` (aligned
        samples fed to the model), ``received`` (per arm), ``accepted`` (samples the
        aligner took), ``faults`` (dict, by kind,
        every count even zero ones of the aligner), ``n_faults``, ``latency_ms``
        (median, p99 and max of receive-to-send per tick: from reading the sample that
        completed the tick to the last sink's send), ``seconds``, ``stopped_by``
        (``"end"``, ``"duration"``, ``"idle"``, ``"stop"``, ``"interrupt"``) and
        ``latencies`` (s, every tick's, up to a million).

    Examples
    --------
    >>> import io
    >>> import numpy as np
    >>> from skcam import HorizonLabeller, simulate_recordings
    >>> from skcam.io import write_table
    >>> from skcam.online import JsonLinesSink, TableSource, run_stream
    >>> from skcam.workflow import CameraModel, reference_pipeline
    >>> recs = simulate_recordings(n_experts=2, n_novices=0, duration=120.0, random_state=0)
    >>> labeller = HorizonLabeller(history=1.0, random_state=0)
    >>> X, y, _ = labeller.fit_resample(recs)
    >>> model = CameraModel(reference_pipeline("tracking").fit(X, y),
    ...                     labeller=labeller.get_params(), hop=10)
    >>> path = write_table(recs[0], __import__("tempfile").mkdtemp() + "/rec.csv")
    >>> out = io.StringIO()
    >>> summary = run_stream(model.streaming_predictor(), TableSource(path, fs=50.0),
    ...                      [JsonLinesSink(out)])
    >>> summary.ticks == (recs[0].n_samples - 50) // 10 + 1, summary.n_faults
    (True, 0)
    >>> out.getvalue().splitlines()[0][:34]
    '{"tick":0,"time":1.0,"stamp":0.98,'
    """
    if not isinstance(predictor, StreamingPredictor):
        raise ValueError(f"run_stream needs a StreamingPredictor; got "
                         f"{type(predictor).__name__}.")
    if source.n_channels_ != predictor.n_channels_:
        raise ValueError(f"The source gives {source.n_channels_} channels "
                         f"({source.n_channels_ // 4} arms); the model takes "
                         f"{predictor.n_channels_} ({predictor.n_channels_ // 4} arms).")
    sinks = list(sinks)
    aligner = TickAligner(source.arms, predictor.fs_, stale_after=stale_after, max_gap=max_gap)
    predictor.reset()
    if motion is not None:
        motion.reset()
    use_motion = motion is not None and source.has_camera_
    counts = Bunch(ticks=0, alarms=0, stale_ticks=0, samples=0, model_errors=0)
    latencies, first_stamp = [], None
    origin = 0.0  # seconds from the first tick to the current history's start

    def n_faults():
        aligned = sum(aligner.counts_[k] for k in aligner.counts_ if k != "accepted")
        return (sum(source.faults_.values()) + aligned + counts.model_errors
                + sum(getattr(s, "errors_", 0) for s in sinks))

    def run(ticks, received):
        nonlocal first_stamp, origin
        starts = np.flatnonzero(ticks.restart).tolist()
        bounds = sorted({0, *starts, ticks.stamp.size})
        for a, b in zip(bounds[:-1], bounds[1:], strict=True):
            if a in starts and predictor.n_samples_seen_:  # a gap: the history restarts
                predictor.reset()
                if use_motion:
                    motion.reset()
            if first_stamp is None:
                first_stamp = float(ticks.stamp[a])
            if predictor.n_samples_seen_ == 0:
                origin = float(ticks.stamp[a]) - first_stamp
            samples = {arm: v[a:b] for arm, v in ticks.samples.items()}
            raw, camera = source.assemble(samples)
            stale = ticks.stale[a:b]
            moving = motion.update(camera) if use_motion else np.zeros(b - a, dtype=bool)
            seen = predictor.n_samples_seen_
            try:
                out = predictor.update(raw, moving=moving | stale.any(axis=1))
            except ValueError:  # non-finite probabilities: the chunk was not used
                counts.model_errors += 1
                continue
            counts.samples += b - a
            alarms = getattr(out, "alarm", np.zeros(out.proba.size, dtype=bool))
            for anchor, t, p, alarm in zip(out.anchor_index, out.time, out.calibrated, alarms,
                                           strict=True):
                row = a + int(anchor) - 1 - seen
                old = [arm for arm, s in zip(source.arms, ticks.stale[row], strict=True) if s]
                message = tick_message(tick=counts.ticks, time=origin + float(t),
                                       stamp=float(ticks.stamp[row]), probability=float(p),
                                       alarm=bool(alarm), moving=bool(moving[row - a]),
                                       stale=old, faults=n_faults())
                for sink in sinks:
                    sink.send(message)
                if len(latencies) < _MAX_LATENCIES:
                    latencies.append(time.perf_counter() - received[row])
                counts.ticks += 1
                counts.alarms += bool(alarm)
                counts.stale_ticks += bool(old)

    started, last_sample = time.perf_counter(), None
    stopped_by = "end"
    try:
        while True:
            now = time.perf_counter()
            if duration is not None and now - started >= duration:
                stopped_by = "duration"
                break
            if stop is not None and stop():
                stopped_by = "stop"
                break
            if source.exhausted:
                break
            if (idle_timeout is not None and last_sample is not None
                    and now - last_sample >= idle_timeout):
                stopped_by = "idle"
                break
            samples = source.poll(poll_interval)
            if not samples:
                continue
            last_sample = time.perf_counter()
            stamps, rows, stale, restart, received = [], {}, [], [], []
            for arm, stamp, values, at in samples:
                aligner.push(arm, stamp, values, at)
                ticks = aligner.ready(time.perf_counter())
                if ticks.stamp.size:
                    stamps.append(ticks.stamp)
                    for name, v in ticks.samples.items():
                        rows.setdefault(name, []).append(v)
                    stale.append(ticks.stale)
                    restart.append(ticks.restart)
                    received.extend([at] * ticks.stamp.size)
            if stamps:
                run(Bunch(stamp=np.concatenate(stamps), stale=np.concatenate(stale),
                          restart=np.concatenate(restart),
                          samples={k: np.concatenate(v) for k, v in rows.items()}),
                    received)
    except KeyboardInterrupt:
        stopped_by = "interrupt"
    faults = {**{k: v for k, v in aligner.counts_.items() if k != "accepted"},
              **dict(source.faults_)}
    if counts.model_errors:
        faults["model_errors"] = counts.model_errors
    for sink in sinks:
        if getattr(sink, "errors_", 0):
            faults[f"send_errors_{type(sink).__name__}"] = sink.errors_
    lat = np.asarray(latencies) * 1e3

    def q(p):
        return float(np.percentile(lat, p)) if lat.size else math.nan

    return Bunch(ticks=counts.ticks, alarms=counts.alarms, stale_ticks=counts.stale_ticks,
                 samples=counts.samples, received=dict(source.received_),
                 accepted=aligner.counts_["accepted"],
                 faults=faults, n_faults=int(sum(faults.values())),
                 latency_ms={"median": q(50), "p99": q(99),
                             "max": float(lat.max()) if lat.size else math.nan},
                 seconds=time.perf_counter() - started, stopped_by=stopped_by,
                 latencies=np.asarray(latencies))
