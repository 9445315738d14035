"""dVRK / da Vinci research recordings in ROS bags (ROS 1 or ROS 2), read with ``rosbags``."""

from pathlib import Path

import numpy as np

from ..datasets import Recording
from ..utils import import_optional
from ._checks import SampleChecks, check_units, regularize

__all__ = ["pedal_intervals", "read_rosbag", "write_rosbag"]

_PSM_FRAMES = ("camera", "base")
_TIME_SOURCES = ("header", "log")


def _stamp(msg, log_ns, time_source):
    header = getattr(msg, "header", None)
    if time_source == "header" and header is not None:
        ns = int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)
        if ns > 0:
            return ns
    return int(log_ns)


def _pose(msg, topic, msgtype):
    """Position (3,) and quaternion (x, y, z, w) of a pose or transform message."""
    body = msg
    for attr in ("pose", "transform"):
        if hasattr(body, attr):
            body = getattr(body, attr)
    position = getattr(body, "position", None) or getattr(body, "translation", None)
    orientation = getattr(body, "orientation", None) or getattr(body, "rotation", None)
    if position is None or orientation is None:
        raise ValueError(
            f"Topic {topic} has messages of type {msgtype}; expected a pose "
            "(geometry_msgs/PoseStamped, Pose, TransformStamped or Transform)."
        )
    return ([position.x, position.y, position.z],
            [orientation.x, orientation.y, orientation.z, orientation.w])


def _jaw(msg, topic, msgtype):
    position = getattr(msg, "position", None)
    if position is None:
        raise ValueError(f"Topic {topic} has messages of type {msgtype}; expected "
                         "sensor_msgs/JointState with the jaw angle in position[0].")
    return float(position[0]) if len(position) else np.nan


def _pressed(msg, topic, msgtype):
    if hasattr(msg, "buttons"):
        return len(msg.buttons) > 0 and msg.buttons[0] > 0
    if hasattr(msg, "data"):
        return bool(msg.data)
    raise ValueError(f"Topic {topic} has messages of type {msgtype}; expected sensor_msgs/Joy "
                     "(buttons[0] > 0 while pressed) or std_msgs/Bool.")


def _rotation_matrices(quaternions):
    """(n, 3, 3) rotation matrices of unit quaternions (x, y, z, w)."""
    x, y, z, w = quaternions.T
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
        np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
        np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
    ], axis=1)


def _continuous(quaternions):
    """Flip signs so consecutive quaternions lie in the same hemisphere (for interpolation)."""
    q = quaternions.copy()
    if len(q) > 1:
        dots = np.einsum("ij,ij->i", q[1:], q[:-1])
        q[1:] *= np.cumprod(np.where(dots < 0, -1.0, 1.0))[:, None]
    return q


def _intervals(events, t0, t1):
    """``[start, end]`` seconds (relative to t0) of the presses among (time, pressed) events."""
    out, start = [], None
    for t, pressed in events:
        if pressed and start is None:
            start = t
        elif not pressed and start is not None:
            out.append((start, t))
            start = None
    if start is not None:
        out.append((start, t1))
    return [[float(max(a, t0) - t0), float(min(b, t1) - t0)] for a, b in out if b > t0 and a < t1]


def _is_reader_error(exc):
    """An exception of rosbags, or of the bytes it parses (truncated, corrupted files)."""
    import struct

    return (type(exc).__module__.split(".")[0] == "rosbags"
            or isinstance(exc, (struct.error, UnicodeDecodeError, EOFError, OSError,
                                KeyError, IndexError)))


def read_rosbag(path, *, arms=("PSM1", "PSM2"), pose_topic="/{arm}/setpoint_cp",
                jaw_topic="/{arm}/jaw/setpoint_js", ecm_topic="/ECM/setpoint_cp",
                pedal_topic="/pedals/camera", psm_frame="camera", fs=None,
                time_source="header", name=None, surgeon="unknown", expertise="unknown",
                task="unknown", metadata=None, checks=None):
    """Read a dVRK / da Vinci research recording from a ROS 1 or ROS 2 bag.

    Instrument tool-tip positions come from each arm's Cartesian pose topic, gripper
    angles from its jaw joint state, the camera trajectory from the ECM's Cartesian
    pose, and camera-pedal presses (when recorded) from the pedal topic. Every topic
    is timestamped on its own; all are linearly interpolated onto one uniform grid at
    ``fs`` over the time span they share (see :func:`regularize`). The bag is read
    with the pure-Python ``rosbags`` package: no ROS installation is needed.

    Parameters
    ----------
    path : str or path-like, or list of them
        A ROS 1 ``*.bag`` file (or several split ones), or a ROS 2 bag folder.
    arms : tuple of str, default=("PSM1", "PSM2")
        The instrument arms, in the order of the Recording's arms.
    pose_topic, jaw_topic : str, default="/{arm}/setpoint_cp", "/{arm}/jaw/setpoint_js"
        Topic templates, ``{arm}`` replaced by each of ``arms``: a pose
        (``geometry_msgs/PoseStamped``, ``TransformStamped``, ``Pose`` or ``Transform``)
        and a ``sensor_msgs/JointState`` whose ``position[0]`` is the jaw angle (rad).
        Use ``"/{arm}/measured_cp"`` etc. for measured rather than commanded values.
        ``jaw_topic=None`` when no jaw is recorded: the gripper is then zeros and
        ``metadata["gripper"]`` says ``"absent"``.
    ecm_topic : str or None, default="/ECM/setpoint_cp"
        Pose of the camera arm (ECM). None, or a bag without the topic, gives an
        **unlabelled** recording (camera zeros, ``metadata["labelled"]`` False).
    pedal_topic : str or None, default="/pedals/camera"
        Camera pedal: ``sensor_msgs/Joy`` with ``buttons[0] > 0`` while pressed (the
        dVRK console's convention), or ``std_msgs/Bool``. Presses are stored in
        ``metadata["camera_pedal"]`` as ``[start, end]`` seconds from the first sample;
        :func:`pedal_intervals` gives them as sample indices.
    psm_frame : {"camera", "base"}, default="camera"
        Frame of the PSM poses. ``"camera"``: already relative to the camera (ECM tip)
        frame, the dVRK convention on a da Vinci with setup joints (``PSM/measured_cp``
        is reported w.r.t. the camera frame, ``ECM/measured_cp`` w.r.t. the patient
        cart); positions are used as they are. ``"base"``: PSM and ECM poses share one
        base frame (e.g. the ``local`` poses of arms on a common cart registration, or a
        simulator); positions are transformed into the ECM tip frame,
        ``p_cam = R_ecm(t)^T (p_psm(t) - t_ecm(t))``, with the ECM pose at the same time.
    fs : float or None, default=None
        Rate of the Recording in Hz; None uses the first arm's median pose rate
        (rounded to whole Hz within 2 %). Pass one rate for every bag of a data set.
    time_source : {"header", "log"}, default="header"
        Timestamps from each message's ``header.stamp`` (falling back to the time it
        was logged when a message has no header or a zero stamp), or the log time.
    name : str, default=None
        Name of the Recording; the bag's stem when None.
    surgeon, expertise, task : str, default="unknown"
        Stored on the Recording.
    metadata : dict, default=None
        Extra metadata.
    checks : SampleChecks, dict or None, default=None
        Handling of gaps, duplicated or non-uniform timestamps, repeats and units.

    Returns
    -------
    recordings : list of Recording
        One per contiguous segment (one unless long gaps split the bag).

    Notes
    -----
    The camera endpoint is the ECM pose's translation (patient-cart frame); the
    camera frame is the ECM tip frame, whose orientation with an angled (30°)
    endoscope differs from the optical frame by a constant rotation.
    :class:`~skcam.labelling.HorizonLabeller` detects camera movements from this
    camera trajectory, as it does for every Recording. Pedal presses are metadata, to
    validate the detection (a press without ECM motion moves nothing; compare
    :func:`pedal_intervals` with the labeller's ``movements_``): they are not used as
    labels.

    See Also
    --------
    write_rosbag : Write a Recording as a dVRK-style bag.
    pedal_intervals : Pedal presses as sample indices.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> from skcam.datasets import simulate_recordings
    >>> from skcam.io import read_rosbag, write_rosbag
    >>> [rec] = simulate_recordings(n_experts=1, n_novices=0, tasks=("uterine_horn_dissection",),
    ...                             duration=20.0, random_state=0)
    >>> bag = write_rosbag(rec, pathlib.Path(tempfile.mkdtemp()) / "trial",
    ...                    pedal=[[2.0, 3.5]])
    >>> [back] = read_rosbag(bag, arms=("PSM1", "PSM2", "PSM3"))
    >>> back.fs, back.n_arms, back.metadata["camera_pedal"]
    (50.0, 3, [[2.0, 3.5]])
    >>> bool(abs(back.position - rec.position).max() < 1e-12)
    True
    """
    import_optional("rosbags", "io", purpose="Reading and writing ROS bags")
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    checks = SampleChecks.coerce(checks)
    if psm_frame not in _PSM_FRAMES:
        raise ValueError(f"psm_frame must be one of {_PSM_FRAMES}; got {psm_frame!r}.")
    if time_source not in _TIME_SOURCES:
        raise ValueError(f"time_source must be one of {_TIME_SOURCES}; got {time_source!r}.")
    arms = tuple(arms)
    if not arms:
        raise ValueError("arms must name at least one instrument arm, e.g. ('PSM1', 'PSM2').")
    paths = [Path(p) for p in (path if isinstance(path, (list, tuple)) else [path])]
    source = str(paths[0]) if len(paths) == 1 else f"{paths[0]} (+{len(paths) - 1} bags)"

    pose_topics = [pose_topic.format(arm=a) for a in arms]
    jaw_topics = [jaw_topic.format(arm=a) for a in arms] if jaw_topic is not None else []
    roles = [(t, "pose") for t in pose_topics] + [(t, "jaw") for t in jaw_topics]
    roles += [(ecm_topic, "pose")] if ecm_topic is not None else []
    roles += [(pedal_topic, "pedal")] if pedal_topic is not None else []
    wanted = dict(roles)
    if len(wanted) != len(roles):
        topics = [t for t, _ in roles]
        raise ValueError(f"Topics {sorted({t for t in topics if topics.count(t) > 1})} are used "
                         "for more than one role (arm pose, jaw, ECM, pedal).")
    data = {t: [] for t in wanted}
    try:
        with AnyReader(paths, default_typestore=get_typestore(Stores.ROS2_HUMBLE)) as reader:
            available = sorted(reader.topics)
            required = pose_topics + jaw_topics
            absent = [t for t in required if t not in reader.topics]
            if absent:
                raise ValueError(
                    f"{source}: topics {absent} are not in the bag. Its topics are {available}; "
                    "set arms, pose_topic or jaw_topic (jaw_topic=None when no jaw is recorded)."
                )
            connections = [c for c in reader.connections if c.topic in wanted]
            for conn, log_ns, raw in reader.messages(connections=connections):
                msg = reader.deserialize(raw, conn.msgtype)
                kind = wanted[conn.topic]
                ns = _stamp(msg, log_ns, time_source)
                if kind == "pose":
                    data[conn.topic].append((ns, *_pose(msg, conn.topic, conn.msgtype)))
                elif kind == "jaw":
                    data[conn.topic].append((ns, _jaw(msg, conn.topic, conn.msgtype)))
                else:
                    data[conn.topic].append((ns, _pressed(msg, conn.topic, conn.msgtype)))
    except Exception as exc:  # rosbags' own errors name no file and no fix: name both
        if not _is_reader_error(exc):
            raise
        raise ValueError(f"{source}: cannot read the bag ({type(exc).__name__}: {exc}); it is "
                         "corrupted, truncated or not a ROS 1/ROS 2 bag.") from exc

    has_ecm = ecm_topic is not None and len(data.get(ecm_topic, [])) >= 2
    if psm_frame == "base" and not has_ecm:
        raise ValueError(
            f"{source}: psm_frame='base' transforms the PSM poses into the camera frame with "
            f"the ECM pose, but the bag has no ECM topic {ecm_topic!r} (topics: {available})."
        )
    origin = min(row[0] for rows in data.values() for row in rows)

    def stream(topic, kind):
        rows = sorted(data[topic], key=lambda r: r[0])
        t = (np.array([r[0] for r in rows], dtype=np.int64) - origin) * 1e-9
        if kind == "pose":
            q = _continuous(np.array([r[2] for r in rows], dtype=np.float64))
            return t, np.column_stack([np.array([r[1] for r in rows], dtype=np.float64), q])
        return t, np.array([r[1] for r in rows], dtype=np.float64)

    streams = {t: stream(t, "pose") for t in pose_topics}
    streams.update({t: stream(t, "jaw") for t in jaw_topics})
    if has_ecm:
        streams[ecm_topic] = stream(ecm_topic, "pose")
    pedal_events = None
    if pedal_topic is not None and data.get(pedal_topic):
        rows = sorted(data[pedal_topic], key=lambda r: r[0])
        pedal_events = [((ns - origin) * 1e-9, pressed) for ns, pressed in rows]

    segments = regularize(streams, fs=fs, checks=checks, source=source)
    recordings = []
    for grid, out, report in segments:
        m = len(grid)
        position = np.stack([out[t][:, :3] for t in pose_topics], axis=1)
        if has_ecm:
            ecm = out[ecm_topic]
            camera = ecm[:, :3]
            if psm_frame == "base":
                q = ecm[:, 3:] / np.linalg.norm(ecm[:, 3:], axis=1, keepdims=True)
                rot = _rotation_matrices(q)
                position = np.einsum("nji,naj->nai", rot, position - camera[:, None, :])
        else:
            camera = np.zeros((m, 3))
        gripper = (np.column_stack([out[t][:, 0] for t in jaw_topics]) if jaw_topics
                   else np.zeros((m, len(arms))))
        meta = {**(metadata or {}), "source": source, "format": "rosbag",
                "labelled": bool(has_ecm), "t_start": report["t_start"], "checks": report,
                "topics": {"pose": pose_topics, "jaw": jaw_topics,
                           "ecm": ecm_topic if has_ecm else None,
                           "pedal": pedal_topic if pedal_events is not None else None},
                "psm_frame": psm_frame, "arms": list(arms),
                "camera_pedal": (None if pedal_events is None else
                                 _intervals(pedal_events, grid[0], grid[-1] + 1.0 / report["fs"]))}
        if not jaw_topics:
            meta["gripper"] = "absent"
        check_units(position, gripper, camera if has_ecm else None, None, checks, source)
        base = name if name is not None else paths[0].stem
        recordings.append(Recording(
            position=position, gripper=gripper, camera=camera, fs=report["fs"],
            surgeon=surgeon, expertise=expertise, task=task,
            name=base if len(segments) == 1 else f"{base}#{report['segment'] + 1}",
            metadata=meta,
        ))
    return recordings


def write_rosbag(recording, path, *, ros_version=2, arms=None, pose_topic="/{arm}/setpoint_cp",
                 jaw_topic="/{arm}/jaw/setpoint_js", ecm_topic="/ECM/setpoint_cp",
                 pedal_topic="/pedals/camera", pedal=None):
    """Write a Recording as a dVRK-style ROS bag that :func:`read_rosbag` reads back.

    Per arm a ``geometry_msgs/PoseStamped`` (tool-tip position in the camera frame,
    identity orientation: a Recording has no instrument orientation) and a
    ``sensor_msgs/JointState`` (jaw angle), one message per sample; the camera endpoint
    as the ECM's ``PoseStamped`` (identity orientation) when the recording is
    labelled; camera-pedal presses as ``sensor_msgs/Joy`` (``buttons[0]`` 1 on press, 0
    on release). Timestamps (header and log time) are ``metadata["t_start"]`` (or 0)
    plus the sample times. Useful to test a pipeline on bags, or to share simulated
    recordings with ROS tools.

    Parameters
    ----------
    recording : Recording
        The recording to write.
    path : str or path-like
        Destination: a ROS 2 bag folder, or a ROS 1 ``*.bag`` file; must not exist.
    ros_version : {1, 2}, default=2
        ROS 2 (sqlite3 storage, bag format 9) or ROS 1.
    arms : tuple of str, default=None
        Arm names, ``PSM1, PSM2, ...`` when None.
    pose_topic, jaw_topic, ecm_topic, pedal_topic : str
        Topic templates, as in :func:`read_rosbag`.
    pedal : list of [start, end] or None, default=None
        Pedal presses in seconds from the first sample; None writes those of
        ``metadata["camera_pedal"]`` if any, and no pedal topic otherwise.

    Returns
    -------
    path : pathlib.Path
        The bag written.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> import numpy as np
    >>> from skcam.datasets import Recording
    >>> from skcam.io import read_rosbag, write_rosbag
    >>> rec = Recording(position=np.full((100, 1, 3), 0.05), gripper=np.zeros((100, 1)),
    ...                 camera=np.zeros((100, 3)))
    >>> bag = write_rosbag(rec, pathlib.Path(tempfile.mkdtemp()) / "t.bag", ros_version=1)
    >>> read_rosbag(bag, arms=("PSM1",))[0].position[0].tolist()
    [[0.05, 0.05, 0.05]]
    """
    import_optional("rosbags", "io", purpose="Reading and writing ROS bags")
    from rosbags.typesys import Stores, get_typestore

    if not isinstance(recording, Recording):
        raise ValueError(f"write_rosbag takes a Recording; got {type(recording).__name__}.")
    if ros_version not in (1, 2):
        raise ValueError(f"ros_version must be 1 or 2; got {ros_version!r}.")
    rec = recording
    arms = tuple(arms) if arms is not None else tuple(f"PSM{i + 1}" for i in range(rec.n_arms))
    if len(arms) != rec.n_arms:
        raise ValueError(f"arms names {len(arms)} arms; the recording has {rec.n_arms}.")
    path = Path(path)
    store = get_typestore(Stores.ROS1_NOETIC if ros_version == 1 else Stores.ROS2_HUMBLE)
    types = store.types
    Header, Time = types["std_msgs/msg/Header"], types["builtin_interfaces/msg/Time"]
    PoseStamped, Pose = types["geometry_msgs/msg/PoseStamped"], types["geometry_msgs/msg/Pose"]
    Point, Quaternion = types["geometry_msgs/msg/Point"], types["geometry_msgs/msg/Quaternion"]
    JointState, Joy = types["sensor_msgs/msg/JointState"], types["sensor_msgs/msg/Joy"]
    serialize = store.serialize_ros1 if ros_version == 1 else store.serialize_cdr

    t_start = rec.metadata.get("t_start", 0.0)
    t_start = float(t_start) if isinstance(t_start, (int, float)) else 0.0
    stamps = np.round((t_start + np.arange(rec.n_samples) / rec.fs) * 1e9).astype(np.int64)
    if pedal is None:
        pedal = rec.metadata.get("camera_pedal") or []
    events = []
    for start, end in pedal:
        events += [(int(round((t_start + float(start)) * 1e9)), 1),
                   (int(round((t_start + float(end)) * 1e9)), 0)]

    def header(ns, seq):
        stamp = Time(sec=int(ns // 1_000_000_000), nanosec=int(ns % 1_000_000_000))
        if ros_version == 1:
            return Header(seq=seq, stamp=stamp, frame_id="")
        return Header(stamp=stamp, frame_id="")

    def pose(ns, seq, xyz):
        return PoseStamped(header=header(ns, seq), pose=Pose(
            position=Point(x=float(xyz[0]), y=float(xyz[1]), z=float(xyz[2])),
            orientation=Quaternion(x=0.0, y=0.0, z=0.0, w=1.0)))

    if ros_version == 1:
        from rosbags.rosbag1 import Writer
        writer = Writer(path)
    else:
        from rosbags.rosbag2 import Writer
        writer = Writer(path, version=9)
    labelled = rec.metadata.get("labelled", True) is not False
    with writer:
        def connect(topic, msgtype):
            return writer.add_connection(topic, msgtype, typestore=store)

        conns = {}
        for arm in arms:
            conns[pose_topic.format(arm=arm)] = connect(pose_topic.format(arm=arm),
                                                        PoseStamped.__msgtype__)
            conns[jaw_topic.format(arm=arm)] = connect(jaw_topic.format(arm=arm),
                                                       JointState.__msgtype__)
        if labelled:
            conns[ecm_topic] = connect(ecm_topic, PoseStamped.__msgtype__)
        pedal_conn = connect(pedal_topic, Joy.__msgtype__) if events else None
        events.sort()
        e = 0
        for k, ns in enumerate(stamps.tolist()):
            while e < len(events) and events[e][0] <= ns:
                ens, pressed = events[e]
                joy = Joy(header=header(ens, e), axes=np.zeros(0, dtype=np.float32),
                          buttons=np.array([pressed], dtype=np.int32))
                writer.write(pedal_conn, ens, serialize(joy, Joy.__msgtype__))
                e += 1
            for i, arm in enumerate(arms):
                msg = pose(ns, k, rec.position[k, i])
                writer.write(conns[pose_topic.format(arm=arm)], ns,
                             serialize(msg, PoseStamped.__msgtype__))
                jaw = JointState(header=header(ns, k), name=["jaw"],
                                 position=np.array([rec.gripper[k, i]]),
                                 velocity=np.zeros(0), effort=np.zeros(0))
                writer.write(conns[jaw_topic.format(arm=arm)], ns,
                             serialize(jaw, JointState.__msgtype__))
            if labelled:
                writer.write(conns[ecm_topic], ns,
                             serialize(pose(ns, k, rec.camera[k]), PoseStamped.__msgtype__))
        for ens, pressed in events[e:]:
            joy = Joy(header=header(ens, 0), axes=np.zeros(0, dtype=np.float32),
                      buttons=np.array([pressed], dtype=np.int32))
            writer.write(pedal_conn, ens, serialize(joy, Joy.__msgtype__))
    return path


def pedal_intervals(recording):
    """Camera-pedal presses of a recording as ``[start, end)`` sample indices.

    The same format as :attr:`HorizonLabeller.movements_
    <skcam.labelling.HorizonLabeller>`, to compare the camera movements detected on
    the camera trajectory with the surgeon's pedal presses.

    Parameters
    ----------
    recording : Recording
        A recording whose ``metadata["camera_pedal"]`` holds ``[start, end]`` seconds
        (as :func:`read_rosbag` stores them).

    Returns
    -------
    intervals : ndarray of shape (n_presses, 2), dtype int
        Onset and end sample of each press, clipped to the recording.

    Examples
    --------
    >>> import numpy as np
    >>> from skcam.datasets import Recording
    >>> from skcam.io import pedal_intervals
    >>> rec = Recording(position=np.zeros((500, 1, 3)), gripper=np.zeros((500, 1)),
    ...                 camera=np.zeros((500, 3)), metadata={"camera_pedal": [[1.0, 2.5]]})
    >>> pedal_intervals(rec)
    array([[ 50, 125]])
    """
    if not isinstance(recording, Recording):
        raise ValueError(f"pedal_intervals takes a Recording; got {type(recording).__name__}.")
    presses = recording.metadata.get("camera_pedal")
    if presses is None:
        raise ValueError(
            f"Recording {recording.name!r} has no camera-pedal data (metadata['camera_pedal'] "
            "is absent: the bag had no pedal topic, or it was not read with read_rosbag)."
        )
    arr = np.asarray(presses, dtype=np.float64).reshape(-1, 2)
    idx = np.clip(np.round(arr * recording.fs).astype(np.int64), 0, recording.n_samples)
    return idx[idx[:, 1] > idx[:, 0]] if len(idx) else np.empty((0, 2), dtype=np.int64)
