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
    if suffix == ".parquet":  # exact
        np.testing.assert_array_equal(tab.quat, q)
        np.testing.assert_array_equal(tab.t, t)
    else:  # 9 decimals
        np.testing.assert_allclose(tab.quat, q, rtol=0, atol=5.1e-10)
        np.testing.assert_allclose(tab.t, t, rtol=0, atol=5.1e-10)
    assert list(tab.extra) == [
        "flag_gap",
        "flag_rest",
        "bias_x_rad_s",
        "bias_y_rad_s",
        "bias_z_rad_s",
        "cov_xx",
    ]
    assert tab.extra["flag_gap"][7] == 1 and tab.extra["flag_gap"].sum() == 1
    np.testing.assert_allclose(tab.extra["bias_y_rad_s"], bias[:, 1], rtol=5.1e-7, atol=0)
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


def test_format_kernel_matches_printf(rng: np.random.Generator) -> None:
    from poise.io import _format_kernels as F

    vals = np.concatenate(
        [
            rng.normal(0, 1, 500),
            rng.normal(0, 1e5, 100),
            10.0 ** rng.uniform(-200, 200, 200) * rng.choice([-1, 1], 200),
            [0.0, -0.0, 1.0, -1.0, 0.5, 1e-12, 123456789.123, np.nan, np.inf, -np.inf],
        ]
    )
    cols = np.column_stack([vals, vals, vals, vals != 0])
    style = np.array([F.FIXED, F.FIXED, F.SCI, F.FLAG])
    dec = np.array([9, 0, 0, 0])
    buf = np.empty(len(vals) * 4 * 32, dtype=np.uint8)
    text = bytes(buf[: F.format_rows(cols, style, dec, buf)]).decode()
    rows = [r.split(",") for r in text.splitlines()]
    assert len(rows) == len(vals)
    for v, (a, b, c, d) in zip(vals, rows, strict=True):
        if not np.isfinite(v):
            assert a == b == c == ("nan" if np.isnan(v) else ("inf" if v > 0 else "-inf"))
            continue
        if abs(v) * 1e9 < 9e18:
            assert float(a) == pytest.approx(v, rel=0, abs=5.1e-10)
            assert len(a.split(".")[1]) == 9
        assert float(c) == pytest.approx(float(f"{v:.6e}"), rel=1e-15)  # same 7 digits
        assert len(c.split("e")[0].split(".")[1]) == 6
        assert d == ("1" if v != 0 else "0")


def test_csv_rows_in_many_blocks_stay_in_order(
    tmp_path: Path, rng: np.random.Generator, monkeypatch: pytest.MonkeyPatch
) -> None:
    from poise.io import orientation

    monkeypatch.setattr(orientation, "_ROWS_PER_BLOCK", 7)  # 15 blocks, two at a time
    n = 101
    q = _quats(rng, n)
    p = write_orientation(
        tmp_path / "o.csv", np.arange(n) * 0.01, q, flags={"gap": np.arange(n) % 3 == 0}
    )
    tab = read_orientation(p)
    np.testing.assert_allclose(tab.t, np.arange(n) * 0.01, atol=5.1e-10)
    np.testing.assert_allclose(tab.quat, q, atol=5.1e-10)
    np.testing.assert_array_equal(tab.extra["flag_gap"], np.arange(n) % 3 == 0)
