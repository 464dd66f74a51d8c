"""Helpers shared by ``poise fuse``, ``poise bench`` and ``poise tune`` (not a command)."""

from __future__ import annotations

import warnings
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import click

from poise.cli._common import note

__all__ = [
    "warnings_to_stderr",
    "progress",
    "filter_names",
    "filter_class",
    "filter_params_text",
]


@contextmanager
def warnings_to_stderr() -> Iterator[None]:
    """Show every warning raised inside as ``warning: message`` on stderr (once each)."""
    seen: set[str] = set()

    def show(message: Any, category: type, *args: Any, **kwargs: Any) -> None:
        text = str(message)
        if text not in seen:
            seen.add(text)
            click.echo(f"warning: {text}", err=True)

    with warnings.catch_warnings():
        warnings.simplefilter("always")
        warnings.showwarning = show  # restored by catch_warnings
        yield


def progress(text: str) -> None:
    """One note or progress line on stderr, unless ``-q/--quiet`` (:func:`~._common.note`)."""
    note(text)


def filter_names() -> list[str]:
    """Registered filter names (imports the filter modules)."""
    from poise.fusion.registry import available_filters

    return available_filters()


def filter_class(name: str) -> type:
    """The registered filter ``name``, or a usage error listing the names."""
    from poise.fusion.registry import get_filter

    try:
        return get_filter(name)
    except ValueError as exc:
        raise click.BadParameter(str(exc), param_hint="'--filter'") from None


def filter_params_text(name: str, width: int | None = None) -> str:
    """``--param`` keys of filter ``name`` with type, default and their whole description.

    Parameters
    ----------
    name : str
        A registered filter.
    width : int, optional
        Line width the descriptions are wrapped to (indented under their key) [default: the
        terminal's, at most 100].

    Returns
    -------
    str
        One entry per parameter, ``  key (type, default): description``.
    """
    import dataclasses
    import shutil
    import textwrap

    from poise.fusion.params import param_info

    w = width if width is not None else min(shutil.get_terminal_size((100, 20)).columns, 100)
    lines = []
    for p in param_info(filter_class(name).params_type):
        default = "required" if p.default is dataclasses.MISSING else f"default {p.default!r}"
        tdoc = p.type_doc if "default" in p.type_doc else f"{p.type_doc}, {default}"
        desc = getattr(p, "description", "") or p.doc  # the whole description where known
        entry = f"{p.name} ({tdoc})" + (f": {desc}" if desc else "")
        lines += textwrap.wrap(
            entry, max(w, 40), initial_indent="  ", subsequent_indent="      ",
            break_long_words=False, break_on_hyphens=False,
        )  # fmt: skip
    return "\n".join(lines) if lines else "  (no parameters)"
