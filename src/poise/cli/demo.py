"""``poise demo`` (being written)."""

from __future__ import annotations

import click


@click.command()
def demo() -> None:
    """Run the demonstration."""
    raise click.ClickException("poise demo is being written")
