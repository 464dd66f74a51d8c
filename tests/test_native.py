"""The fast start: kernels made on first use (poise._jit) and run from their saved native
object code without numba (poise._native, poise._native_elf)."""

from __future__ import annotations

import json
import os
import pickle
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from poise import _jit, _native, _native_save
from poise._native_elf import analyse

pytestmark = pytest.mark.skipif(not _native.enabled(), reason="no native path on this platform")

KERNELS = textwrap.dedent(
    """
    import numpy as np

    from poise._jit import njit


    @njit(cache=True)
    def axpy(a, x, y, out):
        s = 0.0
        for i in range(x.shape[0]):
            out[i] = a * x[i] + y[i]
            s += out[i]
        return s


    @njit(cache=True)
    def alloc(x):
        t = np.empty(x.shape[0])
        t[:] = x
        return t.sum()


    @njit(cache=True)
    def pair(n, flag):
        return (n, 2 * n) if flag else (0, 0)


    @njit(cache=True)
    def guard(x):
        if x < 0.0:
            raise ValueError("x must not be negative")
        return x


    @njit(cache=True)
    def outer(x):
        out = np.zeros(x.shape[0])
        return axpy(1.0, x, x, out)  # a lazy kernel compiled into another
    """
)

RUN = textwrap.dedent(
    """
    import json, sys
    import numpy as np
    sys.path.insert(0, sys.argv[1])
    import kern
    from poise import _jit
    calls = sys.argv[2].split(",")
    x = np.arange(5.0)
    out = np.zeros(5)
    r = {}
    if "axpy" in calls:
        r["axpy"] = kern.axpy(2.0, x, np.ones(5), out)
        r["out"] = out.tolist()
    if "pair" in calls:
        r["pair"] = list(kern.pair(3, True))
    if "guard" in calls:
        r["guard_ok"] = kern.guard(1.5)
        try:
            kern.guard(-1.0)
        except ValueError as exc:
            r["guard"] = str(exc)
    if "many" in calls:
        for _ in range(_jit.NATIVE_CALLS_MAX + 6):
            r["many"] = kern.axpy(0.5, x, x, out)
    if "alloc" in calls:
        r["alloc"] = kern.alloc(x)
    if "outer" in calls:
        r["outer"] = kern.outer(x)
    r["numba_imported"] = "numba" in sys.modules
    r["numba_started"] = _jit.numba_started()
    print(json.dumps(r))
    """
)


@pytest.fixture
def kern_dir(tmp_path: Path) -> Path:
    (tmp_path / "kern.py").write_text(KERNELS)
    return tmp_path


def _run(kern_dir: Path, calls: str, cache: Path, **env: str) -> dict:
    e = {**os.environ, "POISE_NATIVE_CACHE": str(cache), "NUMBA_CACHE_DIR": str(kern_dir / "nb")}
    e.update(env)
    out = subprocess.run(
        [sys.executable, "-c", RUN, str(kern_dir), calls],
        capture_output=True,
        text=True,
        env=e,
        check=True,
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_a_second_process_runs_the_saved_kernels_without_numba(kern_dir: Path) -> None:
    cache = kern_dir / "native"
    first = _run(kern_dir, "axpy,pair,guard,alloc", cache)
    assert first["numba_imported"]  # nothing saved yet: numba ran them, and saved three
    saved = sorted(p.name.split("-")[0] for p in cache.glob("*.o"))
    assert saved == ["kern.axpy", "kern.guard", "kern.pair"]  # alloc allocates: not saved
    marker = json.loads(next(cache.glob("kern.alloc-*.json")).read_text())
    assert not marker["native"] and "NRT_MemInfo_alloc" in marker["why"]
    second = _run(kern_dir, "axpy,pair,guard", cache)
    assert not second["numba_imported"]
    assert second["axpy"] == first["axpy"] == 25.0
    assert second["out"] == first["out"] == [1.0, 3.0, 5.0, 7.0, 9.0]
    assert second["pair"] == [3, 6]
    assert second["guard_ok"] == 1.5
    assert second["guard"] == first["guard"] == "x must not be negative"  # numba's exception
    # a kernel that does not qualify starts numba, and the result is numba's
    third = _run(kern_dir, "axpy,alloc", cache)
    assert third["numba_imported"] and third["alloc"] == 10.0 and third["axpy"] == 25.0


def test_hot_kernels_and_kernels_inside_kernels_go_to_numba(kern_dir: Path) -> None:
    cache = kern_dir / "native"
    _run(kern_dir, "axpy", cache)
    hot = _run(kern_dir, "many", cache)
    assert hot["numba_started"]  # after NATIVE_CALLS_MAX native calls numba takes over
    assert hot["many"] == 0.5 * 10 + 10
    inner = _run(kern_dir, "outer", cache)
    assert inner["outer"] == 20.0


def test_native_off_and_stale_objects_use_numba(kern_dir: Path) -> None:
    cache = kern_dir / "native"
    _run(kern_dir, "axpy", cache)
    assert _run(kern_dir, "axpy", cache, POISE_NATIVE="0")["numba_imported"]
    meta_path = next(cache.glob("kern.axpy-*.json"))
    meta = json.loads(meta_path.read_text())
    meta_path.write_text(json.dumps({**meta, "stamp": "another poise"}))
    stale = _run(kern_dir, "axpy", cache)
    assert stale["numba_imported"] and stale["axpy"] == 25.0
    assert json.loads(meta_path.read_text())["stamp"] == meta["stamp"]  # saved again
    obj = next(cache.glob("kern.axpy-*.o"))
    obj.write_bytes(obj.read_bytes()[:-8] + b"corrupt!")  # no longer the object saved
    broken = _run(kern_dir, "axpy", cache)
    assert broken["numba_imported"] and broken["axpy"] == 25.0


def test_signature_keys_follow_numba_types() -> None:
    a = np.zeros((4, 3))
    ro = a.copy()
    ro.flags.writeable = False
    key = _native.signature_key([a, a.T, a[:, 1], ro, 1.0, 2, True, None, np.float32(1)])
    assert key == ("af82Cw1", "af82Fw1", "af81Aw1", "af82Cr1", "f8", "i8", "b1", "n", "f4")
    assert _native.signature_key([np.zeros(2, dtype=object)]) is None
    assert _native.signature_key([2**70]) is None
    assert _native.signature_key(["text"]) is None
    assert _native.signature_key([(1.0, 2.0)]) is None


def test_snapshot_keeps_shared_memory_shared() -> None:
    p = np.arange(36.0).reshape(6, 6)
    snap = _native_save.snapshot([p, p.reshape(36), 3.0])
    assert snap is not None
    snap[1][7] = -1.0
    assert snap[0][1, 1] == -1.0 and p[1, 1] == 7.0  # shared in the copy, not with p


def test_analyse_lists_what_the_kernel_can_reach() -> None:
    from poise.io._csv_kernels import count_newlines

    buf = np.frombuffer(b"1,2\n3,4\n", dtype=np.uint8)
    assert count_newlines(buf, 0, len(buf)) == 2
    found = _native_save._numba_object(count_newlines, [buf, 0, len(buf)])
    assert found is not None
    obj, fndesc, _ = found
    syms = analyse(obj, fndesc.llvm_func_name)
    assert set(syms.reachable) <= set(syms.undefined)
    assert any(s.startswith("Py") for s in syms.undefined)  # numba's CPython wrapper needs them
    assert not any(s.startswith(("Py", "numba_")) for s in syms.reachable)
    with pytest.raises(ValueError, match="does not define"):
        analyse(obj, "no_such_function")
    with pytest.raises(ValueError, match="ELF"):
        analyse(b"not an object file", "f")


def test_kernels_pickle_by_reference() -> None:
    from poise.rotation import _euler_kernels

    k = _euler_kernels._euler_from_quat_impl
    assert isinstance(k, _jit.Kernel)
    assert pickle.loads(pickle.dumps(k)) is k
    with pytest.raises(TypeError, match="keyword"):
        _jit.njit("f8(f8)")


def test_poise_fuse_starts_without_numba_and_writes_the_same_file(tmp_path: Path) -> None:
    """Issue 9: the warm start of ``poise fuse`` imports no numba; its output is byte-equal
    to the numba path's."""
    from poise.io.imu_csv import write_imu_csv

    rng = np.random.default_rng(3)
    n = 1500
    t = np.arange(n) / 100.0
    gyr = 0.5 * np.sin(np.outer(t, [0.7, 1.1, 0.3])) + rng.normal(0, 0.01, (n, 3))
    acc = np.tile([0.0, 0.0, 9.81], (n, 1)) + rng.normal(0, 0.05, (n, 3))
    mag = np.tile([20.0, 0.0, -40.0], (n, 1)) + rng.normal(0, 0.3, (n, 3))
    log = tmp_path / "log.csv"
    write_imu_csv(log, t, gyr=gyr, acc=acc, mag=mag)
    script = textwrap.dedent(
        """
        import sys
        from poise.cli import main
        try:
            main(sys.argv[1:])
        except SystemExit as exc:
            assert not exc.code, exc.code
        print("numba" in sys.modules)
        """
    )
    env = {**os.environ, "POISE_NATIVE_CACHE": str(tmp_path / "native")}

    def fuse(out: str, **extra: str) -> str:
        args = ["fuse", str(log), "--filter", "mekf", "-o", str(tmp_path / out), "-q"]
        res = subprocess.run(
            [sys.executable, "-c", script, *args],
            capture_output=True,
            text=True,
            env={**env, **extra},
            check=True,
        )
        return res.stdout.strip().splitlines()[-1]

    fuse("a.csv")  # saves the kernels' object code
    assert fuse("b.csv") == "False"
    assert fuse("c.csv", POISE_NATIVE="0") == "True"
    assert (tmp_path / "b.csv").read_bytes() == (tmp_path / "c.csv").read_bytes()
