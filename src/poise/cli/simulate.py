"""``poise simulate platform``: the air-bearing platform's twin, one eigen-axis slew (or hold).

Runs :class:`poise.sim.platform_twin.PlatformTwin` (compiled) and prints the slew's settling
time, overshoot and peak wheel speed, the time against the time-optimal bound, and the
steady-state pointing error (true attitude against the reference) beside the estimator's own
error; ``--actuator thrusters`` slews with the thesis's thruster slew instead (wheels off: fuel
against ``γ · 2 I ω_max``, time against ``α/ω_max``); ``--unload`` manages the wheels'
momentum during the run (magnetorquers or thrusters: wheel momentum at the end against the
capacity, momentum unloaded, fuel); ``--slew 0deg`` holds the attitude. Writes the figures
(attitude error, wheel speeds, torques, momentum; fuel and thruster torque with thrusters) as
PNGs into ``--out`` unless ``--no-figures``; ``--json`` writes the numbers.
"""

from __future__ import annotations

import math
from pathlib import Path

import click

from poise.cli._common import (
    Number,
    PoiseGroup,
    check_paths,
    check_writable,
    emit_json,
    json_option,
    json_to_stdout,
    note,
    wrote,
)
from poise.cli._platform_cli import (
    AngleParam,
    AxisParam,
    actuator_config,
    build_twin,
    echo_run,
    platform_options,
    run_report,
)

__all__ = ["simulate"]


@click.group("simulate", cls=PoiseGroup)
def simulate() -> None:
    """Simulate a plant's closed loop (the air-bearing platform's twin)."""


@simulate.command("platform")
@click.option(
    "--slew",
    "angle",
    type=AngleParam(),
    default="90deg",
    show_default=True,
    help="Slew angle with its unit: 90deg, 90°, 1.57rad; 0deg holds the attitude.",
)
@click.option(
    "--axis",
    type=AxisParam(),
    default="0,0,1",
    show_default=True,
    help="Eigen-axis in the body frame, x,y,z.",
)
@click.option("--controller", type=click.Choice(["pd", "lqr"]), default="pd", show_default=True)
@click.option(
    "--actuator",
    type=click.Choice(["wheels", "thrusters"]),
    default="wheels",
    show_default=True,
    help="What slews: the wheels (--controller), or the cold-gas thrusters (the thesis's "
    "bang-coast-bang thruster slew with PWM, wheels off).",
)
@click.option(
    "--thruster-rate",
    "thruster_rate_deg_s",
    type=Number(gt=0, le=90),
    default=5.0,
    show_default=True,
    help="The thruster slew's coast rate omega_max in °/s.",
)
@click.option(
    "--unload",
    type=click.Choice(["none", "magnetorquers", "thrusters"]),
    default="none",
    show_default=True,
    help="Wheel-momentum management during the run (with --actuator wheels).",
)
@click.option(
    "--estimator",
    type=click.Choice(["mekf", "truth"]),
    default="mekf",
    show_default=True,
    help="Attitude for the controller: the MEKF's, or the truth.",
)
@click.option(
    "--duration",
    type=Number(gt=0, le=3600),
    default=60.0,
    show_default=True,
    help="Simulated time in s.",
)
@click.option(
    "--seed", type=click.IntRange(min=0), default=0, show_default=True, help="Sensor-noise seed."
)
@click.option(
    "--slew-start",
    type=Number(ge=0),
    default=5.0,
    show_default=True,
    help="Time of the slew's start in s (the MEKF settles at rest first).",
)
@platform_options
@click.option(
    "-o",
    "--out",
    "out_dir",
    type=click.Path(file_okay=False, path_type=Path),
    default=Path("platform-out"),
    show_default=True,
    help="Directory for the figures.",
)
@click.option("--no-figures", is_flag=True, help="No PNG figures.")
@json_option("the run's settings and figures")
def platform_cmd(
    angle: float, axis: tuple[float, float, float], controller: str, actuator: str,
    thruster_rate_deg_s: float, unload: str, estimator: str, duration: float, seed: int,
    slew_start: float, wheels: str,
    com_offset_um: tuple[float, float, float] | None, bandwidth: float, damping: float,
    out_dir: Path, no_figures: bool, json_path: Path | None,
) -> None:  # fmt: skip
    """One eigen-axis slew (or hold) of the CubeSat-class air-bearing platform's twin.

    The plant, the consumer-MEMS IMU at its lever arm, wheel encoders, the MEKF (or the
    truth) and the PD or LQR controller in a compiled loop at 100 Hz; or the thruster slew
    (--actuator thrusters); optionally momentum management (--unload).
    """
    if json_path is not None and not json_to_stdout(json_path):
        check_writable(json_path, create=True)
        if not no_figures:
            check_paths({"--json": json_path}, {"--out": out_dir})
    if not no_figures:
        check_writable(out_dir, directory=True, create=True)
    if duration <= slew_start:
        raise click.BadParameter(f"must be longer than --slew-start ({slew_start:g} s); got "
                                 f"{duration:g}", param_hint="'--duration'")  # fmt: skip
    if actuator == "thrusters" and unload != "none":
        raise click.BadParameter("needs --actuator wheels (the thruster slew has the wheels "
                                 "off)", param_hint="'--unload'")  # fmt: skip
    if actuator == "thrusters" and abs(angle) > math.pi:
        raise click.BadParameter("a thruster slew turns at most 180deg (the short way)",
                                 param_hint="'--slew'")  # fmt: skip
    act = actuator_config(actuator, unload, math.radians(thruster_rate_deg_s))
    twin = build_twin(wheels, com_offset_um, bandwidth, damping, controller=controller,
                      estimator=estimator, slew_start=slew_start, **act)  # fmt: skip
    what = "hold" if angle == 0 else f"{math.degrees(angle):g}° slew"
    note(f"simulate platform: {what}, {duration:g} s at "
         f"{twin.config.imu.rate_hz:g} Hz (compiling the loop on the first run)")  # fmt: skip
    run = twin.run(angle, axis, duration, seed)
    rep = run_report(run, twin)
    echo_run(rep)
    emit_json(json_path, rep)
    if not no_figures:
        from poise.report.platform_figures import save_platform_figures

        for p in save_platform_figures(run, out_dir):
            wrote(p)
