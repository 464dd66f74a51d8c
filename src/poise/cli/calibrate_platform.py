"""``poise calibrate platform RUN``: an air-bearing platform's mass properties and balancing.

RUN is a CSV file (comma-separated, one header row, ``#`` comment lines allowed) with the
columns, all SI and in the body frame:

==========================  ====================================================  ==========
column                      what                                                  needed
==========================  ====================================================  ==========
``t``                       sample time, s (strictly increasing)                  yes
``gyr_x gyr_y gyr_z``       gyro rate, rad/s (calibrated: scale and axes)         yes
``acc_x acc_y acc_z``       specific force, m/s²                                  without q
``mag_x mag_y mag_z``       magnetic field, µT                                    no
``wheel_1 … wheel_n``       wheel speed relative to the body, rad/s: the          yes
                            encoder count difference over the period before
                            the sample
``tau_1 … tau_n``           wheel motor torque command, N·m                       no
``q_w q_x q_y q_z``         attitude body → Earth (ENU); without it the MEKF's    no
                            smoother runs on gyr/acc(/mag)
==========================  ====================================================  ==========

The gyro bias is the mean over the first ``--rest-s`` seconds (the platform at rest), taken
off before the fit. A ``.parquet`` file with the same columns is read when pyarrow is
installed. ``--simulate`` runs the built-in 60 s excitation on the CubeSat-class preset instead
(``--save FILE`` writes that run in the format above). Printed: the inertia tensor, the
principal moments and axes, the unbalance ``M r`` and the centre-of-mass offset with their
95 % intervals, and the moves of three trim masses sliding along x, y and z (``--trim-mass``)
that bring the centre of mass onto the bearing's centre. ``--json``: the same as JSON.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import click
import numpy as np

from poise.cli._common import (
    NON_NEGATIVE,
    POSITIVE,
    CliError,
    PoiseCommand,
    echo_result,
    emit_json,
    json_option,
    json_to_stdout,
    note,
    wrote,
)

__all__ = ["platform_cmd", "read_platform_csv", "write_platform_csv"]


def write_platform_csv(path: Path, run: Any) -> None:
    """Write a simulated :class:`~poise.calibrate.mass_properties.ExcitationRun` as RUN CSV."""
    nw = run.wheel_speed.shape[1]
    cols = ["t", "gyr_x", "gyr_y", "gyr_z", "acc_x", "acc_y", "acc_z", "mag_x", "mag_y", "mag_z"]
    cols += [f"wheel_{i + 1}" for i in range(nw)] + [f"tau_{i + 1}" for i in range(nw)]
    data = np.column_stack(
        [run.t, run.imu.gyr, run.imu.acc, run.imu.mag, run.wheel_speed, run.wheel_torque_command]
    )
    from poise.io._atomic import atomic_write_text

    lines = [
        "# poise calibrate platform run: SI units, body frame (docs: poise.cli.calibrate_platform)"
    ]
    lines.append(",".join(cols))
    lines += [",".join(f"{v:.10g}" for v in row) for row in data]
    atomic_write_text(path, "\n".join(lines) + "\n")


def read_platform_csv(path: Path) -> dict[str, np.ndarray]:
    """Read RUN into arrays: ``t``, ``gyr``, ``acc``, ``mag``, ``wheel``, ``tau``, ``q``."""
    if path.suffix.lower() == ".parquet":
        try:
            import pyarrow.parquet as pq
        except ImportError as exc:
            raise CliError("reading Parquet needs pyarrow (pip install pyarrow)") from exc
        table = pq.read_table(path)
        cols = {n: np.asarray(table.column(n), dtype=float) for n in table.column_names}
    else:
        lines = [ln for ln in path.read_text().splitlines() if ln.strip() and ln[0] != "#"]
        if len(lines) < 3:
            raise CliError(f"{path}: expected a header row and at least two data rows")
        names = [c.strip() for c in lines[0].split(",")]
        try:
            arr = np.loadtxt(lines[1:], delimiter=",", dtype=float, ndmin=2)
        except ValueError as exc:
            raise CliError(f"{path}: {exc}") from exc
        if arr.shape[1] != len(names):
            raise CliError(f"{path}: {arr.shape[1]} values per row for {len(names)} columns")
        cols = {n: arr[:, i] for i, n in enumerate(names)}

    def triad(prefix: str, need: bool) -> np.ndarray | None:
        names = [f"{prefix}_{a}" for a in "xyz"]
        if all(n in cols for n in names):
            return np.column_stack([cols[n] for n in names])
        if need:
            raise CliError(f"{path}: columns {', '.join(names)} are missing")
        return None

    if "t" not in cols:
        raise CliError(f"{path}: column t (s) is missing")
    nw = 0
    while f"wheel_{nw + 1}" in cols:
        nw += 1
    if nw == 0:
        raise CliError(f"{path}: no wheel speed columns wheel_1, wheel_2, …")
    out: dict[str, Any] = {
        "t": cols["t"],
        "gyr": triad("gyr", True),
        "acc": triad("acc", False),
        "mag": triad("mag", False),
        "wheel": np.column_stack([cols[f"wheel_{i + 1}"] for i in range(nw)]),
        "tau": None,
        "q": None,
    }
    if all(f"tau_{i + 1}" in cols for i in range(nw)):
        out["tau"] = np.column_stack([cols[f"tau_{i + 1}"] for i in range(nw)])
    if all(f"q_{c}" in cols for c in "wxyz"):
        out["q"] = np.column_stack([cols[f"q_{c}"] for c in "wxyz"])
    elif out["acc"] is None:
        raise CliError(f"{path}: give the attitude q_w…q_z or the accelerometer acc_x…acc_z")
    return out


def _print(est: Any, bal: Any, level: float) -> None:
    k = est.quantile(level)
    j, js = est.inertia, est.inertia_std
    echo_result(f"Mass properties ({est.method} method, {est.n_windows} windows, "
                f"condition {est.condition:.3g}, ±: {level:.0%} interval)")  # fmt: skip
    echo_result("Inertia tensor about the bearing's centre (kg·m², body frame):")
    for i in range(3):
        echo_result("  " + "  ".join(f"{j[i, c]:+.6f} ±{k * js[i, c]:.6f}" for c in range(3)))
    lam, lam_s, ax = est.principal_moments, est.principal_moments_std, est.principal_axes
    echo_result("Principal moments (kg·m²) and axes (body frame):")
    for i in range(3):
        echo_result(
            f"  {lam[i]:.6f} ±{k * lam_s[i]:.6f}   axis {np.array2string(ax[:, i], precision=4)}"
        )
    mr, mrs = est.unbalance, est.std[6:9]
    r_um, rs_um = est.com_offset * 1e6, est.com_offset_std * 1e6
    echo_result(f"Unbalance M r (kg·m), mass {est.mass:g} kg; centre-of-mass offset r (µm):")
    for i, a in enumerate("xyz"):
        echo_result(
            f"  {a}: {mr[i]:+.4e} ±{k * mrs[i]:.1e}    "
            f"r_{a} = {r_um[i]:+9.3f} ±{k * rs_um[i]:.3f} µm"
        )
    echo_result(f"Air-film drag c_b: {est.drag:.3e} ±{k * est.std[9]:.1e} N·m·s/rad")
    echo_result("Balancing: move the trim masses along their screws by")
    for s, m in zip(bal.sliding, bal.moves, strict=True):
        echo_result(f"  {s.mass:g} kg on {np.array2string(s.axis, precision=3)}: {m * 1e3:+.4f} mm")
    echo_result(
        f"  offset left: {np.linalg.norm(bal.predicted_offset) * 1e6:.3f} µm predicted, "
        f"≤ {bal.offset_bound * 1e6:.3f} µm with {bal.level:.0%} probability"
    )


@click.command("platform", cls=PoiseCommand)
@click.argument(
    "run_path", metavar="RUN", required=False, type=click.Path(exists=True, path_type=Path)
)
@click.option("--simulate", is_flag=True, help="Run the built-in excitation on the preset.")
@click.option("--seed", type=int, default=0, show_default=True, help="Seed of --simulate.")
@click.option(
    "--duration", type=POSITIVE, default=60.0, show_default=True,
    help="Length of the --simulate run, s.",
)  # fmt: skip
@click.option(
    "--save", type=click.Path(dir_okay=False, path_type=Path), default=None,
    help="Write the --simulate run as a RUN CSV.",
)  # fmt: skip
@click.option("--mass", type=POSITIVE, default=None, help="Floating mass, kg (weighed).")
@click.option(
    "--wheels", type=click.Choice(["orthogonal", "pyramid", "3+1"]), default="orthogonal",
    show_default=True, help="Wheel geometry (the preset's axes).",
)  # fmt: skip
@click.option(
    "--wheel-inertia", type=POSITIVE, default=None,
    help="Axial inertia of each wheel, kg·m² [default: the preset's 2e-5].",
)  # fmt: skip
@click.option(
    "--rest-s", type=NON_NEGATIVE, default=2.0, show_default=True,
    help="Rest at the start for the gyro bias, s (0: none).",
)  # fmt: skip
@click.option(
    "--method", type=click.Choice(["auto", "momentum", "differential"]), default="auto",
    show_default=True,
)  # fmt: skip
@click.option("--window-s", type=POSITIVE, default=4.0, show_default=True, help="Window, s.")
@click.option(
    "--trim-mass", type=POSITIVE, default=0.1, show_default=True,
    help="Mass of each of the three trims sliding on x, y, z, kg.",
)  # fmt: skip
@json_option("the estimate and the balancing moves (SI units)")
def platform_cmd(
    run_path: Path | None,
    simulate: bool,
    seed: int,
    duration: float,
    save: Path | None,
    mass: float | None,
    wheels: str,
    wheel_inertia: float | None,
    rest_s: float,
    method: str,
    window_s: float,
    trim_mass: float,
    json_path: Path | None,
) -> None:
    """Inertia tensor, centre-of-mass offset and balancing moves from a platform RUN."""
    from poise.calibrate.mass_properties import (
        SlidingMass,
        balance_masses,
        estimate_attitude,
        identify_from_run,
        identify_mass_properties,
        simulate_excitation,
    )
    from poise.plants.platform_presets import cubesat_platform_params
    from poise.plants.wheel_array import WheelArray

    if simulate == (run_path is not None):
        raise click.UsageError("give RUN or --simulate (one of them)")
    if save is not None and not simulate:
        raise click.UsageError("--save writes a --simulate run")
    truth: dict[str, Any] | None = None
    if simulate:
        params = cubesat_platform_params(wheels)
        if mass is not None:
            note("--mass is ignored with --simulate (the preset's mass is used)")
        run = simulate_excitation(params, seed=seed, duration=duration)
        note(f"simulated {duration:g} s on the preset (max tilt {np.degrees(run.max_tilt):.1f}°)")
        if save is not None:
            write_platform_csv(save, run)
            wrote(save)
        est = identify_from_run(run, method=method, window_s=window_s)
        truth = {
            "inertia_kg_m2": params.inertia.tolist(),
            "com_offset_m": params.com_offset.tolist(),
        }
    else:
        assert run_path is not None
        if mass is None:
            raise click.UsageError("--mass KG is needed with a RUN file")
        data = read_platform_csv(run_path)
        spec_arr = cubesat_platform_params(wheels).wheels
        if wheel_inertia is not None:
            import dataclasses

            spec = dataclasses.replace(spec_arr.specs[0], inertia=wheel_inertia)
            spec_arr = WheelArray(spec_arr.axes, spec)
        if data["wheel"].shape[1] != spec_arr.n:
            raise CliError(
                f"{run_path}: {data['wheel'].shape[1]} wheel columns for the {wheels} array of "
                f"{spec_arr.n} wheels"
            )
        t, gyr = data["t"], data["gyr"]
        if rest_s > 0:
            n_rest = int(np.sum(t - t[0] < rest_s))
            gyr = gyr - gyr[: max(n_rest, 1)].mean(axis=0)
        q = data["q"]
        if q is None and method != "differential":
            rate = 1.0 / float(np.median(np.diff(t)))
            q = estimate_attitude(gyr, data["acc"], data["mag"], rate)
        gb = None if q is not None else -data["acc"]
        est = identify_mass_properties(
            t, gyr, data["wheel"], data["tau"], q, spec_arr, mass=mass,
            gravity_body=gb, method=method, window_s=window_s,
        )  # fmt: skip
    trims = [SlidingMass(trim_mass, np.eye(3)[i]) for i in range(3)]
    bal = balance_masses(est, trims)
    if not json_to_stdout(json_path):
        _print(est, bal, 0.95)
    out: dict[str, Any] = {"estimate": est.to_dict(), "balance": bal.to_dict()}
    if truth is not None:
        out["truth"] = truth
    emit_json(json_path, out)
