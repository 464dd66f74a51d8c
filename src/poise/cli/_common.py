"""What every ``poise`` command shares (not a command): options, errors, notes, paths, numbers.

Conventions of the command line, the same on every command:

* results (tables, JSON) go to stdout; notes, progress, warnings and ``wrote FILE`` lines to
  stderr;
* ``-q/--quiet``: no notes or progress (warnings, errors and results stay);
* ``--debug``: an error shows its full traceback instead of one ``error: …`` line;
* ``--json FILE``: write the command's results as JSON to FILE (``--json`` alone or
  ``--json -``: to stdout, instead of the text tables);
* ``--no-figures``: skip the PNG figures of a command that writes them by default;
* an output file that is one of the command's inputs (also through a link) is refused;
* files are written atomically (:mod:`poise.io._atomic`).

:class:`PoiseCommand` and :class:`PoiseGroup` add ``--debug`` and ``-q/--quiet`` to every
command and turn poise's input errors (:class:`~poise.errors.PoiseError`, ``ValueError``) and
file errors (``OSError``) into one line ``error: …`` naming the file, exit status 1.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any, TypeVar

import click

from poise.errors import PoiseError

__all__ = [
    "CliError",
    "delimiter_char",
    "PoiseCommand",
    "PoiseGroup",
    "Number",
    "POSITIVE",
    "NON_NEGATIVE",
    "FINITE",
    "is_quiet",
    "is_debug",
    "quiet_option",
    "quiet_flag",
    "debug_option",
    "note",
    "echo_result",
    "error_message",
    "check_paths",
    "check_writable",
    "json_option",
    "json_to_stdout",
    "emit_json",
    "wrote",
]

F = TypeVar("F", bound=Callable[..., Any])
_DEBUG, _QUIET, _JSON_STDOUT = "poise.debug", "poise.quiet", "poise.json_stdout"
#: Errors shown as one line (anything else is a bug: its traceback is shown).
_USER_ERRORS = (PoiseError, ValueError, OSError, ImportError)


def _meta() -> dict[str, Any]:
    ctx = click.get_current_context(silent=True)
    return ctx.meta if ctx is not None else {}


def is_quiet() -> bool:
    """True when ``-q/--quiet`` was given (to any command of the chain)."""
    return bool(_meta().get(_QUIET))


def is_debug() -> bool:
    """True when ``--debug`` was given, or ``POISE_DEBUG`` is set to a non-empty value."""
    return bool(_meta().get(_DEBUG)) or bool(os.environ.get("POISE_DEBUG"))


def note(text: str) -> None:
    """One line on stderr (a note or progress), unless ``--quiet``."""
    if not is_quiet():
        click.echo(text, err=True)


def wrote(path: str | Path, detail: str = "") -> None:
    """The note ``wrote PATH (detail)`` on stderr."""
    note(f"wrote {path}" + (f" ({detail})" if detail else ""))


def echo_result(text: str = "") -> None:
    """Results text on stdout (not when the results go to stdout as JSON, ``--json -``)."""
    if not _meta().get(_JSON_STDOUT):
        click.echo(text)


class CliError(click.ClickException):
    """A one-line error: ``error: message`` on stderr, exit status 1."""

    def show(self, file: Any = None) -> None:
        """Print ``error: message`` on stderr (``file``: where instead)."""
        click.echo(f"error: {self.format_message()}", err=True, file=file)


def error_message(exc: BaseException) -> str:
    """The message for ``exc``: an ``OSError`` as ``PATH: reason``, others as their text."""
    if isinstance(exc, OSError) and exc.filename is not None:
        where = str(exc.filename)
        if exc.filename2 is not None:
            where += f" -> {exc.filename2}"
        return f"{where}: {exc.strerror or exc}"
    text = str(exc).strip()
    if isinstance(exc, KeyError) or not text:
        return f"{type(exc).__name__}: {text}" if text else type(exc).__name__
    return text


def _run_guarded(fn: Callable[[], Any]) -> Any:
    try:
        return fn()
    except click.ClickException:
        raise
    except _USER_ERRORS as exc:
        if is_debug():
            raise
        raise CliError(error_message(exc)) from exc


def _set_flag(key: str) -> Callable[[click.Context, click.Parameter, bool], None]:
    def callback(ctx: click.Context, param: click.Parameter, value: bool) -> None:
        if value:
            ctx.meta[key] = True

    return callback


def debug_option() -> click.Option:
    """``--debug`` (a flag stored in the context, not passed to the command)."""
    return click.Option(
        ["--debug"], is_flag=True, expose_value=False, is_eager=True,
        callback=_set_flag(_DEBUG), help="On an error, show the full traceback.",
    )  # fmt: skip


_QUIET_HELP = "No notes or progress on stderr (results stay)."


def quiet_option(help: str = _QUIET_HELP) -> click.Option:
    """``-q/--quiet`` (a flag stored in the context: read it with :func:`is_quiet`)."""
    return click.Option(
        ["-q", "--quiet"], is_flag=True, expose_value=False, is_eager=True,
        callback=_set_flag(_QUIET), help=help,
    )  # fmt: skip


def quiet_flag(help: str = _QUIET_HELP) -> Callable[[F], F]:
    """:func:`quiet_option` as a decorator, for a command that words its help itself."""
    return click.option(
        "-q", "--quiet", is_flag=True, expose_value=False, is_eager=True,
        callback=_set_flag(_QUIET), help=help,
    )  # fmt: skip


def _add_common(cmd: click.Command) -> None:
    opts = {o for p in cmd.params for o in getattr(p, "opts", [])}
    if "--quiet" not in opts:
        cmd.params.append(quiet_option())
    if "--debug" not in opts:
        cmd.params.append(debug_option())


class PoiseCommand(click.Command):
    """A command with ``--debug`` and ``-q/--quiet`` whose user errors are one line."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        _add_common(self)

    def invoke(self, ctx: click.Context) -> Any:
        """Run the command, turning user errors into :class:`CliError` (``ctx``: context)."""
        return _run_guarded(lambda: super(PoiseCommand, self).invoke(ctx))


class PoiseGroup(click.Group):
    """A group whose subcommands are :class:`PoiseCommand` (and subgroups PoiseGroup)."""

    command_class = PoiseCommand

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        kwargs.setdefault("context_settings", {"help_option_names": ["-h", "--help"]})
        super().__init__(*args, **kwargs)
        _add_common(self)

    def invoke(self, ctx: click.Context) -> Any:
        """Run the subcommand, turning user errors into :class:`CliError`."""
        return _run_guarded(lambda: super(PoiseGroup, self).invoke(ctx))


PoiseGroup.group_class = PoiseGroup


class Number(click.ParamType):
    """A finite number (float or int), optionally bounded; NaN and ±inf are refused.

    Parameters
    ----------
    integer : bool, default False
        Accept integers only.
    gt, ge, lt, le : float, optional
        Bounds (greater than, at least, less than, at most).
    nonzero : bool, default False
        Refuse 0.
    what : str, optional
        What the value is, for the message (default "a finite number" / "an integer").
    """

    def __init__(
        self,
        *,
        integer: bool = False,
        gt: float | None = None,
        ge: float | None = None,
        lt: float | None = None,
        le: float | None = None,
        nonzero: bool = False,
        what: str | None = None,
    ) -> None:
        self.integer = integer
        self.name = "integer" if integer else "float"
        self.bounds = (gt, ge, lt, le)
        self.nonzero = nonzero
        self.what = what or ("an integer" if integer else "a finite number")

    def _condition(self) -> str:
        gt, ge, lt, le = self.bounds
        parts = [f"> {gt:g}" if gt is not None else "", f">= {ge:g}" if ge is not None else "",
                 f"< {lt:g}" if lt is not None else "", f"<= {le:g}" if le is not None else "",
                 "!= 0" if self.nonzero else ""]  # fmt: skip
        return " and ".join(p for p in parts if p)

    def _ok(self, x: float) -> bool:
        gt, ge, lt, le = self.bounds
        return not (
            (gt is not None and not x > gt)
            or (ge is not None and not x >= ge)
            or (lt is not None and not x < lt)
            or (le is not None and not x <= le)
            or (self.nonzero and x == 0)
        )

    def convert(self, value: Any, param: click.Parameter | None, ctx: click.Context | None) -> Any:
        """The number, or a :class:`click.BadParameter` naming the option."""
        cond = self._condition()
        want = f"{self.what} {cond}".strip()
        try:
            if self.integer:
                x: float = value if isinstance(value, int) else int(str(value).strip())
            else:
                x = float(value)
        except (TypeError, ValueError):
            self.fail(f"must be {want}; got {value!r}", param, ctx)
        if isinstance(value, bool) or x != x or x in (float("inf"), float("-inf")):
            self.fail(f"must be {want}; got {value!r}", param, ctx)
        if not self._ok(x):
            self.fail(f"must be {want}; got {value!r}", param, ctx)
        return x

    def __repr__(self) -> str:
        return f"Number({self.name}, {self._condition() or 'finite'})"


POSITIVE = Number(gt=0)
NON_NEGATIVE = Number(ge=0)
FINITE = Number()


def _same_file(a: Path, b: Path) -> bool:
    try:
        return os.path.samefile(a, b)
    except OSError:  # one of them does not exist (yet)
        return a.resolve() == b.resolve()


def check_paths(
    outputs: Mapping[str, Path | None], inputs: Mapping[str, Path | None] | None = None
) -> None:
    """Refuse an output that is an input, or two outputs that are the same file.

    Parameters
    ----------
    outputs : mapping of str to Path or None
        Option (e.g. ``"-o/--output"``) → file the command writes (None: not written).
    inputs : mapping of str to Path or None, optional
        Argument or option name → file the command reads.

    Raises
    ------
    click.BadParameter
        Naming the option and both paths (exit status 2). Hard and symbolic links to the
        same file count as the same file.
    """
    outs = [(k, Path(v)) for k, v in outputs.items() if v is not None and str(v) != "-"]
    ins = [(k, Path(v)) for k, v in (inputs or {}).items() if v is not None]
    for opt, out in outs:
        for name, inp in ins:
            if inp.exists() and _same_file(out, inp):
                what = (
                    f"is also the input ({name})"
                    if out == inp
                    else f"is the same file as the input {inp} ({name}, through a link)"
                )
                raise click.BadParameter(
                    f"{out} {what}; refusing to overwrite an input, write to another file",
                    param_hint=f"'{opt}'",
                )
    for i, (opt, out) in enumerate(outs):
        for opt2, out2 in outs[i + 1 :]:
            if _same_file(out, out2):
                raise click.BadParameter(
                    f"{out} is also the output of {opt2}; give them different files",
                    param_hint=f"'{opt}'",
                )


def check_writable(path: Path, *, directory: bool = False, create: bool = False) -> None:
    """Check up front that ``path`` can be written (before a long run).

    Parameters
    ----------
    path : Path
        A file to write, or with ``directory`` a directory to write files into.
    directory : bool, default False
        ``path`` is a directory.
    create : bool, default False
        Missing directories will be created: check the nearest existing one.

    Raises
    ------
    CliError
        Naming the path and why not (a parent is a file, does not exist, is read-only).
    """
    p = Path(path)
    if not directory and p.is_dir():
        raise CliError(f"{p}: is a directory; give a file name")
    d = p if directory else (p.parent if str(p.parent) else Path("."))
    if create:
        while not d.exists() and d != d.parent:
            d = d.parent
    if not d.exists():
        raise CliError(f"cannot write {p}: directory {d} does not exist")
    if not d.is_dir():
        raise CliError(f"cannot write {p}: {d} is not a directory")
    if not os.access(d, os.W_OK | os.X_OK):
        raise CliError(f"cannot write {p}: directory {d} is not writable")


def _json_callback(ctx: click.Context, param: click.Parameter, value: Path | None) -> Any:
    if value is not None and str(value) == "-":
        ctx.meta[_JSON_STDOUT] = True
    return value


def json_option(what: str = "the results", default_text: str | None = None) -> Callable[[F], F]:
    """``--json FILE`` (``json_path``): write ``what`` as JSON to FILE, ``-`` or alone: stdout.

    Parameters
    ----------
    what : str, default "the results"
        What the JSON holds (for the help text).
    default_text : str, optional
        Where it goes by default (for the help text), e.g. "OUT/demo.json".
    """
    tail = f" [default: {default_text}]" if default_text else ""
    return click.option(
        "--json", "json_path", metavar="FILE", default=None, is_flag=False, flag_value="-",
        type=click.Path(dir_okay=False, allow_dash=True, path_type=Path),
        callback=_json_callback,
        help=f"Write {what} as JSON to FILE (given alone or as '-': to stdout, instead of "
        f"the text){tail}.",
    )  # fmt: skip


def json_to_stdout(json_path: Path | None) -> bool:
    """True when ``--json`` sends the results to stdout."""
    return json_path is not None and str(json_path) == "-"


def emit_json(json_path: Path | None, obj: Any, *, text: str | None = None) -> None:
    """Write the results to ``--json``'s FILE (atomically) or stdout; nothing if None.

    Parameters
    ----------
    json_path : Path or None
        The option's value.
    obj : any
        The results (:func:`poise._jsonio.json_text` rules: NaN → null).
    text : str, optional
        Ready JSON text to write instead of ``obj``.
    """
    if json_path is None:
        return
    from poise._jsonio import json_text
    from poise.io._atomic import atomic_write_text

    body = text if text is not None else json_text(obj)
    if json_to_stdout(json_path):
        click.echo(body, nl=not body.endswith("\n"))
        return
    atomic_write_text(json_path, body)
    wrote(json_path)


def delimiter_char(text: str | None) -> str | None:
    """``--delimiter`` as one character (``\\t``, ``tab`` for TAB; ``space``), or None."""
    if text is None:
        return None
    d = {"\\t": "\t", "tab": "\t", "TAB": "\t", "space": " "}.get(text, text)
    if len(d) != 1:
        raise click.BadParameter(f"must be one character; got {text!r}", param_hint="--delimiter")
    return d
