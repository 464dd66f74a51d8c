r"""Gyroscope integration (thesis 3.11–3.20) and non-commutativity (3.17).

The reference motion is *coning*: ``q(t) = qz(Ωt) ⊗ qx(β) ⊗ qz(−Ωt)``, the body z axis
circling the Earth z axis at tilt β. With ``A = qz(Ωt)``, ``B = qx(β)`` and
``Ȧ = ½ (0, Ω e_z) ⊗ A``, ``q̇ = ½ A ((0, Ωe_z) B − B (0, Ωe_z)) A*``, so the body rate
``ω = 2 vec(q* ⊗ q̇) = Ω Rz(Ωt) (Rx(−β) e_z − e_z)``, i.e.

    ω(t) = Ω (−sin β sin Ωt,  sin β cos Ωt,  cos β − 1),

a rate of constant magnitude whose axis turns in the body frame: the classic case where
rotations about successive axes do not commute. ``test_coning_rate_is_the_derivative`` checks
this derivation by finite differences.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from poise.errors import (
    DegenerateInputError,
    GimbalLockWarning,
    InputShapeError,
    NonFiniteInputError,
    NotUnitQuaternionError,
    PoiseError,
)
from poise.rotation import (
    IntegrationMethod,
    commutation_defect,
    commutation_defect_leading_order,
    integrate_dcm,
    integrate_euler_naive,
    integrate_euler_rates,
    integrate_gyro,
    integrate_quaternion,
    matrix_from_quaternion,
    naive_increment_error,
    quat_conjugate,
    quat_distance,
    quat_multiply,
    quaternion_from_axis_angle,
    quaternion_from_scipy,
    rotvec_from_quaternion,
    skew,
)
from tests.conftest import random_unit_quaternions

OMEGA = 2.0  # coning rate (rad/s)
BETA = 0.3  # coning half-angle (rad)
T_END = 10.0  # s


def coning_quat(t: np.ndarray) -> np.ndarray:
    """Analytic coning orientation ``qz(Ωt) ⊗ qx(β) ⊗ qz(−Ωt)``, shape (N, 4)."""
    t = np.atleast_1d(t)
    a = quaternion_from_axis_angle([0.0, 0.0, 1.0], OMEGA * t)
    b = quaternion_from_axis_angle([1.0, 0.0, 0.0], BETA)
    return quat_multiply(quat_multiply(a, b), quat_conjugate(a))


def coning_rate(t: np.ndarray) -> np.ndarray:
    """Analytic body rate of the coning motion (rad/s), shape (N, 3)."""
    sb, cb = np.sin(BETA), np.cos(BETA)
    return OMEGA * np.stack(
        [-sb * np.sin(OMEGA * t), sb * np.cos(OMEGA * t), np.full_like(t, cb - 1.0)], axis=1
    )


def delta_angle_rates(q: np.ndarray, dt: np.ndarray | float) -> np.ndarray:
    """Rates that reproduce the steps ``q[k] → q[k+1]`` exactly: rotvec(q_k* ⊗ q_{k+1}) / dt."""
    rv = rotvec_from_quaternion(quat_multiply(quat_conjugate(q[:-1]), q[1:]))
    return rv / np.reshape(dt, (-1, 1))


def coning_inputs(dt: float, sampling: str) -> tuple[np.ndarray, np.ndarray]:
    """(gyr, truth after each step) over ``T_END`` for one way of sampling the rate."""
    n = round(T_END / dt)
    t = np.arange(n + 1) * dt
    q = coning_quat(t)
    if sampling == "delta":
        gyr = delta_angle_rates(q, dt)
    elif sampling == "start":
        gyr = coning_rate(t[:-1])
    else:  # midpoint
        gyr = coning_rate(t[:-1] + 0.5 * dt)
    return gyr, q


def loglog_slope(dts: list[float], errs: list[float]) -> float:
    return float(np.polyfit(np.log(dts), np.log(errs), 1)[0])


def scipy_cumulative(gyr: np.ndarray, dt: np.ndarray, q0: np.ndarray) -> np.ndarray:
    """Independent reference: compose ``Rotation.from_rotvec(ω dt)`` one sample at a time."""
    r = Rotation.from_quat(q0[[1, 2, 3, 0]])
    steps = Rotation.from_rotvec(gyr * dt[:, None])
    out = np.empty((len(gyr), 4))
    for k in range(len(gyr)):
        r = r * steps[k]
        out[k] = quaternion_from_scipy(r)
    return out


# --------------------------------------------------------------------------------------------
# the reference motion and the exact method
# --------------------------------------------------------------------------------------------
def test_coning_rate_is_the_derivative() -> None:
    t = np.linspace(0.0, 3.0, 13)
    h = 1e-6
    qdot = (coning_quat(t + h) - coning_quat(t - h)) / (2 * h)
    w = 2.0 * quat_multiply(quat_conjugate(coning_quat(t)), qdot)
    np.testing.assert_allclose(w[:, 0], 0.0, atol=1e-9)
    np.testing.assert_allclose(w[:, 1:], coning_rate(t), atol=1e-8)


def test_exact_method_reproduces_coning_from_delta_angles() -> None:
    """Delta-angle input makes the exact integrator reproduce the analytic motion.

    The exact method is exact for a rate held constant over each step. Feeding it
    ``ω_k = rotvec(q(t_k)* ⊗ q(t_{k+1})) / dt`` — the constant rate that turns ``q(t_k)`` into
    ``q(t_{k+1})`` over the step, which is what a delta-angle (coning-compensated) IMU reports —
    makes every step exact, so only rounding separates the result from ``q(t)``. Feeding it
    instantaneous rates instead measures how well those samples represent the motion, not the
    integrator (see the next tests).
    """
    gyr, q = coning_inputs(0.01, "delta")  # 10 s at 100 Hz
    out = integrate_quaternion(gyr, 0.01, q[0])
    assert out.shape == (1000, 4)
    assert quat_distance(out, q[1:]).max() < 1e-9
    # out[k] is the orientation at t_k + dt: the first row is one step in, not q0
    assert quat_distance(out[0], q[1]) < 1e-12 < quat_distance(out[0], q[0])


def test_exact_method_reproduces_coning_with_jittered_steps() -> None:
    rng = np.random.default_rng(11)
    dt = 0.01 * (1.0 + 0.3 * rng.uniform(-1.0, 1.0, size=1000))
    t = np.concatenate([[0.0], np.cumsum(dt)])
    q = coning_quat(t)
    out = integrate_quaternion(delta_angle_rates(q, dt), dt, q[0])
    assert quat_distance(out, q[1:]).max() < 1e-9
    # a constant dt would be wrong here by far more than rounding
    wrong = integrate_quaternion(delta_angle_rates(q, dt), 0.01, q[0])
    assert quat_distance(wrong, q[1:]).max() > 1e-3


def test_exact_method_with_midpoint_rates_is_second_order() -> None:
    """Instantaneous rates at step midpoints: error small, falling as dt² (midpoint rule)."""
    dts = [0.02, 0.01, 0.005]
    errs = []
    for dt in dts:
        gyr, q = coning_inputs(dt, "midpoint")
        errs.append(quat_distance(integrate_quaternion(gyr, dt, q[0]), q[1:]).max())
    assert errs[1] < 1e-4  # 100 Hz
    assert 1.9 < loglog_slope(dts, errs) < 2.1


@pytest.mark.parametrize("scale, dt_scale", [(1.0, 0.01), (5.0, 0.1)])
def test_exact_matches_scipy(scale: float, dt_scale: float) -> None:
    """Random rates (steps up to ~1.5 rad in the second case), jittered and constant dt."""
    rng = np.random.default_rng(7)
    gyr = scale * rng.normal(size=(800, 3))
    dt = dt_scale * rng.uniform(0.5, 1.5, size=800)
    q0 = random_unit_quaternions(rng, 1)[0]
    ref = scipy_cumulative(gyr, dt, q0)
    out = integrate_quaternion(gyr, dt, q0)
    assert quat_distance(out, ref).max() < 1e-12
    out_c = integrate_quaternion(gyr, dt_scale, q0)
    ref_c = scipy_cumulative(gyr, np.full(800, dt_scale), q0)
    assert quat_distance(out_c, ref_c).max() < 1e-12
    np.testing.assert_allclose(np.linalg.norm(out, axis=1), 1.0, atol=1e-14)


def test_split_run_equals_full_run() -> None:
    rng = np.random.default_rng(3)
    gyr = rng.normal(size=(600, 3))
    # not NAIVE_EULER: its result depends on the Euler triple, not only on the rotation
    for method in [m for m in IntegrationMethod if m is not IntegrationMethod.NAIVE_EULER]:
        full = integrate_gyro(gyr, 0.01, method=method)
        first = integrate_gyro(gyr[:250], 0.01, method=method)
        second = integrate_gyro(gyr[250:], 0.01, first[-1], method=method)
        tol = 1e-12 if method is not IntegrationMethod.EULER_RATES else 1e-9
        assert quat_distance(second, full[250:]).max() < tol, method


# --------------------------------------------------------------------------------------------
# orders of convergence
# --------------------------------------------------------------------------------------------
DTS = [0.02, 0.01, 0.005, 0.0025]


@pytest.mark.parametrize(
    "method",
    [
        IntegrationMethod.EULER_RATES,
        IntegrationMethod.DCM,
        IntegrationMethod.QUATERNION_FIRST_ORDER,
        IntegrationMethod.QUATERNION_EXACT,
    ],
)
def test_sampled_rate_gives_first_order_convergence(method: IntegrationMethod) -> None:
    """Rate sampled at each step's start, held over the step (the thesis's setting).

    Every method's global error then falls as dt¹ — for the exact method too, because the
    piecewise-constant input itself is a first-order approximation of ω(t).
    """
    errs = []
    for dt in DTS:
        gyr, q = coning_inputs(dt, "start")
        errs.append(quat_distance(integrate_gyro(gyr, dt, q[0], method=method), q[1:]).max())
    assert 0.85 < loglog_slope(DTS, errs) < 1.15
    assert errs[1] < 0.02  # 100 Hz


@pytest.mark.parametrize(
    "method, order",
    [
        (IntegrationMethod.EULER_RATES, 1.0),
        (IntegrationMethod.DCM, 2.0),
        (IntegrationMethod.QUATERNION_FIRST_ORDER, 2.0),
    ],
)
def test_method_order_on_exact_step_input(method: IntegrationMethod, order: float) -> None:
    """Delta-angle input isolates each method's own discretisation error.

    Forward Euler on the Euler-angle ODE is first order. The normalised first-order quaternion
    step and the re-orthonormalised DCM step are each a rotation about the right axis by
    ``2 atan(|a|/2)`` and ``atan(|a|)`` instead of ``|a| = |ω| dt`` (see the closed-form tests
    below): angle errors O(|a|³) per step, so they converge as dt², one order better than
    their name suggests.
    """
    errs = []
    for dt in DTS:
        gyr, q = coning_inputs(dt, "delta")
        errs.append(quat_distance(integrate_gyro(gyr, dt, q[0], method=method), q[1:]).max())
    assert abs(loglog_slope(DTS, errs) - order) < 0.15


def test_dcm_without_reorthonormalisation_is_first_order() -> None:
    errs = []
    for dt in DTS:
        gyr, q = coning_inputs(dt, "delta")
        r = integrate_dcm(gyr, dt, matrix_from_quaternion(q[0]), reorthonormalize_every=0)
        errs.append(np.abs(r - matrix_from_quaternion(q[1:])).max())
    assert 0.85 < loglog_slope(DTS, errs) < 1.15


def test_naive_euler_does_not_converge_on_coning() -> None:
    errs = []
    for dt in [0.01, 0.001]:
        gyr, q = coning_inputs(dt, "delta")
        out = integrate_gyro(gyr, dt, q[0], method=IntegrationMethod.NAIVE_EULER)
        errs.append(quat_distance(out, q[1:]).max())
    assert min(errs) > 0.5  # O(1) rad, whatever the step
    assert abs(errs[0] - errs[1]) < 0.01 * errs[0]


@pytest.mark.parametrize("axis", [0, 1, 2])
def test_euler_methods_are_exact_about_a_single_axis(axis: int) -> None:
    """From level, a turn about one body axis is one Euler angle: (3.11) is then exact."""
    rng = np.random.default_rng(5 + axis)
    gyr = np.zeros((500, 3))
    gyr[:, axis] = rng.normal(scale=2.0, size=500)
    dt = 0.01 * rng.uniform(0.8, 1.2, size=500)
    exact = integrate_quaternion(gyr, dt)
    for method in (IntegrationMethod.NAIVE_EULER, IntegrationMethod.EULER_RATES):
        assert quat_distance(integrate_gyro(gyr, dt, method=method), exact).max() < 1e-12
    angles = integrate_euler_naive(gyr, dt)
    np.testing.assert_allclose(angles[:, 2 - axis], np.cumsum(gyr[:, axis] * dt), atol=1e-12)
    np.testing.assert_allclose(np.delete(angles, 2 - axis, axis=1), 0.0, atol=0.0)


# --------------------------------------------------------------------------------------------
# closed forms of the first-order steps
# --------------------------------------------------------------------------------------------
def test_first_order_steps_are_rotations_by_a_shorter_angle() -> None:
    w = np.array([0.4, -1.1, 0.7])
    dt = 0.05
    a = np.linalg.norm(w) * dt
    k = np.arange(1, 201)
    axis = w / np.linalg.norm(w)
    q_fo = integrate_quaternion(np.tile(w, (200, 1)), dt, method="first_order")
    expected = quaternion_from_axis_angle(axis, k * 2.0 * np.arctan(a / 2.0))
    assert quat_distance(q_fo, expected).max() < 1e-12
    r = integrate_dcm(np.tile(w, (200, 1)), dt)
    expected_r = matrix_from_quaternion(quaternion_from_axis_angle(axis, k * np.arctan(a)))
    np.testing.assert_allclose(r, expected_r, atol=1e-12)


def test_dcm_closed_form_equals_the_first_order_step_with_newton_polar() -> None:
    """Every-step re-orthonormalisation runs in closed form; it equals (3.19) + polar factor."""
    from poise.rotation._kinematics_kernels import _dcm_impl

    rng = np.random.default_rng(21)
    gyr = rng.normal(0.0, 2.0, (3000, 3))
    r0 = matrix_from_quaternion(random_unit_quaternions(rng, 1)[0])
    for dt in (0.002, np.full(3000, 0.05), rng.uniform(0.001, 0.2, 3000)):
        d = np.atleast_1d(np.asarray(dt, dtype=np.float64))
        fast = integrate_dcm(gyr, dt, r0)
        slow = _dcm_impl(gyr, d, r0, 1)
        np.testing.assert_allclose(fast, slow, rtol=0, atol=1e-13)


def test_dcm_orthonormality() -> None:
    rng = np.random.default_rng(9)
    gyr = rng.normal(scale=1.5, size=(1000, 3))  # 10 s at 100 Hz
    eye = np.eye(3)
    r = integrate_dcm(gyr, 0.01)
    assert np.abs(r @ np.swapaxes(r, 1, 2) - eye).max() < 1e-12
    assert np.abs(np.linalg.det(r) - 1.0).max() < 1e-12
    drift = integrate_dcm(gyr, 0.01, reorthonormalize_every=0)
    err = np.abs(drift @ np.swapaxes(drift, 1, 2) - eye).max(axis=(1, 2))
    assert err[-1] > 1e-2  # grows by about (|ω| dt)² per step
    assert err[99] < err[999]
    every10 = integrate_dcm(gyr, 0.01, reorthonormalize_every=10)
    at = every10[9::10]
    assert np.abs(at @ np.swapaxes(at, 1, 2) - eye).max() < 1e-12
    assert np.abs(every10 @ np.swapaxes(every10, 1, 2) - eye).max() > 1e-6


def test_dcm_matches_quaternion_methods_from_an_initial_attitude() -> None:
    rng = np.random.default_rng(13)
    q0 = random_unit_quaternions(rng, 1)[0]
    gyr = rng.normal(size=(300, 3))
    r = integrate_dcm(gyr, 0.002, matrix_from_quaternion(q0))
    q = integrate_gyro(gyr, 0.002, q0, method="dcm")
    np.testing.assert_allclose(matrix_from_quaternion(q), r, atol=1e-12)
    # the DCM quaternions keep a continuous sign
    assert np.all(np.einsum("ij,ij->i", q[1:], q[:-1]) > 0.0)
    assert np.dot(q[0], q0) > 0.0
    assert quat_distance(q, integrate_quaternion(gyr, 0.002, q0)).max() < 1e-5


# --------------------------------------------------------------------------------------------
# Euler rates and gimbal lock
# --------------------------------------------------------------------------------------------
def test_euler_rates_agree_with_scipy_angles() -> None:
    """Away from gimbal lock, the Euler-rate angles describe the same rotation as the truth."""
    gyr, q = coning_inputs(0.001, "delta")
    angles0 = Rotation.from_quat(q[0, [1, 2, 3, 0]]).as_euler("ZYX")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        angles, flags = integrate_euler_rates(gyr, 0.001, angles0, return_flags=True)
    assert not flags.any()
    assert angles.shape == (10_000, 3)
    q_angles = quaternion_from_scipy(Rotation.from_euler("ZYX", angles))
    assert quat_distance(q_angles, q[1:]).max() < 2e-4


def test_euler_rates_through_gimbal_lock_are_flagged_and_finite() -> None:
    """Pitch up through +π/2 at 1 rad/s: flagged, warned, finite, and still the right rotation."""
    n, dt = 300, 0.01
    gyr = np.tile([0.0, 1.0, 0.0], (n, 1))
    with pytest.warns(GimbalLockWarning, match=r"gimbal lock.*first at index"):
        angles, flags = integrate_euler_rates(gyr, dt, return_flags=True)
    assert np.all(np.isfinite(angles))
    hit = np.flatnonzero(flags)
    assert hit.size >= 1
    pitch_before = np.arange(n) * dt  # pitch at the start of each step
    assert np.all(np.abs(pitch_before[hit] - np.pi / 2) < 0.02)
    assert np.abs(angles[:, 1]).max() <= np.pi / 2 + 1e-12
    q_angles = quaternion_from_scipy(Rotation.from_euler("ZYX", angles))
    assert quat_distance(q_angles, integrate_quaternion(gyr, dt)).max() < 1e-9


def test_euler_rates_started_at_gimbal_lock_do_not_blow_up() -> None:
    """Start 1e-7 rad from pitch = π/2 with coupled rates: the yaw rate is ~1e7 rad/s there."""
    gyr, dt = np.tile([0.3, -0.2, 1.0], (100, 1)), 0.01
    angles0 = np.array([0.2, np.pi / 2 - 1e-7, -0.1])
    q0 = quaternion_from_scipy(Rotation.from_euler("ZYX", angles0))
    exact = integrate_quaternion(gyr, dt, q0)
    with pytest.warns(GimbalLockWarning, match="first at index 0"):
        angles, flags = integrate_euler_rates(gyr, dt, angles0, return_flags=True)
    assert flags[0] and np.all(np.isfinite(angles)) and np.abs(angles).max() < 4.0
    q_angles = quaternion_from_scipy(Rotation.from_euler("ZYX", angles))
    assert quat_distance(q_angles, exact).max() < 1e-3
    # what the guard prevents: a plain forward Euler step there sends yaw and roll to ~1e5 rad
    with pytest.warns(GimbalLockWarning):
        raw = integrate_euler_rates(gyr, dt, angles0, gimbal_tol=0.0)
    assert np.abs(raw).max() > 1e4


@pytest.mark.parametrize("pitch", [np.pi / 2, -np.pi / 2])
def test_dispatcher_starts_euler_rates_exactly_at_gimbal_lock(pitch: float) -> None:
    """q0 at lock: only yaw ∓ roll is defined; the steps there are still the right rotation."""
    q0 = quaternion_from_scipy(Rotation.from_euler("ZYX", [0.4, pitch, 0.3]))
    gyr = np.tile([0.1, 0.02, 0.05], (5, 1))
    with pytest.warns(GimbalLockWarning, match="5 step"):
        out = integrate_gyro(gyr, 0.01, q0, method=IntegrationMethod.EULER_RATES)
    assert quat_distance(out, integrate_quaternion(gyr, 0.01, q0)).max() < 1e-12


# --------------------------------------------------------------------------------------------
# non-commutativity (3.17)
# --------------------------------------------------------------------------------------------
def test_commutator_is_the_cross_product_generator() -> None:
    """[A, B] = AB − BA = [(a×b)×] (3.17 needs the commutator, not the anticommutator)."""
    rng = np.random.default_rng(19)
    a, b = rng.normal(size=(2, 3))
    A, B = skew(a), skew(b)
    np.testing.assert_allclose(A @ B - B @ A, skew(np.cross(a, b)), atol=1e-12)
    anti = A @ A + A @ A  # {A, A} ≠ 0 although equal axes commute
    assert np.abs(anti).max() > 0.1 and commutation_defect(0.7, a, 0.3, a) < 1e-15


def test_commutation_defect_matches_scipy() -> None:
    rng = np.random.default_rng(23)
    th1, th2 = rng.uniform(-3, 3, size=(2, 200))
    ax1, ax2 = rng.normal(size=(2, 200, 3))
    r1 = Rotation.from_rotvec(ax1 / np.linalg.norm(ax1, axis=1, keepdims=True) * th1[:, None])
    r2 = Rotation.from_rotvec(ax2 / np.linalg.norm(ax2, axis=1, keepdims=True) * th2[:, None])
    ref = (r1 * r2 * (r2 * r1).inv()).magnitude()
    np.testing.assert_allclose(commutation_defect(th1, ax1, th2, ax2), ref, atol=1e-12)
    # 90° about x then y, versus y then x
    ref90 = (
        Rotation.from_rotvec([np.pi / 2, 0, 0])
        * Rotation.from_rotvec([0, np.pi / 2, 0])
        * (Rotation.from_rotvec([0, np.pi / 2, 0]) * Rotation.from_rotvec([np.pi / 2, 0, 0])).inv()
    ).magnitude()
    assert commutation_defect(np.pi / 2, [1, 0, 0], np.pi / 2, [0, 1, 0]) == pytest.approx(ref90)


def test_commutation_defect_is_zero_for_the_same_axis() -> None:
    th = np.linspace(-3.0, 3.0, 25)
    for axis in ([1, 0, 0], [0.3, -2.0, 1.1]):
        assert np.abs(commutation_defect(th, axis, th[::-1], axis)).max() < 1e-14
        assert commutation_defect(1.0, axis, 2.0, -np.asarray(axis)) < 1e-14
    assert commutation_defect_leading_order(th, [1, 0, 0], 0.5, [2, 0, 0]).max() == 0.0


def test_commutation_defect_scales_as_the_product_of_angles() -> None:
    a, b = np.array([1.0, 0.0, 0.0]), np.array([1.0, 1.0, 0.5])
    norm_ab = np.linalg.norm(np.cross(a, b / np.linalg.norm(b)))  # |[A, B]| of unit generators
    th = np.logspace(-4, -1, 7)
    defect = commutation_defect(th, a, th, b)
    pred = commutation_defect_leading_order(th, a, th, b)
    np.testing.assert_allclose(pred, th**2 * norm_ab, rtol=1e-14)
    ratio = defect / th**2
    assert abs(ratio[0] - norm_ab) < 1e-3 * norm_ab  # → |[A, B]| as θ → 0
    assert np.all(np.abs(ratio / norm_ab - 1.0) < 2.0 * th)  # relative error O(θ)
    assert abs(loglog_slope(list(th), list(defect)) - 2.0) < 0.01  # quadratic for equal angles
    # unequal angles: proportional to θ1·θ2
    d2 = commutation_defect(1e-3, a, np.array([1e-4, 1e-3, 1e-2]), b)
    np.testing.assert_allclose(d2 / (1e-3 * np.array([1e-4, 1e-3, 1e-2])), norm_ab, rtol=2e-2)
    assert isinstance(commutation_defect(0.1, a, 0.2, b), float)


def test_naive_increment_error_orders() -> None:
    """One (3.11) step: O(dt²) from level (commutation only), O(dt) once tilted."""
    w = np.array([0.5, -0.8, 1.2])
    dts = np.array([1e-2, 1e-3, 1e-4])
    level = naive_increment_error([0.3, 0.0, 0.0], np.tile(w, (3, 1)), dts)
    tilted = naive_increment_error([0.3, 0.4, -0.6], np.tile(w, (3, 1)), dts)
    assert abs(loglog_slope(list(dts), list(level)) - 2.0) < 0.05
    # BCH: e^Z e^Y e^X = exp(Z + Y + X + ½([Z,Y] + [Z,X] + [Y,X]) + …); with [L_i, L_j] = ε_ijk L_k
    # the second-order part is the rotation vector ½ dt² (−ωy ωz, ωx ωz, −ωx ωy)
    wx, wy, wz = w
    bch = 0.5 * dts**2 * np.sqrt((wy * wz) ** 2 + (wx * wz) ** 2 + (wx * wy) ** 2)
    np.testing.assert_allclose(level, bch, rtol=3 * dts.max())
    assert abs(loglog_slope(list(dts), list(tilted)) - 1.0) < 0.05
    assert naive_increment_error([0.0, 0.0, 0.0], [0.0, 0.0, 2.0], 0.1) < 1e-15
    assert isinstance(naive_increment_error([0.3, 0.4, -0.6], w, 0.01), float)


# --------------------------------------------------------------------------------------------
# dispatcher, layouts and bad input
# --------------------------------------------------------------------------------------------
def test_dispatcher_every_method_returns_unit_quaternions() -> None:
    gyr, q = coning_inputs(0.01, "delta")
    for method in [*IntegrationMethod, "exact", "DCM", "naive_euler", "euler_rates"]:
        out = integrate_gyro(gyr, 0.01, q[0], method=method)
        assert out.shape == (1000, 4)
        np.testing.assert_allclose(np.linalg.norm(out, axis=1), 1.0, atol=1e-12)
    with pytest.raises(ValueError, match="unknown integration method 'rk4'"):
        integrate_gyro(gyr, 0.01, method="rk4")
    with pytest.raises(ValueError, match="needs 'exact' or 'first_order'"):
        integrate_quaternion(gyr, 0.01, method=IntegrationMethod.DCM)


def test_single_sample_layout() -> None:
    w = np.array([0.1, 0.2, -0.3])
    assert integrate_quaternion(w, 0.1).shape == (4,)
    assert integrate_gyro(w, 0.1, method="euler_rates").shape == (4,)
    assert integrate_dcm(w, 0.1).shape == (3, 3)
    assert integrate_euler_naive(w, 0.1).shape == (3,)
    np.testing.assert_allclose(integrate_euler_naive(w, 0.1), [-0.03, 0.02, 0.01], atol=1e-15)
    angles, flag = integrate_euler_rates(w, 0.1, return_flags=True)
    assert angles.shape == (3,) and not flag
    assert integrate_quaternion(np.empty((0, 3)), 0.1).shape == (0, 4)


def test_bad_input_is_refused() -> None:
    gyr = np.zeros((10, 3))
    with pytest.raises(PoiseError, match=r"dt must be > 0 s; got 0 at index 0"):
        integrate_quaternion(gyr, 0.0)
    with pytest.raises(PoiseError, match=r"dt must be > 0 s; got -0.01 at index 3"):
        integrate_dcm(gyr, np.r_[[0.01] * 3, -0.01, [0.01] * 6])
    with pytest.raises(NonFiniteInputError, match="dt holds NaN"):
        integrate_euler_rates(gyr, np.r_[[0.01] * 9, np.nan])
    with pytest.raises(NonFiniteInputError, match="gyr holds NaN or Inf in 1 sample"):
        integrate_gyro(np.r_[gyr[:9], [[0.0, np.inf, 0.0]]], 0.01)
    with pytest.raises(
        InputShapeError, match=r"dt must be a scalar or have shape \(N,\) = \(10,\)"
    ):
        integrate_quaternion(gyr, np.full(9, 0.01))
    with pytest.raises(InputShapeError, match="gyr must have shape"):
        integrate_quaternion(np.zeros((10, 4)), 0.01)
    with pytest.raises(InputShapeError, match="dt must be numeric"):
        integrate_quaternion(gyr, "fast")
    with pytest.raises(NotUnitQuaternionError, match="q0 must hold unit quaternions"):
        integrate_gyro(gyr, 0.01, [1.0, 0.1, 0.0, 0.0])
    with pytest.raises(InputShapeError, match=r"q0 must be one element, shape \(4,\)"):
        integrate_quaternion(gyr, 0.01, np.tile([1.0, 0, 0, 0], (2, 1)))
    with pytest.raises(InputShapeError, match="angles0 must be one element"):
        integrate_euler_naive(gyr, 0.01, np.zeros((2, 3)))
    with pytest.raises(DegenerateInputError):
        integrate_dcm(gyr, 0.01, 2.0 * np.eye(3))
    with pytest.raises(InputShapeError, match="R0 must be one element"):
        integrate_dcm(gyr, 0.01, np.tile(np.eye(3), (2, 1, 1)))
    with pytest.raises(PoiseError, match="reorthonormalize_every must be an integer >= 0"):
        integrate_dcm(gyr, 0.01, reorthonormalize_every=-1)
    with pytest.raises(PoiseError, match="reorthonormalize_every"):
        integrate_dcm(gyr, 0.01, reorthonormalize_every=1.5)
    with pytest.raises(PoiseError, match="gimbal_tol must be in"):
        integrate_euler_rates(gyr, 0.01, gimbal_tol=2.0)
    with pytest.raises(DegenerateInputError, match="axis2 has zero length"):
        commutation_defect(0.1, [1, 0, 0], 0.1, [0, 0, 0])
    with pytest.raises(InputShapeError, match="incompatible lengths"):
        commutation_defect(np.ones(3), [1, 0, 0], np.ones(4), [0, 1, 0])
    with pytest.raises(InputShapeError, match="angles and gyr have different lengths"):
        naive_increment_error(np.zeros((2, 3)), np.zeros((3, 3)), 0.01)
