"""The dVRK socket streamer's wire format: decode its JSON datagrams, and replay a recording in it.

The da Vinci Research Kit console streams robot state without ROS through its socket
streamer (sawSocketStreamer): per arm, one UDP datagram per update holding the
configured fields as JSON, e.g. ``{"measured_cp": {"Position": {"Rotation": [[...]],
"Translation": [x, y, z]}, "Timestamp": 19.699, "Valid": true}, "jaw/measured_js":
{"Position": [theta], "Timestamp": ...}}``, translations in metres, the jaw in radians,
timestamps in seconds of the console's clock.
"""

import json
import math
import socket
import time
from numbers import Real

import numpy as np
from sklearn.utils import Bunch

from ..datasets import Recording

__all__ = ["DatagramError", "decode_streamer_datagram", "encode_streamer_datagram",
           "replay_streamer"]

#: Pose fields an arm may stream, in the order ``pose="auto"`` looks for them.
POSE_FIELDS = ("measured_cp", "setpoint_cp")
JAW_FIELDS = ("jaw/measured_js", "jaw/setpoint_js")
#: Fault kinds of a datagram refused by :func:`decode_streamer_datagram`.
DATAGRAM_FAULTS = ("oversize", "malformed", "wrong_type", "non_finite", "out_of_range",
                   "invalid")


class DatagramError(ValueError):
    """A datagram refused by :func:`decode_streamer_datagram`; ``kind`` names the fault.

    ``kind`` is one of ``"oversize"``, ``"malformed"`` (not UTF-8 JSON, not an object,
    a field missing), ``"wrong_type"``, ``"non_finite"`` (NaN or infinity),
    ``"out_of_range"`` (beyond ``max_abs``) and ``"invalid"`` (``"Valid": false``).

    Parameters
    ----------
    kind : str
        The fault (one of :data:`DATAGRAM_FAULTS`).
    message : str
        What was wrong.

    Examples
    --------
    >>> from skcam.online import DatagramError, decode_streamer_datagram
    >>> try:
    ...     decode_streamer_datagram(b'{"measured_cp": 3}')
    ... except DatagramError as exc:
    ...     print(exc.kind)
    wrong_type
    """

    def __init__(self, kind, message):
        super().__init__(message)
        self.kind = kind


def _refuse_constant(name):
    raise DatagramError("non_finite", f"the datagram holds {name}, not a finite number.")


def _number(value, where, max_abs):
    if isinstance(value, bool) or not isinstance(value, Real):
        raise DatagramError("wrong_type", f"{where} is a {type(value).__name__}, not a number.")
    value = float(value)
    if not math.isfinite(value):  # 1e999 parses as infinity
        raise DatagramError("non_finite", f"{where} is not finite.")
    if abs(value) > max_abs:
        raise DatagramError("out_of_range", f"{where} = {value:g} is beyond {max_abs:g}.")
    return value


def _numbers(value, where, n, max_abs):
    if not isinstance(value, list) or len(value) != n:
        raise DatagramError("wrong_type", f"{where} must be a list of {n} numbers.")
    return [_number(v, f"{where}[{i}]", max_abs) for i, v in enumerate(value)]


def _field(message, names, what):
    if not isinstance(names, tuple):
        names = (names,)
    for name in names:
        if name in message:
            value = message[name]
            if not isinstance(value, dict):
                raise DatagramError("wrong_type", f"{name!r} is a {type(value).__name__}, "
                                    "not an object.")
            return name, value
    return None, None


def decode_streamer_datagram(data, *, pose="auto", jaw="auto", max_bytes=16384,
                             max_abs=1e3):
    """Decode one socket-streamer datagram of one arm, or refuse it naming the fault.

    A datagram is hostile until checked: its size is bounded before it is decoded,
    NaN and infinity are refused (Python's JSON reader accepts them), every field is
    type-checked, and values beyond ``max_abs`` are refused.

    Parameters
    ----------
    data : bytes
        The datagram.
    pose : "auto" or str, default="auto"
        The pose field: ``"measured_cp"`` or ``"setpoint_cp"`` (what the streamer is
        configured to send); ``"auto"``: the first of them present.
    jaw : "auto", str or None, default="auto"
        The jaw field (``"jaw/measured_js"``, ``"jaw/setpoint_js"``); ``"auto"``: the
        first present; None: ignore it. A datagram without it has ``jaw`` None (an ECM's).
    max_bytes : int, default=16384
        Largest datagram accepted.
    max_abs : float, default=1e3
        Largest plausible magnitude of a translation (m) or jaw angle (rad).

    Returns
    -------
    sample : Bunch
        ``timestamp`` (s, the pose's ``Timestamp``), ``translation`` (ndarray (3,), m),
        ``rotation`` (ndarray (3, 3), or None when the pose has none), ``jaw`` (float, rad,
        or None) and ``field`` (the pose field read).

    Raises
    ------
    DatagramError
        A ValueError whose ``kind`` names the fault.

    Examples
    --------
    >>> from skcam.online import decode_streamer_datagram
    >>> sample = decode_streamer_datagram(
    ...     b'{"measured_cp": {"Position": {"Rotation": [[1,0,0],[0,1,0],[0,0,1]],'
    ...     b' "Translation": [0.01, -0.02, 0.1]}, "Timestamp": 19.699, "Valid": true},'
    ...     b' "jaw/measured_js": {"Position": [0.4], "Timestamp": 19.699}}')
    >>> sample.timestamp, sample.translation.tolist(), sample.jaw, sample.field
    (19.699, [0.01, -0.02, 0.1], 0.4, 'measured_cp')
    >>> try:
    ...     decode_streamer_datagram(b'{"measured_cp": {"Position": {"Translation": '
    ...                              b'[NaN, 0, 0]}, "Timestamp": 1.0}}')
    ... except ValueError as exc:
    ...     print(exc.kind, "-", exc)
    non_finite - the datagram holds NaN, not a finite number.
    """
    if not isinstance(data, (bytes, bytearray)):
        raise DatagramError("wrong_type", f"a datagram is bytes; got {type(data).__name__}.")
    if len(data) > max_bytes:
        raise DatagramError("oversize", f"a datagram of more than {max_bytes} bytes.")
    try:
        message = json.loads(bytes(data).decode("utf-8"), parse_constant=_refuse_constant)
    except DatagramError:
        raise
    except (UnicodeDecodeError, ValueError, RecursionError) as exc:
        raise DatagramError("malformed", f"not UTF-8 JSON ({type(exc).__name__}).") from None
    if not isinstance(message, dict):
        raise DatagramError("malformed", f"the datagram is a JSON {type(message).__name__}, "
                            "not an object.")
    name, body = _field(message, POSE_FIELDS if pose == "auto" else pose, "pose")
    if body is None:
        raise DatagramError("malformed", f"no pose field "
                            f"({' or '.join(POSE_FIELDS) if pose == 'auto' else pose}).")
    valid = body.get("Valid", True)
    if not isinstance(valid, bool):
        raise DatagramError("wrong_type", f"{name}.Valid is not a bool.")
    if not valid:
        raise DatagramError("invalid", f"{name} is marked not valid.")
    position = body.get("Position")
    if not isinstance(position, dict):
        raise DatagramError("wrong_type" if position is not None else "malformed",
                            f"{name}.Position must be an object with a Translation.")
    if "Translation" not in position:
        raise DatagramError("malformed", f"{name}.Position has no Translation.")
    translation = np.array(_numbers(position["Translation"], f"{name}.Translation", 3,
                                    max_abs))
    rotation = None
    if "Rotation" in position:
        rows = position["Rotation"]
        if not isinstance(rows, list) or len(rows) != 3:
            raise DatagramError("wrong_type", f"{name}.Rotation must be 3 rows of 3 numbers.")
        rotation = np.array([_numbers(r, f"{name}.Rotation[{i}]", 3, 2.0)
                             for i, r in enumerate(rows)])
    if "Timestamp" not in body:
        raise DatagramError("malformed", f"{name} has no Timestamp.")
    stamp = _number(body["Timestamp"], f"{name}.Timestamp", 1e12)
    angle = None
    if jaw is not None:
        jname, jbody = _field(message, JAW_FIELDS if jaw == "auto" else jaw, "jaw")
        if jbody is not None:
            value = jbody.get("Position")
            if not isinstance(value, list) or not value:
                raise DatagramError("wrong_type", f"{jname}.Position must be a list of at least "
                                    "one number.")
            angle = _number(value[0], f"{jname}.Position[0]", max_abs)
    return Bunch(timestamp=stamp, translation=translation, rotation=rotation, jaw=angle,
                 field=name)


def encode_streamer_datagram(timestamp, translation, *, rotation=None, jaw=None,
                             pose="measured_cp"):
    """One datagram as the socket streamer sends it (for replays and tests).

    Parameters
    ----------
    timestamp : float
        Seconds.
    translation : array-like of shape (3,)
        Metres.
    rotation : array-like of shape (3, 3), default=None
        Identity when None.
    jaw : float or None, default=None
        Jaw angle in rad (an instrument arm's), or None (the ECM's: no jaw field).
    pose : {"measured_cp", "setpoint_cp"}, default="measured_cp"

    Returns
    -------
    data : bytes

    Examples
    --------
    >>> from skcam.online import decode_streamer_datagram, encode_streamer_datagram
    >>> data = encode_streamer_datagram(2.5, [0.01, 0.0, 0.1], jaw=0.3)
    >>> decode_streamer_datagram(data).translation.tolist()
    [0.01, 0.0, 0.1]
    """
    rotation = np.eye(3) if rotation is None else np.asarray(rotation, dtype=float)
    message = {pose: {"Position": {"Rotation": rotation.tolist(),
                                   "Translation": [float(v) for v in translation]},
                      "Timestamp": float(timestamp), "Valid": True}}
    if jaw is not None:
        message["jaw/" + pose.replace("_cp", "_js")] = {"Position": [float(jaw)],
                                                          "Timestamp": float(timestamp)}
    return json.dumps(message, separators=(",", ":")).encode()


def _address(value):
    if isinstance(value, int):
        return ("127.0.0.1", value)
    host, port = value
    return (str(host), int(port))


def replay_streamer(recording, ports, *, speed=1.0, t_start=None, pose="measured_cp",
                    duration=None, faults=None):
    """Send a recording over UDP as the dVRK's socket streamer would, one port per arm.

    Sample ``k`` of every arm is sent at ``t_start + k / fs`` of the wall clock scaled
    by ``speed`` (each datagram's ``Timestamp`` is ``t_start + k / fs``): the instrument
    arms ``PSM1 ... PSMn`` with their tool-tip position (camera frame, m) and jaw angle,
    the ``ECM`` with the camera endpoint. For tests, benchmarks and a dry run of a
    controller without a robot.

    Parameters
    ----------
    recording : Recording
    ports : dict of str to int or (host, port)
        Where each arm's datagrams go (``"PSM1"``, ``"PSM2"``, ..., ``"ECM"``); a bare
        port means 127.0.0.1. Arms not listed are not sent.
    speed : float, default=1.0
        Times real time; 0: as fast as possible.
    t_start : float or None, default=None
        Timestamp of sample 0: ``metadata["t_start"]`` (or 0) when None.
    pose : {"measured_cp", "setpoint_cp"}, default="measured_cp"
    duration : float or None, default=None
        Seconds of the recording to send (None: all).
    faults : callable or None, default=None
        ``faults(k, arm, data) -> list of bytes``: what to send instead of ``data``
        (nothing, the datagram twice, a corrupted one...): fault injection.

    Returns
    -------
    sent : int
        Datagrams sent.

    Examples
    --------
    >>> import socket
    >>> from skcam.datasets import simulate_recordings
    >>> from skcam.online import decode_streamer_datagram, replay_streamer
    >>> [rec] = simulate_recordings(n_experts=1, n_novices=0, tasks=("simulated_cuff_closure",),
    ...                             duration=10.0, random_state=0)
    >>> receiver = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    >>> receiver.bind(("127.0.0.1", 0))
    >>> replay_streamer(rec, {"PSM1": receiver.getsockname()[1]}, speed=0, duration=0.1)
    5
    >>> decode_streamer_datagram(receiver.recv(65536)).timestamp
    0.0
    >>> receiver.close()
    """
    if not isinstance(recording, Recording):
        raise ValueError(f"replay_streamer sends a Recording; got {type(recording).__name__}.")
    if not isinstance(speed, Real) or not speed >= 0 or not math.isfinite(speed):
        raise ValueError(f"speed must be >= 0 (0: as fast as possible); got {speed!r}.")
    addresses = {str(arm): _address(port) for arm, port in dict(ports).items()}
    for arm in addresses:
        if arm != "ECM" and not (arm.startswith("PSM") and arm[3:].isdigit()
                                 and 1 <= int(arm[3:]) <= recording.n_arms):
            raise ValueError(f"Arm {arm!r}: the recording has the arms PSM1..PSM"
                             f"{recording.n_arms} and the ECM.")
    if t_start is None:
        t_start = recording.metadata.get("t_start", 0.0)
        t_start = float(t_start) if isinstance(t_start, Real) else 0.0
    n = recording.n_samples if duration is None else min(
        recording.n_samples, int(round(duration * recording.fs)))
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sent, started = 0, time.perf_counter()
    try:
        for k in range(n):
            stamp = t_start + k / recording.fs
            if speed > 0:
                pause = started + k / recording.fs / speed - time.perf_counter()
                if pause > 0:
                    time.sleep(pause)
            for arm, address in addresses.items():
                if arm == "ECM":
                    data = encode_streamer_datagram(stamp, recording.camera[k], pose=pose)
                else:
                    i = int(arm[3:]) - 1
                    data = encode_streamer_datagram(stamp, recording.position[k, i],
                                                    jaw=recording.gripper[k, i], pose=pose)
                for out in ([data] if faults is None else faults(k, arm, data)):
                    sock.sendto(out, address)
                    sent += 1
    finally:
        sock.close()
    return sent
