"""Build a filter's params dataclass from ``KEY=VALUE`` strings (the CLI's ``--param``/``--grid``).

Values are converted to each field's declared type (``float``, ``int``, ``bool``, ``str``, an
``Enum`` by name or value, a ``Literal``, and ``X | None`` with ``none``). Unknown keys and bad
values raise :class:`ParameterError` listing the valid keys with their type, default and the
first line of their description (which states the unit) from the dataclass docstring.
"""

from __future__ import annotations

import dataclasses
import enum
import math
import re
import types
import typing
from collections.abc import Iterable, Mapping
from typing import Any

from poise.errors import ParameterError

__all__ = [
    "ParameterError",
    "ParamInfo",
    "param_info",
    "describe_params",
    "parse_assignments",
    "convert_value",
    "params_from_strings",
    "params_with",
    "grid_from_strings",
]

_TRUE = {"1", "true", "yes", "on"}
_FALSE = {"0", "false", "no", "off"}
_NONE = {"none", "null"}
_ENTRY_RE = re.compile(r"^([A-Za-z_]\w*(?:\s*,\s*[A-Za-z_]\w*)*)\s*:\s*(.*)$")


@dataclasses.dataclass(frozen=True)
class ParamInfo:
    """One settable field of a params dataclass.

    Attributes
    ----------
    name : str
        Field name (the ``KEY`` of ``--param KEY=VALUE``).
    type : Any
        Resolved type annotation.
    default : Any
        Default value (``dataclasses.MISSING`` if none).
    doc : str
        First line of the field's description in the class docstring (states the unit).
    type_doc : str
        The type text of the docstring entry (e.g. ``"float, default 0.5"``), or the
        annotation.
    description : str
        The field's whole description (one line), for help texts that show it in full.
    """

    name: str
    type: Any
    default: Any
    doc: str
    type_doc: str
    description: str = ""


def _docstring_entries(cls: type) -> dict[str, tuple[str, str, str]]:
    """``name -> (type text, first sentence, whole description)`` from a numpydoc
    Attributes/Parameters section."""
    lines = (cls.__doc__ or "").expandtabs().splitlines()
    out: dict[str, tuple[str, str]] = {}
    in_section = False
    base: int | None = None
    pending: list[str] = []
    for i, line in enumerate(lines):
        stripped = line.strip()
        nxt = lines[i + 1].strip() if i + 1 < len(lines) else ""
        if stripped and nxt and set(nxt) == {"-"}:  # a section title
            in_section = stripped in ("Attributes", "Parameters")
            base, pending = None, []
            continue
        if not in_section or not stripped or set(stripped) == {"-"}:
            continue
        indent = len(line) - len(line.lstrip())
        m = _ENTRY_RE.match(stripped)
        if m and (base is None or indent <= base):
            base = indent
            pending = [n.strip() for n in m.group(1).split(",")]
            for n in pending:
                out[n] = (m.group(2).strip(), "")
        elif pending and base is not None and indent > base:
            for n in pending:
                out[n] = (out[n][0], f"{out[n][1]} {stripped}".strip())
    return {n: (t, _first_sentence(d), d) for n, (t, d) in out.items()}


def _first_sentence(text: str, limit: int = 110) -> str:
    """The first sentence of a description, at most ``limit`` characters."""
    m = re.search(r"(?<=[.;])\s", text)
    s = text[: m.start()] if m else text
    return s if len(s) <= limit else s[: limit - 1].rstrip() + "…"


def param_info(params_type: type) -> list[ParamInfo]:
    """The settable fields of ``params_type`` (a dataclass), in declaration order.

    Parameters
    ----------
    params_type : type
        A dataclass (a filter's ``params_type``).

    Returns
    -------
    list of ParamInfo
        One per ``init`` field, with docs read from the class's Attributes/Parameters section.

    Raises
    ------
    TypeError
        ``params_type`` is not a dataclass.
    """
    if not (isinstance(params_type, type) and dataclasses.is_dataclass(params_type)):
        raise TypeError(f"params_type must be a dataclass; got {params_type!r}")
    try:
        hints = typing.get_type_hints(params_type)
    except Exception:  # noqa: BLE001 - unresolvable annotations: fall back to raw
        hints = {}
    docs = _docstring_entries(params_type)
    out = []
    for f in dataclasses.fields(params_type):
        if not f.init:
            continue
        if f.default is not dataclasses.MISSING:
            default = f.default
        elif f.default_factory is not dataclasses.MISSING:
            default = f.default_factory()
        else:
            default = dataclasses.MISSING
        tdoc, ddoc, full = docs.get(f.name, ("", "", ""))
        typ = hints.get(f.name, f.type)
        out.append(ParamInfo(f.name, typ, default, ddoc, tdoc or _type_name(typ), full))
    return out


def _type_name(t: Any) -> str:
    if isinstance(t, str):
        return t
    if isinstance(t, type):
        return t.__name__
    return str(t).replace("typing.", "")


def describe_params(params_type: type) -> str:
    """A text table of the valid keys: ``name (type, default): description``, one per line.

    Parameters
    ----------
    params_type : type
        A dataclass (a filter's ``params_type``).

    Returns
    -------
    str
        Indented lines, or ``"  (no parameters)"``.

    Raises
    ------
    TypeError
        ``params_type`` is not a dataclass.
    """
    lines = []
    for p in param_info(params_type):
        default = "required" if p.default is dataclasses.MISSING else f"default {p.default!r}"
        tdoc = p.type_doc if "default" in p.type_doc else f"{p.type_doc}, {default}"
        lines.append(f"  {p.name} ({tdoc})" + (f": {p.doc}" if p.doc else ""))
    return "\n".join(lines) if lines else "  (no parameters)"


def parse_assignments(items: Iterable[str]) -> dict[str, str]:
    """Split ``KEY=VALUE`` strings into a dict (the value may contain ``=``).

    Parameters
    ----------
    items : iterable of str
        ``"KEY=VALUE"`` items; whitespace around key and value is stripped.

    Returns
    -------
    dict of str to str
        Key → value text, in the given order.

    Raises
    ------
    ParameterError
        An item without ``=``, an empty key, or a key given twice.
    """
    out: dict[str, str] = {}
    for item in items:
        key, sep, value = str(item).partition("=")
        key = key.strip()
        if not sep or not key:
            raise ParameterError(f"expected KEY=VALUE; got {item!r}")
        if key in out:
            raise ParameterError(f"parameter {key!r} given twice")
        out[key] = value.strip()
    return out


def convert_value(text: str, typ: Any, name: str = "value") -> Any:
    """Convert ``text`` to the type ``typ`` (a resolved annotation).

    Parameters
    ----------
    text : str
        The value text (surrounding whitespace ignored).
    typ : type or typing annotation
        ``float``, ``int`` (integral floats such as ``"1e3"`` accepted), ``bool``
        (true/false, 1/0, yes/no, on/off), ``str``, an ``Enum`` (by name or value,
        case-insensitive), a ``Literal``, or a union of these (``X | None`` also takes
        ``none``/``null``).
    name : str, default "value"
        Parameter name used in error messages.

    Returns
    -------
    Any
        The converted value.

    Raises
    ------
    ParameterError
        The text does not convert, naming the parameter and the expected type.
    """
    s = text.strip()
    origin = typing.get_origin(typ)
    if origin in (typing.Union, types.UnionType):
        args = typing.get_args(typ)
        if type(None) in args and s.lower() in _NONE:
            return None
        errors = []
        for a in args:
            if a is type(None):
                continue
            try:
                return convert_value(s, a, name)
            except ParameterError as exc:
                errors.append(str(exc))
        raise ParameterError(
            f"{name}={text!r}: expected {_type_name(typ)}"
            + (" (or none)" if type(None) in args else "")
        )
    if origin is typing.Literal:
        choices = typing.get_args(typ)
        for c in choices:
            if s == str(c) or (isinstance(c, str) and s.lower() == c.lower()):
                return c
        raise ParameterError(f"{name}={text!r}: choose one of {', '.join(map(str, choices))}")
    if typ is bool:
        if s.lower() in _TRUE:
            return True
        if s.lower() in _FALSE:
            return False
        raise ParameterError(f"{name}={text!r}: expected a boolean (true/false, 1/0, yes/no)")
    if typ is int:
        try:
            return int(s)
        except ValueError:
            try:
                v = float(s)
            except ValueError:
                v = math.nan
            if math.isfinite(v) and v == int(v):
                return int(v)
            raise ParameterError(f"{name}={text!r}: expected an integer") from None
    if typ is float:
        try:
            v = float(s)
        except ValueError:
            raise ParameterError(f"{name}={text!r}: expected a number") from None
        return v
    if typ is str:
        return s
    if isinstance(typ, type) and issubclass(typ, enum.Enum):
        for member in typ:
            if s.lower() in (member.name.lower(), str(member.value).lower()):
                return member
        raise ParameterError(
            f"{name}={text!r}: choose one of {', '.join(m.name.lower() for m in typ)}"
        )
    raise ParameterError(f"{name}: type {_type_name(typ)} cannot be set from text")


def _unknown(params_type: type, key: str) -> ParameterError:
    return ParameterError(
        f"unknown parameter {key!r} for {params_type.__name__}; valid keys:\n"
        + describe_params(params_type)
    )


def _build(params_type: type, values: Mapping[str, Any], base: Any = None) -> Any:
    try:
        if base is not None:
            return dataclasses.replace(base, **values)
        return params_type(**values)
    except (TypeError, ValueError) as exc:
        shown = ", ".join(f"{k}={v!r}" for k, v in values.items())
        raise ParameterError(f"invalid {params_type.__name__} ({shown}): {exc}") from exc


def params_with(params_type: type, values: Mapping[str, Any], base: Any = None) -> Any:
    """``params_type`` with the fields in ``values`` (already typed) set, the rest default.

    ``base`` (an instance) replaces the defaults when given. The dataclass's own checks
    (``__post_init__``) run; their errors are re-raised as :class:`ParameterError`.

    Parameters
    ----------
    params_type : type
        A dataclass (a filter's ``params_type``).
    values : mapping of str to Any
        Field name → value, already of the field's type.
    base : params_type instance, optional
        Values for the fields not in ``values``; default the dataclass defaults.

    Returns
    -------
    An instance of ``params_type``.

    Raises
    ------
    ParameterError
        An unknown key (the message lists the valid keys), or a value the dataclass rejects.
    """
    names = {p.name for p in param_info(params_type)}
    for k in values:
        if k not in names:
            raise _unknown(params_type, k)
    return _build(params_type, values, base)


def params_from_strings(params_type: type, items: Iterable[str] | Mapping[str, str]) -> Any:
    """An instance of ``params_type`` from ``KEY=VALUE`` strings (or a key → text mapping).

    Parameters
    ----------
    params_type : type
        A dataclass (a filter's ``params_type``).
    items : iterable of str, or mapping of str to str
        ``"KEY=VALUE"`` items; unspecified fields keep their defaults.

    Returns
    -------
    An instance of ``params_type``.

    Raises
    ------
    ParameterError
        Malformed item, unknown key (the message lists the valid keys with units), a value
        that does not convert, or one the dataclass rejects.
    """
    raw = dict(items) if isinstance(items, Mapping) else parse_assignments(items)
    infos = {p.name: p for p in param_info(params_type)}
    values = {}
    for k, text in raw.items():
        if k not in infos:
            raise _unknown(params_type, k)
        values[k] = convert_value(text, infos[k].type, k)
    return _build(params_type, values)


def grid_from_strings(params_type: type, items: Iterable[str]) -> dict[str, list[Any]]:
    """A parameter grid from ``KEY=v1,v2,...`` strings, each value converted to the field type.

    Parameters
    ----------
    params_type : type
        A dataclass (a filter's ``params_type``).
    items : iterable of str
        ``"KEY=v1,v2,..."`` items; empty entries between commas are dropped.

    Returns
    -------
    dict of str to list
        Key → converted values, in the given order.

    Raises
    ------
    ParameterError
        As :func:`params_from_strings`, or an empty value list.
    """
    raw = parse_assignments(items)
    infos = {p.name: p for p in param_info(params_type)}
    grid: dict[str, list[Any]] = {}
    for k, text in raw.items():
        if k not in infos:
            raise _unknown(params_type, k)
        parts = [v for v in (s.strip() for s in text.split(",")) if v]
        if not parts:
            raise ParameterError(f"grid {k}: no values (use {k}=v1,v2,...)")
        grid[k] = [convert_value(v, infos[k].type, k) for v in parts]
    return grid
