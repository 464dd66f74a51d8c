"""Meta-tests on the public API (as python-control does): every argument of every public
function and method is documented in its numpydoc ``Parameters`` section — ``*args`` and
``**kwargs`` included, so no public callable takes arguments it does not say it takes.

"Public" means: listed in a module's ``__all__`` and defined in that module, and the public
methods of such classes (a dataclass's generated ``__init__`` is described by its attributes).
The CLI modules are covered by ``--help`` tests instead.
"""

from __future__ import annotations

import importlib
import inspect
import pkgutil
import re
from collections.abc import Callable, Iterator

import pytest

import poise
from poise._jit import Kernel

_SECTION = re.compile(
    r"^Parameters\n-+\n(.*?)(?=^\w[\w ]*\n-+\n|\Z)",
    re.S | re.M,
)
_ENTRY = re.compile(r"^(\*{0,2}[A-Za-z_][\w]*(?:\s*,\s*\*{0,2}[A-Za-z_][\w]*)*)\s*(?::.*)?$")


def _modules() -> Iterator[object]:
    for info in pkgutil.walk_packages(poise.__path__, "poise."):
        if info.name.startswith("poise.cli"):
            continue
        yield importlib.import_module(info.name)


def _public_callables() -> Iterator[tuple[str, Callable[..., object], str | None]]:
    seen: set[int] = set()
    for mod in _modules():
        for name in getattr(mod, "__all__", ()):
            obj = getattr(mod, name, None)
            if obj is None or getattr(obj, "__module__", None) != mod.__name__ or id(obj) in seen:
                continue
            seen.add(id(obj))
            qual = f"{mod.__name__}.{name}"
            if inspect.isfunction(obj):
                yield qual, obj, obj.__doc__
            elif isinstance(obj, Kernel):  # a public numba kernel: its Python function
                yield qual, obj.py_func, obj.__doc__
            elif inspect.isclass(obj):
                if getattr(obj, "_is_protocol", False):  # typing.Protocol: an interface
                    continue
                init = obj.__dict__.get("__init__")
                if inspect.isfunction(init) and not hasattr(obj, "__dataclass_fields__"):
                    yield f"{qual}.__init__", init, obj.__doc__
                for mname, member in obj.__dict__.items():
                    if isinstance(member, staticmethod | classmethod):
                        member = member.__func__
                    if inspect.isfunction(member) and not mname.startswith("_"):
                        yield f"{qual}.{mname}", member, member.__doc__


def _documented(doc: str | None) -> set[str]:
    if not doc:
        return set()
    text = inspect.cleandoc(doc) + "\n"
    names: set[str] = set()
    for section in _SECTION.findall(text):
        for line in section.splitlines():
            m = _ENTRY.match(line)
            if m:
                names.update(n.strip().lstrip("*") for n in m.group(1).split(","))
    return names


def _arguments(f: Callable[..., object]) -> list[inspect.Parameter]:
    params = list(inspect.signature(f).parameters.values())
    if params and params[0].name in ("self", "cls"):
        params = params[1:]
    return params


_CALLABLES = sorted(_public_callables(), key=lambda c: c[0])


def test_there_is_a_public_api_to_check() -> None:
    assert len(_CALLABLES) > 300


def test_every_argument_is_documented() -> None:
    missing = {}
    for qual, f, doc in _CALLABLES:
        args = [p.name for p in _arguments(f)]
        if not args:
            continue
        undocumented = [a for a in args if a not in _documented(doc)]
        if undocumented:
            missing[qual] = undocumented
    assert not missing, "undocumented arguments:\n" + "\n".join(
        f"  {k}: {', '.join(v)}" for k, v in missing.items()
    )


@pytest.mark.parametrize(
    ("doc", "expected"),
    [
        (
            "Do.\n\nParameters\n----------\nx, y : float\n    Values.\n*args : int\n",
            {"x", "y", "args"},
        ),
        ("Do.\n\nReturns\n-------\nx : float\n", set()),
        (None, set()),
    ],
)
def test_the_docstring_parser(doc: str | None, expected: set[str]) -> None:
    assert _documented(doc) == expected
