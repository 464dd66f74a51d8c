"""Three-axis attitude control: kernels against scipy/NumPy, PD and LQR against closed forms."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import control
from poise.control._attitude_kernels import (
    lqr_apply_impl,
    lqr_error_state_impl,
    pd_torque_impl,
    quat_error_impl,
)
from poise.control.attitude3d import (
    AttitudeLqr,
    QuaternionPD,
    double_integrator_lqr_gain,
    gains_from_bandwidth,
)
from poise.plants import (
    AirBearingParams,
    AirBearingPlatform,
    WheelArray,
    WheelSpec,
    cubesat_platform,
    cubesat_platform_params,
)
from poise.plants.base import ParameterError


def _scipy(q: np.ndarray) -> Rotation:
    return Rotation.from_quat([q[1], q[2], q[3], q[0]])


def _wxyz(r: Rotation) -> np.ndarray:
    x, y, z, w = r.as_quat()
    return np.array([w, x, y, z])


def _platform(inertia=(0.09, 0.11, 0.14), com=(0.0, 0.0, 0.0), wheels="orthogonal"):
    spec = WheelSpec(inertia=2e-5, torque_limit=4e-3, speed_limit=628.0)
    arr = WheelArray.orthogonal(spec) if wheels == "orthogonal" else WheelArray.pyramid(spec)
    return AirBearingPlatform(
        AirBearingParams(inertia=np.asarray(inertia, float), mass=6.0, com_offset=com, wheels=arr)
    )


def test_quat_error_is_the_body_rotation_vector_of_q_ref_inverse_q() -> None:
    rng = np.random.default_rng(1)
    for _ in range(50):
        q_ref = _wxyz(Rotation.random(random_state=rng))
        dtheta = rng.normal(size=3)
        dtheta *= rng.uniform(0.0, 3.1) / np.linalg.norm(dtheta)
        # q = q_ref ⊗ exp(δθ/2) in scipy's composition: body-frame increment applied on the right
        q = _wxyz(_scipy(q_ref) * Rotation.from_rotvec(dtheta))
        for sign in (1.0, -1.0):  # q and −q are one attitude
            got = quat_error_impl(sign * q, q_ref)
            np.testing.assert_allclose(got, dtheta, atol=1e-10)


def test_quat_error_takes_the_short_way() -> None:
    q_ref = np.array([1.0, 0.0, 0.0, 0.0])
    a = math.radians(270.0)  # 270° about z is −90° the short way
    q = np.array([math.cos(a / 2), 0.0, 0.0, math.sin(a / 2)])
    np.testing.assert_allclose(quat_error_impl(q, q_ref), [0.0, 0.0, -math.pi / 2], atol=1e-12)


def test_pd_torque_kernel_against_numpy() -> None:
    rng = np.random.default_rng(2)
    jt = np.array([[0.09, 0.001, -0.002], [0.001, 0.11, 0.0015], [-0.002, 0.0015, 0.14]])
    kp, kd = rng.uniform(0.01, 0.1, 3), rng.uniform(0.01, 0.1, 3)
    for _ in range(20):
        q_ref = _wxyz(Rotation.random(random_state=rng))
        q = _wxyz(_scipy(q_ref) * Rotation.from_rotvec(rng.normal(scale=0.3, size=3)))
        w, w_ref, a_ref, h = (rng.normal(scale=0.1, size=3) for _ in range(4))
        out = np.empty(3)
        pd_torque_impl(q, w, q_ref, w_ref, a_ref, h, jt, kp, kd, out)
        d = _scipy(q_ref).inv() * _scipy(q)  # δq: body frame → reference frame
        wr, ar = d.inv().apply(w_ref), d.inv().apply(a_ref)
        expect = -kp * d.as_rotvec() - kd * (w - wr) + np.cross(w, jt @ w + h) + jt @ ar
        np.testing.assert_allclose(out, expect, rtol=1e-12, atol=1e-15)


def test_gains_from_bandwidth_place_the_poles() -> None:
    j = np.diag([0.09, 0.11, 0.14])
    kp, kd = gains_from_bandwidth(j, [0.5, 0.8, 1.0], 0.7)
    for i, wn in enumerate([0.5, 0.8, 1.0]):
        poles = control.tf([1.0], [j[i, i], kd[i], kp[i]]).poles()
        np.testing.assert_allclose(np.abs(poles), wn, rtol=1e-12)
        np.testing.assert_allclose(-poles.real / np.abs(poles), 0.7, rtol=1e-12)
    with pytest.raises(ParameterError):
        gains_from_bandwidth(j, -1.0)


def test_pd_small_error_follows_the_second_order_closed_form() -> None:
    """1° about x from rest, no gravity: θ(t) = θ₀ e^{−ζω t}(cos ω_d t + ζ/√(1−ζ²) sin ω_d t)."""
    pl = _platform()
    iw = 2e-5
    js = 0.09 - iw  # the body axis sees the reduced inertia J_s
    wn_design, zeta_design = 0.8, 0.5
    pd = QuaternionPD.from_bandwidth(pl, wn_design, zeta_design)
    kp, kd = pd.kp[0], pd.kd[0]
    wn, zeta = math.sqrt(kp / js), kd / (2.0 * math.sqrt(kp * js))
    th0 = math.radians(1.0)
    x = pl.initial_state(q=[math.cos(th0 / 2), math.sin(th0 / 2), 0.0, 0.0])
    dt, worst = 0.01, 0.0
    for k in range(1, 801):
        c = pd.command(x)
        # the command is exactly what distribute() gives
        np.testing.assert_allclose(
            c.wheel_command, pl.params.wheels.distribute(c.body_torque), atol=1e-15
        )
        x = pl.step(x, dt, c.wheel_torque, substeps=2)
        if k % 10 == 0:
            t = k * dt
            wd = wn * math.sqrt(1 - zeta**2)
            # zero-order hold at 100 Hz: compare with a 2 % of θ₀ band
            th = (
                th0
                * math.exp(-zeta * wn * t)
                * (math.cos(wd * t) + zeta / math.sqrt(1 - zeta**2) * math.sin(wd * t))
            )
            worst = max(worst, abs(quat_error_impl(x[:4], np.array([1.0, 0, 0, 0]))[0] - th))
    assert worst < 0.02 * th0


def test_lqr_matches_the_double_integrator_closed_form_per_axis() -> None:
    """Diagonal J, no gravity, orthogonal wheels: K = −[√(q/r), √(2I√(q/r) + q_ω/r)] per axis."""
    j = (0.09, 0.11, 0.14)
    pl = _platform(inertia=j)
    att, rate = math.radians(3.0), math.radians(2.0)
    c = AttitudeLqr(pl, attitude_max=att, rate_max=rate)
    r = 1.0 / 4e-3**2
    for i in range(3):
        k = double_integrator_lqr_gain(j[i] - 2e-5, 1 / att**2, 1 / rate**2, r)
        # the body torque is −τ_m, so the wheel gain is the negative
        np.testing.assert_allclose(-c.K[i, [i, 3 + i]], k, rtol=1e-8)
        others = [m for m in range(6) if m not in (i, 3 + i)]
        np.testing.assert_allclose(c.K[i, others], 0.0, atol=1e-9 * np.abs(k).max())
    np.testing.assert_allclose(c.K[:, 6:], 0.0, atol=1e-12)  # three wheels: no null space


@pytest.mark.parametrize("wheels", ["orthogonal", "pyramid", "3+1"])
def test_lqr_on_the_preset_is_stable_and_leaves_only_the_momentum(wheels: str) -> None:
    pl = cubesat_platform(wheels)
    c = AttitudeLqr(pl)
    n = pl.n_wheels
    assert c.K.shape == (n, 6 + n)
    red = c.reduction
    a_z, b_z = red.P @ c.A_full @ red.E, red.P @ c.B_full
    assert np.linalg.matrix_rank(control.ctrb(a_z, b_z)) == a_z.shape[0]
    cl = control.ss(a_z - b_z @ c.design.K, b_z, np.eye(a_z.shape[0]), 0)
    assert np.all(cl.poles().real < -0.1)
    full = np.sort(c.full_closed_loop_poles.real)
    # all stable but one: the vertical momentum, which no wheel and no gravity torque moves
    assert np.all(full[:-1] < -1e-3) and abs(full[-1]) < 1e-9


def test_lqr_full_closed_loop_is_reduced_plus_momentum_modes_without_gravity() -> None:
    pl = _platform(
        inertia=[[0.09, 0.0012, -0.0008], [0.0012, 0.11, 0.0015], [-0.0008, 0.0015, 0.14]],
        wheels="pyramid",
    )
    c = AttitudeLqr(pl)
    full = np.sort_complex(c.full_closed_loop_poles)
    zero = np.abs(full) < 1e-9
    assert zero.sum() == 3  # H = Jω + A I_w Ω: three conserved combinations
    np.testing.assert_allclose(
        np.sort_complex(full[~zero]), np.sort_complex(c.closed_loop_poles), rtol=1e-7
    )


def test_lqr_kernels_against_numpy() -> None:
    rng = np.random.default_rng(3)
    x = np.concatenate(
        [_wxyz(Rotation.random(random_state=rng)), rng.normal(size=3), rng.normal(size=4) * 100]
    )
    q_ref = _wxyz(Rotation.random(random_state=rng))
    w_ref, s_ref = rng.normal(size=3), rng.normal(size=4)
    err = np.empty(10)
    lqr_error_state_impl(x, q_ref, w_ref, s_ref, err)
    d = _scipy(q_ref).inv() * _scipy(x[:4])
    np.testing.assert_allclose(err[:3], d.as_rotvec(), atol=1e-12)
    np.testing.assert_allclose(err[3:6], x[4:7] - d.inv().apply(w_ref), atol=1e-12)
    np.testing.assert_allclose(err[6:], x[7:] - s_ref, atol=1e-12)
    k = rng.normal(size=(4, 10))
    u = np.empty(4)
    lqr_apply_impl(k, err, u)
    np.testing.assert_allclose(u, -k @ err, rtol=1e-12)


def test_lqr_regulates_the_nonlinear_preset() -> None:
    """Balanced in x, y: an offset there is a steady gravity torque, which leaves an error."""
    pl = AirBearingPlatform(cubesat_platform_params("pyramid", com_offset=(0.0, 0.0, -20e-6)))
    c = AttitudeLqr(pl)
    q = _wxyz(Rotation.from_rotvec(np.radians([3.0, -2.0, 5.0])))
    x = pl.initial_state(q=q)
    for _ in range(1500):  # 15 s at 100 Hz
        x = pl.step(x, 0.01, c.command(x).wheel_torque)
    assert np.degrees(np.linalg.norm(quat_error_impl(x[:4], np.array([1.0, 0, 0, 0])))) < 0.05
    assert np.linalg.norm(x[4:7]) < 1e-4


def test_bad_inputs_raise() -> None:
    pl = cubesat_platform()
    with pytest.raises(ParameterError):
        QuaternionPD(pl, [0.1, 0.1, -0.1], [0.1, 0.1, 0.1])
    pd = QuaternionPD.from_bandwidth(pl, 0.5)
    from poise.errors import InputShapeError

    with pytest.raises(InputShapeError):
        pd.command(np.zeros(9))
    with pytest.raises(InputShapeError):
        pd.command(pl.initial_state(), q_ref=[2.0, 0, 0, 0])
    with pytest.raises(TypeError):
        AttitudeLqr("platform")  # type: ignore[arg-type]
