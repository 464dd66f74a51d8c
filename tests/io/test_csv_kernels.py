"""The numba CSV number parser and the chunked, threaded kernel path of the CSV reader."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from poise.io import _csv_fast
from poise.io._csv_kernels import BAD_FIELD, OK, SKIPPED_LINE, parse_rows
from poise.io.read import read_imu


def _parse(text: str, ncol: int, delim: str = ",") -> tuple[np.ndarray, int, int]:
    buf = np.frombuffer(text.encode(), dtype=np.uint8).copy()
    n = text.count("\n") + (not text.endswith("\n"))
    out = np.full((n, ncol), -7.0)
    pad = [np.empty((0, 1))] * 7
    dec = ord(",") if delim != "," else ord(".")
    rows, status, _ = parse_rows(
        buf, len(buf), ord(delim), dec, ncol, 0, np.zeros(ncol, np.int64), np.arange(ncol),
        0, out, *pad,
    )  # fmt: skip
    return out, rows, status


def test_numbers_are_converted_exactly(rng: np.random.Generator) -> None:
    """≤ 15 significant digits and a decimal exponent within ±22: correctly rounded."""
    vals = np.concatenate([rng.normal(0, 1, 300), rng.normal(0, 1e4, 100), [0.0, -0.0, 9.81]])
    for fmt in ("{:.6f}", "{:.9g}", "{:.15g}", "{:.3e}"):
        cells = [fmt.format(float(v)) for v in vals]
        out, rows, status = _parse("\n".join(cells) + "\n", 1)
        assert status == OK and rows == len(vals)
        np.testing.assert_array_equal(out[:, 0], [float(c) for c in cells])


def test_numbers_of_any_size_within_a_few_ulp(rng: np.random.Generator) -> None:
    vals = np.concatenate(
        [
            10.0 ** rng.uniform(-300, 300, 300) * rng.choice([-1, 1], 300),
            [1e-300, 1.5e300, 123456789012345678.0],  # subnormals: not exact
        ]
    )
    for fmt in ("{:.6f}", "{:.9g}", "{!r}", "{:.3e}", "{:.17g}"):
        cells = [fmt.format(float(v)) for v in vals]
        out, rows, status = _parse("\n".join(cells) + "\n", 1)
        assert status == OK and rows == len(vals)
        np.testing.assert_allclose(out[:, 0], [float(c) for c in cells], rtol=2e-15, atol=0)


@pytest.mark.parametrize(
    ("cell", "value"),
    [
        ("", np.nan),
        (" 1.5 ", 1.5),
        ("+2", 2.0),
        ("-.5", -0.5),
        ("7.", 7.0),
        ("1E3", 1000.0),
        ("1e+3", 1000.0),
        ("nan", np.nan),
        ("NaN", np.nan),
        ("-inf", -np.inf),
        ("Infinity", np.inf),
        ("00012", 12.0),
    ],
)
def test_cells(cell: str, value: float) -> None:
    out, rows, status = _parse(f"{cell},1\n", 2)
    assert status == OK and rows == 1
    np.testing.assert_array_equal(out[0], [value, 1.0])


@pytest.mark.parametrize("cell", ["abc", "1.2.3", "1e", "--1", "0x10", "1;5"])
def test_bad_cells_stop_the_kernel(cell: str) -> None:
    _, rows, status = _parse(f"1,2\n{cell},2\n", 2)
    assert rows == 1 and status == BAD_FIELD


def test_decimal_comma_and_crlf() -> None:
    out, rows, status = _parse("1,5;2\r\n-0,25;3\r\n", 2, delim=";")
    assert status == OK and rows == 2
    np.testing.assert_array_equal(out, [[1.5, 2.0], [-0.25, 3.0]])


def test_comment_line_is_left_to_the_careful_reader() -> None:
    _, rows, status = _parse("1,2\n# a note\n3,4\n", 2)
    assert rows == 1 and status == SKIPPED_LINE


def _log(path: Path, n: int, rng: np.random.Generator, extra: str = "") -> np.ndarray:
    data = rng.normal(0, 1, (n, 6)).round(7)
    lines = ["t_s,gyr_x_rad_s,gyr_y_rad_s,gyr_z_rad_s,acc_x_m_s2,acc_y_m_s2,acc_z_m_s2"]
    lines += [f"{k * 0.01:.2f}," + ",".join(f"{v:.7f}" for v in row) for k, row in enumerate(data)]
    if extra:
        lines.insert(n // 2, extra)
    path.write_text("\n".join(lines))  # no newline at the end
    return data


def test_many_small_chunks_and_threads(
    tmp_path: Path, rng: np.random.Generator, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(_csv_fast, "CHUNK_BYTES", 1000)  # ≈ 14 rows per chunk
    data = _log(tmp_path / "a.csv", 2001, rng)
    rec = read_imu(tmp_path / "a.csv")
    np.testing.assert_array_equal(rec.gyr, data[:, :3])
    np.testing.assert_array_equal(rec.acc, data[:, 3:])
    assert list(rec.source["line_numbers"][:2]) == [2, 3] and len(rec) == 2001


def test_comment_between_rows_keeps_line_numbers(tmp_path: Path, rng) -> None:  # noqa: ANN001
    data = _log(tmp_path / "c.csv", 100, rng, extra="# restart")
    rec = read_imu(tmp_path / "c.csv")
    np.testing.assert_array_equal(rec.gyr, data[:, :3])
    # rows 0–48 on lines 2–50, the comment on line 51, row 49 on line 52
    assert rec.source["line_numbers"][48] == 50 and rec.source["line_numbers"][49] == 52


def test_blocks_grow_when_the_row_estimate_is_short(
    tmp_path: Path, rng: np.random.Generator, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Long lines first, short ones after: more rows than the first MB suggests."""
    monkeypatch.setattr(_csv_fast, "CHUNK_BYTES", 4096)
    monkeypatch.setattr(_csv_fast, "_row_estimate", lambda path, offset: 20)
    data = _log(tmp_path / "g.csv", 3000, rng)
    rec = read_imu(tmp_path / "g.csv")
    np.testing.assert_array_equal(rec.gyr, data[:, :3])
    assert len(rec) == 3000
