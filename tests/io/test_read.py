"""The front door ``poise.io.read_imu``: every source into one ImuRecording.

Includes the regression tests of issue 9's "getting another dataset's CSV in" defects.
"""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np
import pytest

from poise.errors import PoiseError
from poise.io.delimited import ColumnMapError, parse_column_map
from poise.io.imu_csv import ImuCsvError, write_imu_csv
from poise.io.read import detect_format, read_imu
from poise.io.recording import ImuRecording
from poise.io.units import UnitError, parse_unit

DEG = math.pi / 180


def _motion(rng: np.random.Generator, n: int = 500) -> dict[str, np.ndarray]:
    return {
        "t": np.arange(n) * 0.01,
        "gyr": rng.normal(0, 0.5, (n, 3)),
        "acc": rng.normal(0, 0.2, (n, 3)) + [0, 0, 9.81],
        "mag": rng.normal(0, 0.5, (n, 3)) + [20.0, 0.0, -40.0],
    }


def _semicolon_file(path: Path, d: dict[str, np.ndarray], *, trailing: bool = False) -> Path:
    """A public-dataset style file: semicolons, its own names, °/s, g, a.u. magnetometer."""
    end = ";" if trailing else ""
    lines = ["Timestamp[ms];AccX;AccY;AccZ;GyrX;GyrY;GyrZ;MagX;MagY;MagZ" + end]
    for k in range(len(d["t"])):
        vals = [d["t"][k] * 1e3, *(d["acc"][k] / 9.80665), *(d["gyr"][k] / DEG), *d["mag"][k]]
        lines.append(";".join(f"{v:.9g}" for v in vals) + end)
    path.write_text("\n".join(lines) + "\n")
    return path


# -- units -------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("kind", "text", "factor"),
    [
        ("gyr", "deg/s", DEG),
        ("gyr", "dps", DEG),
        ("gyr", "°/s", DEG),
        ("gyr", None, 1.0),
        ("acc", "m/s^2", 1.0),
        ("acc", "g", 9.80665),
        ("mag", "mG", 0.1),
        ("mag", "G", 100.0),
        ("mag", "nT", 1e-3),
        ("mag", "a.u.", 1.0),
        ("t", "ms", 1e-3),
        ("t", "µs", 1e-6),
    ],
)
def test_unit_spellings(kind: str, text: str | None, factor: float) -> None:
    assert parse_unit(kind, text).factor == pytest.approx(factor)


def test_unknown_unit_lists_the_known_ones() -> None:
    with pytest.raises(UnitError, match="rps.*rad_s, deg_s"):
        parse_unit("gyr", "rps")


# -- CSV log -----------------------------------------------------------------------------
def test_csv_log_through_the_front_door(tmp_path: Path, rng: np.random.Generator) -> None:
    d = _motion(rng)
    p = write_imu_csv(tmp_path / "a.csv", d["t"], gyr=d["gyr"], acc=d["acc"], mag=d["mag"])
    rec = read_imu(p)
    assert isinstance(rec, ImuRecording) and rec.source["format"] == "imu-csv"
    np.testing.assert_allclose(rec.gyr, d["gyr"], rtol=1e-8)
    np.testing.assert_allclose(rec.mag, d["mag"], rtol=1e-8)
    assert rec.rate_hz == pytest.approx(100.0) and rec.has_timestamps
    assert list(rec.source["line_numbers"][:2]) == [2, 3]


def test_magnetometer_in_arbitrary_units(tmp_path: Path, rng: np.random.Generator) -> None:
    d = _motion(rng, 50)
    p = write_imu_csv(tmp_path / "a.csv", d["t"], gyr=d["gyr"], acc=d["acc"])
    text = p.read_text().splitlines()
    text[0] += ",mag_x_arb,mag_y_arb,mag_z_arb"
    for k in range(1, len(text)):
        text[k] += ",0.4,0.0,-0.8"
    p.write_text("\n".join(text) + "\n")
    rec = read_imu(p)
    assert rec.units["mag"] == "arb"
    np.testing.assert_allclose(rec.mag[0], [0.4, 0.0, -0.8])


def test_unitless_magnetometer_columns_are_an_error_not_ignored(tmp_path: Path) -> None:
    p = tmp_path / "u.csv"
    p.write_text(
        "t_s,gyr_x_rad_s,gyr_y_rad_s,gyr_z_rad_s,acc_x_g,acc_y_g,acc_z_g,mag_x,mag_y,mag_z\n"
    )
    with pytest.raises(ImuCsvError, match="'mag_x' has no unit.*mag_x_uT.*arb"):
        read_imu(p)


def test_raw_file_message_lists_columns_and_the_column_map(tmp_path: Path, rng) -> None:
    p = _semicolon_file(tmp_path / "raw.csv", _motion(rng, 20))
    with pytest.raises(ImuCsvError, match=r"'GyrX'.*--columns"):
        read_imu(p)


def test_semicolons_and_trailing_delimiter(tmp_path: Path, rng: np.random.Generator) -> None:
    d = _motion(rng, 40)
    p = tmp_path / "s.csv"
    lines = ["t_ms;gyr_x_deg_s;gyr_y_deg_s;gyr_z_deg_s;acc_x_g;acc_y_g;acc_z_g;"]
    for k in range(40):
        vals = [d["t"][k] * 1e3, *(d["gyr"][k] / DEG), *(d["acc"][k] / 9.80665)]
        lines.append(";".join(f"{v:.12g}" for v in vals) + (";" if k % 2 else ""))
    p.write_text("\n".join(lines) + "\n")
    rec = read_imu(p)  # delimiter guessed; rows with and without the trailing ';'
    assert rec.source["delimiter"] == ";"
    np.testing.assert_allclose(rec.gyr, d["gyr"], rtol=1e-9)
    np.testing.assert_allclose(rec.acc, d["acc"], rtol=1e-9)


def test_decimal_comma_in_one_cell(tmp_path: Path) -> None:
    p = tmp_path / "c.csv"
    rows = [f"{k * 0.01:.2f};0.1;0.2;0.3;0;0;1" for k in range(10)]
    rows[4] = "0.04;0,1;0.2;0.3;0;0;1"
    p.write_text(
        "t_s;gyr_x_rad_s;gyr_y_rad_s;gyr_z_rad_s;acc_x_g;acc_y_g;acc_z_g\n" + "\n".join(rows)
    )
    rec = read_imu(p)
    assert rec.gyr[4, 0] == pytest.approx(0.1)


def test_decimal_comma_throughout(tmp_path: Path) -> None:
    p = tmp_path / "c.csv"
    rows = [f"{k * 0.01:.2f};0.1;0.2;0.3;0;0;1".replace(".", ",") for k in range(10)]
    p.write_text(
        "t_s;gyr_x_rad_s;gyr_y_rad_s;gyr_z_rad_s;acc_x_g;acc_y_g;acc_z_g\n" + "\n".join(rows)
    )
    rec = read_imu(p)
    assert rec.gyr[3, 2] == pytest.approx(0.3) and rec.t[-1] == pytest.approx(0.09)


def _few_digit_timestamps(path: Path) -> Path:
    """Timestamps printed with 5 significant digits: at 200 Hz they repeat after 100 s."""
    n = 24_000  # 120 s at 200 Hz: 100.005 s prints as 100.01, so does 100.01 s
    rows = [f"{k * 0.005:.5g},0,0,0.1,0,0,9.81" for k in range(n)]
    path.write_text(
        "t_s,gyr_x_rad_s,gyr_y_rad_s,gyr_z_rad_s,acc_x_m_s2,acc_y_m_s2,acc_z_m_s2\n"
        + "\n".join(rows)
    )
    return path


def test_repeating_timestamps_say_why_and_suggest_the_rate(tmp_path: Path) -> None:
    p = _few_digit_timestamps(tmp_path / "few.csv")
    with pytest.raises(ImuCsvError, match="does not increase.*5 significant digits.*--rate"):
        read_imu(p)


def test_repeating_timestamps_with_the_rate_are_replaced(tmp_path: Path) -> None:
    p = _few_digit_timestamps(tmp_path / "few.csv")
    with pytest.warns(UserWarning, match="do not increase.*given rate 200 Hz"):
        rec = read_imu(p, rate_hz=200.0)
    assert len(rec) == 24_000 and not rec.has_timestamps
    np.testing.assert_allclose(np.diff(rec.t), 0.005)


def test_csv_file_missing_and_directory(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError, match="not found"):
        read_imu(tmp_path / "nope.csv")
    with pytest.raises(PoiseError, match="is a directory.*CSV IMU log"):
        read_imu(tmp_path)


# -- generic delimited file with a column map ---------------------------------------------
def test_column_map_parses() -> None:
    m = parse_column_map("t=0[ms],gyr=4:7[deg/s],acc=AccX+AccY+AccZ[g],mag=7:10[arb]")
    assert m.entries["gyr"][0] == ["4", "5", "6"]
    assert m.entries["acc"][0] == ["AccX", "AccY", "AccZ"]
    assert m.entries["mag"][1].name == "arb"


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("gyr=4:6", "2 column"),
        ("gyro=1:4", "unknown key 'gyro'"),
        ("gyr=1:4[rps]", "unknown angular rate unit"),
        ("gyr=1:4,gyr=4:7", "twice"),
        ("gyr", "KEY=COLUMNS"),
    ],
)
def test_column_map_errors(text: str, match: str) -> None:
    with pytest.raises(ColumnMapError, match=match):
        parse_column_map(text)


def test_delimited_file_by_index_and_by_name(tmp_path: Path, rng: np.random.Generator) -> None:
    d = _motion(rng, 200)
    p = _semicolon_file(tmp_path / "raw.csv", d, trailing=True)
    for cmap in (
        "t=0[ms],acc=1:4[g],gyr=4:7[deg/s],mag=7:10[arb]",
        "t=0[ms],acc=AccX+AccY+AccZ[g],gyr=GyrX+GyrY+GyrZ[dps],mag=MagX+MagY+MagZ[au]",
    ):
        rec = read_imu(p, columns=cmap)
        assert rec.source["format"] == "delimited"
        np.testing.assert_allclose(rec.gyr, d["gyr"], rtol=1e-7)
        np.testing.assert_allclose(rec.acc, d["acc"], rtol=1e-7)
        np.testing.assert_allclose(rec.mag, d["mag"], rtol=1e-7)
        assert rec.rate_hz == pytest.approx(100.0)


def test_delimited_file_without_header(tmp_path: Path) -> None:
    p = tmp_path / "nohdr.txt"
    p.write_text("\n".join(f"{k}\t0.1\t0\t0\t0\t0\t9.81" for k in range(20)))
    rec = read_imu(p, columns="gyr=1:4,acc=4:7", rate_hz=50.0)
    assert len(rec) == 20 and rec.gyr[0, 0] == pytest.approx(0.1) and rec.rate_hz == 50.0


def test_column_map_that_does_not_fit(tmp_path: Path, rng) -> None:
    p = _semicolon_file(tmp_path / "raw.csv", _motion(rng, 10))
    with pytest.raises(ColumnMapError, match="out of range.*10 columns"):
        read_imu(p, columns="gyr=8:11,acc=1:4")
    with pytest.raises(ColumnMapError, match="no column 'GyroX'.*'GyrX'"):
        read_imu(p, columns="gyr=GyroX+GyrY+GyrZ,acc=1:4")


def test_generic_csv_fused_end_to_end(tmp_path: Path) -> None:
    """A still sensor tilted 30° about x, logged by 'another tool', fused by the MEKF."""
    from poise.fusion.registry import get_filter

    n, rate = 2000, 100.0
    tilt = 30 * DEG
    acc_b = 9.81 * np.array([0.0, np.sin(tilt), np.cos(tilt)])
    p = tmp_path / "other.txt"
    lines = ["# exported by some logger", "time_ms\tax_g\tay_g\taz_g\twx_dps\twy_dps\twz_dps"]
    lines += [
        f"{k * 10}\t{acc_b[0] / 9.80665:.6f}\t{acc_b[1] / 9.80665:.6f}\t{acc_b[2] / 9.80665:.6f}"
        "\t0\t0\t0"
        for k in range(n)
    ]
    p.write_text("\n".join(lines) + "\n")
    rec = read_imu(p, columns="t=time_ms[ms],acc=1:4[g],gyr=wx_dps+wy_dps+wz_dps[deg/s]")
    assert rec.rate_hz == pytest.approx(rate)
    cls = get_filter("mekf")
    res = cls(cls.params_type(), 1.0 / rec.rate_hz).run(rec.gyr, rec.acc, None, dt=rec.periods)
    w, x = res.quat[-1, 0], res.quat[-1, 1]
    roll = 2 * np.arctan2(abs(x), abs(w))  # rotation about x only
    assert np.degrees(roll) == pytest.approx(30.0, abs=0.5)


# -- DataFrame, arrays, Parquet, BROAD ------------------------------------------------------
def test_dataframe_round_trip(tmp_path: Path, rng: np.random.Generator) -> None:
    pytest.importorskip("pandas")
    d = _motion(rng)
    rec = read_imu({"t": d["t"], "gyr": d["gyr"], "acc": d["acc"], "mag": d["mag"]})
    df = rec.to_pandas()
    assert list(df.columns[:3]) == ["gyr_x_rad_s", "gyr_y_rad_s", "gyr_z_rad_s"]
    back = read_imu(df)
    assert back.source["format"] == "dataframe" and back.has_timestamps
    np.testing.assert_array_equal(back.t, rec.t)
    np.testing.assert_array_equal(back.mag, rec.mag)
    df.to_parquet(tmp_path / "r.parquet")
    pq = read_imu(tmp_path / "r.parquet")
    assert pq.source["format"] == "parquet"
    np.testing.assert_array_equal(pq.gyr, rec.gyr)
    np.testing.assert_array_equal(pq.t, rec.t)


def test_dataframe_with_a_column_map(rng: np.random.Generator) -> None:
    pd = pytest.importorskip("pandas")
    d = _motion(rng, 100)
    df = pd.DataFrame(
        {
            "time": d["t"] * 1e3,
            **{f"w{a}": d["gyr"][:, i] / DEG for i, a in enumerate("xyz")},
            **{f"a{a}": d["acc"][:, i] for i, a in enumerate("xyz")},
        }
    )
    rec = read_imu(df, columns="t=time[ms],gyr=wx+wy+wz[deg/s],acc=ax+ay+az")
    np.testing.assert_allclose(rec.gyr, d["gyr"], rtol=1e-12)
    with pytest.raises(PoiseError, match="no gyr and acc columns.*'time'"):
        read_imu(df)


def test_arrays_with_units_and_errors(rng: np.random.Generator) -> None:
    d = _motion(rng, 30)
    rec = read_imu({"gyr": d["gyr"] / DEG, "acc": d["acc"]}, units={"gyr": "deg/s"}, rate_hz=100)
    np.testing.assert_allclose(rec.gyr, d["gyr"])
    assert not rec.has_timestamps and rec.periods is None
    with pytest.raises(PoiseError, match="shape"):
        read_imu({"gyr": d["gyr"][:, :2], "acc": d["acc"]}, rate_hz=100)
    with pytest.raises(PoiseError, match="unknown key.*gyro"):
        read_imu({"gyro": d["gyr"], "acc": d["acc"]}, rate_hz=100)
    with pytest.raises(PoiseError, match="no time column"):
        read_imu({"gyr": d["gyr"], "acc": d["acc"]})
    with pytest.raises(TypeError, match="takes a path"):
        read_imu(42)


def test_recording_slice_and_require(rng: np.random.Generator) -> None:
    d = _motion(rng, 100)
    rec = read_imu({"t": d["t"], "gyr": d["gyr"], "acc": d["acc"]})
    part = rec.slice(10, 20)
    assert len(part) == 10 and part.t[0] == pytest.approx(0.1)
    with pytest.raises(PoiseError, match="no mag"):
        rec.require("mag")


def test_broad_trial_has_reference_and_movement() -> None:
    from poise.io.broad import BroadTrial

    n = 50
    tr = BroadTrial(
        name="00_test",
        gyr=np.zeros((n, 3)),
        acc=np.tile([0, 0, 9.81], (n, 1)),
        mag=np.tile([20, 0, -40.0], (n, 1)),
        quat_ref=np.tile([1.0, 0, 0, 0], (n, 1)),
        movement=np.ones(n, dtype=bool),
        rate_hz=285.7,
    )
    rec = read_imu(tr.to_recording())
    assert rec.ref_quat.shape == (n, 4) and rec.extra["movement"].all()
    assert not rec.has_timestamps and rec.rate_hz == 285.7


def test_detect_format(tmp_path: Path) -> None:
    (tmp_path / "bag2").mkdir()
    (tmp_path / "bag2" / "metadata.yaml").write_text("rosbag2_bagfile_information: {}\n")
    assert detect_format(tmp_path / "bag2") == "rosbag"
    for name, fmt in (("a.bag", "rosbag"), ("a.mat", "broad"), ("a.parquet", "parquet")):
        (tmp_path / name).write_bytes(b"")
        assert detect_format(tmp_path / name) == fmt
    (tmp_path / "x.txt").write_text("1,2\n")
    assert detect_format(tmp_path / "x.txt") == "imu-csv"
    assert detect_format(tmp_path / "x.txt", columns="gyr=0:3") == "delimited"


def test_no_warnings_on_a_clean_log(tmp_path: Path, rng: np.random.Generator) -> None:
    d = _motion(rng)
    p = write_imu_csv(tmp_path / "a.csv", d["t"], gyr=d["gyr"], acc=d["acc"])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        read_imu(p)


def test_allow_nonfinite_false_for_every_format(rng: np.random.Generator) -> None:
    d = _motion(rng, 50)
    d["gyr"][7, 1] = np.nan
    with pytest.raises(PoiseError, match="gyr has a missing or non-finite value at sample 7"):
        read_imu({"gyr": d["gyr"], "acc": d["acc"]}, rate_hz=100.0, allow_nonfinite=False)
    rec = read_imu({"gyr": d["gyr"], "acc": d["acc"]}, rate_hz=100.0)
    assert np.isnan(rec.gyr[7, 1])
