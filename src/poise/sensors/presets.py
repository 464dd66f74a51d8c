r"""Sensor presets: the thesis prototype's IMUs and a consumer MEMS IMU (MPU-6050/9250 class).

Thesis prototype (section 5.1)
------------------------------
* Gyroscope: bias −1.764 °/s on y (the face's rotation axis; x and z were not reported and are
  0 here), white noise with variance σ² = 0.1166 (°/s)² per sample (Fig 21), scale 1.0167 on
  y from the 90° turn that integrated to 91.5° (x and z: 1, not reported). The sample rate was
  not reported; the preset assumes 100 Hz and sets the noise density to σ/√(100 Hz), so the
  per-sample variance at 100 Hz is the thesis's.
* Accelerometers 1 and 2 (Tables 1 and 2): the preset is built from the *measured* columns,
  the positive and negative extremes per axis: ``scale = (pos − neg)/(2g)`` and
  measured-unit bias ``(pos + neg)/2`` — the formulas that generate the tables' own derived
  columns (checked with g = 9.80665 m/s², the only g that makes Table 1's X row round to
  1.02). The derived columns agree with these formulas to the printed two decimals in every
  row except two, both in Table 2:

  - Z "9.99": its own columns give (9.65 + 9.92)/(2g) = 0.9978, printed 1.00; "9.99" is a
    slip (most likely for 0.99 or 1.00). The preset uses 0.9978.
  - X: (9.96 + 10.25)/(2g) = 1.0304 → 1.03 (printed 1.04) and (9.96 − 10.25)/2 = −0.145 →
    −0.14/−0.15 (printed −0.16). The preset follows the measured extremes.

* Accelerometer noise grows with the motion sharpness: σ²_acc ≈ 0.078 ᾱ² + 0.1442 (5.3).
  The thesis measured this on the *angle* from the accelerometers, not on the acceleration;
  poise reads it as σ² in deg² with ᾱ² the mean square of the gyro's rate of change in
  (rad/s²)² (eq. 5.2 with 1/n — the thesis prints 1/n², which makes ᾱ² shrink with the
  recording length; see :mod:`poise.calibrate.sharpness`). An angle error σ_θ (rad) of a
  tilt from a specific force of magnitude g corresponds to an acceleration error g·σ_θ
  perpendicular to gravity, so the preset's acceleration noise variance per axis is
  ``(g·π/180)² · (0.078 |ω̇|² + 0.1442)`` (m/s²)². With these units the thesis's figures are
  plausible: at rest σ_θ = 0.38°, i.e. σ_acc = 0.065 m/s² (≈ 6.6 mg, an MPU-class figure).

Consumer preset (InvenSense MPU-6050 / MPU-9250 datasheets, typical values)
----------------------------------------------------------------------------
* Gyro: rate noise spectral density 0.005 °/s/√Hz (MPU-6050 PS-MPU-6000A rev 3.4, and
  MPU-9250 PS-MPU-9250A-01 rev 1.1 "0.01 °/s/√Hz" — the preset uses 0.005), full scale
  ±250/500/1000/2000 °/s, 16-bit ADC (LSB = 2·FS/65536), initial zero-rate output ±20 °/s
  (the preset draws nothing random: it uses a fixed 1 °/s-class bias, below), sensitivity
  tolerance ±3 %, cross-axis sensitivity ±2 %.
* Accelerometer: noise density 400 µg/√Hz (MPU-6050; MPU-9250: 300 µg/√Hz), full scale
  ±2/4/8/16 g, 16-bit, zero-g offset ±50 mg (x, y) / ±80 mg (z), sensitivity tolerance ±3 %,
  cross-axis ±2 %.
* Magnetometer (AK8963 in the MPU-9250): 0.15 µT/LSB (16-bit), ±4800 µT; noise about 0.6 µT
  per sample (not specified as a density; the preset uses 0.06 µT/√Hz at 100 Hz).
* Bias instability and random walk are not specified by InvenSense; the preset uses values
  typical of Allan-deviation studies of these parts (gyro bias instability ≈ 0.005 °/s ≈ 18 °/h,
  rate random walk ≈ 0.0005 °/s/√s).

The fixed deterministic errors of the consumer preset (bias, scale, misalignment) are
representative picks inside the datasheet tolerances, so tests can recover known numbers.
"""

from __future__ import annotations

import numpy as np

from poise.conventions import GRAVITY
from poise.sensors.error_model import TriadErrorModel, misalignment_matrix
from poise.sensors.imu import ImuModel

__all__ = [
    "THESIS_GYRO_BIAS_DEG_S",
    "THESIS_GYRO_VARIANCE_DEG2_S2",
    "THESIS_GYRO_SCALE",
    "THESIS_ACCEL_TABLES",
    "THESIS_SHARPNESS_SLOPE",
    "THESIS_SHARPNESS_INTERCEPT",
    "thesis_accel_table",
    "thesis_prototype_imu",
    "consumer_mems_imu",
]

#: Gyro bias on y at rest, °/s (thesis 5.1, Fig 21).
THESIS_GYRO_BIAS_DEG_S = -1.764
#: Gyro noise variance, (°/s)² per sample (thesis 5.1, Fig 21).
THESIS_GYRO_VARIANCE_DEG2_S2 = 0.1166
#: Gyro scale from the 90° turn read as 91.5° (thesis 5.1).
THESIS_GYRO_SCALE = 91.5 / 90.0
#: Sharpness model (5.3): angle-noise variance (deg²) = slope · ᾱ² ((rad/s²)²) + intercept.
THESIS_SHARPNESS_SLOPE = 0.078
THESIS_SHARPNESS_INTERCEPT = 0.1442

#: Tables 1 and 2 as printed: per axis (positive, negative, zero-state error, scaling error),
#: m/s² except the dimensionless scale. Table 2's Z scale "9.99" is kept as printed here.
THESIS_ACCEL_TABLES: dict[int, dict[str, tuple[float, float, float, float]]] = {
    1: {
        "x": (9.60, -10.31, -0.35, 1.02),
        "y": (10.06, -10.15, -0.05, 1.03),
        "z": (10.00, -10.37, -0.19, 1.04),
    },
    2: {
        "x": (9.96, -10.25, -0.16, 1.04),
        "y": (9.80, -10.06, -0.13, 1.01),
        "z": (9.65, -9.92, -0.14, 9.99),
    },
}


def thesis_accel_table(which: int) -> tuple[np.ndarray, np.ndarray]:
    """Scale and measured-unit bias of thesis accelerometer ``which`` (1 or 2).

    Parameters
    ----------
    which : {1, 2}
        Table 1 (accelerometer 1) or Table 2 (accelerometer 2).

    Returns
    -------
    scale : ndarray, shape (3,)
        ``(pos − neg) / (2 g)`` per axis from the table's measured extremes.
    bias : ndarray, shape (3,)
        ``(pos + neg) / 2`` per axis in m/s² (the tables' zero-state error column; in the
        thesis's model (5.1) this is ``Δscal · Δsteady``).

    Raises
    ------
    ValueError
        ``which`` is not 1 or 2.
    """
    if which not in THESIS_ACCEL_TABLES:
        raise ValueError(f"which must be 1 or 2 (Tables 1 and 2); got {which!r}")
    rows = THESIS_ACCEL_TABLES[which]
    pos = np.array([rows[a][0] for a in "xyz"])
    neg = np.array([rows[a][1] for a in "xyz"])
    return (pos - neg) / (2.0 * GRAVITY), (pos + neg) / 2.0


def _sharpness_noise_si() -> tuple[float, float]:
    k = (GRAVITY * np.pi / 180.0) ** 2
    return (THESIS_SHARPNESS_SLOPE * k, THESIS_SHARPNESS_INTERCEPT * k)


def thesis_prototype_imu(
    which: int = 1,
    *,
    rate_hz: float = 100.0,
    lever_arm: np.ndarray | None = None,
    sharpness_noise: bool = True,
) -> ImuModel:
    """One of the thesis prototype's two IMUs (see the module docstring for every figure).

    Parameters
    ----------
    which : {1, 2}
        Accelerometer 1 (Table 1) or 2 (Table 2); the gyro figures are the thesis's for both.
    rate_hz : float, default 100
        Sample rate in Hz (not reported in the thesis; the gyro noise density is set so the
        per-sample variance at this rate is 0.1166 (°/s)²).
    lever_arm : ndarray, shape (3,), optional
        Position from the pivot in m (default 0).
    sharpness_noise : bool, default True
        Include the motion-dependent accelerometer noise of (5.3); when False, only its
        at-rest part (the intercept) as white noise.
    """
    d2r = np.pi / 180.0
    sigma_g = np.sqrt(THESIS_GYRO_VARIANCE_DEG2_S2) * d2r
    gyr = TriadErrorModel(
        bias=np.array([0.0, THESIS_GYRO_BIAS_DEG_S * d2r, 0.0]),
        scale=np.array([1.0, THESIS_GYRO_SCALE, 1.0]),
        noise_density=np.full(3, sigma_g / np.sqrt(rate_hz)),
    )
    scale, bias = thesis_accel_table(which)
    slope, intercept = _sharpness_noise_si()
    acc = TriadErrorModel(
        bias=bias, scale=scale, sharpness_noise=(slope if sharpness_noise else 0.0, intercept)
    )
    mag = TriadErrorModel(noise_density=np.full(3, 0.06))
    return ImuModel(
        gyr=gyr,
        acc=acc,
        mag=mag,
        rate_hz=rate_hz,
        lever_arm=np.zeros(3) if lever_arm is None else lever_arm,
        name=f"thesis prototype IMU {which}",
    )


def consumer_mems_imu(
    *,
    gyro_range_deg_s: float = 500.0,
    accel_range_g: float = 4.0,
    rate_hz: float = 100.0,
    lever_arm: np.ndarray | None = None,
    with_errors: bool = True,
) -> ImuModel:
    """An MPU-6050/MPU-9250-class IMU from datasheet figures (module docstring).

    Parameters
    ----------
    gyro_range_deg_s : {250, 500, 1000, 2000}
        Gyro full scale in °/s (16-bit quantisation over ±range).
    accel_range_g : {2, 4, 8, 16}
        Accelerometer full scale in g.
    rate_hz : float, default 100
    lever_arm : ndarray, shape (3,), optional
    with_errors : bool, default True
        Include the representative fixed bias/scale/misalignment (False: noise, drift,
        quantisation and saturation only).
    """
    if gyro_range_deg_s not in (250, 500, 1000, 2000):
        raise ValueError(f"gyro_range_deg_s must be 250, 500, 1000 or 2000; got {gyro_range_deg_s}")
    if accel_range_g not in (2, 4, 8, 16):
        raise ValueError(f"accel_range_g must be 2, 4, 8 or 16; got {accel_range_g}")
    d2r = np.pi / 180.0
    g_fs = gyro_range_deg_s * d2r
    a_fs = accel_range_g * GRAVITY
    fixed = with_errors
    gyr = TriadErrorModel(
        bias=np.array([0.8, -1.1, 0.5]) * d2r if fixed else np.zeros(3),
        scale=np.array([1.012, 0.991, 1.006]) if fixed else np.ones(3),
        misalignment=misalignment_matrix([0.004, -0.003, 0.005]) if fixed else np.eye(3),
        noise_density=np.full(3, 0.005 * d2r),
        bias_instability=np.full(3, 0.005 * d2r),
        bias_correlation_time=200.0,
        bias_random_walk=np.full(3, 0.0005 * d2r),
        quantization=2 * g_fs / 65536,
        range=g_fs,
    )
    acc = TriadErrorModel(
        bias=np.array([0.25, -0.18, 0.40]) if fixed else np.zeros(3),
        scale=np.array([1.015, 0.988, 1.021]) if fixed else np.ones(3),
        misalignment=misalignment_matrix([0.006, -0.004, 0.003]) if fixed else np.eye(3),
        noise_density=np.full(3, 400e-6 * GRAVITY),
        quantization=2 * a_fs / 65536,
        range=a_fs,
    )
    mag = TriadErrorModel(
        bias=np.array([12.0, -7.0, 20.0]) if fixed else np.zeros(3),
        scale=np.array([1.05, 0.97, 1.02]) if fixed else np.ones(3),
        misalignment=misalignment_matrix([0.01, -0.02, 0.015]) if fixed else np.eye(3),
        noise_density=np.full(3, 0.06),
        quantization=0.15,
        range=4800.0,
    )
    return ImuModel(
        gyr=gyr,
        acc=acc,
        mag=mag,
        rate_hz=rate_hz,
        lever_arm=np.zeros(3) if lever_arm is None else lever_arm,
        name=f"MPU-6050/9250 class (±{gyro_range_deg_s:g} °/s, ±{accel_range_g:g} g)",
    )
