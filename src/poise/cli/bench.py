"""``poise bench broad DIR`` and ``poise bench synthetic``: poise's estimators (and the peers).

``broad`` prints per-trial total, heading and inclination RMSE (BROAD's definitions, movement
samples only) on the BROAD trials, then the means over the trials (TAGP) with samples/s;
``synthetic`` prints the same RMSEs per category of the synthetic disturbance suite
(:mod:`poise.fusion.synthetic`), mean over seeds, with the ratio to vqf. ``--json FILE`` writes
everything, with a bar chart of the RMSEs (per trial or category) beside it as ``FILE.png``
(or into ``--figures DIR``; ``--no-figures`` for none). Progress, with the time left, goes to
stderr.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

import click

from poise.cli._common import (
    Number,
    PoiseGroup,
    check_paths,
    check_writable,
    echo_result,
    emit_json,
    json_option,
    json_to_stdout,
    wrote,
)
from poise.cli._fusion_common import (
    filter_class,
    filter_names,
    progress,
    warnings_to_stderr,
)

__all__ = [
    "bench",
    "select_trials",
    "split_names",
    "filter_param_items",
    "figure_path",
    "prepare_outputs",
]

F = TypeVar("F", bound=Callable[..., Any])


def split_names(values: tuple[str, ...]) -> list[str]:
    """``("a,b", "c")`` → ``["a", "b", "c"]`` (order kept, duplicates dropped)."""
    out: list[str] = []
    for v in values:
        for n in v.split(","):
            n = n.strip()
            if n and n not in out:
                out.append(n)
    return out


def select_trials(directory: Path, patterns: tuple[str, ...]) -> list[Path]:
    """BROAD trial files of ``directory`` whose name contains one of ``patterns`` (all if none)."""
    from poise.io.broad import list_broad_trials

    paths = list_broad_trials(directory)
    pats = split_names(patterns)
    if pats:
        paths = [p for p in paths if any(s in p.stem for s in pats)]
        if not paths:
            raise click.BadParameter(
                f"no trial of {directory} matches {', '.join(pats)}", param_hint="'--trials'"
            )
    return paths


def _figure_options(fn: F) -> F:
    """``--figures DIR`` and ``--no-figures``."""
    fn = click.option("--no-figures", is_flag=True, help="No bar chart.")(fn)
    return click.option(
        "--figures", "fig_dir", type=click.Path(file_okay=False, path_type=Path), default=None,
        help="Directory for the bar chart PNG (created) [default: beside the --json FILE].",
    )(fn)  # fmt: skip


def figure_path(
    json_path: Path | None, fig_dir: Path | None, no_figures: bool, name: str
) -> Path | None:
    """Where the bar chart goes: ``--figures DIR/NAME.png``, else beside the JSON, else none."""
    if no_figures:
        return None
    if fig_dir is not None:
        return fig_dir / f"{name}.png"
    if json_path is not None and not json_to_stdout(json_path):
        return json_path.with_suffix(".png")
    return None


def prepare_outputs(json_path: Path | None, fig: Path | None, inputs: dict[str, Path]) -> None:
    """Before the run: the JSON and figure are not inputs and can be written."""
    check_paths({"--json": json_path, "figure": fig}, inputs)
    if json_path is not None and not json_to_stdout(json_path):
        check_writable(json_path)
    if fig is not None:
        check_writable(fig, create=True)


def filter_param_items(items: tuple[str, ...], names: list[str]) -> dict[str, list[str]]:
    """``FILTER:KEY=VALUE`` items grouped by filter (each filter must be benchmarked)."""
    out: dict[str, list[str]] = {}
    for it in items:
        name, sep, kv = it.partition(":")
        if not sep or "=" not in kv:
            raise click.BadParameter(f"expected FILTER:KEY=VALUE; got {it!r}", param_hint="'-p'")
        if name not in names:
            raise click.BadParameter(
                f"{it!r}: filter {name!r} is not benchmarked (--filters {','.join(names)})",
                param_hint="'-p'",
            )
        out.setdefault(name, []).append(kv)
    return out


@click.group("bench", cls=PoiseGroup)
def bench() -> None:
    """Benchmark the 3-D estimators on a dataset."""


@bench.command("broad")
@click.argument("directory", metavar="DIR", type=click.Path(path_type=Path))
@click.option(
    "--filters",
    "filters",
    multiple=True,
    metavar="A,B,...",
    help="poise filters to run [default: all registered]; 'none' for peers only.",
)
@click.option(
    "--param",
    "-p",
    "params",
    multiple=True,
    metavar="FILTER:KEY=VALUE",
    help="Set a parameter of one benchmarked filter (repeatable).",
)
@click.option("--peers", is_flag=True, help="Add every installed peer (vqf, fusion, ahrs).")
@click.option(
    "--peer-limit",
    type=click.IntRange(min=1),
    default=None,
    help="Samples per trial for the slow pure-Python ahrs peers [default: all].",
)
@click.option("--no-mag", is_flag=True, help="6-D: every estimator ignores the magnetometer.")
@click.option("--trials", multiple=True, metavar="TEXT", help="Only trials whose name contains.")
@json_option("every score and the means")
@_figure_options
def broad_cmd(
    directory: Path,
    filters: tuple[str, ...],
    params: tuple[str, ...],
    peers: bool,
    peer_limit: int | None,
    no_mag: bool,
    trials: tuple[str, ...],
    json_path: Path | None,
    fig_dir: Path | None,
    no_figures: bool,
) -> None:
    """Score estimators on the BROAD trials in DIR (NN_name.mat / .hdf5)."""
    from poise.cli._progress import Progress
    from poise.fusion.bench import FilterEstimator, TrialScore, peer_estimators, run_bench
    from poise.fusion.params import ParameterError, params_from_strings

    paths = select_trials(directory, trials)
    fig = figure_path(json_path, fig_dir, no_figures, "bench-broad")
    prepare_outputs(json_path, fig, {f"trial {p.name}": p for p in paths})
    names = split_names(filters)
    if names == ["none"]:
        names = []
    elif not names:
        names = filter_names()
    estimators: list = []
    by_filter = filter_param_items(params, names)
    for n in names:
        cls = filter_class(n)
        try:
            p = params_from_strings(cls.params_type, by_filter.get(n, []))
        except ParameterError as exc:
            raise click.BadParameter(f"{n}: {exc}", param_hint="'-p'") from None
        estimators.append(FilterEstimator(n, p, use_mag=not no_mag))
    if peers:
        found = peer_estimators(use_mag=not no_mag, slow_limit=peer_limit)
        if not found:
            progress("note: no peer package installed (pip install 'poise[peers]')")
        estimators += found
    if not estimators:
        raise click.UsageError("nothing to benchmark: give --filters and/or --peers")
    progress(
        f"bench: {len(estimators)} estimator(s) × {len(paths)} trial(s): "
        + ", ".join(e.label for e in estimators)
    )

    bar = Progress(len(paths) * len(estimators), "bench")

    def on_score(s: TrialScore) -> None:
        if s.error:
            bar.note(f"FAILED {s.estimator} on {s.trial}: {s.error}")
            res = "FAILED"
        else:
            res = f"total {s.total_rmse_deg:.3f}°, {s.samples_per_s:.4g} samples/s"
        bar.update(item=f"{s.trial} {s.estimator}: {res}")

    with warnings_to_stderr(), bar:
        res = run_bench(paths, estimators, on_score=on_score)
    echo_result(res.table(per_trial=("total", "heading", "inclination")))
    emit_json(json_path, res.as_dict())
    if fig is not None:
        from poise.report.figures import bench_figure

        rmse = {m: {t: {} for t in res.trials} for m in ("total", "heading", "inclination")}
        for sc in res.scores:
            for m in rmse:
                rmse[m][sc.trial][sc.estimator] = getattr(sc, f"{m}_rmse_deg")
        title = f"poise bench broad {directory.name}: RMSE per trial (movement samples)"
        wrote(bench_figure(res.trials, res.labels, rmse, fig, title=title))


@bench.command("synthetic")
@click.option(
    "--seeds",
    type=click.IntRange(min=1),
    default=3,
    show_default=True,
    help="Number of seeds (0 … N−1); each builds one trial per category.",
)
@click.option(
    "--categories",
    "categories",
    multiple=True,
    metavar="A,B,...",
    help="Categories to run [default: all]: attached_magnet, room_magnet, office_field, "
    "tapping, vibration, fast_rotation, rest, pendulum, pendulum_stale.",
)
@click.option(
    "--filters",
    "filters",
    multiple=True,
    metavar="A,B,...",
    help="poise filters to run [default: mekf,complementary]; 'none' for peers only.",
)
@click.option(
    "--peers",
    "peers",
    is_flag=False,
    flag_value="vqf,fusion",
    default=None,
    metavar="[A,B]",
    help="Add peers (alone: vqf,fusion; or name them, e.g. vqf,fusion,ahrs-mahony).",
)
@click.option(
    "--dims",
    type=click.Choice(["9", "6", "both"]),
    default="both",
    show_default=True,
    help="9-D (magnetometer), 6-D (heading-aligned before scoring) or both.",
)
@click.option(
    "--duration",
    "duration_s",
    type=Number(ge=4.0, what="a finite time in s"),
    default=None,
    help="Approximate trial length in s (>= 4) [default: 60; 10 with --quick].",
)
@click.option("--quick", is_flag=True, help="Short trials (10 s) for a fast look.")
@click.option(
    "--variant",
    type=click.Choice(["consumer", "matched"]),
    default="consumer",
    show_default=True,
    help="Consumer MEMS error model, or white noise matched to the filters.",
)
@json_option("every score, the category means and the ratios")
@_figure_options
def synthetic_cmd(
    seeds: int,
    categories: tuple[str, ...],
    filters: tuple[str, ...],
    peers: str | None,
    dims: str,
    duration_s: float | None,
    quick: bool,
    variant: str,
    json_path: Path | None,
    fig_dir: Path | None,
    no_figures: bool,
) -> None:
    """Score estimators on the synthetic disturbance suite (exact truth), per category.

    Prints, per category, the total / heading / inclination RMSE in degrees (BROAD's
    definitions, movement samples, mean over the seeds) and the ratio of the total RMSE to
    vqf's (6-D estimators to vqf-6d's) when vqf runs.
    """
    from poise.cli._progress import Progress
    from poise.fusion.estimators import PeerEstimator, available_peers
    from poise.fusion.synthetic import CATEGORIES, default_estimators, run_synthetic

    fig = figure_path(json_path, fig_dir, no_figures, "bench-synthetic")
    prepare_outputs(json_path, fig, {})

    cats = split_names(categories) or list(CATEGORIES)
    unknown = [c for c in cats if c not in CATEGORIES]
    if unknown:
        raise click.BadParameter(
            f"unknown categor{'y' if len(unknown) == 1 else 'ies'} {', '.join(unknown)}; "
            f"known: {', '.join(CATEGORIES)}",
            param_hint="'--categories'",
        )
    names = split_names(filters) or ["mekf", "complementary"]
    if names == ["none"]:
        names = []
    for n in names:
        filter_class(n)
    peer_names = split_names((peers,)) if peers else []
    missing = [p for p in peer_names if p not in available_peers()]
    for p in missing:
        PeerEstimator(p)  # raises a clear error for an unknown or missing peer
    d = {"9": (9,), "6": (6,), "both": (9, 6)}[dims]
    estimators = default_estimators(names, peer_names, dims=d)
    if not estimators:
        raise click.UsageError("nothing to benchmark: give --filters and/or --peers")
    dur = duration_s if duration_s is not None else (10.0 if quick else 60.0)
    progress(
        f"bench synthetic: {len(estimators)} estimator(s) × {len(cats)} categor"
        f"{'y' if len(cats) == 1 else 'ies'} × {seeds} seed(s), ~{dur:g} s per trial"
    )

    bar = Progress(len(cats) * seeds, "bench synthetic", unit=" trials")

    def on_trial(i: int, n: int, name: str) -> None:  # called before trial i (from 1)
        bar.total = n
        bar.update(i - 1, item=f"running {name}")

    with warnings_to_stderr(), bar:
        res = run_synthetic(
            estimators,
            seeds=range(seeds),
            categories=cats,
            duration_s=dur,
            variant=variant,
            progress=on_trial,
        )
        bar.update(bar.total, item="done")
    echo_result(res.table())
    failed = [s for s in res.bench.scores if s.error]
    for s in failed:
        progress(f"FAILED {s.estimator} on {s.trial}: {s.error}")
    emit_json(json_path, res.as_dict())
    if fig is not None:
        from poise.report.figures import bench_figure

        means = res.category_means()
        rmse = {
            m: {c: {lab: v[f"{m}_rmse_deg"] for lab, v in means[c].items()} for c in means}
            for m in ("total", "heading", "inclination")
        }
        title = (
            f"poise bench synthetic: RMSE per category, mean over {seeds} seed(s), "
            f"~{dur:g} s trials ({variant})"
        )
        wrote(bench_figure(res.categories, res.labels, rmse, fig, title=title,
                           group_name="category"))  # fmt: skip
