"""The firmware's commands as methods: :class:`DeviceCommands`, a base of
:class:`~poise.hardware.Device`.

Each method sends one request frame (``firmware/PROTOCOL.md``) through the device's
tag-matched :meth:`~poise.hardware.Device.request` machinery and decodes its reply; a
malformed reply raises :class:`~poise.hardware.DeviceError`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, TypeVar

from poise.hardware.errors import DeviceError
from poise.hardware.framing import type_name
from poise.hardware.protocol import (
    CalibTriad,
    DeviceGains,
    DeviceParams,
    DeviceState,
    Frame,
    FrameError,
    KalmanGain,
    Mode,
    MsgType,
    Source,
)

__all__ = ["DeviceCommands"]

_T = TypeVar("_T")


def decode_reply(kind: type[_T], frame: Frame) -> _T:
    """``kind.from_payload`` of a reply, or :class:`DeviceError` naming the reply's type
    (a CRC-valid but malformed reply)."""
    try:
        return kind.from_payload(frame.payload)  # type: ignore[attr-defined]
    except FrameError as exc:
        raise DeviceError(
            f"malformed {type_name(frame.type)} reply from the device: {exc}"
        ) from None


class DeviceCommands:
    """GET_STATE, ARM, DISARM, SET_MODE, SET/GET_PARAMS, SET/GET_GAINS and RESET.

    Mixed into :class:`~poise.hardware.Device`, which provides ``_ask`` (send a request, wait
    for the reply with its tag) and ``_state_of`` (decode a STATE and record it).
    """

    if TYPE_CHECKING:

        def _ask(self, msg_type: int, payload: bytes, expect: MsgType, tag: int = 0) -> Frame: ...

        def _state_of(self, frame: Frame) -> DeviceState: ...

    def get_state(self) -> DeviceState:
        """The current state (no cycle is run)."""
        return self._state_of(self._ask(MsgType.GET_STATE, b"", MsgType.STATE))

    def arm(self) -> DeviceState:
        """Enable the motor output; refused (DeviceError ARM_REFUSED) before the estimator has
        an angle or beyond the fall limit.

        Raises
        ------
        DeviceTimeout
            No reply carrying this request's tag: whether the device is armed is unknown
            (:attr:`armed` is None), never taken from an earlier reply.
        """
        return self._state_of(self._ask(MsgType.ARM, b"", MsgType.STATE))

    def disarm(self) -> DeviceState:
        """Motor output to 0."""
        return self._state_of(self._ask(MsgType.DISARM, b"", MsgType.STATE))

    def set_mode(self, mode: Mode | str) -> DeviceState:
        """Select the estimator (``"kalman"`` or ``"complementary"``) and reset it; disarmed only.

        Parameters
        ----------
        mode : Mode or {"kalman", "complementary", "kalman_ss"}
            The estimator.

        Returns
        -------
        DeviceState

        Raises
        ------
        DeviceError
            ARMED if the device is armed.
        """
        m = Mode[mode.upper().replace("-", "_")] if isinstance(mode, str) else Mode(mode)
        return self._state_of(self._ask(MsgType.SET_MODE, bytes([m]), MsgType.STATE))

    def set_params(self, params: DeviceParams) -> DeviceParams:
        """Replace the run-time parameters (disarmed only; resets the estimator).

        Parameters
        ----------
        params : DeviceParams
            The new values (sent as float32).

        Returns
        -------
        DeviceParams
            As stored (float32).

        Raises
        ------
        DeviceError
            ARMED, or BAD_VALUE for out-of-range values.
        """
        f = self._ask(MsgType.SET_PARAMS, params.payload(), MsgType.PARAMS)
        return decode_reply(DeviceParams, f)

    def set_source(self, source: Source | str, telemetry_div: int = 10) -> DeviceState:
        """Select where the sensor samples come from: the host or the firmware's own sensors.

        Parameters
        ----------
        source : Source or {"host", "standalone"}
            ``standalone``: the firmware starts its IMUs (WHO_AM_I, ranges), its encoder and
            its timer-driven loop at the period ``dt`` of its parameters; ``host``: SENSOR
            frames, one cycle each (the default at power-up).
        telemetry_div : int, default 10
            Standalone: a TELEMETRY frame every ``telemetry_div`` loop steps (0: none), 0 … 255.

        Returns
        -------
        DeviceState

        Raises
        ------
        DeviceError
            ARMED while armed; BAD_VALUE for a ``dt`` below 1 ms in standalone mode; an I²C
            code (I2C_NACK, I2C_STUCK, IMU_MISSING …) if an IMU does not start.
        ValueError
            ``telemetry_div`` outside 0 … 255, or an unknown source name.
        """
        s = Source[source.upper()] if isinstance(source, str) else Source(source)
        if not (isinstance(telemetry_div, int) and 0 <= telemetry_div <= 255):
            raise ValueError(f"telemetry_div must be an integer 0 ... 255; got {telemetry_div!r}")
        payload = bytes([int(s), telemetry_div])
        return self._state_of(self._ask(MsgType.SET_SOURCE, payload, MsgType.STATE))

    def set_calib(self, triad: CalibTriad) -> CalibTriad:
        """Replace one IMU calibration triad and keep it in the EEPROM (host mode, disarmed).

        The standalone mode applies it from the next SET_SOURCE on, and after a power cycle
        (the EEPROM record has a CRC; a bad one falls back to the build's ``calib.h``).

        Parameters
        ----------
        triad : CalibTriad
            Index, bias and matrix (sent as float32).

        Returns
        -------
        CalibTriad
            As stored (``from_eeprom`` True).

        Raises
        ------
        DeviceError
            ARMED; WRONG_SOURCE in standalone mode (the EEPROM write would stall the loop);
            BAD_VALUE for a value out of range.
        """
        return decode_reply(
            CalibTriad, self._ask(MsgType.SET_CALIB, triad.payload(), MsgType.CALIB)
        )

    def get_calib(self, triad: int) -> CalibTriad:
        """The calibration triad ``triad`` (0 acc1, 1 acc2, 2 gyr) the driver applies.

        Parameters
        ----------
        triad : int
            0, 1 or 2.
        """
        return decode_reply(
            CalibTriad, self._ask(MsgType.GET_CALIB, bytes([triad & 0xFF]), MsgType.CALIB)
        )

    def clear_calib(self) -> DeviceState:
        """Erase the EEPROM calibration: back to the build's ``calib.h`` (host mode, disarmed)."""
        return self._state_of(self._ask(MsgType.CLEAR_CALIB, b"", MsgType.STATE))

    def get_params(self) -> DeviceParams:
        """The run-time parameters."""
        f = self._ask(MsgType.GET_PARAMS, b"", MsgType.PARAMS)
        return decode_reply(DeviceParams, f)

    def set_gains(self, gains: DeviceGains) -> DeviceGains:
        """Replace the LQR law's gains and saturation (disarmed only).

        Parameters
        ----------
        gains : DeviceGains
            ``K`` on ``[θ, θ̇, φ̇]`` and ``u_max`` in V (sent as float32; ``u_max`` at most the
            firmware's compile-time limit).

        Returns
        -------
        DeviceGains
            As stored (float32).

        Raises
        ------
        DeviceError
            ARMED, or BAD_VALUE for a non-finite gain or ``u_max`` out of range.
        """
        return decode_reply(
            DeviceGains, self._ask(MsgType.SET_GAINS, gains.payload(), MsgType.GAINS)
        )

    def get_gains(self) -> DeviceGains:
        """The LQR law's gains and saturation in use."""
        return decode_reply(DeviceGains, self._ask(MsgType.GET_GAINS, b"", MsgType.GAINS))

    def set_kf_gain(self, gain: KalmanGain) -> KalmanGain:
        """Replace the steady-state Kalman gain of the ``kalman_ss`` mode (disarmed only).

        The firmware does not derive it from its parameters: after :meth:`set_params`, send
        ``KalmanGain.for_params(params)`` to keep the two consistent. Resets the estimator.

        Parameters
        ----------
        gain : KalmanGain
            ``0 < k_theta < 1``, ``|k_bias| ≤ 100`` (sent as float32).

        Returns
        -------
        KalmanGain
            As stored (float32).

        Raises
        ------
        DeviceError
            ARMED, or BAD_VALUE for a gain out of range.
        """
        f = self._ask(MsgType.SET_KF_GAIN, gain.payload(), MsgType.KF_GAIN)
        return decode_reply(KalmanGain, f)

    def get_kf_gain(self) -> KalmanGain:
        """The steady-state Kalman gain in use."""
        return decode_reply(KalmanGain, self._ask(MsgType.GET_KF_GAIN, b"", MsgType.KF_GAIN))

    def reset(self) -> DeviceState:
        """Disarm, reset the estimator, the flags and the sample counter."""
        return self._state_of(self._ask(MsgType.RESET, b"", MsgType.STATE))
