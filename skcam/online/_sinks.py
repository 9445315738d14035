"""Where a live stream's ticks go: a controller's UDP port, JSON lines, alarm lines."""

import json
import math
import socket
import sys

__all__ = ["AlarmPrinter", "JsonLinesSink", "UdpSink", "tick_message"]

_EVERY = ("tick", "alarm")


def tick_message(*, tick, time, stamp, probability, alarm, moving, stale, faults):
    """The message a controller receives for one tick (a JSON object).

    Parameters
    ----------
    tick : int
        Ticks sent before this one, from 0.
    time : float
        Seconds since the stream's start, at the end of the tick's history (the
        ``time`` column of ``skcam predict``).
    stamp : float
        The streamer's timestamp of the tick's last sample (s, its clock).
    probability : float
        Calibrated probability that a camera movement begins within the model's
        horizon (NaN is sent as null).
    alarm : bool
        The alarm policy's decision (never on stale data or while the camera moves).
    moving : bool
        Whether the camera moves (from the ECM, causally; False without one).
    stale : list of str
        The arms whose data at this tick are older than the stream's ``stale_after``.
    faults : int
        Faults counted so far (every kind).

    Returns
    -------
    message : dict
        ``{"tick", "time", "stamp", "probability", "alarm", "moving",
        "health": {"ok", "stale", "faults"}}``.

    Examples
    --------
    >>> from skcam.online import tick_message
    >>> tick_message(tick=0, time=2.0, stamp=19.7, probability=0.12, alarm=False,
    ...              moving=False, stale=["PSM2"], faults=3)["health"]
    {'ok': False, 'stale': ['PSM2'], 'faults': 3}
    """
    p = float(probability)
    return {"tick": int(tick), "time": float(time), "stamp": float(stamp),
            "probability": p if math.isfinite(p) else None, "alarm": bool(alarm),
            "moving": bool(moving),
            "health": {"ok": not stale, "stale": list(stale), "faults": int(faults)}}


def _encode(message):
    return json.dumps(message, separators=(",", ":"), allow_nan=False)


class _Sink:
    def __init__(self, every):
        if every not in _EVERY:
            raise ValueError(f"every must be one of {_EVERY}; got {every!r}.")
        self.every = every
        self.sent_ = self.errors_ = 0

    def send(self, message):
        """Send one tick's message (with ``every="alarm"``, only an alarm's).

        Returns
        -------
        sent : bool
        """
        if self.every == "alarm" and not message["alarm"]:
            return False
        try:
            self._send(message)
        except OSError:  # a controller not listening, a closed pipe: count, go on
            self.errors_ += 1
            return False
        self.sent_ += 1
        return True

    def close(self):
        """Release the sink."""


class UdpSink(_Sink):
    """One UDP datagram of JSON (:func:`tick_message`) per tick, or per alarm.

    Parameters
    ----------
    address : str or (host, port)
        ``"HOST:PORT"`` of the controller.
    every : {"tick", "alarm"}, default="tick"

    Attributes
    ----------
    sent_ : int
    errors_ : int
        Sends that failed (e.g. nobody listening); never raised.

    Examples
    --------
    >>> import json, socket
    >>> from skcam.online import UdpSink, tick_message
    >>> controller = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    >>> controller.bind(("127.0.0.1", 0))
    >>> sink = UdpSink(controller.getsockname())
    >>> sink.send(tick_message(tick=0, time=2.0, stamp=19.7, probability=0.9, alarm=True,
    ...                        moving=False, stale=[], faults=0))
    True
    >>> json.loads(controller.recv(65536))["alarm"]
    True
    >>> sink.close(); controller.close()
    """

    def __init__(self, address, *, every="tick"):
        super().__init__(every)
        if isinstance(address, str):
            from ._sources import parse_address

            address = parse_address(address)
        self.address = (str(address[0]), int(address[1]))
        self._socket = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)

    def _send(self, message):
        self._socket.sendto(_encode(message).encode(), self.address)

    def close(self):
        """Close the socket."""
        self._socket.close()


class JsonLinesSink(_Sink):
    """One line of JSON (:func:`tick_message`) per tick, or per alarm, flushed at once.

    Parameters
    ----------
    file : text file or None, default=None
        ``sys.stdout`` when None.
    every : {"tick", "alarm"}, default="tick"

    Examples
    --------
    >>> import io
    >>> from skcam.online import JsonLinesSink, tick_message
    >>> out = io.StringIO()
    >>> _ = JsonLinesSink(out).send(tick_message(tick=0, time=2.0, stamp=19.7,
    ...     probability=0.1, alarm=False, moving=False, stale=[], faults=0))
    >>> out.getvalue()[:40]
    '{"tick":0,"time":2.0,"stamp":19.7,"proba'
    """

    def __init__(self, file=None, *, every="tick"):
        super().__init__(every)
        self.file = file

    def _send(self, message):
        out = self.file if self.file is not None else sys.stdout
        out.write(_encode(message) + "\n")
        out.flush()


class AlarmPrinter(_Sink):
    """A human line per alarm: ``ALARM  t=<time> s  p=<probability>``.

    Parameters
    ----------
    file : text file or None, default=None
        ``sys.stdout`` when None.

    Examples
    --------
    >>> from skcam.online import AlarmPrinter, tick_message
    >>> _ = AlarmPrinter().send(tick_message(tick=4, time=12.5, stamp=30.0, probability=0.8,
    ...                                      alarm=True, moving=False, stale=[], faults=0))
    ALARM  t=12.500 s  p=0.800
    """

    def __init__(self, file=None):
        super().__init__("alarm")
        self.file = file

    def _send(self, message):
        out = self.file if self.file is not None else sys.stdout
        p = message["probability"]
        out.write(f"ALARM  t={message['time']:.3f} s  p="
                  f"{'nan' if p is None else format(p, '.3f')}\n")
        out.flush()
