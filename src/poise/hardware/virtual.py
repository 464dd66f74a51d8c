"""A pure-Python model of the poise firmware: the same frames in, the same frames out.

:class:`FirmwareModel` parses the byte stream with the firmware's state machine and runs the
firmware's cycle on every SENSOR frame — dual-accelerometer tilt (5.5), the thesis's Kalman
filter on [θ, bias] (5.6–5.9) or the complementary filter (3.39), LQR ``u = −K x`` saturated
— with the arming rules of ``firmware/src/arming.c`` and ``commands.c``. It computes in double
precision (the firmware in float32: results agree to float32 rounding) and reports zero cycle
counts.
:class:`poise.hardware.VirtualDevice` talks to it; use it where avr-gcc/simavr are missing.
"""

from __future__ import annotations

import math
import struct

import numpy as np
from numpy.typing import ArrayLike

from poise.fusion.kalman1d import THESIS_ACC_ANGLE_VAR, THESIS_GYRO_VAR
from poise.hardware.payloads import MU_GAP, PARAM_LIMITS, SENSOR_LIMITS
from poise.hardware.protocol import (
    MAX_PAYLOAD,
    START,
    DeviceErrorReport,
    DeviceGains,
    DeviceParams,
    DeviceState,
    ErrorCode,
    KalmanGain,
    Mode,
    MsgType,
    SensorSample,
    StateFlag,
    crc16,
    encode_frame,
)
from poise.hardware.standalone_payloads import CAL_MATRIX_MAX, CALIB_FMT

__all__ = ["FirmwareModel", "default_params", "KF_P0_THETA", "KF_P0_BIAS"]

#: Initial Kalman covariance: θ std π rad, bias std 0.035 rad/s (ThetaBiasKFParams defaults).
KF_P0_THETA = math.pi**2
KF_P0_BIAS = 0.035**2

_EXPECTED_LEN = {
    MsgType.SENSOR: 24, MsgType.ARM: 0, MsgType.DISARM: 0, MsgType.SET_MODE: 1,
    MsgType.SET_PARAMS: 28, MsgType.GET_STATE: 0, MsgType.RESET: 0, MsgType.GET_PARAMS: 0,
    MsgType.SET_GAINS: 16, MsgType.GET_GAINS: 0, MsgType.SET_KF_GAIN: 8, MsgType.GET_KF_GAIN: 0,
    MsgType.SET_SOURCE: 2, MsgType.SET_CALIB: 49, MsgType.GET_CALIB: 1, MsgType.CLEAR_CALIB: 0,
}  # fmt: skip
_IDENTITY_TRIAD = ((0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0))
#: The I²C address of IMU 1: the model has no bus, so standalone mode fails as on a board
#: with no IMU (the firmware's ERROR I2C_NACK for address 0x68).
_IMU1_ADDR = 0x68


def default_params(dt: float = 0.01, mu: float = 0.1251 / 0.03) -> DeviceParams:
    """The firmware's compile-time defaults (``firmware/src/config.h``).

    Kalman: the thesis's ``Q = Δt σ²_gyro I`` and ``R = 0.1442 (°)²``
    (:meth:`poise.fusion.ThetaBiasKFParams.thesis`); complementary ``c = 0.97``;
    ``μ = 0.1251/0.03`` (thesis prototype); fall limit 30°.

    Parameters
    ----------
    dt : float, default 0.01
        Sample period in s (the LQR header's).
    mu : float, default 4.17
        ``d1 / d2``.

    Returns
    -------
    DeviceParams
    """
    return DeviceParams(
        dt=dt, q_theta=THESIS_GYRO_VAR * dt, q_bias=THESIS_GYRO_VAR * dt, r=THESIS_ACC_ANGLE_VAR,
        comp_gain=0.97, mu=mu, fall_limit=math.radians(30.0),
    )  # fmt: skip


#: ``POISE_DEFAULT_KSS_*`` of ``firmware/src/config.h``: the steady-state gain of
#: :func:`default_params` (a test checks them against the Riccati solution).
DEFAULT_KF_GAIN = KalmanGain(0.0946111407, -0.0855626483).as_float32()
#: ``POISE_KSS_BIAS_MAX``: the largest ``|k_bias|`` SET_KF_GAIN accepts, 1/s.
KSS_BIAS_MAX = 100.0


def _f32(x: float) -> float:
    return float(np.float32(x))


def _params_valid(p: DeviceParams) -> bool:
    """As the firmware's ``params_valid``: :data:`PARAM_LIMITS` compared in float32."""
    lim = {k: (_f32(lo), _f32(hi)) for k, (lo, hi) in PARAM_LIMITS.items()}
    v = {f: _f32(getattr(p, f)) for f in PARAM_LIMITS}
    if not all(math.isfinite(x) for x in v.values()):
        return False
    inside = all(lim[f][0] <= v[f] <= lim[f][1] for f in v)
    return (
        inside and v["r"] > 0 and v["comp_gain"] < 1 and v["fall_limit"] > 0
        and abs(_f32(1.0 - v["mu"])) >= _f32(MU_GAP)
    )  # fmt: skip


class FirmwareModel:
    """The firmware as a byte-stream transformer: :meth:`feed` bytes, get the reply bytes.

    Parameters
    ----------
    K : array_like, shape (3,) or (1, 3)
        LQR gain on ``[θ, θ̇, φ̇]`` (the firmware's ``POISE_LQR_K``).
    u_max : float
        Saturation of ``u`` in V (``POISE_LQR_U_MAX``): also the most SET_GAINS may ask for.
    params : DeviceParams, optional
        Start-up parameters; default :func:`default_params`.
    """

    def __init__(self, K: ArrayLike, u_max: float, params: DeviceParams | None = None) -> None:
        self.K = np.asarray(K, dtype=np.float64).reshape(-1)
        if self.K.shape != (3,):
            raise ValueError(f"K must hold 3 gains; got shape {np.shape(K)}")
        self.u_max = float(u_max)
        self.u_supply = self.u_max  # the compile-time limit
        #: The ``kalman_ss`` mode's gain: the firmware's compile-time one (config.h) until set.
        self.kf_gain = DEFAULT_KF_GAIN
        #: SET_CALIB's triads (bias, matrix), as the firmware's RAM copy; identity (calib.h).
        self.calib = [_IDENTITY_TRIAD] * 3
        self.calib_stored = False
        self.params = (default_params() if params is None else params).as_float32()
        self.mode = Mode.KALMAN
        self.armed = False
        self.flags = StateFlag(0)
        self.seq = 0
        self._reply_tag = 0
        self._parser_reset()
        self._reset_estimator()

    # ------------------------------------------------------------------ state
    def _reset_estimator(self) -> None:
        self.kf = [0.0, 0.0, KF_P0_THETA, 0.0, KF_P0_BIAS]  # θ, b, p00, p01, p11
        self.kf_init = False
        self.cf_theta, self.cf_init = 0.0, False
        self.theta = self.bias = self.rate = self.theta_acc = 0.0
        self.u = 0.0
        self.flags &= ~(StateFlag.INITIALIZED | StateFlag.ACC_INVALID | StateFlag.SATURATED)

    def _initialized(self) -> bool:
        return self.cf_init if self.mode == Mode.COMPLEMENTARY else self.kf_init

    def _disarm(self) -> None:
        self.armed = False
        self.u = 0.0

    def state(self) -> DeviceState:
        """The current state, as a STATE frame would carry it."""
        return DeviceState(
            self.seq, self.theta, self.bias, self.rate, self.theta_acc, self.u, self.armed,
            self.mode, self.flags, 0, 0, 0,
        )  # fmt: skip

    # ------------------------------------------------------------------ algorithms
    def _angle(self, s: SensorSample) -> tuple[float, bool]:
        mu = self.params.mu
        k = 1.0 / (1.0 - mu)
        gx = (s.acc1_x - mu * s.acc2_x) * k
        gz = (s.acc1_z - mu * s.acc2_z) * k
        if gx == 0.0 and gz == 0.0:
            return self.theta_acc, False
        return math.atan2(-gx, gz), True

    def _kalman(self, w: float, z: float, valid: bool) -> None:
        p, h = self.params, self.params.dt
        th, b, p00, p01, p11 = self.kf
        th += h * (w - b)
        p00 = p00 - 2.0 * h * p01 + h * h * p11 + p.q_theta
        p01 = p01 - h * p11
        p11 = p11 + p.q_bias
        if valid:
            if self.kf_init:
                y = z - th
                s = p00 + p.r
                k0, k1 = p00 / s, p01 / s
                th += k0 * y
                b += k1 * y
                a = 1.0 - k0
                p00, p01, p11 = (
                    a * a * p00 + k0 * k0 * p.r,
                    a * (p01 - k1 * p00) + k0 * k1 * p.r,
                    k1 * k1 * p00 - 2.0 * k1 * p01 + p11 + k1 * k1 * p.r,
                )
            else:
                th, p00, p01, self.kf_init = z, p.r, 0.0, True
        self.kf = [th, b, p00, p01, p11]

    def _kalman_ss(self, w: float, z: float, valid: bool) -> None:
        """The firmware's ``kalman_ss_step``: the fixed gain :attr:`kf_gain`, no covariance."""
        th, b = self.kf[0], self.kf[1]
        th += self.params.dt * (w - b)
        if valid:
            if self.kf_init:
                y = z - th
                th += self.kf_gain.k_theta * y
                b += self.kf_gain.k_bias * y
            else:
                th, self.kf_init = z, True
        self.kf[0], self.kf[1] = th, b

    def _complementary(self, w: float, z: float, valid: bool) -> None:
        self.cf_theta += self.params.dt * w
        if valid:
            if self.cf_init:
                self.cf_theta += (1.0 - self.params.comp_gain) * (z - self.cf_theta)
            else:
                self.cf_theta, self.cf_init = z, True

    def _sensor(self, s: SensorSample) -> bytes:
        values = (s.gyro, s.acc1_x, s.acc1_z, s.acc2_x, s.acc2_z, s.wheel_speed)
        if not all(abs(v) <= _f32(m) for v, m in zip(values, SENSOR_LIMITS, strict=True)):
            self._disarm()
            return self._error(ErrorCode.BAD_VALUE, MsgType.SENSOR)
        self.seq = (self.seq + 1) & 0xFFFF
        z, valid = self._angle(s)
        self.theta_acc = z
        if self.mode in (Mode.KALMAN, Mode.KALMAN_SS):
            (self._kalman if self.mode == Mode.KALMAN else self._kalman_ss)(s.gyro, z, valid)
            self.theta, self.bias = self.kf[0], self.kf[1]
        else:
            self._complementary(s.gyro, z, valid)
            self.theta, self.bias = self.cf_theta, 0.0
        self.rate = s.gyro - self.bias
        u = -float(self.K @ np.array([self.theta, self.rate, s.wheel_speed]))
        sat = not abs(u) <= self.u_max
        u = 0.0 if math.isnan(u) else max(-self.u_max, min(self.u_max, u))
        flags = self.flags & StateFlag.FELL
        if self._initialized():
            flags |= StateFlag.INITIALIZED
        if not valid:
            flags |= StateFlag.ACC_INVALID
        if sat:
            flags |= StateFlag.SATURATED
        self.flags = flags
        if self.armed and not abs(self.theta) <= self.params.fall_limit:
            self._disarm()
            self.flags |= StateFlag.FELL
        self.u = u if self.armed else 0.0
        return self._state_frame()

    # ------------------------------------------------------------------ frames
    # every reply carries the tag of the frame it answers (0 for a frame that failed to parse)
    def _state_frame(self) -> bytes:
        return encode_frame(MsgType.STATE, self.state().payload(), self._reply_tag)

    def _params_frame(self) -> bytes:
        return encode_frame(MsgType.PARAMS, self.params.payload(), self._reply_tag)

    def _kf_gain_frame(self) -> bytes:
        return encode_frame(MsgType.KF_GAIN, self.kf_gain.payload(), self._reply_tag)

    def _gains_frame(self) -> bytes:
        g = DeviceGains.from_k(self.K, self.u_max)
        return encode_frame(MsgType.GAINS, g.payload(), self._reply_tag)

    def _calib_frame(self, i: int) -> bytes:
        b, m = self.calib[i]
        payload = struct.pack(CALIB_FMT, i, int(self.calib_stored), *b, *m)
        return encode_frame(MsgType.CALIB, payload, self._reply_tag)

    def _error(self, code: ErrorCode, detail: int) -> bytes:
        payload = DeviceErrorReport(code, int(detail)).payload()
        return encode_frame(MsgType.ERROR, payload, self._reply_tag)

    def _handle(self, t: int, payload: bytes) -> bytes:
        if t not in _EXPECTED_LEN:
            return self._error(ErrorCode.UNKNOWN_TYPE, t)
        if len(payload) != _EXPECTED_LEN[MsgType(t)]:
            return self._error(ErrorCode.BAD_LENGTH, t)
        if t == MsgType.SENSOR:
            return self._sensor(SensorSample.from_payload(payload))
        if t == MsgType.ARM:
            if not self._initialized() or not abs(self.theta) <= self.params.fall_limit:
                return self._error(ErrorCode.ARM_REFUSED, t)
            self.armed = True
            self.flags &= ~StateFlag.FELL
        elif t == MsgType.DISARM:
            self._disarm()
        elif t == MsgType.SET_MODE:
            if self.armed:
                return self._error(ErrorCode.ARMED, t)
            if payload[0] > Mode.KALMAN_SS:
                return self._error(ErrorCode.BAD_VALUE, t)
            self.mode = Mode(payload[0])
            self._reset_estimator()
        elif t == MsgType.SET_PARAMS:
            if self.armed:
                return self._error(ErrorCode.ARMED, t)
            p = DeviceParams.from_payload(payload)
            if not _params_valid(p):
                return self._error(ErrorCode.BAD_VALUE, t)
            self.params = p
            self._reset_estimator()
            return self._params_frame()
        elif t == MsgType.GET_PARAMS:
            return self._params_frame()
        elif t == MsgType.SET_GAINS:
            if self.armed:
                return self._error(ErrorCode.ARMED, t)
            g = DeviceGains.from_payload(payload)
            if not (all(map(math.isfinite, g.K)) and 0.0 < g.u_max <= self.u_supply):
                return self._error(ErrorCode.BAD_VALUE, t)
            self.K, self.u_max = np.array(g.K), g.u_max
            return self._gains_frame()
        elif t == MsgType.GET_GAINS:
            return self._gains_frame()
        elif t == MsgType.SET_KF_GAIN:
            if self.armed:
                return self._error(ErrorCode.ARMED, t)
            g = KalmanGain.from_payload(payload)
            if not (0.0 < g.k_theta < 1.0 and abs(g.k_bias) <= KSS_BIAS_MAX):
                return self._error(ErrorCode.BAD_VALUE, t)
            self.kf_gain = g
            self._reset_estimator()
            return self._kf_gain_frame()
        elif t == MsgType.GET_KF_GAIN:
            return self._kf_gain_frame()
        elif t == MsgType.SET_CALIB:  # kept as the firmware keeps it (the model has no use)
            if self.armed:
                return self._error(ErrorCode.ARMED, t)
            v = struct.unpack("<B12f", payload)
            lim = (1000.0 if v[0] < 2 else 100.0,) * 3 + (CAL_MATRIX_MAX,) * 9
            if v[0] > 2 or not all(abs(x) <= m for x, m in zip(v[1:], lim, strict=True)):
                return self._error(ErrorCode.BAD_VALUE, t)
            self.calib[v[0]] = (tuple(v[1:4]), tuple(v[4:13]))
            self.calib_stored = True
            return self._calib_frame(v[0])
        elif t == MsgType.GET_CALIB:
            if payload[0] > 2:
                return self._error(ErrorCode.BAD_VALUE, t)
            return self._calib_frame(payload[0])
        elif t == MsgType.CLEAR_CALIB:
            if self.armed:
                return self._error(ErrorCode.ARMED, t)
            self.calib = [_IDENTITY_TRIAD] * 3
            self.calib_stored = False
        elif t == MsgType.SET_SOURCE:
            if self.armed:
                return self._error(ErrorCode.ARMED, t)
            if payload[0] > 1 or (payload[0] == 1 and _f32(self.params.dt) < _f32(1e-3)):
                return self._error(ErrorCode.BAD_VALUE, t)
            if payload[0] == 1:  # no sensors here: as the firmware with an empty bus
                return self._error(ErrorCode.I2C_NACK, _IMU1_ADDR)
            self._reset_estimator()
        elif t == MsgType.RESET:
            self._disarm()
            self._reset_estimator()
            self.flags = StateFlag(0)
            self.seq = 0
        return self._state_frame()

    def _parser_reset(self) -> None:
        self._pstate = 0  # 0 start, 1 type, 2 len, 3 tag, 4 payload, 5 crc0, 6 crc1
        self._ptype = 0
        self._plen = 0
        self._ptag = 0
        self._payload = bytearray()
        self._crc_rx = 0

    def feed(self, data: bytes) -> bytes:
        """Process received bytes as the firmware's parser does; return the reply bytes.

        Parameters
        ----------
        data : bytes
            Bytes from the host (any split into calls).

        Returns
        -------
        bytes
            The frames the firmware would send, concatenated.
        """
        out = bytearray()
        for b in bytes(data):
            st = self._pstate
            if st == 0:
                if b == START:
                    self._pstate = 1
            elif st == 1:
                self._ptype, self._pstate = b, 2
            elif st == 2:
                self._plen = b
                if b > MAX_PAYLOAD:
                    self._reply_tag = 0
                    out += self._error(ErrorCode.BAD_LENGTH, self._ptype)
                    self._parser_reset()
                    continue
                self._payload = bytearray()
                self._pstate = 3
            elif st == 3:
                self._ptag = b
                self._pstate = 4 if self._plen else 5
            elif st == 4:
                self._payload.append(b)
                if len(self._payload) == self._plen:
                    self._pstate = 5
            elif st == 5:
                self._crc_rx, self._pstate = b, 6
            else:
                rx = self._crc_rx | (b << 8)
                t, tag, payload = self._ptype, self._ptag, bytes(self._payload)
                self._parser_reset()
                if rx != crc16(bytes((t, len(payload), tag)) + payload):
                    self._reply_tag = 0  # a corrupt frame's tag cannot be trusted
                    out += self._error(ErrorCode.BAD_CRC, t)
                else:
                    self._reply_tag = tag
                    out += self._handle(t, payload)
        return bytes(out)
