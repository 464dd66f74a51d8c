"""The ``poise`` command line (click). Each subcommand lives in its own module here."""

from __future__ import annotations

import click

from poise import __version__
from poise.cli._common import PoiseGroup

#: Module and command attribute of every subcommand, by name. A command's module is imported
#: only when that command runs (or ``--help`` lists it), so ``poise fuse`` does not load
#: python-control and the twin, and ``poise design`` does not load Dask.
_COMMANDS = {
    "demo": ("poise.cli.demo", "demo"),
    "design": ("poise.cli.design", "design"),
    "calibrate": ("poise.cli.calibrate", "calibrate"),
    "noise": ("poise.cli.noise", "noise"),
    "fuse": ("poise.cli.fuse", "fuse"),
    "bench": ("poise.cli.bench", "bench"),
    "tune": ("poise.cli.tune", "tune"),
    "study": ("poise.cli.study", "study"),
    "firmware": ("poise.cli.firmware", "firmware"),
    "record": ("poise.cli.record", "record"),
    "replay": ("poise.cli.record", "replay"),
    "dashboard": ("poise.cli.dashboard", "dashboard"),
    "report": ("poise.cli.report", "report"),
    "simulate": ("poise.cli.simulate", "simulate"),
}


class _LazyGroup(PoiseGroup):
    """A group whose subcommands are imported from :data:`_COMMANDS` on first use."""

    def list_commands(self, ctx: click.Context) -> list[str]:
        """Names of the subcommands, sorted (``ctx``: the click context)."""
        return sorted({*self.commands, *_COMMANDS})

    def get_command(self, ctx: click.Context, cmd_name: str) -> click.Command | None:
        """The subcommand ``cmd_name``, importing its module (``ctx``: the click context)."""
        if cmd_name not in self.commands and cmd_name in _COMMANDS:
            import importlib

            module, attr = _COMMANDS[cmd_name]
            self.add_command(getattr(importlib.import_module(module), attr), cmd_name)
        return self.commands.get(cmd_name)


@click.group(cls=_LazyGroup)
@click.version_option(__version__, prog_name="poise")
def main() -> None:
    """poise — attitude measurement and control on the Earth's surface.

    Run ``poise COMMAND --help`` for the options of each command.

    \b
    On every command:
      results (tables, JSON) go to stdout; notes, progress, warnings to stderr
      -q, --quiet    no notes or progress on stderr
      --debug        on an error, the full traceback instead of one 'error:' line
      --json FILE    the results as JSON in FILE ('--json' alone or '-': on stdout)
      --no-figures   no PNG figures (commands that write them by default)
    An output that is one of the inputs is refused; files are replaced atomically.
    """


__all__ = ["main"]
