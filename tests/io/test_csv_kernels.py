"""The numba CSV number parser and the chunked, threaded kernel path of the CSV reader."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from poise.io import _csv_fast
from poise.io._csv_kernels import BAD_FIELD, OK, SKIPPED_LINE, STRTOD_BYTES, parse_rows
from poise.io.read import read_imu


def _parse(text: str, ncol: int, delim: str = ",") -> tuple[np.ndarray, int, int]:
    buf = np.frombuffer(text.encode(), dtype=np.uint8).copy()
    n = text.count("\n") + (not text.endswith("\n"))
    out = np.full((n, ncol), -7.0)
    pad = [np.empty((0, 1))] * 7
    dec = ord(",") if delim != "," else ord(".")
    rows, status, _ = parse_rows(
        buf, len(buf), ord(delim), dec, ncol, 0, np.zeros(ncol, np.int64), np.arange(ncol),
        0, np.zeros(max(ncol, 1), np.int64), np.zeros(max(ncol, 1), np.int64),
        np.empty(STRTOD_BYTES, np.uint8), out, *pad,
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


def _random_decimals(rng: np.random.Generator, n: int) -> list[str]:
    """Decimal strings of many lengths and exponents: random digits (0–24 before and after
    the point, with or without an exponent up to ±400), shortest reprs, and %.Ng of floats
    from subnormals to near the largest."""
    out = []
    for _ in range(n):
        kind = rng.integers(0, 5)
        if kind == 0:
            out.append(repr(float(rng.normal() * 10.0 ** rng.integers(-30, 30))))
        elif kind == 1:
            v = 10.0 ** rng.uniform(-323, 308) * rng.choice([-1, 1])
            out.append(f"{v:.{rng.integers(1, 26)}g}")
        else:
            ni, nf = int(rng.integers(0, 25)), int(rng.integers(0, 25))
            s = "".join(map(str, rng.integers(0, 10, max(ni, 1 if not nf else 0))))
            if nf or rng.random() < 0.3:
                s += "." + "".join(map(str, rng.integers(0, 10, nf)))
            if kind == 4:
                s += "e" + str(rng.choice(["", "+", "-"])) + str(rng.integers(0, 400))
            out.append(("-" if rng.random() < 0.5 else "") + s)
    return out


@pytest.mark.parametrize("rows_per_line", [1, 3])
def test_numbers_equal_python_float(rng: np.random.Generator, rows_per_line: int) -> None:
    """Every value is correctly rounded: bit for bit Python's ``float`` of the text (the
    8-bytes-at-a-time path inside a long buffer, the careful one near its end, strtod for
    what Clinger's fast path cannot do exactly)."""
    cells = _random_decimals(rng, 6000)
    lines = [",".join(cells[k : k + rows_per_line]) for k in range(0, len(cells), rows_per_line)]
    out, rows, status = _parse("\n".join(lines) + "\n", rows_per_line)
    assert status == OK and rows == len(lines)
    want = np.array([float(c) for c in cells]).reshape(-1, rows_per_line)
    np.testing.assert_array_equal(out.view(np.int64), want.view(np.int64))


@pytest.mark.parametrize(
    "cell",
    [
        "123456789",  # nine digits, no point (the point is looked for in 8 bytes)
        "12345678.9",
        "1234567.89",
        "-12345678.12345678",
        "12345678.123456789",
        "9007199254740993",  # 2**53 + 1: more than Clinger's fast path takes
        "9007199254740992.5",
        "0.30000000000000004",
        "-0.0",
        "4.9406564584124654e-324",
        "2.2250738585072011e-308",
        "1.7976931348623157e308",
        "1e400",
        "-1e-400",
        "0.000000000000000000000000000001",
        "123456789012345678901234567890",
    ],
)
def test_long_and_hard_numbers(cell: str) -> None:
    text = "\n".join([f"{cell},1.5"] * 4) + "\n"  # long enough for the SWAR path
    out, rows, status = _parse(text, 2)
    assert status == OK and rows == 4
    want = np.array([float(cell), 1.5])
    np.testing.assert_array_equal(out.view(np.int64), np.tile(want, (4, 1)).view(np.int64))


def test_decimal_comma_beyond_the_fast_path() -> None:
    cells = ["1,0000000000000003331", "2", "-4,9e-324", "3,25", "123456789,123456789", "1e5"]
    out, rows, status = _parse(f"{';'.join(cells[:2])}\n{';'.join(cells[2:4])}\n"
                               f"{';'.join(cells[4:])}\n", 2, delim=";")  # fmt: skip
    assert status == OK and rows == 3
    want = np.array([float(c.replace(",", ".")) for c in cells]).reshape(3, 2)
    np.testing.assert_array_equal(out.view(np.int64), want.view(np.int64))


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


@pytest.mark.parametrize(
    "cell", ["abc", "1.2.3", "1e", "--1", "0x10", "1;5", "-", ".", "1-2", "12/5", "1.5x"]
)
@pytest.mark.parametrize("tail", [0, 40])
def test_bad_cells_stop_the_kernel(cell: str, tail: int) -> None:
    """Also with bytes after the row (where the 8-bytes-at-a-time path runs)."""
    text = f"1,2\n{cell},2\n" + "3,4\n" * tail
    _, rows, status = _parse(text, 2)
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


@pytest.mark.parametrize("mapped", [True, False])
def test_many_small_chunks_and_threads(
    tmp_path: Path, rng: np.random.Generator, monkeypatch: pytest.MonkeyPatch, mapped: bool
) -> None:
    """The file mapped in place, and read in buffers (when it cannot be mapped)."""
    monkeypatch.setattr(_csv_fast, "CHUNK_BYTES", 1000)  # ≈ 14 rows per chunk
    if not mapped:
        monkeypatch.setattr(_csv_fast, "_map", lambda f: None)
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


@pytest.mark.parametrize("mapped", [True, False])
def test_lines_longer_than_the_chunk(
    tmp_path: Path, rng: np.random.Generator, monkeypatch: pytest.MonkeyPatch, mapped: bool
) -> None:
    """A chunk grows to hold a line longer than CHUNK_BYTES; no row is lost."""
    monkeypatch.setattr(_csv_fast, "CHUNK_BYTES", 32)  # shorter than every line
    if not mapped:
        monkeypatch.setattr(_csv_fast, "_map", lambda f: None)
    data = _log(tmp_path / "l.csv", 300, rng)
    rec = read_imu(tmp_path / "l.csv")
    np.testing.assert_array_equal(rec.gyr, data[:, :3])
    np.testing.assert_array_equal(rec.acc, data[:, 3:])
    assert len(rec) == 300


def test_the_mapped_file_is_closed(tmp_path: Path, rng: np.random.Generator) -> None:
    """No view of the mapping outlives the read (mmap.close would refuse)."""
    import mmap

    maps: list[mmap.mmap] = []
    real = _csv_fast._map

    def spy(f):  # noqa: ANN001, ANN202
        maps.append(real(f))
        return maps[-1]

    _log(tmp_path / "m.csv", 500, rng)
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(_csv_fast, "_map", spy)
        read_imu(tmp_path / "m.csv")
    assert len(maps) == 1 and maps[0].closed
