"""The poise firmware on a real board: :class:`SerialDevice`, frames over a serial port.

The Arduino UNO's USB serial port carries the frames of ``firmware/PROTOCOL.md`` at
1 000 000 baud, 8N1. :class:`SerialDevice` has the API of
:class:`~poise.hardware.SimulatedDevice` (same :class:`~poise.hardware.Device` base), over
pyserial.

Opening the port resets the UNO (the USB bridge pulses DTR into the reset pin); its bootloader
then listens for about a second before the firmware starts, and the firmware sends nothing
until it is asked (it has no boot banner). So the link waits ``reset_delay`` seconds (default
2 s; 0 for a board without auto-reset, or a pty) without sending a byte — bytes sent to the
bootloader could be taken as its own commands — then discards what arrived and probes with
GET_STATE (no side effect) until a STATE frame answers. After a probe goes unanswered it sends
69 zero bytes first: they complete a frame the board had begun to receive (which then fails its
CRC, or names an unknown type) and are ignored outside a frame.

Lock step: the firmware reads its UART without a buffer while it computes, so a real board can
lose bytes that arrive during a cycle; :attr:`SerialDevice.chunk` is 1 (one frame in flight),
unlike the simulator's flow-controlled pipe.

Safety: the link never sends ARM by itself (only :meth:`~poise.hardware.Device.arm` does), and
:meth:`SerialDevice.close` sends DISARM before closing the port (the firmware keeps its last
motor output until told otherwise).

Example
-------
>>> with SerialDevice("/dev/ttyACM0") as dev:          # doctest: +SKIP
...     dev.get_state().theta
"""

from __future__ import annotations

import contextlib
import errno
import time
import warnings

from poise.hardware.base import Device, DeviceError, DeviceTimeout
from poise.hardware.protocol import (
    FRAME_OVERHEAD,
    MAX_PAYLOAD,
    DeviceState,
    Frame,
    FrameDecoder,
    FrameError,
    MsgType,
    encode_frame,
)

__all__ = ["SerialDevice", "DEFAULT_BAUDRATE", "DEFAULT_RESET_DELAY", "list_serial_ports"]

#: The firmware's UART rate (``POISE_UART_UBRR`` = 1 with U2X at 16 MHz).
DEFAULT_BAUDRATE = 1_000_000
#: Seconds to wait after opening for the UNO's auto-reset and bootloader.
DEFAULT_RESET_DELAY = 2.0
#: How long each read waits before the overall deadline is checked again, s.
_POLL = 0.05


def list_serial_ports() -> list[str]:
    """Device names of the serial ports pyserial finds (e.g. ``/dev/ttyACM0``, ``COM3``).

    Returns
    -------
    list of str
        Sorted; empty when there are none (or the port list is not available).
    """
    try:
        from serial.tools import list_ports
    except ImportError:  # pragma: no cover - pyserial is a dependency
        return []
    return sorted(p.device for p in list_ports.comports())


def _open_error(port: str, exc: Exception) -> DeviceError:
    code = getattr(exc, "errno", None)
    text = str(exc)
    if code == errno.ENOENT or "No such file" in text or "FileNotFoundError" in text:
        ports = list_serial_ports()
        seen = ", ".join(ports) if ports else "none found"
        return DeviceError(f"no serial port {port!r} (ports present: {seen})")
    if code == errno.EACCES or "Permission denied" in text or "PermissionError" in text:
        return DeviceError(
            f"permission denied opening serial port {port!r}: on Linux add your user to the "
            "'dialout' group (sudo usermod -aG dialout $USER, then log in again)"
        )
    if code in (errno.EBUSY, errno.EAGAIN) or "busy" in text.lower() or "lock" in text.lower():
        return DeviceError(f"serial port {port!r} is in use by another program ({text})")
    return DeviceError(f"cannot open serial port {port!r}: {text}")


class DisarmUnconfirmedWarning(UserWarning):
    """Closing a :class:`SerialDevice`, no disarmed state could be read back from the board:
    its motor output may still be on."""


class SerialDevice(Device):
    """The firmware on a board behind a serial port (pyserial), e.g. an Arduino UNO over USB.

    Parameters
    ----------
    port : str
        Port name (``/dev/ttyACM0``, ``/dev/ttyUSB0``, ``COM3``, a pty's path) or a pyserial
        URL (``socket://host:port``, ``loop://``).
    baudrate : int, default 1_000_000
        Line rate in baud (the firmware's is 1 000 000).
    timeout : float, default 1.0
        Seconds to wait for each reply frame.
    reset_delay : float, default 2.0
        Seconds to wait after opening before the first byte is sent (the UNO resets when the
        port opens and runs its bootloader first). 0 for a board without auto-reset.
    sync : bool, default True
        Probe with GET_STATE after the delay until the firmware answers; a board that never
        does raises :class:`DeviceTimeout` here rather than at the first command.
    sync_attempts : int, default 5
        GET_STATE probes before giving up (each waits up to ``min(timeout, 0.5)`` s).
    disarm_on_close : bool, default True
        Send DISARM when closing (also when garbage-collected unclosed), so no motor output
        outlives the link; :attr:`disarm_confirmed` says whether a disarmed state came back
        (a :class:`DisarmUnconfirmedWarning` when it did not).

    Raises
    ------
    DeviceError
        The port does not exist (the message lists the ports present), permission is denied
        (the message says how to get it), or it is in use.
    DeviceTimeout
        ``sync`` and the firmware did not answer.
    """

    #: One frame in flight: the firmware has no receive buffer while it computes.
    chunk = 1

    def __init__(
        self,
        port: str,
        baudrate: int = DEFAULT_BAUDRATE,
        timeout: float = 1.0,
        *,
        reset_delay: float = DEFAULT_RESET_DELAY,
        sync: bool = True,
        sync_attempts: int = 5,
        disarm_on_close: bool = True,
    ) -> None:
        import serial

        super().__init__(timeout)
        if not port:
            raise DeviceError("no serial port given")
        if reset_delay < 0 or sync_attempts < 1 or timeout <= 0:
            raise ValueError(
                "reset_delay must be >= 0, sync_attempts >= 1 and timeout > 0; got "
                f"{reset_delay}, {sync_attempts}, {timeout}"
            )
        self.port = str(port)
        self.baudrate = int(baudrate)
        self.disarm_on_close = bool(disarm_on_close)
        #: After :meth:`close`: True when the board confirmed it is disarmed, False when no
        #: disarmed state came back, None when DISARM was not sent.
        self.disarm_confirmed: bool | None = None
        self._stale = False
        try:
            self._ser: serial.SerialBase | None = serial.serial_for_url(
                self.port, baudrate=self.baudrate, timeout=_POLL, write_timeout=max(timeout, 1.0),
                exclusive=True, do_not_open=False,
            )  # fmt: skip
        except (serial.SerialException, OSError, ValueError) as exc:
            raise _open_error(self.port, exc) from exc
        try:
            if reset_delay > 0:
                time.sleep(reset_delay)
            self._flush_input()
            if sync:
                self._sync(int(sync_attempts))
        except BaseException:
            self._close_port()
            raise

    # ------------------------------------------------------------------ transport
    def __repr__(self) -> str:
        state = "open" if self._ser is not None else "closed"
        return f"SerialDevice({self.port!r}, baudrate={self.baudrate}, {state})"

    @property
    def is_open(self) -> bool:
        """Whether the port is open."""
        return self._ser is not None

    def _port_or_fail(self):
        if self._ser is None:
            raise DeviceError(f"the serial link to {self.port} is closed")
        return self._ser

    def _flush_input(self) -> None:
        ser = self._port_or_fail()
        with contextlib.suppress(Exception):
            ser.reset_input_buffer()
        self._decoder = FrameDecoder(rescan=True)
        self._pending.clear()

    def _write(self, data: bytes) -> None:
        import serial

        ser = self._port_or_fail()
        if self._stale:  # a reply may still arrive for the request that timed out
            self._flush_input()
            self._stale = False
        try:
            ser.write(data)
            ser.flush()
        except (serial.SerialException, OSError) as exc:
            raise DeviceError(f"writing to {self.port} failed: {exc}") from exc

    def _read(self, timeout: float) -> bytes:
        import serial

        ser = self._port_or_fail()
        deadline = time.monotonic() + timeout
        try:
            while True:
                data = ser.read(1)
                if data:
                    n = ser.in_waiting
                    return data + (ser.read(n) if n else b"")
                if time.monotonic() >= deadline:
                    return b""
        except (serial.SerialException, OSError) as exc:
            raise DeviceError(f"reading from {self.port} failed: {exc}") from exc

    def read_event(self) -> Frame | FrameError:
        """The next received frame (or the :class:`FrameError` of a corrupted one).

        Returns
        -------
        Frame or FrameError

        Raises
        ------
        DeviceTimeout
            Nothing complete within ``timeout`` s; the message names the port and the frame
            awaited. The next request first discards whatever arrives late.
        """
        deadline = time.monotonic() + self.timeout
        while not self._pending:
            left = deadline - time.monotonic()
            data = self._recv(max(left, 0.0)) if left > 0 else b""
            if not data and time.monotonic() >= deadline:
                self._stale = True
                partial = self._decoder.pending
                extra = f", {partial} byte(s) of an incomplete frame" if partial else ""
                raise DeviceTimeout(
                    f"no {self._awaiting} from {self.port} within {self.timeout:g} s{extra} "
                    "(board unplugged or reset, wrong port or baud rate, or not running the "
                    "poise firmware?)"
                )
            self._pending.extend(self._decoder.feed(data))
        return self._pending.pop(0)

    def _sync(self, attempts: int) -> None:
        wait = min(self.timeout, 0.5)
        saved, self.timeout = self.timeout, wait
        try:
            for _ in range(attempts):
                tag = self._next_tag()
                self._awaiting = f"STATE reply to GET_STATE (start-up probe, tag {tag})"
                self._send(encode_frame(MsgType.GET_STATE, b"", tag))
                try:
                    while True:  # errors of a half-received frame, or noise: keep reading
                        ev = self.read_event()
                        if isinstance(ev, Frame) and ev.type == MsgType.STATE and ev.tag == tag:
                            self._drain()
                            return
                except DeviceTimeout:
                    self._stale = False
                    # a frame begun before we opened (a board without auto-reset) swallows
                    # the probes: zeros complete it (it fails its CRC) and are then ignored
                    self._send(bytes(MAX_PAYLOAD + FRAME_OVERHEAD))
                    continue
        finally:
            self.timeout = saved
        raise DeviceTimeout(
            f"no STATE reply from {self.port} at {self.baudrate} baud to {attempts} GET_STATE "
            "probes: is the poise firmware flashed (make -C firmware flash), the baud rate "
            f"{DEFAULT_BAUDRATE}, the port right? (reset_delay too short for the bootloader?)"
        )

    def _drain(self, quiet: float = 0.05) -> None:
        """Discard replies to earlier probes that arrive late (until ``quiet`` s of silence)."""
        while self._recv(quiet):
            pass
        self._decoder = FrameDecoder(rescan=True)
        self._pending.clear()

    def resync(self) -> DeviceState:
        """Discard pending input and probe with GET_STATE until the firmware answers.

        Returns
        -------
        DeviceState
            The state the probe returned.

        Raises
        ------
        DeviceTimeout
            No answer to 5 probes.
        """
        self._flush_input()
        self._sync(5)
        return self.get_state()

    def _close_port(self) -> None:
        ser, self._ser = self._ser, None
        if ser is not None:
            with contextlib.suppress(Exception):
                ser.close()

    def close(self) -> None:
        """Disarm (if ``disarm_on_close``) and close the port (idempotent).

        DISARM is sent up to three times until a STATE reply says the board is disarmed (a
        reply saying otherwise, an error or no answer: the input is flushed and it is sent
        again). :attr:`disarm_confirmed` records the outcome.

        Warns
        -----
        DisarmUnconfirmedWarning
            No disarmed state came back (the peer does not answer, or keeps saying armed).
        """
        if self._ser is not None and self.disarm_on_close:
            self.disarm_confirmed, why = self._disarm_confirmed()
            if not self.disarm_confirmed:
                warnings.warn(
                    f"closing {self.port}: could not confirm that the board is disarmed "
                    f"({why}); its motor output may still be on",
                    DisarmUnconfirmedWarning,
                    stacklevel=2,
                )
        self._close_port()
        super().close()

    def _disarm_confirmed(self, attempts: int = 3) -> tuple[bool, str]:
        """Send DISARM until a disarmed STATE comes back; (confirmed, why not)."""
        why = "no attempt"
        saved, self.timeout = self.timeout, min(self.timeout, 0.25)
        try:
            for _ in range(attempts):
                try:
                    st = self.disarm()
                except DeviceError as exc:
                    why = str(exc)
                else:
                    if not st.armed:
                        return True, ""
                    why = "the reply still says armed"
                with contextlib.suppress(DeviceError):
                    self._flush_input()  # a late reply must not answer the next DISARM
        finally:
            self.timeout = saved
        return False, why

    def __del__(self) -> None:  # pragma: no cover - exercised through gc in the tests
        if getattr(self, "_ser", None) is None:
            return
        with contextlib.suppress(Exception):
            warnings.warn(
                f"{self!r} was garbage-collected without close(): closing it now (DISARM sent)",
                ResourceWarning,
                stacklevel=2,
            )
            self.close()
