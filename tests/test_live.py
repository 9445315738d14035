"""Live streaming: the dVRK socket streamer, stdin, growing files, faults, a real controller."""

import json
import os
import re
import select
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import skcam
from skcam import HorizonLabeller, simulate_recordings
from skcam.cli import main
from skcam.io import read_table
from skcam.online import (
    CameraMotion,
    JsonLinesSink,
    TableSource,
    TickAligner,
    UdpSink,
    UdpSource,
    decode_streamer_datagram,
    encode_streamer_datagram,
    replay_streamer,
    run_stream,
)
from skcam.workflow import fit_camera_model, load_camera_model, save_camera_model

REPO = Path(skcam.__file__).resolve().parents[1]
PSMS = ("PSM1", "PSM2", "PSM3")


@pytest.fixture(scope="module")
def model_file(tmp_path_factory):
    """A small fast model (geometry-logreg, a tick every 5 samples), saved unsigned."""
    recs = simulate_recordings(n_experts=2, n_novices=1, duration=120.0, random_state=0)
    model, _ = fit_camera_model(recs, "geometry-logreg", hop=5, labeller=HorizonLabeller(
        history=2.0, negatives_per_positive=5, random_state=0))
    return save_camera_model(model, tmp_path_factory.mktemp("live") / "camera.skcam")


@pytest.fixture(scope="module")
def model(model_file):
    return load_camera_model(model_file)


@pytest.fixture(scope="module")
def recording():
    """25 s of three instruments (seed 3 of simulator v3: 4 camera movements, and the model
    raises alarms on it, so the alarm path and the camera-motion block are exercised)."""
    [rec] = simulate_recordings(n_experts=1, n_novices=0, tasks=("simulated_cuff_closure",),
                                duration=25.0, random_state=3)
    return rec


def write_csv(rec, path, *, camera=False, rows=None):
    """The recording as a canonical CSV (unlabelled without ``camera``)."""
    data = {"time": np.arange(rec.n_samples) / rec.fs}
    for i in range(rec.n_arms):
        for j, c in enumerate("xyz"):
            data[f"psm{i + 1}_{c}"] = rec.position[:, i, j]
        data[f"psm{i + 1}_gripper"] = rec.gripper[:, i]
    if camera:
        for j, c in enumerate("xyz"):
            data[f"camera_{c}"] = rec.camera[:, j]
    frame = pd.DataFrame(data)
    frame = frame if rows is None else frame.iloc[rows]
    if str(path).endswith(".parquet"):
        frame.to_parquet(path, index=False)
    else:
        frame.to_csv(path, index=False)
    return path


def env():
    return {**os.environ, "PYTHONPATH": os.pathsep.join(
        [str(REPO), *filter(None, [os.environ.get("PYTHONPATH")])])}


def readline(proc, timeout):
    """One line of a child's stdout within ``timeout`` s, or a failure naming its stderr."""
    ready, _, _ = select.select([proc.stdout], [], [], timeout)
    if not ready:
        proc.kill()
        pytest.fail(f"no output within {timeout} s; stderr: {proc.stderr.read()[-2000:]}")
    return proc.stdout.readline()


# -- the wire format --------------------------------------------------------------------------
def test_a_datagram_is_decoded_in_metres_radians_and_the_streamers_own_timestamp():
    rot = [[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]
    data = json.dumps({"setpoint_cp": {"Position": {"Rotation": rot, "Translation":
                                                    [0.01, 0.02, -0.1]},
                                       "Timestamp": 19.699, "Valid": True},
                       "jaw/setpoint_js": {"Position": [0.25], "Timestamp": 19.7},
                       "measured_js": {"Position": [1, 2, 3]}}).encode()
    sample = decode_streamer_datagram(data)
    assert sample.field == "setpoint_cp" and sample.timestamp == 19.699 and sample.jaw == 0.25
    np.testing.assert_array_equal(sample.translation, [0.01, 0.02, -0.1])
    np.testing.assert_array_equal(sample.rotation, rot)
    with pytest.raises(ValueError, match="no pose field"):
        decode_streamer_datagram(data, pose="measured_cp")


@pytest.mark.parametrize(("data", "kind"), [
    (b"\xff\xfe", "malformed"),
    (b'{"measured_cp": {"Position": {"Translation": [0, 0', "malformed"),
    (b"[1, 2, 3]", "malformed"),
    (b"[" * 5000 + b"]" * 5000, "malformed"),  # nesting beyond the JSON reader's recursion
    (b'{"jaw/measured_js": {"Position": [0.1]}}', "malformed"),
    (b'{"measured_cp": {"Position": {"Translation": [0, 0, 0]}}}', "malformed"),
    (b'{"measured_cp": {"Position": {"Translation": ["x", 0, 0]}, "Timestamp": 1}}',
     "wrong_type"),
    (b'{"measured_cp": {"Position": {"Translation": [0, 0]}, "Timestamp": 1}}', "wrong_type"),
    (b'{"measured_cp": {"Position": {"Translation": [true, 0, 0]}, "Timestamp": 1}}',
     "wrong_type"),
    (b'{"measured_cp": {"Position": {"Translation": [0, 0, 0]}, "Timestamp": "1"}}',
     "wrong_type"),
    (b'{"measured_cp": {"Position": {"Translation": [0, 0, 0]}, "Timestamp": 1, '
     b'"Valid": "yes"}}', "wrong_type"),
    (b'{"measured_cp": {"Position": {"Translation": [NaN, 0, 0]}, "Timestamp": 1}}',
     "non_finite"),
    (b'{"measured_cp": {"Position": {"Translation": [1e999, 0, 0]}, "Timestamp": 1}}',
     "non_finite"),
    (b'{"measured_cp": {"Position": {"Translation": [0, 0, 0]}, "Timestamp": Infinity}}',
     "non_finite"),
    (b'{"measured_cp": {"Position": {"Translation": [5e3, 0, 0]}, "Timestamp": 1}}',
     "out_of_range"),
    (b'{"measured_cp": {"Position": {"Translation": [0, 0, 0]}, "Timestamp": 1, '
     b'"Valid": false}}', "invalid"),
    (b'{"measured_cp": {"Position": {"Translation": [0, 0, 0]}, "Timestamp": 1}, '
     b'"pad": "' + b"x" * 20000 + b'"}', "oversize"),
])
def test_every_bad_datagram_is_refused_naming_its_fault(data, kind):
    with pytest.raises(ValueError) as exc:
        decode_streamer_datagram(data)
    assert exc.value.kind == kind


# -- the aligner --------------------------------------------------------------------------------
def test_zero_order_hold_on_the_streamers_clock_whatever_the_arrival_order():
    # PSM2 is stamped 7 ms after PSM1 and both stream at 100 Hz: at every 50 Hz tick
    # each arm's value is its latest sample stamped at or before the tick
    aligner = TickAligner(["PSM1", "PSM2"], fs=50.0)
    stamps = {"PSM1": 10.0 + np.arange(60) / 100, "PSM2": 10.007 + np.arange(60) / 100}
    events = sorted((t, arm) for arm, ts in stamps.items() for t in ts)
    got = []
    for t, arm in events:
        assert aligner.push(arm, t, [t]) is None
        got.append(aligner.ready())
    ticks = np.concatenate([g.stamp for g in got])
    np.testing.assert_allclose(ticks, 10.007 + np.arange(ticks.size) / 50)
    for arm in ("PSM1", "PSM2"):
        held = np.concatenate([g.samples[arm].ravel() for g in got if g.stamp.size])
        expect = [stamps[arm][stamps[arm] <= t + 0.005].max() for t in ticks]
        np.testing.assert_allclose(held, expect)
    # the latest tick waits for the arm that has not reached it yet
    assert ticks[-1] <= stamps["PSM1"][-1] + 0.005 and ticks.size >= 28
    assert not np.concatenate([g.stale for g in got if g.stamp.size]).any()


def test_duplicates_out_of_order_and_late_samples_are_counted_and_never_wedge():
    aligner = TickAligner(["PSM1", "PSM2"], fs=50.0)
    for k in range(3):
        for arm in ("PSM1", "PSM2"):
            aligner.push(arm, k / 50, [k])
    assert aligner.ready().stamp.size == 3
    assert aligner.push("PSM1", 2 / 50, [2]) == "duplicate"
    aligner.push("PSM1", 4 / 50, [4])
    assert aligner.push("PSM1", 3 / 50, [3]) == "out_of_order"  # older than PSM1's last
    # PSM2 silent: once PSM1 is stale_after ahead, the ticks go on without it
    for k in range(5, 20):
        aligner.push("PSM1", k / 50, [k])
    ticks = aligner.ready()
    assert ticks.stamp.size > 0 and ticks.stale[:, 1].any() and not ticks.stale[:, 0].any()
    assert aligner.push("PSM2", 3 / 50, [3]) == "late"  # stamped before ticks already sent
    assert aligner.counts_["duplicate"] == aligner.counts_["out_of_order"] == \
        aligner.counts_["late"] == 1


def test_a_long_gap_or_a_clock_reset_restarts_the_ticks():
    aligner = TickAligner(["PSM1"], fs=50.0, max_gap=1.0)
    for k in range(10):
        aligner.push("PSM1", k / 50, [k])
    assert not aligner.ready().restart.any()
    aligner.push("PSM1", 100.0, [0])  # paused 100 s: no 5 000 held ticks
    ticks = aligner.ready()
    assert ticks.stamp.tolist() == [100.0] and ticks.restart.tolist() == [True]
    aligner.push("PSM1", 0.5, [0])  # the streamer restarted: its clock went back
    ticks = aligner.ready()
    assert ticks.stamp.tolist() == [0.5] and ticks.restart.tolist() == [True]
    assert aligner.counts_["gaps"] == 1 and aligner.counts_["restarts"] == 1


def test_camera_motion_is_causal_a_sample_never_depends_on_later_ones(recording):
    flags = CameraMotion(50.0).update(recording.camera)
    again = CameraMotion(50.0)
    parts = np.concatenate([again.update(recording.camera[:333]),
                            again.update(recording.camera[333:])])
    np.testing.assert_array_equal(flags, parts)
    prefix = CameraMotion(50.0).update(recording.camera[:400])
    np.testing.assert_array_equal(prefix, flags[:400])
    assert 0 < flags.mean() < 0.5  # the camera moves, and mostly rests


# -- UDP, in process: faults of the network ----------------------------------------------------
def udp_stream(model, rec, *, faults=None, ecm=False, speed=4.0, duration=None, **kwargs):
    """Replay ``rec`` over real UDP sockets in a thread; run_stream in this one."""
    arms = {a: "127.0.0.1:0" for a in PSMS[:rec.n_arms]} | ({"ECM": "127.0.0.1:0"} if ecm
                                                           else {})
    source = UdpSource(arms)
    sent = []
    sender = threading.Thread(target=lambda: sent.append(replay_streamer(
        rec, source.addresses_, speed=speed, faults=faults, duration=duration)))
    predictor = model.streaming_predictor(glitch="hold")
    lab = model.labeller
    motion = CameraMotion(50.0, threshold=lab["threshold"], hysteresis=lab["hysteresis"])
    messages = []

    class Keep:
        def send(self, message):
            messages.append(message)

    sender.start()
    try:
        summary = run_stream(predictor, source, [Keep()], motion=motion, idle_timeout=1.0,
                             duration=120, **kwargs)
    finally:
        sender.join(60)
        source.close()
    return summary, messages, sent[0]


def offline(model, rec, moving=None):
    """The offline trace (``CameraModel.predict_recording``) with the given camera state."""
    trace = model.predict_recording(rec, movements=None)
    if moving is not None:
        anchors = np.rint(trace.time * rec.fs).astype(int)
        trace.alarm = np.isin(trace.time, model.policy.alarms(
            trace.time, trace.calibrated, moving=moving[anchors - 1]))
    return trace


def float32_atol(proba, calibrated):
    """Per tick, what live and offline calibrated probabilities may differ by: the live
    predictor runs in float32, so its raw probability is the offline one to a few float32
    eps (measured: at most 2 on simulator v3's seeds 0-9), and the calibrator's logit shift
    scales a raw difference by its slope c(1-c)/(p(1-p)) (up to ~20 where p nears 1)."""
    proba, calibrated = np.asarray(proba), np.asarray(calibrated)
    slope = calibrated * (1 - calibrated) / (proba * (1 - proba))
    return 4 * np.finfo(np.float32).eps * slope


def assert_same_ticks(messages, trace):
    assert len(messages) == trace.time.size
    np.testing.assert_allclose([m["time"] for m in messages], trace.time, rtol=0, atol=1e-9)
    diff = np.abs(np.array([m["probability"] for m in messages]) - trace.calibrated)
    assert np.all(diff <= float32_atol(trace.proba, trace.calibrated)), diff.max()
    assert [m["alarm"] for m in messages] == trace.alarm.tolist()


def test_udp_with_the_ecm_faster_than_real_time_equals_the_offline_trace(model, recording):
    # 20x real time, with the ECM: the camera's motion (causal) blocks alarms as offline
    summary, messages, sent = udp_stream(model, recording, ecm=True, speed=20.0)
    moving = CameraMotion(50.0, threshold=model.labeller["threshold"],
                          hysteresis=model.labeller["hysteresis"]).update(recording.camera)
    trace = offline(model, recording, moving)
    assert sent == 4 * recording.n_samples == sum(summary.received.values())
    assert summary.n_faults == 0 and summary.samples == recording.n_samples
    assert_same_ticks(messages, trace)
    assert any(m["moving"] for m in messages) and summary.alarms == trace.alarm.sum()


def test_a_sender_far_faster_than_real_time_never_wedges(model, recording):
    # as fast as one thread can send: the OS may drop datagrams; every one that arrived
    # is accounted for, the stream ends, and what it emitted is on the model's clock
    summary, messages, sent = udp_stream(model, recording, speed=0)
    arrived = sum(summary.received.values())
    assert 0 < arrived <= sent and summary.stopped_by == "idle"
    assert summary.ticks == len(messages) > 0
    dt = np.diff([m["stamp"] for m in messages])
    assert np.all(dt > 0) and np.allclose(dt[dt < 0.11], 0.1)


def test_duplicated_datagrams_are_counted_and_change_nothing(model, recording):
    summary, messages, _ = udp_stream(model, recording, faults=lambda k, a, d: [d, d])
    assert summary.faults["duplicate"] == 3 * recording.n_samples
    assert_same_ticks(messages, offline(model, recording))


def test_out_of_order_datagrams_are_counted_and_dropped(model, recording):
    held = {}

    def swap(k, arm, data):  # PSM2's samples 100, 102, ... arrive after their successor
        if arm == "PSM2" and 100 <= k < 400 and k % 2 == 0:
            held[arm] = data
            return []
        return [data] + ([held.pop(arm)] if arm in held else [])

    summary, messages, _ = udp_stream(model, recording, faults=swap)
    assert summary.faults["out_of_order"] == 150 and summary.samples == recording.n_samples
    assert len(messages) == offline(model, recording).time.size
    assert all(m["health"]["ok"] for m in messages)


def test_malformed_wrong_type_and_nan_datagrams_are_counted_and_the_stream_goes_on(
        model, recording):
    bad = [b"garbage", b'{"measured_cp": {"Position": {"Translation": [NaN, 0, 0]}, '
           b'"Timestamp": 1}}', b'{"measured_cp": {"Position": {"Translation": ["1", 0, 0]},'
           b' "Timestamp": 1}}', b"x" * 40000]

    def corrupt(k, arm, data):
        return [data, bad[k // 50 % 4]] if arm == "PSM1" and k % 50 == 0 else [data]

    summary, messages, _ = udp_stream(model, recording, faults=corrupt)
    n = len(range(0, recording.n_samples, 50))
    assert sum(summary.faults[k] for k in ("malformed", "non_finite", "wrong_type",
                                           "oversize")) == n
    assert summary.faults["oversize"] == len(range(150, recording.n_samples, 200))
    assert_same_ticks(messages, offline(model, recording))


def test_a_silent_arm_is_named_stale_raises_no_alarm_and_the_stream_resumes(model, recording):
    silent = (8.0, 9.0)  # PSM2 sends nothing for a second

    def mute(k, arm, data):
        return [] if arm == "PSM2" and silent[0] <= k / 50 < silent[1] else [data]

    summary, messages, _ = udp_stream(model, recording, faults=mute)
    stale = [m for m in messages if not m["health"]["ok"]]
    assert stale and all(m["health"]["stale"] == ["PSM2"] and not m["alarm"] for m in stale)
    stamps = [m["stamp"] for m in stale]
    # stale from stale_after into the silence until the arm's first datagram back
    assert silent[0] + 0.2 <= min(stamps) <= silent[0] + 0.3 and max(stamps) < silent[1]
    assert summary.stale_ticks == len(stale) and summary.samples == recording.n_samples
    after = [m for m in messages if m["stamp"] >= silent[1]]
    assert after and all(m["health"]["ok"] for m in after)
    assert len(messages) == offline(model, recording).time.size


# -- stdin and growing files ------------------------------------------------------------------
def test_csv_lines_on_stdin_as_they_arrive(model_file, model, recording, tmp_path):
    path = write_csv(recording, tmp_path / "rec.csv")
    lines = path.read_bytes().splitlines(keepends=True)
    proc = subprocess.Popen(
        [sys.executable, "-c", "from skcam.cli import main; raise SystemExit(main())",
         "stream", str(model_file), "-", "--jsonl"], stdin=subprocess.PIPE,
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env())
    try:
        for start in range(0, len(lines) - 100, 100):  # in bursts, as a pipe delivers them
            proc.stdin.write(b"".join(lines[start:start + 100]))
            proc.stdin.flush()
            time.sleep(0.05)
        out, err = proc.communicate(b"".join(lines[start + 100:]), timeout=60)
    finally:
        proc.kill()
    assert proc.returncode == 0, err.decode()
    messages = [json.loads(line) for line in out.decode().splitlines()]
    assert_same_ticks(messages, offline(model, read_table(path)[0]))
    assert "Faults: " in err.decode() and "(end)" in err.decode()


def test_follow_a_growing_csv(model_file, model, recording, tmp_path, capsys):
    path = tmp_path / "growing.csv"
    full = write_csv(recording, tmp_path / "full.csv").read_bytes()
    cut = full.index(b"\n") + 1
    path.write_bytes(full[:cut])

    def writer():  # appends in pieces that split lines, as a logger's buffer would
        with path.open("ab") as fh:
            for start in range(cut, len(full), 4000):
                fh.write(full[start:start + 4000])
                fh.flush()
                time.sleep(0.02)

    thread = threading.Thread(target=writer)
    thread.start()
    assert main(["stream", str(model_file), str(path), "--follow", "--jsonl",
                 "--idle-timeout", "1.5"]) == 0
    thread.join()
    captured = capsys.readouterr()
    messages = [json.loads(line) for line in captured.out.splitlines()]
    assert_same_ticks(messages, offline(model, read_table(tmp_path / "full.csv")[0]))
    assert "(idle)" in captured.err


def test_follow_a_parquet_file_replaced_by_longer_versions(model, recording, tmp_path):
    path = tmp_path / "growing.parquet"
    write_csv(recording, path, rows=slice(0, 200))

    def writer():  # each version written beside it and renamed over it
        for stop in range(400, recording.n_samples + 200, 200):
            time.sleep(0.1)
            write_csv(recording, tmp_path / "next.parquet", rows=slice(0, stop))
            os.replace(tmp_path / "next.parquet", path)

    messages = []

    class Keep:
        def send(self, message):
            messages.append(message)

    thread = threading.Thread(target=writer)
    thread.start()
    summary = run_stream(model.streaming_predictor(), TableSource(path, fs=50.0, follow=True),
                         [Keep()], idle_timeout=1.5, duration=60)
    thread.join()
    assert summary.received == {"table": recording.n_samples}
    write_csv(recording, tmp_path / "full.csv")
    assert_same_ticks(messages, offline(model, read_table(tmp_path / "full.csv")[0]))


def test_bad_lines_of_a_table_are_counted_not_fatal(model, recording, tmp_path):
    path = write_csv(recording, tmp_path / "rec.csv")
    lines = path.read_text().splitlines()
    lines[300] = lines[300].replace(lines[300].split(",")[2], "nan", 1)
    lines[301] = "1,2,3"
    lines[302] = "x" * 70000
    path.write_text("\n".join(lines) + "\n")
    summary = run_stream(model.streaming_predictor(), TableSource(path, fs=50.0), [])
    assert summary.faults["non_finite"] == summary.faults["malformed"] == \
        summary.faults["oversize"] == 1
    assert summary.samples == recording.n_samples and summary.stopped_by == "end"


def test_live_options_that_do_not_apply_are_refused(model_file, tmp_path, capsys):
    table = write_csv(simulate_recordings(n_experts=1, n_novices=0, duration=10.0,
                                          random_state=0)[0], tmp_path / "t.csv")
    for argv, needle in [
        ([str(table), "--udp", "PSM1=0"], "not both"),
        ([], "Give a SOURCE"),
        (["--udp", "PSM1"], "ARM=[HOST:]PORT"),
        (["--udp", "PSM1=0", "--udp", "PSM1=0"], "once per arm"),
        (["--udp", "PSM2=0"], "PSM1..PSMn"),
        (["--udp", "PSM1=0", "--length-unit", "mm"], "for tables"),
        (["--udp", "PSM1=0", "--fs", "50"], "--fs does not apply"),
        (["-", "--follow"], "follows a file"),
        (["--udp", "PSM1=0", "--idle-timeout", "-1"], "--idle-timeout must"),
        (["--udp", "PSM1=0", "--psm-frame", "base"], "give the ECM's port"),
        (["--udp", "PSM1=x"], "--udp 'PSM1=x': 'x' is not [HOST:]PORT"),
        (["--udp", "PSM1=0", "--speed", "2"], "--speed paces a replay"),
        (["-", "--speed", "0"], "--speed paces a replay"),
        (["-", "--psm-frame", "base"], "--psm-frame is the frame of the dVRK's"),
        (["--udp", "PSM1=0", "--send-every", "alarm"], "--send-every: what --send and"),
        (["--udp", "PSM1=0", "--send", "nowhere"], "--send: 'nowhere' is not"),
        ([str(table), "--stale-after", "1", "--idle-timeout", "2"],
         "--stale-after, --idle-timeout: for a live source"),
    ]:
        with pytest.raises(SystemExit) as exc:
            main(["stream", str(model_file), *argv])
        assert exc.value.code == 2
        assert needle in capsys.readouterr().err, argv


def test_source_may_follow_the_options_of_stream_only():
    from skcam.cli import build_parser

    parser = build_parser()
    args = parser.parse_args(["stream", "m.skcam", "--jsonl", "--send-every", "alarm", "-"])
    assert (args.model, args.source, args.jsonl, args.send_every) == ("m.skcam", "-", True,
                                                                       "alarm")
    assert parser.parse_args(["stream", "--udp", "PSM1=0", "m.skcam"]).source is None
    with pytest.raises(SystemExit):  # the other commands parse as before
        parser.parse_args(["info", "--debug", "m.skcam", "extra"])


# -- the end-to-end test: sender, receiver and controller processes ---------------------------
CONTROLLER = r"""
import json, socket, sys, time
sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
sock.bind(("127.0.0.1", 0))
sock.settimeout(0.2)
print(sock.getsockname()[1], flush=True)
messages, deadline, last = [], time.monotonic() + 100, None
while time.monotonic() < deadline and (last is None or time.monotonic() - last < 3):
    try:
        data = sock.recv(65536)
    except socket.timeout:
        continue
    last = time.monotonic()
    messages.append(json.loads(data))
json.dump(messages, sys.stdout)
"""

SENDER = r"""
import json, sys
from skcam.io import read_table
from skcam.online import replay_streamer
[rec] = read_table(sys.argv[1])
ports = {arm: tuple(address) for arm, address in json.loads(sys.argv[2]).items()}
print(replay_streamer(rec, ports, speed=1.0), flush=True)
"""


def test_end_to_end_sender_receiver_and_controller_processes(model_file, recording,
                                                             tmp_path):
    """The dVRK streamer replayed at 50 Hz real time -> skcam stream -> a controller."""
    table = write_csv(recording, tmp_path / "trial.csv")
    out = tmp_path / "offline"
    assert main(["predict", str(model_file), "--data", str(table), "--out", str(out),
                 "--plot", "none", "--quiet"]) == 0
    expected = pd.read_csv(out / "trial.csv")
    assert expected.alarm.sum() > 0
    procs = []
    try:
        controller = subprocess.Popen([sys.executable, "-c", CONTROLLER], env=env(),
                                      stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                      text=True)
        procs.append(controller)
        port = int(readline(controller, 30))
        receiver = subprocess.Popen(
            [sys.executable, "-c", "from skcam.cli import main; raise SystemExit(main())",
             "stream", str(model_file), *[f"--udp={a}=127.0.0.1:0" for a in PSMS],
             "--send", f"127.0.0.1:{port}", "--idle-timeout", "3"],
            env=env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        procs.append(receiver)
        listening = readline(receiver, 60)
        ports = {a: (h, int(p)) for a, h, p in re.findall(r"(PSM\d) ([\d.]+):(\d+)",
                                                            listening)}
        assert sorted(ports) == list(PSMS), listening
        sender = subprocess.Popen([sys.executable, "-c", SENDER, str(table),
                                   json.dumps(ports)], env=env(), stdout=subprocess.PIPE,
                                  stderr=subprocess.PIPE, text=True)
        procs.append(sender)
        sent, err = sender.communicate(timeout=90)
        assert sender.returncode == 0, err
        summary, err = receiver.communicate(timeout=60)
        assert receiver.returncode == 0, err
        assert "ticks" in summary, summary
        messages, err = controller.communicate(timeout=110)
        assert controller.returncode == 0, err
    finally:
        for proc in procs:
            proc.kill()
    messages = json.loads(messages)
    assert int(sent) == 3 * recording.n_samples
    assert f"{len(expected)} ticks, {expected.alarm.sum()} alarms, 0 stale" in summary
    assert [m["tick"] for m in messages] == list(range(len(expected)))
    np.testing.assert_allclose([m["time"] for m in messages], expected.time, rtol=0,
                               atol=1e-9)
    diff = np.abs(np.array([m["probability"] for m in messages])
                  - expected.calibrated_probability.to_numpy())
    assert np.all(diff <= float32_atol(expected.probability, expected.calibrated_probability))
    assert [m["alarm"] for m in messages] == expected.alarm.tolist()
    assert all(m["health"] == {"ok": True, "stale": [], "faults": 0} for m in messages)


def test_udp_sink_sends_only_alarms_when_asked(recording):
    controller = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    controller.bind(("127.0.0.1", 0))
    controller.settimeout(1.0)
    sink = UdpSink(controller.getsockname(), every="alarm")
    base = dict(time=1.0, stamp=1.0, probability=0.5, moving=False, stale=[], faults=0)
    assert not sink.send({"tick": 0, "alarm": False, **base})
    assert sink.send({"tick": 1, "alarm": True, **base})
    assert json.loads(controller.recv(65536))["tick"] == 1
    sink.close()
    controller.close()
    out = JsonLinesSink(every="alarm")
    assert out.every == "alarm"
    with pytest.raises(ValueError, match="every must be"):
        JsonLinesSink(every="sometimes")
    assert encode_streamer_datagram(1.0, [0, 0, 0]).startswith(b'{"measured_cp"')
