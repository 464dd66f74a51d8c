"""Hardware link to the poise firmware: frame protocol, simulated and virtual devices.

- :mod:`~poise.hardware.protocol`: frames (start byte, type, length, payload, CRC-16) and
  their payloads, :class:`FrameError`, a stream decoder.
- :mod:`~poise.hardware.device`: :class:`SimulatedDevice` (the AVR firmware on simavr, via
  the ``firmware/sim`` harness) and :class:`VirtualDevice` (a pure-Python model of it).
- :mod:`~poise.hardware.virtual`: that model, :class:`FirmwareModel`.
- :mod:`~poise.hardware.build`: building the firmware (``make``), the toolchain check.
- :mod:`~poise.hardware.sil`: software in the loop, the twin's plant with the firmware.

No serial link module: pyserial is not a dependency of poise. A real board speaks the same
frames over its USB serial port at 1 Mbaud (``firmware/PROTOCOL.md``).
"""

from poise.hardware.build import (
    FirmwareBuild,
    ToolchainMissingError,
    build_firmware,
    firmware_dir,
    read_lqr_header,
    toolchain_problem,
)
from poise.hardware.device import Device, DeviceError, DeviceTimeout, SimulatedDevice, VirtualDevice
from poise.hardware.protocol import (
    DeviceErrorReport,
    DeviceParams,
    DeviceState,
    ErrorCode,
    Frame,
    FrameDecoder,
    FrameError,
    Mode,
    MsgType,
    SensorSample,
    StateFlag,
    crc16,
    decode_frame,
    encode_frame,
)
from poise.hardware.virtual import FirmwareModel, default_params

__all__ = [
    "Device", "DeviceError", "DeviceTimeout", "FirmwareBuild", "SimulatedDevice",
    "ToolchainMissingError", "VirtualDevice", "build_firmware", "firmware_dir",
    "read_lqr_header", "toolchain_problem", "DeviceErrorReport", "DeviceParams", "DeviceState",
    "ErrorCode", "Frame", "FrameDecoder", "FrameError", "Mode", "MsgType", "SensorSample",
    "StateFlag", "crc16", "decode_frame", "encode_frame", "FirmwareModel", "default_params",
]  # fmt: skip
