"""Helpers shared by ``poise fuse``, ``poise bench`` and ``poise tune`` (not a command)."""

from __future__ import annotations

import warnings
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from functools import wraps
from typing import Any, TypeVar

import click

from poise.errors import PoiseError

F = TypeVar("F", bound=Callable[..., Any])


def friendly(fn: F) -> F:
    """Turn poise's input errors and missing files into a one-line click error (exit code 1)."""

    @wraps(fn)
    def run(*args: Any, **kwargs: Any) -> Any:
        try:
            return fn(*args, **kwargs)
        except (PoiseError, ValueError, FileNotFoundError, ImportError) as exc:
            raise click.ClickException(str(exc)) from exc

    return run  # type: ignore[return-value]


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
    """One progress line on stderr."""
    click.echo(text, err=True)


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


def filter_params_text(name: str) -> str:
    """``--param`` keys of filter ``name`` (type, default, unit), for help texts."""
    from poise.fusion.params import describe_params

    return describe_params(filter_class(name).params_type)
