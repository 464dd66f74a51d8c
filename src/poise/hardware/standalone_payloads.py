"""Payloads of the standalone mode's frames and of the calibration frames: TELEMETRY (the
loop's state, unsolicited) and SET_CALIB / CALIB (an IMU calibration triad kept in the
EEPROM), in SI units (:mod:`poise.hardware.protocol` re-exports them).
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

from poise.errors import PoiseError
from poise.hardware.framing import FrameError, Mode, StateFlag
from poise.hardware.payloads import _check_finite, _unpack

__all__ = [
    "TELEMETRY_FMT", "Telemetry", "CALIB_FMT", "CalibTriad", "CAL_TRIADS", "CAL_MATRIX_MAX",
]  # fmt: skip

TELEMETRY_FMT = "<H6fiBBBB8H"
CALIB_FMT = "<BB12f"  # CALIB; SET_CALIB is the same without the source byte
#: The firmware's calibration triads, by index: IMU 1's accelerometer, IMU 2's (its matrix
#: including the alignment into IMU 1's frame), IMU 1's gyroscope.
CAL_TRIADS = ("acc1", "acc2", "gyr")
#: The largest ``|entry|`` of a calibration matrix SET_CALIB accepts (``POISE_CAL_MATRIX_MAX``).
CAL_MATRIX_MAX = 10.0


@dataclass(frozen=True)
class Telemetry:
    """A TELEMETRY frame (standalone mode, unsolicited): the loop's state after a step.

    Attributes
    ----------
    tick : int
        Loop steps with good IMU data since SET_SOURCE (mod 2¹⁶).
    theta, bias, rate, theta_acc : float
        Estimates as in :class:`DeviceState` (rad, rad/s, rad/s, rad).
    u : float
        Motor command applied in V (0 when disarmed).
    wheel_speed : float
        Wheel speed from the encoder, count difference over the period, rad/s.
    encoder_count : int
        The encoder's signed count (4× decoding).
    armed : bool
    mode : Mode
    flags : StateFlag
    last_error : int
        The last fault's :class:`ErrorCode` value, 0 for none.
    overruns : int
        Loop periods that ended while a step still ran, since the loop started.
    cycles_imu : int
        CPU cycles of the two 14-byte burst reads (TWI, 400 kHz).
    cycles_filter, cycles_control : int
        Cycles of the filter step and of the LQR step.
    cycles_loop, cycles_loop_max : int
        Cycles of the whole step (encoder, IMUs, angle, filter, LQR, motor), last and
        largest since the loop started (interrupts that came during it included).
    encoder_errors : int
        Invalid encoder transitions (both channels changed between two interrupts).
    cycles_angle : int
        Cycles of the SI conversion with the calibration and the dual-accelerometer angle.
    """

    tick: int
    theta: float
    bias: float
    rate: float
    theta_acc: float
    u: float
    wheel_speed: float
    encoder_count: int
    armed: bool
    mode: Mode
    flags: StateFlag
    last_error: int
    overruns: int
    cycles_imu: int
    cycles_filter: int
    cycles_control: int
    cycles_loop: int
    cycles_loop_max: int
    encoder_errors: int
    cycles_angle: int

    @classmethod
    def from_payload(cls, payload: bytes) -> Telemetry:
        """Decode a TELEMETRY payload (50 bytes).

        Parameters
        ----------
        payload : bytes
            The frame's payload.
        """
        v = _unpack(TELEMETRY_FMT, payload, "TELEMETRY")
        if v[9] not in Mode._value2member_map_:
            raise FrameError("bad value", f"TELEMETRY mode byte {v[9]} is not an estimator mode")
        return cls(*v[:8], bool(v[8]), Mode(v[9]), StateFlag(v[10]), *v[11:])


@dataclass(frozen=True)
class CalibTriad:
    """One calibration triad of the firmware (SET_CALIB / CALIB): ``calibrated = M (raw − b)``.

    Attributes
    ----------
    triad : int
        0 IMU 1's accelerometer, 1 IMU 2's (aligned into IMU 1's frame), 2 IMU 1's gyroscope
        (:data:`CAL_TRIADS`).
    bias : tuple of float
        ``b``, 3 values in m/s² (accelerometers) or rad/s (gyroscope); at most the SENSOR
        limits (1000 m/s², 100 rad/s) in magnitude.
    matrix : tuple of float
        ``M`` row-major, 9 values, each at most :data:`CAL_MATRIX_MAX` in magnitude.
    from_eeprom : bool
        In a CALIB reply: the values come from the EEPROM record (True) or from the build's
        ``calib.h`` (False).
    """

    triad: int
    bias: tuple[float, float, float]
    matrix: tuple[float, ...]
    from_eeprom: bool = False

    def __post_init__(self) -> None:
        if self.triad not in (0, 1, 2):
            raise PoiseError(f"triad must be 0 (acc1), 1 (acc2) or 2 (gyr); got {self.triad!r}")
        if len(self.bias) != 3 or len(self.matrix) != 9:
            raise PoiseError("a calibration triad has 3 bias values and 9 matrix entries")

    def payload(self) -> bytes:
        """The 49-byte SET_CALIB payload."""
        values = (*self.bias, *self.matrix)
        _check_finite(tuple(map(float, values)), "CalibTriad")
        return struct.pack("<B12f", self.triad, *values)

    @classmethod
    def from_payload(cls, payload: bytes) -> CalibTriad:
        """Decode a CALIB payload (50 bytes).

        Parameters
        ----------
        payload : bytes
            The frame's payload.
        """
        v = _unpack(CALIB_FMT, payload, "CALIB")
        if v[0] > 2:
            raise FrameError("bad value", f"CALIB triad {v[0]} is not 0, 1 or 2")
        return cls(v[0], tuple(v[2:5]), tuple(v[5:14]), bool(v[1]))
