"""``poise tune broad|loto DIR --filter NAME``: grid search and leave-one-trial-out on BROAD.

``broad`` minimises the mean over the trials of the total RMSE (BROAD's TAGP) and reports the
in-sample best; ``loto`` picks, for each trial, the candidate best on the other trials and
reports its score on the trial left out (:mod:`poise.fusion.crossval`). By default a
``distributed.LocalCluster`` of worker processes on 127.0.0.1 is started (``--workers``,
default ``min(2, CPUs)``) and closed at the end; ``--scheduler ADDRESS`` joins an existing Dask
cluster instead (its workers must import poise and read the trial paths). ``--workers 0`` runs
in this process. Progress (tasks as they complete) goes to stderr; the ranked table and the
best parameter set (as ``--param`` options for ``poise fuse``) to stdout.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

import click

from poise.cli._common import (
    CliError,
    PoiseGroup,
    check_paths,
    check_writable,
    echo_result,
    emit_json,
    json_option,
    json_to_stdout,
)
from poise.cli._fusion_common import filter_class, progress, warnings_to_stderr
from poise.cli.bench import select_trials, split_names

__all__ = ["tune"]


#: How long to try reaching a ``--scheduler`` before giving up.
CONNECT_TIMEOUT = "10s"


def _default_workers() -> int:
    return max(1, min(2, os.cpu_count() or 1))


@click.group("tune", cls=PoiseGroup)
def tune() -> None:
    """Tune an estimator's parameters on a dataset."""


T = TypeVar("T")


def _task_options(fn: Callable[..., Any]) -> Callable[..., Any]:
    """The options ``tune broad`` and ``tune loto`` share (trials, grid, parameters, Dask)."""
    options = [
        click.argument("directory", metavar="DIR", type=click.Path(path_type=Path)),
        click.option(
            "--filter", "filter_name", required=True, metavar="NAME", help="Filter to tune."
        ),  # fmt: skip
        click.option(
            "--grid",
            "grid_items",
            multiple=True,
            metavar="KEY=v1,v2,...",
            help="Values of one parameter (repeatable) [default: the filter's default grid].",
        ),
        click.option(
            "--param",
            "-p",
            "params",
            multiple=True,
            metavar="KEY=VALUE",
            help="Fix a parameter outside the grid (repeatable).",
        ),
        click.option("--no-mag", is_flag=True, help="6-D: ignore the magnetometer."),
        click.option(
            "--trials", multiple=True, metavar="TEXT", help="Only trials whose name contains."
        ),  # fmt: skip
        click.option(
            "--scheduler", metavar="ADDRESS", help="Join this Dask scheduler (tcp://host:port)."
        ),  # fmt: skip
        click.option(
            "--workers",
            type=click.IntRange(min=0),
            default=None,
            help="Local worker processes [default: min(2, CPUs)]; 0: run here.",
        ),
        json_option("every (candidate, trial) score and the pick(s)"),
    ]
    for opt in reversed(options):
        fn = opt(fn)
    return fn


def _grid_and_base(
    filter_name: str, grid_items: tuple[str, ...], params: tuple[str, ...]
) -> tuple[dict[str, list[Any]], Any]:
    """The grid (announced when it is the default) and the base parameters, checked."""
    from poise.fusion.params import ParameterError, grid_from_strings, params_from_strings
    from poise.fusion.tune import default_grid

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
    return grid, base


def _progress_printer(
    label: str = "tune",
) -> Callable[[int, int, dict[str, Any], dict[str, Any]], None]:
    """A task-completion callback showing the progress (with the time left) per task.

    Each call counts one more (candidate, trial) task of a run; a new run (``done`` back to
    1, e.g. the base parameters after the grid) starts a new count.
    """
    from poise.cli._progress import Progress

    state: dict[str, Any] = {"bar": None}

    def on_done(done: int, total: int, values: dict[str, Any], r: dict[str, Any]) -> None:
        bar = state["bar"]
        if bar is None or done < bar.done or total != bar.total:
            if bar is not None:
                bar.close()
            bar = state["bar"] = Progress(total, label, unit=" tasks")
        shown = ", ".join(f"{k}={v}" for k, v in values.items())
        res = f"FAILED {r['error']}" if r["error"] else f"total {r['total_rmse_deg']:.3f}°"
        bar.update(done, item=f"{r['trial']} ({shown}): {res}")
        if done >= total:
            bar.close()

    return on_done


def _check_json(json_path: Path | None, paths: list[Path]) -> None:
    """Before the run: the JSON file is not a trial and can be written."""
    check_paths({"--json": json_path}, {f"trial {p.name}": p for p in paths})
    if json_path is not None and not json_to_stdout(json_path):
        check_writable(json_path)


def _run_tasks(scheduler: str | None, workers: int | None, fn: Callable[[Any], T]) -> T:
    """``fn(client)`` on a joined scheduler, a local cluster (closed after), or here (None)."""
    n_workers = _default_workers() if workers is None else workers
    with warnings_to_stderr():
        if scheduler is not None:
            client = _client(address=scheduler)
            try:
                return fn(client)
            finally:
                client.close()
        if n_workers == 0:
            return fn(None)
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
                return fn(client)
            finally:
                client.close()


@tune.command("broad")
@_task_options
@click.option("--top", type=click.IntRange(min=1), default=10, show_default=True)
def broad_cmd(
    directory: Path,
    filter_name: str,
    grid_items: tuple[str, ...],
    params: tuple[str, ...],
    no_mag: bool,
    trials: tuple[str, ...],
    scheduler: str | None,
    workers: int | None,
    json_path: Path | None,
    top: int,
) -> None:
    """Grid-search NAME's parameters on the BROAD trials in DIR (lowest mean total RMSE)."""
    from poise.fusion.tune import expand_grid
    from poise.fusion.tune import tune as run_tune

    grid, base = _grid_and_base(filter_name, grid_items, params)
    paths = select_trials(directory, trials)
    _check_json(json_path, paths)
    progress(f"tune {filter_name}: {len(expand_grid(grid))} candidates × {len(paths)} trials")
    on_done = _progress_printer()
    result = _run_tasks(
        scheduler,
        workers,
        lambda client: run_tune(
            paths, filter_name, grid, client, use_mag=not no_mag, base_params=base, progress=on_done
        ),  # fmt: skip
    )
    echo_result(result.table(top=top))
    emit_json(json_path, result.as_dict())
    best = result.best  # a ValueError (every candidate failed) is shown as one line
    echo_result("")
    echo_result(f"best: mean total RMSE {best.mean():.3f}° with")
    fixed = [f"-p {p}" for p in params]
    echo_result("  " + " ".join([*fixed, *(f"-p {k}={v}" for k, v in best.values.items())]).strip())


@tune.command("loto")
@_task_options
@click.option(
    "--metric",
    type=click.Choice(["total", "heading", "inclination"]),
    default="total",
    show_default=True,
    help="RMSE the pick minimises (all three are reported).",
)
@click.option(
    "--peers",
    "peer_items",
    multiple=True,
    metavar="NAMES",
    help="Reference estimators scored on the same trials (comma list; 'none' for none) "
    "[default: vqf,vqf-offline where installed].",
)
@click.option("--no-defaults", is_flag=True, help="Do not score the base parameters beside.")
def loto_cmd(
    directory: Path,
    filter_name: str,
    grid_items: tuple[str, ...],
    params: tuple[str, ...],
    no_mag: bool,
    trials: tuple[str, ...],
    scheduler: str | None,
    workers: int | None,
    json_path: Path | None,
    metric: str,
    peer_items: tuple[str, ...],
    no_defaults: bool,
) -> None:
    """Leave-one-trial-out: pick NAME's parameters on all trials of DIR but one, score on it.

    Each (candidate, trial) pair runs once; for each trial the candidate with the lowest mean
    --metric over the other trials is scored on the trial left out. Printed: the picks, their
    held-out scores beside the in-sample ones (best on all trials), the reference estimators
    on the same trials with ratios (held-out / reference) and the worst per-trial ratio, and
    the base parameters (defaults and -p) in the same table.
    """

    from poise.fusion.crossval import reference_scores, run_loto, score_fixed
    from poise.fusion.estimators import PEER_NAMES, available_peers, peer_estimators
    from poise.fusion.tune import expand_grid

    grid, base = _grid_and_base(filter_name, grid_items, params)
    paths = select_trials(directory, trials)
    _check_json(json_path, paths)
    if len(paths) < 2:
        raise click.BadParameter(
            f"leave-one-trial-out needs at least 2 trials; {len(paths)} selected",
            param_hint="'--trials'",
        )
    peers = split_names(peer_items) if peer_items else ["vqf", "vqf-offline"]
    peers = [] if peers == ["none"] else peers
    unknown = [p for p in peers if p not in PEER_NAMES]
    if unknown:
        raise click.BadParameter(
            f"unknown peer(s) {', '.join(unknown)}; available: {', '.join(PEER_NAMES)}",
            param_hint="'--peers'",
        )
    missing = [p for p in peers if p not in available_peers()]
    if missing:
        progress(f"skipping peer(s) not installed: {', '.join(missing)}")
    peers = [p for p in peers if p not in missing]
    n = len(expand_grid(grid))
    progress(f"loto {filter_name}: {n} candidates × {len(paths)} trials")
    with warnings_to_stderr():
        refs = reference_scores(paths, peer_estimators(peers, use_mag=not no_mag)) if peers else {}
    on_done = _progress_printer("loto")
    label = f"{filter_name} {'defaults' if not params else 'base (' + ' '.join(params) + ')'}"

    def work(client: Any) -> tuple[Any, Any]:
        res = run_loto(paths, filter_name, grid, client, use_mag=not no_mag, base_params=base,
                       metric=metric, references=refs, progress=on_done)  # fmt: skip
        fixed = None
        if not no_defaults:
            fixed = score_fixed(paths, filter_name, None, client, use_mag=not no_mag,
                                base_params=base, metric=metric, references=refs,
                                label=label, progress=on_done)  # fmt: skip
        return res, fixed

    result, fixed = _run_tasks(scheduler, workers, work)
    echo_result(result.table())
    if fixed is not None:
        echo_result("")
        echo_result(fixed.table())
    echo_result("")
    m = result.metric
    line = f"held-out mean {metric} RMSE {result.held_out_mean():.3f}°"
    line += f" (in-sample {result.in_sample_mean():.3f}°"
    if fixed is not None:
        line += f", {label} {fixed.held_out_mean():.3f}°"
    echo_result(line + ")")
    for r in refs:
        wt, wr = result.worst_ratio(r, m)
        echo_result(
            f"  vs {r} {result.reference_mean(r):.3f}°: ratio {result.ratio(r):.3f},"
            f" worst trial {wr:.3f} ({wt})"
        )
    emit_json(
        json_path, {"loto": result.as_dict(), "fixed": None if fixed is None else fixed.as_dict()}
    )


def _distributed() -> Any:
    """The ``distributed`` module, or a click error saying how to install it."""
    try:
        import distributed
    except ImportError as exc:  # pragma: no cover - dask[distributed] is a dependency
        raise CliError("poise tune needs Dask: pip install 'dask[distributed]'") from exc
    return distributed


def _client(*, address: str | None = None, cluster: Any = None) -> Any:
    """A ``distributed.Client`` for a scheduler address or a cluster object."""
    Client = _distributed().Client  # noqa: N806
    try:
        return Client(cluster if cluster is not None else address, timeout=CONNECT_TIMEOUT)
    except OSError as exc:
        raise CliError(f"cannot reach the Dask scheduler at {address}: {exc}") from None
