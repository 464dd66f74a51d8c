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


def _register() -> None:
    from poise.cli.demo import demo

    main.add_command(demo)
    try:
        from poise.cli.design import design
    except ImportError:  # pragma: no cover - the control package is being written
        return
    main.add_command(design)


_register()

__all__ = ["main"]
