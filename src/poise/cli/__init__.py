"""The ``poise`` command line (click). Each subcommand lives in its own module here."""

from __future__ import annotations

import click

from poise import __version__


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="poise")
def main() -> None:
    """poise — attitude measurement and control on the Earth's surface.

    Run ``poise COMMAND --help`` for the options of each command.
    """


#: (module, command attribute) of every subcommand, in ``--help`` order.
_COMMANDS = (
    ("poise.cli.demo", "demo"),
    ("poise.cli.design", "design"),
    ("poise.cli.calibrate", "calibrate"),
    ("poise.cli.calibrate", "noise"),
    ("poise.cli.fuse", "fuse"),
    ("poise.cli.bench", "bench"),
    ("poise.cli.tune", "tune"),
    ("poise.cli.firmware", "firmware"),
)


def _register() -> None:
    import importlib

    for module, attr in _COMMANDS:
        try:
            mod = importlib.import_module(module)
        except ModuleNotFoundError as exc:  # a command whose module is not written yet
            if exc.name != module:
                raise
            continue
        main.add_command(getattr(mod, attr))


_register()

__all__ = ["main"]
