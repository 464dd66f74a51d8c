"""Generators of the synthetic disturbance trials (private; the suite is :mod:`.synthetic`).

Each generator draws its motion, disturbance and sensor errors from one seeded generator and
returns the readings, the exact truth and metadata. Motions are built from rests and smooth
(cycloidal) turns about body axes with concurrent straight moves of the sensor, so the
orientation, body rate, angular acceleration and acceleration are closed forms at every sample.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from poise.conventions import GRAVITY
from poise.fusion._synthetic_path import Path, initial_rest, rests, start_pose, unit, wander
from poise.measure.magnetic import magnetic_reference
from poise.rotation.axis_angle import quaternion_from_rotvec, rotvec_from_quaternion
from poise.rotation.dcm import matrix_from_quaternion
from poise.rotation.quaternion import quat_conjugate, quat_multiply
from poise.sensors import disturbances as dist
from poise.sensors.error_model import TriadErrorModel, apply_triad_errors, misalignment_matrix
from poise.sensors.imu import specific_force_at
from poise.sensors.motion import RigidBodyMotion
from poise.sensors.presets import consumer_mems_imu

Array = NDArray[np.float64]

#: Earth field of every trial: 49 µT, dip 1.15 rad (66°), declination 0 (magnetic north is the
#: truth's north, so 9-D heading is scored against it).
INCLINATION, FIELD_UT = 1.15, 49.0
EARTH_FIELD = magnetic_reference(INCLINATION, 0.0, FIELD_UT)

#: Residual constant biases of a calibrated consumer IMU, 1σ per axis, drawn per trial.
GYR_BIAS_SIGMA = np.deg2rad(0.5)  # rad/s
ACC_BIAS_SIGMA = 0.02  # m/s² (≈ 2 mg)
MAG_BIAS_SIGMA = 0.5  # µT


@dataclass
class Raw:
    """What a generator returns (the suite turns it into a SyntheticTrial)."""

    rate_hz: float
    gyr: Array
    acc: Array
    mag: Array
    q: Array
    movement: NDArray[np.bool_]
    pos: Array
    meta: dict[str, Any] = field(default_factory=dict)


def sensor_model(
    rng: np.random.Generator,
    variant: str,
    rate_hz: float,
    *,
    gyro_range_deg_s: float = 2000.0,
    accel_range_g: float = 16.0,
) -> tuple[TriadErrorModel, TriadErrorModel, TriadErrorModel, dict[str, Any]]:
    """Gyro, accelerometer and magnetometer error models of a trial and their description.

    ``consumer``: :func:`~poise.sensors.presets.consumer_mems_imu` without its fixed
    deterministic errors (white noise, bias instability, rate random walk, quantisation, range)
    plus residual constant biases drawn per trial (σ = 0.5 °/s, 0.02 m/s², 0.5 µT per axis).
    ``matched``: white Gaussian noise with the same densities and the constant gyro bias only.
    """
    pre = consumer_mems_imu(
        gyro_range_deg_s=gyro_range_deg_s,
        accel_range_g=accel_range_g,
        rate_hz=rate_hz,
        with_errors=False,
    )
    bg = rng.normal(size=3) * GYR_BIAS_SIGMA
    ba = rng.normal(size=3) * ACC_BIAS_SIGMA
    bm = rng.normal(size=3) * MAG_BIAS_SIGMA
    if variant == "consumer":
        g, a, m = pre.gyr.with_(bias=bg), pre.acc.with_(bias=ba), pre.mag.with_(bias=bm)
    elif variant == "matched":
        g = TriadErrorModel(bias=bg, noise_density=pre.gyr.noise_density)
        a = TriadErrorModel(noise_density=pre.acc.noise_density)
        m = TriadErrorModel(noise_density=pre.mag.noise_density)
    else:
        raise ValueError(f"unknown noise variant {variant!r}; use 'consumer' or 'matched'")
    meta = {"variant": variant, "preset": pre.name, "rate_hz": rate_hz}
    for name, tm in (("gyr", g), ("acc", a), ("mag", m)):
        meta[name] = {
            "noise_density": tm.noise_density.tolist(),
            "sigma_per_sample": tm.white_sigma(rate_hz).tolist(),
            "bias": tm.bias.tolist(),
            "bias_instability": tm.bias_instability.tolist(),
            "bias_random_walk": tm.bias_random_walk.tolist(),
            "quantization": tm.quantization,
            "range": tm.range,
        }
    meta["units"] = {"gyr": "rad/s", "acc": "m/s²", "mag": "µT", "density": "unit/√Hz"}
    return g, a, m, meta


def interval_rate(motion: RigidBodyMotion) -> Array:
    """What a gyro reports at each sample: the rate over the interval that ends there.

    Sample ``k`` is the constant body rate that turns the true orientation at ``t[k-1]`` into
    the one at ``t[k]``, ``log(q[k-1]* ⊗ q[k]) / T`` (rad/s, shape (N, 3); sample 0 is the
    instantaneous rate). That is what an integrating (decimating) gyro gives and how every
    estimator here applies a sample (``q[k] = q[k-1] ⊗ exp(ω[k] T)``): with the instantaneous
    rate they would lead the truth by T/2, an error of |ω| T/2 (2.6° at 1500 °/s and 285.7 Hz)
    that belongs to the data, not to the estimator.
    """
    q = motion.q
    dt = motion.t[1] - motion.t[0]
    out = np.array(motion.gyr, dtype=float)
    if len(q) > 1:
        dq = quat_multiply(quat_conjugate(q[:-1]), q[1:])
        out[1:] = rotvec_from_quaternion(dq) / dt
    return out


def read(
    rng: np.random.Generator,
    motion: RigidBodyMotion,
    models: tuple[TriadErrorModel, TriadErrorModel, TriadErrorModel, dict[str, Any]],
    *,
    lever_arm: Array | None = None,
    mag_earth: Array | None = None,
    gyr_extra: Array | None = None,
    acc_extra: Array | None = None,
    mag_body: Array | None = None,
) -> tuple[Array, Array, Array, dict[str, Any]]:
    """Sensor readings: true values (+ disturbances) through the error models (the gyro's
    true value is :func:`interval_rate`; the other sensors sample at the instant)."""
    g, a, m, meta = models
    fs = 1.0 / (motion.t[1] - motion.t[0])
    rot = matrix_from_quaternion(motion.q)
    gyr = interval_rate(motion) + (0 if gyr_extra is None else gyr_extra)
    acc = specific_force_at(motion, np.zeros(3) if lever_arm is None else lever_arm)
    acc = acc + (0 if acc_extra is None else acc_extra)
    if mag_body is None:
        e = EARTH_FIELD if mag_earth is None else mag_earth
        mag_body = np.einsum("nji,nj->ni", rot, np.broadcast_to(e, (len(rot), 3)))
    wd = motion.gyr_dot
    return (
        apply_triad_errors(gyr, g, fs, rng),
        apply_triad_errors(acc, a, fs, rng, angular_acceleration=wd),
        apply_triad_errors(mag_body, m, fs, rng),
        meta,
    )


def finish(
    path: Path, motion: RigidBodyMotion, pos: Array, readings: tuple, meta: dict[str, Any]
) -> Raw:
    """Pack readings and truth; movement = all but the first and last segments (rests)."""
    gyr, acc, mag, sensor_meta = readings
    mv = np.ones(path.n, dtype=bool)
    first, last = path.segments[0], path.segments[-1]
    mv[first[1] : first[2]] = False
    if last[0] == "rest" and len(path.segments) > 1:
        mv[last[1] : last[2]] = False
    meta = {**meta, "sensor": sensor_meta, "duration_s": path.n / path.rate_hz}
    return Raw(path.rate_hz, gyr, acc, mag, motion.q, mv, pos, meta)


def attached_magnet(rng: np.random.Generator, variant: str, duration_s: float) -> Raw:
    """A magnet on the board, absent, then present (30–75 % of the trial), then removed."""
    fs = 100.0
    path = Path(fs, start_pose(rng))
    path.rest(initial_rest(duration_s))
    wander(path, rng, duration_s - 1.0)
    path.rest(1.0)
    motion, pos = path.build()
    d = float(np.exp(rng.uniform(np.log(0.01), np.log(0.05))))
    moment = unit(rng) * rng.uniform(2e-3, 1e-2)
    hard = dist.body_magnet_offset(moment, unit(rng), d)
    a = rng.normal(size=(3, 3)) * 0.03
    soft = (a + a.T) / 2
    t = motion.t
    on = (0.3 * t[-1], 0.75 * t[-1])
    w = dist.presence_window(t, [on], ramp_s=0.3)
    rot = matrix_from_quaternion(motion.q)
    b_body = np.einsum("nji,j->ni", rot, EARTH_FIELD)
    models = sensor_model(rng, variant, fs)
    r = read(rng, motion, models, mag_body=dist.distorted_body_field(b_body, hard, soft, w))
    meta = {
        "distance_m": d,
        "moment_A_m2": moment.tolist(),
        "hard_iron_uT": hard.tolist(),
        "hard_iron_norm_uT": float(np.linalg.norm(hard)),
        "soft_iron": soft.tolist(),
        "present_s": list(on),
        "disturbed": w > 0.01,
    }
    return finish(path, motion, pos, r, meta)


def room_magnet(rng: np.random.Generator, variant: str, duration_s: float) -> Raw:
    """Passes at 5–50 cm by a magnet fixed in the room, with rests (5–10 s) far from it."""
    fs = 100.0
    half = 0.6  # m: each pass runs from 0.6 m before to 0.6 m after the closest point
    moment = unit(rng) * rng.uniform(0.5, 2.0)
    closest: list[float] = []

    def pass_points() -> tuple[Array, Array]:
        u, nrm = unit(rng), unit(rng)
        nrm = nrm - (nrm @ u) * u
        dmin = rng.uniform(0.05, 0.5)
        closest.append(dmin)
        c = dmin * nrm / np.linalg.norm(nrm)
        return c - half * u, c + half * u

    a0, b0 = pass_points()
    path = Path(fs, start_pose(rng), a0)
    path.rest(initial_rest(duration_s))
    lo, hi = rests(duration_s)
    first = True
    while first or path.t < duration_s - 4.0:
        if not first:
            a0, b0 = pass_points()
            path.turn(unit(rng), np.deg2rad(rng.uniform(-90, 90)), rng.uniform(1.5, 3.0), a0)
        ang = np.deg2rad(rng.uniform(30, 120)) * rng.choice([-1, 1])
        path.turn(unit(rng), ang, rng.uniform(2.0, 4.0), b0, kind="pass")
        path.rest(rng.uniform(lo, hi))
        first = False
    motion, pos = path.build()
    b_e = EARTH_FIELD + dist.earth_dipole_field(moment, np.zeros(3), pos)
    r = read(rng, motion, sensor_model(rng, variant, fs), mag_earth=b_e)
    dev = np.linalg.norm(b_e - EARTH_FIELD, axis=1)
    meta = {
        "moment_A_m2": moment.tolist(),
        "magnet_position_m": [0.0, 0.0, 0.0],
        "closest_m": closest[: len([s for s in path.segments if s[0] == "pass"])],
        "max_disturbance_uT": float(dev.max()),
        "disturbed": dev > 2.0,
    }
    return finish(path, motion, pos, r, meta)


def office_field(rng: np.random.Generator, variant: str, duration_s: float) -> Raw:
    """Moving within a 1 m cube in a field with a 2–6 µT/m gradient and two far dipoles."""
    fs = 100.0
    path = Path(fs, start_pose(rng))
    path.rest(initial_rest(duration_s))
    wander(path, rng, duration_s - 1.0, turn_s=(1.5, 3.0), pause_s=(0.0, 2.0), box=1.0)
    path.rest(1.0)
    motion, pos = path.build()
    grad = dist.random_gradient(rng, rng.uniform(2.0, 6.0))
    b_e = dist.gradient_field(pos, EARTH_FIELD, grad)
    sources = []
    for _ in range(2):
        where = unit(rng) * rng.uniform(2.0, 3.0)
        m = unit(rng) * rng.uniform(0.1, 0.4)
        sources.append({"position_m": where.tolist(), "moment_A_m2": m.tolist()})
        b_e = b_e + dist.earth_dipole_field(m, where, pos) - dist.dipole_field(m, -where)
    r = read(rng, motion, sensor_model(rng, variant, fs), mag_earth=b_e)
    dev = np.linalg.norm(b_e - EARTH_FIELD, axis=1)
    meta = {
        "gradient_uT_m": grad.tolist(),
        "far_dipoles": sources,
        "max_disturbance_uT": float(dev.max()),
        "disturbed": np.ones(len(dev), dtype=bool),
    }
    return finish(path, motion, pos, r, meta)


def tapping(rng: np.random.Generator, variant: str, duration_s: float) -> Raw:
    """Finger taps (3–8 ms, 2–10 g, about the body z axis) while turning slowly and holding."""
    fs = 285.7
    path = Path(fs, start_pose(rng))
    path.rest(initial_rest(duration_s))
    wander(path, rng, duration_s - 1.0, angle_deg=(20, 90), turn_s=(1.5, 3.0), pause_s=(1, 3))
    path.rest(1.0)
    motion, pos = path.build()
    t0, t1 = initial_rest(duration_s) + 0.5, duration_s - 1.5
    k = max(int(rng.poisson(1.5 * (t1 - t0))), 1)
    starts = np.sort(rng.uniform(t0, t1, k))
    peaks = rng.uniform(2.0, 10.0, k) * GRAVITY
    widths = rng.uniform(3e-3, 8e-3, k)
    dirs = np.array([[0, 0, -1.0]]) + 0.25 * rng.normal(size=(k, 3))
    acc_tap = dist.tap_signal(motion.t, starts, peaks, widths, dirs)
    gyr_tap = dist.tap_signal(
        motion.t, starts, rng.uniform(0.05, 0.5, k), widths, rng.normal(size=(k, 3))
    )
    models = sensor_model(rng, variant, fs, accel_range_g=16.0)
    r = read(rng, motion, models, acc_extra=acc_tap, gyr_extra=gyr_tap)
    meta = {
        "tap_starts_s": starts.tolist(),
        "tap_peaks_m_s2": peaks.tolist(),
        "tap_widths_s": widths.tolist(),
        "gyro_transient": "shock response, not a rotation",
        "disturbed": np.linalg.norm(acc_tap, axis=1) > 0,
    }
    return finish(path, motion, pos, r, meta)


def vibration(rng: np.random.Generator, variant: str, duration_s: float) -> Raw:
    """A 150–250 Hz vibration motor in bursts, point-sampled at 100 Hz (aliased)."""
    fs = 100.0
    path = Path(fs, start_pose(rng))
    path.rest(initial_rest(duration_s))
    wander(path, rng, duration_s - 1.0, angle_deg=(30, 120), turn_s=(1.5, 3.0), pause_s=(0, 2))
    path.rest(1.0)
    motion, pos = path.build()
    f = rng.uniform(150.0, 250.0)
    t = motion.t
    on = np.zeros(len(t))
    tt = initial_rest(duration_s) + 0.5
    while tt < t[-1] - 1.0:
        dur = rng.uniform(0.3, 1.5)
        on[(t >= tt) & (t < tt + dur)] = 1.0
        tt += dur + rng.uniform(0.2, 1.0)
    amp_a = np.r_[rng.uniform(2.0, 6.0, 2), rng.uniform(0.2, 1.0)]
    amp_g = np.r_[rng.uniform(0.02, 0.1, 2), rng.uniform(0.005, 0.02)]
    ph = rng.uniform(0, 2 * np.pi)
    acc_v = dist.vibration_signal(t, f, amp_a, phase=ph, on=on)
    gyr_v = dist.vibration_signal(t, f, amp_g, phase=ph + 0.3, on=on)
    r = read(rng, motion, sensor_model(rng, variant, fs), acc_extra=acc_v, gyr_extra=gyr_v)
    meta = {
        "frequency_hz": f,
        "aliased_hz": dist.aliased_frequency(f, fs),
        "acc_amplitude_m_s2": amp_a.tolist(),
        "gyr_amplitude_rad_s": amp_g.tolist(),
        "disturbed": on > 0,
    }
    return finish(path, motion, pos, r, meta)


def fast_rotation(rng: np.random.Generator, variant: str, duration_s: float) -> Raw:
    """Turns peaking at 600–1500 °/s; gyro scale error 0.5–1 % and ≈ 0.3° misalignment."""
    fs = 285.7
    path = Path(fs, start_pose(rng))
    path.rest(initial_rest(duration_s))
    lo, hi = rests(duration_s)
    while path.t < duration_s - 1.0:
        t_turn = rng.uniform(0.4, 1.2)
        peak = np.deg2rad(rng.uniform(600.0, 1500.0))
        path.turn(unit(rng), peak * t_turn / 2 * rng.choice([-1, 1]), t_turn, kind="fast")
        path.rest(rng.uniform(0.5, 2.0) if rng.uniform() < 0.8 else rng.uniform(lo, hi))
    motion, pos = path.build()
    g, a, m, meta_s = sensor_model(rng, variant, fs, gyro_range_deg_s=2000.0)
    scale = 1.0 + rng.uniform(0.005, 0.01, 3) * rng.choice([-1, 1], 3)
    mis = rng.uniform(-0.006, 0.006, 3)
    g = g.with_(scale=scale, misalignment=misalignment_matrix(mis))
    meta_s["gyr"] = {**meta_s["gyr"], "scale": scale.tolist(), "misalignment_rad": mis.tolist()}
    r = read(rng, motion, (g, a, m, meta_s))
    rate = np.linalg.norm(motion.gyr, axis=1)
    meta = {"max_rate_deg_s": float(np.degrees(rate.max())), "disturbed": rate > np.deg2rad(300)}
    return finish(path, motion, pos, r, meta)


def rest(rng: np.random.Generator, variant: str, duration_s: float) -> Raw:
    """Moderate turns (60–180° in 1–3 s) with rests of 5–10 s between them."""
    fs = 100.0
    path = Path(fs, start_pose(rng))
    path.rest(initial_rest(duration_s))
    lo, hi = rests(duration_s)
    while path.t < duration_s - 1.0 - hi:
        wander(path, rng, path.t + 4.0, angle_deg=(60, 180), pause_s=(0, 0))
        path.rest(rng.uniform(lo, hi))
    motion, pos = path.build()
    r = read(rng, motion, sensor_model(rng, variant, fs))
    meta = {"disturbed": path.mask("rest")}
    return finish(path, motion, pos, r, meta)


def pendulum(rng: np.random.Generator, variant: str, duration_s: float, stale: bool) -> Raw:
    """A damped pendulum, IMU 0.3–1 m from the pivot, released from 30–70° after a rest.

    ``stale``: a sample-and-hold logger at 200 Hz, each gyro sample held 20 ms (4 samples) and
    each accelerometer sample 40 ms (8 samples).
    """
    fs = 200.0
    length = rng.uniform(0.3, 1.0)
    amp = np.deg2rad(rng.uniform(30.0, 70.0))
    mount = quaternion_from_rotvec(unit(rng) * rng.uniform(0, np.pi))
    t_rest = initial_rest(duration_s)
    swing, lever, theta = dist.pendulum_motion(
        length,
        amp,
        duration_s - t_rest,
        fs,
        damping=0.02,
        q_mount=mount,
        azimuth=rng.uniform(-np.pi, np.pi),
    )
    path = Path(fs, swing.q[0])
    path.rest(t_rest)
    path._add("swing", swing, np.zeros((len(swing.t), 3)))
    motion, _ = path.build()
    pos = np.einsum("nij,j->ni", matrix_from_quaternion(motion.q), lever)
    models = sensor_model(rng, variant, fs, gyro_range_deg_s=1000.0, accel_range_g=8.0)
    gyr, acc, mag, sm = read(rng, motion, models, lever_arm=lever)
    meta: dict[str, Any] = {
        "length_m": length,
        "amplitude_rad": float(amp),
        "damping_1_s": 0.02,
        "lever_arm_m": lever.tolist(),
        "max_rate_deg_s": float(np.degrees(np.abs(motion.gyr).max())),
        "disturbed": path.mask("swing"),
    }
    if stale:
        og, oa = int(rng.integers(0, 4)), int(rng.integers(0, 8))
        gyr, acc = dist.sample_and_hold(gyr, 4, og), dist.sample_and_hold(acc, 8, oa)
        meta["hold_samples"] = {"gyr": 4, "acc": 8, "mag": 1}
    return finish(path, motion, pos, (gyr, acc, mag, sm), meta)
