"""``poise bench broad DIR`` and ``poise bench synthetic``: poise's estimators (and the peers).

``broad`` prints per-trial total, heading and inclination RMSE (BROAD's definitions, movement
samples only) on the BROAD trials, then the means over the trials (TAGP) with samples/s;
``synthetic`` prints the same RMSEs per category of the synthetic disturbance suite
(:mod:`poise.fusion.synthetic`), mean over seeds, with the ratio to vqf. ``--json`` writes
everything. Progress goes to stderr.
"""

from __future__ import annotations

from pathlib import Path

import click

from poise.cli._fusion_common import (
    filter_class,
    filter_names,
    friendly,
    progress,
    warnings_to_stderr,
)

__all__ = ["bench", "select_trials", "split_names", "filter_param_items"]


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


@click.group("bench")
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
@click.option("--json", "json_path", type=click.Path(dir_okay=False, path_type=Path))
@friendly
def broad_cmd(
    directory: Path,
    filters: tuple[str, ...],
    params: tuple[str, ...],
    peers: bool,
    peer_limit: int | None,
    no_mag: bool,
    trials: tuple[str, ...],
    json_path: Path | None,
) -> None:
    """Score estimators on the BROAD trials in DIR (NN_name.mat / .hdf5)."""
    from poise.fusion.bench import FilterEstimator, TrialScore, peer_estimators, run_bench
    from poise.fusion.params import ParameterError, params_from_strings

    paths = select_trials(directory, trials)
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

    def on_trial(i: int, n: int, name: str) -> None:
        progress(f"[{i}/{n}] {name}")

    def on_score(s: TrialScore) -> None:
        if s.error:
            progress(f"    {s.estimator:<16} FAILED: {s.error}")
        else:
            progress(
                f"    {s.estimator:<16} total {s.total_rmse_deg:7.3f}°  "
                f"{s.samples_per_s:10.4g} samples/s"
            )

    with warnings_to_stderr():
        res = run_bench(paths, estimators, progress=on_trial, on_score=on_score)
    click.echo(res.table(per_trial=("total", "heading", "inclination")))
    if json_path is not None:
        res.write_json(json_path)
        click.echo(f"wrote {json_path}")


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
    type=click.FloatRange(min=4.0),
    default=None,
    help="Approximate trial length in s [default: 60; 10 with --quick].",
)
@click.option("--quick", is_flag=True, help="Short trials (10 s) for a fast look.")
@click.option(
    "--variant",
    type=click.Choice(["consumer", "matched"]),
    default="consumer",
    show_default=True,
    help="Consumer MEMS error model, or white noise matched to the filters.",
)
@click.option("--json", "json_path", type=click.Path(dir_okay=False, path_type=Path))
@friendly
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
) -> None:
    """Score estimators on the synthetic disturbance suite (exact truth), per category.

    Prints, per category, the total / heading / inclination RMSE in degrees (BROAD's
    definitions, movement samples, mean over the seeds) and the ratio of the total RMSE to
    vqf's (6-D estimators to vqf-6d's) when vqf runs.
    """
    from poise.fusion.estimators import PeerEstimator, available_peers
    from poise.fusion.synthetic import CATEGORIES, default_estimators, run_synthetic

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

    def on_trial(i: int, n: int, name: str) -> None:
        progress(f"[{i}/{n}] {name}")

    with warnings_to_stderr():
        res = run_synthetic(
            estimators,
            seeds=range(seeds),
            categories=cats,
            duration_s=dur,
            variant=variant,
            progress=on_trial,
        )
    click.echo(res.table())
    failed = [s for s in res.bench.scores if s.error]
    for s in failed:
        progress(f"FAILED {s.estimator} on {s.trial}: {s.error}")
    if json_path is not None:
        res.write_json(json_path)
        click.echo(f"wrote {json_path}")
