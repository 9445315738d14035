"""JIGSAWS kinematics: its two patient-side manipulators as instrument kinematics (unlabelled)."""

import re
import warnings
from pathlib import Path

import numpy as np

from ..datasets import Recording
from ._checks import SampleChecks, check_units, regularize

__all__ = ["JIGSAWS_FS", "read_jigsaws", "read_jigsaws_meta"]

#: Sampling rate of the JIGSAWS kinematics, Hz.
JIGSAWS_FS = 30.0
_N_COLUMNS = 76
_PER_ARM = 19
#: First (0-based) column of PSM1 and PSM2: columns 39-57 and 58-76 of the readme.
_PSM_START = (38, 57)
_TRIAL = re.compile(r"(?P<task>.+)_(?P<surgeon>[A-Za-z])(?P<trial>\d+)")
#: Largest kinematics file read (bytes): JIGSAWS's longest trial is about 4 MB; a file
#: far larger is not a JIGSAWS trial, and reading it whole could exhaust memory.
_MAX_BYTES = 256 * 1024**2
_ON_ERROR = ("warn", "raise")
_SKILL = {"E": "expert", "I": "intermediate", "N": "novice"}


def read_jigsaws_meta(path):
    """Read a JIGSAWS meta file (``meta_file_{task}.txt``).

    Each row holds a trial name (``Suturing_B001``), the self-reported skill level
    (``N``, ``I`` or ``E``) and the global rating scores, whitespace-separated.

    Parameters
    ----------
    path : str or path-like
        The meta file.

    Returns
    -------
    meta : dict of str to dict
        Per trial name: ``expertise`` (``"novice"``, ``"intermediate"``, ``"expert"``),
        ``skill`` (the letter) and ``grs_scores`` (the numbers of the row, in order).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> from skcam.io import read_jigsaws_meta
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "meta_file_Suturing.txt"
    >>> _ = path.write_text("Suturing_B001\\t\\tN\\t13\\t2\\t2\\t2\\t3\\t2\\t2\\n")
    >>> read_jigsaws_meta(path)["Suturing_B001"]["expertise"]
    'novice'
    """
    meta = {}
    for lineno, line in enumerate(Path(path).read_text().splitlines(), start=1):
        fields = line.split()
        if not fields:
            continue
        if len(fields) < 2 or fields[1].upper() not in _SKILL:
            raise ValueError(
                f"{path}, line {lineno}: expected a trial name and a skill level N, I or E; "
                f"got {line.strip()!r}."
            )
        try:
            scores = [float(f) for f in fields[2:]]
        except ValueError as exc:
            raise ValueError(f"{path}, line {lineno}: scores must be numbers: {exc}") from exc
        meta[fields[0]] = {"skill": fields[1].upper(), "expertise": _SKILL[fields[1].upper()],
                           "grs_scores": scores}
    return meta


def _find_meta(file):
    """``meta_file_{task}.txt`` in the file's folder or up to three folders above it,
    or in a ``trial_results/`` folder beside one of them (the layout of the public
    copy: ``raw/suturing/*.txt`` and ``raw/trial_results/meta_file_Suturing.txt``)."""
    match = _TRIAL.fullmatch(file.stem)
    if not match:
        return None
    for folder in [file.parent, *list(file.parents)[1:4]]:
        for candidate in (folder / f"meta_file_{match['task']}.txt",
                          folder / "trial_results" / f"meta_file_{match['task']}.txt"):
            if candidate.is_file():
                return candidate
    return None


def _kinematics_files(path):
    """The trial files of ``path`` and whether it named a single file."""
    path = Path(path)
    if path.is_file():
        return [path], True
    if not path.is_dir():
        raise ValueError(f"{str(path)!r} is neither a JIGSAWS kinematics file nor a folder.")
    folder = path / "kinematics" / "AllGestures"
    folder = folder if folder.is_dir() else path
    files = sorted(p for p in folder.glob("*.txt") if not p.name.startswith("meta_file_"))
    if not files:
        raise ValueError(f"No JIGSAWS kinematics *.txt file in {str(folder)!r}.")
    return files, False


class _Unreadable(ValueError):
    """A trial file that cannot be read (a folder read may skip it)."""


def _load_table(file):
    """The 76-column table of one trial file; :class:`_Unreadable` naming it otherwise."""
    try:
        size = file.stat().st_size
    except OSError as exc:
        raise _Unreadable(f"{file}: cannot be read: {exc}") from exc
    if size == 0:
        raise _Unreadable(f"{file}: empty file (0 bytes), no kinematics to read.")
    if size > _MAX_BYTES:
        raise _Unreadable(f"{file}: {size / 1024**2:.0f} MiB, larger than any JIGSAWS trial "
                         f"(at most {_MAX_BYTES // 1024**2} MiB read); not read.")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)  # "input contained no data": below
            table = np.loadtxt(file, ndmin=2)
    except (ValueError, UnicodeDecodeError, OSError) as exc:
        raise _Unreadable(f"{file}: not a JIGSAWS kinematics file: {exc}") from exc
    if table.size == 0:
        raise _Unreadable(f"{file}: no rows of kinematics (blank lines only).")
    if table.shape[1] != _N_COLUMNS:
        raise _Unreadable(
            f"{file}: JIGSAWS kinematics have {_N_COLUMNS} columns per row (master and "
            f"slave arms); this file has {table.shape[1]}."
        )
    return table


def read_jigsaws(path, *, meta_file="auto", fs=None, checks=None, on_error="warn"):
    """Read JIGSAWS kinematics: the two patient-side manipulators as instrument arms.

    A JIGSAWS kinematics file has 76 whitespace-separated columns per row at 30 Hz:
    columns 1-38 the master tool manipulators, 39-57 PSM1 and 58-76 PSM2, each
    manipulator with tool-tip position (3, m), rotation matrix (9), linear velocity
    (3, m/s), rotational velocity (3) and gripper angle (1, rad). The Recording has 2
    arms: the PSMs' positions, gripper angles and linear velocities.

    JIGSAWS has no camera arm, so the recordings are **unlabelled**
    (``metadata["labelled"]`` is False, the camera trajectory is zeros): usable for
    streaming prediction and to compare the simulator's statistics with real
    kinematics (:func:`skcam.labelling.describe_recordings`), refused by
    :class:`~skcam.labelling.HorizonLabeller`. Positions are as recorded: JIGSAWS does
    not give the camera pose, so they are not guaranteed to be in the camera frame.

    Parameters
    ----------
    path : str or path-like
        A kinematics file (``Suturing_B001.txt``), a folder of them, or a task folder
        with ``kinematics/AllGestures/``.
    meta_file : "auto", str, path-like or None, default="auto"
        The meta file giving each trial's skill level (see :func:`read_jigsaws_meta`).
        ``"auto"`` looks for ``meta_file_{task}.txt`` next to each file and up to three
        folders above, and in a ``trial_results/`` folder beside any of these (so both
        the original layout, ``Suturing/meta_file_Suturing.txt`` beside
        ``Suturing/kinematics/AllGestures/``, and the layout of public copies that keep
        the meta files apart, ``raw/trial_results/meta_file_Suturing.txt`` beside
        ``raw/suturing/``, are found); a path reads that file for every trial; None
        reads no meta file (expertise ``"unknown"``). A trial missing from its meta file
        gets expertise ``"unknown"``, with a warning.
    fs : float or None, default=None
        Rate of the Recordings; None keeps 30 Hz. The kinematics are linearly
        interpolated to another rate (e.g. 50 Hz, the rate of a model trained on the
        simulator).
    checks : SampleChecks, dict or None, default=None
        Handling of NaN gaps, repeats and units.
    on_error : {"warn", "raise"}, default="warn"
        What a **folder** read does with a trial file it cannot read (empty, as in
        public copies that lack some trials' data, not numbers, not 76 columns, larger
        than any trial, or refused by the data checks): ``"warn"`` skips it with a
        ``UserWarning`` naming the file and reads the others; ``"raise"`` raises the
        ``ValueError``. A single file asked for always raises.

    Returns
    -------
    recordings : list of Recording
        One per file (or segment), named after the trial (``Suturing_B001``), with
        surgeon (``B``), task (``Suturing``), expertise and ``metadata["trial"]``,
        ``metadata["grs_scores"]`` from the meta file.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> import numpy as np
    >>> from skcam.io import read_jigsaws
    >>> rows = np.zeros((90, 76))
    >>> rows[:, 38] = np.linspace(0.0, 0.03, 90)  # PSM1 x
    >>> folder = pathlib.Path(tempfile.mkdtemp())
    >>> np.savetxt(folder / "Suturing_B001.txt", rows)
    >>> _ = (folder / "meta_file_Suturing.txt").write_text("Suturing_B001 E 25 4 4 4 4 4 5\\n")
    >>> [rec] = read_jigsaws(folder / "Suturing_B001.txt")
    >>> rec.name, rec.surgeon, rec.expertise, rec.task, rec.n_arms, rec.fs
    ('Suturing_B001', 'B', 'expert', 'Suturing', 2, 30.0)
    >>> rec.metadata["labelled"]
    False

    In a folder, a trial file that cannot be read is skipped with a warning:

    >>> (folder / "Suturing_B002.txt").touch()  # empty, as some files of public copies
    >>> import warnings
    >>> with warnings.catch_warnings(record=True) as caught:
    ...     warnings.simplefilter("always")
    ...     recs = read_jigsaws(folder)
    >>> [r.name for r in recs], "Suturing_B002.txt: empty file" in str(caught[0].message)
    (['Suturing_B001'], True)
    """
    if not isinstance(on_error, str) or on_error not in _ON_ERROR:
        raise ValueError(f"on_error must be one of {list(_ON_ERROR)}; got {on_error!r}.")
    checks = SampleChecks.coerce(checks)
    files, single = _kinematics_files(path)
    explicit = None
    if meta_file not in ("auto", None):
        explicit = read_jigsaws_meta(meta_file)
    cache = {}
    recordings, skipped = [], []
    for file in files:
        try:
            table = _load_table(file)
            info = _trial_info(file, meta_file, explicit, cache)
            recordings += _trial_recordings(file, table, info, fs, checks)
        except _Unreadable as exc:
            if single or on_error == "raise":
                raise ValueError(str(exc)) from exc.__cause__
            skipped.append(file.name)
            warnings.warn(f"Skipped a JIGSAWS trial: {exc}", UserWarning, stacklevel=2)
    if not recordings:
        raise ValueError(f"No JIGSAWS trial could be read from {str(path)!r}: every file "
                         f"was skipped ({skipped}).")
    return recordings


def _trial_info(file, meta_file, explicit, cache):
    """The trial's meta-file entry (None if it has none); a bad meta file raises."""
    meta_table = explicit
    if meta_file == "auto":
        meta_path = _find_meta(file)
        if meta_path is not None and meta_path not in cache:
            cache[meta_path] = read_jigsaws_meta(meta_path)
        meta_table = cache.get(meta_path)
    info = (meta_table or {}).get(file.stem)
    if meta_table is not None and info is None:
        warnings.warn(f"{file}: trial {file.stem!r} is not in the meta file; expertise "
                      "unknown.", UserWarning, stacklevel=3)
    return info


def _trial_recordings(file, table, info, fs, checks):
    """The Recordings of one trial's table (one per contiguous segment)."""
    match = _TRIAL.fullmatch(file.stem)
    surgeon, task, trial = ((match["surgeon"].upper(), match["task"], match["trial"])
                            if match else ("unknown", "unknown", None))
    columns = []
    for start in _PSM_START:
        columns += list(range(start, start + 3))                 # position
        columns += list(range(start + 12, start + 15))           # linear velocity
        columns.append(start + _PER_ARM - 1)                     # gripper angle
    values = table[:, columns]
    time = np.arange(len(table)) / JIGSAWS_FS
    try:
        segments = regularize({"kinematics": (time, values)},
                              fs=JIGSAWS_FS if fs is None else fs, checks=checks,
                              source=str(file))
        recordings = []
        for grid, out, report in segments:
            v = out["kinematics"].reshape(len(grid), 2, 7)
            position, velocity, gripper = v[:, :, :3], v[:, :, 3:6], v[:, :, 6]
            check_units(position, gripper, None, velocity, checks, str(file))
            meta = {"source": str(file), "format": "jigsaws", "labelled": False,
                    "t_start": report["t_start"], "checks": report, "trial": trial,
                    "arms": ["PSM1", "PSM2"]}
            if info is not None:
                meta.update(skill=info["skill"], grs_scores=info["grs_scores"])
            recordings.append(Recording(
                position=position, gripper=gripper, camera=np.zeros((len(grid), 3)),
                fs=report["fs"], velocity=velocity, surgeon=surgeon,
                expertise=info["expertise"] if info else "unknown", task=task,
                name=file.stem if len(segments) == 1 else f"{file.stem}#{report['segment'] + 1}",
                metadata=meta,
            ))
    except ValueError as exc:  # the data checks refused it: this trial is unreadable
        message = str(exc) if str(file) in str(exc) else f"{file}: {exc}"
        raise _Unreadable(message) from exc
    return recordings
