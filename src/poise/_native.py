"""Kernels run from their compiled object code without numba: poise's fast start.

Importing numba costs about 0.25 s and the first call of any numba function another 0.45 s
here (numba sets up its compiler then, even to load a function from its cache), so a short
job such as ``poise fuse`` on a 30 s log spent most of its second starting numba. This module
removes that cost. After numba has run a kernel (:mod:`poise._jit`),
:func:`poise._native_save.save` copies the object code that numba's cache holds for it into
poise's own cache, with what is needed to call it: the native function's name, the kinds of
its arguments and result, and the external symbols it needs. A later process loads the
object code with llvmlite's MCJIT alone and calls the native function through ctypes
(:func:`load`): the same machine code as numba's, so the same results to the bit.

What may be loaded (checked when saving, so a kernel either qualifies or keeps using numba):

* arguments: numpy arrays of fixed-size numeric dtypes (any layout), Python or numpy
  ``bool``, ``int`` (int64), ``float`` (float64), numpy scalars, and ``None``; the result:
  nothing, a scalar, or a tuple of 8-byte numbers;
* no run-time helper of numba reachable from the native function
  (:func:`poise._native_elf.analyse` follows the object's relocations): no array allocated
  inside the kernel, no dynamic exception. The only numba symbol allowed is
  ``NRT_MemInfo_call_dtor``, which runs when an array's reference count falls to zero and so
  never for arrays passed in from Python (their meminfo is null). Every other reachable
  symbol must resolve in the process (libm, libc). The numba wrappers' needs (the Python C
  API, numba's helpers) are bound to ``abort`` when the process does not provide them: they
  are not reachable from the native function;
* the first save is checked: the kernel runs twice more on private copies of the arguments
  as they were before the call, once through numba and once through the loaded object code,
  and the arrays and results must be equal to the bit, else nothing is saved. A kernel that
  does not qualify gets a marker saying why, so later processes do not look again.

An object is used only with the poise sources (paths, sizes, modification times), the numba
and llvmlite installations, the Python version and the CPU (triple, name, features) it was
saved with. ``POISE_NATIVE=0`` turns the native path off; ``POISE_NATIVE_CACHE`` sets the
folder (default ``$XDG_CACHE_HOME/poise/native`` or ``~/.cache/poise/native``). The native
path runs on 64-bit little-endian ELF systems (Linux); elsewhere kernels use numba.
"""

from __future__ import annotations

import ctypes
import hashlib
import importlib.util
import json
import os
import pickle
import struct
import sys
import threading
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

#: numba's return codes: success, and success of a function that returns None
_OK_CODES = (0, -2)
_FIRST_USER_EXC = 1
#: numba symbols a native function may reach without calling them (see the module notes)
UNREACHED_AT_RUN_TIME = frozenset({"NRT_MemInfo_call_dtor"})
_SCALAR_KINDS = {bool: "b1", int: "i8", float: "f8"}
_CTYPES = {
    "b1": ctypes.c_uint8,
    "i1": ctypes.c_int8,
    "u1": ctypes.c_uint8,
    "i2": ctypes.c_int16,
    "u2": ctypes.c_uint16,
    "i4": ctypes.c_int32,
    "u4": ctypes.c_uint32,
    "i8": ctypes.c_int64,
    "u8": ctypes.c_uint64,
    "f4": ctypes.c_float,
    "f8": ctypes.c_double,
}
RESULT_FORMATS = {"b1": "?", "i8": "q", "u8": "Q", "f8": "d", "i4": "i", "f4": "f"}


def enabled() -> bool:
    """True unless ``POISE_NATIVE=0`` or the platform has no native path."""
    return (
        os.environ.get("POISE_NATIVE", "1") != "0"
        and sys.platform.startswith("linux")
        and sys.byteorder == "little"
        and struct.calcsize("P") == 8
        and not any(k in os.environ for k in ("NUMBA_CPU_NAME", "NUMBA_CPU_FEATURES"))
    )


def cache_dir() -> Path:
    """The folder of the saved objects (``POISE_NATIVE_CACHE``, else the user's cache)."""
    env = os.environ.get("POISE_NATIVE_CACHE")
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "poise" / "native"


def signature_key(args: Sequence[object]) -> tuple[str, ...] | None:
    """The numba type of each argument in a short form, or None when one is not supported.

    Arrays give ``a<dtype><ndim><layout><w|r><aligned>`` (layout C, F or A as numba types
    them), scalars their numpy dtype string, ``None`` gives ``n``.
    """
    key = []
    for a in args:
        if isinstance(a, np.ndarray):
            dt = a.dtype
            if dt.kind not in "biuf" or not dt.isnative or a.ndim > 8:
                return None
            fl = a.flags
            layout = "C" if fl.c_contiguous else ("F" if fl.f_contiguous else "A")
            kind = "b1" if dt.kind == "b" else dt.str[1:]
            key.append(f"a{kind}{a.ndim}{layout}{'w' if fl.writeable else 'r'}{int(fl.aligned)}")
        elif a is None:
            key.append("n")
        elif type(a) in _SCALAR_KINDS:
            if type(a) is int and not -(2**63) <= a < 2**63:
                return None
            key.append(_SCALAR_KINDS[type(a)])
        elif isinstance(a, np.generic) and a.dtype.kind in "biuf":
            key.append("b1" if a.dtype.kind == "b" else a.dtype.str[1:])
        else:
            return None
    return tuple(key)


def _flatten(args: Sequence[object], key: tuple[str, ...]) -> list[object]:
    """The native function's arguments: an array gives meminfo (null), parent (null), size,
    itemsize, data pointer, shape and strides; a scalar itself; None a null pointer."""
    out: list[object] = []
    for a, k in zip(args, key, strict=True):
        if k[0] == "a":
            arr: np.ndarray = a  # type: ignore[assignment]
            out += [None, None, arr.size, arr.itemsize, arr.ctypes.data, *arr.shape, *arr.strides]
        elif k == "n":
            out.append(None)
        else:
            out.append(a)
    return out


def _argtypes(key: tuple[str, ...]) -> list[Any]:
    types: list[Any] = [ctypes.c_void_p, ctypes.c_void_p]  # the result and excinfo pointers
    for k in key:
        if k[0] == "a":
            ndim = int(k[3])
            types += [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_int64, ctypes.c_int64]
            types += [ctypes.c_void_p] + [ctypes.c_int64] * (2 * ndim)
        elif k == "n":
            types.append(ctypes.c_void_p)
        else:
            types.append(_CTYPES[k])
    return types


_stamp_cache: dict[str, str] = {}


def _stamp() -> str:
    """What an object depends on besides the CPU: poise's sources, the numba and llvmlite
    installations and the Python version (paths, sizes, modification times)."""
    if "s" not in _stamp_cache:
        h = hashlib.sha1(sys.version.encode())
        root = Path(__file__).parent
        for dirpath, dirnames, files in os.walk(root):
            dirnames[:] = sorted(d for d in dirnames if d != "__pycache__")
            for f in sorted(files):
                if f.endswith(".py"):
                    st = os.stat(os.path.join(dirpath, f))
                    h.update(f"{dirpath}/{f}:{st.st_size}:{st.st_mtime_ns};".encode())
        for pkg in ("numba", "llvmlite"):
            spec = importlib.util.find_spec(pkg)
            if spec is None or spec.origin is None:
                h.update(f"{pkg}:none;".encode())
            else:
                st = os.stat(spec.origin)
                h.update(f"{spec.origin}:{st.st_size}:{st.st_mtime_ns};".encode())
        _stamp_cache["s"] = h.hexdigest()
    return _stamp_cache["s"]


def _paths(name: str, key: tuple[str, ...]) -> tuple[Path, Path]:
    tag = hashlib.sha1(",".join(key).encode()).hexdigest()[:16]
    base = cache_dir()
    return base / f"{name}-{tag}.o", base / f"{name}-{tag}.json"


class NativeFunction:
    """A kernel's native function loaded from object code, called with numpy arguments.

    Parameters
    ----------
    address : int
        Address of the native function.
    key : tuple of str
        The argument kinds it was compiled for (:func:`signature_key`).
    result : list of str
        The kinds of its result: empty (nothing), one scalar kind, or several (a tuple).
    scalar_result : bool
        True when the result is one scalar, not a tuple.
    """

    def __init__(self, address: int, key: tuple[str, ...], result: list[str], scalar_result: bool):
        self.key = key
        self._fn = ctypes.CFUNCTYPE(ctypes.c_int32, *_argtypes(key))(address)
        self._fmt = "<" + "".join(RESULT_FORMATS[k] for k in result)
        self._scalar = scalar_result

    def __call__(self, args: Sequence[object]) -> object:
        """Call it; the GIL is released for the call (ctypes)."""
        ret = ctypes.create_string_buffer(max(8, struct.calcsize(self._fmt)) + 8)
        exc = ctypes.c_void_p(0)
        status = self._fn(ret, ctypes.byref(exc), *_flatten(args, self.key))
        if status not in _OK_CODES:
            raise _exception(status, exc.value)
        if self._fmt == "<":
            return None
        values = struct.unpack_from(self._fmt, ret.raw)
        return values[0] if self._scalar else values


def _exception(status: int, excinfo: int | None) -> BaseException:
    """The exception a native function reported: a static one is unpickled from numba's
    excinfo structure (``{i8* pickle, i32 size, ...}``)."""
    if status >= _FIRST_USER_EXC and excinfo:
        try:
            buf, size = struct.unpack_from("<Qi", ctypes.string_at(excinfo, 12))
            exc_type, exc_args, _loc = pickle.loads(ctypes.string_at(buf, size))
            if isinstance(exc_type, type) and issubclass(exc_type, BaseException):
                return exc_type(*exc_args)
        except Exception:  # noqa: BLE001, S110 - fall through to the generic error
            pass
    return RuntimeError(f"a native kernel failed (numba status {status})")


class _Engine:
    """One MCJIT engine of the process holding every loaded object."""

    def __init__(self) -> None:
        import llvmlite.binding as llvm

        llvm.initialize_native_target()
        llvm.initialize_native_asmprinter()
        self.llvm = llvm
        target = llvm.Target.from_triple(llvm.get_process_triple())
        tm = target.create_target_machine(jit=True)
        self.engine = llvm.create_mcjit_compiler(llvm.parse_assembly(""), tm)
        self.magic = [
            llvm.get_process_triple(),
            llvm.get_host_cpu_name(),
            llvm.get_host_cpu_features().flatten(),
        ]
        self.abort = ctypes.cast(ctypes.CDLL(None).abort, ctypes.c_void_p).value
        self.lock = threading.Lock()

    def load(self, obj: bytes, meta: dict[str, Any]) -> int | None:
        """Add the object code; the native function's address, or None when a symbol it can
        reach does not resolve in the process."""
        llvm = self.llvm
        reachable = set(meta["reachable"])
        for name in meta["undefined"]:
            if llvm.address_of_symbol(name) is not None:
                continue
            if name in reachable and name not in UNREACHED_AT_RUN_TIME:
                return None
            llvm.add_symbol(name, self.abort)
        self.engine.add_object_file(llvm.ObjectFileRef.from_data(obj))
        self.engine.finalize_object()
        address = self.engine.get_function_address(meta["entry"])
        return address or None


_engine: _Engine | None = None
_loaded: dict[tuple[str, tuple[str, ...]], NativeFunction | None] = {}
_guard = threading.Lock()


def _get_engine() -> _Engine:
    global _engine  # noqa: PLW0603 - one engine per process
    if _engine is None:
        _engine = _Engine()
    return _engine


def load(name: str, key: tuple[str, ...]) -> NativeFunction | None:
    """The saved native function of kernel ``name`` for argument kinds ``key``, or None.

    None when there is none, when it was saved with other sources, installations or CPU, or
    when its files cannot be read; the answer is kept for the process.
    """
    k = (name, key)
    with _guard:
        if k in _loaded:
            return _loaded[k]
        fn = None
        try:
            obj_path, meta_path = _paths(name, key)
            meta = json.loads(meta_path.read_text())
            if (
                meta.get("native", True)
                and meta.get("stamp") == _stamp()
                and tuple(meta["key"]) == key
            ):
                engine = _get_engine()
                if meta["magic"] == engine.magic:
                    obj = obj_path.read_bytes()
                    if hashlib.sha1(obj).hexdigest() == meta["sha1"]:
                        with engine.lock:
                            address = engine.load(obj, meta)
                        if address:
                            fn = NativeFunction(address, key, meta["result"], meta["scalar"])
        except Exception:  # noqa: BLE001 - anything unreadable: the kernel runs on numba
            fn = None
        _loaded[k] = fn
        return fn


def known(name: str, key: tuple[str, ...]) -> bool:
    """True when this kernel and these argument kinds were looked at with the current
    sources and installations: an object is saved, or the kernel was found not to qualify
    (a marker without object code, so that later processes do not look again). The CPU is
    checked by :func:`load`."""
    try:
        meta = json.loads(_paths(name, key)[1].read_text())
    except (OSError, ValueError):
        return False
    return isinstance(meta, dict) and meta.get("stamp") == _stamp()
