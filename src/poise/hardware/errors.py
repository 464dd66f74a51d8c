"""The errors of a device link: :class:`DeviceError` and :class:`DeviceTimeout`."""

from __future__ import annotations

from poise.errors import PoiseError
from poise.hardware.protocol import DeviceErrorReport

__all__ = ["DeviceError", "DeviceTimeout"]


class DeviceError(PoiseError):
    """The device answered with an ERROR frame (``report``), or stopped answering sensibly.

    Parameters
    ----------
    message : str
        What went wrong.
    report : DeviceErrorReport, optional
        The ERROR frame's content, when the device sent one.
    """

    def __init__(self, message: str, report: DeviceErrorReport | None = None) -> None:
        super().__init__(message)
        self.report = report


class DeviceTimeout(DeviceError):
    """No reply within the timeout."""
