"""Hardware link to the poise firmware: frame protocol; serial, simulated and virtual devices.

- :mod:`~poise.hardware.protocol`: frames (start byte, type, length, payload, CRC-16) and
  their payloads, :class:`FrameError`, a stream decoder.
- :mod:`~poise.hardware.base`: :class:`Device`, requests and replies matched by tag, the
  link counters (:mod:`~poise.hardware.linkstats`).
- :mod:`~poise.hardware.device`: :class:`SimulatedDevice` (the AVR firmware on simavr, via
  the ``firmware/sim`` harness) and :class:`VirtualDevice` (a pure-Python model of it).
- :mod:`~poise.hardware.virtual`: that model, :class:`FirmwareModel`.
- :mod:`~poise.hardware.build`: building the firmware (``make``), the toolchain check.
- :mod:`~poise.hardware.link`: :class:`SerialDevice`, a real board over its serial port
  (pyserial; the Arduino UNO's USB serial at 1 Mbaud, ``firmware/PROTOCOL.md``), with the
  same API; it waits out the UNO's auto-reset and never arms by itself.
- :mod:`~poise.hardware.pty_server`: :class:`PtyFirmwareServer`, a firmware served on a
  pseudo-terminal, to test serial hosts without a board (POSIX).
- :mod:`~poise.hardware.sil`: software (or hardware) in the loop, the twin's plant with the
  firmware; estimation only (device never armed) for a real board without ``--arm``.
- :mod:`~poise.hardware.cycles`: the firmware's cycle cost per step from its Timer1 counts.
- :mod:`~poise.hardware.fil`: firmware in the loop: the firmware in standalone mode on
  simavr, reading simulated IMUs over I²C and an encoder, driving the twin's plant by PWM.
- :mod:`~poise.hardware.calib_header`: a calibration file as the firmware's ``calib.h``.

Command line: ``poise firmware build | bench | sil | monitor``.
"""

from poise.hardware.base import Device, DeviceError, DeviceTimeout
from poise.hardware.build import (
    FirmwareBuild,
    FirmwareSize,
    ToolchainMissingError,
    build_firmware,
    firmware_dir,
    firmware_size,
    read_lqr_header,
    toolchain_problem,
)
from poise.hardware.device import SimulatedDevice, VirtualDevice
from poise.hardware.link import DisarmUnconfirmedWarning, SerialDevice, list_serial_ports
from poise.hardware.linkstats import LatencyHistogram, LinkStats
from poise.hardware.protocol import (
    PROTOCOL_VERSION,
    CalibTriad,
    DeviceErrorReport,
    DeviceGains,
    DeviceParams,
    DeviceState,
    ErrorCode,
    Frame,
    FrameDecoder,
    FrameError,
    KalmanGain,
    Mode,
    MsgType,
    SensorSample,
    Source,
    StateFlag,
    Telemetry,
    crc16,
    decode_frame,
    encode_frame,
)
from poise.hardware.pty_server import PtyFirmwareServer
from poise.hardware.virtual import FirmwareModel, default_params

__all__ = [
    "Device", "LinkStats", "LatencyHistogram", "PROTOCOL_VERSION",
    "DeviceError", "DeviceTimeout", "FirmwareBuild", "FirmwareSize", "SimulatedDevice",
    "SerialDevice", "DisarmUnconfirmedWarning", "PtyFirmwareServer", "list_serial_ports",
    "ToolchainMissingError",
    "VirtualDevice", "build_firmware", "firmware_dir", "firmware_size",
    "read_lqr_header", "toolchain_problem", "DeviceErrorReport", "DeviceGains", "DeviceParams",
    "DeviceState", "KalmanGain",
    "ErrorCode", "Frame", "FrameDecoder", "FrameError", "Mode", "MsgType", "SensorSample",
    "StateFlag", "Source", "Telemetry", "CalibTriad", "crc16", "decode_frame", "encode_frame",
    "FirmwareModel", "default_params",
]  # fmt: skip
