"""CSV IMU log: round trips, unit conversion, header and row errors, timestamps."""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np
import pytest

from poise.errors import InputShapeError, UnitsWarning
from poise.io.imu_csv import (
    SENSORS,
    ImuCsvError,
    TimestampGapWarning,
    read_imu_csv,
    write_imu_csv,
)


def _data(rng: np.random.Generator, n: int = 40) -> dict[str, np.ndarray]:
    return {
        "gyr": rng.normal(0, 0.5, (n, 3)),
        "acc": rng.normal(0, 1, (n, 3)) + [0, 0, 9.8],
        "mag": rng.normal(0, 20, (n, 3)),
        "gyr2": rng.normal(0, 0.5, (n, 3)),
        "acc2": rng.normal(0, 1, (n, 3)),
        "mag2": rng.normal(0, 20, (n, 3)),
    }


def test_round_trip_si_with_a_second_imu(tmp_path: Path, rng: np.random.Generator) -> None:
    d = _data(rng)
    t = 0.5 + np.arange(40) * 0.01
    p = write_imu_csv(tmp_path / "a.csv", t, comment="test log\nline two", **d)
    head = p.read_text().splitlines()
    assert head[:2] == ["# test log", "# line two"]
    assert head[2].split(",")[:4] == ["t_s", "gyr_x_rad_s", "gyr_y_rad_s", "gyr_z_rad_s"]
    log = read_imu_csv(p)
    assert list(log.sensors) == list(SENSORS)
    np.testing.assert_allclose(log.t, t, rtol=1e-9)
    for k, v in d.items():
        np.testing.assert_allclose(log.get(k), v, rtol=1e-8, atol=1e-12)
    assert log.rate_hz == pytest.approx(100.0, rel=1e-6)
    assert log.source["timestamps"] and log.source["gaps"] == []
    assert list(log.source["line_numbers"][:2]) == [4, 5]


@pytest.mark.parametrize(
    ("units", "factor"),
    [
        ({"gyr": "deg_s", "acc": "g", "mag": "nT", "t": "ms"}, None),
        ({"gyr": "rad_s", "acc": "mg", "mag": "gauss", "t": "us"}, None),
        ({"mag": "T", "t": "ns"}, None),
        ({"mag": "mgauss"}, None),
    ],
)
def test_units_convert_both_ways(
    tmp_path: Path, rng: np.random.Generator, units: dict, factor: None
) -> None:
    d = _data(rng)
    t = np.arange(40) * 0.004
    p = write_imu_csv(tmp_path / "u.csv", t, units=units, gyr=d["gyr"], acc=d["acc"], mag=d["mag"])
    log = read_imu_csv(p)
    np.testing.assert_allclose(log.t, t, rtol=1e-8, atol=1e-15)
    for k in ("gyr", "acc", "mag"):
        np.testing.assert_allclose(log.get(k), d[k], rtol=1e-8)
    assert log.gyr2 is None and log.mag2 is None


def test_units_by_hand(tmp_path: Path) -> None:
    p = tmp_path / "h.csv"
    p.write_text(
        "T_MS, GYR_X_DEG_S,gyr_y_deg_s,gyr_z_deg_s,acc_x_g,acc_y_g,acc_z_g,mag_x_uT,mag_y_uT,"
        "mag_z_uT,temperature_C\n"
        "0,180,0,-90,0,0,1,1,2,3,25\n"
        "10,0,0,0,0.5,0,1,,,,25\n"
    )
    log = read_imu_csv(p)
    np.testing.assert_allclose(log.t, [0.0, 0.01])
    np.testing.assert_allclose(log.gyr[0], [math.pi, 0, -math.pi / 2])
    np.testing.assert_allclose(log.acc[1], [0.5 * 9.80665, 0, 9.80665])
    assert np.all(np.isnan(log.mag[1])) and np.allclose(log.mag[0], [1, 2, 3])
    assert log.source["ignored_columns"] == ["temperature_C"]


def test_no_time_column_needs_the_rate(tmp_path: Path, rng: np.random.Generator) -> None:
    d = _data(rng, 10)
    p = write_imu_csv(tmp_path / "n.csv", None, gyr=d["gyr"], acc=d["acc"])
    with pytest.raises(ImuCsvError, match="no time column"):
        read_imu_csv(p)
    log = read_imu_csv(p, rate_hz=50.0)
    np.testing.assert_allclose(log.t, np.arange(10) / 50.0)
    assert log.rate_hz == 50.0 and not log.source["timestamps"]


def test_require_and_missing_sensor(tmp_path: Path, rng: np.random.Generator) -> None:
    d = _data(rng, 10)
    p = write_imu_csv(tmp_path / "m.csv", np.arange(10) * 0.01, mag=d["mag"])
    with pytest.raises(ImuCsvError, match="no gyr / acc columns.*found: mag"):
        read_imu_csv(p)
    log = read_imu_csv(p, require=())
    with pytest.raises(InputShapeError, match="no acc2 columns.*it has: mag"):
        log.get("acc2")
    with pytest.raises(ValueError, match="unknown sensor"):
        read_imu_csv(p, require=("gyro",))


@pytest.mark.parametrize(
    ("header", "match"),
    [
        ("t_s,gyr_x_rad_s,gyr_y_rad_s,acc_x_g,acc_y_g,acc_z_g", "lacks gyr_z"),
        ("t_s,gyr_x_rad_s,gyr_y_rad_s,gyr_z_deg_s,acc_x_g,acc_y_g,acc_z_g", "different units"),
        ("t_s,gyr_x_rps,gyr_y_rps,gyr_z_rps,acc_x_g,acc_y_g,acc_z_g", "unknown unit 'rps'"),
        ("t_min,gyr_x_rad_s,gyr_y_rad_s,gyr_z_rad_s,acc_x_g,acc_y_g,acc_z_g", "unknown unit"),
        ("t_s,t_ms,gyr_x_rad_s,gyr_y_rad_s,gyr_z_rad_s,acc_x_g,acc_y_g,acc_z_g", "more than one"),
        ("t_s,t_s,gyr_x_rad_s,gyr_y_rad_s,gyr_z_rad_s,acc_x_g,acc_y_g,acc_z_g", "twice"),
    ],
)
def test_header_errors_name_the_problem(tmp_path: Path, header: str, match: str) -> None:
    p = tmp_path / "h.csv"
    n = len(header.split(","))
    p.write_text(f"# comment\n{header}\n" + ",".join(["0"] * n) + "\n")
    with pytest.raises(ImuCsvError, match=f"line 2: .*{match}"):
        read_imu_csv(p)


def test_empty_and_missing_files(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError, match="not found"):
        read_imu_csv(tmp_path / "nope.csv")
    (tmp_path / "e.csv").write_text("# only a comment\n\n")
    with pytest.raises(ImuCsvError, match="no header"):
        read_imu_csv(tmp_path / "e.csv")
    (tmp_path / "h.csv").write_text("gyr_x_rad_s,gyr_y_rad_s,gyr_z_rad_s,acc_x_g,acc_y_g,acc_z_g\n")
    with pytest.raises(ImuCsvError, match="no data rows"):
        read_imu_csv(tmp_path / "h.csv", rate_hz=10)
    (tmp_path / "b.csv").write_bytes(b"\xff\xfe\x00bad")
    with pytest.raises(ImuCsvError, match="not a UTF-8"):
        read_imu_csv(tmp_path / "b.csv")


def _good(tmp_path: Path, rng: np.random.Generator, n: int = 30) -> Path:
    d = _data(rng, n)
    return write_imu_csv(tmp_path / "g.csv", np.arange(n) * 0.01, gyr=d["gyr"], acc=d["acc"])


@pytest.mark.parametrize(
    ("bad", "match"),
    [("0.2,1,2,3,4,5", "6 fields, the header has 7"), ("0.2,1,2,x,4,5,6", "field 4 \\('x'\\)")],
)
def test_corrupt_row_names_its_line(
    tmp_path: Path, rng: np.random.Generator, bad: str, match: str
) -> None:
    p = _good(tmp_path, rng)
    lines = p.read_text().splitlines()
    lines[11] = bad  # file line 12
    p.write_text("\n".join(lines) + "\n")
    with pytest.raises(ImuCsvError, match=f"g.csv line 12: {match}"):
        read_imu_csv(p)
    with pytest.warns(UserWarning) as rec:
        log = read_imu_csv(p, skip_bad_rows=True)
    msgs = [str(w.message) for w in rec]
    assert any("skipped 1 corrupt row(s) at line(s) 12" in m for m in msgs)
    assert any("1 timestamp gap(s)" in m and "line 13" in m for m in msgs)  # the missing row
    assert len(log) == 29 and log.source["skipped_lines"] == [12]
    assert 12 not in log.source["line_numbers"]


def test_nan_cells_kept_or_rejected(tmp_path: Path, rng: np.random.Generator) -> None:
    p = _good(tmp_path, rng)
    lines = p.read_text().splitlines()
    cells = lines[5].split(",")
    cells[4] = ""  # acc_x empty on file line 6
    cells[2] = "NaN"
    lines[5] = ",".join(cells)
    p.write_text("\n".join(lines) + "\n")
    log = read_imu_csv(p)
    assert np.isnan(log.acc[4, 0]) and np.isnan(log.gyr[4, 1])
    assert np.isfinite(log.acc[np.arange(30) != 4]).all()
    with pytest.raises(ImuCsvError, match="line 6: gyr has an empty or non-finite"):
        read_imu_csv(p, allow_nonfinite=False)


def test_time_must_increase(tmp_path: Path, rng: np.random.Generator) -> None:
    d = _data(rng, 6)
    t = np.array([0.0, 0.01, 0.02, 0.02, 0.04, 0.05])
    p = write_imu_csv(tmp_path / "t.csv", t, gyr=d["gyr"], acc=d["acc"])
    with pytest.raises(ImuCsvError, match="line 5: time does not increase"):
        read_imu_csv(p)
    lines = p.read_text().splitlines()
    lines[2] = "," + lines[2].split(",", 1)[1]
    p.write_text("\n".join(lines) + "\n")
    with pytest.raises(ImuCsvError, match="line 3: missing or non-finite timestamp"):
        read_imu_csv(p)


def test_jitter_keeps_the_median_rate_and_gaps_are_reported(
    tmp_path: Path, rng: np.random.Generator
) -> None:
    n = 400
    dt = 0.005
    t = np.arange(n) * dt + rng.uniform(-0.1, 0.1, n) * dt  # ±10 % jitter: no warning
    t[200:] += 0.1  # one 20-period gap before sample 200
    d = _data(rng, n)
    p = write_imu_csv(tmp_path / "j.csv", t, gyr=d["gyr"], acc=d["acc"])
    with pytest.warns(TimestampGapWarning, match=r"1 timestamp gap.*line 202 \(t = ") as rec:
        log = read_imu_csv(p)
    assert not any("jitters" in str(w.message) for w in rec)
    assert log.source["gaps"] == [200]
    assert log.rate_hz == pytest.approx(1 / dt, rel=0.02)
    assert 0.01 < log.source["jitter"] < 0.1
    np.testing.assert_allclose(log.t, t, rtol=1e-9)  # timestamps kept as logged
    t2 = np.cumsum(rng.uniform(0.5, 1.5, n)) * dt  # strong jitter
    p2 = write_imu_csv(tmp_path / "j2.csv", t2, gyr=d["gyr"], acc=d["acc"])
    with pytest.warns(TimestampGapWarning) as rec:
        read_imu_csv(p2)
    assert any("jitters by" in str(w.message) for w in rec)


def test_gyro_in_degrees_labelled_rad_warns(tmp_path: Path, rng: np.random.Generator) -> None:
    d = _data(rng, 20)
    g = np.degrees(d["gyr"]) * 100  # hundreds of °/s written as rad/s
    p = write_imu_csv(tmp_path / "d.csv", np.arange(20) * 0.01, gyr=g, acc=d["acc"])
    with pytest.warns(UnitsWarning, match="labelled rad/s"):
        read_imu_csv(p)
    p = write_imu_csv(
        tmp_path / "ok.csv", np.arange(20) * 0.01, gyr=g, acc=d["acc"], units={"gyr": "deg_s"}
    )
    with warnings.catch_warnings():
        warnings.simplefilter("error", UnitsWarning)
        read_imu_csv(p)


def test_other_delimiter(tmp_path: Path) -> None:
    p = tmp_path / "s.csv"
    p.write_text("t_s;gyr_x_rad_s;gyr_y_rad_s;gyr_z_rad_s;acc_x_g;acc_y_g;acc_z_g\n0;1;2;3;0;0;1\n")
    log = read_imu_csv(p, delimiter=";", rate_hz=10)
    np.testing.assert_allclose(log.gyr, [[1, 2, 3]])


def test_writer_checks_its_input(tmp_path: Path, rng: np.random.Generator) -> None:
    d = _data(rng, 10)
    with pytest.raises(InputShapeError, match=r"acc must have shape \(10, 3\)"):
        write_imu_csv(tmp_path / "w.csv", np.arange(10), gyr=d["gyr"], acc=d["acc"][:5])
    with pytest.raises(ValueError, match="unknown sensor 'gyro'"):
        write_imu_csv(tmp_path / "w.csv", np.arange(10), gyro=d["gyr"])
    with pytest.raises(ValueError, match="unknown sensor 'magn'"):  # even when None
        write_imu_csv(tmp_path / "w.csv", np.arange(10), gyr=d["gyr"], magn=None)
    with pytest.raises(ValueError, match="unknown gyr unit"):
        write_imu_csv(tmp_path / "w.csv", None, gyr=d["gyr"], units={"gyr": "rpm"})
    with pytest.raises(ValueError, match="at least one sensor"):
        write_imu_csv(tmp_path / "w.csv", np.arange(10))
    assert not (tmp_path / "w.csv").exists()


def test_writer_keeps_the_mode_and_leaves_no_temporary_file(tmp_path: Path) -> None:
    import os
    import stat

    p = tmp_path / "log.csv"
    p.write_text("old\n")
    os.chmod(p, 0o640)
    write_imu_csv(p, [0.0, 0.01], gyr=np.zeros((2, 3)), acc=np.zeros((2, 3)))
    assert stat.S_IMODE(p.stat().st_mode) == 0o640
    assert sorted(x.name for x in tmp_path.iterdir()) == ["log.csv"]
