"""`TableRows`: the rows of a recording table one at a time, as a live source reads them."""

import math

import numpy as np

from ._table import (
    _CAMERA,
    ANGLE_UNITS,
    LENGTH_UNITS,
    TIME_UNITS,
    _apply_column_map,
    _layout,
    _unit,
)

__all__ = ["TableRows"]


class TableRows:
    """Parse the rows of a recording table one at a time: stdin, a growing file.

    :func:`read_table` reads a whole table; a live source (CSV lines on stdin, a file
    still being written) has only its header and the rows so far. ``TableRows`` takes
    the header once, with the same column map and units as :func:`read_table`, and
    turns each row into the sample a :class:`~skcam.online.StreamingPredictor` takes:
    the raw channels (``x, y, z, gripper`` per arm, metres and radians, as
    :meth:`Recording.raw_channels <skcam.datasets.Recording.raw_channels>`), the camera
    endpoint (metres) when the table has camera columns, and the time (seconds) when
    it has a time column. Velocity columns and unknown columns are ignored. The time
    column must be numeric (a datetime column is read by :func:`read_table` only).

    Parameters
    ----------
    columns : sequence of str
        The header: the table's column names.
    column_map : dict of str to str, default=None
        ``{canonical name: the table's column}``, as in :func:`read_table`.
    length_unit : {"m", "cm", "mm"}, default="m"
    angle_unit : {"rad", "deg"}, default="rad"
    time_unit : {"s", "ms", "us", "ns"}, default="s"
        Units of the table's positions, gripper angles and time column.
    source : str, default="<rows>"
        Named in error messages.

    Attributes
    ----------
    n_arms_ : int
    has_camera_ : bool
    has_time_ : bool
    n_channels_ : int
        ``4 * n_arms_``.

    Examples
    --------
    >>> from skcam.io import TableRows
    >>> rows = TableRows(["t", "x1", "y1", "z1", "jaw1"], length_unit="mm",
    ...                  column_map={"time": "t", "psm1_x": "x1", "psm1_y": "y1",
    ...                              "psm1_z": "z1", "psm1_gripper": "jaw1"})
    >>> rows.n_arms_, rows.has_camera_
    (1, False)
    >>> t, raw, camera = rows.parse(["0.02", "10", "0", "100", "0.5"])
    >>> t, raw.tolist(), camera
    (0.02, [0.01, 0.0, 0.1, 0.5], None)
    >>> rows.parse(["0.04", "nan", "0", "100", "0.5"])
    Traceback (most recent call last):
    ...
    ValueError: <rows>: column 'x1' holds a value that is not finite ('nan').
    """

    def __init__(self, columns, *, column_map=None, length_unit="m", angle_unit="rad",
                 time_unit="s", source="<rows>"):
        self.columns = [str(c) for c in columns]
        self.source = source
        lscale = _unit(length_unit, LENGTH_UNITS, "length_unit")
        ascale = _unit(angle_unit, ANGLE_UNITS, "angle_unit")
        self._tscale = _unit(time_unit, TIME_UNITS, "time_unit")
        if len(set(self.columns)) != len(self.columns):
            dup = sorted({c for c in self.columns if self.columns.count(c) > 1})
            raise ValueError(f"{source}: the header repeats the columns {dup}.")
        mapped = _apply_column_map(self.columns, column_map, source)
        self.n_arms_, _, self.has_camera_ = _layout(mapped, source)
        self.has_time_ = "time" in mapped
        self.n_channels_ = 4 * self.n_arms_
        where = {c: i for i, c in enumerate(self.columns)}
        names = [f"psm{i}_{c}" for i in range(1, self.n_arms_ + 1)
                 for c in ("x", "y", "z", "gripper")]
        self._raw = np.array([where[mapped[n]] for n in names])
        self._raw_scale = np.array([ascale if n.endswith("gripper") else lscale for n in names])
        self._camera = np.array([where[mapped[c]] for c in _CAMERA]) if self.has_camera_ \
            else None
        self._lscale = lscale
        self._time = where[mapped["time"]] if self.has_time_ else None

    def _value(self, text, index):
        try:
            value = float(text)
        except (TypeError, ValueError):
            raise ValueError(f"{self.source}: column {self.columns[index]!r} holds "
                             f"{str(text)[:40]!r}, not a number.") from None
        if not math.isfinite(value):
            raise ValueError(f"{self.source}: column {self.columns[index]!r} holds a value "
                             f"that is not finite ({str(text)[:40]!r}).")
        return value

    def parse(self, values):
        """One row: ``(time or None, raw channels, camera or None)``.

        Parameters
        ----------
        values : sequence of str or float
            The row's cells, in the header's order.

        Returns
        -------
        time : float or None
            Seconds (None without a time column).
        raw : ndarray of shape (n_channels_,)
        camera : ndarray of shape (3,) or None

        Raises
        ------
        ValueError
            A row of another length than the header, or a cell used that is not a
            finite number (an ignored column may hold anything).
        """
        if len(values) != len(self.columns):
            raise ValueError(f"{self.source}: a row of {len(values)} cells; the header has "
                             f"{len(self.columns)} columns.")
        raw = np.array([self._value(values[i], i) for i in self._raw]) * self._raw_scale
        camera = None if self._camera is None else \
            np.array([self._value(values[i], i) for i in self._camera]) * self._lscale
        time = None if self._time is None else \
            self._value(values[self._time], self._time) * self._tscale
        return time, raw, camera
