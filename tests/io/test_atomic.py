"""``poise.io._atomic``: modes kept, umask for new files, no temporary left on errors or signals."""

from __future__ import annotations

import os
import signal
import stat
import subprocess
import sys
import textwrap
import threading
from pathlib import Path

import pytest

import poise.io._atomic as atomic_mod
from poise.io._atomic import atomic_write, atomic_write_text

LINUX = sys.platform.startswith("linux")


def _mode(p: Path) -> int:
    return stat.S_IMODE(os.stat(p).st_mode)


@pytest.fixture(params=["unnamed", "named"])
def kind(request: pytest.FixtureRequest, monkeypatch: pytest.MonkeyPatch) -> str:
    """Both temporary-file strategies: Linux's O_TMPFILE and the named fallback."""
    if request.param == "named":
        monkeypatch.setattr(atomic_mod, "_O_TMPFILE", None)
    elif atomic_mod._O_TMPFILE is None:
        pytest.skip("no O_TMPFILE on this platform")
    return request.param


@pytest.mark.parametrize("perm", [0o644, 0o600, 0o640, 0o664])
def test_existing_mode_is_kept(tmp_path: Path, kind: str, perm: int) -> None:
    p = tmp_path / "o.csv"
    p.write_text("old")
    os.chmod(p, perm)
    atomic_write_text(p, "new")
    assert p.read_text() == "new" and _mode(p) == perm
    assert os.listdir(tmp_path) == ["o.csv"]


@pytest.mark.parametrize("umask", [0o022, 0o027, 0o077, 0o002])
def test_new_file_follows_the_umask(tmp_path: Path, kind: str, umask: int) -> None:
    old = os.umask(umask)
    try:
        atomic_write_text(tmp_path / "n.json", "{}")
    finally:
        os.umask(old)
    assert _mode(tmp_path / "n.json") == 0o666 & ~umask


def test_binary_mode_and_symlink_followed(tmp_path: Path, kind: str) -> None:
    real = tmp_path / "real.png"
    real.write_bytes(b"old")
    link = tmp_path / "link.png"
    link.symlink_to(real)
    with atomic_write(link, "wb") as f:
        f.write(b"\x89PNG")
    assert link.is_symlink() and real.read_bytes() == b"\x89PNG"
    assert sorted(os.listdir(tmp_path)) == ["link.png", "real.png"]


@pytest.mark.parametrize("exc", [RuntimeError("boom"), KeyboardInterrupt(), SystemExit(3)])
def test_an_error_keeps_the_old_file_and_leaves_nothing(
    tmp_path: Path, kind: str, exc: BaseException
) -> None:
    p = tmp_path / "keep.csv"
    p.write_text("old")
    with pytest.raises(type(exc)), atomic_write(p) as f:
        f.write("half")
        raise exc
    assert p.read_text() == "old" and os.listdir(tmp_path) == ["keep.csv"]


def test_signal_handlers_are_restored(tmp_path: Path) -> None:
    before = signal.getsignal(signal.SIGTERM)
    with atomic_write(tmp_path / "x") as f:
        assert signal.getsignal(signal.SIGTERM) is not before
        f.write("x")
    assert signal.getsignal(signal.SIGTERM) is before


def test_a_thread_writes_without_touching_the_handlers(tmp_path: Path) -> None:
    seen = []

    def work() -> None:
        with atomic_write(tmp_path / "t.txt") as f:
            seen.append(signal.getsignal(signal.SIGTERM))
            f.write("t")

    th = threading.Thread(target=work)
    th.start()
    th.join()
    assert seen == [signal.getsignal(signal.SIGTERM)] and (tmp_path / "t.txt").read_text() == "t"


def test_errors_name_the_path(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError, match="no-dir"):
        atomic_write_text(tmp_path / "no-dir" / "x.csv", "x")
    (tmp_path / "file").write_text("")
    with pytest.raises(NotADirectoryError, match="file"):
        atomic_write_text(tmp_path / "file" / "x.csv", "x")
    with pytest.raises(IsADirectoryError, match=str(tmp_path)):
        atomic_write_text(tmp_path, "x")
    with pytest.raises(ValueError, match="mode"):
        atomic_write(tmp_path / "x", "a").__enter__()


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only directories")
def test_read_only_directory(tmp_path: Path, kind: str) -> None:
    d = tmp_path / "ro"
    d.mkdir()
    d.chmod(0o555)
    try:
        with pytest.raises(PermissionError) as info:
            atomic_write_text(d / "x.csv", "x")
        assert str(d) in str(info.value)
    finally:
        d.chmod(0o755)


_CHILD = textwrap.dedent(
    """
    import sys, time
    import poise.io._atomic as a
    if sys.argv[2] == "named":
        a._O_TMPFILE = None
    with a.atomic_write(sys.argv[1]) as f:
        f.write("x" * 1_000_000)
        f.flush()
        print("writing", flush=True)
        time.sleep(60)
    """
)


def _child_mid_write(p: Path, kind: str) -> subprocess.Popen[str]:
    proc = subprocess.Popen(
        [sys.executable, "-c", _CHILD, str(p), kind], stdout=subprocess.PIPE, text=True
    )
    assert proc.stdout is not None and proc.stdout.readline().strip() == "writing"
    return proc


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGHUP])
def test_sigterm_mid_write_leaves_no_temporary(tmp_path: Path, kind: str, sig: int) -> None:
    p = tmp_path / "out.csv"
    p.write_text("old")
    os.chmod(p, 0o644)
    proc = _child_mid_write(p, kind)
    if kind == "named":  # the named temporary is there while writing
        assert len(os.listdir(tmp_path)) == 2
    proc.send_signal(sig)
    assert proc.wait(timeout=30) == -sig  # still ended by the signal, after cleaning up
    assert os.listdir(tmp_path) == ["out.csv"]
    assert p.read_text() == "old" and _mode(p) == 0o644


@pytest.mark.skipif(not LINUX or atomic_mod._O_TMPFILE is None, reason="needs Linux O_TMPFILE")
def test_sigkill_mid_write_leaves_no_temporary(tmp_path: Path) -> None:
    p = tmp_path / "out.csv"
    p.write_text("old")
    proc = _child_mid_write(p, "unnamed")
    assert os.listdir(tmp_path) == ["out.csv"]  # the data lives in an unnamed inode
    proc.kill()
    assert proc.wait(timeout=30) == -signal.SIGKILL
    assert os.listdir(tmp_path) == ["out.csv"] and p.read_text() == "old"
