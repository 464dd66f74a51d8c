"""The firmware's IMU calibration header (``calib.h``) from ``poise calibrate`` files.

The firmware's driver (``firmware/src/mpu6050.c``) applies ``calibrated = M (raw − b)`` to
each IMU's raw samples in SI units, the model of :mod:`poise.calibrate.calibfile`: per IMU the
accelerometer's ``bias`` (m/s²) and ``matrix`` (the correction, dimensionless), and IMU 1's
gyroscope's (rad/s). IMU 2's accelerometer matrix also carries the two-IMU alignment: with
``alignment.q_ab`` (IMU 2's vectors in IMU 1's frame) in IMU 1's file, the header holds
``R(q_ab) M₂``, so both accelerometers' x/z reach the dual-accelerometer angle (5.5) in the same
axes. A sensor the files do not calibrate gets the identity (``b = 0``, ``M = I``).

``poise firmware build --calib FILE [--calib2 FILE2]`` writes it into the build directory
(:func:`write_calib_header`), where it takes precedence over the committed identity
``firmware/generated/calib.h``; :func:`twin_calibration` gives the digital twin's exact
constants (firmware in the loop). Or, without rebuilding, :func:`upload_calibration` sends the
same numbers over the link (SET_CALIB); the firmware keeps them in its EEPROM with a CRC and
prefers them to ``calib.h`` from then on (CLEAR_CALIB goes back).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from poise.calibrate.calibfile import ImuCalibration, TriadCalibration
from poise.errors import PoiseError

__all__ = [
    "CalibHeaderError",
    "calib_header",
    "write_calib_header",
    "twin_calibration",
    "calibration_triads",
    "upload_calibration",
]

Array = NDArray[np.float64]


class CalibHeaderError(PoiseError):
    """A calibration that cannot go into the firmware (non-finite, singular, bad alignment)."""


def _f(v: float) -> str:
    text = f"{float(np.float32(v)):.9g}"
    return text + (".0f" if text.lstrip("-").isdigit() else "f")


def _vec(v: ArrayLike) -> str:
    return "{" + ", ".join(_f(x) for x in np.asarray(v, dtype=float)) + "}"


def _mat(m: ArrayLike) -> str:
    return "{" + ", ".join(_vec(row) for row in np.asarray(m, dtype=float)) + "}"


def _rotation(q: ArrayLike) -> Array:
    """``R(q)`` of a unit quaternion ``[w, x, y, z]`` (v_A = R v_B)."""
    w, x, y, z = np.asarray(q, dtype=float) / np.linalg.norm(q)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])  # fmt: skip


def _triad(cal: TriadCalibration | None, what: str) -> tuple[Array, Array]:
    if cal is None:
        return np.zeros(3), np.eye(3)
    b, m = np.asarray(cal.bias, float), np.asarray(cal.matrix, float)
    if np.linalg.cond(m) > 1e6:
        raise CalibHeaderError(f"{what}: the correction matrix is singular (cond > 1e6)")
    big = np.max(np.abs(m))
    if big > 10.0:
        raise CalibHeaderError(f"{what}: a correction entry of {big:g} (more than 10x) is absurd")
    return b, m


def _folded(
    imu1: ImuCalibration, imu2: ImuCalibration | None
) -> tuple[tuple[Array, Array], tuple[Array, Array], tuple[Array, Array]]:
    """(bias, matrix) of IMU 1's accelerometer, IMU 2's (alignment folded in), IMU 1's gyro."""
    b1, m1 = _triad(imu1.acc, "IMU 1 accelerometer")
    bg, mg = _triad(imu1.gyr, "IMU 1 gyroscope")
    b2, m2 = _triad(imu2.acc if imu2 is not None else None, "IMU 2 accelerometer")
    if imu1.alignment is not None:
        q = np.asarray(imu1.alignment.get("q_ab", []), dtype=float)
        if q.shape != (4,) or not np.all(np.isfinite(q)) or np.linalg.norm(q) < 0.5:
            raise CalibHeaderError(f"alignment q_ab must be a unit quaternion [w, x, y, z]: {q}")
        m2 = _rotation(q) @ m2
    return (b1, m1), (b2, m2), (bg, mg)


def calibration_triads(imu1: ImuCalibration, imu2: ImuCalibration | None = None) -> list:
    """The three :class:`~poise.hardware.CalibTriad` of SET_CALIB, as :func:`calib_header`.

    Parameters
    ----------
    imu1, imu2 : ImuCalibration
        As :func:`calib_header`.

    Returns
    -------
    list of CalibTriad
        Triads 0 (acc1), 1 (acc2, aligned) and 2 (gyr).
    """
    from poise.hardware.standalone_payloads import CalibTriad

    return [
        CalibTriad(i, tuple(map(float, b)), tuple(map(float, np.ravel(m))))  # type: ignore[arg-type]
        for i, (b, m) in enumerate(_folded(imu1, imu2))
    ]


def upload_calibration(
    device: object, imu1: ImuCalibration, imu2: ImuCalibration | None = None
) -> list:
    """Send a calibration to a device (SET_CALIB × 3): it keeps it in its EEPROM.

    Parameters
    ----------
    device : Device
        An open device in host-sensor mode, disarmed.
    imu1, imu2 : ImuCalibration
        As :func:`calib_header`.

    Returns
    -------
    list of CalibTriad
        The triads as the device stored them.
    """
    return [device.set_calib(t) for t in calibration_triads(imu1, imu2)]  # type: ignore[attr-defined]


def calib_header(
    imu1: ImuCalibration, imu2: ImuCalibration | None = None, *, source: str = ""
) -> str:
    """The text of ``calib.h`` for IMU 1's (and optionally IMU 2's) calibration.

    Parameters
    ----------
    imu1 : ImuCalibration
        IMU 1 (at ``d1``): its ``acc`` and ``gyr`` entries, and ``alignment`` (``q_ab``:
        IMU 2's vectors into IMU 1's frame) if present.
    imu2 : ImuCalibration, optional
        IMU 2 (at ``d2``): its ``acc`` entry (its gyroscope is not used).
    source : str, optional
        Where the numbers came from (a comment and ``POISE_CALIB_SOURCE``).

    Returns
    -------
    str
        A C header defining ``POISE_CAL_{ACC1,ACC2,GYR}_{BIAS,MATRIX}`` (float32).

    Raises
    ------
    CalibHeaderError
        A singular or absurd matrix, or an alignment without a 4-element ``q_ab``.
    """
    (b1, m1), (b2, m2), (bg, mg) = _folded(imu1, imu2)
    src = (source or "poise calibrate files").replace('"', "'").replace("*/", "* /")
    lines = [
        "/*",
        " * IMU calibration for the poise firmware (src/mpu6050.c): calibrated = M (raw - b), SI",
        f" * units. Written by poise firmware build --calib from {src}.",
        " * IMU 2's accelerometer matrix includes the alignment into IMU 1's frame.",
        " */",
        "#ifndef POISE_CALIB_H",
        "#define POISE_CALIB_H",
        "",
        f'#define POISE_CALIB_SOURCE "{src}"',
        "",
        f"static const float POISE_CAL_ACC1_BIAS[3] = {_vec(b1)}; /* m/s^2 */",
        f"static const float POISE_CAL_ACC1_MATRIX[3][3] = {_mat(m1)};",
        f"static const float POISE_CAL_ACC2_BIAS[3] = {_vec(b2)}; /* m/s^2 */",
        f"static const float POISE_CAL_ACC2_MATRIX[3][3] = {_mat(m2)};",
        f"static const float POISE_CAL_GYR_BIAS[3] = {_vec(bg)}; /* rad/s */",
        f"static const float POISE_CAL_GYR_MATRIX[3][3] = {_mat(mg)};",
        "",
        "#endif /* POISE_CALIB_H */",
        "",
    ]
    return "\n".join(lines)


def write_calib_header(
    out_dir: str | Path, calib: str | Path, calib2: str | Path | None = None
) -> Path:
    """Read calibration file(s) and write ``out_dir/calib.h``.

    Parameters
    ----------
    out_dir : str or Path
        Directory for the header (created); pass it to :func:`~poise.hardware.build_firmware`
        as ``calib_dir``.
    calib : str or Path
        IMU 1's ``poise calibrate`` JSON file (gyro, accelerometer, alignment).
    calib2 : str or Path, optional
        IMU 2's file (its accelerometer).

    Returns
    -------
    Path
        The header written.

    Raises
    ------
    FileNotFoundError, CalibrationFileError
        A file is missing or not a poise calibration file.
    CalibHeaderError
        See :func:`calib_header`.
    """
    c1 = ImuCalibration.load(calib)
    c2 = ImuCalibration.load(calib2) if calib2 is not None else None
    src = Path(calib).name + (f" and {Path(calib2).name}" if calib2 is not None else "")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    path = out / "calib.h"
    path.write_text(calib_header(c1, c2, source=src), encoding="utf-8")
    return path


def twin_calibration(twin: object) -> tuple[ImuCalibration, ImuCalibration]:
    """The exact calibration of a digital twin's two IMUs (their error models inverted).

    A triad reads ``y = diag(s) M x + b`` (:mod:`poise.sensors.error_model`), so the
    correction is ``matrix = (diag(s) M)⁻¹`` with ``bias = b``; the twin's IMUs share their
    axes (no alignment).

    Parameters
    ----------
    twin : DigitalTwin
        The twin (:class:`poise.sim.twin.DigitalTwin`); its sensor spec gives the IMUs.

    Returns
    -------
    imu1, imu2 : ImuCalibration
    """
    from poise.sim.twin_sensors import twin_imus

    out = []
    for imu in twin_imus(twin.sensor_spec):  # type: ignore[attr-defined]
        tri = {}
        for name in ("acc", "gyr"):
            em = getattr(imu, name)
            t = np.diag(np.asarray(em.scale, float)) @ np.asarray(em.misalignment, float)
            tri[name] = TriadCalibration(np.asarray(em.bias, float), np.linalg.inv(t), "twin")
        out.append(ImuCalibration(gyr=tri["gyr"], acc=tri["acc"], metadata={"source": "twin"}))
    return out[0], out[1]
