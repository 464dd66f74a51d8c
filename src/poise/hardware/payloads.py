"""Payloads of the poise firmware's frames: SENSOR, PARAMS, GAINS, STATE and ERROR, in SI
units (:mod:`poise.hardware.protocol` re-exports them).
"""

from __future__ import annotations

import math
import struct
from dataclasses import astuple, dataclass
from typing import Any

from poise.errors import PoiseError
from poise.hardware.framing import ErrorCode, FrameError, Mode, MsgType, StateFlag, encode_frame

__all__ = [
    "PARAM_LIMITS",
    "SENSOR_LIMITS",
    "MU_GAP",
    "SENSOR_FMT", "PARAMS_FMT", "GAINS_FMT", "STATE_FMT", "ERROR_FMT", "SensorSample",
    "DeviceParams", "DeviceGains", "DeviceState", "DeviceErrorReport", "KalmanGain",
    "KF_GAIN_FMT", "STANDALONE_DT_MIN",
]  # fmt: skip

#: What SET_PARAMS accepts, ``(low, high)`` inclusive, as ``firmware/src/config.h`` (float32
#: there); also ``q ≥ 0``, ``r > 0``, ``0 ≤ c < 1``, ``|1 − μ| ≥ 1e-3``, ``fall_limit > 0``.
PARAM_LIMITS = {
    "dt": (1e-4, 0.1),  # s
    "q_theta": (0.0, 1.0),  # rad² per step
    "q_bias": (0.0, 1.0),  # (rad/s)² per step
    "r": (0.0, 1.0),  # rad² (r = 0 refused)
    "comp_gain": (0.0, 1.0),  # (c = 1 refused)
    "mu": (1e-3, 1e3),
    "fall_limit": (0.0, 1.5707964),  # rad (0 refused): up to 90°
}
#: Largest ``|value|`` a SENSOR frame may carry (rad/s, m/s², m/s², m/s², m/s², rad/s): beyond,
#: the device refuses it (ERROR BAD_VALUE) and disarms, leaving its estimator untouched.
SENSOR_LIMITS = (100.0, 1000.0, 1000.0, 1000.0, 1000.0, 10000.0)
#: ``|1 − μ|`` at least (the dual-accelerometer angle (5.5) divides by it).
MU_GAP = 1e-3
#: Shortest ``dt`` in s the standalone loop accepts (``POISE_STANDALONE_DT_MIN``: 1 kHz), on
#: top of :data:`PARAM_LIMITS` (SET_PARAMS and SET_SOURCE refuse a shorter one there).
STANDALONE_DT_MIN = 1e-3

SENSOR_FMT = "<6f"
PARAMS_FMT = "<7f"
GAINS_FMT = "<4f"
KF_GAIN_FMT = "<2f"
STATE_FMT = "<H5fBBBHHH"
ERROR_FMT = "<BB"


def _unpack(fmt: str, payload: bytes, what: str) -> tuple[Any, ...]:
    """``struct.unpack`` with a :class:`FrameError` ("bad payload") for the wrong length."""
    size = struct.calcsize(fmt)
    if len(payload) != size:
        raise FrameError(
            "bad payload", f"a {what} payload has {size} bytes; this one has {len(payload)}"
        )
    return struct.unpack(fmt, payload)


def _check_finite(values: tuple[float, ...], what: str) -> None:
    bad = [v for v in values if not math.isfinite(v)]
    if bad:
        raise PoiseError(f"{what} values must be finite; got {bad}")


@dataclass(frozen=True)
class SensorSample:
    """One SENSOR frame (SI): gyro rate about the pivot axis and the two accelerometers' x/z.

    Attributes
    ----------
    gyro : float
        Rate about the pivot axis (y) in rad/s.
    acc1_x, acc1_z, acc2_x, acc2_z : float
        Specific force (m/s²) of the IMUs at ``d1`` and ``d2``: x tangential, z from the pivot
        towards the sensor (the axes of :mod:`poise.measure.dual_accel`).
    wheel_speed : float
        Reaction-wheel speed relative to the body in rad/s.
    """

    gyro: float
    acc1_x: float
    acc1_z: float
    acc2_x: float
    acc2_z: float
    wheel_speed: float

    def payload(self) -> bytes:
        """The 24-byte SENSOR payload (float32 each)."""
        return struct.pack(SENSOR_FMT, *astuple(self))

    def encode(self, tag: int = 0) -> bytes:
        """The SENSOR frame's bytes.

        Parameters
        ----------
        tag : int, default 0
            Request tag, 0 … 255 (:class:`~poise.hardware.Device` picks one per request).
        """
        return encode_frame(MsgType.SENSOR, self.payload(), tag)

    @classmethod
    def from_payload(cls, payload: bytes) -> SensorSample:
        """Decode a SENSOR payload (24 bytes).

        Parameters
        ----------
        payload : bytes
            The frame's payload.
        """
        return cls(*_unpack(SENSOR_FMT, payload, "SENSOR"))


@dataclass(frozen=True)
class DeviceParams:
    """Run-time parameters (SET_PARAMS / PARAMS frames), SI units.

    Attributes
    ----------
    dt : float
        Sample period in s.
    q_theta, q_bias : float
        Kalman process noise per step: rad² and (rad/s)².
    r : float
        Kalman measurement noise (accelerometer angle) in rad².
    comp_gain : float
        Complementary-filter gain ``c`` in [0, 1).
    mu : float
        Lever-arm ratio ``d1/d2`` of the two IMUs (> 0, ≠ 1).
    fall_limit : float
        ``|θ|`` in rad beyond which the device disarms.
    """

    dt: float
    q_theta: float
    q_bias: float
    r: float
    comp_gain: float
    mu: float
    fall_limit: float

    def payload(self) -> bytes:
        """The 28-byte payload (float32 each)."""
        values = astuple(self)
        _check_finite(values, "DeviceParams")
        return struct.pack(PARAMS_FMT, *values)

    @classmethod
    def from_payload(cls, payload: bytes) -> DeviceParams:
        """Decode a PARAMS / SET_PARAMS payload.

        Parameters
        ----------
        payload : bytes
            The frame's payload.
        """
        return cls(*_unpack(PARAMS_FMT, payload, "PARAMS"))

    def as_float32(self) -> DeviceParams:
        """These values rounded to float32, as the device stores them."""
        return DeviceParams.from_payload(self.payload())


@dataclass(frozen=True)
class DeviceGains:
    """The LQR law's gains (SET_GAINS / GAINS frames): ``u = −K x`` clipped at ``±u_max``.

    Attributes
    ----------
    k_theta, k_rate, k_wheel : float
        ``K`` on ``[θ, θ̇, φ̇]`` in V/rad, V·s/rad, V·s/rad.
    u_max : float
        Saturation of ``u`` in V (0 < ``u_max`` ≤ the firmware's compile-time
        ``POISE_LQR_U_MAX``, the supply).
    """

    k_theta: float
    k_rate: float
    k_wheel: float
    u_max: float

    @classmethod
    def from_k(cls, K: Any, u_max: float) -> DeviceGains:
        """From a gain of shape (3,) or (1, 3) and the saturation in V.

        Parameters
        ----------
        K : array_like, shape (3,) or (1, 3)
            ``K`` on ``[θ, θ̇, φ̇]``.
        u_max : float
            Saturation in V.
        """
        import numpy as np

        k = np.asarray(K, dtype=np.float64).reshape(-1)
        if k.shape != (3,):
            raise PoiseError(f"K must hold 3 gains on [theta, rate, wheel]; got {np.shape(K)}")
        return cls(float(k[0]), float(k[1]), float(k[2]), float(u_max))

    @property
    def K(self) -> tuple[float, float, float]:
        """``(k_theta, k_rate, k_wheel)``."""
        return (self.k_theta, self.k_rate, self.k_wheel)

    def payload(self) -> bytes:
        """The 16-byte payload (float32 each)."""
        values = astuple(self)
        _check_finite(values, "DeviceGains")
        return struct.pack(GAINS_FMT, *values)

    @classmethod
    def from_payload(cls, payload: bytes) -> DeviceGains:
        """Decode a GAINS / SET_GAINS payload.

        Parameters
        ----------
        payload : bytes
            The frame's payload.
        """
        return cls(*_unpack(GAINS_FMT, payload, "GAINS"))

    def as_float32(self) -> DeviceGains:
        """These values rounded to float32, as the device stores them."""
        return DeviceGains.from_payload(self.payload())


@dataclass(frozen=True)
class KalmanGain:
    """The steady-state Kalman gain of the firmware's ``kalman_ss`` mode (SET_KF_GAIN / KF_GAIN).

    Attributes
    ----------
    k_theta : float
        Gain on the innovation for the angle, in (0, 1).
    k_bias : float
        Gain for the gyro bias in 1/s (at most 100 in magnitude); from
        :func:`poise.fusion.kalman1d.steady_state_gain`.
    """

    k_theta: float
    k_bias: float

    @classmethod
    def for_params(cls, params: DeviceParams) -> KalmanGain:
        """The steady-state gain of the full filter with these parameters (Riccati).

        Parameters
        ----------
        params : DeviceParams
            ``q_theta``, ``q_bias``, ``r`` and ``dt`` are used.
        """
        from poise.fusion.kalman1d import steady_state_gain

        return cls(*steady_state_gain(params.q_theta, params.q_bias, params.r, params.dt))

    def payload(self) -> bytes:
        """The 8-byte payload (float32 each)."""
        values = astuple(self)
        _check_finite(values, "KalmanGain")
        return struct.pack(KF_GAIN_FMT, *values)

    @classmethod
    def from_payload(cls, payload: bytes) -> KalmanGain:
        """Decode a KF_GAIN / SET_KF_GAIN payload.

        Parameters
        ----------
        payload : bytes
            The frame's payload.
        """
        return cls(*_unpack(KF_GAIN_FMT, payload, "KF_GAIN"))

    def as_float32(self) -> KalmanGain:
        """These values rounded to float32, as the device stores them."""
        return KalmanGain.from_payload(self.payload())


@dataclass(frozen=True)
class DeviceState:
    """A STATE frame.

    Attributes
    ----------
    seq : int
        SENSOR frames processed (mod 2¹⁶).
    theta : float
        Tilt estimate from the upright in rad.
    bias : float
        Gyro-bias estimate in rad/s (0 for the complementary filter).
    rate : float
        Rate estimate θ̇ in rad/s (gyro minus bias).
    theta_acc : float
        Dual-accelerometer tilt (5.5) of the last sample in rad.
    u : float
        Motor command applied in V (0 when disarmed).
    armed : bool
    mode : Mode
    flags : StateFlag
    cycles_angle, cycles_filter, cycles_control : int
        CPU cycles of the last sample's dual-accelerometer angle, filter step and control
        step (Timer1; 0xFFFF: 65536 or more; 0 from a virtual device).
    """

    seq: int
    theta: float
    bias: float
    rate: float
    theta_acc: float
    u: float
    armed: bool
    mode: Mode
    flags: StateFlag
    cycles_angle: int
    cycles_filter: int
    cycles_control: int

    @classmethod
    def from_payload(cls, payload: bytes) -> DeviceState:
        """Decode a STATE payload (31 bytes).

        Parameters
        ----------
        payload : bytes
            The frame's payload.
        """
        v = _unpack(STATE_FMT, payload, "STATE")
        if v[7] not in Mode._value2member_map_:
            raise FrameError(
                "bad value",
                f"STATE mode byte {v[7]} is not an estimator mode "
                f"({', '.join(f'{m.value} {m.name.lower()}' for m in Mode)})",
            )
        return cls(
            v[0], v[1], v[2], v[3], v[4], v[5], bool(v[6]), Mode(v[7]), StateFlag(v[8]), *v[9:]
        )

    def payload(self) -> bytes:
        """The 31-byte payload."""
        return struct.pack(
            STATE_FMT, self.seq & 0xFFFF, self.theta, self.bias, self.rate, self.theta_acc,
            self.u, int(self.armed), int(self.mode), int(self.flags), self.cycles_angle,
            self.cycles_filter, self.cycles_control,
        )  # fmt: skip

    @property
    def initialized(self) -> bool:
        """The estimator has seen its first accelerometer angle."""
        return bool(self.flags & StateFlag.INITIALIZED)


@dataclass(frozen=True)
class DeviceErrorReport:
    """An ERROR frame: ``code`` and the frame type it concerns (``detail``)."""

    code: ErrorCode
    detail: int

    @classmethod
    def from_payload(cls, payload: bytes) -> DeviceErrorReport:
        """Decode an ERROR payload (2 bytes).

        Parameters
        ----------
        payload : bytes
            The frame's payload.
        """
        code, detail = _unpack(ERROR_FMT, payload, "ERROR")
        if code not in ErrorCode._value2member_map_:
            raise FrameError("bad value", f"ERROR code {code} is not one the protocol defines")
        return cls(ErrorCode(code), detail)

    def payload(self) -> bytes:
        """The 2-byte payload."""
        return struct.pack(ERROR_FMT, int(self.code), self.detail)
