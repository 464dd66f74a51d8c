"""``poise tune broad DIR --filter NAME``: grid search on BROAD trials, in parallel with Dask.

Minimises the mean over the trials of the total RMSE (BROAD's TAGP). By default a
``distributed.LocalCluster`` of worker processes on 127.0.0.1 is started (``--workers``,
default ``min(2, CPUs)``) and closed at the end; ``--scheduler ADDRESS`` joins an existing Dask
cluster instead (its workers must import poise and read the trial paths). ``--workers 0`` runs
in this process. Progress (tasks as they complete) goes to stderr; the ranked table and the
best parameter set (as ``--param`` options for ``poise fuse``) to stdout.
"""

from __future__ import annotations

import logging
import os
import time
from pathlib import Path
from typing import Any

import click

from poise.cli._fusion_common import filter_class, friendly, progress, warnings_to_stderr
from poise.cli.bench import select_trials

__all__ = ["tune"]


#: How long to try reaching a ``--scheduler`` before giving up.
CONNECT_TIMEOUT = "10s"


def _default_workers() -> int:
    return max(1, min(2, os.cpu_count() or 1))


@click.group("tune")
def tune() -> None:
    """Tune an estimator's parameters on a dataset."""


@tune.command("broad")
@click.argument("directory", metavar="DIR", type=click.Path(path_type=Path))
@click.option("--filter", "filter_name", required=True, metavar="NAME", help="Filter to tune.")
@click.option(
    "--grid",
    "grid_items",
    multiple=True,
    metavar="KEY=v1,v2,...",
    help="Values of one parameter (repeatable) [default: the filter's default grid].",
)
@click.option(
    "--param",
    "-p",
    "params",
    multiple=True,
    metavar="KEY=VALUE",
    help="Fix a parameter outside the grid (repeatable).",
)
@click.option("--no-mag", is_flag=True, help="6-D: ignore the magnetometer.")
@click.option("--trials", multiple=True, metavar="TEXT", help="Only trials whose name contains.")
@click.option("--scheduler", metavar="ADDRESS", help="Join this Dask scheduler (tcp://host:port).")
@click.option(
    "--workers",
    type=click.IntRange(min=0),
    default=None,
    help="Local worker processes [default: min(2, CPUs)]; 0: run here.",
)
@click.option("--top", type=click.IntRange(min=1), default=10, show_default=True)
@click.option("--json", "json_path", type=click.Path(dir_okay=False, path_type=Path))
@friendly
def broad_cmd(
    directory: Path,
    filter_name: str,
    grid_items: tuple[str, ...],
    params: tuple[str, ...],
    no_mag: bool,
    trials: tuple[str, ...],
    scheduler: str | None,
    workers: int | None,
    top: int,
    json_path: Path | None,
) -> None:
    """Grid-search NAME's parameters on the BROAD trials in DIR (lowest mean total RMSE)."""
    from poise.fusion.params import ParameterError, grid_from_strings, params_from_strings
    from poise.fusion.tune import default_grid, expand_grid
    from poise.fusion.tune import tune as run_tune

    cls = filter_class(filter_name)
    try:
        grid = grid_from_strings(cls.params_type, grid_items) if grid_items else None
        base = params_from_strings(cls.params_type, params)
    except ParameterError as exc:
        raise click.BadParameter(str(exc), param_hint="'--grid'/'--param'") from None
    if grid is None:
        grid = default_grid(filter_name)
        progress(
            "grid (default): " + "; ".join(f"{k}={','.join(map(str, v))}" for k, v in grid.items())
        )
    overlap = sorted(set(grid) & {p.partition("=")[0].strip() for p in params})
    if overlap:
        raise click.BadParameter(
            f"{', '.join(overlap)} both fixed (--param) and in the grid", param_hint="'--param'"
        )
    paths = select_trials(directory, trials)
    n_cand = len(expand_grid(grid))
    progress(f"tune {filter_name}: {n_cand} candidates × {len(paths)} trials")

    t0 = time.perf_counter()

    def on_done(done: int, total: int, values: dict[str, Any], r: dict[str, Any]) -> None:
        shown = ", ".join(f"{k}={v}" for k, v in values.items())
        res = f"FAILED {r['error']}" if r["error"] else f"total {r['total_rmse_deg']:.3f}°"
        progress(
            f"[{done}/{total} {time.perf_counter() - t0:6.1f} s] {r['trial']} ({shown}): {res}"
        )

    n_workers = _default_workers() if workers is None else workers
    with warnings_to_stderr():
        if scheduler is not None:
            client = _client(address=scheduler)
            try:
                result = run_tune(paths, filter_name, grid, client, use_mag=not no_mag,
                                  base_params=base, progress=on_done)  # fmt: skip
            finally:
                client.close()
        elif n_workers == 0:
            result = run_tune(paths, filter_name, grid, None, use_mag=not no_mag,
                              base_params=base, progress=on_done)  # fmt: skip
        else:
            LocalCluster = _distributed().LocalCluster  # noqa: N806

            progress(f"starting a local Dask cluster: {n_workers} worker process(es)")
            with LocalCluster(
                n_workers=n_workers,
                threads_per_worker=1,
                processes=True,
                host="127.0.0.1",
                dashboard_address=None,
                silence_logs=logging.ERROR,
            ) as cluster:
                client = _client(cluster=cluster)
                try:
                    result = run_tune(paths, filter_name, grid, client, use_mag=not no_mag,
                                      base_params=base, progress=on_done)  # fmt: skip
                finally:
                    client.close()
    click.echo(result.table(top=top))
    try:
        best = result.best
    except ValueError as exc:
        raise click.ClickException(str(exc)) from None
    click.echo("")
    click.echo(f"best: mean total RMSE {best.mean():.3f}° with")
    fixed = [f"-p {p}" for p in params]
    click.echo("  " + " ".join([*fixed, *(f"-p {k}={v}" for k, v in best.values.items())]).strip())
    if json_path is not None:
        result.write_json(json_path)
        click.echo(f"wrote {json_path}")


def _distributed() -> Any:
    """The ``distributed`` module, or a click error saying how to install it."""
    try:
        import distributed
    except ImportError as exc:  # pragma: no cover - dask[distributed] is a dependency
        raise click.ClickException(
            "poise tune needs Dask: pip install 'dask[distributed]'"
        ) from exc
    return distributed


def _client(*, address: str | None = None, cluster: Any = None) -> Any:
    """A ``distributed.Client`` for a scheduler address or a cluster object."""
    Client = _distributed().Client  # noqa: N806
    try:
        return Client(cluster if cluster is not None else address, timeout=CONNECT_TIMEOUT)
    except OSError as exc:
        raise click.ClickException(f"cannot reach the Dask scheduler at {address}: {exc}") from None
