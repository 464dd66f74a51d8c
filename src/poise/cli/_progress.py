"""Progress of a long job on stderr, with the time left (not a command).

On a terminal: one bar redrawn in place (``label [#####-----] 45 % 9/20 1.2 s ETA 1.5 s``);
otherwise (a pipe, a log file, a test): one plain line per update,
``label: 9/20 (45 %, 1.2 s, ETA 1.5 s) item``. Nothing with ``-q/--quiet``.
"""

from __future__ import annotations

import shutil
import sys
import time
from types import TracebackType
from typing import IO

from poise.cli._common import is_quiet

__all__ = ["Progress", "format_seconds"]


def format_seconds(s: float) -> str:
    """``0.4 s``, ``12 s``, ``3 min 05 s``, ``1 h 02 min``."""
    if s != s or s < 0:
        return "?"
    if s < 10:
        return f"{s:.1f} s"
    if s < 90:
        return f"{s:.0f} s"
    m, sec = divmod(int(round(s)), 60)
    if m < 90:
        return f"{m} min {sec:02d} s"
    h, m = divmod(m, 60)
    return f"{h} h {m:02d} min"


class Progress:
    """Progress of ``total`` steps on stderr (a bar on a terminal, else lines).

    Parameters
    ----------
    total : int
        Number of steps.
    label : str
        What runs (``"fuse"``, ``"bench"``).
    unit : str, default ""
        Appended to the counts (e.g. ``" samples"``).
    enabled : bool, optional
        Show anything [default: not ``--quiet``].
    stream : file object, optional
        Where [default: stderr].
    tty : bool, optional
        Draw a bar in place [default: when ``stream`` is a terminal].
    """

    def __init__(
        self,
        total: int,
        label: str,
        *,
        unit: str = "",
        enabled: bool | None = None,
        stream: IO[str] | None = None,
        tty: bool | None = None,
    ) -> None:
        self.total = max(int(total), 0)
        self.label = label
        self.unit = unit
        self.enabled = (not is_quiet()) if enabled is None else enabled
        self.stream = stream if stream is not None else sys.stderr
        if tty is None:
            isatty = getattr(self.stream, "isatty", None)
            tty = bool(isatty and isatty())
        self.tty = tty
        self.done = 0
        self.t0 = time.perf_counter()
        self._drawn = False

    def __enter__(self) -> Progress:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    def elapsed(self) -> float:
        """Seconds since the start."""
        return time.perf_counter() - self.t0

    def eta(self) -> float:
        """Estimated seconds left (NaN before the first step)."""
        if self.done <= 0:
            return float("nan")
        return self.elapsed() / self.done * max(self.total - self.done, 0)

    def update(self, done: int | None = None, *, advance: int = 1, item: str = "") -> None:
        """Count steps (``done`` in all, or ``advance`` more) and show the progress.

        Parameters
        ----------
        done : int, optional
            Steps done so far; default: ``advance`` more than before.
        advance : int, default 1
            Steps just done (when ``done`` is not given).
        item : str, default ""
            What was just done or runs now, shown after the counts.
        """
        self.done = min(self.done + advance if done is None else int(done), self.total)
        if not self.enabled:
            return
        pct = 100.0 * self.done / self.total if self.total else 100.0
        counts = f"{self.done}/{self.total}{self.unit}"
        times = f"{format_seconds(self.elapsed())}, ETA {format_seconds(self.eta())}"
        if not self.tty:
            tail = f" {item}" if item else ""
            self._write(f"{self.label}: {counts} ({pct:.0f} %, {times}){tail}\n")
            return
        width = shutil.get_terminal_size((100, 20)).columns
        filled = int(round(24 * pct / 100))
        line = f"{self.label} [{'#' * filled}{'-' * (24 - filled)}] {pct:3.0f} % {counts} {times}"
        if item:
            line += f"  {item}"
        self._write("\r\x1b[K" + line[: max(width - 1, 20)])
        self._drawn = True

    def note(self, text: str) -> None:
        """A line that stays (e.g. a failure), printed above the bar."""
        if not self.enabled:
            return
        if self._drawn:
            self._write("\r\x1b[K")
            self._drawn = False
        self._write(text + "\n")

    def close(self) -> None:
        """End the bar's line (on a terminal)."""
        if self._drawn:
            self._write("\n")
            self._drawn = False

    def _write(self, text: str) -> None:
        self.stream.write(text)
        self.stream.flush()
