"""Data in and out: one front door for IMU data, and the formats behind it.

- :func:`~poise.io.read.read_imu` — any source (CSV log, BROAD trial, ROS bag, delimited file
  with a column map, Parquet, DataFrame, arrays) into one
  :class:`~poise.io.recording.ImuRecording` in SI units;
- :mod:`~poise.io.imu_csv` — the CSV IMU log, units in the header (docs/imu-csv.md);
- :mod:`~poise.io.delimited` — any delimited file through a column map (``--columns``);
- :mod:`~poise.io.frames` — DataFrames, arrays and Parquet tables;
- :mod:`~poise.io.broad` — BROAD benchmark trials (.mat and .hdf5);
- :mod:`~poise.io.rosbag` — ROS 1/2 bags (``sensor_msgs/Imu`` and ``MagneticField``);
- :mod:`~poise.io.units` — unit spellings and their factors to SI;
- :mod:`~poise.io.orientation_csv` — orientation CSV (``t, qw, qx, qy, qz, roll_deg, ...``).
"""

from __future__ import annotations

from poise.io._timing import TimestampGapWarning
from poise.io.broad import BroadTrial, list_broad_trials, load_broad_trial
from poise.io.delimited import ColumnMapError, parse_column_map, read_delimited
from poise.io.frames import from_arrays, from_dataframe, read_parquet
from poise.io.imu_csv import ImuCsvError, ImuLog, read_imu_csv, write_imu_csv
from poise.io.orientation_csv import (
    OrientationCsvError,
    OrientationTable,
    read_orientation_csv,
    write_orientation_csv,
)
from poise.io.read import FORMATS, read_imu
from poise.io.recording import ImuRecording
from poise.io.units import UnitError, parse_unit

__all__ = [
    "read_imu",
    "FORMATS",
    "ImuRecording",
    "from_arrays",
    "from_dataframe",
    "read_parquet",
    "read_delimited",
    "parse_column_map",
    "ColumnMapError",
    "parse_unit",
    "UnitError",
    "BroadTrial",
    "load_broad_trial",
    "list_broad_trials",
    "ImuLog",
    "ImuCsvError",
    "TimestampGapWarning",
    "read_imu_csv",
    "write_imu_csv",
    "OrientationTable",
    "OrientationCsvError",
    "read_orientation_csv",
    "write_orientation_csv",
]
