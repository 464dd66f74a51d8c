"""Saving a kernel's native object code after numba has run it (see :mod:`poise._native`).

Private helper of :mod:`poise._jit`, used only in a process where numba runs: it takes the
object code from numba's cache, checks that the kernel qualifies
(:func:`poise._native_elf.analyse`) and that the loaded code gives numba's results bit for
bit, and writes it with its description, or a marker saying why it does not qualify.
"""

from __future__ import annotations

import hashlib
import json
import struct
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from poise import _native as N

#: the largest total size of the arguments for which the first save is checked by reruns
CHECK_MAX_BYTES = 64 * 2**20


def _write(path: Path, data: bytes) -> None:
    from poise.io._atomic import atomic_write

    with atomic_write(path, "wb", encoding=None) as f:
        f.write(data)


def _numba_object(dispatcher: Any, args: Sequence[object]) -> tuple[bytes, Any, Any] | None:
    """numba's cached object code, function descriptor and signature for these arguments."""
    from numba import typeof

    sig = tuple(typeof(a) for a in args)
    if sig not in dispatcher.overloads:
        return None
    cache = dispatcher._cache  # noqa: SLF001 - numba keeps the object code only there
    key = cache._index_key(sig, dispatcher.targetctx.codegen())  # noqa: SLF001
    data = cache._cache_file.load(key)  # noqa: SLF001
    if not data:
        return None
    libdata, fndesc, _env, signature, objectmode, _lifted, _typeann, reload_init = data[:8]
    if objectmode or reload_init or libdata[1] != "object":
        return None
    return libdata[2][0], fndesc, signature


def _result_kinds(restype: Any) -> tuple[list[str], bool] | None:
    from numba.core import types

    def kind(t: Any) -> str | None:
        if isinstance(t, types.Boolean):
            return "b1"
        if isinstance(t, (types.Integer, types.Float)):
            k = np.dtype(str(t)).str[1:]
            return k if k in N.RESULT_FORMATS else None
        return None

    if isinstance(restype, types.NoneType):
        return [], True
    if isinstance(restype, types.BaseTuple):
        kinds = [kind(t) for t in restype.types]
        if all(k in ("i8", "u8", "f8") for k in kinds):
            return [k for k in kinds if k], False
        return None
    k = kind(restype)
    return ([k], True) if k else None


def snapshot(args: Sequence[object]) -> list[object] | None:
    """Copies of the arguments for the check of a first save, or None when they are too big
    or an array is a view of a non-contiguous one.

    Arguments that share memory (``p`` and ``p.reshape(36)``) share it in the copies too: each
    array's root (the array its ``.base`` chain ends at) is copied once, and the argument is
    made again as a view of that copy with its offset and strides.
    """

    def root_of(a: np.ndarray) -> np.ndarray:
        while isinstance(a.base, np.ndarray):
            a = a.base
        return a

    roots = {id(r): r for r in (root_of(a) for a in args if isinstance(a, np.ndarray))}
    if sum(r.nbytes for r in roots.values()) > CHECK_MAX_BYTES or not all(
        r.flags.c_contiguous or r.flags.f_contiguous for r in roots.values()
    ):
        return None
    copies = {k: r.copy(order="A") for k, r in roots.items()}
    out: list[object] = []
    for a in args:
        if not isinstance(a, np.ndarray):
            out.append(a)
            continue
        root = root_of(a)
        view = (
            np.ndarray(
                a.shape,
                a.dtype,
                buffer=copies[id(root)],
                offset=a.ctypes.data - root.ctypes.data,
                strides=a.strides,
            )
            if a.size
            else a.copy()
        )
        view.flags.writeable = a.flags.writeable  # numba types read-only arrays apart
        out.append(view)
    return out


def _same(a: object, b: object) -> bool:
    if isinstance(a, np.ndarray):
        return isinstance(b, np.ndarray) and a.shape == b.shape and a.tobytes() == b.tobytes()
    if isinstance(a, tuple):
        return isinstance(b, tuple) and len(a) == len(b) and all(map(_same, a, b))
    if isinstance(a, float) or isinstance(b, float):
        return struct.pack("<d", float(a)) == struct.pack("<d", float(b))  # type: ignore[arg-type]
    return bool(a == b)


def save(name: str, dispatcher: Any, key: tuple[str, ...], before: Sequence[object]) -> bool:
    """Save the object code numba holds for the kernel, after checking it on ``before``.

    The check runs the kernel twice on private copies of the arguments as they were before
    the caller's call (so other threads writing into the same arrays cannot disturb it):
    once through numba and once through the loaded object code. The arrays and the results
    must be equal to the bit.

    Parameters
    ----------
    name : str
        The kernel's name (``module.qualname``).
    dispatcher : numba dispatcher
        The kernel as numba compiled it, already called with such arguments.
    key : tuple of str
        :func:`signature_key` of the arguments.
    before : sequence
        :func:`snapshot` of the arguments, taken before the caller's call; used up.

    Returns
    -------
    bool
        True when saved; False when the kernel does not qualify (see the module notes), the
        object code is not in numba's cache, the check failed or the folder is not writable.
    """
    try:
        found = _numba_object(dispatcher, before)
        if found is None:
            return False
        obj, fndesc, signature = found
        kinds = _result_kinds(signature.return_type)
        if kinds is None:
            return _refuse(name, key, f"result type {signature.return_type}")
        from poise._native_elf import analyse

        syms = analyse(obj, fndesc.llvm_func_name)
        bad = [
            s
            for s in syms.reachable
            if s not in N.UNREACHED_AT_RUN_TIME
            and (s.startswith(("numba_", "NRT_", "Py", "_Py")) or "Numba" in s)
        ]
        if bad:
            return _refuse(name, key, "reaches " + ", ".join(bad))
        meta = {
            "name": name,
            "key": list(key),
            "entry": fndesc.llvm_func_name,
            "result": kinds[0],
            "scalar": kinds[1],
            "undefined": list(syms.undefined),
            "reachable": list(syms.reachable),
            "magic": list(dispatcher.targetctx.codegen().magic_tuple()),
            "stamp": N._stamp(),
            "sha1": hashlib.sha1(obj).hexdigest(),
        }
        engine = N._get_engine()
        if meta["magic"] != engine.magic:
            return False
        with engine.lock:
            address = engine.load(obj, meta)
        if not address:
            return False
        fn = N.NativeFunction(address, key, meta["result"], meta["scalar"])
        mine = snapshot(before)
        if mine is None:
            return False
        expected = dispatcher(*before)
        got = fn(mine)
        if not (_same(expected, got) and all(map(_same, before, mine))):
            return _refuse(name, key, "its native results differ from numba's")
        obj_path, meta_path = N._paths(name, key)
        obj_path.parent.mkdir(parents=True, exist_ok=True)
        _write(obj_path, obj)
        _write(meta_path, json.dumps(meta).encode())
        return True
    except Exception:  # noqa: BLE001 - saving is an optimisation: never fail the caller
        return False


def _refuse(name: str, key: tuple[str, ...], why: str) -> bool:
    """Leave a marker saying the kernel does not qualify, and why; returns False."""
    meta = {"name": name, "key": list(key), "native": False, "why": why, "stamp": N._stamp()}
    meta_path = N._paths(name, key)[1]
    meta_path.parent.mkdir(parents=True, exist_ok=True)
    _write(meta_path, json.dumps(meta).encode())
    return False
