"""Orientation output with provenance, flags and bias (CSV and Parquet)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from poise.errors import InputShapeError
from poise.io.orientation import read_orientation, read_orientation_meta, write_orientation
from poise.io.orientation_csv import read_orientation_csv


def _quats(rng: np.random.Generator, n: int) -> np.ndarray:
    q = rng.normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


@pytest.mark.parametrize("suffix", [".csv", ".parquet"])
def test_round_trip_with_meta_flags_and_bias(
    tmp_path: Path, rng: np.random.Generator, suffix: str
) -> None:
    n = 200
    q = _quats(rng, n)
    t = np.arange(n) * 0.01
    gap = np.zeros(n, dtype=bool)
    gap[7] = True
    bias = rng.normal(0, 1e-3, (n, 3))
    meta = {"poise": "0.1.0", "filter": "mekf", "params": {"acc_tau": 3.0}, "frame": "ENU"}
    p = write_orientation(
        tmp_path / f"o{suffix}",
        t,
        q,
        flags={"gap": gap, "rest": ~gap},
        bias=bias,
        extra={"cov_xx": np.full(n, 1e-4)},
        meta=meta,
    )
    tab = read_orientation(p)
    np.testing.assert_array_equal(tab.quat, q)  # full precision, also in the CSV
    np.testing.assert_array_equal(tab.t, t)
    assert list(tab.extra) == [
        "flag_gap",
        "flag_rest",
        "bias_x_rad_s",
        "bias_y_rad_s",
        "bias_z_rad_s",
        "cov_xx",
    ]
    assert tab.extra["flag_gap"][7] == 1 and tab.extra["flag_gap"].sum() == 1
    np.testing.assert_array_equal(tab.extra["bias_y_rad_s"], bias[:, 1])
    assert read_orientation_meta(p) == meta


def test_csv_header_says_what_it_is(tmp_path: Path, rng: np.random.Generator) -> None:
    p = write_orientation(tmp_path / "o.csv", [0.0], _quats(rng, 1), meta={"filter": "mahony"})
    lines = p.read_text().splitlines()
    assert lines[0] == "# poise orientation" and lines[1].startswith("# meta: {")
    assert lines[2].startswith("t,qw,qx,qy,qz,roll_deg,pitch_deg,yaw_deg")
    assert len(read_orientation_csv(p)) == 1  # the plain reader skips the comment lines


def test_bad_shapes(tmp_path: Path, rng: np.random.Generator) -> None:
    q = _quats(rng, 3)
    with pytest.raises(InputShapeError, match="bias"):
        write_orientation(tmp_path / "o.csv", np.arange(3), q, bias=np.zeros((2, 3)))
    with pytest.raises(InputShapeError, match="flag 'gap'"):
        write_orientation(tmp_path / "o.csv", np.arange(3), q, flags={"gap": [1, 0]})
    with pytest.raises(FileNotFoundError, match="directory"):
        write_orientation(tmp_path / "no" / "o.csv", np.arange(3), q)
