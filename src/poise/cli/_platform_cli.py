"""What ``poise design platform`` and ``poise simulate platform`` share (not a command).

Angles at the command line carry their unit (``90deg``, ``90°``, ``1.57rad``), axes are three
comma-separated numbers; the twin is built from the options (:func:`build_twin`), and the
design and run reports are plain JSON-able dictionaries printed by :func:`echo_design` and
:func:`echo_run`.
"""

from __future__ import annotations

import math
import re
from typing import Any

import click
import numpy as np

from poise.cli._common import Number, echo_result

__all__ = [
    "AngleParam",
    "AxisParam",
    "Vector3Param",
    "platform_options",
    "actuator_config",
    "build_twin",
    "design_report",
    "run_report",
    "echo_design",
    "echo_run",
]

_ANGLE = re.compile(r"^\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*(deg|°|rad)\s*$")


class AngleParam(click.ParamType):
    """An angle with its unit, ``90deg``/``90°`` or ``1.57rad``; converted to rad."""

    name = "angle"

    def convert(self, value: Any, param: click.Parameter | None, ctx: click.Context | None) -> Any:
        """The angle in rad, or a :class:`click.BadParameter` naming the option."""
        if isinstance(value, float):
            return value
        m = _ANGLE.match(str(value))
        if m is None:
            self.fail(f"expected an angle with its unit, e.g. 90deg or 1.57rad; got {value!r}",
                      param, ctx)  # fmt: skip
        x = float(m.group(1))
        rad = math.radians(x) if m.group(2) in ("deg", "°") else x
        if not math.isfinite(rad) or abs(rad) > 2 * math.pi:
            self.fail(f"must be an angle within ±360deg; got {value!r}", param, ctx)
        return rad


class Vector3Param(click.ParamType):
    """Three comma-separated finite numbers."""

    name = "x,y,z"

    def __init__(self, nonzero: bool = False) -> None:
        self.nonzero = nonzero

    def convert(self, value: Any, param: click.Parameter | None, ctx: click.Context | None) -> Any:
        """The vector as a tuple of 3 floats, or a :class:`click.BadParameter`."""
        if isinstance(value, tuple):
            return value
        try:
            v = tuple(float(p) for p in str(value).split(","))
        except ValueError:
            v = ()
        if len(v) != 3 or not all(math.isfinite(x) for x in v):
            self.fail(f"expected three comma-separated numbers, e.g. 0,0,1; got {value!r}",
                      param, ctx)  # fmt: skip
        if self.nonzero and not any(v):
            self.fail(f"must not be the zero vector; got {value!r}", param, ctx)
        return v


class AxisParam(Vector3Param):
    """A non-zero body axis ``x,y,z`` (normalised by the twin)."""

    def __init__(self) -> None:
        super().__init__(nonzero=True)


def platform_options(fn: Any) -> Any:
    """The options that build the platform (``--wheels``, ``--com-offset-um``, gains)."""
    opts = [
        click.option("--wheels", type=click.Choice(["orthogonal", "pyramid", "3+1"]),
                     default="orthogonal", show_default=True, help="Wheel geometry."),
        click.option("--com-offset-um", "com_offset_um", type=Vector3Param(), default=None,
                     help="Centre-of-mass offset from the bearing's centre in µm, body x,y,z "
                     "[default: 0.5,-0.3,-20, the preset balanced]."),
        click.option("--bandwidth", type=Number(gt=0, le=20), default=0.5, show_default=True,
                     help="PD natural frequency in rad/s."),
        click.option("--damping", type=Number(gt=0, le=5), default=0.9, show_default=True,
                     help="PD damping ratio."),
    ]  # fmt: skip
    for opt in reversed(opts):
        fn = opt(fn)
    return fn


def build_twin(
    wheels: str, com_offset_um: tuple[float, float, float] | None, bandwidth: float,
    damping: float, **extra: Any,
) -> Any:  # fmt: skip
    """The :class:`~poise.sim.platform_twin.PlatformTwin` of the options."""
    from poise.plants.platform_presets import cubesat_platform_params
    from poise.sim.platform_twin import BALANCED_COM_OFFSET, PlatformConfig, PlatformTwin

    off = BALANCED_COM_OFFSET if com_offset_um is None else tuple(1e-6 * x for x in com_offset_um)
    params = cubesat_platform_params(wheels=wheels, com_offset=off)
    return PlatformTwin(PlatformConfig(params=params, bandwidth=bandwidth, damping=damping,
                                       **extra))  # fmt: skip


#: Gains of the CLI's momentum management: magnetorquer dumping ``k`` (1/s) and thruster
#: desaturation ``k`` (1/s). With ``k = 0.02`` the desaturation settles where ``k h = τ_g``,
#: about 14 % of a wheel for the preset's gravity torque, and fires one way (a larger gain
#: keeps the wheels emptier but the minimum impulse bit then fires back and forth: 0.2 1/s
#: used 3-4x the fuel over a 600 s hold).
DUMP_GAIN, DESAT_GAIN = 0.05, 0.02


def actuator_config(actuator: str, unload: str, thruster_rate: float) -> dict[str, Any]:
    """The :class:`~poise.sim.platform_twin.PlatformConfig` fields of ``--actuator`` and
    ``--unload`` (the presets ``cubesat_thrusters()`` and ``cubesat_magnetorquers()``;
    ``thruster_rate`` in rad/s)."""
    from poise.plants.actuators3d import cubesat_magnetorquers, cubesat_thrusters

    out: dict[str, Any] = {"actuator": actuator, "thruster_rate_max": thruster_rate}
    if actuator == "thrusters" or unload == "thrusters":
        out["thrusters"] = cubesat_thrusters()
    if unload == "thrusters":
        out["desat_gain"] = DESAT_GAIN
    if unload == "magnetorquers":
        out.update(magnetorquers=cubesat_magnetorquers(), dump_gain=DUMP_GAIN)
    return out


def _f(x: Any) -> Any:
    return np.asarray(x, dtype=float).tolist()


def design_report(twin: Any) -> dict[str, Any]:
    """Mass properties, wheel envelope, PD and LQR gains, closed-loop poles and margins."""
    from poise.control.attitude3d import AttitudeLqr, QuaternionPD
    from poise.control.capture3d import axis_loops, closed_loop_eigenvalues

    p, plant = twin.config.params, twin.plant
    w = p.wheels
    ev, vecs = np.linalg.eigh(p.inertia)
    kp, kd = twin.pd_gains
    pd = QuaternionPD(plant, kp, kd)
    loops = axis_loops(plant, pd)
    c = twin.config
    lqr = AttitudeLqr(plant, q0=c.q_start, attitude_max=c.lqr_attitude_max, rate_max=c.lqr_rate_max)
    rz = p.com_offset[2]
    period = (
        2 * math.pi * math.sqrt(p.inertia[0, 0] / (p.mass * p.gravity * -rz))
        if rz < 0
        else math.nan
    )
    env = {name: {"torque_N_m": w.torque_envelope(d), "momentum_N_m_s": w.momentum_envelope(d)}
           for name, d in (("x", (1, 0, 0)), ("y", (0, 1, 0)), ("z", (0, 0, 1)))}  # fmt: skip
    return {
        "plant": {
            "mass_kg": p.mass, "inertia_kg_m2": _f(p.inertia), "principal_moments_kg_m2": _f(ev),
            "principal_axes": _f(vecs.T), "com_offset_m": _f(p.com_offset),
            "unbalance_kg_m": _f(p.unbalance), "pendulum_period_x_s": period,
            "lab_field_T": _f(p.lab_field), "bearing_drag_N_m_s": p.bearing_drag,
        },
        "wheels": {
            "n": w.n, "axes": _f(w.axes.T), "inertia_kg_m2": _f(w.inertias),
            "torque_limit_N_m": _f(w.torque_limits), "speed_limit_rad_s": _f(w.speed_limits),
            "momentum_limit_N_m_s": _f(w.momentum_limits), "envelope_body_axes": env,
        },
        "pd": {
            "bandwidth_rad_s": c.bandwidth, "damping": c.damping, "kp_N_m_rad": _f(kp),
            "kd_N_m_s_rad": _f(kd),
            "closed_loop_poles": [[z.real, z.imag] for z in closed_loop_eigenvalues(plant, pd)],
            "margins": [{"axis": "xyz"[i], "gain_margin": lp.gain_margin,
                         "phase_margin_deg": lp.phase_margin_deg, "crossover_rad_s": lp.crossover,
                         "axis_poles": [[z.real, z.imag] for z in lp.poles]}
                        for i, lp in enumerate(loops)],
        },
        "lqr": {
            "attitude_max_rad": c.lqr_attitude_max, "rate_max_rad_s": c.lqr_rate_max,
            "K": _f(lqr.K),
            "closed_loop_poles": [[z.real, z.imag] for z in lqr.closed_loop_poles],
        },
        "control_rate_hz": c.imu.rate_hz,
    }  # fmt: skip


def _poles(ps: list[list[float]]) -> str:
    return ", ".join(f"{re:.3g}{im:+.3g}j" if abs(im) > 1e-9 else f"{re:.3g}" for re, im in ps)


def echo_design(rep: dict[str, Any]) -> None:
    """The design report as text on stdout."""
    p, w, pd, lq = rep["plant"], rep["wheels"], rep["pd"], rep["lqr"]
    echo_result(f"plant: CubeSat-class air-bearing platform, {p['mass_kg']:g} kg")
    rows = "; ".join(", ".join(f"{v:.4g}" for v in r) for r in p["inertia_kg_m2"])
    echo_result(f"  inertia about the bearing's centre (kg·m²): {rows}")
    echo_result(
        "  principal moments (kg·m²): "
        + ", ".join(f"{v:.4g}" for v in p["principal_moments_kg_m2"])
    )
    off = ", ".join(f"{1e6 * v:.3g}" for v in p["com_offset_m"])
    echo_result(f"  centre of mass from the bearing's centre: ({off}) µm; unbalance M r = "
                + ", ".join(f"{v:.3g}" for v in p["unbalance_kg_m"]) + " kg·m; pendulum period "
                f"about x {p['pendulum_period_x_s']:.3g} s")  # fmt: skip
    echo_result(f"wheels: {w['n']}, I_w {w['inertia_kg_m2'][0]:.3g} kg·m², torque ±"
                f"{1e3 * w['torque_limit_N_m'][0]:.3g} mN·m, speed ±"
                f"{w['speed_limit_rad_s'][0] * 30 / math.pi:.0f} rpm, momentum ±"
                f"{1e3 * w['momentum_limit_N_m_s'][0]:.3g} mN·m·s per wheel")  # fmt: skip
    for ax, e in w["envelope_body_axes"].items():
        echo_result(f"  envelope along body {ax}: torque {1e3 * e['torque_N_m']:.3g} mN·m, "
                    f"momentum {1e3 * e['momentum_N_m_s']:.3g} mN·m·s")  # fmt: skip
    echo_result(f"PD (ω_n {pd['bandwidth_rad_s']:g} rad/s, ζ {pd['damping']:g}): K_p = "
                + ", ".join(f"{v:.4g}" for v in pd["kp_N_m_rad"]) + " N·m/rad; K_d = "
                + ", ".join(f"{v:.4g}" for v in pd["kd_N_m_s_rad"]) + " N·m·s/rad")  # fmt: skip
    echo_result(
        f"  closed-loop poles, MIMO linearised at rest (1/s): {_poles(pd['closed_loop_poles'])}"
    )
    echo_result("    (wheel friction linearised as its viscous part: the smoothed Coulomb "
                "term's slope at rest is an artefact)")  # fmt: skip
    for m in pd["margins"]:
        gm = m["gain_margin"]
        gms = (
            "inf"
            if math.isinf(gm)
            else ("— (undamped open-loop poles)" if gm < 1e-9 else f"{gm:.3g}")
        )
        echo_result(
            f"  axis {m['axis']}: poles {_poles(m['axis_poles'])}; phase margin "
            f"{m['phase_margin_deg']:.1f}°, gain margin {gms}, crossover "
            f"{m['crossover_rad_s']:.3g} rad/s"
        )
    echo_result(f"LQR (Bryson: {math.degrees(lq['attitude_max_rad']):g}°, "
                f"{math.degrees(lq['rate_max_rad_s']):g} °/s): K =")  # fmt: skip
    for row in lq["K"]:
        echo_result("  [" + ", ".join(f"{v:9.4g}" for v in row) + "]")
    echo_result(f"  closed-loop poles (1/s): {_poles(lq['closed_loop_poles'])}")


def run_report(run: Any, twin: Any) -> dict[str, Any]:
    """A run's settings and figures as JSON-able data."""
    m = run.metrics()
    i = run.info
    return {
        "slew_rad": i["angle"], "axis": i["axis"], "controller": i["controller"],
        "estimator": i["estimator"], "seed": i["seed"], "duration_s": float(run.t[-1]),
        "slew_start_s": i["slew_start"], "slew_end_s": i["slew_end"],
        "profile_acc_rad_s2": i["acc_max"], "profile_rate_rad_s": i["rate_max"],
        "control_rate_hz": twin.config.imu.rate_hz, "metrics": m,
        "actuator": i["actuator"], "unload": i["unload"], "momentum": run.momentum_metrics(),
        "thruster_slew": run.thruster_metrics() if i["actuator"] == "thrusters" else None,
        "gamma_kg_per_N_m_s": i.get("gamma"),
    }  # fmt: skip


def _echo_momentum(rep: dict[str, Any]) -> None:
    mm = rep["momentum"]
    cap = mm["capacity"]
    echo_result(f"momentum ({rep['unload']} unloading): wheels at the end "
                f"{1e3 * mm['wheel_momentum_end']:.3g} mN·m·s; fullest wheel "
                f"{100 * mm['wheel_fill_end']:.1f} % of its capacity {1e3 * cap:.3g} mN·m·s "
                f"(peak {100 * mm['wheel_fill_peak']:.1f} %)")  # fmt: skip
    if rep["unload"] != "none":
        echo_result(f"  unloaded momentum          {1e3 * mm['unloaded_momentum']:8.3g} "
                    f"mN·m·s; fuel {1e3 * mm['fuel']:.3g} g in {mm['pulses']} thruster "
                    "firings")  # fmt: skip
    if rep["unload"] == "magnetorquers":
        echo_result(f"  wheel momentum along the lab field {1e3 * mm['along_field_end']:.3g} "
                    f"mN·m·s (no dipole reaches it), normal to it "
                    f"{1e3 * mm['normal_to_field_end']:.3g} mN·m·s")  # fmt: skip
    echo_result(f"  pointing error (true) from t = 10 s: {math.degrees(mm['pointing_rms']):.4f}° "
                f"RMS, max {math.degrees(mm['pointing_max']):.4f}°")  # fmt: skip


def _echo_thruster_slew(rep: dict[str, Any]) -> None:
    ts, d = rep["thruster_slew"], math.degrees
    echo_result(f"thruster slew {d(rep['slew_rad']):g}° (wheels off), coast "
                f"{d(rep['profile_rate_rad_s']):.3g} °/s, burns {ts['burn_time']:.3g} s, "
                f"{rep['control_rate_hz']:g} Hz control, {rep['estimator']} attitude")  # fmt: skip
    echo_result(f"  fuel (slew + 2 s)          {1e6 * ts['fuel_slew']:8.1f} mg   thesis "
                f"γ·2·I·ω_max {1e6 * ts['ideal_fuel']:.1f} mg (γ "
                f"{rep['gamma_kg_per_N_m_s']:.4g} kg/(N·m·s)): ratio {ts['fuel_ratio']:.3f}; "
                f"couples' L1 least {1e6 * ts['l1_fuel']:.1f} mg; whole run "
                f"{1e6 * ts['fuel']:.1f} mg, {ts['pulses']} firings")  # fmt: skip
    echo_result(f"  settling time (0.1° band)  {ts['settling_time']:8.2f} s   thesis α/ω_max "
                f"{ts['impulsive_time']:.2f} s: ratio {ts['time_ratio']:.3f}; final error "
                f"{d(ts['final_error']):.3f}°")  # fmt: skip


def echo_run(rep: dict[str, Any]) -> None:
    """A run's figures as text on stdout."""
    if rep.get("thruster_slew"):
        _echo_thruster_slew(rep)
        return
    if rep["slew_rad"] == 0.0:
        _echo_momentum(rep)
        return
    m = rep["metrics"]
    d = math.degrees
    ax = ", ".join(f"{v:.3g}" for v in rep["axis"])
    echo_result(
        f"slew {d(rep['slew_rad']):g}° about ({ax}) at t = {rep['slew_start_s']:g} s, "
        f"{rep['controller']} control, {rep['estimator']} attitude, "
        f"{rep['control_rate_hz']:g} Hz; profile {d(rep['profile_acc_rad_s2']):.3g} °/s², "
        f"{d(rep['profile_rate_rad_s']):.3g} °/s, ends at {rep['slew_end_s']:.3g} s"
    )
    st = m["settling_time"]
    echo_result(f"  settling time (2 % band)   {st:8.2f} s   time-optimal bound "
                f"{m['t_torque_momentum']:.2f} s (torque and momentum limits; torque only "
                f"{m['t_torque']:.2f} s): ratio {m['slew_time_ratio']:.3f}")  # fmt: skip
    echo_result(f"  overshoot                  {m['overshoot_pct']:8.3f} %")
    echo_result(f"  peak wheel speed           {m['peak_wheel_speed'] * 30 / math.pi:8.0f} rpm "
                f"({100 * m['peak_wheel_speed_fraction']:.1f} % of the limit)")  # fmt: skip
    echo_result(f"steady state (t ≥ {m['steady_from']:.3g} s):")
    echo_result(f"  pointing error (true)      {d(m['pointing_rms']):8.4f}° RMS, max "
                f"{d(m['pointing_max']):.4f}°")  # fmt: skip
    if rep["estimator"] == "mekf":
        echo_result(f"  estimation error (MEKF)    {d(m['estimation_rms']):8.4f}° RMS; the MEKF's "
                    f"own 1σ: tilt {d(m['mekf_sigma_tilt']):.3f}°, heading "
                    f"{d(m['mekf_sigma_heading']):.3f}°")  # fmt: skip
    if rep["unload"] != "none" or rep["momentum"]["wheel_fill_peak"] > 0.3:
        _echo_momentum(rep)
