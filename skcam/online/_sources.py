"""Live sources: the dVRK's UDP socket streamer, CSV lines on stdin, a growing table.

A source turns what arrives into samples ``(arm, stamp, values, received)`` for a
:class:`TickAligner` and counts what it refused in ``faults_``; :func:`run_stream`
drives it. Every source bounds what it reads (a datagram, a line, a file) before
decoding it, and never raises on bad data.
"""

import collections
import csv
import heapq
import os
import select
import selectors
import socket
import time
from pathlib import Path

import numpy as np

from ..io import TableRows
from ..utils import import_optional
from ._dvrk import DatagramError, decode_streamer_datagram

__all__ = ["TableSource", "UdpSource", "parse_address"]

_PSM_FRAMES = ("camera", "base")


def parse_address(text, *, default_host="127.0.0.1"):
    """``"[HOST:]PORT"`` as ``(host, port)``.

    Parameters
    ----------
    text : str or int
    default_host : str, default="127.0.0.1"

    Returns
    -------
    address : tuple of (str, int)

    Examples
    --------
    >>> from skcam.online import parse_address
    >>> parse_address("48051"), parse_address("0.0.0.0:48052")
    (('127.0.0.1', 48051), ('0.0.0.0', 48052))
    """
    text = str(text).strip()
    host, _, port = text.rpartition(":")
    host = host.strip("[]") or default_host
    if not port.isdigit() or not 0 <= int(port) <= 65535:
        raise ValueError(f"{text!r} is not [HOST:]PORT with a port 0-65535.")
    return host, int(port)


def _check_arms(names):
    """The arms in the model's order (PSM1..PSMn, then the ECM), or a ValueError."""
    psms = sorted((a for a in names if a != "ECM"), key=lambda a: (len(a), a))
    bad = [a for a in psms if not (a.startswith("PSM") and a[3:].isdigit())]
    if bad:
        raise ValueError(f"Arms are PSM1, PSM2, ... and ECM; got {bad}.")
    if [int(a[3:]) for a in psms] != list(range(1, len(psms) + 1)):
        raise ValueError(f"The instrument arms must be PSM1..PSMn (the model's arms, in "
                         f"order); got {psms}.")
    return tuple(psms) + (("ECM",) if "ECM" in names else ())


class UdpSource:
    """The dVRK console's socket streamer: one UDP port per arm, JSON datagrams.

    Binds one socket per arm and decodes each datagram with
    :func:`decode_streamer_datagram` (size bounded before decoding; wrong types, NaN,
    implausible values refused and counted by kind in ``faults_``). An instrument arm
    (``PSM1 ... PSMn``) gives ``x, y, z`` (its pose's translation, m) and its jaw angle
    (rad; a datagram without a jaw field holds the last one, counted ``"no_jaw"``);
    the ``ECM`` gives the camera endpoint (its translation) and, with
    ``psm_frame="base"``, its rotation, to put the PSM positions into the camera frame
    (``p_cam = R_ecm^T (p - t_ecm)``, as :func:`skcam.io.read_rosbag`).

    Parameters
    ----------
    arms : dict of str to address
        ``{"PSM1": "[HOST:]PORT", ...}`` (or ``(host, port)``, or a port); the host
        defaults to 127.0.0.1. Port 0 picks a free one (see ``addresses_``).
    pose : {"auto", "measured_cp", "setpoint_cp"}, default="auto"
        The pose field to read (``"auto"``: whichever the datagram has).
    psm_frame : {"camera", "base"}, default="camera"
        ``"camera"``: the PSM poses are relative to the camera (the dVRK's convention
        with setup joints); ``"base"``: they share the ECM's base frame.
    max_bytes : int, default=16384
        Largest datagram accepted (a larger one is read truncated and refused).
    max_abs : float, default=1e3
        Largest plausible translation (m) or jaw angle (rad).
    recv_buffer : int, default=1048576
        Socket receive buffer (bytes) asked of the OS: datagrams that arrive while the
        model runs wait there.

    Attributes
    ----------
    arms : tuple of str
        PSM1..PSMn, then ECM when given.
    addresses_ : dict
        The address each arm's socket is bound to.
    n_channels_ : int
    has_camera_ : bool
    faults_ : collections.Counter
    received_ : collections.Counter
        Datagrams received per arm.

    Examples
    --------
    >>> import socket
    >>> from skcam.online import UdpSource, encode_streamer_datagram
    >>> source = UdpSource({"PSM1": "127.0.0.1:0"})
    >>> sender = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    >>> _ = sender.sendto(encode_streamer_datagram(1.0, [0.01, 0, 0.1], jaw=0.2),
    ...                   source.addresses_["PSM1"])
    >>> _ = sender.sendto(b"not json", source.addresses_["PSM1"])
    >>> samples = []
    >>> for _ in range(100):
    ...     samples += source.poll(0.05)
    ...     if sum(source.received_.values()) == 2:
    ...         break
    >>> [(arm, stamp, values.tolist()) for arm, stamp, values, _ in samples]
    [('PSM1', 1.0, [0.01, 0.0, 0.1, 0.2])]
    >>> dict(source.faults_)
    {'malformed': 1}
    >>> source.close(); sender.close()
    """

    finished = exhausted = False  # a socket has no end: the caller stops it

    def __init__(self, arms, *, pose="auto", psm_frame="camera", max_bytes=16384,
                 max_abs=1e3, recv_buffer=1 << 20):
        if psm_frame not in _PSM_FRAMES:
            raise ValueError(f"psm_frame must be one of {_PSM_FRAMES}; got {psm_frame!r}.")
        if pose not in ("auto", "measured_cp", "setpoint_cp"):
            raise ValueError(f"pose must be 'auto', 'measured_cp' or 'setpoint_cp'; got "
                             f"{pose!r}.")
        arms = dict(arms)
        if not arms:
            raise ValueError("UdpSource needs at least one arm, e.g. {'PSM1': 48051}.")
        self.arms = _check_arms(list(arms))
        if self.arms == ("ECM",):
            raise ValueError("UdpSource needs an instrument arm (PSM1...), not only the ECM.")
        if psm_frame == "base" and "ECM" not in self.arms:
            raise ValueError("psm_frame='base' puts the PSMs into the camera frame with the "
                             "ECM's pose: give the ECM's port too.")
        self.pose, self.psm_frame, self.max_bytes, self.max_abs = pose, psm_frame, \
            int(max_bytes), float(max_abs)
        self.n_channels_ = 4 * sum(a != "ECM" for a in self.arms)
        self.has_camera_ = "ECM" in self.arms
        self.faults_, self.received_ = collections.Counter(), collections.Counter()
        self._jaw = {}
        self._selector = selectors.DefaultSelector()
        self._sockets, self.addresses_ = [], {}
        try:
            for arm in self.arms:
                value = arms[arm]
                address = ("127.0.0.1", value) if isinstance(value, int) else \
                    (str(value[0]), int(value[1])) if isinstance(value, tuple) else \
                    parse_address(value)
                sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
                self._sockets.append(sock)
                sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, int(recv_buffer))
                sock.bind(address)
                sock.setblocking(False)
                self._selector.register(sock, selectors.EVENT_READ, arm)
                self.addresses_[arm] = sock.getsockname()[:2]
        except OSError as exc:
            self.close()
            raise ValueError(f"Cannot listen on {address[0]}:{address[1]} for {arm} "
                             f"({exc.strerror or exc}).") from None

    def _decode(self, arm, data):
        sample = decode_streamer_datagram(data, pose=self.pose,
                                          jaw=None if arm == "ECM" else "auto",
                                          max_bytes=self.max_bytes, max_abs=self.max_abs)
        if arm == "ECM":
            rotation = sample.rotation
            if rotation is None:
                if self.psm_frame == "base":
                    raise DatagramError("malformed", "the ECM's pose has no Rotation, which "
                                        "psm_frame='base' needs.")
                rotation = np.eye(3)
            return sample.timestamp, np.concatenate([sample.translation, rotation.ravel()])
        jaw = sample.jaw
        if jaw is None:
            self.faults_["no_jaw"] += 1
            jaw = self._jaw.get(arm, 0.0)
        self._jaw[arm] = jaw
        return sample.timestamp, np.append(sample.translation, jaw)

    def poll(self, timeout, max_datagrams=256):
        """The samples that arrived, waiting up to ``timeout`` s for the first.

        At most ``max_datagrams`` are read per arm (so that a backlog is read evenly
        across the arms); each arm's come in the order they arrived, the arms merged by
        timestamp: what is aligned does not depend on the order the sockets were read in.

        Returns
        -------
        samples : list of (arm, stamp, values, received)
            ``received``: ``time.perf_counter()`` when read.
        """
        arrived = []
        for key, _ in self._selector.select(timeout):
            arm, sock = key.data, key.fileobj
            out = []
            arrived.append(out)
            for _ in range(max_datagrams):
                try:
                    data = sock.recv(self.max_bytes + 1)
                except (BlockingIOError, InterruptedError):
                    break
                except OSError:
                    self.faults_["socket_errors"] += 1
                    break
                received = time.perf_counter()
                self.received_[arm] += 1
                try:
                    stamp, values = self._decode(arm, data)
                except DatagramError as exc:
                    self.faults_[exc.kind] += 1
                    continue
                out.append((arm, stamp, values, received))
        # each arm's in the order they came (a reordering is the aligner's to count), the
        # arms interleaved by their timestamps, not by the order the sockets were read
        return list(heapq.merge(*arrived, key=lambda s: s[1]))

    def assemble(self, samples):
        """Raw channels and camera of aligned ticks: ``samples`` is ``{arm: (k, d)}``.

        Returns
        -------
        raw : ndarray of shape (k, n_channels_)
        camera : ndarray of shape (k, 3) or None
        """
        psms = [samples[a] for a in self.arms if a != "ECM"]
        if "ECM" not in self.arms:
            return np.concatenate(psms, axis=1), None
        ecm = samples["ECM"]
        camera = ecm[:, :3]
        if self.psm_frame == "base":
            rot = ecm[:, 3:].reshape(-1, 3, 3)
            psms = [np.concatenate([np.einsum("nji,nj->ni", rot, p[:, :3] - camera), p[:, 3:]],
                                   axis=1) for p in psms]
        return np.concatenate(psms, axis=1), camera

    def close(self):
        """Close the sockets."""
        for sock in self._sockets:
            try:
                self._selector.unregister(sock)
            except (KeyError, ValueError):
                pass
            sock.close()
        self._sockets = []


class TableSource:
    """CSV lines as they arrive (stdin, a growing file), or a Parquet file rewritten growing.

    The first line of a CSV is its header; each later line is one sample, parsed by
    :class:`skcam.io.TableRows` (the same column map and units as
    :func:`skcam.io.read_table`). Lines longer than ``max_line`` bytes, rows of the
    wrong length and cells that are not finite numbers are refused and counted in
    ``faults_`` (``"oversize"``, ``"malformed"``, ``"non_finite"``). Without a time
    column, row ``i`` is stamped ``i / fs``.

    * ``follow=False``: the stream ends at the end of the input (stdin closed, the
      file's end). ``speed`` paces the rows by their timestamps (a replay).
    * ``follow=True`` (a path): at the end of the file the source waits for more. A
      CSV is appended to; a CSV truncated or replaced is read again from its start
      (its rows up to the last one streamed are then dropped as duplicates or out of
      order). **Parquet** cannot be appended in place: the file is expected to be
      *replaced* (written beside it and renamed over it) by a longer version; each new
      version's rows beyond those already streamed are streamed, and a version with
      fewer rows starts again from its first row. A version that cannot be read (caught
      while being written in place) is counted ``"unreadable"`` and read again when it
      changes; files larger than ``max_bytes`` are refused (``"oversize"``).

    Parameters
    ----------
    path : str, path-like or file object
        A ``.csv`` / ``.parquet`` path, or a binary file object (``sys.stdin.buffer``)
        of CSV lines.
    fs : float
        The model's sampling rate (stamps rows without a time column).
    follow : bool, default=False
    speed : float or None, default=None
        ``follow=False`` only: pace the rows at ``speed`` times real time (None or 0: as
        fast as they are read).
    column_map, length_unit, angle_unit, time_unit
        As in :func:`skcam.io.read_table`.
    max_line : int, default=65536
    max_bytes : int, default=1073741824
        Largest Parquet file read.
    poll_interval : float, default=0.05
        Seconds between looks at a followed file.

    Attributes
    ----------
    arms : tuple of str
        ``("table",)``: a row holds every arm.
    n_channels_ : int
    has_camera_ : bool
    faults_ : collections.Counter
    received_ : collections.Counter
        Rows read.
    finished : bool
        The input has ended (never with ``follow=True``).

    Examples
    --------
    >>> import io
    >>> from skcam.online import TableSource
    >>> lines = b"time,psm1_x,psm1_y,psm1_z,psm1_gripper\\n0.0,1,2,3,0.5\\n0.02,1,2,x,0.5\\n"
    >>> source = TableSource(io.BytesIO(lines), fs=50.0, length_unit="mm")
    >>> [(stamp, values.tolist()) for _, stamp, values, _ in source.poll(0.1)]
    [(0.0, [0.001, 0.002, 0.003, 0.5])]
    >>> dict(source.faults_), source.finished
    ({'malformed': 1}, True)
    """

    arms = ("table",)

    def __init__(self, path, *, fs, follow=False, speed=None, column_map=None,
                 length_unit="m", angle_unit="rad", time_unit="s", max_line=65536,
                 max_bytes=1 << 30, poll_interval=0.05):
        self._units = dict(column_map=column_map, length_unit=length_unit,
                           angle_unit=angle_unit, time_unit=time_unit)
        self.fs, self.follow, self.speed = float(fs), bool(follow), speed
        self.max_line, self.max_bytes, self.poll_interval = int(max_line), int(max_bytes), \
            float(poll_interval)
        self.faults_, self.received_ = collections.Counter(), collections.Counter()
        self.finished = False
        self._rows = None  # the TableRows of the header
        self._buffer, self._skipping, self._index = b"", False, 0
        self._queue, self._started = collections.deque(), None
        self._file = self._fd = None
        if hasattr(path, "read"):
            if follow:
                raise ValueError("follow=True follows a file by its path, not a stream.")
            self.path, self.format, self._file = None, "csv", path
            self.name = getattr(path, "name", "<stream>")
            if not isinstance(self.name, str):
                self.name = "<stream>"
        else:
            self.path = Path(path)
            self.name = str(self.path)
            suffix = self.path.suffix.lower()
            if suffix not in (".csv", ".parquet", ".pq"):
                raise ValueError(f"{self.name}: follow a .csv or .parquet file.")
            self.format = "csv" if suffix == ".csv" else "parquet"
            if not self.path.is_file():
                raise ValueError(f"{self.name} does not exist (or is not a file).")
            if self.format == "parquet":
                import_optional("pyarrow", "io", purpose="Parquet tables")
                self._version = None
            else:
                self._open()
        self._header_wait()

    # -- reading ----------------------------------------------------------------------------
    def _open(self):
        self._file = open(self.path, "rb")  # noqa: SIM115 (kept open while following)
        self._identity = os.fstat(self._file.fileno())
        self._buffer, self._skipping = b"", False
        self._rows, self._index = None, 0

    def _header_wait(self):
        """Read what is there already, so that a bad header fails at construction."""
        if self.format == "csv":
            self._read_csv(timeout=0.0)
        else:
            self._read_parquet()
        if self._rows is None:
            raise ValueError(f"{self.name}: no header yet; a followed table must have its "
                             "header when the stream starts.")

    def _chunk(self, timeout):
        """Bytes available now from the CSV input (b"" at its end, None: nothing yet)."""
        try:
            fd = self._file.fileno()
        except (OSError, ValueError, AttributeError):
            return self._file.read(65536)  # an in-memory stream
        if self.path is None:  # a pipe or a terminal: wait for it
            ready, _, _ = select.select([fd], [], [], timeout)
            if not ready:
                return None
        try:
            return os.read(fd, 65536)
        except OSError:
            self.faults_["read_errors"] += 1
            return b""

    def _lines(self, data):
        self._buffer += data
        lines = []
        while True:
            cut = self._buffer.find(b"\n")
            if cut < 0:
                if len(self._buffer) > self.max_line:  # a line too long: drop it to its end
                    if not self._skipping:
                        self.faults_["oversize"] += 1
                    self._skipping, self._buffer = True, b""
                break
            line, self._buffer = self._buffer[:cut], self._buffer[cut + 1:]
            if self._skipping:
                self._skipping = False
                continue
            if len(line) > self.max_line:
                self.faults_["oversize"] += 1
                continue
            lines.append(line)
        return lines

    def _header(self, cells):
        self._rows = TableRows(cells, source=self.name, **self._units)
        self.n_channels_ = self._rows.n_channels_
        self.has_camera_ = self._rows.has_camera_

    def _row(self, cells):
        """One row as a sample, or None (refused and counted)."""
        try:
            stamp, raw, camera = self._rows.parse(cells)
        except ValueError as exc:
            self.faults_["non_finite" if "not finite" in str(exc) else "malformed"] += 1
            return None
        if stamp is None:
            stamp = self._index / self.fs
        self._index += 1
        self.received_["table"] += 1
        values = raw if camera is None else np.concatenate([raw, camera])
        return ("table", stamp, values)

    def _read_csv(self, timeout):
        data = self._chunk(timeout)
        if data is None:
            return
        if not data:
            if self.follow:
                self._check_replaced()
            else:
                self.finished = True
                if self._buffer.strip() and not self._skipping:  # a last line without \n
                    data = b"\n"
                else:
                    return
        for line in self._lines(data):
            text = line.decode("utf-8", errors="replace").strip()
            if not text or text.startswith("#"):
                continue
            cells = next(csv.reader([text]))
            if self._rows is None:
                self._header(cells)  # a bad header is the user's error: it raises
                continue
            sample = self._row(cells)
            if sample is not None:
                self._queue.append(sample)

    def _check_replaced(self):
        try:
            now = os.stat(self.path)
        except OSError:
            return  # being replaced: look again later
        here = os.lseek(self._file.fileno(), 0, os.SEEK_CUR)
        if (now.st_ino, now.st_dev) != (self._identity.st_ino, self._identity.st_dev) or \
                now.st_size < here:
            self.faults_["reopened"] += 1
            self._file.close()
            self._open()

    def _read_parquet(self):
        try:
            stat = os.stat(self.path)
        except OSError:
            return
        version = (stat.st_ino, stat.st_mtime_ns, stat.st_size)
        if version == self._version:
            if not self.follow:
                self.finished = True
            return
        self._version = version
        if stat.st_size > self.max_bytes:
            self.faults_["oversize"] += 1
            return
        import pyarrow.parquet as pq

        try:
            table = pq.read_table(self.path)
        except Exception:  # noqa: BLE001 (any failure of a half-written file: retry)
            self.faults_["unreadable"] += 1
            return
        if self._rows is None or list(table.column_names) != self._rows.columns:
            self._header(table.column_names)
            self._index = 0
        if table.num_rows < self._index:  # a shorter version: a new recording
            self.faults_["reopened"] += 1
            self._index = 0
        columns = [table.column(c).to_numpy(zero_copy_only=False) for c in
                   table.column_names]
        for i in range(self._index, table.num_rows):
            sample = self._row([col[i] for col in columns])
            if sample is None:
                self._index += 1  # a refused row is not read again
            else:
                self._queue.append(sample)
        if not self.follow:
            self.finished = True

    def poll(self, timeout, max_rows=4096):
        """The rows that arrived (and are due, with ``speed``), as samples.

        Returns
        -------
        samples : list of (arm, stamp, values, received)
        """
        if len(self._queue) < max_rows and not self.finished:
            if self.format == "parquet":
                self._read_parquet()
                if not self._queue and self.follow:
                    time.sleep(timeout)
            else:
                self._read_csv(timeout)
                if not self._queue and self.follow:
                    time.sleep(min(timeout, self.poll_interval))
        now = time.perf_counter()
        out = []
        while self._queue and len(out) < max_rows:
            arm, stamp, values = self._queue[0]
            if self.speed:
                if self._started is None:
                    self._started = (now, stamp)
                due = self._started[0] + (stamp - self._started[1]) / self.speed
                if due > now:
                    break
            self._queue.popleft()
            out.append((arm, stamp, values, now))
        if self.speed and not out and self._queue:
            due = self._started[0] + (self._queue[0][1] - self._started[1]) / self.speed
            time.sleep(max(0.0, min(timeout, due - now)))
        return out

    @property
    def exhausted(self):
        """The input has ended and every row read was handed out."""
        return self.finished and not self._queue

    def assemble(self, samples):
        """Raw channels and camera of aligned ticks (``samples["table"]``, (k, d))."""
        values = samples["table"]
        n = self.n_channels_
        return values[:, :n], (values[:, n:n + 3] if self.has_camera_ else None)

    def close(self):
        """Close the file (not a stream given by the caller)."""
        if self._file is not None and self.path is not None:
            self._file.close()
