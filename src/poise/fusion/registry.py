"""Names of the 3-D estimators, for the CLI and the benchmarks.

Each estimator module registers its class with :func:`register`; :func:`get_filter` imports the
known modules on first use, so ``poise fuse --filter NAME`` finds every filter that exists.
"""

from __future__ import annotations

import importlib
from typing import Any

__all__ = ["register", "get_filter", "available_filters", "KNOWN_MODULES"]

#: Modules that define registered filters (imported lazily; a missing one is skipped).
KNOWN_MODULES = (
    "poise.fusion.complementary3d",
    "poise.fusion.mahony",
    "poise.fusion.madgwick",
    "poise.fusion.mekf",
)

_REGISTRY: dict[str, Any] = {}
_loaded = False


def register(name: str):  # noqa: ANN201 - decorator
    """Class decorator: make the filter available as ``name`` (lower case, e.g. ``"mahony"``).

    Parameters
    ----------
    name : str
        Registry name; also set as the class's ``name`` attribute. A later registration
        under the same name replaces the earlier one.

    Returns
    -------
    callable
        The decorator; it returns the class unchanged apart from ``name``.
    """

    def deco(cls: type) -> type:
        _REGISTRY[name] = cls
        cls.name = name
        return cls

    return deco


def _load() -> None:
    global _loaded
    if _loaded:
        return
    for mod in KNOWN_MODULES:
        try:
            importlib.import_module(mod)
        except ModuleNotFoundError as exc:  # a filter not written yet
            if exc.name != mod:
                raise
    _loaded = True


def available_filters() -> list[str]:
    """Registered filter names, sorted."""
    _load()
    return sorted(_REGISTRY)


def get_filter(name: str) -> type:
    """The filter class registered as ``name``; a clear error lists the valid names.

    Parameters
    ----------
    name : str
        A name from :func:`available_filters` (exact, case-sensitive).

    Returns
    -------
    type
        The filter class (an :class:`~poise.fusion.base.AttitudeFilter` subclass).

    Raises
    ------
    ValueError
        If no filter is registered as ``name``.
    """
    _load()
    try:
        return _REGISTRY[name]
    except KeyError:
        raise ValueError(
            f"unknown filter {name!r}; available: {', '.join(available_filters()) or 'none'}"
        ) from None
