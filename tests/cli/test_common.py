"""What every ``poise`` command shares: options, the error wrapper, numbers, paths, progress."""

from __future__ import annotations

import errno
import io
import json
from pathlib import Path

import click
import pytest
from click.testing import CliRunner

from poise.cli import main
from poise.cli._common import (
    CliError,
    Number,
    check_paths,
    check_writable,
    error_message,
)
from poise.cli._progress import Progress, format_seconds


def _leaves(
    cmd: click.Command, path: tuple[str, ...] = ()
) -> list[tuple[tuple[str, ...], click.Command]]:
    if isinstance(cmd, click.Group):
        ctx = click.Context(cmd)
        out = []
        for name in cmd.list_commands(ctx):
            out += _leaves(cmd.get_command(ctx, name), (*path, name))
        return out
    return [(path, cmd)]


LEAVES = _leaves(main)
#: Commands with results (tables, a report) and the ones drawing PNG figures by default.
WITH_RESULTS = {
    ("demo",), ("design", "lqr"), ("design", "pid"), ("noise",), ("fuse",), ("firmware", "fil"),
    ("bench", "broad"), ("bench", "synthetic"), ("tune", "broad"), ("tune", "loto"),
    ("firmware", "bench"), ("firmware", "sil"), ("firmware", "monitor"), ("record",),
    ("replay",), ("study", "pid-vs-lqr"), ("study", "capture"), ("study", "estimators"),
    ("report",), ("design", "platform"), ("simulate", "platform"), ("calibrate", "platform"),
}  # fmt: skip
WITH_FIGURES = {
    ("demo",), ("noise",), ("bench", "broad"), ("bench", "synthetic"),
    *((("calibrate", c)) for c in ("gyro", "accel", "mag", "align")),
    ("study", "pid-vs-lqr"), ("study", "capture"), ("study", "estimators"),
    ("simulate", "platform"),
}  # fmt: skip


def _opts(cmd: click.Command) -> set[str]:
    return {o for p in cmd.get_params(click.Context(cmd)) for o in getattr(p, "opts", [])}


def test_the_tree_is_as_listed() -> None:
    names = {p for p, _ in LEAVES}
    assert names >= WITH_RESULTS and names >= WITH_FIGURES and len(names) >= 17


@pytest.mark.parametrize(("path", "cmd"), LEAVES, ids=[" ".join(p) for p, _ in LEAVES])
def test_every_command_has_the_common_options(path: tuple[str, ...], cmd: click.Command) -> None:
    opts = _opts(cmd)
    assert {"--debug", "--quiet", "-q", "--help"} <= opts, path
    assert ("--json" in opts) == (path in WITH_RESULTS), path
    if path in WITH_FIGURES:
        assert "--no-figures" in opts, path
    r = CliRunner().invoke(main, [*path, "--help"])
    assert r.exit_code == 0 and "--debug" in r.stdout and "-q, --quiet" in r.stdout
    if "--json" in opts:
        assert "--json FILE" in r.stdout and "alone or as '-': to stdout" in " ".join(
            r.stdout.split()
        )


def test_help_of_poise_is_fast_and_lazy() -> None:
    """``poise --help`` must not import the heavy modules (SciPy, the twin, Dask, matplotlib)."""
    import subprocess
    import sys

    code = (
        "import sys; from click.testing import CliRunner; from poise.cli import main; "
        "r = CliRunner().invoke(main, ['--help']); assert r.exit_code == 0, r.output; "
        "heavy = [m for m in ('scipy', 'matplotlib', 'distributed', 'control', 'poise.sim') "
        "if m in sys.modules]; print(','.join(heavy))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""


# --- the error wrapper ------------------------------------------------------------------------


def test_os_errors_are_one_line_naming_the_path(tmp_path: Path, monkeypatch) -> None:  # noqa: ANN001
    import poise.io._atomic as atomic

    def denied(path, text, **kw):  # noqa: ANN001, ANN003, ANN202
        raise PermissionError(errno.EACCES, "Permission denied", str(path))

    monkeypatch.setattr(atomic, "atomic_write_text", denied)
    h = tmp_path / "g.h"
    r = CliRunner().invoke(main, ["design", "lqr", "--no-capture", "--header", str(h)])
    assert r.exit_code == 1 and r.stderr == f"error: {h}: Permission denied\n"
    r = CliRunner().invoke(main, ["design", "lqr", "--no-capture", "--header", str(h), "--debug"])
    assert r.exit_code == 1 and isinstance(r.exception, PermissionError)  # the traceback's
    r = CliRunner().invoke(main, ["--debug", "design", "lqr", "--no-capture", "--header", str(h)])
    assert isinstance(r.exception, PermissionError)  # also before the command name


def test_error_message() -> None:
    assert error_message(FileNotFoundError(2, "No such file", "/a/b")) == "/a/b: No such file"
    assert error_message(OSError(18, "Cross-device", "/a", None, "/b")) == "/a -> /b: Cross-device"
    assert error_message(KeyError("bias")) == "KeyError: 'bias'"
    assert error_message(ValueError("bad")) == "bad"
    out = io.StringIO()
    CliError("nope").show(out)
    assert out.getvalue() == "error: nope\n"


# --- numbers ----------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("kind", "value", "ok"),
    [
        (Number(gt=0), "1.5", 1.5),
        (Number(gt=0), "0", None),
        (Number(gt=0), "nan", None),
        (Number(gt=0), "inf", None),
        (Number(ge=0), "0", 0.0),
        (Number(ge=0), "-1e-9", None),
        (Number(), "-inf", None),
        (Number(), "abc", None),
        (Number(nonzero=True), "0", None),
        (Number(gt=-90, lt=90), "90", None),
        (Number(integer=True, ge=1), "3", 3),
        (Number(integer=True, ge=1), "0", None),
        (Number(integer=True, ge=1), "2.5", None),
        (Number(gt=0), 2.0, 2.0),  # defaults arrive as numbers
    ],
)
def test_number(kind: Number, value: object, ok: float | None) -> None:
    param = click.Option(["--x-opt"])
    if ok is None:
        with pytest.raises(click.BadParameter) as info:
            kind.convert(value, param, None)
        assert "must be" in info.value.message and repr(value) in info.value.message
    else:
        assert kind.convert(value, param, None) == ok


# --- paths ------------------------------------------------------------------------------------


def test_check_paths(tmp_path: Path) -> None:
    a = tmp_path / "a.csv"
    a.write_text("x")
    (tmp_path / "s.csv").symlink_to(a)
    (tmp_path / "h.csv").hardlink_to(a)
    for out in (a, tmp_path / "s.csv", tmp_path / "h.csv", tmp_path / "." / "a.csv"):
        with pytest.raises(click.BadParameter, match="refusing to overwrite an input"):
            check_paths({"-o": out}, {"INPUT": a})
    check_paths({"-o": tmp_path / "b.csv", "--json": None}, {"INPUT": a, "--calib": None})
    with pytest.raises(click.BadParameter, match="also the output of --json"):
        check_paths({"-o": tmp_path / "b.csv", "--json": tmp_path / "b.csv"})
    check_paths({"-o": Path("-"), "--json": Path("-")})  # stdout twice is fine


def test_check_writable(tmp_path: Path) -> None:
    check_writable(tmp_path / "new.csv")
    check_writable(tmp_path / "x" / "y" / "new.png", create=True)
    with pytest.raises(CliError, match="does not exist"):
        check_writable(tmp_path / "x" / "new.csv")
    (tmp_path / "f").write_text("")
    with pytest.raises(CliError, match="is not a directory"):
        check_writable(tmp_path / "f" / "new.csv", create=True)
    with pytest.raises(CliError, match="is a directory"):
        check_writable(tmp_path)


# --- progress ---------------------------------------------------------------------------------


def test_progress_lines_without_a_terminal() -> None:
    out = io.StringIO()
    with Progress(4, "job", unit=" items", stream=out, enabled=True) as bar:
        for i in range(4):
            bar.update(item=f"step {i}")
    lines = out.getvalue().splitlines()
    assert len(lines) == 4 and lines[0].startswith("job: 1/4 items (25 %, ")
    assert (
        "ETA" in lines[0]
        and lines[-1].startswith("job: 4/4 items (100 %")
        and "step 3" in lines[-1]
    )


def test_progress_bar_on_a_terminal() -> None:
    out = io.StringIO()
    bar = Progress(10, "job", stream=out, tty=True, enabled=True)
    bar.update(5)
    bar.note("FAILED x")
    bar.update(10)
    bar.close()
    text = out.getvalue()
    assert "\r\x1b[K" in text and "[############------------]  50 %" in text
    assert "FAILED x\n" in text and "100 %" in text and text.endswith("\n") and "ETA" in text


def test_quiet_silences_progress_and_notes(tmp_path: Path) -> None:
    r = CliRunner().invoke(main, ["-q", "design", "pid", "--no-capture"])
    assert r.exit_code == 0 and r.stderr == "" and "closed-loop poles" in r.stdout
    r = CliRunner().invoke(main, ["design", "pid", "--no-capture"])
    assert "note: a PID on the tilt alone" in r.stderr  # notes go to stderr, results to stdout
    assert "note:" not in r.stdout


def test_format_seconds() -> None:
    assert [format_seconds(s) for s in (0.42, 12.4, 185, 7300, float("nan"))] == [
        "0.4 s", "12 s", "3 min 05 s", "2 h 01 min", "?",
    ]  # fmt: skip


def test_json_to_stdout_replaces_the_text() -> None:
    r = CliRunner().invoke(main, ["design", "lqr", "--no-capture", "--json", "-"])
    assert r.exit_code == 0 and json.loads(r.stdout)["law"] == "u = -K x"
