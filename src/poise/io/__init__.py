"""Data in and out: datasets (BROAD), IMU logs (CSV), orientation files (CSV).

- :mod:`~poise.io.broad` — BROAD benchmark trials (.mat and .hdf5);
- :mod:`~poise.io.imu_csv` — the generic CSV IMU log, units in the header (docs/imu-csv.md);
- :mod:`~poise.io.orientation_csv` — orientation CSV (``t, qw, qx, qy, qz, roll_deg, ...``).
"""

from __future__ import annotations

from poise.io.broad import BroadTrial, list_broad_trials, load_broad_trial
from poise.io.imu_csv import ImuCsvError, ImuLog, TimestampGapWarning, read_imu_csv, write_imu_csv
from poise.io.orientation_csv import (
    OrientationCsvError,
    OrientationTable,
    read_orientation_csv,
    write_orientation_csv,
)

__all__ = [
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
