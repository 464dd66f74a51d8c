"""Magnetorquers and thrusters: saturation, torques, allocation, PWM, fuel (issue 13)."""

from __future__ import annotations

import numba
import numpy as np
import pytest
from scipy.optimize import linprog, nnls

from poise.errors import InputShapeError, NonFiniteInputError, ParameterError
from poise.plants import (
    STANDARD_GRAVITY,
    AirBearingPlatform,
    Magnetorquers,
    Thrusters,
    cubesat_magnetorquers,
    cubesat_platform,
    cubesat_thrusters,
)
from poise.plants._actuator_kernels import (
    pwm_on_times_impl,
    thruster_fuel_impl,
    thruster_torque_at_impl,
)

# ------------------------------------------------------------------ magnetorquers


def test_saturation_per_axis_and_direction_preserving_by_hand() -> None:
    mt = Magnetorquers([0.2, 0.1, 0.4])
    cmd = np.array([0.4, -0.1, 0.2])
    # direction kept: the worst axis is x (0.4 / 0.2 = 2), so everything halves
    np.testing.assert_allclose(mt.saturate(cmd), [0.2, -0.05, 0.1], rtol=1e-15)
    np.testing.assert_allclose(mt.saturate(cmd, preserve_direction=False), [0.2, -0.1, 0.2])
    clip = Magnetorquers([0.2, 0.1, 0.4], preserve_direction=False)
    np.testing.assert_allclose(clip.saturate([-1.0, 1.0, 0.0]), [-0.2, 0.1, 0.0])
    # inside the limits nothing changes
    np.testing.assert_array_equal(mt.saturate([0.1, 0.05, -0.3]), [0.1, 0.05, -0.3])


def test_magnetic_torque_is_m_cross_b_and_perpendicular_to_b() -> None:
    rng = np.random.default_rng(3)
    mt = cubesat_magnetorquers()
    for _ in range(20):
        m = rng.uniform(-0.2, 0.2, 3)
        b = rng.normal(scale=40e-6, size=3)
        tau = mt.torque(m, b)
        # component form of the cross product, written out
        ref = np.array(
            [m[1] * b[2] - m[2] * b[1], m[2] * b[0] - m[0] * b[2], m[0] * b[1] - m[1] * b[0]]
        )
        np.testing.assert_allclose(tau, ref, rtol=1e-14, atol=1e-22)
        assert abs(tau @ b) <= 1e-12 * np.linalg.norm(tau) * np.linalg.norm(b)


def test_dipole_for_torque_makes_the_part_normal_to_the_field() -> None:
    b = np.array([0.0, 20e-6, -44e-6])
    tau = np.array([1e-6, -2e-6, 3e-6])
    m = Magnetorquers.dipole_for_torque(tau, b)
    bh = b / np.linalg.norm(b)
    np.testing.assert_allclose(np.cross(m, b), tau - (tau @ bh) * bh, rtol=1e-12, atol=1e-20)
    assert abs(m @ b) < 1e-12 * np.linalg.norm(m) * np.linalg.norm(b)  # the smallest one
    with pytest.raises(ParameterError, match="needs a field"):
        Magnetorquers.dipole_for_torque(tau, np.zeros(3))


def test_the_plant_applies_the_dipole_torque_in_the_lab_field() -> None:
    pl: AirBearingPlatform = cubesat_platform()
    mt = cubesat_magnetorquers()
    q = np.array([np.cos(0.3), 0.0, np.sin(0.3), 0.0])
    x = pl.initial_state(q=q)
    m = mt.saturate([0.3, -0.1, 0.05])
    # body-frame field: R(q)^T B_E, R for a y rotation by 0.6 rad written out
    c, s = np.cos(0.6), np.sin(0.6)
    r = np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
    b_b = r.T @ pl.params.lab_field
    f_m = pl.dynamics(x, dipole=m)[4:7]
    f_0 = pl.dynamics(x)[4:7]
    js = pl.params.reduced_inertia
    np.testing.assert_allclose(js @ (f_m - f_0), mt.torque(m, b_b), rtol=1e-10, atol=1e-20)


def test_magnetorquers_are_importable_from_actuators3d_as_agreed() -> None:
    from poise.plants import actuators3d

    assert actuators3d.Magnetorquers is Magnetorquers
    assert actuators3d.cubesat_magnetorquers is cubesat_magnetorquers


def test_magnetorquer_parameter_checks() -> None:
    with pytest.raises(ParameterError, match="> 0"):
        Magnetorquers([0.2, 0.0, 0.2])
    with pytest.raises(ParameterError, match="shape"):
        Magnetorquers([0.2, 0.2])
    with pytest.raises(ParameterError, match="NaN"):
        Magnetorquers([0.2, np.nan, 0.2])
    with pytest.raises(ParameterError, match="unit is A·m²"):
        Magnetorquers(5e3)
    with pytest.raises(InputShapeError):
        cubesat_magnetorquers().saturate([1.0, 2.0])
    with pytest.raises(NonFiniteInputError):
        cubesat_magnetorquers().saturate([1.0, np.inf, 0.0])


# ------------------------------------------------------------------ thrusters


def test_preset_couples_make_pure_torques_of_2_f_l() -> None:
    th = cubesat_thrusters()
    assert th.n == 12 and th.n_groups == 6
    couple = 2 * 0.05 * 0.15
    expected = couple * np.array(
        [[1, -1, 0, 0, 0, 0], [0, 0, 1, -1, 0, 0], [0, 0, 0, 0, 1, -1]], dtype=float
    )
    np.testing.assert_allclose(th.group_torque, expected, atol=1e-15)
    for g in range(6):
        on = (th.groups == g).astype(float)
        np.testing.assert_allclose(th.net_force(on), 0.0, atol=1e-15)
        np.testing.assert_allclose(th.body_torque(on), expected[:, g], atol=1e-15)
    # a single thruster pushes the bearing
    one = np.zeros(12)
    one[0] = 1.0
    np.testing.assert_allclose(np.linalg.norm(th.net_force(one)), 0.05)
    np.testing.assert_allclose(th.moment_arms, 0.15)


def test_fuel_from_isp_and_the_thesis_gamma() -> None:
    th = cubesat_thrusters(isp=60.0)
    # gamma = 1 / (Isp g0 arm)
    assert th.gamma == pytest.approx(1.0 / (60.0 * 9.80665 * 0.15), rel=1e-12)
    assert STANDARD_GRAVITY == 9.80665
    # a couple on for 0.2 s: two thrusters at F / (Isp g0) each
    on = np.where(th.groups == 4, 0.2, 0.0)
    assert th.fuel(on) == pytest.approx(2 * 0.05 * 0.2 / (60.0 * 9.80665), rel=1e-12)
    # thesis ch. 4: m_f = gamma * delta L for the angular impulse delta L = I omega
    dl = 0.14 * 0.05
    u = th.allocate([0.0, 0.0, dl])
    np.testing.assert_allclose(th.impulse(u), [0.0, 0.0, dl], atol=1e-15)
    assert th.fuel(u) == pytest.approx(th.gamma * dl, rel=1e-12)
    # given gamma instead of isp, the same flows
    alt = Thrusters(th.positions, th.directions, 0.05, 0.01, gamma=th.gamma, couples=th.groups)
    np.testing.assert_allclose(alt.mass_flow, th.mass_flow, rtol=1e-12)
    np.testing.assert_allclose(alt.isp, 60.0, rtol=1e-12)


def _random_thrusters(rng: np.random.Generator, k: int) -> Thrusters:
    r = rng.normal(scale=0.15, size=(3, k))
    d = rng.normal(size=(3, k))
    return Thrusters(r, d, force=0.05, min_on_time=0.01, isp=rng.uniform(40, 70))


@pytest.mark.parametrize("seed", range(6))
def test_allocation_is_the_fuel_optimum_of_the_linear_programme(seed: int) -> None:
    rng = np.random.default_rng(seed)
    th = _random_thrusters(rng, 8) if seed % 2 else cubesat_thrusters()
    c_mat, cost = th.group_torque, th.group_cost
    for _ in range(5):
        h = rng.normal(scale=2e-3, size=3)
        lp = linprog(cost, A_eq=c_mat, b_eq=h, bounds=[(0, None)] * cost.size, method="highs")
        u = th.allocate(h)
        assert np.all(u >= 0.0)
        if lp.success:
            np.testing.assert_allclose(th.impulse(u), h, rtol=0, atol=1e-12 * np.linalg.norm(h))
            assert th.fuel(u) == pytest.approx(lp.fun, rel=1e-9)
        else:  # not reachable with these thrusters: the non-negative least squares
            ref, rnorm = nnls(c_mat, h)
            assert np.linalg.norm(th.impulse(u) - h) == pytest.approx(rnorm, rel=1e-9)


def test_allocation_of_an_unreachable_impulse_is_the_nnls_solution() -> None:
    # two couples about +x and +y only: -x and -y cannot be made
    th = cubesat_thrusters()
    keep = np.isin(th.groups, [0, 2])
    part = Thrusters(
        th.positions[:, keep],
        th.directions[:, keep],
        0.05,
        0.01,
        isp=60.0,
        couples=np.repeat([0, 1], 2),
    )
    h = np.array([-1e-3, 2e-3, 5e-4])
    u = part.allocate(h)
    ref, rnorm = nnls(part.group_torque, h)
    np.testing.assert_allclose(u[::2], ref, rtol=1e-12, atol=1e-15)
    assert np.linalg.norm(part.impulse(u) - h) == pytest.approx(rnorm, rel=1e-12)


def test_pwm_quantises_to_the_minimum_bit() -> None:
    th = cubesat_thrusters()
    period, couple, tmin = 0.1, 0.015, 0.01

    def on_time_for(fraction_of_bit: float) -> float:
        tau = fraction_of_bit * tmin * couple / period
        return float(th.pulse_width_modulate([tau, 0.0, 0.0], period)[0])

    assert on_time_for(0.49) == 0.0
    assert on_time_for(0.51) == tmin
    assert on_time_for(0.99) == tmin
    assert on_time_for(1.7) == pytest.approx(1.7 * tmin, rel=1e-12)
    # the other couples stay off
    on = th.pulse_width_modulate([0.5 * couple, 0.0, 0.0], period)
    np.testing.assert_allclose(on, np.where(th.groups == 0, 0.5 * period, 0.0), rtol=1e-12)


def test_pwm_saturates_at_the_period_keeping_the_direction() -> None:
    th = cubesat_thrusters()
    period = 0.05
    cmd = np.array([0.06, -0.03, 0.02])  # 4x the couple's 15 mN·m on x
    on = th.pulse_width_modulate(cmd, period)
    assert on.max() == pytest.approx(period, rel=1e-12)
    tau = th.impulse(on) / period
    np.testing.assert_allclose(tau / np.linalg.norm(tau), cmd / np.linalg.norm(cmd), atol=1e-12)
    # the largest torque along an axis is one couple: 15 mN·m
    assert th.max_torque([1.0, 0.0, 0.0]) == pytest.approx(0.015, rel=1e-9)
    assert th.max_torque([1.0, 1.0, 1.0]) == pytest.approx(0.015 * np.sqrt(3.0), rel=1e-9)


@numba.njit(cache=False)
def _pwm_in_a_compiled_loop(cmd, period, gt, gc, grp, tmin, tmat, flow, n_sub):  # noqa: ANN001, ANN202
    on = np.empty(grp.shape[0])
    pwm_on_times_impl(cmd, period, gt, gc, grp, tmin, on)
    # integrate the torque over the period on a fine grid (midpoint rule)
    h = np.zeros(3)
    tau = np.empty(3)
    dt = period / n_sub
    for i in range(n_sub):
        thruster_torque_at_impl(on, (i + 0.5) * dt, tmat, tau)
        for j in range(3):
            h[j] += tau[j] * dt
    return on, h, thruster_fuel_impl(on, flow)


def test_kernels_run_inside_numba_and_integrate_to_the_impulse() -> None:
    th = cubesat_thrusters()
    cmd = np.array([4e-3, -2e-3, 1.6e-3])
    period = 0.1
    on, h, fuel = _pwm_in_a_compiled_loop(
        cmd, period, *th.kernel_args, th.torque_matrix, th.mass_flow, 10_000
    )
    np.testing.assert_array_equal(on, th.pulse_width_modulate(cmd, period))
    np.testing.assert_allclose(h, th.impulse(on), atol=0.015 * period / 10_000 * 3)
    assert fuel == pytest.approx(th.fuel(on), rel=1e-14)
    # what was asked, to within the quantisation: on-times above t_min are exact
    np.testing.assert_allclose(th.impulse(on), cmd * period, rtol=1e-12)
    # segments of constant torque: durations sum to the period, torques integrate exactly
    dur, tq = th.segments(on, period)
    assert dur.sum() == pytest.approx(period, rel=1e-15) and np.all(dur > 0)
    np.testing.assert_allclose(dur @ tq, th.impulse(on), rtol=1e-13)
    for d_end, tau in zip(np.cumsum(dur), tq, strict=True):  # the torque just before each end
        np.testing.assert_array_equal(tau, th.torque_matrix @ (on > d_end - 1e-9))


def test_thruster_parameter_checks() -> None:
    th = cubesat_thrusters()
    r, d = th.positions, th.directions
    with pytest.raises(ParameterError, match="isp"):
        Thrusters(r, d, 0.05, 0.01)
    with pytest.raises(ParameterError, match="disagree"):
        Thrusters(r, d, 0.05, 0.01, isp=60.0, gamma=0.02)
    with pytest.raises(ParameterError, match="not mm"):
        Thrusters(r * 1000.0, d, 0.05, 0.01, isp=60.0)
    with pytest.raises(ParameterError, match="shape"):
        Thrusters(r[:2], d[:2], 0.05, 0.01, isp=60.0)
    with pytest.raises(ParameterError, match="through the bearing"):
        Thrusters(r, r, 0.05, 0.01, isp=60.0)
    with pytest.raises(ParameterError, match="positive"):
        Thrusters(r, d, -0.05, 0.01, isp=60.0)
    with pytest.raises(ParameterError, match="NaN"):
        Thrusters(np.full((3, 2), np.nan), d[:, :2], 0.05, 0.01, isp=60.0)
    with pytest.raises(ParameterError, match="without gaps"):
        Thrusters(r, d, 0.05, 0.01, isp=60.0, couples=np.repeat([0, 1, 2, 3, 4, 6], 2))
    with pytest.raises(ParameterError, match="in \\[0, 1\\]"):
        th.body_torque(np.full(12, 2.0))
    with pytest.raises(InputShapeError):
        th.pulse_width_modulate([1.0, 0.0], 0.1)
    with pytest.raises(ParameterError, match="period"):
        th.pulse_width_modulate([1e-3, 0.0, 0.0], 0.0)
