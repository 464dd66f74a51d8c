"""``poise fuse``: every filter on a known motion, frames, inputs, bad input, progress."""

from __future__ import annotations

import json
import os
import stat
import struct
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

import poise.cli.fuse as fuse_mod
from poise.cli import main
from poise.fusion.base import FLAG_NAMES, sample_periods
from poise.fusion.metrics import broad_rmse
from poise.fusion.registry import available_filters, get_filter
from poise.io.broad import load_broad_trial
from poise.io.imu_csv import write_imu_csv
from poise.io.orientation_csv import read_orientation_csv
from poise.rotation.frames import Frame, convert_orientation
from poise.sensors.motion import MotionSpec, synthetic_motion
from tests.fusion._imu_data import jittered_imu
from tests.fusion.synthetic_broad import write_synthetic_trial

SETTLE_S = 3.0  # initial convergence excluded from the accuracy check


@pytest.fixture(scope="module")
def motion():  # noqa: ANN201
    return synthetic_motion(MotionSpec(duration=20.0, rate_hz=100.0, declination=0.0), seed=7)


@pytest.fixture
def log_csv(tmp_path: Path, motion) -> Path:  # noqa: ANN001
    rng = np.random.default_rng(11)
    n = len(motion.t)
    return write_imu_csv(
        tmp_path / "log.csv",
        motion.t,
        gyr=motion.gyr + rng.normal(0, 0.004, (n, 3)),
        acc=motion.acc + rng.normal(0, 0.05, (n, 3)),
        mag=motion.mag + rng.normal(0, 0.4, (n, 3)),
        units={"gyr": "deg_s", "acc": "g", "t": "ms"},
    )


def _run(*args: str) -> object:
    return CliRunner().invoke(main, ["fuse", *map(str, args)], catch_exceptions=False)


@pytest.mark.parametrize("name", available_filters())
def test_every_filter_tracks_a_known_motion(
    name: str, log_csv: Path, tmp_path: Path, motion
) -> None:  # noqa: ANN001
    out = tmp_path / "o.csv"
    r = _run(log_csv, "--filter", name, "-o", out)
    assert r.exit_code == 0, r.output
    assert f"wrote {out} ({len(motion.t)} rows, frame ENU)" in r.stderr  # a note, not a result
    tab = read_orientation_csv(out)
    np.testing.assert_allclose(tab.t, motion.t, atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(tab.quat, axis=1), 1.0, atol=1e-8)
    err = broad_rmse(tab.quat, motion.q, motion.t >= SETTLE_S)
    assert err.total_rmse_deg < 5.0, err  # a broken filter or frame is tens of degrees off


def test_frames_are_conversions_of_enu(log_csv: Path, tmp_path: Path) -> None:
    enu = tmp_path / "enu.csv"
    assert _run(log_csv, "--filter", "mahony", "-o", enu).exit_code == 0
    q_enu = read_orientation_csv(enu).quat
    for fr in ("ned", "NWU"):
        out = tmp_path / f"{fr}.csv"
        r = _run(log_csv, "--filter", "mahony", "--frame", fr, "-o", out)
        assert r.exit_code == 0 and f"frame {fr.upper()}" in r.stderr
        q = read_orientation_csv(out).quat
        want = convert_orientation(q_enu, Frame.ENU, Frame(fr.lower()))
        # same rotation (q and -q are the same orientation), to the CSV's 9 decimals
        np.testing.assert_allclose(np.abs(np.sum(q * want, axis=1)), 1.0, atol=1e-8)


def test_params_change_the_result_and_no_mag(log_csv: Path, tmp_path: Path) -> None:
    a, b, c = tmp_path / "a.csv", tmp_path / "b.csv", tmp_path / "c.csv"
    assert _run(log_csv, "--filter", "mahony", "-o", a).exit_code == 0
    assert _run(log_csv, "--filter", "mahony", "-p", "kp=3", "-o", b).exit_code == 0
    r = _run(log_csv, "--filter", "mahony", "--no-mag", "-o", c)
    assert r.exit_code == 0 and "(6-D)" in r.stderr
    qa, qb, qc = (read_orientation_csv(p).quat for p in (a, b, c))
    assert not np.allclose(qa, qb) and not np.allclose(qa, qc)


def test_broad_trial_input(tmp_path: Path) -> None:
    trial = write_synthetic_trial(tmp_path / "01_x.hdf5", seed=3, duration=6.0)
    out = tmp_path / "o.csv"
    r = _run(trial, "--filter", "madgwick", "-o", out)
    assert r.exit_code == 0, r.output
    tab = read_orientation_csv(out)
    tr = load_broad_trial(trial)
    assert len(tab) == len(tr)
    np.testing.assert_allclose(tab.t, np.arange(len(tr)) / tr.rate_hz, atol=1e-9)
    assert broad_rmse(tab.quat, tr.quat_ref, tr.movement).total_rmse_deg < 5.0


def test_log_without_time_or_mag(tmp_path: Path, motion) -> None:  # noqa: ANN001
    p = write_imu_csv(tmp_path / "nt.csv", None, gyr=motion.gyr, acc=motion.acc)
    r = _run(p, "--filter", "mahony", "-o", tmp_path / "o.csv")
    assert r.exit_code == 1 and "no time column" in r.output and "--rate" in r.output
    r = _run(p, "--filter", "mahony", "--rate", "100", "-o", tmp_path / "o.csv")
    assert r.exit_code == 0 and "6-D fusion" in r.stderr
    tab = read_orientation_csv(tmp_path / "o.csv")
    np.testing.assert_allclose(tab.t, motion.t, atol=1e-9)
    # without a magnetometer only the tilt is observable
    err = broad_rmse(tab.quat, motion.q, motion.t >= SETTLE_S)
    assert err.inclination_rmse_deg < 3.0


def test_nan_samples_keep_their_rows_and_are_flagged(tmp_path: Path, motion) -> None:  # noqa: ANN001
    acc = motion.acc.copy()
    acc[500:520] = np.nan
    mag = motion.mag.copy()
    mag[1::2] = np.nan  # magnetometer at half the rate
    p = write_imu_csv(tmp_path / "nan.csv", motion.t, gyr=motion.gyr, acc=acc, mag=mag)
    out = tmp_path / "o.csv"
    r = _run(p, "--filter", "mekf", "-o", out)
    assert r.exit_code == 0, r.output
    assert "invalid_acc 20" in r.stderr and f"invalid_mag {len(mag) // 2}" in r.stderr
    tab = read_orientation_csv(out)
    assert len(tab) == len(motion.t) and np.isfinite(tab.quat).all()
    assert broad_rmse(tab.quat, motion.q, motion.t >= SETTLE_S).total_rmse_deg < 5.0


def test_gaps_and_unit_slips_are_reported(tmp_path: Path, motion) -> None:  # noqa: ANN001
    t = motion.t.copy()
    t[1000:] += 0.5
    p = write_imu_csv(
        tmp_path / "g.csv", t, gyr=np.degrees(motion.gyr) * 50, acc=motion.acc, mag=motion.mag
    )  # °/s (and large) written as rad/s
    r = _run(p, "--filter", "mahony", "-o", tmp_path / "o.csv")
    assert r.exit_code == 0
    assert "warning: g.csv: 1 timestamp gap(s)" in r.stderr and "line 1002" in r.stderr
    assert "integrated over its own period" in r.stderr
    assert "1 period(s) longer than 50 ms (5× the median 10 ms)" in r.stderr
    flagged = next(ln for ln in r.stderr.splitlines() if ln.startswith("flagged samples:"))
    assert flagged.endswith("gap 1") and "per-sample periods" in r.stderr
    assert any(  # the unit slip is reported (its wording belongs to poise.fusion)
        ln.startswith("warning:") and "gyr" in ln and "rad/s" in ln for ln in r.stderr.splitlines()
    )
    np.testing.assert_allclose(read_orientation_csv(tmp_path / "o.csv").t, t, atol=1e-9)
    r = _run(p, "--filter", "mahony", "--rate", "100", "-o", tmp_path / "o.csv")
    assert r.exit_code == 0 and "fixed period 10 ms" in r.stderr and "gap 1" not in r.stderr


def test_max_gap_and_gyro_hold_options(tmp_path: Path, motion) -> None:  # noqa: ANN001
    t = motion.t.copy()
    t[1000:] += 0.5
    gyr = motion.gyr.copy()
    gyr[1500:1505] = np.nan
    p = write_imu_csv(tmp_path / "g.csv", t, gyr=gyr, acc=motion.acc, mag=motion.mag)
    out = {}
    for name, extra in {
        "default": [],
        "long": ["--max-gap", "1.0"],
        "nohold": ["--gyr-hold-max", "0"],
    }.items():
        r = _run(p, "--filter", "mekf", *extra, "-o", tmp_path / f"{name}.csv")
        assert r.exit_code == 0, r.output
        out[name] = read_orientation_csv(tmp_path / f"{name}.csv").quat
    r = _run(p, "--filter", "mekf", "--max-gap", "1.0", "-o", tmp_path / "x.csv")
    assert "0 period(s) longer than 1000 ms" in r.stderr and "gap 1" not in r.stderr
    # A gap integrated in full, and dropouts held instead of predicted, change the output there.
    assert not np.allclose(out["default"][1000:1100], out["long"][1000:1100])
    np.testing.assert_array_equal(out["default"][:1500], out["nohold"][:1500])
    assert not np.allclose(out["default"][1500:1510], out["nohold"][1500:1510])
    for opt in ("--max-gap", "--gyr-hold-max"):
        r = _run(p, "--filter", "mekf", opt, "-1", "-o", tmp_path / "x.csv")
        assert r.exit_code == 2 and "must be a finite time in s >= 0" in r.output


@pytest.mark.parametrize("name", ["mahony", "mekf"])
def test_jittered_timestamps_are_integrated_per_sample(tmp_path: Path, name: str) -> None:
    """Periods uniform in [0.5, 1.5] × 10 ms: fuse integrates each sample over its own period
    (as ``run(..., dt=sample_periods(t))``); ``--rate`` (a fixed period) is markedly worse."""
    t, truth, gyr, acc, mag, d, _ = jittered_imu(seed=7, duration=20.0)
    p = write_imu_csv(tmp_path / "j.csv", t, gyr=gyr, acc=acc, mag=mag)
    out, fixed = tmp_path / "o.csv", tmp_path / "f.csv"
    r = _run(p, "--filter", name, "-o", out)
    assert r.exit_code == 0, r.output
    assert "jitters by" in r.stderr and "integrates each sample over its own period" in r.stderr
    assert "0 period(s) longer than 50 ms" in r.stderr  # jitter is no filter gap
    assert not [ln for ln in r.stderr.splitlines() if ln.startswith("flagged") and "gap" in ln]
    assert _run(p, "--filter", name, "--rate", "100", "-o", fixed).exit_code == 0
    q, qf = read_orientation_csv(out).quat, read_orientation_csv(fixed).quat
    want = get_filter(name)(None, 0.01).run(gyr, acc, mag, dt=sample_periods(t)).quat
    np.testing.assert_allclose(np.abs(np.sum(q * want, axis=1)), 1.0, atol=1e-8)
    ok = t >= 8.0  # the heading settles slowly (τ ≈ 9 s for some filters)
    e, e_fixed = broad_rmse(q, truth, ok).total_rmse_deg, broad_rmse(qf, truth, ok).total_rmse_deg
    assert e < 2.0 and e < 0.4 * e_fixed


def test_bad_input_gets_clear_errors(log_csv: Path, tmp_path: Path) -> None:
    out = tmp_path / "o.csv"
    r = _run(tmp_path / "none.csv", "--filter", "mahony", "-o", out)
    assert r.exit_code == 1 and "input not found" in r.output
    lines = log_csv.read_text().splitlines()
    lines[40] = lines[40].replace(",", ";", 1)
    bad = tmp_path / "bad.csv"
    bad.write_text("\n".join(lines) + "\n")
    r = _run(bad, "--filter", "mahony", "-o", out)
    assert r.exit_code == 1 and "bad.csv line 41:" in r.output
    r = _run(bad, "--filter", "mahony", "--skip-bad-rows", "-o", out)
    assert r.exit_code == 0 and "skipped 1 corrupt row(s) at line(s) 41" in r.stderr
    assert len(read_orientation_csv(out)) == len(lines) - 2
    r = _run(log_csv, "--filter", "kalman9000", "-o", out)
    assert r.exit_code == 2 and "unknown filter 'kalman9000'; available: " in r.output
    r = _run(log_csv, "--filter", "mahony", "-p", "kq=1", "-o", out)
    assert r.exit_code == 2 and "unknown parameter 'kq'" in r.output and "kp (float" in r.output
    r = _run(log_csv, "--filter", "mahony", "-p", "kp=fast", "-o", out)
    assert r.exit_code == 2 and "kp='fast': expected a number" in r.output
    r = _run(log_csv, "--filter", "mahony")
    assert r.exit_code == 2 and "-o/--output" in r.output
    r = _run(log_csv, "-o", out)
    assert r.exit_code == 2 and "--filter NAME is required" in r.output
    r = _run(log_csv, "--filter", "mahony", "--rate", "-5", "-o", out)
    assert r.exit_code == 2 and "'--rate': must be a finite rate in Hz > 0" in r.output
    r = _run(log_csv, "--filter", "mahony", "-o", tmp_path / "no" / "o.csv")
    assert r.exit_code == 1 and r.output.startswith("error: cannot write")
    assert f"directory {tmp_path / 'no'} does not exist" in r.output


def test_help_lists_filters_and_parameters() -> None:
    r = _run("--help")
    assert r.exit_code == 0 and "Filters:" in r.stdout
    for n in available_filters():
        assert n in r.stdout
    r = _run("--filter", "mekf", "--help")
    assert "Parameters of mekf (--param KEY=VALUE)" in r.stdout and "acc_noise (float" in r.stdout
    r = _run("x.csv", "--filter", "madgwick", "--list-params")
    assert r.exit_code == 0 and "beta (float, default 0.04)" in r.stdout


def test_progress_in_chunks_equals_one_run(
    log_csv: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    one, chunked = tmp_path / "one.csv", tmp_path / "chunked.csv"
    assert _run(log_csv, "--filter", "mekf", "-q", "-o", one).exit_code == 0
    monkeypatch.setattr(fuse_mod, "PROGRESS_MIN", 100)
    monkeypatch.setattr(fuse_mod, "CHUNK", 700)
    r = _run(log_csv, "--filter", "mekf", "-o", chunked)
    assert r.exit_code == 0
    assert "fuse: 700/2000 samples (35 %" in r.stderr and "fuse: 2000/2000" in r.stderr
    np.testing.assert_array_equal(
        read_orientation_csv(one).quat, read_orientation_csv(chunked).quat
    )
    # an offline filter (a smoother: outputs use later samples) is never chunked
    from poise.fusion.registry import get_filter

    monkeypatch.setattr(get_filter("mahony"), "offline", True, raising=False)
    r = _run(log_csv, "--filter", "mahony", "-o", chunked)
    assert r.exit_code == 0 and "one offline pass" in r.stderr and "fuse: 700/" not in r.stderr


def test_calibration_file_is_applied_before_fusion(tmp_path: Path, motion) -> None:  # noqa: ANN001
    from poise.calibrate import ImuCalibration, TriadCalibration

    gyr_bias = np.array([0.02, -0.03, 0.01])  # rad/s
    acc_bias, acc_gain = np.array([0.2, -0.1, 0.3]), np.diag([1.02, 0.98, 1.01])
    raw_gyr = motion.gyr + gyr_bias
    raw_acc = motion.acc @ acc_gain.T + acc_bias  # raw = gain · true + bias
    clean = write_imu_csv(tmp_path / "clean.csv", motion.t, gyr=motion.gyr, acc=motion.acc)
    raw = write_imu_csv(tmp_path / "raw.csv", motion.t, gyr=raw_gyr, acc=raw_acc)
    cal = ImuCalibration(
        gyr=TriadCalibration(bias=gyr_bias),
        acc=TriadCalibration(bias=acc_bias, matrix=np.linalg.inv(acc_gain)),
    )
    cal_path = cal.save(tmp_path / "calib.json")
    for name, extra in {"clean": [clean], "raw": [raw], "cal": [raw, "--calib", cal_path]}.items():
        r = _run(*extra, "--filter", "mekf", "-o", tmp_path / f"out-{name}.csv")
        assert r.exit_code == 0, r.output
    q = {k: read_orientation_csv(tmp_path / f"out-{k}.csv").quat for k in ("clean", "raw", "cal")}
    np.testing.assert_allclose(q["cal"], q["clean"], atol=1e-9)
    assert np.abs(q["raw"] - q["clean"]).max() > 1e-3
    assert "calibration calib.json: gyr, acc" in r.stderr
    r = _run(raw, "--filter", "mekf", "--calib", tmp_path / "nope.json", "-o", tmp_path / "x.csv")
    assert r.exit_code == 1 and "calibration file not found" in r.output
    (tmp_path / "bad.json").write_text('{"format": "other"}')
    r = _run(raw, "--filter", "mekf", "--calib", tmp_path / "bad.json", "-o", tmp_path / "x.csv")
    assert r.exit_code == 1 and "not a poise calibration file" in r.output


@pytest.mark.parametrize("name", ["mekf", "mekf-smooth"])
def test_covariance_columns(log_csv: Path, tmp_path: Path, name: str) -> None:
    from poise.fusion.uncertainty import attitude_covariance

    out = tmp_path / "cov.csv"
    r = _run(log_csv, "--filter", name, "-o", out, "--covariance", "--frame", "ned", "-q")
    assert r.exit_code == 0, r.output
    tab = read_orientation_csv(out)
    flag_cols = [f"flag_{k}" for k in FLAG_NAMES]
    assert list(tab.extra) == [
        *flag_cols, "bias_x_rad_s", "bias_y_rad_s", "bias_z_rad_s",
        "cov_xx", "cov_xy", "cov_xz", "cov_yy", "cov_yz", "cov_zz",
        "mag_offset_x", "mag_offset_y", "mag_offset_z",
    ]  # fmt: skip
    # the same numbers as the API's covariance in the output frame (to the %.6e printing)
    data = fuse_mod.load_fuse_input(log_csv)
    cls = get_filter(name)
    f = cls(cls.params_type(), data.dt, frame=Frame.NED, covariance=True)
    res = f.run(data.gyr, data.acc, data.mag, dt=data.periods)
    assert "att_cov" in res.extra  # the honest covariance, not the filter's own P
    c = attitude_covariance(res)
    np.testing.assert_allclose(tab.extra["cov_xx"], c[:, 0, 0], rtol=1e-5)
    np.testing.assert_allclose(tab.extra["cov_yz"], c[:, 1, 2], rtol=1e-5, atol=1e-30)
    assert np.all(tab.extra["cov_zz"] > 0)


def test_covariance_is_refused_for_a_filter_without_it(log_csv: Path, tmp_path: Path) -> None:
    r = _run(log_csv, "--filter", "mahony", "-o", tmp_path / "o.csv", "--covariance", "-q")
    assert r.exit_code == 2
    assert "reports no covariance" in r.output


def test_chunked_run_keeps_the_extras_only_when_asked(
    log_csv: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    data = fuse_mod.load_fuse_input(log_csv)
    cls = get_filter("mekf")
    kw = dict(frame=Frame.ENU, use_mag=True)
    q1, _, one = fuse_mod.run_filter(cls, cls.params_type(), data, show_progress=False,
                                     keep_extra=True, **kw)  # fmt: skip
    monkeypatch.setattr(fuse_mod, "CHUNK", 300)
    q2, _, chunked = fuse_mod.run_filter(cls, cls.params_type(), data, show_progress=True,
                                         keep_extra=True, **kw)  # fmt: skip
    np.testing.assert_array_equal(q1, q2)
    assert set(chunked) == set(one) and len(chunked["p_diag"]) == len(q1)
    np.testing.assert_array_equal(chunked["p_att_offdiag"], one["p_att_offdiag"])
    assert fuse_mod.run_filter(cls, cls.params_type(), data, show_progress=True, **kw)[2] == {}


# --- issue 9: outputs that are inputs, modes, messages, INPUT with --list-params, figures ----


def test_the_output_may_not_be_the_input(log_csv: Path, tmp_path: Path) -> None:
    """``poise fuse v.csv -o v.csv`` used to replace the IMU log with orientations."""
    before = log_csv.read_bytes()
    (tmp_path / "link.csv").symlink_to(log_csv)
    os.link(log_csv, tmp_path / "hard.csv")
    for out in (log_csv, tmp_path / "link.csv", tmp_path / "hard.csv"):
        r = _run(log_csv, "--filter", "mahony", "-o", out)
        assert r.exit_code == 2 and "refusing to overwrite an input" in r.output, r.output
        assert "'-o/--output'" in r.output
    assert log_csv.read_bytes() == before
    cal = tmp_path / "calib.json"
    from poise.calibrate import ImuCalibration

    ImuCalibration().save(cal)
    r = _run(log_csv, "--filter", "mahony", "--calib", cal, "-o", cal)
    assert r.exit_code == 2 and "(--calib)" in r.output
    r = _run(log_csv, "--filter", "mahony", "-o", tmp_path / "o.csv", "--plot", log_csv)
    assert r.exit_code == 2 and "'--plot'" in r.output
    r = _run(log_csv, "--filter", "mahony", "-o", tmp_path / "o.csv", "--json", tmp_path / "o.csv")
    assert r.exit_code == 2 and "also the output of --json" in r.output


def test_output_keeps_its_mode_and_follows_the_umask(log_csv: Path, tmp_path: Path) -> None:
    """The output used to be written with mode 0600, replacing a 0644 file."""
    out = tmp_path / "o.csv"
    out.write_text("old")
    os.chmod(out, 0o644)
    assert _run(log_csv, "--filter", "mahony", "-q", "-o", out).exit_code == 0
    assert stat.S_IMODE(out.stat().st_mode) == 0o644 and len(read_orientation_csv(out)) > 0
    old = os.umask(0o022)
    try:
        assert _run(log_csv, "--filter", "mahony", "-q", "-o", tmp_path / "new.csv").exit_code == 0
    finally:
        os.umask(old)
    assert stat.S_IMODE((tmp_path / "new.csv").stat().st_mode) == 0o644
    assert sorted(p.name for p in tmp_path.iterdir()) == ["log.csv", "new.csv", "o.csv"]


def test_input_directory_and_unwritable_output(log_csv: Path, tmp_path: Path) -> None:
    r = _run(tmp_path, "--filter", "mahony", "-o", tmp_path / "o.csv")
    assert r.exit_code == 1 and "is a directory" in r.output and "CSV IMU log" in r.output
    assert "input not found" not in r.output and "Traceback" not in r.output
    r = _run(log_csv, "--filter", "mahony", "-o", log_csv / "o.csv")  # under a file
    assert (
        r.exit_code == 1
        and r.output.startswith("error: cannot write")
        and "not a directory" in r.output
    )
    r = _run(log_csv, "--filter", "mahony", "-o", tmp_path)
    assert r.exit_code == 2  # click: a directory given as a file


def test_list_params_needs_no_input_and_help_is_not_cut() -> None:
    r = _run("--list-params", "--filter", "mekf")
    assert r.exit_code == 0 and "acc_noise (float" in r.stdout
    assert "…" not in r.stdout  # descriptions in full, wrapped
    r = _run("--filter", "mekf")
    assert r.exit_code == 2 and "Missing argument 'INPUT'" in r.output
    r = CliRunner().invoke(main, ["fuse", "--filter", "mekf", "--help"], terminal_width=80)
    section = r.stdout.split("Parameters of mekf (--param KEY=VALUE):")[1]
    assert r.exit_code == 0 and "acc_noise (float" in section and "…" not in section
    assert max(len(ln) for ln in r.stdout.splitlines()) <= 80
    # a description that used to stop at its first ';' is there in full
    text = " ".join(r.stdout.split())
    assert "(zero or free fall; " in text


def test_plot_and_json_summary(log_csv: Path, tmp_path: Path, motion) -> None:  # noqa: ANN001
    png, js = tmp_path / "o.png", tmp_path / "o.json"
    r = _run(log_csv, "--filter", "mekf", "-o", tmp_path / "o.csv", "--plot", png, "--json", js)
    assert r.exit_code == 0, r.output
    assert f"wrote {png}" in r.stderr and f"wrote {js}" in r.stderr and r.stdout == ""
    data = png.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 30_000
    w, h = struct.unpack(">II", data[16:24])
    assert w >= 1000 and h >= 700  # four panels: roll/pitch, yaw, flags, bias
    d = json.loads(js.read_text())
    assert d["filter"] == "mekf" and d["samples"] == len(motion.t) and d["dims"] == 9
    assert d["params"]["acc_noise"] == 0.015 and d["columns"][:2] == ["t", "qw"]
    r = _run(log_csv, "--filter", "mahony", "-o", tmp_path / "p.csv", "--json")
    assert r.exit_code == 0 and json.loads(r.stdout)["filter"] == "mahony"


def test_run_filter_returns_the_bias_when_asked(log_csv: Path, monkeypatch) -> None:  # noqa: ANN001
    data = fuse_mod.load_fuse_input(log_csv)
    cls = get_filter("mekf")
    kw = dict(frame=Frame.ENU, use_mag=True, keep_bias=True)
    _, _, one = fuse_mod.run_filter(cls, cls.params_type(), data, show_progress=False, **kw)
    monkeypatch.setattr(fuse_mod, "CHUNK", 300)
    _, _, chunked = fuse_mod.run_filter(cls, cls.params_type(), data, show_progress=True, **kw)
    assert one["gyr_bias"].shape == (len(data.t), 3)
    np.testing.assert_array_equal(one["gyr_bias"], chunked["gyr_bias"])


def test_another_tools_file_through_columns_and_delimiter(tmp_path: Path) -> None:
    """Issue 9: a semicolon-separated file with its own names, mapped on the command line."""
    from poise.io.orientation import read_orientation_meta

    src = tmp_path / "other.txt"
    rows = ["time;ax;ay;az;wx;wy;wz;"]  # a trailing delimiter, as some exporters write
    rows += [f"{k * 10};0;0;1;0;0;0;" for k in range(300)]
    src.write_text("\n".join(rows) + "\n")
    out = tmp_path / "o.csv"
    args = ["--filter", "mahony", "-o", out, "--delimiter", ";", "-q"]
    r = _run(src, *args, "--columns", "t=time[ms],acc=ax+ay+az[g],gyr=4:7[deg/s]")
    assert r.exit_code == 0, r.output
    meta = read_orientation_meta(out)
    assert meta["filter"] == "mahony" and meta["input_kind"] == "delimited file"
    assert meta["rate_hz"] == pytest.approx(100.0) and meta["samples"] == 300
    r = _run(src, *args, "--columns", "gyr=1:4")
    assert r.exit_code != 0 and "no acc entry" in r.output
    r = _run(src, "--filter", "mahony", "-o", out, "--delimiter", ";;")
    assert r.exit_code == 2 and "one character" in r.output


def test_output_says_what_it_is(log_csv: Path, tmp_path: Path) -> None:
    from poise import __version__
    from poise.io.orientation import read_orientation, read_orientation_meta

    for name in ("o.csv", "o.parquet"):
        out = tmp_path / name
        r = _run(log_csv, "--filter", "mekf", "-o", out, "-p", "acc_tau=2", "-q")
        assert r.exit_code == 0, r.output
        meta = read_orientation_meta(out)
        assert meta["poise"] == __version__ and meta["params"]["acc_tau"] == 2.0
        assert meta["frame"] == "ENU" and meta["input"] == str(log_csv)
        tab = read_orientation(out)
        assert "flag_gap" in tab.extra and "bias_z_rad_s" in tab.extra
        assert np.all(np.isfinite(tab.quat))
