r"""The digital twin's sensors: two IMUs at their lever arms and a wheel encoder.

Geometry (the axes of :mod:`poise.measure.dual_accel`). The body turns about the pivot's
**y** axis; the body angle ``θ`` is the plant's tilt from the upright, a rotation about +y
(body → Earth ``R = R_y(θ)``, ENU, pivot axis along North). Both IMUs sit on the body's z
axis (from the pivot towards the sensors, up when upright) at ``r_n = (0, 0, d_n)``, with
their axes parallel to the body's. With body rate ``ω = (0, θ̇, 0)`` and angular
acceleration ``ω̇ = (0, θ̈, 0)`` (``θ̈`` from the plant's dynamics at the sampling instant),
each accelerometer reads the specific force of the rigid body at its lever arm (the pivot
does not accelerate):

.. math::

    f_n = R^\top g\,\hat u + \dot\omega \times r_n + \omega \times (\omega \times r_n)
        = (d_n\ddot\theta - g\sin\theta,\ 0,\ g\cos\theta - d_n\dot\theta^2)

— the thesis's (5.4) with its angle ``θ_(5.4) = θ + π`` (zero hanging down): tangential and
centripetal terms included, so the single-accelerometer angle is wrong during motion and the
dual-accelerometer combination (5.5) is exact. The gyroscopes read ``ω`` (the twin uses
IMU 1's). The readings then go through each triad's error model
(:func:`poise.sensors.error_model.apply_triad_errors`): the thesis's gyro bias −1.764 °/s and
scale 1.0167 on y with σ² = 0.1166 (°/s)², the accelerometers' bias and scale of Tables 1–2,
and the motion-dependent accelerometer noise of (5.3).

Wheel-speed sensor (a decision: the thesis names none, but LQR and the cascaded PID need the
wheel speed). The twin models an incremental quadrature encoder on the motor shaft with
``cpr`` counts per revolution (default 2048: a 512-line encoder read ×4): the count is
``floor((φ0 + φ) cpr / 2π)`` with ``φ`` the wheel angle relative to the body (the time
integral of the plant's ``φ̇``, accumulated by the loop) and ``φ0`` a seeded random phase;
the speed is the count difference over one sensor period times ``2π/(cpr h)``. So it is
quantised (2π/(cpr h) = 0.31 rad/s at 100 Hz) and, being a mean over the period, lags the
true speed by half a period. ``cpr = 0`` gives the exact mean speed over the period.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from poise.conventions import GRAVITY
from poise.plants.base import ParameterError
from poise.sensors.error_model import TriadErrorModel, apply_triad_errors
from poise.sensors.imu import ImuModel
from poise.sensors.presets import thesis_prototype_imu

__all__ = [
    "SENSOR_CALIBRATIONS",
    "MEASUREMENT_NAMES",
    "TwinSensorSpec",
    "TwinSensors",
    "twin_imus",
]

Array = NDArray[np.float64]

#: ``"ideal"``: no bias/scale errors; ``"calibrated"``: the thesis's errors, removed by the
#: estimator with the calibration constants (5.1, Tables 1–2); ``"raw"``: errors not removed.
SENSOR_CALIBRATIONS = ("ideal", "calibrated", "raw")

#: Columns of the twin's measurement vector.
MEASUREMENT_NAMES = (
    "acc1_x", "acc1_y", "acc1_z", "acc2_x", "acc2_y", "acc2_z",
    "gyr_x", "gyr_y", "gyr_z", "wheel_speed_encoder",
)  # fmt: skip


@dataclass(frozen=True)
class TwinSensorSpec:
    """What the twin's sensors are.

    Attributes
    ----------
    d1, d2 : float
        Pivot-to-IMU distances in m (IMU 1 at ``d1``, IMU 2 at ``d2``; thesis μ = d1/d2).
    rate_hz : float
        IMU sample rate in Hz (> 0).
    noise : bool
        White and motion-dependent noise on (True) or off.
    calibration : str
        One of :data:`SENSOR_CALIBRATIONS`.
    sharpness_noise : bool
        Include the motion-dependent accelerometer noise (5.3) (with ``noise``).
    encoder_cpr : int
        Encoder counts per wheel revolution (≥ 0; 0 = exact mean speed).
    """

    d1: float
    d2: float
    rate_hz: float = 100.0
    noise: bool = True
    calibration: str = "calibrated"
    sharpness_noise: bool = True
    encoder_cpr: int = 2048

    def __post_init__(self) -> None:
        for name in ("d1", "d2", "rate_hz"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
                raise ParameterError(f"TwinSensorSpec.{name} must be a positive number; got {v!r}")
        if self.calibration not in SENSOR_CALIBRATIONS:
            raise ParameterError(
                f"unknown sensor calibration {self.calibration!r}; expected one of "
                f"{SENSOR_CALIBRATIONS}"
            )
        cpr = self.encoder_cpr
        if isinstance(cpr, bool) or not isinstance(cpr, int) or cpr < 0:
            raise ParameterError(f"encoder_cpr must be an integer >= 0; got {cpr!r}")

    @property
    def encoder_speed_quantum(self) -> float:
        """Speed resolution of the encoder in rad/s (0 when exact)."""
        return 0.0 if self.encoder_cpr == 0 else 2 * math.pi * self.rate_hz / self.encoder_cpr


def _strip(model: TriadErrorModel, noise: bool, errors: bool, sharp: bool) -> TriadErrorModel:
    if np.any(model.bias_instability > 0) or np.any(model.bias_random_walk > 0):
        raise ParameterError(
            "the twin samples its sensors one at a time and does not model bias drift; "
            "use an error model without bias_instability/bias_random_walk"
        )
    changes: dict[str, object] = {}
    if not errors:
        changes.update(bias=np.zeros(3), scale=np.ones(3), misalignment=np.eye(3))
    if not noise:
        changes.update(noise_density=np.zeros(3), sharpness_noise=(0.0, 0.0))
    elif not sharp:
        changes.update(sharpness_noise=(0.0, model.sharpness_noise[1]))
    return model.with_(**changes) if changes else model


def twin_imus(spec: TwinSensorSpec) -> tuple[ImuModel, ImuModel]:
    """The two thesis IMUs (:func:`~poise.sensors.presets.thesis_prototype_imu`) at their arms.

    Parameters
    ----------
    spec : TwinSensorSpec
        Arms ``d1``, ``d2`` (m, lever arm ``(0, 0, d)``), sample rate, and which errors to
        keep: ``calibration="ideal"`` removes bias, scale and misalignment; ``noise=False``
        removes the white and motion-dependent noise; ``sharpness_noise=False`` keeps the
        at-rest accelerometer noise of (5.3) but not its motion-dependent part.

    Returns
    -------
    imu1, imu2 : ImuModel
        IMU 1 at ``d1`` and IMU 2 at ``d2``.

    Raises
    ------
    ParameterError
        If a preset error model has bias instability or a bias random walk (the twin does
        not model bias drift).
    """
    errors = spec.calibration != "ideal"
    out = []
    for which, d in ((1, spec.d1), (2, spec.d2)):
        imu = thesis_prototype_imu(which, rate_hz=spec.rate_hz, lever_arm=np.array([0, 0, d]))
        out.append(
            replace(
                imu,
                gyr=_strip(imu.gyr, spec.noise, errors, spec.sharpness_noise),
                acc=_strip(imu.acc, spec.noise, errors, spec.sharpness_noise),
            )
        )
    return out[0], out[1]


class TwinSensors:
    """The sensor suite as a :class:`poise.sim.closed_loop.Sensor` (10 columns, SI units).

    Parameters
    ----------
    spec : TwinSensorSpec
    gravity : float, default :data:`poise.conventions.GRAVITY`
        ``g`` in m/s² (the plant's).
    """

    names = MEASUREMENT_NAMES

    def __init__(self, spec: TwinSensorSpec, gravity: float = GRAVITY) -> None:
        self.spec = spec
        self.imu1, self.imu2 = twin_imus(spec)
        self.gravity = float(gravity)
        self._r = (np.array([0.0, 0.0, spec.d1]), np.array([0.0, 0.0, spec.d2]))
        self.reset(0)

    def reset(self, seed: int) -> None:
        """Reseed the noise, zero the wheel angle, draw the encoder's phase.

        Parameters
        ----------
        seed : int
            Seed of the noise generator (``numpy.random.default_rng([seed, 0x7717])``); the
            same seed gives the same readings for the same motion.
        """
        self._rng = np.random.default_rng([int(seed), 0x7717])
        cpr = self.spec.encoder_cpr
        self._phase = float(self._rng.uniform(0.0, 2 * math.pi / cpr)) if cpr else 0.0
        self._angle = 0.0
        self._count: int | None = None
        self._first = True

    def specific_force(self, theta: float, rate: float, accel: float, d_index: int) -> Array:
        """True specific force (m/s², body axes) at IMU ``d_index`` (0 or 1).

        ``f = Rᵀ g û + ω̇ × r + ω × (ω × r)`` of the module docstring, no sensor errors.

        Parameters
        ----------
        theta : float
            Tilt from the upright in rad (rotation about +y).
        rate : float
            Body rate ``θ̇`` in rad/s.
        accel : float
            Angular acceleration ``θ̈`` in rad/s².
        d_index : int
            0 for IMU 1 (at ``d1``), 1 for IMU 2 (at ``d2``).

        Returns
        -------
        ndarray, shape (3,)
            ``(d θ̈ − g sin θ, 0, g cos θ − d θ̇²)`` in m/s².
        """
        c, s = math.cos(theta), math.sin(theta)
        rot = np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])  # R_y(θ), body → Earth
        r = self._r[d_index]
        w = np.array([0.0, rate, 0.0])
        wd = np.array([0.0, accel, 0.0])
        return (
            rot.T @ np.array([0.0, 0.0, self.gravity])
            + np.cross(wd, r)
            + np.cross(w, np.cross(w, r))
        )

    def _encoder(self, x: Array, x_integral: Array, first: bool) -> float:
        h = 1.0 / self.spec.rate_hz
        cpr = self.spec.encoder_cpr
        if not first:
            self._angle += float(x_integral[2])
        if cpr == 0:
            return float(x[2]) if first else float(x_integral[2]) / h
        q = 2 * math.pi / cpr
        count = math.floor((self._phase + self._angle) / q)
        prev = count if self._count is None else self._count
        self._count = count
        return (count - prev) * q / h

    def sample(self, t: float, x: Array, xdot: Array, x_integral: Array) -> Array:
        """Readings at ``t``: ``[acc1 (3), acc2 (3), gyr (3), encoder speed]`` (m/s², rad/s).

        Parameters
        ----------
        t : float
            Sample time in s (unused: the samples are assumed ``1/rate_hz`` apart).
        x : array_like, shape (3,)
            Plant state ``[θ, θ̇, φ̇]`` (rad, rad/s, rad/s; ``φ̇`` the wheel speed relative
            to the body).
        xdot : array_like, shape (3,)
            Its derivative; ``xdot[1] = θ̈`` (rad/s²) enters the accelerometers.
        x_integral : array_like, shape (3,)
            ``∫x dt`` over the sensor period that ends at ``t``; ``x_integral[2]`` (rad) is
            the wheel-angle increment the encoder counts (ignored on the first sample after
            :meth:`reset`).

        Returns
        -------
        ndarray, shape (10,)
            Columns :data:`MEASUREMENT_NAMES`, with each triad's error model applied.
        """
        theta, rate, accel = float(x[0]), float(x[1]), float(xdot[1])
        wd = np.array([[0.0, accel, 0.0]])
        fs = self.spec.rate_hz
        acc1 = apply_triad_errors(
            self.specific_force(theta, rate, accel, 0)[None], self.imu1.acc, fs, self._rng,
            angular_acceleration=wd,
        )[0]  # fmt: skip
        acc2 = apply_triad_errors(
            self.specific_force(theta, rate, accel, 1)[None], self.imu2.acc, fs, self._rng,
            angular_acceleration=wd,
        )[0]  # fmt: skip
        gyr = apply_triad_errors(np.array([[0.0, rate, 0.0]]), self.imu1.gyr, fs, self._rng)[0]
        speed = self._encoder(x, x_integral, self._first)
        self._first = False
        return np.concatenate([acc1, acc2, gyr, [speed]])
