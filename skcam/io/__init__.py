"""Readers and writers of real recordings: tables, ROS bags, JIGSAWS.

Every reader returns a list of validated :class:`~skcam.datasets.Recording` objects
(one per contiguous segment) with their metadata, after the data checks of
:class:`SampleChecks` (gaps, duplicated or non-uniform timestamps, repeats, units).

* :func:`read_table`, :func:`read_folder`, :func:`write_table`, :func:`write_folder`:
  CSV / Parquet in the canonical layout of :func:`table_columns`, a column map for
  other namings, units, and a manifest (:func:`read_manifest`) of surgeons,
  expertise and tasks; :class:`TableRows` parses a table's rows one at a time (a live
  source: stdin, a growing file).
* :func:`read_rosbag`, :func:`write_rosbag`: dVRK / da Vinci research kit recordings in
  ROS 1 or ROS 2 bags (PSM and ECM poses, jaw angles, camera-pedal presses; see
  :func:`pedal_intervals`).
* :func:`read_jigsaws`: JIGSAWS kinematics (two PSMs, no camera arm: unlabelled).

pandas / pyarrow / rosbags are optional (``pip install skcam[io]``); they are imported
when a reader needs them.
"""

from ._checks import SampleChecks, regularize
from ._jigsaws import JIGSAWS_FS, read_jigsaws, read_jigsaws_meta
from ._rosbag import pedal_intervals, read_rosbag, write_rosbag
from ._rows import TableRows
from ._table import (
    read_folder,
    read_manifest,
    read_table,
    table_columns,
    write_folder,
    write_table,
)

__all__ = [
    "JIGSAWS_FS",
    "SampleChecks",
    "TableRows",
    "pedal_intervals",
    "read_folder",
    "read_jigsaws",
    "read_jigsaws_meta",
    "read_manifest",
    "read_rosbag",
    "read_table",
    "regularize",
    "table_columns",
    "write_folder",
    "write_rosbag",
    "write_table",
]
