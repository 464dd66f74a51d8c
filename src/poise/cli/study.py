"""``poise study pid-vs-lqr|capture|estimators``: Monte Carlo studies of the twin on Dask.

Each command runs a study of :mod:`poise.sim.studies` (every draw seeded on its own, so the
numbers do not depend on ``--workers`` or ``--chunk``). By default a ``distributed.LocalCluster``
of worker processes on 127.0.0.1 is started (``--workers``, default ``min(2, CPUs)``) and closed
at the end; ``--scheduler ADDRESS`` joins an existing Dask cluster instead (its workers must
import poise); ``--workers 0`` runs in this process. Progress with the time left goes to stderr;
the tables and the verdict to stdout; PNG figures into ``-o DIR`` (unless ``--no-figures``);
``--json FILE`` everything as JSON.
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
    Number,
    PoiseGroup,
    check_paths,
    check_writable,
    echo_result,
    emit_json,
    json_option,
    json_to_stdout,
    note,
    wrote,
)

__all__ = ["study"]

T = TypeVar("T")
F = TypeVar("F", bound=Callable[..., Any])
#: How long to try reaching a ``--scheduler`` before giving up.
CONNECT_TIMEOUT = "10s"


@click.group("study", cls=PoiseGroup)
def study() -> None:
    """Monte Carlo studies of the digital twin (Dask)."""


def _options(n_default: int, mismatch_default: float) -> Callable[[F], F]:
    def deco(fn: F) -> F:
        opts = [
            click.option(
                "--seeds",
                "n_seeds",
                type=click.IntRange(min=1),
                default=n_default,
                show_default=True,
                help="Draws (noise seed and parameter set) per run group.",
            ),  # fmt: skip
            click.option(
                "--mismatch",
                type=Number(ge=0, le=0.9),
                default=mismatch_default,
                show_default=True,
                help="±fraction of model mismatch (uniform) of "
                "mass, inertias, motor constant, friction and IMU arms.",
            ),  # fmt: skip
            click.option(
                "--seed",
                type=click.IntRange(min=0),
                default=0,
                show_default=True,
                help="Study seed.",
            ),  # fmt: skip
            click.option(
                "--workers",
                type=click.IntRange(min=0),
                default=None,
                help="Local worker processes [default: min(2, CPUs)]; 0: run here.",
            ),  # fmt: skip
            click.option(
                "--scheduler", metavar="ADDRESS", help="Join this Dask scheduler (tcp://host:port)."
            ),  # fmt: skip
            click.option(
                "--chunk",
                type=click.IntRange(min=1),
                default=250,
                show_default=True,
                help="Draws per task (the results do not depend on it).",
            ),  # fmt: skip
            click.option(
                "-o",
                "--out",
                "out_dir",
                type=click.Path(file_okay=False, path_type=Path),
                default=Path("study-out"),
                show_default=True,
                help="Directory for the figures.",
            ),  # fmt: skip
            click.option("--no-figures", is_flag=True, help="No PNG figures."),
            json_option("the study (every group, comparison and the verdict)"),
        ]
        for opt in reversed(opts):
            fn = opt(fn)
        return fn

    return deco


def _prepare(out_dir: Path, no_figures: bool, json_path: Path | None) -> None:
    if not no_figures:
        check_writable(out_dir, directory=True, create=True)
    if json_path is not None and not json_to_stdout(json_path):
        check_writable(json_path)
        check_paths({"--json": json_path})


def _distributed() -> Any:
    try:
        import distributed
    except ImportError as exc:  # pragma: no cover - dask[distributed] is a dependency
        raise CliError("poise study needs Dask: pip install 'dask[distributed]'") from exc
    return distributed


def _with_client(scheduler: str | None, workers: int | None, fn: Callable[[Any], T]) -> T:
    """``fn(client)`` on a joined scheduler, a local cluster (closed after), or here (None)."""
    n_workers = max(1, min(2, os.cpu_count() or 1)) if workers is None else workers
    if scheduler is None and n_workers == 0:
        return fn(None)
    dist = _distributed()
    if scheduler is not None:
        try:
            client = dist.Client(scheduler, timeout=CONNECT_TIMEOUT)
        except OSError as exc:
            raise CliError(f"cannot reach the Dask scheduler at {scheduler}: {exc}") from None
        try:
            return fn(client)
        finally:
            client.close()
    note(f"starting a local Dask cluster on 127.0.0.1: {n_workers} worker process(es)")
    with dist.LocalCluster(
        n_workers=n_workers, threads_per_worker=1, processes=True, host="127.0.0.1",
        dashboard_address=None, silence_logs=logging.ERROR,
    ) as cluster, dist.Client(cluster) as client:  # fmt: skip
        return fn(client)


def _run(label: str, scheduler: str | None, workers: int | None, job: Callable[..., T]) -> T:
    from poise.cli._progress import Progress

    state: dict[str, Any] = {}

    def on_done(done: int, total: int) -> None:
        if "bar" not in state:
            state["bar"] = Progress(total, label, unit=" runs")
        state["bar"].update(done)

    try:
        return _with_client(scheduler, workers, lambda c: job(client=c, progress=on_done))
    finally:
        if "bar" in state:
            state["bar"].close()


def _figures(res: Any, out_dir: Path, stem: str) -> None:
    from poise.sim import study_figures as fig

    out_dir.mkdir(parents=True, exist_ok=True)
    wrote(fig.rates_figure(res, out_dir / f"{stem}-success.png"))
    wrote(fig.settling_figure(res, out_dir / f"{stem}-settling.png"))
    if res.spec.mismatch.fraction > 0:
        wrote(fig.mismatch_figure(res, out_dir / f"{stem}-mismatch.png"))


@study.command("pid-vs-lqr")
@_options(10_000, 0.2)
@click.option("--tilt", "tilt_deg", type=Number(gt=0, lt=90), default=4.0, show_default=True,
              help="Initial tilt of the recovery scenario, degrees.")  # fmt: skip
@click.option("--tap", "tap_mnms", type=Number(), default=2.0, show_default=True,
              help="Tap on the upright body, mN·m·s.")  # fmt: skip
def pid_vs_lqr_cmd(
    n_seeds: int, mismatch: float, seed: int, workers: int | None, scheduler: str | None,
    chunk: int, out_dir: Path, no_figures: bool, json_path: Path | None, tilt_deg: float,
    tap_mnms: float,
) -> None:  # fmt: skip
    """Cascaded PID against LQR on the same draws: recovery from a tilt and a tap.

    Prints per controller the success rate with its Wilson 95 % interval, the settling time
    (mean, std, percentiles), peak voltage and ∫u² dt, the worst draw (re-run it with
    StudyResult.rerun / run_compiled), and the verdict with paired tests (McNemar, Wilcoxon).
    """
    from poise.sim.studies import pid_vs_lqr

    _prepare(out_dir, no_figures, json_path)
    res = _run("pid-vs-lqr", scheduler, workers, lambda **kw: pid_vs_lqr(
        n_seeds, mismatch=mismatch, seed=seed, tilt_deg=tilt_deg, tap_impulse=tap_mnms * 1e-3,
        chunk=chunk, **kw))  # fmt: skip
    echo_result(res.table())
    if not no_figures:
        _figures(res, out_dir, "pid-vs-lqr")
    emit_json(json_path, res.as_dict())


@study.command("estimators")
@_options(1000, 0.2)
@click.option("--controller", type=click.Choice(["lqr", "pid", "pid-tilt"]), default="lqr",
              show_default=True)  # fmt: skip
@click.option("--tilt", "tilt_deg", type=Number(gt=0, lt=90), default=4.0, show_default=True,
              help="Initial tilt of the recovery scenario, degrees.")  # fmt: skip
@click.option("--tap", "tap_mnms", type=Number(), default=2.0, show_default=True,
              help="Tap on the upright body, mN·m·s.")  # fmt: skip
def estimators_cmd(
    n_seeds: int, mismatch: float, seed: int, workers: int | None, scheduler: str | None,
    chunk: int, out_dir: Path, no_figures: bool, json_path: Path | None, controller: str,
    tilt_deg: float, tap_mnms: float,
) -> None:  # fmt: skip
    """Each estimator (kalman, complementary, adaptive, truth) in the loop, same draws."""
    from poise.sim.studies import estimator_study

    _prepare(out_dir, no_figures, json_path)
    res = _run("estimators", scheduler, workers, lambda **kw: estimator_study(
        n_seeds, mismatch=mismatch, seed=seed, controller=controller, tilt_deg=tilt_deg,
        tap_impulse=tap_mnms * 1e-3, chunk=chunk, **kw))  # fmt: skip
    echo_result(res.table())
    if not no_figures:
        _figures(res, out_dir, "estimators")
    emit_json(json_path, res.as_dict())


@study.command("capture")
@_options(100, 0.0)
@click.option("--threshold", type=Number(gt=0, le=1), default=0.9, show_default=True,
              help="Success rate a tilt needs to count as captured.")  # fmt: skip
@click.option(
    "--tilts",
    metavar="DEG,DEG,...",
    default=None,
    help="Initial tilts tried, degrees [default: 1,2,3,4,4.5,5,5.25,5.5,5.75,6].",
)
@click.option("--sweep", "sweeps", multiple=True, metavar="KEY=v1,v2,...",
              help="Setting swept (control_rate_hz, sensing_delay, pwm_bits, noise); "
              "repeatable [default: all four].")  # fmt: skip
def capture_cmd(
    n_seeds: int, mismatch: float, seed: int, workers: int | None, scheduler: str | None,
    chunk: int, out_dir: Path, no_figures: bool, json_path: Path | None, threshold: float,
    tilts: str | None, sweeps: tuple[str, ...],
) -> None:  # fmt: skip
    """Capture angle of LQR and PID against control rate, sensing delay, PWM bits and noise."""
    from poise.sim.study_capture import CAPTURE_SWEEPS, capture_region

    tilt_list = None
    if tilts is not None:
        try:
            tilt_list = [float(t) for t in tilts.split(",") if t.strip()]
        except ValueError:
            raise click.BadParameter(
                f"not a list of numbers: {tilts!r}", param_hint="'--tilts'"
            ) from None
    sweep_map: dict[str, tuple[Any, ...]] | None = None
    if sweeps:
        sweep_map = {}
        for item in sweeps:
            key, eq, vals = item.partition("=")
            key = key.strip()
            if not eq or key not in CAPTURE_SWEEPS:
                raise click.BadParameter(
                    f"expected KEY=v1,v2 with KEY one of {', '.join(CAPTURE_SWEEPS)}; got {item!r}",
                    param_hint="'--sweep'",
                )
            parts = [v.strip() for v in vals.split(",") if v.strip()]
            try:
                sweep_map[key] = tuple(parts if key == "noise" else (float(v) if key ==
                                       "control_rate_hz" else int(v) for v in parts))  # fmt: skip
            except ValueError:
                raise click.BadParameter(
                    f"bad values in {item!r}", param_hint="'--sweep'"
                ) from None
    _prepare(out_dir, no_figures, json_path)
    res = _run("capture", scheduler, workers, lambda **kw: capture_region(
        n_seeds, mismatch=mismatch, seed=seed, threshold=threshold, tilts_deg=tilt_list,
        sweeps=sweep_map, chunk=chunk, **kw))  # fmt: skip
    echo_result(res.table())
    if not no_figures:
        from poise.sim.study_figures import capture_figure

        out_dir.mkdir(parents=True, exist_ok=True)
        wrote(capture_figure(res, out_dir / "capture.png"))
    emit_json(json_path, res.as_dict())
