"""A bounded, thread-safe ring buffer of live telemetry rows (one row per sensor tick).

:class:`TelemetryBuffer` holds the last ``capacity`` rows of :data:`TELEMETRY_COLUMNS` (SI
units) in one preallocated float64 array. Every row gets a running index; a reader asks for
the rows after the last index it saw (:meth:`TelemetryBuffer.since`), so any number of readers
(browser clients, a recorder, a benchmark) follow one writer (the rig's loop) without copying
the whole buffer and without blocking it for more than a slice copy.
"""

from __future__ import annotations

import threading

import numpy as np
from numpy.typing import NDArray

__all__ = ["TELEMETRY_COLUMNS", "TelemetryBuffer"]

#: Columns of a telemetry row, SI units:
#:
#: - ``t``: simulated time of the tick (s); ``wall``: host time since the start (s);
#: - ``theta``, ``theta_hat``: the twin's true tilt and the device's estimate (rad);
#: - ``rate``, ``rate_hat``: true body rate and the device's estimate (rad/s);
#: - ``wheel``, ``wheel_meas``: true wheel speed relative to the body and the encoder's (rad/s);
#: - ``theta_acc``: the device's dual-accelerometer tilt (rad);
#: - ``u``: motor voltage applied to the plant (V; 0 unless armed), ``u_dev``: the device's;
#: - ``armed``: 1 armed, 0 disarmed, NaN unknown; ``flags``: the STATE flags byte (NaN: no
#:   reply); ``held``: 1 while the body is held by "hand" (:meth:`LiveRig.place`);
#: - ``late``: how late the tick started against its deadline (s); ``rtt``: the SENSOR
#:   request's round trip (s; NaN when it failed).
TELEMETRY_COLUMNS = (
    "t", "wall", "theta", "theta_hat", "rate", "rate_hat", "wheel", "wheel_meas",
    "theta_acc", "u", "u_dev", "armed", "flags", "held", "late", "rtt",
)  # fmt: skip


class TelemetryBuffer:
    """The last ``capacity`` telemetry rows, indexed by a running row count.

    Parameters
    ----------
    capacity : int, default 6000
        Rows kept (60 s at 100 Hz); older rows are overwritten.
    columns : tuple of str, default :data:`TELEMETRY_COLUMNS`
        Names of the columns.

    Raises
    ------
    ValueError
        If ``capacity`` < 1 or there are no columns.
    """

    def __init__(self, capacity: int = 6000, columns: tuple[str, ...] = TELEMETRY_COLUMNS):
        if int(capacity) < 1 or not columns:
            raise ValueError(f"capacity must be >= 1 and columns non-empty; got {capacity}")
        self.columns = tuple(columns)
        self.capacity = int(capacity)
        self._data = np.full((self.capacity, len(self.columns)), np.nan)
        self._count = 0
        self._lock = threading.Lock()

    @property
    def count(self) -> int:
        """Rows appended so far (the index the next row gets)."""
        return self._count

    def append(self, row: NDArray[np.float64] | list[float] | tuple[float, ...]) -> None:
        """Add one row.

        Parameters
        ----------
        row : array_like, shape (len(columns),)
            The values, in the order of :attr:`columns`.

        Raises
        ------
        ValueError
            If ``row`` has the wrong length.
        """
        if len(row) != len(self.columns):
            raise ValueError(f"a row has {len(self.columns)} values; got {len(row)}")
        with self._lock:
            self._data[self._count % self.capacity] = row
            self._count += 1

    def since(self, index: int, limit: int | None = None) -> tuple[int, NDArray[np.float64]]:
        """The rows with index ``>= index`` still held (at most ``limit``, the newest).

        Parameters
        ----------
        index : int
            First row wanted (a reader passes the ``next_index`` of its previous call; 0 at
            the start). Rows already overwritten are skipped.
        limit : int, optional
            At most this many rows (the newest ones).

        Returns
        -------
        next_index : int
            The index after the last row returned (pass it to the next call).
        rows : ndarray, shape (n, len(columns))
            A copy.
        """
        with self._lock:
            end = self._count
            start = max(int(index), end - self.capacity, 0)
            if limit is not None:
                start = max(start, end - int(limit))
            if start >= end:
                return end, np.empty((0, len(self.columns)))
            idx = np.arange(start, end) % self.capacity
            return end, self._data[idx].copy()

    def last(self, n: int) -> NDArray[np.float64]:
        """The newest ``n`` rows (fewer if fewer were appended), oldest first.

        Parameters
        ----------
        n : int
            How many rows.

        Returns
        -------
        ndarray, shape (min(n, count, capacity), len(columns))
        """
        return self.since(0, limit=max(int(n), 0))[1]

    def column(self, rows: NDArray[np.float64], name: str) -> NDArray[np.float64]:
        """Column ``name`` of ``rows`` (as returned by :meth:`since`).

        Parameters
        ----------
        rows : ndarray, shape (n, len(columns))
            Rows of this buffer.
        name : str
            One of :attr:`columns`.

        Returns
        -------
        ndarray, shape (n,)

        Raises
        ------
        KeyError
            If ``name`` is not a column.
        """
        if name not in self.columns:
            raise KeyError(f"no telemetry column {name!r}; the columns are {self.columns}")
        return rows[:, self.columns.index(name)]
