"""ROS bags in (dVRK topics, ROS 1 and ROS 2), Recordings out; bags written with rosbags."""

import numpy as np
import pytest
from rosbags.rosbag1 import Writer as Writer1
from rosbags.rosbag2 import Writer as Writer2
from rosbags.typesys import Stores, get_typestore
from sklearn.pipeline import make_pipeline

from skcam import (
    BalancedEnsembleClassifier,
    HorizonLabeller,
    KinematicFilter,
    LSTMClassifier,
    Windower,
    ZScore,
)
from skcam.datasets import Recording
from skcam.io import pedal_intervals, read_rosbag, write_rosbag
from skcam.metrics import confusion_table, format_confusion_table

T0 = 1_700_000_000.0  # a ROS-epoch-like start time, s


def _truth(t):
    """Smooth analytic trajectories: PSM positions (camera frame), jaws, ECM pose."""
    t = np.asarray(t, dtype=float)
    psm = np.stack([
        np.stack([0.02 * np.sin(0.7 * t + a), 0.01 * np.cos(0.4 * t + a), 0.1 + 0.005 * t / 10],
                 axis=-1) for a in (0.0, 1.0)], axis=1)
    jaw = np.stack([0.4 + 0.3 * np.sin(0.5 * t), -0.2 + 0.1 * np.cos(0.3 * t)], axis=1)
    ecm = np.stack([0.3 + 0.01 * np.sin(0.2 * t), 0.02 * t / 10, 0.5 + 0 * t], axis=1)
    angle = 0.3 * np.sin(0.25 * t)  # ECM rotates about z
    return psm, jaw, ecm, angle


def _rotation(angle):
    c, s = np.cos(angle), np.sin(angle)
    rot = np.zeros(angle.shape + (3, 3))
    rot[..., 0, 0], rot[..., 0, 1], rot[..., 1, 0], rot[..., 1, 1] = c, -s, s, c
    rot[..., 2, 2] = 1.0
    return rot


def _write_bag(path, *, ros=2, duration=10.0, rate=100.0, jitter=0.002, psm_frame="base",
               pose="PoseStamped", pedal=(), pedal_type="Joy", ecm=True, jaw=True,
               drop=None, seed=0):
    """A dVRK-like bag sampled from :func:`_truth`, each topic on its own jittered clock."""
    store = get_typestore(Stores.ROS1_NOETIC if ros == 1 else Stores.ROS2_HUMBLE)
    ty = store.types
    Header, Time = ty["std_msgs/msg/Header"], ty["builtin_interfaces/msg/Time"]
    Vec, Quat = ty["geometry_msgs/msg/Vector3"], ty["geometry_msgs/msg/Quaternion"]
    Point = ty["geometry_msgs/msg/Point"]
    serialize = store.serialize_ros1 if ros == 1 else store.serialize_cdr
    rng = np.random.default_rng(seed)

    def header(t):
        ns = int(round(t * 1e9))
        stamp = Time(sec=ns // 10**9, nanosec=ns % 10**9)
        return Header(seq=0, stamp=stamp, frame_id="") if ros == 1 else Header(
            stamp=stamp, frame_id="")

    def pose_msg(t, xyz, angle):
        q = Quat(x=0.0, y=0.0, z=float(np.sin(angle / 2)), w=float(np.cos(angle / 2)))
        if pose == "TransformStamped":
            return ty["geometry_msgs/msg/TransformStamped"](
                header=header(t), child_frame_id="", transform=ty["geometry_msgs/msg/Transform"](
                    translation=Vec(x=xyz[0], y=xyz[1], z=xyz[2]), rotation=q))
        return ty["geometry_msgs/msg/PoseStamped"](header=header(t), pose=ty[
            "geometry_msgs/msg/Pose"](position=Point(x=xyz[0], y=xyz[1], z=xyz[2]),
                                      orientation=q))

    messages = []  # (time, topic, msgtype, msg)
    n = int(duration * rate)
    topics = ["/PSM1/setpoint_cp", "/PSM2/setpoint_cp"]
    topics += ["/PSM1/jaw/setpoint_js", "/PSM2/jaw/setpoint_js"] if jaw else []
    topics += ["/ECM/setpoint_cp"] if ecm else []
    pose_type = f"geometry_msgs/msg/{pose}"
    for topic in topics:
        t = T0 + np.arange(n) / rate + rng.uniform(-jitter, jitter, n)
        t[0] = T0
        if drop is not None and topic == drop[0]:
            t = t[(t < T0 + drop[1]) | (t > T0 + drop[2])]
        psm, jaws, ecm_xyz, angle = _truth(t - T0)
        for k, tk in enumerate(t):
            if topic == "/ECM/setpoint_cp":
                msg = pose_msg(tk, [float(v) for v in ecm_xyz[k]], float(angle[k]))
                messages.append((tk, topic, pose_type, msg))
            elif topic.endswith("setpoint_cp"):
                i = int(topic[4]) - 1
                p = psm[k, i]
                if psm_frame == "base":  # p_base = R p_cam + t_ecm
                    p = _rotation(angle[k]) @ p + ecm_xyz[k]
                messages.append((tk, topic, pose_type, pose_msg(tk, [float(v) for v in p], 0.0)))
            else:
                i = int(topic[4]) - 1
                msg = ty["sensor_msgs/msg/JointState"](
                    header=header(tk), name=["jaw"], position=np.array([jaws[k, i]]),
                    velocity=np.zeros(0), effort=np.zeros(0))
                messages.append((tk, topic, "sensor_msgs/msg/JointState", msg))
    for start, end in pedal:
        for t, pressed in ((T0 + start, 1), (T0 + end, 0)):
            if pedal_type == "Joy":
                msg = ty["sensor_msgs/msg/Joy"](header=header(t), axes=np.zeros(0, np.float32),
                                                buttons=np.array([pressed], dtype=np.int32))
                messages.append((t, "/pedals/camera", "sensor_msgs/msg/Joy", msg))
            else:
                messages.append((t, "/pedals/camera", "std_msgs/msg/Bool",
                                 ty["std_msgs/msg/Bool"](data=bool(pressed))))
    messages.sort(key=lambda m: m[0])
    writer = Writer1(path) if ros == 1 else Writer2(path, version=9)
    with writer:
        conns = {}
        for _, topic, msgtype, _ in messages:
            if topic not in conns:
                conns[topic] = writer.add_connection(topic, msgtype, typestore=store)
        for t, topic, msgtype, msg in messages:
            writer.write(conns[topic], int(round(t * 1e9)), serialize(msg, msgtype))
    return path


@pytest.mark.parametrize("ros", [1, 2])
def test_base_frame_poses_are_transformed_into_the_camera_frame(tmp_path, ros):
    path = tmp_path / ("b.bag" if ros == 1 else "b")
    _write_bag(path, ros=ros, psm_frame="base")
    [rec] = read_rosbag(path, psm_frame="base", fs=50.0, surgeon="S1", task="suturing")
    grid = np.arange(rec.n_samples) / 50.0
    psm, jaw, ecm, _ = _truth(grid)
    assert rec.fs == 50.0 and rec.n_arms == 2 and rec.n_samples >= 499
    np.testing.assert_allclose(rec.position, psm, atol=2e-5)
    np.testing.assert_allclose(rec.gripper, jaw, atol=2e-4)
    np.testing.assert_allclose(rec.camera, ecm, atol=2e-5)
    meta = rec.metadata
    assert meta["labelled"] is True and meta["format"] == "rosbag"
    assert meta["checks"]["resampled"] is True and len(meta["checks"]["streams"]) == 5
    assert meta["checks"]["streams"]["/PSM1/setpoint_cp"]["source_fs"] == pytest.approx(100, 0.01)
    assert meta["camera_pedal"] is None
    assert (rec.surgeon, rec.task) == ("S1", "suturing")


def test_camera_frame_poses_are_used_as_they_are(tmp_path):
    _write_bag(tmp_path / "c", psm_frame="camera", pose="TransformStamped", jitter=0.0)
    [rec] = read_rosbag(tmp_path / "c", psm_frame="camera")
    assert rec.fs == 100.0
    psm, _, ecm, _ = _truth(np.arange(rec.n_samples) / 100.0)
    # exact up to the float64 resolution of the writer's epoch timestamps (~0.2 us)
    np.testing.assert_allclose(rec.position, psm, atol=1e-8)
    np.testing.assert_allclose(rec.camera, ecm, atol=1e-8)
    # read as if in the base frame, the positions would be wrong: the option matters
    [wrong] = read_rosbag(tmp_path / "c", psm_frame="base")
    assert np.abs(wrong.position - psm).max() > 0.1


@pytest.mark.parametrize("pedal_type", ["Joy", "Bool"])
def test_camera_pedal_presses_are_metadata_in_seconds_and_samples(tmp_path, pedal_type):
    presses = [(1.0, 1.8), (4.02, 6.5), (9.5, 12.0)]  # the last is still pressed at the end
    _write_bag(tmp_path / "p", pedal=presses, pedal_type=pedal_type)
    [rec] = read_rosbag(tmp_path / "p", fs=50.0)
    end = rec.n_samples / 50.0
    np.testing.assert_allclose(rec.metadata["camera_pedal"],
                               [[1.0, 1.8], [4.02, 6.5], [9.5, end]], atol=1e-6)
    np.testing.assert_array_equal(pedal_intervals(rec),
                                  [[50, 90], [201, 325], [475, rec.n_samples]])


def test_missing_topics_are_an_error_naming_the_topics_present(tmp_path):
    _write_bag(tmp_path / "m", jaw=False)
    with pytest.raises(ValueError, match=r"\['/PSM1/jaw/setpoint_js', '/PSM2/jaw/setpoint_js'\]"
                       r" are not in the bag\. Its topics are \['/ECM/setpoint_cp'"):
        read_rosbag(tmp_path / "m")
    [rec] = read_rosbag(tmp_path / "m", jaw_topic=None)
    np.testing.assert_array_equal(rec.gripper, 0.0)
    assert rec.metadata["gripper"] == "absent"
    with pytest.raises(ValueError, match=r"\['/PSM3/setpoint_cp'"):
        read_rosbag(tmp_path / "m", arms=("PSM1", "PSM3"), jaw_topic=None)


def test_bag_without_ecm_is_unlabelled(tmp_path):
    _write_bag(tmp_path / "n", ecm=False, psm_frame="camera")
    [rec] = read_rosbag(tmp_path / "n")
    assert rec.metadata["labelled"] is False and rec.metadata["topics"]["ecm"] is None
    np.testing.assert_array_equal(rec.camera, 0.0)
    with pytest.raises(ValueError, match="unlabelled"):
        HorizonLabeller().fit(rec)
    with pytest.raises(ValueError, match="psm_frame='base' transforms"):
        read_rosbag(tmp_path / "n", psm_frame="base")


def test_a_long_gap_in_one_topic_splits_the_recording(tmp_path):
    _write_bag(tmp_path / "g", duration=12.0, drop=("/PSM2/setpoint_cp", 5.0, 5.6))
    recs = read_rosbag(tmp_path / "g", psm_frame="base", fs=50.0, name="trial")
    assert [r.name for r in recs] == ["trial#1", "trial#2"]
    long_gaps = recs[0].metadata["checks"]["streams"]["/PSM2/setpoint_cp"]["long_gaps"]
    assert len(long_gaps) == 1 and 0.55 < long_gaps[0][1] - long_gaps[0][0] < 0.7
    assert recs[1].metadata["t_start"] == pytest.approx(5.6, abs=0.02)
    psm, _, _, _ = _truth(recs[1].metadata["t_start"] + np.arange(recs[1].n_samples) / 50.0)
    np.testing.assert_allclose(recs[1].position, psm, atol=2e-5)


def test_unsupported_message_type_and_options_are_errors(tmp_path):
    _write_bag(tmp_path / "u", pedal=[(1.0, 2.0)])
    with pytest.raises(ValueError, match="expected a pose"):
        read_rosbag(tmp_path / "u", pose_topic="/{arm}/jaw/setpoint_js", jaw_topic=None)
    with pytest.raises(ValueError, match="expected sensor_msgs/JointState"):
        read_rosbag(tmp_path / "u", jaw_topic="/{arm}/setpoint_cp", pose_topic="/ECM/setpoint_cp",
                    ecm_topic=None, arms=("PSM1",))
    with pytest.raises(ValueError, match="used for more than one role"):
        read_rosbag(tmp_path / "u", jaw_topic="/{arm}/setpoint_cp")
    with pytest.raises(ValueError, match="psm_frame must be one of"):
        read_rosbag(tmp_path / "u", psm_frame="world")


@pytest.mark.parametrize("ros_version", [1, 2])
def test_write_rosbag_read_rosbag_round_trip(tmp_path, small_recordings, ros_version):
    full = small_recordings[0]
    rec = Recording(position=full.position[:1000], gripper=full.gripper[:1000],
                    camera=full.camera[:1000], fs=full.fs, name="r")
    path = tmp_path / ("r.bag" if ros_version == 1 else "r")
    write_rosbag(rec, path, ros_version=ros_version, pedal=[[1.0, 2.0]])
    [back] = read_rosbag(path, arms=("PSM1", "PSM2", "PSM3"))
    assert back.fs == rec.fs and back.n_samples == rec.n_samples
    np.testing.assert_allclose(back.position, rec.position, atol=1e-9)
    np.testing.assert_allclose(back.gripper, rec.gripper, atol=1e-9)
    np.testing.assert_allclose(back.camera, rec.camera, atol=1e-9)
    assert back.metadata["camera_pedal"] == [[1.0, 2.0]]


def test_rosbag_goes_through_labeller_pipeline_and_report(tmp_path, small_recordings):
    """Done-criterion: ROS bags -> labeller -> pipeline -> report; pedals validate labels."""
    recs = []
    for k, rec in enumerate(small_recordings[:2]):  # the expert's two tasks
        pedal = (rec.metadata["camera_movements"] / rec.fs).tolist()
        path = write_rosbag(rec, tmp_path / f"bag{k}", pedal=pedal)
        recs += read_rosbag(path, arms=("PSM1", "PSM2", "PSM3"), surgeon=rec.surgeon,
                            expertise=rec.expertise, task=rec.task)
    lab = HorizonLabeller(horizon=0.0, history=2.0, negatives_per_positive=4,
                          group_by="recording", random_state=0)
    X, y, groups = lab.fit_resample(recs)
    assert y.sum() >= 10
    # the detected movements match the pedal presses (movements_ holds them widened by
    # the labeller's margin)
    for rec in recs:
        presses, moves = pedal_intervals(rec), lab.movements_[rec.name]
        assert len(moves) == len(presses)
        np.testing.assert_allclose(moves[:, 0] + round(lab.margin * rec.fs), presses[:, 0],
                                   atol=0.3 * rec.fs)
    test = groups == recs[0].name
    pipe = make_pipeline(
        KinematicFilter(), Windower(duration=1.0), ZScore(),
        BalancedEnsembleClassifier(LSTMClassifier(hidden_sizes=(8,), max_epochs=3,
                                                  batch_size=32, n_threads=1),
                                   n_estimators=2, random_state=0),
    ).fit(X[~test], y[~test])
    table = confusion_table(y[test], pipe.predict(X[test]))
    assert table.sum() == test.sum()
    assert "Before Camera Movement" in format_confusion_table(table, decimals=0)


def test_a_corrupted_bag_is_a_value_error_naming_the_file(tmp_path):
    # before: rosbags' AnyReaderError ("Invalid string length ... at offset 12"), no file
    path = _write_bag(tmp_path / "bag.bag", ros=1, duration=2.0)
    raw = bytearray(path.read_bytes())
    raw[13:17] = b"\xff\xff\xff\x7f"
    (tmp_path / "bad.bag").write_bytes(bytes(raw))
    with pytest.raises(ValueError, match=r"bad.bag: cannot read the bag \(.*corrupted"):
        read_rosbag(tmp_path / "bad.bag")
    (tmp_path / "junk.bag").write_bytes(b"not a bag at all")
    with pytest.raises(ValueError, match="junk.bag: cannot read the bag"):
        read_rosbag(tmp_path / "junk.bag")
