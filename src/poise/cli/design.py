"""``poise design lqr|pid``: design a balancing controller for a plant preset (thesis ch. 4).

Prints the gains, closed-loop poles, controllability/observability ranks, step (recovery)
metrics on the nonlinear plant, and the capture region as a fraction of the physical limit.
``--json FILE`` writes the same as JSON (with the linearised A, B and the Q, R used;
``--json`` alone prints it instead of the text); ``--header FILE`` writes the gains as a C
header for the firmware; ``--plot FILE.png`` draws the recovery (tilt and input) and the
closed-loop poles.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import click
import numpy as np

from poise.cli._common import (
    FINITE,
    NON_NEGATIVE,
    POSITIVE,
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
from poise.cli._platform_cli import platform_options as _platform_options  # noqa: E402

__all__ = ["design"]


class _PresetChoice(click.Choice):
    """The plant presets, read when first needed (poise.plants loads SciPy: not for --help)."""

    def __init__(self) -> None:
        super().__init__((), case_sensitive=False)

    @property  # type: ignore[override]
    def choices(self) -> tuple[str, ...]:
        """The preset names (:data:`poise.plants.presets.PRESET_NAMES`)."""
        from poise.plants.presets import PRESET_NAMES

        return tuple(PRESET_NAMES)

    @choices.setter
    def choices(self, value: Any) -> None:  # set by click.Choice.__init__; the names are fixed
        pass


def _floats(text: str | None, name: str) -> list[float] | None:
    if text is None:
        return None
    try:
        vals = [float(v) for v in text.replace(";", ",").split(",") if v.strip()]
    except ValueError as exc:
        raise click.BadParameter(
            f"expected comma-separated numbers; got {text!r}", param_hint=name
        ) from exc
    if not all(np.isfinite(vals)):
        raise click.BadParameter(f"expected finite numbers; got {text!r}", param_hint=name)
    return vals


def _fmt(x: Any) -> str:
    if isinstance(x, complex | np.complexfloating):
        z = complex(x)
        return f"{z.real:.6g}" if abs(z.imag) < 1e-12 else f"{z.real:.6g}{z.imag:+.6g}j"
    return f"{float(x):.6g}"


def _vec(xs: Any) -> str:
    return "[" + ", ".join(_fmt(v) for v in np.ravel(xs)) + "]"


def _echo_common(rep: dict[str, Any]) -> None:
    p = rep["plant"]
    echo_result(f"plant: {p['preset']} — {p['description']}")
    echo_result(
        f"  state {', '.join(p['state'])}; input {p['input']} (limit ±{_fmt(p['input_limit'])})"
    )
    echo_result(f"  open-loop poles {_vec(rep['open_loop_poles'])} ({rep['open_loop_stability']})")
    rk = rep["ranks"]
    echo_result(
        f"  ranks: controllability {rk['controllability_rank']}/{rk['n_states']}, "
        f"observability from θ {rk['observability_rank']}/{rk['n_states']}"
    )


def _echo_results(rep: dict[str, Any]) -> None:
    echo_result(
        f"closed-loop poles (z, dt = {_fmt(rep['dt'])} s): {_vec(rep['closed_loop_poles_z'])}"
    )
    echo_result(
        f"  as s-plane rates: {_vec(rep['closed_loop_poles_s'])}  ({rep['closed_loop_stability']})"
    )
    m = rep["step_metrics"]
    echo_result(
        f"recovery from {_fmt(rep['recovery_from_tilt_deg'])}° (nonlinear plant, limits on):"
    )
    echo_result(
        f"  rise {_fmt(m['rise_time'])} s, settling 2 % {_fmt(m['settling_time_2pct'])} s / "
        f"5 % {_fmt(m['settling_time_5pct'])} s, overshoot {_fmt(m['overshoot'])} %, "
        f"residual {_fmt(m['steady_state_error'])}"
    )
    echo_result(
        f"  control: peak {_fmt(m['u_peak'])}, RMS {_fmt(m['u_rms'])}, ∫u²dt {_fmt(m['u_energy'])}"
    )
    if "capture" in rep:
        c, lim = rep["capture"], rep["physical_limit"]
        pct = 100 * c["fraction_of_physical_limit"]
        echo_result(
            f"capture region: {_fmt(c['angle_deg'])}° = {pct:.1f} % "
            f"of the physical limit {_fmt(lim['angle_deg'])}° "
            f"(static torque bound {_fmt(lim['static_bound_deg'])}°)"
        )


def _outputs(header: Path | None, json_path: Path | None, plot: Path | None) -> None:
    """Before the design: the output files differ and can be written."""
    check_paths({"--header": header, "--json": json_path, "--plot": plot})
    for p in (header, json_path, plot):
        if p is not None and not json_to_stdout(p):
            check_writable(p)


def _write_header(path: Path, arrays: dict[str, Any], **kwargs: Any) -> None:
    """The C header of the gains, written atomically."""
    from poise.control.export import c_header
    from poise.io._atomic import atomic_write_text

    atomic_write_text(path, c_header(arrays, **kwargs))
    wrote(path)


def _plot(rep: dict[str, Any], policy: Any, path: Path, kind: str) -> None:
    """The recovery run of the report again (same plant, policy, tilt) and the poles, drawn."""
    import math

    from poise.plants.integrate import simulate
    from poise.plants.presets import get_preset
    from poise.report.figures import design_figure

    plant = get_preset(rep["plant"]["preset"]).plant()
    x0 = np.zeros(plant.n_states)
    x0[0] = math.radians(rep["recovery_from_tilt_deg"])
    traj = simulate(plant, x0, rep["t_end"], rep["dt"], policy(), substeps=4)
    p = rep["plant"]
    wrote(
        design_figure(
            traj.t, traj.x[:, 0], traj.u, rep["closed_loop_poles_z"], path,
            u_limit=p["input_limit"], u_label=p["input"],
            title=f"poise design {kind} --plant {p['preset']}: {rep['controller']}",
        )
    )  # fmt: skip


def _header_comment(rep: dict[str, Any], kind: str) -> str:
    p = rep["plant"]
    return (
        f"{kind} gains for plant preset '{p['preset']}': {p['description']}\n"
        f"state: {', '.join(p['state'])}; input: {p['input']}, limit +/-{_fmt(p['input_limit'])}\n"
        f"sample time: {_fmt(rep['dt'])} s; control law: {rep['law']}"
    )


_PLANT = click.option(
    "--plant",
    type=_PresetChoice(),
    default="cubli",
    show_default=True,
    help="Plant preset.",
)
_DT = click.option(
    "--dt", type=POSITIVE, default=None, help="Controller period in s [default: the preset's]."
)
_JSON = json_option("the report (with A, B, Q, R)")
_HEADER = click.option(
    "--header", type=click.Path(dir_okay=False, path_type=Path), default=None,
    help="Write the gains to this C header file.",
)  # fmt: skip
_PLOT = click.option(
    "--plot", type=click.Path(dir_okay=False, path_type=Path), default=None, metavar="FILE.png",
    help="Draw the recovery from --tilt-deg (tilt, input) and the closed-loop poles as a PNG.",
)  # fmt: skip
_CAPTURE = click.option(
    "--capture/--no-capture", default=True, show_default=True,
    help="Compute the capture region and the physical limit.",
)  # fmt: skip
_TILT = click.option(
    "--tilt-deg", type=Number(gt=-90, lt=90, nonzero=True, what="a finite angle in degrees"),
    default=2.0, show_default=True,
    help="Initial tilt (degrees) of the recovery run that gives the step metrics.",
)  # fmt: skip
_TEND = click.option(
    "--t-end", type=POSITIVE, default=3.0, show_default=True, help="Simulated time per run in s."
)


@click.group(cls=PoiseGroup)
def design() -> None:
    """Design controllers: LQR and PID for the reaction-wheel pendulum (thesis ch. 4), PD
    and LQR for the air-bearing platform."""


@design.command("lqr")
@_PLANT
@click.option(
    "--q", "q_text", default=None, help="Diagonal of Q, comma-separated [default: Bryson's rule]."
)
@click.option(
    "--r", "r_value", type=POSITIVE, default=None,
    help="R (1/input unit²) [default: Bryson's rule].",
)  # fmt: skip
@_DT
@click.option("--continuous", is_flag=True, help="Continuous LQR design, run sampled.")
@_TILT
@_TEND
@_CAPTURE
@_JSON
@_HEADER
@_PLOT
def lqr_cmd(
    plant: str, q_text: str | None, r_value: float | None, dt: float | None, continuous: bool,
    tilt_deg: float, t_end: float, capture: bool, json_path: Path | None, header: Path | None,
    plot: Path | None,
) -> None:  # fmt: skip
    """LQR (Bryson's rule by default; u = -K x) for a plant preset."""
    from poise.control.capture import state_feedback_policy
    from poise.control.design import lqr_design_report
    from poise.control.export import to_json

    q = _floats(q_text, "--q")
    _outputs(header, json_path, plot)
    rep = lqr_design_report(plant, q_diag=q, r=r_value, dt=dt, continuous=continuous,
                            tilt_deg=tilt_deg, t_end=t_end, capture=capture)  # fmt: skip
    _echo_common(rep)
    echo_result(f"{rep['controller']}: Q = diag{_vec(np.diag(rep['Q']))}, R = {_vec(rep['R'])}")
    echo_result(f"K = {_vec(rep['K'])}")
    _echo_results(rep)
    if header is not None:
        _write_header(
            header, {"POISE_LQR_K": rep["K"]}, guard="POISE_LQR_GAINS_H",
            comment=_header_comment(rep, "LQR"),
            scalars={"POISE_LQR_DT_S": rep["dt"], "POISE_LQR_U_MAX": rep["plant"]["input_limit"]},
            int_defines={"POISE_LQR_N_STATES": rep["K"].shape[1]},
        )  # fmt: skip
    emit_json(json_path, None, text=to_json(rep))
    if plot is not None:
        rep["t_end"] = t_end
        pol = state_feedback_policy(rep["K"], rep["dt"], rep["plant"]["input_limit"])
        _plot(rep, pol, plot, "lqr")


@design.command("pid")
@_PLANT
@click.option(
    "--kp", type=FINITE, default=None, help="Proportional gain [default: PD pole placement]."
)
@click.option("--ki", type=FINITE, default=0.0, show_default=True, help="Integral gain (1/s).")
@click.option(
    "--kd", type=FINITE, default=None, help="Derivative gain (s) [default: PD pole placement]."
)
@click.option(
    "--tf",
    "tf_",
    type=NON_NEGATIVE,
    default=0.0,
    show_default=True,
    help="Derivative filter time constant in s.",
)
@click.option(
    "--pole",
    type=POSITIVE,
    default=None,
    help="Double pole (1/s) of the default PD [default: sqrt(a)].",
)
@_DT
@_TILT
@_TEND
@_CAPTURE
@_JSON
@_HEADER
@_PLOT
def pid_cmd(
    plant: str, kp: float | None, ki: float, kd: float | None, tf_: float, pole: float | None,
    dt: float | None, tilt_deg: float, t_end: float, capture: bool, json_path: Path | None,
    header: Path | None, plot: Path | None,
) -> None:  # fmt: skip
    """PID on the tilt for a plant preset (gains are negative for a current/voltage input)."""
    from poise.control.capture import pid_policy
    from poise.control.design import pid_design_report
    from poise.control.export import to_json
    from poise.control.pid import PIDParams

    _outputs(header, json_path, plot)
    rep = pid_design_report(plant, kp=kp, ki=ki, kd=kd, derivative_filter=tf_, dt=dt,
                            pole=pole, tilt_deg=tilt_deg, t_end=t_end, capture=capture)  # fmt: skip
    g = rep["gains"]
    _echo_common(rep)
    echo_result(
        f"{rep['controller']}: Kp = {_fmt(g['kp'])}, Ki = {_fmt(g['ki'])}, Kd = {_fmt(g['kd'])}, "
        f"Tf = {_fmt(g['derivative_filter'])} s"
    )
    _echo_results(rep)
    if rep["closed_loop_stability"] != "asymptotic":
        note(
            "note: a PID on the tilt alone leaves the wheel-speed mode without feedback (and an "
            "integral on θ cancels the plant's zero at s = 0), so the loop is not asymptotically "
            "stable; `poise design lqr` feeds the wheel speed back."
        )
    if header is not None:
        _write_header(
            header, {"POISE_PID_GAINS": [g["kp"], g["ki"], g["kd"]]}, guard="POISE_PID_GAINS_H",
            comment=_header_comment(rep, "PID") + "\nPOISE_PID_GAINS = {Kp, Ki, Kd}",
            scalars={"POISE_PID_DT_S": rep["dt"], "POISE_PID_TF_S": g["derivative_filter"],
                     "POISE_PID_U_MAX": rep["plant"]["input_limit"]},
        )  # fmt: skip
    emit_json(json_path, None, text=to_json(rep))
    if plot is not None:
        lim = rep["plant"]["input_limit"]
        params = PIDParams(
            kp=g["kp"], ki=g["ki"], kd=g["kd"], dt=rep["dt"],
            derivative_filter=g["derivative_filter"], u_min=-lim, u_max=lim,
        )  # fmt: skip
        rep["t_end"] = t_end
        _plot(rep, pid_policy(params), plot, "pid")


@design.command("platform")
@_platform_options
@json_option("the design (mass properties, wheel envelope, gains, poles, margins)")
def platform_cmd(
    wheels: str, com_offset_um: tuple[float, float, float] | None, bandwidth: float,
    damping: float, json_path: Path | None,
) -> None:  # fmt: skip
    """The air-bearing platform: mass properties, wheel envelope, PD/LQR gains and poles.

    The CubeSat-class preset (balanced), its quaternion PD (gyroscopic compensation) with the
    per-axis margins of poise.control.capture3d and the closed-loop poles of the linearised
    plant, and the LQR of poise.control.attitude3d.
    """
    from poise.cli._platform_cli import build_twin, design_report, echo_design

    if json_path is not None and not json_to_stdout(json_path):
        check_writable(json_path, create=True)
    rep = design_report(build_twin(wheels, com_offset_um, bandwidth, damping))
    echo_design(rep)
    emit_json(json_path, rep)
