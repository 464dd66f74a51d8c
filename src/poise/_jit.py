"""poise's ``njit``: numba kernels that cost nothing until they run, and start without numba.

``from poise._jit import njit`` replaces ``from numba import njit`` in poise's kernel modules.
The decorator returns a :class:`Kernel`, which imports numba and makes the numba dispatcher
only when the kernel is first called from Python or compiled into another kernel (numba
finds the dispatcher through :attr:`Kernel._numba_type_`). So importing poise imports no
numba, and a call from Python can first try the kernel's native object code
(:mod:`poise._native`): a process that has not yet started numba's compiler calls the saved
object code, and one that has (or a kernel called more than :data:`NATIVE_CALLS_MAX` times,
where numba's faster call pays for its start) calls numba. After numba has run a kernel whose
native object code is missing, the object code is saved for the next process.

:func:`kernel_ref` gives the same front to a kernel of a module that needs numba at import
(the CSV reader's intrinsics), by name, so that importing its callers imports no numba.
"""

from __future__ import annotations

import importlib
import threading
import types
from collections.abc import Callable
from typing import Any

from poise import _native, _native_save

#: calls of one kernel after which it always runs on numba (a hot kernel: numba's dispatch is
#: faster than a ctypes call); before them it may run natively or save its object code
NATIVE_CALLS_MAX = 64

_state = {"numba_started": False}
_lock = threading.Lock()


def numba_started() -> bool:
    """True once this process has compiled or loaded any kernel through numba."""
    return _state["numba_started"]


class _NativeFront:
    """The call path shared by :class:`Kernel` and :func:`kernel_ref`."""

    name: str
    _calls: int
    _seen: set[tuple[str, ...]]

    def _dispatcher(self) -> Any:  # pragma: no cover - implemented by subclasses
        raise NotImplementedError

    def __call__(self, *args: object) -> Any:
        # the first NATIVE_CALLS_MAX calls may run natively or save the object code; after
        # them the kernel is hot and numba's dispatch (the fastest) is all it costs
        if self._calls >= NATIVE_CALLS_MAX:
            return self._dispatcher()(*args)
        self._calls += 1
        if _native.enabled():
            key = _native.signature_key(args)
            if key is not None:
                if not _state["numba_started"]:
                    fn = _native.load(self.name, key)
                    if fn is not None:
                        return fn(args)
                if key not in self._seen:  # once per process: save what is missing
                    self._seen.add(key)
                    if not _native.known(self.name, key):
                        before = _native_save.snapshot(args)
                        dispatcher = self._dispatcher()
                        result = dispatcher(*args)
                        if before is not None:
                            _native_save.save(self.name, dispatcher, key, before)
                        return result
        return self._dispatcher()(*args)

    def __reduce__(self) -> tuple[Any, tuple[str, str]]:
        module, _, attr = self.name.rpartition(".")
        return _lookup, (module, attr)


def _lookup(module: str, attr: str) -> Any:
    return getattr(importlib.import_module(module), attr)


class Kernel(_NativeFront):
    """A numba kernel made on first use (see the module notes).

    Parameters
    ----------
    py_func : callable
        The Python function to compile.
    options : dict
        Options of :func:`numba.njit` (``cache``, ``fastmath``, ``error_model``, ...).
    """

    def __init__(self, py_func: Callable[..., Any], options: dict[str, Any]) -> None:
        self.py_func = py_func
        self.options = options
        self.name = f"{py_func.__module__}.{py_func.__qualname__}"
        self._numba: Any = None
        self._calls = 0
        self._seen: set[tuple[str, ...]] = set()
        self.__name__ = py_func.__name__
        self.__qualname__ = py_func.__qualname__
        self.__module__ = py_func.__module__
        self.__doc__ = py_func.__doc__
        self.__wrapped__ = py_func

    def _dispatcher(self) -> Any:
        if self._numba is None:
            with _lock:
                if self._numba is None:
                    import numba

                    self._numba = numba.njit(**self.options)(self.py_func)
                    _state["numba_started"] = True
        return self._numba

    @property
    def dispatcher(self) -> Any:
        """The numba dispatcher (made now if it was not yet)."""
        return self._dispatcher()

    @property
    def _numba_type_(self) -> Any:
        """The numba type of this kernel as a global of another kernel: its dispatcher's."""
        from numba.core import types as numba_types

        return numba_types.Dispatcher(self._dispatcher())

    def __get__(self, obj: object, objtype: type | None = None) -> Any:
        """Bind like a function (and like numba's dispatcher) when held by a class; this also
        makes documentation tools see a routine."""
        return self if obj is None else types.MethodType(self, obj)

    def __getattr__(self, attr: str) -> Any:
        if attr.startswith("__") or attr in (
            "_numba",
            "_seen",
            "_calls",
            "py_func",
            "options",
            "name",
        ):
            raise AttributeError(attr)
        return getattr(self._dispatcher(), attr)

    def __repr__(self) -> str:
        return f"<poise kernel {self.name}>"


def njit(*args: Any, **options: Any) -> Any:
    """numba's ``njit`` made lazy: ``@njit`` or ``@njit(cache=True, ...)`` (see the module)."""
    if args and callable(args[0]) and not options:
        return Kernel(args[0], {})
    if args:
        raise TypeError("poise._jit.njit takes keyword options only (no signatures)")
    return lambda fn: Kernel(fn, options)


class _KernelRef(_NativeFront):
    def __init__(self, module: str, attr: str) -> None:
        self.name = f"{module}.{attr}"
        self._module, self._attr = module, attr
        self._target: Any = None
        self._calls = 0
        self._seen: set[tuple[str, ...]] = set()

    def _dispatcher(self) -> Any:
        if self._target is None:
            target = getattr(importlib.import_module(self._module), self._attr)
            self._target = target._dispatcher() if isinstance(target, Kernel) else target
            _state["numba_started"] = True
        return self._target


def kernel_ref(module: str, attr: str) -> Callable[..., Any]:
    """A kernel of ``module`` by name, callable like it, importing the module on first need.

    Parameters
    ----------
    module : str
        The kernel's module (imported only when numba is needed).
    attr : str
        The kernel's name in it.
    """
    return _KernelRef(module, attr)
