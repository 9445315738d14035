"""Recordings as tables (CSV, Parquet): the canonical layout, a column map, a manifest."""

import csv
import re
import warnings
from pathlib import Path

import numpy as np

from ..datasets import Recording
from ..utils import import_optional
from ._checks import FS_RANGE, SampleChecks, check_units, regularize

__all__ = ["read_folder", "read_manifest", "read_table", "table_columns", "write_folder",
           "write_table"]

#: Factors converting each accepted unit to skcam's (metres, radians, seconds).
LENGTH_UNITS = {"m": 1.0, "cm": 1e-2, "mm": 1e-3}
ANGLE_UNITS = {"rad": 1.0, "deg": np.pi / 180.0}
TIME_UNITS = {"s": 1.0, "ms": 1e-3, "us": 1e-6, "ns": 1e-9}

_ARM_COLUMN = re.compile(r"psm([1-9][0-9]*)_(x|y|z|gripper|vx|vy|vz)")
_CAMERA = ("camera_x", "camera_y", "camera_z")
_TABLE_SUFFIXES = {".csv": "csv", ".parquet": "parquet", ".pq": "parquet"}
#: Manifest columns with a meaning; any other column goes to ``Recording.metadata``.
MANIFEST_COLUMNS = ("file", "name", "surgeon", "expertise", "task", "fs", "length_unit",
                    "angle_unit", "time_unit")


def table_columns(n_arms, *, velocity=False, camera=True):
    """The canonical column names of a recording table, in order.

    One row per sample: ``time`` (s), then per instrument arm ``i = 1..n_arms``
    ``psm{i}_x, psm{i}_y, psm{i}_z`` (tool-tip position in the camera frame, m),
    ``psm{i}_gripper`` (rad) and, optionally, ``psm{i}_vx, psm{i}_vy, psm{i}_vz``
    (tool-tip velocity, m/s), then ``camera_x, camera_y, camera_z`` (camera-arm
    endpoint, m; absent for data without a camera arm, which are then unlabelled).

    Parameters
    ----------
    n_arms : int
        Number of instrument arms.
    velocity : bool, default=False
        Include the velocity columns.
    camera : bool, default=True
        Include the camera columns.

    Returns
    -------
    columns : list of str

    Examples
    --------
    >>> from skcam.io import table_columns
    >>> table_columns(1)
    ['time', 'psm1_x', 'psm1_y', 'psm1_z', 'psm1_gripper', 'camera_x', 'camera_y', 'camera_z']
    >>> len(table_columns(2, velocity=True, camera=False))
    15
    """
    per_arm = ["x", "y", "z", "gripper"] + (["vx", "vy", "vz"] if velocity else [])
    columns = ["time"] + [f"psm{i + 1}_{c}" for i in range(n_arms) for c in per_arm]
    return columns + (list(_CAMERA) if camera else [])



def check_fs(fs, where):
    """``fs`` as a float inside :data:`FS_RANGE`, or a ValueError naming ``where``."""
    if isinstance(fs, (bool, np.bool_)):
        raise ValueError(f"{where}: fs must be a sampling rate in Hz; got {fs!r}.")
    try:
        value = float(fs)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{where}: fs must be a sampling rate in Hz; got {fs!r}.") from exc
    lo, hi = FS_RANGE
    if not lo <= value <= hi:
        raise ValueError(f"{where}: fs={value:g} Hz is outside the plausible range {lo:g}-"
                         f"{hi:g} Hz of robot kinematics; is it in Hz?")
    return value


def _datetime_seconds(series):
    """A datetime or timedelta column as float seconds; None for any other column."""
    pd = import_optional("pandas", "io", purpose="Reading and writing tables")
    dtype = series.dtype
    if isinstance(dtype, pd.DatetimeTZDtype):
        series = series.dt.tz_convert(None)
    elif (pd.api.types.is_string_dtype(dtype) or pd.api.types.is_object_dtype(dtype)) and len(
            series) and isinstance(series.iloc[0], str):
        try:  # ISO 8601 strings in a CSV
            series = pd.to_datetime(series, format="ISO8601", utc=True).dt.tz_convert(None)
        except (ValueError, TypeError):
            return None
    if pd.api.types.is_datetime64_dtype(series.dtype):
        ns = series.to_numpy(dtype="datetime64[ns]")
        seconds = (ns - ns[0]).astype("timedelta64[ns]").astype(np.int64) / 1e9
        seconds[np.isnat(ns)] = np.nan
        return seconds
    if pd.api.types.is_timedelta64_dtype(series.dtype):
        ns = series.to_numpy(dtype="timedelta64[ns]")
        seconds = ns.astype(np.int64) / 1e9
        seconds[np.isnat(ns)] = np.nan
        return seconds
    return None


def _check_time_unit(time, time_unit, source):
    """Refuse a time column whose rate, in the given unit, is implausible; name the unit."""
    steps = np.diff(time[np.isfinite(time)])
    if (steps < 0).any():
        # out of time order: no unit makes sense of the steps; the sample checks name the
        # row where the column goes backwards
        return
    steps = steps[steps > 0]
    if steps.size == 0:
        return
    rate = 1.0 / float(np.median(steps))
    lo, hi = FS_RANGE
    if lo <= rate <= hi:
        return
    factor = TIME_UNITS[time_unit]
    # the file's numbers in unit u: times = raw * TIME_UNITS[u], so the rate scales by factor / f
    likely = [u for u, f in TIME_UNITS.items() if lo <= rate * factor / f <= hi]
    hint = (f" The times look like {likely[0]} ({rate * factor / TIME_UNITS[likely[0]]:.4g} Hz):"
            f" pass time_unit={likely[0]!r}." if likely else "")
    raise ValueError(
        f"{source}: the time column, read in {time_unit!r}, gives a sampling rate of "
        f"{rate:.6g} Hz, outside the plausible {lo:g}-{hi:g} Hz.{hint}"
    )



def _is_manifest(path):
    return Path(path).stem.lower().endswith("manifest")


def _table_format(path, format):
    if format is not None:
        if format not in ("csv", "parquet"):
            raise ValueError(f"format must be 'csv', 'parquet' or None; got {format!r}.")
        return format
    suffix = Path(path).suffix.lower()
    if suffix not in _TABLE_SUFFIXES:
        raise ValueError(
            f"Cannot tell the table format of {str(path)!r} from its suffix; name it *.csv or "
            "*.parquet, or pass format='csv' / 'parquet'."
        )
    return _TABLE_SUFFIXES[suffix]


def _unit(value, table, what):
    if value not in table:
        raise ValueError(f"{what} must be one of {sorted(table)}; got {value!r}.")
    return table[value]


def _is_canonical(name):
    return name == "time" or name in _CAMERA or _ARM_COLUMN.fullmatch(name) is not None


def _apply_column_map(columns, column_map, source):
    """``{canonical name: column of the file}`` for every canonical column available."""
    columns = [str(c) for c in columns]
    column_map = dict(column_map or {})
    bad_keys = [k for k in column_map if not _is_canonical(str(k))]
    if bad_keys:
        swapped = [k for k in bad_keys if _is_canonical(str(column_map[k]))]
        hint = (" It maps skcam's names to the file's: did you swap keys and values?"
                if swapped else "")
        raise ValueError(
            f"column_map keys must be skcam's canonical column names (time, psm{{i}}_x, ..., "
            f"camera_x, ..., see skcam.io.table_columns); {bad_keys} are not.{hint}"
        )
    missing = [v for v in column_map.values() if str(v) not in columns]
    if missing:
        raise ValueError(
            f"{source}: column_map names columns {missing} that the file does not have; its "
            f"columns are {columns}."
        )
    mapped = {str(k): str(v) for k, v in column_map.items()}
    sources = list(mapped.values())
    shared = sorted({v for v in sources if sources.count(v) > 1})
    if shared:
        raise ValueError(
            f"{source}: column_map feeds the file's column(s) {shared} into more than one "
            f"channel ({sorted(k for k, v in mapped.items() if v in shared)}); each channel "
            "needs its own column."
        )
    taken = set(mapped.values())
    for c in columns:
        if _is_canonical(c) and c not in mapped and c not in taken:
            mapped[c] = c
    return mapped


def _read_frame(path, format):
    pd = import_optional("pandas", "io", purpose="Reading and writing tables")
    if format == "parquet":
        import_optional("pyarrow", "io", purpose="Parquet tables")
        return pd.read_parquet(path)
    # Exact float round trip; not the C parser's default in every pandas release (3.0.6's
    # default differs by up to 1 ulp).
    return pd.read_csv(path, float_precision="round_trip")


def _layout(mapped, source):
    """Arms, velocity flag and camera flag from the available canonical columns."""
    arms = sorted({int(m[1]) for c in mapped if (m := _ARM_COLUMN.fullmatch(c))})
    if not arms:
        raise ValueError(
            f"{source}: no instrument columns found (psm1_x, psm1_y, psm1_z, psm1_gripper, "
            f"...). Map the file's columns with column_map={{'psm1_x': ...}}; columns found: "
            f"{sorted(mapped)}."
        )
    if arms != list(range(1, len(arms) + 1)):
        raise ValueError(f"{source}: instrument arms must be numbered 1..n; found {arms}.")
    for i in arms:
        need = [f"psm{i}_{c}" for c in ("x", "y", "z", "gripper")]
        absent = [c for c in need if c not in mapped]
        if absent:
            raise ValueError(f"{source}: arm {i} lacks the columns {absent}.")
    vel = [[f"psm{i}_{c}" in mapped for c in ("vx", "vy", "vz")] for i in arms]
    if any(any(v) for v in vel) and not all(all(v) for v in vel):
        raise ValueError(
            f"{source}: velocity columns (psm{{i}}_vx, _vy, _vz) must be given for every arm "
            "or for none."
        )
    cam = [c in mapped for c in _CAMERA]
    if any(cam) and not all(cam):
        raise ValueError(f"{source}: give all of {list(_CAMERA)} or none of them.")
    return len(arms), all(all(v) for v in vel), all(cam)


def _recordings_from_arrays(time, position, gripper, camera, velocity, *, fs, checks, source,
                            name, surgeon, expertise, task, metadata, fmt):
    """Regularize one table's arrays and build its Recording(s)."""
    n, n_arms = position.shape[:2]
    parts = {"position": position.reshape(n, -1), "gripper": gripper}
    if camera is not None:
        parts["camera"] = camera
    if velocity is not None:
        parts["velocity"] = velocity.reshape(n, -1)
    sizes = [v.shape[1] for v in parts.values()]
    values = np.concatenate(list(parts.values()), axis=1)
    segments = regularize({"table": (time, values)}, fs=fs, checks=checks, source=source)
    recordings = []
    for grid, out, report in segments:
        split = np.split(out["table"], np.cumsum(sizes)[:-1], axis=1)
        cols = dict(zip(parts, split, strict=True))
        m = len(grid)
        labelled = camera is not None
        seg_name = name if len(segments) == 1 else f"{name}#{report['segment'] + 1}"
        meta = {**metadata, "source": source, "format": fmt, "labelled": labelled,
                "t_start": report["t_start"], "checks": report}
        pos = cols["position"].reshape(m, n_arms, 3)
        vel = cols["velocity"].reshape(m, n_arms, 3) if velocity is not None else None
        cam = cols["camera"] if labelled else np.zeros((m, 3))
        check_units(pos, cols["gripper"], cam if labelled else None, vel, checks, source)
        recordings.append(Recording(
            position=pos, gripper=cols["gripper"], camera=cam, fs=report["fs"], velocity=vel,
            surgeon=surgeon, expertise=expertise, task=task, name=seg_name, metadata=meta,
        ))
    return recordings


def read_table(path, *, column_map=None, fs=None, length_unit="m", angle_unit="rad",
               time_unit="s", format=None, name=None, surgeon="unknown", expertise="unknown",
               task="unknown", metadata=None, checks=None):
    """Read one recording from a CSV or Parquet table in the canonical layout.

    The layout (see :func:`table_columns`) has one row per sample: ``time``, per arm
    ``psm{i}_x, psm{i}_y, psm{i}_z, psm{i}_gripper`` and optionally
    ``psm{i}_vx, psm{i}_vy, psm{i}_vz``, then ``camera_x, camera_y, camera_z``.
    Other columns are ignored (listed in ``metadata["ignored_columns"]``). A table
    without camera columns is loaded as **unlabelled** (``metadata["labelled"]`` is
    False, the camera trajectory is zeros): usable for streaming prediction and
    statistics, refused by :class:`~skcam.labelling.HorizonLabeller`.

    Parameters
    ----------
    path : str or path-like
        A ``*.csv`` or ``*.parquet`` file.
    column_map : dict of str to str, default=None
        ``{canonical name: the file's column}`` for the columns named differently, e.g.
        ``{"time": "timestamp", "psm1_x": "PSM1 x"}``. Canonical columns the map does
        not mention are used when present under their own name.
    fs : float or None, default=None
        Sampling rate of the Recording in Hz: the samples are resampled to it when the
        file's rate differs. None keeps the file's median rate (rounded to whole Hz
        within 2 %). Required when the table has no time column.
    length_unit : {"m", "cm", "mm"}, default="m"
        Unit of positions (and of velocities, per second) in the file.
    angle_unit : {"rad", "deg"}, default="rad"
        Unit of the gripper angles in the file.
    time_unit : {"s", "ms", "us", "ns"}, default="s"
        Unit of the time column.
    format : {"csv", "parquet"} or None, default=None
        None infers it from the suffix.
    name : str, default=None
        Name of the Recording; the file's stem when None.
    surgeon, expertise, task : str, default="unknown"
        Stored on the Recording (grouped splits use ``surgeon``).
    metadata : dict, default=None
        Extra metadata for the Recording.
    checks : SampleChecks, dict or None, default=None
        Handling of gaps, duplicated or non-uniform timestamps, repeats, units.

    Returns
    -------
    recordings : list of Recording
        One per contiguous segment: a single Recording unless long gaps split the
        file (``SampleChecks.long_gaps="split"``). ``metadata["checks"]`` reports what
        was done (resampling, interpolated samples, dropped duplicates, ...).

    See Also
    --------
    read_folder : A folder of tables with a manifest of surgeons, expertise, tasks.
    write_table : Write a Recording in this layout.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> import numpy as np
    >>> from skcam.io import read_table
    >>> t = np.arange(100) / 50.0
    >>> rows = ["stamp,x1,y1,z1,jaw1,camera_x,camera_y,camera_z"]
    >>> rows += [f"{s},{10 * s},0,100,30,0,0,0" for s in t]
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "trial.csv"
    >>> _ = path.write_text("\\n".join(rows))
    >>> [rec] = read_table(path, length_unit="mm", angle_unit="deg", column_map={
    ...     "time": "stamp", "psm1_x": "x1", "psm1_y": "y1", "psm1_z": "z1",
    ...     "psm1_gripper": "jaw1"})
    >>> rec.fs, rec.n_arms, rec.position[-1, 0].round(4).tolist()
    (50.0, 1, [0.0198, 0.0, 0.1])
    >>> round(float(rec.gripper[0, 0]), 4), rec.metadata["labelled"]
    (0.5236, True)
    """
    path = Path(path)
    checks = SampleChecks.coerce(checks)
    source = str(path)
    fmt = _table_format(path, format)
    lscale = _unit(length_unit, LENGTH_UNITS, "length_unit")
    ascale = _unit(angle_unit, ANGLE_UNITS, "angle_unit")
    tscale = _unit(time_unit, TIME_UNITS, "time_unit")
    if fs is not None:
        fs = check_fs(fs, source)
    frame = _read_frame(path, fmt)
    mapped = _apply_column_map(frame.columns, column_map, source)
    n_arms, has_velocity, has_camera = _layout(mapped, source)
    n = len(frame)
    if n < 2:
        raise ValueError(f"{source}: {n} rows; a recording needs at least 2 samples.")

    def col(canonical, scale=1.0):
        series = frame[mapped[canonical]]
        kind = series.dtype.kind if isinstance(series.dtype, np.dtype) else None
        if kind == "b" or str(series.dtype).lower() == "boolean":
            raise ValueError(f"{source}: column {mapped[canonical]!r} holds booleans, not "
                             f"{'times' if canonical == 'time' else 'measurements'}.")
        if kind == "c":
            raise ValueError(f"{source}: column {mapped[canonical]!r} is complex; expected "
                             "real values.")
        try:
            values = series.to_numpy(dtype=np.float64, na_value=np.nan)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"{source}: column {mapped[canonical]!r} is not numeric: "
                             f"{exc}") from exc
        return values * scale

    if "time" in mapped:
        time = _datetime_seconds(frame[mapped["time"]])
        if time is None:
            time = col("time", tscale)
            _check_time_unit(time, time_unit, source)
    elif fs is not None:
        time = np.arange(n) / float(fs)
    else:
        raise ValueError(
            f"{source}: no 'time' column. Map one with column_map={{'time': ...}}, or pass the "
            "sampling rate fs when the rows are uniformly sampled."
        )
    arms = range(1, n_arms + 1)
    position = np.stack([np.column_stack([col(f"psm{i}_{c}", lscale) for c in "xyz"])
                         for i in arms], axis=1)
    gripper = np.column_stack([col(f"psm{i}_gripper", ascale) for i in arms])
    velocity = (np.stack([np.column_stack([col(f"psm{i}_v{c}", lscale) for c in "xyz"])
                          for i in arms], axis=1) if has_velocity else None)
    camera = np.column_stack([col(c, lscale) for c in _CAMERA]) if has_camera else None
    used = set(mapped.values())
    meta = dict(metadata or {})
    ignored = [str(c) for c in frame.columns if str(c) not in used]
    if ignored:
        meta["ignored_columns"] = ignored
    meta["units"] = {"length": length_unit, "angle": angle_unit, "time": time_unit}
    return _recordings_from_arrays(
        time, position, gripper, camera, velocity, fs=fs, checks=checks, source=source,
        name=name if name is not None else path.stem, surgeon=surgeon, expertise=expertise,
        task=task, metadata=meta, fmt=fmt,
    )


def write_table(recording, path, *, format=None):
    """Write a Recording as a table in the canonical layout (see :func:`table_columns`).

    Values are written in metres, radians and seconds, at full precision, so
    :func:`read_table` gives back the same arrays. ``time`` starts at
    ``metadata["t_start"]`` (0 when absent). Camera columns are written only for a
    labelled recording; velocity columns only when the recording has velocities.

    Parameters
    ----------
    recording : Recording
        The recording to write.
    path : str or path-like
        Destination ``*.csv`` or ``*.parquet`` file.
    format : {"csv", "parquet"} or None, default=None
        None infers it from the suffix.

    Returns
    -------
    path : pathlib.Path
        The file written.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> import numpy as np
    >>> from skcam.datasets import Recording
    >>> from skcam.io import read_table, write_table
    >>> rng = np.random.default_rng(0)
    >>> rec = Recording(position=rng.normal(size=(100, 2, 3)) * 0.01,
    ...                 gripper=rng.uniform(-1, 0.5, (100, 2)), camera=np.zeros((100, 3)))
    >>> path = write_table(rec, pathlib.Path(tempfile.mkdtemp()) / "rec.csv")
    >>> [back] = read_table(path)
    >>> bool(np.array_equal(back.position, rec.position)), back.fs
    (True, 50.0)
    """
    if not isinstance(recording, Recording):
        raise ValueError(f"write_table takes a Recording; got {type(recording).__name__}.")
    pd = import_optional("pandas", "io", purpose="Reading and writing tables")
    path = Path(path)
    fmt = _table_format(path, format)
    rec = recording
    labelled = rec.metadata.get("labelled", True) is not False
    t_start = rec.metadata.get("t_start", 0.0)
    t_start = float(t_start) if isinstance(t_start, (int, float)) else 0.0
    data = {"time": t_start + np.arange(rec.n_samples) / rec.fs}
    for i in range(rec.n_arms):
        for j, c in enumerate("xyz"):
            data[f"psm{i + 1}_{c}"] = rec.position[:, i, j]
        data[f"psm{i + 1}_gripper"] = rec.gripper[:, i]
        if rec.velocity is not None:
            for j, c in enumerate("xyz"):
                data[f"psm{i + 1}_v{c}"] = rec.velocity[:, i, j]
    if labelled:
        for j, c in enumerate(_CAMERA):
            data[c] = rec.camera[:, j]
    frame = pd.DataFrame(data)
    if fmt == "parquet":
        import_optional("pyarrow", "io", purpose="Parquet tables")
        frame.to_parquet(path, index=False)
    else:
        frame.to_csv(path, index=False)
    return path


def _leaves_folder(name):
    """Whether a manifest path names something outside its folder: absolute, or with a
    ``..`` component (``sub/../../x.csv`` too)."""
    path = Path(name)
    return path.is_absolute() or bool(path.anchor) or ".." in path.parts


def read_manifest(path):
    """Read a manifest: one row per recording file, with its surgeon, expertise, task.

    A CSV file with a header row. Column ``file`` (required) is the path of a table,
    relative to the manifest's folder and inside it (:func:`read_folder` refuses an
    absolute path or one with ``..``; a file or folder there may be a symbolic link to
    one elsewhere). Optional columns: ``name``, ``surgeon``,
    ``expertise``, ``task``, ``fs`` (Hz), ``length_unit``, ``angle_unit``,
    ``time_unit`` (per-file units, overriding the reader's arguments). Any other
    column is kept, as a string, in the Recording's metadata. Empty cells are
    treated as absent.

    Parameters
    ----------
    path : str or path-like
        The manifest CSV.

    Returns
    -------
    rows : list of dict
        One dict per file, keys from the header, empty cells left out.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> from skcam.io import read_manifest
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "manifest.csv"
    >>> _ = path.write_text("file,surgeon,expertise,task\\nS1_a.csv,S1,expert,suturing\\n")
    >>> read_manifest(path)
    [{'file': 'S1_a.csv', 'surgeon': 'S1', 'expertise': 'expert', 'task': 'suturing'}]
    """
    path = Path(path)
    with open(path, newline="", encoding="utf-8") as handle:
        reader = csv.DictReader(handle)
        if reader.fieldnames is None or "file" not in reader.fieldnames:
            raise ValueError(
                f"Manifest {str(path)!r} needs a header row with a 'file' column; got "
                f"{reader.fieldnames}."
            )
        rows = [{k: v.strip() for k, v in row.items() if k and v is not None and v.strip()}
                for row in reader]
    for i, row in enumerate(rows):
        if "file" not in row:
            raise ValueError(f"Manifest {str(path)!r}: row {i + 2} has no file.")
    files = [row["file"] for row in rows]
    dup = sorted({f for f in files if files.count(f) > 1})
    if dup:
        raise ValueError(f"Manifest {str(path)!r} lists {dup} more than once.")
    return rows


def read_folder(folder, *, manifest="manifest.csv", column_map=None, fs=None, length_unit="m",
                angle_unit="rad", time_unit="s", checks=None):
    """Read a folder of recording tables, with their metadata from a manifest.

    Parameters
    ----------
    folder : str or path-like
        Folder holding the tables.
    manifest : str, path-like or None, default="manifest.csv"
        The manifest (see :func:`read_manifest`), relative to ``folder`` or absolute:
        exactly the files it lists are read, with their surgeon, expertise, task and
        name. None reads every ``*.csv`` and ``*.parquet`` file of the folder, named
        after its stem, with unknown surgeon, expertise and task. Files whose name
        ends in ``manifest`` (``manifest.csv``, ``csv_manifest.csv``) are never read
        as recordings.
    column_map : dict of str to str, default=None
        Passed to :func:`read_table` for every file.
    fs : float or None, default=None
        Common sampling rate for every recording; None uses the manifest's ``fs``
        column where present, otherwise each file's own rate.
    length_unit, angle_unit, time_unit : str
        Units of the files, unless the manifest gives them per file.
    checks : SampleChecks, dict or None, default=None
        Passed to :func:`read_table`.

    Returns
    -------
    recordings : list of Recording
        In manifest order (or sorted file order).

    See Also
    --------
    write_folder : Write recordings and their manifest.

    Examples
    --------
    >>> import tempfile
    >>> from skcam.datasets import simulate_recordings
    >>> from skcam.io import read_folder, write_folder
    >>> recs = simulate_recordings(n_experts=1, n_novices=0, duration=20.0, random_state=0)
    >>> folder = tempfile.mkdtemp()
    >>> _ = write_folder(recs, folder, format="parquet")
    >>> back = read_folder(folder)
    >>> [(r.name, r.surgeon, r.expertise) for r in back] == [
    ...     (r.name, r.surgeon, r.expertise) for r in recs]
    True
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise ValueError(f"{str(folder)!r} is not a folder.")
    if manifest is None:
        files = sorted(p for p in folder.iterdir()
                       if p.suffix.lower() in _TABLE_SUFFIXES and not _is_manifest(p))
        if not files:
            raise ValueError(f"No *.csv or *.parquet file in {str(folder)!r}.")
        rows = [{"file": p.name} for p in files]
    else:
        manifest_path = Path(manifest)
        if not manifest_path.is_absolute():
            manifest_path = folder / manifest_path
        if not manifest_path.is_file():
            raise ValueError(
                f"Manifest {str(manifest_path)!r} not found. Write one (columns file, "
                "surgeon, expertise, task) or pass manifest=None to read every table."
            )
        rows = read_manifest(manifest_path)
        # The paths are checked as written, not resolved: a table that is a symbolic link
        # in the folder (a data set assembled from another disk) is the folder's own.
        outside = [r["file"] for r in rows if _leaves_folder(r["file"])]
        if outside:  # checked before anything is opened
            raise ValueError(
                f"Manifest {str(manifest_path)!r} lists files outside {str(folder)!r}: "
                f"{outside}. Manifest paths are relative to its folder and stay inside it "
                "(no '..', not absolute; a symbolic link inside it may point anywhere)."
            )
        missing = [r["file"] for r in rows if not (folder / r["file"]).is_file()]
        if missing:
            raise ValueError(
                f"Manifest {str(manifest_path)!r} lists files that do not exist in "
                f"{str(folder)!r}: {missing}."
            )
        listed = {(folder / r["file"]).resolve() for r in rows}
        unlisted = sorted(p.name for p in folder.iterdir()
                          if p.suffix.lower() in _TABLE_SUFFIXES and p.resolve() not in listed
                          and not _is_manifest(p))
        if unlisted:
            warnings.warn(
                f"{len(unlisted)} table(s) in {str(folder)!r} are not in the manifest and were "
                f"not read: {unlisted[:5]}{' ...' if len(unlisted) > 5 else ''}.",
                UserWarning, stacklevel=2,
            )
    recordings = []
    for row in rows:
        path = folder / row["file"]
        extra = {k: v for k, v in row.items() if k not in MANIFEST_COLUMNS}
        file_fs = fs
        if file_fs is None and "fs" in row:
            try:
                file_fs = float(row["fs"])
            except ValueError as exc:
                raise ValueError(f"Manifest: fs of {row['file']!r} is not a number: "
                                 f"{row['fs']!r}.") from exc
            file_fs = check_fs(file_fs, f"Manifest row of {row['file']!r}")
        recordings.extend(read_table(
            path, column_map=column_map, fs=file_fs,
            length_unit=row.get("length_unit", length_unit),
            angle_unit=row.get("angle_unit", angle_unit),
            time_unit=row.get("time_unit", time_unit),
            name=row.get("name", Path(row["file"]).stem),
            surgeon=row.get("surgeon", "unknown"), expertise=row.get("expertise", "unknown"),
            task=row.get("task", "unknown"), metadata=extra, checks=checks,
        ))
    names = [r.name for r in recordings]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise ValueError(
            f"Recording names must be unique; {dup} appear more than once in {str(folder)!r}. "
            "Give each file its own name in the manifest's 'name' column."
        )
    return recordings


def _file_stem(name):
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", name).strip("._") or "recording"


def write_folder(recordings, folder, *, format="csv", manifest="manifest.csv"):
    """Write recordings as tables plus a manifest that :func:`read_folder` reads back.

    Parameters
    ----------
    recordings : iterable of Recording
        The recordings; their names become file names (characters other than
        letters, digits, ``_ . -`` replaced by ``_``).
    folder : str or path-like
        Destination folder, created if needed.
    format : {"csv", "parquet"}, default="csv"
        Table format of every file.
    manifest : str, default="manifest.csv"
        File name of the manifest, with columns ``file, name, surgeon, expertise,
        task, fs``.

    Returns
    -------
    manifest_path : pathlib.Path

    Examples
    --------
    >>> import tempfile
    >>> from skcam.datasets import simulate_recordings
    >>> from skcam.io import read_manifest, write_folder
    >>> recs = simulate_recordings(n_experts=1, n_novices=0, duration=20.0, random_state=0)
    >>> path = write_folder(recs, tempfile.mkdtemp())
    >>> read_manifest(path)[0]["file"]
    'E1_uterine_horn_dissection.csv'
    """
    if format not in ("csv", "parquet"):
        raise ValueError(f"format must be 'csv' or 'parquet'; got {format!r}.")
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    recordings = list(recordings)
    if not recordings:
        raise ValueError("write_folder needs at least one Recording.")
    rows, used = [], set()
    for rec in recordings:
        stem = _file_stem(rec.name)
        candidate, k = stem, 1
        while candidate.lower() in used:
            k += 1
            candidate = f"{stem}_{k}"
        used.add(candidate.lower())
        file = f"{candidate}.{format}"
        write_table(rec, folder / file, format=format)
        rows.append({"file": file, "name": rec.name, "surgeon": rec.surgeon,
                     "expertise": rec.expertise, "task": rec.task, "fs": repr(rec.fs)})
    path = folder / manifest
    with open(path, "w", newline="", encoding="utf-8") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    return path
