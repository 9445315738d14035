"""Data checks real recordings need, and resampling onto a uniform time grid.

Every loader of :mod:`skcam.io` sends its samples through :func:`regularize`:
timestamps that go backwards are an error, duplicated timestamps are dropped (or an
error), rows with NaN or infinite values and jumps in the timestamps are *gaps* —
short ones are interpolated, long ones split the recording (or are an error) — runs
of identical samples are counted, and the result is put on a uniform grid at one
sampling rate. What was done is returned as a report that the loaders store in
``Recording.metadata["checks"]``.
"""

import warnings
from dataclasses import asdict, dataclass
from numbers import Real

import numpy as np

from ..utils import true_runs

__all__ = ["SampleChecks", "regularize"]

_OPTIONS = {
    "long_gaps": ("split", "error"),
    "nonuniform": ("resample", "error"),
    "duplicates": ("drop", "error"),
    "repeated": ("keep", "drop"),
    "units": ("warn", "ignore"),
}


@dataclass(frozen=True)
class SampleChecks:
    """What the loaders do with the imperfections of real recordings.

    Parameters
    ----------
    max_gap : float, default=0.1
        Longest gap, in seconds of missing data, that is filled by linear
        interpolation. A gap is a run of rows with a NaN or infinite value, or a jump in
        the timestamps, longer than half a sampling period.
    long_gaps : {"split", "error"}, default="split"
        A longer gap splits the recording into one Recording per contiguous segment
        (named ``"{name}#1"``, ``"{name}#2"``, ...), or raises a ValueError.
    nonuniform : {"resample", "error"}, default="resample"
        Timestamps whose spacing varies by more than ``jitter`` sampling periods are
        linearly interpolated onto a uniform grid, or raise a ValueError.
    duplicates : {"drop", "error"}, default="drop"
        Rows repeating an earlier timestamp are dropped (the first row is kept), or
        raise a ValueError.
    repeated : {"keep", "drop"}, default="keep"
        Consecutive identical samples (every value equal to the previous row's) are
        always counted. ``"drop"`` treats the repeats as missing (a logger re-writing
        the last value of a slower stream), so they are interpolated like a gap.
        Set-point streams of an arm at rest are legitimately constant: keep is the
        default.
    max_repeat : float or None, default=2.0
        Warn when identical samples last longer than this many seconds (a frozen
        stream?): rows of a table, or, for several streams (the topics of a bag), all
        streams at once. None disables the warning.
    jitter : float, default=0.05
        Largest deviation of a timestamp from the uniform grid, in sampling periods,
        still treated as uniform (samples are then kept exactly as recorded).
    min_duration : float, default=1.0
        Segments shorter than this many seconds are dropped, with a warning.
    units : {"warn", "ignore"}, default="warn"
        Warn when values look like the wrong unit (positions beyond 2 m: millimetres?
        gripper angles beyond 2 pi: degrees?).

    See Also
    --------
    regularize : Applies these checks to timestamped samples.

    Examples
    --------
    >>> from skcam.io import SampleChecks
    >>> SampleChecks(max_gap=0.2, long_gaps="error").long_gaps
    'error'
    >>> SampleChecks(long_gaps="ignore")
    Traceback (most recent call last):
    ...
    ValueError: SampleChecks.long_gaps must be one of ('split', 'error'); got 'ignore'.
    """

    max_gap: float = 0.1
    long_gaps: str = "split"
    nonuniform: str = "resample"
    duplicates: str = "drop"
    repeated: str = "keep"
    max_repeat: float | None = 2.0
    jitter: float = 0.05
    min_duration: float = 1.0
    units: str = "warn"

    def __post_init__(self):
        for name, options in _OPTIONS.items():
            if getattr(self, name) not in options:
                raise ValueError(
                    f"SampleChecks.{name} must be one of {options}; got {getattr(self, name)!r}."
                )
        for name in ("max_gap", "jitter", "min_duration", "max_repeat"):
            value = getattr(self, name)
            if name == "max_repeat" and value is None:
                continue
            if not isinstance(value, Real) or isinstance(value, bool) or not value >= 0:
                raise ValueError(f"SampleChecks.{name} must be a number >= 0; got {value!r}.")
        if not self.jitter < 0.5:
            raise ValueError(f"SampleChecks.jitter must be below 0.5 periods; got {self.jitter}.")

    @classmethod
    def coerce(cls, checks):
        """``checks`` as a SampleChecks: None gives the defaults, a dict its fields."""
        if checks is None:
            return cls()
        if isinstance(checks, cls):
            return checks
        if isinstance(checks, dict):
            unknown = sorted(set(checks) - set(asdict(cls())))
            if unknown:
                raise ValueError(
                    f"Unknown SampleChecks options {unknown}; choose from {sorted(asdict(cls()))}."
                )
            return cls(**checks)
        raise ValueError(
            f"checks must be a SampleChecks, a dict of its options or None; got "
            f"{type(checks).__name__}."
        )


#: Plausible sampling rates of surgical-robot kinematics, in Hz: readers refuse others.
FS_RANGE = (1.0, 2000.0)


def nominal_rate(rate):
    """A measured sampling rate rounded to whole Hz when it is within 2 % of one."""
    whole = round(rate)
    if whole >= 1 and abs(rate - whole) <= 0.02 * rate:
        return float(whole)
    return float(np.round(rate, 3))


def _longest_repeat(t, same):
    """Duration and start time of the longest run of rows equal to their predecessor."""
    starts, stops = true_runs(same)
    if not starts.size:
        return 0.0, None
    k = int(np.argmax(t[stops] - t[starts]))
    return float(t[stops[k]] - t[starts[k]]), float(t[starts[k]])


def _warn_repeats(where, longest, at, checks):
    if checks.max_repeat is not None and longest > checks.max_repeat:
        warnings.warn(
            f"{where}: identical samples for {longest:.2f} s from t={at:.3f} s (a frozen "
            "stream or a logger repeating values?). SampleChecks(repeated='drop') treats "
            "repeats as missing; SampleChecks(max_repeat=None) silences this warning.",
            UserWarning, stacklevel=4,
        )


def _prepare(name, t, values, checks, source):
    """Checks of one stream; its valid samples, contiguous intervals and counts."""
    t = np.asarray(t, dtype=np.float64)
    values = np.array(values, dtype=np.float64).reshape(len(t), -1)
    where = f"{source}: {name}" if name else source
    if t.ndim != 1 or len(t) < 2:
        raise ValueError(f"{where} has {len(t)} timestamps; at least 2 samples are needed.")
    if not np.all(np.isfinite(t)):
        row = int(np.flatnonzero(~np.isfinite(t))[0])
        raise ValueError(f"{where}: timestamp of row {row} is NaN or infinite.")
    dt = np.diff(t)
    back = np.flatnonzero(dt < 0)
    if back.size:
        i = int(back[0])
        raise ValueError(
            f"{where}: timestamps go backwards at row {i + 1} (t={t[i + 1]:.6f} s after "
            f"{t[i]:.6f} s). Sort the rows or fix the clock before loading."
        )
    dup = np.flatnonzero(dt == 0) + 1
    if dup.size and checks.duplicates == "error":
        raise ValueError(
            f"{where}: {dup.size} rows repeat an earlier timestamp (first at row {dup[0]}, "
            f"t={t[dup[0]]:.6f} s). Use SampleChecks(duplicates='drop') to keep the first."
        )
    keep = np.ones(len(t), dtype=bool)
    keep[dup] = False
    t, values = t[keep], values[keep]
    if len(t) < 2:
        raise ValueError(f"{where}: fewer than 2 distinct timestamps.")

    bad = ~np.all(np.isfinite(values), axis=1)
    n_nan_rows = int(bad.sum())
    same = np.all(values[1:] == values[:-1], axis=1)
    longest, longest_at = _longest_repeat(t, same)
    missing = bad.copy()
    if checks.repeated == "drop":
        missing[1:] |= same

    period = float(np.median(np.diff(t)))
    tv, vv = t[~missing], values[~missing]
    if len(tv) < 2:
        raise ValueError(f"{where}: fewer than 2 samples without NaN or infinite values.")
    gap = np.diff(tv) - period
    is_gap = gap > 0.5 * period
    is_long = is_gap & (gap > checks.max_gap + 1e-9)
    regular = np.diff(tv)[~is_gap]
    jitter = float(np.max(np.abs(regular - period)) / period) if regular.size else 0.0
    if jitter > checks.jitter and checks.nonuniform == "error":
        raise ValueError(
            f"{where}: timestamps are not uniform (spacing deviates by up to {jitter:.2f} "
            f"sampling periods of {period * 1e3:.3f} ms). Use SampleChecks(nonuniform="
            "'resample') to interpolate onto a uniform grid."
        )
    long_gaps = [[float(tv[i]), float(tv[i + 1])] for i in np.flatnonzero(is_long)]
    if long_gaps and checks.long_gaps == "error":
        a, b = long_gaps[0]
        raise ValueError(
            f"{where}: {len(long_gaps)} gaps longer than max_gap={checks.max_gap} s (first "
            f"from t={a:.3f} to {b:.3f} s). Use SampleChecks(long_gaps='split') to split "
            "the recording, or a larger max_gap to interpolate."
        )
    cuts = np.flatnonzero(is_long) + 1
    bounds = np.concatenate([[0], cuts, [len(tv)]])
    intervals = [(float(tv[a]), float(tv[b - 1])) for a, b in zip(bounds[:-1], bounds[1:],
                                                                   strict=True)]
    short = is_gap & ~is_long
    counts = {
        "samples": int(len(keep)),
        "duplicates_dropped": int(dup.size),
        "nan_rows": n_nan_rows,
        "repeated_samples": int(same.sum()),
        "longest_repeat_s": longest,
        "longest_repeat_at": longest_at,
        "gaps_interpolated": int(short.sum()),
        "samples_interpolated": int(np.round(gap[short] / period).sum()),
        "long_gaps": long_gaps,
        "trimmed_samples": int(np.argmax(~missing) + np.argmax(~missing[::-1])),
        "source_fs": float(1.0 / period),
        "jitter_periods": jitter,
    }
    return {"t": tv, "v": vv, "period": period, "intervals": intervals, "counts": counts,
            "nonuniform": jitter > checks.jitter}


def _intersect(a, b):
    out = []
    for lo1, hi1 in a:
        for lo2, hi2 in b:
            lo, hi = max(lo1, lo2), min(hi1, hi2)
            if hi > lo:
                out.append((lo, hi))
    return sorted(out)


def _interp(t, v, grid):
    return np.column_stack([np.interp(grid, t, v[:, j]) for j in range(v.shape[1])])


def regularize(streams, *, fs=None, checks=None, source="recording"):
    """Check timestamped samples and put them on one uniform time grid.

    Parameters
    ----------
    streams : dict of str to (times, values)
        One entry per independently timestamped stream (one for a table, one per
        topic for a ROS bag): ``times`` of shape ``(n,)`` in seconds and ``values`` of
        shape ``(n,)`` or ``(n, k)``. A row with a NaN or infinite value is missing.
    fs : float or None, default=None
        Rate of the output grid in Hz; None uses the first stream's median rate,
        rounded to whole Hz when within 2 %.
    checks : SampleChecks, dict or None, default=None
        What to do with gaps, duplicates, non-uniform timestamps and repeats.
    source : str, default="recording"
        Named in errors and warnings.

    Returns
    -------
    segments : list of (ndarray, dict, dict)
        One ``(time, values, report)`` per contiguous segment: the grid times (s, on
        the source's clock), each stream's values on the grid, and a report of what
        was done (``fs``, ``resampled``, ``segment``, ``n_segments``, and per stream the
        counts ``duplicates_dropped``, ``nan_rows``, ``gaps_interpolated``,
        ``samples_interpolated``, ``long_gaps``, ``repeated_samples``, ...).

    Notes
    -----
    A single stream whose timestamps lie within ``jitter`` periods of the grid keeps
    its samples exactly; missing samples are filled by linear interpolation between
    their neighbours. Otherwise every stream is linearly interpolated onto the grid
    (``resampled`` is True), without an anti-aliasing filter: a zero-phase filter over
    the whole recording would smear a camera movement backwards into the windows
    before it (a label leak, see DESIGN.md), while linear interpolation uses at most
    one source sample after each grid time.

    Examples
    --------
    >>> import numpy as np
    >>> from skcam.io import regularize
    >>> t = np.arange(10) / 10.0
    >>> x = t.copy()
    >>> x[4] = np.nan  # a short gap
    >>> [(time, values, report)] = regularize({"x": (t, x)})
    >>> report["fs"], report["resampled"], report["streams"]["x"]["samples_interpolated"]
    (10.0, False, 1)
    >>> values["x"][4]
    array([0.4])
    """
    checks = SampleChecks.coerce(checks)
    if not streams:
        raise ValueError(f"{source}: no samples to load.")
    prepared = {name: _prepare(name, t, v, checks, source) for name, (t, v) in streams.items()}
    first = next(iter(prepared.values()))
    if len(prepared) == 1:
        _warn_repeats(source, first["counts"]["longest_repeat_s"],
                      first["counts"]["longest_repeat_at"], checks)
    if fs is None:
        measured = 1.0 / first["period"]
        if not FS_RANGE[0] <= measured <= FS_RANGE[1]:
            raise ValueError(
                f"{source}: the timestamps give a sampling rate of {measured:.4g} Hz, outside "
                f"the plausible range {FS_RANGE[0]:g}-{FS_RANGE[1]:g} Hz of robot kinematics; "
                "check the unit of the timestamps."
            )
        fs = nominal_rate(measured)
    fs = float(fs)
    if not np.isfinite(fs) or fs <= 0:
        raise ValueError(f"fs must be a positive sampling rate in Hz; got {fs}.")
    if not FS_RANGE[0] <= fs <= FS_RANGE[1]:  # e.g. a clock in the wrong unit
        raise ValueError(
            f"{source}: a sampling rate of {fs:g} Hz is outside the plausible range "
            f"{FS_RANGE[0]:g}-{FS_RANGE[1]:g} Hz of robot kinematics; check the time unit of "
            "the timestamps, or pass fs in Hz."
        )
    intervals = first["intervals"]
    for p in list(prepared.values())[1:]:
        intervals = _intersect(intervals, p["intervals"])
    if not intervals:
        raise ValueError(f"{source}: the streams {list(prepared)} share no time span.")

    kept, dropped = [], []
    for lo, hi in intervals:
        n = int(np.floor((hi - lo) * fs + 1e-6)) + 1
        (kept if n >= 2 and n / fs >= checks.min_duration else dropped).append((lo, hi, n))
    if dropped:
        warnings.warn(
            f"{source}: {len(dropped)} segment(s) shorter than min_duration="
            f"{checks.min_duration} s dropped (between long gaps).", UserWarning, stacklevel=3,
        )
    if not kept:
        raise ValueError(
            f"{source}: no segment of at least min_duration={checks.min_duration} s remains "
            "after splitting at long gaps."
        )

    segments = []
    for k, (lo, hi, n) in enumerate(kept):
        out, exact = {}, False
        if len(prepared) == 1:
            p = first
            inside = (p["t"] >= lo) & (p["t"] <= hi)
            t, v = p["t"][inside], p["v"][inside]
            phase = (t - lo) * fs
            index = np.round(phase).astype(np.int64)
            if (abs(fs * p["period"] - 1.0) <= checks.jitter
                    and np.max(np.abs(phase - index)) <= checks.jitter
                    and np.all(np.diff(index) > 0)):
                exact = True
                n = int(index[-1]) + 1
                grid_index = np.arange(n)
                values = np.empty((n, v.shape[1]))
                values[index] = v
                gaps = np.setdiff1d(grid_index, index, assume_unique=True)
                if gaps.size:
                    values[gaps] = _interp(index.astype(float), v, gaps.astype(float))
                out[next(iter(prepared))] = values
        grid = lo + np.arange(n) / fs
        if not exact:
            for name, p in prepared.items():
                out[name] = _interp(p["t"], p["v"], grid)
        if len(prepared) > 1:
            # One stream at rest is normal (a jaw not actuated, an arm in clutch); every
            # stream frozen at once is suspicious.
            rows = np.concatenate(list(out.values()), axis=1)
            _warn_repeats(source, *_longest_repeat(grid, np.all(rows[1:] == rows[:-1], axis=1)),
                          checks)
        report = {
            "fs": fs,
            "resampled": not exact,
            "segment": k,
            "n_segments": len(kept),
            "t_start": float(lo),
            "streams": {name: dict(p["counts"]) for name, p in prepared.items()},
        }
        segments.append((grid, out, report))
    return segments


def check_units(position, gripper, camera, velocity, checks, source):
    """Warn about values that look like the wrong unit (``checks.units == "warn"``)."""
    if checks.units == "ignore":
        return
    hints = []
    if np.max(np.abs(position)) > 2.0:
        hints.append(f"instrument positions reach {np.max(np.abs(position)):.3g} m "
                     "(millimetres? pass length_unit='mm')")
    if camera is not None and np.max(np.abs(camera)) > 10.0:
        hints.append(f"camera positions reach {np.max(np.abs(camera)):.3g} m "
                     "(millimetres? pass length_unit='mm')")
    if np.max(np.abs(gripper)) > 2 * np.pi:
        hints.append(f"gripper angles reach {np.max(np.abs(gripper)):.3g} rad "
                     "(degrees? pass angle_unit='deg')")
    if velocity is not None and np.max(np.linalg.norm(velocity, axis=-1)) > 10.0:
        hints.append(f"tool-tip speeds reach {np.max(np.linalg.norm(velocity, axis=-1)):.3g} "
                     "m/s (mm/s? pass length_unit='mm')")
    if hints:
        warnings.warn(
            f"{source}: implausible units: {'; '.join(hints)}. skcam expects metres and "
            "radians. SampleChecks(units='ignore') silences this warning.",
            UserWarning, stacklevel=3,
        )
