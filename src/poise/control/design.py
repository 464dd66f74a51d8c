"""Complete designs for a plant preset: gains, poles, ranks, metrics, capture region.

What ``poise design lqr|pid`` prints, as functions returning plain dicts (JSON-ready through
:func:`poise.control.to_json`). Every design is checked on the nonlinear plant with its
limits: the recovery from a small tilt gives the step metrics, and the capture region is
reported against the physical limit.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

import control
from poise.control.capture import (
    CaptureSettings,
    PolicyFactory,
    capture_region,
    physical_limit,
    pid_policy,
    state_feedback_policy,
)
from poise.control.lqr import bryson_weights, discretize, dlqr, lqr
from poise.control.lti import classify_stability
from poise.control.metrics import recovery_metrics
from poise.control.pid import PIDParams
from poise.control.structure import controllability, observability
from poise.plants.base import ParameterError, parameter_table
from poise.plants.integrate import simulate
from poise.plants.presets import PlantPreset, get_preset

__all__ = ["default_bryson_maxima", "default_pd_gains", "lqr_design_report", "pid_design_report"]


def default_bryson_maxima(preset: PlantPreset) -> tuple[NDArray[np.float64], float]:
    """Bryson maxima used by default: 0.05 rad, 0.5 rad/s, half the wheel speed limit, u_max.

    Parameters
    ----------
    preset : PlantPreset
        A reaction-wheel preset (:func:`poise.plants.presets.get_preset`).

    Returns
    -------
    x_max : ndarray, shape (n,)
        ``[0.05 rad, 0.5 rad/s, ω_max/2 (rad/s)]``, plus ``i_max`` (A) when the current is a
        state.
    u_max : float
        The drive's input limit (A or V).
    """
    plant = preset.plant()
    x_max = [0.05, 0.5, 0.5 * preset.params.motor.speed_limit]
    if plant.n_states == 4:
        x_max.append(preset.params.motor.current_limit)
    return np.array(x_max), plant.input_limit


def default_pd_gains(preset: PlantPreset, pole: float | None = None) -> tuple[float, float]:
    """PD gains placing a double pole at ``−pole`` (1/s; default ``√a``) on the tilt loop.

    From the linearised tilt equation ``θ̈ ≈ a θ − b u`` (``a = A[1,0]``, ``b = −B[1,0]``)
    and ``u = −K_p θ − K_d θ̇`` error feedback: ``s² − b K_d s − (a + b K_p) = (s + p)²``,
    so ``K_d = −2p/b`` and ``K_p = −(p² + a)/b`` (negative for this plant: positive motor
    current tilts the body back).

    Parameters
    ----------
    preset : PlantPreset
        A reaction-wheel preset.
    pole : float, optional
        Double-pole rate ``p`` in 1/s (> 0); default ``√a``, the open-loop unstable pole of
        the tilt equation.

    Returns
    -------
    kp : float
        ``K_p`` in [u]/rad ([u] = A or V, the preset's input).
    kd : float
        ``K_d`` in [u]·s/rad.

    Raises
    ------
    ParameterError
        ``pole`` not finite and positive.
    """
    A, B = preset.plant().linearize()
    a, b = float(A[1, 0]), float(-B[1, 0])
    p = math.sqrt(a) if pole is None else float(pole)
    if not (math.isfinite(p) and p > 0):
        raise ParameterError(f"pole must be a positive rate in 1/s; got {pole!r}")
    return -(p**2 + a) / b, -2.0 * p / b


def _s_plane(poles_z: NDArray, dt: float) -> NDArray[np.complex128]:
    """``ln(z)/dt``: the continuous-time equivalents of discrete poles (−inf for z = 0)."""
    with np.errstate(divide="ignore"):
        return np.log(np.asarray(poles_z, dtype=complex)) / dt


def _ranks(A: NDArray, B: NDArray, C: NDArray) -> dict[str, Any]:
    ctrb, obsv = controllability(A, B), observability(A, C)
    return {
        "controllability_rank": ctrb.rank,
        "observability_rank": obsv.rank,
        "n_states": A.shape[0],
        "controllability_singular_values": ctrb.singular_values,
        "observability_singular_values": obsv.singular_values,
        "observability_output": "theta",
    }


def _check_and_capture(
    preset: PlantPreset,
    make_policy: PolicyFactory,
    dt: float,
    tilt: float,
    t_end: float,
    capture: bool,
) -> dict[str, Any]:
    plant = preset.plant()
    x0 = np.zeros(plant.n_states)
    x0[0] = tilt
    traj = simulate(plant, x0, t_end, dt, make_policy(), substeps=4)
    out: dict[str, Any] = {
        "recovery_from_tilt_deg": math.degrees(tilt),
        "step_metrics": recovery_metrics(
            traj.t, traj.x[:, 0], traj.u, zero_order_hold=True
        ).as_dict(),
        "final_state": traj.x[-1],
    }
    if capture:
        settings = CaptureSettings(t_end=t_end, dt=dt, fall_angle=preset.fall_angle)
        res = capture_region(plant, make_policy, settings)
        lim = physical_limit(plant, fall_angle=preset.fall_angle)
        out["capture"] = {
            "angle_rad": res.angle,
            "angle_deg": res.angle_deg,
            "bracket_rad": res.bracket,
            "fraction_of_physical_limit": res.angle / lim.angle if lim.angle > 0 else math.nan,
        }
        out["physical_limit"] = {
            "angle_rad": lim.angle,
            "angle_deg": lim.angle_deg,
            "static_bound_deg": math.degrees(lim.static_bound),
            "push_input": lim.push_input,
        }
    return out


def _plant_info(preset: PlantPreset) -> dict[str, Any]:
    plant = preset.plant()
    A, B = plant.linearize()
    return {
        "plant": {
            "preset": preset.name,
            "description": preset.description,
            "source": preset.source,
            "assumptions": list(preset.assumptions),
            "state": [
                f"{n} [{u}]" for n, u in zip(plant.state_names, plant.state_units, strict=True)
            ],
            "input": f"{plant.input_name} [{plant.input_unit}]",
            "input_limit": plant.input_limit,
            "parameters": [r for r in parameter_table(preset.params) if r["name"] != "motor"],
            "motor": parameter_table(preset.params.motor),
            "unstable_pole": plant.unstable_pole() if plant.n_states == 3 else math.nan,
        },
        "A": A,
        "B": B,
        "C": plant.output_matrix(),
        "open_loop_poles": np.linalg.eigvals(A),
        "open_loop_stability": classify_stability(A).value,
    }


def lqr_design_report(
    preset_name: str,
    *,
    q_diag: ArrayLike | None = None,
    r: float | None = None,
    dt: float | None = None,
    continuous: bool = False,
    tilt_deg: float = 2.0,
    t_end: float = 3.0,
    capture: bool = True,
) -> dict[str, Any]:
    """An LQR design for a preset, with everything ``poise design lqr`` reports.

    Parameters
    ----------
    preset_name : str
        ``"cubli"`` or ``"thesis"``.
    q_diag : array_like, shape (n,), optional
        Diagonal of ``Q``; default Bryson's rule (4.47) with :func:`default_bryson_maxima`.
    r : float, optional
        ``R`` (1/(input unit)²); default Bryson's ``1/u_max²``.
    dt : float, optional
        Controller period in s (default the preset's).
    continuous : bool, default False
        Design with continuous LQR (``control.lqr``) and run it sampled, instead of the
        discrete design (``control.dlqr`` on the ZOH model).
    tilt_deg : float, default 2
        Initial tilt for the step (recovery) metrics, in degrees.
    t_end : float, default 3
        Simulated time of each run in s.
    capture : bool, default True
        Compute the capture region and the physical limit.
    """
    preset = get_preset(preset_name)
    plant = preset.plant()
    period = preset.sample_time if dt is None else float(dt)
    if not (math.isfinite(period) and period > 0):
        raise ParameterError(f"dt must be a positive period in s; got {dt!r}")
    A, B = plant.linearize()
    x_max, u_max = default_bryson_maxima(preset)
    Q, R = bryson_weights(x_max, u_max)
    if q_diag is not None:
        qd = np.atleast_1d(np.asarray(q_diag, dtype=np.float64))
        if qd.shape != (plant.n_states,):
            raise ParameterError(
                f"--q needs {plant.n_states} values (diagonal of Q); got {qd.size}"
            )
        Q = np.diag(qd)
    if r is not None:
        R = np.array([[float(r)]])
    if continuous:
        d = lqr(A, B, Q, R)
        Ad, Bd = discretize(A, B, period)
        poles_z = np.linalg.eigvals(Ad - Bd @ d.K)
    else:
        Ad, Bd = discretize(A, B, period)
        d = dlqr(Ad, Bd, Q, R, period)
        poles_z = d.poles
    report = _plant_info(preset)
    report.update(
        {
            "controller": "continuous LQR, sampled" if continuous else "discrete LQR (ZOH model)",
            "law": "u = -K x",
            "dt": period,
            "Q": Q,
            "R": R,
            "K": d.K,
            "S": d.S,
            "closed_loop_poles_z": poles_z,
            "closed_loop_poles_s": _s_plane(poles_z, period),
            "closed_loop_stability": classify_stability(Ad - Bd @ d.K, dt=period).value,
            "ranks": _ranks(A, B, plant.output_matrix()),
        }
    )
    policy = state_feedback_policy(d.K, period, plant.input_limit)
    report.update(
        _check_and_capture(preset, policy, period, math.radians(tilt_deg), t_end, capture)
    )
    return report


def pid_design_report(
    preset_name: str,
    *,
    kp: float | None = None,
    ki: float = 0.0,
    kd: float | None = None,
    derivative_filter: float = 0.0,
    dt: float | None = None,
    pole: float | None = None,
    tilt_deg: float = 2.0,
    t_end: float = 3.0,
    capture: bool = True,
) -> dict[str, Any]:
    """A PID design on the tilt for a preset, with everything ``poise design pid`` reports.

    Missing ``kp``/``kd`` come from :func:`default_pd_gains`. The closed-loop poles are those
    of the sampled loop (ZOH plant and the PID's own ``C(z)``), every internal mode kept: the
    wheel-speed mode is not controlled by a tilt PID, and an integral on θ cancels the
    plant's zero at ``s = 0``, leaving a marginal mode (reported by the stability class).

    Parameters
    ----------
    preset_name : str
        ``"cubli"`` or ``"thesis"``.
    kp : float, optional
        Proportional gain in [u]/rad ([u] = A or V, the preset's input); default from
        :func:`default_pd_gains`.
    ki : float, default 0
        Integral gain in [u]/(rad·s).
    kd : float, optional
        Derivative gain in [u]·s/rad; default from :func:`default_pd_gains`.
    derivative_filter : float, default 0
        Time constant of the derivative filter in s (0: unfiltered difference).
    dt : float, optional
        Controller period in s (default the preset's).
    pole : float, optional
        Double-pole rate in 1/s for the default gains (see :func:`default_pd_gains`).
    tilt_deg : float, default 2
        Initial tilt for the step (recovery) metrics, in degrees.
    t_end : float, default 3
        Simulated time of each run in s.
    capture : bool, default True
        Compute the capture region and the physical limit.

    Returns
    -------
    dict
        Plant, gains, closed-loop poles (z and s), stability, ranks, step metrics and (with
        ``capture``) the capture region and physical limit.

    Raises
    ------
    ParameterError
        Unknown preset or non-positive ``pole``.
    ControllerConfigError
        Invalid gains, filter or period (from :class:`PIDParams`).
    """
    preset = get_preset(preset_name)
    plant = preset.plant()
    period = preset.sample_time if dt is None else float(dt)
    kp0, kd0 = default_pd_gains(preset, pole)
    params = PIDParams(
        kp=kp0 if kp is None else float(kp),
        ki=float(ki),
        kd=kd0 if kd is None else float(kd),
        dt=period,
        derivative_filter=float(derivative_filter),
        u_min=-plant.input_limit,
        u_max=plant.input_limit,
    )
    A, B = plant.linearize()
    C = plant.output_matrix()
    Ad, Bd = discretize(A, B, period)
    loop = control.feedback(
        control.tf2ss(params.discrete_tf()) * control.ss(Ad, Bd, C, 0, period), 1
    )
    poles_z = np.asarray(loop.poles())
    report = _plant_info(preset)
    report.update(
        {
            "controller": "PID on theta (derivative on measurement, back-calculation)",
            "law": "u = Kp (r - theta) + Ki int(r - theta) dt - Kd d(theta)/dt (filtered)",
            "dt": period,
            "gains": {
                "kp": params.kp,
                "ki": params.ki,
                "kd": params.kd,
                "derivative_filter": params.derivative_filter,
            },  # fmt: skip
            "closed_loop_poles_z": poles_z,
            "closed_loop_poles_s": _s_plane(poles_z, period),
            "closed_loop_stability": classify_stability(loop).value,
            "ranks": _ranks(A, B, C),
        }
    )
    report.update(
        _check_and_capture(
            preset, pid_policy(params), period, math.radians(tilt_deg), t_end, capture
        )
    )
    return report
