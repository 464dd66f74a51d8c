"""The report's platform section: the three-axis air-bearing platform's 90° eigen-axis slew.

The thesis opens with spacecraft tested on air-bearing platforms (its Fig. 2, a photograph);
poise's twin of a CubeSat-class platform (:mod:`poise.sim.platform_twin`) slews it 90° about
body z with the MEKF in the loop and with the true attitude, and the section shows the
attitude error, wheel speeds, torques and momentum of the MEKF run, and a table of the slew's
figures against the time-optimal bounds; then the thesis's thruster slew of ch. 4 (the same
90°, the wheels off, cold-gas couples with PWM): its fuel against ``γ · 2 I ω_max`` and its
time against ``α/ω_max``, with the fuel and thruster-torque figure. Three runs at 100 Hz,
compiled (one kernel for all three): a few tenths of a second once the kernel is compiled
(about 12 s the first time on a cold cache).
"""

from __future__ import annotations

import math
import time

from poise.report.model import Figure, Section, Table, png_data_uri

__all__ = ["platform_section", "PLATFORM_COMMAND", "THRUSTER_COMMAND"]

#: The command that reproduces the section's figures (its defaults are the section's run).
PLATFORM_COMMAND = "poise simulate platform --slew 90deg --axis 0,0,1 --duration 60"
#: The thruster slew's command.
THRUSTER_COMMAND = (
    "poise simulate platform --slew 90deg --axis 0,0,1 --actuator thrusters --estimator truth "
    "--duration 40"
)

_CAPTIONS = {
    "platform_attitude_error": (
        "Attitude error of the MEKF run",
        "Pointing error (true attitude against the slew reference), the estimate's own error "
        "(MEKF against the truth) and the MEKF's 1σ (tilt: horizontal Earth axes; heading: "
        "vertical). Dotted: the slew profile's start and end. In steady state the controller "
        "holds the estimate on the reference, so the pointing error follows the estimation "
        "error plus the controller's own residual (wheel friction, gravity).",
    ),
    "platform_wheel_speeds": (
        "Wheel speeds",
        "True speeds (thick) and the encoders' (thin, 4096 counts per turn at 100 Hz); dashed: "
        "the speed limit. The z wheel takes the slew's momentum: |J a| ω_max / I_w at the "
        "profile's top rate.",
    ),
    "platform_torques": (
        "Wheel motor torques and the body torque",
        "As applied after the drives' limits, held over each 10 ms period; the body torque is "
        "−A τ_m.",
    ),
    "platform_momentum": (
        "Angular momentum about the bearing's centre",
        "Total momentum in the Earth frame (moved only by gravity on the residual "
        "centre-of-mass offset and the air film's drag) and the wheels' momentum in the body "
        "frame.",
    ),
}


def _row(name: str, m: dict) -> tuple[str, ...]:
    d = math.degrees
    rpm = m["peak_wheel_speed"] * 30 / math.pi
    return (
        name, f"{m['settling_time']:.2f}", f"{m['t_torque_momentum']:.2f}",
        f"{m['t_torque']:.2f}", f"{m['slew_time_ratio']:.3f}", f"{m['overshoot_pct']:.3f}",
        f"{rpm:.0f} ({100 * m['peak_wheel_speed_fraction']:.0f} %)",
        f"{d(m['pointing_rms']):.3f}", f"{d(m['estimation_rms']):.3f}",
    )  # fmt: skip


def _thruster_slew(seed: int) -> tuple[Figure, Table, dict]:
    """The thesis's thruster slew: 90° about z at 5 °/s, wheels off, the true attitude."""
    from poise.plants.actuators3d import cubesat_thrusters
    from poise.report.platform_figures import thruster_figure
    from poise.sim.platform_twin import PlatformConfig, PlatformTwin

    th = cubesat_thrusters()
    tw = PlatformTwin(PlatformConfig(actuator="thrusters", thrusters=th, estimator="truth"))
    run = tw.run(math.pi / 2, (0.0, 0.0, 1.0), 40.0, seed)
    tm = run.thruster_metrics()
    cmd = THRUSTER_COMMAND + (f" --seed {seed}" if seed else "")
    fig = Figure(
        "poise: platform", "The thesis's thruster slew: fuel and thruster torque",
        png_data_uri(thruster_figure(run)),
        "Cumulative fuel against the thesis's γ · 2 I ω_max (dashed) and the thrusters' torque "
        "per body axis, averaged per 0.1 s PWM period (the plant sees each pulse exactly). "
        "Two burns of I ω_max each, the coast at 5 °/s, then the dead-band limit cycle's "
        "occasional minimum bits.",
        f"{cmd}  (writes platform_thrusters.png)",
    )  # fmt: skip
    d = math.degrees
    row = (
        f"{1e3 * th.force:g} mN × {len(th.groups)} ({th.n_groups} couples), "
        f"{1e3 * th.min_on_time:g} ms",
        f"{1e6 * tm['ideal_fuel']:.1f}", f"{1e6 * tm['l1_fuel']:.1f}",
        f"{1e6 * tm['fuel_slew']:.1f}", f"{tm['fuel_ratio']:.3f}",
        f"{tm['impulsive_time']:.2f}", f"{tm['settling_time']:.2f}", f"{tm['time_ratio']:.3f}",
        f"{d(tm['final_error']):.3f}", str(tm["pulses"]),
    )  # fmt: skip
    table = Table(
        "Thruster slew",
        "The thesis's thruster slew (ch. 4): 90° about body z, coast ω_max = 5 °/s, wheels off",
        ("thrusters", "γ·2·I·ω_max mg", "L1 least mg", "fuel mg (slew + 2 s)",
         "fuel / γ·2·I·ω_max", "α/ω_max s", "settling s (0.1°)", "settling / (α/ω_max)",
         "final error °", "firings"),
        (row,),
        f"γ = {tm['ideal_fuel'] / (2 * tw.config.params.inertia[2, 2] * math.radians(5)):.4g} "
        "kg/(N·m·s) (I_sp 60 s on a 0.15 m arm). The burns are finite (each "
        f"{tm['burn_time']:.2f} s at 90 % of the couples' torque), so the slew takes α/ω_max "
        "plus one burn; the products of inertia put part of J ê ω on the x and y couples "
        "(the L1 bound) and the PWM's minimum bits and the dead band add the rest.",
        cmd,
    )  # fmt: skip
    return fig, table, tm


def platform_section(seed: int = 0, duration: float = 60.0) -> Section:
    """The 90° slew of the preset with the MEKF in the loop and with the truth.

    Parameters
    ----------
    seed : int, default 0
        Noise seed.
    duration : float, default 60
        Simulated time per run in s.

    Returns
    -------
    Section
        Key ``"platform"``; ``data`` holds both runs' metrics.
    """
    from poise.report.platform_figures import FIGURES
    from poise.sim.platform_twin import PlatformTwin

    t0 = time.perf_counter()
    tw = PlatformTwin()
    run = tw.run(math.pi / 2, (0.0, 0.0, 1.0), duration, seed)
    truth = tw.run(math.pi / 2, (0.0, 0.0, 1.0), duration, seed, estimator="truth")
    m, mt = run.metrics(), truth.metrics()
    cmd = PLATFORM_COMMAND + (f" --seed {seed}" if seed else "")
    figures = []
    for stem, fn in FIGURES.items():
        title, caption = _CAPTIONS[stem]
        figures.append(Figure("poise: platform", title, png_data_uri(fn(run)), caption,
                              f"{cmd}  (writes {stem}.png)"))  # fmt: skip
    table = Table(
        "Platform slew",
        "90° eigen-axis slew about body z of the CubeSat-class platform (PD, 100 Hz)",
        ("attitude in the loop", "settling s (2 %)", "bound s, torque + momentum",
         "bound s, torque only", "settling / bound", "overshoot %", "peak wheel rpm (limit)",
         "pointing ° RMS (steady)", "estimation ° RMS (steady)"),
        (_row("MEKF", m), _row("truth", mt)),
        f"Steady state: t ≥ {m['steady_from']:.0f} s. The bounds are the time-optimal "
        "rest-to-rest slews for the wheels' torque envelope along J a (bang–bang) and with "
        "their momentum envelope too (trapezoid); the reference profile uses 80 % of both. "
        f"The MEKF's own 1σ over the steady state: tilt {math.degrees(m['mekf_sigma_tilt']):.3f}°, "
        f"heading {math.degrees(m['mekf_sigma_heading']):.2f}° (its magnetometer noise "
        "default is conservative).",
        f"{cmd}  (and --estimator truth)",
    )  # fmt: skip
    thr_fig, thr_table, tm = _thruster_slew(seed)
    figures.append(thr_fig)
    intro = (
        "The thesis opens with spacecraft attitude control tested on air-bearing platforms "
        "(Fig. 2) and describes the thruster slew of ch. 4. poise's three-axis twin closes the "
        "loop of a CubeSat-class platform of 6 kg on a spherical air bearing (centre of mass "
        "20 µm below the bearing's centre, balanced laterally to 0.5 µm), three reaction wheels "
        "of 4 mN·m and 6000 rpm, the consumer-MEMS IMU 10 cm off the centre at 100 Hz, wheel "
        "encoders, the MEKF and the quaternion PD with gyroscopic compensation, compiled: "
        f"this run of {duration:g} s took {1e3 * (time.perf_counter() - t0):.0f} ms with "
        "the figures."
    )
    return Section(
        "platform",
        "The three-axis air-bearing platform: a 90° eigen-axis slew",
        intro,
        figures=figures,
        tables=[table, thr_table],
        notes=[
            "Reproduce the numbers and more seeds with 'python benchmarks/bench_platform.py'; "
            "the design (gains, poles, margins) with 'poise design platform'."
        ],
        data={
            "mekf": m,
            "truth": mt,
            "thruster_slew": tm,
            "seed": seed,
            "duration_s": duration,
        },  # fmt: skip
        seconds=time.perf_counter() - t0,
    )
