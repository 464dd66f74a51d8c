"""``poise design lqr|pid``: design a balancing controller for a plant preset (thesis ch. 4).

Prints the gains, closed-loop poles, controllability/observability ranks, step (recovery)
metrics on the nonlinear plant, and the capture region as a fraction of the physical limit.
``--json`` prints the same as JSON (with the linearised A, B and the Q, R used);
``--header FILE`` writes the gains as a C header for the firmware.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import click
import numpy as np

from poise.errors import PoiseError
from poise.plants.presets import PRESET_NAMES

__all__ = ["design"]


def _floats(text: str | None, name: str) -> list[float] | None:
    if text is None:
        return None
    try:
        return [float(v) for v in text.replace(";", ",").split(",") if v.strip()]
    except ValueError as exc:
        raise click.BadParameter(
            f"expected comma-separated numbers; got {text!r}", param_hint=name
        ) from exc


def _fmt(x: Any) -> str:
    if isinstance(x, complex | np.complexfloating):
        z = complex(x)
        return f"{z.real:.6g}" if abs(z.imag) < 1e-12 else f"{z.real:.6g}{z.imag:+.6g}j"
    return f"{float(x):.6g}"


def _vec(xs: Any) -> str:
    return "[" + ", ".join(_fmt(v) for v in np.ravel(xs)) + "]"


def _echo_common(rep: dict[str, Any]) -> None:
    p = rep["plant"]
    click.echo(f"plant: {p['preset']} — {p['description']}")
    click.echo(
        f"  state {', '.join(p['state'])}; input {p['input']} (limit ±{_fmt(p['input_limit'])})"
    )
    click.echo(f"  open-loop poles {_vec(rep['open_loop_poles'])} ({rep['open_loop_stability']})")
    rk = rep["ranks"]
    click.echo(
        f"  ranks: controllability {rk['controllability_rank']}/{rk['n_states']}, "
        f"observability from θ {rk['observability_rank']}/{rk['n_states']}"
    )


def _echo_results(rep: dict[str, Any]) -> None:
    click.echo(
        f"closed-loop poles (z, dt = {_fmt(rep['dt'])} s): {_vec(rep['closed_loop_poles_z'])}"
    )
    click.echo(
        f"  as s-plane rates: {_vec(rep['closed_loop_poles_s'])}  ({rep['closed_loop_stability']})"
    )
    m = rep["step_metrics"]
    click.echo(
        f"recovery from {_fmt(rep['recovery_from_tilt_deg'])}° (nonlinear plant, limits on):"
    )
    click.echo(
        f"  rise {_fmt(m['rise_time'])} s, settling 2 % {_fmt(m['settling_time_2pct'])} s / "
        f"5 % {_fmt(m['settling_time_5pct'])} s, overshoot {_fmt(m['overshoot'])} %, "
        f"residual {_fmt(m['steady_state_error'])}"
    )
    click.echo(
        f"  control: peak {_fmt(m['u_peak'])}, RMS {_fmt(m['u_rms'])}, ∫u²dt {_fmt(m['u_energy'])}"
    )
    if "capture" in rep:
        c, lim = rep["capture"], rep["physical_limit"]
        pct = 100 * c["fraction_of_physical_limit"]
        click.echo(
            f"capture region: {_fmt(c['angle_deg'])}° = {pct:.1f} % "
            f"of the physical limit {_fmt(lim['angle_deg'])}° "
            f"(static torque bound {_fmt(lim['static_bound_deg'])}°)"
        )


def _run(build: Any) -> dict[str, Any]:
    """Run a design, turning poise's input errors into a clean CLI error (exit status 1)."""
    try:
        return build()  # type: ignore[no-any-return]
    except PoiseError as exc:
        raise click.ClickException(str(exc)) from exc


def _header_comment(rep: dict[str, Any], kind: str) -> str:
    p = rep["plant"]
    return (
        f"{kind} gains for plant preset '{p['preset']}': {p['description']}\n"
        f"state: {', '.join(p['state'])}; input: {p['input']}, limit +/-{_fmt(p['input_limit'])}\n"
        f"sample time: {_fmt(rep['dt'])} s; control law: {rep['law']}"
    )


_PLANT = click.option(
    "--plant",
    type=click.Choice(PRESET_NAMES, case_sensitive=False),
    default="cubli",
    show_default=True,
    help="Plant preset.",
)
_DT = click.option(
    "--dt", type=float, default=None, help="Controller period in s [default: the preset's]."
)
_JSON = click.option("--json", "as_json", is_flag=True, help="Print the report as JSON.")
_HEADER = click.option(
    "--header", type=click.Path(dir_okay=False, path_type=Path), default=None,
    help="Write the gains to this C header file.",
)  # fmt: skip
_CAPTURE = click.option(
    "--capture/--no-capture", default=True, show_default=True,
    help="Compute the capture region and the physical limit.",
)  # fmt: skip
_TILT = click.option(
    "--tilt-deg", type=float, default=2.0, show_default=True,
    help="Initial tilt (degrees) of the recovery run that gives the step metrics.",
)  # fmt: skip
_TEND = click.option(
    "--t-end", type=float, default=3.0, show_default=True, help="Simulated time per run in s."
)


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
def design() -> None:
    """Design LQR and PID controllers for the reaction-wheel pendulum (thesis ch. 4)."""


@design.command("lqr")
@_PLANT
@click.option(
    "--q", "q_text", default=None, help="Diagonal of Q, comma-separated [default: Bryson's rule]."
)
@click.option(
    "--r", "r_value", type=float, default=None, help="R (1/input unit²) [default: Bryson's rule]."
)
@_DT
@click.option("--continuous", is_flag=True, help="Continuous LQR design, run sampled.")
@_TILT
@_TEND
@_CAPTURE
@_JSON
@_HEADER
def lqr_cmd(
    plant: str, q_text: str | None, r_value: float | None, dt: float | None, continuous: bool,
    tilt_deg: float, t_end: float, capture: bool, as_json: bool, header: Path | None,
) -> None:  # fmt: skip
    """LQR (Bryson's rule by default; u = -K x) for a plant preset."""
    from poise.control.design import lqr_design_report
    from poise.control.export import to_json, write_c_header

    q = _floats(q_text, "--q")
    rep = _run(
        lambda: lqr_design_report(plant, q_diag=q, r=r_value, dt=dt, continuous=continuous,
                                  tilt_deg=tilt_deg, t_end=t_end, capture=capture)
    )  # fmt: skip
    if header is not None:
        write_c_header(
            header, {"POISE_LQR_K": rep["K"]}, guard="POISE_LQR_GAINS_H",
            comment=_header_comment(rep, "LQR"),
            scalars={"POISE_LQR_DT_S": rep["dt"], "POISE_LQR_U_MAX": rep["plant"]["input_limit"]},
            int_defines={"POISE_LQR_N_STATES": rep["K"].shape[1]},
        )  # fmt: skip
    if as_json:
        click.echo(to_json(rep), nl=False)
        return
    _echo_common(rep)
    click.echo(f"{rep['controller']}: Q = diag{_vec(np.diag(rep['Q']))}, R = {_vec(rep['R'])}")
    click.echo(f"K = {_vec(rep['K'])}")
    _echo_results(rep)
    if header is not None:
        click.echo(f"wrote {header}")


@design.command("pid")
@_PLANT
@click.option(
    "--kp", type=float, default=None, help="Proportional gain [default: PD pole placement]."
)
@click.option("--ki", type=float, default=0.0, show_default=True, help="Integral gain (1/s).")
@click.option(
    "--kd", type=float, default=None, help="Derivative gain (s) [default: PD pole placement]."
)
@click.option(
    "--tf",
    "tf_",
    type=float,
    default=0.0,
    show_default=True,
    help="Derivative filter time constant in s.",
)
@click.option(
    "--pole",
    type=float,
    default=None,
    help="Double pole (1/s) of the default PD [default: sqrt(a)].",
)
@_DT
@_TILT
@_TEND
@_CAPTURE
@_JSON
@_HEADER
def pid_cmd(
    plant: str, kp: float | None, ki: float, kd: float | None, tf_: float, pole: float | None,
    dt: float | None, tilt_deg: float, t_end: float, capture: bool, as_json: bool,
    header: Path | None,
) -> None:  # fmt: skip
    """PID on the tilt for a plant preset (gains are negative for a current/voltage input)."""
    from poise.control.design import pid_design_report
    from poise.control.export import to_json, write_c_header

    rep = _run(
        lambda: pid_design_report(plant, kp=kp, ki=ki, kd=kd, derivative_filter=tf_, dt=dt,
                                  pole=pole, tilt_deg=tilt_deg, t_end=t_end, capture=capture)
    )  # fmt: skip
    g = rep["gains"]
    if header is not None:
        write_c_header(
            header, {"POISE_PID_GAINS": [g["kp"], g["ki"], g["kd"]]}, guard="POISE_PID_GAINS_H",
            comment=_header_comment(rep, "PID") + "\nPOISE_PID_GAINS = {Kp, Ki, Kd}",
            scalars={"POISE_PID_DT_S": rep["dt"], "POISE_PID_TF_S": g["derivative_filter"],
                     "POISE_PID_U_MAX": rep["plant"]["input_limit"]},
        )  # fmt: skip
    if as_json:
        click.echo(to_json(rep), nl=False)
        return
    _echo_common(rep)
    click.echo(
        f"{rep['controller']}: Kp = {_fmt(g['kp'])}, Ki = {_fmt(g['ki'])}, Kd = {_fmt(g['kd'])}, "
        f"Tf = {_fmt(g['derivative_filter'])} s"
    )
    _echo_results(rep)
    if rep["closed_loop_stability"] != "asymptotic":
        click.echo(
            "note: a PID on the tilt alone leaves the wheel-speed mode without feedback (and an "
            "integral on θ cancels the plant's zero at s = 0), so the loop is not asymptotically "
            "stable; `poise design lqr` feeds the wheel speed back."
        )
    if header is not None:
        click.echo(f"wrote {header}")
