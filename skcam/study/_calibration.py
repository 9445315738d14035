"""The dry run's throughput: LSTM training measured briefly on the device the study uses."""

import math
import platform
import time
from dataclasses import dataclass, field

import numpy as np
import torch

from ..nn import LSTMClassifier, fit_batched, resolve_device, resolve_precision
from ._experiments._common import lstm_params
from ._experiments._cost import _FLOPS_PER_SECOND, N_CHANNELS, forward_flops

# Calibration windows x members at most (memory: 8192 windows of 4 s are 0.3 GB).
_MAX_WINDOWS = 8192


@dataclass(frozen=True)
class Throughput:
    """LSTM training throughput on one device: FLOP/s by network size.

    Made by :func:`calibrate` (measured) or :meth:`nominal` (the fixed development-CPU
    figure); :func:`dry_run` divides each cell's training FLOPs (3x the forward
    FLOPs) by the rate at the cell's network size, interpolated linearly in log
    forward FLOPs per time step between the measured networks (clamped at both ends).
    The size is per step, not per window: the rate follows the matrix shapes (units,
    batch), while the window length only multiplies the work.

    Parameters
    ----------
    device : str
        The resolved torch device (``"cpu"``, ``"cuda"``...).
    device_name : str
        The device's model, for the report.
    member_training : {"sequential", "batched"}
        How ensembles of more than one member train.
    precision : str
    points : dict of str to tuple of (float, float)
        Per training mode (``"sequential"``, and ``"batched"`` when measured), the
        ``(forward FLOPs per time step, training FLOP/s)`` of each measured network,
        sorted by size. Sequential rates are per member (one member trains at a time).
    n_members : int
        Members of the batched calibration fits.
    measured : bool
        False for the nominal figure.
    seconds : float
        Wall time the calibration took.

    Examples
    --------
    >>> from skcam.study import Throughput
    >>> nominal = Throughput.nominal()
    >>> nominal.rate(1e6), nominal.measured
    (100000000000.0, False)
    >>> t = Throughput("cpu", "CPU", "sequential", "float32",
    ...                {"sequential": ((1e6, 1e10), (1e8, 4e10))})
    >>> t.rate(1e7) / 1e10  # halfway in log size: halfway in rate
    2.5
    >>> t.cost(1e12, 1e8)   # seconds for 1e12 training FLOPs of the larger network
    25.0
    """

    device: str
    device_name: str
    member_training: str
    precision: str
    points: dict = field(default_factory=dict)
    n_members: int = 1
    measured: bool = True
    seconds: float = 0.0

    @classmethod
    def nominal(cls, config=None):
        """The fixed estimate: 100 GFLOP/s whatever the network (no measurement).

        The rate measured for ``LSTMClassifier.paper()`` on one thread of the
        development CPU (13.6 s per epoch of 682 one-second windows).

        Parameters
        ----------
        config : StudyConfig, default=None
            Its device and training options are reported (not measured).

        Returns
        -------
        throughput : Throughput
        """
        device = "cpu" if config is None else resolve_device(config.device)
        return cls(device=device, device_name="nominal", member_training=getattr(
            config, "member_training", "sequential"), precision=getattr(
            config, "precision", "float32"), points={"sequential": ((1.0, _FLOPS_PER_SECOND),)},
            measured=False)

    def rate(self, fwd, members=1):
        """Training FLOP/s of a network of ``fwd`` forward FLOPs per time step.

        Parameters
        ----------
        fwd : float
            Forward FLOPs per time step (``forward_flops(hidden_sizes, 1)``).
        members : int, default=1
            Members trained together: more than one uses the batched rates when the
            study trains batched (and they were measured).

        Returns
        -------
        rate : float
        """
        mode = "batched" if members > 1 and "batched" in self.points else "sequential"
        pts = self.points[mode]
        return float(np.interp(math.log(fwd), [math.log(p[0]) for p in pts],
                               [p[1] for p in pts]))

    def cost(self, flops, fwd, members=1):
        """Seconds for ``flops`` training FLOPs of a network of ``fwd`` per time step.

        Parameters
        ----------
        flops : float
        fwd : float
        members : int, default=1
            See :meth:`rate`.

        Returns
        -------
        seconds : float
        """
        return flops / self.rate(fwd, members)

    def __str__(self):
        if not self.measured:
            return (f"device: {self.device} (not measured: nominal "
                    f"{_FLOPS_PER_SECOND / 1e9:.0f} GFLOP/s of the development CPU)")
        lines = [f"device: {self.device} ({self.device_name}), members {self.member_training}, "
                 f"{self.precision}; calibrated in {self.seconds:.1f} s:"]
        for mode, pts in self.points.items():
            who = f"{self.n_members} members batched" if mode == "batched" else "one member"
            lines.append(f"  {mode:10s} ({who}): " + ", ".join(
                f"{p[1] / 1e9:.1f} GFLOP/s at {p[0] / 1e6:.2f} MFLOP per step"
                for p in pts))
        return "\n".join(lines)


def _device_name(device):
    if device.startswith("cuda"):
        return torch.cuda.get_device_name(device)
    return f"{platform.processor() or platform.machine() or 'CPU'}, 1 thread"


def _sizes(params):
    return tuple(params.get("hidden_sizes", (32,)))


def _networks(config):
    """The LSTM networks (parameters) the config trains, by size, and its main one."""
    nets = [lstm_params(config, a) for a in config.architectures]
    if config.network == "paper":
        nets.append(lstm_params(config, "paper"))
    base = lstm_params(config, next(iter(config.architectures)))
    nets += [{**base, "hidden_sizes": tuple(h)} for h in config.grid.get("hidden_sizes", ())]
    distinct = {_sizes(p): p for p in reversed(nets)}  # the first of each size
    main = config.network_name
    main = lstm_params(config, main) if main == "paper" or main in config.architectures \
        else None
    return sorted(distinct.values(), key=lambda p: forward_flops(_sizes(p), 1)), main


def _spread(items, n):
    """``n`` items spread evenly over a sorted list (its first and last included)."""
    if len(items) <= n:
        return list(items)
    return [items[round(i * (len(items) - 1) / (n - 1))] for i in range(n)] if n > 1 else \
        [items[-1]]


def _train(params, n_steps, n_windows, n_epochs, n_members, mode):
    """Train ``n_members`` members of ``params`` on random windows (the timed work)."""
    rng = np.random.default_rng(0)
    X = rng.standard_normal((n_windows, n_steps, N_CHANNELS)).astype(np.float32)
    y = np.arange(n_windows) % 2
    clf = LSTMClassifier(**{**params, "max_epochs": n_epochs, "early_stopping": False,
                            "n_threads": 1, "random_state": 0, "verbose": 0, "callbacks": None})
    if mode == "batched":
        members = [LSTMClassifier(**{**clf.get_params(), "random_state": i})
                   for i in range(n_members)]
        fit_batched(members, [X] * n_members, [y] * n_members)
    else:
        clf.fit(X, y)


def _measure(train, timer, params, n_steps, n_members, mode, share):
    """Training FLOP/s of one network in about ``share`` seconds.

    One-epoch probes of 2, 8, 32... windows until one takes an eighth of the share
    (small networks need many windows to outlast the timer's noise and the per-fit
    overhead); then fits of 1 and 3 epochs sized to the rest of the share, whose
    difference is two epochs without the per-fit overhead (without time for them, the
    last two probes' difference, or the single probe's rate with its overhead).
    """
    fwd = forward_flops(_sizes(params), 1)
    per_window = 3 * fwd * n_steps * n_members  # training FLOPs of a window-epoch
    cap = max(2, _MAX_WINDOWS // n_members)

    def timed(n_windows, n_epochs):
        start = timer()
        train(params, n_steps, n_windows, n_epochs, n_members, mode)
        return max(timer() - start, 1e-9)

    windows, spent, probes = 2, 0.0, []
    while True:
        t = timed(windows, 1)
        spent += t
        probes.append((windows, t))
        if t >= share / 8 or windows >= cap:
            break
        windows = min(cap, 4 * windows)
    if share - spent < 2 * t:  # no time for more: the probes' rate
        if len(probes) > 1 and probes[-1][1] > probes[-2][1]:  # without the overhead
            (w0, t0), (w1, t1) = probes[-2:]
            return fwd, per_window * (w1 - w0) / (t1 - t0)
        return fwd, per_window * windows / t  # one probe: overhead included
    # the two fits cost 4 epochs of `t / windows` per window at most
    windows = int(min(cap, max(windows, windows * (share - spent) / (4 * t))))
    t1, t3 = timed(windows, 1), timed(windows, 3)
    # (t3 - t1) / 2 is at most t3 / 3 unless the clock was noisy
    epoch = min((t3 - t1) / 2, t3 / 3) if t3 > t1 else t3 / 3
    return fwd, per_window * windows / epoch


def calibrate(config, *, budget=5.0, n_points=3, timer=time.perf_counter, train=None):
    """Measure LSTM training throughput on the device and options of a study.

    Times a few member-epochs of ``n_points`` of the network sizes the study trains
    (its architectures, the paper network, the search grid's sizes: the smallest, the
    largest and ones between, plus the main network of its single-network experiments)
    on random windows of the study's ``duration``, with
    the config's ``device``, ``precision`` and (for more than one member)
    ``member_training``: one member sequentially, and ``n_estimators`` members
    batched when the study trains batched. Each network gets an equal share of
    ``budget``: one-epoch probes of 2, 8, 32... windows until one takes an eighth of
    it, then fits of 1 and 3 epochs sized to the rest, whose difference gives the
    epoch time without the per-fit overhead. The first probe alone can exceed a small
    share (the largest networks on a CPU, batched: seconds per window); the budget is
    a target, not a limit. Rates exclude validation passes and per-fit overhead, so
    the projection is of the training proper.

    Parameters
    ----------
    config : StudyConfig
    budget : float, default=5.0
        Seconds to spend, roughly.
    n_points : int, default=3
        Network sizes measured (plus the main network if not among them).
    timer : callable, default=time.perf_counter
        Seconds now (a fake clock makes the arithmetic testable).
    train : callable, default=None
        ``train(params, n_steps, n_windows, n_epochs, n_members, mode)`` does the
        timed work; None trains real ``LSTMClassifier`` members on random data.

    Returns
    -------
    throughput : Throughput
        For :func:`dry_run` (``throughput=``) and :func:`format_plan`.

    Examples
    --------
    >>> from skcam.study import PRESETS, calibrate
    >>> t = calibrate(PRESETS["quick"], budget=1.0, n_points=1)
    >>> t.device, t.measured, t.rate(1e6) > 0
    ('cpu', True, True)
    """
    if not budget > 0:
        raise ValueError(f"budget must be a positive number of seconds; got {budget!r}.")
    if not (isinstance(n_points, int) and n_points >= 1):
        raise ValueError(f"n_points must be a positive int; got {n_points!r}.")
    device = resolve_device(config.device)
    # the rule every LSTM applies at fit: refused here, before any timing, where the
    # device lacks the precision; "auto" resolved to what the cells will run
    precision = resolve_precision(config.precision, device)
    train = _train if train is None else train
    start = timer()
    options = {"device": device, "precision": precision}
    modes = ["sequential"] + (["batched"] if config.member_training == "batched"
                              and config.n_estimators > 1 else [])
    nets, main = _networks(config)
    chosen = _spread(nets, n_points)
    if main is not None and _sizes(main) not in {_sizes(p) for p in chosen}:
        chosen.append(main)
    chosen = [{**p, **options} for p in chosen]
    n_steps = round(config.duration * 50)
    # Warm-up, untimed: first calls pay one-off costs (CUDA context, kernel selection).
    members = {"sequential": 1, "batched": config.n_estimators}
    for mode in modes:
        train({**chosen[0], "hidden_sizes": (4,)}, 5, 2, 1, members[mode], mode)
    share = budget / (len(chosen) * len(modes))
    points = {}
    for mode in modes:
        k = members[mode]
        points[mode] = tuple(sorted(_measure(train, timer, p, n_steps, k, mode, share)
                                    for p in chosen))
    return Throughput(device=device, device_name=_device_name(device),
                      member_training=config.member_training, precision=precision,
                      points=points, n_members=config.n_estimators if "batched" in points
                      else 1, seconds=timer() - start)
