"""The firmware on simulated hardware: libsimavr with I²C IMU models, an encoder and the PWM.

:class:`FilDevice` loads ``libpoise-fil.so`` (``firmware/sim/fil.c``, built by ``make``) with
ctypes and runs the unchanged firmware ELF on a simulated ATmega328P whose TWI bus carries two
MPU-6050 slave models (0x68, 0x69: WHO_AM_I, PWR_MGMT_1, CONFIG, SMPLRT_DIV, GYRO_CONFIG,
ACCEL_CONFIG and the 14 sample registers, auto-incrementing), whose PD2/PD3 pins carry the
edges of a quadrature encoder (pin-change interrupts), and whose Timer2/PB4 give the motor's
PWM duty and direction. Simulated time passes only in :meth:`FilDevice.advance` (and while
a request waits for its reply), so runs are deterministic. It is a :class:`Device`: requests
(SET_PARAMS, SET_SOURCE, …) work as on the other devices; every frame the firmware sends,
unsolicited TELEMETRY and ERROR frames included, is also kept in :attr:`FilDevice.frames`.

Bus timing: simavr 1.6 runs the TWI at one bit per µs whatever TWBR says (16 cycles a bit);
the library stretches each of its bus timers to the bit time TWBR sets, 40 cycles at 400 kHz
(:data:`TWI_CYCLES_PER_BIT`, :meth:`FilDevice.twi_real_timing`). simavr completes a START,
a STOP and the SLA+W byte of a write at once; those (about 440 cycles per 14-byte burst
read) are not stretched, so a simulated burst is that much shorter than on the bus.
"""

from __future__ import annotations

import ctypes
import math
import shutil
import subprocess
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike

from poise.hardware.base import Device, DeviceError, DeviceTimeout
from poise.hardware.build import FirmwareBuild, ToolchainMissingError
from poise.hardware.protocol import Frame, FrameDecoder

__all__ = [
    "F_CPU",
    "G0",
    "TWI_CYCLES_PER_BIT",
    "FilDevice",
    "mpu_registers",
    "mpu_decode",
    "elf_symbol",
]

#: CPU clock of the simulated ATmega328P, Hz.
F_CPU = 16_000_000
#: Standard gravity: the MPU-6050's g, m/s².
G0 = 9.80665
#: ``(simavr, 400 kHz bus)`` CPU cycles per TWI bit.
TWI_CYCLES_PER_BIT = (16, 40)

_RANGE_ACC = (16384.0, 8192.0, 4096.0, 2048.0)  # LSB per g, AFS_SEL 0..3
_RANGE_GYR = (131.0, 65.5, 32.8, 16.4)  # LSB per deg/s, FS_SEL 0..3


def mpu_registers(acc: ArrayLike, gyr: ArrayLike, acc_fs: int = 1, gyro_fs: int = 1) -> bytes:
    """The 14 sample registers (ACCEL_XOUT_H … GYRO_ZOUT_L) of an MPU-6050 reading.

    Parameters
    ----------
    acc : array_like, shape (3,)
        Specific force in m/s² (sensor axes).
    gyr : array_like, shape (3,)
        Rate in rad/s.
    acc_fs, gyro_fs : int, default 1
        AFS_SEL and FS_SEL (0 … 3) as configured in ACCEL_CONFIG / GYRO_CONFIG.

    Returns
    -------
    bytes
        Big-endian int16 words: acc x, y, z, temperature (0), gyro x, y, z; rounded to the
        nearest LSB and clipped at the range, as the chip does.
    """
    a = np.asarray(acc, dtype=float) / G0 * _RANGE_ACC[acc_fs]
    g = np.degrees(np.asarray(gyr, dtype=float)) * _RANGE_GYR[gyro_fs]
    words = np.concatenate([a, [0.0], g])
    words = np.clip(np.rint(np.nan_to_num(words)), -32768, 32767).astype(">i2")
    return words.tobytes()


def mpu_decode(regs: bytes, acc_fs: int = 1, gyro_fs: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """Inverse of :func:`mpu_registers`: ``(acc m/s², gyro rad/s)``, each shape (3,).

    Parameters
    ----------
    regs : bytes
        14 register bytes.
    acc_fs, gyro_fs : int, default 1
        The configured ranges.
    """
    w = np.frombuffer(bytes(regs), dtype=">i2").astype(float)
    return w[0:3] / _RANGE_ACC[acc_fs] * G0, np.radians(w[4:7] / _RANGE_GYR[gyro_fs])


@dataclass(frozen=True)
class _Symbol:
    address: int
    size: int


def elf_symbol(elf: str | Path, name: str) -> _Symbol:
    """Address and size of a symbol of the firmware ELF (``avr-nm -S``).

    Parameters
    ----------
    elf : str or Path
        The firmware.
    name : str
        Symbol name (``loop_tick``, ``__vector_5`` …).

    Returns
    -------
    _Symbol
        ``address`` (code: byte address; data: the data-space address, 0x800000 removed)
        and ``size`` in bytes.

    Raises
    ------
    ToolchainMissingError
        ``avr-nm`` missing; ``KeyError`` if the symbol is not there.
    """
    tool = shutil.which("avr-nm")
    if tool is None:
        raise ToolchainMissingError("avr-nm not found (apt-get install binutils-avr)")
    out = subprocess.run([tool, "-S", str(elf)], capture_output=True, text=True, check=True)
    for line in out.stdout.splitlines():
        parts = line.split()
        if len(parts) == 4 and parts[3] == name:
            return _Symbol(int(parts[0], 16) & 0x7FFFFF, int(parts[1], 16))
    raise KeyError(f"symbol {name!r} not in {elf}")


_U64, _U32, _INT, _P = ctypes.c_uint64, ctypes.c_uint32, ctypes.c_int, ctypes.c_void_p
_SIGNATURES = {
    "fil_open": ([ctypes.c_char_p, ctypes.c_ulong], _P),
    "fil_close": ([_P], None),
    "fil_run": ([_P, _U64, _INT], _INT),
    "fil_cycle": ([_P], _U64),
    "fil_uart_write": ([_P, ctypes.c_char_p, ctypes.c_size_t], _INT),
    "fil_uart_read": ([_P, ctypes.c_char_p, ctypes.c_size_t], ctypes.c_size_t),
    "fil_set_imu": ([_P, _INT, ctypes.c_char_p], None),
    "fil_imu_reg": ([_P, _INT, _INT], _INT),
    "fil_set_imu_reg": ([_P, _INT, _INT, _INT], None),
    "fil_imu_fault": ([_P, _INT, _INT, _U32], None),
    "fil_imu_reads": ([_P, _INT], _U32),
    "fil_encoder_to": ([_P, ctypes.c_int32, _U64], None),
    "fil_encoder_noise": ([_P, _U32, _U64], None),
    "fil_encoder_noise_pulses": ([_P], _U32),
    "fil_twi_real_timing": ([_P, _INT], None),
    "fil_encoder_pos": ([_P], ctypes.c_int32),
    "fil_sda_stuck": ([_P, _INT, _U32], None),
    "fil_scl_clocks": ([_P], _U32),
    "fil_motor": ([_P, ctypes.POINTER(_INT), ctypes.POINTER(_INT),
                   ctypes.POINTER(ctypes.c_double)], None),
    "fil_watch": ([_P, _INT], None),
    "fil_reset": ([_P], None),
    "fil_eeprom": ([_P, _INT, _INT], _INT),
    "fil_peek": ([_P, _INT], _INT),
    "fil_profile": ([_P, _INT, _U32, _U32], None),
    "fil_profile_get": ([_P, _INT, ctypes.POINTER(_U64), ctypes.POINTER(_U64)], None),
}  # fmt: skip


def _load(path: Path) -> ctypes.CDLL:
    if not path.is_file():
        raise ToolchainMissingError(f"{path} missing: build the firmware (make harness)")
    lib = ctypes.CDLL(str(path))
    for name, (args, res) in _SIGNATURES.items():
        fn = getattr(lib, name)
        fn.argtypes, fn.restype = args, res
    return lib


class FilDevice(Device):
    """The firmware ELF on simulated hardware (two I²C IMUs, an encoder, the motor output).

    Parameters
    ----------
    build : FirmwareBuild
        A build with ``libpoise-fil.so`` (:attr:`FirmwareBuild.fil_library`).
    reply_wait : float, default 0.2
        Simulated seconds a request may wait for its reply (time passes while it waits).

    Attributes
    ----------
    frames : list of Frame
        Every frame the firmware sent, in order.
    """

    def __init__(self, build: FirmwareBuild, reply_wait: float = 0.2) -> None:
        super().__init__(timeout=1.0)
        self.build = build
        self._lib = _load(build.fil_library)
        h = self._lib.fil_open(str(build.elf).encode(), F_CPU)
        if not h:
            raise DeviceError(f"libsimavr cannot load {build.elf}")
        self._h: int | None = h
        self._reply_cycles = int(reply_wait * F_CPU)
        self._buf = ctypes.create_string_buffer(65536)
        self._dec = FrameDecoder()
        self.frames: list[Frame] = []
        self.add_tap(self._on_traffic)
        self._tick = elf_symbol(build.elf, "loop_tick").address
        self._lib.fil_watch(self._handle, self._tick)

    @property
    def _handle(self) -> int:
        if self._h is None:
            raise DeviceError("the FIL device is closed")
        return self._h

    def _on_traffic(self, direction: str, t: float, data: bytes) -> None:
        if direction == "rx":
            self.frames.extend(f for f in self._dec.feed(data) if isinstance(f, Frame))

    # transport: simulated time passes while a request waits
    def _write(self, data: bytes) -> None:
        if not self._lib.fil_uart_write(self._handle, data, len(data)):
            raise DeviceError("the simulated UART's input buffer is full")

    def _read(self, timeout: float) -> bytes:
        step = F_CPU // 10_000  # 0.1 ms
        for _ in range(max(1, self._reply_cycles // step)):
            data = self._take()
            if data:
                return data
            self.advance(step)
        raise DeviceTimeout(f"no reply within {self._reply_cycles / F_CPU:g} s of simulated time")

    def _take(self) -> bytes:
        n = self._lib.fil_uart_read(self._handle, self._buf, len(self._buf))
        return self._buf.raw[:n]

    # simulation
    @property
    def cycle(self) -> int:
        """Simulated CPU cycles since power-up."""
        return int(self._lib.fil_cycle(self._handle))

    def advance(self, cycles: int, *, until_tick: bool = False) -> bool:
        """Run the AVR for ``cycles`` CPU cycles (or until the loop's next tick).

        Parameters
        ----------
        cycles : int
            At most this many cycles (≥ 0).
        until_tick : bool, default False
            Stop as soon as the firmware's ``loop_tick`` flag is set.

        Returns
        -------
        bool
            True if it stopped at a tick.

        Raises
        ------
        DeviceError
            The firmware crashed or stopped.
        """
        r = self._lib.fil_run(self._handle, int(cycles), int(until_tick))
        if r < 0:
            raise DeviceError(f"the simulated firmware crashed at cycle {self.cycle}")
        return r == 1

    def drain(self) -> list[Frame]:
        """Frames the firmware sent since the last call outside a request (decoded, kept).

        Returns
        -------
        list of Frame
            The new frames (also appended to :attr:`frames`).
        """
        n0 = len(self.frames)
        data = self._take()
        if data:
            self._tap("rx", data)
        return self.frames[n0:]

    def send_raw(self, frame: bytes) -> None:
        """Queue bytes for the firmware's UART without waiting for a reply.

        Parameters
        ----------
        frame : bytes
            An encoded frame (its reply arrives in :meth:`drain`).
        """
        self._write(frame)
        self._tap("tx", frame)

    def ranges(self, imu: int) -> tuple[int, int]:
        """``(AFS_SEL, FS_SEL)`` the firmware configured in IMU ``imu`` (0 or 1).

        Parameters
        ----------
        imu : int
            Which IMU model: 0 (address 0x68) or 1 (0x69).

        Returns
        -------
        tuple of int
            ``(AFS_SEL, FS_SEL)``, each 0 … 3, from bits 4:3 of ACCEL_CONFIG (0x1C) and
            GYRO_CONFIG (0x1B): ±2/4/8/16 g and ±250/500/1000/2000 °/s.
        """
        h = self._handle
        return (self._lib.fil_imu_reg(h, imu, 0x1C) >> 3) & 3, (
            self._lib.fil_imu_reg(h, imu, 0x1B) >> 3
        ) & 3

    def imu_register(self, imu: int, reg: int) -> int:
        """Register ``reg`` of IMU model ``imu`` (0 or 1), as the firmware left it.

        Parameters
        ----------
        imu : int
            Which IMU model: 0 (address 0x68) or 1 (0x69).
        reg : int
            Register address, 0x00 … 0x7F (e.g. 0x6B PWR_MGMT_1, 0x75 WHO_AM_I).

        Returns
        -------
        int
            The register's byte, 0 … 255.
        """
        return int(self._lib.fil_imu_reg(self._handle, imu, reg))

    def set_imu_register(self, imu: int, reg: int, value: int) -> None:
        """Overwrite a register of IMU model ``imu`` (e.g. WHO_AM_I 0x75 to fake another chip).

        Parameters
        ----------
        imu : int
            Which IMU model: 0 (address 0x68) or 1 (0x69).
        reg : int
            Register address, 0x00 … 0x7F.
        value : int
            The new byte (only its low 8 bits are kept).
        """
        self._lib.fil_set_imu_reg(self._handle, imu, reg, value)

    def set_imu(self, imu: int, acc: ArrayLike, gyr: ArrayLike) -> None:
        """Put a reading (m/s², rad/s) into IMU ``imu``'s sample registers at its ranges.

        Encoded by :func:`mpu_registers` at the ranges the firmware configured
        (:meth:`ranges`): rounded to the LSB and clipped at full scale, as the chip does.

        Parameters
        ----------
        imu : int
            Which IMU model: 0 (address 0x68) or 1 (0x69).
        acc : array_like, shape (3,)
            Specific force in m/s², sensor axes.
        gyr : array_like, shape (3,)
            Angular rate in rad/s, sensor axes.
        """
        self._lib.fil_set_imu(self._handle, imu, mpu_registers(acc, gyr, *self.ranges(imu)))

    def imu_fault(self, imu: int, *, present: bool = True, nack_next: int = 0) -> None:
        """A dead IMU (``present=False``) or one that NACKs its next ``nack_next`` transfers.

        Parameters
        ----------
        imu : int
            Which IMU model: 0 (address 0x68) or 1 (0x69).
        present : bool, default True
            False: the IMU does not answer at all (a dead or unplugged chip) until set True
            again.
        nack_next : int, default 0
            Number of the next address phases (transfers) not acknowledged, ≥ 0; 0 for none.
        """
        self._lib.fil_imu_fault(self._handle, imu, int(present), int(nack_next))

    def imu_reads(self, imu: int) -> int:
        """Burst reads of IMU ``imu``'s sample registers so far.

        Parameters
        ----------
        imu : int
            Which IMU model: 0 (address 0x68) or 1 (0x69).

        Returns
        -------
        int
            Number of burst reads of the sample registers since the simulator was loaded
            (a :meth:`power_cycle` does not reset it: the IMU models have their own supply).
        """
        return int(self._lib.fil_imu_reads(self._handle, imu))

    def encoder_to(self, count: int, span_cycles: int) -> None:
        """Move the encoder to ``count`` with its edges spread over the next ``span_cycles``.

        The quadrature edges come at even intervals of ``span_cycles / (n + 1)`` cycles, ``n``
        the number of counts to go; a new call replaces a move still under way.

        Parameters
        ----------
        count : int
            Target position in encoder counts (quadrature edges), signed.
        span_cycles : int
            CPU cycles (at :data:`F_CPU`, 16 MHz) over which the edges are spread, ≥ 0.
        """
        self._lib.fil_encoder_to(self._handle, int(count), int(span_cycles))

    def encoder_noise(self, pulses: int, span_cycles: int) -> None:
        """Glitches on the encoder's lines, spread over the next ``span_cycles``.

        Odd pulses hit channels A and B at once, even ones A alone; two in four last 24
        cycles (gone before the firmware's pin-change interrupt reads the pins), the other
        two 200 cycles (it reads them inside the pulse). The encoder's true position
        (:attr:`encoder_position`) does not change. A new call replaces pulses still to come.

        Parameters
        ----------
        pulses : int
            Number of noise pulses, ≥ 0 (0 stops them).
        span_cycles : int
            CPU cycles (at :data:`F_CPU`, 16 MHz) over which they are spread evenly (at
            least 201 cycles apart).
        """
        self._lib.fil_encoder_noise(self._handle, int(pulses), int(span_cycles))

    @property
    def encoder_noise_pulses(self) -> int:
        """Noise pulses driven so far."""
        return int(self._lib.fil_encoder_noise_pulses(self._handle))

    def twi_real_timing(self, on: bool) -> None:
        """Choose the TWI bit time: as TWBR sets it, or simavr's own (module docstring).

        Parameters
        ----------
        on : bool
            True (the state after loading): each bus timer stretched to the bit time TWBR
            sets, 40 cycles at 400 kHz (:data:`TWI_CYCLES_PER_BIT`); False: simavr's own 16
            cycles a bit.
        """
        self._lib.fil_twi_real_timing(self._handle, int(on))

    @property
    def encoder_position(self) -> int:
        """The count the encoder's pins show now."""
        return int(self._lib.fil_encoder_pos(self._handle))

    def sda_stuck(self, stuck: bool, release_after: int = 0) -> None:
        """A slave holding SDA low; released after ``release_after`` SCL clocks (0: never).

        Each call restarts the count of :attr:`scl_clocks`.

        Parameters
        ----------
        stuck : bool
            True: SDA is held low from now on; False: SDA is released.
        release_after : int, default 0
            SCL clocks the firmware must give (its bus recovery) before the slave lets go;
            0: it never lets go by itself.
        """
        self._lib.fil_sda_stuck(self._handle, int(stuck), int(release_after))

    @property
    def scl_clocks(self) -> int:
        """SCL clocks the firmware gave while SDA was stuck (its bus recovery)."""
        return int(self._lib.fil_scl_clocks(self._handle))

    def motor(self) -> tuple[int, int, float]:
        """``(duty 0 … 255, direction pin, PWM frequency in Hz)`` read from Timer2 and PB4."""
        d, r, f = _INT(), _INT(), ctypes.c_double()
        self._lib.fil_motor(self._handle, ctypes.byref(d), ctypes.byref(r), ctypes.byref(f))
        return d.value, r.value, f.value

    def motor_voltage(self, u_max: float) -> float:
        """The H-bridge output in V: ``±duty/255 · u_max`` (negative with direction high).

        Parameters
        ----------
        u_max : float
            The H-bridge's supply voltage in V: the output at full duty (255).

        Returns
        -------
        float
            Mean output voltage in V, in ``[−u_max, u_max]``.
        """
        duty, direction, _ = self.motor()
        return (-1.0 if direction else 1.0) * duty / 255.0 * u_max

    def power_cycle(self) -> None:
        """Reset the MCU as a power cycle does: RAM and registers start over, the EEPROM keeps
        its bytes; the IMU models keep their registers (they have their own supply)."""
        self._lib.fil_reset(self._handle)
        self._dec = FrameDecoder()
        self._lib.fil_watch(self._handle, self._tick)

    def eeprom(self, addr: int, value: int | None = None) -> int:
        """Read (``value`` None) or write one byte of the simulated EEPROM at ``addr``.

        Parameters
        ----------
        addr : int
            Byte address, 0 … 1023 (the ATmega328P's 1 KiB EEPROM).
        value : int or None, default None
            Byte to write, 0 … 255; None to read.

        Returns
        -------
        int
            The byte at ``addr`` (read, or just written), 0 … 255; −1 when ``addr`` is outside
            0 … 1023.
        """
        return int(self._lib.fil_eeprom(self._handle, int(addr), -1 if value is None else value))

    def profile(self, slot: int, symbol: str) -> None:
        """Count the cycles spent inside function ``symbol`` (slot 0 … 3; ``"*"``: anywhere).

        Time asleep is not counted; a function's callees are not part of it (count them in
        another slot). The slot's counts start over from zero; read them with
        :meth:`profiled`.

        Parameters
        ----------
        slot : int
            Counter slot, 0 … 3.
        symbol : str
            Function name in the firmware ELF (looked up with :func:`elf_symbol`, so
            ``avr-nm`` is needed), or ``"*"`` for all of the program memory.
        """
        if symbol == "*":
            self._lib.fil_profile(self._handle, slot, 0, 0x8000)
            return
        s = elf_symbol(self.build.elf, symbol)
        self._lib.fil_profile(self._handle, slot, s.address, s.address + s.size)

    def profiled(self, slot: int) -> tuple[int, int]:
        """``(cycles, entries)`` counted in ``slot`` since :meth:`profile`.

        Parameters
        ----------
        slot : int
            Counter slot, 0 … 3, as given to :meth:`profile`.

        Returns
        -------
        tuple of int
            CPU cycles spent inside the profiled range, and the number of entries into it.
        """
        c, e = _U64(), _U64()
        self._lib.fil_profile_get(self._handle, slot, ctypes.byref(c), ctypes.byref(e))
        return int(c.value), int(e.value)

    def close(self) -> None:
        """Free the simulator."""
        h, self._h = self._h, None
        if h is not None:
            self._lib.fil_close(h)


def period_cycles(dt: float) -> int:
    """CPU cycles of a loop period ``dt`` in s, as the firmware rounds it."""
    if not (math.isfinite(dt) and dt > 0):
        raise ValueError(f"dt must be a positive time in s; got {dt!r}")
    return int(float(np.float32(F_CPU) * np.float32(dt)) + 0.5)
