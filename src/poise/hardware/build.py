"""Build the poise firmware and its simavr harness; locate the sources; read the gain header.

``make -C firmware BUILD=dir all`` builds ``poise.elf`` (avr-gcc, ``-Os -mmcu=atmega328p``)
and ``poise-simavr`` (the host harness on libsimavr); see ``firmware/README.md``.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from poise.errors import PoiseError

__all__ = [
    "ToolchainMissingError",
    "FirmwareBuild",
    "firmware_dir",
    "toolchain_problem",
    "build_firmware",
    "read_lqr_header",
    "FirmwareSize",
    "firmware_size",
]


class ToolchainMissingError(PoiseError):
    """avr-gcc, make, a host C compiler, libsimavr or libelf is missing."""


@dataclass(frozen=True)
class FirmwareBuild:
    """Paths of a firmware build: the AVR ``elf``, the host ``harness`` and the gain ``header``."""

    elf: Path
    harness: Path
    header: Path

    @property
    def fil_library(self) -> Path:
        """The firmware-in-the-loop library ``libpoise-fil.so`` beside the harness."""
        return self.harness.parent / "libpoise-fil.so"


def firmware_dir() -> Path:
    """The ``firmware/`` directory: ``$POISE_FIRMWARE_DIR``, the source tree's, or ``./firmware``.

    The package does not ship the firmware: an editable install finds it in its source tree;
    an installed one in ``$POISE_FIRMWARE_DIR`` or in ``firmware/`` under the working directory
    (a checkout's root).

    Returns
    -------
    Path
        Directory that should hold the firmware's ``Makefile`` (the first candidate that
        does, else the source-tree path).
    """
    env = os.environ.get("POISE_FIRMWARE_DIR")
    if env:
        return Path(env)
    tree = Path(__file__).resolve().parents[3] / "firmware"
    for cand in (tree, Path.cwd() / "firmware"):
        if (cand / "Makefile").is_file():
            return cand
    return tree


def _pkg_config_ok(name: str) -> bool:
    try:
        return subprocess.run(["pkg-config", "--exists", name], check=False).returncode == 0
    except OSError:
        return False


def toolchain_problem(fw_dir: Path | None = None) -> str | None:
    """Why the firmware cannot be built and simulated here, or None if it can.

    Parameters
    ----------
    fw_dir : Path, optional
        Firmware directory (default :func:`firmware_dir`).

    Returns
    -------
    str or None
        A sentence naming what is missing (a tool, a library, the sources), or None.
    """
    fw = firmware_dir() if fw_dir is None else Path(fw_dir)
    if not (fw / "Makefile").is_file():
        return (
            f"no firmware sources at {fw}: the installed package does not ship them; run from "
            "a poise checkout (its firmware/ directory) or set POISE_FIRMWARE_DIR to it"
        )
    missing = [
        t for t in ("make", "avr-gcc", "avr-objcopy", "cc", "pkg-config") if not shutil.which(t)
    ]
    if missing:
        return (
            f"missing tool(s) {', '.join(missing)} (apt-get install gcc-avr avr-libc binutils-avr "
            "simavr libsimavr-dev libelf-dev pkg-config)"
        )
    libs = [n for n in ("simavr", "libelf") if not _pkg_config_ok(n)]
    if libs:
        return f"pkg-config finds no {', '.join(libs)} (apt-get install libsimavr-dev libelf-dev)"
    return None


def build_firmware(
    build_dir: str | Path | None = None,
    fw_dir: str | Path | None = None,
    *,
    calib_dir: str | Path | None = None,
    loop_hz: float | None = None,
    boot_standalone: bool = False,
) -> FirmwareBuild:
    """Build the firmware ELF and the simavr harnesses with ``make`` (incremental).

    Parameters
    ----------
    build_dir : str or Path, optional
        Output directory (default ``firmware/build``).
    fw_dir : str or Path, optional
        Firmware directory (default :func:`firmware_dir`).
    calib_dir : str or Path, optional
        Directory holding a ``calib.h`` (:func:`poise.hardware.calib_header.write_calib_header`)
        to build with, instead of the committed identity ``firmware/generated/calib.h``.
    loop_hz : float, optional
        Default loop rate in Hz (``POISE_LOOP_HZ``; default the LQR header's rate), 10 … 1000.
    boot_standalone : bool, default False
        Start in standalone mode at power-up (``POISE_BOOT_STANDALONE``; the host still arms).

    Returns
    -------
    FirmwareBuild

    Raises
    ------
    ToolchainMissingError
        If :func:`toolchain_problem` reports a problem, or ``make`` fails (with its output).
    """
    fw = firmware_dir() if fw_dir is None else Path(fw_dir)
    problem = toolchain_problem(fw)
    if problem:
        raise ToolchainMissingError(f"cannot build the firmware: {problem}")
    out = (fw / "build") if build_dir is None else Path(build_dir)
    args = ["make", "-C", str(fw), f"BUILD={out.resolve()}"]
    if calib_dir is not None:
        cdir = Path(calib_dir).resolve()
        if not (cdir / "calib.h").is_file():
            raise PoiseError(f"no calib.h in {cdir} (poise firmware build --calib writes one)")
        args.append(f"CALIB_DIR={cdir}")
    if loop_hz is not None:
        if not (isinstance(loop_hz, int | float) and 10.0 <= loop_hz <= 1000.0):
            raise PoiseError(f"loop_hz must be a rate in Hz within 10 ... 1000; got {loop_hz!r}")
        args.append(f"LOOP_HZ={float(loop_hz)!r}f")
    if boot_standalone:
        args.append("BOOT_STANDALONE=1")
    res = subprocess.run([*args, "all"], capture_output=True, text=True, check=False)
    if res.returncode != 0:
        raise ToolchainMissingError(f"make failed ({res.returncode}):\n{res.stdout}\n{res.stderr}")
    return FirmwareBuild(out / "poise.elf", out / "poise-simavr", fw / "generated" / "gains.h")


_FLOAT = r"([-+0-9.eE]+)f"


def read_lqr_header(path: str | Path) -> dict[str, Any]:
    """Read ``POISE_LQR_K``, ``POISE_LQR_U_MAX`` and ``POISE_LQR_DT_S`` from a gains header.

    Parameters
    ----------
    path : str or Path
        A header written by ``poise design lqr --header``.

    Returns
    -------
    dict
        ``"K"`` (ndarray, shape (1, n)), ``"u_max"`` (V) and ``"dt"`` (s).

    Raises
    ------
    PoiseError
        If a value is missing.
    """
    text = Path(path).read_text(encoding="utf-8")
    m_k = re.search(r"POISE_LQR_K\[1\]\[\d+\]\s*=\s*\{\s*\{([^}]*)\}", text)
    m_u = re.search(r"POISE_LQR_U_MAX\s*=\s*" + _FLOAT, text)
    m_dt = re.search(r"POISE_LQR_DT_S\s*=\s*" + _FLOAT, text)
    if not (m_k and m_u and m_dt):
        raise PoiseError(f"{path}: not a poise LQR header (POISE_LQR_K/U_MAX/DT_S missing)")
    k = [float(v.strip().rstrip("f")) for v in m_k.group(1).split(",") if v.strip()]
    return {"K": np.array([k]), "u_max": float(m_u.group(1)), "dt": float(m_dt.group(1))}


#: ATmega328P: 32 KiB flash (the UNO's optiboot takes the last 512 B), 2 KiB SRAM.
FLASH_BYTES = 32768
BOOTLOADER_BYTES = 512
SRAM_BYTES = 2048


@dataclass(frozen=True)
class FirmwareSize:
    """Section sizes of an AVR ELF in bytes (``avr-size``).

    Attributes
    ----------
    text, data, bss : int
        Code and constants, initialised data, zeroed data.
    """

    text: int
    data: int
    bss: int

    @property
    def flash(self) -> int:
        """Flash used: ``text + data`` (the initial values of ``data`` live in flash)."""
        return self.text + self.data

    @property
    def ram(self) -> int:
        """Static RAM used: ``data + bss`` (the stack comes on top)."""
        return self.data + self.bss

    def summary(self) -> str:
        """One line: flash and RAM against the UNO's budget."""
        avail = FLASH_BYTES - BOOTLOADER_BYTES
        return (
            f"flash {self.flash} B of {avail} B ({100 * self.flash / avail:.1f} %, optiboot "
            f"excluded), RAM {self.ram} B of {SRAM_BYTES} B ({100 * self.ram / SRAM_BYTES:.1f} %"
            " static, before the stack)"
        )


def firmware_size(elf: str | Path) -> FirmwareSize:
    """Sizes of an AVR ELF from ``avr-size`` (Berkeley format).

    Parameters
    ----------
    elf : str or Path
        The firmware ELF (``FirmwareBuild.elf``).

    Returns
    -------
    FirmwareSize

    Raises
    ------
    ToolchainMissingError
        ``avr-size`` is missing (package binutils-avr) or fails.
    """
    tool = shutil.which("avr-size")
    if tool is None:
        raise ToolchainMissingError("avr-size not found (apt-get install binutils-avr)")
    res = subprocess.run([tool, str(elf)], capture_output=True, text=True, check=False)
    lines = res.stdout.strip().splitlines()
    if res.returncode != 0 or len(lines) < 2:
        raise ToolchainMissingError(f"avr-size {elf} failed: {res.stderr.strip()}")
    text, data, bss = (int(v) for v in lines[1].split()[:3])
    return FirmwareSize(text, data, bss)
