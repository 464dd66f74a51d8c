"""Parts of ``poise fuse`` (:mod:`poise.cli.fuse`): its help, input checks, output columns."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import click
import numpy as np
from numpy.typing import NDArray

from poise.cli._common import CliError, PoiseCommand
from poise.cli._fusion_common import filter_names, filter_params_text

__all__ = ["FuseCommand", "check_input", "covariance_columns", "params_dict", "rpy_deg"]

Array = NDArray[np.float64]


def check_input(path: Path, suffixes: tuple[str, ...]) -> None:
    """A clear error for an INPUT that is missing or a directory (``suffixes``: BROAD files).

    A directory is accepted when it is a ROS 2 bag (it holds ``metadata.yaml``).
    """
    if path.is_dir():
        if (path / "metadata.yaml").is_file():
            return
        hint = ""
        if any(p.suffix.lower() in suffixes for p in path.iterdir() if p.is_file()):
            hint = f"; to score filters on every BROAD trial in it: poise bench broad {path}"
        raise CliError(
            f"INPUT {path} is a directory; poise fuse reads one recording: a CSV IMU log "
            f"(.csv, docs/imu-csv.md), a BROAD trial ({', '.join(suffixes)}), a ROS bag (.bag, "
            ".mcap, .db3, or a ROS 2 bag directory with metadata.yaml), a .parquet table, or "
            f"any delimited file with --columns{hint}"
        )
    if not path.exists():
        raise CliError(f"input not found: {path}")
    if not path.is_file():
        raise CliError(f"INPUT {path} is not a regular file")


def covariance_columns(extra: dict[str, Array], frame: Any) -> dict[str, Array]:
    """The ``--covariance`` output columns from a run's ``extra`` arrays.

    ``cov_xx … cov_zz`` (rad²): the attitude error covariance about the output frame's axes
    (:func:`poise.fusion.uncertainty.attitude_covariance`); ``mag_offset_x/y/z`` (the
    magnetometer's units) when the run estimated a hard-iron offset. Empty when the filter
    reports no covariance.

    Parameters
    ----------
    extra : dict of str to ndarray
        The ``extra`` arrays of a run (:func:`run_filter`).
    frame : Frame
        Output frame of the run.

    Returns
    -------
    dict of str to ndarray, shape (N,)
    """
    from poise.fusion.base import FilterResult
    from poise.fusion.uncertainty import attitude_covariance

    ext = extra
    if "p_diag" not in ext or "p_att_offdiag" not in ext:
        return {}
    n = len(ext["p_diag"])
    c = attitude_covariance(FilterResult(np.zeros((n, 4)), frame=frame, extra=ext))
    cols = {}
    for i, a in enumerate("xyz"):
        for j in range(i, 3):
            cols[f"cov_{a}{'xyz'[j]}"] = c[:, i, j]
    if "mag_offset" in ext:
        for i, a in enumerate("xyz"):
            cols[f"mag_offset_{a}"] = ext["mag_offset"][:, i]
    return cols


def _hint(args: list[str]) -> str | None:
    """The ``--filter`` value in raw arguments (for ``--help``), if any."""
    for i, a in enumerate(args):
        if a == "--filter" and i + 1 < len(args):
            return args[i + 1]
        if a.startswith("--filter="):
            return a.split("=", 1)[1]
    return None


class FuseCommand(PoiseCommand):
    """``--help`` lists the filters, and the parameters of the one named by ``--filter``."""

    def parse_args(self, ctx: click.Context, args: list[str]) -> list[str]:
        ctx.meta["poise_filter_hint"] = _hint(args)
        return super().parse_args(ctx, args)

    def format_epilog(self, ctx: click.Context, formatter: click.HelpFormatter) -> None:
        super().format_epilog(ctx, formatter)
        with formatter.section("Filters"):
            formatter.write_text(", ".join(filter_names()))
        name = ctx.meta.get("poise_filter_hint")
        if name:
            try:  # whole descriptions, wrapped to the help's width
                text = filter_params_text(name, width=formatter.width - formatter.current_indent)
            except click.BadParameter as exc:
                text = f"  {exc.message}"
            with formatter.section(f"Parameters of {name} (--param KEY=VALUE)"):
                formatter.write(text + "\n")
        else:
            formatter.write_paragraph()
            formatter.write_text("poise fuse --filter NAME --help lists NAME's parameters.")


def params_dict(p: Any) -> dict[str, Any]:
    """A filter's parameters as a plain dict (enums by value)."""
    import dataclasses
    import enum

    if not dataclasses.is_dataclass(p):
        return {}
    return {
        f.name: (v.value if isinstance(v, enum.Enum) else v)
        for f in dataclasses.fields(p)
        for v in [getattr(p, f.name)]
    }


def rpy_deg(quat: Array) -> Array:
    """Roll, pitch, yaw in degrees as in the orientation CSV (NaN rows stay NaN)."""
    from poise.io.orientation_csv import _euler_rpy_deg

    return _euler_rpy_deg(quat)
