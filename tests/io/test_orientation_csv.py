"""Orientation CSV: round trip, Euler columns against closed forms, errors, atomic writes."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from poise.errors import InputShapeError
from poise.io.orientation_csv import (
    ORIENTATION_COLUMNS,
    OrientationCsvError,
    read_orientation_csv,
    write_orientation_csv,
)
from tests.conftest import random_unit_quaternions


def _rpy_closed_form(q: np.ndarray) -> np.ndarray:
    """Roll, pitch, yaw (deg) of R = Rz(yaw) Ry(pitch) Rx(roll) from the quaternion entries."""
    w, x, y, z = q.T
    roll = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2 * (w * y - z * x), -1, 1))
    yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return np.degrees(np.column_stack([roll, pitch, yaw]))


def test_round_trip_and_euler_columns(tmp_path: Path, rng: np.random.Generator) -> None:
    q = random_unit_quaternions(rng, 200)
    t = 10.0 + np.arange(200) / 285.7
    p = write_orientation_csv(tmp_path / "o.csv", t, q)
    assert p.read_text().splitlines()[0] == ",".join(ORIENTATION_COLUMNS)
    tab = read_orientation_csv(p)
    assert len(tab) == 200
    np.testing.assert_allclose(tab.t, t, atol=1e-9)
    np.testing.assert_allclose(tab.quat, q, atol=1e-9)
    np.testing.assert_allclose(tab.rpy_deg, _rpy_closed_form(q), atol=2e-6)


def test_non_finite_rows_stay_nan(tmp_path: Path, rng: np.random.Generator) -> None:
    q = random_unit_quaternions(rng, 5)
    q[2] = np.nan
    tab = read_orientation_csv(write_orientation_csv(tmp_path / "n.csv", np.arange(5.0), q))
    assert np.isnan(tab.quat[2]).all() and np.isnan(tab.rpy_deg[2]).all()
    assert np.isfinite(tab.rpy_deg[[0, 1, 3, 4]]).all()


def test_shape_errors_and_missing_directory(tmp_path: Path, rng: np.random.Generator) -> None:
    q = random_unit_quaternions(rng, 4)
    with pytest.raises(InputShapeError, match=r"\(N, 4\)"):
        write_orientation_csv(tmp_path / "x.csv", np.arange(4.0), q[:, :3])
    with pytest.raises(InputShapeError, match=r"t must have shape \(4,\)"):
        write_orientation_csv(tmp_path / "x.csv", np.arange(3.0), q)
    with pytest.raises(FileNotFoundError, match="directory does not exist"):
        write_orientation_csv(tmp_path / "no" / "x.csv", np.arange(4.0), q)


def test_failed_write_keeps_the_old_file(
    tmp_path: Path, rng: np.random.Generator, monkeypatch: pytest.MonkeyPatch
) -> None:
    p = tmp_path / "keep.csv"
    p.write_text("old\n")
    real = np.savetxt

    def half_then_fail(f, table, **kw):  # noqa: ANN001, ANN003
        real(f, table[:1], **kw)
        raise OSError("disk full")

    monkeypatch.setattr(np, "savetxt", half_then_fail)
    with pytest.raises(OSError, match="disk full"):
        write_orientation_csv(p, np.arange(3.0), random_unit_quaternions(rng, 3))
    assert p.read_text() == "old\n"
    assert [f.name for f in tmp_path.iterdir()] == ["keep.csv"]  # no temporary left


def test_reader_errors_name_the_line(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError):
        read_orientation_csv(tmp_path / "none.csv")
    p = tmp_path / "e.csv"
    p.write_text("")
    with pytest.raises(OrientationCsvError, match="empty"):
        read_orientation_csv(p)
    p.write_text("t,qw,qx,qy,qz\n")
    with pytest.raises(OrientationCsvError, match="line 1: header"):
        read_orientation_csv(p)
    head = ",".join(ORIENTATION_COLUMNS)
    p.write_text(f"{head}\n0,1,0,0,0,0,0,0\n0.1,1,0,0,0,0,0\n")
    with pytest.raises(OrientationCsvError, match="line 3: 7 fields"):
        read_orientation_csv(p)
    p.write_text(f"{head}\n0,1,0,0,0,0,0,0\n0.1,1,0,zero,0,0,0,0\n")
    with pytest.raises(OrientationCsvError, match="line 3: a field is not a number"):
        read_orientation_csv(p)


def test_extra_columns_round_trip_and_bad_names(tmp_path) -> None:  # noqa: ANN001
    import pytest

    from poise.io.orientation_csv import read_orientation_csv, write_orientation_csv

    q = np.tile([1.0, 0.0, 0.0, 0.0], (4, 1))
    t = np.arange(4) * 0.01
    p = write_orientation_csv(tmp_path / "o.csv", t, q, extra={"cov_xx": [1e-4, 2e-4, 3e-4, 4e-4]})
    tab = read_orientation_csv(p)
    np.testing.assert_allclose(tab.extra["cov_xx"], [1e-4, 2e-4, 3e-4, 4e-4])
    assert read_orientation_csv(write_orientation_csv(tmp_path / "p.csv", t, q)).extra == {}
    with pytest.raises(ValueError, match="repeated"):
        write_orientation_csv(tmp_path / "x.csv", t, q, extra={"qw": np.zeros(4)})
    with pytest.raises(ValueError, match="comma"):
        write_orientation_csv(tmp_path / "x.csv", t, q, extra={"a,b": np.zeros(4)})
