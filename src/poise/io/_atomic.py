"""The one atomic file writer of poise (private): a file is replaced only once it is complete.

:func:`atomic_write` yields a file object; what is written goes to a temporary file in the
target's directory that replaces the target (``os.replace``) only when the block ends without
an error. The result keeps the permission bits of the file it replaces (a new file gets
``0o666 & ~umask``, as ``open`` would give it).

Nothing is left behind when the write fails:

* an exception, ``KeyboardInterrupt`` (Ctrl-C) or ``SystemExit`` inside the block removes the
  temporary file and propagates;
* SIGTERM and SIGHUP (while their handler is the default or a Python function, in the main
  thread) are caught only while the block runs: the temporary file is removed, the previous
  handler is restored and the signal raised again, so the process still ends as it would have;
* SIGKILL cannot be caught: on Linux the temporary file is an unnamed ``O_TMPFILE`` inode that
  only gets a name (``linkat`` of ``/proc/self/fd/N``) just before the final rename, so a kill
  leaves nothing. Elsewhere (or on a file system without ``O_TMPFILE``) it is a named hidden
  file ``.NAME.XXXXXXXX.tmp`` beside the target, which a SIGKILL can leave behind.

A symbolic link as target is followed: the file it points to is replaced, the link stays.
"""

from __future__ import annotations

import contextlib
import errno
import os
import secrets
import signal
import stat
import tempfile
import threading
from collections.abc import Iterator
from pathlib import Path
from typing import IO, Any, Literal

__all__ = ["atomic_write", "atomic_write_text", "atomic_savefig", "new_file_mode", "target_mode"]

#: Linux's flag for an unnamed file in a directory (None where the platform lacks it).
_O_TMPFILE: int | None = getattr(os, "O_TMPFILE", None)
#: Terminating signals cleaned up after (SIGINT arrives as KeyboardInterrupt anyway).
_SIGNALS = tuple(getattr(signal, n) for n in ("SIGTERM", "SIGHUP") if hasattr(signal, n))
#: errno values of ``open(dir, O_TMPFILE)`` on a file system or kernel without it.
_NO_TMPFILE = {errno.EOPNOTSUPP, errno.EISDIR, errno.EINVAL, errno.ENOTSUP}


class _Terminated(BaseException):
    """Raised by the temporary signal handler inside :func:`atomic_write`."""

    def __init__(self, signum: int) -> None:
        super().__init__(signum)
        self.signum = signum


def _umask() -> int:
    """The process's umask (read without changing it where ``/proc`` tells it)."""
    try:
        with open("/proc/self/status", encoding="ascii") as f:
            for line in f:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    old = os.umask(0o022)
    os.umask(old)
    return old


def new_file_mode() -> int:
    """Permission bits a new file gets from ``open``: ``0o666 & ~umask``.

    Returns
    -------
    int
        E.g. ``0o644`` under the usual umask 022.
    """
    return 0o666 & ~_umask()


def target_mode(path: str | Path) -> int:
    """Permission bits the file written to ``path`` will have.

    Parameters
    ----------
    path : str or Path
        Target file (symbolic links followed).

    Returns
    -------
    int
        Those of the existing file, else :func:`new_file_mode`.
    """
    try:
        return stat.S_IMODE(os.stat(path).st_mode)
    except FileNotFoundError:
        return new_file_mode()


def _open_unnamed(directory: Path) -> int | None:
    """An ``O_TMPFILE`` descriptor in ``directory``, or None where that is not supported."""
    if _O_TMPFILE is None or not os.path.isdir("/proc/self/fd"):
        return None
    try:
        return os.open(directory, _O_TMPFILE | os.O_WRONLY | getattr(os, "O_CLOEXEC", 0), 0o600)
    except OSError as exc:
        if exc.errno in _NO_TMPFILE:
            return None
        raise


def _link_unnamed(fd: int, directory: Path, name: str) -> None:
    """Give the ``O_TMPFILE`` inode ``fd`` the name ``directory / name``.

    ``linkat(AT_SYMLINK_FOLLOW)`` of ``/proc/self/fd/N``; :func:`os.link` uses ``linkat``
    (rather than ``link``, which would not follow the descriptor's link) only when given a
    directory descriptor.
    """
    dfd = os.open(directory, os.O_RDONLY)
    try:
        os.link(f"/proc/self/fd/{fd}", name, dst_dir_fd=dfd, follow_symlinks=True)
    finally:
        os.close(dfd)


def _raise_terminated(signum: int, frame: Any) -> None:
    raise _Terminated(signum)


def _install_handlers() -> list[tuple[int, Any]]:
    """Install :func:`_raise_terminated` for :data:`_SIGNALS` (main thread only)."""
    if threading.current_thread() is not threading.main_thread():
        return []
    saved = []
    for sig in _SIGNALS:
        old = signal.getsignal(sig)
        if old is signal.SIG_IGN or old is None:  # ignored (nohup) or set outside Python
            continue
        signal.signal(sig, _raise_terminated)
        saved.append((sig, old))
    return saved


def _restore_handlers(saved: list[tuple[int, Any]]) -> None:
    for sig, old in saved:
        signal.signal(sig, old)


def _check_target(p: Path) -> Path:
    """The file to replace (``p`` with symbolic links followed), checked."""
    real = Path(os.path.realpath(p))
    if real.is_dir():
        raise IsADirectoryError(errno.EISDIR, "Is a directory", str(p))
    parent = real.parent
    if not parent.exists():
        raise FileNotFoundError(errno.ENOENT, "No such directory", str(parent))
    if not parent.is_dir():
        raise NotADirectoryError(errno.ENOTDIR, "Not a directory", str(parent))
    return real


@contextlib.contextmanager
def atomic_write(
    path: str | Path,
    mode: Literal["w", "wb"] = "w",
    *,
    encoding: str | None = "utf-8",
    newline: str | None = None,
) -> Iterator[IO[Any]]:
    """Write a file atomically: ``with atomic_write(path) as f: f.write(...)``.

    Parameters
    ----------
    path : str or Path
        Target file; its directory must exist. Replaced when the block ends normally.
    mode : {"w", "wb"}, default "w"
        Text or binary.
    encoding : str or None, default "utf-8"
        Text encoding (text mode only).
    newline : str or None, default None
        As :func:`open` (text mode only).

    Yields
    ------
    file object
        Open for writing; closed by the context manager.

    Raises
    ------
    FileNotFoundError
        The directory does not exist.
    NotADirectoryError
        The directory is a file.
    IsADirectoryError
        ``path`` is a directory.
    PermissionError
        The directory is not writable.
    InterruptedError
        SIGTERM or SIGHUP arrived during the write and the previous (Python) handler
        returned instead of ending the process.
    """
    if mode not in ("w", "wb"):
        raise ValueError(f"mode must be 'w' or 'wb'; got {mode!r}")
    real = _check_target(Path(path))
    directory = real.parent
    perm = target_mode(real)
    saved = _install_handlers()
    terminated: _Terminated | None = None
    fd = _open_unnamed(directory)
    tmp: str | None = None
    try:
        if fd is None:
            fd, tmp = tempfile.mkstemp(prefix=f".{real.name}.", suffix=".tmp", dir=directory)
        kw: dict[str, Any] = {} if mode == "wb" else {"encoding": encoding, "newline": newline}
        with os.fdopen(fd, mode, **kw) as f:
            fd = None  # owned by f now
            yield f
            f.flush()
            os.fsync(f.fileno())
            os.fchmod(f.fileno(), perm)
            if tmp is None:  # unnamed: give it a name next to the target, then rename
                name = f".{real.name}.{secrets.token_hex(4)}.tmp"
                _link_unnamed(f.fileno(), directory, name)
                tmp = str(directory / name)
            os.replace(tmp, real)
            tmp = None
    except _Terminated as exc:
        terminated = exc
    finally:
        if fd is not None:
            os.close(fd)
        if tmp is not None:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(tmp)
        _restore_handlers(saved)
    if terminated is not None:
        signal.raise_signal(terminated.signum)  # the restored handler: the default ends here
        raise InterruptedError(
            errno.EINTR, f"write interrupted by signal {terminated.signum}", str(path)
        )
    with contextlib.suppress(OSError):  # make the rename durable (best effort)
        dfd = os.open(directory, os.O_RDONLY)
        try:
            os.fsync(dfd)
        finally:
            os.close(dfd)


def atomic_write_text(path: str | Path, text: str, *, encoding: str = "utf-8") -> Path:
    """Write ``text`` to ``path`` with :func:`atomic_write`.

    Parameters
    ----------
    path : str or Path
        Target file; its directory must exist.
    text : str
        The whole contents.
    encoding : str, default "utf-8"

    Returns
    -------
    Path
        ``path`` as a :class:`~pathlib.Path`.
    """
    with atomic_write(path, "w", encoding=encoding) as f:
        f.write(text)
    return Path(path)


def atomic_savefig(fig: Any, path: str | Path, *, dpi: float = 100) -> Path:
    """Save a matplotlib figure with :func:`atomic_write` (parent directories created).

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure (not closed here).
    path : str or Path
        Output file; its suffix gives the format (``.png`` if none).
    dpi : float, default 100
        Resolution.

    Returns
    -------
    Path
        ``path`` as a :class:`~pathlib.Path`.
    """
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    with atomic_write(out, "wb") as f:
        fig.savefig(f, format=out.suffix[1:].lower() or "png", dpi=dpi)
    return out
