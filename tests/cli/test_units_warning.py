"""``poise fuse`` on a CSV whose gyro is not in the unit of its label warns on stderr with the
evidence: the issue's °/s log labelled rad/s with a peak below 35 (it used to pass silently
while the filter rejected most accelerometer samples), and rad/s labelled °/s."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from poise.cli import main
from poise.io.imu_csv import write_imu_csv
from poise.sensors import MotionSpec, motion_from_synthetic, simulate_imu, thesis_prototype_imu

R2D = 180.0 / math.pi
SLOW = MotionSpec(
    duration=30.0,
    roll_amplitude=0.35,
    pitch_amplitude=0.3,
    yaw_amplitude=0.4,
    yaw_rate=0.05,
    max_frequency_hz=0.15,
    translation_amplitude=0.005,
)


@pytest.fixture(scope="module")
def readings():  # noqa: ANN201
    return simulate_imu(motion_from_synthetic(SLOW, 0), thesis_prototype_imu(), seed=0)


def _fuse(path: Path, tmp_path: Path):  # noqa: ANN202
    out = tmp_path / "o.csv"
    args = ["fuse", str(path), "--filter", "mekf", "-o", str(out)]
    r = CliRunner().invoke(main, args, catch_exceptions=False)
    assert r.exit_code == 0, r.output
    return r


def _unit_lines(stderr: str) -> list[str]:
    return [ln for ln in stderr.splitlines() if ln.startswith("warning:") and "gyr" in ln]


def test_degrees_labelled_rad_s_warns_with_the_evidence(readings, tmp_path: Path) -> None:  # noqa: ANN001
    g = readings.gyr * R2D  # the numbers a °/s logger wrote, under a rad_s header
    assert np.abs(g).max() < 35.0  # below the old peak rule
    p = write_imu_csv(tmp_path / "deg.csv", readings.t, gyr=g, acc=readings.acc)
    lines = _unit_lines(_fuse(p, tmp_path).stderr)
    assert lines, "no units warning"
    first = lines[0]
    assert "deg.csv: gyr (labelled rad/s) looks like °/s" in first
    assert "windows of motion" in first and "more than the accelerometer sees" in first
    assert "multiply by π/180" in first
    assert len(lines) <= 2  # the reader's, and the filter's at most once (chunks included)


def test_rad_s_labelled_degrees_warns(readings, tmp_path: Path) -> None:  # noqa: ANN001
    # rad/s numbers under a deg_s header: the reader converts them by π/180, 57× too small
    p = write_imu_csv(
        tmp_path / "rad.csv",
        readings.t,
        gyr=readings.gyr / R2D,
        acc=readings.acc,
        units={"gyr": "deg_s"},
    )
    lines = _unit_lines(_fuse(p, tmp_path).stderr)
    assert any("rad.csv: gyr (labelled °/s) looks like rad/s labelled °/s" in ln for ln in lines)


def test_right_units_fuse_silently(readings, tmp_path: Path) -> None:  # noqa: ANN001
    for units, gyr in (({}, readings.gyr), ({"gyr": "deg_s"}, readings.gyr)):
        p = write_imu_csv(tmp_path / "ok.csv", readings.t, gyr=gyr, acc=readings.acc, units=units)
        assert not _unit_lines(_fuse(p, tmp_path).stderr)
