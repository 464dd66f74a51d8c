"""``poise noise INPUT``: the noise of one sensor at rest (variance, histogram, Allan deviation).

INPUT is anything :func:`poise.io.read_imu` reads (``docs/formats.md``: a CSV IMU log, a BROAD
trial, a ROS bag, a Parquet table, a ``poise record`` run file, or any delimited file through
``--columns``). The tables go to stdout,
the two PNG figures into ``--out DIR`` (unless ``--no-figures``), the numbers as JSON with
``--json FILE``.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import click

from poise.cli._calib_common import IN, NOFIG, R2D, check_outputs, read_log, static, static_options
from poise.cli._common import (
    Number,
    PoiseCommand,
    check_paths,
    echo_result,
    emit_json,
    json_option,
    wrote,
)

__all__ = ["noise"]


@click.command("noise", cls=PoiseCommand)
@IN
@click.option(
    "--sensor",
    type=click.Choice(["gyr", "acc", "mag", "gyr2", "acc2", "mag2"]),
    default="gyr",
    show_default=True,
)
@click.option("--all-samples", is_flag=True, help="Use every sample (the log is one long rest).")
@click.option(
    "--bins", type=Number(integer=True, ge=1), default=50, show_default=True,
    help="Histogram bins.",
)  # fmt: skip
@static_options
@click.option(
    "--out",
    "out_dir",
    type=click.Path(file_okay=False, path_type=Path),
    default=Path("."),
    show_default=True,
    help="Directory for the PNG figures (created).",
)
@NOFIG
@json_option("the statistics (per axis, SI units) and the Allan coefficients")
def noise(
    input_path: Path,
    sensor: str,
    all_samples: bool,
    bins: int,
    window_s: float,
    gyr_std: float,
    acc_std: float,
    min_static_s: float,
    out_dir: Path,
    no_figures: bool,
    json_path: Path | None,
) -> None:
    """Noise of one sensor at rest: variance, histogram + Gaussian fit, Allan deviation."""
    from poise.calibrate.allan import allan_coefficients, allan_deviation
    from poise.calibrate.noise import noise_statistics

    figs = (
        [] if no_figures else [out_dir / f"noise-{sensor}-{k}.png" for k in ("histogram", "allan")]
    )
    check_outputs(input_path, None, figs, None if no_figures else out_dir)
    check_paths({"--json": json_path}, {"INPUT": input_path})
    log = read_log(input_path)
    x = log.get(sensor)
    kind = sensor.rstrip("2")
    unit, scale = {"gyr": ("°/s", R2D), "acc": ("m/s²", 1.0), "mag": ("µT", 1.0)}[kind]
    if all_samples:
        seg = x
        t = log.t
        longest = x
    else:
        st = static(log, window_s, gyr_std, acc_std, min_static_s)
        seg, t = x[st.mask], log.t[st.mask]
        s0, e0 = max(st.segments, key=lambda se: se[1] - se[0])
        longest = x[s0:e0]
    ns = noise_statistics(seg, bins=bins)
    echo_result(f"Noise of {sensor} at rest ({ns.n} samples at {log.rate_hz:.4g} Hz):")
    echo_result(ns.format_table(unit, scale))
    ad = allan_deviation(longest, log.rate_hz)
    coefs = [allan_coefficients(ad, i) for i in range(3)]
    rw = "angle random walk" if kind == "gyr" else "random walk"
    echo_result(f"Allan deviation over {len(longest) / log.rate_hz:.4g} s (longest rest):")
    echo_result(
        f"{'axis':<6}{'N (' + unit + '/√Hz)':>18}{'B (' + unit + ')':>14}"
        f"{'K (' + unit + '·√Hz)':>18}   N = {rw}, B = bias instability, "
        "K = rate random walk"
    )
    for i, c in enumerate(coefs):
        echo_result(
            f"{'xyz'[i]:<6}{c.random_walk * scale:>18.4g}"
            f"{c.bias_instability * scale:>14.4g}{c.rate_random_walk * scale:>18.4g}"
        )
    if not no_figures:
        from poise.calibrate.figures import allan_figure, noise_figure

        wrote(noise_figure(t, seg, ns, figs[0], unit=unit, scale=scale))
        wrote(allan_figure(ad, coefs, figs[1], unit=unit, scale=scale))
    si = {"gyr": "rad/s", "acc": "m/s^2", "mag": "uT"}[kind]
    axes = {
        a: {k: getattr(ax, k) for k in ("mean", "variance", "std", "gauss_mu", "gauss_sigma",
                                         "ks_statistic", "ks_pvalue")}
        for a, ax in zip("xyz", ns.axes, strict=True)
    }  # fmt: skip
    emit_json(json_path, {
        "input": str(input_path), "sensor": sensor, "unit": si, "samples": ns.n,
        "rate_hz": log.rate_hz, "all_samples": all_samples, "axes": axes,
        "allan": {
            "longest_rest_s": len(longest) / log.rate_hz,
            "coefficients": {a: dataclasses.asdict(c) for a, c in zip("xyz", coefs, strict=True)},
        },
    })  # fmt: skip
