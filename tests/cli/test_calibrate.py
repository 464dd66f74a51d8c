"""``poise calibrate gyro|accel|mag|align`` and ``poise noise`` end to end through click."""

from __future__ import annotations

import json
import os
import re
import stat
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from poise.calibrate import ImuCalibration
from poise.cli import main
from poise.io.imu_csv import write_imu_csv
from poise.rotation import quat_conjugate, quat_multiply, quaternion_from_euler
from poise.sensors import (
    RigidBodyMotion,
    concatenate_motions,
    consumer_mems_imu,
    simulate_imu,
    six_face_rotation,
    smooth_turn,
    sphere_tumble,
    static_poses,
    thesis_accel_table,
    thesis_prototype_imu,
)

FS = 100.0
UNITS = {"t": "s", "gyr": "deg_s", "acc": "g", "mag": "uT"}


def run(*args: str) -> tuple[int, str]:
    res = CliRunner().invoke(main, list(args))
    return res.exit_code, res.output


def _log(path: Path, r, **extra) -> Path:
    return write_imu_csv(path, r.t, units=UNITS, gyr=r.gyr, acc=r.acc, mag=r.mag, **extra)


def _rest_turns_rest(turns: list[tuple[list[float], float]], imu) -> RigidBodyMotion:
    q = np.array([1.0, 0, 0, 0])
    parts = [RigidBodyMotion.static(q, 20.0, FS)]
    for axis, ang in turns:
        t = smooth_turn(q, axis, ang, 3.0, FS)
        q = t.q[-1]
        parts += [t, RigidBodyMotion.static(q, 5.0, FS)]
    return concatenate_motions(parts, FS)


def test_help() -> None:
    for cmd in (["calibrate"], ["calibrate", "gyro"], ["calibrate", "accel"], ["noise"]):
        code, out = run(*cmd, "--help")
        assert code == 0 and "Usage:" in out


def test_gyro_reproduces_the_thesis_90_degree_turn(tmp_path: Path) -> None:
    m = _rest_turns_rest([([0, 1, 0], np.pi / 2)], None)
    r = simulate_imu(m, thesis_prototype_imu(1), seed=5)
    log = _log(tmp_path / "gyro.csv", r)
    out_json = tmp_path / "out" / "calib.json"
    code, out = run("calibrate", "gyro", str(log), "-o", str(out_json), "--angle-deg", "90")
    assert code == 0, out
    assert "bias (°/s)" in out
    integrated = float(re.search(r"integrated ([-\d.]+)°", out).group(1))
    # the thesis's 90° turn read as 91.5°; integrating the gyro noise (0.34 °/s per sample)
    # over the ≈ 3.5 s between the rests gives σ ≈ 0.065°: a 4σ tolerance
    assert abs(integrated - 91.5) < 0.25
    d = json.loads(out_json.read_text())
    gyr = d["sensors"]["gyr"]
    assert gyr["unit"] == "rad/s"
    assert abs(np.rad2deg(gyr["bias"][1]) - (-1.764)) < 0.03  # 4σ of the mean of ≈ 2450
    assert abs(1 / gyr["matrix"][1][1] - 91.5 / 90) < 0.003
    assert abs(np.rad2deg(np.sqrt(gyr["quality"]["variance_rad2_s2"][1])) ** 2 / 0.1166 - 1) < 0.1
    for name in ("calib-gyro-noise.png", "calib-gyro-angle.png"):
        p = out_json.parent / name
        assert p.exists() and p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_gyro_scale_from_several_turns(tmp_path: Path) -> None:
    imu = consumer_mems_imu()
    imu = replace(imu, gyr=replace(imu.gyr, misalignment=np.eye(3)))
    turns = [([1, 0, 0], np.pi / 2), ([0, 1, 0], -np.pi / 2), ([0, 0, 1], np.pi)]
    r = simulate_imu(_rest_turns_rest(turns, imu), imu, seed=6)
    log = _log(tmp_path / "turns.csv", r)
    out_json = tmp_path / "c.json"
    args = ["calibrate", "gyro", str(log), "-o", str(out_json), "--no-figures"]
    code, out = run(*args, "--angle-deg", "90", "--angle-deg", "-90", "--angle-deg", "180")
    assert code == 0, out
    cal = ImuCalibration.load(out_json)
    np.testing.assert_allclose(1 / np.diag(cal.gyr.matrix), imu.gyr.scale, atol=0.002)
    np.testing.assert_allclose(cal.gyr.bias, imu.gyr.bias, atol=np.deg2rad(0.02))
    code, out = run(*args, "--angle-deg", "90", "--angle-deg", "-90")
    assert code != 0 and "one --angle-deg per turn" in out


def test_accel_minmax_table_from_a_slow_tumble(tmp_path: Path) -> None:
    r = simulate_imu(six_face_rotation(FS, np.deg2rad(5.0)), thesis_prototype_imu(2), seed=7)
    log = _log(tmp_path / "tumble.csv", r)
    out_json = tmp_path / "calib.json"
    code, out = run("calibrate", "accel", str(log), "-o", str(out_json))
    assert code == 0, out
    assert "Zero state error (m/s^2)" in out and "X axis" in out
    # a tumble about two axes does not determine an ellipsoid: said, and min/max is kept
    assert "note: ellipsoid: samples cover too little of the sphere" in out
    acc = json.loads(out_json.read_text())["sensors"]["acc"]
    assert acc["method"] == "min/max (six-position)"
    scale, bias = thesis_accel_table(2)
    np.testing.assert_allclose(acc["bias"], bias, atol=0.01)
    np.testing.assert_allclose(1 / np.diag(acc["matrix"]), scale, atol=0.001)
    assert (tmp_path / "calib-accel-minmax.png").exists()
    assert (tmp_path / "calib-accel-sphere.png").exists()
    code, out = run("calibrate", "accel", str(log), "-o", str(out_json), "--method", "ellipsoid")
    assert code == 1 and "cover too little of the sphere" in out


def test_accel_ellipsoid_from_static_poses_updates_the_file(tmp_path: Path) -> None:
    imu = consumer_mems_imu()
    q = np.random.default_rng(3).normal(size=(16, 4))
    m, _ = static_poses(q / np.linalg.norm(q, axis=1, keepdims=True), 2.0, 1.0, FS)
    r = simulate_imu(m, imu, seed=8)
    log = _log(tmp_path / "poses.csv", r)
    out_json = tmp_path / "calib.json"
    ImuCalibration(metadata={"device": "unit 7"}).save(out_json)
    code, out = run("calibrate", "accel", str(log), "-o", str(out_json), "--no-figures")
    assert code == 0, out
    assert "Using the means of 16 static poses" in out and "misalignment (°)" in out
    cal = ImuCalibration.load(out_json)
    assert cal.acc.method == "ellipsoid" and cal.metadata["device"] == "unit 7"
    np.testing.assert_allclose(cal.acc.bias, imu.acc.bias, atol=0.01)
    np.testing.assert_allclose(np.linalg.inv(cal.acc.matrix), imu.acc.matrix, atol=0.002)
    assert str(log) in cal.metadata["sources"]


def test_mag_hard_and_soft_iron(tmp_path: Path) -> None:
    imu = consumer_mems_imu()
    r = simulate_imu(sphere_tumble(60.0, FS), imu, seed=9)
    log = _log(tmp_path / "mag.csv", r)
    out_json = tmp_path / "calib.json"
    code, out = run("calibrate", "mag", str(log), "-o", str(out_json), "--field-ut", "49")
    assert code == 0, out
    assert "hard iron (µT)" in out and "field strength     49.000 µT" in out
    mag = json.loads(out_json.read_text())["sensors"]["mag"]
    assert mag["unit"] == "uT"
    assert np.all(np.abs(np.array(mag["bias"]) - imu.mag.bias) < 0.005 * 49)
    assert (tmp_path / "calib-mag-sphere.png").exists()


def test_align_two_imus_from_gravity(tmp_path: Path) -> None:
    qa = quaternion_from_euler(np.deg2rad([3.0, 2.0, -1.0]), "ZYX")
    qb = quaternion_from_euler(np.deg2rad([90.0, 0.0, 180.0]), "ZYX")
    base = consumer_mems_imu(with_errors=False)
    poses = quaternion_from_euler(
        np.deg2rad([[0, 0, 0], [0, 45, 0], [0, 0, 60], [20, -40, 30]]), "ZYX"
    )
    m, _ = static_poses(poses, 3.0, 2.0, FS)
    ra = simulate_imu(m, replace(base, q_mount=qa), seed=10)
    rb = simulate_imu(m, replace(base, q_mount=qb), seed=11)
    log = _log(tmp_path / "two.csv", ra, gyr2=rb.gyr, acc2=rb.acc)
    out_json = tmp_path / "calib.json"
    code, out = run("calibrate", "align", str(log), "-o", str(out_json))
    assert code == 0, out
    assert "gravity in 4 static poses" in out
    q = np.array(json.loads(out_json.read_text())["alignment"]["q_ab"])
    d = quat_multiply(quat_conjugate(quat_multiply(quat_conjugate(qa), qb)), q)
    assert np.rad2deg(2 * np.arccos(min(1.0, abs(d[0])))) < 0.1
    assert (tmp_path / "calib-align.png").exists()
    # the turns between the poses are about several axes: the gyros align the frames too
    code, out = run("calibrate", "align", str(log), "-o", str(out_json), "--from", "motion")
    assert code == 0, out
    q = np.array(json.loads(out_json.read_text())["alignment"]["q_ab"])
    d = quat_multiply(quat_conjugate(quat_multiply(quat_conjugate(qa), qb)), q)
    assert np.rad2deg(2 * np.arccos(min(1.0, abs(d[0])))) < 0.1
    one = write_imu_csv(tmp_path / "one.csv", ra.t[:400], acc=ra.acc[:400], acc2=rb.acc[:400])
    code, out = run("calibrate", "align", str(one), "-o", str(out_json))
    assert code == 1 and "too few poses" in out


def test_noise_table_and_figures(tmp_path: Path) -> None:
    imu = consumer_mems_imu()
    r = simulate_imu(RigidBodyMotion.static([1.0, 0, 0, 0], 200.0, FS), imu, seed=12)
    log = _log(tmp_path / "rest.csv", r)
    code, out = run("noise", str(log), "--out", str(tmp_path / "figs"))
    assert code == 0, out
    assert "Allan deviation over" in out and "angle random walk" in out
    lines = out.splitlines()
    row = lines[next(i for i, s in enumerate(lines) if s.startswith("axis") and "N (" in s) + 1]
    arw = float(row.split()[1])  # °/s/√Hz
    assert abs(arw / 0.005 - 1) < 0.1
    for name in ("noise-gyr-histogram.png", "noise-gyr-allan.png"):
        assert (tmp_path / "figs" / name).exists()


@pytest.mark.parametrize(
    ("cmd", "message"),
    [
        (["calibrate", "mag"], "mag"),  # the log has no magnetometer
        (["calibrate", "gyro"], "no static segment found"),
        (["noise"], "no static segment found"),
    ],
)
def test_bad_input_gets_a_clear_error(tmp_path: Path, cmd: list[str], message: str) -> None:
    r = simulate_imu(six_face_rotation(FS), consumer_mems_imu(), seed=13)
    log = write_imu_csv(tmp_path / "moving.csv", r.t, gyr=r.gyr, acc=r.acc)
    code, out = run(*cmd, str(log), *(["-o", str(tmp_path / "c.json")] if len(cmd) > 1 else []))
    assert code == 1 and message in out and "Traceback" not in out
    assert not (tmp_path / "c.json").exists()


def test_unreadable_logs(tmp_path: Path) -> None:
    code, out = run("calibrate", "gyro", str(tmp_path / "missing.csv"))
    assert code == 2 and "does not exist" in out
    bad = tmp_path / "nan.csv"
    bad.write_text("t_s,gyr_x_rad_s,gyr_y_rad_s,gyr_z_rad_s\n0,0,0,0\n0.01,nan,0,0\n")
    code, out = run("calibrate", "gyro", str(bad), "-o", str(tmp_path / "c.json"))
    assert code == 1 and "line 3" in out


# --- issue 9: outputs that are inputs, unwritable outputs, corrupt files, numeric options ---


@pytest.fixture
def rest_log(tmp_path: Path) -> Path:
    r = simulate_imu(RigidBodyMotion.static([1.0, 0, 0, 0], 30.0, FS), consumer_mems_imu(), seed=4)
    return _log(tmp_path / "rest.csv", r)


def _invoke(*args: object) -> object:
    return CliRunner().invoke(main, [str(a) for a in args])


def test_output_may_not_be_the_input(rest_log: Path, tmp_path: Path) -> None:
    before = rest_log.read_bytes()
    (tmp_path / "link.csv").symlink_to(rest_log)
    for out in (rest_log, tmp_path / "link.csv"):
        r = _invoke("calibrate", "gyro", rest_log, "-o", out)
        assert r.exit_code == 2 and "refusing to overwrite an input" in r.output
    assert rest_log.read_bytes() == before


def test_unwritable_outputs_are_one_line_errors(rest_log: Path, tmp_path: Path) -> None:
    """-o, --figures and noise --out under a file used to end in tracebacks."""
    blocker = tmp_path / "file"
    blocker.write_text("")
    cases = [
        ["calibrate", "gyro", rest_log, "-o", blocker / "c.json"],
        ["calibrate", "gyro", rest_log, "-o", tmp_path / "c.json", "--figures", blocker / "f"],
        ["noise", rest_log, "--all-samples", "--out", blocker / "figs"],
    ]
    for args in cases:
        r = _invoke(*args)
        assert r.exit_code == 1, (args, r.output)
        assert r.output.startswith("error: cannot write") and "not a directory" in r.output
        assert (
            "Traceback" not in r.output
            and r.exception is None
            or isinstance(r.exception, SystemExit)
        )
    assert not (tmp_path / "c.json").exists()  # checked before anything is written
    r = _invoke("noise", rest_log, "--all-samples", "--out", blocker)  # a file as directory
    assert r.exit_code == 2 and "is a file" in r.output


def test_debug_shows_the_traceback(rest_log: Path, tmp_path: Path) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("")
    r = _invoke("calibrate", "gyro", rest_log, "-o", tmp_path / "c.json", "--no-figures")
    assert r.exit_code == 0
    (tmp_path / "c.json").write_text("{not json")
    r = _invoke("calibrate", "gyro", rest_log, "-o", tmp_path / "c.json", "--debug")
    assert r.exit_code == 1 and r.exception is not None
    assert "not valid JSON" in str(r.exception)  # raised, not turned into one line


def test_a_corrupt_calibration_file_is_named_and_kept(rest_log: Path, tmp_path: Path) -> None:
    """A corrupt calib.json used to say "Expecting value: line 1 column 1 (char 0)"."""
    cal = tmp_path / "calib.json"
    for text, want in [
        ("", "not valid JSON"),
        ("{oops", "not valid JSON"),
        ("[1, 2]", "not a poise calibration file"),
        ('{"format": "poise-calibration", "version": 1, "sensors": {"gyr": {"unit": "rad/s"}}}',
         "missing entry 'bias'"),
    ]:  # fmt: skip
        cal.write_text(text)
        r = _invoke("calibrate", "gyro", rest_log, "-o", cal, "--no-figures")
        assert r.exit_code == 1 and r.output.startswith(f"error: {cal}: "), r.output
        assert want in r.output and cal.read_text() == text  # not overwritten
        r = _invoke(
            "fuse", rest_log, "--filter", "mahony", "--calib", cal, "-o", tmp_path / "o.csv"
        )
        assert r.exit_code == 1 and f"{cal}: " in r.output and want in r.output


def test_calibration_file_keeps_its_mode(rest_log: Path, tmp_path: Path) -> None:
    cal = tmp_path / "calib.json"
    ImuCalibration().save(cal)
    os.chmod(cal, 0o640)
    r = _invoke("calibrate", "gyro", rest_log, "-o", cal, "--no-figures")
    assert r.exit_code == 0, r.output
    assert stat.S_IMODE(cal.stat().st_mode) == 0o640 and ImuCalibration.load(cal).gyr is not None
    assert sorted(p.name for p in tmp_path.iterdir()) == ["calib.json", "rest.csv"]


@pytest.mark.parametrize(
    ("args", "option"),
    [
        (["--window-s", "nan"], "--window-s"),
        (["--window-s", "0"], "--window-s"),
        (["--window-s", "-1"], "--window-s"),
        (["--gyr-std", "inf"], "--gyr-std"),
        (["--acc-std", "0"], "--acc-std"),
        (["--min-static-s", "-1"], "--min-static-s"),
        (["--bins", "0"], "--bins"),
        (["--bins", "2.5"], "--bins"),
    ],
)
def test_noise_options_are_checked(rest_log: Path, args: list[str], option: str) -> None:
    """``--window-s nan`` said "cannot convert float NaN to integer", ``0`` was accepted."""
    r = _invoke("noise", rest_log, "--no-figures", *args)
    assert r.exit_code == 2 and f"Invalid value for '{option}'" in r.output, r.output
    assert "Traceback" not in r.output


@pytest.mark.parametrize(
    ("cmd", "args", "option"),
    [
        ("gyro", ["--angle-deg", "nan"], "--angle-deg"),
        ("gyro", ["--angle-deg", "0"], "--angle-deg"),
        ("accel", ["--g", "-9.8"], "--g"),
        ("accel", ["--smooth", "0"], "--smooth"),
        ("mag", ["--field-ut", "nan"], "--field-ut"),
        ("align", ["--window-s", "inf"], "--window-s"),
    ],
)
def test_calibrate_options_are_checked(
    rest_log: Path, tmp_path: Path, cmd: str, args: list[str], option: str
) -> None:
    r = _invoke("calibrate", cmd, rest_log, "-o", tmp_path / "c.json", *args)
    assert r.exit_code == 2 and f"Invalid value for '{option}'" in r.output, r.output


def test_noise_json_and_quiet(rest_log: Path, tmp_path: Path) -> None:
    js = tmp_path / "n.json"
    r = _invoke("noise", rest_log, "--all-samples", "--out", tmp_path / "figs", "--json", js, "-q")
    assert r.exit_code == 0, r.output
    assert r.stderr == "" and "Allan deviation over" in r.stdout
    d = json.loads(js.read_text())
    assert d["sensor"] == "gyr" and d["unit"] == "rad/s" and set(d["axes"]) == {"x", "y", "z"}
    assert d["allan"]["coefficients"]["x"]["random_walk"] > 0
    r = _invoke("noise", rest_log, "--all-samples", "--no-figures", "--json")
    assert r.exit_code == 0 and json.loads(r.stdout)["samples"] == d["samples"]
    for name in ("noise-gyr-histogram.png", "noise-gyr-allan.png"):
        data = (tmp_path / "figs" / name).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000


def test_gyro_from_another_tools_file_through_columns(tmp_path: Path) -> None:
    """Issue 9: calibrate takes every input read_imu takes, e.g. a mapped semicolon file."""
    m = _rest_turns_rest([([0, 1, 0], np.pi / 2)], None)
    r = simulate_imu(m, thesis_prototype_imu(1), seed=5)
    lines = ["time_ms;wx;wy;wz;ax;ay;az"]
    for k in range(len(r.t)):
        vals = [r.t[k] * 1e3, *np.degrees(r.gyr[k]), *(r.acc[k] / 9.80665)]
        lines.append(";".join(f"{v:.9g}" for v in vals))
    src = tmp_path / "other.txt"
    src.write_text("\n".join(lines) + "\n")
    ref = _log(tmp_path / "gyro.csv", r)
    out_a, out_b = tmp_path / "a.json", tmp_path / "b.json"
    code, out = run("calibrate", "gyro", str(ref), "-o", str(out_a), "--angle-deg", "90",
                    "--no-figures")  # fmt: skip
    assert code == 0, out
    cmap = "t=time_ms[ms],gyr=wx+wy+wz[deg/s],acc=4:7[g]"
    code, out = run("calibrate", "gyro", str(src), "-o", str(out_b), "--angle-deg", "90",
                    "--no-figures", "--columns", cmap, "--delimiter", ";")  # fmt: skip
    assert code == 0, out
    a = json.loads(out_a.read_text())["sensors"]["gyr"]
    b = json.loads(out_b.read_text())["sensors"]["gyr"]
    np.testing.assert_allclose(b["bias"], a["bias"], rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(b["matrix"], a["matrix"], rtol=1e-6)
