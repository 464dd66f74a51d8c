"""TelemetryBuffer: bounded, indexed by a running count, readers follow with since()."""

from __future__ import annotations

import numpy as np
import pytest

from poise.hardware.telemetry import TELEMETRY_COLUMNS, TelemetryBuffer


def test_since_returns_new_rows_in_order_and_the_next_index():
    buf = TelemetryBuffer(capacity=5, columns=("a", "b"))
    assert buf.since(0)[1].shape == (0, 2)
    for i in range(3):
        buf.append((i, 10 * i))
    nxt, rows = buf.since(0)
    assert nxt == 3 and rows[:, 0].tolist() == [0, 1, 2]
    buf.append((3, 30))
    nxt, rows = buf.since(nxt)
    assert nxt == 4 and rows.tolist() == [[3, 30]]
    assert buf.since(nxt)[1].shape == (0, 2)


def test_overwritten_rows_are_skipped_and_limit_keeps_the_newest():
    buf = TelemetryBuffer(capacity=4, columns=("a",))
    for i in range(10):
        buf.append([i])
    nxt, rows = buf.since(0)
    assert nxt == 10 and rows[:, 0].tolist() == [6, 7, 8, 9]
    assert buf.since(0, limit=2)[1][:, 0].tolist() == [8, 9]
    assert buf.last(3)[:, 0].tolist() == [7, 8, 9]
    assert buf.last(0).shape == (0, 1)


def test_rows_are_copies_and_columns_by_name():
    buf = TelemetryBuffer(capacity=3)
    row = np.arange(len(TELEMETRY_COLUMNS), dtype=float)
    buf.append(row)
    rows = buf.last(1)
    rows[:] = -1
    assert buf.column(buf.last(1), "theta")[0] == TELEMETRY_COLUMNS.index("theta")


def test_bad_input_is_refused():
    with pytest.raises(ValueError, match="capacity"):
        TelemetryBuffer(capacity=0)
    buf = TelemetryBuffer(capacity=2, columns=("a", "b"))
    with pytest.raises(ValueError, match="2 values"):
        buf.append([1.0])
    with pytest.raises(KeyError, match="no telemetry column"):
        buf.column(buf.last(1), "nope")
